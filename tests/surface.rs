//! The user's surface in the core (issue 11): poorly determined parameters are flagged by the
//! information matrix, the `all` sensor set, flat parameter vectors in an estimate's order.

use flexjoint::examples;
use flexjoint::frame::model::JointModelKind;
use flexjoint::frame::FrameError;
use flexjoint::identify::covariance::POORLY_DETERMINED;
use flexjoint::identify::{identify, Options, Problem};
use flexjoint::simulate::{simulate, SimulateOptions};
use flexjoint::{Error, Structure};

fn cube_readings(s: &Structure, cases: usize) -> flexjoint::simulate::Simulated {
    let opts = SimulateOptions {
        cases: Some(cases),
        seed: 1,
        ..Default::default()
    };
    simulate(s, &s.nominal_parameters(), &s.sensor_set("joint").unwrap(), &opts).unwrap()
}

#[test]
fn poorly_determined_parameters_are_flagged_and_named() {
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let sim = cube_readings(&s, 10);
    // the uncoupled cube with 10 cases: every parameter within a few percent, nothing flagged
    let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
    let e = identify(&p, &s.nominal_parameters(), &Options::default()).unwrap();
    assert!(e.poorly_determined.is_empty(), "{:?}", e.notes);
    assert!(!e.notes.iter().any(|n| n.contains("poorly determined")));
    // the coupled model on the same data: the near-zero coupling terms are not determined
    let mut m = examples::cube::cube();
    m.joints[0].model = JointModelKind::Coupled;
    m.joints[0].parameters = flexjoint::joint::convert_parameters(
        "J7",
        JointModelKind::Uncoupled,
        3,
        &s.nominal_parameters()[0],
        JointModelKind::Coupled,
    )
    .unwrap();
    let sc = Structure::build(&m).unwrap();
    let p = Problem::new(&sc, &sim.readings, Some(sim.V_m.clone())).unwrap();
    let e = identify(&p, &sc.nominal_parameters(), &Options::default()).unwrap();
    assert!(e.converged);
    assert!(!e.poorly_determined.is_empty());
    let note = e
        .notes
        .iter()
        .find(|n| n.starts_with("poorly determined"))
        .expect("a note");
    for &i in &e.poorly_determined {
        assert!(note.contains(&e.names[i]), "{note}");
    }
    // each flagged parameter lies in a weak direction: its own std is well above the scale of a
    // well-determined one; the diagonal stiffnesses (k11, k22, ...) are not flagged
    let scale = e.values.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let worst_flagged = e.poorly_determined.iter().map(|&i| e.std[i]).fold(0.0f64, f64::max);
    assert!(worst_flagged > POORLY_DETERMINED * 1e-2 * scale, "{worst_flagged}");
    for d in ["J7.k11", "J7.k22", "J7.k33", "J7.k44", "J7.k55", "J7.k66"] {
        let i = e.names.iter().position(|n| n == d).unwrap();
        assert!(!e.poorly_determined.contains(&i), "{d}: {note}");
    }
}

#[test]
fn the_all_sensor_set_is_every_sensor_of_the_model() {
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let all = s.sensor_set("all").unwrap();
    let away = s.sensor_set("away").unwrap();
    assert_eq!(all, away); // the bundled sets: joint is the start of away
    let mut m = examples::cube::cube();
    m.sensors.remove("away");
    let s = Structure::build(&m).unwrap();
    assert_eq!(s.sensor_set("all").unwrap(), s.sensor_set("joint").unwrap());
    let e = s.sensor_set("nope").unwrap_err().to_string();
    assert!(e.contains("joint, all"), "{e}");
    m.sensors.clear();
    let s = Structure::build(&m).unwrap();
    let e = s.sensor_set("all").unwrap_err().to_string();
    assert!(e.contains("no sensor sets"), "{e}");
}

#[test]
fn flat_parameters_in_the_estimate_order_split_per_joint() {
    let mut m = examples::cube::cube();
    let s = Structure::build(&m).unwrap();
    let flat: Vec<f64> = (1..=9).map(f64::from).collect();
    assert_eq!(s.parameters_from_flat(&flat).unwrap(), vec![flat.clone()]);
    let e = s.parameters_from_flat(&flat[..4]).unwrap_err();
    assert!(
        matches!(
            e,
            Error::Frame(FrameError::FlatParameterCount {
                given: 4,
                identified: 9,
                every: 9
            })
        ) && e.to_string().contains("4 values")
            && e.to_string().contains("expected 9"),
        "{e}"
    );
    // a known joint keeps its nominal values unless every joint's parameters are given
    m.joints[0].known = true;
    let s = Structure::build(&m).unwrap();
    assert_eq!(s.parameters_from_flat(&[]).unwrap(), s.nominal_parameters());
    assert_eq!(s.parameters_from_flat(&flat).unwrap(), vec![flat]);
    assert_eq!(s.joint_index("J7"), Some(0));
    assert_eq!(s.joint_index("J8"), None);
}

/// Names are parsed in the core (issue 27): every schedule and joint model reads back from its
/// own name, and an unknown name is a named error saying which names there are.
#[test]
fn schedule_and_joint_model_names_are_parsed_in_the_core() {
    use flexjoint::identify::{IdentifyError, Schedule};
    use flexjoint::joint::JointError;
    for s in Schedule::ALL {
        assert_eq!(s.name().parse::<Schedule>().unwrap(), s);
    }
    assert_eq!("fixed_point".parse::<Schedule>().unwrap(), Schedule::FixedPoint);
    let e = "gauss".parse::<Schedule>().unwrap_err();
    assert!(
        matches!(&e, IdentifyError::UnknownSchedule { name } if name == "gauss"),
        "{e:?}"
    );
    assert!(e.to_string().contains("combined, newton, fixed-point"), "{e}");
    for k in JointModelKind::ALL {
        assert_eq!(k.to_string().parse::<JointModelKind>().unwrap(), k);
    }
    let e = "rigid".parse::<JointModelKind>().unwrap_err();
    assert!(
        matches!(&e, JointError::UnknownModel { name } if name == "rigid"),
        "{e:?}"
    );
    assert!(e.to_string().contains("'uncoupled', 'coupled' or 'full'"), "{e}");
}
