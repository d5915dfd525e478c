//! The rigid-zone joint model (issue 14): the zone written as offsets along the member axes,
//! its analytic sensitivities against central differences, and the joint estimate of springs
//! and zone lengths from exact and from noisy readings.
#![allow(non_snake_case)]

use flexjoint::analysis::solve;
use flexjoint::examples;
use flexjoint::frame::Structure;
use flexjoint::identify::zone::{dU_dextra, dU_dzone, identify_zone, identify_zone_with, Extra, ZoneModel};
use flexjoint::identify::Options;
use flexjoint::simulate::{joint_load_cases, simulate, Layout, SimulateOptions};
use flexjoint::Model;

const ZONE: [f64; 3] = [0.02, 0.03, 0.015];

fn cube_with_zone(z: &[f64]) -> Model {
    let mut m = examples::cube::cube();
    m.joints[0].zone = z.to_vec();
    m
}

#[test]
fn a_zone_is_an_offset_along_each_member_axis() {
    // Branches of J7 at node 7 (0.2, 0.2, 0.2): element 6 to node 6 (0.2, 0, 0.2), 7 to node 8
    // (0, 0.2, 0.2), 11 to node 3 (0.2, 0.2, 0).
    let zoned = Structure::build(&cube_with_zone(&ZONE)).unwrap();
    let mut m = examples::cube::cube();
    m.joints[0].offsets = vec![[0.0, -ZONE[0], 0.0], [-ZONE[1], 0.0, 0.0], [0.0, 0.0, -ZONE[2]]];
    let offset = Structure::build(&m).unwrap();
    let (a, b) = (
        solve(&zoned, &zoned.nominal_parameters()).unwrap().U,
        solve(&offset, &offset.nominal_parameters()).unwrap().U,
    );
    let scale = a.norm_max();
    assert!((&a - &b).norm_max() <= 1e-12 * scale);
    let mut both = cube_with_zone(&ZONE);
    both.joints[0].offsets = m.joints[0].offsets.clone();
    assert!(Structure::build(&both)
        .unwrap_err()
        .to_string()
        .contains("both a rigid zone and offsets"));
    let too_long = cube_with_zone(&[0.19, 0.0, 0.0]);
    assert!(Structure::build(&too_long).unwrap_err().to_string().contains("zone"));
}

#[test]
fn zone_sensitivities_match_central_differences() {
    let s = Structure::build(&cube_with_zone(&ZONE)).unwrap();
    let p = s.nominal_parameters();
    let dU = dU_dzone(&s, &p).unwrap();
    assert_eq!(dU.len(), 3);
    for (q, d) in dU.iter().enumerate() {
        let h = 1e-6;
        let at = |dz: f64| {
            let mut z = ZONE.to_vec();
            z[q] += dz;
            let s = Structure::build(&cube_with_zone(&z)).unwrap();
            solve(&s, &p).unwrap().U
        };
        let fd = (at(h) - at(-h)) * (1.0 / (2.0 * h));
        let scale = fd.norm_max();
        assert!(scale > 0.0);
        assert!(
            (d - &fd).norm_max() <= 1e-6 * scale,
            "zone {q}: {} vs {}",
            (d - &fd).norm_max(),
            scale
        );
    }
}

fn readings(truth: &Model, relative: f64, seed: u64) -> flexjoint::simulate::Simulated {
    let s = Structure::build(truth).unwrap();
    let sens = s.sensor_set("away").unwrap();
    let opts = SimulateOptions {
        relative,
        seed,
        ..Default::default()
    };
    simulate(&s, &s.nominal_parameters(), &sens, &opts).unwrap()
}

