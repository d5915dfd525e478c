//! [`Structure::build`], phase by phase: a [`Model`] validated, its DOFs numbered (see
//! [`super::assembly`] for the numbering), its elements and joints assembled, then its
//! supports, loads, sensor corrections and sensor sets resolved against that numbering.
//!
//! The phases run in a fixed order and each returns the first problem it finds, so a bad
//! model always reports the same first error. A later phase relies on what the earlier
//! ones checked (an element's nodes exist, a joint's branches are its elements, ...) and
//! may index without checking again.
#![allow(non_snake_case)]

use super::assembly::{check_case_name, member_axis, member_length, ElementData, JointData, Structure};
use super::element;
use super::model::{Dof, DofLabel, Element, JointModelKind, JointSpec, Model, Section};
use super::FrameError;
use crate::joint::{JointError, JointModel};
use crate::Error;
use faer::Mat;
use std::collections::{BTreeMap, HashMap, HashSet};

impl Structure {
    /// Validate and number a model. Every id, property, geometry and joint is checked;
    /// the first problem found is returned as a named error.
    ///
    /// # Errors
    ///
    /// The first problem in the phases' order, as a [`FrameError`] (format, ids, references,
    /// properties, geometry, supports, loads, sensor corrections and sets) or a
    /// [`JointError`] (branches, parameters, per-branch fields, full joints' regions);
    /// [`FrameError::TooManyLoadEntries`] when load cases x DOFs exceed
    /// [`MAX_LOAD_ENTRIES`](super::MAX_LOAD_ENTRIES).
    pub fn build(model: &Model) -> Result<Structure, Error> {
        // The model's own ids, properties and joints, in file order.
        let v = Validated::check(model)?;
        // One DOF per label, then the rigid springs' ties merged.
        let (labels, label_index) = number_dofs(&v);
        let mut dsu = rigid_ties(&v, &label_index, labels.len());
        check_vacuous_springs(&v, &label_index, &mut dsu)?;
        let (labels, label_index) = renumber_tied(dsu, labels, label_index);
        // Elements and joints on the global DOFs.
        let numbering = Numbering {
            v: &v,
            label_index: &label_index,
        };
        let elements = assemble_elements(&numbering)?;
        let (joints, links) = assemble_joints(&numbering);
        // What the model says about those DOFs: supports, loads, corrections, sensor sets.
        let mut s = numbered_structure(model, labels, label_index, elements, joints, links);
        let (fixed, ground) = supports(&s, &v)?;
        let (free_index, free) = free_numbering(&fixed);
        let (case_names, F) = load_vectors(&s)?;
        s.fixed = fixed;
        s.free_index = free_index;
        s.free = free;
        s.ground = ground;
        s.F = F;
        s.case_names = case_names;
        s.corrections = sensor_corrections(&s)?;
        check_sensor_sets(&s)?;
        Ok(s)
    }
}

/// A model whose format, ids, references, properties and joints have been checked, with
/// the tables the later phases read: every reference resolved (an element's section, a
/// joint's branch elements), so that numbering and assembly index these tables instead of
/// searching the model and trusting the search. Only [`Validated::check`] makes one.
struct Validated<'m> {
    model: &'m Model,
    /// Node id -> coordinates.
    node_xyz: HashMap<u64, [f64; 3]>,
    /// Per element of `model.elements`, its section.
    sections: Vec<&'m Section>,
    /// Joint node -> index of its joint in `model.joints`.
    joint_at: HashMap<u64, usize>,
    /// Per joint of `model.joints`, its parametrization and branch elements.
    joints: Vec<ValidJoint<'m>>,
    /// Full joint centre node -> joint index (the centre has no DOFs).
    full_centre: HashMap<u64, usize>,
    /// The full joints' branch elements (their rigid region: not assembled as elements).
    rigid_branch: HashSet<u64>,
}

/// One checked joint: its spec, its parametrization, and its branch elements in branch
/// order (at least two: [`JointModel::new`] refuses fewer).
struct ValidJoint<'m> {
    spec: &'m JointSpec,
    model: JointModel,
    branches: Vec<&'m Element>,
    /// The last branch: a full joint's clamped one, whose far node stands for the centre.
    clamped: &'m Element,
}

