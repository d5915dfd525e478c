//! Readings (measurements or computed responses) as CSV rows
//! `case,node,branch,dof,value,sigma`; `branch` is the branch element id for a rotation
//! at a flexible joint and empty otherwise; `sigma` is empty where not given.
//!
//! Written and read back, simulated readings are the same readings, to the last bit:
//!
//! ```
//! use flexjoint::io::csv::{parse_readings, write_readings};
//! use flexjoint::simulate::{simulate, SimulateOptions};
//! use flexjoint::{examples, Structure};
//!
//! let s = Structure::build(&examples::cube::cube())?;
//! let opts = SimulateOptions { cases: Some(2), seed: 7, ..Default::default() };
//! let sim = simulate(&s, &s.nominal_parameters(), &s.sensor_set("joint")?, &opts)?;
//! let text = write_readings(&sim.readings)?;
//! assert!(text.starts_with(flexjoint::io::csv::HEADER));
//! assert_eq!(parse_readings(&text, "readings.csv")?, sim.readings);
//! # Ok::<(), flexjoint::Error>(())
//! ```

use super::IoError;
use crate::frame::model::{Dof, DofLabel};
use crate::Error;

/// The readings CSV's header line.
pub const HEADER: &str = "case,node,branch,dof,value,sigma";

/// One reading: a value at a DOF in a load case, with its standard deviation if known.
#[derive(Debug, Clone, PartialEq)]
pub struct Reading {
    /// The load case's name.
    pub case: String,
    /// The DOF read.
    pub label: DofLabel,
    /// The value read (m for a translation, rad for a rotation).
    pub value: f64,
    /// Its standard deviation (same unit); None when the file gives none.
    pub sigma: Option<f64>,
}

/// Parse CSV text. Blank lines and lines starting with '#' are skipped; a UTF-8 byte-order
/// mark at the start (what spreadsheet programs write) is ignored.
///
/// # Errors
///
/// [`IoError::Csv`] with the line for an empty file, a header other than the expected one, a
/// row without six fields, a node, branch, DOF, value or sigma that does not parse, a value
/// that is not finite, a sigma that is not positive and finite, or a load case name that is
/// empty or could not be read back.
pub fn parse_readings(text: &str, source_name: &str) -> Result<Vec<Reading>, Error> {
    Ok(parse_readings_with_lines(text, source_name)?.0)
}

/// [`parse_readings`], with the line (1-based) each reading came from: what errors about a
/// reading name beside its file.
///
/// # Errors
///
/// Those of [`parse_readings`].
pub fn parse_readings_with_lines(text: &str, source_name: &str) -> Result<(Vec<Reading>, Vec<usize>), Error> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let err = |line: usize, message: String| -> Error {
        IoError::Csv {
            source_name: source_name.into(),
            line,
            message,
        }
        .into()
    };
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((hl, header)) = lines.next() else {
        return Err(err(1, format!("empty file; expected the header '{HEADER}'")));
    };
    let cols: Vec<String> = header.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
    let expected: Vec<&str> = HEADER.split(',').collect();
    if cols != expected {
        return Err(err(
            hl + 1,
            format!("header is '{}', expected '{HEADER}'", header.trim()),
        ));
    }
    let mut out = vec![];
    let mut at = vec![];
    for (i, line) in lines {
        let ln = i + 1;
        at.push(ln);
        let f: Vec<&str> = line.split(',').map(|c| c.trim()).collect();
        if f.len() != 6 {
            return Err(err(ln, format!("expected 6 fields, found {}", f.len())));
        }
        let node: u64 = f[1]
            .parse()
            .map_err(|_| err(ln, format!("node '{}' is not an integer id", f[1])))?;
        let branch = if f[2].is_empty() {
            None
        } else {
            Some(
                f[2].parse::<u64>()
                    .map_err(|_| err(ln, format!("branch '{}' is not an integer element id", f[2])))?,
            )
        };
        let dof =
            Dof::parse(f[3]).ok_or_else(|| err(ln, format!("dof '{}' is not one of ux, uy, uz, rx, ry, rz", f[3])))?;
        let value: f64 = f[4]
            .parse()
            .map_err(|_| err(ln, format!("value '{}' is not a number", f[4])))?;
        if !value.is_finite() {
            return Err(err(ln, format!("value '{}' is not finite", f[4])));
        }
        let sigma = if f[5].is_empty() {
            None
        } else {
            let s: f64 = f[5]
                .parse()
                .map_err(|_| err(ln, format!("sigma '{}' is not a number", f[5])))?;
            if !(s.is_finite() && s > 0.0) {
                return Err(err(ln, format!("sigma {s} must be positive and finite")));
            }
            Some(s)
        };
        if f[0].is_empty() {
            return Err(err(ln, "empty load case name".into()));
        }
        crate::frame::assembly::check_case_name(f[0]).map_err(|e| err(ln, e.to_string()))?;
        out.push(Reading {
            case: f[0].to_string(),
            label: DofLabel { node, branch, dof },
            value,
            sigma,
        });
    }
    Ok((out, at))
}

