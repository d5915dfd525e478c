//! From the screening to the exact stage: the baseline model the refits start from (with
//! springs that ran to a bound released), the findings about the baseline fit, and the pool
//! of candidates worth an exact refit.
#![allow(non_snake_case)]

use super::effects::Candidate;
use super::score::{Scored, Status};
use super::transform::Effect;
use super::{Baseline, DiagnoseOptions, RankEntry};
use crate::frame::model::{DofLabel, JointModelKind, Model};
use std::collections::BTreeMap;

/// A spring this far below the median of its joint has run to the positivity bound.
const AT_BOUND: f64 = 1e-3;

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

/// Findings about the baseline fit: no convergence, and springs run to their bound, which is
/// itself a symptom of an unmodelled effect (the joint absorbs what the model lacks).
pub fn baseline_notes(b: &Baseline<'_>) -> Vec<String> {
    let mut notes = vec![];
    if !b.est.converged {
        notes.push(format!(
            "baseline: the joint fit did not converge in {} iterations",
            b.est.iterations
        ));
    }
    for (j, k) in b.s.joints.iter().zip(&b.params) {
        if j.model.kind != JointModelKind::Uncoupled || k.is_empty() {
            continue;
        }
        let med = median(k);
        for (nm, &v) in j.model.names.iter().zip(k) {
            if v < AT_BOUND * med {
                notes.push(format!(
                    "baseline: spring {}.{nm} = {v:.3e} ran to its lower bound (joint median {med:.3e}); \
                     a symptom of an unmodelled effect, not a stiffness: the refits restart it at the median",
                    j.id
                ));
            }
        }
    }
    notes.extend(b.est.notes.iter().map(|n| format!("baseline: {n}")));
    notes
}

/// The model the exact refits start from: the joints at the baseline estimate, a spring at
/// its bound restarted at its joint's median so that the refit can leave the bound.
pub fn baseline_model(b: &Baseline<'_>) -> Model {
    let mut m = b.s.model.clone();
    for ((spec, j), k) in m.joints.iter_mut().zip(&b.s.joints).zip(&b.params) {
        let mut k = k.clone();
        if j.model.kind == JointModelKind::Uncoupled && !k.is_empty() {
            let med = median(&k);
            k.iter_mut().filter(|v| **v < AT_BOUND * med).for_each(|v| *v = med);
        }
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