impl<'m> Validated<'m> {
    /// The checking phases, in the order that fixes which error a bad model reports first:
    /// format, nodes, sections, elements, joints, full joints' regions.
    fn check(model: &'m Model) -> Result<Self, Error> {
        check_format(model)?;
        let node_xyz = node_coordinates(model)?;
        let section_of = section_table(model)?;
        let (element_of, sections, attached) = check_elements(model, &node_xyz, &section_of)?;
        let (joint_at, joints) = check_joints(model, &node_xyz, &element_of, &attached)?;
        let (full_centre, rigid_branch) = full_joint_regions(model, &joint_at, &joints)?;
        Ok(Validated {
            model,
            node_xyz,
            sections,
            joint_at,
            joints,
            full_centre,
            rigid_branch,
        })
    }

    /// The joint at `node`, if any.
    fn joint_at(&self, node: u64) -> Option<&ValidJoint<'m>> {
        self.joint_at.get(&node).map(|&ji| &self.joints[ji])
    }
}

fn finite(what: impl Fn() -> String, v: f64) -> Result<(), FrameError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(FrameError::NonFinite { what: what(), value: v })
    }
}

/// The file format is the one this version reads, and there is at least one node: every
/// later phase assumes both.
fn check_format(model: &Model) -> Result<(), Error> {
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
    Ok(())
}

/// Node id -> coordinates, after checking that every coordinate is finite and every id
/// unique (the geometry of every element and joint is read from this table).
fn node_coordinates(model: &Model) -> Result<HashMap<u64, [f64; 3]>, Error> {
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
    Ok(node_xyz)
}

/// Section id -> section, after checking each section's properties ([`check_section`])
/// and that every id is unique.
fn section_table(model: &Model) -> Result<HashMap<&str, &Section>, Error> {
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
    Ok(sections)
}

/// A section's stiffness properties: E, G, A, Iy, Iz, J and the shear areas (when given)
/// positive and finite, Iyz finite, and the bending inertia tensor positive definite
/// (Iy Iz − Iyz² > 0), without which the element stiffness is singular or indefinite.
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

/// The elements' ids and references: unique ids, two distinct known end nodes, a known
/// section, a finite orientation vector. Returns element id -> element, each element's
/// section (in file order) and, per node, the elements attached to it (a joint's branches
/// are checked against these). The geometry (zero length, orientation parallel to the
/// axis) is checked when the element is built.
#[allow(clippy::type_complexity)]
fn check_elements<'m>(
    model: &'m Model,
    node_xyz: &HashMap<u64, [f64; 3]>,
    section_of: &HashMap<&str, &'m Section>,
) -> Result<(HashMap<u64, &'m Element>, Vec<&'m Section>, HashMap<u64, Vec<u64>>), Error> {
    let mut element_of = HashMap::new();
    let mut sections = Vec::with_capacity(model.elements.len());
    let mut attached: HashMap<u64, Vec<u64>> = HashMap::new();
    for e in &model.elements {
        if element_of.insert(e.id, e).is_some() {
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
        let Some(&section) = section_of.get(e.section.as_str()) else {
            return Err(FrameError::UnknownId {
                owner: format!("element {}", e.id),
                kind: "section",
                id: e.section.clone(),
            }
            .into());
        };
        sections.push(section);
        if let Some(v) = e.orientation {
            for x in v {
                finite(|| format!("element {} orientation", e.id), x)?;
            }
        }
        for n in e.nodes {
            attached.entry(n).or_default().push(e.id);
        }
    }
    Ok((element_of, sections, attached))
}

/// The joints, in file order: a unique id, a known node with at most one joint, its
/// branches ([`check_branches`]), then its parametrization ([`joint_model`]). Returns
/// joint node -> joint index, and each joint checked.
#[allow(clippy::type_complexity)]
fn check_joints<'m>(
    model: &'m Model,
    node_xyz: &HashMap<u64, [f64; 3]>,
    element_of: &HashMap<u64, &'m Element>,
    attached: &HashMap<u64, Vec<u64>>,
) -> Result<(HashMap<u64, usize>, Vec<ValidJoint<'m>>), Error> {
    let mut joint_at: HashMap<u64, usize> = HashMap::new();
    let mut joint_ids = HashSet::new();
    let mut joints = vec![];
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
        let branches = check_branches(j, element_of, attached.get(&j.node).map_or(&[], Vec::as_slice))?;
        let jm = joint_model(j, &branches, node_xyz)?;
        // JointModel::new has refused fewer than two branches; the error is named anyway.
        let Some(&clamped) = branches.last() else {
            return Err(JointError::TooFewBranches {
                joint: j.id.clone(),
                count: 0,
            }
            .into());
        };
        joints.push(ValidJoint {
            spec: j,
            model: jm,
            branches,
            clamped,
        });
    }
    Ok((joint_at, joints))
}

