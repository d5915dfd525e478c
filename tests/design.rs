//! Test design (src/design/): the greedy + exchange layout against exhaustive search, the
//! Fisher rows against finite differences of the estimator's own residual, the named errors.

use flexjoint::design::candidates::Validated;
use flexjoint::design::greedy::{self, Budget, Criterion, Selection, RIDGE};
use flexjoint::design::information::{information, Information, Noise};
use flexjoint::design::{self, Candidates, DesignError, Request};
use flexjoint::frame::model::{Dof, DofLabel};
use flexjoint::identify::Problem;
use flexjoint::io::Reading;
use flexjoint::{Error, Structure};
use nalgebra::DMatrix;

fn cube() -> Structure {
    Structure::build(&flexjoint::examples::cube::cube()).unwrap()
}

/// The cube's first 20 default channels (translations of nodes 2..8) and its first 3 cases.
fn cube_information(s: &Structure) -> Information {
    let all = Candidates::default_channels(s);
    let cand = Candidates {
        channels: Some(all[..20].to_vec()),
        cases: Some(s.case_names()[..3].to_vec()),
        fixed: vec![],
    };
    information(s, &cand.validate(s).unwrap(), &Noise::default()).unwrap()
}

/// ln det(RIDGE·1 + Σ a aᵀ) by nalgebra's Cholesky: independent of the design's rank-one updates.
fn log_det_nalgebra(inf: &Information, channels: &[usize], cases: &[usize]) -> f64 {
    let p = inf.n_params();
    let mut m = DMatrix::<f64>::identity(p, p) * RIDGE;
    for &c in cases {
        for &i in channels {
            let a = nalgebra::DVector::from_vec(inf.row(i, c));
            m += &a * a.transpose();
        }
    }
    let l = m.cholesky().expect("positive definite with the ridge");
    (0..p).map(|i| 2.0 * l.l()[(i, i)].ln()).sum()
}

/// Every k-subset of 0..n, visited in lexicographic order.
fn for_each_subset(n: usize, k: usize, f: &mut dyn FnMut(&[usize])) {
    let mut idx: Vec<usize> = (0..k).collect();
    loop {
        f(&idx);
        let Some(i) = (0..k).rev().find(|&i| idx[i] < n - k + i) else {
            return;
        };
        idx[i] += 1;
        for j in i + 1..k {
            idx[j] = idx[j - 1] + 1;
        }
    }
}

#[test]
fn greedy_and_exchange_reach_the_exhaustive_optimum_of_6_of_20_cube_channels() {
    let s = cube();
    let inf = cube_information(&s);
    assert_eq!(inf.n_channels(), 20);
    let cases = vec![0, 1, 2];
    let mut best = (f64::NEG_INFINITY, vec![]);
    let mut count = 0;
    for_each_subset(20, 6, &mut |sub| {
        count += 1;
        let v = log_det_nalgebra(&inf, sub, &cases);
        if v > best.0 {
            best = (v, sub.to_vec());
        }
    });
    assert_eq!(count, 38760);
    let budget = Budget {
        gauges: 6,
        inclinometers: 0,
        cases: 3,
    };
    let g = greedy::greedy_channels(&inf, &cases, &budget, Criterion::D);
    let vg = log_det_nalgebra(&inf, &g, &cases);
    let mut x = g.clone();
    greedy::exchange_channels(&inf, &mut x, &cases, Criterion::D);
    let vx = log_det_nalgebra(&inf, &x, &cases);
    // f(S) = ln det(RIDGE·1 + I_S) − ln det(RIDGE·1) is monotone submodular, so greedy is within
    // (1 − 1/e) of the optimum (Nemhauser, Wolsey and Fisher 1978).
    let base = inf.n_params() as f64 * RIDGE.ln();
    let bound = (1.0 - (-1.0f64).exp()) * (best.0 - base);
    assert!(
        vg - base >= bound,
        "greedy {vg} below the (1-1/e) bound ({} + {base})",
        bound
    );
    let mut sorted = x.clone();
    sorted.sort_unstable();
    assert!(
        (vx - best.0).abs() <= 1e-9 * best.0.abs(),
        "exchange {vx} ({sorted:?}) vs exhaustive {} ({:?}); greedy {vg}",
        best.0,
        best.1
    );
    assert!(vx >= vg - 1e-12 * vg.abs(), "exchange never lowers the score");
    // The design's own score of the layout is the same number (its rank-one updates vs nalgebra).
    let own = greedy::value(
        &inf,
        &Selection {
            channels: x.clone(),
            cases: cases.clone(),
        },
        Criterion::D,
    );
    assert!((own - vx).abs() <= 1e-9 * vx.abs(), "{own} vs {vx}");
}

