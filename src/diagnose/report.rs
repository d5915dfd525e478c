//! The diagnosis report (`flexjoint.diagnosis/1`, schema in docs/diagnosis.md): the typed
//! rows every stage contributes, and the guard that no number in it is silently made up
//! (NaN or infinity is written as null and listed in `undefined`).
#![allow(non_snake_case)]

use super::adapt::{Fitted, RefitRecord};
use super::refit::HeldOut;
use crate::identify::Estimate;
use serde::Serialize;
use std::collections::BTreeMap;

/// One row of `readings`: a reading's residual at the baseline estimate and after adaptation.
#[derive(Debug, Clone, Serialize)]
pub struct ReadingResidual {
    /// The load case the reading belongs to.
    pub case: String,
    /// The node the reading is taken at.
    pub node: u64,
    /// The branch (member) of a rotation read at a joint; None for a node reading.
    pub branch: Option<u64>,
    /// The DOF read (`ux` ... `rz`, its `Dof` name).
    pub dof: String,
    /// Whitened residual r_i = (L⁻¹(y − h(k̂)))_i at the baseline estimate.
    pub residual: f64,
    /// Standardized residual w_i = r_i/√M_ii.
    pub standardized: f64,
    /// The reading's redundancy M_ii (diagonal of the residual projector M = I − J(JᵀJ)⁻¹Jᵀ).
    pub redundancy: f64,
    /// Whitened residual after adaptation (equal to `residual` when nothing was adopted).
    pub residual_after: f64,
    /// The reading as measured (m for a translation, rad for a rotation).
    pub measured: f64,
    /// The model's value of the reading at the baseline estimate k̂ (m or rad, as the reading).
    pub model: f64,
    /// The reading's standard deviation, √ of V_m's diagonal (m or rad, as the reading).
    pub sigma: f64,
}

/// Statistics of the standardized residuals w of one group (a sensor, node, load case or reading
/// type).
#[derive(Debug, Clone, Serialize)]
pub struct GroupStat {
    /// The group's key (sensor, node, case or reading type).
    pub group: String,
    /// Number of readings in the group.
    pub count: usize,
    /// Mean of w² (≈ 1 without a gap).
    pub mean_square: f64,
    /// Largest |w| in the group.
    pub max_abs: f64,
}

/// One screened candidate of the ranking: its score (Rao) test, expected size and first-order
/// cluster.
#[derive(Debug, Clone, Serialize)]
pub struct RankEntry {
    /// Family name (`Family::name`).
    pub effect: &'static str,
    /// The candidate's location label (a joint, member, section, node, case or channel).
    pub location: String,
    /// The nodes the candidate acts at (for localization).
    pub nodes: Vec<u64>,
    /// The names of the candidate's parameters d, in the order of `size`.
    pub parameters: Vec<String>,
    /// Score statistic T = sᵀF⁺s; None when undefined (listed in `undefined`).
    pub statistic: Option<f64>,
    /// The rank of F = CᵀMC, the test's degrees of freedom.
    pub rank: usize,
    /// Uncalibrated p of T against χ²(rank).
    pub p_raw: f64,
    /// ln of `p_raw`, computed past underflow (breaks ties at the calibrated p's floor); None when
    /// undefined.
    pub log_p_raw: Option<f64>,
    /// Family-wise p calibrated by Monte Carlo over the whole library (floor 1/(draws + 1)).
    pub p_value: f64,
    /// Expected size of each parameter, F⁺s (dimensionless, as the family's parameters); None where
    /// undefined.
    pub size: Vec<Option<f64>>,
    /// Standard deviation of each entry of `size`, from F⁺; None where undefined.
    pub size_std: Vec<Option<f64>>,
    /// BIC change −T + rank·ln n of adding the candidate; None when undefined.
    pub bic_change: Option<f64>,
    /// Log Bayes factor under the Gaussian prior d ~ N(0, `prior_scale`²) on the linearized model;
    /// None when undefined.
    pub log_bayes_factor: Option<f64>,
    /// The family's prior standard deviation τ of each parameter (dimensionless).
    pub prior_scale: f64,
    /// None when its decomposition failed (never a made-up 0).
    pub unabsorbed_share_min: Option<f64>,
    /// Largest eigenvalue of (CᵀC)⁻¹F (see `unabsorbed_share_min`).
    pub unabsorbed_share_max: Option<f64>,
    /// Bias the effect at its expected size would induce in the joint estimates, in units of
    /// their standard deviations.
    pub joint_bias_in_std: Vec<Option<f64>>,
    /// Names of the families in the candidate's first-order cluster, its own first.
    pub cluster: Vec<&'static str>,
    /// The other families of the cluster (best locations with canonical correlation ≥
    /// `cluster_threshold`).
    pub cluster_members: Vec<ClusterMember>,
}

