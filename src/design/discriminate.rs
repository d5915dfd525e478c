//! Stage 3b, the discriminate goal (issue 23): a layout under which the causes of a gap can be
//! told apart, not only the joint springs identified.
//!
//! For each effect family of the diagnosis' library ([`crate::diagnose::effects`]) one
//! representative: its candidate nearest a joint ([`FAMILIES`]). Its sensitivity is the
//! library's own analytic column dh/dd at the nominal model, read at every candidate (channel,
//! case) pair, whitened by the design's σ and scaled by the family's prior sd τ, so that a unit
//! coefficient is a one-prior-sd effect: C_f, with the joint rows J of [`super::information`].
//!
//! On a layout (rows S), a one-prior-sd effect of family f, d ~ N(0, I) in these units, leaves
//! after the best refit of family g with the joints free the expected noncentrality
//!
//!   δ(f→g) = E‖P⊥_[J, C_g] C_f d‖² = ‖P⊥_[J, C_g] C_f‖_F²,
//!
//! the expected χ² excess of the wrong explanation (Atkinson and Fedorov's T-criterion for
//! linear models, averaged over the prior). δ(f→∅), with no alternative, is f's detectability.
//! Two families are told apart when both directions are large: s(f, g) = min(δ(f→g), δ(g→f)).
//! The T-optimal layout maximizes the smallest s over the pairs that some layout of the
//! candidates can separate (the maximin over pairs); a pair that even every candidate channel in
//! every candidate case cannot separate is listed with its reason (which share of one family's
//! signal the other's refit absorbs: their sensitivities are collinear once the joints are
//! refitted). Separable means s ≥ χ²₁,₁₋α, the noncentrality at which a one-degree-of-freedom
//! test at level α rejects the wrong family with probability ½.
//!
//! Each δ is the trailing block of a Cholesky factor updated row by row (the R of the QR of
//! [J, C_g, C_f], [`greedy::chol_update`]): ‖P⊥_\[A\] B‖_F² = ‖L₂₂‖_F², no normal equations. The
//! factors start at √RIDGE·1 as the identify goal's do.
//!
//! The goal `both` maximizes Atkinson's compound DT criterion ½ ln det I / p + ½ ln min s.
//! Both goals start from the D-optimal layout and exchange channels and cases (Fedorov) while the
//! criterion rises.
#![allow(non_snake_case)]

use super::candidates::Validated;
use super::greedy::{self, chol_update, Selection, EXCHANGE_TOL, MAX_ROUNDS, RIDGE};
use super::information::Information;
use super::DesignError;
use crate::diagnose::baseline::Baseline;
use crate::diagnose::candidates::enumerate;
use crate::diagnose::effects::{Candidate, Family, Site};
use crate::frame::Structure;
use crate::io::Reading;
use crate::Error;
use faer::Mat;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// The default level of [`Discrimination::threshold`].
pub const DEFAULT_ALPHA: f64 = 0.05;

/// The families the discrimination separates. Left out: per-channel gain and bias and
/// per-case load errors, which belong to one reading or case of a layout rather than to the
/// structure (each is separated by reading the same DOF in another case or at another gauge),
/// and the user's custom effects.
pub const FAMILIES: [Family; 10] = [
    Family::JointCoupling,
    Family::JointTranslationalFlexibility,
    Family::JointOffset,
    Family::JointRegion,
    Family::SupportFlexibility,
    Family::MemberStiffnessError,
    Family::ShearDeformation,
    Family::SecondFlexibleJoint,
    Family::LoadScale,
    Family::SensorGain,
];

/// A pair whose one family's refit absorbs at least this share of the other's signal is named
/// nested (one explains whatever the other does: the sensitivities are collinear).
pub const NESTED: f64 = 0.99;

/// Swap candidates scored in full per position of the exchange (`Discriminator::screen`).
pub const SCREENED: usize = 16;

/// The progress stage of [`Discriminator::exchange_with`].
pub const EXCHANGE_PASSES: &str = "discrimination exchange passes";

/// One representative effect per family, read at every candidate pair.
pub struct Effects {
    /// The families, one representative effect each.
    pub families: Vec<Family>,
    /// Each representative's location label, in `families` order.
    pub locations: Vec<String>,
    /// Parameters of each family's representative, and its first column in `cols`.
    pub q: Vec<usize>,
    offsets: Vec<usize>,
    /// Per candidate case: channels × Σq, τ L⁻¹ dh/dd of every family side by side.
    pub cols: Vec<Mat<f64>>,
}

