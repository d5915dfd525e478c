//! The crate-level error: one variant per module's error enum.

use crate::compare::CompareError;
use crate::design::DesignError;
use crate::diagnose::DiagnoseError;
use crate::frame::FrameError;
use crate::identify::IdentifyError;
use crate::io::IoError;
use crate::joint::JointError;
use crate::simulate::SimulateError;
use crate::solver::SolverError;

/// Every error of the crate: one variant per module's error enum, each displayed as its own.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// In the frame model ([`crate::frame`]).
    #[error(transparent)]
    Frame(#[from] FrameError),
    /// In a joint's definition or parameters ([`crate::joint`]).
    #[error(transparent)]
    Joint(#[from] JointError),
    /// Reading or writing files ([`crate::io`]).
    #[error(transparent)]
    Io(#[from] IoError),
    /// In identification ([`crate::identify`]).
    #[error(transparent)]
    Identify(#[from] IdentifyError),
    /// In a stiffness comparison ([`crate::compare`]).
    #[error(transparent)]
    Compare(#[from] CompareError),
    /// In a simulation ([`crate::simulate`]).
    #[error(transparent)]
    Simulate(#[from] SimulateError),
    /// In a test design ([`crate::design`]).
    #[error(transparent)]
    Design(#[from] DesignError),
    /// A result that is not representable ([`NumericalError`]).
    #[error(transparent)]
    Numerical(#[from] NumericalError),
    /// In the sparse solver ([`crate::solver`]).
    #[error(transparent)]
    Solver(#[from] SolverError),
    /// In a diagnosis ([`crate::diagnose`]).
    #[error(transparent)]
    Diagnose(#[from] DiagnoseError),
}

/// A computation whose inputs are finite but whose result is not representable: values
/// that overflow double precision, or a decomposition that does not converge. Never
/// replaced by a number: a NaN or infinity never reaches a result or a file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum NumericalError {
    /// A value that overflows double precision (or is otherwise not finite).
    #[error("numerical overflow: {what} is {} (the inputs are too large or too small for double precision)", crate::util::num(.value))]
    Overflow {
        /// What the value is.
        what: String,
        /// The value computed (infinite or NaN).
        value: f64,
    },
    /// A decomposition that did not converge.
    #[error("{what}: {operation} did not converge (the matrices are too badly scaled)")]
    NoConvergence {
        /// What was being computed.
        what: String,
        /// The decomposition (`the SVD`, ...).
        operation: &'static str,
    },
}

/// `Ok(v)` when `v` is finite, else [`NumericalError::Overflow`] naming `what`.
///
/// # Errors
///
/// [`NumericalError::Overflow`] naming `what` when `v` is infinite or NaN.
pub fn finite_or_overflow(what: impl FnOnce() -> String, v: f64) -> Result<f64, NumericalError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(NumericalError::Overflow { what: what(), value: v })
    }
}

/// The first non-finite entry of `values`, as an overflow of `what[index]`.
///
/// # Errors
///
/// [`NumericalError::Overflow`] naming `what[index]` of the first entry that is infinite or
/// NaN.
pub fn all_finite(what: &str, values: &[f64]) -> Result<(), NumericalError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(NumericalError::Overflow {
            what: format!("{what}[{i}]"),
            value: values[i],
        }),
    }
}

/// The crate's result type: `E` defaults to [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
