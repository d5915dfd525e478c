//! From the screening to the exact stage: the pool of candidates worth an exact refit.
#![allow(non_snake_case)]

use super::baseline::Baseline;
use super::candidates::Library;
use super::detect::Detection;
use super::effects::{Family, Site};
use super::one_sided::{end_stiffness, one_sided_drop, per_plane};
use super::report::RankEntry;
use super::score::{project, Status};
use super::screen::Screening;
use super::transform::Effect;
use super::DiagnoseOptions;
use crate::frame::model::DofLabel;
use faer::Mat;
use std::collections::BTreeMap;

/// Candidates to refit exactly, best screened first: every family of the top candidate's
/// cluster at its best location, the `refit_top` best overall, and the best location of each
/// family whose calibrated p is below α; at most `max_refits` (each family's first pick before
/// any family's second location), plus the nested, coarser
/// variants of each effect that has them ([`Effect::coarser`]). A family's best location is its
/// best-screened one, or, for a one-sided family ([`Family::one_sided`]), the one of its
/// `one_sided_locations` best screened with the largest sign-constrained drop against the
/// detection's whitened residual. Effects with no exact model change (user effects) are left to
/// the screening; a pick whose model change cannot be prepared at its location is left out too,
/// and named in the returned notes (one line each, for the diagnosis' notes).
///
/// [`Family::one_sided`]: super::effects::Family::one_sided
pub fn refit_pool(
    b: &Baseline<'_>,
    lib: &Library,
    scr: &Screening,
    det: &Detection,
    ranking: &[RankEntry],
    opts: &DiagnoseOptions,
) -> (Vec<Effect>, Vec<String>) {
    let (cands, scored, calib, order) = (&lib.cands, &scr.scored, &scr.calib, &scr.order);
    let r = &det.r;
    // M C of a candidate: the screening keeps it for the ranked ones only (`screen`).
    let MC = |i: usize| -> Mat<f64> {
        if scored[i].MC.nrows() == r.nrows() {
            scored[i].MC.clone()
        } else {
            project(&det.Q, &lib.whitened[i])
        }
    };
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
    let best_of = |fam: &str| {
        let mut of_family = order
            .iter()
            .copied()
            .filter(|&i| cands[i].family.name() == fam && scored[i].status == Status::Testable);
        let first = of_family.next()?;
        if !cands[first].family.one_sided() || opts.one_sided_locations < 2 {
            return Some(first);
        }
        let drop = |i: usize| match &cands[i].site {
            Site::Node(nd) if cands[i].family == Family::SecondFlexibleJoint => {
                one_sided_drop(&per_plane(&MC(i), &end_stiffness(b.s, *nd)), r)
            }
            _ => one_sided_drop(&MC(i), r),
        };
        let rest = of_family.take(opts.one_sided_locations - 1);
        Some(
            rest.map(|i| (i, drop(i)))
                .fold((first, drop(first)), |a, c| if c.1 > a.1 { c } else { a })
                .0,
        )
    };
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
            add(best_of(cands[i].family.name()).unwrap_or(i), &mut picks);
        }
    }
    picks.sort_by(|&a, &b| {
        calib[a]
            .total_cmp(&calib[b])
            .then(scored[a].log_p.total_cmp(&scored[b].log_p))
    });
    // Where `max_refits` cuts, every family's first pick goes before a second location of any
    // family: with the p-values at their Monte Carlo floor (a large gap), the raw order put
    // three locations of one family ahead of the joint region on the shell knee, which then
    // was never refitted.
    let mut seen = std::collections::HashSet::new();
    let first: Vec<bool> = picks.iter().map(|&i| seen.insert(cands[i].family)).collect();
    let mut keyed: Vec<(bool, usize)> = first.into_iter().zip(picks).map(|(f, i)| (!f, i)).collect();
    keyed.sort_by_key(|x| x.0);
    let picks: Vec<usize> = keyed.into_iter().map(|x| x.1).collect();
    let (mut pool, notes) = prepare_picks(b.s, lib, scr, &picks, &channels, opts.max_refits);
    let coarse: Vec<Effect> = pool.iter().flat_map(Effect::coarser).collect();
    pool.extend(coarse);
    (pool, notes)
}

/// The exact model changes of the picks, in order, until `max_refits` are prepared: a pick of a
/// family with no exact change (a user effect) is skipped, one whose change cannot be made at
/// its location is named in the notes.
fn prepare_picks(
    s: &crate::Structure,
    lib: &Library,
    scr: &Screening,
    picks: &[usize],
    channels: &[(DofLabel, f64)],
    max_refits: usize,
) -> (Vec<Effect>, Vec<String>) {
    let (cands, scored) = (&lib.cands, &scr.scored);
    let mut pool: Vec<Effect> = vec![];
    let mut notes = vec![];
    for &i in picks
        .iter()
        .filter(|&&i| super::family::change(cands[i].family).is_some())
    {
        if pool.len() == max_refits {
            break;
        }
        match Effect::prepare(&cands[i], &scored[i].size, s, channels) {
            Ok(e) => pool.push(e),
            Err(e) => notes.push(format!("not refitted (left to its screening rank): {e}")),
        }
    }
    (pool, notes)
}
