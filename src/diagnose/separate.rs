//! Stage 7, what would separate the verdict's cluster (issues 23 and 24): for the adopted
//! effect and each other family of its cluster, the one added channel (read in every load case
//! of the test) and the one added load case (read at every channel of the test) that tell the
//! two apart best, with the joint parameters refitted.
//!
//! The separation is the test design's ([`crate::design::discriminate`]): s(f, g) =
//! min(δ(f→g), δ(g→f)), δ(f→g) = ‖P⊥_[J, C_g] C_f‖²_F, the expected noncentrality that a
//! one-prior-sd effect of f leaves after the best refit of g, at the baseline's joint estimate.
//! Each family is represented by its candidate in the verdict: the adopted one's location, and
//! for each other family its best exact refit's location. The candidates: every unsupported node
//! translation and joint branch rotation of the model (the design's defaults) and the test's own
//! channels, in every load case of the model. The test is taken as its channels read in each of
//! its cases, under a noise model inferred from its readings: σ = max(rel·|u|, floor), rel the
//! 10th percentile of σ_i/|h_i| over the readings, floor the smallest σ of each kind
//! (translations, rotations; the design's default where the test has none of that kind).
#![allow(non_snake_case)]

use super::adapt::Adoption;
use super::baseline::Baseline;
use super::effects::Family;
use super::error::DiagnoseError;
use super::transform::Effect;
use crate::design::candidates::Candidates;
use crate::design::discriminate::{effects_at, Discriminator, Representatives};
use crate::design::information::{information_at, Noise};
use crate::frame::DofLabel;
use crate::Error;
use serde::Serialize;

