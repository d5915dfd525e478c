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
//!
//! What each family changes is written in its own module (`src/diagnose/family/`); this module
//! holds what every effect shares: its parameters, the nested coarser variants, the physical
//! reading of θ and the composition of several effects.
#![allow(non_snake_case)]

use super::effects::{Candidate, Family, Site};
use super::error::DiagnoseError;
use super::family::{self, Prepare, Reason};
use crate::frame::model::{DofLabel, Model};
use crate::frame::Structure;
use crate::io::Reading;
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
    pub(super) refs: Vec<f64>,
    /// Per θ: the DOF or channel it acts on, where that is a label.
    pub(super) targets: Vec<DofLabel>,
    /// Joint parameters a joint-model change starts from (coupling, second joint).
    pub(super) joint_start: Vec<f64>,
    /// Which parameterization of the family this is: the full one, or a nested, coarser one.
    pub(super) variant: Variant,
}

/// A family's nested, coarser parameterizations. Both the full and the coarse effect are
/// refitted; BIC weighs the fit against the parameter count, so that an effect with one
/// physical degree of freedom is not charged for four.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Variant {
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

impl Effect {
    /// Prepare the exact model change of a screened candidate. `size` is the screening's
    /// first-order estimate of its dimensionless parameters (used for the start), `channels`
    /// the measured channels with their rms σ.
    ///
    /// # Errors
    ///
    /// [`DiagnoseError::NotApplicable`] with the reason when the candidate's family has no
    /// exact change or the change cannot be prepared on `s`.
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
        let change = family::change(c.family).ok_or(family::NOT_PREPARABLE)?;
        change.prepare(&mut e, &Prepare { c, size, s, channels })?;
        Ok(e)
    }

    /// The effect's parameters where it (nearly) vanishes (`family::Change::null`): a factor
    /// or a gain at 1, a bias, an offset or a load error at 0, a compliance (support,
    /// translational joint spring) or a shear parameter at its lower bound, a second joint's
    /// springs at their stiff upper bound. The refit's second start, for when the first-order
    /// start ([`Effect::start`]) lies so far off that the refit ends above the model without
    /// the effect.
    pub fn null_start(&self) -> Vec<f64> {
        let change = family::change(self.family);
        (0..self.start.len())
            .map(|i| match change {
                Some(c) => c.null(self, i),
                None => family::vanishing(self, i),
            })
            .collect()
    }

    /// Every nested, coarser variant the refit pool adds beside the full effect: [`Effect::coarse`]
    /// and the family's other nested ones (`family::Change::nested`: for a member stiffness
    /// error the one-plane factor of its dominant bending plane, for the joint region the full
    /// joint of the region).
    pub fn coarser(&self) -> Vec<Effect> {
        let mut out: Vec<Effect> = self.coarse().into_iter().collect();
        if let Some(change) = family::change(self.family) {
            out.extend(change.nested(self));
        }
        out
    }

    /// The nested, coarser variant of the family's effect, if it has one
    /// (`family::Change::coarse`): a translational joint flexibility with one factor per
    /// branch (3 parameters for a 3-branch joint where the full one has 9), a member stiffness
    /// error as one factor on the modulus (1 where the full one has 4), a support's flexibility
    /// as one factor (1 where the full one has one per fixed DOF), a second joint with one
    /// spring factor for every plane (1 where it has 3), the joint region with its zones only.
    /// None for a variant that is already a coarse one.
    pub fn coarse(&self) -> Option<Effect> {
        if self.variant != Variant::Full {
            return None;
        }
        family::change(self.family).and_then(|c| c.coarse(self))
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
                let (value, unit) = match family::change(self.family) {
                    Some(c) => c.physical(self, i, v),
                    None => (v, "1"),
                };
                (nm.clone(), value, unit)
            })
            .collect()
    }

    /// Write the effect at θ into `m` (built from the same baseline it was prepared on).
    ///
    /// # Errors
    ///
    /// [`DiagnoseError::NotApplicable`] with the reason when the family has no exact change or
    /// the change cannot be written into `m`.
    pub fn apply(&self, m: &mut Model, theta: &[f64]) -> Result<(), DiagnoseError> {
        self.apply_change(m, theta)
            .map_err(|reason| DiagnoseError::NotApplicable {
                family: self.family,
                location: self.location.clone(),
                reason,
            })
    }

    fn apply_change(&self, m: &mut Model, theta: &[f64]) -> Result<(), Reason> {
        family::change(self.family)
            .ok_or(family::NOT_APPLICABLE)?
            .apply(self, m, theta)
    }

    /// Readings as the changed model names them (`family::Change::relabel`): a new joint
    /// gives its rotations a branch; the joint region as a full joint, whose centre has no
    /// DOFs, reads a translation at the centre at its first branch's end.
    pub fn relabel(&self, readings: &mut [Reading], m: &Model) {
        if let Some(change) = family::change(self.family) {
            change.relabel(self, readings, m);
        }
    }
}

/// Several effects together, θ stacked in order: the adapted model is their composition.
///
/// # Errors
///
/// The first error of [`Effect::apply`].
///
/// # Panics
///
/// If `theta` has fewer entries than the effects' parameters together.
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
