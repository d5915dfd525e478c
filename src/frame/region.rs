//! A joint's region as a full joint ([`crate::joint::full`]): the stiffness of a joint's
//! branch elements and its joint model (springs, zone, offsets, kt as the model has them),
//! condensed onto the six DOFs of each branch's far node, K_region = K_ff − K_fi K_ii⁻¹ K_if
//! (the static condensation of paper section III applied to the region alone), then
//! expressed as the 6(n−1) x 6(n−1) K_f of a full joint. This is the full joint that
//! reproduces the beam model exactly: the natural start for identifying one.
#![allow(non_snake_case)]

use super::model::{Dof, DofLabel, JointModelKind, Model};
use super::{FrameError, Structure};
use crate::joint::{coupled, full};
use crate::linalg::dense_llt_checked;
use crate::Error;
use faer::linalg::solvers::Solve;
use faer::Mat;
use std::collections::HashMap;

/// K_region of joint `ji` of `s` at its nominal parameters, on the 6n far-node DOFs
/// [u_1 θ_1 ... u_n θ_n], and the arms from the joint centre to the far nodes. A joint that is
/// already full is refused (`JointError::FullUnsupported`).
///
/// # Errors
///
/// `JointError::FullUnsupported` for a full joint; a far node that is not a free DOF of `s`
/// ([`Structure::dof_of`]'s errors); a region that is a mechanism once its far nodes are
/// held ([`Structure::mechanism`]'s error naming the DOF).
///
/// # Panics
///
/// If `ji` is not the index of a joint of `s`.
pub fn region_stiffness(s: &Structure, ji: usize) -> Result<(Mat<f64>, Vec<[f64; 3]>), Error> {
    let j = &s.joints[ji];
    if j.model.kind == JointModelKind::Full {
        // Its branch elements are not assembled: the region is its K_f already.
        return Err(crate::joint::JointError::FullUnsupported {
            joint: j.id.clone(),
            operation: "the region condensation",
        }
        .into());
    }
    let (arms, far) = (j.arms.clone(), &j.far);
    let branch_elements: Vec<_> = j
        .branches
        .iter()
        .map(|&b| s.elements.iter().find(|e| e.id == b).expect("a branch is assembled"))
        .collect();
    // Region DOFs: the far nodes' first, then every other DOF the region's pieces touch.
    let mut index: HashMap<usize, usize> = HashMap::new();
    let mut order = vec![];
    let mut add = |g: usize, index: &mut HashMap<usize, usize>| {
        index.entry(g).or_insert_with(|| {
            order.push(g);
            order.len() - 1
        });
    };
    for &f in far {
        for d in Dof::ALL {
            let l = DofLabel {
                node: f,
                branch: None,
                dof: d,
            };
            add(s.dof_of("joint region", &l)?, &mut index);
        }
    }
    let n_far = index.len();
    let mut triplets = vec![];
    for e in &branch_elements {
        for a in 0..12 {
            for b in 0..12 {
                triplets.push((e.dofs[a], e.dofs[b], e.K[a][b]));
            }
        }
    }
    let KJ = j.model.stiffness(&j.nominal);
    for a in 0..j.dofs.len() {
        for b in 0..j.dofs.len() {
            triplets.push((j.dofs[a], j.dofs[b], KJ[(a, b)]));
        }
    }
    let own: Vec<usize> = j
        .translations
        .iter()
        .chain(j.branch_translations.iter().flatten())
        .copied()
        .collect();
    for &(a, b, k) in s.links.iter().filter(|(a, b, _)| own.contains(a) && own.contains(b)) {
        triplets.extend([(a, a, k), (b, b, k), (a, b, -k), (b, a, -k)]);
    }
    for &(a, b, _) in &triplets {
        add(a, &mut index);
        add(b, &mut index);
    }
    let q = index.len();
    let mut K = Mat::<f64>::zeros(q, q);
    for (a, b, v) in triplets {
        K[(index[&a], index[&b])] += v;
    }
    let ni = q - n_far;
    let K_ff = K.as_ref().submatrix(0, 0, n_far, n_far).to_owned();
    if ni == 0 {
        return Ok((K_ff, arms));
    }
    let K_if = K.as_ref().submatrix(n_far, 0, ni, n_far).to_owned();
    let K_ii = K.as_ref().submatrix(n_far, n_far, ni, ni).to_owned();
    let llt = dense_llt_checked(K_ii.as_ref()).map_err(|e| Error::from(s.mechanism(order[n_far + e.index])))?;
    let X = llt.solve(K_if.as_ref());
    let Kr = &K_ff - K_if.transpose() * &X;
    Ok((Kr, arms))
}

