//! Bindings of the identification ([`crate::identify`]): weighted least squares (`identify`,
//! with the compliance coordinates of full joints), the rigid-zone model (`identify_zone`)
//! and the deterministic approach (`deterministic`), each returning its result as a dict.

use super::args::opt_usize;
use super::arrays::{mat_in, mat_out, vec_out};
use super::errors::{prefixed, to_py};
use super::measurements::rows_arg;
use super::model::{build_detached, PyModel};
use numpy::PyReadonlyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Weighted least-squares identification (section IV). Returns a dict.
#[pyfunction]
#[pyo3(signature = (model, readings, covariance = None, initial = None, schedule = "combined", fixed_point_steps = None, max_iterations = None, step_tol = 1e-9, damped = true, prior_factor = None, restarts = None, progress = None))]
#[allow(clippy::too_many_arguments)]
pub fn identify<'py>(
    py: Python<'py>,
    model: &PyModel,
    readings: Bound<'py, PyAny>,
    covariance: Option<PyReadonlyArray2<'py, f64>>,
    initial: Option<Bound<'py, PyAny>>,
    schedule: &str,
    fixed_point_steps: Option<Bound<'py, PyAny>>,
    max_iterations: Option<Bound<'py, PyAny>>,
    step_tol: f64,
    damped: bool,
    prior_factor: Option<f64>,
    restarts: Option<Bound<'py, PyAny>>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    use crate::identify::{Options, Problem, Schedule};
    let callback = super::progress::Callback::new(progress)?;
    let restarts = opt_usize(restarts.as_ref(), "restarts")?.unwrap_or(Options::default().restarts);
    let rows = rows_arg(&readings, "readings")?;
    let fixed_point_steps = opt_usize(fixed_point_steps.as_ref(), "fixed_point_steps")?.unwrap_or(3);
    let max_iterations = opt_usize(max_iterations.as_ref(), "max_iterations")?
        .unwrap_or_else(|| crate::identify::default_max_iterations(&model.s));
    let v_m = covariance.map(|c| mat_in(&c, "covariance")).transpose()?;
    let init = model.params_in(initial.as_ref(), "initial")?;
    model
        .s
        .check_parameters(&init)
        .map_err(|e| prefixed(to_py(e), "initial"))?;
    let schedule: Schedule = schedule
        .parse()
        .map_err(|e: crate::identify::IdentifyError| to_py(e.into()))?;
    let opts = Options {
        schedule,
        fixed_point_steps,
        max_iterations,
        step_tol,
        damped,
        prior: prior_factor.map(|factor| crate::identify::fit::Prior { factor }),
        restarts,
        progress: callback.progress.clone(),
        ..Default::default()
    };
    opts.validate().map_err(|e| to_py(e.into()))?;
    let s = model.s.clone();
    let est = py
        .detach(move || -> crate::Result<_> {
            let p = Problem::new(&s, &rows, v_m)?;
            crate::identify::identify(&p, &init, &opts)
        })
        .map_err(to_py)?;
    callback.finish()?;
    let d = PyDict::new(py);
    d.set_item("names", est.names.clone())?;
    d.set_item("values", vec_out(py, est.values.clone()))?;
    d.set_item("std", vec_out(py, est.std.clone()))?;
    d.set_item("covariance", mat_out(py, &est.covariance))?;
    d.set_item("correlation", mat_out(py, &est.correlation))?;
    d.set_item("residuals", vec_out(py, est.residuals.clone()))?;
    d.set_item("chi2", est.chi2)?;
    d.set_item("dof", est.dof)?;
    d.set_item("iterations", est.iterations)?;
    d.set_item("converged", est.converged)?;
    d.set_item(
        "stop_reason",
        est.stop.map(|r| {
            serde_json::to_value(r)
                .expect("serializes")
                .as_str()
                .unwrap_or("")
                .to_string()
        }),
    )?;
    d.set_item("optimality", est.optimality)?;
    d.set_item("restarts", est.restarts)?;
    d.set_item(
        "not_determined",
        est.not_determined
            .iter()
            .map(|&j| est.names[j].clone())
            .collect::<Vec<_>>(),
    )?;
    d.set_item("condition", est.condition)?;
    d.set_item("notes", est.notes.clone())?;
    d.set_item(
        "at_bound",
        est.at_bound.iter().map(|&j| est.names[j].clone()).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "poorly_determined",
        est.poorly_determined
            .iter()
            .map(|&j| est.names[j].clone())
            .collect::<Vec<_>>(),
    )?;
    d.set_item(
        "history",
        serde_json::to_string(&est.history).expect("history serializes"),
    )?;
    if let Some(ic) = &est.information_coordinates {
        // With full joints: the compliance entries and their (honest) covariance.
        let c = PyDict::new(py);
        c.set_item("names", ic.names.clone())?;
        c.set_item("values", vec_out(py, ic.values.clone()))?;
        c.set_item("std", vec_out(py, ic.std.clone()))?;
        c.set_item("covariance", mat_out(py, &ic.covariance))?;
        d.set_item("compliance", c)?;
    }
    Ok(d)
}

