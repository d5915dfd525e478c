//! Stage 3: the optimal layout. Criteria on the Fisher information I of the joint parameters
//! in ln k ([`super::information`]), each as a score to maximize:
//!
//! * D: ln det I (the volume of the confidence ellipsoid, Wald's / Kiefer's D-optimality);
//! * A: −tr I⁻¹ (minus the sum of the parameters' variances);
//! * E: λ_min(I) (the variance of the worst determined combination is 1/λ_min);
//! * MV: −max_p (I⁻¹)_pp (minus the largest single variance: the worst spring's std², the
//!   minimax-variance criterion).
//!
//! I is carried as its lower Cholesky factor L (I = L Lᵀ), started at √ε·1 ([`RIDGE`]: a flat
//! prior of sd 1e4 in ln k, so that the score of a layout that does not yet determine every
//! parameter is finite and still rewards the rank it adds), and a (channel, case) row a is
//! added by the rank-one update L Lᵀ + a aᵀ ([`chol_update`]). Greedy selection adds the
//! channel (all its rows over the chosen cases) that raises the score most; Fedorov exchange
//! then swaps a chosen channel for an unchosen one of the same kind while a swap raises the
//! score (Cook and Nachtsheim's modified Fedorov exchange); load cases are chosen the same way with the channels fixed, alternating with the
//! channels until neither changes.
#![allow(non_snake_case)]

use super::candidates::ChannelKind;
use super::information::Information;
use crate::progress::Progress;
use faer::Mat;
use serde::{Deserialize, Serialize};

/// The information matrix starts at RIDGE·1: the flat prior of sd RIDGE^(-1/2) = 1e4 in ln k.
pub const RIDGE: f64 = 1e-8;

/// An exchange is taken only when it raises the score by more than this (relative to
/// max(1, |score|)): round-off cannot make the exchange cycle.
pub const EXCHANGE_TOL: f64 = 1e-10;

/// Alternations of cases and channels at most (each raises the score or stops).
pub const MAX_ROUNDS: usize = 50;

/// The progress stage of [`optimize_with`].
pub const PASSES: &str = "greedy and exchange passes";

/// The optimality criterion (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[non_exhaustive]
pub enum Criterion {
    /// D-optimal: maximize ln det I (the default).
    #[default]
    D,
    /// A-optimal: maximize −tr I⁻¹.
    A,
    /// E-optimal: maximize λ_min(I).
    E,
    /// Minimax variance: maximize −max_p (I⁻¹)_pp.
    MV,
}

/// How many gauges (translations), inclinometers (rotations) and load cases the test has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Budget {
    /// Number of displacement gauges (translation channels) beyond the rig's fixed ones.
    pub gauges: usize,
    /// Number of inclinometers (rotation channels) beyond the rig's fixed ones.
    pub inclinometers: usize,
    /// Number of load cases.
    pub cases: usize,
}

impl Default for Budget {
    /// A car-body rig's usual budget (docs/design.md; issue 22's rigs have 20-40 gauges, 1-3
    /// inclinometers, 2-6 load cases): 30 gauges, 3 inclinometers, 6 cases.
    fn default() -> Self {
        Budget {
            gauges: 30,
            inclinometers: 3,
            cases: 6,
        }
    }
}

impl Budget {
    fn of(&self, kind: ChannelKind) -> usize {
        match kind {
            ChannelKind::Gauge => self.gauges,
            ChannelKind::Inclinometer => self.inclinometers,
        }
    }
}

/// A layout: selectable channel indices (the fixed ones are always in) and candidate cases.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Selection {
    /// Indices of the chosen selectable channels among the candidates.
    pub channels: Vec<usize>,
    /// Indices of the chosen load cases among the candidates.
    pub cases: Vec<usize>,
}

/// L ← chol(L Lᵀ + x xᵀ) in place by Givens-like rotations (the LINPACK dchud recurrence);
/// `x` is overwritten. O(p²), and as accurate as L itself (the information is never formed).
pub fn chol_update(L: &mut Mat<f64>, x: &mut [f64]) {
    let p = L.nrows();
    for k in 0..p {
        let lkk = L[(k, k)];
        let r = lkk.hypot(x[k]);
        let (c, s) = (r / lkk, x[k] / lkk);
        L[(k, k)] = r;
        for i in k + 1..p {
            L[(i, k)] = (L[(i, k)] + s * x[i]) / c;
            x[i] = c * x[i] - s * L[(i, k)];
        }
    }
}