/// A joint's branches are exactly the elements attached to its node (`here`), each listed
/// once: the joint replaces the node's rotations by one set per branch, so an element left
/// out would have no rotation DOFs to attach to. Returns the branch elements, in branch
/// order.
fn check_branches<'m>(
    j: &JointSpec,
    element_of: &HashMap<u64, &'m Element>,
    here: &[u64],
) -> Result<Vec<&'m Element>, Error> {
    let mut seen = HashSet::new();
    let mut branches = Vec::with_capacity(j.branches.len());
    for &b in &j.branches {
        let Some(&el) = element_of.get(&b) else {
            return Err(FrameError::UnknownId {
                owner: format!("joint '{}'", j.id),
                kind: "element",
                id: b.to_string(),
            }
            .into());
        };
        branches.push(el);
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
    Ok(branches)
}

/// A joint's parametrization ([`JointModel`]: its springs, rigid ties, and for a full joint
/// the arms to the far nodes) with its nominal parameters checked, and its per-branch
/// fields (`offsets`, `kt`, `zone`) checked against its branches.
fn joint_model(j: &JointSpec, branches: &[&Element], node_xyz: &HashMap<u64, [f64; 3]>) -> Result<JointModel, Error> {
    let arms = if j.model == JointModelKind::Full {
        full_joint_arms(j, branches, node_xyz)?
    } else {
        vec![]
    };
    let jm = JointModel::new(&j.id, j.model, j.branches.len(), &j.rigid, &arms)?;
    jm.check(&j.id, &j.parameters)?;
    check_per_branch(j, "offsets", &j.offsets, |v| v.is_finite(), "finite")?;
    check_per_branch(j, "kt", &j.kt, |v| v.is_finite() && v > 0.0, "positive and finite")?;
    check_zone(j, branches, node_xyz)?;
    Ok(jm)
}

/// A full joint's arms, from its centre to each branch's far node (global, m), after
/// refusing what a full joint does not take (its region is rigid: no zone, offsets, kt or
/// rigid pairs).
fn full_joint_arms(
    j: &JointSpec,
    branches: &[&Element],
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
    let c = xyz[&j.node];
    Ok(branches
        .iter()
        .map(|el| {
            let x = xyz[&el.far_end(j.node)];
            [x[0] - c[0], x[1] - c[1], x[2] - c[2]]
        })
        .collect())
}