#[test]
fn springs_and_zone_lengths_are_recovered_from_exact_readings() {
    let truth = cube_with_zone(&ZONE);
    let sim = readings(&truth, 0.0, 1);
    let mut start = cube_with_zone(&[0.01, 0.01, 0.01]);
    start.joints[0].parameters = vec![1.5e4; 9];
    let est = identify_zone(&start, &sim.readings, Some(sim.V_m.clone()), &Options::default()).unwrap();
    assert!(est.converged, "{:?}", est.notes);
    assert_eq!(est.names[9], "J7.zone6");
    for (i, v) in est.values.iter().enumerate() {
        let t = if i < 9 { 1e4 } else { ZONE[i - 9] };
        assert!((v / t - 1.0).abs() < 1e-5, "{}: {v} vs {t}", est.names[i]);
    }
    assert!(est.chi2 < 1e-8, "{}", est.chi2);
    assert_eq!(est.model.joints[0].zone.len(), 3);
}

/// The options of `identify` that the rigid-zone estimator does not take are refused by name,
/// in the core (the Python layer passes them on): a prior, and `refuse_undetermined` false; the
/// same readings fit with the default options.
#[test]
fn a_prior_and_reporting_an_undetermined_design_are_refused_by_name() {
    use flexjoint::identify::fit::Prior;
    use flexjoint::identify::IdentifyError;
    let truth = cube_with_zone(&ZONE);
    let sim = readings(&truth, 0.0, 1);
    let refused = |opts: Options, option: &str| match identify_zone(&truth, &sim.readings, Some(sim.V_m.clone()), &opts)
    {
        Err(flexjoint::Error::Identify(IdentifyError::InvalidOption { option: o, .. })) => assert_eq!(o, option),
        other => panic!("{option}: expected InvalidOption, got {other:?}"),
    };
    refused(
        Options {
            prior: Some(Prior::new(2.0)),
            ..Options::default()
        },
        "prior",
    );
    refused(
        Options {
            refuse_undetermined: false,
            ..Options::default()
        },
        "refuse_undetermined",
    );
    assert!(identify_zone(&truth, &sim.readings, Some(sim.V_m.clone()), &Options::default()).is_ok());
}

#[test]
fn noisy_estimates_are_within_their_std_over_seeds() {
    // Five noise draws at 5%: |estimate − truth| < 3 std for every zone length in every draw
    // (a 3-sigma band: the chance a calibrated std fails it somewhere in 15 tries is ~4%).
    let truth = cube_with_zone(&ZONE);
    let start = cube_with_zone(&[0.01, 0.01, 0.01]);
    for seed in 1..=5 {
        let sim = readings(&truth, 0.05, seed);
        let est = identify_zone(&start, &sim.readings, Some(sim.V_m.clone()), &Options::default()).unwrap();
        assert!(est.converged, "seed {seed}: {:?}", est.notes);
        let n = est.values.len();
        for (q, truth) in ZONE.iter().enumerate() {
            let (v, sd) = (est.values[n - 3 + q], est.std[n - 3 + q].expect("interior"));
            assert!((v - truth).abs() < 3.0 * sd, "seed {seed} zone {q}: {v} ± {sd}");
        }
        assert!(est.chi2 < 1.5 * est.dof as f64);
    }
}

/// Offsets off the member axes (per branch of J7: e = axial part + a sideways part) and
/// translational springs of the order of the members' axial stiffness: the extended model's truth.
const OFFSETS: [[f64; 3]; 3] = [[0.004, -0.02, 0.003], [-0.03, 0.005, -0.002], [0.002, -0.003, -0.015]];

fn kt_truth(m: &Model) -> Vec<[f64; 3]> {
    let sec = &m.sections[0];
    let ea = sec.E * sec.A / 0.2;
    vec![
        [2.0 * ea, 0.5 * ea, ea],
        [ea, 3.0 * ea, 0.7 * ea],
        [0.4 * ea, ea, 2.5 * ea],
    ]
}

/// The cube with 20 seeded load cases at and away from J7 (section VI's `both` layout).
fn cube_both() -> Model {
    let mut m = examples::cube::cube();
    m.load_cases = joint_load_cases(&m, "J7", Layout::Both, 20, 100.0, 10.0, 1).unwrap();
    m
}