/// The criterion's score of I = L Lᵀ (larger is better).
pub fn score(L: &Mat<f64>, criterion: Criterion) -> f64 {
    let p = L.nrows();
    match criterion {
        Criterion::D => (0..p).map(|i| 2.0 * L[(i, i)].ln()).sum(),
        Criterion::A => -l_inverse(L).squared_norm_l2(),
        Criterion::MV => {
            // (I⁻¹)_pp = (L⁻ᵀ L⁻¹)_pp = ‖column p of L⁻¹‖².
            let X = l_inverse(L);
            -(0..p).map(|j| X.col(j).squared_norm_l2()).fold(0.0, f64::max)
        }
        Criterion::E => {
            // λ_min(L Lᵀ) = σ_min(L)², without forming L Lᵀ; a failed SVD scores worst, so that
            // it is never chosen.
            match L.singular_values() {
                Ok(sv) if !sv.is_empty() => sv.iter().copied().fold(f64::INFINITY, f64::min).powi(2),
                _ => f64::NEG_INFINITY,
            }
        }
    }
}

/// L⁻¹ by one triangular solve against the identity (tr I⁻¹ = ‖L⁻¹‖_F²).
fn l_inverse(L: &Mat<f64>) -> Mat<f64> {
    let p = L.nrows();
    let mut X = Mat::<f64>::identity(p, p);
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(L.as_ref(), X.as_mut(), faer::Par::Seq);
    X
}

/// L of RIDGE·1 + Σ a aᵀ over `channels` (selectable and fixed indices) x `cases`.
pub fn factor_of(inf: &Information, channels: &[usize], cases: &[usize]) -> Mat<f64> {
    let p = inf.n_params();
    let mut L = Mat::<f64>::identity(p, p) * faer::Scale(RIDGE.sqrt());
    add_rows(&mut L, inf, channels, cases);
    L
}

fn add_rows(L: &mut Mat<f64>, inf: &Information, channels: &[usize], cases: &[usize]) {
    for &c in cases {
        for &i in channels {
            chol_update(L, &mut inf.row(i, c));
        }
    }
}

fn fixed(inf: &Information) -> Vec<usize> {
    (inf.n_channels() - inf.n_fixed..inf.n_channels()).collect()
}

pub(crate) fn with_fixed(inf: &Information, channels: &[usize]) -> Vec<usize> {
    channels.iter().copied().chain(fixed(inf)).collect()
}

/// The score of a layout (its fixed channels included).
pub fn value(inf: &Information, sel: &Selection, criterion: Criterion) -> f64 {
    score(&factor_of(inf, &with_fixed(inf, &sel.channels), &sel.cases), criterion)
}

/// The score of L with `channel`'s rows over `cases` added. For D by the determinant lemma,
/// ln det(I + AᵀA) = ln det I + ln det(1 + WᵀW), W = L⁻¹Aᵀ (one triangular solve, p²m, and an
/// m x m Cholesky, without copying L); the other criteria by rank-one updates of a copy of L.
fn score_with(L: &Mat<f64>, inf: &Information, channel: usize, cases: &[usize], criterion: Criterion) -> f64 {
    if criterion == Criterion::D {
        return score(L, Criterion::D) + d_gain(L, inf, channel, cases);
    }
    let mut M = L.clone();
    add_rows(&mut M, inf, &[channel], cases);
    score(&M, criterion)
}

/// ln det(1 + WᵀW), W = L⁻¹Aᵀ, A the rows of `channel` over `cases` (the D gain of adding them).
fn d_gain(L: &Mat<f64>, inf: &Information, channel: usize, cases: &[usize]) -> f64 {
    let (p, m) = (inf.n_params(), cases.len());
    let mut W = Mat::<f64>::from_fn(p, m, |q, j| inf.rows[cases[j]][(channel, q)]);
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(L.as_ref(), W.as_mut(), faer::Par::Seq);
    let G = Mat::<f64>::from_fn(m, m, |a, b| {
        W.col(a).transpose() * W.col(b) + if a == b { 1.0 } else { 0.0 }
    });
    // G ⪰ 1, so its Cholesky exists; a failure is round-off on a huge W and scores worst.
    match crate::linalg::dense_llt(G.as_ref()) {
        Ok(llt) => (0..m).map(|i| 2.0 * llt.L()[(i, i)].ln()).sum(),
        Err(_) => f64::NEG_INFINITY,
    }
}

