//! Translational flexibility of a joint's branch ends: a compliance c per branch and global
//! axis (a spring K_ref / c in the joint's `kt`, K_ref the member's own axial or shear stiffness
//! at that end), with the nested one-factor-per-branch variant. Its first-order columns are read
//! with the offsets' in the per-joint pass of [`crate::diagnose::candidates`].

use super::{element_data, ln_clamped, Change, Prepare, Reason};
use crate::diagnose::effects::Site;
use crate::diagnose::transform::{Effect, Scale, Variant};
use crate::frame::model::{Dof, DofLabel, Model};

/// The joint translational flexibility family.
pub(in crate::diagnose) struct JointTranslation;

impl Change for JointTranslation {
    fn prepare(&self, e: &mut Effect, p: &Prepare<'_>) -> Result<(), Reason> {
        let Site::Joint(ji) = p.c.site else {
            return Err(super::NOT_PREPARABLE.into());
        };
        let s = p.s;
        let j = &s.joints[ji];
        let mut i = 0;
        for &b in &j.branches {
            let el = element_data(s, b).ok_or("branch element missing")?;
            let end = if el.nodes[0] == j.node { 0 } else { 1 };
            for (t, ax) in ["x", "y", "z"].iter().enumerate() {
                let kref = el.K[6 * end + t][6 * end + t];
                let start = ln_clamped(p.d(i).max(0.02), 1e-6, 1e3);
                let l = DofLabel {
                    node: j.node,
                    branch: Some(b),
                    dof: Dof::ALL[t],
                };
                e.push_param(
                    format!("c_b{b}_{ax}"),
                    Scale::Log,
                    start,
                    1e-6f64.ln(),
                    1e3f64.ln(),
                    kref,
                    l,
                );
                i += 1;
            }
        }
        Ok(())
    }

    fn apply(&self, e: &Effect, m: &mut Model, theta: &[f64]) -> Result<(), Reason> {
        let Site::Joint(ji) = e.site else {
            return Err(super::NOT_APPLICABLE.into());
        };
        let j = &mut m.joints[ji];
        j.kt = vec![[0.0; 3]; j.branches.len()];
        for (i, r) in e.refs.iter().enumerate() {
            let t = if e.variant == Variant::PerBranch {
                theta[i / 3]
            } else {
                theta[i]
            };
            j.kt[i / 3][i % 3] = r / t.exp();
        }
        Ok(())
    }
}