/// The rigid-zone joint model (docs/joint-models.md): springs and zone lengths of every joint
/// with a `zone` (or, with `offsets`, full offset vectors; with `kt`, translational springs),
/// identified together. Returns a dict (std None where Eq. 10 does not apply).
#[pyfunction]
#[pyo3(signature = (model, readings, covariance = None, max_iterations = None, offsets = false, kt = false, progress = None))]
#[allow(clippy::too_many_arguments)]
pub fn identify_zone<'py>(
    py: Python<'py>,
    model: &PyModel,
    readings: Bound<'py, PyAny>,
    covariance: Option<PyReadonlyArray2<'py, f64>>,
    max_iterations: Option<Bound<'py, PyAny>>,
    offsets: bool,
    kt: bool,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let callback = super::progress::Callback::new(progress)?;
    let rows = rows_arg(&readings, "readings")?;
    let v_m = covariance.map(|c| mat_in(&c, "covariance")).transpose()?;
    let max_iterations =
        opt_usize(max_iterations.as_ref(), "max_iterations")?.unwrap_or(crate::identify::zone::MAX_ITERATIONS);
    let opts = crate::identify::Options {
        max_iterations,
        progress: callback.progress.clone(),
        ..Default::default()
    };
    let m = model.s.model.clone();
    let est = py
        .detach(move || {
            let zm = crate::identify::zone::ZoneModel { offsets, kt };
            crate::identify::zone::identify_zone_with(&m, &rows, v_m, &opts, &zm)
        })
        .map_err(to_py)?;
    callback.finish()?;
    let d = PyDict::new(py);
    d.set_item("names", est.names.clone())?;
    d.set_item("values", vec_out(py, est.values.clone()))?;
    d.set_item("std", est.std.clone())?;
    // Eq. 10's covariance from the core; None in the rows and columns of a withheld std (a
    // parameter at its bound), where it is not an interior-point covariance.
    let n = est.std.len();
    let covariance: Vec<Vec<Option<f64>>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| (est.std[i].is_some() && est.std[j].is_some()).then(|| est.covariance[(i, j)]))
                .collect()
        })
        .collect();
    d.set_item("covariance", covariance)?;
    d.set_item("correlation", mat_out(py, &est.correlation))?;
    d.set_item("chi2", est.chi2)?;
    d.set_item("dof", est.dof)?;
    d.set_item("iterations", est.iterations)?;
    d.set_item("converged", est.converged)?;
    d.set_item("condition", est.condition)?;
    d.set_item("notes", est.notes.clone())?;
    let at_bound: Vec<String> = est
        .names
        .iter()
        .zip(&est.std)
        .filter(|(_, s)| s.is_none())
        .map(|(n, _)| n.clone())
        .collect();
    d.set_item("at_bound", at_bound)?;
    let poorly: Vec<String> = est.poorly_determined.iter().map(|&i| est.names[i].clone()).collect();
    d.set_item("poorly_determined", poorly)?;
    d.set_item("model", build_detached(py, est.model)?)?;
    Ok(d)
}

/// The deterministic approach (section VI-A): p selected readings, square Newton solve.
#[pyfunction]
#[pyo3(signature = (model, readings, covariance = None, initial = None, max_iterations = None))]
pub fn deterministic<'py>(
    py: Python<'py>,
    model: &PyModel,
    readings: Bound<'py, PyAny>,
    covariance: Option<PyReadonlyArray2<'py, f64>>,
    initial: Option<Bound<'py, PyAny>>,
    max_iterations: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    use crate::identify::{Options, Problem};
    let rows = rows_arg(&readings, "readings")?;
    let max_iterations = opt_usize(max_iterations.as_ref(), "max_iterations")?
        .unwrap_or_else(|| crate::identify::default_max_iterations(&model.s));
    let v_m = covariance.map(|c| mat_in(&c, "covariance")).transpose()?;
    let init = model.params_in(initial.as_ref(), "initial")?;
    model
        .s
        .check_parameters(&init)
        .map_err(|e| prefixed(to_py(e), "initial"))?;
    let opts = Options {
        max_iterations,
        ..Default::default()
    };
    let s = model.s.clone();
    let est = py
        .detach(move || -> crate::Result<_> {
            let p = Problem::new(&s, &rows, v_m)?;
            crate::identify::deterministic(&p, &init, &opts)
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("values", vec_out(py, est.values))?;
    d.set_item("selected", est.selected)?;
    d.set_item("iterations", est.iterations)?;
    d.set_item("converged", est.converged)?;
    Ok(d)
}
