//! Binding of the sim-to-real gap diagnosis ([`crate::diagnose`]): its options, custom
//! effects and the progress callback in; the report out as Python objects
//! ([`super::values::serde_out`]).

use super::args::{f64_in, opt_usize, str_in, uint_in};
use super::arrays::mat_in;
use super::errors::to_py;
use super::measurements::{readings_in, Row};
use super::model::PyModel;
use numpy::PyReadonlyArray2;
use pyo3::prelude::*;

/// Sim-to-real gap diagnosis; returns the report as a dict (docs/diagnosis.md).
#[pyfunction]
#[pyo3(signature = (model, readings, covariance = None, initial = None, alpha = None, draws = None, seed = None, max_steps = None, cluster_threshold = None, loo = None, families = None, custom = None, options = None, progress = None, baseline = None, notes = None))]
#[allow(clippy::too_many_arguments)]
pub fn diagnose<'py>(
    py: Python<'py>,
    model: &PyModel,
    readings: Vec<Row>,
    covariance: Option<PyReadonlyArray2<'py, f64>>,
    initial: Option<Bound<'py, PyAny>>,
    alpha: Option<&Bound<'py, PyAny>>,
    draws: Option<&Bound<'py, PyAny>>,
    seed: Option<&Bound<'py, PyAny>>,
    max_steps: Option<&Bound<'py, PyAny>>,
    cluster_threshold: Option<&Bound<'py, PyAny>>,
    loo: Option<bool>,
    families: Option<Vec<String>>,
    custom: Option<Vec<(String, PyReadonlyArray2<'py, f64>)>>,
    options: Option<Vec<(String, Bound<'py, PyAny>)>>,
    progress: Option<Bound<'py, PyAny>>,
    baseline: Option<Bound<'py, PyAny>>,
    notes: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyAny>> {
    use crate::diagnose::effects::{Candidate, Family};
    // None is the core's default (DiagnoseOptions::default, exported as DIAGNOSE_DEFAULTS).
    let defaults = crate::diagnose::DiagnoseOptions::default();
    let float_or = |v: Option<&Bound<'py, PyAny>>, name: &str, d: f64| -> PyResult<f64> {
        match v {
            Some(x) if !x.is_none() => f64_in(x, name),
            _ => Ok(d),
        }
    };
    let alpha = float_or(alpha, "alpha", defaults.alpha)?;
    let cluster_threshold = float_or(cluster_threshold, "cluster_threshold", defaults.cluster_threshold)?;
    let loo = loo.unwrap_or(defaults.loo);
    let draws = opt_usize(draws, "draws")?.unwrap_or(defaults.draws);
    let seed = match seed {
        Some(x) if !x.is_none() => uint_in(x, "seed")?,
        _ => defaults.seed,
    };
    let max_steps = opt_usize(max_steps, "max_steps")?.unwrap_or(defaults.max_steps);
    let rows = readings_in(readings)?;
    let v_m = covariance.map(|c| mat_in(&c, "covariance")).transpose()?;
    let init = match &initial {
        Some(v) if !v.is_none() => Some(model.params_in(Some(v), "initial")?),
        _ => None,
    };
    let fams = families
        .map(|names| {
            names
                .iter()
                .map(|nm| Family::from_name(nm))
                .collect::<Result<Vec<_>, _>>()
        })
        .transpose()
        .map_err(|e| to_py(e.into()))?;
    let mut extra = vec![];
    for (name, c) in custom.unwrap_or_default() {
        let cm = mat_in(&c, &format!("custom effect '{name}'"))?;
        extra.push(Candidate {
            site: crate::diagnose::effects::Site::Custom,
            family: Family::Custom,
            location: name.clone(),
            nodes: vec![],
            names: (0..cm.ncols()).map(|j| format!("{name}[{j}]")).collect(),
            C: cm,
        });
    }
    let mut opts = crate::diagnose::DiagnoseOptions {
        alpha,
        draws,
        seed,
        max_steps,
        cluster_threshold,
        loo,
        families: fams,
        baseline: match baseline.filter(|b| !b.is_none()) {
            Some(b) => str_in(&b, "baseline")?.parse().map_err(to_py)?,
            None => defaults.baseline,
        },
        input_notes: notes.unwrap_or_default(),
        ..Default::default()
    };
    for (name, v) in options.unwrap_or_default() {
        let v = f64_in(&v, &format!("option {name}"))?;
        opts.set(&name, v).map_err(to_py)?;
    }
    let callback = super::progress::Callback::new(progress)?;
    opts.refit.progress = callback.progress.clone();
    let s = model.s.clone();
    let rep = py
        .detach(move || crate::diagnose::diagnose(&s, &rows, v_m, init, extra, &opts))
        .map_err(to_py)?;
    callback.finish()?;
    super::values::serde_out(py, &rep, "the diagnosis report")
}
