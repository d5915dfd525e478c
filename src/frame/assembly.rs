//! Validation, DOF numbering and assembly: [`Model`] -> [`Structure`].
//!
//! DOF numbering: every node has ux, uy, uz; an ordinary node has rx, ry, rz; a joint
//! node has three rotations per branch instead (so a 3-branch joint has 12 DOFs).
//! Rigid uncoupled springs tie two branch rotations into one DOF. Fixed DOFs are
//! numbered too (they count in `n_dofs`) and eliminated when solving.
#![allow(non_snake_case)]

use super::element::{self, AxesError, Frame3, Mat12};
use super::model::{Dof, DofLabel, JointModelKind, Model, Section};
use super::FrameError;
use crate::joint::{JointError, JointModel};
use crate::Error;
use faer::Mat;
use std::collections::{BTreeMap, HashMap, HashSet};

/// The sensor-set name that means every sensor of the model ([`Structure::sensor_set`]).
pub const ALL_SENSORS: &str = "all";

/// One assembled element.
#[derive(Debug, Clone)]
pub struct ElementData {
    pub id: u64,
    pub nodes: [u64; 2],
    /// Global DOF numbers of its 12 end DOFs.
    pub dofs: [usize; 12],
    pub L: f64,
    /// Principal frame (rows x, y', z').
    pub lam: Frame3,
    pub k_local: Mat12,
    /// Rigid-link offsets (global, m) from each end node to the element's flexible end
    /// (non-zero only for a branch of a joint with `offsets`).
    pub offsets: [[f64; 3]; 2],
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
    pub id: String,
    pub node: u64,
    pub branches: Vec<u64>,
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

/// The validated, numbered structure. Immutable once built.
#[derive(Debug, Clone)]
pub struct Structure {
    pub model: Model,
    /// One label per global DOF (for tied DOFs, the first branch's label).
    pub labels: Vec<DofLabel>,
    pub fixed: Vec<bool>,
    /// Global DOF -> index among free DOFs.
    pub free_index: Vec<Option<usize>>,
    /// Free DOFs in order.
    pub free: Vec<usize>,
    pub elements: Vec<ElementData>,
    /// Springs to ground (global DOF, k).
    pub ground: Vec<(usize, f64)>,
    /// Two-DOF springs (global DOF a, global DOF b, k): joint translational springs.
    pub links: Vec<(usize, usize, f64)>,
    /// Measurement model: global DOF -> (gain, bias) from `sensor_corrections`.
    pub corrections: BTreeMap<usize, (f64, f64)>,
    pub joints: Vec<JointData>,
    /// Global load vectors, one column per load case (n_dofs x n_cases).
    pub F: Mat<f64>,
    pub case_names: Vec<String>,
    /// How every sparse factorization of this structure is ordered and threaded
    /// (default: `auto`, threads from `FLEXJOINT_THREADS`); see [`crate::solver`].
    pub solver: crate::solver::SolverOptions,
    label_index: HashMap<DofLabel, usize>,
}

fn finite(what: impl Fn() -> String, v: f64) -> Result<(), FrameError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(FrameError::NonFinite { what: what(), value: v })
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

/// A joint's rigid zone: empty, or one finite length >= 0 per branch, shorter than the
/// branch member, and not together with `offsets`.
fn check_zone(
    j: &super::model::JointSpec,
    elements: &[super::model::Element],
    xyz: &HashMap<u64, [f64; 3]>,
) -> Result<(), JointError> {
    if j.zone.is_empty() {
        return Ok(());
    }
    if !j.offsets.is_empty() {
        return Err(JointError::ZoneAndOffsets { joint: j.id.clone() });
    }
    if j.zone.len() != j.branches.len() {
        return Err(JointError::PerBranchCount {
            joint: j.id.clone(),
            field: "zone",
            expected: j.branches.len(),
            got: j.zone.len(),
        });
    }
    for (&b, &l) in j.branches.iter().zip(&j.zone) {
        let el = elements.iter().find(|e| e.id == b).expect("branches checked first");
        let len = member_length(xyz, el);
        if !(l.is_finite() && l >= 0.0 && l < 0.9 * len) {
            return Err(JointError::BadPerBranchValue {
                joint: j.id.clone(),
                field: "zone",
                branch: b,
                component: "length",
                value: l,
                must: "finite, >= 0 and shorter than 0.9 x the branch member",
            });
        }
    }
    Ok(())
}

/// The node of branch element `b` that is not the joint node `centre`.
/// The node of branch element `b` that is not the joint's `centre` (the element must exist).
pub fn far_node(elements: &[super::model::Element], b: u64, centre: u64) -> u64 {
    let el = elements.iter().find(|e| e.id == b).expect("branches checked first");
    if el.nodes[0] == centre {
        el.nodes[1]
    } else {
        el.nodes[0]
    }
}

/// A full joint's arms, from its centre to each branch's far node (global, m), after
/// refusing what a full joint does not take (its region is rigid: no zone, offsets, kt or
/// rigid pairs).
fn full_joint_arms(
    j: &super::model::JointSpec,
    elements: &[super::model::Element],
    xyz: &HashMap<u64, [f64; 3]>,
) -> Result<Vec<[f64; 3]>, JointError> {
    let given: [(&'static str, bool); 4] = [
        ("zone", !j.zone.is_empty()),
        ("offsets", !j.offsets.is_empty()),
        ("kt", !j.kt.is_empty()),
        ("rigid", !j.rigid.is_empty()),
    ];
    if let Some((field, _)) = given.iter().find(|(_, g)| *g) {
        return Err(JointError::NotForFull {
            joint: j.id.clone(),
            field,
        });
    }
    Ok(branch_arms(j, elements, xyz))
}

/// The vectors (global, m) from joint `j`'s node to each of its branches' far nodes.
pub fn branch_arms(
    j: &super::model::JointSpec,
    elements: &[super::model::Element],
    xyz: &HashMap<u64, [f64; 3]>,
) -> Vec<[f64; 3]> {
    let c = xyz[&j.node];
    j.branches
        .iter()
        .map(|&b| {
            let x = xyz[&far_node(elements, b, j.node)];
            [x[0] - c[0], x[1] - c[1], x[2] - c[2]]
        })
        .collect()
}

/// A per-branch list of a joint (`offsets`, `kt`): empty, or one entry per branch, each
/// component passing `ok`.
fn check_per_branch(
    j: &super::model::JointSpec,
    field: &'static str,
    v: &[[f64; 3]],
    ok: impl Fn(f64) -> bool,
    must: &'static str,
) -> Result<(), JointError> {
    if v.is_empty() {
        return Ok(());
    }
    if v.len() != j.branches.len() {
        return Err(JointError::PerBranchCount {
            joint: j.id.clone(),
            field,
            expected: j.branches.len(),
            got: v.len(),
        });
    }
    for (b, row) in j.branches.iter().zip(v) {
        for (c, &x) in row.iter().enumerate() {
            if !ok(x) {
                return Err(JointError::BadPerBranchValue {
                    joint: j.id.clone(),
                    field,
                    branch: *b,
                    component: ["x", "y", "z"][c],
                    value: x,
                    must,
                });
            }
        }
    }
    Ok(())
}

fn check_section(s: &Section) -> Result<(), FrameError> {
    let props: [(&'static str, f64); 6] = [
        ("E", s.E),
        ("G", s.G),
        ("A", s.A),
        ("Iy", s.Iy),
        ("Iz", s.Iz),
        ("J", s.J),
    ];
    for (p, v) in props {
        if !(v.is_finite() && v > 0.0) {
            return Err(FrameError::NonPositiveProperty {
                section: s.id.clone(),
                property: p,
                value: v,
            });
        }
    }
    finite(|| format!("section '{}' Iyz", s.id), s.Iyz)?;
    if s.Iy * s.Iz - s.Iyz * s.Iyz <= 0.0 {
        return Err(FrameError::NonPositiveProperty {
            section: s.id.clone(),
            property: "Iy*Iz - Iyz^2",
            value: s.Iy * s.Iz - s.Iyz * s.Iyz,
        });
    }
    for (p, v) in [("Asy", s.Asy), ("Asz", s.Asz)] {
        if let Some(v) = v {
            if !(v.is_finite() && v > 0.0) {
                return Err(FrameError::NonPositiveProperty {
                    section: s.id.clone(),
                    property: p,
                    value: v,
                });
            }
        }
    }
    Ok(())
}

struct Dsu(Vec<usize>);
impl Dsu {
    fn find(&mut self, i: usize) -> usize {
        let mut r = i;
        while self.0[r] != r {
            r = self.0[r];
        }
        self.0[i] = r;
        r
    }
    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            let (lo, hi) = (ra.min(rb), ra.max(rb));
            self.0[hi] = lo;
        }
    }
}

/// A load-case name must survive the readings CSV (`case,node,...`, '#' starts a
/// comment, fields are trimmed): not empty, no comma, quote or line break, no leading
/// '#', no surrounding whitespace. Refused here, at model load, so that no reading is
/// ever dropped or misread later.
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
    /// Validate and number a model. Every id, property, geometry and joint is checked;
    /// the first problem found is returned as a named error.
    pub fn build(model: &Model) -> Result<Structure, Error> {
        crate::linalg::dense_sequential();
        if model.format != super::model::MODEL_FORMAT {
            return Err(FrameError::Format {
                found: model.format.clone(),
                expected: super::model::MODEL_FORMAT,
            }
            .into());
        }
        if model.nodes.is_empty() {
            return Err(FrameError::Empty.into());
        }
        // Nodes
        let mut node_xyz: HashMap<u64, [f64; 3]> = HashMap::new();
        for n in &model.nodes {
            for (c, v) in n.xyz.iter().enumerate() {
                finite(|| format!("node {} coordinate {}", n.id, ["x", "y", "z"][c]), *v)?;
            }
            if node_xyz.insert(n.id, n.xyz).is_some() {
                return Err(FrameError::DuplicateId {
                    kind: "node",
                    id: n.id.to_string(),
                }
                .into());
            }
        }
        // Sections
        let mut sections: HashMap<&str, &Section> = HashMap::new();
        for s in &model.sections {
            check_section(s)?;
            if sections.insert(s.id.as_str(), s).is_some() {
                return Err(FrameError::DuplicateId {
                    kind: "section",
                    id: s.id.clone(),
                }
                .into());
            }
        }
        // Elements (ids, references)
        let mut elem_ids = HashSet::new();
        let mut attached: HashMap<u64, Vec<u64>> = HashMap::new();
        for e in &model.elements {
            if !elem_ids.insert(e.id) {
                return Err(FrameError::DuplicateId {
                    kind: "element",
                    id: e.id.to_string(),
                }
                .into());
            }
            for n in e.nodes {
                if !node_xyz.contains_key(&n) {
                    return Err(FrameError::UnknownId {
                        owner: format!("element {}", e.id),
                        kind: "node",
                        id: n.to_string(),
                    }
                    .into());
                }
            }
            if e.nodes[0] == e.nodes[1] {
                return Err(FrameError::SameNodes {
                    element: e.id,
                    node: e.nodes[0],
                }
                .into());
            }
            if !sections.contains_key(e.section.as_str()) {
                return Err(FrameError::UnknownId {
                    owner: format!("element {}", e.id),
                    kind: "section",
                    id: e.section.clone(),
                }
                .into());
            }
            if let Some(v) = e.orientation {
                for x in v {
                    finite(|| format!("element {} orientation", e.id), x)?;
                }
            }
            for n in e.nodes {
                attached.entry(n).or_default().push(e.id);
            }
        }
        // Joints
        let mut joint_at: HashMap<u64, usize> = HashMap::new();
        let mut joint_ids = HashSet::new();
        let mut joint_models = vec![];
        for (ji, j) in model.joints.iter().enumerate() {
            if !joint_ids.insert(j.id.clone()) {
                return Err(FrameError::DuplicateId {
                    kind: "joint",
                    id: j.id.clone(),
                }
                .into());
            }
            if !node_xyz.contains_key(&j.node) {
                return Err(FrameError::UnknownId {
                    owner: format!("joint '{}'", j.id),
                    kind: "node",
                    id: j.node.to_string(),
                }
                .into());
            }
            if let Some(&other) = joint_at.get(&j.node) {
                return Err(JointError::TwoJointsAtNode {
                    node: j.node,
                    first: model.joints[other].id.clone(),
                    second: j.id.clone(),
                }
                .into());
            }
            joint_at.insert(j.node, ji);
            let here = attached.get(&j.node).cloned().unwrap_or_default();
            let mut seen = HashSet::new();
            for &b in &j.branches {
                if !elem_ids.contains(&b) {
                    return Err(FrameError::UnknownId {
                        owner: format!("joint '{}'", j.id),
                        kind: "element",
                        id: b.to_string(),
                    }
                    .into());
                }
                if !here.contains(&b) {
                    return Err(JointError::BranchNotAttached {
                        joint: j.id.clone(),
                        element: b,
                        node: j.node,
                    }
                    .into());
                }
                if !seen.insert(b) {
                    return Err(JointError::DuplicateBranch {
                        joint: j.id.clone(),
                        element: b,
                    }
                    .into());
                }
            }
            if let Some(&e) = here.iter().find(|e| !j.branches.contains(e)) {
                return Err(JointError::UnlistedElement {
                    joint: j.id.clone(),
                    element: e,
                    node: j.node,
                }
                .into());
            }
            let arms = if j.model == JointModelKind::Full {
                full_joint_arms(j, &model.elements, &node_xyz)?
            } else {
                vec![]
            };
            let jm = JointModel::new(&j.id, j.model, j.branches.len(), &j.rigid, &arms)?;
            jm.check(&j.id, &j.parameters)?;
            check_per_branch(j, "offsets", &j.offsets, |v| v.is_finite(), "finite")?;
            check_per_branch(j, "kt", &j.kt, |v| v.is_finite() && v > 0.0, "positive and finite")?;
            check_zone(j, &model.elements, &node_xyz)?;
            joint_models.push(jm);
        }

        // A full joint's branch elements are its rigid region: their far nodes must be
        // nodes of their own, outside every joint.
        let full_centre: HashMap<u64, usize> = model
            .joints
            .iter()
            .enumerate()
            .filter(|(_, j)| j.model == JointModelKind::Full)
            .map(|(ji, j)| (j.node, ji))
            .collect();
        let mut rigid_branch = HashSet::new();
        for &ji in full_centre.values() {
            let j = &model.joints[ji];
            let mut far_seen = HashSet::new();
            for &b in &j.branches {
                let far = far_node(&model.elements, b, j.node);
                let why = if joint_at.contains_key(&far) {
                    Some("is a joint node")
                } else if !far_seen.insert(far) {
                    Some("is also another branch's far node")
                } else {
                    None
                };
                if let Some(why) = why {
                    return Err(JointError::FullBranchEnd {
                        joint: j.id.clone(),
                        element: b,
                        node: far,
                        why,
                    }
                    .into());
                }
                rigid_branch.insert(b);
            }
        }

        // DOF numbering (before ties).
        let mut labels: Vec<DofLabel> = vec![];
        let mut label_index: HashMap<DofLabel, usize> = HashMap::new();
        for n in model.nodes.iter().filter(|n| !full_centre.contains_key(&n.id)) {
            // Translations are shared; rotations are the node's own, or one set per branch.
            // With translational springs each branch end also has its own translations.
            let (rotation_owners, translation_owners): (Vec<Option<u64>>, Vec<Option<u64>>) = match joint_at.get(&n.id)
            {
                None => (vec![None], vec![None]),
                Some(&ji) => {
                    let j = &model.joints[ji];
                    let b: Vec<Option<u64>> = j.branches.iter().map(|&b| Some(b)).collect();
                    let t = if j.kt.is_empty() {
                        vec![None]
                    } else {
                        std::iter::once(None).chain(b.iter().copied()).collect()
                    };
                    (b, t)
                }
            };
            let owned = translation_owners
                .iter()
                .flat_map(|&b| Dof::ALL[..3].iter().map(move |&dof| (b, dof)))
                .chain(
                    rotation_owners
                        .iter()
                        .flat_map(|&b| Dof::ALL[3..].iter().map(move |&dof| (b, dof))),
                );
            for (branch, dof) in owned {
                let l = DofLabel {
                    node: n.id,
                    branch,
                    dof,
                };
                label_index.insert(l, labels.len());
                labels.push(l);
            }
        }
        // Ties from rigid springs: merge, then renumber compactly.
        let mut dsu = Dsu((0..labels.len()).collect());
        for (ji, j) in model.joints.iter().enumerate() {
            for &(a, b, c) in &joint_models[ji].ties {
                let la = DofLabel {
                    node: j.node,
                    branch: Some(j.branches[a]),
                    dof: Dof::ALL[3 + c],
                };
                let lb = DofLabel {
                    node: j.node,
                    branch: Some(j.branches[b]),
                    dof: Dof::ALL[3 + c],
                };
                dsu.union(label_index[&la], label_index[&lb]);
            }
        }
        let mut compact = vec![usize::MAX; labels.len()];
        let mut new_labels = vec![];
        for i in 0..labels.len() {
            let r = dsu.find(i);
            if compact[r] == usize::MAX {
                compact[r] = new_labels.len();
                new_labels.push(labels[r]);
            }
            compact[i] = compact[r];
        }
        // A spring whose two rotations the ties have already joined would do nothing.
        for (ji, j) in model.joints.iter().enumerate() {
            let jm = &joint_models[ji];
            if jm.kind != JointModelKind::Uncoupled {
                continue;
            }
            for (name, g) in jm.names.iter().zip(&jm.G) {
                let ends: Vec<usize> = (0..g.nrows()).filter(|&a| g[(a, a)] != 0.0).collect();
                let dof = |a: usize| {
                    label_index[&DofLabel {
                        node: j.node,
                        branch: Some(j.branches[a / 3]),
                        dof: Dof::ALL[3 + a % 3],
                    }]
                };
                if ends.len() == 2 && dsu.find(dof(ends[0])) == dsu.find(dof(ends[1])) {
                    return Err(JointError::VacuousSpring {
                        joint: j.id.clone(),
                        name: name.clone(),
                    }
                    .into());
                }
            }
        }
        let label_index: HashMap<DofLabel, usize> = label_index.into_iter().map(|(l, i)| (l, compact[i])).collect();
        let labels = new_labels;
        let n_dofs = labels.len();

        let rot_dofs = |node: u64, elem: Option<u64>| -> [usize; 3] {
            let branch = elem.filter(|_| joint_at.contains_key(&node));
            [3, 4, 5].map(|d| {
                label_index[&DofLabel {
                    node,
                    branch,
                    dof: Dof::ALL[d],
                }]
            })
        };
        let has_kt = |node: u64| joint_at.get(&node).is_some_and(|&ji| !model.joints[ji].kt.is_empty());
        let trans_dofs = |node: u64, elem: Option<u64>| -> [usize; 3] {
            let branch = elem.filter(|_| has_kt(node));
            [0, 1, 2].map(|d| {
                label_index[&DofLabel {
                    node,
                    branch,
                    dof: Dof::ALL[d],
                }]
            })
        };
        // Rigid-link offset of element `e`'s end at `node` (zero unless a joint declares
        // offsets or a rigid zone, which is an offset along the member axis).
        let offset_of = |node: u64, e: u64| -> [f64; 3] {
            let Some(j) = joint_at.get(&node).map(|&ji| &model.joints[ji]) else {
                return [0.0; 3];
            };
            let Some(p) = j.branches.iter().position(|&b| b == e) else {
                return [0.0; 3];
            };
            if !j.zone.is_empty() {
                let el = model
                    .elements
                    .iter()
                    .find(|x| x.id == e)
                    .expect("a branch is an element");
                let u = member_axis(&node_xyz, el, node);
                return [j.zone[p] * u[0], j.zone[p] * u[1], j.zone[p] * u[2]];
            }
            if j.offsets.is_empty() {
                [0.0; 3]
            } else {
                j.offsets[p]
            }
        };

        // Elements
        let mut elements = vec![];
        for e in model.elements.iter().filter(|e| !rigid_branch.contains(&e.id)) {
            let sec = sections[e.section.as_str()];
            let offsets = e.nodes.map(|n| offset_of(n, e.id));
            let x = e.nodes.map(|n| node_xyz[&n]);
            let element::OffsetElement { L, lam, k_local, K } =
                element::offset_element(sec, x, e.orientation, &offsets).map_err(|err| match err {
                    AxesError::ZeroLength => FrameError::ZeroLength {
                        element: e.id,
                        a: e.nodes[0],
                        b: e.nodes[1],
                    },
                    AxesError::OrientationParallel => FrameError::OrientationParallel { element: e.id },
                })?;
            let mut dofs = [0usize; 12];
            for (end, &n) in e.nodes.iter().enumerate() {
                let t = trans_dofs(n, Some(e.id));
                let r = rot_dofs(n, Some(e.id));
                dofs[6 * end..6 * end + 3].copy_from_slice(&t);
                dofs[6 * end + 3..6 * end + 6].copy_from_slice(&r);
            }
            elements.push(ElementData {
                id: e.id,
                nodes: e.nodes,
                dofs,
                L,
                lam,
                k_local,
                offsets,
                K,
            });
        }

        // Joints' global DOFs
        let mut joints = vec![];
        let mut links = vec![];
        for (ji, j) in model.joints.iter().enumerate() {
            let (dofs, translations, branch_translations) = if j.model == JointModelKind::Full {
                // The six DOFs of each branch's far node; the centre has none, so the clamped
                // (last) branch's far-node translations stand for it.
                let far: Vec<u64> = j
                    .branches
                    .iter()
                    .map(|&b| far_node(&model.elements, b, j.node))
                    .collect();
                let dofs = far
                    .iter()
                    .flat_map(|&f| trans_dofs(f, None).into_iter().chain(rot_dofs(f, None)))
                    .collect();
                let bt: Vec<[usize; 3]> = far.iter().map(|&f| trans_dofs(f, None)).collect();
                (dofs, *bt.last().expect("a joint has branches"), bt)
            } else {
                let dofs = j.branches.iter().flat_map(|&b| rot_dofs(j.node, Some(b))).collect();
                let centre = trans_dofs(j.node, None);
                let bt: Vec<[usize; 3]> = j.branches.iter().map(|&b| trans_dofs(j.node, Some(b))).collect();
                for (t, kt) in bt.iter().zip(&j.kt) {
                    for c in 0..3 {
                        links.push((centre[c], t[c], kt[c]));
                    }
                }
                (dofs, centre, bt)
            };
            joints.push(JointData {
                id: j.id.clone(),
                node: j.node,
                branches: j.branches.clone(),
                model: joint_models[ji].clone(),
                dofs,
                translations,
                nominal: j.parameters.clone(),
                branch_translations,
            });
        }

        let mut s = Structure {
            model: model.clone(),
            labels,
            fixed: vec![false; n_dofs],
            free_index: vec![],
            free: vec![],
            elements,
            ground: vec![],
            links,
            corrections: BTreeMap::new(),
            joints,
            F: Mat::zeros(n_dofs, 0),
            case_names: vec![],
            solver: crate::solver::SolverOptions::default(),
            label_index,
        };
        // Supports: at a joint node a rotation support acts on every branch.
        let mut fixed = vec![false; n_dofs];
        let mut ground = vec![];
        let st = &s;
        for s in &model.supports {
            let what = format!("support at node {}", s.node);
            if let Some(&ji) = full_centre.get(&s.node) {
                return Err(FrameError::InsideFullJoint {
                    what,
                    node: s.node,
                    joint: model.joints[ji].id.clone(),
                }
                .into());
            }
            let targets = |d: Dof| -> Result<Vec<usize>, FrameError> {
                match joint_at.get(&s.node) {
                    Some(&ji) if d.is_rotation() => Ok(model.joints[ji]
                        .branches
                        .iter()
                        .map(|&b| {
                            st.label_index[&DofLabel {
                                node: s.node,
                                branch: Some(b),
                                dof: d,
                            }]
                        })
                        .collect()),
                    _ => st
                        .dof_of(
                            &what,
                            &DofLabel {
                                node: s.node,
                                branch: None,
                                dof: d,
                            },
                        )
                        .map(|g| vec![g]),
                }
            };
            for &d in &s.fixed {
                for g in targets(d)? {
                    fixed[g] = true;
                }
            }
            for sp in &s.springs {
                if !(sp.k.is_finite() && sp.k > 0.0) {
                    return Err(FrameError::NonFinite {
                        what: format!("{what}: spring on {}", sp.dof),
                        value: sp.k,
                    }
                    .into());
                }
                for g in targets(sp.dof)? {
                    ground.push((g, sp.k));
                }
            }
        }
        let mut free_index = vec![None; n_dofs];
        let mut free = vec![];
        for g in 0..n_dofs {
            if !fixed[g] {
                free_index[g] = Some(free.len());
                free.push(g);
            }
        }

        // Loads
        let mut case_names = vec![];
        let mut seen_cases = HashSet::new();
        let mut F = Mat::<f64>::zeros(n_dofs, model.load_cases.len());
        for (c, lc) in model.load_cases.iter().enumerate() {
            if !seen_cases.insert(lc.name.clone()) {
                return Err(FrameError::DuplicateId {
                    kind: "load case",
                    id: lc.name.clone(),
                }
                .into());
            }
            check_case_name(&lc.name)?;
            case_names.push(lc.name.clone());
            for ld in &lc.loads {
                let what = format!("load case '{}'", lc.name);
                finite(|| format!("{what}: load at node {} {}", ld.node, ld.dof), ld.value)?;
                let l = DofLabel {
                    node: ld.node,
                    branch: ld.branch,
                    dof: ld.dof,
                };
                for (g, v) in s.load_targets(&what, &l, ld.value)? {
                    F[(g, c)] += v;
                    crate::error::finite_or_overflow(
                        || format!("{what}: the loads on {} summed", s.labels[g]),
                        F[(g, c)],
                    )?;
                }
            }
        }

        s.fixed = fixed;
        s.free_index = free_index;
        s.free = free;
        s.ground = ground;
        s.F = F;
        s.case_names = case_names;
        for (i, c) in model.sensor_corrections.iter().enumerate() {
            let what = format!("sensor correction {i}");
            let g = s.dof_of(&what, &c.label())?;
            if !(c.gain.is_finite() && c.gain > 0.0) {
                return Err(FrameError::NonPositiveValue {
                    what: format!("{what} ({}): gain", c.label()),
                    value: c.gain,
                }
                .into());
            }
            finite(|| format!("{what} ({}): bias", c.label()), c.bias)?;
            if s.corrections.insert(g, (c.gain, c.bias)).is_some() {
                return Err(FrameError::DuplicateId {
                    kind: "sensor correction for",
                    id: c.label().to_string(),
                }
                .into());
            }
        }
        // Sensor sets must resolve too, except a label inside a full joint's rigid region: a set
        // the readings do not use may keep it (the bundled examples' `joint` and `away` sets
        // read the joint's centre), and [`Structure::sensor_set`] refuses it when it is used.
        for (name, set) in &model.sensors {
            for l in set {
                match s.readout(&format!("sensor set '{name}'"), l) {
                    Ok(_) | Err(FrameError::InsideFullJoint { .. } | FrameError::FixedDof { .. }) => {}
                    Err(e) => return Err(e.into()),
                }
            }
        }
        Ok(s)
    }

