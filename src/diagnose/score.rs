//! Efficient-score (Rao / Lagrange-multiplier) tests at the fitted baseline, in whitened
//! form: r = L⁻¹(y − h(k̂)), J = L⁻¹ ∂h/∂k, M = I − J(JᵀJ)⁻¹Jᵀ, and for a candidate with
//! C = L⁻¹ ∂h/∂d: s = Cᵀr, F = CᵀMC, T = sᵀF⁺s ~ χ²(rank F) under "no effect".
//! The family-wise threshold over the whole library is calibrated by Monte Carlo on
//! r* = M z (the min-p over all locations), since locations within a family are correlated.
#![allow(non_snake_case)]

use crate::stats::{chi2_log_sf, chi2_sf};
use faer::Mat;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// Projected, whitened candidate with its score-test quantities.
#[derive(Debug, Clone)]
pub struct Scored {
    /// The candidate's index in the library.
    pub index: usize,
    /// M C (n x q) for the candidates the ranking reads it for (`ranking_top` best and each
    /// family's best, filled by [`super::screen::screen`]); 0 x q for every other one (and
    /// always as [`score`] returns it): the projections of a large library are gigabytes, and
    /// no later stage reads the others. [`project`] of the whitened columns recomputes it.
    pub MC: Mat<f64>,
    /// rank F, the number of directions kept: the test's degrees of freedom.
    pub rank: usize,
    /// Score statistic T = sᵀF⁺s.
    pub statistic: f64,
    /// Uncalibrated p of T against χ²(rank).
    pub p_raw: f64,
    /// ln p_raw, finite where p_raw underflows (used to break ties at the calibration floor).
    pub log_p: f64,
    /// F⁺ s (expected size) and the standard deviations from F⁺.
    pub size: Vec<f64>,
    /// Standard deviation of each entry of `size`, √ of F⁺'s diagonal.
    pub size_std: Vec<f64>,
    /// Eigenvalues of (CᵀC)⁻¹F: share of each direction the joint parameters cannot absorb.
    pub unabsorbed: Vec<f64>,
    /// Orthonormal basis of the column space of MC (n x rank), U of its thin SVD on the kept
    /// directions: T = ‖basisᵀ r‖² (basisᵀ = Λ^{-1/2} Vᵀ (MC)ᵀ). After
    /// [`super::screen::screen`], only the candidates the ranking reads keep it (as `MC`);
    /// every other one has a 0 x 0 basis (read by the Monte Carlo calibration while scored).
    pub basis: Mat<f64>,
    /// Log Bayes factor of the effect under the Gaussian prior d ~ N(0, τ²) on the linearized
    /// model.
    pub log_bayes_factor: f64,
    /// Whether the candidate could be tested.
    pub status: Status,
}

/// Whether a candidate can be score-tested with the design.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Status {
    /// The candidate has sensitivity that the joint parameters do not entirely absorb: its test is
    /// computed.
    Testable,
    /// No sensitivity at the given sensors.
    NoSensitivity,
    /// The joint parameters absorb it entirely.
    Absorbed,
}

/// An orthonormal basis Q of the column space of Jw (n x p): M x = x − Q Qᵀ x.
pub fn projector_basis(Jw: &Mat<f64>) -> Mat<f64> {
    // The left singular vectors of the directions the fit moves in: a zero column (a parameter
    // not fitted) or a numerically null combination (eigenvalue ratio at most
    // NOT_IDENTIFIABLE) spans nothing, where a plain QR would give it an arbitrary direction.
    let Ok(svd) = Jw.thin_svd() else {
        return Jw.qr().compute_thin_Q();
    };
    let S = svd.S().column_vector();
    let hi = (0..S.nrows()).map(|i| S[i]).fold(0.0f64, f64::max);
    let keep: Vec<usize> = (0..S.nrows())
        .filter(|&i| hi > 0.0 && (S[i] / hi).powi(2) > crate::identify::covariance::NOT_IDENTIFIABLE)
        .collect();
    Mat::<f64>::from_fn(Jw.nrows(), keep.len(), |i, a| svd.U()[(i, keep[a])])
}

