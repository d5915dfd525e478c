//! The non-spring parameters of the rigid-zone joint model (docs/joint-models.md): per branch a
//! zone length ℓ along the member axis, or a full offset vector e (3 components), and
//! optionally translational springs kt (3 per branch). Their layout, how they are written into
//! a model, and ∂K/∂p of each as global triplets (∂U/∂p = −K⁻¹ (∂K/∂p) U, Eq. 11's
//! sensitivity for a parameter outside K_J).
#![allow(non_snake_case)]

use crate::frame::assembly::{member_axis, member_length};
use crate::frame::element::{self, Mat12};
use crate::frame::model::Model;
use crate::frame::Structure;
use crate::Error;
use std::collections::HashMap;

/// A zone length may not exceed this fraction of its branch member.
pub const MAX_ZONE_FRACTION: f64 = 0.85;

/// Where a rigid zone starts when nothing says otherwise, as a fraction of its branch member
/// (`with_joint_model(m, "rigid-zone")`, the diagnosis' `joint_region` refit): well inside
/// the bounds, since from a zone of 0 the descent can lead out of the feasible side (measured
/// on the shell T-joint: the refit from 0 stops on the bound at χ² 1.12e4, from 0.25 it finds
/// the zones of docs/joint-models.md).
pub const ZONE_START: f64 = 0.25;

/// Start of an identified translational spring that the model does not give: the branch
/// member's axial stiffness EA/L, the same order as the member it joins (neither rigid nor
/// loose, so the data can move it either way in ln kt).
pub const KT_START_FACTOR: f64 = 1.0;

/// An identified translational spring is bounded to [1/KT_RANGE, KT_RANGE] x EA/L of its
/// branch member: beyond, it is practically rigid (or loose) against the member, its column
/// carries no information, and a spring of 1e20 N/m would only spoil the conditioning of K
/// (and with it χ²'s accuracy) for nothing.
pub const KT_RANGE: f64 = 1e4;

/// An identified rotational spring of an uncoupled joint is bounded to [1/SPRING_RANGE,
/// SPRING_RANGE] x [`bending_reference`] of its joint, as a translational spring is by
/// [`KT_RANGE`]: beyond, the spring is rigid (or a hinge) against the members it joins, its
/// ln-scaled column carries no information, and a spring of 1e12 N·m/rad (the shell cube
/// corner's, unbounded) makes K so ill-conditioned that χ² and the Jacobian's weak columns are
/// round-off (docs/joint-models.md, "Convergence").
pub const SPRING_RANGE: f64 = 1e4;

/// The reference of a joint's rotational-spring bounds: the largest bending stiffness
/// E max(I_y, I_z) / L of its branch members (N·m/rad), the order of a spring that is as stiff
/// as the member it joins.
///
/// # Panics
///
/// If `ji` is not a joint index of `model`, or a branch element or its section is not in
/// `model`; a model that [`Structure::build`] accepts has them all.
pub fn bending_reference(model: &Model, ji: usize) -> f64 {
    let xyz: HashMap<u64, [f64; 3]> = model.nodes.iter().map(|n| (n.id, n.xyz)).collect();
    model.joints[ji]
        .branches
        .iter()
        .map(|&b| {
            let e = model.elements.iter().find(|e| e.id == b).expect("validated");
            let sec = model.sections.iter().find(|s| s.id == e.section).expect("validated");
            sec.E * sec.Iy.max(sec.Iz) / member_length(&xyz, e)
        })
        .fold(0.0, f64::max)
}

/// Which extensions of the rigid-zone joint model are identified.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ZoneModel {
    /// A full offset vector per branch (3 components, global axes, m) instead of a length
    /// along the member axis: a joint's `zone` becomes the start `offsets` ℓ u; a joint with
    /// `offsets` has them identified.
    pub offsets: bool,
    /// Translational springs kt (3 per branch, global axes, N/m; identified in ln kt) between
    /// the joint centre and each branch end; started from the model's `kt`, else from EA/L of
    /// the branch member ([`KT_START_FACTOR`]).
    pub kt: bool,
}

