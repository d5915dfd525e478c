//! The one transport of an estimator's result ([`crate::identify::Fit`]) to Python and back:
//! its serde form as Python objects (a std the core withholds, for the parameters of `at_bound`
//! and `not_determined`, is None, in `std` and in its row and column of `covariance` and
//! `correlation`), `values` and `residuals` as NumPy arrays, and the RESULT.json document built
//! from it by the core ([`crate::identify::Fit::document`]).

use super::arrays::vec_out;
use super::errors::{input_error, to_py};
use super::model::PyModel;
use crate::identify::Fit;
use numpy::ndarray::Array2;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyMapping, PyString, PyTuple};
use serde_json::Value;

/// A JSON value as Python objects (objects as dicts, arrays as lists).
pub fn value_out<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_u64(), n.as_i64()) {
            (Some(u), _) => u.into_pyobject(py)?.into_any(),
            (None, Some(i)) => i.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(value_out(py, x)?)?;
            }
            l.into_any()
        }
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, value_out(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// Python objects (dicts and other mappings, lists, tuples, NumPy arrays and scalars, numbers,
/// strings, None) as a JSON value, NaN as null; `at` names the place in an error.
fn value_in(obj: &Bound<'_, PyAny>, at: &str) -> PyResult<Value> {
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(u) = obj.extract::<u64>() {
            return Ok(Value::from(u));
        }
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::from(i));
        }
    }
    if obj.is_instance_of::<PyFloat>() {
        let x: f64 = obj.extract()?;
        return Ok(serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_string()));
    }
    if obj.hasattr("tolist")? && obj.hasattr("dtype")? {
        // A NumPy array or scalar: its Python form.
        return value_in(&obj.call_method0("tolist")?, at);
    }
    if let Ok(m) = obj.cast::<PyMapping>() {
        let mut out = serde_json::Map::new();
        for item in m.items()?.iter() {
            let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
            let k = k.str()?.to_string();
            if v.is_instance_of::<PyModel>() {
                continue; // identify_zone's fitted model: not part of the fit
            }
            let x = value_in(&v, &format!("{at}.{k}"))?;
            out.insert(k, x);
        }
        return Ok(Value::Object(out));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = vec![];
        for (i, x) in obj.try_iter()?.enumerate() {
            out.push(value_in(&x?, &format!("{at}[{i}]"))?);
        }
        return Ok(Value::Array(out));
    }
    Err(input_error(&format!(
        "{at}: a {} cannot be read as part of a result",
        obj.get_type().name()?
    )))
}

/// The Python dict of a fit: its serde form (a withheld std None in `std` and in its row and
/// column of `covariance` and `correlation`, which are lists: no NaN in any result), with
/// `values`, `residuals` and the compliance entries' arrays as NumPy arrays.
pub fn fit_out<'py>(py: Python<'py>, fit: &Fit) -> PyResult<Bound<'py, PyDict>> {
    let v = serde_json::to_value(fit).map_err(|e| input_error(&format!("result: {e}")))?;
    let d = value_out(py, &v)?.cast_into::<PyDict>()?;
    d.set_item("values", vec_out(py, fit.values.clone()))?;
    d.set_item("residuals", vec_out(py, fit.residuals.clone()))?;
    if let Some(c) = &fit.compliance {
        let cd = PyDict::new(py);
        cd.set_item("names", c.names.clone())?;
        cd.set_item("values", vec_out(py, c.values.clone()))?;
        cd.set_item("std", vec_out(py, c.std.clone()))?;
        let n = c.covariance.len();
        cd.set_item(
            "covariance",
            Array2::from_shape_fn((n, n), |(i, j)| c.covariance[i][j]).into_pyarray(py),
        )?;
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