/// Another family's best location that the design cannot separate from a ranking entry.
#[derive(Debug, Clone, Serialize)]
pub struct ClusterMember {
    /// Family name of the member.
    pub effect: &'static str,
    /// Location label of that family's best location.
    pub location: String,
    /// Canonical correlation of the two candidates' projected signals (largest singular value of
    /// the product of their orthonormal bases).
    pub canonical_correlation: f64,
    /// How far this family reproduces the entry's fitted change ([`super::score::signature_cosine`]).
    pub signature_cosine: f64,
    /// Load cases where the two effects' fitted signatures differ most (at most three).
    pub separating_cases: Vec<String>,
    /// Sensors where the two effects' fitted signatures differ most (at most three).
    pub separating_sensors: Vec<String>,
}

/// One family's screening summary (`families` in the report).
#[derive(Debug, Clone, Serialize)]
pub struct FamilySummary {
    /// Family name.
    pub effect: &'static str,
    /// Number of locations (candidates) of the family screened.
    pub locations: usize,
    /// How many of them are testable (neither without sensitivity nor absorbed by the joints).
    pub testable: usize,
    /// Location of the family's best candidate; None when none is testable.
    pub best_location: Option<String>,
    /// Calibrated family-wise p of the best location.
    pub p_value: f64,
    /// Uncalibrated p of the best location's score test.
    pub p_raw: f64,
    /// ln of `p_raw`, past underflow; None when undefined.
    pub log_p_raw: Option<f64>,
    /// Joint score test over all of the family's columns (null when undefined, listed in
    /// `undefined`, or not computed, with the reason in `family_statistic_not_computed`).
    pub family_statistic: Option<f64>,
    /// Rank of the whole-family test; None when not computed.
    pub family_rank: Option<usize>,
    /// Uncalibrated p of the whole-family test; None when not computed or undefined.
    pub family_p_raw: Option<f64>,
    /// Why the whole-family test was not computed (`DiagnoseOptions::family_statistic_max_columns`);
    /// null when it was.
    pub family_statistic_not_computed: Option<String>,
}

/// A candidate the design cannot test (no sensitivity at the sensors, or absorbed by the joint
/// parameters).
#[derive(Debug, Clone, Serialize)]
pub struct NotTestable {
    /// Family name.
    pub effect: &'static str,
    /// Location label.
    pub location: String,
    /// Why it cannot be tested.
    pub reason: &'static str,
}

/// Candidates of one family left out of the screening by the sensitivity floor
/// (`DiagnoseOptions::min_sensitivity`, candidates::library).
#[derive(Debug, Clone, Serialize)]
pub struct LeftOut {
    /// Family name.
    pub effect: &'static str,
    /// Number of the family's candidates left out.
    pub count: usize,
    /// The largest τ‖L⁻¹C‖_F among them (or an upper bound of it), below the floor.
    pub largest_sensitivity: f64,
    /// Why they were left out (below the sensitivity floor).
    pub reason: &'static str,
}

/// One adoption step: an adopted effect, measured by its exact refit on the model with the effect
/// written in.
#[derive(Debug, Clone, Serialize)]
pub struct Step {
    /// Family name of the adopted effect.
    pub effect: &'static str,
    /// Location label of the adopted effect.
    pub location: String,
    /// The coarse parameterization adopted, if any (see `RefitRecord::variant`).
    pub variant: Option<&'static str>,
    /// "exact": refitted on the model with the effect written in (finite differences in the
    /// effect parameters, analytic in the joint parameters).
    pub method: &'static str,
    /// χ² before this step (the baseline's, or the previous step's refit).
    pub chi2_before: f64,
    /// χ² of this step's exact refit.
    pub chi2_after: f64,
    /// `chi2_before − chi2_after`.
    pub chi2_drop: f64,
    /// The screening's score statistic that predicted the drop.
    pub score_statistic: Option<f64>,
    /// This step's drop as a share of the baseline's excess misfit χ² − dof; None when there is no
    /// excess.
    pub share_of_excess_explained: Option<f64>,
    /// The fitted effect parameters' values (`fitted[].value`, in their physical units).
    pub fitted_size: Vec<f64>,
    /// The fitted effect parameters with std and unit.
    pub fitted: Vec<Fitted>,
    /// Shift of each joint parameter (by name) from the previous step's estimate, in units of its
    /// previous std; None when undefined.
    pub joint_shift_in_std: BTreeMap<String, Option<f64>>,
    /// Held-out (leave-one-load-case-out) error before this step; None when not computed.
    pub loo_before: Option<HeldOut>,
    /// Held-out error after this step; None when not computed.
    pub loo_after: Option<HeldOut>,
    /// p-value of this step's refit's χ² test (χ² on its dof).
    pub p_value_after: f64,
    /// Likelihood-ratio p of the refit's χ² drop against χ²(added parameters) (the refit
    /// record's `lr_p_value`).
    pub lr_p_value: Option<f64>,
    /// BIC of the refit (the refit record's `bic`).
    pub bic: Option<f64>,
    /// Whether the refit's driver certified first-order optimality and the joint fit at the end
    /// converged.
    pub converged: bool,
}

