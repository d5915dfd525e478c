//! Stage 4, confounding: the ranking of screened candidates with their first-order clusters
//! (families whose best location has a canonical correlation at or above
//! `cluster_threshold` with the candidate: the linear scores cannot tell them apart), the
//! load cases and sensors that separate them, and the bias each would induce in the joint
//! estimates. The exact refits ([`super::adapt`]) then decide inside a cluster.
#![allow(non_snake_case)]

use super::baseline::Baseline;
use super::candidates::Library;
use super::detect::Detection;
use super::report::{ClusterMember, NotTestable, RankEntry, Undefined};
use super::score::{self, Status};
use super::screen::Screening;
use super::DiagnoseOptions;
use faer::Mat;
use std::collections::BTreeMap;

/// Bias that candidate `i` at its expected size induces in the joint estimates, in units of
/// their standard deviations: δk = J⁺ (C d̂), by least squares on the whitened Jacobian.
fn bias_in_std(
    b: &Baseline<'_>,
    det: &Detection,
    lib: &Library,
    scr: &Screening,
    i: usize,
    u: &Undefined,
) -> Vec<Option<f64>> {
    use faer::linalg::solvers::SolveLstsq;
    let sc = &scr.scored[i];
    let at = &lib.cands[i].location;
    let eff = &lib.whitened[i] * Mat::<f64>::from_fn(sc.size.len(), 1, |a, _| sc.size[a]);
    let dk = det.Jw.col_piv_qr().solve_lstsq(&eff);
    (0..b.est.values.len())
        .map(|j| {
            u.check(
                || format!("ranking.{at}.joint_bias_in_std[{j}]"),
                // A std withheld (NaN: held at a bound, not determined) leaves the bias undefined.
                dk[(j, 0)] * det.scales[j] / b.est.std[j],
            )
        })
        .collect()
}

/// The three load cases and sensors where the fitted signatures M C d̂ of candidates `a` and
/// `b` differ most: where a test would tell them apart.
fn separate(det: &Detection, scr: &Screening, a: usize, b: usize) -> (Vec<String>, Vec<String>) {
    let signature = |i: usize| -> Mat<f64> {
        let s = &scr.scored[i];
        &s.MC * Mat::<f64>::from_fn(s.size.len(), 1, |q, _| s.size[q])
    };
    let (ga, gb) = (signature(a), signature(b));
    let mut by_case: BTreeMap<String, f64> = BTreeMap::new();
    let mut by_sensor: BTreeMap<String, f64> = BTreeMap::new();
    for i in 0..det.n() {
        let d = (ga[(i, 0)] - gb[(i, 0)]).powi(2);
        *by_case.entry(det.key_case[i].clone()).or_default() += d;
        *by_sensor.entry(det.key_sensor[i].clone()).or_default() += d;
    }
    let top = |m: BTreeMap<String, f64>| {
        let mut v: Vec<(String, f64)> = m.into_iter().collect();
        v.sort_by(|x, y| y.1.total_cmp(&x.1));
        v.into_iter().take(3).map(|x| x.0).collect()
    };
    (top(by_case), top(by_sensor))
}

/// The ranking: the `ranking_top` best candidates and each family's best, in order of
/// evidence, each with its first-order cluster.
pub fn rank(
    b: &Baseline<'_>,
    lib: &Library,
    det: &Detection,
    scr: &Screening,
    opts: &DiagnoseOptions,
    u: &Undefined,
) -> Vec<RankEntry> {
    let n = det.n();
    let mut listed: Vec<usize> = scr.order.iter().copied().take(opts.ranking_top).collect();
    for &i in scr.best_of.values() {
        if !listed.contains(&i) {
            listed.push(i);
        }
    }
    listed.sort_by(|&a, &b| scr.by_evidence(a, b));
    listed
        .into_iter()
        .map(|i| {
            let sc = &scr.scored[i];
            let c = &lib.cands[i];
            let mut members = vec![];
            let mut cluster = vec![c.family.name()];
            for (&fam, &j) in &scr.best_of {
                if fam == c.family {
                    continue;
                }
                let rho = score::canonical_correlation(sc, &scr.scored[j]);
                if rho >= opts.cluster_threshold {
                    let (cs, ss) = separate(det, scr, i, j);
                    cluster.push(fam.name());
                    members.push(ClusterMember {
                        effect: fam.name(),
                        location: lib.cands[j].location.clone(),
                        canonical_correlation: rho,
                        signature_cosine: score::signature_cosine(sc, &scr.scored[j]),
                        separating_cases: cs,
                        separating_sensors: ss,
                    });
                }
            }
            let at = |what: &str| format!("ranking.{}.{what}", c.location);
            RankEntry {
                effect: c.family.name(),
                location: c.location.clone(),
                nodes: c.nodes.clone(),
                parameters: c.names.clone(),
                statistic: u.check(|| at("statistic"), sc.statistic),
                rank: sc.rank,
                p_raw: sc.p_raw,
                log_p_raw: u.check(|| at("log_p_raw"), sc.log_p),
                p_value: scr.calib[i],
                size: sc.size.iter().map(|&x| u.check(|| at("size"), x)).collect(),
                size_std: sc.size_std.iter().map(|&x| u.check(|| at("size_std"), x)).collect(),
                bic_change: u.check(|| at("bic_change"), -sc.statistic + sc.rank as f64 * (n as f64).ln()),
                log_bayes_factor: u.check(|| at("log_bayes_factor"), sc.log_bayes_factor),
                prior_scale: c.family.prior_scale(),
                unabsorbed_share_min: sc.unabsorbed.first().copied(),
                unabsorbed_share_max: sc.unabsorbed.last().copied(),
                joint_bias_in_std: bias_in_std(b, det, lib, scr, i, u),
                cluster,
                cluster_members: members,
            }
        })
        .collect()
}

/// Candidates the design cannot test, with the reason.
pub fn not_testable(lib: &Library, scr: &Screening) -> Vec<NotTestable> {
    scr.scored
        .iter()
        .filter(|x| x.status != Status::Testable)
        .map(|x| NotTestable {
            effect: lib.cands[x.index].family.name(),
            location: lib.cands[x.index].location.clone(),
            reason: match x.status {
                Status::NoSensitivity => "no sensitivity at the given sensors",
                _ => "absorbed by the joint parameters: not detectable with this design",
            },
        })
        .collect()
}

/// Per family, the first-order cluster of its first (best) ranking entry: each other family
/// with the canonical correlation of their best locations and how far it reproduces the
/// entry's fitted change ([`score::signature_cosine`]).
pub type ScreeningClusters = BTreeMap<&'static str, Vec<(&'static str, f64, f64)>>;

/// The [`ScreeningClusters`] of the ranking.
pub fn screening_clusters(ranking: &[RankEntry]) -> ScreeningClusters {
    let mut out = ScreeningClusters::new();
    for r in ranking {
        out.entry(r.effect).or_insert_with(|| {
            r.cluster_members
                .iter()
                .map(|m| (m.effect, m.canonical_correlation, m.signature_cosine))
                .collect()
        });
    }
    out
}