/// One identified parameter besides the springs.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Extra {
    /// Zone length of branch `branch` (position) of joint `joint`: bounded to [0, MAX L].
    Zone {
        /// Index of the joint among the model's joints.
        joint: usize,
        /// The branch's position in the joint's branch list (0-based).
        branch: usize,
        /// The branch element's id.
        element: u64,
        /// The branch member's length L (m), the reference of the bounds.
        length: f64,
    },
    /// Component `c` of branch `branch`'s rigid offset e = Σ θ_c d_c in the member's axes:
    /// c = 0 along the member axis d_0 = u (from the joint centre; bounded to [0, MAX L] like a
    /// zone length), c = 1, 2 across it (d_1, d_2 the element's local y and z from its node
    /// positions; free). Scaled by the member length.
    Offset {
        /// Index of the joint among the model's joints.
        joint: usize,
        /// The branch's position in the joint's branch list (0-based).
        branch: usize,
        /// The branch element's id.
        element: u64,
        /// The component: 0 along the member axis, 1 and 2 across it.
        c: usize,
        /// The branch member's length L (m), the reference of the bounds and scale.
        length: f64,
        /// The unit direction d_c of the component, in global axes.
        dir: [f64; 3],
    },
    /// Component `c` of branch `branch`'s translational spring (positive; steps in ln kt).
    Kt {
        /// Index of the joint among the model's joints.
        joint: usize,
        /// The branch's position in the joint's branch list (0-based).
        branch: usize,
        /// The branch element's id.
        element: u64,
        /// The component: global x, y or z (0, 1, 2).
        c: usize,
        /// EA/L of the branch member (N/m), the reference of the bounds.
        axial: f64,
    },
}

impl Extra {
    /// Index of the parameter's joint among the model's joints.
    pub fn joint(&self) -> usize {
        match *self {
            Extra::Zone { joint, .. } | Extra::Offset { joint, .. } | Extra::Kt { joint, .. } => joint,
        }
    }

    /// `zone<branch>`, `offset<branch><u|v|w>` (member axes), `kt<branch><x|y|z>` (global)
    /// (after `<joint>.`).
    pub fn name(&self) -> String {
        const AX: [&str; 3] = ["x", "y", "z"];
        const MEMBER: [&str; 3] = ["u", "v", "w"];
        match *self {
            Extra::Zone { element, .. } => format!("zone{element}"),
            Extra::Offset { element, c, .. } => format!("offset{element}{}", MEMBER[c]),
            Extra::Kt { element, c, .. } => format!("kt{element}{}", AX[c]),
        }
    }

    /// Bounds (lower, upper): a zone length and an offset's axial component [0,
    /// MAX_ZONE_FRACTION L], a translational spring [EA/L / KT_RANGE, KT_RANGE EA/L]; an
    /// offset's components across the member have none.
    pub fn bounds(&self) -> Option<(f64, f64)> {
        match *self {
            Extra::Zone { length, .. } | Extra::Offset { c: 0, length, .. } => Some((0.0, MAX_ZONE_FRACTION * length)),
            Extra::Kt { axial, .. } => Some((axial / KT_RANGE, axial * KT_RANGE)),
            Extra::Offset { .. } => None,
        }
    }

    /// Whether the parameter steps multiplicatively (ln p): the translational springs.
    pub fn positive(&self) -> bool {
        matches!(self, Extra::Kt { .. })
    }

    /// The scale of a step and of the covariance's conditioning: a zone length or an offset
    /// by itself, at least 1 % of its member; a spring by itself.
    pub fn scale(&self, v: f64) -> f64 {
        match *self {
            Extra::Zone { length, .. } | Extra::Offset { length, .. } => v.abs().max(0.01 * length),
            Extra::Kt { .. } => v.abs(),
        }
    }
}

