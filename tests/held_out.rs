//! Leave-one-load-case-out prediction (the diagnosis' held-out check): for a correct model,
//! the held-out residuals measured against their predictive covariance (noise plus the
//! uncertainty of the parameters fitted without the case) have mean square 1, whatever the
//! design's leverage; measured against the noise alone they are larger. Checked on data
//! simulated from the model itself, over several seeds.

mod common;

use flexjoint::diagnose::refit::{held_out, refit, JointStarts, RefitOptions};
use flexjoint::examples;
use flexjoint::Structure;

#[test]
fn held_out_error_of_a_correct_model_is_at_the_noise_level() {
    let model = examples::cube::cube();
    let s = Structure::build(&model).unwrap();
    let sens = s.sensor_set("away").unwrap();
    let opts = RefitOptions::default();
    let (mut sum, mut count) = (0.0, 0usize);
    for seed in 1..=6u64 {
        let sim = common::readings(&s, &sens, seed, Some(12));
        let fit = refit(
            &model,
            &[],
            &[],
            JointStarts::default(),
            &sim.readings,
            Some(&sim.V_m),
            &opts,
        )
        .unwrap();
        let h = held_out(&model, &[], &fit, &sim.readings, Some(&sim.V_m), &opts);
        assert_eq!(h.folds_skipped, 0, "seed {seed}: {:?}", h.folds);
        let (pred, noise) = (h.predictive.unwrap(), h.normalized.unwrap());
        // S_c = I + G P Gᵀ ⪰ I: the predictive statistic never exceeds the noise-only one.
        assert!(
            pred <= noise + 1e-12,
            "seed {seed}: predictive {pred} > noise-only {noise}"
        );
        for f in &h.folds {
            assert!(f.predictive_rms.unwrap() <= f.rms.unwrap() + 1e-12);
        }
        let n = sim.readings.len();
        sum += pred * pred * n as f64;
        count += n;
    }
    // Σ r_cᵀ S_c⁻¹ r_c over all folds and seeds has mean `count` under the model; with
    // 6 x 12 x 30 readings its relative std is about √(2 / count) ≈ 0.03 (folds of one data
    // set are correlated, so allow 5 of those).
    let mean_square = sum / count as f64;
    let tol = 5.0 * (2.0 / count as f64).sqrt();
    eprintln!("held-out predictive mean square {mean_square:.4} over {count} readings");
    assert!(
        (mean_square - 1.0).abs() < tol,
        "held-out predictive mean square {mean_square} (tolerance {tol})"
    );
}

/// A fold that cannot be solved (left without enough readings to identify the joint) is
/// skipped with its reason, counted, and the held-out error comes from the other folds only.
#[test]
fn a_fold_that_cannot_be_solved_is_counted_and_named() {
    let model = examples::cube::cube();
    let s = Structure::build(&model).unwrap();
    let sens = s.sensor_set("away").unwrap();
    let sim = common::readings(&s, &sens, 3, Some(3));
    // Keep every reading of the first case and two of each other: the fold without the first
    // case has 4 readings for 9 joint parameters. (A fold whose design is merely singular is
    // no longer skipped: the refit's baseline fits what it determines, issue 22.)
    let cases: Vec<String> = {
        let mut c: Vec<String> = sim.readings.iter().map(|r| r.case.clone()).collect();
        c.dedup();
        c
    };
    let keep: Vec<usize> = (0..sim.readings.len())
        .filter(|&i| {
            let c = &sim.readings[i].case;
            *c == cases[0] || sim.readings[..i].iter().filter(|r| r.case == *c).count() < 2
        })
        .collect();
    let rd: Vec<_> = keep.iter().map(|&i| sim.readings[i].clone()).collect();
    let v_m = faer::Mat::<f64>::from_fn(keep.len(), keep.len(), |a, b| sim.V_m[(keep[a], keep[b])]);
    let opts = RefitOptions::default();
    let fit = refit(&model, &[], &[], JointStarts::default(), &rd, Some(&v_m), &opts).unwrap();
    let h = held_out(&model, &[], &fit, &rd, Some(&v_m), &opts);
    assert_eq!(h.folds.len(), 3);
    assert_eq!(h.folds_used + h.folds_skipped, 3);
    assert!(h.folds_skipped >= 1, "{:?}", h.folds);
    for f in h.folds.iter().filter(|f| !f.used) {
        assert!(f.reason.as_deref().is_some_and(|r| !r.is_empty()), "{f:?}");
        assert!(f.rms.is_none() && f.predictive_rms.is_none());
    }
    let used: Vec<f64> = h.folds.iter().filter_map(|f| f.rms).collect();
    assert_eq!(used.len(), h.folds_used);
    assert!(h.normalized.unwrap().is_finite());
}
