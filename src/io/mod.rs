//! Model files (JSON, `flexjoint.model/1`, docs/model-format.md) and measurement /
//! response files (CSV `case,node,branch,dof,value,sigma`). Files are only ever read
//! or newly written, never modified in place.

pub mod csv;
pub mod model;

pub use csv::{parse_readings, read_readings, write_readings, Reading};
pub use model::{model_from_json, model_to_json, read_model};

/// Errors reading or writing files.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// A file that cannot be read.
    #[error("cannot read '{path}': {message}")]
    Read {
        /// The file's path.
        path: String,
        /// The operating system's message.
        message: String,
    },
    /// A reading that cannot be written as CSV.
    #[error("cannot write reading {row} as CSV: {message}")]
    CsvWrite {
        /// The reading's index (0-based) in the readings given.
        row: usize,
        /// What is wrong with it.
        message: String,
    },
    /// A model JSON that does not parse or does not match the model format.
    #[error("{source_name}: invalid model JSON at line {line}, column {column}: {message}")]
    Json {
        /// Where the JSON came from (a file name).
        source_name: String,
        /// The line of the error (1-based, as serde_json counts).
        line: usize,
        /// The column of the error (1-based).
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A readings CSV that does not parse.
    #[error("{source_name}, line {line}: {message}")]
    Csv {
        /// Where the CSV came from (a file name).
        source_name: String,
        /// The line of the error (1-based).
        line: usize,
        /// What is wrong.
        message: String,
    },
}
