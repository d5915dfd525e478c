//! Efficient-score (Rao / Lagrange-multiplier) tests at the fitted baseline, in whitened
//! form: r = L⁻¹(y − h(k̂)), J = L⁻¹ ∂h/∂k, M = I − J(JᵀJ)⁻¹Jᵀ, and for a candidate with
//! C = L⁻¹ ∂h/∂d: s = Cᵀr, F = CᵀMC, T = sᵀF⁺s ~ χ²(rank F) under "no effect".
//! The family-wise threshold over the whole library is calibrated by Monte Carlo on
//! r* = M z (the min-p over all locations), since locations within a family are correlated.
#![allow(non_snake_case)]

use super::effects::Candidate;
use crate::stats::{chi2_log_sf, chi2_sf};
use faer::Mat;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// Projected, whitened candidate with its score-test quantities.
#[derive(Debug, Clone)]
pub struct Scored {
    pub index: usize,
    /// M C (n x q).
    pub MC: Mat<f64>,
    pub rank: usize,
    pub statistic: f64,
    pub p_raw: f64,
    /// ln p_raw, finite where p_raw underflows (used to break ties at the calibration floor).
    pub log_p: f64,
    /// F⁺ s (expected size) and the standard deviations from F⁺.
    pub size: Vec<f64>,
    pub size_std: Vec<f64>,
    /// Eigenvalues of (CᵀC)⁻¹F: share of each direction the joint parameters cannot absorb.
    pub unabsorbed: Vec<f64>,
    /// Orthonormal basis of the column space of MC (n x rank).
    pub basis: Mat<f64>,
    /// Rows Λ^{-1/2} Vᵀ (MC)ᵀ: T = ‖W r‖².
    pub W: Mat<f64>,
    pub log_bayes_factor: f64,
    pub status: Status,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Testable,
    /// No sensitivity at the given sensors.
    NoSensitivity,
    /// The joint parameters absorb it entirely.
    Absorbed,
}

/// Q of a thin QR of Jw (n x p): M x = x − Q Qᵀ x.
pub fn projector_basis(Jw: &Mat<f64>) -> Mat<f64> {
    let qr = Jw.qr();
    qr.compute_thin_Q()
}

pub fn project(Q: &Mat<f64>, X: &Mat<f64>) -> Mat<f64> {
    X - Q * (Q.transpose() * X)
}

/// Score test of one whitened candidate `Cw` against the whitened residual `r`.
pub fn score(index: usize, Cw: &Mat<f64>, Q: &Mat<f64>, r: &Mat<f64>, prior: f64) -> Scored {
    let n = Cw.nrows();
    let q = Cw.ncols();
    let MC = project(Q, Cw);
    let cnorm = Cw.squared_norm_l2();
    let empty = |status| Scored {
        index,
        MC: MC.clone(),
        rank: 0,
        statistic: 0.0,
        p_raw: 1.0,
        log_p: 0.0,
        size: vec![0.0; q],
        size_std: vec![0.0; q],
        unabsorbed: vec![],
        basis: Mat::zeros(n, 0),
        W: Mat::zeros(0, n),
        log_bayes_factor: 0.0,
        status,
    };
    if cnorm.is_nan() || cnorm <= 0.0 || !cnorm.is_finite() {
        return empty(Status::NoSensitivity);
    }
    // F = (MC)ᵀ(MC) = V Σ² Vᵀ from the thin SVD MC = U Σ Vᵀ (F is never formed); a
    // decomposition that fails is reported as no usable sensitivity, not a panic.
    let Ok(svd) = MC.thin_svd() else {
        return empty(Status::NoSensitivity);
    };
    let sv = svd.S().column_vector();
    let m = sv.nrows();
    let lam: Vec<f64> = (0..m).map(|i| sv[i] * sv[i]).collect();
    let V = svd.V();
    let U = svd.U();
    // Rank relative to the unprojected signal: directions that keep less than 1e-8 of their
    // energy after projection are absorbed by the joint parameters.
    let gmax = (0..q).map(|j| Cw.col(j).squared_norm_l2()).fold(0.0f64, f64::max);
    let keep: Vec<usize> = (0..m).filter(|&i| lam[i] > 1e-8 * gmax).collect();
    if keep.is_empty() {
        return empty(Status::Absorbed);
    }
    let s = MC.transpose() * r;
    let mut T = 0.0;
    let mut W = Mat::<f64>::zeros(keep.len(), n);
    let mut basis = Mat::<f64>::zeros(n, keep.len());
    let mut size = vec![0.0; q];
    let mut size_var = vec![0.0; q];
    let mut lbf = 0.0;
    for (row, &k) in keep.iter().enumerate() {
        let v = V.col(k);
        let vs: f64 = (0..q).map(|i| v[i] * s[(i, 0)]).sum();
        T += vs * vs / lam[k];
        for i in 0..q {
            size[i] += v[i] * vs / lam[k];
            size_var[i] += v[i] * v[i] / lam[k];
        }
        // MC v_k / σ_k = u_k: the orthonormal basis of the projected signal.
        for a in 0..n {
            W[(row, a)] = U[(a, k)];
            basis[(a, row)] = U[(a, k)];
        }
        // Gaussian prior d ~ N(0, τ² I) on the linearized model: log marginal-likelihood ratio.
        let t2 = prior * prior;
        lbf += -0.5 * (1.0 + t2 * lam[k]).ln() + 0.5 * vs * vs / (lam[k] + 1.0 / t2);
    }
    // Unabsorbed share: generalized eigenvalues of F against CᵀC on CᵀC's range. With
    // C = U_c Σ_c V_cᵀ and P = V_c Σ_c⁻¹ they are the squared singular values of (MC) P.
    let unabsorbed = match Cw.thin_svd() {
        Ok(c) => {
            let cs = c.S().column_vector();
            let gk: Vec<usize> = (0..cs.nrows()).filter(|&i| cs[i] * cs[i] > 1e-12 * gmax).collect();
            let P = Mat::<f64>::from_fn(q, gk.len(), |i, j| c.V()[(i, gk[j])] / cs[gk[j]]);
            let H = &MC * &P;
            match H.thin_svd() {
                Ok(h) => {
                    let hs = h.S().column_vector();
                    let mut u: Vec<f64> = (0..hs.nrows()).map(|i| (hs[i] * hs[i]).clamp(0.0, 1.0)).collect();
                    u.sort_by(|a, b| a.total_cmp(b));
                    u
                }
                Err(_) => vec![],
            }
        }
        Err(_) => vec![],
    };
    Scored {
        index,
        MC,
        rank: keep.len(),
        statistic: T,
        p_raw: chi2_sf(T, keep.len()),
        log_p: chi2_log_sf(T, keep.len()),
        size,
        size_std: size_var.iter().map(|v| v.sqrt()).collect(),
        unabsorbed,
        basis,
        W,
        log_bayes_factor: lbf,
        status: Status::Testable,
    }
}

