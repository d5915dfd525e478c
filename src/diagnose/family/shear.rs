//! Shear deformation: Timoshenko's Φ = 12 E I / (G A_s L²) in each bending plane (exp θ each,
//! at a reference length), written as the section's shear areas, of one member or a whole
//! section. Its first-order columns are read with the member stiffness columns in one pass
//! over the elements ([`crate::diagnose::candidates`]).

use super::{ln_clamped, own_section, Change, Prepare, Reason, NO_TARGET};
use crate::diagnose::effects::Site;
use crate::diagnose::transform::{Effect, Scale};
use crate::frame::model::{Element, Model};

/// The shear deformation family.
pub(in crate::diagnose) struct Shear;

/// Its parameters, one per bending plane.
pub(in crate::diagnose) const PARTS: [&str; 2] = ["phi_y", "phi_z"];

impl Change for Shear {
    fn prepare(&self, e: &mut Effect, p: &Prepare<'_>) -> Result<(), Reason> {
        if !matches!(p.c.site, Site::Element(_) | Site::Section(_)) {
            return Err(super::NOT_PREPARABLE.into());
        }
        let start = ln_clamped(p.max_d().max(0.02), 1e-4, 10.0);
        for nm in PARTS {
            e.push_param(nm.into(), Scale::Log, start, 1e-4f64.ln(), 10f64.ln(), 1.0, NO_TARGET);
        }
        Ok(())
    }

    fn apply(&self, e: &Effect, m: &mut Model, theta: &[f64]) -> Result<(), Reason> {
        let L = reference_length(m, &e.site)?;
        let sec = own_section(m, &e.site)?;
        // Φ = 12 E I / (G A_s L²) at the reference length: A_s = 12 E I / (G Φ L²).
        let (py, pz) = (theta[0].exp(), theta[1].exp());
        sec.Asy = Some(12.0 * sec.E * sec.Iz / (sec.G * py * L * L));
        sec.Asz = Some(12.0 * sec.E * sec.Iy / (sec.G * pz * L * L));
        Ok(())
    }

    /// Φ at its lower bound: Euler-Bernoulli members, as the baseline has them.
    fn null(&self, e: &Effect, i: usize) -> f64 {
        e.lower[i]
    }
}

/// The length Φ refers to: the element's, or the median over the section's elements.
fn reference_length(m: &Model, site: &Site) -> Result<f64, Reason> {
    let xyz = |id: u64| m.nodes.iter().find(|n| n.id == id).map(|n| n.xyz);
    let len = |e: &Element| -> Option<f64> {
        let (a, b) = (xyz(e.nodes[0])?, xyz(e.nodes[1])?);
        Some(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt())
    };
    let mut ls: Vec<f64> = match site {
        Site::Element(eid) => m.elements.iter().filter(|e| e.id == *eid).filter_map(len).collect(),
        Site::Section(id) => m
            .elements
            .iter()
            .filter(|e| e.section == *id || e.section.starts_with(&format!("{id}~e")))
            .filter_map(len)
            .collect(),
        _ => vec![],
    };
    if ls.is_empty() {
        return Err("no element for the shear reference length".into());
    }
    ls.sort_by(f64::total_cmp);
    Ok(ls[ls.len() / 2])
}
