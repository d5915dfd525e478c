//! Identification (sections IV-VI): exact recovery, Monte Carlo calibration of the
//! reported uncertainty, force bias, and bad measurement input.
#![allow(non_snake_case)]

use faer::Mat;
use flexjoint::examples;
use flexjoint::frame::model::{JointModelKind, Model};
use flexjoint::identify::{identify, IdentifyError, Options, Problem, Schedule};
use flexjoint::joint::coupled;
use flexjoint::simulate::{simulate, SimulateOptions};
use flexjoint::{Error, Structure};

fn sensors(s: &Structure, set: &str) -> Vec<flexjoint::DofLabel> {
    s.sensor_set(set).unwrap()
}

/// The cube, its true springs, and 5%-noise reference-point readings of the joint's DOFs
/// (seed 0) for the first `cases` load cases.
fn cube_joint_data(cases: usize) -> (Structure, Vec<Vec<f64>>, flexjoint::simulate::Simulated) {
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let truth = s.nominal_parameters();
    let opts = SimulateOptions {
        cases: Some(cases),
        ..Default::default()
    };
    let sim = simulate(&s, &truth, &sensors(&s, "joint"), &opts).unwrap();
    (s, truth, sim)
}

fn coupled_cube() -> Model {
    let mut m = examples::cube::cube();
    m.joints[0].model = JointModelKind::Coupled;
    // Table 6 "Exact" (N·m), row-major upper triangle.
    m.joints[0].parameters = vec![
        0.6098e7, -0.7255e6, -0.7805e5, 0.2627e5, -0.1502e6, 0.2830e7, 0.6098e7, 0.7805e5, -0.2551e5, 0.1374e5,
        -0.1502e6, 0.3122e6, -0.1530e4, -0.2551e5, 0.2627e5, 0.3122e6, 0.7805e5, 0.7805e5, 0.6098e7, -0.7255e6,
        0.6098e7,
    ];
    m
}

#[test]
fn noise_free_data_recover_the_truth_for_both_models() {
    for (m, set) in [
        (examples::cube::cube(), "joint"),
        (coupled_cube(), "away"),
        (examples::by_name("car").unwrap(), "joint"),
    ] {
        let s = Structure::build(&m).unwrap();
        let truth = s.nominal_parameters();
        let opts = SimulateOptions {
            relative: 0.0,
            absolute: Some(1e-9),
            cases: Some(10),
            reference: false,
            ..Default::default()
        };
        let mut sim = simulate(&s, &truth, &sensors(&s, set), &opts).unwrap();
        for (r, e) in sim.readings.iter_mut().zip(&sim.exact) {
            r.value = *e; // exact data, unit-ish weights
        }
        let p = Problem::new(&s, &sim.readings, None).unwrap();
        let start: Vec<Vec<f64>> = match m.joints[0].model {
            JointModelKind::Uncoupled => truth.iter().map(|k| k.iter().map(|v| 1.5 * v).collect()).collect(),
            JointModelKind::Coupled => {
                // 50% off on the diagonal, off-diagonals scaled: stays SPD.
                let K = coupled::matrix(3, &truth[0]);
                let K2 = Mat::<f64>::from_fn(6, 6, |i, j| if i == j { 1.5 * K[(i, j)] } else { 0.8 * K[(i, j)] });
                vec![coupled::parameters(K2.as_ref())]
            }
            JointModelKind::Full => unreachable!("the two paper models only (the full joint: tests/full_joint.rs)"),
            _ => unreachable!("the two paper models only"),
        };
        for schedule in [Schedule::Combined, Schedule::Newton] {
            let est = identify(
                &p,
                &start,
                &Options {
                    schedule,
                    ..Default::default()
                },
            )
            .unwrap();
            assert!(est.converged, "{} {schedule:?}", m.name);
            // relative to each spring (uncoupled) or to the matrix's largest entry (coupled)
            let big = truth[0].iter().fold(0.0f64, |a, v| a.max(v.abs()));
            for (v, t) in est.values.iter().zip(&truth[0]) {
                let scale = if m.joints[0].model == JointModelKind::Coupled {
                    big
                } else {
                    t.abs()
                };
                assert!((v - t).abs() <= 1e-8 * scale, "{} {schedule:?}: {v} vs {t}", m.name);
            }
        }
    }
}

