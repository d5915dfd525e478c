//! A rigid offset of one joint branch's end: e = θ L along each global axis (linear, L the
//! branch element's length), written as the joint's `offsets`. Its first-order columns (the
//! element matrix's derivative in the offset) are read in the per-joint pass of
//! [`crate::diagnose::candidates`].

use super::{element_data, Change, Prepare, Reason, NO_TARGET};
use crate::diagnose::effects::Site;
use crate::diagnose::transform::{Effect, Scale};
use crate::frame::model::Model;

/// The joint offset family.
pub(in crate::diagnose) struct JointOffset;

impl Change for JointOffset {
    fn prepare(&self, e: &mut Effect, p: &Prepare<'_>) -> Result<(), Reason> {
        let Site::JointBranch(_, b) = p.c.site else {
            return Err(super::NOT_PREPARABLE.into());
        };
        let el = element_data(p.s, b).ok_or("branch element missing")?;
        for (i, ax) in ["x", "y", "z"].iter().enumerate() {
            e.push_param(
                format!("e_{ax}"),
                Scale::Linear,
                p.d(i).clamp(-0.3, 0.3),
                -0.45,
                0.45,
                el.L,
                NO_TARGET,
            );
        }
        Ok(())
    }

    fn apply(&self, e: &Effect, m: &mut Model, theta: &[f64]) -> Result<(), Reason> {
        let Site::JointBranch(ji, b) = e.site else {
            return Err(super::NOT_APPLICABLE.into());
        };
        let j = &mut m.joints[ji];
        let pos = j.branches.iter().position(|x| *x == b).ok_or("branch gone")?;
        if j.offsets.is_empty() {
            j.offsets = vec![[0.0; 3]; j.branches.len()];
        }
        for (o, (t, r)) in j.offsets[pos].iter_mut().zip(theta.iter().zip(&e.refs)) {
            *o = t * r;
        }
        Ok(())
    }

    fn physical(&self, e: &Effect, i: usize, v: f64) -> (f64, &'static str) {
        (v * e.refs[i], "m")
    }
}
