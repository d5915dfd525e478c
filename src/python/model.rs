//! The `Model` class: construction (JSON, files, bundled examples), the transformations that
//! return a new model (full joints, region length, joints, load layout, solver settings), and
//! its DOF, sensor and joint queries. Its analysis methods run the functions of `analysis.rs`.

use super::analysis::{self, PyCondensed};
use super::args::{joint_index_in, label_in, label_out, opt_uint_in, opt_usize, params_arg, uint_in, usize_in, Label};
use super::arrays::{mat_out, mats_out, vec_in, vec_out};
use super::errors::{self, input_error, to_py};
use crate::{examples, io, Structure};
use numpy::{PyArray1, PyArray2, PyArray3, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

/// A validated frame model with its DOF numbering (immutable).
#[pyclass(name = "Model", module = "flexjoint._core", frozen)]
pub struct PyModel {
    pub(super) s: Arc<Structure>,
}

/// Build a structure with the GIL released (a 1e5-DOF lattice takes a fraction of a second).
pub(super) fn build_detached(py: Python<'_>, m: crate::Model) -> PyResult<PyModel> {
    let s = py.detach(move || Structure::build(&m)).map_err(to_py)?;
    Ok(PyModel { s: Arc::new(s) })
}

impl PyModel {
    pub(super) fn params_in(&self, parameters: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Vec<Vec<f64>>> {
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
        let lengths = lengths_in(length, "with_region_length: length")?;
        let m = self.s.model.clone();
        let out = py
            .detach(move || crate::frame::region::with_region_length(&m, joint.as_deref(), &lengths))
            .map_err(to_py)?;
        build_detached(py, out)
    }

    /// The same model with every joint switched to `kind` (`uncoupled`, `coupled`,
    /// `rigid-zone`, `full`; `joint::switch::with_joint_model`): `parameters` and `zone` one
    /// entry per joint (None: converted or the default) or a mapping by joint id or index,
    /// `region_length` a number or one per branch.
    #[pyo3(signature = (kind, parameters = None, zone = None, region_length = None))]
    fn with_joint_model(
        &self,
        py: Python<'_>,
        kind: &str,
        parameters: Option<&Bound<'_, PyAny>>,
        zone: Option<&Bound<'_, PyAny>>,
        region_length: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        use crate::joint::switch::{with_joint_model, Conversion, Target};
        let to: Target = kind.parse().map_err(|e: crate::joint::JointError| to_py(e.into()))?;
        let conv = Conversion {
            parameters: per_joint_in(&self.s, parameters, "parameters")?,
            zone: per_joint_in(&self.s, zone, "zone")?,
            region_length: region_length
                .filter(|v| !v.is_none())
                .map(|v| lengths_in(v, "with_joint_model: region_length"))
                .transpose()?,
        };
        let m = self.s.model.clone();
        let out = py.detach(move || with_joint_model(&m, to, &conv)).map_err(to_py)?;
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
    /// (`at_joint`, `away`, `both`; `simulate::with_load_layout`) replacing its own. An option
    /// left None is the core's (`simulate::LoadLayout::new`).
    #[pyo3(signature = (layout, cases = None, joint = None, force = None, moment = None, seed = None))]
    #[allow(clippy::too_many_arguments)]
    fn with_load_layout(
        &self,
        py: Python<'_>,
        layout: &str,
        cases: Option<&Bound<'_, PyAny>>,
        joint: Option<String>,
        force: Option<f64>,
        moment: Option<f64>,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        use crate::simulate::{with_load_layout, Layout, LoadLayout};
        let d = LoadLayout::new(Layout::parse(layout).map_err(|e| to_py(e.into()))?);
        let l = LoadLayout {
            cases: opt_usize(cases, "cases")?.unwrap_or(d.cases),
            joint,
            force: force.unwrap_or(d.force),
            moment: moment.unwrap_or(d.moment),
            seed: opt_uint_in(seed, "seed")?.unwrap_or(d.seed),
            ..d
        };
        let m = with_load_layout(&self.s.model, &l).map_err(|e| to_py(e.into()))?;
        let solver = self.s.solver.clone();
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

    #[pyo3(signature = (joint, qualified = false))]
    fn joint_parameter_names(&self, joint: &Bound<'_, PyAny>, qualified: bool) -> PyResult<Vec<String>> {
        let j = self.joint(joint)?;
        Ok(if qualified {
            j.qualified_names()
        } else {
            j.model.names.clone()
        })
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
        analysis::solve(self, py, parameters)
    }

    /// Responses CSV text at `sensors` (labels) or every DOF.
    #[pyo3(signature = (parameters = None, sensors = None))]
    fn responses_csv(
        &self,
        py: Python<'_>,
        parameters: Option<Bound<'_, PyAny>>,
        sensors: Option<Bound<'_, PyAny>>,
    ) -> PyResult<String> {
        analysis::responses_csv(self, py, parameters, sensors)
    }

    /// Condense the structure without its joints onto `retained` (global DOFs) plus
    /// every joint rotation.
    #[pyo3(signature = (retained = None))]
    fn condense(&self, py: Python<'_>, retained: Option<Bound<'_, PyAny>>) -> PyResult<PyCondensed> {
        analysis::condense(self, py, retained)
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
        analysis::flexibility(self, py, loaded, parameters, flexible_joints)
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

/// A length or one per branch: a number or a sequence of numbers.
fn lengths_in(v: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    match v.extract::<f64>() {
        Ok(x) => Ok(vec![x]),
        Err(_) => v.extract::<Vec<f64>>().map_err(|_| {
            errors::input_error(&format!(
                "{what} must be a number or a sequence of numbers (one per branch), not {}",
                v.get_type().name().map(|n| n.to_string()).unwrap_or_default()
            ))
        }),
    }
}

/// One optional list of numbers per joint: None (none for any joint), a sequence with an
/// entry (None or numbers) per joint in the model's order (its count checked by the core), or
/// a mapping {joint id or index: numbers or None} (a joint named twice is refused).
fn per_joint_in(s: &Structure, v: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Option<Vec<Option<Vec<f64>>>>> {
    use super::args::{floats_in, seq_in};
    let Some(v) = v.filter(|v| !v.is_none()) else {
        return Ok(None);
    };
    if let Ok(d) = v.cast::<pyo3::types::PyMapping>() {
        let mut out = vec![None; s.joints.len()];
        let mut seen = vec![false; s.joints.len()];
        for item in d.items()?.iter() {
            let (key, val): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
            let j = joint_index_in(s, &key, what)?;
            if std::mem::replace(&mut seen[j], true) {
                return Err(input_error(&format!(
                    "{what}: joint '{}' is named twice (by id and by index)",
                    s.joints[j].id
                )));
            }
            if !val.is_none() {
                out[j] = Some(floats_in(&val, &format!("{what}[{key:?}]"))?);
            }
        }
        return Ok(Some(out));
    }
    let items = seq_in(v, what)?
        .iter()
        .enumerate()
        .map(|(j, p)| {
            (!p.is_none())
                .then(|| floats_in(p, &format!("{what}[{j}]")))
                .transpose()
        })
        .collect::<PyResult<_>>()?;
    Ok(Some(items))
}