/// Monte Carlo on the cube, 10 load cases, 5% noise at the joint: the reported standard
/// deviations and 95% intervals are honest. 300 replicates: the Monte Carlo standard error
/// of a coverage near 0.95 is 0.0126 per parameter; pooled over 9 parameters (correlated)
/// the tolerance [0.92, 0.98] is about 2.4 such errors; of an empirical std ratio about 4%
/// (tolerance 15%).
#[test]
fn monte_carlo_uncertainty_is_calibrated() {
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let truth = s.nominal_parameters();
    let sens = sensors(&s, "joint");
    let reps = 300;
    let mut est_all = vec![];
    let mut std_all = vec![];
    for seed in 0..reps {
        let sim = simulate(
            &s,
            &truth,
            &sens,
            &SimulateOptions {
                seed: 1000 + seed,
                cases: Some(10),
                ..Default::default()
            },
        )
        .unwrap();
        let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
        let e = identify(&p, &truth, &Options::default()).unwrap();
        assert!(e.converged);
        est_all.push(e.values.clone());
        std_all.push(e.std.clone());
    }
    let np = 9;
    let mut covered = 0;
    for q in 0..np {
        let mean: f64 = est_all.iter().map(|e| e[q]).sum::<f64>() / reps as f64;
        let emp = (est_all.iter().map(|e| (e[q] - mean).powi(2)).sum::<f64>() / (reps - 1) as f64).sqrt();
        let rep: f64 = std_all.iter().map(|s| s[q]).sum::<f64>() / reps as f64;
        // mean within 4 Monte Carlo standard errors of the truth
        assert!(
            (mean - 1e4).abs() < 4.0 * emp / (reps as f64).sqrt(),
            "param {q}: mean {mean}, emp std {emp}"
        );
        assert!(
            (emp / rep - 1.0).abs() < 0.15,
            "param {q}: empirical {emp} vs reported {rep}"
        );
        covered += est_all
            .iter()
            .zip(&std_all)
            .filter(|(e, s)| (e[q] - 1e4).abs() <= 1.959964 * s[q])
            .count();
    }
    let coverage = covered as f64 / (reps as usize * np) as f64;
    assert!((0.92..=0.98).contains(&coverage), "coverage {coverage}");
}

/// Force bias 0.9 (the paper's conclusion 2): the estimates converge to biased values
/// (springs too stiff: the data look like a stiffer structure) that twice the load cases
/// do not remove, while the reported standard deviations shrink; the misfit shows in chi2.
#[test]
fn force_bias_does_not_average_out() {
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let truth = s.nominal_parameters();
    let sens = sensors(&s, "joint");
    let mut rows = vec![];
    for n in [10, 20] {
        let sim = simulate(
            &s,
            &truth,
            &sens,
            &SimulateOptions {
                seed: 5,
                cases: Some(n),
                bias: 0.9,
                ..Default::default()
            },
        )
        .unwrap();
        let p = Problem::new(&s, &sim.readings, Some(sim.V_m)).unwrap();
        let e = identify(&p, &truth, &Options::default()).unwrap();
        let mean_err = e.values.iter().map(|v| (v - 1e4) / 1e4).sum::<f64>() / 9.0;
        let mean_std = e.std.iter().sum::<f64>() / 9.0 / 1e4;
        rows.push((mean_err, mean_std, e.chi2 / e.dof as f64));
    }
    for (err, std, red) in &rows {
        assert!(*err > 0.05 && *err > *std, "mean error {err}, mean std {std}");
        assert!(*red > 2.0, "reduced chi2 {red} should reveal the model error");
    }
    assert!(rows[1].0 > 0.5 * rows[0].0, "bias shrank: {rows:?}");
    assert!(rows[1].1 < 0.95 * rows[0].1, "std did not shrink: {rows:?}");
}

