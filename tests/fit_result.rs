//! The estimators' one result (`identify::Fit`, issue 22 item 1): both estimators give it, it
//! survives its JSON form exactly, a withheld std is withheld one way (None, null), a result
//! whose parts disagree is a named error, and RESULT.json is built from it by the core.
#![allow(non_snake_case)]

use flexjoint::examples;
use flexjoint::frame::Structure;
use flexjoint::identify::zone::identify_zone;
use flexjoint::identify::{identify, Estimator, Fit, IdentifyError, Options, Problem};
use flexjoint::simulate::{joint_load_cases, simulate, Layout, SimulateOptions};
use flexjoint::{Error, Model};

/// The cube's noisy readings at the joint (the paper's layout), seed `seed`.
fn readings(m: &Model, seed: u64) -> (Vec<flexjoint::io::Reading>, faer::Mat<f64>) {
    let s = Structure::build(m).unwrap();
    let opts = SimulateOptions {
        relative: 0.05,
        cases: Some(m.load_cases.len().min(10)),
        seed,
        ..Default::default()
    };
    let sim = simulate(&s, &s.nominal_parameters(), &s.sensor_set("joint").unwrap(), &opts).unwrap();
    (sim.readings, sim.V_m)
}

fn plain_fit(seed: u64) -> Fit {
    plain_fit_and_readings(seed).0
}

fn plain_fit_and_readings(seed: u64) -> (Fit, usize) {
    let cube = examples::cube::cube();
    let s = Structure::build(&cube).unwrap();
    let (r, V) = readings(&cube, seed);
    let p = Problem::new(&s, &r, Some(V)).unwrap();
    let est = identify(&p, &s.nominal_parameters(), &Options::default()).unwrap();
    (Fit::try_from(&est).unwrap(), r.len())
}

#[test]
fn the_plain_estimate_is_a_fit_that_survives_its_json_form_exactly() {
    for seed in [1, 2, 3] {
        let (fit, n) = plain_fit_and_readings(seed);
        assert_eq!(fit.estimator, Estimator::WeightedLeastSquares);
        assert_eq!(fit.names.len(), 9);
        assert!(fit.std.iter().all(Option::is_some), "{:?}", fit.std);
        assert_eq!(fit.residuals.len(), n);
        // chi2 is the residuals' sum of squares, whatever path built the Fit.
        let ss: f64 = fit.residuals.iter().map(|r| r * r).sum();
        assert!(
            (ss - fit.chi2).abs() <= 1e-9 * fit.chi2.max(1.0),
            "{ss} vs {}",
            fit.chi2
        );
        let text = serde_json::to_string(&fit).unwrap();
        let back = Fit::from_value(serde_json::from_str(&text).unwrap()).unwrap();
        assert_eq!(back, fit, "seed {seed}");
    }
}

#[test]
fn the_zone_estimate_is_the_same_fit_with_its_bound_parameters_withheld() {
    let mut cube = examples::cube::cube();
    cube.load_cases = joint_load_cases(&cube, "J7", Layout::Both, 6, 100.0, 10.0, 1).unwrap();
    cube.joints[0].zone = vec![0.02, 0.03, 0.015];
    let (r, V) = readings(&cube, 5);
    let est = identify_zone(&cube, &r, Some(V), &Options::default()).unwrap();
    let fit = Fit::try_from(&est).unwrap();
    assert_eq!(fit.estimator, Estimator::RigidZone);
    assert_eq!(fit.names.len(), 12);
    assert!(fit.stop_reason.is_some() && fit.optimality.is_some());
    let ss: f64 = fit.residuals.iter().map(|r| r * r).sum();
    assert!(
        (ss - fit.chi2).abs() <= 1e-9 * fit.chi2.max(1.0),
        "{ss} vs {}",
        fit.chi2
    );
    // Withheld exactly where at_bound says, in std and in the matrices' rows and columns.
    for (i, n) in fit.names.iter().enumerate() {
        let held = fit.at_bound.contains(n);
        assert_eq!(fit.std[i].is_none(), held, "{n}");
        assert_eq!(fit.covariance[i].iter().all(Option::is_none), held, "{n}");
    }
    let doc = fit.document(&cube).unwrap();
    let j = &doc.joints.0[0].1;
    assert_eq!(j.label, "rigid-zone");
    assert_eq!(j.parameters.0.iter().filter(|(p, _)| p.starts_with("zone")).count(), 3);
}

#[test]
fn a_parameter_listed_at_its_bound_is_withheld_in_the_document() {
    let fit = plain_fit(3);
    let mut v = serde_json::to_value(&fit).unwrap();
    let name = fit.names[1].clone();
    v["at_bound"] = serde_json::json!([name]);
    let back = Fit::from_value(v).unwrap();
    assert_eq!(back.std[1], None);
    assert!(back.covariance[1].iter().all(Option::is_none));
    assert!(back.covariance.iter().all(|row| row[1].is_none()));
    assert_eq!(back.std[0], fit.std[0]);
    let doc = back.document(&examples::cube::cube()).unwrap();
    let (pname, entry) = &doc.joints.0[0].1.parameters.0[1];
    assert_eq!(format!("J7.{pname}"), name);
    assert_eq!((entry.std, entry.at_bound), (None, Some(true)));
    let text = serde_json::to_string(&doc).unwrap();
    assert!(text.contains(&format!("\"{pname}\":{{\"value\":")), "{text}");
    assert!(!text.contains("NaN"));
}

