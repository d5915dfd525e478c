//! A member stiffness error: factors on the section's EA, GJ, EI_z and EI_y (exp θ each, of one
//! member through a private copy of its section, or of a whole section), with the nested
//! modulus-only and one-plane variants ([`Effect::coarser`]). Its first-order columns are read
//! with the shear columns in one pass over the elements ([`crate::diagnose::candidates`]).

use super::{own_section, Change, Prepare, Reason, NO_TARGET};
use crate::diagnose::effects::Site;
use crate::diagnose::transform::{Effect, Scale, Variant};
use crate::frame::model::Model;

/// The member stiffness error family.
pub(in crate::diagnose) struct Member;

/// The section parts a member stiffness error scales, in parameter order.
pub(in crate::diagnose) const PARTS: [&str; 4] = ["EA", "GJ", "EIz", "EIy"];

impl Change for Member {
    fn prepare(&self, e: &mut Effect, p: &Prepare<'_>) -> Result<(), Reason> {
        if !matches!(p.c.site, Site::Element(_) | Site::Section(_)) {
            return Err(super::NOT_PREPARABLE.into());
        }
        for (i, nm) in PARTS.iter().enumerate() {
            let start = (1.0 + p.d(i).clamp(-0.6, 2.0)).ln();
            e.push_param(
                format!("f_{nm}"),
                Scale::Log,
                start,
                0.02f64.ln(),
                50f64.ln(),
                1.0,
                NO_TARGET,
            );
        }
        Ok(())
    }

    fn apply(&self, e: &Effect, m: &mut Model, theta: &[f64]) -> Result<(), Reason> {
        match e.variant {
            Variant::Modulus => {
                own_section(m, &e.site)?.E *= theta[0].exp();
            }
            Variant::OnePlane(part) => {
                let f = theta[0].exp();
                let sec = own_section(m, &e.site)?;
                if part == 2 {
                    sec.Iz *= f;
                } else {
                    sec.Iy *= f;
                }
                // As the full effect scales it: I_yz by the geometric mean of the two factors.
                sec.Iyz *= f.sqrt();
            }
            _ => {
                let f: Vec<f64> = theta.iter().map(|t| t.exp()).collect();
                let sec = own_section(m, &e.site)?;
                sec.A *= f[0];
                sec.J *= f[1];
                sec.Iz *= f[2];
                sec.Iy *= f[3];
                sec.Iyz *= (f[2] * f[3]).sqrt();
            }
        }
        Ok(())
    }

    /// One factor on the modulus.
    fn coarse(&self, e: &Effect) -> Option<Effect> {
        Some(modulus(e))
    }

    /// One factor in the dominant bending plane (by the first-order size), beside the modulus.
    fn nested(&self, e: &Effect) -> Vec<Effect> {
        if e.variant != Variant::Full {
            return vec![];
        }
        let part = if e.start[2].abs() >= e.start[3].abs() { 2 } else { 3 };
        vec![one_plane(e, part)]
    }
}

/// A member stiffness error as one factor on the member's Young's modulus (EA, EI_y, EI_z
/// together; GJ, which the model takes from G, unchanged).
fn modulus(full: &Effect) -> Effect {
    let mut e = full.clone();
    e.variant = Variant::Modulus;
    // Parts 0, 2, 3 are EA, EIz, EIy: the ones E scales.
    let bending = [full.start[0], full.start[2], full.start[3]];
    e.start = vec![bending.iter().sum::<f64>() / 3.0];
    e.lower = vec![full.lower[0]];
    e.upper = vec![full.upper[0]];
    e.names = vec!["f_E".into()];
    e.scale = vec![Scale::Log];
    e.refs = vec![1.0];
    e.targets = vec![full.targets[0]];
    e
}

/// A member stiffness error in one bending plane only: one factor on I_z (part 2) or on I_y
/// (part 3).
fn one_plane(full: &Effect, part: usize) -> Effect {
    let mut e = full.clone();
    e.variant = Variant::OnePlane(part);
    e.start = vec![full.start[part]];
    e.lower = vec![full.lower[part]];
    e.upper = vec![full.upper[part]];
    e.names = vec![if part == 2 { "f_EIz" } else { "f_EIy" }.into()];
    e.scale = vec![Scale::Log];
    e.refs = vec![1.0];
    e.targets = vec![full.targets[part]];
    e
}
