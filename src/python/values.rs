//! The one transport of the core's serde results (a fit, a diagnosis report, a test plan) to
//! Python and back: a JSON value as Python objects (objects as dicts, arrays as lists, null as
//! None), and Python objects as a JSON value.

use super::errors::input_error;
use super::model::PyModel;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyMapping, PyString, PyTuple};
use serde_json::Value;

/// A serde value of the core as Python objects ([`value_out`] of its JSON value); a value
/// that does not serialize is an input error naming `what`.
pub fn serde_out<'py, T: serde::Serialize>(py: Python<'py>, v: &T, what: &str) -> PyResult<Bound<'py, PyAny>> {
    let v = serde_json::to_value(v).map_err(|e| input_error(&format!("{what}: {e}")))?;
    value_out(py, &v)
}

/// A JSON value as Python objects (objects as dicts, arrays as lists).
pub fn value_out<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_u64(), n.as_i64(), n.as_f64()) {
            (Some(u), _, _) => u.into_pyobject(py)?.into_any(),
            (None, Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, None, Some(x)) => x.into_pyobject(py)?.into_any(),
            // Only serde_json's arbitrary precision (not enabled here) has numbers beyond these.
            (None, None, None) => return Err(input_error(&format!("the number {n} is not a double"))),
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
/// strings, None) as a JSON value; a NaN or an infinity is an InputError naming its place `at`
/// (a withheld value is None, never a NaN read as null).
pub fn value_in(obj: &Bound<'_, PyAny>, at: &str) -> PyResult<Value> {
    nested_in(obj, at, 0)
}

/// How deep [`value_in`] follows nested containers: a result is a few levels deep, and a
/// container that holds itself would otherwise recurse until the stack overflows.
pub const MAX_DEPTH: usize = 64;

/// [`value_in`] at nesting `depth`.
fn nested_in(obj: &Bound<'_, PyAny>, at: &str, depth: usize) -> PyResult<Value> {
    if depth > MAX_DEPTH {
        return Err(input_error(&format!(
            "{at}: nested deeper than {MAX_DEPTH} levels (a result is a few levels deep; does a container hold itself?)"
        )));
    }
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
        // A result's withheld value is None; a NaN or an infinity is not one of its numbers, and
        // reading it as null would turn it silently into a withheld value.
        return serde_json::Number::from_f64(x).map(Value::Number).ok_or_else(|| {
            input_error(&format!(
                "{at}: the non-finite value {x} (a result's numbers are finite; a withheld value is None)"
            ))
        });
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_string()));
    }
    if obj.hasattr("tolist")? && obj.hasattr("dtype")? {
        // A NumPy array or scalar: its Python form.
        return nested_in(&obj.call_method0("tolist")?, at, depth + 1);
    }
    if let Ok(m) = obj.cast::<PyMapping>() {
        let mut out = serde_json::Map::new();
        for item in m.items()?.iter() {
            let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
            let k = k.str()?.to_string();
            if v.is_instance_of::<PyModel>() {
                continue; // a model object (identify_zone's fitted model): not a value
            }
            let x = nested_in(&v, &format!("{at}.{k}"), depth + 1)?;
            out.insert(k, x);
        }
        return Ok(Value::Object(out));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = vec![];
        for (i, x) in obj.try_iter()?.enumerate() {
            out.push(nested_in(&x?, &format!("{at}[{i}]"), depth + 1)?);
        }
        return Ok(Value::Array(out));
    }
    Err(input_error(&format!(
        "{at}: a {} cannot be read as part of a result",
        obj.get_type().name()?
    )))
}
