//! The discriminate goal (src/design/discriminate.rs): the effect columns read at every candidate
//! pair against the diagnosis library's own columns on a baseline whose readings are those pairs;
//! the separation threshold against the χ² table; the plan's figures on the cube.

use flexjoint::design::discriminate::{effects, threshold, FAMILIES};
use flexjoint::design::greedy::Budget;
use flexjoint::design::information::{information, Noise};
use flexjoint::design::{self, Candidates, Request};
use flexjoint::diagnose::baseline::Baseline;
use flexjoint::diagnose::candidates::enumerate;
use flexjoint::diagnose::effects::Candidate;
use flexjoint::io::Reading;
use flexjoint::Structure;

fn cube() -> Structure {
    Structure::build(&flexjoint::examples::cube::cube()).unwrap()
}

#[test]
fn the_columns_at_the_pairs_are_the_librarys_on_readings_at_those_pairs() {
    let s = cube();
    let all = Candidates::default_channels(&s);
    let cand = Candidates {
        channels: Some(all[..24].to_vec()),
        cases: Some(s.case_names()[..3].to_vec()),
        fixed: vec![],
    }
    .validate(&s)
    .unwrap();
    let inf = information(&s, &cand, &Noise::default()).unwrap();
    let eff = effects(&s, &cand, &inf).unwrap();
    assert!(eff.families.len() >= 8, "{:?}", eff.families);
    assert!(eff.families.iter().all(|f| FAMILIES.contains(f)));
    // The established path: a baseline whose readings are every (channel, case) pair, cases outer.
    let nch = inf.n_channels();
    let readings: Vec<Reading> = (0..inf.cases.len())
        .flat_map(|c| (0..nch).map(move |i| (c, i)))
        .map(|(c, i)| Reading {
            case: inf.cases[c].clone(),
            label: inf.channels[i],
            value: inf.response[c][i],
            sigma: Some(inf.sigma[c][i]),
        })
        .collect();
    let b = Baseline::nominal(&s, &readings).unwrap();
    let mut library: Vec<Candidate> = vec![];
    enumerate(&b, &mut |c| library.push(c));
    let mut offset = 0;
    for (f, family) in eff.families.iter().enumerate() {
        let c = library
            .iter()
            .find(|c| c.family == *family && c.location == eff.locations[f])
            .unwrap_or_else(|| panic!("{family:?} at {} is in the library", eff.locations[f]));
        assert_eq!(c.C.ncols(), eff.q[f]);
        let tau = family.prior_scale();
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for (r, rd) in readings.iter().enumerate() {
            for j in 0..eff.q[f] {
                let want = tau * c.C[(r, j)] / rd.sigma.unwrap();
                let got = eff.cols[r / nch][(r % nch, offset + j)];
                worst = worst.max((got - want).abs());
                scale = scale.max(want.abs());
            }
        }
        assert!(worst <= 1e-9 * scale.max(1e-12), "{family:?}: {worst:e} of {scale:e}");
        offset += eff.q[f];
    }
}

#[test]
fn the_threshold_is_the_chi2_quantile_of_one_degree_of_freedom() {
    // χ²₁ quantiles from the tables: 0.95 → 3.841458820694124, 0.99 → 6.634896601021214.
    assert!((threshold(0.05) - 3.841458820694124).abs() < 1e-9);
    assert!((threshold(0.01) - 6.634896601021214).abs() < 1e-9);
}

