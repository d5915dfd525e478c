//! Validation, DOF numbering and assembly: [`Model`] -> [`Structure`] (the phases of
//! [`Structure::build`] are in `build.rs`), and what a structure answers about its DOFs.
//!
//! DOF numbering: every node has ux, uy, uz; an ordinary node has rx, ry, rz; a joint
//! node has three rotations per branch instead (so a 3-branch joint has 12 DOFs).
//! Rigid uncoupled springs tie two branch rotations into one DOF. Fixed DOFs are
//! numbered too (they count in `n_dofs`) and eliminated when solving.
#![allow(non_snake_case)]

use super::element::{self, Frame3, Mat12};
use super::model::{DofLabel, JointModelKind, Model};
use super::FrameError;
use crate::joint::JointModel;
use crate::Error;
use faer::Mat;
use std::collections::{BTreeMap, HashMap, HashSet};

/// The sensor-set name that means every sensor of the model ([`Structure::sensor_set`]).
pub const ALL_SENSORS: &str = "all";

/// One assembled element.
#[derive(Debug, Clone)]
pub struct ElementData {
    /// The element's id.
    pub id: u64,
    /// Its end nodes [i, j] from the model.
    pub nodes: [u64; 2],
    /// Global DOF numbers of its 12 end DOFs.
    pub dofs: [usize; 12],
    /// Length L of the flexible part (m): between the offset end points.
    pub L: f64,
    /// Principal frame (rows x, y', z').
    pub lam: Frame3,
    /// The 12x12 local stiffness k_local in the principal frame `lam` (Euler-Bernoulli, or
    /// Timoshenko with shear areas).
    pub k_local: Mat12,
    /// Rigid-link offsets (global, m) from each end node to the element's flexible end
    /// (non-zero only for a branch of a joint with `offsets`).
    pub offsets: [[f64; 3]; 2],
    /// The 12x12 global stiffness on the end nodes' DOFs, Tᵀ (λᵀ k_local λ) T (T the rigid links of
    /// `offsets`).
    pub K: Mat12,
}

impl ElementData {
    /// A local 12x12 matrix (stiffness or its derivative) in global node DOFs:
    /// Tᵀ(k_global) T with T the rigid links of [`ElementData::offsets`].
    pub fn to_global(&self, k: &Mat12) -> Mat12 {
        element::rigid_link(&element::k_global(k, &self.lam), &self.offsets)
    }
}

/// One assembled joint: its parametrization and the global DOFs of its 3n rotations (a
/// full joint: of its branches' far nodes, 6n).
#[derive(Debug, Clone)]
pub struct JointData {
    /// The joint's id.
    pub id: String,
    /// The joint's node.
    pub node: u64,
    /// The branch element ids, in parameter order.
    pub branches: Vec<u64>,
    /// Per branch, its far node: the branch element's end that is not the joint's node.
    pub far: Vec<u64>,
    /// Per branch, the arm from the joint's node to the far node (global, m).
    pub arms: Vec<[f64; 3]>,
    /// The joint's parametrization (names and G_i, K_J = Σ k_i G_i).
    pub model: JointModel,
    /// Global DOF of rotation component c of branch b at index 3b + c (a full joint: DOF c
    /// of branch b's far node at 6b + c).
    pub dofs: Vec<usize>,
    /// Global DOFs of the joint node's translations.
    pub translations: [usize; 3],
    /// Nominal parameters from the model file.
    pub nominal: Vec<f64>,
    /// Per branch, the global DOFs of its own end translations when the joint has
    /// translational springs `kt` (else the joint node's translations).
    pub branch_translations: Vec<[usize; 3]>,
}

impl JointData {
    /// The name of parameter `nm` of this joint as results, priors and the diagnosis name it:
    /// `"{joint id}.{name}"` (e.g. `J7.kx12`).
    pub fn qualified_name(&self, nm: &str) -> String {
        format!("{}.{}", self.id, nm)
    }

    /// Every parameter's [`JointData::qualified_name`], in parameter order.
    pub fn qualified_names(&self) -> Vec<String> {
        self.model.names.iter().map(|nm| self.qualified_name(nm)).collect()
    }

