//! Trust (issue 10): bad or extreme input is a named error, never a panic, an absurd
//! allocation, a silently wrong answer, or a NaN/infinity in a result.
#![allow(non_snake_case)]

use faer::Mat;
use flexjoint::examples;
use flexjoint::frame::model::{Dof, DofLabel, JointModelKind, Load, LoadCase};
use flexjoint::frame::FrameError;
use flexjoint::identify::{deterministic, identify, IdentifyError, Options, Problem};
use flexjoint::joint::{self, JointError, JointModel, MAX_BRANCHES};
use flexjoint::simulate::{simulate, SimulateOptions};
use flexjoint::{Error, NumericalError, Structure};

fn cube_data(cases: usize, seed: u64) -> (Structure, Vec<Vec<f64>>, flexjoint::simulate::Simulated) {
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let truth = s.nominal_parameters();
    let opts = SimulateOptions {
        cases: Some(cases),
        seed,
        ..Default::default()
    };
    let sim = simulate(&s, &truth, &s.sensor_set("joint").unwrap(), &opts).unwrap();
    (s, truth, sim)
}

// ---- item 1: joint sizes and indices ----------------------------------------------------

#[test]
fn counts_and_dof_indices_do_not_panic() {
    for kind in [JointModelKind::Uncoupled, JointModelKind::Coupled] {
        assert_eq!(JointModel::count(kind, 0), None);
        assert_eq!(JointModel::count(kind, 1), None);
        assert_eq!(JointModel::count(kind, usize::MAX), None);
        assert!(JointModel::count(kind, 2).is_some());
    }
    assert_eq!(Dof::from_index(5), Some(Dof::Rz));
    assert_eq!(Dof::from_index(6), None);
    assert_eq!(Dof::from_index(usize::MAX), None);
}

#[test]
fn absurd_branch_counts_are_refused_before_any_allocation() {
    for kind in [JointModelKind::Uncoupled, JointModelKind::Coupled] {
        for n in [MAX_BRANCHES + 1, 200, 1 << 20, usize::MAX] {
            let e = JointModel::new("big", kind, n, &[], &[]).unwrap_err();
            assert!(
                matches!(e, JointError::TooManyBranches { count, .. } if count == n),
                "{e}"
            );
            assert!(e.to_string().contains("joint 'big'"), "{e}");
            assert!(joint::parameter_names("big", kind, n).is_err());
            assert!(joint::reduced_stiffness("big", kind, n, &[1.0]).is_err());
            assert!(joint::convert_parameters("big", kind, n, &[1.0], kind).is_err());
        }
        for n in [0, 1] {
            assert!(matches!(
                joint::parameter_names("j", kind, n),
                Err(JointError::TooFewBranches { .. })
            ));
        }
    }
    // a valid model with a 200-branch joint (a star of 200 members): a named error at load
    let e = Structure::build(&star(200)).unwrap_err();
    assert!(
        matches!(e, Error::Joint(JointError::TooManyBranches { count: 200, .. })),
        "{e}"
    );
    assert!(Structure::build(&star(3)).is_ok());
}

/// A centre node joined by `n` cantilevers to supported outer nodes, with an uncoupled
/// joint of `n` branches at the centre.
fn star(n: usize) -> flexjoint::Model {
    use flexjoint::frame::model::{Element, JointSpec, Node, Support};
    let mut m = examples::cube::cube();
    m.nodes = vec![Node { id: 0, xyz: [0.0; 3] }];
    m.elements.clear();
    m.supports.clear();
    m.sensors.clear();
    let sec = m.sections[0].id.clone();
    for i in 0..n {
        let a = i as f64 * 2.0 * std::f64::consts::PI / n as f64;
        m.nodes.push(Node {
            id: i as u64 + 1,
            xyz: [a.cos(), a.sin(), 0.1 * i as f64],
        });
        m.elements.push(Element {
            id: i as u64 + 1,
            nodes: [0, i as u64 + 1],
            section: sec.clone(),
            orientation: None,
        });
        m.supports.push(Support {
            node: i as u64 + 1,
            fixed: Dof::ALL.to_vec(),
            springs: vec![],
        });
    }
    m.joints = vec![JointSpec {
        id: "hub".into(),
        node: 0,
        branches: (1..=n as u64).collect(),
        model: JointModelKind::Uncoupled,
        parameters: vec![1e4; JointModel::count(JointModelKind::Uncoupled, n).unwrap()],
        rigid: vec![],
        offsets: vec![],
        kt: vec![],
        zone: vec![],
        known: false,
    }];
    m.load_cases = vec![LoadCase {
        name: "c1".into(),
        loads: vec![Load {
            node: 0,
            branch: None,
            dof: Dof::Uz,
            value: 1.0,
        }],
    }];
    m
}

