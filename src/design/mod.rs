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
    #[error("candidate channel {index}: node {node} is not in the model")]
    UnknownNode { index: usize, node: u64 },
    #[error("candidate channel {index} ({label}) is a supported DOF: its displacement is 0 by definition")]
    SupportedDof { index: usize, label: String },
    #[error("candidate channel {index} ({label}): {reason}")]
    InvalidChannel {
        index: usize,
        label: String,
        reason: String,
    },
    #[error("candidate channel {index} ({label}) measures the same DOF as candidate channel {first}")]
    DuplicateChannel { index: usize, label: String, first: usize },
    #[error("candidate load case {index}: '{case}' is not a load case of the model")]
    UnknownCase { index: usize, case: String },
    #[error("candidate load case {index}: '{case}' is listed twice")]
    DuplicateCase { index: usize, case: String },
    #[error(
        "{count} candidate channels: at most {max} (the candidates' rows need a dense condensed \
         stiffness and whitening of that size; give a candidates file with fewer channels)"
    )]
    TooManyCandidates { count: usize, max: usize },
    #[error("no candidate {what}: the design has nothing to choose from")]
    NoCandidates { what: &'static str },
    #[error("budget of {asked} {what}, but only {have} candidate {what}")]
    BudgetTooLarge {
        what: &'static str,
        asked: usize,
        have: usize,
    },
    #[error("design option {name} = {value}: {why}")]
    BadOption {
        name: &'static str,
        value: String,
        why: &'static str,
    },
    #[error(
        "{channel} in case '{case}': its sigma would be 0 (relative noise of a nominal reading of 0); \
         give an absolute floor"
    )]
    ZeroSigma { channel: String, case: String },
    #[error("the model has no joint parameters to identify")]
    NoParameters,
    #[error("design request: {reason}")]
    BadRequest { reason: String },
    /// A discrimination design's effect (family, location) that the diagnosis' library does not
    /// hold at the baseline.
    #[error("no candidate of family {family} at {location} in the library")]
    UnknownCandidate { family: &'static str, location: String },
}
