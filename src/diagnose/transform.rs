//! Effects as real model changes: `model + effect(site, θ) -> model'` (docs/diagnosis.md,
//! "Exact adaptation"). Every family of the library is written in the model format itself
//! (support springs, section properties, shear areas, joint `offsets` and `kt`, a coupled
//! joint, a second joint, scaled loads, `sensor_corrections`), so that an adapted model is a
//! plain model file that `identify` refits exactly.
//!
//! Each effect is parameterized so that the physical constraint holds at every trial point:
//! stiffness factors, compliances and gains are exp(θ) (> 0 always); offsets and biases are
//! linear. The references (K_gg, branch-end stiffness, element length, channel σ) come from
//! the baseline structure, frozen when the effect is prepared, so that `apply` needs only the
//! model.
#![allow(non_snake_case)]

use super::effects::{Candidate, Family, Site};
use super::error::DiagnoseError;
use crate::frame::assembly::branch_arms;
use crate::frame::model::{Dof, DofLabel, GroundSpring, JointModelKind, JointSpec, Model, SensorCorrection};
use crate::frame::Structure;
use crate::identify::zone::{MAX_ZONE_FRACTION, ZONE_START};
use crate::io::Reading;
use crate::joint::{self, JointModel};
use serde::Serialize;

/// How a parameter enters the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Scale {
    /// value = reference · exp(θ)
    Log,
    /// value = reference · θ
    Linear,
}

/// One prepared effect: what changes, where, and its parameters θ with their bounds.
#[derive(Debug, Clone)]
pub struct Effect {
    /// The effect family.
    pub family: Family,
    /// Where it acts, in model terms.
    pub site: Site,
    /// The location label of the report.
    pub location: String,
    /// Nodes the effect sits at (for localization).
    pub nodes_at: Vec<u64>,
    /// One name per θ, with the physical quantity it sets (`c_uz` compliance factor, ...).
    pub names: Vec<String>,
    /// Per θ, how it sets its value: log or linear in its reference.
    pub scale: Vec<Scale>,
    /// Per θ, the start of the refit (from the first-order estimate, clamped into the bounds).
    pub start: Vec<f64>,
    /// Per θ, its lower bound.
    pub lower: Vec<f64>,
    /// Per θ, its upper bound.
    pub upper: Vec<f64>,
    /// Per θ: its reference magnitude (see [`Effect::physical`] for the units).
    refs: Vec<f64>,
    /// Per θ: the DOF or channel it acts on, where that is a label.
    targets: Vec<DofLabel>,
    /// Joint parameters a joint-model change starts from (coupling, second joint).
    joint_start: Vec<f64>,
    /// Which parameterization of the family this is: the full one, or a nested, coarser one.
    variant: Variant,
}

/// A family's nested, coarser parameterizations. Both the full and the coarse effect are
/// refitted; BIC weighs the fit against the parameter count, so that an effect with one
/// physical degree of freedom is not charged for four.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Variant {
    Full,
    /// Translational joint flexibility with one compliance factor per branch (the three
    /// axes tied, each scaled by the member's own stiffness there) instead of one per axis.
    PerBranch,
    /// A member stiffness error as one factor on the member's Young's modulus (EA, EI_y,
    /// EI_z together; GJ, which the model takes from G, unchanged) instead of one per part.
    Modulus,
    /// A support's flexibility as one compliance factor for all its fixed DOFs (each DOF's
    /// spring K_gg / c, as for the all-supports group) instead of one per DOF.
    OneFactor,
    /// A member stiffness error in one bending plane only: one factor on I_z (part 2) or on
    /// I_y (part 3), the plane whose first-order size is the larger (a wrong section
    /// orientation or inertia, which the modulus factor cannot fit).
    OnePlane(usize),
    /// A second joint with one spring factor for all three planes (each plane's spring its
    /// reference times the same factor) instead of one per plane.
    OneSpring,
    /// The joint region with its zones only: the springs keep the joint's own model
    /// (uncoupled) where the full effect makes it coupled.
    ZoneOnly,
    /// The joint region as a full joint (src/joint/full.rs): its branch elements and springs
    /// condensed into one 6(n−1) x 6(n−1) matrix on the far nodes, every entry refitted (no θ:
    /// the matrix is the joint's parameters). It spans the zones and the coupling and fits the
    /// shell-modelled joints of docs/joint-models.md to the noise level.
    FullJoint,
}

