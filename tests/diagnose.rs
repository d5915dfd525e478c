//! The diagnosis through the Rust API: a weakened member is found, located and fixed by an
//! exact refit (over several seeds); the adapted model, refitted by `identify`, reproduces
//! the report's final χ² (three seeds); data sets without a hidden effect are flagged no more
//! often than the level allows (ten seeds).

mod common;

use flexjoint::diagnose::baseline::Baseline;
use flexjoint::diagnose::refit::RefitOptions;
use flexjoint::diagnose::report::VerdictStatus;
use flexjoint::diagnose::{diagnose, DiagnoseError, DiagnoseOptions};
use flexjoint::examples;
use flexjoint::{DofLabel, Error, Structure};

fn run(truth: &flexjoint::Model, seed: u64) -> flexjoint::diagnose::Report {
    let nominal = Structure::build(&examples::cube::cube()).unwrap();
    let st = Structure::build(truth).unwrap();
    let sens = nominal.sensor_set("away").unwrap();
    let sim = common::readings(&st, &sens, seed, Some(20));
    let opts = DiagnoseOptions {
        draws: 500,
        loo: false,
        ..Default::default()
    };
    diagnose(&nominal, &sim.readings, Some(sim.V_m), None, vec![], &opts).unwrap()
}

fn weakened_cube() -> flexjoint::Model {
    let mut truth = examples::cube::cube();
    let mut sec = truth.sections[0].clone();
    sec.id = "weak".into();
    sec.E *= 0.75;
    sec.G *= 0.75;
    truth.sections.push(sec);
    truth.elements[4].section = "weak".into(); // element 5 (5-6)
    truth
}

#[test]
fn weakened_member_is_found_located_and_fixed() {
    let truth = weakened_cube();
    for seed in [3, 4, 5] {
        let rep = run(&truth, seed);
        assert!(rep.gap_detected);
        assert_eq!(
            rep.verdict.effect, "member_stiffness_error",
            "seed {seed}: {:?}",
            rep.verdict
        );
        assert_eq!(rep.verdict.location.as_deref(), Some("element 5"));
        assert_eq!(rep.verdict.status, VerdictStatus::Identified);
        assert_eq!(rep.verdict.status.name(), "identified");
        // The exact refit on the model with the member's factors written in: E and G of the
        // member are 0.75 of nominal, so both bending factors come out near 0.75 (EA and GJ are
        // barely observable with these sensors).
        let step = &rep.shrinkage.steps[0];
        assert_eq!(step.method, "exact");
        let rec = rep.refits.iter().find(|r| r.chi2 == Some(step.chi2_after)).unwrap();
        assert!(step.converged, "seed {seed}: {:?} {:?}", rec.iterations, rec.notes);
        for f in &step.fitted[2..4] {
            assert!((f.value - 0.75).abs() < 0.08, "seed {seed}: {:?}", step.fitted);
        }
        assert!(rep.shrinkage.p_value_final >= 0.05 / 3.0, "seed {seed}");
        assert!(rep.shrinkage.share_of_excess_explained.unwrap() > 0.9);
    }
}

#[test]
fn adapted_model_reproduces_the_final_chi2() {
    use flexjoint::identify::{identify, Options, Problem};
    let truth = weakened_cube();
    let nominal = Structure::build(&examples::cube::cube()).unwrap();
    let st = Structure::build(&truth).unwrap();
    for seed in [3, 4, 5] {
        let sim = common::readings(&st, &nominal.sensor_set("away").unwrap(), seed, Some(20));
        let opts = DiagnoseOptions {
            draws: 300,
            loo: false,
            ..Default::default()
        };
        let rep = diagnose(&nominal, &sim.readings, Some(sim.V_m.clone()), None, vec![], &opts).unwrap();
        let adapted = rep.adapted_model.clone().expect("an effect was adopted");
        // Through the file format and back, then refitted from the adapted model's own joints.
        let text = flexjoint::io::model_to_json(&adapted);
        let back = flexjoint::io::model_from_json(&text, "adapted").unwrap();
        assert_eq!(
            back, adapted,
            "seed {seed}: the model file round-trips exactly (serde_json float_roundtrip)"
        );
        let s = Structure::build(&back).unwrap();
        let p = Problem::new(&s, &sim.readings, Some(sim.V_m)).unwrap();
        let est = identify(&p, &s.nominal_parameters(), &Options::default()).unwrap();
        let rel = (est.chi2 - rep.shrinkage.chi2_final).abs() / rep.shrinkage.chi2_final;
        assert!(
            rel < 1e-6,
            "seed {seed}: identify {} vs report {}",
            est.chi2,
            rep.shrinkage.chi2_final
        );
    }
}