/// The part of the columns of X orthogonal to the orthonormal Q: M X = X − Q (Qᵀ X).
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
        MC: Mat::zeros(0, q),
        rank: 0,
        statistic: 0.0,
        p_raw: 1.0,
        log_p: 0.0,
        size: vec![0.0; q],
        size_std: vec![0.0; q],
        unabsorbed: vec![],
        basis: Mat::zeros(n, 0),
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
        basis.col_mut(row).copy_from(U.col(k));
        // Gaussian prior d ~ N(0, τ² I) on the linearized model: log marginal-likelihood ratio.
        let t2 = prior * prior;
        lbf += -0.5 * (1.0 + t2 * lam[k]).ln() + 0.5 * vs * vs / (lam[k] + 1.0 / t2);
    }
    // Unabsorbed share: generalized eigenvalues of F against CᵀC on CᵀC's range. With
    // C = U_c Σ_c V_cᵀ and P = V_c Σ_c⁻¹ they are the squared singular values of (MC) P.
    let unabsorbed = match values_and_right_vectors(Cw) {
        Some((cs, cv)) => {
            let gk: Vec<usize> = (0..cs.len()).filter(|&i| cs[i] * cs[i] > 1e-12 * gmax).collect();
            let P = Mat::<f64>::from_fn(q, gk.len(), |i, j| cv[(i, gk[j])] / cs[gk[j]]);
            let H = &MC * &P;
            // Only H's singular values are needed, not its vectors.
            match H.singular_values() {
                Ok(hs) => {
                    let mut u: Vec<f64> = hs.iter().map(|&h| (h * h).clamp(0.0, 1.0)).collect();
                    u.sort_by(|a, b| a.total_cmp(b));
                    u
                }
                Err(_) => vec![],
            }
        }
        None => vec![],
    };
    Scored {
        index,
        MC: Mat::zeros(0, q),
        rank: keep.len(),
        statistic: T,
        p_raw: chi2_sf(T, keep.len()),
        log_p: chi2_log_sf(T, keep.len()),
        size,
        size_std: size_var.iter().map(|v| v.sqrt()).collect(),
        unabsorbed,
        basis,
        log_bayes_factor: lbf,
        status: Status::Testable,
    }
}

/// Singular values and right singular vectors (thin) of `A`, without its left ones (an n x q
/// candidate's U is n x q and not needed for the unabsorbed shares); None when the
/// decomposition fails.
fn values_and_right_vectors(A: &Mat<f64>) -> Option<(Vec<f64>, Mat<f64>)> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::svd::{svd, svd_scratch, ComputeSvdVectors};
    let (m, n) = (A.nrows(), A.ncols());
    let size = m.min(n);
    let mut S = faer::diag::Diag::<f64>::zeros(size);
    let mut V = Mat::<f64>::zeros(n, size);
    let par = faer::Par::Seq;
    let mut mem = MemBuffer::new(svd_scratch::<f64>(
        m,
        n,
        ComputeSvdVectors::No,
        ComputeSvdVectors::Thin,
        par,
        Default::default(),
    ));
    let stack = MemStack::new(&mut mem);
    svd(
        A.as_ref(),
        S.as_mut(),
        None,
        Some(V.as_mut()),
        par,
        stack,
        Default::default(),
    )
    .ok()?;
    let sv = S.column_vector();
    Some(((0..size).map(|i| sv[i]).collect(), V))
}

/// Monte Carlo null distribution of the minimum raw p-value over `scored` (testable ones),
/// with r* = M z; returns the sorted minima ([`NullMinP`] with every candidate added at once).
pub fn null_min_p(scored: &[Scored], Q: &Mat<f64>, n: usize, draws: usize, seed: u64) -> Vec<f64> {
    let mut null = NullMinP::new(Q, n, draws, seed);
    null.add(scored);
    null.sorted_minima()
}

/// The Monte Carlo calibration, accumulated over the library in parts, so that each
/// candidate's basis is read once, when it is scored, and need not be kept: the draws
/// r* = M z (n x draws, z standard normal from `seed`) and, per rank k, the largest T of that
/// rank in each draw so far.
///
/// p = P(χ²_k > T) falls with T for each k, so per draw only the largest T of each rank
/// matters: one survival-function evaluation per rank and draw, not per candidate. The
/// statistics T_i = ‖basis_iᵀ r*‖² of all candidates of one rank in a part come from one matrix
/// product per block of `MC_BLOCK` stacked basis columns (Bᵀ R for every draw at once), so the
/// work per candidate is a share of a GEMM and the memory is one block, whatever the library
/// size. The maxima do not depend on how the library is split into parts.
pub struct NullMinP {
    R: Mat<f64>,
    best: std::collections::BTreeMap<usize, Vec<f64>>,
}

impl NullMinP {
    /// The null residuals r* = M z of `draws` standard normal z (seeded by `seed`), with M from the
    /// basis Q of the n readings' fitted directions.
    pub fn new(Q: &Mat<f64>, n: usize, draws: usize, seed: u64) -> NullMinP {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let Z = Mat::<f64>::from_fn(n, draws, |_, _| StandardNormal.sample(&mut rng));
        NullMinP {
            R: project(Q, &Z),
            best: Default::default(),
        }
    }

