//! The joint region as a cause (issue 24): a rigid zone of length ℓ_b = θ_b L_b along every
//! branch's axis from the joint centre (written as the joint's `offsets`) and, where the joint
//! is uncoupled without rigid pairs, the coupled model as well: the joint model of a welded
//! region. Nested variants: the zones only, and the full joint of the region (every entry of its
//! condensed matrix refitted, no θ; docs/joint-models.md).

use super::joint_coupling::to_coupled;
use super::{element_data, Change, Prepare, Reason, NO_TARGET};
use crate::diagnose::baseline::Baseline;
use crate::diagnose::candidates::{add_matrix_action, mat12_rows, Rhs, StructCol};
use crate::diagnose::effects::{Family, Site};
use crate::diagnose::transform::{Effect, Scale, Variant};
use crate::frame::assembly::{branch_arms, ElementData};
use crate::frame::model::{JointModelKind, Model};
use crate::identify::zone::{MAX_ZONE_FRACTION, ZONE_START};
use crate::io::Reading;
use std::collections::HashMap;

/// The joint region family.
pub(in crate::diagnose) struct JointRegion;

impl Change for JointRegion {
    fn prepare(&self, e: &mut Effect, p: &Prepare<'_>) -> Result<(), Reason> {
        let Site::Joint(ji) = p.c.site else {
            return Err(super::NOT_PREPARABLE.into());
        };
        let s = p.s;
        let j = &s.joints[ji];
        let spec = &s.model.joints[ji];
        if j.model.kind == JointModelKind::Full {
            return Err("the full joint models its region already".into());
        }
        if !spec.offsets.is_empty() || !spec.zone.is_empty() {
            return Err("the joint's model has its region already (offsets or zone)".into());
        }
        // One zone length per branch, ℓ_b = θ_b L_b along the member from the centre,
        // bounded as the rigid-zone estimator bounds it.
        for (i, &b) in j.branches.iter().enumerate() {
            let el = element_data(s, b).ok_or("branch element missing")?;
            let d = p.d(i);
            e.push_param(
                format!("zone_b{b}"),
                Scale::Linear,
                // A positive first-order size where there is one, else the
                // rigid-zone estimator's start ([`ZONE_START`]).
                if d > 0.02 { d.min(0.5) } else { ZONE_START },
                0.0,
                MAX_ZONE_FRACTION,
                el.L,
                NO_TARGET,
            );
        }
        if j.model.kind != JointModelKind::Uncoupled || !spec.rigid.is_empty() {
            e.variant = Variant::ZoneOnly;
        }
        Ok(())
    }

    fn apply(&self, e: &Effect, m: &mut Model, theta: &[f64]) -> Result<(), Reason> {
        let Site::Joint(ji) = e.site else {
            return Err(super::NOT_APPLICABLE.into());
        };
        if e.variant == Variant::FullJoint {
            let (id, node) = (m.joints[ji].id.clone(), m.joints[ji].node);
            // The full joint's centre has no DOFs: a force there (on the uncoupled joint's
            // one translation, which every branch end shares) acts at the first branch's
            // end, as the readings there are read ([`Change::relabel`]).
            let first = m.joints[ji].branches.first().copied();
            for load in m.load_cases.iter_mut().flat_map(|c| c.loads.iter_mut()) {
                if load.node == node && load.branch.is_none() && !load.dof.is_rotation() {
                    load.branch = first;
                }
            }
            *m = crate::frame::region::with_full_joints(m, Some(&id)).map_err(|e| e.to_string())?;
            return Ok(());
        }
        let axes = branch_axes(m, ji).map_err(|e| e.to_string())?;
        let j = &mut m.joints[ji];
        j.offsets = axes
            .iter()
            .zip(theta.iter().zip(&e.refs))
            .map(|(u, (t, r))| u.map(|x| x * t * r))
            .collect();
        if e.variant == Variant::Full {
            to_coupled(j)?;
        }
        Ok(())
    }

