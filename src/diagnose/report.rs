//! The diagnosis report (`flexjoint.diagnosis/1`, schema in docs/diagnosis.md): the typed
//! rows every stage contributes, and the guard that no number in it is silently made up
//! (NaN or infinity is written as null and listed in `undefined`).
#![allow(non_snake_case)]

use super::adapt::{Fitted, RefitRecord};
use super::refit::HeldOut;
use crate::identify::Estimate;
use serde::Serialize;
use std::collections::BTreeMap;

#[derive(Debug, Clone, Serialize)]
pub struct ReadingResidual {
    pub case: String,
    pub node: u64,
    pub branch: Option<u64>,
    pub dof: String,
    pub residual: f64,
    pub standardized: f64,
    pub redundancy: f64,
    /// Whitened residual after adaptation (equal to `residual` when nothing was adopted).
    pub residual_after: f64,
    /// The reading as measured, the model's value at the baseline estimate, and the
    /// reading's standard deviation (√ of V_m's diagonal).
    pub measured: f64,
    pub model: f64,
    pub sigma: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct GroupStat {
    pub group: String,
    pub count: usize,
    /// Mean of w² (≈ 1 without a gap).
    pub mean_square: f64,
    pub max_abs: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct RankEntry {
    pub effect: &'static str,
    pub location: String,
    pub nodes: Vec<u64>,
    pub parameters: Vec<String>,
    pub statistic: Option<f64>,
    pub rank: usize,
    pub p_raw: f64,
    pub log_p_raw: Option<f64>,
    pub p_value: f64,
    pub size: Vec<Option<f64>>,
    pub size_std: Vec<Option<f64>>,
    pub bic_change: Option<f64>,
    pub log_bayes_factor: Option<f64>,
    pub prior_scale: f64,
    /// None when its decomposition failed (never a made-up 0).
    pub unabsorbed_share_min: Option<f64>,
    pub unabsorbed_share_max: Option<f64>,
    /// Bias the effect at its expected size would induce in the joint estimates, in units of
    /// their standard deviations.
    pub joint_bias_in_std: Vec<Option<f64>>,
    pub cluster: Vec<&'static str>,
    pub cluster_members: Vec<ClusterMember>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ClusterMember {
    pub effect: &'static str,
    pub location: String,
    pub canonical_correlation: f64,
    /// How far this family reproduces the entry's fitted change ([`super::score::signature_cosine`]).
    pub signature_cosine: f64,
    /// Load cases and sensors where the two effects' fitted signatures differ most.
    pub separating_cases: Vec<String>,
    pub separating_sensors: Vec<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct FamilySummary {
    pub effect: &'static str,
    pub locations: usize,
    pub testable: usize,
    pub best_location: Option<String>,
    pub p_value: f64,
    pub p_raw: f64,
    pub log_p_raw: Option<f64>,
    /// Joint score test over all of the family's columns (null when undefined, listed in
    /// `undefined`, or not computed, with the reason in `family_statistic_not_computed`).
    pub family_statistic: Option<f64>,
    pub family_rank: Option<usize>,
    pub family_p_raw: Option<f64>,
    /// Why the whole-family test was not computed (`DiagnoseOptions::family_statistic_max_columns`);
    /// null when it was.
    pub family_statistic_not_computed: Option<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct NotTestable {
    pub effect: &'static str,
    pub location: String,
    pub reason: &'static str,
}

/// Candidates of one family left out of the screening by the sensitivity floor
/// (`DiagnoseOptions::min_sensitivity`, candidates::library).
#[derive(Debug, Clone, Serialize)]
pub struct LeftOut {
    pub effect: &'static str,
    pub count: usize,
    /// The largest τ‖L⁻¹C‖_F among them (or an upper bound of it), below the floor.
    pub largest_sensitivity: f64,
    pub reason: &'static str,
}

#[derive(Debug, Clone, Serialize)]
pub struct Step {
    pub effect: &'static str,
    pub location: String,
    /// The coarse parameterization adopted, if any (see `RefitRecord::variant`).
    pub variant: Option<&'static str>,
    /// "exact": refitted on the model with the effect written in (finite differences in the
    /// effect parameters, analytic in the joint parameters).
    pub method: &'static str,
    pub chi2_before: f64,
    pub chi2_after: f64,
    pub chi2_drop: f64,
    /// The screening's score statistic that predicted the drop.
    pub score_statistic: Option<f64>,
    pub share_of_excess_explained: Option<f64>,
    pub fitted_size: Vec<f64>,
    pub fitted: Vec<Fitted>,
    pub joint_shift_in_std: BTreeMap<String, Option<f64>>,
    pub loo_before: Option<HeldOut>,
    pub loo_after: Option<HeldOut>,
    pub p_value_after: f64,
    pub lr_p_value: Option<f64>,
    pub bic: Option<f64>,
    pub converged: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct Shrinkage {
    pub steps: Vec<Step>,
    pub chi2_initial: f64,
    pub chi2_final: f64,
    pub dof_final: usize,
    pub p_value_final: f64,
    pub accepted: bool,
    pub share_of_excess_explained: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// Family name, "none" or "unidentified".
    pub effect: String,
    /// "none", "identified" (the adapted fit passes the χ² test and predicts held-out cases
    /// at the noise level), "partly_explained" (by `effect`, `share` of the excess misfit) or
    /// "unidentified" (detected, not explained by the library; localized).
    pub status: &'static str,
    pub share: Option<f64>,
    pub cluster: Vec<&'static str>,
    /// Why each family of the cluster other than the verdict's is there: an exact refit as
    /// good (within `cluster_chi2`), or first-order collinearity (`collinear_correlation`,
    /// with the principal angle), or a failed refit of a first-order neighbour.
    pub cluster_reasons: Vec<String>,
    pub location: Option<String>,
    /// The adopted effect's coarse parameterization, if any ("modulus only", ...).
    pub variant: Option<&'static str>,
    pub localized_near: Vec<u64>,
    pub adopted: Vec<String>,
    /// For the adopted effect and each other family of the cluster: the one added channel or
    /// load case that would tell them apart best ([`super::separate`]).
    pub separators: Vec<super::separate::Separator>,
}

/// The diagnosis report (JSON schema in docs/diagnosis.md).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub format: &'static str,
    pub gap_detected: bool,
    pub alpha: f64,
    pub chi2: f64,
    pub dof: usize,
    pub p_value: f64,
    pub screening_p_value: f64,
    pub joint_parameters: BTreeMap<String, (f64, Option<f64>)>,
    /// Joint estimates and standard deviations after adaptation (value, std), by the
    /// adapted model's names (a coupled or added joint has its own).
    pub joint_parameters_after: BTreeMap<String, (f64, Option<f64>)>,
    /// Per joint parameter, before and after adaptation: `at_bound`, `poorly_determined`,
    /// `not_determined` (an empty list for a well-determined interior estimate).
    pub joint_flags: BTreeMap<String, Vec<&'static str>>,
    pub joint_flags_after: BTreeMap<String, Vec<&'static str>>,
    pub readings: Vec<ReadingResidual>,
    pub per_sensor: Vec<GroupStat>,
    pub per_node: Vec<GroupStat>,
    pub per_case: Vec<GroupStat>,
    pub per_type: Vec<GroupStat>,
    pub families: Vec<FamilySummary>,
    pub ranking: Vec<RankEntry>,
    pub not_testable: Vec<NotTestable>,
    /// The sensitivity floor applied and, per family, the candidates it left out.
    pub min_sensitivity: f64,
    pub left_out: Vec<LeftOut>,
    pub verdict: Verdict,
    pub shrinkage: Shrinkage,
    /// Every exact refit tried, with its status and reason when it failed.
    pub refits: Vec<RefitRecord>,
    /// The model with every adopted effect written in and its joints at the final estimate.
    pub adapted_model: Option<crate::frame::model::Model>,
    /// Findings about the baseline fit itself (a spring run to its bound, no convergence).
    pub notes: Vec<String>,
    /// Report fields whose value came out NaN or infinite and is written as null.
    pub undefined: Vec<String>,
    pub monte_carlo_draws: usize,
    /// What the report page draws (members' localization statistic, adopted sites, deflected
    /// shapes): [`super::view`].
    pub view: super::view::View,
}

/// Report fields that came out NaN or infinite: written as null and listed by name.
#[derive(Default)]
pub struct Undefined(std::cell::RefCell<Vec<String>>);

impl Undefined {
    pub fn check(&self, what: impl FnOnce() -> String, x: f64) -> Option<f64> {
        if x.is_finite() {
            Some(x)
        } else {
            self.0.borrow_mut().push(what());
            None
        }
    }
}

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
