//! Every class of bad input gets a named error that says what and where.

use flexjoint::analysis::solve;
use flexjoint::examples;
use flexjoint::frame::model::*;
use flexjoint::frame::FrameError;
use flexjoint::joint::JointError;
use flexjoint::{Error, Structure};

fn cube() -> Model {
    examples::cube::cube()
}

fn build_err(m: &Model) -> Error {
    Structure::build(m).unwrap_err()
}

#[test]
fn unknown_and_duplicate_ids() {
    let mut m = cube();
    m.elements[3].nodes[1] = 42;
    assert!(matches!(build_err(&m), Error::Frame(FrameError::UnknownId { kind: "node", ref id, .. }) if id == "42"));
    let mut m = cube();
    m.nodes[2].id = 1;
    assert!(matches!(
        build_err(&m),
        Error::Frame(FrameError::DuplicateId { kind: "node", .. })
    ));
    let mut m = cube();
    m.elements[1].id = 1;
    assert!(matches!(
        build_err(&m),
        Error::Frame(FrameError::DuplicateId { kind: "element", .. })
    ));
    let mut m = cube();
    m.elements[0].section = "nope".into();
    assert!(build_err(&m).to_string().contains("unknown section id nope"));
}

#[test]
fn non_positive_properties() {
    for (p, f) in [("E", 0usize), ("G", 1), ("A", 2), ("Iy", 3), ("Iz", 4), ("J", 5)] {
        let mut m = cube();
        let s = &mut m.sections[0];
        let v = [&mut s.E, &mut s.G, &mut s.A, &mut s.Iy, &mut s.Iz, &mut s.J];
        *v.into_iter().nth(f).unwrap() = -1.0;
        match build_err(&m) {
            Error::Frame(FrameError::NonPositiveProperty { property, .. }) => assert_eq!(property, p),
            e => panic!("{p}: {e}"),
        }
    }
}

#[test]
fn geometry_errors() {
    let mut m = cube();
    m.nodes[1].xyz = m.nodes[0].xyz;
    assert!(matches!(
        build_err(&m),
        Error::Frame(FrameError::ZeroLength { element: 1, .. })
    ));
    let mut m = cube();
    m.elements[0].orientation = Some([1.0, 0.0, 0.0]); // element 1-2 runs along x
    assert!(matches!(
        build_err(&m),
        Error::Frame(FrameError::OrientationParallel { element: 1 })
    ));
}

#[test]
fn nan_and_infinite_numbers() {
    let mut m = cube();
    m.nodes[4].xyz[2] = f64::NAN;
    assert!(build_err(&m).to_string().contains("node 5 coordinate z"));
    let mut m = cube();
    m.load_cases[0].loads[0].value = f64::INFINITY;
    assert!(matches!(build_err(&m), Error::Frame(FrameError::NonFinite { .. })));
    let mut m = cube();
    m.sections[0].E = f64::NAN;
    assert!(matches!(
        build_err(&m),
        Error::Frame(FrameError::NonPositiveProperty { property: "E", .. })
    ));
}

#[test]
fn joint_errors() {
    let mut m = cube();
    m.joints[0].branches[2] = 1; // element 1-2 does not touch node 7
    assert!(matches!(
        build_err(&m),
        Error::Joint(JointError::BranchNotAttached {
            element: 1,
            node: 7,
            ..
        })
    ));
    let mut m = cube();
    m.joints[0].model = JointModelKind::Coupled; // 9 values for a 21-parameter model
    assert!(matches!(
        build_err(&m),
        Error::Joint(JointError::ParameterCount {
            expected: 21,
            got: 9,
            ..
        })
    ));
    let mut m = cube();
    m.joints[0].model = JointModelKind::Coupled;
    let mut k = vec![0.0; 21];
    k[0] = -1.0; // k11 < 0: not positive definite
    m.joints[0].parameters = k;
    assert!(matches!(
        build_err(&m),
        Error::Joint(JointError::NotPositiveDefinite { .. })
    ));
    let mut m = cube();
    m.joints[0].parameters[4] = 0.0;
    assert!(build_err(&m).to_string().contains("ky23"));
    let mut m = cube();
    m.joints[0].rigid = vec!["kq12".into()];
    assert!(matches!(build_err(&m), Error::Joint(JointError::UnknownSpring { .. })));
}

