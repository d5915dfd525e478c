//! Bindings of joint models on their own ([`crate::joint`]), without a frame model: the
//! reduced stiffness, parameter conversion between models and parameter names.

use super::args::usize_in;
use super::arrays::{mat_out, vec_in, vec_out};
use super::errors::to_py;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;

fn kind_in(kind: &str) -> PyResult<crate::frame::model::JointModelKind> {
    kind.parse().map_err(|e: crate::joint::JointError| to_py(e.into()))
}

/// Reduced (branch n clamped) joint stiffness of an n-branch joint (Table 6's form),
/// built from the parameters directly (no G_i).
#[pyfunction]
pub fn reduced_stiffness<'py>(
    py: Python<'py>,
    kind: &str,
    n_branches: Bound<'py, PyAny>,
    parameters: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = usize_in(&n_branches, "n_branches")?;
    let k = vec_in(&parameters, "parameters")?;
    let m = crate::joint::reduced_stiffness("joint", kind_in(kind)?, n, &k).map_err(|e| to_py(e.into()))?;
    Ok(mat_out(py, &m))
}

/// Convert joint parameters between models by least squares on the reduced stiffness.
#[pyfunction]
pub fn convert_parameters<'py>(
    py: Python<'py>,
    from_kind: &str,
    n_branches: Bound<'py, PyAny>,
    parameters: PyReadonlyArray1<'py, f64>,
    to_kind: &str,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let n = usize_in(&n_branches, "n_branches")?;
    let k = vec_in(&parameters, "parameters")?;
    let out = crate::joint::convert_parameters("joint", kind_in(from_kind)?, n, &k, kind_in(to_kind)?)
        .map_err(|e| to_py(e.into()))?;
    Ok(vec_out(py, out))
}

/// Parameter names of an n-branch joint model (no G_i built).
#[pyfunction]
pub fn parameter_names(kind: &str, n_branches: Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    let n = usize_in(&n_branches, "n_branches")?;
    crate::joint::parameter_names("joint", kind_in(kind)?, n).map_err(|e| to_py(e.into()))
}
