//! The diagnosis through the Rust API: a weakened member is found, located and fixed;
//! a data set without a hidden effect is not flagged.

use flexjoint::diagnose::{diagnose, DiagnoseOptions};
use flexjoint::examples;
use flexjoint::simulate::{simulate, SimulateOptions};
use flexjoint::Structure;

fn run(truth: &flexjoint::Model, seed: u64) -> flexjoint::diagnose::Report {
    let nominal = Structure::build(&examples::cube::cube()).unwrap();
    let st = Structure::build(truth).unwrap();
    let sens = nominal.sensor_set("away").unwrap();
    let sim = simulate(
        &st,
        &st.nominal_parameters(),
        &sens,
        &SimulateOptions {
            seed,
            cases: Some(20),
            ..Default::default()
        },
    )
    .unwrap();
    let opts = DiagnoseOptions {
        draws: 500,
        loo: false,
        ..Default::default()
    };
    diagnose(&nominal, &sim.readings, Some(sim.V_m), None, vec![], &opts).unwrap()
}

#[test]
fn weakened_member_is_found_located_and_fixed() {
    let mut truth = examples::cube::cube();
    let mut sec = truth.sections[0].clone();
    sec.id = "weak".into();
    sec.E *= 0.75;
    sec.G *= 0.75;
    truth.sections.push(sec);
    truth.elements[4].section = "weak".into(); // element 5 (5-6)
    let rep = run(&truth, 3);
    assert!(rep.gap_detected);
    assert_eq!(rep.verdict.effect, "member_stiffness_error");
    assert_eq!(rep.verdict.location.as_deref(), Some("element 5"));
    // The first-order model h + (dh/dd) d matches a 25% softer member best near
    // d = 1 - 1/0.75 = -1/3 for the bending factors (EA is barely observable here).
    let step = &rep.shrinkage.steps[0];
    for &d in &step.fitted_size[2..4] {
        assert!((d + 1.0 / 3.0).abs() < 0.1, "{:?}", step.fitted_size);
    }
    assert!(rep.shrinkage.chi2_final < 1.2 * rep.shrinkage.dof_final as f64);
    assert!(rep.shrinkage.share_of_excess_explained > 0.9);
}

#[test]
fn no_hidden_effect_is_not_flagged() {
    let rep = run(&examples::cube::cube(), 8);
    assert!(
        !rep.gap_detected,
        "chi2 {} on {}, screening p {}",
        rep.chi2, rep.dof, rep.screening_p_value
    );
    assert_eq!(rep.verdict.effect, "none");
    assert!(rep.shrinkage.steps.is_empty());
}