/// Why an effect of the library cannot be written as a model change here (the `reason` of
/// [`DiagnoseError::NotApplicable`], which names the effect).
type Reason = String;

fn ln_clamped(x: f64, lo: f64, hi: f64) -> f64 {
    x.clamp(lo, hi).ln()
}

/// Sum of element diagonal stiffnesses at a global DOF (the local stiffness scale).
fn k_diag(s: &Structure, g: usize) -> f64 {
    s.elements
        .iter()
        .flat_map(|e| {
            e.dofs
                .iter()
                .enumerate()
                .filter(move |(_, &d)| d == g)
                .map(move |(a, _)| e.K[a][a])
        })
        .sum()
}

fn element_data(s: &Structure, id: u64) -> Option<&crate::frame::assembly::ElementData> {
    s.elements.iter().find(|e| e.id == id)
}

impl Effect {
    /// Prepare the exact model change of a screened candidate. `size` is the screening's
    /// first-order estimate of its dimensionless parameters (used for the start), `channels`
    /// the measured channels with their rms σ.
    pub fn prepare(
        c: &Candidate,
        size: &[f64],
        s: &Structure,
        channels: &[(DofLabel, f64)],
    ) -> Result<Effect, DiagnoseError> {
        Self::prepare_change(c, size, s, channels).map_err(|reason| DiagnoseError::NotApplicable {
            family: c.family,
            location: c.location.clone(),
            reason,
        })
    }