/// The parameters (upper triangle of K_f) of the full joint equivalent to joint `ji`'s
/// region in `s` (see the module doc).
///
/// # Errors
///
/// Those of [`region_stiffness`].
///
/// # Panics
///
/// If `ji` is not the index of a joint of `s`.
pub fn full_parameters(s: &Structure, ji: usize) -> Result<Vec<f64>, Error> {
    let (K_region, arms) = region_stiffness(s, ji)?;
    let Kf = full::from_region(K_region.as_ref(), &arms);
    Ok(coupled::parameters(Kf.as_ref()))
}

/// A copy of `model` with every joint that is not already full replaced by the full joint
/// of its region (springs, zone, offsets and kt folded into K_f), or only the joint `only`.
/// Refused with a named error where the region is not free of supports, or where a full
/// joint is not possible (a branch ending at another joint, a load or sensor at the centre:
/// the converted model's build says which).
///
/// # Errors
///
/// Those of [`Structure::build`] on `model` and on the converted model,
/// [`FrameError::UnknownId`] for an `only` that names no joint,
/// [`FrameError::InsideFullJoint`] for a support at a converted joint's node, and those of
/// [`region_stiffness`].
pub fn with_full_joints(model: &Model, only: Option<&str>) -> Result<Model, Error> {
    let s = Structure::build(model)?;
    if let Some(id) = only.filter(|id| s.joint_index(id).is_none()) {
        return Err(FrameError::UnknownId {
            owner: "full-joint conversion".into(),
            kind: "joint",
            id: id.into(),
        }
        .into());
    }
    let mut out = model.clone();
    for (ji, j) in model.joints.iter().enumerate() {
        if j.model == JointModelKind::Full || only.is_some_and(|id| id != j.id) {
            continue;
        }
        if model.supports.iter().any(|sp| sp.node == j.node) {
            return Err(FrameError::InsideFullJoint {
                what: format!("support at node {}", j.node),
                node: j.node,
                joint: j.id.clone(),
            }
            .into());
        }
        let k = full_parameters(&s, ji)?;
        let jo = &mut out.joints[ji];
        jo.model = JointModelKind::Full;
        jo.parameters = k;
        jo.rigid.clear();
        jo.offsets.clear();
        jo.kt.clear();
        jo.zone.clear();
    }
    Structure::build(&out)?;
    Ok(out)
}

