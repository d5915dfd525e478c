//! The χ² tail probabilities of [`crate::stats`], exposed for the SciPy grid test.

use super::args::usize_in;
use pyo3::prelude::*;

/// P(χ²_k > x) (`crate::stats::chi2_sf`), exposed for the SciPy grid test.
#[pyfunction]
pub fn chi2_sf(x: f64, k: Bound<'_, PyAny>) -> PyResult<f64> {
    Ok(crate::stats::chi2_sf(x, usize_in(&k, "k")?))
}

/// ln P(χ²_k > x) (`crate::stats::chi2_log_sf`), exposed for the SciPy grid test.
#[pyfunction]
pub fn chi2_log_sf(x: f64, k: Bound<'_, PyAny>) -> PyResult<f64> {
    Ok(crate::stats::chi2_log_sf(x, usize_in(&k, "k")?))
}