#[test]
fn the_discriminating_plan_reports_every_pair_once_and_its_worst_pair() {
    let s = cube();
    let mut req: Request = serde_json::from_value(serde_json::json!({
        "budget": Budget { gauges: 12, inclinometers: 3, cases: 3 },
        "goal": "discriminate",
        "search_budget": false,
    }))
    .unwrap();
    let plan = design::design(&s, &req).unwrap();
    let d = plan
        .figures
        .discrimination
        .as_ref()
        .expect("figures of the discrimination");
    let n = d.families.len();
    assert_eq!(d.noncentrality.len(), n);
    let sep = |f: usize, g: usize| d.noncentrality[f][g].min(d.noncentrality[g][f]);
    let name = |f: usize| d.families[f].as_str();
    let mut seen = 0;
    let mut min = f64::INFINITY;
    for f in 0..n {
        for g in f + 1..n {
            let insep = d.inseparable.iter().any(|x| x.families == [name(f), name(g)]);
            if !insep {
                seen += 1;
                min = min.min(sep(f, g));
            } else {
                let x = d.inseparable.iter().find(|x| x.families == [name(f), name(g)]).unwrap();
                assert!(!x.reason.is_empty() && x.bound < d.threshold);
            }
        }
    }
    assert_eq!(seen + d.inseparable.len(), n * (n - 1) / 2);
    assert_eq!(d.min_separation, Some(min));
    // The identify goal leaves the discrimination out.
    req.goal = "identify".into();
    assert!(design::design(&s, &req).unwrap().figures.discrimination.is_none());
}

#[test]
fn with_gauges_only_an_inclinometer_separates_the_gauges_gain_from_the_load_scale() {
    // Closed form: with translations only, the load scale and the common gain of every gauge
    // have the same column (the response h itself), so their separation is 0; a rotation read
    // in the same cases moves with the load scale and not with the gauges' gain.
    use flexjoint::design::discriminate::Discriminator;
    use flexjoint::diagnose::effects::Family;
    let s = cube();
    let cand = Candidates {
        channels: None,
        cases: Some(s.case_names()[..3].to_vec()),
        fixed: vec![],
    }
    .validate(&s)
    .unwrap();
    let inf = information(&s, &cand, &Noise::default()).unwrap();
    let eff = effects(&s, &cand, &inf).unwrap();
    let at = |f: Family| eff.families.iter().position(|x| *x == f).unwrap();
    let (f, g) = (at(Family::LoadScale), at(Family::SensorGain));
    let d = Discriminator::new(&inf, &eff, 0.05);
    let gauges: Vec<usize> = (0..inf.n_channels())
        .filter(|&i| !inf.channels[i].dof.is_rotation())
        .take(12)
        .collect();
    let cases: Vec<usize> = (0..3).collect();
    let a = d.best_additions(f, g, &gauges, &cases);
    assert!(a.now < 1e-6, "separation with gauges only: {}", a.now);
    let (c, with) = a.channel.expect("a channel to add");
    assert!(inf.channels[c].dof.is_rotation(), "{}", inf.channels[c]);
    // Far above the ridge-level separation of exactly collinear columns.
    assert!(with > 1e-2, "with {}: {with}", inf.channels[c]);
    assert!(d.separable(f, g));
    // No other case of these candidates (all three are read): nothing to add.
    assert!(a.case.is_none());
}

/// A representative the library does not hold at the baseline is a named error.
#[test]
fn a_given_representative_not_in_the_library_is_named() {
    use flexjoint::design::discriminate::{effects_at, Representatives};
    use flexjoint::design::DesignError;
    use flexjoint::diagnose::effects::Family;
    use flexjoint::Error;
    let s = cube();
    let all = Candidates::default_channels(&s);
    let cand = Candidates {
        channels: Some(all[..24].to_vec()),
        cases: Some(s.case_names()[..3].to_vec()),
        fixed: vec![],
    }
    .validate(&s)
    .unwrap();
    let inf = information(&s, &cand, &Noise::default()).unwrap();
    let list = [(Family::LoadScale, "nowhere".to_string())];
    let e = effects_at(&s, &cand, &inf, &s.nominal_parameters(), Representatives::Given(&list))
        .err()
        .unwrap();
    assert!(
        matches!(&e, Error::Design(DesignError::UnknownCandidate { family: "load_scale", location })
            if location == "nowhere"),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "no candidate of family load_scale at nowhere in the library"
    );
}
