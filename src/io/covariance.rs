//! The readings' covariance V_m (Eq. 9's weighting) as a sidecar file `MEAS.cov.csv` beside
//! `MEAS.csv`: a header line naming the readings file and the SHA-256 of its exact bytes, then
//! one comma-separated row of V_m per reading, each entry as `{:.17e}` (18 significant digits,
//! the readings writer's format: read back to the bit). The checksum ties the
//! pair: a covariance written for other readings (a stale or half-replaced pair) is refused, and
//! so is one whose diagonal disagrees with the readings' sigma column.
//!
//! ```
//! use flexjoint::io::covariance::{parse_covariance, write_covariance};
//! use flexjoint::io::csv::{parse_readings, write_readings};
//! use flexjoint::simulate::{simulate, SimulateOptions};
//! use flexjoint::{examples, Structure};
//!
//! let s = Structure::build(&examples::cube::cube())?;
//! let opts = SimulateOptions { cases: Some(2), seed: 7, ..Default::default() };
//! let sim = simulate(&s, &s.nominal_parameters(), &s.sensor_set("joint")?, &opts)?;
//! let csv = write_readings(&sim.readings)?;
//! let V = sim.V_m;
//! let text = write_covariance(V.as_ref(), &csv, "meas.csv")?;
//! let back = parse_covariance(&text, "meas.cov.csv", &sim.readings, csv.as_bytes(), "meas.csv")?;
//! assert_eq!(back, V);
//! # Ok::<(), flexjoint::Error>(())
//! ```
#![allow(non_snake_case)]

use super::csv::Reading;
use super::IoError;
use crate::Error;
use faer::{Mat, MatRef};

/// The first words of a covariance file flexjoint writes.
pub const TAG: &str = "# flexjoint covariance V_m";

/// What precedes the readings' checksum in the header line.
const CHECKSUM_KEY: &str = "readings sha256 ";

/// Relative agreement required between √(V_m)_ii and reading i's sigma.
const DIAGONAL_RTOL: f64 = 1e-6;

/// `MEAS.cov.csv` beside `MEAS.csv` (`NAME.cov.csv` for any other name `NAME`).
pub fn sidecar_path(readings_path: &str) -> String {
    match readings_path.strip_suffix(".csv") {
        Some(stem) => format!("{stem}.cov.csv"),
        None => format!("{readings_path}.cov.csv"),
    }
}

/// The SHA-256 of `bytes`, 64 lowercase hex digits (the sidecar's checksum, the report's
/// provenance).
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// The readings file a covariance file's first line names when flexjoint wrote it (`Some("")`
/// when it names none), `None` when the line is not a flexjoint covariance header.
pub fn sidecar_of(first_line: &str) -> Option<String> {
    let rest = first_line.strip_prefix(TAG)?;
    let named = rest.split(',').next().unwrap_or("").trim();
    Some(named.strip_prefix("of ").unwrap_or(named).to_string())
}

/// The sidecar text of `V` for the readings CSV text `readings_csv` (written as the file
/// `readings_name`): the header with the SHA-256 of that text's bytes, then V_m row by row.
///
/// # Errors
///
/// [`IoError::CovarianceWrite`] for an entry that is not finite, and
/// [`IoError::CovarianceWriteShape`] when `V` is not square.
pub fn write_covariance(V: MatRef<'_, f64>, readings_csv: &str, readings_name: &str) -> Result<String, Error> {
    if V.nrows() != V.ncols() {
        return Err(IoError::CovarianceWriteShape {
            rows: V.nrows(),
            cols: V.ncols(),
        }
        .into());
    }
    let mut s = format!(
        "{TAG} of {readings_name}, {CHECKSUM_KEY}{}\n",
        sha256_hex(readings_csv.as_bytes())
    );
    for i in 0..V.nrows() {
        let row: Vec<String> = (0..V.ncols())
            .map(|j| {
                let v = V[(i, j)];
                if v.is_finite() {
                    Ok(format!("{v:.17e}"))
                } else {
                    Err(IoError::CovarianceWrite {
                        row: i + 1,
                        col: j + 1,
                        value: v,
                    })
                }
            })
            .collect::<Result<_, _>>()?;
        s.push_str(&row.join(","));
        s.push('\n');
    }
    Ok(s)
}

