//! Flexible joints made from the mesh (beyond the paper, which places one joint by hand): a
//! copy of a model with an uncoupled joint (paper Eq. 3, three springs per branch pair) at
//! every node that joins three or more members, or at the nodes given. On a car body every
//! such node is a welded joint whose stiffness the nominal design only guesses; identified
//! together with a prior on each spring (identify's `Prior`, docs/estimator.md), the test says
//! what it can about each.

use crate::frame::model::{JointModelKind, JointSpec, Model};
use crate::frame::{FrameError, Structure};
use crate::joint::{JointError, JointModel};
use crate::Error;
use std::collections::{BTreeMap, BTreeSet};

/// Which nodes [`with_joints`] makes flexible joints.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Selection {
    /// Every node joining three or more members that can carry a joint: not supported, not
    /// already a joint, and with no rotation load or rotation sensor (a rotation at a joint
    /// node belongs to one branch, which the model does not say).
    All,
    /// These nodes (each joining at least two members); a node that cannot carry a joint is
    /// a named error saying why.
    Nodes(Vec<u64>),
}

/// The copy of `model` with an uncoupled joint at each selected node: branches in element-id
/// order, every spring at `stiffness` (N·m/rad), or, when None, at the median of the springs
/// of the model's identified uncoupled joints. Joint ids are `J<node>` (suffixed where the
/// model already uses that id). The copy is built before it is returned, so every error of
/// the model's own checks comes out here.
///
/// # Errors
///
/// - [`JointError::NoNominalStiffness`] when `stiffness` is None and the model has no
///   identified uncoupled joint to take the median of.
/// - [`FrameError::NonPositiveValue`] when the stiffness is not finite and positive.
/// - [`FrameError::UnknownId`] for a listed node that is not in the model, and
///   [`JointError::NotJointable`] for one listed twice or that cannot carry a joint.
/// - [`JointError::NoJointableNode`] when no node is selected.
/// - [`JointError::TooFewBranches`] for a selected node with fewer than two members (which
///   the checks above already refuse).
/// - The errors of [`Structure::build`] on the copy.
pub fn with_joints(model: &Model, selection: &Selection, stiffness: Option<f64>) -> Result<Model, Error> {
    let k0 = match stiffness {
        Some(k) => k,
        None => median_spring(model).ok_or(JointError::NoNominalStiffness)?,
    };
    if !(k0.is_finite() && k0 > 0.0) {
        return Err(FrameError::NonPositiveValue {
            what: "with_joints stiffness".into(),
            value: k0,
        }
        .into());
    }
    let members = members_by_node(model);
    let nodes: Vec<u64> = match selection {
        Selection::All => members
            .iter()
            .filter(|(n, els)| els.len() >= 3 && why_not(model, **n).is_none())
            .map(|(n, _)| *n)
            .collect(),
        Selection::Nodes(list) => {
            let known: BTreeSet<u64> = model.nodes.iter().map(|n| n.id).collect();
            let mut seen = BTreeSet::new();
            for &n in list {
                if !known.contains(&n) {
                    return Err(FrameError::UnknownId {
                        owner: "with_joints".into(),
                        kind: "node",
                        id: n.to_string(),
                    }
                    .into());
                }
                if !seen.insert(n) {
                    return Err(JointError::NotJointable {
                        node: n,
                        reason: "is listed twice".into(),
                    }
                    .into());
                }
                if let Some(reason) = why_not(model, n) {
                    return Err(JointError::NotJointable { node: n, reason }.into());
                }
            }
            list.clone()
        }
    };
    if nodes.is_empty() {
        return Err(JointError::NoJointableNode.into());
    }
    let mut out = model.clone();
    let mut ids: BTreeSet<String> = model.joints.iter().map(|j| j.id.clone()).collect();
    for n in nodes {
        let branches = members.get(&n).cloned().unwrap_or_default();
        let count = JointModel::count(JointModelKind::Uncoupled, branches.len()).ok_or(JointError::TooFewBranches {
            joint: format!("J{n}"),
            count: branches.len(),
        })?;
        let id = fresh_id(&mut ids, n);
        out.joints.push(JointSpec {
            id,
            node: n,
            branches,
            model: JointModelKind::Uncoupled,
            parameters: vec![k0; count],
            rigid: vec![],
            offsets: vec![],
            kt: vec![],
            zone: vec![],
            known: false,
        });
    }
    Structure::build(&out)?;
    Ok(out)
}

/// Element ids attached to each node, sorted.
fn members_by_node(model: &Model) -> BTreeMap<u64, Vec<u64>> {
    let mut m: BTreeMap<u64, Vec<u64>> = BTreeMap::new();
    for e in &model.elements {
        for n in e.nodes {
            m.entry(n).or_default().push(e.id);
        }
    }
    for els in m.values_mut() {
        els.sort_unstable();
        els.dedup();
    }
    m
}