/// Monte Carlo null distribution of the minimum raw p-value over `scored` (testable ones),
/// with r* = M z; returns the sorted minima.
pub fn null_min_p(scored: &[Scored], Q: &Mat<f64>, n: usize, draws: usize, seed: u64) -> Vec<f64> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let Z = Mat::<f64>::from_fn(n, draws, |_, _| StandardNormal.sample(&mut rng));
    let R = project(Q, &Z);
    // p = P(χ²_k > T) falls with T for each k, so per draw only the largest T of each rank
    // matters: one survival-function evaluation per rank and draw instead of per candidate.
    let mut max_t: std::collections::BTreeMap<usize, Vec<f64>> = std::collections::BTreeMap::new();
    for sc in scored.iter().filter(|s| s.status == Status::Testable) {
        let WR = &sc.W * &R;
        let best = max_t.entry(sc.rank).or_insert_with(|| vec![0.0; draws]);
        for (d, b) in best.iter_mut().enumerate() {
            let t: f64 = (0..WR.nrows()).map(|i| WR[(i, d)] * WR[(i, d)]).sum();
            if t > *b {
                *b = t;
            }
        }
    }
    let mut minp = vec![1.0f64; draws];
    for (&k, best) in &max_t {
        for (m, &t) in minp.iter_mut().zip(best) {
            *m = m.min(chi2_sf(t, k));
        }
    }
    minp.sort_by(|a, b| a.total_cmp(b));
    minp
}

/// Calibrated p: P_null(min p ≤ p), with the +1 rule so it is never zero.
pub fn calibrated(p: f64, null_sorted: &[f64]) -> f64 {
    let count = null_sorted.partition_point(|&x| x <= p);
    (1 + count) as f64 / (1 + null_sorted.len()) as f64
}

/// Largest canonical correlation between two projected candidates.
pub fn canonical_correlation(a: &Scored, b: &Scored) -> f64 {
    if a.rank == 0 || b.rank == 0 {
        return 0.0;
    }
    let X = a.basis.transpose() * &b.basis;
    let s = X.singular_values().expect("svd");
    s.iter().copied().fold(0.0f64, f64::max).min(1.0)
}

/// The candidate as seen by the score test: its whitened columns.
pub fn whiten(c: &Candidate, problem: &crate::identify::Problem<'_>) -> Mat<f64> {
    problem.whiten(c.C.clone())
}