#[test]
fn no_hidden_effect_is_rarely_flagged() {
    // Ten clean data sets (seeds 1..=10, not chosen), level alpha = 0.05: under a calibrated
    // test the alarms are Binomial(10, 0.05), P(X >= 3) = 0.012, so at most 2 are allowed.
    let mut alarms = vec![];
    for seed in 1..=10 {
        let rep = run(&examples::cube::cube(), seed);
        if rep.gap_detected {
            alarms.push((seed, rep.chi2, rep.dof, rep.screening_p_value));
        }
    }
    assert!(alarms.len() <= 2, "alarms (seed, chi2, dof, screening p): {alarms:?}");
}

#[test]
fn options_are_checked_in_the_core() {
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let sim = common::readings(&s, &s.sensor_set("joint").unwrap(), 0, Some(5));
    for (opts, what) in [
        (
            DiagnoseOptions {
                draws: 0,
                ..Default::default()
            },
            "draws = 0",
        ),
        (
            DiagnoseOptions {
                alpha: 1.5,
                ..Default::default()
            },
            "alpha = 1.5",
        ),
        (
            DiagnoseOptions {
                partial_share: f64::NAN,
                ..Default::default()
            },
            "partial_share = NaN",
        ),
    ] {
        let e = diagnose(&s, &sim.readings, Some(sim.V_m.clone()), None, vec![], &opts).unwrap_err();
        assert!(
            matches!(e, Error::Diagnose(DiagnoseError::InvalidOption { .. })),
            "{e:?}"
        );
        assert!(e.to_string().contains(what), "{e}");
    }
}

/// An option set by name is one of `TUNABLE` or a named error listing them; a value outside
/// its domain is `InvalidOption` naming the option and the value, from `set` and from the
/// checks of `validate` (the refit's options too).
#[test]
fn option_errors_name_the_option_and_the_value() {
    let mut o = DiagnoseOptions::default();
    let e = o.set("gremlins", 1.0).unwrap_err();
    assert!(
        matches!(&e, Error::Diagnose(DiagnoseError::UnknownOption { name }) if name == "gremlins"),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("'gremlins'") && msg.contains("max_refits") && msg.contains("separators"),
        "{msg}"
    );
    for (name, v, text) in [
        ("max_refits", 1.5, "max_refits = 1.5 must be a whole number >= 0"),
        (
            "refit_max_iterations",
            -1.0,
            "refit_max_iterations = -1 must be a whole number >= 0",
        ),
        (
            "family_statistic_max_columns",
            f64::NAN,
            "family_statistic_max_columns = NaN must be",
        ),
        ("separators", 2.0, "separators = 2 must be 0 or 1"),
    ] {
        let e = o.set(name, v).unwrap_err();
        assert!(
            matches!(&e, Error::Diagnose(DiagnoseError::InvalidOption { option, value, .. })
                if *option == name && *value == v.to_string()),
            "{e:?}"
        );
        assert!(e.to_string().contains(text), "{e}");
    }
    let refit = |r: RefitOptions| DiagnoseOptions {
        refit: r,
        ..Default::default()
    };
    for (opts, option, value) in [
        (
            DiagnoseOptions {
                draws: 50,
                ..Default::default()
            },
            "draws",
            "50",
        ),
        (
            DiagnoseOptions {
                cluster_alpha: Some(1.5),
                ..Default::default()
            },
            "cluster_alpha",
            "1.5",
        ),
        (
            DiagnoseOptions {
                one_sided_locations: 0,
                ..Default::default()
            },
            "one_sided_locations",
            "0",
        ),
        (
            refit(RefitOptions {
                max_iterations: 0,
                ..Default::default()
            }),
            "refit.max_iterations",
            "0",
        ),
        (
            refit(RefitOptions {
                fd_step: -1e-6,
                ..Default::default()
            }),
            "refit.fd_step",
            "-0.000001",
        ),
    ] {
        let e = opts.validate().unwrap_err();
        assert!(
            matches!(&e, Error::Diagnose(DiagnoseError::InvalidOption { option: o, value: v, .. })
                if *o == option && v == value),
            "{e:?}"
        );
        assert!(
            e.to_string().starts_with(&format!("{option} = {value} must be ")),
            "{e}"
        );
    }
    assert!(DiagnoseOptions::default().validate().is_ok());
}

