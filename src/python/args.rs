//! Python arguments to core values, shared by every binding: non-negative integers (with
//! `InputError`s that name the argument), strings, numbers, sequences, DOF labels, joint
//! references and joint parameters.

use super::arrays::vec_in;
use super::errors::{input_error, to_py};
use crate::frame::model::{Dof, DofLabel};
use crate::Structure;
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

pub(super) type Label = (u64, Option<u64>, String);

pub(super) fn label_out(l: &DofLabel) -> Label {
    (l.node, l.branch, l.dof.name().to_string())
}

pub(super) fn label_in(l: &Label) -> PyResult<DofLabel> {
    let dof =
        Dof::parse(&l.2).ok_or_else(|| input_error(&format!("dof '{}' is not one of ux, uy, uz, rx, ry, rz", l.2)))?;
    Ok(DofLabel {
        node: l.0,
        branch: l.1,
        dof,
    })
}

/// A non-negative integer argument: a negative, huge, bool or non-integer value is an
/// `InputError` naming `what` (not PyO3's bare `OverflowError`).
pub(super) fn opt_usize(v: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Option<usize>> {
    match v {
        Some(x) if !x.is_none() => usize_in(x, what).map(Some),
        _ => Ok(None),
    }
}

pub(super) fn uint_in(v: &Bound<'_, PyAny>, what: &str) -> PyResult<u64> {
    use pyo3::types::PyBool;
    if v.is_instance_of::<PyBool>() {
        return Err(input_error(&format!("{what} must be an integer, got the bool {v}")));
    }
    if let Ok(x) = v.extract::<u64>() {
        return Ok(x);
    }
    if let Ok(i) = v.extract::<i64>() {
        return Err(input_error(&format!("{what} = {i} must be a non-negative integer")));
    }
    if v.hasattr("__index__").unwrap_or(false) {
        let text = v.str().map(|t| t.to_string()).unwrap_or_default();
        return Err(if text.starts_with('-') {
            input_error(&format!("{what} = {text} must be a non-negative integer"))
        } else {
            input_error(&format!("{what} = {text} is too large (at most {})", u64::MAX))
        });
    }
    let ty = v.get_type().name().map(|n| n.to_string()).unwrap_or_default();
    Err(input_error(&format!(
        "{what} must be a non-negative integer, got {ty} {v}"
    )))
}

pub(super) fn usize_in(v: &Bound<'_, PyAny>, what: &str) -> PyResult<usize> {
    let x = uint_in(v, what)?;
    usize::try_from(x).map_err(|_| input_error(&format!("{what} = {x} is too large (at most {})", usize::MAX)))
}

pub(super) fn opt_uint_in(v: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Option<u64>> {
    match v {
        Some(x) if !x.is_none() => uint_in(x, what).map(Some),
        _ => Ok(None),
    }
}

/// The items of a sequence argument.
pub(super) fn seq_in<'py>(v: &Bound<'py, PyAny>, what: &str) -> PyResult<Vec<Bound<'py, PyAny>>> {
    if v.is_instance_of::<pyo3::types::PyString>() {
        return Err(input_error(&format!("{what} must be a sequence, got a string")));
    }
    let it = v
        .try_iter()
        .map_err(|_| input_error(&format!("{what} must be a sequence, got {}", type_name(v))))?;
    it.collect()
}

pub(super) fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type().name().map(|n| n.to_string()).unwrap_or_default()
}

pub(super) fn str_in(v: &Bound<'_, PyAny>, what: &str) -> PyResult<String> {
    v.extract::<String>()
        .map_err(|_| input_error(&format!("{what} must be a string, got {} {v}", type_name(v))))
}

pub(super) fn f64_in(v: &Bound<'_, PyAny>, what: &str) -> PyResult<f64> {
    v.extract::<f64>()
        .map_err(|_| input_error(&format!("{what} must be a number, got {} {v}", type_name(v))))
}

/// A number that is a quantity (a noise level, a floor, a load factor): [`f64_in`], but a bool
/// (Python's or NumPy's, which PyO3 reads as 1.0) is an `InputError` naming `what`. The
/// diagnosis' options keep [`f64_in`]: some of them are switches, given as True or 1.
pub(super) fn number_in(v: &Bound<'_, PyAny>, what: &str) -> PyResult<f64> {
    let is_bool = v.is_instance_of::<pyo3::types::PyBool>() || matches!(type_name(v).as_str(), "bool" | "bool_");
    if is_bool {
        return Err(input_error(&format!("{what} must be a number, got the bool {v}")));
    }
    f64_in(v, what)
}

