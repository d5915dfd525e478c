//! The deterministic approach of section VI-A, kept for comparison: exactly as many
//! readings as parameters, solved as a square system h(k) = y by Newton's method, with no
//! uncertainty. The paper does not say which readings; we pick the p readings whose
//! sigma-scaled sensitivity rows are the most independent at the initial guess (QR with column
//! pivoting on Jᵀ, the classic subset selection of Golub & Van Loan, *Matrix
//! Computations*, §5.4.6), so that the square system is as well conditioned as the data allow.
//!
//! The square system is solved on the estimator's one driver ([`super::fit::minimize`], the
//! springs in ln k within their box, as `identify` has them) by minimizing its residual,
//! each reading weighted by its own σ: at a root the residual is 0, and the driver's
//! Levenberg-Marquardt steps are Newton's steps there. `converged` means solved (the selected
//! readings reproduced to round-off); a spring that runs to its box instead (the square
//! system's root lies beyond it: the paper's case against the approach) is a stall.
#![allow(non_snake_case)]

use super::fit::{self, Residual};
use super::{IdentifyError, Options, Problem};
use crate::io::Reading;
use crate::Error;

/// The deterministic estimate and the readings it used.
#[derive(Debug, Clone)]
pub struct DeterministicEstimate {
    /// The parameters k solving h(k) = y on the selected readings (N·m/rad for the rotational
    /// springs).
    pub values: Vec<f64>,
    /// Indices into the readings given.
    pub selected: Vec<usize>,
    /// The driver's iterations.
    pub iterations: usize,
    /// Whether the square system is solved: the selected readings reproduced to round-off (a spring
    /// run to its box is not).
    pub converged: bool,
}

/// Solve the square system on p selected readings of `problem`.
///
/// # Errors
///
/// - The errors of [`Structure::check_parameters`](crate::Structure::check_parameters) for
///   invalid `initial`.
/// - [`IdentifyError::NoParameters`] when there is no parameter, and
///   [`IdentifyError::TooFewReadings`] when there are fewer readings than parameters.
/// - The errors of [`check_not_mechanism`](super::check_not_mechanism), of
///   [`Problem::new`] on the selected readings and of
///   [`check_identifiable`](super::covariance::check_identifiable) on their square system.
/// - [`IdentifyError::InvalidOption`] for a tolerance of `opts` out of range, the errors of
///   [`fit::minimize`], [`IdentifyError::InadmissibleEstimate`] when its end point is not
///   admissible, and [`NumericalError::Overflow`](crate::NumericalError::Overflow) when the
///   residual is not finite.
///
/// # Panics
///
/// If [`Problem::response_and_jacobian`] returns no Jacobian when asked for one; it always
/// does, so this does not happen.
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
            remedy: "",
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
    // Each selected reading with its own σ, uncorrelated: a root does not depend on the
    // weights, and in σ units the driver's tolerances mean what they mean for `identify`.
    let rows: Vec<Reading> = selected
        .iter()
        .map(|&i| Reading {
            sigma: Some(sigma[i]),
            ..problem.readings[i].clone()
        })
        .collect();
    let square = Problem::new(problem.s, &rows, None)?;
    super::covariance::check_identifiable(&square, &k0)?;
    let res = fit::JointResidual::new(&square, &k0, None);
    let dopts = fit::DriverOptions {
        // Solved is the stop: the certificate's decrease test is left to round-off (the driver
        // stalls there, or at a bound), within the iteration limit.
        decrease_tol: f64::MIN_POSITIVE,
        ..opts.driver()
    };
    dopts.validate()?;
    let out = fit::minimize(&res, &res.to_x(&k0), &dopts, 0, &|_| Vec::new())?;
    crate::error::finite_or_overflow(|| "deterministic residual".to_string(), out.objective)?;
    // Converged means solved: the square system h(k) = y holds to round-off (whitened).
    let (r, _) = res
        .evaluate(&out.x, false)?
        .ok_or(IdentifyError::InadmissibleEstimate)?;
    let yw2: f64 = square
        .y
        .iter()
        .zip(&rows)
        .map(|(y, rd)| (y / rd.sigma.unwrap_or(1.0)).powi(2))
        .sum();
    let converged = r.iter().map(|v| v * v).sum::<f64>() <= 1e-16 * yw2;
    let (k, iterations) = (res.to_k(&out.x), out.iterations);
    Ok(DeterministicEstimate {
        values: k,
        selected,
        iterations,
        converged,
    })
}
