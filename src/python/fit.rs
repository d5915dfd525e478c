//! The one transport of an estimator's result ([`crate::identify::Fit`]) to Python and back:
//! its serde form as Python objects (a std the core withholds, for the parameters of `at_bound`
//! and `not_determined`, is None, in `std` and in its row and column of `covariance` and
//! `correlation`), `values` and `residuals` as NumPy arrays, and the RESULT.json document built
//! from it by the core ([`crate::identify::Fit::document`]).

use super::arrays::vec_out;
use super::errors::{input_error, to_py};
use super::model::PyModel;
use super::values::{value_in, value_out};
use crate::identify::Fit;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyMapping};

/// The Python dict of a fit: its serde form (a withheld std None in `std` and in its row and
/// column of `covariance` and `correlation`, which are lists: no NaN in any result), with
/// `values`, `residuals` and the compliance entries' `values` as NumPy arrays (their `std` and
/// `covariance` lists, None where withheld).
pub fn fit_out<'py>(py: Python<'py>, fit: &Fit) -> PyResult<Bound<'py, PyDict>> {
    let v = serde_json::to_value(fit).map_err(|e| input_error(&format!("result: {e}")))?;
    let d = value_out(py, &v)?.cast_into::<PyDict>()?;
    d.set_item("values", vec_out(py, fit.values.clone()))?;
    d.set_item("residuals", vec_out(py, fit.residuals.clone()))?;
    if let Some(c) = &fit.compliance {
        let cd = PyDict::new(py);
        cd.set_item("names", c.names.clone())?;
        cd.set_item("values", vec_out(py, c.values.clone()))?;
        // A withheld std is None here as in the stiffness entries' `std`: lists, no NaN.
        cd.set_item("std", c.std.clone())?;
        cd.set_item("covariance", c.covariance.clone())?;
        d.set_item("compliance", cd)?;
    }
    Ok(d)
}

/// A fit read back from its Python dict ([`Fit::from_value`]: the core's checks).
pub fn fit_in(obj: &Bound<'_, PyAny>) -> PyResult<Fit> {
    if !obj.is_instance_of::<PyMapping>() && !obj.is_instance_of::<PyDict>() {
        return Err(input_error(&format!(
            "result: expected the dict flexjoint.identify returns, got {}",
            obj.get_type().name()?
        )));
    }
    Fit::from_value(value_in(obj, "result")?).map_err(to_py)
}

/// The RESULT.json document of `result` (the dict `identify` or `identify_zone` returned for
/// `model`), as JSON text ([`crate::identify::Fit::document`]).
#[pyfunction]
pub fn result_json(model: Bound<'_, PyAny>, result: Bound<'_, PyAny>) -> PyResult<String> {
    let Ok(model) = model.cast::<PyModel>() else {
        return Err(input_error(&format!(
            "model: expected a flexjoint.Model, got {}",
            model.get_type().name()?
        )));
    };
    let fit = fit_in(&result)?;
    let doc = fit.document(&model.borrow().s.model).map_err(to_py)?;
    serde_json::to_string(&doc).map_err(|e| input_error(&format!("result: {e}")))
}