/// [`number_in`] of an optional argument (None: not given).
pub(super) fn opt_number_in(v: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Option<f64>> {
    match v {
        Some(x) if !x.is_none() => number_in(x, what).map(Some),
        _ => Ok(None),
    }
}

/// The two items of a pair argument, any sequence of two; `items` describes them in the error
/// for another length (`(points, spacing)`).
pub(super) fn pair_in<'py>(
    v: &Bound<'py, PyAny>,
    what: &str,
    items: &str,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let mut got = seq_in(v, what)?;
    if got.len() != 2 {
        return Err(input_error(&format!(
            "{what} must be a pair {items}, got {} items",
            got.len()
        )));
    }
    let b = got.pop().expect("two items");
    Ok((got.pop().expect("two items"), b))
}

/// A DOF label `(node, branch or None, dof)` from any 3-item sequence.
pub(super) fn label_arg(v: &Bound<'_, PyAny>, what: &str) -> PyResult<DofLabel> {
    let items = seq_in(v, what)?;
    if items.len() != 3 {
        return Err(input_error(&format!(
            "{what} must be (node, branch or None, dof), got {} items",
            items.len()
        )));
    }
    let node = uint_in(&items[0], &format!("{what}: node"))?;
    let branch = opt_uint_in(Some(&items[1]), &format!("{what}: branch"))?;
    let dof = str_in(&items[2], &format!("{what}: dof"))?;
    label_in(&(node, branch, dof)).map_err(|_| {
        input_error(&format!(
            "{what}: dof '{}' is not one of ux, uy, uz, rx, ry, rz",
            items[2]
        ))
    })
}

pub(super) fn labels_arg(v: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<DofLabel>> {
    seq_in(v, what)?
        .iter()
        .enumerate()
        .map(|(i, l)| label_arg(l, &format!("{what}[{i}]")))
        .collect()
}

pub(super) fn usizes_arg(v: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<usize>> {
    seq_in(v, what)?
        .iter()
        .enumerate()
        .map(|(i, x)| usize_in(x, &format!("{what}[{i}]")))
        .collect()
}

/// One joint's parameters from any 1-D sequence of numbers (a float64 array is read as a view),
/// each checked finite; `what` names the argument in errors.
pub(super) fn floats_in(v: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    if let Ok(a) = v.extract::<PyReadonlyArray1<'_, f64>>() {
        return vec_in(&a, what);
    }
    let items = seq_in(v, what)?;
    let mut out = Vec::with_capacity(items.len());
    for (i, x) in items.iter().enumerate() {
        let f = f64_in(x, &format!("{what}[{i}]"))?;
        if !f.is_finite() {
            return Err(input_error(&format!("{what}[{i}] = {f} is not finite")));
        }
        out.push(f);
    }
    Ok(out)
}

/// A joint given by id (`"J7"`) or by index (`0`).
pub(super) fn joint_index_in(s: &Structure, j: &Bound<'_, PyAny>, what: &str) -> PyResult<usize> {
    if let Ok(id) = j.extract::<String>() {
        return s.joint_index(&id).ok_or_else(|| {
            input_error(&format!(
                "{what}: no joint '{id}' (joints: {})",
                s.joints.iter().map(|j| j.id.as_str()).collect::<Vec<_>>().join(", ")
            ))
        });
    }
    if !j.hasattr("__index__").unwrap_or(false) {
        return Err(input_error(&format!(
            "{what} must be a joint id (a string) or a joint index, got {} {j}",
            type_name(j)
        )));
    }
    let i = usize_in(j, "joint index")?;
    if i >= s.joints.len() {
        return Err(input_error(&format!(
            "{what}: joint index {i} out of range (model has {})",
            s.joints.len()
        )));
    }
    Ok(i)
}

/// Joint parameters from Python (the model's nominal ones when None), in any of three shapes:
/// one array per joint; a mapping {joint id or index: array} (a joint not named keeps its
/// nominal values); or one flat array of numbers, such as an estimate's `values`
/// ([`Structure::parameters_from_flat`]). Every value is checked finite; `what` names the
/// argument in errors. Counts and signs are checked by the core.
pub(super) fn params_arg(s: &Structure, v: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Vec<Vec<f64>>> {
    let v = match v {
        Some(v) if !v.is_none() => v,
        _ => return Ok(s.nominal_parameters()),
    };
    if let Ok(d) = v.cast::<PyDict>() {
        let mut out = s.nominal_parameters();
        for (key, val) in d.iter() {
            let j = joint_index_in(s, &key, what)?;
            out[j] = floats_in(&val, &format!("{what}[{key:?}]"))?;
        }
        return Ok(out);
    }
    let items = seq_in(v, what)?;
    let nested = |x: &Bound<'_, PyAny>| x.hasattr("__len__").unwrap_or(false);
    if !items.is_empty() && !items.iter().any(nested) {
        let flat = floats_in(v, what)?;
        return s.parameters_from_flat(&flat).map_err(|e| match e {
            crate::Error::Frame(crate::frame::FrameError::FlatParameterCount { .. }) => {
                input_error(&format!("{what}: {e}, or one array per joint"))
            }
            e => to_py(e),
        });
    }
    items
        .iter()
        .enumerate()
        .map(|(j, p)| floats_in(p, &format!("{what}[{j}]")))
        .collect()
}
