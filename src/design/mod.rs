//! Test design (issue 23): where to put the gauges and inclinometers, and which load cases to
//! run, so that a static test identifies the joint springs. The stages, one file each:
//!
//! 1. [`candidates`]: the channels (node translations, branch-end rotations) and load cases a
//!    test may use, validated against the model.
//! 2. [`information`]: per candidate channel and load case, the row a_{ch,c} = ∂y/∂x / σ of the
//!    whitened sensitivity of the reading to the joint parameters x = ln k at the nominal model,
//!    so that a layout's Fisher information is I = Σ a aᵀ over its (channel, case) pairs.
//! 3. [`greedy`]: the D-optimal (or A-, E-optimal) layout by greedy selection with rank-one
//!    updates of the Cholesky factor of I, then Fedorov exchange, alternating channels and cases.
//! 4. [`discriminate`]: the goals `discriminate` and `both`: a layout under which the effect
//!    families of the diagnosis are told apart (T-optimal, maximin over pairs of families, with
//!    the joint parameters refitted), exchanged from the D-optimal one.
//! 5. [`plan`]: the serializable result, and the same figures for a given layout.

pub mod candidates;
pub mod discriminate;
pub mod greedy;
pub mod information;
pub mod plan;

pub use candidates::{Candidates, ChannelKind};
pub use greedy::{Budget, Criterion};
pub use information::{Information, Noise};
pub use plan::{design, design_with, evaluate, Layout, Plan, Request};

/// Why a design cannot be made: each names what is wrong and where.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DesignError {
    /// A candidate channel at a node the model does not have.
    #[error("candidate channel {index}: node {node} is not in the model")]
    UnknownNode {
        /// The channel's index (0-based) among the candidate channels (the fixed ones after the
        /// others).
        index: usize,
        /// The node given.
        node: u64,
    },
    /// A candidate channel on a supported DOF.
    #[error("candidate channel {index} ({label}) is a supported DOF: its displacement is 0 by definition")]
    SupportedDof {
        /// The channel's index (0-based) among the candidate channels.
        index: usize,
        /// The channel's DOF label.
        label: String,
    },
    /// A candidate channel the structure cannot read.
    #[error("candidate channel {index} ({label}): {reason}")]
    InvalidChannel {
        /// The channel's index (0-based) among the candidate channels.
        index: usize,
        /// The channel's DOF label.
        label: String,
        /// Why it cannot be read.
        reason: String,
    },
    /// Two candidate channels on the same DOF.
    #[error("candidate channel {index} ({label}) measures the same DOF as candidate channel {first}")]
    DuplicateChannel {
        /// The later channel's index (0-based).
        index: usize,
        /// Its DOF label.
        label: String,
        /// The index of the first channel on that DOF.
        first: usize,
    },
    /// A candidate load case that the model does not have.
    #[error("candidate load case {index}: '{case}' is not a load case of the model")]
    UnknownCase {
        /// The case's index (0-based) among the candidate cases (or a plan's cases).
        index: usize,
        /// The name given.
        case: String,
    },
    /// A candidate load case listed twice.
    #[error("candidate load case {index}: '{case}' is listed twice")]
    DuplicateCase {
        /// The later entry's index (0-based).
        index: usize,
        /// The case's name.
        case: String,
    },
    /// More candidate channels than [`candidates::MAX_CANDIDATE_CHANNELS`].
    #[error(
        "{count} candidate channels: at most {max} (the candidates' rows need a dense condensed \
         stiffness and whitening of that size; give a candidates file with fewer channels)"
    )]
    TooManyCandidates {
        /// The number of candidate channels.
        count: usize,
        /// The limit.
        max: usize,
    },
    /// No candidate channels or no candidate load cases.
    #[error("no candidate {what}: the design has nothing to choose from")]
    NoCandidates {
        /// What is missing (`channels` or `load cases`).
        what: &'static str,
    },
    /// A budget larger than the candidates.
    #[error("budget of {asked} {what}, but only {have} candidate {what}")]
    BudgetTooLarge {
        /// What the budget counts (channels or load cases).
        what: &'static str,
        /// The budget asked for.
        asked: usize,
        /// The number of candidates.
        have: usize,
    },
    /// A design option out of its range.
    #[error("design option {name} = {value}: {why}")]
    BadOption {
        /// The option's name.
        name: &'static str,
        /// The value given, written out.
        value: String,
        /// What it must be.
        why: &'static str,
    },
    /// A reading whose σ would be 0 (relative noise on a nominal reading of 0, no absolute floor).
    #[error(
        "{channel} in case '{case}': its sigma would be 0 (relative noise of a nominal reading of 0); \
         give an absolute floor"
    )]
    ZeroSigma {
        /// The channel's label.
        channel: String,
        /// The load case.
        case: String,
    },
    /// A model without joint parameters to identify.
    #[error("the model has no joint parameters to identify")]
    NoParameters,
    /// A design request (or plan) given as JSON that does not parse as one.
    #[error("design request: {reason}")]
    BadRequest {
        /// What is wrong with it.
        reason: String,
    },
    /// A discrimination design's effect (family, location) that the diagnosis' library does not
    /// hold at the baseline.
    #[error("no candidate of family {family} at {location} in the library")]
    UnknownCandidate {
        /// The family's name.
        family: &'static str,
        /// The location label asked for.
        location: String,
    },
}
