//! The trust-region driver through the Rust API (`identify::fit`, docs/estimator.md): options
//! validated in the core, a certified stop on the paper's layout, the prior's closed-form
//! limits, and a design that cannot see a spring diagnosed instead of refused.

use flexjoint::examples;
use flexjoint::identify::fit::{Prior, StopReason};
use flexjoint::identify::{identify, IdentifyError, Options, Problem, Schedule};
use flexjoint::simulate::{simulate, SimulateOptions};
use flexjoint::{Error, Structure};

fn cube_readings(cases: usize, seed: u64) -> (Structure, flexjoint::simulate::Simulated) {
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let opts = SimulateOptions {
        cases: Some(cases),
        seed,
        ..Default::default()
    };
    let sim = simulate(&s, &s.nominal_parameters(), &s.sensor_set("joint").unwrap(), &opts).unwrap();
    (s, sim)
}

#[test]
fn bad_options_are_named_errors_in_the_core() {
    let (s, sim) = cube_readings(10, 0);
    let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
    let start = s.nominal_parameters();
    // The options with a prior of factor 2 and one own factor `f` for `key`.
    let own = |key: &str, f: f64| Options {
        prior: Some(Prior {
            factor: 2.0,
            factors: vec![(key.to_string(), f)],
        }),
        ..Default::default()
    };
    let cases: [(Options, &str); 8] = [
        (
            Options {
                step_tol: f64::NAN,
                ..Default::default()
            },
            "step_tol",
        ),
        (
            Options {
                gradient_tol: -1.0,
                ..Default::default()
            },
            "gradient_tol",
        ),
        (
            Options {
                decrease_tol: f64::INFINITY,
                ..Default::default()
            },
            "decrease_tol",
        ),
        (
            Options {
                prior: Some(Prior::new(0.5)),
                ..Default::default()
            },
            "prior factor",
        ),
        (
            Options {
                prior: Some(Prior::new(2.0)),
                damped: false,
                ..Default::default()
            },
            "prior",
        ),
        // an own factor out of range, and keys that name no joint or spring of the cube (J7)
        (own("J7.kx12", 1.0), "prior factor"),
        (own("J1", 3.0), "prior factors"),
        (own("J7.kq12", 3.0), "prior factors"),
    ];
    for (opts, name) in cases {
        match identify(&p, &start, &opts) {
            Err(Error::Identify(IdentifyError::InvalidOption { option, .. })) => assert_eq!(option, name),
            other => panic!("{name}: expected InvalidOption, got {other:?}"),
        }
    }
}