#[test]
fn names_reduced_stiffness_and_conversion_without_G_match_the_G_based_model() {
    // The direct constructions must equal the G-based ones: Σ k_i G_i clamped at branch n,
    // and the JointModel's names, for every size and both models.
    let mut seed = 1u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        1.0 + ((seed >> 33) as f64) / (1u64 << 31) as f64
    };
    for n in 2..=6 {
        for kind in [JointModelKind::Uncoupled, JointModelKind::Coupled] {
            let jm = JointModel::new("j", kind, n, &[], &[]).unwrap();
            assert_eq!(joint::parameter_names("j", kind, n).unwrap(), jm.names);
            let k: Vec<f64> = match kind {
                JointModelKind::Uncoupled => (0..jm.n_params()).map(|_| rnd()).collect(),
                JointModelKind::Coupled => {
                    // diagonally dominant K_c: SPD
                    let m = 3 * (n - 1);
                    let Kc = Mat::<f64>::from_fn(m, m, |i, j| {
                        if i == j {
                            10.0 * m as f64
                        } else {
                            1.0 / (1 + i + j) as f64
                        }
                    });
                    joint::coupled::parameters(Kc.as_ref())
                }
                _ => unreachable!("the loop runs the paper's two models"),
            };
            let direct = joint::reduced_stiffness("j", kind, n, &k).unwrap();
            let via_g = jm.reduced(&k);
            assert_eq!((direct.nrows(), direct.ncols()), (via_g.nrows(), via_g.ncols()));
            for i in 0..direct.nrows() {
                for j in 0..direct.ncols() {
                    assert!(
                        (direct[(i, j)] - via_g[(i, j)]).abs() <= 1e-12 * via_g[(i, i)].abs(),
                        "n={n} {kind}"
                    );
                }
            }
            for to in [JointModelKind::Uncoupled, JointModelKind::Coupled] {
                let jt = JointModel::new("j", to, n, &[], &[]).unwrap();
                let a = joint::convert_parameters("j", kind, n, &k, to).unwrap();
                let b = joint::convert(&jm, &k, &jt);
                assert_eq!(a.len(), b.len());
                for (x, y) in a.iter().zip(&b) {
                    let big = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    assert!((x - y).abs() <= 1e-9 * big, "n={n} {kind}->{to}: {x} vs {y}");
                }
            }
        }
    }
}

// ---- item 4: identify on a mechanism -------------------------------------------------

#[test]
fn identify_on_a_mechanism_is_a_named_error() {
    let (_, truth, sim) = cube_data(6, 0);
    for only_translations in [false, true] {
        let mut m = examples::cube::cube();
        if only_translations {
            for sp in &mut m.supports {
                sp.fixed = vec![Dof::Ux, Dof::Uy, Dof::Uz];
                sp.springs.clear();
            }
        } else {
            m.supports.clear();
        }
        let s = Structure::build(&m).unwrap();
        let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
        let e = identify(&p, &truth, &Options::default()).unwrap_err();
        assert!(matches!(e, Error::Frame(FrameError::Mechanism { .. })), "{e}");
        let e = deterministic(&p, &truth, &Options::default()).unwrap_err();
        assert!(matches!(e, Error::Frame(FrameError::Mechanism { .. })), "{e}");
    }
}

// ---- item 5: overflow --------------------------------------------------------------------