    /// A matrix on the joint's DOFs ([`JointData::dofs`]: K_J, or one G_i) appended to `t` as
    /// global triplets, its zero entries left out.
    pub fn push_triplets(&self, M: faer::MatRef<'_, f64>, t: &mut Vec<(usize, usize, f64)>) {
        for a in 0..self.dofs.len() {
            for b in 0..self.dofs.len() {
                let v = M[(a, b)];
                if v != 0.0 {
                    t.push((self.dofs[a], self.dofs[b], v));
                }
            }
        }
    }
}

/// The validated, numbered structure. Immutable once built: its parts are read through the
/// accessors below (the crate itself reads the fields).
#[derive(Debug, Clone)]
pub struct Structure {
    /// The model the structure was built from.
    pub(crate) model: Model,
    /// One label per global DOF (for tied DOFs, the first branch's label).
    pub(crate) labels: Vec<DofLabel>,
    /// Per global DOF, whether it is fixed by a support.
    pub(crate) fixed: Vec<bool>,
    /// Global DOF -> index among free DOFs.
    pub(crate) free_index: Vec<Option<usize>>,
    /// Free DOFs in order.
    pub(crate) free: Vec<usize>,
    /// The assembled elements, in model order.
    pub(crate) elements: Vec<ElementData>,
    /// Springs to ground (global DOF, k).
    pub(crate) ground: Vec<(usize, f64)>,
    /// Two-DOF springs (global DOF a, global DOF b, k): joint translational springs.
    pub(crate) links: Vec<(usize, usize, f64)>,
    /// Measurement model: global DOF -> (gain, bias) from `sensor_corrections`.
    pub(crate) corrections: BTreeMap<usize, (f64, f64)>,
    /// The assembled joints, in model order.
    pub(crate) joints: Vec<JointData>,
    /// Global load vectors, one column per load case (n_dofs x n_cases).
    pub(crate) F: Mat<f64>,
    /// The load cases' names, in the column order of `F`.
    pub(crate) case_names: Vec<String>,
    /// How every sparse factorization of this structure is ordered and threaded
    /// (default: `auto`, threads from `FLEXJOINT_THREADS`); see [`crate::solver`].
    pub(crate) solver: crate::solver::SolverOptions,
    pub(super) label_index: HashMap<DofLabel, usize>,
}

/// Read access to a built structure (it is immutable: [`Structure::build`] is the only way to
/// make one, [`Structure::with_solver`] the only way to change its solver settings).
impl Structure {
    /// The model the structure was built from.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// One label per global DOF (for tied DOFs, the first branch's label).
    pub fn labels(&self) -> &[DofLabel] {
        &self.labels
    }

    /// Per global DOF, whether it is fixed by a support.
    pub fn fixed(&self) -> &[bool] {
        &self.fixed
    }

    /// Global DOF -> index among free DOFs (None for a fixed DOF).
    pub fn free_index(&self) -> &[Option<usize>] {
        &self.free_index
    }

    /// The free DOFs in order.
    pub fn free(&self) -> &[usize] {
        &self.free
    }

    /// The assembled elements, in model order.
    pub fn elements(&self) -> &[ElementData] {
        &self.elements
    }

    /// Springs to ground (global DOF, k).
    pub fn ground(&self) -> &[(usize, f64)] {
        &self.ground
    }

    /// Two-DOF springs (global DOF a, global DOF b, k): joint translational springs.
    pub fn links(&self) -> &[(usize, usize, f64)] {
        &self.links
    }

    /// Measurement model: global DOF -> (gain, bias) from `sensor_corrections`.
    pub fn corrections(&self) -> &BTreeMap<usize, (f64, f64)> {
        &self.corrections
    }

    /// The assembled joints, in model order.
    pub fn joints(&self) -> &[JointData] {
        &self.joints
    }

    /// Global load vectors, one column per load case (n_dofs x n_cases).
    #[allow(non_snake_case)]
    pub fn F(&self) -> faer::MatRef<'_, f64> {
        self.F.as_ref()
    }

    /// The load cases' names, in the column order of [`Structure::F`].
    pub fn case_names(&self) -> &[String] {
        &self.case_names
    }

    /// How every sparse factorization of this structure is ordered and threaded
    /// (default: `auto`, threads from `FLEXJOINT_THREADS`); see [`crate::solver`].
    pub fn solver(&self) -> crate::solver::SolverOptions {
        self.solver.clone()
    }
}

/// Distance between the end nodes of element `el`.
pub fn member_length(xyz: &HashMap<u64, [f64; 3]>, el: &super::model::Element) -> f64 {
    let (p, q) = (xyz[&el.nodes[0]], xyz[&el.nodes[1]]);
    ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt()
}