    /// The joint region as a full joint, whose centre has no DOFs, reads a translation at the
    /// centre (the uncoupled joint's one translation, which every branch end shares) at its
    /// first branch's end, u_far + a × θ_far ([`crate::frame::Readout`]).
    fn relabel(&self, e: &Effect, readings: &mut [Reading], m: &Model) {
        let (Site::Joint(ji), Variant::FullJoint) = (&e.site, e.variant) else {
            return;
        };
        let Some(j) = m.joints.get(*ji) else {
            return;
        };
        for r in readings.iter_mut() {
            if r.label.node == j.node && !r.label.dof.is_rotation() && r.label.branch.is_none() {
                r.label.branch = j.branches.first().copied();
            }
        }
    }

    /// The zones only, the springs keeping the joint's own (uncoupled) model.
    fn coarse(&self, e: &Effect) -> Option<Effect> {
        Some(Effect {
            variant: Variant::ZoneOnly,
            ..e.clone()
        })
    }

    /// The full joint of the region (no θ: its matrix is the joint's parameters), beside the
    /// zones, unless `e` is that already.
    fn nested(&self, e: &Effect) -> Vec<Effect> {
        if e.variant == Variant::FullJoint {
            return vec![];
        }
        vec![Effect {
            variant: Variant::FullJoint,
            names: vec![],
            scale: vec![],
            start: vec![],
            lower: vec![],
            upper: vec![],
            refs: vec![],
            targets: vec![],
            ..e.clone()
        }]
    }

    fn physical(&self, e: &Effect, i: usize, v: f64) -> (f64, &'static str) {
        (v * e.refs[i], "m")
    }
}

/// The unit axis of each branch member of joint `ji`, pointing away from the joint centre
/// (a zone of length ℓ is the offset ℓ u: docs/joint-models.md): the branch arms, normalized.
fn branch_axes(m: &Model, ji: usize) -> Result<Vec<[f64; 3]>, crate::frame::FrameError> {
    let xyz: HashMap<u64, [f64; 3]> = m.nodes.iter().map(|n| (n.id, n.xyz)).collect();
    Ok(branch_arms(&m.joints[ji], &m.elements, &xyz)?
        .into_iter()
        .map(|a| {
            let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            a.map(|c| c / l)
        })
        .collect())
}

/// The region's first-order column at joint `ji`: a rigid zone of length ℓ_b = d_b L_b along
/// every branch's axis from the joint centre (the offset derivative in the direction of the
/// member, per branch length) and, where the joint is uncoupled without rigid pairs, the
/// coupled model's terms as well (`coupling`: [`super::joint_coupling::columns`]), first order
/// at d = 0. None for a joint whose model already has its region (offsets or zones given).
pub(in crate::diagnose) fn column(
    b: &Baseline<'_>,
    ji: usize,
    elem_by_id: &HashMap<u64, &ElementData>,
    coupling: (&[String], &[Rhs]),
) -> Option<StructCol> {
    let s = b.s;
    let j = &s.joints[ji];
    let spec = &s.model.joints[ji];
    if !spec.offsets.is_empty() || !spec.zone.is_empty() {
        return None;
    }
    let (mut names, mut cols) = (vec![], vec![]);
    for &bid in &j.branches {
        let e = elem_by_id[&bid];
        let end = if e.nodes[0] == j.node { 0 } else { 1 };
        // The member's unit axis pointing away from the joint: λ's first row runs end 0 -> 1.
        let sign = if end == 0 { 1.0 } else { -1.0 };
        let dir = [sign * e.lam[0][0], sign * e.lam[0][1], sign * e.lam[0][2]];
        let d = s
            .offset_derivative(e, end, dir, 1e-6 * e.L)
            .expect("the assembled element has valid axes, and a step of 1e-6 L keeps them");
        let mut rhs = vec![];
        add_matrix_action(&mut rhs, &e.dofs, &mat12_rows(&d), &b.U, e.L);
        names.push(format!("zone_b{bid}"));
        cols.push(rhs);
    }
    if j.model.kind == JointModelKind::Uncoupled && spec.rigid.is_empty() {
        names.extend(coupling.0.iter().cloned());
        cols.extend(coupling.1.iter().cloned());
    }
    Some(StructCol {
        family: Family::JointRegion,
        site: Site::Joint(ji),
        location: format!("joint {}", j.id),
        nodes: vec![j.node],
        names,
        cols,
    })
}
