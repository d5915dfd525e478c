//! From the screening to the exact stage: the baseline model the refits start from (with
//! springs that ran to a bound released), the findings about the baseline fit, and the pool
//! of candidates worth an exact refit.
#![allow(non_snake_case)]

use super::effects::Candidate;
use super::score::{Scored, Status};
use super::transform::Effect;
use super::{Baseline, DiagnoseOptions, RankEntry};
use crate::frame::model::{DofLabel, Model};
use crate::identify::covariance::joint_median;
use std::collections::BTreeMap;

/// Findings about the baseline fit: no convergence, and the estimator's own notes, among them
/// springs run to their bound (a symptom of an unmodelled effect: the joint absorbs what the
/// model lacks).
pub fn baseline_notes(b: &Baseline<'_>) -> Vec<String> {
    let mut notes = vec![];
    if !b.est.converged {
        notes.push(format!(
            "baseline: the joint fit did not converge in {} iterations",
            b.est.iterations
        ));
    }
    notes.extend(b.est.notes.iter().map(|n| format!("baseline: {n}")));
    notes
}

/// The model the exact refits start from: the joints at the baseline estimate, a spring at
/// its bound restarted at its joint's median so that the refit can leave the bound.
pub fn baseline_model(b: &Baseline<'_>) -> Model {
    let mut m = b.s.model.clone();
    let mut params = b.params.clone();
    for &p in &b.est.at_bound {
        let (ji, pi) = b.problem.layout[p];
        params[ji][pi] = joint_median(&b.params[ji]);
    }
    for (spec, k) in m.joints.iter_mut().zip(params) {
        spec.parameters = k;
    }
    m
}

/// Candidates to refit exactly, best screened first: every family of the top candidate's
/// cluster at its best location, the `refit_top` best overall, and the best location of each
/// family whose calibrated p is below α; at most `max_refits`, plus the one-factor-per-branch
/// variant of a translational joint flexibility. Effects with no exact model change (user
/// effects) are left to the screening.
pub fn refit_pool(
    b: &Baseline<'_>,
    cands: &[Candidate],
    scored: &[Scored],
    calib: &[f64],
    order: &[usize],
    ranking: &[RankEntry],
    opts: &DiagnoseOptions,
) -> Vec<Effect> {
    let mut channels: BTreeMap<DofLabel, (f64, usize)> = BTreeMap::new();
    for (i, r) in b.problem.readings.iter().enumerate() {
        let e = channels.entry(r.label).or_insert((0.0, 0));
        e.0 += b.sigma[i] * b.sigma[i];
        e.1 += 1;
    }
    let channels: Vec<(DofLabel, f64)> = channels
        .into_iter()
        .map(|(l, (s, n))| (l, (s / n as f64).sqrt()))
        .collect();
    let best_of = |fam: &str| order.iter().copied().find(|&i| cands[i].family.name() == fam);
    let mut picks: Vec<usize> = vec![];
    let add = |i: usize, picks: &mut Vec<usize>| {
        if !picks.contains(&i) && scored[i].status == Status::Testable {
            picks.push(i);
        }
    };
    if let Some(top) = ranking.first() {
        for fam in &top.cluster {
            if let Some(i) = best_of(fam) {
                add(i, &mut picks);
            }
        }
    }
    for &i in order.iter().take(opts.refit_top) {
        add(i, &mut picks);
    }
    for &i in order {
        if calib[i] < opts.alpha && !picks.iter().any(|&p| cands[p].family == cands[i].family) {
            add(i, &mut picks);
        }
    }
    picks.sort_by(|&a, &b| {
        calib[a]
            .total_cmp(&calib[b])
            .then(scored[a].log_p.total_cmp(&scored[b].log_p))
    });
    let mut pool: Vec<Effect> = picks
        .into_iter()
        .filter_map(|i| Effect::prepare(&cands[i], &scored[i].size, b.s, &channels).ok())
        .take(opts.max_refits)
        .collect();
    let coarse: Vec<Effect> = pool.iter().filter_map(Effect::per_branch).collect();
    pool.extend(coarse);
    pool
}
