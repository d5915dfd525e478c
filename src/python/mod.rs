//! PyO3 bindings: the flat native module `flexjoint._core`. Wrapper types are
//! `Py`-prefixed here and exposed under clean names; the Python package re-exports
//! them and adds conveniences.
//!
//! Where each thing lives:
//! - `model.rs`: the `Model` class (construction, the transformations that return a new
//!   model, DOF, sensor and joint queries; every Python method of `Model` is declared there).
//! - `analysis.rs`: the static solve, responses, condensation (the `Condensed` class),
//!   flexibility (run by `Model`'s methods) and the MDSE comparison (`mdse`,
//!   `mdse_flexibility`).
//! - `measurements.rs`: readings in and out, the readings CSV (`read_readings`,
//!   `parse_readings`, `write_readings`) and `simulate`.
//! - `identify.rs`: `identify`, `identify_zone` and `deterministic`, with their results as dicts.
//! - `diagnose.rs`: `diagnose` (options, custom effects, the progress callback).
//! - `design.rs`: `design`, `design_information`, `design_effects`, `designed_model`.
//! - `joints.rs`: joint models on their own (`reduced_stiffness`, `convert_parameters`,
//!   `parameter_names`).
//! - `stats.rs`: `chi2_sf`, `chi2_log_sf`.
//! - `args.rs`: Python arguments to core values (integers, sequences, DOF labels, joint
//!   parameters), shared by all of the above.
//! - `progress.rs`: a Python `progress(stage, done, total)` callable as the core's progress
//!   (`identify`, `diagnose`, `design`).
//! - `arrays.rs`: faer matrices to and from NumPy arrays.
//! - `errors.rs`: core errors to the Python exception classes.
//!
//! This file registers everything in the module, with the module's constants.

mod analysis;
mod args;
mod arrays;
mod design;
mod diagnose;
mod errors;
mod fit;
mod identify;
mod joints;
mod measurements;
mod model;
mod progress;
mod stats;
mod values;