/// Read a CSV file (read-only).
///
/// # Errors
///
/// [`IoError::Read`] when the file cannot be read, else the errors of [`parse_readings`].
pub fn read_readings(path: &str) -> Result<Vec<Reading>, Error> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::Read {
        what: "readings",
        path: path.into(),
        message: e.to_string(),
    })?;
    parse_readings(&text, path)
}

/// Format readings as CSV text (17 significant digits, so values round-trip). The one
/// CSV writer: a case name the reader could not read back (see
/// [`crate::frame::assembly::check_case_name`]), or a value or sigma that is not finite
/// (or a sigma not positive), is refused rather than written.
///
/// # Errors
///
/// [`IoError::CsvWrite`] with the row for a case name the reader could not read back, a
/// value that is not finite, or a sigma that is not positive and finite.
pub fn write_readings(rows: &[Reading]) -> Result<String, IoError> {
    let mut s = String::from(HEADER);
    s.push('\n');
    for (i, r) in rows.iter().enumerate() {
        let bad = |message: String| IoError::CsvWrite { row: i, message };
        crate::frame::assembly::check_case_name(&r.case).map_err(|e| bad(e.to_string()))?;
        if !r.value.is_finite() {
            return Err(bad(format!("value {} is not finite", r.value)));
        }
        if let Some(sg) = r.sigma {
            if !(sg.is_finite() && sg > 0.0) {
                return Err(bad(format!("sigma {sg} must be positive and finite")));
            }
        }
        let branch = r.label.branch.map(|b| b.to_string()).unwrap_or_default();
        let sigma = r.sigma.map(|x| format!("{x:.17e}")).unwrap_or_default();
        s.push_str(&format!(
            "{},{},{},{},{:.17e},{}\n",
            r.case, r.label.node, branch, r.label.dof, r.value, sigma
        ));
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roundtrip_and_errors() {
        let rows = vec![
            Reading {
                case: "c1".into(),
                label: DofLabel {
                    node: 7,
                    branch: Some(6),
                    dof: Dof::Rx,
                },
                value: 1.25e-3,
                sigma: Some(1e-5),
            },
            Reading {
                case: "c1".into(),
                label: DofLabel {
                    node: 7,
                    branch: None,
                    dof: Dof::Uz,
                },
                value: -0.1,
                sigma: None,
            },
        ];
        let text = write_readings(&rows).unwrap();
        assert_eq!(parse_readings(&text, "t").unwrap(), rows);
        let bad = "case,node,branch,dof,value,sigma\nc1,7,,uq,1.0,\n";
        let e = parse_readings(bad, "m.csv").unwrap_err().to_string();
        assert!(e.contains("m.csv, line 2") && e.contains("uq"), "{e}");
        let nan = "case,node,branch,dof,value,sigma\nc1,7,,ux,NaN,\n";
        assert!(parse_readings(nan, "m").unwrap_err().to_string().contains("not finite"));
        let sig = "case,node,branch,dof,value,sigma\nc1,7,,ux,1.0,0\n";
        assert!(parse_readings(sig, "m").unwrap_err().to_string().contains("positive"));
    }

    #[test]
    fn case_names_the_reader_cannot_carry_are_refused_by_the_writer() {
        let row = |case: &str| Reading {
            case: case.into(),
            label: DofLabel {
                node: 1,
                branch: None,
                dof: Dof::Ux,
            },
            value: 1.0,
            sigma: Some(0.1),
        };
        for bad in ["#1", " #1", "a,b", "a\"b", "a\nb", " c1", ""] {
            let e = write_readings(&[row("ok"), row(bad)]).unwrap_err();
            assert!(matches!(e, IoError::CsvWrite { row: 1, .. }), "{bad:?}: {e}");
        }
        // what the writer accepts, the reader reads back, row for row
        let text = write_readings(&[row("case 1"), row("c-2/x")]).unwrap();
        assert_eq!(parse_readings(&text, "t").unwrap().len(), 2);
        let mut r = row("c");
        r.value = f64::INFINITY;
        assert!(write_readings(&[r]).is_err());
    }
}
