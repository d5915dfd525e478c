//! PyO3 bindings: the flat native module `flexjoint._core`. Wrapper types are
//! `Py`-prefixed here and exposed under clean names; the Python package re-exports
//! them and adds conveniences.

mod arrays;
mod design;
mod errors;

use crate::condense::{condense, Condensed};
use crate::frame::model::{Dof, DofLabel};
use crate::{analysis, examples, io, Structure};
use arrays::{mat_in, mat_out, mats_out, vec_in, vec_out};
use errors::{input_error, prefixed, to_py};
use numpy::{PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

type Label = (u64, Option<u64>, String);

fn label_out(l: &DofLabel) -> Label {
    (l.node, l.branch, l.dof.name().to_string())
}

fn label_in(l: &Label) -> PyResult<DofLabel> {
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
fn opt_usize(v: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Option<usize>> {
    match v {
        Some(x) if !x.is_none() => usize_in(x, what).map(Some),
        _ => Ok(None),
    }
}

fn uint_in(v: &Bound<'_, PyAny>, what: &str) -> PyResult<u64> {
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

fn usize_in(v: &Bound<'_, PyAny>, what: &str) -> PyResult<usize> {
    let x = uint_in(v, what)?;
    usize::try_from(x).map_err(|_| input_error(&format!("{what} = {x} is too large (at most {})", usize::MAX)))
}

fn opt_uint_in(v: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Option<u64>> {
    match v {
        Some(x) if !x.is_none() => uint_in(x, what).map(Some),
        _ => Ok(None),
    }
}

/// The items of a sequence argument.
fn seq_in<'py>(v: &Bound<'py, PyAny>, what: &str) -> PyResult<Vec<Bound<'py, PyAny>>> {
    if v.is_instance_of::<pyo3::types::PyString>() {
        return Err(input_error(&format!("{what} must be a sequence, got a string")));
    }
    let it = v
        .try_iter()
        .map_err(|_| input_error(&format!("{what} must be a sequence, got {}", type_name(v))))?;
    it.collect()
}

fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type().name().map(|n| n.to_string()).unwrap_or_default()
}

fn str_in(v: &Bound<'_, PyAny>, what: &str) -> PyResult<String> {
    v.extract::<String>()
        .map_err(|_| input_error(&format!("{what} must be a string, got {} {v}", type_name(v))))
}

fn f64_in(v: &Bound<'_, PyAny>, what: &str) -> PyResult<f64> {
    v.extract::<f64>()
        .map_err(|_| input_error(&format!("{what} must be a number, got {} {v}", type_name(v))))
}

/// A DOF label `(node, branch or None, dof)` from any 3-item sequence.
fn label_arg(v: &Bound<'_, PyAny>, what: &str) -> PyResult<DofLabel> {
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

fn labels_arg(v: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<DofLabel>> {
    seq_in(v, what)?
        .iter()
        .enumerate()
        .map(|(i, l)| label_arg(l, &format!("{what}[{i}]")))
        .collect()
}

fn usizes_arg(v: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<usize>> {
    seq_in(v, what)?
        .iter()
        .enumerate()
        .map(|(i, x)| usize_in(x, &format!("{what}[{i}]")))
        .collect()
}

/// Readings `(case, node, branch, dof, value, sigma)` from any sequence of 6-item
/// sequences, each field checked and named.
fn rows_arg(v: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<io::Reading>> {
    seq_in(v, what)?
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let w = format!("{what}[{i}]");
            let f = seq_in(row, &w)?;
            if f.len() != 6 {
                return Err(input_error(&format!(
                    "{w} must be (case, node, branch, dof, value, sigma), got {} items",
                    f.len()
                )));
            }
            let case = str_in(&f[0], &format!("{w}: case"))?;
            let label = label_arg(
                &pyo3::types::PyTuple::new(row.py(), [&f[1], &f[2], &f[3]])?.into_any(),
                &w,
            )?;
            let value = f64_in(&f[4], &format!("{w}: value"))?;
            if !value.is_finite() {
                return Err(input_error(&format!("{w}: value {value} is not finite")));
            }
            let sigma = if f[5].is_none() {
                None
            } else {
                let sg = f64_in(&f[5], &format!("{w}: sigma"))?;
                if !(sg.is_finite() && sg > 0.0) {
                    return Err(input_error(&format!("{w}: sigma {sg} must be positive and finite")));
                }
                Some(sg)
            };
            Ok(io::Reading {
                case,
                label,
                value,
                sigma,
            })
        })
        .collect()
}

/// A validated frame model with its DOF numbering (immutable).
#[pyclass(name = "Model", module = "flexjoint._core", frozen)]
pub struct PyModel {
    s: Arc<Structure>,
}

/// One joint's parameters from any 1-D sequence of numbers (a float64 array is read as a view),
/// each checked finite; `what` names the argument in errors.
fn floats_in(v: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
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
fn joint_index_in(s: &Structure, j: &Bound<'_, PyAny>, what: &str) -> PyResult<usize> {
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
            "joint index {i} out of range (model has {})",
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
fn params_arg(s: &Structure, v: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Vec<Vec<f64>>> {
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
        return s.parameters_from_flat(&flat).map_err(|e| {
            let crate::Error::InvalidArgument(m) = &e else {
                return to_py(e);
            };
            input_error(&format!("{what}: {m}, or one array per joint"))
        });
    }
    items
        .iter()
        .enumerate()
        .map(|(j, p)| floats_in(p, &format!("{what}[{j}]")))
        .collect()
}

/// Build a structure with the GIL released (a 1e5-DOF lattice takes a fraction of a second).
fn build_detached(py: Python<'_>, m: crate::Model) -> PyResult<PyModel> {
    let s = py.detach(move || Structure::build(&m)).map_err(to_py)?;
    Ok(PyModel { s: Arc::new(s) })
}

impl PyModel {
    fn params_in(&self, parameters: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Vec<Vec<f64>>> {
        params_arg(&self.s, parameters, what)
    }
}

#[pymethods]
impl PyModel {
    /// Parse a model from JSON text (format flexjoint.model/1).
    #[staticmethod]
    #[pyo3(signature = (text, source = "<string>"))]
    fn from_json(py: Python<'_>, text: &str, source: &str) -> PyResult<Self> {
        let m = io::model_from_json(text, source).map_err(to_py)?;
        build_detached(py, m)
    }

    /// Read a model file (never modified).
    #[staticmethod]
    fn load(py: Python<'_>, path: &str) -> PyResult<Self> {
        let m = py.detach(|| io::read_model(path)).map_err(to_py)?;
        build_detached(py, m)
    }

    /// A bundled example by name ("cube", "car").
    #[staticmethod]
    fn example(name: &str) -> PyResult<Self> {
        let m = examples::by_name(name).ok_or_else(|| {
            input_error(&format!(
                "unknown example '{name}' (available: {})",
                examples::NAMES.join(", ")
            ))
        })?;
        Ok(PyModel {
            s: Arc::new(Structure::build(&m).map_err(to_py)?),
        })
    }

    fn to_json(&self) -> String {
        io::model_to_json(&self.s.model)
    }

    /// The same model with every joint (or only `joint`) replaced by the full joint of its
    /// region: the 6(n−1) x 6(n−1) stiffness that reproduces the branch elements and the
    /// joint exactly, acting on the branches' far nodes (`frame::region::with_full_joints`).
    #[pyo3(signature = (joint = None))]
    fn with_full_joints(&self, py: Python<'_>, joint: Option<String>) -> PyResult<Self> {
        let m = self.s.model.clone();
        let out = py
            .detach(move || crate::frame::region::with_full_joints(&m, joint.as_deref()))
            .map_err(to_py)?;
        build_detached(py, out)
    }

    /// The same model with each joint's region (or only `joint`'s) ending at `length` from the
    /// joint node on every branch (a float, or one per branch in branch order): a node is
    /// inserted there and the branch element split (`frame::region::with_region_length`).
    #[pyo3(signature = (length, joint = None))]
    fn with_region_length(&self, py: Python<'_>, length: &Bound<'_, PyAny>, joint: Option<String>) -> PyResult<Self> {
        let lengths: Vec<f64> = match length.extract::<f64>() {
            Ok(v) => vec![v],
            Err(_) => length.extract::<Vec<f64>>().map_err(|_| {
                errors::input_error(&format!(
                    "with_region_length: length must be a number or a sequence of numbers (one per branch), not {}",
                    length.get_type().name().map(|n| n.to_string()).unwrap_or_default()
                ))
            })?,
        };
        let m = self.s.model.clone();
        let out = py
            .detach(move || crate::frame::region::with_region_length(&m, joint.as_deref(), &lengths))
            .map_err(to_py)?;
        build_detached(py, out)
    }

    /// The same model with an uncoupled joint at every node joining three or more members
    /// (`nodes = "all"`) or at the listed nodes, every spring at `stiffness` or at the median
    /// of the model's identified uncoupled springs (`joint::select::with_joints`).
    #[pyo3(signature = (nodes = None, stiffness = None))]
    fn with_joints(&self, py: Python<'_>, nodes: Option<&Bound<'_, PyAny>>, stiffness: Option<f64>) -> PyResult<Self> {
        use crate::joint::select::{with_joints, Selection};
        let selection = match nodes {
            None => Selection::All,
            Some(v) => match v.extract::<String>() {
                Ok(s) if s == "all" => Selection::All,
                Ok(s) => {
                    return Err(input_error(&format!(
                        "with_joints: nodes = '{s}': expected \"all\" or a list of node ids"
                    )))
                }
                Err(_) => Selection::Nodes(v.extract::<Vec<u64>>().map_err(|_| {
                    input_error("with_joints: nodes must be \"all\" or a list of node ids (whole numbers >= 0)")
                })?),
            },
        };
        let m = self.s.model.clone();
        let out = py
            .detach(move || with_joints(&m, &selection, stiffness))
            .map_err(to_py)?;
        build_detached(py, out)
    }

    /// The same model with `cases` seeded load cases in one of the layouts of section VI
    /// (`at_joint`, `away`, `both`; `simulate::joint_load_cases`) replacing its own.
    #[pyo3(signature = (layout, cases = None, joint = None, force = 100.0, moment = 10.0, seed = None))]
    #[allow(clippy::too_many_arguments)]
    fn with_load_layout(
        &self,
        py: Python<'_>,
        layout: &str,
        cases: Option<&Bound<'_, PyAny>>,
        joint: Option<String>,
        force: f64,
        moment: f64,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        use crate::simulate::{joint_load_cases, Layout};
        let layout = Layout::parse(layout).map_err(|e| to_py(e.into()))?;
        let n = opt_usize(cases, "cases")?.unwrap_or(20);
        let seed = opt_uint_in(seed, "seed")?.unwrap_or(1);
        let joint = match joint {
            Some(j) => j,
            None => match self.s.model.joints.as_slice() {
                [j] => j.id.clone(),
                js => {
                    return Err(input_error(&format!(
                        "with_load_layout: the model has {} joints; name one with joint=",
                        js.len()
                    )))
                }
            },
        };
        let mut m = self.s.model.clone();
        m.load_cases = joint_load_cases(&m, &joint, layout, n, force, moment, seed).map_err(|e| to_py(e.into()))?;
        let solver = self.s.solver;
        let s = py.detach(move || Structure::build(&m)).map_err(to_py)?;
        Ok(PyModel {
            s: Arc::new(s.with_solver(solver)),
        })
    }

    fn info_json(&self) -> String {
        serde_json::to_string(&self.s.info()).expect("Info serializes")
    }

    #[getter]
    fn name(&self) -> String {
        self.s.model.name.clone()
    }

    #[getter]
    fn n_dofs(&self) -> usize {
        self.s.n_dofs()
    }

    #[getter]
    fn n_free(&self) -> usize {
        self.s.n_free()
    }

    #[getter]
    fn case_names(&self) -> Vec<String> {
        self.s.case_names.clone()
    }

    #[getter]
    fn joint_ids(&self) -> Vec<String> {
        self.s.joints.iter().map(|j| j.id.clone()).collect()
    }

    #[getter]
    fn fixed(&self) -> Vec<bool> {
        self.s.fixed.clone()
    }

    /// (node, branch or None, dof) of every global DOF, in global order.
    fn dof_labels(&self) -> Vec<Label> {
        self.s.labels.iter().map(label_out).collect()
    }

    /// Global index of a DOF.
    #[pyo3(signature = (node, dof, branch = None))]
    fn dof_index(&self, node: &Bound<'_, PyAny>, dof: String, branch: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
        let node = uint_in(node, "dof_index: node")?;
        let branch = opt_uint_in(branch, "dof_index: branch")?;
        let l = label_in(&(node, branch, dof))?;
        self.s.dof_of("dof_index", &l).map_err(|e| to_py(e.into()))
    }

    /// Labels of a named sensor set.
    fn sensor_set(&self, name: &str) -> PyResult<Vec<Label>> {
        Ok(self
            .s
            .sensor_set(name)
            .map_err(|e| to_py(e.into()))?
            .iter()
            .map(label_out)
            .collect())
    }

    fn sensor_set_names(&self) -> Vec<String> {
        self.s.model.sensors.keys().cloned().collect()
    }

    fn nominal_parameters<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray1<f64>>> {
        self.s.joints.iter().map(|j| vec_out(py, j.nominal.clone())).collect()
    }

    fn joint_parameter_names(&self, joint: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
        Ok(self.joint(joint)?.model.names.clone())
    }

    /// G_i of joint `joint` as an array (p, 3n, 3n): K_J = Σ k_i G_i.
    #[allow(non_snake_case)]
    fn joint_G<'py>(&self, py: Python<'py>, joint: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let j = self.joint(joint)?;
        Ok(mats_out(py, &j.model.G, j.dofs.len()))
    }

    /// Global DOFs of the joint's 3n branch rotations.
    fn joint_dofs(&self, joint: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
        Ok(self.joint(joint)?.dofs.clone())
    }

    /// Joint stiffness K_J (3n x 3n) at the given parameters.
    fn joint_stiffness<'py>(
        &self,
        py: Python<'py>,
        joint: &Bound<'py, PyAny>,
        parameters: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let j = self.joint(joint)?;
        let k = vec_in(&parameters, "parameters")?;
        j.model.check(&j.id, &k).map_err(|e| to_py(e.into()))?;
        Ok(mat_out(py, &j.model.stiffness(&k)))
    }

    /// Global load matrix (n_dofs x n_cases).
    fn loads<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat_out(py, &self.s.F)
    }

    /// Full static solve. Returns a dict of arrays: displacements (n_dofs x n_cases),
    /// reactions, element_energy, joint_energy, ground_energy, total_energy.
    #[pyo3(signature = (parameters = None))]
    fn solve<'py>(&self, py: Python<'py>, parameters: Option<Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyDict>> {
        let params = self.params_in(parameters.as_ref(), "parameters")?;
        let s = self.s.clone();
        let sol = py.detach(move || analysis::solve(&s, &params)).map_err(to_py)?;
        let d = PyDict::new(py);
        d.set_item("displacements", mat_out(py, &sol.U))?;
        d.set_item("reactions", mat_out(py, &sol.reactions))?;
        d.set_item("element_energy", mat_out(py, &sol.element_energy))?;
        d.set_item("joint_energy", mat_out(py, &sol.joint_energy))?;
        d.set_item("ground_energy", vec_out(py, sol.ground_energy))?;
        d.set_item("total_energy", vec_out(py, sol.total_energy))?;
        Ok(d)
    }

    /// Responses CSV text at `sensors` (labels) or every DOF.
    #[pyo3(signature = (parameters = None, sensors = None))]
    fn responses_csv(
        &self,
        py: Python<'_>,
        parameters: Option<Bound<'_, PyAny>>,
        sensors: Option<Bound<'_, PyAny>>,
    ) -> PyResult<String> {
        let params = self.params_in(parameters.as_ref(), "parameters")?;
        let labels: Option<Vec<DofLabel>> = match sensors {
            Some(v) if !v.is_none() => Some(labels_arg(&v, "sensors")?),
            _ => None,
        };
        let s = self.s.clone();
        let rows = py
            .detach(move || -> crate::Result<_> {
                let sol = analysis::solve(&s, &params)?;
                analysis::responses(&s, &sol.U, labels.as_deref())
            })
            .map_err(to_py)?;
        io::write_readings(&rows).map_err(|e| to_py(e.into()))
    }

    /// Condense the structure without its joints onto `retained` (global DOFs) plus
    /// every joint rotation.
    #[pyo3(signature = (retained = None))]
    fn condense(&self, py: Python<'_>, retained: Option<Bound<'_, PyAny>>) -> PyResult<PyCondensed> {
        let retained = match retained {
            Some(v) => usizes_arg(&v, "retained")?,
            None => vec![],
        };
        let s = self.s.clone();
        let c = py.detach(move || condense(&s, &retained)).map_err(to_py)?;
        Ok(PyCondensed {
            s: self.s.clone(),
            c: Arc::new(c),
        })
    }

    /// Flexibility (K⁻¹ restricted to `loaded` global DOFs) with the given joint
    /// parameters, or with infinitely flexible joints (K_J = 0) when `flexible_joints`.
    #[pyo3(signature = (loaded, parameters = None, flexible_joints = false))]
    fn flexibility<'py>(
        &self,
        py: Python<'py>,
        loaded: Bound<'py, PyAny>,
        parameters: Option<Bound<'py, PyAny>>,
        flexible_joints: bool,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let loaded = usizes_arg(&loaded, "loaded")?;
        let params = self.params_in(parameters.as_ref(), "parameters")?;
        let s = self.s.clone();
        let flex = py
            .detach(move || {
                crate::compare::assembly_flexibility(&s, &loaded, if flexible_joints { None } else { Some(&params) })
            })
            .map_err(to_py)?;
        Ok(mat_out(py, &flex))
    }

    /// The same model with other sparse-solver settings (`crate::solver`): `ordering` one of
    /// auto, metis, amd, node-amd; `threads` of the numeric factorization. None keeps the
    /// current setting. Every later factorization of the returned model uses them.
    #[pyo3(signature = (ordering = None, threads = None))]
    fn with_solver(&self, ordering: Option<&str>, threads: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let threads = match threads {
            Some(t) if !t.is_none() => Some(usize_in(t, "threads")?),
            _ => self.s.solver.threads,
        };
        let ordering = ordering.unwrap_or(self.s.solver.ordering.name());
        let opts = crate::solver::SolverOptions {
            parallel_above: self.s.solver.parallel_above,
            ..crate::solver::SolverOptions::new(ordering, threads).map_err(|e| to_py(e.into()))?
        };
        if opts == self.s.solver {
            return Ok(PyModel { s: self.s.clone() });
        }
        Ok(PyModel {
            s: Arc::new((*self.s).clone().with_solver(opts)),
        })
    }

    /// The sparse-solver settings: (ordering name, threads or None).
    #[getter]
    fn solver(&self) -> (String, Option<usize>) {
        (self.s.solver.ordering.name().to_string(), self.s.solver.threads)
    }

    fn __repr__(&self) -> String {
        let i = self.s.info();
        format!(
            "Model('{}', nodes={}, elements={}, dofs={}, load_cases={}, joints={})",
            i.name,
            i.nodes,
            i.elements,
            i.dofs,
            i.load_cases,
            i.joints.len()
        )
    }
}

impl PyModel {
    /// A joint by id (`"J7"`) or index.
    fn joint(&self, j: &Bound<'_, PyAny>) -> PyResult<&crate::frame::assembly::JointData> {
        Ok(&self.s.joints[joint_index_in(&self.s, j, "joint")?])
    }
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

fn readings_in(rows: Vec<Row>) -> PyResult<Vec<io::Reading>> {
    rows.into_iter()
        .enumerate()
        .map(|(i, (case, node, branch, dof, value, sigma))| {
            if !value.is_finite() {
                return Err(input_error(&format!("reading {i}: value {value} is not finite")));
            }
            if let Some(sg) = sigma {
                if !(sg.is_finite() && sg > 0.0) {
                    return Err(input_error(&format!(
                        "reading {i}: sigma {sg} must be positive and finite"
                    )));
                }
            }
            Ok(io::Reading {
                case,
                label: label_in(&(node, branch, dof))?,
                value,
                sigma,
            })
        })
        .collect()
}

type Row = (String, u64, Option<u64>, String, f64, Option<f64>);
/// (rows, V_m, exact values)
type Simulated<'py> = (Vec<Row>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

fn readings_out(rows: &[io::Reading]) -> Vec<Row> {
    rows.iter()
        .map(|r| {
            (
                r.case.clone(),
                r.label.node,
                r.label.branch,
                r.label.dof.name().to_string(),
                r.value,
                r.sigma,
            )
        })
        .collect()
}

/// Simulated measurements (section V). Returns (rows, V_m, exact).
#[pyfunction]
#[pyo3(signature = (model, sensors, parameters = None, relative = 0.05, absolute = None, floor = None, weight_relative = 0.05, seed = None, bias = 1.0, reference = true, cases = None, averaging = None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    model: &PyModel,
    sensors: Bound<'py, PyAny>,
    parameters: Option<Bound<'py, PyAny>>,
    relative: f64,
    absolute: Option<f64>,
    floor: Option<(f64, f64)>,
    weight_relative: f64,
    seed: Option<Bound<'py, PyAny>>,
    bias: f64,
    reference: bool,
    cases: Option<Bound<'py, PyAny>>,
    averaging: Option<(Bound<'py, PyAny>, f64)>,
) -> PyResult<Simulated<'py>> {
    let params = model.params_in(parameters.as_ref(), "parameters")?;
    let labels = labels_arg(&sensors, "sensors")?;
    let seed = opt_uint_in(seed.as_ref(), "seed")?.unwrap_or(0);
    let cases = match opt_uint_in(cases.as_ref(), "cases")? {
        None => None,
        Some(c) => Some(usize::try_from(c).map_err(|_| input_error(&format!("cases = {c} is too large")))?),
    };
    let averaging = match averaging {
        None => None,
        Some((points, spacing)) => Some(crate::simulate::Averaging {
            points: usize_in(&points, "averaging points")?,
            spacing,
        }),
    };
    let opts = crate::simulate::SimulateOptions {
        relative,
        absolute,
        floor: floor.map(|(t, r)| [t, r]),
        weight_relative,
        seed,
        bias,
        reference,
        cases,
        averaging,
    };
    let s = model.s.clone();
    let sim = py
        .detach(move || crate::simulate::simulate(&s, &params, &labels, &opts))
        .map_err(to_py)?;
    Ok((
        readings_out(&sim.readings),
        mat_out(py, &sim.V_m),
        vec_out(py, sim.exact),
    ))
}

/// Weighted least-squares identification (section IV). Returns a dict.
#[pyfunction]
#[pyo3(signature = (model, readings, covariance = None, initial = None, schedule = "combined", fixed_point_steps = None, max_iterations = None, step_tol = 1e-9, damped = true, prior_factor = None, restarts = None))]
#[allow(clippy::too_many_arguments)]
fn identify<'py>(
    py: Python<'py>,
    model: &PyModel,
    readings: Bound<'py, PyAny>,
    covariance: Option<PyReadonlyArray2<'py, f64>>,
    initial: Option<Bound<'py, PyAny>>,
    schedule: &str,
    fixed_point_steps: Option<Bound<'py, PyAny>>,
    max_iterations: Option<Bound<'py, PyAny>>,
    step_tol: f64,
    damped: bool,
    prior_factor: Option<f64>,
    restarts: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    use crate::identify::{Options, Problem, Schedule};
    let restarts = opt_usize(restarts.as_ref(), "restarts")?.unwrap_or(Options::default().restarts);
    let rows = rows_arg(&readings, "readings")?;
    let fixed_point_steps = opt_usize(fixed_point_steps.as_ref(), "fixed_point_steps")?.unwrap_or(3);
    let max_iterations = opt_usize(max_iterations.as_ref(), "max_iterations")?
        .unwrap_or_else(|| crate::identify::default_max_iterations(&model.s));
    let v_m = covariance.map(|c| mat_in(&c, "covariance")).transpose()?;
    let init = model.params_in(initial.as_ref(), "initial")?;
    model
        .s
        .check_parameters(&init)
        .map_err(|e| prefixed(to_py(e), "initial"))?;
    let schedule = match schedule {
        "combined" => Schedule::Combined,
        "newton" => Schedule::Newton,
        "fixed-point" | "fixed_point" => Schedule::FixedPoint,
        other => {
            return Err(input_error(&format!(
                "schedule '{other}' is not one of combined, newton, fixed-point"
            )))
        }
    };
    let opts = Options {
        schedule,
        fixed_point_steps,
        max_iterations,
        step_tol,
        damped,
        prior: prior_factor.map(|factor| crate::identify::fit::Prior { factor }),
        restarts,
        ..Default::default()
    };
    opts.validate().map_err(|e| to_py(e.into()))?;
    let s = model.s.clone();
    let est = py
        .detach(move || -> crate::Result<_> {
            let p = Problem::new(&s, &rows, v_m)?;
            crate::identify::identify(&p, &init, &opts)
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("names", est.names.clone())?;
    d.set_item("values", vec_out(py, est.values.clone()))?;
    d.set_item("std", vec_out(py, est.std.clone()))?;
    d.set_item("covariance", mat_out(py, &est.covariance))?;
    d.set_item("correlation", mat_out(py, &est.correlation))?;
    d.set_item("residuals", vec_out(py, est.residuals.clone()))?;
    d.set_item("chi2", est.chi2)?;
    d.set_item("dof", est.dof)?;
    d.set_item("iterations", est.iterations)?;
    d.set_item("converged", est.converged)?;
    d.set_item(
        "stop_reason",
        est.stop.map(|r| {
            serde_json::to_value(r)
                .expect("serializes")
                .as_str()
                .unwrap_or("")
                .to_string()
        }),
    )?;
    d.set_item("optimality", est.optimality)?;
    d.set_item("restarts", est.restarts)?;
    d.set_item(
        "not_determined",
        est.not_determined
            .iter()
            .map(|&j| est.names[j].clone())
            .collect::<Vec<_>>(),
    )?;
    d.set_item("condition", est.condition)?;
    d.set_item("notes", est.notes.clone())?;
    d.set_item(
        "at_bound",
        est.at_bound.iter().map(|&j| est.names[j].clone()).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "poorly_determined",
        est.poorly_determined
            .iter()
            .map(|&j| est.names[j].clone())
            .collect::<Vec<_>>(),
    )?;
    d.set_item(
        "history",
        serde_json::to_string(&est.history).expect("history serializes"),
    )?;
    if let Some(ic) = &est.information_coordinates {
        // With full joints: the compliance entries and their (honest) covariance.
        let c = PyDict::new(py);
        c.set_item("names", ic.names.clone())?;
        c.set_item("values", vec_out(py, ic.values.clone()))?;
        c.set_item("std", vec_out(py, ic.std.clone()))?;
        c.set_item("covariance", mat_out(py, &ic.covariance))?;
        d.set_item("compliance", c)?;
    }
    Ok(d)
}

/// The rigid-zone joint model (docs/joint-models.md): springs and zone lengths of every joint
/// with a `zone` (or, with `offsets`, full offset vectors; with `kt`, translational springs),
/// identified together. Returns a dict (std None where Eq. 10 does not apply).
#[pyfunction]
#[pyo3(signature = (model, readings, covariance = None, max_iterations = None, offsets = false, kt = false))]
fn identify_zone<'py>(
    py: Python<'py>,
    model: &PyModel,
    readings: Bound<'py, PyAny>,
    covariance: Option<PyReadonlyArray2<'py, f64>>,
    max_iterations: Option<Bound<'py, PyAny>>,
    offsets: bool,
    kt: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let rows = rows_arg(&readings, "readings")?;
    let v_m = covariance.map(|c| mat_in(&c, "covariance")).transpose()?;
    let max_iterations =
        opt_usize(max_iterations.as_ref(), "max_iterations")?.unwrap_or(crate::identify::zone::MAX_ITERATIONS);
    let opts = crate::identify::Options {
        max_iterations,
        ..Default::default()
    };
    let m = model.s.model.clone();
    let est = py
        .detach(move || {
            let zm = crate::identify::zone::ZoneModel { offsets, kt };
            crate::identify::zone::identify_zone_with(&m, &rows, v_m, &opts, &zm)
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("names", est.names.clone())?;
    d.set_item("values", vec_out(py, est.values.clone()))?;
    d.set_item("std", est.std.clone())?;
    // Eq. 10's covariance from the core; None in the rows and columns of a withheld std (a
    // parameter at its bound), where it is not an interior-point covariance.
    let n = est.std.len();
    let covariance: Vec<Vec<Option<f64>>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| (est.std[i].is_some() && est.std[j].is_some()).then(|| est.covariance[(i, j)]))
                .collect()
        })
        .collect();
    d.set_item("covariance", covariance)?;
    d.set_item("correlation", mat_out(py, &est.correlation))?;
    d.set_item("chi2", est.chi2)?;
    d.set_item("dof", est.dof)?;
    d.set_item("iterations", est.iterations)?;
    d.set_item("converged", est.converged)?;
    d.set_item("condition", est.condition)?;
    d.set_item("notes", est.notes.clone())?;
    let at_bound: Vec<String> = est
        .names
        .iter()
        .zip(&est.std)
        .filter(|(_, s)| s.is_none())
        .map(|(n, _)| n.clone())
        .collect();
    d.set_item("at_bound", at_bound)?;
    let poorly: Vec<String> = est.poorly_determined.iter().map(|&i| est.names[i].clone()).collect();
    d.set_item("poorly_determined", poorly)?;
    d.set_item("model", build_detached(py, est.model)?)?;
    Ok(d)
}

/// The deterministic approach (section VI-A): p selected readings, square Newton solve.
#[pyfunction]
#[pyo3(signature = (model, readings, covariance = None, initial = None, max_iterations = None))]
fn deterministic<'py>(
    py: Python<'py>,
    model: &PyModel,
    readings: Bound<'py, PyAny>,
    covariance: Option<PyReadonlyArray2<'py, f64>>,
    initial: Option<Bound<'py, PyAny>>,
    max_iterations: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    use crate::identify::{Options, Problem};
    let rows = rows_arg(&readings, "readings")?;
    let max_iterations = opt_usize(max_iterations.as_ref(), "max_iterations")?
        .unwrap_or_else(|| crate::identify::default_max_iterations(&model.s));
    let v_m = covariance.map(|c| mat_in(&c, "covariance")).transpose()?;
    let init = model.params_in(initial.as_ref(), "initial")?;
    model
        .s
        .check_parameters(&init)
        .map_err(|e| prefixed(to_py(e), "initial"))?;
    let opts = Options {
        max_iterations,
        ..Default::default()
    };
    let s = model.s.clone();
    let est = py
        .detach(move || -> crate::Result<_> {
            let p = Problem::new(&s, &rows, v_m)?;
            crate::identify::deterministic(&p, &init, &opts)
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("values", vec_out(py, est.values))?;
    d.set_item("selected", est.selected)?;
    d.set_item("iterations", est.iterations)?;
    d.set_item("converged", est.converged)?;
    Ok(d)
}

/// Sim-to-real gap diagnosis; returns the report as JSON text (docs/diagnosis.md).
#[pyfunction]
#[pyo3(signature = (model, readings, covariance = None, initial = None, alpha = 0.05, draws = None, seed = None, max_steps = None, cluster_threshold = 0.9, loo = true, families = None, custom = None, options = None, progress = None))]
#[allow(clippy::too_many_arguments)]
fn diagnose<'py>(
    py: Python<'py>,
    model: &PyModel,
    readings: Vec<Row>,
    covariance: Option<PyReadonlyArray2<'py, f64>>,
    initial: Option<Bound<'py, PyAny>>,
    alpha: f64,
    draws: Option<&Bound<'py, PyAny>>,
    seed: Option<&Bound<'py, PyAny>>,
    max_steps: Option<&Bound<'py, PyAny>>,
    cluster_threshold: f64,
    loo: bool,
    families: Option<Vec<String>>,
    custom: Option<Vec<(String, PyReadonlyArray2<'py, f64>)>>,
    options: Option<Vec<(String, Bound<'py, PyAny>)>>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<String> {
    use crate::diagnose::effects::{Candidate, Family};
    let defaults = crate::diagnose::DiagnoseOptions::default();
    let draws = opt_usize(draws, "draws")?.unwrap_or(defaults.draws);
    let seed = match seed {
        Some(x) if !x.is_none() => uint_in(x, "seed")?,
        _ => defaults.seed,
    };
    let max_steps = opt_usize(max_steps, "max_steps")?.unwrap_or(defaults.max_steps);
    let rows = readings_in(readings)?;
    let n = rows.len();
    let v_m = covariance.map(|c| mat_in(&c, "covariance")).transpose()?;
    let init = match &initial {
        Some(v) if !v.is_none() => Some(model.params_in(Some(v), "initial")?),
        _ => None,
    };
    let fams = families
        .map(|names| {
            names
                .iter()
                .map(|nm| {
                    Family::ALL.iter().copied().find(|f| f.name() == nm).ok_or_else(|| {
                        input_error(&format!(
                            "unknown effect family '{nm}' (known: {})",
                            Family::ALL.iter().map(|f| f.name()).collect::<Vec<_>>().join(", ")
                        ))
                    })
                })
                .collect::<PyResult<Vec<_>>>()
        })
        .transpose()?;
    let mut extra = vec![];
    for (name, c) in custom.unwrap_or_default() {
        let cm = mat_in(&c, &format!("custom effect '{name}'"))?;
        if cm.nrows() != n {
            return Err(input_error(&format!(
                "custom effect '{name}' has {} rows, expected one per reading ({n})",
                cm.nrows()
            )));
        }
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
        ..Default::default()
    };
    for (name, v) in options.unwrap_or_default() {
        let v = f64_in(&v, &format!("option {name}"))?;
        opts.set(&name, v).map_err(to_py)?;
    }
    // progress(stage, done, total), called with the GIL from whichever thread finished a unit;
    // the first exception it raises stops further calls and is raised when the diagnosis ends.
    let callback_error: std::sync::Arc<std::sync::Mutex<Option<PyErr>>> = Default::default();
    if let Some(cb) = progress.filter(|p| !p.is_none()) {
        if !cb.is_callable() {
            return Err(input_error(
                "progress: expected a callable progress(stage, done, total)",
            ));
        }
        let cb = cb.unbind();
        let err = callback_error.clone();
        opts.refit.progress = crate::progress::Progress::new(move |stage, done, total| {
            Python::attach(|py| {
                // The lock is never held across the call: the callback may release the GIL
                // (writing to stderr does), and another thread would then wait on the lock
                // holding the GIL.
                if err.lock().unwrap_or_else(|p| p.into_inner()).is_some() {
                    return;
                }
                if let Err(x) = cb.call1(py, (stage, done, total)) {
                    err.lock().unwrap_or_else(|p| p.into_inner()).get_or_insert(x);
                }
            })
        });
    }
    let s = model.s.clone();
    let rep = py
        .detach(move || crate::diagnose::diagnose(&s, &rows, v_m, init, extra, &opts))
        .map_err(to_py)?;
    if let Some(e) = callback_error.lock().unwrap_or_else(|p| p.into_inner()).take() {
        return Err(e);
    }
    Ok(serde_json::to_string(&rep).expect("report serializes"))
}

/// Parse a readings CSV file (`case,node,branch,dof,value,sigma`) with file and line in errors.
#[pyfunction]
fn read_readings(path: &str) -> PyResult<Vec<Row>> {
    Ok(readings_out(&io::read_readings(path).map_err(to_py)?))
}

/// Parse readings CSV text; `source` names it in errors.
#[pyfunction]
#[pyo3(signature = (text, source = "<string>"))]
fn parse_readings(text: &str, source: &str) -> PyResult<Vec<Row>> {
    Ok(readings_out(&io::parse_readings(text, source).map_err(to_py)?))
}

/// Readings as CSV text (the one writer, `src/io/csv.rs`): refuses case names the reader
/// could not read back and values that are not finite.
#[pyfunction]
fn write_readings(rows: Bound<'_, PyAny>) -> PyResult<String> {
    let rows = rows_arg(&rows, "readings")?;
    io::write_readings(&rows).map_err(|e| to_py(e.into()))
}

fn kind_in(kind: &str) -> PyResult<crate::frame::model::JointModelKind> {
    match kind {
        "uncoupled" => Ok(crate::frame::model::JointModelKind::Uncoupled),
        "coupled" => Ok(crate::frame::model::JointModelKind::Coupled),
        "full" => Ok(crate::frame::model::JointModelKind::Full),
        other => Err(input_error(&format!(
            "joint model '{other}' is not 'uncoupled', 'coupled' or 'full'"
        ))),
    }
}

/// MDSE load of two stiffness matrices (section VII): unit load, largest eigenvalue of
/// C_complex − C_simple, energies ½FᵀCF of both, dominant index.
#[pyfunction]
#[allow(non_snake_case)]
fn mdse<'py>(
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
fn mdse_flexibility<'py>(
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

/// Reduced (branch n clamped) joint stiffness of an n-branch joint (Table 6's form),
/// built from the parameters directly (no G_i).
#[pyfunction]
fn reduced_stiffness<'py>(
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
fn convert_parameters<'py>(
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
fn parameter_names(kind: &str, n_branches: Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    let n = usize_in(&n_branches, "n_branches")?;
    crate::joint::parameter_names("joint", kind_in(kind)?, n).map_err(|e| to_py(e.into()))
}

/// P(χ²_k > x) (`crate::stats::chi2_sf`), exposed for the SciPy grid test.
#[pyfunction]
fn chi2_sf(x: f64, k: Bound<'_, PyAny>) -> PyResult<f64> {
    Ok(crate::stats::chi2_sf(x, usize_in(&k, "k")?))
}

/// ln P(χ²_k > x) (`crate::stats::chi2_log_sf`), exposed for the SciPy grid test.
#[pyfunction]
fn chi2_log_sf(x: f64, k: Bound<'_, PyAny>) -> PyResult<f64> {
    Ok(crate::stats::chi2_log_sf(x, usize_in(&k, "k")?))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    crate::linalg::dense_sequential();
    m.add_class::<PyModel>()?;
    m.add_class::<PyCondensed>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(identify, m)?)?;
    m.add_function(wrap_pyfunction!(deterministic, m)?)?;
    m.add_function(wrap_pyfunction!(identify_zone, m)?)?;
    m.add_function(wrap_pyfunction!(read_readings, m)?)?;
    m.add_function(wrap_pyfunction!(parse_readings, m)?)?;
    m.add_function(wrap_pyfunction!(write_readings, m)?)?;
    m.add_function(wrap_pyfunction!(diagnose, m)?)?;
    m.add_function(wrap_pyfunction!(mdse, m)?)?;
    m.add_function(wrap_pyfunction!(mdse_flexibility, m)?)?;
    m.add_function(wrap_pyfunction!(reduced_stiffness, m)?)?;
    m.add_function(wrap_pyfunction!(convert_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(parameter_names, m)?)?;
    m.add_function(wrap_pyfunction!(chi2_sf, m)?)?;
    m.add_function(wrap_pyfunction!(chi2_log_sf, m)?)?;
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
    m.add("EXAMPLES", examples::NAMES.to_vec())?;
    m.add("ALL_SENSORS", crate::frame::assembly::ALL_SENSORS)?;
    m.add("ZONE_START", crate::identify::zone::ZONE_START)?;
    Ok(())
}