#[test]
fn fisher_rows_are_finite_differences_of_the_identify_residual_in_ln_k() {
    let s = cube();
    let inf = cube_information(&s);
    let channels = [0usize, 4, 7, 11, 15, 19];
    let cases = [0usize, 2];
    let readings: Vec<Reading> = cases
        .iter()
        .flat_map(|&c| channels.iter().map(move |&i| (c, i)))
        .map(|(c, i)| Reading {
            case: inf.cases[c].clone(),
            label: inf.channels[i],
            value: inf.response[c][i],
            sigma: Some(inf.sigma[c][i]),
        })
        .collect();
    let problem = Problem::new(&s, &readings, None).unwrap();
    let k0 = problem.flatten(&s.nominal_parameters());
    let residual = |k: &[f64]| {
        let (h, _) = problem.response_and_jacobian(k, false).unwrap();
        problem.whitened_residual(&h)
    };
    let rows = inf.stacked(&channels, &cases);
    let step = 1e-4f64;
    let mut worst = 0.0f64;
    let scale = (0..rows.nrows())
        .flat_map(|i| (0..rows.ncols()).map(move |p| (i, p)))
        .map(|(i, p)| rows[(i, p)].abs())
        .fold(0.0, f64::max);
    for p in 0..k0.len() {
        let (mut kp, mut km) = (k0.clone(), k0.clone());
        kp[p] *= step.exp();
        km[p] *= (-step).exp();
        let (rp, rm) = (residual(&kp), residual(&km));
        for i in 0..rows.nrows() {
            // r = L⁻¹(y − h): ∂r/∂ln k = −a.
            let fd = -(rp[(i, 0)] - rm[(i, 0)]) / (2.0 * step);
            worst = worst.max((fd - rows[(i, p)]).abs());
        }
    }
    assert!(scale > 0.1, "the layout carries information ({scale})");
    eprintln!("max |fd - row| = {worst:e}, max |row| = {scale:e}");
    assert!(
        worst <= 1e-6 * scale,
        "max |finite difference − row| = {worst:e} of {scale:e}"
    );
}

fn request(budget: Budget) -> Request {
    serde_json::from_value(serde_json::json!({ "budget": budget })).unwrap()
}

fn err_of(s: &Structure, cand: Candidates) -> DesignError {
    match cand.validate(s) {
        Err(e) => e,
        Ok(v) => panic!("expected an error, got {} channels", Validated::n_selectable(&v)),
    }
}

#[test]
fn invalid_candidates_are_named_errors() {
    let s = cube();
    let label = |node, branch, dof| DofLabel { node, branch, dof };
    let with = |ch: Vec<DofLabel>| Candidates {
        channels: Some(ch),
        ..Default::default()
    };
    // Node 1 is clamped.
    let e = err_of(&s, with(vec![label(2, None, Dof::Ux), label(1, None, Dof::Uz)]));
    assert_eq!(
        e,
        DesignError::SupportedDof {
            index: 1,
            label: "node 1 uz".into()
        }
    );
    // 30 x 30 x 9 nodes, 7200 of them unsupported: 21600 translations, and branch rotations.
    let many = Structure::build(&flexjoint::examples::lattice::lattice(30, 30, 9, 1)).unwrap();
    let e = err_of(&many, Candidates::default());
    assert!(
        matches!(e, DesignError::TooManyCandidates { count, max: 20000 } if count > 20000),
        "{e:?}"
    );
    let e = err_of(&s, with(vec![label(999, None, Dof::Ux)]));
    assert_eq!(e, DesignError::UnknownNode { index: 0, node: 999 });
    let e = err_of(&s, with(vec![label(7, None, Dof::Rx)]));
    assert!(matches!(e, DesignError::InvalidChannel { index: 0, .. }), "{e:?}");
    let e = err_of(&s, with(vec![label(2, None, Dof::Ux), label(2, None, Dof::Ux)]));
    assert!(
        matches!(e, DesignError::DuplicateChannel { index: 1, first: 0, .. }),
        "{e:?}"
    );
    let e = err_of(
        &s,
        Candidates {
            cases: Some(vec!["case01".into(), "nope".into()]),
            ..Default::default()
        },
    );
    assert_eq!(
        e,
        DesignError::UnknownCase {
            index: 1,
            case: "nope".into()
        }
    );
    let too_many = Budget {
        gauges: 2,
        inclinometers: 10,
        cases: 2,
    };
    let e = design::design(&s, &request(too_many)).unwrap_err();
    assert!(
        matches!(
            e,
            Error::Design(DesignError::BudgetTooLarge {
                what: "inclinometers",
                asked: 10,
                have: 9
            })
        ),
        "{e:?}"
    );
    let mut r = request(Budget {
        gauges: 2,
        inclinometers: 2,
        cases: 2,
    });
    r.goal = "separate".into();
    assert!(matches!(
        design::design(&s, &r).unwrap_err(),
        Error::Design(DesignError::BadOption { name: "goal", .. })
    ));
    r.goal = "discriminate".into();
    r.alpha = 0.0;
    assert!(matches!(
        design::design(&s, &r).unwrap_err(),
        Error::Design(DesignError::BadOption { name: "alpha", .. })
    ));
}

