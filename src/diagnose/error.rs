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
    /// A family name that is not one of the library's ([`super::effects::Family::ALL`]).
    #[error("unknown effect family '{name}' (known: {})", Family::ALL.iter().map(|f| f.name()).collect::<Vec<_>>().join(", "))]
    UnknownFamily {
        /// The name given.
        name: String,
    },
    /// A user-supplied effect ([`super::diagnose`]'s `extra`) whose sensitivity is not one row
    /// per reading, with at least one column and a name for each.
    #[error("custom effect '{name}' is {rows} x {columns} with {names} parameter names: expected one row per reading ({readings}), at least one column and one name per column")]
    CustomShape {
        /// The effect's location label.
        name: String,
        /// Rows of its sensitivity.
        rows: usize,
        /// Columns of its sensitivity.
        columns: usize,
        /// Parameter names given.
        names: usize,
        /// The number of readings.
        readings: usize,
    },
    /// A user-supplied effect's sensitivity entry that is NaN or infinite.
    #[error("custom effect '{name}'[{row}, {column}] = {value} is not finite")]
    CustomNotFinite {
        /// The effect's location label.
        name: String,
        /// The entry's row (reading, 0-based).
        row: usize,
        /// The entry's column (parameter, 0-based).
        column: usize,
        /// The value.
        value: f64,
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
