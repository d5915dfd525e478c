//! Gauss-Newton (paper Eq. 11): linearize U_m ≈ U(k) + (∂U/∂k) Δk and solve Eq. (8) with
//! ∂U/∂k for X and V_m for V_e. A step that leaves the admissible set (a non-positive
//! spring, an indefinite coupled matrix) or raises the objective is halved, and the
//! damping is recorded.
#![allow(non_snake_case)]

use super::covariance::IterRecord;
use super::Problem;
use crate::Error;
use faer::linalg::solvers::SolveLstsq;
use faer::Mat;

/// Weighted least-squares solve of Jw Δ = r with columns scaled by `scale`.
pub(crate) fn scaled_lstsq(Jw: &Mat<f64>, r: &Mat<f64>, scale: &[f64]) -> Vec<f64> {
    prescaled_lstsq(&super::covariance::scale_columns(Jw, scale), r, scale)
}

/// The same with the columns already scaled (`Js` = Jw D).
fn prescaled_lstsq(Js: &Mat<f64>, r: &Mat<f64>, scale: &[f64]) -> Vec<f64> {
    let z = Js.col_piv_qr().solve_lstsq(r);
    (0..Js.ncols()).map(|j| z[(j, 0)] * scale[j]).collect()
}

pub(crate) fn objective(problem: &Problem<'_>, k: &[f64]) -> Result<f64, Error> {
    let (h, _) = problem.response_and_jacobian(k, false)?;
    let r = problem.whitened_residual(&h);
    Ok(r.squared_norm_l2())
}

/// Move from `k` towards `target` = k + Δ, halving until admissible and not worse.
pub(crate) fn damped_update(
    problem: &Problem<'_>,
    k: &[f64],
    target: &[f64],
    f0: f64,
    method: &'static str,
    iteration: usize,
) -> Result<IterRecord, Error> {
    let mut t = 1.0;
    for _ in 0..40 {
        let cand: Vec<f64> = k.iter().zip(target).map(|(a, b)| a + t * (b - a)).collect();
        // A trial point where K_R + K_J is numerically singular counts as inadmissible.
        if let Some(f) = problem
            .admissible(&cand)
            .then(|| objective(problem, &cand).ok())
            .flatten()
        {
            if f.is_finite() && f <= f0 * (1.0 + 1e-12) + 1e-300 {
                let max_relative_step = problem.relative_step(k, &cand);
                return Ok(IterRecord {
                    iteration,
                    method: method.into(),
                    objective: f,
                    max_relative_step,
                    damping: t,
                    values: cand,
                });
            }
        }
        t *= 0.5;
    }
    // No acceptable step: stay, reporting a zero step (the caller stops).
    Ok(IterRecord {
        iteration,
        method: method.into(),
        objective: f0,
        max_relative_step: 0.0,
        damping: 0.0,
        values: k.to_vec(),
    })
}

/// The full step to `target` (the undamped Eq. 11), taken whatever the objective does; a
/// target outside the admissible set is a stall (damping 0).
fn full_update(problem: &Problem<'_>, k: &[f64], target: &[f64], f0: f64, iteration: usize) -> IterRecord {
    let f = problem
        .admissible(target)
        .then(|| objective(problem, target).ok())
        .flatten()
        .filter(|f| f.is_finite());
    match f {
        Some(f) => IterRecord {
            iteration,
            method: "newton".into(),
            objective: f,
            max_relative_step: problem.relative_step(k, target),
            damping: 1.0,
            values: target.to_vec(),
        },
        None => IterRecord {
            iteration,
            method: "newton".into(),
            objective: f0,
            max_relative_step: 0.0,
            damping: 0.0,
            values: k.to_vec(),
        },
    }
}

/// One Gauss-Newton iteration from `k`, damped (halving) or as Eq. 11 writes it.
///
/// # Errors
///
/// The errors of [`whitened_scaled_jacobian`](super::covariance::whitened_scaled_jacobian)
/// at `k` (a mechanism among them).
pub fn step(problem: &Problem<'_>, k: &[f64], iteration: usize, damped: bool) -> Result<IterRecord, Error> {
    let w = super::covariance::whitened_scaled_jacobian(problem, k)?;
    let r = problem.whitened_residual(&w.h);
    let dk = prescaled_lstsq(&w.Js, &r, &w.scales);
    let target: Vec<f64> = k.iter().zip(&dk).map(|(a, d)| a + d).collect();
    if damped {
        damped_update(problem, k, &target, r.squared_norm_l2(), "newton", iteration)
    } else {
        Ok(full_update(problem, k, &target, r.squared_norm_l2(), iteration))
    }
}