/// Why node `n` cannot carry a new joint, or None.
fn why_not(model: &Model, n: u64) -> Option<String> {
    if let Some(j) = model.joints.iter().find(|j| j.node == n) {
        return Some(format!("already carries joint '{}'", j.id));
    }
    if model.supports.iter().any(|s| s.node == n) {
        return Some("is supported (a joint's branch rotations at a support are not defined by the model)".into());
    }
    let members = model.elements.iter().filter(|e| e.nodes.contains(&n)).count();
    if members < 2 {
        return Some(format!("joins {members} member(s); a joint needs at least two"));
    }
    for case in &model.load_cases {
        if case.loads.iter().any(|l| l.node == n && l.dof.is_rotation()) {
            return Some(format!(
                "carries a moment in load case '{}' (at a joint a moment acts on one branch, which the model does not say)",
                case.name
            ));
        }
    }
    for (set, labels) in &model.sensors {
        if labels.iter().any(|l| l.node == n && l.dof.is_rotation()) {
            return Some(format!(
                "has a rotation sensor in set '{set}' (at a joint a rotation belongs to one branch, which the model does not say)"
            ));
        }
    }
    None
}

/// The median spring of the model's identified (not `known`) uncoupled joints.
fn median_spring(model: &Model) -> Option<f64> {
    let mut k: Vec<f64> = model
        .joints
        .iter()
        .filter(|j| j.model == JointModelKind::Uncoupled && !j.known)
        .flat_map(|j| j.parameters.iter().copied())
        .filter(|v| v.is_finite())
        .collect();
    if k.is_empty() {
        return None;
    }
    k.sort_by(f64::total_cmp);
    let m = k.len();
    Some(if m % 2 == 1 {
        k[m / 2]
    } else {
        0.5 * (k[m / 2 - 1] + k[m / 2])
    })
}

/// `J<node>`, or `J<node>_2`, `_3`, … where taken.
fn fresh_id(ids: &mut BTreeSet<String>, n: u64) -> String {
    let mut id = format!("J{n}");
    let mut i = 2;
    while ids.contains(&id) {
        id = format!("J{n}_{i}");
        i += 1;
    }
    ids.insert(id.clone());
    id
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car() -> Model {
        crate::examples::by_name("car").expect("bundled")
    }

    #[test]
    fn all_makes_a_joint_at_every_eligible_node_of_three_or_more_members() {
        let m = car();
        let out = with_joints(&m, &Selection::All, None).expect("car");
        let members = members_by_node(&m);
        let expected = members
            .iter()
            .filter(|(n, e)| e.len() >= 3 && why_not(&m, **n).is_none())
            .count();
        assert!(expected > 10, "the car has many welded nodes ({expected})");
        assert_eq!(out.joints.len(), m.joints.len() + expected);
        for j in &out.joints[m.joints.len()..] {
            let nb = j.branches.len();
            assert_eq!(j.parameters.len(), 3 * nb * (nb - 1) / 2);
            assert!(j.parameters.iter().all(|&k| k == 1.15e5), "the car's median spring");
        }
    }

    #[test]
    fn explicit_nodes_that_cannot_carry_a_joint_are_named() {
        let m = car();
        let j1 = m.joints[0].node;
        let e = with_joints(&m, &Selection::Nodes(vec![j1]), None).unwrap_err();
        assert!(e.to_string().contains("already carries joint 'J1'"), "{e}");
        let sup = m.supports[0].node;
        let e = with_joints(&m, &Selection::Nodes(vec![sup]), None).unwrap_err();
        assert!(e.to_string().contains("is supported"), "{e}");
        let e = with_joints(&m, &Selection::Nodes(vec![999_999]), None).unwrap_err();
        assert!(e.to_string().contains("unknown node id 999999"), "{e}");
        let e = with_joints(&m, &Selection::All, Some(-1.0)).unwrap_err();
        assert!(e.to_string().contains("must be positive"), "{e}");
    }

    #[test]
    fn without_a_joint_to_take_the_nominal_from_the_stiffness_is_required() {
        // The car with its joint's springs known: no identified joint to take a nominal from.
        let mut m = car();
        m.joints[0].known = true;
        let e = with_joints(&m, &Selection::All, None).unwrap_err();
        assert!(matches!(e, Error::Joint(JointError::NoNominalStiffness)), "{e}");
        let out = with_joints(&m, &Selection::All, Some(2e5)).expect("stiffness given");
        assert!(out.joints[1..].iter().all(|j| j.parameters.iter().all(|&k| k == 2e5)));
    }
}