    /// ∂K_e/∂e of the assembled element `ed` for its end `end` moved along the unit vector
    /// `dir` (global axes), at the element's own offsets, by central differences with step `h`
    /// ([`element::offset_element_derivative`]: the rigid link, flexible length and axes
    /// together). Used by the diagnosis' offset columns and the zone estimator's offsets.
    pub fn offset_derivative(&self, ed: &ElementData, end: usize, dir: [f64; 3], h: f64) -> Result<Mat12, FrameError> {
        let (el, sec) = self
            .element_section(ed.id)
            .expect("an assembled element is in its model");
        let x = ed.nodes.map(|n| {
            self.model
                .nodes
                .iter()
                .find(|x| x.id == n)
                .expect("an assembled node is in its model")
                .xyz
        });
        element::offset_element_derivative(sec, x, el.orientation, &ed.offsets, end, dir, h)
            .map_err(|err| FrameError::from_axes(err, ed.id, ed.nodes))
    }

    /// The model element `id` and its section (None when there is no such element).
    pub fn element_section(&self, id: u64) -> Option<(&super::model::Element, &super::model::Section)> {
        let e = self.model.elements.iter().find(|e| e.id == id)?;
        let sec = self.model.sections.iter().find(|x| x.id == e.section)?;
        Some((e, sec))
    }

