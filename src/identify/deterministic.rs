//! The deterministic approach of section VI-A, kept for comparison: exactly as many
//! readings as parameters, solved as a square system h(k) = y by Newton's method, with no
//! uncertainty. The paper does not say which readings; we pick the p readings whose
//! sigma-scaled sensitivity rows are the most independent at the initial guess (QR with column
//! pivoting on Jᵀ, the classic subset selection of Golub & Van Loan, *Matrix
//! Computations*, §5.4.6), so that the square system is as well conditioned as the data allow.
#![allow(non_snake_case)]

use super::gauss_newton::step;
use super::{IdentifyError, Options, Problem};
use crate::io::Reading;
use crate::Error;

/// The deterministic estimate and the readings it used.
#[derive(Debug, Clone)]
pub struct DeterministicEstimate {
    pub values: Vec<f64>,
    /// Indices into the readings given.
    pub selected: Vec<usize>,
    pub iterations: usize,
    pub converged: bool,
}

/// Solve the square system on p selected readings of `problem`.
pub fn deterministic(
    problem: &Problem<'_>,
    initial: &[Vec<f64>],
    opts: &Options,
) -> Result<DeterministicEstimate, Error> {
    problem.s.check_parameters(initial)?;
    let p = problem.n_params();
    if p == 0 {
        return Err(IdentifyError::NoParameters.into());
    }
    if problem.n_readings() < p {
        return Err(IdentifyError::TooFewReadings {
            readings: problem.n_readings(),
            parameters: p,
        }
        .into());
    }
    super::check_not_mechanism(problem, initial)?;
    let k0 = problem.flatten(initial);
    let (_, J) = problem.response_and_jacobian(&k0, true)?;
    let J = J.expect("requested");
    let sc = problem.scales(&k0);
    // Rows of J scaled by each reading's own sigma (not L⁻¹ J, whose rows mix readings when
    // V_m is not diagonal, so that a selected row is a reading).
    let sigma: Vec<f64> = (0..J.nrows())
        .map(|i| (0..=i).map(|j| problem.L[(i, j)].powi(2)).sum::<f64>().sqrt())
        .collect();
    let Jt = faer::Mat::<f64>::from_fn(p, J.nrows(), |i, j| J[(j, i)] * sc[i] / sigma[j]);
    let qr = Jt.col_piv_qr();
    let mut selected: Vec<usize> = qr.P().arrays().0[..p].to_vec();
    selected.sort_unstable();
    let rows: Vec<Reading> = selected
        .iter()
        .map(|&i| Reading {
            sigma: Some(1.0),
            ..problem.readings[i].clone()
        })
        .collect();
    let square = Problem::new(problem.s, &rows, None)?;
    super::covariance::check_identifiable(&square, &k0)?;
    // Converged means solved: the square system h(k) = y holds to round-off. A step of
    // zero because no admissible step lowers the residual (damping 0: a spring driven to
    // its positivity bound) is a stall, not convergence.
    let y2: f64 = square.y.iter().map(|v| v * v).sum();
    let solved = |objective: f64| objective <= 1e-16 * y2;
    let mut k = k0;
    let mut converged = false;
    let mut iterations = 0;
    for it in 1..=opts.max_iterations {
        iterations = it;
        let rec = step(&square, &k, it, true)?;
        crate::error::finite_or_overflow(|| format!("deterministic residual at iteration {it}"), rec.objective)?;
        k = rec.values;
        if rec.damping == 0.0 {
            converged = solved(rec.objective);
            break;
        }
        if rec.max_relative_step < opts.step_tol || rec.objective == 0.0 {
            converged = solved(rec.objective);
            break;
        }
    }
    Ok(DeterministicEstimate {
        values: k,
        selected,
        iterations,
        converged,
    })
}
