//! flexjoint: identification of flexible-joint stiffness in space-frame finite-element
//! models from static measurements (Probabilistic System Identification of Two Flexible
//! Joint Models). Data flows one way:
//! [`frame::Model`] -> [`frame::Structure`] -> [`condense::Condensed`] -> estimator
//! ([`identify::Fit`], the estimators' one result) -> report.
//!
//! Simulate a test of the bundled cube and identify its joint springs with their standard
//! deviations (the README's Rust example; `cargo test --doc` runs it):
//!
//! ```
//! use flexjoint::identify::{identify, Options, Problem};
//! use flexjoint::simulate::{simulate, SimulateOptions};
//! use flexjoint::{examples, Structure};
//!
//! let s = Structure::build(&examples::cube::cube())?;
//! let sensors = s.sensor_set("joint")?;
//! let opts = SimulateOptions { cases: Some(10), seed: 1, ..Default::default() };
//! let sim = simulate(&s, &s.nominal_parameters(), &sensors, &opts)?; // 5 % noise, section V
//! let problem = Problem::new(&s, &sim.readings, Some(sim.V_m.clone()))?;
//! let est = identify(&problem, &s.nominal_parameters(), &Options::default())?;
//! assert!(est.converged);
//! for ((name, k), sd) in est.names.iter().zip(&est.values).zip(&est.std) {
//!     assert!((k - 1e4).abs() < 5.0 * sd, "{name} = {k:.4e} +- {sd:.2e}"); // truth: 1e4 N m/rad
//! }
//! # Ok::<(), flexjoint::Error>(())
//! ```
// Every public item is documented (checked here, so that `cargo build` and clippy fail on a
// new undocumented one).
#![deny(missing_docs)]
#![warn(clippy::missing_errors_doc, clippy::missing_panics_doc)]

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
pub mod progress;
pub mod simulate;
pub mod solver;
pub mod stats;
pub mod util;

#[cfg(feature = "python")]
mod python;

/// The README's Rust examples, run by `cargo test --doc` (its `sh` and `python` blocks are not Rust).
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

pub use error::{Error, NumericalError, Result};
/// The dense and sparse algebra the API takes and returns (`faer::Mat`, `MatRef`): use
/// `flexjoint::faer` for the version this crate was built with.
pub use faer;
pub use frame::{Dof, DofLabel, Model, Structure};
pub use linalg::{asymmetry, is_positive_definite, FactorStats};
