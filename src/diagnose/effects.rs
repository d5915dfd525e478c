//! The library of candidate unmodelled effects. Each is an extension of the model with
//! parameters d that vanish in the baseline, given by its analytic first-order sensitivity
//! dh/dd at d = 0 on the full structure:
//!
//! - a stiffness perturbation ΔK = Σ d_j B_j gives dU/dd_j = −K⁻¹ B_j U;
//! - a compliance c inserted at an element end DOF i (translational or rotational
//!   connection flexibility) gives dU/dc = K⁻¹ K_e e_i f_i, f_i = (K_e u_e)_i the force the
//!   node transmits there (first order of a dislocation −c f_i);
//! - a compliance at a fixed DOF g moves it by −c R_g: dU_f/dc = K_ff⁻¹ K_fg R_g;
//! - load, gain and bias effects act on h directly.
//!
//! Every d is made dimensionless by a stated reference (docs/diagnosis.md) so that one
//! physical prior scale per family applies. The sensitivities themselves are built by
//! [`super::candidates`].
#![allow(non_snake_case)]

use crate::frame::DofLabel;
use faer::Mat;
use serde::Serialize;

/// Effect families, named as in the report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Family {
    /// Coupling terms between different rotation components of a joint (the coupled model's
    /// off-diagonal terms), per mean diagonal of the joint's reduced stiffness.
    JointCoupling,
    /// Translational compliance of each branch end of a joint in x, y, z, times the element's own
    /// stiffness there.
    JointTranslationalFlexibility,
    /// Eccentricity of one branch end of a joint (a rigid link), per branch length.
    JointOffset,
    /// Compliance of each fixed DOF of a supported node, times the structure's stiffness there.
    SupportFlexibility,
    /// Relative errors of a member's or a section's EA, GJ, EI about z' and EI about y'.
    MemberStiffnessError,
    /// Timoshenko shear flexibility of a member or section: Φ = 12EI/(G A_s L²) in both planes.
    ShearDeformation,
    /// Relative scale of all loads.
    LoadScale,
    /// Relative scale of one load case.
    LoadError,
    /// Relative gain of one channel (or group of channels), constant over load cases.
    SensorGain,
    /// Offset of one channel, in units of the channel's rms σ.
    SensorBias,
    /// Rotational compliance of each member end at a node that is not a joint, times the element's
    /// stiffness there: a flexible joint the model lacks.
    SecondFlexibleJoint,
    /// The joint model itself: the joint region has an extent (a rigid zone of length ℓ_b on
    /// every branch) and couples its branches (the coupled model), as a welded thin-walled
    /// region does (issue 24; docs/diagnosis.md, "The joint region as a cause").
    JointRegion,
    /// A user-supplied effect.
    Custom,
}

impl Family {
    /// Every family of the library (all but [`Family::Custom`]), in report order.
    pub const ALL: [Family; 12] = [
        Family::JointCoupling,
        Family::JointTranslationalFlexibility,
        Family::JointOffset,
        Family::SupportFlexibility,
        Family::MemberStiffnessError,
        Family::ShearDeformation,
        Family::LoadScale,
        Family::LoadError,
        Family::SensorGain,
        Family::SensorBias,
        Family::SecondFlexibleJoint,
        Family::JointRegion,
    ];

    /// The family's name in the report (snake case, `joint_coupling` ...).
    pub fn name(self) -> &'static str {
        match self {
            Family::JointCoupling => "joint_coupling",
            Family::JointTranslationalFlexibility => "joint_translational_flexibility",
            Family::JointOffset => "joint_offset",
            Family::SupportFlexibility => "support_flexibility",
            Family::MemberStiffnessError => "member_stiffness_error",
            Family::ShearDeformation => "shear_deformation",
            Family::LoadScale => "load_scale",
            Family::LoadError => "load_error",
            Family::SensorGain => "sensor_gain",
            Family::SensorBias => "sensor_bias",
            Family::SecondFlexibleJoint => "second_flexible_joint",
            Family::JointRegion => "joint_region",
            Family::Custom => "custom",
        }
    }

    /// The library family of a report name ([`Family::name`]; `custom` is not one).
    ///
    /// # Errors
    ///
    /// [`DiagnoseError::UnknownFamily`](super::DiagnoseError::UnknownFamily) naming the known ones.
    pub fn from_name(name: &str) -> Result<Family, super::DiagnoseError> {
        Family::ALL
            .into_iter()
            .find(|f| f.name() == name)
            .ok_or_else(|| super::DiagnoseError::UnknownFamily { name: name.into() })
    }

    /// Whether the family's parameters can move one way only from the baseline: compliances
    /// that the baseline has at zero (a rigid support, a rigid node, a rigid joint centre,
    /// Euler-Bernoulli members), whose exact refits ([`super::transform`]) keep them
    /// non-negative. The refit pool orders such a family's locations by the sign-constrained
    /// drop ([`super::one_sided`]).
    pub fn one_sided(self) -> bool {
        matches!(
            self,
            Family::SupportFlexibility
                | Family::ShearDeformation
                | Family::JointTranslationalFlexibility
                | Family::SecondFlexibleJoint
        )
    }

    /// Prior standard deviation of each dimensionless parameter (the "physical prior").
    pub fn prior_scale(self) -> f64 {
        match self {
            Family::JointCoupling => 0.2,
            Family::JointTranslationalFlexibility => 0.05,
            Family::JointOffset => 0.05,
            Family::SupportFlexibility => 0.1,
            Family::MemberStiffnessError => 0.1,
            Family::ShearDeformation => 0.1,
            Family::LoadScale => 0.05,
            Family::LoadError => 0.05,
            Family::SensorGain => 0.05,
            Family::SensorBias => 1.0,
            Family::SecondFlexibleJoint => 0.1,
            // Zone length per branch length and coupling terms per the joint's mean stiffness:
            // a welded region reaches 1-3 tube depths, 0.1-0.3 of a car-body member.
            Family::JointRegion => 0.2,
            Family::Custom => 1.0,
        }
    }
}

/// Where a candidate acts, in model terms (what [`super::transform`] needs to add it).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Site {
    /// The whole model (load scale).
    Global,
    /// One member (element id).
    Element(u64),
    /// One section (its id): every member of it.
    Section(String),
    /// Joint index in the structure.
    Joint(usize),
    /// Joint index and branch element id.
    JointBranch(usize, u64),
    /// A node that is not a joint (for a second flexible joint).
    Node(u64),
    /// The supported node.
    Support(u64),
    /// Every support together (one common compliance factor: a test-rig compliance).
    AllSupports,
    /// Load-case index in the structure.
    Case(usize),
    /// One channel (node, branch, DOF).
    Channel(DofLabel),
    /// Every channel of one kind together (rotations when true, translations when false).
    ChannelGroup(bool),
    /// A user effect: no model transformation, first-order only.
    Custom,
}

/// One candidate: a family at a location with its raw sensitivities (readings x q).
#[derive(Debug, Clone)]
pub struct Candidate {
    /// The effect family.
    pub family: Family,
    /// Where it acts, in model terms.
    pub site: Site,
    /// The location label of the report.
    pub location: String,
    /// Nodes the candidate sits at (for localization and drawing).
    pub nodes: Vec<u64>,
    /// The names of its parameters d, one per column of `C`.
    pub names: Vec<String>,
    /// dh/dd, one row per reading, unwhitened.
    pub C: Mat<f64>,
}