    /// Add the testable candidates of `scored` (their bases) to the per-rank maxima.
    pub fn add(&mut self, scored: &[Scored]) {
        let (n, draws) = (self.R.nrows(), self.R.ncols());
        let mut by_rank: std::collections::BTreeMap<usize, Vec<&Scored>> = std::collections::BTreeMap::new();
        for sc in scored.iter().filter(|s| s.status == Status::Testable) {
            by_rank.entry(sc.rank).or_default().push(sc);
        }
        for (&k, group) in &by_rank {
            let best = self.best.entry(k).or_insert_with(|| vec![0.0; draws]);
            let per_block = (MC_BLOCK / k).max(1);
            for chunk in group.chunks(per_block) {
                let B = Mat::<f64>::from_fn(n, k * chunk.len(), |a, c| chunk[c / k].basis[(a, c % k)]);
                let G = B.transpose() * &self.R;
                for (d, b) in best.iter_mut().enumerate() {
                    let col = G.col(d);
                    for c in 0..chunk.len() {
                        let t: f64 = (k * c..k * (c + 1)).map(|i| col[i] * col[i]).sum();
                        if t > *b {
                            *b = t;
                        }
                    }
                }
            }
        }
    }

    /// The minimum raw p over every candidate added, per draw, sorted.
    pub fn sorted_minima(&self) -> Vec<f64> {
        let mut minp = vec![1.0f64; self.R.ncols()];
        for (&k, best) in &self.best {
            for (m, &t) in minp.iter_mut().zip(best) {
                *m = m.min(chi2_sf(t, k));
            }
        }
        minp.sort_by(|a, b| a.total_cmp(b));
        minp
    }
}

/// Stacked basis columns per matrix product of the Monte Carlo calibration.
const MC_BLOCK: usize = 1024;

/// The whole-family score test: T = sᵀF⁺s for the family's projected columns A = [M C_1 ...
/// M C_m] stacked (`mcs`, each n x q_i), with the rank counted as [`score`] counts it (squared
/// singular values above 1e-8 of `gmax`, the largest squared column norm of the unprojected
/// whitened columns). Returns (T, rank, p_raw); (0, 0, 1) when nothing is left.
///
/// A is never formed: its transpose is reduced block by block by a tall-skinny QR (Aᵀ = Q̃R,
/// each block of at most max(n, 64) columns stacked under the running R and refactored), so
/// memory is O(n²) and time O(n² · columns) for any family size. A = Rᵀ Q̃ᵀ has the singular
/// values of R and its left singular vectors are R's right ones, u_k; with s = Aᵀr,
/// T = Σ_k (u_kᵀ r)² over the kept directions, the same statistic as [`score`] on A.
///
/// A family with more columns than the projected space has dimensions (n − p, p = `Q`'s
/// columns) often spans all of it: once the running R has n − p singular values above the
/// threshold, the kept subspace is range(M) whatever columns follow (adding columns only raises
/// singular values, and none can exceed range(M)), so T = ‖M r‖² with rank n − p, and the
/// remaining columns are not read. The check costs one singular-value decomposition of R
/// after blocks 1, 2, 4, 8, ... (once R has n − p rows).
pub fn family_statistic(mcs: &[&Mat<f64>], gmax: f64, Q: &Mat<f64>, r: &Mat<f64>) -> (f64, usize, f64) {
    let energy: f64 = mcs.iter().map(|m| m.squared_norm_l2()).sum();
    if !energy.is_finite() {
        return (0.0, 0, 1.0);
    }
    let cols = stacked_columns(mcs);
    let n = r.nrows();
    family_statistic_of(cols.len(), gmax, Q, r, |range| {
        Mat::from_fn(n, range.len(), |a, j| {
            let (c, q) = cols[range.start + j];
            mcs[c][(a, q)]
        })
    })
}

/// [`family_statistic`] from the family's *whitened* columns C_i (`ws`), each block of them
/// projected (M C = C − Q(QᵀC)) only when the reduction reads it, so that no projected copy of
/// the family is ever held (the screening keeps the whitened library only); `gmax` is their
/// largest squared column norm, as [`score`] takes it. The same statistic as
/// [`family_statistic`] on the projected columns, up to rounding.
pub fn family_statistic_whitened(ws: &[&Mat<f64>], Q: &Mat<f64>, r: &Mat<f64>) -> (f64, usize, f64) {
    let gmax = ws
        .iter()
        .flat_map(|w| (0..w.ncols()).map(move |j| w.col(j).squared_norm_l2()))
        .fold(0.0f64, f64::max);
    let energy: f64 = ws.iter().map(|w| w.squared_norm_l2()).sum();
    if !energy.is_finite() {
        return (0.0, 0, 1.0);
    }
    let cols = stacked_columns(ws);
    let n = r.nrows();
    family_statistic_of(cols.len(), gmax, Q, r, |range| {
        let X = Mat::from_fn(n, range.len(), |a, j| {
            let (c, q) = cols[range.start + j];
            ws[c][(a, q)]
        });
        project(Q, &X)
    })
}

