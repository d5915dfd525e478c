//! Model files (JSON, `flexjoint.model/1`, docs/model-format.md) and measurement /
//! response files (CSV `case,node,branch,dof,value,sigma`). Files are only ever read
//! or newly written, never modified in place.

pub mod covariance;
pub mod csv;
pub mod measurements;
pub mod model;

pub use csv::{parse_readings, read_readings, write_readings, Reading};
pub use measurements::{read_measurements, CovarianceSource, Measurements};
pub use model::{model_from_json, model_to_json, read_model};

/// Errors reading or writing files.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// A file that cannot be read.
    #[error("cannot read {what} '{path}': {message}")]
    Read {
        /// Which input it is (`readings`, `covariance`, `model`).
        what: &'static str,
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
    /// A file that is not UTF-8 text.
    #[error("{source_name}: not UTF-8 text (invalid byte at byte {byte})")]
    NotUtf8 {
        /// The file's path.
        source_name: String,
        /// The offset of the first byte that is not UTF-8 (0-based).
        byte: usize,
    },
    /// A covariance file whose flexjoint header has no readings checksum.
    #[error("{source_name}: the header line has no 'readings sha256 <64 hex digits>' checksum (the file is damaged)")]
    CovarianceChecksum {
        /// The covariance file.
        source_name: String,
    },
    /// A covariance file written for other readings than these (its checksum differs).
    #[error(
        "{source_name}: written for other readings than {readings_name} (its header names sha256 {}..., \
         {readings_name} has {}...): the pair is stale or half-replaced; rerun simulate, delete the \
         covariance file, or pass --covariance",
        short(.header), short(.actual)
    )]
    CovarianceStale {
        /// The covariance file.
        source_name: String,
        /// The readings file.
        readings_name: String,
        /// The checksum its header names.
        header: String,
        /// The readings' own.
        actual: String,
    },
    /// A covariance file that is not a comma-separated matrix of numbers.
    #[error("{source_name}, line {line}: not a comma-separated matrix of numbers ({message})")]
    CovarianceSyntax {
        /// The covariance file.
        source_name: String,
        /// The line (1-based).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A covariance matrix that is not one row and column per reading.
    #[error("{source_name}: covariance is {rows}x{cols}, but {readings_name} has {readings} readings (one row and column per reading)")]
    CovarianceShape {
        /// The covariance file (or what the matrix is).
        source_name: String,
        /// Its rows.
        rows: usize,
        /// Its columns (of the first row).
        cols: usize,
        /// The readings file.
        readings_name: String,
        /// The number of readings.
        readings: usize,
    },
    /// A covariance entry that is not finite.
    #[error("{source_name}: entry ({row}, {col}) = {value} is not finite")]
    CovarianceNonFinite {
        /// The covariance file.
        source_name: String,
        /// The entry's row (1-based).
        row: usize,
        /// The entry's column (1-based).
        col: usize,
        /// The entry.
        value: f64,
    },
    /// A covariance whose diagonal disagrees with the readings' sigma column.
    #[error(
        "{source_name}: sqrt of the diagonal ({}) disagrees with the sigma of reading {reading} of \
         {readings_name} ({}); the covariance file is stale or belongs to other readings",
        crate::util::num(.sqrt_diagonal), crate::util::num(.sigma)
    )]
    CovarianceDiagonal {
        /// The covariance file.
        source_name: String,
        /// The reading (1-based, in file order).
        reading: usize,
        /// The readings file.
        readings_name: String,
        /// √(V_m)_ii.
        sqrt_diagonal: f64,
        /// The reading's sigma.
        sigma: f64,
    },
    /// A covariance file with no rows of numbers (empty, or comments only).
    #[error("{source_name}: not a comma-separated matrix of numbers (no rows of numbers)")]
    CovarianceEmpty {
        /// The covariance file.
        source_name: String,
    },
    /// A covariance matrix to write that is not square.
    #[error(
        "covariance V_m is {rows}x{cols}: it must be square (one row and column per reading); refusing to write it"
    )]
    CovarianceWriteShape {
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
    },
    /// A covariance entry that cannot be written (not finite).
    #[error("covariance V_m entry ({row}, {col}) is {value}; refusing to write it")]
    CovarianceWrite {
        /// The entry's row (1-based).
        row: usize,
        /// The entry's column (1-based).
        col: usize,
        /// The entry.
        value: f64,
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

/// The first 12 characters of a checksum, for messages (all of it when shorter).
fn short(hex: &str) -> &str {
    hex.get(..12).unwrap_or(hex)
}