/// Distance of a candidate from the nearest joint node (0 when it sits at one, or has no
/// place: a global effect), then its number of nodes: an element before its section.
fn nearness(xyz: &HashMap<u64, [f64; 3]>, joints: &[[f64; 3]], c: &Candidate) -> (f64, usize) {
    let d = c
        .nodes
        .iter()
        .filter_map(|n| xyz.get(n))
        .flat_map(|p| {
            joints
                .iter()
                .map(move |j| ((p[0] - j[0]).powi(2) + (p[1] - j[1]).powi(2) + (p[2] - j[2]).powi(2)).sqrt())
        })
        .fold(f64::INFINITY, f64::min);
    (if c.nodes.is_empty() { 0.0 } else { d }, c.nodes.len())
}

fn wanted(c: &Candidate) -> bool {
    FAMILIES.contains(&c.family)
        && match c.family {
            // The common gain of every gauge (a calibration error of the displacement
            // transducers): the structure-wide sensor family.
            Family::SensorGain => c.site == Site::ChannelGroup(false),
            _ => true,
        }
}

/// Which candidate of the library stands for each family.
#[non_exhaustive]
pub enum Representatives<'r> {
    /// Of every family of [`FAMILIES`], its candidate nearest a joint (the test design).
    NearestJoint,
    /// These (family, location) candidates, in this order (the diagnosis' cluster).
    Given(&'r [(Family, String)]),
}

/// The representatives at the nominal model: the library enumerated on a baseline without a
/// fit ([`Baseline::nominal`]) whose rows are moved to every candidate (channel, case) pair.
///
/// # Errors
///
/// The errors of [`effects_at`] at the nominal parameters.
pub fn effects(s: &Structure, cand: &Validated, inf: &Information) -> Result<Effects, Error> {
    effects_at(s, cand, inf, &s.nominal_parameters(), Representatives::NearestJoint)
}

/// As [`effects`] at given joint parameters and representatives.
///
/// # Errors
///
/// - The errors of [`Baseline::at`] and [`Baseline::read_at`] at `params`.
/// - [`DesignError::UnknownCandidate`] for a `Representatives::Given` candidate the library
///   does not have.
/// - [`NumericalError::Overflow`](crate::NumericalError::Overflow) when a discrimination
///   column is not finite.
pub fn effects_at(
    s: &Structure,
    cand: &Validated,
    inf: &Information,
    params: &[Vec<f64>],
    which: Representatives<'_>,
) -> Result<Effects, Error> {
    let (nch, ncase) = (inf.n_channels(), inf.cases.len());
    // Every channel once (so that K⁻¹ e_g is at hand for each), the first in each other case.
    let reading = |i: usize, c: usize| Reading {
        case: inf.cases[c].clone(),
        label: inf.channels[i],
        value: inf.response[c][i],
        sigma: Some(inf.sigma[c][i]),
    };
    let readings: Vec<Reading> = (0..nch)
        .map(|i| reading(i, 0))
        .chain((1..ncase).map(|c| reading(0, c)))
        .collect();
    let pairs: Vec<_> = (0..ncase)
        .flat_map(|c| (0..nch).map(move |i| (c, i)))
        .map(|(c, i)| (inf.channels[i], cand.cases[c]))
        .collect();
    let sigma: Vec<f64> = (0..ncase).flat_map(|c| inf.sigma[c].iter().copied()).collect();
    let b = Baseline::at(s, &readings, params)?.read_at(&pairs, sigma.clone())?;
    let chosen = match which {
        Representatives::NearestJoint => nearest_joint(s, &b),
        Representatives::Given(list) => given(&b, list)?,
    };
    let q: Vec<usize> = chosen.iter().map(|(_, c)| c.C.ncols()).collect();
    let offsets: Vec<usize> = q.iter().scan(0, |o, &v| Some(std::mem::replace(o, *o + v))).collect();
    let total: usize = q.iter().sum();
    let mut cols = vec![Mat::<f64>::zeros(nch, total); ncase];
    for ((f, c), &o) in chosen.iter().zip(&offsets) {
        let tau = f.prior_scale();
        for (r, &sd) in sigma.iter().enumerate() {
            for j in 0..c.C.ncols() {
                cols[r / nch][(r % nch, o + j)] = tau * c.C[(r, j)] / sd;
            }
        }
    }
    for (c, m) in cols.iter().enumerate() {
        let v: Vec<f64> = m
            .col_iter()
            .flat_map(|col| col.iter().copied().collect::<Vec<_>>())
            .collect();
        crate::error::all_finite(&format!("discrimination columns in case {}", inf.cases[c]), &v)?;
    }
    Ok(Effects {
        families: chosen.iter().map(|x| x.0).collect(),
        locations: chosen.iter().map(|x| x.1.location.clone()).collect(),
        q,
        offsets,
        cols,
    })
}