#[test]
fn the_paper_layout_stops_certified_over_seeds() {
    for seed in 0..4 {
        let (s, sim) = cube_readings(10, seed);
        let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
        let e = identify(&p, &s.nominal_parameters(), &Options::default()).unwrap();
        assert!(e.converged, "seed {seed}: {:?}", e.notes);
        assert_eq!(e.stop, Some(StopReason::FirstOrder));
        assert!(e.optimality.unwrap() <= 1e-6);
        // Every spring determined on this layout: nothing held, nothing withheld, dof = n − p.
        assert!(e.at_bound.is_empty() && e.not_determined.is_empty());
        assert_eq!(e.dof, p.n_readings() - p.n_params());
        // The paper's iterations (damped Gauss-Newton) reach the same minimum to 1e-8.
        let paper = identify(
            &p,
            &s.nominal_parameters(),
            &Options {
                schedule: Schedule::Combined,
                damped: false,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(
            (paper.chi2 - e.chi2).abs() <= 1e-8 * e.chi2,
            "{} vs {}",
            paper.chi2,
            e.chi2
        );
        assert!(paper.stop.is_none());
    }
}

#[test]
fn a_tight_prior_returns_the_nominal_springs_with_the_prior_std() {
    // Closed-form limit: as ln F -> 0 the prior rows dominate, so the MAP estimate tends to the
    // nominal springs and the posterior std of ln k to ln F (to first order in the data's
    // information over the prior's, here below 1e-6 of it).
    let (s, sim) = cube_readings(10, 1);
    let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
    let factor = 1.0 + 1e-7;
    let e = identify(
        &p,
        &s.nominal_parameters(),
        &Options {
            prior: Some(Prior::new(factor)),
            ..Default::default()
        },
    )
    .unwrap();
    let nominal = p.flatten(&s.nominal_parameters());
    for (j, (&v, &k)) in e.values.iter().zip(&nominal).enumerate() {
        let sd = e.std[j] / v;
        assert!(((v - k) / k).abs() < 1e-6, "{j}: {v} vs {k}");
        assert!((sd / factor.ln() - 1.0).abs() < 1e-2, "{j}: {sd} vs {}", factor.ln());
    }
}

#[test]
fn a_springs_own_tight_prior_holds_it_alone_and_a_joints_factor_is_its_springs() {
    // One spring's own factor 1 + 1e-7 (the limit above, for it alone), the others' 1e3 (a prior
    // the readings outweigh): that spring ends at its nominal value with posterior std ln F_own,
    // the others where the readings put them, with their own std far above ln F_own. And a
    // factor given by the joint's id is the same prior as the default factor on its springs.
    let (s, sim) = cube_readings(10, 1);
    let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
    let tight = 1.0 + 1e-7;
    let with = |prior: Prior| {
        identify(
            &p,
            &s.nominal_parameters(),
            &Options {
                prior: Some(prior),
                ..Default::default()
            },
        )
        .unwrap()
    };
    let e = with(Prior {
        factor: 1e3,
        factors: vec![("J7.kx12".into(), tight)],
    });
    let nominal = p.flatten(&s.nominal_parameters());
    let j = p.names.iter().position(|n| n == "J7.kx12").unwrap();
    assert!(
        ((e.values[j] - nominal[j]) / nominal[j]).abs() < 1e-6,
        "{} vs {}",
        e.values[j],
        nominal[j]
    );
    assert!((e.std[j] / e.values[j] / tight.ln() - 1.0).abs() < 1e-2);
    for i in (0..nominal.len()).filter(|&i| i != j) {
        assert!(
            e.std[i] / e.values[i] > 1e3 * tight.ln(),
            "{}: {}",
            p.names[i],
            e.std[i]
        );
    }
    assert!(
        e.notes.iter().any(|n| n.contains("own factors: J7.kx12 1.0000001")),
        "{:?}",
        e.notes
    );
    let by_joint = with(Prior {
        factor: 5.0,
        factors: vec![("J7".into(), 2.0)],
    });
    let uniform = with(Prior::new(2.0));
    assert_eq!(by_joint.values, uniform.values);
    assert_eq!(by_joint.std, uniform.std);
    // the same run, restarts included: their step is the widest prior a spring has, not the
    // default factor no spring keeps
    assert_eq!(
        (by_joint.iterations, by_joint.restarts),
        (uniform.iterations, uniform.restarts)
    );
}

#[test]
fn a_design_blind_to_some_springs_is_refused_by_identify_and_fitted_by_the_diagnosis_baseline() {
    // One load case on the cube: 12 readings cannot determine nine springs (rank 6).
    let (s, sim) = cube_readings(1, 2);
    let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
    assert!(matches!(
        identify(&p, &s.nominal_parameters(), &Options::default()),
        Err(Error::Identify(IdentifyError::NotIdentifiable { .. }))
    ));
    let e = identify(
        &p,
        &s.nominal_parameters(),
        &Options {
            refuse_undetermined: false,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!e.not_determined.is_empty());
    for &j in &e.not_determined {
        assert!(e.std[j].is_nan(), "a withheld std is not a number, never a made-up one");
    }
    // χ²'s degrees of freedom counted on the rank (below the nine parameters).
    assert!(e.dof > p.n_readings() - p.n_params() && e.dof < p.n_readings());
    assert!(e.notes.iter().any(|n| n.contains("not determined by this test")));
}

/// A reading's sigma and value are checked in the core: a Rust caller gets the named error the
/// CSV reader would give, not a silently squared negative sigma or a NaN χ².
#[test]
fn bad_sigma_and_non_finite_readings_are_named_errors_in_the_core() {
    let s = Structure::build(&examples::cube::cube()).expect("cube");
    let sensors = s.sensor_set("joint").expect("set");
    let sim = simulate(&s, &s.nominal_parameters(), &sensors, &SimulateOptions::default()).expect("simulates");
    for bad in [-1.0, 0.0, f64::NAN, f64::INFINITY] {
        let mut readings = sim.readings.clone();
        readings[3].sigma = Some(bad);
        let e = Problem::new(&s, &readings, None).unwrap_err();
        assert!(
            matches!(e, Error::Identify(IdentifyError::BadSigma { index: 3, .. })),
            "sigma {bad}: {e}"
        );
    }
    let mut readings = sim.readings.clone();
    readings[5].value = f64::NAN;
    let e = Problem::new(&s, &readings, Some(sim.V_m.clone())).unwrap_err();
    assert!(
        matches!(e, Error::Identify(IdentifyError::NonFiniteReading { index: 5, .. })),
        "{e}"
    );
}

/// The driver's progress (`Options::progress`): its first run, then one unit per restart point,
/// counted as the estimate counts its restarts, and the same estimate as without it.
#[test]
fn the_progress_reports_the_first_run_and_each_restart() {
    use std::sync::{Arc, Mutex};
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let mut truth = s.nominal_parameters();
    truth[0][0] *= 1e4; // a spring far from its start: the fit runs it far, and restarts
    let opts = SimulateOptions {
        relative: 0.3,
        seed: 1,
        ..Default::default()
    };
    let sim = simulate(&s, &truth, &s.sensor_set("joint").unwrap(), &opts).unwrap();
    let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
    let seen = Arc::new(Mutex::new(vec![]));
    let s2 = seen.clone();
    let progress = flexjoint::progress::Progress::new(move |st, d, t| s2.lock().unwrap().push((st.to_string(), d, t)));
    let with = identify(
        &p,
        &s.nominal_parameters(),
        &Options {
            progress,
            ..Default::default()
        },
    )
    .unwrap();
    let plain = identify(&p, &s.nominal_parameters(), &Options::default()).unwrap();
    assert_eq!((with.values.clone(), with.chi2), (plain.values, plain.chi2));
    let seen = seen.lock().unwrap().clone();
    let driver = ("trust-region driver".to_string(), 0, 1);
    assert_eq!(seen[..2], [driver.clone(), (driver.0, 1, 1)]);
    let restarts = &seen[2..];
    let n = restarts[0].2;
    assert!(with.restarts > 0 && with.restarts <= n && n <= Options::default().restarts);
    assert_eq!(
        restarts.iter().map(|x| (x.0.as_str(), x.1, x.2)).collect::<Vec<_>>(),
        (0..=n).map(|d| ("restarts", d, n)).collect::<Vec<_>>()
    );
}