/// The model to start from and its extra parameters with their start values: the model's
/// zones (or, with `zm.offsets`, its zones as offsets ℓ u and its offsets), and with `zm.kt`
/// its translational springs (EA/L of each branch member where it has none). Joints that are
/// `known` keep everything.
///
/// # Panics
///
/// If a branch element of a joint, or an element's section, is not in `model`; a model that
/// [`Structure::build`] accepts has them all.
pub fn layout(model: &Model, zm: &ZoneModel) -> (Model, Vec<Extra>, Vec<f64>) {
    let mut m = model.clone();
    let xyz: HashMap<u64, [f64; 3]> = m.nodes.iter().map(|n| (n.id, n.xyz)).collect();
    let (mut extras, mut values) = (vec![], vec![]);
    for ji in 0..m.joints.len() {
        if m.joints[ji].known {
            continue;
        }
        let branches = m.joints[ji].branches.clone();
        let node = m.joints[ji].node;
        let el = |b: u64| m.elements.iter().find(|e| e.id == b).expect("validated").clone();
        if zm.offsets && !m.joints[ji].zone.is_empty() {
            let offsets = branches
                .iter()
                .zip(&m.joints[ji].zone)
                .map(|(&b, &l)| member_axis(&xyz, &el(b), node).map(|u| l * u))
                .collect();
            let j = &mut m.joints[ji];
            j.offsets = offsets;
            j.zone.clear();
        }
        if zm.kt && m.joints[ji].kt.is_empty() {
            let kt = branches
                .iter()
                .map(|&b| {
                    let e = el(b);
                    let sec = m.sections.iter().find(|s| s.id == e.section).expect("validated");
                    [KT_START_FACTOR * sec.E * sec.A / member_length(&xyz, &e); 3]
                })
                .collect();
            m.joints[ji].kt = kt;
        }
        let j = &m.joints[ji];
        for (p, &b) in branches.iter().enumerate() {
            let e = el(b);
            let length = member_length(&xyz, &e);
            let sec = m.sections.iter().find(|s| s.id == e.section).expect("validated");
            let axial = sec.E * sec.A / length;
            if !j.zone.is_empty() {
                extras.push(Extra::Zone {
                    joint: ji,
                    branch: p,
                    element: b,
                    length,
                });
                values.push(j.zone[p]);
            }
            if zm.offsets && !j.offsets.is_empty() {
                let dirs = member_axes(&xyz, &e, node);
                for (c, dir) in dirs.into_iter().enumerate() {
                    extras.push(Extra::Offset {
                        joint: ji,
                        branch: p,
                        element: b,
                        c,
                        length,
                        dir,
                    });
                    let v: f64 = (0..3).map(|a| j.offsets[p][a] * dir[a]).sum();
                    // A model's axial offset outside the bounds starts on them.
                    values.push(if c == 0 {
                        v.clamp(0.0, MAX_ZONE_FRACTION * length)
                    } else {
                        v
                    });
                }
            }
            if zm.kt {
                for c in 0..3 {
                    extras.push(Extra::Kt {
                        joint: ji,
                        branch: p,
                        element: b,
                        c,
                        axial,
                    });
                    // A model's kt outside the bounds starts on them.
                    values.push(j.kt[p][c].clamp(axial / KT_RANGE, axial * KT_RANGE));
                }
            }
        }
    }
    (m, extras, values)
}

/// `m` with the extra parameters `v` written in.
pub fn apply(m: &Model, extras: &[Extra], v: &[f64]) -> Model {
    let mut m = m.clone();
    // An identified offset is the sum of its three components: cleared first.
    for x in extras {
        if let Extra::Offset { joint, branch, .. } = *x {
            m.joints[joint].offsets[branch] = [0.0; 3];
        }
    }
    for (x, &val) in extras.iter().zip(v) {
        match *x {
            Extra::Zone { joint, branch, .. } => m.joints[joint].zone[branch] = val,
            Extra::Offset { joint, branch, dir, .. } => {
                for (o, d) in m.joints[joint].offsets[branch].iter_mut().zip(dir) {
                    *o += val * d;
                }
            }
            Extra::Kt { joint, branch, c, .. } => m.joints[joint].kt[branch][c] = val,
        }
    }
    m
}

/// A sparse matrix as (row, column, value) in global DOF numbering.
pub type Triplets = Vec<(usize, usize, f64)>;