/// V_m from the sidecar text `text` (from the file `source_name`) for `readings`, parsed from
/// the bytes `readings_bytes` of the file `readings_name`. Blank (or whitespace-only) lines and
/// `#` comments are skipped; a header flexjoint wrote must carry the readings' checksum and it must match.
///
/// # Errors
///
/// - [`IoError::CovarianceChecksum`] for a flexjoint header without a checksum, and
///   [`IoError::CovarianceStale`] for one naming other bytes than `readings_bytes`.
/// - [`IoError::CovarianceSyntax`] for an entry that is not a number or a row of another
///   length than the first, and [`IoError::CovarianceEmpty`] for no rows at all.
/// - [`IoError::CovarianceShape`] when V_m is not one row and column per reading.
/// - [`IoError::CovarianceNonFinite`] for an entry that is not finite.
/// - [`IoError::CovarianceDiagonal`] where √(V_m)_ii differs from reading i's sigma by more
///   than 1e-6 relative (a reading without sigma is not compared).
pub fn parse_covariance(
    text: &str,
    source_name: &str,
    readings: &[Reading],
    readings_bytes: &[u8],
    readings_name: &str,
) -> Result<Mat<f64>, Error> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    check_checksum(text, source_name, readings_bytes, readings_name)?;
    let rows = matrix_rows(text, source_name)?;
    let n = readings.len();
    if rows.len() != n || rows[0].len() != n {
        return Err(IoError::CovarianceShape {
            source_name: source_name.into(),
            rows: rows.len(),
            cols: rows[0].len(),
            readings_name: readings_name.into(),
            readings: n,
        }
        .into());
    }
    let V = Mat::<f64>::from_fn(n, n, |i, j| rows[i][j]);
    for i in 0..n {
        for j in 0..n {
            if !V[(i, j)].is_finite() {
                return Err(IoError::CovarianceNonFinite {
                    source_name: source_name.into(),
                    row: i + 1,
                    col: j + 1,
                    value: V[(i, j)],
                }
                .into());
            }
        }
    }
    check_diagonal(&V, source_name, readings, readings_name)?;
    Ok(V)
}

/// A flexjoint header's checksum present and equal to the readings' bytes'. The checksum is the
/// first 64 lowercase hex digits after any `readings sha256 ` of the first line (the file name
/// before it may hold those words too).
fn check_checksum(text: &str, source_name: &str, readings_bytes: &[u8], readings_name: &str) -> Result<(), Error> {
    let first = text.split('\n').next().unwrap_or("");
    let named = first.match_indices(CHECKSUM_KEY).find_map(|(at, key)| {
        let hex = first.get(at + key.len()..)?.get(..64)?;
        hex.bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
            .then(|| hex.to_string())
    });
    match named {
        None if first.starts_with(TAG) => Err(IoError::CovarianceChecksum {
            source_name: source_name.into(),
        }
        .into()),
        None => Ok(()),
        Some(header) => {
            let actual = sha256_hex(readings_bytes);
            if header == actual {
                Ok(())
            } else {
                Err(IoError::CovarianceStale {
                    source_name: source_name.into(),
                    readings_name: readings_name.into(),
                    header,
                    actual,
                }
                .into())
            }
        }
    }
}

/// The numbers of every line that holds any (text after `#` is a comment), all rows as long
/// as the first.
fn matrix_rows(text: &str, source_name: &str) -> Result<Vec<Vec<f64>>, Error> {
    let syntax = |line: usize, message: String| -> Error {
        IoError::CovarianceSyntax {
            source_name: source_name.into(),
            line,
            message,
        }
        .into()
    };
    let mut rows: Vec<Vec<f64>> = vec![];
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let row = line
            .split(',')
            .map(|f| {
                let f = f.trim();
                f.parse::<f64>()
                    .map_err(|_| syntax(i + 1, format!("entry '{f}' is not a number")))
            })
            .collect::<Result<Vec<f64>, Error>>()?;
        if let Some(first) = rows.first() {
            if row.len() != first.len() {
                return Err(syntax(
                    i + 1,
                    format!("{} entries, where the first row has {}", row.len(), first.len()),
                ));
            }
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(IoError::CovarianceEmpty {
            source_name: source_name.into(),
        }
        .into());
    }
    Ok(rows)
}