use crate::examples;
use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // The extension's own copy of faer: sequential dense work, as the benchmarks measure it.
    crate::solver::dense_sequential();
    m.add_class::<model::PyModel>()?;
    m.add_class::<analysis::PyCondensed>()?;
    m.add_function(wrap_pyfunction!(measurements::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(identify::identify, m)?)?;
    m.add_function(wrap_pyfunction!(identify::deterministic, m)?)?;
    m.add_function(wrap_pyfunction!(identify::identify_zone, m)?)?;
    m.add_function(wrap_pyfunction!(fit::result_json, m)?)?;
    m.add_function(wrap_pyfunction!(measurements::read_readings, m)?)?;
    m.add_function(wrap_pyfunction!(measurements::parse_readings, m)?)?;
    m.add_function(wrap_pyfunction!(measurements::write_readings, m)?)?;
    m.add_function(wrap_pyfunction!(measurements::read_measurements, m)?)?;
    m.add_function(wrap_pyfunction!(measurements::covariance_csv, m)?)?;
    m.add_function(wrap_pyfunction!(measurements::sidecar_path, m)?)?;
    m.add_function(wrap_pyfunction!(measurements::covariance_sidecar_of, m)?)?;
    m.add_function(wrap_pyfunction!(diagnose::diagnose, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::mdse, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::mdse_flexibility, m)?)?;
    m.add_function(wrap_pyfunction!(joints::reduced_stiffness, m)?)?;
    m.add_function(wrap_pyfunction!(joints::convert_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(joints::parameter_names, m)?)?;
    m.add_function(wrap_pyfunction!(stats::chi2_sf, m)?)?;
    m.add_function(wrap_pyfunction!(stats::chi2_log_sf, m)?)?;
    m.add_function(wrap_pyfunction!(design::design, m)?)?;
    m.add_function(wrap_pyfunction!(design::design_information, m)?)?;
    m.add_function(wrap_pyfunction!(design::design_effects, m)?)?;
    m.add_function(wrap_pyfunction!(design::designed_model, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The one list of effect family names (Rust owns it) and the diagnosis' tunable options.
    let families: Vec<&str> = crate::diagnose::effects::Family::ALL.iter().map(|f| f.name()).collect();
    m.add("EFFECT_FAMILIES", pyo3::types::PyTuple::new(m.py(), families)?)?;
    m.add(
        "DIAGNOSE_OPTIONS",
        pyo3::types::PyTuple::new(m.py(), crate::diagnose::DiagnoseOptions::TUNABLE)?,
    )?;
    add_defaults(m)?;
    // The estimator's schedules and the joint models, by the names the core parses.
    let schedules: Vec<&str> = crate::identify::Schedule::ALL.iter().map(|s| s.name()).collect();
    m.add("SCHEDULES", pyo3::types::PyTuple::new(m.py(), schedules)?)?;
    let kinds: Vec<String> = crate::frame::model::JointModelKind::ALL
        .iter()
        .map(|k| k.to_string())
        .collect();
    m.add("JOINT_MODELS", pyo3::types::PyTuple::new(m.py(), kinds)?)?;
    m.add("EXAMPLES", examples::NAMES.to_vec())?;
    m.add("ALL_SENSORS", crate::frame::assembly::ALL_SENSORS)?;
    m.add("READINGS_HEADER", crate::io::csv::HEADER)?;
    m.add("ZONE_START", crate::identify::zone::ZONE_START)?;
    m.add("ZONE_PROGRESS_STAGE", crate::identify::zone::PROGRESS_STAGE)?;
    m.add("FULL_JOINT_PROGRESS_STAGE", crate::identify::compliance::PROGRESS_STAGE)?;
    Ok(())
}

/// The core's defaults, stated once in Rust (each options type's `Default`) and exported as
/// dicts: the Python wrappers pass None through and show these, and so does the command line.
fn add_defaults(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // The diagnosis' defaults, stated once in the core (DiagnoseOptions::default): the Python
    // wrapper and the command line pass None and show these.
    {
        let d = crate::diagnose::DiagnoseOptions::default();
        let defaults = pyo3::types::PyDict::new(m.py());
        defaults.set_item("alpha", d.alpha)?;
        defaults.set_item("draws", d.draws)?;
        defaults.set_item("seed", d.seed)?;
        defaults.set_item("max_steps", d.max_steps)?;
        defaults.set_item("cluster_threshold", d.cluster_threshold)?;
        defaults.set_item("loo", d.loo)?;
        m.add("DIAGNOSE_DEFAULTS", defaults)?;
    }
    // The test design's defaults, stated once in the core (design::Request::default): the
    // Python signatures and the command line show these.
    {
        let d = crate::design::plan::Request::default();
        let defaults = pyo3::types::PyDict::new(m.py());
        defaults.set_item("sensors", d.budget.gauges)?;
        defaults.set_item("inclinometers", d.budget.inclinometers)?;
        defaults.set_item("cases", d.budget.cases)?;
        defaults.set_item("goal", d.goal)?;
        // By its serde name (the request's spelling).
        let criterion =
            serde_json::to_value(d.criterion).map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
        defaults.set_item("criterion", criterion.as_str().unwrap_or_default())?;
        defaults.set_item("alpha", d.alpha)?;
        defaults.set_item("noise", d.noise.relative)?;
        defaults.set_item("floor", d.noise.floor.map(|f| (f[0], f[1])))?;
        defaults.set_item("target", d.target)?;
        defaults.set_item("search_budget", d.search_budget)?;
        m.add("DESIGN_DEFAULTS", defaults)?;
    }
    // The estimator's and the simulation's defaults (identify::Options::default,
    // simulate::SimulateOptions::default): the wrappers pass None, the command line shows these.
    {
        let d = crate::identify::Options::default();
        let defaults = pyo3::types::PyDict::new(m.py());
        defaults.set_item("schedule", d.schedule.name())?;
        defaults.set_item("fixed_point_steps", d.fixed_point_steps)?;
        defaults.set_item("step_tol", d.step_tol)?;
        defaults.set_item("damped", d.damped)?;
        defaults.set_item("restarts", d.restarts)?;
        m.add("IDENTIFY_DEFAULTS", defaults)?;
        let d = crate::simulate::SimulateOptions::default();
        let defaults = pyo3::types::PyDict::new(m.py());
        defaults.set_item("noise", d.relative)?;
        defaults.set_item("weight_relative", d.weight_relative)?;
        defaults.set_item("seed", d.seed)?;
        defaults.set_item("bias", d.bias)?;
        defaults.set_item("reference", d.reference)?;
        m.add("SIMULATE_DEFAULTS", defaults)?;
    }
    Ok(())
}
