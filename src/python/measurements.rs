//! Readings across the boundary: the `(case, node, branch, dof, value, sigma)` rows in and
//! out, the readings CSV (read, parse, write) and simulated measurements (`simulate`).

use super::args::{
    f64_in, label_arg, label_in, labels_arg, number_in, opt_number_in, opt_uint_in, pair_in, seq_in, str_in, usize_in,
};
use super::arrays::{mat_out, vec_out};
use super::errors::{input_error, to_py};
use super::model::PyModel;
use crate::io;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

pub(super) type Row = (String, u64, Option<u64>, String, f64, Option<f64>);
/// (rows, V_m, exact values)
type Simulated<'py> = (Vec<Row>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

/// Readings `(case, node, branch, dof, value, sigma)` from any sequence of 6-item
/// sequences, each field checked and named.
pub(super) fn rows_arg(v: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<io::Reading>> {
    seq_in(v, what)?
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let w = format!("{what}[{i}]");
            let f = seq_in(row, &w)?;
            if f.len() != 6 {
                return Err(input_error(&format!(
                    "{w} must be (case, node, branch, dof, value, sigma), got {} items",
                    f.len()
                )));
            }
            let case = str_in(&f[0], &format!("{w}: case"))?;
            let label = label_arg(
                &pyo3::types::PyTuple::new(row.py(), [&f[1], &f[2], &f[3]])?.into_any(),
                &w,
            )?;
            let value = f64_in(&f[4], &format!("{w}: value"))?;
            if !value.is_finite() {
                return Err(input_error(&format!("{w}: value {value} is not finite")));
            }
            let sigma = if f[5].is_none() {
                None
            } else {
                let sg = f64_in(&f[5], &format!("{w}: sigma"))?;
                if !(sg.is_finite() && sg > 0.0) {
                    return Err(input_error(&format!("{w}: sigma {sg} must be positive and finite")));
                }
                Some(sg)
            };
            Ok(io::Reading {
                case,
                label,
                value,
                sigma,
            })
        })
        .collect()
}

pub(super) fn readings_in(rows: Vec<Row>) -> PyResult<Vec<io::Reading>> {
    rows.into_iter()
        .enumerate()
        .map(|(i, (case, node, branch, dof, value, sigma))| {
            if !value.is_finite() {
                return Err(input_error(&format!("reading {i}: value {value} is not finite")));
            }
            if let Some(sg) = sigma {
                if !(sg.is_finite() && sg > 0.0) {
                    return Err(input_error(&format!(
                        "reading {i}: sigma {sg} must be positive and finite"
                    )));
                }
            }
            Ok(io::Reading {
                case,
                label: label_in(&(node, branch, dof))?,
                value,
                sigma,
            })
        })
        .collect()
}

fn readings_out(rows: &[io::Reading]) -> Vec<Row> {
    rows.iter()
        .map(|r| {
            (
                r.case.clone(),
                r.label.node,
                r.label.branch,
                r.label.dof.name().to_string(),
                r.value,
                r.sigma,
            )
        })
        .collect()
}

/// Simulated measurements (section V). Returns (rows, V_m, exact). An option left None is the
/// core's ([`crate::simulate::SimulateOptions::default`]).
#[pyfunction]
#[pyo3(signature = (model, sensors, parameters = None, relative = None, absolute = None, floor = None, weight_relative = None, seed = None, bias = None, reference = None, cases = None, averaging = None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    model: &PyModel,
    sensors: Bound<'py, PyAny>,
    parameters: Option<Bound<'py, PyAny>>,
    relative: Option<Bound<'py, PyAny>>,
    absolute: Option<Bound<'py, PyAny>>,
    floor: Option<Bound<'py, PyAny>>,
    weight_relative: Option<Bound<'py, PyAny>>,
    seed: Option<Bound<'py, PyAny>>,
    bias: Option<Bound<'py, PyAny>>,
    reference: Option<bool>,
    cases: Option<Bound<'py, PyAny>>,
    averaging: Option<Bound<'py, PyAny>>,
) -> PyResult<Simulated<'py>> {
    let params = model.params_in(parameters.as_ref(), "parameters")?;
    let labels = labels_arg(&sensors, "sensors")?;
    let d = crate::simulate::SimulateOptions::default();
    let seed = opt_uint_in(seed.as_ref(), "seed")?.unwrap_or(d.seed);
    let cases = match opt_uint_in(cases.as_ref(), "cases")? {
        None => None,
        Some(c) => Some(usize::try_from(c).map_err(|_| input_error(&format!("cases = {c} is too large")))?),
    };
    let averaging = match averaging.filter(|a| !a.is_none()) {
        None => None,
        Some(a) => {
            let (points, spacing) = pair_in(&a, "averaging", "(points, spacing)")?;
            Some(crate::simulate::Averaging {
                points: usize_in(&points, "averaging points")?,
                spacing: number_in(&spacing, "averaging spacing")?,
            })
        }
    };
    // One number for both kinds, or a pair (any sequence of two, an array too).
    let floor = match floor.filter(|f| !f.is_none()) {
        None => None,
        Some(f) if f.extract::<f64>().is_ok() => {
            let v = number_in(&f, "floor")?;
            Some([v, v])
        }
        Some(f) if f.is_instance_of::<pyo3::types::PyString>() => {
            return Err(input_error(&format!(
                "floor must be a number or a pair (translations in m, rotations in rad), got the string {f}"
            )));
        }
        Some(f) => {
            let (t, r) = pair_in(&f, "floor", "(translations in m, rotations in rad)")?;
            Some([
                number_in(&t, "floor (translations)")?,
                number_in(&r, "floor (rotations)")?,
            ])
        }
    };
    let opts = crate::simulate::SimulateOptions {
        relative: opt_number_in(relative.as_ref(), "noise")?.unwrap_or(d.relative),
        absolute: opt_number_in(absolute.as_ref(), "absolute")?,
        floor,
        weight_relative: opt_number_in(weight_relative.as_ref(), "weight_relative")?.unwrap_or(d.weight_relative),
        seed,
        bias: opt_number_in(bias.as_ref(), "bias")?.unwrap_or(d.bias),
        reference: reference.unwrap_or(d.reference),
        cases,
        averaging,
    };
    let s = model.s.clone();
    let sim = py
        .detach(move || crate::simulate::simulate(&s, &params, &labels, &opts))
        .map_err(to_py)?;
    Ok((
        readings_out(&sim.readings),
        mat_out(py, &sim.V_m),
        vec_out(py, sim.exact),
    ))
}