/// A per-branch list of a joint (`offsets`, `kt`): empty, or one entry per branch, each
/// component passing `ok`.
fn check_per_branch(
    j: &JointSpec,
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

/// A joint's rigid zone: empty, or one finite length >= 0 per branch, shorter than the
/// branch member, and not together with `offsets`.
fn check_zone(j: &JointSpec, branches: &[&Element], xyz: &HashMap<u64, [f64; 3]>) -> Result<(), JointError> {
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
    for (el, &l) in branches.iter().zip(&j.zone) {
        let b = el.id;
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

/// The full joints' rigid regions. A full joint's branch elements are its rigid region:
/// their far nodes carry its DOFs, so they must be nodes of their own, outside every
/// joint, one per branch. Returns centre node -> joint index, and the branch elements
/// (rigid, so not assembled as elements).
fn full_joint_regions(
    model: &Model,
    joint_at: &HashMap<u64, usize>,
    joints: &[ValidJoint],
) -> Result<(HashMap<u64, usize>, HashSet<u64>), Error> {
    let full_centre: HashMap<u64, usize> = model
        .joints
        .iter()
        .enumerate()
        .filter(|(_, j)| j.model == JointModelKind::Full)
        .map(|(ji, j)| (j.node, ji))
        .collect();
    let mut rigid_branch = HashSet::new();
    // In file order (not the map's), so that of two bad full joints the same one is named
    // every run.
    for vj in joints.iter().filter(|vj| vj.spec.model == JointModelKind::Full) {
        let j = vj.spec;
        let mut far_seen = HashSet::new();
        for el in &vj.branches {
            let (b, far) = (el.id, el.far_end(j.node));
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
    Ok((full_centre, rigid_branch))
}

/// One DOF per label, node by node in file order (a full joint's centre has none): the
/// node's translations, then its rotations ([`dof_owners`]). Ties are not yet merged.
fn number_dofs(v: &Validated) -> (Vec<DofLabel>, HashMap<DofLabel, usize>) {
    let mut labels: Vec<DofLabel> = vec![];
    let mut label_index: HashMap<DofLabel, usize> = HashMap::new();
    for n in v.model.nodes.iter().filter(|n| !v.full_centre.contains_key(&n.id)) {
        let (rotation_owners, translation_owners) = dof_owners(v, n.id);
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
    (labels, label_index)
}

/// Who owns a node's rotations and translations (None: the node itself, Some(b): branch
/// b's end). Translations are shared; rotations are the node's own, or one set per branch
/// at a joint. With translational springs each branch end also has its own translations.
#[allow(clippy::type_complexity)]
fn dof_owners(v: &Validated, node: u64) -> (Vec<Option<u64>>, Vec<Option<u64>>) {
    match v.joint_at(node) {
        None => (vec![None], vec![None]),
        Some(vj) => {
            let j = vj.spec;
            let b: Vec<Option<u64>> = j.branches.iter().map(|&b| Some(b)).collect();
            let t = if j.kt.is_empty() {
                vec![None]
            } else {
                std::iter::once(None).chain(b.iter().copied()).collect()
            };
            (b, t)
        }
    }
}

/// Disjoint sets over the labels: a set's representative is its smallest member.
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

/// The branch rotations that rigid uncoupled springs tie into one DOF, merged into sets
/// over the `n` labels: a rigid spring is removed and its two rotations become one.
fn rigid_ties(v: &Validated, label_index: &HashMap<DofLabel, usize>, n: usize) -> Dsu {
    let mut dsu = Dsu((0..n).collect());
    for vj in &v.joints {
        let j = vj.spec;
        for &(a, b, c) in &vj.model.ties {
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
    dsu
}

/// A spring whose two rotations the ties have already joined would do nothing (its
/// stiffness could not be identified): refused.
fn check_vacuous_springs(v: &Validated, label_index: &HashMap<DofLabel, usize>, dsu: &mut Dsu) -> Result<(), Error> {
    for vj in &v.joints {
        let (j, jm) = (vj.spec, &vj.model);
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
    Ok(())
}

/// The labels renumbered compactly after the ties: one DOF per set, in the order of the
/// sets' first labels, labelled by that first label (for tied DOFs, the first branch's);
/// every label maps to its set's DOF.
fn renumber_tied(
    mut dsu: Dsu,
    labels: Vec<DofLabel>,
    label_index: HashMap<DofLabel, usize>,
) -> (Vec<DofLabel>, HashMap<DofLabel, usize>) {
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
    let label_index = label_index.into_iter().map(|(l, i)| (l, compact[i])).collect();
    (new_labels, label_index)
}

/// The global DOF numbers of an element end or a joint, once the labels are numbered.
struct Numbering<'a> {
    v: &'a Validated<'a>,
    label_index: &'a HashMap<DofLabel, usize>,
}

impl Numbering<'_> {
    /// The rotations at `node` of element `elem`'s end: the branch's own at a joint, else
    /// the node's.
    fn rotations(&self, node: u64, elem: Option<u64>) -> [usize; 3] {
        let branch = elem.filter(|_| self.v.joint_at.contains_key(&node));
        [3, 4, 5].map(|d| {
            self.label_index[&DofLabel {
                node,
                branch,
                dof: Dof::ALL[d],
            }]
        })
    }

    /// The translations at `node` of element `elem`'s end: the branch end's own at a joint
    /// with translational springs `kt`, else the node's.
    fn translations(&self, node: u64, elem: Option<u64>) -> [usize; 3] {
        let joint = self.v.joint_at(node);
        let branch = elem.filter(|_| joint.is_some_and(|vj| !vj.spec.kt.is_empty()));
        [0, 1, 2].map(|d| {
            self.label_index[&DofLabel {
                node,
                branch,
                dof: Dof::ALL[d],
            }]
        })
    }

    /// Rigid-link offset of element `e`'s end at `node` (zero unless a joint declares
    /// offsets or a rigid zone, which is an offset along the member axis).
    fn offset(&self, node: u64, el: &Element) -> [f64; 3] {
        let Some(j) = self.v.joint_at(node).map(|vj| vj.spec) else {
            return [0.0; 3];
        };
        let Some(p) = j.branches.iter().position(|&b| b == el.id) else {
            return [0.0; 3];
        };
        if !j.zone.is_empty() {
            let u = member_axis(&self.v.node_xyz, el, node);
            return [j.zone[p] * u[0], j.zone[p] * u[1], j.zone[p] * u[2]];
        }
        if j.offsets.is_empty() {
            [0.0; 3]
        } else {
            j.offsets[p]
        }
    }
}

/// Every element but a full joint's rigid branches, in file order: its stiffness in global
/// node DOFs through its end offsets ([`element::offset_element`], which refuses a zero
/// length or an orientation parallel to the axis) and its 12 global DOFs.
fn assemble_elements(numbering: &Numbering) -> Result<Vec<ElementData>, Error> {
    let v = numbering.v;
    let mut elements = vec![];
    for (e, sec) in v.model.elements.iter().zip(&v.sections) {
        if v.rigid_branch.contains(&e.id) {
            continue;
        }
        let offsets = e.nodes.map(|n| numbering.offset(n, e));
        let x = e.nodes.map(|n| v.node_xyz[&n]);
        let element::OffsetElement { L, lam, k_local, K } = element::offset_element(sec, x, e.orientation, &offsets)
            .map_err(|err| FrameError::from_axes(err, e.id, e.nodes))?;
        let mut dofs = [0usize; 12];
        for (end, &n) in e.nodes.iter().enumerate() {
            let t = numbering.translations(n, Some(e.id));
            let r = numbering.rotations(n, Some(e.id));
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
    Ok(elements)
}

/// Every joint on its global DOFs ([`JointData`]), in file order, and the two-DOF links of
/// the joints' translational springs `kt` (centre to branch end, per component).
fn assemble_joints(numbering: &Numbering) -> (Vec<JointData>, Vec<(usize, usize, f64)>) {
    let mut joints = vec![];
    let mut links = vec![];
    for vj in &numbering.v.joints {
        let j = vj.spec;
        let far: Vec<u64> = vj.branches.iter().map(|el| el.far_end(j.node)).collect();
        let (dofs, translations, branch_translations) = if j.model == JointModelKind::Full {
            // The six DOFs of each branch's far node; the centre has none, so the clamped
            // (last) branch's far-node translations stand for it.
            let dofs = far
                .iter()
                .flat_map(|&f| {
                    numbering
                        .translations(f, None)
                        .into_iter()
                        .chain(numbering.rotations(f, None))
                })
                .collect();
            let bt: Vec<[usize; 3]> = far.iter().map(|&f| numbering.translations(f, None)).collect();
            let clamped = numbering.translations(vj.clamped.far_end(j.node), None);
            (dofs, clamped, bt)
        } else {
            let dofs = j
                .branches
                .iter()
                .flat_map(|&b| numbering.rotations(j.node, Some(b)))
                .collect();
            let centre = numbering.translations(j.node, None);
            let bt: Vec<[usize; 3]> = j
                .branches
                .iter()
                .map(|&b| numbering.translations(j.node, Some(b)))
                .collect();
            for (t, kt) in bt.iter().zip(&j.kt) {
                for c in 0..3 {
                    links.push((centre[c], t[c], kt[c]));
                }
            }
            (dofs, centre, bt)
        };
        let c = numbering.v.node_xyz[&j.node];
        let arms = far
            .iter()
            .map(|f| {
                let x = numbering.v.node_xyz[f];
                [x[0] - c[0], x[1] - c[1], x[2] - c[2]]
            })
            .collect();
        joints.push(JointData {
            id: j.id.clone(),
            node: j.node,
            branches: j.branches.clone(),
            far,
            arms,
            model: vj.model.clone(),
            dofs,
            translations,
            nominal: j.parameters.clone(),
            branch_translations,
        });
    }
    (joints, links)
}

/// The structure numbered and assembled, nothing fixed or loaded yet: enough for
/// [`Structure::dof_of`] to resolve the labels of the supports, loads and sensors.
fn numbered_structure(
    model: &Model,
    labels: Vec<DofLabel>,
    label_index: HashMap<DofLabel, usize>,
    elements: Vec<ElementData>,
    joints: Vec<JointData>,
    links: Vec<(usize, usize, f64)>,
) -> Structure {
    let n_dofs = labels.len();
    Structure {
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
    }
}

/// The supports: the fixed DOFs, and the springs to ground (global DOF, k; k positive and
/// finite). A full joint's centre has no DOFs to support.
#[allow(clippy::type_complexity)]
fn supports(s: &Structure, v: &Validated) -> Result<(Vec<bool>, Vec<(usize, f64)>), Error> {
    let model = &s.model;
    let mut fixed = vec![false; s.n_dofs()];
    let mut ground = vec![];
    for sp in &model.supports {
        let what = format!("support at node {}", sp.node);
        if let Some(&ji) = v.full_centre.get(&sp.node) {
            return Err(FrameError::InsideFullJoint {
                what,
                node: sp.node,
                joint: model.joints[ji].id.clone(),
            }
            .into());
        }
        for &d in &sp.fixed {
            for g in support_targets(s, v, &what, sp.node, d)? {
                fixed[g] = true;
            }
        }
        for spring in &sp.springs {
            if !(spring.k.is_finite() && spring.k > 0.0) {
                return Err(FrameError::NonPositiveValue {
                    what: format!("{what}: spring on {}", spring.dof),
                    value: spring.k,
                }
                .into());
            }
            for g in support_targets(s, v, &what, sp.node, spring.dof)? {
                ground.push((g, spring.k));
            }
        }
    }
    Ok((fixed, ground))
}

/// The global DOFs a support on `dof` of `node` acts on: at a joint node a rotation
/// support acts on every branch (a support names no branch); else the label's own DOF.
fn support_targets(s: &Structure, v: &Validated, what: &str, node: u64, dof: Dof) -> Result<Vec<usize>, FrameError> {
    match v.joint_at(node) {
        Some(vj) if dof.is_rotation() => Ok(vj
            .spec
            .branches
            .iter()
            .map(|&b| {
                s.label_index[&DofLabel {
                    node,
                    branch: Some(b),
                    dof,
                }]
            })
            .collect()),
        _ => s
            .dof_of(
                what,
                &DofLabel {
                    node,
                    branch: None,
                    dof,
                },
            )
            .map(|g| vec![g]),
    }
}

/// Global DOF -> index among the free DOFs, and the free DOFs in order (the fixed ones are
/// eliminated when solving).
fn free_numbering(fixed: &[bool]) -> (Vec<Option<usize>>, Vec<usize>) {
    let mut free_index = vec![None; fixed.len()];
    let mut free = vec![];
    for g in 0..fixed.len() {
        if !fixed[g] {
            free_index[g] = Some(free.len());
            free.push(g);
        }
    }
    (free_index, free)
}

/// The load cases' names (unique, and fit for the readings CSV: [`check_case_name`]) and
/// their global load vectors (n_dofs x n_cases). A load is finite, lands on the DOFs of
/// [`Structure::load_targets`], and the loads on a DOF must sum to a finite value.
fn load_vectors(s: &Structure) -> Result<(Vec<String>, Mat<f64>), Error> {
    let model = &s.model;
    let mut case_names = vec![];
    let mut seen_cases = HashSet::new();
    let (dofs, cases) = (s.n_dofs(), model.load_cases.len());
    if dofs.saturating_mul(cases) > super::MAX_LOAD_ENTRIES {
        return Err(FrameError::TooManyLoadEntries { cases, dofs }.into());
    }
    let mut F = Mat::<f64>::zeros(dofs, cases);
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
                crate::error::finite_or_overflow(|| format!("{what}: the loads on {} summed", s.labels[g]), F[(g, c)])?;
            }
        }
    }
    Ok((case_names, F))
}

/// The measurement model: global DOF -> (gain, bias) of each sensor correction, its label
/// one DOF, its gain positive and finite, its bias finite, at most one per DOF.
fn sensor_corrections(s: &Structure) -> Result<BTreeMap<usize, (f64, f64)>, Error> {
    let mut corrections = BTreeMap::new();
    for (i, c) in s.model.sensor_corrections.iter().enumerate() {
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
        if corrections.insert(g, (c.gain, c.bias)).is_some() {
            return Err(FrameError::DuplicateId {
                kind: "sensor correction for",
                id: c.label().to_string(),
            }
            .into());
        }
    }
    Ok(corrections)
}

/// Sensor sets must resolve too, except a label inside a full joint's rigid region: a set
/// the readings do not use may keep it (the bundled examples' `joint` and `away` sets read
/// the joint's centre), and [`Structure::sensor_set`] refuses it when it is used.
fn check_sensor_sets(s: &Structure) -> Result<(), Error> {
    for (name, set) in &s.model.sensors {
        for l in set {
            match s.readout(&format!("sensor set '{name}'"), l) {
                Ok(_) | Err(FrameError::InsideFullJoint { .. } | FrameError::FixedDof { .. }) => {}
                Err(e) => return Err(e.into()),
            }
        }
    }
    Ok(())
}