    fn prepare_change(
        c: &Candidate,
        size: &[f64],
        s: &Structure,
        channels: &[(DofLabel, f64)],
    ) -> Result<Effect, Reason> {
        let mut e = Effect {
            family: c.family,
            site: c.site.clone(),
            location: c.location.clone(),
            nodes_at: c.nodes.clone(),
            names: vec![],
            scale: vec![],
            start: vec![],
            lower: vec![],
            upper: vec![],
            refs: vec![],
            targets: vec![],
            joint_start: vec![],
            variant: Variant::Full,
        };
        let d = |i: usize| size.get(i).copied().filter(|x| x.is_finite()).unwrap_or(0.0);
        let max_d = size.iter().copied().filter(|x| x.is_finite()).fold(0.0f64, f64::max);
        let dummy = DofLabel {
            node: 0,
            branch: None,
            dof: Dof::Ux,
        };
        let push = |e: &mut Effect, name: String, sc: Scale, start: f64, lo: f64, hi: f64, r: f64, t: DofLabel| {
            e.names.push(name);
            e.scale.push(sc);
            e.start.push(start.clamp(lo, hi));
            e.lower.push(lo);
            e.upper.push(hi);
            e.refs.push(r);
            e.targets.push(t);
        };
        match (&c.family, &c.site) {
            (Family::SupportFlexibility, Site::Support(_)) | (Family::SupportFlexibility, Site::AllSupports) => {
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
                    let start = ln_clamped(max_d.max(0.05), 1e-6, 1e3);
                    for &g in &gs {
                        e.targets.push(s.labels[g]);
                        e.refs.push(k_diag(s, g));
                    }
                    e.names.push("c_all".into());
                    e.scale.push(Scale::Log);
                    e.start.push(start);
                    e.lower.push(1e-6f64.ln());
                    e.upper.push(1e3f64.ln());
                } else {
                    for (i, &g) in gs.iter().enumerate() {
                        let l = s.labels[g];
                        let start = ln_clamped(d(i).max(0.05), 1e-6, 1e3);
                        push(
                            &mut e,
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
            }
            (Family::MemberStiffnessError, Site::Element(_)) | (Family::MemberStiffnessError, Site::Section(_)) => {
                for (i, nm) in ["EA", "GJ", "EIz", "EIy"].iter().enumerate() {
                    let start = (1.0 + d(i).clamp(-0.6, 2.0)).ln();
                    push(
                        &mut e,
                        format!("f_{nm}"),
                        Scale::Log,
                        start,
                        0.02f64.ln(),
                        50f64.ln(),
                        1.0,
                        dummy,
                    );
                }
            }
            (Family::ShearDeformation, Site::Element(_)) | (Family::ShearDeformation, Site::Section(_)) => {
                let start = ln_clamped(max_d.max(0.02), 1e-4, 10.0);
                for nm in ["phi_y", "phi_z"] {
                    push(
                        &mut e,
                        nm.into(),
                        Scale::Log,
                        start,
                        1e-4f64.ln(),
                        10f64.ln(),
                        1.0,
                        dummy,
                    );
                }
            }
            (Family::JointTranslationalFlexibility, Site::Joint(ji)) => {
                let j = &s.joints[*ji];
                let mut i = 0;
                for &b in &j.branches {
                    let el = element_data(s, b).ok_or("branch element missing")?;
                    let end = if el.nodes[0] == j.node { 0 } else { 1 };
                    for (t, ax) in ["x", "y", "z"].iter().enumerate() {
                        let kref = el.K[6 * end + t][6 * end + t];
                        let start = ln_clamped(d(i).max(0.02), 1e-6, 1e3);
                        let l = DofLabel {
                            node: j.node,
                            branch: Some(b),
                            dof: Dof::ALL[t],
                        };
                        push(
                            &mut e,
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
            }
            (Family::JointOffset, Site::JointBranch(_, b)) => {
                let el = element_data(s, *b).ok_or("branch element missing")?;
                for (i, ax) in ["x", "y", "z"].iter().enumerate() {
                    push(
                        &mut e,
                        format!("e_{ax}"),
                        Scale::Linear,
                        d(i).clamp(-0.3, 0.3),
                        -0.45,
                        0.45,
                        el.L,
                        dummy,
                    );
                }
            }
            (Family::JointCoupling, Site::Joint(ji)) => {
                let j = &s.joints[*ji];
                if j.model.kind != JointModelKind::Uncoupled {
                    return Err("the joint is already coupled".into());
                }
                if !s.model.joints[*ji].rigid.is_empty() {
                    return Err("a joint with rigid pairs has no coupled equivalent".into());
                }
            }
            (Family::SecondFlexibleJoint, Site::Node(nd)) => {
                let attached: Vec<&crate::frame::assembly::ElementData> =
                    s.elements.iter().filter(|e| e.nodes.contains(nd)).collect();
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
                            let end = if el.nodes[0] == *nd { 0 } else { 1 };
                            (3..6).map(|r| el.K[6 * end + r][6 * end + r]).sum::<f64>() / 3.0
                        })
                        .sum::<f64>()
                    / attached.len() as f64;
                let count = JointModel::count(JointModelKind::Uncoupled, attached.len())
                    .ok_or("too many members at the node for a joint")?;
                e.joint_start = vec![k0; count];
                for ax in ["x", "y", "z"] {
                    push(
                        &mut e,
                        format!("k{ax}"),
                        Scale::Log,
                        0.0,
                        1e-5f64.ln(),
                        1e2f64.ln(),
                        k0,
                        dummy,
                    );
                }
            }
            (Family::JointRegion, Site::Joint(ji)) => {
                let j = &s.joints[*ji];
                let spec = &s.model.joints[*ji];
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
                    push(
                        &mut e,
                        format!("zone_b{b}"),
                        Scale::Linear,
                        // A positive first-order size where there is one, else the
                        // rigid-zone estimator's start ([`ZONE_START`]).
                        if d(i) > 0.02 { d(i).min(0.5) } else { ZONE_START },
                        0.0,
                        MAX_ZONE_FRACTION,
                        el.L,
                        dummy,
                    );
                }
                if j.model.kind != JointModelKind::Uncoupled || !spec.rigid.is_empty() {
                    e.variant = Variant::ZoneOnly;
                }
            }
            (Family::LoadScale, Site::Global) | (Family::LoadError, Site::Case(_)) => {
                let start = (1.0 + d(0).clamp(-0.5, 1.0)).ln();
                push(
                    &mut e,
                    "f_load".into(),
                    Scale::Log,
                    start,
                    0.1f64.ln(),
                    10f64.ln(),
                    1.0,
                    dummy,
                );
            }
            (Family::SensorGain, Site::Channel(l)) => {
                let start = (1.0 + d(0).clamp(-0.5, 1.0)).ln();
                push(
                    &mut e,
                    "gain".into(),
                    Scale::Log,
                    start,
                    0.1f64.ln(),
                    10f64.ln(),
                    1.0,
                    *l,
                );
            }
            (Family::SensorGain, Site::ChannelGroup(rot)) => {
                let start = (1.0 + d(0).clamp(-0.5, 1.0)).ln();
                e.names.push("gain".into());
                e.scale.push(Scale::Log);
                e.start.push(start);
                e.lower.push(0.1f64.ln());
                e.upper.push(10f64.ln());
                for (l, _) in channels.iter().filter(|(l, _)| l.dof.is_rotation() == *rot) {
                    e.targets.push(*l);
                    e.refs.push(1.0);
                }
            }
            (Family::SensorBias, Site::Channel(l)) => {
                let sig = channels
                    .iter()
                    .find(|(c, _)| c == l)
                    .map(|x| x.1)
                    .ok_or("channel not measured")?;
                push(&mut e, "bias_in_sigma".into(), Scale::Linear, d(0), -1e6, 1e6, sig, *l);
            }
            _ => return Err("no exact model change for this effect (first order only)".into()),
        }
        Ok(e)
    }

    /// The effect's parameters where it (nearly) vanishes: a factor or a gain at 1, a bias, an
    /// offset or a load error at 0, a compliance (support, translational joint spring) or a
    /// shear parameter at its lower bound, a second joint's springs at their stiff upper bound.
    /// The refit's second start, for when the first-order start ([`Effect::start`]) lies so far
    /// off that the refit ends above the model without the effect.
    pub fn null_start(&self) -> Vec<f64> {
        (0..self.start.len())
            .map(|i| match self.family {
                Family::SupportFlexibility | Family::JointTranslationalFlexibility | Family::ShearDeformation => {
                    self.lower[i]
                }
                Family::SecondFlexibleJoint => self.upper[i],
                _ => 0.0f64.clamp(self.lower[i], self.upper[i]),
            })
            .collect()
    }

    /// Every nested, coarser variant the refit pool adds beside the full effect: [`Effect::coarse`]
    /// and, for a member stiffness error, the one-plane factor of its dominant bending plane.
    pub fn coarser(&self) -> Vec<Effect> {
        let mut out: Vec<Effect> = self.coarse().into_iter().collect();
        if self.family == Family::JointRegion && self.variant != Variant::FullJoint {
            out.push(Effect {
                variant: Variant::FullJoint,
                names: vec![],
                scale: vec![],
                start: vec![],
                lower: vec![],
                upper: vec![],
                refs: vec![],
                targets: vec![],
                ..self.clone()
            });
        }
        if self.family == Family::MemberStiffnessError && self.variant == Variant::Full {
            let part = if self.start[2].abs() >= self.start[3].abs() {
                2
            } else {
                3
            };
            out.push(self.one_plane(part));
        }
        out
    }

    /// The nested, coarser variant of the family's effect, if it has one: a translational
    /// joint flexibility with one factor per branch (3 parameters for a 3-branch joint where
    /// the full one has 9), a member stiffness error as one factor on the modulus (1 where the
    /// full one has 4), a support's flexibility as one factor (1 where the full one has one per
    /// fixed DOF), a second joint with one spring factor for every plane (1 where it has 3).
    pub fn coarse(&self) -> Option<Effect> {
        if self.variant != Variant::Full {
            return None;
        }
        match self.family {
            Family::JointTranslationalFlexibility => Some(self.per_branch()),
            Family::MemberStiffnessError => Some(self.modulus()),
            Family::SecondFlexibleJoint => Some(self.one_spring()),
            Family::JointRegion => Some(Effect {
                variant: Variant::ZoneOnly,
                ..self.clone()
            }),
            Family::SupportFlexibility if matches!(self.site, Site::Support(_)) && self.names.len() > 1 => {
                Some(self.one_factor())
            }
            _ => None,
        }
    }

    fn one_factor(&self) -> Effect {
        let mut e = self.clone();
        e.variant = Variant::OneFactor;
        // `apply` reads θ_0 for every target when there is one name (targets and refs stay).
        e.start = vec![self.start.iter().sum::<f64>() / self.start.len() as f64];
        e.lower = vec![self.lower.iter().copied().fold(f64::INFINITY, f64::min)];
        e.upper = vec![self.upper.iter().copied().fold(f64::NEG_INFINITY, f64::max)];
        e.names = vec!["c_support".into()];
        e.scale = vec![Scale::Log];
        e
    }

    fn per_branch(&self) -> Effect {
        let mut e = self.clone();
        e.variant = Variant::PerBranch;
        let nb = self.names.len() / 3;
        let pick = |v: &[f64], f: fn(f64, f64) -> f64| -> Vec<f64> {
            (0..nb).map(|b| f(f(v[3 * b], v[3 * b + 1]), v[3 * b + 2])).collect()
        };
        e.start = pick(&self.start, f64::max);
        e.lower = pick(&self.lower, f64::min);
        e.upper = pick(&self.upper, f64::max);
        e.names = (0..nb)
            .map(|b| self.names[3 * b].trim_end_matches("_x").to_string())
            .collect();
        e.scale = vec![Scale::Log; nb];
        e
    }

    fn modulus(&self) -> Effect {
        let mut e = self.clone();
        e.variant = Variant::Modulus;
        // Parts 0, 2, 3 are EA, EIz, EIy: the ones E scales.
        let bending = [self.start[0], self.start[2], self.start[3]];
        e.start = vec![bending.iter().sum::<f64>() / 3.0];
        e.lower = vec![self.lower[0]];
        e.upper = vec![self.upper[0]];
        e.names = vec!["f_E".into()];
        e.scale = vec![Scale::Log];
        e.refs = vec![1.0];
        e.targets = vec![self.targets[0]];
        e
    }

    fn one_spring(&self) -> Effect {
        let mut e = self.clone();
        e.variant = Variant::OneSpring;
        // `apply` reads θ_0 for every plane when there is one name (refs stay per plane).
        e.start = vec![self.start.iter().sum::<f64>() / self.start.len() as f64];
        e.lower = vec![self.lower[0]];
        e.upper = vec![self.upper[0]];
        e.names = vec!["k".into()];
        e.scale = vec![Scale::Log];
        e
    }

    fn one_plane(&self, part: usize) -> Effect {
        let mut e = self.clone();
        e.variant = Variant::OnePlane(part);
        e.start = vec![self.start[part]];
        e.lower = vec![self.lower[part]];
        e.upper = vec![self.upper[part]];
        e.names = vec![if part == 2 { "f_EIz" } else { "f_EIy" }.into()];
        e.scale = vec![Scale::Log];
        e.refs = vec![1.0];
        e.targets = vec![self.targets[part]];
        e
    }

    /// The coarse variant's name (None for the family's full parameterization); the
    /// location stays the site's.
    pub fn variant(&self) -> Option<&'static str> {
        match self.variant {
            Variant::Full => None,
            Variant::PerBranch => Some("one factor per branch"),
            Variant::Modulus => Some("modulus only"),
            Variant::OneFactor => Some("one factor"),
            Variant::OnePlane(2) => Some("EI_z only"),
            Variant::OnePlane(_) => Some("EI_y only"),
            Variant::OneSpring => Some("one spring for every plane"),
            Variant::ZoneOnly => Some("zones only, springs uncoupled"),
            Variant::FullJoint => Some("the full joint of the region"),
        }
    }

    /// "family at location", with the variant when it is a coarse one.
    pub fn label(&self) -> String {
        match self.variant() {
            None => format!("{} at {}", self.family.name(), self.location),
            Some(v) => format!("{} at {} ({v})", self.family.name(), self.location),
        }
    }

    /// The nodes the effect sits at (for localization).
    pub fn nodes(&self) -> Vec<u64> {
        self.nodes_at.clone()
    }

    /// Number of effect parameters θ.
    pub fn n_params(&self) -> usize {
        self.names.len()
    }

    fn value(&self, i: usize, theta: f64) -> f64 {
        match self.scale[i] {
            Scale::Log => theta.exp(),
            Scale::Linear => theta,
        }
    }

    /// θ in physical terms: (name, value, unit) — compliance factors are c·K_ref
    /// (dimensionless, the reciprocal of the spring in units of the local stiffness).
    pub fn physical(&self, theta: &[f64]) -> Vec<(String, f64, &'static str)> {
        self.names
            .iter()
            .enumerate()
            .map(|(i, nm)| {
                let v = self.value(i, theta[i]);
                match self.family {
                    Family::JointOffset | Family::JointRegion => (nm.clone(), v * self.refs[i], "m"),
                    Family::SensorBias => (nm.clone(), v * self.refs[i], "reading units"),
                    Family::SupportFlexibility | Family::JointTranslationalFlexibility => (nm.clone(), v, "K_ref/k"),
                    Family::SecondFlexibleJoint => (nm.clone(), v * self.refs[i], "N·m/rad"),
                    _ => (nm.clone(), v, "1"),
                }
            })
            .collect()
    }

    /// Write the effect at θ into `m` (built from the same baseline it was prepared on).
    pub fn apply(&self, m: &mut Model, theta: &[f64]) -> Result<(), DiagnoseError> {
        self.apply_change(m, theta)
            .map_err(|reason| DiagnoseError::NotApplicable {
                family: self.family,
                location: self.location.clone(),
                reason,
            })
    }

    fn apply_change(&self, m: &mut Model, theta: &[f64]) -> Result<(), Reason> {
        match (&self.family, &self.site) {
            (Family::SupportFlexibility, _) => {
                for (i, (l, r)) in self.targets.iter().zip(&self.refs).enumerate() {
                    let c = if self.names.len() == 1 {
                        theta[0].exp()
                    } else {
                        theta[i].exp()
                    };
                    let sp = m.supports.iter_mut().find(|x| x.node == l.node).ok_or("support gone")?;
                    sp.fixed.retain(|d| *d != l.dof);
                    sp.springs.push(GroundSpring { dof: l.dof, k: r / c });
                }
            }
            (Family::MemberStiffnessError, site) if self.variant == Variant::Modulus => {
                own_section(m, site)?.E *= theta[0].exp();
            }
            (Family::MemberStiffnessError, site) if matches!(self.variant, Variant::OnePlane(_)) => {
                let f = theta[0].exp();
                let sec = own_section(m, site)?;
                if self.variant == Variant::OnePlane(2) {
                    sec.Iz *= f;
                } else {
                    sec.Iy *= f;
                }
                // As the full effect scales it: I_yz by the geometric mean of the two factors.
                sec.Iyz *= f.sqrt();
            }
            (Family::MemberStiffnessError, site) => {
                let f: Vec<f64> = theta.iter().map(|t| t.exp()).collect();
                let sec = own_section(m, site)?;
                sec.A *= f[0];
                sec.J *= f[1];
                sec.Iz *= f[2];
                sec.Iy *= f[3];
                sec.Iyz *= (f[2] * f[3]).sqrt();
            }
            (Family::ShearDeformation, site) => {
                let L = reference_length(m, site)?;
                let sec = own_section(m, site)?;
                // Φ = 12 E I / (G A_s L²) at the reference length: A_s = 12 E I / (G Φ L²).
                let (py, pz) = (theta[0].exp(), theta[1].exp());
                sec.Asy = Some(12.0 * sec.E * sec.Iz / (sec.G * py * L * L));
                sec.Asz = Some(12.0 * sec.E * sec.Iy / (sec.G * pz * L * L));
            }
            (Family::JointTranslationalFlexibility, Site::Joint(ji)) => {
                let j = &mut m.joints[*ji];
                j.kt = vec![[0.0; 3]; j.branches.len()];
                for (i, r) in self.refs.iter().enumerate() {
                    let t = if self.variant == Variant::PerBranch {
                        theta[i / 3]
                    } else {
                        theta[i]
                    };
                    j.kt[i / 3][i % 3] = r / t.exp();
                }
            }
            (Family::JointOffset, Site::JointBranch(ji, b)) => {
                let j = &mut m.joints[*ji];
                let pos = j.branches.iter().position(|x| x == b).ok_or("branch gone")?;
                if j.offsets.is_empty() {
                    j.offsets = vec![[0.0; 3]; j.branches.len()];
                }
                for (o, (t, r)) in j.offsets[pos].iter_mut().zip(theta.iter().zip(&self.refs)) {
                    *o = t * r;
                }
            }
            (Family::JointCoupling, Site::Joint(ji)) => to_coupled(&mut m.joints[*ji])?,
            (Family::JointRegion, Site::Joint(ji)) if self.variant == Variant::FullJoint => {
                let (id, node) = (m.joints[*ji].id.clone(), m.joints[*ji].node);
                // The full joint's centre has no DOFs: a force there (on the uncoupled joint's
                // one translation, which every branch end shares) acts at the first branch's
                // end, as the readings there are read ([`Effect::relabel`]).
                let first = m.joints[*ji].branches.first().copied();
                for load in m.load_cases.iter_mut().flat_map(|c| c.loads.iter_mut()) {
                    if load.node == node && load.branch.is_none() && !load.dof.is_rotation() {
                        load.branch = first;
                    }
                }
                *m = crate::frame::region::with_full_joints(m, Some(&id)).map_err(|e| e.to_string())?;
            }
            (Family::JointRegion, Site::Joint(ji)) => {
                let axes = branch_axes(m, *ji);
                let j = &mut m.joints[*ji];
                j.offsets = axes
                    .iter()
                    .zip(theta.iter().zip(&self.refs))
                    .map(|(u, (t, r))| u.map(|x| x * t * r))
                    .collect();
                if self.variant == Variant::Full {
                    to_coupled(j)?;
                }
            }
            (Family::SecondFlexibleJoint, Site::Node(nd)) => {
                let branches: Vec<u64> = m
                    .elements
                    .iter()
                    .filter(|e| e.nodes.contains(nd))
                    .map(|e| e.id)
                    .collect();
                let first = branches[0];
                // Spring i acts in plane i mod 3 (names kx12, ky12, kz12, kx23, ...).
                let parameters = (0..self.joint_start.len())
                    .map(|i| self.refs[i % 3] * theta[(i % 3).min(theta.len() - 1)].exp())
                    .collect();
                m.joints.push(JointSpec {
                    id: format!("J@{nd}"),
                    node: *nd,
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
                    if l.node == *nd && l.dof.is_rotation() && l.branch.is_none() {
                        l.branch = Some(first);
                    }
                };
                for set in m.sensors.values_mut() {
                    set.iter_mut().for_each(fix);
                }
                for lc in &mut m.load_cases {
                    for ld in &mut lc.loads {
                        if ld.node == *nd && ld.dof.is_rotation() && ld.branch.is_none() {
                            ld.branch = Some(first);
                        }
                    }
                }
                for c in &mut m.sensor_corrections {
                    if c.node == *nd && c.dof.is_rotation() && c.branch.is_none() {
                        c.branch = Some(first);
                    }
                }
            }
            (Family::LoadScale, _) => {
                for lc in &mut m.load_cases {
                    lc.loads.iter_mut().for_each(|l| l.value *= theta[0].exp());
                }
            }
            (Family::LoadError, Site::Case(c)) => {
                let lc = m.load_cases.get_mut(*c).ok_or("load case gone")?;
                lc.loads.iter_mut().for_each(|l| l.value *= theta[0].exp());
            }
            (Family::SensorGain, _) | (Family::SensorBias, _) => {
                let gain = self.family == Family::SensorGain;
                for (l, r) in self.targets.iter().zip(&self.refs) {
                    let pos = match m.sensor_corrections.iter().position(|c| c.label() == *l) {
                        Some(p) => p,
                        None => {
                            m.sensor_corrections.push(SensorCorrection {
                                node: l.node,
                                branch: l.branch,
                                dof: l.dof,
                                gain: 1.0,
                                bias: 0.0,
                            });
                            m.sensor_corrections.len() - 1
                        }
                    };
                    let sc = &mut m.sensor_corrections[pos];
                    if gain {
                        sc.gain *= theta[0].exp();
                    } else {
                        sc.bias += theta[0] * r;
                    }
                }
            }
            _ => return Err("no exact model change for this effect".into()),
        }
        Ok(())
    }

    /// Readings as the changed model names them: a new joint gives its rotations a branch; the
    /// joint region as a full joint, whose centre has no DOFs, reads a translation at the centre
    /// (the uncoupled joint's one translation, which every branch end shares) at its first
    /// branch's end, u_far + a × θ_far ([`crate::frame::Readout`]).
    pub fn relabel(&self, readings: &mut [Reading], m: &Model) {
        if let (Family::JointRegion, Site::Joint(ji), Variant::FullJoint) = (&self.family, &self.site, self.variant) {
            let Some(j) = m.joints.get(*ji) else {
                return;
            };
            for r in readings.iter_mut() {
                if r.label.node == j.node && !r.label.dof.is_rotation() && r.label.branch.is_none() {
                    r.label.branch = j.branches.first().copied();
                }
            }
        }
        if let (Family::SecondFlexibleJoint, Site::Node(nd)) = (&self.family, &self.site) {
            let Some(j) = m.joints.iter().find(|j| j.node == *nd) else {
                return;
            };
            for r in readings.iter_mut() {
                if r.label.node == *nd && r.label.dof.is_rotation() && r.label.branch.is_none() {
                    r.label.branch = Some(j.branches[0]);
                }
            }
        }
    }
}

/// The section an element or section effect may change: a section's own entry, or a
/// private copy for one element (so that its siblings keep the nominal properties).
fn own_section<'m>(m: &'m mut Model, site: &Site) -> Result<&'m mut crate::frame::model::Section, Reason> {
    match site {
        Site::Section(id) => m
            .sections
            .iter_mut()
            .find(|s| s.id == *id)
            .ok_or_else(|| "section gone".into()),
        Site::Element(eid) => {
            let el = m.elements.iter().position(|e| e.id == *eid).ok_or("element gone")?;
            let own = format!("{}~e{eid}", m.elements[el].section);
            if !m.sections.iter().any(|s| s.id == own) {
                let mut copy = m
                    .sections
                    .iter()
                    .find(|s| s.id == m.elements[el].section)
                    .cloned()
                    .ok_or("section gone")?;
                copy.id = own.clone();
                m.sections.push(copy);
                m.elements[el].section = own.clone();
            }
            Ok(m.sections.iter_mut().find(|s| s.id == own).expect("just added"))
        }
        _ => Err("not a member or section".into()),
    }
}