/// Unit vector along element `el` from its end at `node` towards its other end.
pub fn member_axis(xyz: &HashMap<u64, [f64; 3]>, el: &super::model::Element, node: u64) -> [f64; 3] {
    let (a, b) = if el.nodes[0] == node {
        (el.nodes[0], el.nodes[1])
    } else {
        (el.nodes[1], el.nodes[0])
    };
    let (p, q) = (xyz[&a], xyz[&b]);
    let d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    [d[0] / n, d[1] / n, d[2] / n]
}

/// The vectors (global, m) from joint `j`'s node to each of its branches' far nodes, in a
/// model that need not be built (a built structure has them: [`JointData::arms`]).
///
/// # Errors
///
/// [`FrameError::UnknownId`] when a branch is not among `elements` or a node is not in `xyz`.
pub fn branch_arms(
    j: &super::model::JointSpec,
    elements: &[super::model::Element],
    xyz: &HashMap<u64, [f64; 3]>,
) -> Result<Vec<[f64; 3]>, FrameError> {
    let owner = || format!("joint '{}'", j.id);
    let at = |n: u64| {
        xyz.get(&n).ok_or_else(|| FrameError::UnknownId {
            owner: owner(),
            kind: "node",
            id: n.to_string(),
        })
    };
    let c = at(j.node)?;
    j.branches
        .iter()
        .map(|&b| {
            let el = elements
                .iter()
                .find(|e| e.id == b)
                .ok_or_else(|| FrameError::UnknownId {
                    owner: owner(),
                    kind: "element",
                    id: b.to_string(),
                })?;
            let x = at(el.far_end(j.node))?;
            Ok([x[0] - c[0], x[1] - c[1], x[2] - c[2]])
        })
        .collect()
}

/// A load-case name must survive the readings CSV (`case,node,...`, '#' starts a
/// comment, fields are trimmed): not empty, no comma, quote or line break, no leading
/// '#', no surrounding whitespace. Refused here, at model load, so that no reading is
/// ever dropped or misread later.
///
/// # Errors
///
/// [`FrameError::BadCaseName`] with the reason.
pub fn check_case_name(name: &str) -> Result<(), FrameError> {
    let reason = if name.is_empty() {
        Some("is empty")
    } else if name.contains(',') {
        Some("contains a comma")
    } else if name.contains('"') || name.contains('\'') {
        Some("contains a quote")
    } else if name.contains('\n') || name.contains('\r') {
        Some("contains a line break")
    } else if name.chars().any(|c| c.is_control()) {
        Some("contains a control character")
    } else if name.trim_start().starts_with('#') {
        Some("starts with '#' (a comment in CSV)")
    } else if name.trim() != name {
        Some("has leading or trailing whitespace")
    } else {
        None
    };
    match reason {
        None => Ok(()),
        Some(reason) => Err(FrameError::BadCaseName {
            name: name.into(),
            reason,
        }),
    }
}

