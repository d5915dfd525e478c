//! Leave-one-load-case-out prediction (the diagnosis' held-out check): for a correct model,
//! the held-out residuals measured against their predictive covariance (noise plus the
//! uncertainty of the parameters fitted without the case) have mean square 1, whatever the
//! design's leverage; measured against the noise alone they are larger. Checked on data
//! simulated from the model itself, over several seeds.

use flexjoint::diagnose::refit::{held_out, refit, RefitOptions};
use flexjoint::examples;
use flexjoint::simulate::{simulate, SimulateOptions};
use flexjoint::Structure;

#[test]
fn held_out_error_of_a_correct_model_is_at_the_noise_level() {
    let model = examples::cube::cube();
    let s = Structure::build(&model).unwrap();
    let sens = s.sensor_set("away").unwrap();
    let opts = RefitOptions::default();
    let (mut sum, mut count) = (0.0, 0usize);
    for seed in 1..=6u64 {
        let sim = simulate(
            &s,
            &s.nominal_parameters(),
            &sens,
            &SimulateOptions {
                seed,
                cases: Some(12),
                ..Default::default()
            },
        )
        .unwrap();
        let fit = refit(&model, &[], &[], None, &sim.readings, Some(&sim.V_m), &opts).unwrap();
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
