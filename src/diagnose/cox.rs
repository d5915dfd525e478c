//! Cox's test of two non-nested refits (Cox 1961, 1962), by a parametric bootstrap in the
//! refits' tangent spaces: is the alternative B's fit worse than the adopted A's by more than it
//! would be were B the truth?
//!
//! In whitened coordinates, with the refits' residuals r_a, r_b at their optima and Q_a, Q_b
//! orthonormal bases of their Jacobians' column spaces (joint and effect parameters together),
//! B's fitted mean is μ_b = ỹ − r_b. Data drawn under B, ỹ* = μ_b + e with e ~ N(0, I), refit
//! by each model to first order about its own optimum (Q_aᵀ r_a = 0 there), leave
//!
//!   χ²_b* = ‖P⊥_b e‖²,   χ²_a* = ‖P⊥_a (d + e)‖²,   d = μ_b − μ_a = r_a − r_b,
//!
//! and Δ* = χ²_b* − χ²_a*. The observed Δ = χ²_b − χ²_a is compared with that distribution:
//! p = (1 + #{Δ* ≥ Δ}) / (draws + 1). A small p rejects B: its fit falls behind A's by more than
//! the noise would put it there were B true. Unlike Vuong's test (`adapt::vuong`), whose variance
//! is the spread of the pointwise log-likelihood ratios, the spread here is that of the noise
//! under B: a misfit concentrated in one or two readings is as telling as one spread over all.
//! Exact for linear models (tested against refits by least squares of bootstrap data drawn
//! from B); for the frame's refits, a first-order approximation about each optimum.
#![allow(non_snake_case)]

use faer::Mat;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// The bootstrap p-value of B against the adopted A (module doc); None where the inputs do not
/// match (lengths, bases of another row count) or `draws` is 0.
pub fn bootstrap_p(r_a: &[f64], Q_a: &Mat<f64>, r_b: &[f64], Q_b: &Mat<f64>, draws: usize, seed: u64) -> Option<f64> {
    let n = r_a.len();
    if n == 0 || r_b.len() != n || Q_a.nrows() != n || Q_b.nrows() != n || draws == 0 {
        return None;
    }
    let chi2 = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let observed = chi2(r_b) - chi2(r_a);
    let d: Vec<f64> = r_a.iter().zip(r_b).map(|(a, b)| a - b).collect();
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    // Draws in blocks, so that Q_aᵀ E and Q_bᵀ E are matrix products.
    const BLOCK: usize = 256;
    let mut exceed = 0usize;
    let mut done = 0usize;
    while done < draws {
        let m = BLOCK.min(draws - done);
        let E = Mat::<f64>::from_fn(n, m, |_, _| StandardNormal.sample(&mut rng));
        let DE = Mat::<f64>::from_fn(n, m, |i, j| d[i] + E[(i, j)]);
        let QbE = Q_b.transpose() * &E;
        let QaDE = Q_a.transpose() * &DE;
        for j in 0..m {
            let e2: f64 = (0..n).map(|i| E[(i, j)] * E[(i, j)]).sum();
            let de2: f64 = (0..n).map(|i| DE[(i, j)] * DE[(i, j)]).sum();
            let pb: f64 = (0..QbE.nrows()).map(|a| QbE[(a, j)] * QbE[(a, j)]).sum();
            let pa: f64 = (0..QaDE.nrows()).map(|a| QaDE[(a, j)] * QaDE[(a, j)]).sum();
            let delta = (e2 - pb) - (de2 - pa);
            if delta >= observed {
                exceed += 1;
            }
        }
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

    fn basis(X: &Mat<f64>) -> Mat<f64> {
        X.qr().compute_thin_Q()
    }

    /// Two linear models sharing a common part J and differing in one column each; the data
    /// drawn from B with a given effect. The bootstrap p-value from the projections must match
    /// the one from refitting both models by least squares to data drawn from B's fit (an
    /// independent route: no projection formula), within Monte Carlo error.
    #[test]
    fn the_projection_form_matches_refits_of_data_drawn_from_b() {
        let n = 40;
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let mut z = || -> f64 { StandardNormal.sample(&mut rng) };
        let J = Mat::<f64>::from_fn(n, 3, |_, _| z());
        let ca: Vec<f64> = (0..n).map(|_| z()).collect();
        let cb: Vec<f64> = (0..n).map(|i| 0.8 * ca[i] + 0.6 * z()).collect();
        let with = |c: &[f64]| Mat::<f64>::from_fn(n, 4, |i, j| if j < 3 { J[(i, j)] } else { c[i] });
        let (Xa, Xb) = (with(&ca), with(&cb));
        for (size, seed) in [(2.0, 1u64), (4.0, 2), (6.0, 3)] {
            // Readings with a mix of both effects, so that neither fits exactly.
            let y: Vec<f64> = (0..n).map(|i| size * (0.5 * ca[i] + 0.5 * cb[i]) + z()).collect();
            let (ra, rb) = (residual(&Xa, &y), residual(&Xb, &y));
            let draws = 4000;
            let p = bootstrap_p(&ra, &basis(&Xa), &rb, &basis(&Xb), draws, seed).unwrap();
            // Independent: μ_b = y − r_b; draw ỹ* = μ_b + e, refit both by least squares.
            let obs: f64 = rb.iter().map(|v| v * v).sum::<f64>() - ra.iter().map(|v| v * v).sum::<f64>();
            let mut rng2 = rand::rngs::StdRng::seed_from_u64(100 + seed);
            let mut exceed = 0;
            for _ in 0..draws {
                let ys: Vec<f64> = (0..n)
                    .map(|i| y[i] - rb[i] + <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut rng2))
                    .collect();
                let da: f64 = residual(&Xa, &ys).iter().map(|v| v * v).sum();
                let db: f64 = residual(&Xb, &ys).iter().map(|v| v * v).sum();
                if db - da >= obs {
                    exceed += 1;
                }
            }
            let q = (1 + exceed) as f64 / (draws + 1) as f64;
            // Two independent estimates of one probability: 4 binomial standard errors.
            let se = (q.max(p) * (1.0 - q.min(p)) / draws as f64).sqrt();
            assert!(
                (p - q).abs() <= 4.0 * se + 2.0 / draws as f64,
                "size {size}: {p} vs {q} (se {se})"
            );
        }
    }

    /// The blind spot Vuong's test has: B worse only in one reading, by a lot. The bootstrap
    /// rejects it (p at its floor); a B equal to A is not rejected.
    #[test]
    fn a_misfit_in_one_reading_is_significant() {
        let n = 60;
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let mut z = || -> f64 { StandardNormal.sample(&mut rng) };
        let ra: Vec<f64> = (0..n).map(|_| z()).collect();
        let mut rb = ra.clone();
        rb[5] += 140.0;
        let Q = Mat::<f64>::zeros(n, 0);
        let p = bootstrap_p(&ra, &Q, &rb, &Q, 2000, 1).unwrap();
        assert!(p <= 1.0 / 2001.0 + 1e-12, "{p}");
        let same = bootstrap_p(&ra, &Q, &ra, &Q, 2000, 1).unwrap();
        assert!(same > 0.3, "{same}");
        assert!(bootstrap_p(&ra, &Q, &rb[..10], &Q, 100, 1).is_none());
    }
}
