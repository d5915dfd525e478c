//! Support flexibility: a compliance c at each fixed DOF of a supported node (a spring K_gg / c
//! in its place, K_gg the elements' diagonal stiffness there), per node, or one common factor
//! for every support together (a test-rig compliance). First order, it moves the structure by
//! −c R_g / K_gg at every fixed DOF g (R_g the reaction).

use super::{k_diag, ln_clamped, Change, Prepare, Reason};
use crate::diagnose::baseline::Baseline;
use crate::diagnose::candidates::{names, Rhs, StructCol};
use crate::diagnose::effects::{Family, Site};
use crate::diagnose::transform::{Effect, Scale, Variant};
use crate::frame::assembly::ElementData;
use crate::frame::model::{GroundSpring, Model};
use std::collections::{BTreeMap, HashMap};

/// The support flexibility family.
pub(in crate::diagnose) struct Support;

impl Change for Support {
    fn prepare(&self, e: &mut Effect, p: &Prepare<'_>) -> Result<(), Reason> {
        let (c, s) = (p.c, p.s);
        if !matches!(c.site, Site::Support(_) | Site::AllSupports) {
            return Err(super::NOT_PREPARABLE.into());
        }
        let at = |g: usize| match &c.site {
            Site::Support(nd) => s.labels[g].node == *nd,
            _ => true,
        };
        // One target per (node, DOF): a fixed rotation at a joint holds every branch.
        let mut seen = std::collections::HashSet::new();
        let gs: Vec<usize> = (0..s.n_dofs())
            .filter(|&g| s.fixed[g] && at(g) && k_diag(s, g) > 0.0)
            .filter(|&g| seen.insert((s.labels[g].node, s.labels[g].dof)))
            .collect();
        if gs.is_empty() {
            return Err("no fixed DOF with stiffness at this support".into());
        }
        if matches!(c.site, Site::AllSupports) {
            // One common factor: every fixed DOF gets compliance c / K_gg.
            let start = ln_clamped(p.max_d().max(0.05), 1e-6, 1e3);
            e.push_shared_param(
                "c_all",
                Scale::Log,
                start,
                (1e-6f64.ln(), 1e3f64.ln()),
                gs.iter().map(|&g| (s.labels[g], k_diag(s, g))),
            );
        } else {
            for (i, &g) in gs.iter().enumerate() {
                let l = s.labels[g];
                let start = ln_clamped(p.d(i).max(0.05), 1e-6, 1e3);
                e.push_param(
                    format!("c_{}", l.dof),
                    Scale::Log,
                    start,
                    1e-6f64.ln(),
                    1e3f64.ln(),
                    k_diag(s, g),
                    l,
                );
            }
        }
        Ok(())
    }

    fn apply(&self, e: &Effect, m: &mut Model, theta: &[f64]) -> Result<(), Reason> {
        for (i, (l, r)) in e.targets.iter().zip(&e.refs).enumerate() {
            let c = if e.names.len() == 1 {
                theta[0].exp()
            } else {
                theta[i].exp()
            };
            let sp = m.supports.iter_mut().find(|x| x.node == l.node).ok_or("support gone")?;
            sp.fixed.retain(|d| *d != l.dof);
            sp.springs.push(GroundSpring { dof: l.dof, k: r / c });
        }
        Ok(())
    }

    /// A compliance at its lower bound: the support rigid.
    fn null(&self, e: &Effect, i: usize) -> f64 {
        e.lower[i]
    }

    /// One factor for all of a support node's fixed DOFs (where it has more than one).
    fn coarse(&self, e: &Effect) -> Option<Effect> {
        (matches!(e.site, Site::Support(_)) && e.names.len() > 1).then(|| one_factor(e))
    }

    fn physical(&self, _e: &Effect, _i: usize, v: f64) -> (f64, &'static str) {
        (v, "K_ref/k")
    }
}

/// Supports: a compliance c at each fixed DOF g (c / K_gg, moving it by −c R_g), per node,
/// and one common factor for every support together (a test-rig compliance).
pub(in crate::diagnose) fn columns(b: &Baseline<'_>) -> Vec<StructCol> {
    let s = b.s;
    let mut fixed_by_node: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
    for g in 0..s.n_dofs() {
        if s.fixed[g] {
            fixed_by_node.entry(s.labels[g].node).or_default().push(g);
        }
    }
    // Elements by DOF, for the fixed DOFs only (each fixed DOF looks at its own elements).
    let mut elems_at: HashMap<usize, Vec<(&ElementData, usize)>> = HashMap::new();
    for e in &s.elements {
        for (a, &g) in e.dofs.iter().enumerate() {
            if s.fixed[g] {
                elems_at.entry(g).or_default().push((e, a));
            }
        }
    }
    let mut all_supports: Vec<Rhs> = vec![vec![]];
    let mut supported = vec![];
    let mut out = vec![];
    for (nd, gs) in &fixed_by_node {
        let (mut cnames, mut cols) = (vec![], vec![]);
        for &g in gs {
            let mut kgg = 0.0;
            let mut col: Vec<(usize, f64)> = vec![];
            for &(e, a) in elems_at.get(&g).map(|v| v.as_slice()).unwrap_or(&[]) {
                kgg += e.K[a][a];
                col.extend((0..12).map(|m| (e.dofs[m], e.K[m][a])));
            }
            if kgg <= 0.0 {
                continue;
            }
            let mut rhs = vec![];
            for c in 0..b.U.ncols() {
                let R = b.reactions[(g, c)];
                rhs.extend(col.iter().map(|&(gm, v)| (gm, c, v * R / kgg)));
            }
            cnames.push(s.labels[g].dof.name().to_string());
            all_supports[0].extend(rhs.iter().copied());
            cols.push(rhs);
        }
        if !cols.is_empty() {
            supported.push(*nd);
            out.push(StructCol {
                family: Family::SupportFlexibility,
                site: Site::Support(*nd),
                location: format!("support node {nd}"),
                nodes: vec![*nd],
                names: cnames,
                cols,
            });
        }
    }
    if supported.len() > 1 {
        out.push(StructCol {
            family: Family::SupportFlexibility,
            site: Site::AllSupports,
            location: "all supports".into(),
            nodes: supported,
            names: names(&["scale"]),
            cols: all_supports,
        });
    }
    out
}

/// A support's flexibility as one compliance factor for all its fixed DOFs.
fn one_factor(full: &Effect) -> Effect {
    let mut e = full.clone();
    e.variant = Variant::OneFactor;
    // `apply` reads θ_0 for every target when there is one name (targets and refs stay).
    e.start = vec![full.start.iter().sum::<f64>() / full.start.len() as f64];
    e.lower = vec![full.lower.iter().copied().fold(f64::INFINITY, f64::min)];
    e.upper = vec![full.upper.iter().copied().fold(f64::NEG_INFINITY, f64::max)];
    e.names = vec!["c_support".into()];
    e.scale = vec![Scale::Log];
    e
}