/// How far the gap shrinks as effects are adopted.
#[derive(Debug, Clone, Serialize)]
pub struct Shrinkage {
    /// One step per adopted effect, in order.
    pub steps: Vec<Step>,
    /// χ² of the baseline fit.
    pub chi2_initial: f64,
    /// χ² after the last adopted effect (the baseline's when none was adopted).
    pub chi2_final: f64,
    /// Degrees of freedom of the final fit.
    pub dof_final: usize,
    /// p-value of the final fit's χ² test.
    pub p_value_final: f64,
    /// Whether the final fit passes the χ² test at α.
    pub accepted: bool,
    /// Share of the baseline's excess misfit χ² − dof explained by all steps; None when there is no
    /// excess.
    pub share_of_excess_explained: Option<f64>,
}

/// How far the verdict explains the gap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum VerdictStatus {
    /// No gap detected.
    None,
    /// The adapted fit passes the χ² test and predicts held-out cases at the noise level.
    Identified,
    /// The verdict's effect explains `share` of the excess misfit, at least
    /// `partial_share`, but the adapted fit fails the χ² test or the held-out cases.
    PartlyExplained,
    /// Detected, not explained by the library (localized only).
    Unidentified,
}

impl VerdictStatus {
    /// The status's name (as the report's JSON writes it).
    pub fn name(self) -> &'static str {
        match self {
            VerdictStatus::None => "none",
            VerdictStatus::Identified => "identified",
            VerdictStatus::PartlyExplained => "partly_explained",
            VerdictStatus::Unidentified => "unidentified",
        }
    }
}

/// The diagnosis's answer: which effect, how well it explains the gap, and what cannot be told
/// apart from it.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// Family name, "none" or "unidentified".
    pub effect: String,
    /// How far the verdict's effect explains the gap ([`VerdictStatus`]; JSON: its snake_case
    /// name).
    pub status: VerdictStatus,
    /// Share of the excess misfit explained by the adopted effects; None when nothing was adopted
    /// or there is no excess.
    pub share: Option<f64>,
    /// Families the data cannot tell apart from the verdict's (its own included).
    pub cluster: Vec<&'static str>,
    /// Why each family of the cluster other than the verdict's is there: an exact refit as
    /// good (within `cluster_chi2`), or first-order collinearity (`collinear_correlation`,
    /// with the principal angle), or a failed refit of a first-order neighbour.
    pub cluster_reasons: Vec<String>,
    /// Location label of the first adopted effect; None when nothing was adopted.
    pub location: Option<String>,
    /// The adopted effect's coarse parameterization, if any ("modulus only", ...).
    pub variant: Option<&'static str>,
    /// Node ids the gap is localized near: the adopted effects' nodes, or, without them, the two
    /// nodes with the largest mean squared standardized residual (empty without a gap).
    pub localized_near: Vec<u64>,
    /// Labels of every adopted effect, in order of adoption.
    pub adopted: Vec<String>,
    /// For the adopted effect and each other family of the cluster: the one added channel or
    /// load case that would tell them apart best ([`super::separate`]).
    pub separators: Vec<super::separate::Separator>,
}