fn cube_with_offsets_and_kt() -> Model {
    let mut m = examples::cube::cube();
    m.joints[0].offsets = OFFSETS.to_vec();
    m.joints[0].kt = kt_truth(&m);
    m
}

#[test]
fn offset_and_kt_sensitivities_match_central_differences() {
    let m = cube_with_offsets_and_kt();
    let s = Structure::build(&m).unwrap();
    let p = s.nominal_parameters();
    let zm = ZoneModel {
        offsets: true,
        kt: true,
    };
    let (extras, dU) = dU_dextra(&s, &p, &zm).unwrap();
    assert_eq!(extras.len(), 18);
    for (x, d) in extras.iter().zip(&dU) {
        // Central differences of the full solve in the parameter itself.
        let (branch, c, h, dir) = match *x {
            Extra::Offset { branch, c, dir, .. } => (branch, c, 1e-6, Some(dir)),
            Extra::Kt { branch, c, .. } => (branch, c, 1e-4 * m.joints[0].kt[branch][c], None),
            Extra::Zone { .. } => unreachable!("the model has offsets, not a zone"),
            _ => unreachable!("offsets and translational springs only"),
        };
        let at = |dv: f64| {
            let mut m = cube_with_offsets_and_kt();
            if let Some(dir) = dir {
                for (o, d) in m.joints[0].offsets[branch].iter_mut().zip(dir) {
                    *o += dv * d;
                }
            } else {
                m.joints[0].kt[branch][c] += dv;
            }
            solve(&Structure::build(&m).unwrap(), &p).unwrap().U
        };
        let fd = (at(h) - at(-h)) * (1.0 / (2.0 * h));
        let scale = fd.norm_max();
        assert!(scale > 0.0, "{}", x.name());
        assert!(
            (d - &fd).norm_max() <= 1e-5 * scale,
            "{}: {} vs {}",
            x.name(),
            (d - &fd).norm_max(),
            scale
        );
    }
}

#[test]
fn offsets_and_kt_are_recovered_from_exact_readings() {
    // From the rigid-zone start (zones of 0.01 m along the axes, springs 1.5x, kt = EA/L): the
    // full offset vectors, the translational and the rotational springs of the truth.
    let truth = cube_with_offsets_and_kt();
    let s = Structure::build(&truth).unwrap();
    let sens = s.sensor_set("away").unwrap();
    let cube = cube_both();
    let mut truth_b = cube.clone();
    truth_b.joints[0].offsets = OFFSETS.to_vec();
    truth_b.joints[0].kt = kt_truth(&truth_b);
    let sb = Structure::build(&truth_b).unwrap();
    let opts = SimulateOptions {
        relative: 0.0,
        seed: 1,
        ..Default::default()
    };
    let sim = simulate(&sb, &sb.nominal_parameters(), &sens, &opts).unwrap();
    let mut start = cube.clone();
    start.joints[0].zone = vec![0.01; 3];
    start.joints[0].parameters = vec![1.5e4; 9];
    let zm = ZoneModel {
        offsets: true,
        kt: true,
    };
    let est = identify_zone_with(&start, &sim.readings, Some(sim.V_m.clone()), &Options::default(), &zm).unwrap();
    assert!(est.converged, "{:?}", est.notes);
    assert_eq!(est.names[9], "J7.offset6u");
    assert_eq!(est.names[12], "J7.kt6x");
    let kt = kt_truth(&truth_b);
    for (i, v) in est.values.iter().enumerate() {
        let t = match i {
            0..9 => 1e4,
            _ if (i - 9) % 6 < 3 => continue, // the offsets in member axes: checked below, globally
            _ => kt[(i - 9) / 6][(i - 9) % 6 - 3],
        };
        assert!((v / t - 1.0).abs() <= 1e-5, "{}: {v} vs {t}", est.names[i]);
    }
    for (b, (got, want)) in est.model.joints[0].offsets.iter().zip(&OFFSETS).enumerate() {
        for c in 0..3 {
            assert!(
                (got[c] - want[c]).abs() <= 1e-7,
                "branch {b} offset {c}: {} vs {}",
                got[c],
                want[c]
            );
        }
    }
    assert!(est.chi2 < 1e-8, "{}", est.chi2);
    assert!(est.model.joints[0].zone.is_empty());
}