fn nearest_joint(s: &Structure, b: &Baseline<'_>) -> Vec<(Family, Candidate)> {
    let xyz: HashMap<u64, [f64; 3]> = s.model.nodes.iter().map(|n| (n.id, n.xyz)).collect();
    let joints: Vec<[f64; 3]> = s.joints.iter().filter_map(|j| xyz.get(&j.node).copied()).collect();
    let mut best: HashMap<Family, (f64, usize, Candidate)> = HashMap::new();
    enumerate(b, &mut |c: Candidate| {
        if !wanted(&c) || c.C.ncols() == 0 {
            return;
        }
        let (d, n) = nearness(&xyz, &joints, &c);
        let better = best.get(&c.family).is_none_or(|(d0, n0, _)| (d, n) < (*d0, *n0));
        if better {
            best.insert(c.family, (d, n, c));
        }
    });
    FAMILIES
        .iter()
        .filter_map(|f| best.remove(f).map(|(_, _, c)| (*f, c)))
        .collect()
}

fn given(b: &Baseline<'_>, list: &[(Family, String)]) -> Result<Vec<(Family, Candidate)>, Error> {
    let mut found: Vec<Option<Candidate>> = vec![None; list.len()];
    enumerate(b, &mut |c: Candidate| {
        if let Some(i) = list.iter().position(|(f, l)| *f == c.family && *l == c.location) {
            if found[i].is_none() {
                found[i] = Some(c);
            }
        }
    });
    list.iter()
        .zip(found)
        .map(|((f, l), c)| {
            c.map(|c| (*f, c)).ok_or_else(|| {
                DesignError::UnknownCandidate {
                    family: f.name(),
                    location: l.clone(),
                }
                .into()
            })
        })
        .collect()
}

/// The running factors of one layout: the Cholesky factor of [J, C_g, C_f] for every ordered
/// pair (f, g) (g = None: [J, C_f], f's detectability), stored so that the work the pairs
/// share is done once. Givens row updates eliminate the J columns first; those rotations act on
/// every C column alike, whatever pair it belongs to, so the leading p×p block `LJ` and the
/// cross block `X` (C rows × J columns) are one for all pairs, and each pair keeps only its
/// trailing block `T` of [C_g, C_f], updated with the row left after the J elimination.
#[derive(Clone)]
struct Factors {
    keys: Vec<(usize, Option<usize>)>,
    LJ: Mat<f64>,
    X: Mat<f64>,
    T: Vec<Mat<f64>>,
}

impl Factors {
    fn new(inf: &Information, eff: &Effects) -> Factors {
        let nf = eff.families.len();
        let keys: Vec<(usize, Option<usize>)> = (0..nf)
            .flat_map(|f| std::iter::once((f, None)).chain((0..nf).filter(move |&g| g != f).map(move |g| (f, Some(g)))))
            .collect();
        let p = inf.n_params();
        let ridge = |n: usize| Mat::<f64>::identity(n, n) * faer::Scale(RIDGE.sqrt());
        let T = keys
            .iter()
            .map(|&(f, g)| ridge(g.map_or(0, |g| eff.q[g]) + eff.q[f]))
            .collect();
        let total: usize = eff.q.iter().sum();
        Factors {
            keys,
            LJ: ridge(p),
            X: Mat::zeros(total, p),
            T,
        }
    }