#[test]
fn overflowing_readings_are_a_numerical_error_not_infinity() {
    let (s, truth, sim) = cube_data(6, 0);
    for big in [1e300, 1e308, -1e308] {
        let mut r = sim.readings.clone();
        r[0].value = big;
        let res = Problem::new(&s, &r, Some(sim.V_m.clone())).and_then(|p| identify(&p, &truth, &Options::default()));
        match res {
            Err(Error::Numerical(NumericalError::Overflow { what, .. })) => assert!(!what.is_empty()),
            Err(e) => panic!("{big}: expected an overflow, got {e}"),
            Ok(est) => panic!("{big}: expected an overflow, got chi2 {}", est.chi2),
        }
    }
}

#[test]
fn overflowing_loads_and_noise_are_numerical_errors() {
    let mut m = examples::cube::cube();
    let node = m.load_cases[0].loads[0].node;
    m.load_cases[0].loads = vec![
        Load {
            node,
            branch: None,
            dof: Dof::Ux,
            value: 1e308,
        };
        2
    ];
    let e = Structure::build(&m).unwrap_err();
    assert!(matches!(e, Error::Numerical(NumericalError::Overflow { .. })), "{e}");
    assert!(e.to_string().contains(&m.load_cases[0].name), "{e}");

    let s = Structure::build(&examples::cube::cube()).unwrap();
    let truth = s.nominal_parameters();
    let opts = SimulateOptions {
        relative: 1e300,
        ..Default::default()
    };
    let e = simulate(&s, &truth, &s.sensor_set("joint").unwrap(), &opts).unwrap_err();
    assert!(matches!(e, Error::Numerical(NumericalError::Overflow { .. })), "{e}");
    // one huge load: displacements overflow in the solve
    let mut m = examples::cube::cube();
    for l in &mut m.load_cases[0].loads {
        l.value = 1.7e308;
    }
    if let Ok(s) = Structure::build(&m) {
        match flexjoint::analysis::solve(&s, &s.nominal_parameters()) {
            Ok(sol) => {
                assert!(sol.U.as_ref().col_iter().all(|c| c.iter().all(|v| v.is_finite())));
                assert!(sol.total_energy.iter().all(|v| v.is_finite()));
            }
            Err(e) => assert!(matches!(e, Error::Numerical(_)), "{e}"),
        }
    }
}

// ---- item 7: deterministic convergence ---------------------------------------------------

#[test]
fn deterministic_converged_means_the_square_system_is_solved() {
    // Over many seeds: whenever `converged` is reported, the selected readings are
    // reproduced (h(k) = y to round-off) and no spring is at its bound by the library's
    // criterion (below AT_BOUND x the joint's median; a small interior spring is a genuine
    // root of the noisy square system, the paper's case against the deterministic approach);
    // and at least one seed stalls at a bound, which must not be called converged.
    let mut stalled = 0;
    let mut converged = 0;
    for seed in 0..40 {
        let (s, truth, sim) = cube_data(3, seed);
        let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
        let start: Vec<Vec<f64>> = truth.iter().map(|k| k.iter().map(|v| 1.5 * v).collect()).collect();
        let est = deterministic(&p, &start, &Options::default()).unwrap();
        let rows: Vec<_> = est.selected.iter().map(|&i| sim.readings[i].clone()).collect();
        let sq = Problem::new(&s, &rows, Some(Mat::<f64>::identity(rows.len(), rows.len()))).unwrap();
        let (h, _) = sq.response_and_jacobian(&est.values, false).unwrap();
        let y2: f64 = sq.y.iter().map(|v| v * v).sum();
        let r2: f64 = h.iter().zip(&sq.y).map(|(a, b)| (a - b).powi(2)).sum();
        if est.converged {
            converged += 1;
            assert!(
                r2 <= 1e-12 * y2,
                "seed {seed}: converged but residual {r2:e} (|y|^2 {y2:e})"
            );
            let median = flexjoint::identify::covariance::joint_median(&est.values);
            for v in &est.values {
                assert!(
                    *v > flexjoint::identify::covariance::AT_BOUND * median,
                    "seed {seed}: converged with a spring {v:e} at its bound (median {median:e})"
                );
            }
        } else {
            stalled += 1;
        }
    }
    assert!(converged > 0, "no seed converged");
    assert!(stalled > 0, "no seed stalled: the test does not exercise the stall");
}