/// (matrix, column) of every column of `ms`, stacked in order.
fn stacked_columns(ms: &[&Mat<f64>]) -> Vec<(usize, usize)> {
    ms.iter()
        .enumerate()
        .flat_map(|(c, m)| (0..m.ncols()).map(move |q| (c, q)))
        .collect()
}

/// The reduction of [`family_statistic`] on `ncols` stacked projected columns, read in blocks:
/// `block_of(range)` returns the projected columns `range` (n x range.len()).
fn family_statistic_of(
    ncols: usize,
    gmax: f64,
    Q: &Mat<f64>,
    r: &Mat<f64>,
    block_of: impl Fn(std::ops::Range<usize>) -> Mat<f64>,
) -> (f64, usize, f64) {
    let n = r.nrows();
    let full = n.saturating_sub(Q.ncols());
    let none = (0.0, 0, 1.0);
    if !(gmax.is_finite() && gmax > 0.0) {
        return none;
    }
    let block = n.max(64);
    let mut R = Mat::<f64>::zeros(0, n);
    let mut next_check = 1;
    for b in 0..ncols.div_ceil(block) {
        let range = b * block..ncols.min((b + 1) * block);
        let m = R.nrows();
        let P = block_of(range.clone());
        let S = Mat::<f64>::from_fn(m + range.len(), n, |i, j| if i < m { R[(i, j)] } else { P[(j, i - m)] });
        R = S.qr().thin_R().to_owned();
        // Checked after blocks 1, 2, 4, 8, ... of those that reach n − p rows: at most a
        // logarithmic number of extra decompositions.
        if full > 0 && R.nrows() >= full && (b + 1) * block < ncols && b + 1 >= next_check {
            next_check = 2 * (b + 1);
            let above = R
                .singular_values()
                .map(|sv| sv.iter().filter(|&&x| x * x > 1e-8 * gmax).count())
                .unwrap_or(0);
            if above >= full {
                let Mr = project(Q, r);
                let T = Mr.squared_norm_l2();
                return (T, full, chi2_sf(T, full));
            }
        }
    }
    // Singular values of R and its right singular vectors only (R's left ones are not needed).
    let Some((sv, V)) = values_and_right_vectors(&R) else {
        return none;
    };
    let keep: Vec<usize> = (0..sv.len()).filter(|&i| sv[i] * sv[i] > 1e-8 * gmax).collect();
    if keep.is_empty() {
        return none;
    }
    let T: f64 = keep
        .iter()
        .map(|&k| {
            let u = V.col(k);
            let ur: f64 = (0..n).map(|a| u[a] * r[(a, 0)]).sum();
            ur * ur
        })
        .sum();
    (T, keep.len(), chi2_sf(T, keep.len()))
}

/// Calibrated p: P_null(min p ≤ p), with the +1 rule so it is never zero.
pub fn calibrated(p: f64, null_sorted: &[f64]) -> f64 {
    let count = null_sorted.partition_point(|&x| x <= p);
    (1 + count) as f64 / (1 + null_sorted.len()) as f64
}

/// Largest canonical correlation between two projected candidates.
/// How far `b` can reproduce `a`'s fitted change: the cosine of the angle between a's
/// fitted signature s = M C d̂ (the joint parameters projected out) and the column space of
/// b's, ‖basis_bᵀ s‖ / ‖s‖ (1: b's sensitivities span exactly what a does to the readings).
/// Stricter than [`canonical_correlation`], which any one direction of two many-parameter
/// families can reach; NaN when either is undefined.
pub fn signature_cosine(a: &Scored, b: &Scored) -> f64 {
    if a.rank == 0 || b.rank == 0 || a.MC.nrows() != b.basis.nrows() || a.size.len() != a.MC.ncols() {
        return 0.0;
    }
    let d = Mat::<f64>::from_fn(a.size.len(), 1, |i, _| a.size[i]);
    let sig = &a.MC * d;
    let norm = sig.norm_l2();
    if norm.is_nan() || norm <= 0.0 {
        return f64::NAN;
    }
    ((b.basis.transpose() * &sig).norm_l2() / norm).min(1.0)
}

/// Canonical correlation of two candidates' projected signals: the largest singular value of the
/// product of their orthonormal bases (0 when either has rank 0).
pub fn canonical_correlation(a: &Scored, b: &Scored) -> f64 {
    if a.rank == 0 || b.rank == 0 {
        return 0.0;
    }
    let X = a.basis.transpose() * &b.basis;
    // An SVD that does not converge (a basis with non-finite entries) leaves the correlation
    // undefined: NaN, which never reaches the cluster threshold, rather than a panic.
    let Ok(s) = X.singular_values() else {
        return f64::NAN;
    };
    s.iter().copied().fold(0.0f64, f64::max).min(1.0)
}