/// A copy of `model` in which the joint region of every joint (or only the joint `only`)
/// ends at `lengths` from the joint node along each branch (issue 24): one length for every
/// branch, or one per branch in the joint's branch order. On each branch element a node is
/// inserted at that distance (the region's interface) and the element split there: the part
/// from the joint node keeps the element's id (so the joint's branches, readings and loads
/// that name it stay valid) and becomes the region's, the rest is a new element of the same
/// section and orientation. A model whose branch elements are whole members can then use the
/// full joint or a rigid zone without editing its mesh. Lengths must be positive and
/// shorter than their branch element (a named error says which is not). A member between two
/// joints is split at both ends: it keeps its id at the first joint, and the second joint's
/// branch, with the loads, sensors and corrections naming that branch end, becomes the new
/// piece at its node.
///
/// # Errors
///
/// Those of [`Structure::build`] on `model` and on the result, [`FrameError::UnknownId`] for
/// an `only` that names no joint, [`FrameError::RegionLengthCount`] for neither one length
/// nor one per branch, and a [`FrameError`] naming a length that is not positive and finite
/// or not shorter than its branch element.
pub fn with_region_length(model: &Model, only: Option<&str>, lengths: &[f64]) -> Result<Model, Error> {
    Structure::build(model)?;
    if let Some(id) = only.filter(|id| !model.joints.iter().any(|j| j.id == *id)) {
        return Err(FrameError::UnknownId {
            owner: "region length".into(),
            kind: "joint",
            id: id.into(),
        }
        .into());
    }
    let mut out = model.clone();
    let mut next_node = model.nodes.iter().map(|n| n.id).max().unwrap_or(0) + 1;
    let mut next_element = model.elements.iter().map(|e| e.id).max().unwrap_or(0) + 1;
    // Element id -> the id of its outer piece, once split at one end: a member between two
    // joints is split at both, and the second joint's branch becomes the piece at its node.
    let mut outer_of: HashMap<u64, u64> = HashMap::new();
    for (ji, j) in model.joints.iter().enumerate() {
        if only.is_some_and(|id| id != j.id) {
            continue;
        }
        if lengths.len() != 1 && lengths.len() != j.branches.len() {
            return Err(FrameError::RegionLengthCount {
                joint: j.id.clone(),
                given: lengths.len(),
                branches: j.branches.len(),
            }
            .into());
        }
        let x0 = node_xyz(&out, j.node)?;
        for (bi, &b) in j.branches.iter().enumerate() {
            let l = if lengths.len() == 1 { lengths[0] } else { lengths[bi] };
            // A branch shared with a joint split before: its piece at this joint's node.
            let b = match outer_of.get(&b) {
                Some(&piece) => {
                    rename_branch(&mut out, ji, b, piece);
                    piece
                }
                None => b,
            };
            let Some(ei) = out.elements.iter().position(|e| e.id == b) else {
                return Err(unknown("element", b).into());
            };
            let el = out.elements[ei].clone();
            let far = el.far_end(j.node);
            let xf = node_xyz(&out, far)?;
            let a = [xf[0] - x0[0], xf[1] - x0[1], xf[2] - x0[2]];
            let member = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            // A region reaching (nearly) the far node would leave a zero-length element.
            if !(l.is_finite() && l > 0.0 && l < (1.0 - 1e-9) * member) {
                return Err(FrameError::RegionLength {
                    joint: j.id.clone(),
                    branch: b,
                    length: l,
                    member,
                }
                .into());
            }
            let t = l / member;
            let node = next_node;
            next_node += 1;
            out.nodes.push(super::model::Node {
                id: node,
                xyz: [x0[0] + t * a[0], x0[1] + t * a[1], x0[2] + t * a[2]],
            });
            // Keep each piece's local x running as the member's did.
            let (inner, outer) = if el.nodes[0] == j.node {
                ([j.node, node], [node, far])
            } else {
                ([node, j.node], [far, node])
            };
            out.elements[ei].nodes = inner;
            out.elements.push(super::model::Element {
                id: next_element,
                nodes: outer,
                ..el
            });
            outer_of.insert(b, next_element);
            next_element += 1;
        }
    }
    Structure::build(&out)?;
    Ok(out)
}

/// Joint `ji`'s branch `from` renamed `to` in `m`: in the joint's branch list and wherever a
/// load, a sensor or a sensor correction names that branch end at the joint's node.
fn rename_branch(m: &mut Model, ji: usize, from: u64, to: u64) {
    let node = m.joints[ji].node;
    for b in m.joints[ji].branches.iter_mut().filter(|b| **b == from) {
        *b = to;
    }
    let at = |n: u64, b: &mut Option<u64>| {
        if n == node && *b == Some(from) {
            *b = Some(to);
        }
    };
    for l in m.load_cases.iter_mut().flat_map(|c| c.loads.iter_mut()) {
        at(l.node, &mut l.branch);
    }
    for l in m.sensors.values_mut().flatten() {
        at(l.node, &mut l.branch);
    }
    for c in &mut m.sensor_corrections {
        at(c.node, &mut c.branch);
    }
}

fn node_xyz(m: &Model, id: u64) -> Result<[f64; 3], FrameError> {
    m.nodes
        .iter()
        .find(|n| n.id == id)
        .map(|n| n.xyz)
        .ok_or_else(|| unknown("node", id))
}

fn unknown(kind: &'static str, id: u64) -> FrameError {
    FrameError::UnknownId {
        owner: "region length".into(),
        kind,
        id: id.to_string(),
    }
}