/// Greedy channels for fixed `cases`: each step adds the channel, of a kind whose budget is
/// not yet spent, that raises the score most.
pub fn greedy_channels(inf: &Information, cases: &[usize], budget: &Budget, criterion: Criterion) -> Vec<usize> {
    let mut L = factor_of(inf, &fixed(inf), cases);
    let mut chosen: Vec<usize> = vec![];
    let n_sel = inf.n_channels() - inf.n_fixed;
    loop {
        let left = |k: ChannelKind| budget.of(k) > chosen.iter().filter(|&&i| inf.kind(i) == k).count();
        let best = (0..n_sel)
            .filter(|i| !chosen.contains(i) && left(inf.kind(*i)))
            .map(|i| (i, score_with(&L, inf, i, cases, criterion)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let Some((i, _)) = best else { break };
        add_rows(&mut L, inf, &[i], cases);
        chosen.push(i);
    }
    chosen
}

fn improves(new: f64, old: f64) -> bool {
    new > old + EXCHANGE_TOL * old.abs().max(1.0)
}

/// Fedorov exchange of channels for fixed cases, in Cook and Nachtsheim's modified form: for each
/// chosen channel in turn, the best swap for an unchosen one of the same kind is made at once if
/// it raises the score; passes repeat until no swap improves. Returns the number of swaps.
pub fn exchange_channels(inf: &Information, chosen: &mut [usize], cases: &[usize], criterion: Criterion) -> usize {
    let n_sel = inf.n_channels() - inf.n_fixed;
    let mut swaps = 0;
    loop {
        let before = swaps;
        for pos in 0..chosen.len() {
            let current = score(&factor_of(inf, &with_fixed(inf, chosen), cases), criterion);
            let others: Vec<usize> = with_fixed(inf, chosen)
                .into_iter()
                .filter(|&i| i != chosen[pos])
                .collect();
            // The factor without chosen[pos], rebuilt rather than downdated: a downdate loses
            // accuracy where the removed rows carry most of the information.
            let L = factor_of(inf, &others, cases);
            let kind = inf.kind(chosen[pos]);
            let best = (0..n_sel)
                .filter(|c| !chosen.contains(c) && inf.kind(*c) == kind)
                .map(|c| (c, score_with(&L, inf, c, cases, criterion)))
                .max_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((c, v)) = best {
                if improves(v, current) {
                    chosen[pos] = c;
                    swaps += 1;
                }
            }
        }
        if swaps == before {
            return swaps;
        }
    }
}

/// Greedy load cases for fixed channels (all candidates at the start): each step adds the case
/// whose rows over `channels` raise the score most.
pub fn greedy_cases(inf: &Information, channels: &[usize], n: usize, criterion: Criterion) -> Vec<usize> {
    let channels = with_fixed(inf, channels);
    let p = inf.n_params();
    let mut L = Mat::<f64>::identity(p, p) * faer::Scale(RIDGE.sqrt());
    let mut chosen: Vec<usize> = vec![];
    while chosen.len() < n {
        let best = (0..inf.cases.len())
            .filter(|c| !chosen.contains(c))
            .map(|c| {
                let mut M = L.clone();
                add_rows(&mut M, inf, &channels, &[c]);
                (c, score(&M, criterion))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let Some((c, _)) = best else { break };
        add_rows(&mut L, inf, &channels, &[c]);
        chosen.push(c);
    }
    chosen
}

/// Fedorov exchange of load cases for fixed channels. Returns the number of swaps.
pub fn exchange_cases(inf: &Information, channels: &[usize], chosen: &mut [usize], criterion: Criterion) -> usize {
    let channels = with_fixed(inf, channels);
    let mut swaps = 0;
    loop {
        let current = score(&factor_of(inf, &channels, chosen), criterion);
        let mut best = (current, None);
        for pos in 0..chosen.len() {
            let others: Vec<usize> = chosen.iter().copied().filter(|&c| c != chosen[pos]).collect();
            let L = factor_of(inf, &channels, &others);
            for c in (0..inf.cases.len()).filter(|c| !chosen.contains(c)) {
                let mut M = L.clone();
                add_rows(&mut M, inf, &channels, &[c]);
                let v = score(&M, criterion);
                if improves(v, best.0) {
                    best = (v, Some((pos, c)));
                }
            }
        }
        match best.1 {
            Some((pos, c)) => {
                chosen[pos] = c;
                swaps += 1;
            }
            None => return swaps,
        }
    }
}

/// The layout: cases greedy with every candidate channel, then channels greedy and exchanged,
/// then cases and channels exchanged in turn until neither changes (each exchange raises the
/// score, so the alternation ends; [`MAX_ROUNDS`] bounds it all the same).
pub fn optimize(inf: &Information, budget: &Budget, criterion: Criterion) -> (Selection, usize) {
    optimize_with(inf, budget, criterion, &Progress::default())
}

/// [`optimize`], reporting its passes to `progress` as stage [`PASSES`]: the greedy cases, the
/// greedy channels, their exchange, then each alternation, of at most 3 + [`MAX_ROUNDS`]
/// (reported as all done when the alternation settles earlier).
pub fn optimize_with(
    inf: &Information,
    budget: &Budget,
    criterion: Criterion,
    progress: &Progress,
) -> (Selection, usize) {
    let total = 3 + MAX_ROUNDS;
    progress.report(PASSES, 0, total);
    let all: Vec<usize> = (0..inf.n_channels() - inf.n_fixed).collect();
    let mut cases = greedy_cases(inf, &all, budget.cases, criterion);
    progress.report(PASSES, 1, total);
    let mut channels = greedy_channels(inf, &cases, budget, criterion);
    progress.report(PASSES, 2, total);
    exchange_channels(inf, &mut channels, &cases, criterion);
    progress.report(PASSES, 3, total);
    let mut rounds = 0;
    while rounds < MAX_ROUNDS {
        rounds += 1;
        let moved = exchange_cases(inf, &channels, &mut cases, criterion)
            + exchange_channels(inf, &mut channels, &cases, criterion);
        if moved == 0 {
            break;
        }
        progress.report(PASSES, 3 + rounds, total);
    }
    progress.report(PASSES, total, total);
    channels.sort_unstable();
    cases.sort_unstable();
    (Selection { channels, cases }, rounds)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rank_one_updates_give_the_cholesky_factor_of_the_sum() {
        // I = 2·1 + Σ_r a_r a_rᵀ for three fixed rows; compare with nalgebra's factor.
        let rows = [[1.0, -2.0, 0.5], [0.0, 3.0, 1.0], [4.0, 0.25, -1.0]];
        let mut L = Mat::<f64>::identity(3, 3) * faer::Scale(2f64.sqrt());
        let mut m = nalgebra::DMatrix::<f64>::identity(3, 3) * 2.0;
        for r in rows {
            chol_update(&mut L, &mut r.clone());
            let a = nalgebra::DVector::from_row_slice(&r);
            m += &a * a.transpose();
        }
        let l = m.clone().cholesky().unwrap().l();
        for i in 0..3 {
            for j in 0..3 {
                let want = if j <= i { l[(i, j)] } else { 0.0 };
                assert!(
                    (L[(i, j)] - want).abs() <= 1e-13,
                    "L[{i}][{j}] = {} vs {want}",
                    L[(i, j)]
                );
            }
        }
        let det: f64 = m.determinant();
        assert!((score(&L, Criterion::D) - det.ln()).abs() <= 1e-12);
        let inv = m.clone().try_inverse().unwrap();
        assert!((score(&L, Criterion::A) + inv.trace()).abs() <= 1e-12);
        // The determinant lemma's D gain equals ln det after the rank-one updates.
        let inf = Information {
            names: vec!["a".into(), "b".into(), "c".into()],
            channels: vec![],
            n_fixed: 0,
            cases: vec!["one".into(), "two".into()],
            rows: vec![
                Mat::from_fn(1, 3, |_, j| rows[0][j]),
                Mat::from_fn(1, 3, |_, j| rows[1][j]),
            ],
            response: vec![],
            sigma: vec![],
        };
        let mut M = L.clone();
        add_rows(&mut M, &inf, &[0], &[0, 1]);
        let lemma = score(&L, Criterion::D) + d_gain(&L, &inf, 0, &[0, 1]);
        assert!(
            (lemma - score(&M, Criterion::D)).abs() <= 1e-12,
            "{lemma} vs {}",
            score(&M, Criterion::D)
        );
        let lmin = m.symmetric_eigenvalues().min();
        assert!((score(&L, Criterion::E) - lmin).abs() <= 1e-12 * lmin.abs().max(1.0));
    }
}
