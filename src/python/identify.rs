//! Bindings of the identification ([`crate::identify`]): weighted least squares (`identify`,
//! with the compliance coordinates of full joints), the rigid-zone model (`identify_zone`)
//! and the deterministic approach (`deterministic`). The estimators return their
//! [`crate::identify::Fit`] as one dict ([`super::fit::fit_out`]); the readings' own notes
//! (`notes`, such as the CSV reader's fallback to a diagonal V_m) go to the core
//! ([`crate::identify::Options::input_notes`]), which puts them first.

use super::args::opt_usize;
use super::arrays::{mat_in, vec_out};
use super::errors::{prefixed, to_py};
use super::fit::fit_out;
use super::measurements::rows_arg;
use super::model::{build_detached, PyModel};
use crate::identify::Fit;
use numpy::PyReadonlyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Weighted least-squares identification (section IV). Returns a dict. An option left None is
/// the core's ([`crate::identify::Options::default`]; `max_iterations`:
/// [`crate::identify::default_max_iterations`]).
#[pyfunction]
#[pyo3(signature = (model, readings, covariance = None, initial = None, schedule = None, fixed_point_steps = None, max_iterations = None, step_tol = None, damped = None, prior = None, restarts = None, refuse_undetermined = None, progress = None, notes = None))]
#[allow(clippy::too_many_arguments)]
pub fn identify<'py>(
    py: Python<'py>,
    model: &PyModel,
    readings: Bound<'py, PyAny>,
    covariance: Option<PyReadonlyArray2<'py, f64>>,
    initial: Option<Bound<'py, PyAny>>,
    schedule: Option<&str>,
    fixed_point_steps: Option<Bound<'py, PyAny>>,
    max_iterations: Option<Bound<'py, PyAny>>,
    step_tol: Option<f64>,
    damped: Option<bool>,
    prior: Option<(f64, Vec<(String, f64)>)>,
    restarts: Option<Bound<'py, PyAny>>,
    refuse_undetermined: Option<bool>,
    progress: Option<Bound<'py, PyAny>>,
    notes: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    use crate::identify::{Options, Problem, Schedule};
    let callback = super::progress::Callback::new(progress)?;
    let d = Options::default();
    let restarts = opt_usize(restarts.as_ref(), "restarts")?.unwrap_or(d.restarts);
    let rows = rows_arg(&readings, "readings")?;
    let fixed_point_steps = opt_usize(fixed_point_steps.as_ref(), "fixed_point_steps")?.unwrap_or(d.fixed_point_steps);
    let max_iterations = opt_usize(max_iterations.as_ref(), "max_iterations")?
        .unwrap_or_else(|| crate::identify::default_max_iterations(&model.s));
    let v_m = covariance.map(|c| mat_in(&c, "covariance")).transpose()?;
    let init = model.params_in(initial.as_ref(), "initial")?;
    model
        .s
        .check_parameters(&init)
        .map_err(|e| prefixed(to_py(e), "initial"))?;
    let schedule: Schedule = match schedule {
        None => d.schedule,
        Some(name) => name
            .parse()
            .map_err(|e: crate::identify::IdentifyError| to_py(e.into()))?,
    };
    let opts = Options {
        schedule,
        fixed_point_steps,
        max_iterations,
        step_tol: step_tol.unwrap_or(d.step_tol),
        damped: damped.unwrap_or(d.damped),
        prior: prior.map(|(factor, factors)| crate::identify::fit::Prior { factor, factors }),
        restarts,
        refuse_undetermined: refuse_undetermined.unwrap_or(d.refuse_undetermined),
        progress: callback.progress.clone(),
        input_notes: notes.unwrap_or_default(),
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
    fit_out(py, &Fit::try_from(&est).map_err(to_py)?)
}

/// The rigid-zone joint model (docs/joint-models.md): springs and zone lengths of every joint
/// with a `zone` (or, with `offsets`, full offset vectors; with `kt`, translational springs),
/// identified together. Returns the fit's dict, with `model`: the model with the estimates
/// written in.
#[pyfunction]
#[pyo3(signature = (model, readings, covariance = None, max_iterations = None, offsets = false, kt = false, prior = None, refuse_undetermined = None, progress = None, notes = None))]
#[allow(clippy::too_many_arguments)]
pub fn identify_zone<'py>(
    py: Python<'py>,
    model: &PyModel,
    readings: Bound<'py, PyAny>,
    covariance: Option<PyReadonlyArray2<'py, f64>>,
    max_iterations: Option<Bound<'py, PyAny>>,
    offsets: bool,
    kt: bool,
    prior: Option<(f64, Vec<(String, f64)>)>,
    refuse_undetermined: Option<bool>,
    progress: Option<Bound<'py, PyAny>>,
    notes: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let callback = super::progress::Callback::new(progress)?;
    let rows = rows_arg(&readings, "readings")?;
    let v_m = covariance.map(|c| mat_in(&c, "covariance")).transpose()?;
    let max_iterations =
        opt_usize(max_iterations.as_ref(), "max_iterations")?.unwrap_or(crate::identify::zone::MAX_ITERATIONS);
    let d = crate::identify::Options::default();
    // A prior and `refuse_undetermined` false are passed on for the core to refuse by name.
    let opts = crate::identify::Options {
        max_iterations,
        progress: callback.progress.clone(),
        prior: prior.map(|(factor, factors)| crate::identify::fit::Prior { factor, factors }),
        refuse_undetermined: refuse_undetermined.unwrap_or(d.refuse_undetermined),
        input_notes: notes.unwrap_or_default(),
        ..d
    };
    let s = model.s.clone();
    let est = py
        .detach(move || {
            let zm = crate::identify::zone::ZoneModel { offsets, kt };
            crate::identify::zone::identify_zone_on(&s, &rows, v_m, &opts, &zm)
        })
        .map_err(to_py)?;
    callback.finish()?;
    let d = fit_out(py, &Fit::try_from(&est).map_err(to_py)?)?;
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
