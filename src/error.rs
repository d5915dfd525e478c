//! The crate-level error: one variant per module's error enum.

use crate::compare::CompareError;
use crate::frame::FrameError;
use crate::identify::IdentifyError;
use crate::io::IoError;
use crate::joint::JointError;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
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
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