/// The diagnosis report (JSON schema in docs/diagnosis.md).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Report format tag, `flexjoint.diagnosis/1`.
    pub format: &'static str,
    /// Whether a gap is detected: the smaller of the χ² p and `screening_p_value` is under α/2.
    pub gap_detected: bool,
    /// Significance level α of the tests.
    pub alpha: f64,
    /// χ² of the baseline fit.
    pub chi2: f64,
    /// Degrees of freedom of the baseline fit's χ² (readings less the parameters fitted).
    pub dof: usize,
    /// p-value of the baseline's global χ² test.
    pub p_value: f64,
    /// Calibrated family-wise p of the best screened candidate.
    pub screening_p_value: f64,
    /// Joint estimates and standard deviations at the baseline (value, std) by parameter name; a
    /// std None when undefined.
    pub joint_parameters: BTreeMap<String, (f64, Option<f64>)>,
    /// Joint estimates and standard deviations after adaptation (value, std), by the
    /// adapted model's names (a coupled or added joint has its own).
    pub joint_parameters_after: BTreeMap<String, (f64, Option<f64>)>,
    /// Per joint parameter, before and after adaptation: `at_bound`, `poorly_determined`,
    /// `not_determined` (an empty list for a well-determined interior estimate).
    pub joint_flags: BTreeMap<String, Vec<&'static str>>,
    /// `joint_flags` after adaptation, by the adapted model's names.
    pub joint_flags_after: BTreeMap<String, Vec<&'static str>>,
    /// One row per reading.
    pub readings: Vec<ReadingResidual>,
    /// Standardized-residual statistics per sensor (channel).
    pub per_sensor: Vec<GroupStat>,
    /// Standardized-residual statistics per node.
    pub per_node: Vec<GroupStat>,
    /// Standardized-residual statistics per load case.
    pub per_case: Vec<GroupStat>,
    /// Standardized-residual statistics per reading type.
    pub per_type: Vec<GroupStat>,
    /// Per family, its screening summary.
    pub families: Vec<FamilySummary>,
    /// The `ranking_top` best candidates and each family's best, in order of evidence.
    pub ranking: Vec<RankEntry>,
    /// Candidates the design cannot test, with the reason.
    pub not_testable: Vec<NotTestable>,
    /// The sensitivity floor t applied (`DiagnoseOptions::min_sensitivity`; 0 keeps every
    /// candidate).
    pub min_sensitivity: f64,
    /// Per family, the candidates the sensitivity floor left out.
    pub left_out: Vec<LeftOut>,
    /// The verdict.
    pub verdict: Verdict,
    /// How far the gap shrinks with the adopted effects.
    pub shrinkage: Shrinkage,
    /// Every exact refit tried, with its status and reason when it failed.
    pub refits: Vec<RefitRecord>,
    /// The model with every adopted effect written in and its joints at the final estimate.
    pub adapted_model: Option<crate::frame::model::Model>,
    /// The rigid-zone baseline's notes (each `baseline: ...`), the readings' own
    /// ([`super::DiagnoseOptions::input_notes`]), then findings about the baseline fit itself (a
    /// spring run to its bound, no convergence) and failed refits.
    pub notes: Vec<String>,
    /// The joint model of the baseline, with the rigid-zone fit its zones come from
    /// ([`super::joint_baseline`]).
    pub baseline: super::joint_baseline::BaselineReport,
    /// Report fields whose value came out NaN or infinite and is written as null.
    pub undefined: Vec<String>,
    /// Monte Carlo draws used for the calibration of the screening p-values.
    pub monte_carlo_draws: usize,
    /// What the report page draws (members' localization statistic, adopted sites, deflected
    /// shapes): [`super::view`].
    pub view: super::view::View,
}

/// Report fields that came out NaN or infinite: written as null and listed by name.
#[derive(Default)]
pub struct Undefined(std::cell::RefCell<Vec<String>>);

impl Undefined {
    /// `Some(x)` when x is finite; otherwise records the field named by `what` and returns None.
    pub fn check(&self, what: impl FnOnce() -> String, x: f64) -> Option<f64> {
        if x.is_finite() {
            Some(x)
        } else {
            self.0.borrow_mut().push(what());
            None
        }
    }
}

/// The statistics (count, mean w², max |w|) of `w` grouped by `keys` (one key per entry of `w`),
/// sorted by key.
pub fn group_stats(keys: &[String], w: &[f64]) -> Vec<GroupStat> {
    let mut m: BTreeMap<&str, (usize, f64, f64)> = BTreeMap::new();
    for (k, &x) in keys.iter().zip(w) {
        let e = m.entry(k.as_str()).or_insert((0, 0.0, 0.0));
        e.0 += 1;
        e.1 += x * x;
        e.2 = e.2.max(x.abs());
    }
    m.into_iter()
        .map(|(g, (n, s, mx))| GroupStat {
            group: g.to_string(),
            count: n,
            mean_square: s / n as f64,
            max_abs: mx,
        })
        .collect()
}

impl Undefined {
    /// The fields listed so far, for the report.
    pub fn into_inner(self) -> Vec<String> {
        self.0.into_inner()
    }

    /// (value, std) per joint parameter of `est`, by name; an undefined std is null and listed
    /// under `key`.
    pub fn joint_table(&self, est: &Estimate, key: &str) -> BTreeMap<String, (f64, Option<f64>)> {
        est.names
            .iter()
            .zip(est.values.iter().zip(&est.std))
            .map(|(nm, (&v, &sd))| (nm.clone(), (v, self.check(|| format!("{key}.{nm}"), sd))))
            .collect()
    }
}