#[test]
fn mechanism_names_node_and_dof() {
    let mut m = cube();
    m.nodes.push(Node {
        id: 99,
        xyz: [1.0, 1.0, 1.0],
    }); // a node nothing holds
    let s = Structure::build(&m).unwrap();
    match solve(&s, &s.nominal_parameters()).unwrap_err() {
        Error::Frame(FrameError::Mechanism { node, dof, .. }) => {
            assert_eq!(node, 99);
            assert_eq!(dof, Dof::Ux);
        }
        e => panic!("{e}"),
    }
    let mut m = cube();
    m.supports.clear();
    let s = Structure::build(&m).unwrap();
    let e = solve(&s, &s.nominal_parameters()).unwrap_err();
    assert!(matches!(e, Error::Frame(FrameError::Mechanism { .. })), "{e}");
}

#[test]
fn wrong_format_and_bad_json() {
    let e = flexjoint::io::model_from_json(r#"{"format": "flexjoint.model/9", "nodes": []}"#, "x.json").unwrap_err();
    assert!(e.to_string().contains("flexjoint.model/9"));
    let e = flexjoint::io::model_from_json(r#"{"format": "flexjoint.model/1", "nodes": [{"id": 1}]}"#, "x.json")
        .unwrap_err();
    assert!(
        e.to_string().contains("x.json") && e.to_string().contains("line"),
        "{e}"
    );
}

#[test]
fn rotation_mechanism_is_named_without_panicking() {
    // Node 1 held in translation only: the whole cube can rotate about it.
    let mut m = cube();
    m.supports[0].fixed = vec![Dof::Ux, Dof::Uy, Dof::Uz];
    let s = Structure::build(&m).unwrap();
    match solve(&s, &s.nominal_parameters()).unwrap_err() {
        Error::Frame(FrameError::Mechanism { node, .. }) => assert!((1..=8).contains(&node)),
        e => panic!("{e}"),
    }
}

#[test]
fn a_spring_between_tied_rotations_is_refused() {
    let mut m = cube();
    m.joints[0].rigid = vec!["kx12".into(), "kx23".into()];
    m.joints[0].parameters = vec![1e4; 7];
    assert!(matches!(build_err(&m), Error::Joint(JointError::VacuousSpring { ref name, .. }) if name == "kx31"));
}

#[test]
fn parameter_sets_and_dof_numbers_out_of_range_are_named() {
    let s = Structure::build(&cube()).unwrap();
    let e = s.check_parameters(&[]).unwrap_err();
    assert!(
        matches!(e, Error::Frame(FrameError::JointParameterSets { joints: 1, given: 0 })),
        "{e:?}"
    );
    assert_eq!(e.to_string(), "expected parameters for 1 joint(s), got 0");
    let n = s.n_dofs();
    let e = flexjoint::condense::condense(&s, &[n]).err().unwrap();
    assert!(
        matches!(e, Error::Frame(FrameError::DofOutOfRange { dof, n_dofs, role: "retained" }) if dof == n && n_dofs == n),
        "{e:?}"
    );
    assert_eq!(e.to_string(), format!("retained DOF {n} out of range (n_dofs = {n})"));
}

#[test]
fn direct_calls_below_the_estimators_name_their_bad_input() {
    use flexjoint::identify::covariance::check_identifiable;
    use flexjoint::identify::{IdentifyError, Problem};
    use flexjoint::simulate::{simulate, SimulateOptions};
    // Sensitivities with one parameter vector too few: named, not cut short by a zip.
    let s = Structure::build(&cube()).unwrap();
    let u = solve(&s, &s.nominal_parameters()).unwrap().U;
    let e = flexjoint::analysis::sensitivities(&s, &[], &u, &[]).unwrap_err();
    assert!(
        matches!(e, Error::Frame(FrameError::JointParameterSets { joints: 1, given: 0 })),
        "{e:?}"
    );
    // The identifiability check of a problem with no parameter (its one joint known).
    let mut m = cube();
    m.joints[0].known = true;
    let s = Structure::build(&m).unwrap();
    let sim = simulate(
        &s,
        &s.nominal_parameters(),
        &s.sensor_set("joint").unwrap(),
        &SimulateOptions::default(),
    )
    .unwrap();
    let p = Problem::new(&s, &sim.readings, Some(sim.V_m)).unwrap();
    let e = check_identifiable(&p, &[]).unwrap_err();
    assert!(matches!(e, Error::Identify(IdentifyError::NoParameters)), "{e:?}");
}

#[test]
fn an_offset_derivative_at_an_end_an_element_does_not_have_is_named() {
    // Ends are 0 and 1; 2 used to index past the element's two offsets and panic.
    let s = Structure::build(&cube()).unwrap();
    let ed = &s.elements()[0];
    assert!(s.offset_derivative(ed, 1, [1.0, 0.0, 0.0], 1e-6).is_ok());
    let e = s.offset_derivative(ed, 2, [1.0, 0.0, 0.0], 1e-6).unwrap_err();
    assert!(
        matches!(&e, FrameError::UnknownId { kind: "end", id, .. } if id == "2"),
        "{e:?}"
    );
    assert!(e.to_string().contains("end"), "{e}");
}

/// Counts that size the Monte Carlo calibration are bounded before any work: draws above
/// `MAX_DRAWS`, and readings x draws above `MAX_NULL_ENTRIES` (a billion draws panicked on
/// allocation before the bound; 2600 readings x 1e5 draws would hold 2 GB).
#[test]
fn the_diagnosis_calibration_size_is_bounded() {
    use flexjoint::diagnose::{diagnose, DiagnoseError, DiagnoseOptions, MAX_DRAWS};
    use flexjoint::io::Reading;
    let s = Structure::build(&cube()).unwrap();
    let reading = Reading {
        case: cube().load_cases[0].name.clone(),
        label: DofLabel {
            node: 8,
            branch: None,
            dof: Dof::Ux,
        },
        value: 1e-3,
        sigma: Some(1e-4),
    };
    let refused = |n: usize, draws: usize| {
        let opts = DiagnoseOptions {
            draws,
            ..Default::default()
        };
        match diagnose(&s, &vec![reading.clone(); n], None, None, vec![], &opts) {
            Err(Error::Diagnose(DiagnoseError::InvalidOption { option: "draws", .. })) => true,
            Err(e) => panic!("{n} x {draws}: {e}"),
            Ok(_) => false,
        }
    };
    assert!(refused(10, 1_000_000_000) && refused(10, MAX_DRAWS + 1));
    assert!(refused(2600, MAX_DRAWS));
}

/// A model whose load cases x DOFs exceed `MAX_LOAD_ENTRIES` is refused by the build, named,
/// before the dense load vectors are allocated (each case is a right-hand side of every solve;
/// 1e4 cases on a 4e5-DOF model would need 32 GB for F alone). A model's usual count still
/// builds.
#[test]
fn the_load_vectors_size_is_bounded() {
    use flexjoint::frame::MAX_LOAD_ENTRIES;
    // A large model, so that the cases over the bound are a few thousand, not a million.
    let mut m = examples::lattice::with_far_loads(15, 14, 9);
    let n_dofs = Structure::build(&m).unwrap().n_dofs();
    let first = m.load_cases[0].clone();
    let at_limit = MAX_LOAD_ENTRIES / n_dofs;
    m.load_cases = (0..=at_limit)
        .map(|c| flexjoint::frame::model::LoadCase {
            name: format!("c{c}"),
            ..first.clone()
        })
        .collect();
    let e = Structure::build(&m).unwrap_err();
    assert!(
        matches!(&e, Error::Frame(FrameError::TooManyLoadEntries { cases, dofs }) if *cases == at_limit + 1 && *dofs == n_dofs),
        "{e:?}"
    );
    assert!(e.to_string().contains("MAX_LOAD_ENTRIES"), "{e}");
    m.load_cases.truncate(50);
    assert!(Structure::build(&m).is_ok());
}
