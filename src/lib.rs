//! flexjoint: identification of flexible-joint stiffness in space-frame finite-element
//! models from static measurements (Probabilistic System Identification of Two Flexible
//! Joint Models). Data flows one way:
//! [`frame::Model`] -> [`frame::Structure`] -> [`condense::Condensed`] -> estimator -> report.

pub mod analysis;
pub mod compare;
pub mod condense;
pub mod design;
pub mod diagnose;
pub mod error;
pub mod examples;
pub mod frame;
pub mod identify;
pub mod io;
pub mod joint;
mod linalg;
pub mod simulate;
pub mod solver;
pub mod stats;

#[cfg(feature = "python")]
mod python;

pub use error::{Error, NumericalError, Result};
pub use frame::{Dof, DofLabel, Model, Structure};
pub use linalg::{asymmetry, is_positive_definite, FactorStats};
