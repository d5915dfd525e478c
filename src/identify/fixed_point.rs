//! Fixed-point iteration (paper Eqs. 6-10). With every retained DOF measured, Eq. (4)
//! rearranges to the linear regression X_m k = F_R − K_R U_m + K_overall E_m (Eq. 6),
//! X_m[:, p] = G_p U_m, with error covariance V_e = K_overall V_m K_overallᵀ (Eq. 9)
//! re-evaluated at the current estimate. With A = blockdiag(K_overall), V_e⁻¹ =
//! A⁻ᵀ V_m⁻¹ A⁻¹, so Eq. (8) is solved as least squares on L⁻¹A⁻¹X, L⁻¹A⁻¹Y (factor and
//! solve, no inverse).
#![allow(non_snake_case)]

use super::covariance::IterRecord;
use super::gauss_newton::{damped_update, objective, scaled_lstsq};
use super::Problem;
use crate::linalg::dense_llt_checked;
use crate::Error;
use faer::linalg::solvers::Solve;
use faer::Mat;

/// Ok when every retained DOF (measured plus joint) is measured in every case.
///
/// # Errors
///
/// The reason, as text, when a reading is a combination of DOFs rather than one retained
/// DOF, or a retained DOF is not measured in some case.
pub fn applicable(problem: &Problem<'_>) -> Result<(), String> {
    let r = problem.c.n_retained();
    let mut have = vec![vec![false; r]; problem.cases.len()];
    for (i, (col, rd)) in problem.index.iter().enumerate() {
        let Some(a) = rd.as_single() else {
            return Err(format!(
                "reading {i} ({}) is a combination of DOFs, not one retained DOF",
                problem.readings[i].label
            ));
        };
        have[*col][a] = true;
    }
    for (col, h) in have.iter().enumerate() {
        if let Some(a) = h.iter().position(|x| !x) {
            let g = problem.c.retained[a];
            return Err(format!(
                "joint DOF {} is not measured in case '{}'",
                problem.s.labels[g], problem.s.case_names[problem.cases[col]]
            ));
        }
    }
    Ok(())
}

/// Measured U_m as a retained x cases matrix, where [`applicable`] holds.
fn measured(problem: &Problem<'_>) -> Result<Mat<f64>, Error> {
    applicable(problem).map_err(|reason| super::IdentifyError::FixedPointNotApplicable { reason })?;
    let mut U = Mat::<f64>::zeros(problem.c.n_retained(), problem.cases.len());
    for ((col, rd), &v) in problem.index.iter().zip(&problem.y) {
        for &(a, _) in &rd.terms {
            // `applicable`: one term, coefficient 1.
            U[(a, *col)] = v;
        }
    }
    Ok(U)
}

/// One fixed-point iteration from `k` ([`super::IdentifyError::FixedPointNotApplicable`]
/// where [`applicable`] does not hold).
///
/// # Errors
///
/// - [`IdentifyError::FixedPointNotApplicable`](super::IdentifyError::FixedPointNotApplicable)
///   where [`applicable`] does not hold.
/// - [`FrameError::Mechanism`](crate::frame::FrameError::Mechanism) when K_R + K_J(k) has no
///   Cholesky factor.
/// - The errors of the objective at `k` ([`Problem::response_and_jacobian`]).
pub fn step(problem: &Problem<'_>, k: &[f64], iteration: usize) -> Result<IterRecord, Error> {
    let Um = measured(problem)?;
    let params = problem.split(k);
    let K = problem.c.K_overall(problem.s, &params);
    let llt =
        dense_llt_checked(K.as_ref()).map_err(|e| Error::from(problem.s.mechanism(problem.c.retained[e.index])))?;
    let p = problem.n_params();
    let n = problem.n_readings();
    let mut X = Mat::<f64>::zeros(n, p);
    for q in 0..p {
        let AX = llt.solve(problem.G_times(q, &Um).as_ref());
        for (i, v) in problem.gather(&AX).into_iter().enumerate() {
            X[(i, q)] = v;
        }
    }
    // Y = F_R − (K_R + K_J of the known joints) U_m: split(0) keeps only the known joints.
    let K0 = problem.c.K_overall(problem.s, &problem.split(&vec![0.0; p]));
    let Y = &problem.c.F_R - &K0 * &Um;
    let AY = llt.solve(Y.as_ref());
    let y = Mat::<f64>::from_fn(n, 1, |i, _| problem.gather(&AY)[i]);
    let Xw = problem.whiten(X);
    let yw = problem.whiten(y);
    let scale = problem.scales(k);
    let b = scaled_lstsq(&Xw, &yw, &scale);
    let f0 = objective(problem, k)?;
    // The fixed point is not a descent method; accept its estimate when admissible,
    // damped only to stay admissible.
    let mut t = 1.0;
    for _ in 0..40 {
        let cand: Vec<f64> = k.iter().zip(&b).map(|(a, bb)| a + t * (bb - a)).collect();
        if let Some(f) = problem
            .admissible(&cand)
            .then(|| objective(problem, &cand).ok())
            .flatten()
        {
            let max_relative_step = problem.relative_step(k, &cand);
            return Ok(IterRecord {
                iteration,
                method: "fixed-point".into(),
                objective: f,
                max_relative_step,
                damping: t,
                values: cand,
            });
        }
        t *= 0.5;
    }
    damped_update(problem, k, k, f0, "fixed-point", iteration)
}
