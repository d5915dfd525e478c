//! The rigid-zone joint model (issue 14): the zone written as offsets along the member axes,
//! its analytic sensitivities against central differences, and the joint estimate of springs
//! and zone lengths from exact and from noisy readings.
#![allow(non_snake_case)]

use flexjoint::analysis::solve;
use flexjoint::examples;
use flexjoint::frame::Structure;
use flexjoint::identify::zone::{dU_dzone, identify_zone};
use flexjoint::identify::Options;
use flexjoint::simulate::{simulate, SimulateOptions};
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
