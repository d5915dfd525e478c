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
    #[error("cannot read '{path}': {message}")]
    Read { path: String, message: String },
    #[error("cannot write reading {row} as CSV: {message}")]
    CsvWrite { row: usize, message: String },
    #[error("{source_name}: invalid model JSON at line {line}, column {column}: {message}")]
    Json {
        source_name: String,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{source_name}, line {line}: {message}")]
    Csv {
        source_name: String,
        line: usize,
        message: String,
    },
}
