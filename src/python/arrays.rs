//! The one adapter between faer matrices and NumPy arrays: views in, owned arrays out.

use faer::Mat;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

pub fn mat_out<'py>(py: Python<'py>, m: &Mat<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

pub fn mats_out<'py>(py: Python<'py>, ms: &[Mat<f64>], n: usize) -> Bound<'py, PyArray3<f64>> {
    Array3::from_shape_fn((ms.len(), n, n), |(k, i, j)| ms[k][(i, j)]).into_pyarray(py)
}

pub fn vec_out<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    Array1::from_vec(v).into_pyarray(py)
}

/// Copy a 2-D float array into a faer matrix, rejecting NaN and infinities.
pub fn mat_in(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Mat<f64>> {
    let v = a.as_array();
    if let Some(((i, j), x)) = v.indexed_iter().find(|(_, x)| !x.is_finite()) {
        return Err(crate::python::errors::input_error(&format!(
            "{what}[{i}, {j}] = {x} is not finite"
        )));
    }
    Ok(Mat::from_fn(v.nrows(), v.ncols(), |i, j| v[(i, j)]))
}

pub fn vec_in(a: &PyReadonlyArray1<'_, f64>, what: &str) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = a.as_array().iter().copied().collect();
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(crate::python::errors::input_error(&format!(
            "{what}[{i}] = {x} is not finite"
        )));
    }
    Ok(v)
}
