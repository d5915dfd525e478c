//! Analysis of a model: the static solve, responses, condensation (the `Condensed` class),
//! flexibility and the MDSE comparison ([`crate::compare`]). `Model.solve`,
//! `Model.responses_csv`, `Model.condense` and `Model.flexibility` are declared, with their
//! docstrings and signatures, in `model.rs` (one `#[pymethods]` block per class) and run
//! the functions here.

use super::args::{labels_arg, params_arg, usizes_arg};
use super::arrays::{mat_in, mat_out, vec_out};
use super::errors::{input_error, to_py};
use super::model::PyModel;
use crate::condense::Condensed;
use crate::frame::model::DofLabel;
use crate::{io, Structure};
use numpy::{PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

/// `Model.solve`.
pub(super) fn solve<'py>(
    model: &PyModel,
    py: Python<'py>,
    parameters: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let params = model.params_in(parameters.as_ref(), "parameters")?;
    let s = model.s.clone();
    let sol = py.detach(move || crate::analysis::solve(&s, &params)).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("displacements", mat_out(py, &sol.U))?;
    d.set_item("reactions", mat_out(py, &sol.reactions))?;
    d.set_item("element_energy", mat_out(py, &sol.element_energy))?;
    d.set_item("joint_energy", mat_out(py, &sol.joint_energy))?;
    d.set_item("ground_energy", vec_out(py, sol.ground_energy))?;
    d.set_item("total_energy", vec_out(py, sol.total_energy))?;
    Ok(d)
}

/// `Model.responses_csv`.
pub(super) fn responses_csv(
    model: &PyModel,
    py: Python<'_>,
    parameters: Option<Bound<'_, PyAny>>,
    sensors: Option<Bound<'_, PyAny>>,
) -> PyResult<String> {
    let params = model.params_in(parameters.as_ref(), "parameters")?;
    let labels: Option<Vec<DofLabel>> = match sensors {
        Some(v) if !v.is_none() => Some(labels_arg(&v, "sensors")?),
        _ => None,
    };
    let s = model.s.clone();
    let rows = py
        .detach(move || -> crate::Result<_> {
            let sol = crate::analysis::solve(&s, &params)?;
            crate::analysis::responses(&s, &sol.U, labels.as_deref())
        })
        .map_err(to_py)?;
    io::write_readings(&rows).map_err(|e| to_py(e.into()))
}

/// `Model.condense`.
pub(super) fn condense(model: &PyModel, py: Python<'_>, retained: Option<Bound<'_, PyAny>>) -> PyResult<PyCondensed> {
    let retained = match retained {
        Some(v) => usizes_arg(&v, "retained")?,
        None => vec![],
    };
    let s = model.s.clone();
    let c = py
        .detach(move || crate::condense::condense(&s, &retained))
        .map_err(to_py)?;
    Ok(PyCondensed {
        s: model.s.clone(),
        c: Arc::new(c),
    })
}

/// `Model.flexibility`.
pub(super) fn flexibility<'py>(
    model: &PyModel,
    py: Python<'py>,
    loaded: Bound<'py, PyAny>,
    parameters: Option<Bound<'py, PyAny>>,
    flexible_joints: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let loaded = usizes_arg(&loaded, "loaded")?;
    let params = model.params_in(parameters.as_ref(), "parameters")?;
    let s = model.s.clone();
    let flex = py
        .detach(move || {
            crate::compare::assembly_flexibility(&s, &loaded, if flexible_joints { None } else { Some(&params) })
        })
        .map_err(to_py)?;
    Ok(mat_out(py, &flex))
}

/// A condensed system (K_R, F_R on the retained DOFs).
#[pyclass(name = "Condensed", module = "flexjoint._core", frozen)]
pub struct PyCondensed {
    s: Arc<Structure>,
    c: Arc<Condensed>,
}

#[pymethods]
impl PyCondensed {
    #[getter]
    fn retained(&self) -> Vec<usize> {
        self.c.retained.clone()
    }

    #[getter]
    #[allow(non_snake_case)]
    fn K_R<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat_out(py, &self.c.K_R)
    }

    #[getter]
    #[allow(non_snake_case)]
    fn F_R<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat_out(py, &self.c.F_R)
    }

    /// How K_CC was factored: a dict (n, nnz_lower, zeros_dropped, nnz_l, ordering, threads,
    /// symbolic_reused, analyse_seconds, numeric_seconds), or None when nothing was condensed.
    #[getter]
    fn factor<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(f) = &self.c.factor else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("n", f.n)?;
        d.set_item("nnz_lower", f.nnz_lower)?;
        d.set_item("zeros_dropped", f.zeros_dropped)?;
        d.set_item("nnz_l", f.nnz_l)?;
        d.set_item("ordering", f.ordering.name())?;
        d.set_item("threads", f.threads)?;
        d.set_item("symbolic_reused", f.symbolic_reused)?;
        d.set_item("analyse_seconds", f.analyse_seconds)?;
        d.set_item("numeric_seconds", f.numeric_seconds)?;
        Ok(Some(d))
    }

    /// U_R (r x n_cases) for the given joint parameters (nominal when None).
    #[pyo3(signature = (parameters = None))]
    fn solve<'py>(
        &self,
        py: Python<'py>,
        parameters: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let params = params_arg(&self.s, parameters.as_ref(), "parameters")?;
        let (s, c) = (self.s.clone(), self.c.clone());
        let u = py.detach(move || c.solve(&s, &params)).map_err(to_py)?;
        Ok(mat_out(py, &u))
    }

    /// Full displacements (n_dofs x n_cases) recovered from U_R.
    #[allow(non_snake_case)]
    fn expand<'py>(&self, py: Python<'py>, U_R: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let u = mat_in(&U_R, "U_R")?;
        if u.nrows() != self.c.n_retained() {
            return Err(input_error(&format!(
                "U_R has {} rows, expected {}",
                u.nrows(),
                self.c.n_retained()
            )));
        }
        let (s, c) = (self.s.clone(), self.c.clone());
        let full = py.detach(move || c.expand(&s, &u));
        Ok(mat_out(py, &full))
    }
}

/// MDSE load of two stiffness matrices (section VII): unit load, largest eigenvalue of
/// C_complex − C_simple, energies ½FᵀCF of both, dominant index.
#[pyfunction]
#[allow(non_snake_case)]
pub fn mdse<'py>(
    py: Python<'py>,
    K_complex: PyReadonlyArray2<'py, f64>,
    K_simple: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let a = mat_in(&K_complex, "K_complex")?;
    let b = mat_in(&K_simple, "K_simple")?;
    let m = py
        .detach(move || crate::compare::mdse(a.as_ref(), b.as_ref()))
        .map_err(to_py)?;
    mdse_out(py, m)
}

/// MDSE on two flexibility matrices.
#[pyfunction]
#[allow(non_snake_case)]
pub fn mdse_flexibility<'py>(
    py: Python<'py>,
    C_complex: PyReadonlyArray2<'py, f64>,
    C_simple: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let a = mat_in(&C_complex, "C_complex")?;
    let b = mat_in(&C_simple, "C_simple")?;
    let m = py
        .detach(move || crate::compare::mdse_flexibility(&a, &b))
        .map_err(to_py)?;
    mdse_out(py, m)
}

fn mdse_out(py: Python<'_>, m: crate::compare::Mdse) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("load", vec_out(py, m.load))?;
    d.set_item("eigenvalue", m.eigenvalue)?;
    d.set_item("energy_complex", m.energy_complex)?;
    d.set_item("energy_simple", m.energy_simple)?;
    d.set_item("dominant", m.dominant)?;
    Ok(d)
}
