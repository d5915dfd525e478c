//! Stage 6, the verdict from the exact refits: *identified* only when the adapted model
//! passes the χ² test and predicts left-out load cases at the noise level; otherwise
//! *partly explained* (with the share of the excess misfit) or *unidentified* (detected, not
//! explained by the library), always with the localization.

use super::refit::HeldOut;
use super::report::{Verdict, VerdictStatus};
use super::transform::Effect;
use super::DiagnoseOptions;

/// What the verdict is decided from: the detection, the adoption and its held-out error.
pub struct Inputs<'a> {
    /// Whether a gap was detected (else the verdict is `none`).
    pub gap_detected: bool,
    /// The refit pool the adopted indices refer to.
    pub pool: &'a [Effect],
    /// (pool index, refit record index) per adopted effect.
    pub adopted: &'a [(usize, usize)],
    /// Families the data cannot tell apart from the first adopted one, strongest evidence first.
    pub cluster: &'a [&'static str],
    /// Why each family of `cluster` other than the adopted one is there.
    pub cluster_reasons: &'a [String],
    /// Whether the final fit passes the χ² test at α.
    pub accepted: bool,
    /// Share of the excess misfit explained by all adopted effects; None when there is none.
    pub share_total: Option<f64>,
    /// The held-out error of the final adopted model; None without leave-one-out or adoption.
    pub loo_final: Option<&'a HeldOut>,
    /// Nodes by mean squared standardized residual, largest first.
    pub node_rank: &'a [(u64, f64)],
    /// The diagnosis options (`loo_noise_level`, `partial_share`, ...).
    pub opts: &'a DiagnoseOptions,
}

/// The [`Verdict`]: `none` without a gap, `identified` when the adapted model passes the χ² test
/// and predicts held-out cases at the noise level, else `partly_explained` or `unidentified`,
/// localized.
pub fn verdict(x: Inputs<'_>) -> Verdict {
    let residual_nodes = || x.node_rank.iter().take(2).map(|n| n.0).collect::<Vec<_>>();
    if !x.gap_detected {
        return Verdict {
            effect: "none".into(),
            status: VerdictStatus::None,
            share: None,
            cluster: vec![],
            cluster_reasons: vec![],
            location: None,
            variant: None,
            localized_near: vec![],
            adopted: vec![],
            separators: vec![],
        };
    }
    let Some(&(first, _)) = x.adopted.first() else {
        return Verdict {
            effect: "unidentified".into(),
            status: VerdictStatus::Unidentified,
            share: None,
            cluster: vec![],
            cluster_reasons: vec![],
            location: None,
            variant: None,
            localized_near: residual_nodes(),
            adopted: vec![],
            separators: vec![],
        };
    };
    let e = &x.pool[first];
    // Held-out error against its predictive covariance (noise plus the uncertainty of the
    // parameters fitted without the case); where that is not available, against the noise
    // alone, which is larger, so the test only gets stricter. Without folds (loo = false)
    // only the χ² test can decide.
    let predicts = match x.loo_final.and_then(|l| l.predictive.or(l.normalized)) {
        Some(v) => v <= x.opts.loo_noise_level,
        None => !x.opts.loo,
    };
    let share = x.share_total;
    let status = if x.accepted && predicts {
        VerdictStatus::Identified
    } else if share.is_some_and(|s| s >= x.opts.partial_share) {
        VerdictStatus::PartlyExplained
    } else {
        VerdictStatus::Unidentified
    };
    let near = {
        let mut v: Vec<u64> = x.adopted.iter().flat_map(|&(pi, _)| x.pool[pi].nodes()).collect();
        v.sort_unstable();
        v.dedup();
        if v.is_empty() {
            residual_nodes()
        } else {
            v
        }
    };
    Verdict {
        effect: if status == VerdictStatus::Unidentified {
            "unidentified".into()
        } else {
            e.family.name().to_string()
        },
        status,
        share,
        cluster: x.cluster.to_vec(),
        cluster_reasons: x.cluster_reasons.to_vec(),
        location: Some(e.location.clone()),
        variant: e.variant(),
        localized_near: near,
        adopted: x.adopted.iter().map(|&(pi, _)| x.pool[pi].label()).collect(),
        separators: vec![],
    }
}
