//! One module per effect family of the library ([`Family`]), each holding the family's exact
//! model change side by side: which sites it acts at and its parameters θ with their bounds
//! ([`Change::prepare`]), how θ is written into the model ([`Change::apply`]), how readings are
//! renamed where the change renames DOFs ([`Change::relabel`]), and, where the family's
//! first-order column is built per location, that column (called from
//! [`super::candidates::enumerate`], which keeps the library's order). [`change`] is the one
//! dispatch on the family; the transform ([`super::transform::Effect`]) goes through it.
//!
//! Two enumerations stay in [`super::candidates`] because they serve several families in one
//! pass: the per-element loop that reads a member's stiffness parts and its shear columns
//! together (a section's columns are summed as its members are read), and the per-joint loop
//! that reads each branch end's offset and translational columns from the same element end.
#![allow(non_snake_case)]

pub(super) mod joint_coupling;
pub(super) mod joint_offset;
pub(super) mod joint_region;
pub(super) mod joint_translation;
pub(super) mod load_error;
pub(super) mod load_scale;
pub(super) mod member;
pub(super) mod second_joint;
pub(super) mod sensor_bias;
pub(super) mod sensor_gain;
pub(super) mod shear;
pub(super) mod support;

use super::effects::{Candidate, Family, Site};
use super::transform::{Effect, Scale};
use crate::frame::assembly::ElementData;
use crate::frame::model::{Dof, DofLabel, Model, Section, SensorCorrection};
use crate::frame::Structure;
use crate::io::Reading;

/// Why an effect of the library cannot be written as a model change here (the `reason` of
/// [`super::error::DiagnoseError::NotApplicable`], which names the effect).
pub(super) type Reason = String;

/// The reason where a family has no exact change at a candidate's site (first-order only).
pub(super) const NOT_PREPARABLE: &str = "no exact model change for this effect (first order only)";

/// The reason where an effect cannot be written at its site.
pub(super) const NOT_APPLICABLE: &str = "no exact model change for this effect";

/// The target of a parameter that acts on no single DOF or channel.
pub(super) const NO_TARGET: DofLabel = DofLabel {
    node: 0,
    branch: None,
    dof: Dof::Ux,
};

/// What [`Change::prepare`] reads: the screened candidate, its first-order size (the start of
/// the refit), the baseline structure the references are frozen from, and the measured
/// channels with their rms σ.
pub(super) struct Prepare<'a> {
    /// The screened candidate.
    pub c: &'a Candidate,
    /// The screening's first-order estimate of its dimensionless parameters.
    pub size: &'a [f64],
    /// The baseline structure.
    pub s: &'a Structure,
    /// The measured channels with their rms σ.
    pub channels: &'a [(DofLabel, f64)],
}

impl Prepare<'_> {
    /// The first-order size of parameter `i` (0 where it is missing or not finite).
    pub fn d(&self, i: usize) -> f64 {
        self.size.get(i).copied().filter(|x| x.is_finite()).unwrap_or(0.0)
    }

    /// The largest finite first-order size (0 where there is none above it).
    pub fn max_d(&self) -> f64 {
        self.size
            .iter()
            .copied()
            .filter(|x| x.is_finite())
            .fold(0.0f64, f64::max)
    }
}