#[test]
fn bad_measurement_input() {
    let (s, truth, sim) = cube_joint_data(2);
    let mut r = sim.readings.clone();
    r[0].label.node = 77;
    assert!(Problem::new(&s, &r, None)
        .unwrap_err()
        .to_string()
        .contains("unknown node id 77"));
    let mut r = sim.readings.clone();
    r[3].case = "nope".into();
    assert!(matches!(
        Problem::new(&s, &r, None),
        Err(Error::Identify(IdentifyError::UnknownCase { index: 3, .. }))
    ));
    let mut r = sim.readings.clone();
    r[1].sigma = None;
    assert!(matches!(
        Problem::new(&s, &r, None),
        Err(Error::Identify(IdentifyError::MissingSigma { index: 1, .. }))
    ));
    let n = sim.readings.len();
    let mut V = Mat::<f64>::identity(n, n);
    V[(2, 2)] = -1.0;
    assert!(matches!(
        Problem::new(&s, &sim.readings, Some(V)),
        Err(Error::Identify(IdentifyError::CovarianceNotPositiveDefinite { .. }))
    ));
    // fewer readings than parameters
    let few: Vec<_> = sim.readings[..8].to_vec();
    let p = Problem::new(&s, &few, None).unwrap();
    assert!(matches!(
        identify(&p, &truth, &Options::default()),
        Err(Error::Identify(IdentifyError::TooFewReadings {
            readings: 8,
            parameters: 9,
            remedy,
        })) if remedy.contains("prior")
    ));
    // a model without joints has nothing to identify
    let mut nj = examples::cube::cube();
    nj.joints.clear();
    nj.sensors.clear();
    for lc in &mut nj.load_cases {
        lc.loads.retain(|l| l.branch.is_none()); // branch-end moments need the joint
    }
    let snj = Structure::build(&nj).unwrap();
    let rows: Vec<_> = sim
        .readings
        .iter()
        .filter(|r| r.label.branch.is_none())
        .cloned()
        .collect();
    let pnj = Problem::new(&snj, &rows, None).unwrap();
    assert!(matches!(
        identify(&pnj, &[], &Options::default()),
        Err(Error::Identify(IdentifyError::NoParameters))
    ));
    let mut dup = sim.readings.clone();
    dup.push(dup[0].clone());
    assert!(matches!(
        Problem::new(&s, &dup, None),
        Err(Error::Identify(IdentifyError::DuplicateReading { .. }))
    ));
}

#[test]
fn unmeasured_joint_dof_falls_back_to_the_driver_and_says_so() {
    let (s, truth, sim) = cube_joint_data(10);
    let keep: Vec<usize> = (0..sim.readings.len())
        .filter(|&i| !(sim.readings[i].label.branch == Some(11) && sim.readings[i].label.dof == flexjoint::Dof::Rz))
        .collect();
    let r: Vec<_> = keep.iter().map(|&i| sim.readings[i].clone()).collect();
    let p = Problem::new(&s, &r, None).unwrap();
    let e = identify(&p, &truth, &Options::default()).unwrap();
    assert!(e.converged);
    assert!(e.notes.iter().any(|n| n.contains("not measured")), "{:?}", e.notes);
    assert!(e.history.iter().all(|h| h.method == "trust-region"));
}

#[test]
fn unidentifiable_design_names_the_parameters() {
    // One load case: per rotation component the three branch equations sum to zero (joint
    // moment equilibrium), so 12 readings carry at most 6 independent equations for 9 springs.
    let (s, truth, sim) = cube_joint_data(1);
    let p = Problem::new(&s, &sim.readings, Some(sim.V_m)).unwrap();
    match identify(&p, &truth, &Options::default()) {
        Err(Error::Identify(IdentifyError::NotIdentifiable { combination, .. })) => {
            assert!(combination.contains("J7.k"), "{combination}")
        }
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("one load case cannot determine 9 springs"),
    }
}

#[test]
fn deterministic_square_solve_recovers_exact_data() {
    let (s, _, sim) = cube_joint_data(3);
    let exact: Vec<_> = sim
        .readings
        .iter()
        .zip(&sim.exact)
        .map(|(r, e)| flexjoint::io::Reading { value: *e, ..r.clone() })
        .collect();
    let p = Problem::new(&s, &exact, Some(sim.V_m.clone())).unwrap();
    let start = vec![vec![1.2e4; 9]];
    let d = flexjoint::identify::deterministic(&p, &start, &Options::default()).unwrap();
    assert_eq!(d.selected.len(), 9);
    assert!(d.converged);
    for v in &d.values {
        assert!((v - 1e4).abs() < 1e-7 * 1e4, "{v}");
    }
}