impl Structure {
    /// ∂K_e/∂e of the assembled element `ed` for its end `end` moved along the unit vector
    /// `dir` (global axes), at the element's own offsets, by central differences with step `h`
    /// ([`element::offset_element_derivative`]: the rigid link, flexible length and axes
    /// together). Used by the diagnosis' offset columns and the zone estimator's offsets.
    ///
    /// # Errors
    ///
    /// [`FrameError::UnknownId`] when `ed`'s element or one of its nodes is not in this
    /// structure's model (an `ed` of another structure), and the element's own axis errors
    /// ([`FrameError::ZeroLength`], [`FrameError::OrientationParallel`]) at the moved end;
    /// [`FrameError::UnknownId`] (kind "end") when `end` is not 0 or 1.
    pub fn offset_derivative(&self, ed: &ElementData, end: usize, dir: [f64; 3], h: f64) -> Result<Mat12, FrameError> {
        // `ed` may come from another structure: its element and nodes are looked up.
        let unknown = |kind: &'static str, id: u64| FrameError::UnknownId {
            owner: "the structure".into(),
            kind,
            id: id.to_string(),
        };
        let end = element::End::from_index(end).ok_or_else(|| FrameError::UnknownId {
            owner: format!("element {} (ends 0 and 1)", ed.id),
            kind: "end",
            id: end.to_string(),
        })?;
        let (el, sec) = self.element_section(ed.id).ok_or_else(|| unknown("element", ed.id))?;
        let mut x = [[0.0; 3]; 2];
        for (xi, &n) in x.iter_mut().zip(&ed.nodes) {
            *xi = self
                .model
                .nodes
                .iter()
                .find(|p| p.id == n)
                .ok_or_else(|| unknown("node", n))?
                .xyz;
        }
        element::offset_element_derivative(sec, x, el.orientation, &ed.offsets, end, dir, h)
            .map_err(|err| FrameError::from_axes(err, ed.id, ed.nodes))
    }

    /// The model element `id` and its section (None when there is no such element).
    pub fn element_section(&self, id: u64) -> Option<(&super::model::Element, &super::model::Section)> {
        let e = self.model.elements.iter().find(|e| e.id == id)?;
        let sec = self.model.sections.iter().find(|x| x.id == e.section)?;
        Some((e, sec))
    }

    /// Number of global DOFs, fixed ones included.
    pub fn n_dofs(&self) -> usize {
        self.labels.len()
    }

    /// Number of free DOFs.
    pub fn n_free(&self) -> usize {
        self.free.len()
    }

    /// Number of load cases.
    pub fn n_cases(&self) -> usize {
        self.case_names.len()
    }

    /// Where a load `value` on label `l` acts: its own DOF; or, for a force on a branch end at
    /// a full joint's centre, carried rigidly to the branch's far node (issue 24): the force F
    /// there and the moment (x_centre − x_far) × F = −a_b × F, the transpose of the arm's
    /// kinematics u_b = u_far + a_b × θ_far.
    pub(super) fn load_targets(&self, what: &str, l: &DofLabel, value: f64) -> Result<Vec<(usize, f64)>, FrameError> {
        Ok(match self.branch_end_terms(what, l)? {
            Some(terms) => terms.into_iter().map(|(g, c)| (g, c * value)).collect(),
            None => vec![(self.dof_of(what, l)?, value)],
        })
    }

    /// For a label at (the centre of a full joint, one of its branches b): b's far node and
    /// the arm a_b = x_far − x_centre. The branch end at the centre moves rigidly with the far
    /// node, u_b = u_far + a_b × θ_far and θ_b = θ_far (src/joint/full.rs).
    pub fn full_branch(&self, l: &DofLabel) -> Option<(u64, [f64; 3])> {
        let b = l.branch?;
        let j = self
            .joints
            .iter()
            .find(|j| j.node == l.node && j.model.kind == JointModelKind::Full)?;
        let p = j.branches.iter().position(|&x| x == b)?;
        Some((j.far[p], j.arms[p]))
    }

    /// Global DOF of a user label. A translation at a joint may name a branch: that
    /// branch end's own translation when the joint has springs `kt`, else the joint's.
    ///
    /// # Errors
    ///
    /// The label's node is unknown ([`FrameError::UnknownId`]); it names a branch where the
    /// node has no joint ([`FrameError::BranchNotAllowed`]) or an element that is not one of
    /// the joint's branches ([`FrameError::NotABranch`]); a rotation at a joint names no branch
    /// ([`FrameError::BranchRequired`]); or it lies inside a full joint's rigid region
    /// ([`FrameError::InsideFullJoint`], [`FrameError::FullJointBranchTranslation`]).
    pub fn dof_of(&self, what: &str, l: &DofLabel) -> Result<usize, FrameError> {
        let joint = self.joints.iter().find(|j| j.node == l.node);
        if !self.model.nodes.iter().any(|n| n.id == l.node) {
            return Err(FrameError::UnknownId {
                owner: what.into(),
                kind: "node",
                id: l.node.to_string(),
            });
        }
        if let Some(j) = self
            .joints
            .iter()
            .find(|j| j.node == l.node && j.model.kind == JointModelKind::Full)
        {
            // A branch end at the centre moves with its far node, the arm being rigid
            // (issue 24): θ_b = θ_far exactly, so a rotation there is the far node's.
            return match (l.branch, self.full_branch(l)) {
                (Some(b), None) => Err(FrameError::NotABranch {
                    what: what.into(),
                    node: l.node,
                    branch: b,
                }),
                (Some(_), Some((far, _))) if l.dof.is_rotation() => self.dof_of(
                    what,
                    &DofLabel {
                        node: far,
                        branch: None,
                        dof: l.dof,
                    },
                ),
                (Some(b), Some((far, _))) => Err(FrameError::FullJointBranchTranslation {
                    what: what.into(),
                    node: l.node,
                    branch: b,
                    far,
                    joint: j.id.clone(),
                    label: l.to_string(),
                }),
                (None, _) => Err(FrameError::InsideFullJoint {
                    what: what.into(),
                    node: l.node,
                    joint: j.id.clone(),
                }),
            };
        }
        let key = match (joint, l.branch, l.dof.is_rotation()) {
            (None, Some(b), _) => {
                return Err(FrameError::BranchNotAllowed {
                    what: what.into(),
                    node: l.node,
                    branch: b,
                })
            }
            (Some(_), None, true) => {
                return Err(FrameError::BranchRequired {
                    what: what.into(),
                    label: l.to_string(),
                    node: l.node,
                })
            }
            (Some(j), Some(b), false) => {
                if !j.branches.contains(&b) {
                    return Err(FrameError::NotABranch {
                        what: what.into(),
                        node: l.node,
                        branch: b,
                    });
                }
                if j.branch_translations.first().is_some_and(|t| *t != j.translations) {
                    *l
                } else {
                    DofLabel { branch: None, ..*l }
                }
            }
            _ => *l,
        };
        self.label_index.get(&key).copied().ok_or(FrameError::NotABranch {
            what: what.into(),
            node: l.node,
            branch: l.branch.unwrap_or(0),
        })
    }

    /// The labels of a named sensor set. `"all"` (unless the model defines a set of that name)
    /// is every label of every set, each once, in set-name order: for the bundled examples the
    /// `away` set (the joint's DOFs plus the branches' far ends).
    /// A label of the set inside a full joint's rigid region is refused here, when the set is
    /// used ([`FrameError::InsideFullJoint`]).
    ///
    /// # Errors
    ///
    /// [`FrameError::UnknownId`] for a set the model does not define, and the errors of
    /// [`Structure::dof_of`] for a label of the set (a fixed DOF: [`FrameError::FixedDof`]).
    pub fn sensor_set(&self, name: &str) -> Result<Vec<DofLabel>, FrameError> {
        let set = self.sensor_set_labels(name)?;
        for l in &set {
            self.readout(&format!("sensor set '{name}'"), l)?;
        }
        Ok(set)
    }

    fn sensor_set_labels(&self, name: &str) -> Result<Vec<DofLabel>, FrameError> {
        if let Some(set) = self.model.sensors.get(name) {
            return Ok(set.clone());
        }
        if name == ALL_SENSORS && !self.model.sensors.is_empty() {
            let mut seen = HashSet::new();
            return Ok(self
                .model
                .sensors
                .values()
                .flatten()
                .filter(|l| seen.insert(**l))
                .copied()
                .collect());
        }
        let known: Vec<String> = self.model.sensors.keys().cloned().collect();
        Err(FrameError::UnknownSensorSet {
            name: name.into(),
            known: if known.is_empty() {
                "no sensor sets".into()
            } else {
                format!("{}, {ALL_SENSORS}", known.join(", "))
            },
        })
    }

    /// One vector of parameters per joint from a flat vector: either in the estimator's order
    /// (the `names` of an estimate: the parameters of every joint that is not `known`, joint by
    /// joint; a known joint keeps its nominal values), or every joint's parameters in joint order.
    /// Any other length is a [`FrameError::FlatParameterCount`] naming both accepted lengths.
    ///
    /// # Errors
    ///
    /// [`FrameError::FlatParameterCount`] for any other length, and the joint model's own
    /// check of each joint's values ([`Structure::check_parameters`]).
    pub fn parameters_from_flat(&self, flat: &[f64]) -> Result<Vec<Vec<f64>>, Error> {
        let known: Vec<bool> = self.model.joints.iter().map(|j| j.known).collect();
        let identified: usize = self
            .joints
            .iter()
            .zip(&known)
            .filter(|(_, k)| !**k)
            .map(|(j, _)| j.model.n_params())
            .sum();
        let every: usize = self.joints.iter().map(|j| j.model.n_params()).sum();
        let with_known = if flat.len() == identified {
            false
        } else if flat.len() == every {
            true
        } else {
            return Err(FrameError::FlatParameterCount {
                given: flat.len(),
                identified,
                every,
            }
            .into());
        };
        let mut out = Vec::with_capacity(self.joints.len());
        let mut at = 0;
        for (j, &k) in self.joints.iter().zip(&known) {
            if k && !with_known {
                out.push(j.nominal.clone());
            } else {
                let n = j.model.n_params();
                out.push(flat[at..at + n].to_vec());
                at += n;
            }
        }
        Ok(out)
    }

    /// Index of a joint given by id.
    pub fn joint_index(&self, id: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.id == id)
    }

    /// Mechanism error for a global DOF.
    pub fn mechanism(&self, g: usize) -> FrameError {
        let l = self.labels[g];
        FrameError::Mechanism {
            label: l.to_string(),
            node: l.node,
            branch: l.branch,
            dof: l.dof,
        }
    }

    /// Nominal parameters of every joint, in joint order.
    pub fn nominal_parameters(&self) -> Vec<Vec<f64>> {
        self.joints.iter().map(|j| j.nominal.clone()).collect()
    }

    /// Check a full parameter set (one vector per joint).
    ///
    /// # Errors
    ///
    /// [`FrameError::JointParameterSets`] when there is not one vector per joint, and the
    /// joint model's check of each vector (its length, finite and admissible values:
    /// [`crate::joint::JointError`]).
    pub fn check_parameters(&self, params: &[Vec<f64>]) -> Result<(), Error> {
        if params.len() != self.joints.len() {
            return Err(FrameError::JointParameterSets {
                joints: self.joints.len(),
                given: params.len(),
            }
            .into());
        }
        for (j, k) in self.joints.iter().zip(params) {
            j.model.check(&j.id, k)?;
        }
        Ok(())
    }

    /// Triplets (global DOF numbering) of the structure without its joints: elements
    /// and springs to ground.
    pub fn structure_triplets(&self) -> Vec<(usize, usize, f64)> {
        let mut t = Vec::with_capacity(self.elements.len() * 144 + self.ground.len());
        for e in &self.elements {
            for i in 0..12 {
                for j in 0..12 {
                    let v = e.K[i][j];
                    if v != 0.0 {
                        t.push((e.dofs[i], e.dofs[j], v));
                    }
                }
            }
        }
        for &(g, k) in &self.ground {
            t.push((g, g, k));
        }
        for &(a, b, k) in &self.links {
            t.extend([(a, a, k), (b, b, k), (a, b, -k), (b, a, -k)]);
        }
        t
    }

    /// Triplets (global numbering) of every joint's K_J at the given parameters.
    pub fn joint_triplets(&self, params: &[Vec<f64>]) -> Vec<(usize, usize, f64)> {
        let mut t = vec![];
        for (j, k) in self.joints.iter().zip(params) {
            j.push_triplets(j.model.stiffness(k).as_ref(), &mut t);
        }
        t
    }

    /// Summary counts (the `flexjoint info` payload).
    pub fn info(&self) -> Info {
        Info {
            name: self.model.name.clone(),
            nodes: self.model.nodes.len(),
            elements: self.model.elements.len(),
            dofs: self.n_dofs(),
            free_dofs: self.n_free(),
            load_cases: self.n_cases(),
            joints: self
                .joints
                .iter()
                .map(|j| JointInfo {
                    id: j.id.clone(),
                    node: j.node,
                    branches: j.branches.clone(),
                    model: j.model.kind,
                    parameters: j.model.n_params(),
                    names: j.model.names.clone(),
                })
                .collect(),
            sensor_sets: self.model.sensors.iter().map(|(k, v)| (k.clone(), v.len())).collect(),
        }
    }
}

/// One joint of [`Info`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct JointInfo {
    /// The joint's id.
    pub id: String,
    /// The joint's node.
    pub node: u64,
    /// The branch element ids.
    pub branches: Vec<u64>,
    /// The joint model.
    pub model: JointModelKind,
    /// Number of joint parameters.
    pub parameters: usize,
    /// The parameter names, in order.
    pub names: Vec<String>,
}

/// Summary counts of a structure (the `flexjoint info` payload, [`Structure::info`]).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Info {
    /// The model's name.
    pub name: String,
    /// Number of nodes.
    pub nodes: usize,
    /// Number of elements.
    pub elements: usize,
    /// Number of global DOFs (fixed ones included).
    pub dofs: usize,
    /// Number of free DOFs.
    pub free_dofs: usize,
    /// Number of load cases.
    pub load_cases: usize,
    /// One entry per joint.
    pub joints: Vec<JointInfo>,
    /// Sensor set name to its number of DOFs.
    pub sensor_sets: BTreeMap<String, usize>,
}