/// Parse a readings CSV file (`case,node,branch,dof,value,sigma`) with file and line in errors.
#[pyfunction]
pub fn read_readings(path: &str) -> PyResult<Vec<Row>> {
    Ok(readings_out(&io::read_readings(path).map_err(to_py)?))
}

/// Parse readings CSV text; `source` names it in errors.
#[pyfunction]
#[pyo3(signature = (text, source = "<string>"))]
pub fn parse_readings(text: &str, source: &str) -> PyResult<Vec<Row>> {
    Ok(readings_out(&io::parse_readings(text, source).map_err(to_py)?))
}

/// (rows, V_m or None, the readings' realpath and sha256, the line of each reading, the
/// covariance file, its realpath and sha256 or None, notes): [`io::read_measurements`].
type Read<'py> = (
    Vec<Row>,
    Option<Bound<'py, PyArray2<f64>>>,
    Option<String>,
    String,
    Vec<usize>,
    Option<(String, Option<String>, String)>,
    Vec<String>,
);

/// A readings CSV and its covariance (`covariance`: "auto", a path, or None for the sigma
/// column), read by the core's one reader ([`io::read_measurements`]).
#[pyfunction]
#[pyo3(signature = (path, covariance = Some("auto")), text_signature = "(path, covariance='auto')")]
pub fn read_measurements<'py>(py: Python<'py>, path: &str, covariance: Option<&str>) -> PyResult<Read<'py>> {
    let source = match covariance {
        None => io::CovarianceSource::Diagonal,
        Some("auto") => io::CovarianceSource::Auto,
        Some(p) => io::CovarianceSource::File(p.to_string()),
    };
    let m = io::read_measurements(path, &source).map_err(to_py)?;
    Ok((
        readings_out(&m.readings),
        m.V_m.as_ref().map(|v| mat_out(py, v)),
        m.realpath,
        m.sha256,
        m.lines,
        m.covariance.map(|c| (c.path, c.realpath, c.sha256)),
        m.notes,
    ))
}

/// The covariance sidecar's text for V_m and the readings CSV text it belongs to
/// ([`io::covariance::write_covariance`]).
#[pyfunction]
#[allow(non_snake_case)]
pub fn covariance_csv(
    V: numpy::PyReadonlyArray2<'_, f64>,
    readings_csv: &str,
    readings_name: &str,
) -> PyResult<String> {
    // Not `mat_in`: a non-finite entry is the core's error to name (CovarianceWrite).
    let v = V.as_array();
    let V = faer::Mat::<f64>::from_fn(v.nrows(), v.ncols(), |i, j| v[(i, j)]);
    io::covariance::write_covariance(V.as_ref(), readings_csv, readings_name).map_err(to_py)
}

/// `MEAS.cov.csv` beside `MEAS.csv` ([`io::covariance::sidecar_path`]).
#[pyfunction]
pub fn sidecar_path(readings_path: &str) -> String {
    io::covariance::sidecar_path(readings_path)
}

/// The readings file a flexjoint covariance header names ("" when none), None when
/// `first_line` is not one ([`io::covariance::sidecar_of`]).
#[pyfunction]
pub fn covariance_sidecar_of(first_line: &str) -> Option<String> {
    io::covariance::sidecar_of(first_line)
}

/// Readings as CSV text (the one writer, `src/io/csv.rs`): refuses case names the reader
/// could not read back and values that are not finite.
#[pyfunction]
pub fn write_readings(rows: Bound<'_, PyAny>) -> PyResult<String> {
    let rows = rows_arg(&rows, "readings")?;
    io::write_readings(&rows).map_err(|e| to_py(e.into()))
}