#[test]
fn two_joints_are_identified_together() {
    // The cube with a second 3-branch joint at node 2 (elements 1-2, 2-3, 2-6) with other springs.
    let mut m = examples::cube::cube();
    m.joints.push(flexjoint::frame::model::JointSpec {
        id: "J2".into(),
        node: 2,
        branches: vec![1, 2, 10],
        model: JointModelKind::Uncoupled,
        parameters: vec![2.0e4, 1.5e4, 3.0e4, 2.5e4, 1.2e4, 2.2e4, 1.8e4, 2.8e4, 1.6e4],
        rigid: vec![],
        offsets: vec![],
        kt: vec![],
        zone: vec![],
        known: false,
    });
    m.sensors.clear();
    let s = Structure::build(&m).unwrap();
    let mut sens = vec![];
    for (node, branches) in [(7u64, [6u64, 7, 11]), (2, [1, 2, 10])] {
        for d in &flexjoint::Dof::ALL[..3] {
            sens.push(flexjoint::DofLabel {
                node,
                branch: None,
                dof: *d,
            });
        }
        for b in branches {
            for d in &flexjoint::Dof::ALL[3..] {
                sens.push(flexjoint::DofLabel {
                    node,
                    branch: Some(b),
                    dof: *d,
                });
            }
        }
    }
    let truth = s.nominal_parameters();
    let opts = SimulateOptions {
        relative: 0.0,
        absolute: Some(1e-9),
        cases: Some(20),
        reference: false,
        ..Default::default()
    };
    let mut sim = simulate(&s, &truth, &sens, &opts).unwrap();
    for (r, e) in sim.readings.iter_mut().zip(&sim.exact) {
        r.value = *e;
    }
    let p = Problem::new(&s, &sim.readings, None).unwrap();
    assert_eq!(p.n_params(), 18);
    assert_eq!(p.names[9], "J2.kx12");
    let start: Vec<Vec<f64>> = truth.iter().map(|k| k.iter().map(|v| 1.5 * v).collect()).collect();
    let est = identify(&p, &start, &Options::default()).unwrap();
    assert!(est.converged);
    for (v, t) in est.values.iter().zip(truth.concat()) {
        assert!((v - t).abs() <= 1e-8 * t, "{v} vs {t}");
    }
}

#[test]
fn tied_sensors_are_measured_once() {
    let mut m = examples::cube::cube();
    m.joints[0].rigid = vec!["kx12".into()];
    m.joints[0].parameters = vec![1e4; 8];
    let s = Structure::build(&m).unwrap();
    let sens = sensors(&s, "away");
    let sim = simulate(
        &s,
        &s.nominal_parameters(),
        &sens,
        &SimulateOptions {
            cases: Some(10),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(sim.readings.len(), 10 * (sens.len() - 1));
    let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
    // With branches 1 and 2 tied in x, kx23 and kx31 act in parallel between branch 3 and
    // the tied pair: only their sum is determined, and the check says exactly that.
    match identify(&p, &s.nominal_parameters(), &Options::default()) {
        Err(Error::Identify(IdentifyError::NotIdentifiable { combination, .. })) => {
            assert!(
                combination.contains("J7.kx23") && combination.contains("J7.kx31"),
                "{combination}"
            )
        }
        other => panic!("expected NotIdentifiable, got {other:?}"),
    }
}

#[test]
fn a_spring_at_its_bound_is_flagged() {
    use flexjoint::identify::covariance::{at_bound, AT_BOUND};
    let (s, truth, sim) = cube_joint_data(10);
    let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
    let mut k = p.flatten(&truth);
    assert!(at_bound(&p, &k).is_empty());
    k[4] = 0.5 * AT_BOUND * 1e4;
    assert_eq!(at_bound(&p, &k), vec![4]);
    k[4] = 2.0 * AT_BOUND * 1e4;
    assert!(at_bound(&p, &k).is_empty());
}