/// The unit axis of each branch member of joint `ji`, pointing away from the joint centre
/// (a zone of length ℓ is the offset ℓ u: docs/joint-models.md): the branch arms, normalized.
fn branch_axes(m: &Model, ji: usize) -> Vec<[f64; 3]> {
    let xyz: std::collections::HashMap<u64, [f64; 3]> = m.nodes.iter().map(|n| (n.id, n.xyz)).collect();
    branch_arms(&m.joints[ji], &m.elements, &xyz)
        .into_iter()
        .map(|a| {
            let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            a.map(|c| c / l)
        })
        .collect()
}

/// Joint `j` as the coupled model, its springs converted by least squares on the reduced
/// joint stiffness (`joint::convert`).
fn to_coupled(j: &mut JointSpec) -> Result<(), Reason> {
    let n = j.branches.len();
    let from = JointModel::new(&j.id, JointModelKind::Uncoupled, n, &[], &[]).map_err(|e| e.to_string())?;
    let to = JointModel::new(&j.id, JointModelKind::Coupled, n, &[], &[]).map_err(|e| e.to_string())?;
    j.parameters = joint::convert(&from, &j.parameters, &to);
    j.model = JointModelKind::Coupled;
    Ok(())
}

/// The length Φ refers to: the element's, or the median over the section's elements.
fn reference_length(m: &Model, site: &Site) -> Result<f64, Reason> {
    let xyz = |id: u64| m.nodes.iter().find(|n| n.id == id).map(|n| n.xyz);
    let len = |e: &crate::frame::model::Element| -> Option<f64> {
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

/// Several effects together, θ stacked in order: the adapted model is their composition.
pub fn apply_all(base: &Model, effects: &[Effect], theta: &[f64]) -> Result<Model, DiagnoseError> {
    let mut m = base.clone();
    let mut off = 0;
    for e in effects {
        e.apply(&mut m, &theta[off..off + e.n_params()])?;
        off += e.n_params();
    }
    Ok(m)
}

/// Readings relabelled for every effect of the composition.
pub fn relabel_all(effects: &[Effect], readings: &[Reading], m: &Model) -> Vec<Reading> {
    let mut out = readings.to_vec();
    for e in effects {
        e.relabel(&mut out, m);
    }
    out
}