// ---- item 10: load case names ------------------------------------------------------------

#[test]
fn load_case_names_the_csv_cannot_carry_are_refused_at_model_load() {
    for bad in [
        "#1",
        "  #x",
        "a,b",
        "say \"hi\"",
        "it's",
        "a\nb",
        "a\rb",
        " c1",
        "c1 ",
        "",
    ] {
        let mut m = examples::cube::cube();
        m.load_cases[1].name = bad.into();
        let e = Structure::build(&m).unwrap_err();
        assert!(
            matches!(e, Error::Frame(FrameError::BadCaseName { .. })),
            "{bad:?}: {e}"
        );
    }
    let mut m = examples::cube::cube();
    m.load_cases.push(LoadCase {
        name: "case 21 (x+)".into(),
        loads: vec![],
    });
    assert!(Structure::build(&m).is_ok());
}

#[test]
fn csv_round_trip_never_drops_a_reading() {
    let (s, _, sim) = cube_data(4, 2);
    let text = flexjoint::io::write_readings(&sim.readings).unwrap();
    let back = flexjoint::io::parse_readings(&text, "t.csv").unwrap();
    assert_eq!(back.len(), sim.readings.len());
    assert!(Problem::new(&s, &back, None).is_ok());
    // a '#' row in a file is a comment by the format; a reader refuses names it could not
    // have written rather than guessing
    let bad = "case,node,branch,dof,value,sigma\n\"c1\",1,,ux,1.0,0.1\n";
    assert!(flexjoint::io::parse_readings(bad, "q.csv").is_err());
}

// ---- item 14: V_m checks -----------------------------------------------------------------

#[test]
fn an_asymmetric_covariance_is_reported_as_asymmetric() {
    let (s, _, sim) = cube_data(4, 0);
    let mut V = sim.V_m.clone();
    V[(0, 3)] += 0.5 * V[(0, 0)];
    let e = Problem::new(&s, &sim.readings, Some(V)).unwrap_err();
    match &e {
        Error::Identify(IdentifyError::CovarianceNotSymmetric { row, col, .. }) => {
            assert_eq!((*row, *col), (0, 3));
            assert!(e.to_string().contains("not symmetric"), "{e}");
        }
        _ => panic!("expected CovarianceNotSymmetric, got {e}"),
    }
    let mut V = sim.V_m.clone();
    V[(2, 1)] = f64::NAN;
    assert!(matches!(
        Problem::new(&s, &sim.readings, Some(V)),
        Err(Error::Identify(IdentifyError::CovarianceNonFinite {
            row: 2,
            col: 1,
            ..
        }))
    ));
    let n = sim.readings.len();
    let mut V = Mat::<f64>::identity(n, n);
    V[(2, 2)] = -1.0;
    let e = Problem::new(&s, &sim.readings, Some(V)).unwrap_err();
    assert!(
        matches!(
            e,
            Error::Identify(IdentifyError::CovarianceNotPositiveDefinite { pivot: 2, .. })
        ),
        "{e}"
    );
}

#[test]
fn sensor_labels_out_of_the_model_are_named() {
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let l = DofLabel {
        node: u64::MAX,
        branch: None,
        dof: Dof::Ux,
    };
    let e = simulate(&s, &s.nominal_parameters(), &[l], &SimulateOptions::default()).unwrap_err();
    assert!(e.to_string().contains(&u64::MAX.to_string()), "{e}");
}

// ---- item 5: what serde_json does with non-finite floats ---------------------------------------

#[test]
fn serde_json_writes_null_for_non_finite_floats_so_values_are_checked_before() {
    // serde_json does not refuse NaN or infinity: it writes `null` (docs/reliability.md), so a
    // non-finite number must never reach it. The estimator's history is checked finite first.
    assert_eq!(serde_json::to_string(&f64::NAN).unwrap(), "null");
    assert_eq!(serde_json::to_string(&f64::INFINITY).unwrap(), "null");
    let (s, truth, sim) = cube_data(6, 0);
    let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
    let est = identify(&p, &truth, &Options::default()).unwrap();
    let text = serde_json::to_string(&est.history).unwrap();
    assert!(!text.contains("null"), "{text}");
}