fn error_of(v: serde_json::Value) -> IdentifyError {
    match Fit::from_value(v) {
        Err(Error::Identify(e)) => e,
        other => panic!("expected an identify error, got {other:?}"),
    }
}

#[test]
fn a_result_whose_parts_disagree_is_a_named_error() {
    let fit = plain_fit(1);
    let base = serde_json::to_value(&fit).unwrap();

    let mut v = base.clone();
    v.as_object_mut().unwrap().remove("names");
    v.as_object_mut().unwrap().remove("chi2");
    assert_eq!(
        error_of(v),
        IdentifyError::ResultMissingKeys {
            keys: "names, chi2".into()
        }
    );

    let mut v = base.clone();
    v["values"].as_array_mut().unwrap().pop();
    assert!(matches!(
        error_of(v),
        IdentifyError::ResultShape {
            part: "the estimate",
            parameters: 9,
            names: 9,
            values: 8,
            std: 9
        }
    ));

    let mut v = base.clone();
    v["std"][4] = serde_json::Value::Null; // NaN in Python: withheld, but listed nowhere
    assert_eq!(
        error_of(v),
        IdentifyError::ResultStdWithheld {
            name: fit.names[4].clone()
        }
    );

    let mut v = base.clone();
    v["covariance"][2][3] = serde_json::Value::Null;
    assert!(matches!(
        error_of(v),
        IdentifyError::ResultEntryWithheld { row: 2, col: 3, .. }
    ));

    let mut v = base.clone();
    v["poorly_determined"] = serde_json::json!(["J9.ky12"]);
    assert!(matches!(
        error_of(v),
        IdentifyError::ResultUnknownName {
            list: "poorly_determined",
            ..
        }
    ));

    let mut v = base.clone();
    v["correlation"].as_array_mut().unwrap().pop();
    assert!(matches!(
        error_of(v),
        IdentifyError::ResultMatrixShape { rows: 8, n: 9, .. }
    ));

    assert!(matches!(
        error_of(serde_json::json!([1])),
        IdentifyError::ResultNotObject { found: "a list" }
    ));

    let mut v = base;
    v["dof"] = serde_json::json!("many");
    assert!(matches!(error_of(v), IdentifyError::ResultFormat { .. }));
}

#[test]
fn a_document_for_a_model_without_the_joint_names_the_parameter() {
    let fit = plain_fit(2);
    let mut other = examples::cube::cube();
    other.joints[0].id = "J1".into();
    let err = fit.document(&other).unwrap_err();
    assert!(
        matches!(&err, Error::Identify(IdentifyError::ResultUnknownParameter { name, joints, .. })
            if name == "J7.kx12" && joints == "J1"),
        "{err}"
    );
}

/// The compliance entries of a full joint's fit read back: one per parameter, and a covariance
/// entry withheld only where a compliance std is (the estimate's own rules, on its `compliance`).
#[test]
fn compliance_entries_whose_parts_disagree_are_a_named_error() {
    let mut m = examples::cube::cube();
    m.load_cases = joint_load_cases(&m, "J7", Layout::Away, 20, 100.0, 10.0, 5).unwrap();
    let labels: Vec<flexjoint::frame::model::DofLabel> = [2u64, 3, 4, 5, 6, 8]
        .into_iter()
        .flat_map(|node| {
            flexjoint::frame::model::Dof::ALL
                .into_iter()
                .map(move |dof| flexjoint::frame::model::DofLabel {
                    node,
                    branch: None,
                    dof,
                })
        })
        .collect();
    m.sensors = [("far".to_string(), labels)].into_iter().collect();
    let full = flexjoint::frame::region::with_full_joints(&m, None).unwrap();
    let s = Structure::build(&full).unwrap();
    let sim = simulate(
        &s,
        &s.nominal_parameters(),
        &s.sensor_set("far").unwrap(),
        // Exact readings (weighted at 5 %): from these away-only loads a noisy fit of the cube's
        // full joint is often refused at its estimate (docs/joint-models.md).
        &SimulateOptions {
            relative: 0.0,
            weight_relative: 0.05,
            ..Default::default()
        },
    )
    .unwrap();
    let p = Problem::new(&s, &sim.readings, None).unwrap();
    let fit = Fit::try_from(&identify(&p, &s.nominal_parameters(), &Options::default()).unwrap()).unwrap();
    let base = serde_json::to_value(&fit).unwrap();
    assert_eq!(Fit::from_value(base.clone()).unwrap(), fit);

    let mut v = base.clone();
    v["compliance"]["std"].as_array_mut().unwrap().pop();
    assert!(matches!(
        error_of(v),
        IdentifyError::ResultShape {
            part: "the compliance entries",
            parameters: 78,
            names: 78,
            values: 78,
            std: 77
        }
    ));
    let mut v = base.clone();
    v["compliance"]["covariance"][3].as_array_mut().unwrap().pop();
    assert!(matches!(
        error_of(v),
        IdentifyError::ResultMatrixShape {
            matrix: "the compliance covariance",
            rows: 78,
            cols: 77,
            n: 78
        }
    ));
    let mut v = base;
    v["compliance"]["covariance"][3][5] = serde_json::Value::Null;
    assert_eq!(
        error_of(v),
        IdentifyError::ResultEntryWithheld {
            matrix: "the compliance covariance",
            row: 3,
            col: 5
        }
    );
}