/// What would tell two families of the cluster apart.
#[derive(Debug, Clone, Serialize)]
pub struct Separator {
    /// The adopted effect's family, then the other's.
    pub families: [&'static str; 2],
    /// The two families' locations, in the same order.
    pub locations: [String; 2],
    /// χ²₁,₁₋α: separable from there.
    pub threshold: f64,
    /// s(f, g) under the test as it is.
    pub now: f64,
    /// The best added channel and the separation with it.
    pub channel: Option<String>,
    /// The separation s(f, g) with `channel` added; None when no candidate channel is left to add.
    pub with_channel: Option<f64>,
    /// The best added load case (a case of the model the test did not run) and the separation.
    pub case: Option<String>,
    /// The separation s(f, g) with `case` added; None when no load case of the model is left to
    /// add.
    pub with_case: Option<f64>,
    /// Whether every candidate channel in every load case of the model together separates them
    /// (false: no test of these candidates can).
    pub separable: bool,
    /// Why not, where `separable` is false: nested, not detectable, or too close (the test
    /// design's [`crate::design::discriminate::Inseparable::reason`]).
    pub reason: Option<String>,
}

/// The noise model of the module doc, from the test's readings.
fn noise_of(b: &Baseline<'_>) -> Noise {
    let mut ratio: Vec<f64> =
        b.h.iter()
            .zip(&b.sigma)
            .filter(|(h, _)| h.abs() > 0.0)
            .map(|(h, s)| s / h.abs())
            .filter(|r| r.is_finite())
            .collect();
    ratio.sort_by(f64::total_cmp);
    let relative = ratio.get(ratio.len() / 10).copied().unwrap_or(0.0).min(0.5);
    let default = Noise::default().floor.expect("the design's default has a floor");
    let floor = |rot: bool, d: f64| {
        let v = b
            .labels
            .iter()
            .zip(&b.sigma)
            .filter(|(l, _)| l.dof.is_rotation() == rot)
            .map(|(_, s)| *s)
            .fold(f64::INFINITY, f64::min);
        if v.is_finite() {
            v
        } else {
            d
        }
    };
    Noise {
        relative,
        floor: Some([floor(false, default[0]), floor(true, default[1])]),
    }
}

/// At most this many candidate channels besides the test's own: the candidates' problem is a
/// dense condensation onto all of them.
pub const MAX_CANDIDATES: usize = 600;

/// The design's default channels, the [`MAX_CANDIDATES`] nearest the adopted effect's nodes
/// (every one where there are no more).
fn nearest_channels(b: &Baseline<'_>, at: &[u64]) -> Vec<DofLabel> {
    let mut channels = Candidates::default_channels(b.s);
    if channels.len() <= MAX_CANDIDATES {
        return channels;
    }
    let xyz: std::collections::HashMap<u64, [f64; 3]> = b.s.model.nodes.iter().map(|n| (n.id, n.xyz)).collect();
    let centres: Vec<[f64; 3]> = at.iter().filter_map(|n| xyz.get(n).copied()).collect();
    let dist = |l: &DofLabel| {
        let p = xyz.get(&l.node).copied().unwrap_or([f64::INFINITY; 3]);
        centres
            .iter()
            .map(|c| (0..3).map(|i| (p[i] - c[i]).powi(2)).sum::<f64>())
            .fold(f64::INFINITY, f64::min)
    };
    channels.sort_by(|a, b| dist(a).total_cmp(&dist(b)).then(a.cmp(b)));
    channels.truncate(MAX_CANDIDATES);
    channels
}

/// The location of family `fam`'s best exact refit at the first step, else its first pool entry.
fn location_of(fam: &str, adoption: &Adoption, pool: &[Effect]) -> Option<String> {
    adoption
        .refits
        .iter()
        .filter(|r| r.step == 0 && r.effect == fam && r.status == super::adapt::RefitStatus::Ok && r.chi2.is_some())
        .min_by(|a, b| {
            a.chi2
                .unwrap_or(f64::INFINITY)
                .total_cmp(&b.chi2.unwrap_or(f64::INFINITY))
        })
        .map(|r| r.location.clone())
        .or_else(|| pool.iter().find(|e| e.family.name() == fam).map(|e| e.location.clone()))
}

/// The separators of the verdict's cluster (module doc); empty without a cluster.
///
/// # Errors
///
/// - The errors of [`Candidates::validate`], [`information_at`] and [`effects_at`] on the
///   layout of the nearest and the test's channels.
/// - [`DiagnoseError::TestChannel`] or [`DiagnoseError::TestCase`] for a channel or case of
///   the test that the layout does not have.
pub fn separators(b: &Baseline<'_>, adoption: &Adoption, pool: &[Effect], alpha: f64) -> Result<Vec<Separator>, Error> {
    let Some(&(first, _)) = adoption.adopted.first() else {
        return Ok(vec![]);
    };
    let adopted = &pool[first];
    let mut reps = vec![(adopted.family, adopted.location.clone())];
    for fam in &adoption.cluster {
        if *fam == adopted.family.name() {
            continue;
        }
        let Some(family) = Family::ALL.iter().copied().find(|f| f.name() == *fam) else {
            continue;
        };
        if let Some(loc) = location_of(fam, adoption, pool) {
            reps.push((family, loc));
        }
    }
    if reps.len() < 2 {
        return Ok(vec![]);
    }
    let s = b.s;
    let mut channels = nearest_channels(b, &adopted.nodes());
    let mut test_channels: Vec<DofLabel> = b.labels.clone();
    test_channels.sort();
    test_channels.dedup();
    for l in &test_channels {
        if !channels.contains(l) {
            channels.push(*l);
        }
    }
    let cand = Candidates {
        channels: Some(channels),
        cases: Some(s.case_names.clone()),
        fixed: vec![],
    }
    .validate(s)?;
    let inf = information_at(s, &cand, &noise_of(b), &b.params)?;
    let eff = effects_at(s, &cand, &inf, &b.params, Representatives::Given(&reps))?;
    let d = Discriminator::new(&inf, &eff, alpha);
    // The test as the design sees it: every channel and case of it, or no answer (a test
    // judged without one of its channels would understate what it already separates).
    let layout: Vec<usize> = test_channels
        .iter()
        .map(|l| {
            inf.channels
                .iter()
                .position(|c| c == l)
                .ok_or(DiagnoseError::TestChannel { label: *l })
        })
        .collect::<Result<_, _>>()?;
    let mut cases: Vec<usize> = b
        .reading_case
        .iter()
        .map(|&c| {
            let name = &s.case_names[c];
            inf.cases
                .iter()
                .position(|x| x == name)
                .ok_or_else(|| DiagnoseError::TestCase { case: name.clone() })
        })
        .collect::<Result<_, _>>()?;
    cases.sort_unstable();
    cases.dedup();
    let threshold = d.threshold();
    Ok((1..reps.len())
        .map(|g| {
            let a = d.best_additions(0, g, &layout, &cases);
            Separator {
                families: [reps[0].0.name(), reps[g].0.name()],
                locations: [reps[0].1.clone(), reps[g].1.clone()],
                threshold,
                now: a.now,
                channel: a.channel.map(|(c, _)| inf.channels[c].to_string()),
                with_channel: a.channel.map(|x| x.1),
                case: a.case.map(|(c, _)| inf.cases[c].clone()),
                with_case: a.case.map(|x| x.1),
                separable: d.separable(0, g),
                reason: d.why_not(0, g).map(|x| x.reason.clone()),
            }
        })
        .collect())
}
