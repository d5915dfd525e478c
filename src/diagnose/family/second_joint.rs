//! A second flexible joint: an unmodelled joint at a node that is not one, with one rotational
//! spring factor per plane shared by every pair of its members (exp θ, from a stiff start of 10x
//! the members' 4EI/L), and the nested one-spring variant. First order: rotational compliances
//! at each member end there.

use super::{Change, Prepare, Reason, NO_TARGET};
use crate::diagnose::baseline::Baseline;
use crate::diagnose::candidates::{emit, end_compliance, Sink, StructCol};
use crate::diagnose::effects::{Family, Site};
use crate::diagnose::transform::{Effect, Scale, Variant};
use crate::frame::assembly::ElementData;
use crate::frame::model::{DofLabel, JointModelKind, JointSpec, Model};
use crate::io::Reading;
use crate::joint::JointModel;
use std::collections::{BTreeMap, BTreeSet};

/// The second flexible joint family.
pub(in crate::diagnose) struct SecondJoint;

impl Change for SecondJoint {
    fn prepare(&self, e: &mut Effect, p: &Prepare<'_>) -> Result<(), Reason> {
        let Site::Node(nd) = p.c.site else {
            return Err(super::NOT_PREPARABLE.into());
        };
        let attached: Vec<&ElementData> = p.s.elements.iter().filter(|e| e.nodes.contains(&nd)).collect();
        if attached.len() > 4 {
            return Err(format!(
                "{} members at the node: too many springs to refit",
                attached.len()
            ));
        }
        // Start stiff (10x the members' 4EI/L): the fit softens what the data ask for.
        // One spring per plane, shared by every pair (the paper's cube: all springs
        // equal): 3 parameters the design can usually determine, where 3·C(n,2)
        // free springs mostly cannot.
        let k0 = 10.0
            * attached
                .iter()
                .map(|el| {
                    let end = if el.nodes[0] == nd { 0 } else { 1 };
                    (3..6).map(|r| el.K[6 * end + r][6 * end + r]).sum::<f64>() / 3.0
                })
                .sum::<f64>()
            / attached.len() as f64;
        let count = JointModel::count(JointModelKind::Uncoupled, attached.len())
            .ok_or("too many members at the node for a joint")?;
        e.joint_start = vec![k0; count];
        for ax in ["x", "y", "z"] {
            e.push_param(
                format!("k{ax}"),
                Scale::Log,
                0.0,
                1e-5f64.ln(),
                1e2f64.ln(),
                k0,
                NO_TARGET,
            );
        }
        Ok(())
    }

    fn apply(&self, e: &Effect, m: &mut Model, theta: &[f64]) -> Result<(), Reason> {
        let Site::Node(nd) = e.site else {
            return Err(super::NOT_APPLICABLE.into());
        };
        let branches: Vec<u64> = m
            .elements
            .iter()
            .filter(|el| el.nodes.contains(&nd))
            .map(|el| el.id)
            .collect();
        let first = branches[0];
        // Spring i acts in plane i mod 3 (names kx12, ky12, kz12, kx23, ...).
        let parameters = (0..e.joint_start.len())
            .map(|i| e.refs[i % 3] * theta[(i % 3).min(theta.len() - 1)].exp())
            .collect();
        m.joints.push(JointSpec {
            id: format!("J@{nd}"),
            node: nd,
            branches,
            model: JointModelKind::Uncoupled,
            parameters,
            rigid: vec![],
            offsets: vec![],
            kt: vec![],
            zone: vec![],
            known: true,
        });
        // Rotations at the new joint need a branch: they were the first member's.
        let fix = |l: &mut DofLabel| {
            if l.node == nd && l.dof.is_rotation() && l.branch.is_none() {
                l.branch = Some(first);
            }
        };
        for set in m.sensors.values_mut() {
            set.iter_mut().for_each(fix);
        }
        for lc in &mut m.load_cases {
            for ld in &mut lc.loads {
                if ld.node == nd && ld.dof.is_rotation() && ld.branch.is_none() {
                    ld.branch = Some(first);
                }
            }
        }
        for c in &mut m.sensor_corrections {
            if c.node == nd && c.dof.is_rotation() && c.branch.is_none() {
                c.branch = Some(first);
            }
        }
        Ok(())
    }

    /// A new joint gives its rotations a branch: the first member's.
    fn relabel(&self, e: &Effect, readings: &mut [Reading], m: &Model) {
        let Site::Node(nd) = e.site else {
            return;
        };
        let Some(j) = m.joints.iter().find(|j| j.node == nd) else {
            return;
        };
        for r in readings.iter_mut() {
            if r.label.node == nd && r.label.dof.is_rotation() && r.label.branch.is_none() {
                r.label.branch = Some(j.branches[0]);
            }
        }
    }

    /// The springs at their stiff upper bound: the node as rigid as the baseline has it.
    fn null(&self, e: &Effect, i: usize) -> f64 {
        e.upper[i]
    }

    /// One spring factor for every plane.
    fn coarse(&self, e: &Effect) -> Option<Effect> {
        Some(one_spring(e))
    }

    fn physical(&self, e: &Effect, i: usize, v: f64) -> (f64, &'static str) {
        (v * e.refs[i], "N·m/rad")
    }
}

/// An unmodelled flexible joint at any other node joining two or more members: rotational
/// compliances at each member end there, each candidate handed to `sink` as it is read.
pub(in crate::diagnose) fn columns(b: &Baseline<'_>, sink: Sink<'_>) {
    let s = b.s;
    let joint_nodes: Vec<u64> = s.joints.iter().map(|j| j.node).collect();
    let mut at_node: BTreeMap<u64, Vec<(&ElementData, usize)>> = BTreeMap::new();
    for e in &s.elements {
        for (end, &nd) in e.nodes.iter().enumerate() {
            at_node.entry(nd).or_default().push((e, end));
        }
    }
    // A support that holds a node's rotations holds the new joint's branch rotations too in
    // the exact model change (`apply`), which then changes nothing: member-end
    // flexibility there is support flexibility, screened as such.
    let held: BTreeSet<u64> = (0..s.n_dofs())
        .filter(|&g| s.fixed[g] && s.labels[g].dof.is_rotation())
        .map(|g| s.labels[g].node)
        .collect();
    for (&nd, list) in &at_node {
        if list.len() < 2 || joint_nodes.contains(&nd) || held.contains(&nd) {
            continue;
        }
        let (mut cnames, mut cols) = (vec![], vec![]);
        for (e, end) in list {
            for (r, c) in end_compliance(e, &b.U, *end, 3..6).into_iter().enumerate() {
                cnames.push(format!("element {} r{}", e.id, ["x", "y", "z"][r]));
                cols.push(c);
            }
        }
        emit(
            b,
            sink,
            StructCol {
                family: Family::SecondFlexibleJoint,
                site: Site::Node(nd),
                location: format!("node {nd}"),
                nodes: vec![nd],
                names: cnames,
                cols,
            },
        );
    }
}

/// A second joint with one spring factor for all three planes (each plane's spring its
/// reference times the same factor) instead of one per plane.
fn one_spring(full: &Effect) -> Effect {
    let mut e = full.clone();
    e.variant = Variant::OneSpring;
    // `apply` reads θ_0 for every plane when there is one name (refs stay per plane).
    e.start = vec![full.start.iter().sum::<f64>() / full.start.len() as f64];
    e.lower = vec![full.lower[0]];
    e.upper = vec![full.upper[0]];
    e.names = vec!["k".into()];
    e.scale = vec![Scale::Log];
    e
}