    pub fn n_dofs(&self) -> usize {
        self.labels.len()
    }

    pub fn n_free(&self) -> usize {
        self.free.len()
    }

    pub fn n_cases(&self) -> usize {
        self.case_names.len()
    }

    /// Where a load `value` on label `l` acts: its own DOF; or, for a force on a branch end at
    /// a full joint's centre, carried rigidly to the branch's far node (issue 24): the force F
    /// there and the moment (x_centre − x_far) × F = −a_b × F, the transpose of the arm's
    /// kinematics u_b = u_far + a_b × θ_far.
    fn load_targets(&self, what: &str, l: &DofLabel, value: f64) -> Result<Vec<(usize, f64)>, FrameError> {
        let Some((far, a)) = self.full_branch(l).filter(|_| !l.dof.is_rotation()) else {
            return Ok(vec![(self.dof_of(what, l)?, value)]);
        };
        let at = |dof: Dof| {
            self.dof_of(
                what,
                &DofLabel {
                    node: far,
                    branch: None,
                    dof,
                },
            )
        };
        let t = l.dof as usize;
        let mut f = [0.0; 3];
        f[t] = value;
        let m = [
            -(a[1] * f[2] - a[2] * f[1]),
            -(a[2] * f[0] - a[0] * f[2]),
            -(a[0] * f[1] - a[1] * f[0]),
        ];
        let mut out = vec![(at(l.dof)?, value)];
        for (r, mr) in m.into_iter().enumerate() {
            if mr != 0.0 {
                out.push((at(Dof::ALL[3 + r])?, mr));
            }
        }
        Ok(out)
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
        if !j.branches.contains(&b) {
            return None;
        }
        let far = far_node(&self.model.elements, b, l.node);
        let xyz = |id: u64| self.model.nodes.iter().find(|n| n.id == id).map(|n| n.xyz);
        let (x0, xf) = (xyz(l.node)?, xyz(far)?);
        Some((far, [xf[0] - x0[0], xf[1] - x0[1], xf[2] - x0[2]]))
    }