#[test]
fn a_zone_held_on_its_bound_converges_with_its_std_withheld() {
    // The truth's branch 6 has an offset pointing *into* the joint (a negative zone): the best
    // zone length of that branch is on its lower bound 0, where the χ² gradient points out of
    // the admissible interval. The projected fit holds it there and meets the first-order test
    // on the others; its std is withheld (no interior-point std), the others' are not.
    let mut truth = cube_both();
    truth.joints[0].offsets = vec![[0.0, 0.02, 0.0], [-ZONE[1], 0.0, 0.0], [0.0, 0.0, -ZONE[2]]];
    let s = Structure::build(&truth).unwrap();
    let sens = s.sensor_set("away").unwrap();
    for seed in 1..=3 {
        let opts = SimulateOptions {
            relative: 0.05,
            seed,
            ..Default::default()
        };
        let sim = simulate(&s, &s.nominal_parameters(), &sens, &opts).unwrap();
        let mut start = truth.clone();
        start.joints[0].offsets.clear();
        start.joints[0].zone = vec![0.01; 3];
        let est = identify_zone(&start, &sim.readings, Some(sim.V_m.clone()), &Options::default()).unwrap();
        assert!(est.converged, "seed {seed}: {:?}", est.notes);
        assert_eq!(est.values[9], 0.0, "seed {seed}");
        assert!(est.std[9].is_none());
        assert!(
            est.notes.iter().any(|n| n.contains("J7.zone6 at its bound")),
            "{:?}",
            est.notes
        );
        assert!(est.std[10].is_some() && est.std[11].is_some());
    }
}

/// The coupled joint with rigid zones (its matrix fitted in the compliance's Cholesky factor,
/// `identify::zone`): from exact readings and a start 50 % stiff with zones of 1 cm, the truth's
/// coupled matrix (the cube's nine springs of 1e4 as a coupled K_c, Eq. 3's conversion) and its
/// zone lengths are recovered, and the fit says it converged.
#[test]
fn a_coupled_matrix_and_its_zones_are_recovered_from_exact_readings() {
    use flexjoint::frame::model::JointModelKind;
    let coupled = |z: &[f64], factor: f64| {
        let mut m = cube_with_zone(z);
        let k: Vec<f64> = m.joints[0].parameters.iter().map(|v| v * factor).collect();
        let n = m.joints[0].branches.len();
        m.joints[0].parameters =
            flexjoint::joint::convert_parameters("J7", JointModelKind::Uncoupled, n, &k, JointModelKind::Coupled)
                .unwrap();
        m.joints[0].model = JointModelKind::Coupled;
        m
    };
    let truth = coupled(&ZONE, 1.0);
    let sim = readings(&truth, 0.0, 1);
    let est = identify_zone(
        &coupled(&[0.01; 3], 1.5),
        &sim.readings,
        Some(sim.V_m.clone()),
        &Options::default(),
    )
    .unwrap();
    assert!(est.converged, "{:?}", est.notes);
    let k_true = &truth.joints[0].parameters;
    let big = k_true.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (i, v) in est.values.iter().enumerate() {
        let (t, tol) = if i < k_true.len() {
            (k_true[i], 1e-5 * big)
        } else {
            (ZONE[i - k_true.len()], 1e-5 * ZONE[i - k_true.len()])
        };
        assert!((v - t).abs() <= tol, "{}: {v} vs {t}", est.names[i]);
    }
    assert!(est.chi2 < 1e-8, "{}", est.chi2);
}