    /// One row [a, c] (joint part a, every family's part c): the J columns eliminated once
    /// (the LINPACK dchud recurrence of [`chol_update`] on [LJ; X]), then each pair's trailing
    /// block updated with its part of what is left.
    fn add_row(&mut self, eff: &Effects, a: &mut [f64], c: &mut [f64]) {
        let p = a.len();
        for k in 0..p {
            let lkk = self.LJ[(k, k)];
            let r = lkk.hypot(a[k]);
            let (cs, sn) = (r / lkk, a[k] / lkk);
            self.LJ[(k, k)] = r;
            for (i, ai) in a.iter_mut().enumerate().skip(k + 1) {
                self.LJ[(i, k)] = (self.LJ[(i, k)] + sn * *ai) / cs;
                *ai = cs * *ai - sn * self.LJ[(i, k)];
            }
            for (i, ci) in c.iter_mut().enumerate() {
                self.X[(i, k)] = (self.X[(i, k)] + sn * *ci) / cs;
                *ci = cs * *ci - sn * self.X[(i, k)];
            }
        }
        let part = |f: usize| &c[eff.offsets[f]..eff.offsets[f] + eff.q[f]];
        for (&(f, g), T) in self.keys.iter().zip(self.T.iter_mut()) {
            let mut y: Vec<f64> = g.map_or(&[][..], part).to_vec();
            y.extend_from_slice(part(f));
            chol_update(T, &mut y);
        }
    }

    fn add(&mut self, inf: &Information, eff: &Effects, channels: &[usize], cases: &[usize]) {
        for &c in cases {
            for &i in channels {
                let mut a = inf.row(i, c);
                let mut x: Vec<f64> = eff.cols[c].row(i).iter().copied().collect();
                self.add_row(eff, &mut a, &mut x);
            }
        }
    }

    /// δ(f→g) for every key: ‖L₂₂‖_F² of the trailing q_f columns.
    fn deltas(&self, eff: &Effects) -> HashMap<(usize, Option<usize>), f64> {
        self.keys
            .iter()
            .zip(&self.T)
            .map(|(&k, L)| {
                let n = L.nrows();
                let from = n - eff.q[k.0];
                let v: f64 = (from..n)
                    .flat_map(|i| (from..=i).map(move |j| (i, j)))
                    .map(|(i, j)| L[(i, j)].powi(2))
                    .sum();
                (k, v)
            })
            .collect()
    }

    /// A copy with the rows of `channels` (fixed ones not added again) in `cases` added.
    fn with(&self, d: &Discriminator<'_>, channels: &[usize], cases: &[usize]) -> Factors {
        let mut f = self.clone();
        f.add(d.inf, d.eff, channels, cases);
        f
    }

    /// A copy that keeps only the pairs `keep` (cheap screening of a swap).
    fn only(&self, keep: &[(usize, Option<usize>)]) -> Factors {
        let idx: Vec<usize> = keep
            .iter()
            .filter_map(|k| self.keys.iter().position(|x| x == k))
            .collect();
        Factors {
            keys: idx.iter().map(|&i| self.keys[i]).collect(),
            LJ: self.LJ.clone(),
            X: self.X.clone(),
            T: idx.iter().map(|&i| self.T[i].clone()).collect(),
        }
    }

    /// ln det I of the joint parameters.
    fn log_det(&self, p: usize) -> f64 {
        (0..p).map(|i| 2.0 * self.LJ[(i, i)].ln()).sum()
    }
}

/// The separation figures of one layout (module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Discrimination {
    /// Families and the representative's location, in the order of the matrix.
    pub families: Vec<String>,
    /// Each representative's location label, in `families` order.
    pub locations: Vec<String>,
    /// The level α of the separation test.
    pub alpha: f64,
    /// χ²₁,₁₋α: a pair is separable when both directions reach it.
    pub threshold: f64,
    /// `noncentrality[f][g]` = δ(f→g); the diagonal holds δ(f→∅), f's detectability.
    pub noncentrality: Vec<Vec<f64>>,
    /// The smallest s(f, g) over the pairs that every candidate together can separate, and that
    /// pair; None when no pair qualifies.
    pub min_separation: Option<f64>,
    /// The pair of families with `min_separation`; None when no pair qualifies.
    pub worst_pair: Option<[String; 2]>,
    /// Pairs this layout leaves below the threshold.
    pub unseparated: Vec<[String; 2]>,
    /// Pairs no layout of the candidates separates (every candidate channel in every candidate
    /// case), with the reason.
    pub inseparable: Vec<Inseparable>,
}

/// What one added channel or case does for a pair ([`Discriminator::best_additions`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Additions {
    /// The pair's separation s(f, g) with the layout as it is.
    pub now: f64,
    /// (candidate channel, separation with it).
    pub channel: Option<(usize, f64)>,
    /// (candidate case, separation with it).
    pub case: Option<(usize, f64)>,
}