    /// Global DOF of a user label. A translation at a joint may name a branch: that
    /// branch end's own translation when the joint has springs `kt`, else the joint's.
    pub fn dof_of(&self, what: &str, l: &DofLabel) -> Result<usize, FrameError> {
        let is_joint = self.joints.iter().any(|j| j.node == l.node);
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
        let key = match (is_joint, l.branch, l.dof.is_rotation()) {
            (false, Some(b), _) => {
                return Err(FrameError::BranchNotAllowed {
                    what: what.into(),
                    node: l.node,
                    branch: b,
                })
            }
            (true, None, true) => {
                return Err(FrameError::BranchRequired {
                    what: what.into(),
                    label: l.to_string(),
                    node: l.node,
                })
            }
            (true, Some(b), false) => {
                let j = self.joints.iter().find(|j| j.node == l.node).expect("joint node");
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
    /// Any other length is an [`Error::InvalidArgument`] naming both accepted lengths.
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
            return Err(Error::InvalidArgument(format!(
                "a flat parameter vector of {} values; expected {identified} (the identified parameters, in the \
                 order of an estimate's names){}",
                flat.len(),
                if every != identified {
                    format!(" or {every} (every joint's, in joint order)")
                } else {
                    String::new()
                }
            )));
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
    pub fn check_parameters(&self, params: &[Vec<f64>]) -> Result<(), Error> {
        if params.len() != self.joints.len() {
            return Err(crate::Error::InvalidArgument(format!(
                "expected parameters for {} joint(s), got {}",
                self.joints.len(),
                params.len()
            )));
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
            let KJ = j.model.stiffness(k);
            for a in 0..j.dofs.len() {
                for b in 0..j.dofs.len() {
                    let v = KJ[(a, b)];
                    if v != 0.0 {
                        t.push((j.dofs[a], j.dofs[b], v));
                    }
                }
            }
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

#[derive(Debug, Clone, serde::Serialize)]
pub struct JointInfo {
    pub id: String,
    pub node: u64,
    pub branches: Vec<u64>,
    pub model: JointModelKind,
    pub parameters: usize,
    pub names: Vec<String>,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct Info {
    pub name: String,
    pub nodes: usize,
    pub elements: usize,
    pub dofs: usize,
    pub free_dofs: usize,
    pub load_cases: usize,
    pub joints: Vec<JointInfo>,
    pub sensor_sets: BTreeMap<String, usize>,
}
