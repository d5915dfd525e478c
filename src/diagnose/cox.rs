//! Cox's test of non-nested refits (Cox 1961, 1962), by a parametric bootstrap in the
//! refits' tangent spaces: is refit B's fit worse than the best of the refits by more than it
//! would be were B the truth and the best then picked among all of them?
//!
//! In whitened coordinates, with each refit c's residual r_c at its optimum and Q_c an
//! orthonormal basis of its Jacobian's column space (joint and effect parameters together),
//! B's fitted mean is μ_b = ỹ − r_b. Data drawn under B, ỹ* = μ_b + e with e ~ N(0, I), refit
//! by each model to first order about its own optimum (Q_cᵀ r_c = 0 there), leave
//!
//!   χ²_c* = ‖P⊥_c (d_c + e)‖²,   d_c = μ_b − μ_c = r_c − r_b   (d_b = 0),
//!
//! and Δ* = χ²_b* − min_c χ²_c*. The observed Δ = χ²_b − min_c χ²_c is compared with that
//! distribution: p = (1 + #{Δ* ≥ Δ}) / (draws + 1). A small p rejects B: its fit falls behind
//! the best by more than the noise would put it there were B true. The minimum over every refit
//! in both Δ and Δ* accounts for the choice of the best among many (against one fixed
//! alternative the test would be anti-conservative: the best of fourteen fits is lower than any
//! one of them). Unlike Vuong's test (`adapt::vuong`), whose variance is the spread of the
//! pointwise log-likelihood ratios, the spread here is that of the noise under B: a misfit
//! concentrated in one or two readings is as telling as one spread over all. Exact for linear
//! models (tested against least-squares refits of bootstrap data drawn from B); for the frame's
//! refits, a first-order approximation about each optimum.
#![allow(non_snake_case)]

use faer::Mat;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// One refit as the test sees it: its whitened residual at the optimum and an orthonormal
/// basis of its whitened Jacobian's column space.
#[derive(Debug, Clone, Copy)]
pub struct Fitted<'a> {
    /// The refit's whitened residual at its optimum, one per reading.
    pub r: &'a [f64],
    /// An orthonormal basis of the refit's whitened Jacobian's column space (readings x rank).
    pub Q: &'a Mat<f64>,
}