/// A pair of families that no layout of the candidates tells apart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Inseparable {
    /// The two families' names.
    pub families: [String; 2],
    /// s(f, g) with every candidate channel in every candidate case.
    pub bound: f64,
    /// The share of each one's signal beyond the joints, 1 − δ(f→g)/δ(f→∅), that the other's
    /// refit absorbs (1: the sensitivities are collinear once the joints are refitted).
    pub absorbed: [f64; 2],
    /// Why no layout separates them, in words.
    pub reason: String,
}

/// χ²₁,₁₋α by bisection on the survival function.
pub fn threshold(alpha: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 200.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if crate::stats::chi2_sf(mid, 1) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The figures and criteria of every layout, against the bound of all candidates together.
pub struct Discriminator<'e> {
    inf: &'e Information,
    eff: &'e Effects,
    alpha: f64,
    threshold: f64,
    /// The pairs (f < g) every candidate together separates: the maximin runs over these.
    pairs: Vec<(usize, usize)>,
    inseparable: Vec<Inseparable>,
}

fn separation(d: &HashMap<(usize, Option<usize>), f64>, f: usize, g: usize) -> f64 {
    d[&(f, Some(g))].min(d[&(g, Some(f))])
}

impl<'e> Discriminator<'e> {
    /// The discriminator of the effects `eff` on the candidates `inf` at level `alpha`: the pairs
    /// that every candidate together separates (the maximin's pairs) and the inseparable others.
    pub fn new(inf: &'e Information, eff: &'e Effects, alpha: f64) -> Discriminator<'e> {
        let t = threshold(alpha);
        let mut all = Factors::new(inf, eff);
        let channels: Vec<usize> = (0..inf.n_channels()).collect();
        let cases: Vec<usize> = (0..inf.cases.len()).collect();
        all.add(inf, eff, &channels, &cases);
        let d = all.deltas(eff);
        let nf = eff.families.len();
        let (mut pairs, mut inseparable) = (vec![], vec![]);
        for f in 0..nf {
            for g in f + 1..nf {
                let s = separation(&d, f, g);
                if s >= t {
                    pairs.push((f, g));
                    continue;
                }
                let share = |a: usize, b: usize| {
                    let alone = d[&(a, None)];
                    if alone > 0.0 {
                        (1.0 - d[&(a, Some(b))] / alone).clamp(0.0, 1.0)
                    } else {
                        1.0
                    }
                };
                let (fa, ga) = (eff.families[f].name(), eff.families[g].name());
                let weak = [f, g]
                    .into_iter()
                    .filter(|&a| d[&(a, None)] < t)
                    .map(|a| eff.families[a].name())
                    .collect::<Vec<_>>();
                let (sf, sg) = (share(f, g), share(g, f));
                let reason = if !weak.is_empty() {
                    format!(
                        "{} not detectable by any layout of these candidates: a one-prior-sd effect leaves \
                         a noncentrality below {t:.2} once the joints are refitted",
                        weak.join(" and ")
                    )
                } else if sf.max(sg) >= NESTED {
                    let (inner, outer, share) = if sf >= sg { (fa, ga, sf) } else { (ga, fa, sg) };
                    format!(
                        "nested: {outer}'s refit reproduces {:.1} % of {inner}'s signal beyond the joints, so \
                         data made by {inner} are explained as well by {outer}",
                        100.0 * share
                    )
                } else {
                    format!(
                        "too close for these candidates: even every channel in every case leaves \
                         s = {s:.2} < {t:.2}; {ga}'s refit absorbs {:.1} % of {fa}'s signal beyond the joints, \
                         {fa}'s {:.1} % of {ga}'s",
                        100.0 * sf,
                        100.0 * sg
                    )
                };
                inseparable.push(Inseparable {
                    families: [fa.into(), ga.into()],
                    bound: s,
                    absorbed: [sf, sg],
                    reason,
                });
            }
        }
        Discriminator {
            inf,
            eff,
            alpha,
            threshold: t,
            pairs,
            inseparable,
        }
    }

    fn factors(&self, channels: &[usize], cases: &[usize]) -> Factors {
        let mut f = Factors::new(self.inf, self.eff);
        f.add(self.inf, self.eff, &greedy::with_fixed(self.inf, channels), cases);
        f
    }

    /// (min s, Σ ln s) over the separable pairs: maximin, ties (a plateau of the minimum) broken
    /// by the others.
    fn t_score(&self, d: &HashMap<(usize, Option<usize>), f64>) -> (f64, f64) {
        let s: Vec<f64> = self.pairs.iter().map(|&(f, g)| separation(d, f, g)).collect();
        let min = s.iter().copied().fold(f64::INFINITY, f64::min);
        (min, s.iter().map(|v| v.max(1e-300).ln()).sum())
    }

    /// The criterion of `goal` on factors (greater is better).
    fn score(&self, fac: &Factors, both: bool) -> (f64, f64) {
        let (min, tie) = self.t_score(&fac.deltas(self.eff));
        if both {
            let p = self.inf.n_params() as f64;
            (
                0.5 * fac.log_det(self.inf.n_params()) / p + 0.5 * min.max(1e-300).ln(),
                tie,
            )
        } else {
            (min, tie)
        }
    }

    /// The layout's figures.
    pub fn figures(&self, channels: &[usize], cases: &[usize]) -> Discrimination {
        let d = self.factors(channels, cases).deltas(self.eff);
        let fam = &self.eff.families;
        let nf = fam.len();
        let noncentrality = (0..nf)
            .map(|f| (0..nf).map(|g| d[&(f, if f == g { None } else { Some(g) })]).collect())
            .collect();
        let worst = self
            .pairs
            .iter()
            .map(|&(f, g)| (separation(&d, f, g), f, g))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let unseparated = self
            .pairs
            .iter()
            .filter(|&&(f, g)| separation(&d, f, g) < self.threshold)
            .map(|&(f, g)| [fam[f].name().to_string(), fam[g].name().to_string()])
            .collect();
        Discrimination {
            families: fam.iter().map(|f| f.name().to_string()).collect(),
            locations: self.eff.locations.clone(),
            alpha: self.alpha,
            threshold: self.threshold,
            noncentrality,
            min_separation: worst.map(|w| w.0),
            worst_pair: worst.map(|(_, f, g)| [fam[f].name().to_string(), fam[g].name().to_string()]),
            unseparated,
            inseparable: self.inseparable.clone(),
        }
    }

    /// χ²₁,₁₋α at this discriminator's α: separable from there.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// Whether every candidate together separates families `f` and `g`.
    pub fn separable(&self, f: usize, g: usize) -> bool {
        self.pairs.contains(&(f.min(g), f.max(g)))
    }

    /// Why no layout of the candidates separates `f` and `g` (None when some does).
    pub fn why_not(&self, f: usize, g: usize) -> Option<&Inseparable> {
        let (a, b) = (self.eff.families[f.min(g)].name(), self.eff.families[f.max(g)].name());
        self.inseparable.iter().find(|x| x.families == [a, b])
    }

    /// For families `f` and `g` on the layout (`channels` in `cases`): their separation now,
    /// and the one candidate channel (read in every case of the layout) and the one candidate
    /// case (read at every channel of the layout) whose addition raises it most, each with the
    /// separation it reaches (what the diagnosis suggests for an inseparable cluster).
    pub fn best_additions(&self, f: usize, g: usize, channels: &[usize], cases: &[usize]) -> Additions {
        let base = self.factors(channels, cases);
        let sep = |fac: &Factors| separation(&fac.deltas(self.eff), f, g);
        let best =
            |it: &mut dyn Iterator<Item = (usize, f64)>| it.max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
        let n_sel = self.inf.n_channels() - self.inf.n_fixed;
        let channel = best(
            &mut (0..n_sel)
                .filter(|c| !channels.contains(c))
                .map(|c| (c, sep(&base.with(self, &[c], cases)))),
        );
        let case = best(
            &mut (0..self.inf.cases.len())
                .filter(|c| !cases.contains(c))
                .map(|c| (c, sep(&base.with(self, channels, &[c])))),
        );
        Additions {
            now: sep(&base),
            channel,
            case,
        }
    }

    /// Fedorov exchange from `start` (channels of the same kind swapped, then cases), while the
    /// criterion of the goal rises; [`MAX_ROUNDS`] passes at most. Returns the swaps made.
    pub fn exchange(&self, sel: &mut Selection, both: bool) -> usize {
        self.exchange_with(sel, both, &crate::progress::Progress::default())
    }

    /// [`Discriminator::exchange`], reporting each pass to `progress` as stage
    /// [`EXCHANGE_PASSES`], of at most [`MAX_ROUNDS`] (all done when the exchange settles).
    pub fn exchange_with(&self, sel: &mut Selection, both: bool, progress: &crate::progress::Progress) -> usize {
        let mut swaps = 0;
        progress.report(EXCHANGE_PASSES, 0, MAX_ROUNDS);
        for pass in 1..=MAX_ROUNDS {
            let moved = self.exchange_channels(sel, both) + self.exchange_cases(sel, both);
            swaps += moved;
            if moved == 0 {
                break;
            }
            progress.report(EXCHANGE_PASSES, pass, MAX_ROUNDS);
        }
        progress.report(EXCHANGE_PASSES, MAX_ROUNDS, MAX_ROUNDS);
        sel.channels.sort_unstable();
        sel.cases.sort_unstable();
        swaps
    }

    fn exchange_channels(&self, sel: &mut Selection, both: bool) -> usize {
        let n_sel = self.inf.n_channels() - self.inf.n_fixed;
        let mut swaps = 0;
        for pos in 0..sel.channels.len() {
            let others: Vec<usize> = sel
                .channels
                .iter()
                .copied()
                .filter(|&i| i != sel.channels[pos])
                .collect();
            let base = self.factors(&others, &sel.cases);
            let current = self.score(&base.with(self, &[sel.channels[pos]], &sel.cases), both);
            let kind = self.inf.kind(sel.channels[pos]);
            let open: Vec<usize> = (0..n_sel)
                .filter(|c| !sel.channels.contains(c) && self.inf.kind(*c) == kind)
                .collect();
            let best = self
                .screen(&base, open, &sel.cases)
                .into_iter()
                .map(|c| (c, self.score(&base.with(self, &[c], &sel.cases), both)))
                .max_by(|a, b| cmp(a.1, b.1));
            if let Some((c, v)) = best {
                if improves(v, current) {
                    sel.channels[pos] = c;
                    swaps += 1;
                }
            }
        }
        swaps
    }

    /// The [`SCREENED`] candidates that raise the worst separable pair of `base` most (all of
    /// them when there are no more): only these are scored in full. The maximin criterion can
    /// rise only where its worst pair does, and a full score costs every pair's update.
    fn screen(&self, base: &Factors, open: Vec<usize>, cases: &[usize]) -> Vec<usize> {
        let d = base.deltas(self.eff);
        let worst = self
            .pairs
            .iter()
            .min_by(|a, b| separation(&d, a.0, a.1).total_cmp(&separation(&d, b.0, b.1)));
        let Some(&(f, g)) = worst else { return open };
        if open.len() <= SCREENED {
            return open;
        }
        let small = base.only(&[(f, Some(g)), (g, Some(f))]);
        let mut gain: Vec<(usize, f64)> = open
            .into_iter()
            .map(|c| {
                let mut x = small.clone();
                x.add(self.inf, self.eff, &[c], cases);
                (c, separation(&x.deltas(self.eff), f, g))
            })
            .collect();
        gain.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        gain.into_iter().take(SCREENED).map(|x| x.0).collect()
    }

    fn exchange_cases(&self, sel: &mut Selection, both: bool) -> usize {
        let mut swaps = 0;
        for pos in 0..sel.cases.len() {
            let others: Vec<usize> = sel.cases.iter().copied().filter(|&c| c != sel.cases[pos]).collect();
            let base = self.factors(&sel.channels, &others);
            let current = self.score(&base.with(self, &sel.channels, &[sel.cases[pos]]), both);
            let best = (0..self.inf.cases.len())
                .filter(|c| !sel.cases.contains(c))
                .map(|c| (c, self.score(&base.with(self, &sel.channels, &[c]), both)))
                .max_by(|a, b| cmp(a.1, b.1));
            if let Some((c, v)) = best {
                if improves(v, current) {
                    sel.cases[pos] = c;
                    swaps += 1;
                }
            }
        }
        swaps
    }
}

fn cmp(a: (f64, f64), b: (f64, f64)) -> std::cmp::Ordering {
    a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1))
}

/// A swap is taken when it raises the criterion by more than round-off, or keeps it and raises
/// the tie-break (so that the exchange cannot cycle).
fn improves(new: (f64, f64), old: (f64, f64)) -> bool {
    let tol = |v: f64| EXCHANGE_TOL * v.abs().max(1.0);
    new.0 > old.0 + tol(old.0) || (new.0 >= old.0 && new.1 > old.1 + tol(old.1))
}