/// A family's exact model change (docs/diagnosis.md, "Exact adaptation"): `model + effect(site,
/// θ) -> model'`, parameterized so that the physical constraint holds at every trial point.
pub(super) trait Change: Sync {
    /// Set the effect's parameters (names, scales, starts, bounds, references, targets) for the
    /// candidate of `p`, or say why this family has no exact change at its site.
    fn prepare(&self, e: &mut Effect, p: &Prepare<'_>) -> Result<(), Reason>;

    /// Write the effect at θ into `m` (built from the baseline it was prepared on).
    fn apply(&self, e: &Effect, m: &mut Model, theta: &[f64]) -> Result<(), Reason>;

    /// Rename readings as the changed model `m` names their DOFs (most changes rename none).
    fn relabel(&self, _e: &Effect, _readings: &mut [Reading], _m: &Model) {}

    /// Parameter `i` where the effect (nearly) vanishes: the refit's second start (default: a
    /// factor at 1, an offset or a bias at 0, clamped into its bounds).
    fn null(&self, e: &Effect, i: usize) -> f64 {
        vanishing(e, i)
    }

    /// The family's nested, coarser variant of the full effect `e` (default: none).
    fn coarse(&self, _e: &Effect) -> Option<Effect> {
        None
    }

    /// The family's other nested variants of `e` the refit pool adds beside `coarse` (default:
    /// none).
    fn nested(&self, _e: &Effect) -> Vec<Effect> {
        vec![]
    }

    /// Parameter `i` at value `v` (exp θ or θ by its scale) in physical terms: (value, unit).
    /// Default: the dimensionless factor itself.
    fn physical(&self, _e: &Effect, _i: usize, v: f64) -> (f64, &'static str) {
        (v, "1")
    }
}

/// θ_i = 0 clamped into its bounds: a factor or a gain at 1, an offset, a bias or a load error
/// at 0 (the default of [`Change::null`], and the custom columns').
pub(super) fn vanishing(e: &Effect, i: usize) -> f64 {
    0.0f64.clamp(e.lower[i], e.upper[i])
}

/// The exact change of a family; None for the user's custom columns, which are first order only.
pub(super) fn change(f: Family) -> Option<&'static dyn Change> {
    match f {
        Family::JointCoupling => Some(&joint_coupling::JointCoupling),
        Family::JointTranslationalFlexibility => Some(&joint_translation::JointTranslation),
        Family::JointOffset => Some(&joint_offset::JointOffset),
        Family::SupportFlexibility => Some(&support::Support),
        Family::MemberStiffnessError => Some(&member::Member),
        Family::ShearDeformation => Some(&shear::Shear),
        Family::LoadScale => Some(&load_scale::LoadScale),
        Family::LoadError => Some(&load_error::LoadError),
        Family::SensorGain => Some(&sensor_gain::SensorGain),
        Family::SensorBias => Some(&sensor_bias::SensorBias),
        Family::SecondFlexibleJoint => Some(&second_joint::SecondJoint),
        Family::JointRegion => Some(&joint_region::JointRegion),
        Family::Custom => None,
    }
}

impl Effect {
    /// Append one parameter θ: its name, scale, start (clamped into its bounds), bounds,
    /// reference magnitude and target.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn push_param(&mut self, name: String, sc: Scale, start: f64, lo: f64, hi: f64, r: f64, t: DofLabel) {
        self.names.push(name);
        self.scale.push(sc);
        self.start.push(start.clamp(lo, hi));
        self.lower.push(lo);
        self.upper.push(hi);
        self.refs.push(r);
        self.targets.push(t);
    }
}

impl Effect {
    /// Append one parameter θ that acts on several targets at once, each with its reference
    /// magnitude (`apply` reads θ_0 for every target): its name, scale, start (clamped into its
    /// bounds) and bounds.
    pub(super) fn push_shared_param(
        &mut self,
        name: &str,
        sc: Scale,
        start: f64,
        (lo, hi): (f64, f64),
        targets: impl IntoIterator<Item = (DofLabel, f64)>,
    ) {
        self.names.push(name.into());
        self.scale.push(sc);
        self.start.push(start.clamp(lo, hi));
        self.lower.push(lo);
        self.upper.push(hi);
        for (t, r) in targets {
            self.targets.push(t);
            self.refs.push(r);
        }
    }
}

/// ln of `x` clamped into [lo, hi].
pub(super) fn ln_clamped(x: f64, lo: f64, hi: f64) -> f64 {
    x.clamp(lo, hi).ln()
}

/// Sum of element diagonal stiffnesses at a global DOF (the local stiffness scale).
pub(super) fn k_diag(s: &Structure, g: usize) -> f64 {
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

/// The assembled element of id `id`.
pub(super) fn element_data(s: &Structure, id: u64) -> Option<&ElementData> {
    s.elements.iter().find(|e| e.id == id)
}

/// The section an element or section effect may change: a section's own entry, or a
/// private copy for one element (so that its siblings keep the nominal properties).
pub(super) fn own_section<'m>(m: &'m mut Model, site: &Site) -> Result<&'m mut Section, Reason> {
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

/// The model's correction of the channel `l`, added (gain 1, bias 0) where it has none: the
/// sensor gain and bias families write into it.
pub(super) fn correction_of<'m>(m: &'m mut Model, l: &DofLabel) -> &'m mut SensorCorrection {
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
    &mut m.sensor_corrections[pos]
}