/// A test design read at the baseline needs one σ per (channel, case) pair, and each pair's
/// channel among the DOFs the baseline reads: otherwise a named error saying which.
#[test]
fn a_design_read_at_the_baseline_names_a_missing_sigma_or_an_unread_channel() {
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let sim = common::readings(&s, &s.sensor_set("joint").unwrap(), 0, Some(5));
    let base = || Baseline::nominal(&s, &sim.readings).unwrap();
    let pairs = [(sim.readings[0].label, 0), (sim.readings[1].label, 1)];
    let e = base().read_at(&pairs, vec![1.0]).err().unwrap();
    assert!(
        matches!(e, Error::Diagnose(DiagnoseError::SigmaCount { sigmas: 1, pairs: 2 })),
        "{e:?}"
    );
    assert!(e.to_string().contains("1 sigmas for 2 (channel, case) pairs"), "{e}");
    assert!(base().read_at(&pairs, vec![1.0, 1.0]).is_ok());
    let read: Vec<DofLabel> = sim.readings.iter().map(|r| r.label).collect();
    let unread = (0..s.n_dofs())
        .map(|g| s.labels()[g])
        .zip(s.fixed())
        .find(|(l, &fixed)| !fixed && l.branch.is_none() && !read.contains(l))
        .map(|(l, _)| l)
        .expect("a free DOF the joint set does not read");
    let e = base().read_at(&[pairs[0], (unread, 0)], vec![1.0, 1.0]).err().unwrap();
    assert!(
        matches!(e, Error::Diagnose(DiagnoseError::UnreadChannel { index: 1, label }) if label == unread),
        "{e:?}"
    );
    assert!(e.to_string().contains(&format!("pair 1 ({unread})")), "{e}");
}

/// A refit that cannot converge in its iteration budget says so in its record and its step;
/// it is never reported as converged.
#[test]
fn a_refit_that_cannot_converge_is_reported() {
    let truth = weakened_cube();
    let nominal = Structure::build(&examples::cube::cube()).unwrap();
    let st = Structure::build(&truth).unwrap();
    let sens = nominal.sensor_set("away").unwrap();
    let sim = common::readings(&st, &sens, 3, Some(20));
    let mut opts = DiagnoseOptions {
        draws: 500,
        loo: false,
        ..Default::default()
    };
    opts.set("refit_max_iterations", 1.0).unwrap();
    let rep = diagnose(&nominal, &sim.readings, Some(sim.V_m), None, vec![], &opts).unwrap();
    assert!(rep.gap_detected);
    let stalled: Vec<_> = rep.refits.iter().filter(|r| r.converged == Some(false)).collect();
    assert!(!stalled.is_empty(), "{:?}", rep.refits);
    for r in &stalled {
        assert!(
            r.notes
                .iter()
                .any(|n| n.contains("effect parameters after") && n.contains("first-order optimality")),
            "{:?}",
            r.notes
        );
    }
    for step in &rep.shrinkage.steps {
        let rec = rep
            .refits
            .iter()
            .find(|r| r.effect == step.effect && r.location == step.location && r.chi2 == Some(step.chi2_after))
            .unwrap();
        assert_eq!(Some(step.converged), rec.converged);
    }
}

