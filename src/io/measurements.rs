//! A readings file and its covariance read together: the readings CSV ([`super::csv`]), V_m
//! from its sidecar ([`super::covariance`]) or from the sigma column, the SHA-256 of each
//! file's bytes (the report's provenance) and the line of each reading. The one reader: the
//! Python `read_csv` is this function.
#![allow(non_snake_case)]

use super::covariance::{parse_covariance, sha256_hex, sidecar_path};
use super::csv::{parse_readings_with_lines, Reading};
use super::IoError;
use crate::Error;
use faer::Mat;

/// Where V_m comes from.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum CovarianceSource {
    /// The sidecar `MEAS.cov.csv` beside `MEAS.csv` when it exists, else the sigma column (and
    /// a note saying so).
    #[default]
    Auto,
    /// This covariance file.
    File(String),
    /// The sigma column: V_m diagonal.
    Diagonal,
}

/// A covariance file read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CovarianceFile {
    /// Its path, as given.
    pub path: String,
    /// Its absolute path with links resolved, when it was read ([`realpath`]).
    pub realpath: Option<String>,
    /// The SHA-256 of its bytes.
    pub sha256: String,
}

/// Readings read from a file, with their covariance.
#[derive(Debug, Clone)]
pub struct Measurements {
    /// The readings, in file order.
    pub readings: Vec<Reading>,
    /// V_m from a covariance file; None: diagonal from the sigma column.
    pub V_m: Option<Mat<f64>>,
    /// The readings file's path, as given.
    pub source: String,
    /// Its absolute path with links resolved, when it was read ([`realpath`]): the file named
    /// from any working directory later (the report's check of its output path).
    pub realpath: Option<String>,
    /// The SHA-256 of the readings file's bytes.
    pub sha256: String,
    /// The line (1-based) of each reading in the file.
    pub lines: Vec<usize>,
    /// The covariance file read, if any.
    pub covariance: Option<CovarianceFile>,
    /// What the reader decided for the caller, such as the fallback to a diagonal V_m.
    pub notes: Vec<String>,
}

/// Read the readings CSV `path` and V_m as `covariance` says (input files are only read).
///
/// # Errors
///
/// - [`IoError::Read`] for a file that cannot be read, [`IoError::NotUtf8`] for one that is
///   not UTF-8 text.
/// - The errors of [`parse_readings`](super::csv::parse_readings) and of
///   [`parse_covariance`].
pub fn read_measurements(path: &str, covariance: &CovarianceSource) -> Result<Measurements, Error> {
    let data = read_bytes("readings", path)?;
    let text = utf8(&data, path)?;
    let (readings, lines) = parse_readings_with_lines(text, path)?;
    let mut notes = vec![];
    let file = match covariance {
        CovarianceSource::File(p) => Some(p.clone()),
        CovarianceSource::Diagonal => None,
        CovarianceSource::Auto => {
            let sidecar = sidecar_path(path);
            if std::path::Path::new(&sidecar).exists() {
                Some(sidecar)
            } else {
                notes.push(format!(
                    "no covariance file {sidecar} beside {path}: V_m is diagonal from the sigma column (rotations \
                     taken as measured absolutely; readings of the reference-point scheme are correlated and need \
                     their covariance file)"
                ));
                None
            }
        }
    };
    let (V_m, covariance) = match file {
        None => (None, None),
        Some(cp) => {
            let cdata = read_bytes("covariance", &cp)?;
            let V = parse_covariance(utf8(&cdata, &cp)?, &cp, &readings, &data, path)?;
            let sha256 = sha256_hex(&cdata);
            let realpath = realpath(&cp);
            (
                Some(V),
                Some(CovarianceFile {
                    path: cp,
                    realpath,
                    sha256,
                }),
            )
        }
    };
    Ok(Measurements {
        readings,
        V_m,
        source: path.into(),
        realpath: realpath(path),
        sha256: sha256_hex(&data),
        lines,
        covariance,
        notes,
    })
}

/// `path` made absolute with its links resolved, as the working directory is now; None where
/// the operating system cannot say (the file just read has gone).
pub fn realpath(path: &str) -> Option<String> {
    std::fs::canonicalize(path)
        .ok()
        .map(|p| p.to_string_lossy().into_owned())
}

fn read_bytes(what: &'static str, path: &str) -> Result<Vec<u8>, IoError> {
    std::fs::read(path).map_err(|e| IoError::Read {
        what,
        path: path.into(),
        message: e.to_string(),
    })
}

fn utf8<'a>(data: &'a [u8], path: &str) -> Result<&'a str, IoError> {
    std::str::from_utf8(data).map_err(|e| IoError::NotUtf8 {
        source_name: path.into(),
        byte: e.valid_up_to(),
    })
}