#[test]
fn the_plan_meets_its_own_figures_and_the_designed_model_runs_it() {
    let s = cube();
    let req = request(Budget {
        gauges: 6,
        inclinometers: 3,
        cases: 4,
    });
    let plan = design::design(&s, &req).unwrap();
    assert_eq!(plan.channels.iter().filter(|c| c.label.dof.is_rotation()).count(), 3);
    assert_eq!(plan.channels.len(), 9);
    assert_eq!(plan.cases.len(), 4);
    // The plan's figures are those of its layout evaluated as a given layout.
    let layout = design::Layout {
        channels: plan.channels.iter().map(|c| c.label).collect(),
        cases: plan.cases.clone(),
    };
    let again = design::evaluate(&s, &layout, &req.noise).unwrap();
    for (a, b) in plan.figures.std.iter().zip(&again.std) {
        let (a, b) = (a.unwrap(), b.unwrap());
        assert!((a - b).abs() <= 1e-9 * a, "{a} vs {b}");
    }
    let m = design::plan::designed_model(s.model(), &plan).unwrap();
    let names: Vec<&str> = m.load_cases.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, plan.cases.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(m.sensors["design"], layout.channels);
    Structure::build(&m).unwrap();
    // A- and E-optimal layouts are each at least as good as the D-optimal one on their own score.
    let inf = {
        let cand = req.candidates.validate(&s).unwrap();
        information(&s, &cand, &req.noise).unwrap()
    };
    let (d_sel, _) = greedy::optimize(&inf, &req.budget, Criterion::D);
    for crit in [Criterion::A, Criterion::E] {
        let (sel, _) = greedy::optimize(&inf, &req.budget, crit);
        let (own, of_d) = (greedy::value(&inf, &sel, crit), greedy::value(&inf, &d_sel, crit));
        assert!(own >= of_d - 1e-9 * of_d.abs(), "{crit:?}: {own} < D layout's {of_d}");
    }
}

#[test]
fn design_with_progress_reports_its_passes_and_designs_the_same_plan() {
    use std::sync::{Arc, Mutex};
    let s = cube();
    let req = request(Budget {
        gauges: 6,
        inclinometers: 3,
        cases: 4,
    });
    let seen = Arc::new(Mutex::new(vec![]));
    let s2 = seen.clone();
    let progress = flexjoint::progress::Progress::new(move |st, d, t| s2.lock().unwrap().push((st.to_string(), d, t)));
    let with = design::design_with(&s, &req, &progress).unwrap();
    assert_eq!(with, design::design(&s, &req).unwrap());
    let seen = seen.lock().unwrap().clone();
    assert_eq!(
        seen[..2],
        [("candidate rows".into(), 0, 1), ("candidate rows".into(), 1, 1)]
    );
    let passes: Vec<_> = seen.iter().filter(|x| x.0 == greedy::PASSES).collect();
    let total = 3 + greedy::MAX_ROUNDS;
    assert!(passes.iter().all(|x| x.2 == total));
    assert_eq!((passes[0].1, passes[passes.len() - 1].1), (0, total));
    assert!(passes.windows(2).all(|w| w[0].1 < w[1].1), "{passes:?}");
}