/// √(V_m)_ii against each reading's sigma (1e-6 relative).
fn check_diagonal(V: &Mat<f64>, source_name: &str, readings: &[Reading], readings_name: &str) -> Result<(), Error> {
    for (i, r) in readings.iter().enumerate() {
        let Some(sigma) = r.sigma else { continue };
        let d = V[(i, i)].max(0.0).sqrt();
        if (d - sigma).abs() > DIAGONAL_RTOL * sigma.abs() {
            return Err(IoError::CovarianceDiagonal {
                source_name: source_name.into(),
                reading: i + 1,
                readings_name: readings_name.into(),
                sqrt_diagonal: d,
                sigma,
            }
            .into());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::model::{Dof, DofLabel};

    fn readings(sigmas: &[f64]) -> Vec<Reading> {
        sigmas
            .iter()
            .enumerate()
            .map(|(i, &s)| Reading {
                case: "c1".into(),
                label: DofLabel {
                    node: i as u64 + 1,
                    branch: None,
                    dof: Dof::Ux,
                },
                value: 1e-3,
                sigma: Some(s),
            })
            .collect()
    }

    #[test]
    fn the_sidecar_name_the_checksum_and_the_header() {
        assert_eq!(sidecar_path("dir/meas.csv"), "dir/meas.cov.csv");
        assert_eq!(sidecar_path("meas.txt"), "meas.txt.cov.csv");
        // FIPS 180-2's test vector for "abc"
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(
            sidecar_of("# flexjoint covariance V_m of m.csv, readings sha256 ab"),
            Some("m.csv".into())
        );
        assert_eq!(sidecar_of("# flexjoint covariance V_m"), Some(String::new()));
        assert_eq!(sidecar_of("1.0,0.0"), None);
    }

    #[test]
    fn written_and_read_back_the_same_to_the_bit_and_refused_when_stale() {
        let r = readings(&[1e-4, 2e-4]);
        let V = Mat::<f64>::from_fn(2, 2, |i, j| if i == j { [1e-8, 4e-8][i] } else { 1e-9 / 3.0 });
        let csv = "case,node,branch,dof,value,sigma\n";
        let text = write_covariance(V.as_ref(), csv, "m.csv").unwrap();
        assert!(text.starts_with("# flexjoint covariance V_m of m.csv, readings sha256 "));
        assert_eq!(
            parse_covariance(&text, "m.cov.csv", &r, csv.as_bytes(), "m.csv").unwrap(),
            V
        );
        let e = parse_covariance(&text, "m.cov.csv", &r, b"other", "m.csv").unwrap_err();
        assert!(matches!(e, Error::Io(IoError::CovarianceStale { .. })), "{e}");
        let damaged = text.replacen("readings sha256", "readings sha-256", 1);
        let e = parse_covariance(&damaged, "m.cov.csv", &r, csv.as_bytes(), "m.csv").unwrap_err();
        assert!(matches!(e, Error::Io(IoError::CovarianceChecksum { .. })), "{e}");
        // The checksum after any "readings sha256 " of the header, its first 64 hex digits.
        let sum = sha256_hex(csv.as_bytes());
        let wrong = sha256_hex(b"other");
        let ok = |head: String| {
            parse_covariance(
                &format!("{head}\n1e-8,0\n0,4e-8\n"),
                "m.cov.csv",
                &r,
                csv.as_bytes(),
                "m.csv",
            )
        };
        assert!(ok(format!("{TAG} of readings sha256 abc.csv, readings sha256 {sum}")).is_ok());
        assert!(ok(format!("{TAG} of m.csv, readings sha256 {sum}0")).is_ok());
        for stale in [
            format!("# hand made, readings sha256 {wrong}0"),
            format!("# readings sha256 x, readings sha256 {wrong}"),
        ] {
            let e = ok(stale.clone()).unwrap_err();
            assert!(matches!(e, Error::Io(IoError::CovarianceStale { .. })), "{stale}: {e}");
        }
        let e = ok(format!("{TAG} of m.csv, readings sha256 ééé")).unwrap_err();
        assert!(matches!(e, Error::Io(IoError::CovarianceChecksum { .. })), "{e}");
        let e = write_covariance(Mat::<f64>::zeros(2, 3).as_ref(), csv, "m.csv").unwrap_err();
        assert!(
            matches!(e, Error::Io(IoError::CovarianceWriteShape { rows: 2, cols: 3 })),
            "{e}"
        );
        let mut bad = V.clone();
        bad[(0, 1)] = f64::NAN;
        let e = write_covariance(bad.as_ref(), csv, "m.csv").unwrap_err();
        assert!(
            matches!(e, Error::Io(IoError::CovarianceWrite { row: 1, col: 2, .. })),
            "{e}"
        );
    }

    #[test]
    fn a_hand_made_matrix_is_checked_entry_by_entry() {
        let r = readings(&[1.0, 2.0]);
        let parse = |t: &str| parse_covariance(t, "h.cov.csv", &r, b"", "h.csv");
        assert_eq!(parse("1, 0.5\n0.5, 4 # a comment\n\n").unwrap()[(1, 1)], 4.0);
        let io = |t: &str| match parse(t).unwrap_err() {
            Error::Io(e) => e,
            e => panic!("{e}"),
        };
        assert!(matches!(io("1,x\n0,4\n"), IoError::CovarianceSyntax { line: 1, .. }));
        assert!(matches!(io("1,0\n0\n"), IoError::CovarianceSyntax { line: 2, .. }));
        assert!(matches!(io("# only a comment\n"), IoError::CovarianceEmpty { .. }));
        assert_eq!(
            parse("1,0\n   \n0,4\n").unwrap()[(1, 1)],
            4.0,
            "a whitespace-only line is blank"
        );
        assert!(matches!(
            io("1\n"),
            IoError::CovarianceShape {
                rows: 1,
                cols: 1,
                readings: 2,
                ..
            }
        ));
        assert!(matches!(
            io("1,0\n0,inf\n"),
            IoError::CovarianceNonFinite { row: 2, col: 2, .. }
        ));
        assert!(matches!(
            io("1,0\n0,4.1\n"),
            IoError::CovarianceDiagonal { reading: 2, .. }
        ));
    }
}