/// The bootstrap p-value of refit `b` among `fits` (module doc); None where the inputs do not
/// match (lengths, bases of another row count), `b` is out of range or `draws` is 0.
pub fn bootstrap_p(b: usize, fits: &[Fitted<'_>], draws: usize, seed: u64) -> Option<f64> {
    let rb = fits.get(b)?.r;
    let n = rb.len();
    if n == 0 || draws == 0 || fits.iter().any(|f| f.r.len() != n || f.Q.nrows() != n) {
        return None;
    }
    let chi2 = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let best = fits.iter().map(|f| chi2(f.r)).fold(f64::INFINITY, f64::min);
    let observed = chi2(rb) - best;
    let d: Vec<Vec<f64>> = fits
        .iter()
        .map(|f| f.r.iter().zip(rb).map(|(c, b)| c - b).collect())
        .collect();
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    // Draws in blocks, so that each Q_cᵀ (d_c + E) is one matrix product.
    const BLOCK: usize = 256;
    let mut exceed = 0usize;
    let mut done = 0usize;
    while done < draws {
        let m = BLOCK.min(draws - done);
        let E = Mat::<f64>::from_fn(n, m, |_, _| StandardNormal.sample(&mut rng));
        let mut chi2_b = vec![0.0; m];
        let mut chi2_min = vec![f64::INFINITY; m];
        for (c, f) in fits.iter().enumerate() {
            let D = Mat::<f64>::from_fn(n, m, |i, j| d[c][i] + E[(i, j)]);
            let QD = f.Q.transpose() * &D;
            for j in 0..m {
                let all: f64 = (0..n).map(|i| D[(i, j)] * D[(i, j)]).sum();
                let fit: f64 = (0..QD.nrows()).map(|a| QD[(a, j)] * QD[(a, j)]).sum();
                let x = all - fit;
                if c == b {
                    chi2_b[j] = x;
                }
                chi2_min[j] = chi2_min[j].min(x);
            }
        }
        exceed += (0..m).filter(|&j| chi2_b[j] - chi2_min[j] >= observed).count();
        done += m;
    }
    Some((1 + exceed) as f64 / (draws + 1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::linalg::solvers::SolveLstsq;

    /// Residual of the least-squares fit of y by the columns of X (QR, no normal equations).
    fn residual(X: &Mat<f64>, y: &[f64]) -> Vec<f64> {
        let Y = Mat::<f64>::from_fn(y.len(), 1, |i, _| y[i]);
        let beta = X.qr().solve_lstsq(&Y);
        let fit = X * &beta;
        (0..y.len()).map(|i| y[i] - fit[(i, 0)]).collect()
    }

    fn chi2(r: &[f64]) -> f64 {
        r.iter().map(|v| v * v).sum()
    }

    /// Three linear models sharing a common part J and differing in one column each; readings
    /// with a mix of the effects, so that none fits exactly. The p-value from the projections
    /// must match the one from refitting every model by least squares to data drawn from B's fit
    /// and taking the best (an independent route: no projection formula), within Monte Carlo
    /// error, for each model as B.
    #[test]
    fn the_projection_form_matches_refits_of_data_drawn_from_b() {
        let n = 40;
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let mut z = || -> f64 { StandardNormal.sample(&mut rng) };
        let J = Mat::<f64>::from_fn(n, 3, |_, _| z());
        let c0: Vec<f64> = (0..n).map(|_| z()).collect();
        let c1: Vec<f64> = (0..n).map(|i| 0.8 * c0[i] + 0.6 * z()).collect();
        let c2: Vec<f64> = (0..n).map(|i| 0.5 * c0[i] + 0.87 * z()).collect();
        let with = |c: &[f64]| Mat::<f64>::from_fn(n, 4, |i, j| if j < 3 { J[(i, j)] } else { c[i] });
        let X = [with(&c0), with(&c1), with(&c2)];
        let Q: Vec<Mat<f64>> = X.iter().map(|x| x.qr().compute_thin_Q()).collect();
        let y: Vec<f64> = (0..n).map(|i| 2.5 * (0.6 * c0[i] + 0.4 * c1[i]) + z()).collect();
        let r: Vec<Vec<f64>> = X.iter().map(|x| residual(x, &y)).collect();
        let fits: Vec<Fitted<'_>> = (0..3).map(|c| Fitted { r: &r[c], Q: &Q[c] }).collect();
        let best = r.iter().map(|x| chi2(x)).fold(f64::INFINITY, f64::min);
        let draws = 3000;
        let mut rng2 = rand::rngs::StdRng::seed_from_u64(100);
        for b in 0..3 {
            let p = bootstrap_p(b, &fits, draws, 1 + b as u64).unwrap();
            let obs = chi2(&r[b]) - best;
            let mut exceed = 0;
            for _ in 0..draws {
                let ys: Vec<f64> = (0..n)
                    .map(|i| y[i] - r[b][i] + <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut rng2))
                    .collect();
                let c: Vec<f64> = X.iter().map(|x| chi2(&residual(x, &ys))).collect();
                if c[b] - c.iter().copied().fold(f64::INFINITY, f64::min) >= obs {
                    exceed += 1;
                }
            }
            let q = (1 + exceed) as f64 / (draws + 1) as f64;
            // Two independent estimates of one probability: 4 binomial standard errors.
            let se = (q.max(p) * (1.0 - q.min(p)) / draws as f64).sqrt();
            assert!(
                (p - q).abs() <= 4.0 * se + 2.0 / draws as f64,
                "model {b}: {p} vs {q} (se {se})"
            );
        }
    }

    /// The blind spot Vuong's test has: B worse only in one reading, by a lot. The bootstrap
    /// rejects it (p at its floor); the best refit itself is never rejected (Δ = 0 ≤ every Δ*).
    #[test]
    fn a_misfit_in_one_reading_is_significant() {
        let n = 60;
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let mut z = || -> f64 { StandardNormal.sample(&mut rng) };
        let ra: Vec<f64> = (0..n).map(|_| z()).collect();
        let mut rb = ra.clone();
        rb[5] += 140.0;
        let Q = Mat::<f64>::zeros(n, 0);
        let fits = [Fitted { r: &ra, Q: &Q }, Fitted { r: &rb, Q: &Q }];
        let p = bootstrap_p(1, &fits, 2000, 1).unwrap();
        assert!(p <= 1.0 / 2001.0 + 1e-12, "{p}");
        assert_eq!(bootstrap_p(0, &fits, 2000, 1), Some(1.0));
        let short = [Fitted { r: &ra, Q: &Q }, Fitted { r: &rb[..10], Q: &Q }];
        assert!(bootstrap_p(0, &short, 100, 1).is_none());
        assert!(bootstrap_p(2, &fits, 100, 1).is_none());
    }
}
