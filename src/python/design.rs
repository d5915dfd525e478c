//! Bindings of the test design ([`crate::design`]): the request and the plan cross as JSON
//! text (the plan is a file format), the candidates' rows as a NumPy array.

use super::args::{label_out, Label};
use super::errors::to_py;
use super::model::{build_detached, PyModel};
use crate::design::{self as core, DesignError, Plan, Request};
use numpy::ndarray::{Array2, Array3};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn request_in(text: &str) -> PyResult<Request> {
    serde_json::from_str(text).map_err(|e| to_py(DesignError::BadRequest { reason: e.to_string() }.into()))
}

/// The test design of `request` (JSON of [`Request`]) on `model`: the plan as a dict;
/// `progress(stage, done, total)` is called as its stages proceed ([`core::design_with`]).
#[pyfunction]
#[pyo3(signature = (model, request, progress = None))]
pub fn design<'py>(
    py: Python<'py>,
    model: &PyModel,
    request: &str,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let callback = super::progress::Callback::new(progress)?;
    let req = request_in(request)?;
    let s = model.s.clone();
    let p = callback.progress.clone();
    let plan = py.detach(move || core::design_with(&s, &req, &p)).map_err(to_py)?;
    callback.finish()?;
    super::values::serde_out(py, &plan, "the test plan")
}

/// The candidates' whitened sensitivity rows of `request` (its candidates and noise): a dict
/// of names, channels, cases, rows (cases x channels x parameters), sigma and response
/// (cases x channels). The tests' baselines are computed from it.
#[pyfunction]
pub fn design_information<'py>(py: Python<'py>, model: &PyModel, request: &str) -> PyResult<Bound<'py, PyDict>> {
    let req = request_in(request)?;
    let s = model.s.clone();
    let inf = py
        .detach(move || -> crate::Result<_> {
            let cand = req.candidates.validate(&s)?;
            core::information::information(&s, &cand, &req.noise)
        })
        .map_err(to_py)?;
    let (nc, nch, np) = (inf.cases.len(), inf.n_channels(), inf.n_params());
    let d = PyDict::new(py);
    d.set_item("names", inf.names.clone())?;
    let channels: Vec<Label> = inf.channels.iter().map(label_out).collect();
    d.set_item("channels", channels)?;
    d.set_item("n_fixed", inf.n_fixed)?;
    d.set_item("cases", inf.cases.clone())?;
    let rows = Array3::from_shape_fn((nc, nch, np), |(c, i, p)| inf.rows[c][(i, p)]);
    d.set_item("rows", rows.into_pyarray(py))?;
    let sigma = Array2::from_shape_fn((nc, nch), |(c, i)| inf.sigma[c][i]);
    d.set_item("sigma", sigma.into_pyarray(py))?;
    let response = Array2::from_shape_fn((nc, nch), |(c, i)| inf.response[c][i]);
    d.set_item("response", response.into_pyarray(py))?;
    Ok(d)
}

/// The discrimination's effect columns of `request` (its candidates and noise): a dict of
/// families, locations, q (parameters per family) and columns (cases x channels x sum q: the
/// whitened sensitivity of each family's one-prior-sd effect, families side by side), in the
/// order of `design_information`'s rows. The tests recompute the separations from it.
#[pyfunction]
pub fn design_effects<'py>(py: Python<'py>, model: &PyModel, request: &str) -> PyResult<Bound<'py, PyDict>> {
    let req = request_in(request)?;
    let s = model.s.clone();
    let eff = py
        .detach(move || -> crate::Result<_> {
            let cand = req.candidates.validate(&s)?;
            let inf = core::information::information(&s, &cand, &req.noise)?;
            core::discriminate::effects(&s, &cand, &inf)
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    let families: Vec<&str> = eff.families.iter().map(|f| f.name()).collect();
    d.set_item("families", families)?;
    d.set_item("locations", eff.locations.clone())?;
    d.set_item("q", eff.q.clone())?;
    let (nc, nch, nq) = (
        eff.cols.len(),
        eff.cols.first().map_or(0, |m| m.nrows()),
        eff.q.iter().sum::<usize>(),
    );
    let cols = Array3::from_shape_fn((nc, nch, nq), |(c, i, j)| eff.cols[c][(i, j)]);
    d.set_item("columns", cols.into_pyarray(py))?;
    Ok(d)
}

/// The model with the plan's load cases and a sensor set `design` (plan as JSON text).
#[pyfunction]
pub fn designed_model(py: Python<'_>, model: &PyModel, plan: &str) -> PyResult<PyModel> {
    let plan: Plan = serde_json::from_str(plan).map_err(|e| {
        to_py(
            DesignError::BadRequest {
                reason: format!("plan: {e}"),
            }
            .into(),
        )
    })?;
    let m = core::plan::designed_model(&model.s.model, &plan).map_err(|e| to_py(e.into()))?;
    build_detached(py, m)
}
