//! Errors of the diagnosis: its options, the test design it reads its baseline at, and the
//! effects of the library that have no exact model change.

use super::effects::Family;
use super::DiagnoseOptions;
use crate::frame::model::DofLabel;

/// Errors of the diagnosis and its inputs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DiagnoseError {
    /// [`DiagnoseOptions::set`] with a name not in [`DiagnoseOptions::TUNABLE`].
    #[error("unknown diagnosis option '{name}' (known: {})", DiagnoseOptions::TUNABLE.join(", "))]
    UnknownOption {
        /// The name given.
        name: String,
    },
    /// An option's value outside its domain ([`DiagnoseOptions::set`],
    /// [`DiagnoseOptions::validate`], [`super::refit::RefitOptions::validate`]).
    #[error("{option} = {value} must be {expected}")]
    InvalidOption {
        /// The option's name.
        option: &'static str,
        /// The value given, written out.
        value: String,
        /// What it must be.
        expected: &'static str,
    },
    /// [`super::baseline::Baseline::read_at`]: not one σ per (channel, case) pair.
    #[error("{sigmas} sigmas for {pairs} (channel, case) pairs: give one per pair")]
    SigmaCount {
        /// The number of σ given.
        sigmas: usize,
        /// The number of (channel, case) pairs.
        pairs: usize,
    },
    /// [`super::baseline::Baseline::read_at`]: a pair whose channel's DOF the baseline does not
    /// read (its column K⁻¹ e_g is not at hand).
    #[error("pair {index} ({label}): its DOF is not among the baseline's readings")]
    UnreadChannel {
        /// The pair's index (0-based).
        index: usize,
        /// The pair's channel.
        label: DofLabel,
    },
    /// [`super::separate::separators`]: a channel of the test that the test design cannot place.
    #[error("the test's channel {label} is not one the test design can place")]
    TestChannel {
        /// The channel.
        label: DofLabel,
    },
    /// [`super::separate::separators`]: a load case of the test that the test design lacks.
    #[error("the test's load case '{case}' is not among the design's cases")]
    TestCase {
        /// The load case's name.
        case: String,
    },
    /// An effect of the library that cannot be written as a model change here
    /// ([`super::transform::Effect::prepare`], [`super::transform::Effect::apply`]).
    #[error("{} at {location}: {reason}", family.name())]
    NotApplicable {
        /// The effect's family.
        family: Family,
        /// Its location label.
        location: String,
        /// Why it cannot be written as a model change.
        reason: String,
    },
}