/// ∂K/∂p of every extra parameter as global triplets, at the structure `s` (built from the
/// model with the current values).
///
/// - zone length ℓ: analytic, ∂K_e/∂ℓ = Dᵀ K T + Tᵀ K D + Tᵀ (∂K/∂ℓ) T
///   ([`element::rigid_link_dl`], ∂k/∂L of the element, [`element::k_local_dL`]);
/// - offset component θ_c (e = Σ θ_c d_c): the closed-form element matrix Tᵀ(e) Λᵀ k(L(e)) Λ T(e) differentiated
///   by central differences at the element (step 1e-6 of the member length; the element's
///   frame Λ turns with e, which has no short analytic form); the solve stays analytic;
/// - translational spring kt_c: analytic, the two-DOF spring's [[1, −1], [−1, 1]].
///
/// # Errors
///
/// [`FrameError::ZeroLength`](crate::frame::FrameError::ZeroLength) or
/// [`FrameError::OrientationParallel`](crate::frame::FrameError::OrientationParallel) when an
/// offset shifted by the difference step leaves a branch element without axes.
///
/// # Panics
///
/// If the branch element of an extra is not an element of `s`; the extras of
/// [`layout`] on the model `s` was built from always are.
pub fn dK(s: &Structure, extras: &[Extra]) -> Result<Vec<Triplets>, Error> {
    let xyz: HashMap<u64, [f64; 3]> = s.model.nodes.iter().map(|n| (n.id, n.xyz)).collect();
    extras
        .iter()
        .map(|x| match *x {
            Extra::Zone { joint, element: b, .. } => {
                let node = s.model.joints[joint].node;
                let ed = s.elements.iter().find(|e| e.id == b).expect("assembled");
                let (spec, sec) = s.element_section(b).expect("a branch is a model element");
                let end = if ed.nodes[0] == node { 0 } else { 1 };
                let u = member_axis(&xyz, spec, node);
                let K_g = element::k_global(&ed.k_local, &ed.lam);
                // The flexible length is L − ℓ: dk/dℓ = −dk/dL.
                let mut dk = element::k_local_dL(sec, ed.L);
                dk.iter_mut().flatten().for_each(|v| *v = -*v);
                let dK_g = element::k_global(&dk, &ed.lam);
                Ok(triplets(
                    &element::rigid_link_dl(&K_g, &dK_g, &ed.offsets, end, u),
                    &ed.dofs,
                ))
            }
            Extra::Offset {
                joint,
                element: b,
                length,
                dir,
                ..
            } => {
                let node = s.model.joints[joint].node;
                let ed = s.elements.iter().find(|e| e.id == b).expect("assembled");
                let end = if ed.nodes[0] == node { 0 } else { 1 };
                Ok(triplets(&s.offset_derivative(ed, end, dir, 1e-6 * length)?, &ed.dofs))
            }
            Extra::Kt { joint, branch, c, .. } => {
                let j = &s.joints[joint];
                let (a, b) = (j.translations[c], j.branch_translations[branch][c]);
                Ok(vec![(a, a, 1.0), (b, b, 1.0), (a, b, -1.0), (b, a, -1.0)])
            }
        })
        .collect()
}

/// The member's axes at the joint end: u along the member from `node`, then the element's local
/// y and z (from its node positions and orientation, principal angle aside): the basis of an
/// identified offset.
fn member_axes(xyz: &HashMap<u64, [f64; 3]>, e: &crate::frame::model::Element, node: u64) -> [[f64; 3]; 3] {
    let u = member_axis(xyz, e, node);
    let (_, lam) = element::axes(xyz[&e.nodes[0]], xyz[&e.nodes[1]], e.orientation, 0.0).expect("a validated element");
    [u, lam[1], lam[2]]
}

fn triplets(M: &Mat12, dofs: &[usize; 12]) -> Vec<(usize, usize, f64)> {
    let mut t = vec![];
    for (row, &gi) in M.iter().zip(dofs) {
        for (&v, &gj) in row.iter().zip(dofs) {
            if v != 0.0 {
                t.push((gi, gj, v));
            }
        }
    }
    t
}
