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

    /// A compliance at its lower bound: the branch end rigid.
    fn null(&self, e: &Effect, i: usize) -> f64 {
        e.lower[i]
    }

    /// One compliance factor per branch, the three axes tied.
    fn coarse(&self, e: &Effect) -> Option<Effect> {
        Some(per_branch(e))
    }

    fn physical(&self, _e: &Effect, _i: usize, v: f64) -> (f64, &'static str) {
        (v, "K_ref/k")
    }
}

/// The translational flexibility with one factor per branch (each axis scaled by the member's
/// own stiffness there) instead of one per axis.
fn per_branch(full: &Effect) -> Effect {
    let mut e = full.clone();
    e.variant = Variant::PerBranch;
    let nb = full.names.len() / 3;
    let pick = |v: &[f64], f: fn(f64, f64) -> f64| -> Vec<f64> {
        (0..nb).map(|b| f(f(v[3 * b], v[3 * b + 1]), v[3 * b + 2])).collect()
    };
    e.start = pick(&full.start, f64::max);
    e.lower = pick(&full.lower, f64::min);
    e.upper = pick(&full.upper, f64::max);
    e.names = (0..nb)
        .map(|b| full.names[3 * b].trim_end_matches("_x").to_string())
        .collect();
    e.scale = vec![Scale::Log; nb];
    e
}
