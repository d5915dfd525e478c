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

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    #[error(transparent)]
    Frame(#[from] FrameError),
    #[error(transparent)]
    Joint(#[from] JointError),
    #[error(transparent)]
    Io(#[from] IoError),
    #[error(transparent)]
    Identify(#[from] IdentifyError),
    #[error(transparent)]
    Compare(#[from] CompareError),
    #[error(transparent)]
    Simulate(#[from] SimulateError),
    #[error(transparent)]
    Design(#[from] DesignError),
    #[error(transparent)]
    Numerical(#[from] NumericalError),
    #[error(transparent)]
    Solver(#[from] SolverError),
    #[error(transparent)]
    Diagnose(#[from] DiagnoseError),
}

/// A computation whose inputs are finite but whose result is not representable: values
/// that overflow double precision, or a decomposition that does not converge. Never
/// replaced by a number: a NaN or infinity never reaches a result or a file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum NumericalError {
    #[error("numerical overflow: {what} is {} (the inputs are too large or too small for double precision)", crate::util::num(.value))]
    Overflow { what: String, value: f64 },
    #[error("{what}: {operation} did not converge (the matrices are too badly scaled)")]
    NoConvergence { what: String, operation: &'static str },
}

/// `Ok(v)` when `v` is finite, else [`NumericalError::Overflow`] naming `what`.
pub fn finite_or_overflow(what: impl FnOnce() -> String, v: f64) -> Result<f64, NumericalError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(NumericalError::Overflow { what: what(), value: v })
    }
}

/// The first non-finite entry of `values`, as an overflow of `what[index]`.
pub fn all_finite(what: &str, values: &[f64]) -> Result<(), NumericalError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(NumericalError::Overflow {
            what: format!("{what}[{i}]"),
            value: values[i],
        }),
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