/// The rigid-zone baseline is the core's (Python's `baseline="rigid-zone"` calls it): the
/// zones and springs are fitted first and held, the report says so, and the readings' own
/// notes follow the baseline's; an unknown baseline is a named option error.
#[test]
fn the_rigid_zone_baseline_is_fitted_held_and_reported() {
    use flexjoint::diagnose::joint_baseline::JointBaseline;
    use flexjoint::joint::switch::{with_joint_model, Conversion, Target};
    let nominal = Structure::build(&examples::cube::cube()).unwrap();
    // The truth has rigid zones (20, 30, 15 mm) that the nominal model lacks.
    let zoned = Conversion {
        zone: Some(vec![Some(vec![0.02, 0.03, 0.015])]),
        ..Default::default()
    };
    let truth = Structure::build(&with_joint_model(nominal.model(), Target::RigidZone, &zoned).unwrap()).unwrap();
    let sim = common::readings(&truth, &nominal.sensor_set("away").unwrap(), 3, Some(20));
    let plain = flexjoint::identify::Problem::new(&nominal, &sim.readings, Some(sim.V_m.clone())).unwrap();
    let plain = flexjoint::identify::identify(&plain, &nominal.nominal_parameters(), &Default::default()).unwrap();
    let opts = DiagnoseOptions {
        draws: 200,
        loo: false,
        baseline: JointBaseline::RigidZone,
        input_notes: vec!["from the readings".into()],
        ..Default::default()
    };
    let rep = diagnose(&nominal, &sim.readings, Some(sim.V_m), None, vec![], &opts).unwrap();
    let fit = rep.baseline.zone_fit.as_ref().expect("a zone fit");
    assert_eq!(rep.baseline.joint_model, JointBaseline::RigidZone);
    let names: Vec<&str> = fit.zones_m.keys().map(String::as_str).collect();
    assert_eq!(names, ["J7.zone11", "J7.zone6", "J7.zone7"]);
    // Each zone within its bound (0.85 of its member) and found near the truth's.
    let members = nominal.model().joints[0].branches.iter().map(|b| {
        let el = nominal.model().elements.iter().find(|e| e.id == *b).unwrap();
        let xyz = |n: u64| nominal.model().nodes.iter().find(|x| x.id == n).unwrap().xyz;
        let (p, q) = (xyz(el.nodes[0]), xyz(el.nodes[1]));
        ((0..3).map(|i| (q[i] - p[i]).powi(2)).sum::<f64>().sqrt(), *b)
    });
    for ((length, b), want) in members.zip([0.02, 0.03, 0.015]) {
        let z = fit.zones_m[&format!("J7.zone{b}")];
        assert!(
            (0.0..=0.85 * length).contains(&z) && (z - want).abs() < 0.01,
            "zone{b} = {z}: {fit:?}"
        );
    }
    // The diagnosis ran on the zoned structure with the zones held: its baseline χ² is the
    // zone fit's (its springs refitted at those zones), far below the springs-alone fit's.
    assert!(
        (rep.chi2 - fit.chi2).abs() < 1e-3 * fit.chi2,
        "{} against {}",
        rep.chi2,
        fit.chi2
    );
    assert!(plain.chi2 > 2.0 * rep.chi2, "{} against {}", plain.chi2, rep.chi2);
    assert!(rep.notes[0].contains("held fixed"), "{:?}", rep.notes);
    let at = rep
        .notes
        .iter()
        .position(|n| n == "from the readings")
        .expect("the readings' note");
    assert!(
        rep.notes[..at].iter().all(|n| n.starts_with("baseline: ")),
        "{:?}",
        rep.notes
    );
    let e = "shell".parse::<JointBaseline>().unwrap_err();
    assert!(
        matches!(
            e,
            Error::Diagnose(DiagnoseError::InvalidOption { option: "baseline", .. })
        ),
        "{e}"
    );
    assert_eq!(e.to_string(), "baseline = 'shell' must be 'model' or 'rigid-zone'");
}

/// A user-supplied effect is checked by the core: one sensitivity row per reading, a name per
/// column, finite entries; a family name that is not the library's is named with the known ones.
#[test]
fn custom_effects_and_family_names_are_checked_in_the_core() {
    use flexjoint::diagnose::effects::{Candidate, Family, Site};
    let nominal = Structure::build(&examples::cube::cube()).unwrap();
    let sim = common::readings(&nominal, &nominal.sensor_set("away").unwrap(), 1, Some(4));
    let n = sim.readings.len();
    let custom = |rows: usize, cols: usize, names: usize, bad: Option<(usize, usize)>| {
        let mut sens = faer::Mat::<f64>::from_fn(rows, cols, |i, j| (i + j) as f64);
        if let Some((i, j)) = bad {
            sens[(i, j)] = f64::NAN;
        }
        Candidate {
            family: Family::Custom,
            site: Site::Custom,
            location: "mine".into(),
            nodes: vec![],
            names: (0..names).map(|j| format!("mine[{j}]")).collect(),
            C: sens,
        }
    };
    let opts = DiagnoseOptions {
        draws: 100,
        loo: false,
        ..Default::default()
    };
    let run = |c: Candidate| diagnose(&nominal, &sim.readings, Some(sim.V_m.clone()), None, vec![c], &opts);
    for (c, rows, cols) in [
        (custom(n - 1, 1, 1, None), n - 1, 1),
        (custom(n, 0, 0, None), n, 0),
        (custom(n, 2, 1, None), n, 2),
    ] {
        let e = run(c).unwrap_err();
        assert!(
            matches!(&e, Error::Diagnose(DiagnoseError::CustomShape { rows: r, columns: k, readings, .. })
                if *r == rows && *k == cols && *readings == n),
            "{e}"
        );
    }
    let e = run(custom(n, 2, 2, Some((3, 1)))).unwrap_err();
    assert_eq!(e.to_string(), "custom effect 'mine'[3, 1] = NaN is not finite");
    let e = Family::from_name("gremlins").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("unknown effect family 'gremlins' (known: joint_coupling, "),
        "{e}"
    );
    assert_eq!(Family::from_name("load_scale"), Ok(Family::LoadScale));
    assert!(Family::from_name("custom").is_err(), "custom is not a library family");
}
