//! Sim-to-real gap diagnosis (beyond the paper): where the fitted model and the
//! measurements disagree, which unmodelled effect explains it, and how far the gap shrinks
//! once that effect is added. Works in whitened form at the fitted baseline
//! (docs/diagnosis.md):
//!
//! 1. detection: the global χ² test and standardized residuals w_i = r_i / √M_ii;
//! 2. a library of candidate effects with analytic sensitivities ([`effects`]);
//! 3. score tests at the baseline, calibrated by Monte Carlo, no refit ([`score`]);
//! 4. confounding: unabsorbed shares and canonical correlations, clusters;
//! 5. adaptation with the top effect, leave-one-case-out prediction ([`adapt`]).
#![allow(non_snake_case)]

pub mod adopt;
pub mod effects;
pub mod pool;
pub mod refit;
pub mod score;
pub mod transform;
pub mod verdict;

use pool::{baseline_model, baseline_notes, refit_pool};

use crate::analysis::{factor_restricted, postprocess};
use crate::frame::Structure;
use crate::identify::{identify, Estimate, Options, Problem};
use crate::io::Reading;
use crate::stats::chi2_sf;
use crate::Error;
use effects::{Candidate, Family};
use faer::Mat;
use score::{Scored, Status};
use serde::Serialize;
use std::collections::BTreeMap;

/// Diagnosis options.
#[derive(Debug, Clone)]
pub struct DiagnoseOptions {
    /// Significance level of detection and screening.
    pub alpha: f64,
    /// Monte Carlo draws for the family-wise calibration.
    pub draws: usize,
    pub seed: u64,
    /// Most effects adopted in the adaptation loop.
    pub max_steps: usize,
    /// Canonical correlation at or above which two effects form a cluster.
    pub cluster_threshold: f64,
    /// Leave-one-load-case-out prediction errors (costs one refit per case and step).
    pub loo: bool,
    /// Restrict the library to these families (all when None).
    pub families: Option<Vec<Family>>,
    /// Candidates refitted exactly: the best of each family in the top candidate's cluster,
    /// the best `refit_top` overall, and each family's best when significant, at most this many.
    pub max_refits: usize,
    pub refit_top: usize,
    /// Exact refits whose χ² is within this of the adopted refit's form the verdict's cluster
    /// (6: a likelihood ratio e³ ≈ 20, "strong evidence" on Kass & Raftery's scale; closer than
    /// that the data cannot tell them apart).
    pub cluster_chi2: f64,
    /// Identified only when the adapted fit passes the χ² test and its leave-one-case-out
    /// normalized rms is at most this (1 is the noise level; parameter uncertainty adds a little).
    pub loo_noise_level: f64,
    /// Below identification, "partly explained" needs at least this share of the excess misfit.
    pub partial_share: f64,
    /// Ranking entries listed besides each family's best.
    pub ranking_top: usize,
}

impl Default for DiagnoseOptions {
    fn default() -> Self {
        DiagnoseOptions {
            alpha: 0.05,
            draws: 2000,
            seed: 0,
            max_steps: 3,
            cluster_threshold: 0.9,
            loo: true,
            families: None,
            max_refits: 12,
            refit_top: 5,
            cluster_chi2: 6.0,
            loo_noise_level: 1.25,
            partial_share: 0.5,
            ranking_top: 25,
        }
    }
}

impl DiagnoseOptions {
    /// The options' own checks, in the core so that a Rust caller gets the same errors.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |m: String| Err(Error::InvalidArgument(m));
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return bad(format!("alpha = {} must be in (0, 1)", self.alpha));
        }
        if self.draws < 100 {
            return bad(format!(
                "draws = {}: at least 100 Monte Carlo draws are needed",
                self.draws
            ));
        }
        if !(self.cluster_threshold > 0.0 && self.cluster_threshold <= 1.0) {
            return bad(format!(
                "cluster_threshold = {} must be in (0, 1]",
                self.cluster_threshold
            ));
        }
        for (what, v) in [
            ("cluster_chi2", self.cluster_chi2),
            ("loo_noise_level", self.loo_noise_level),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{what} = {v} must be positive and finite"));
            }
        }
        if !(0.0..=1.0).contains(&self.partial_share) {
            return bad(format!("partial_share = {} must be in [0, 1]", self.partial_share));
        }
        Ok(())
    }
}

/// The fitted baseline everything is evaluated at.
pub struct Baseline<'a> {
    pub s: &'a Structure,
    pub problem: Problem<'a>,
    pub est: Estimate,
    pub params: Vec<Vec<f64>>,
    /// Full displacements at k̂, n_dofs x n_model_cases.
    pub U: Mat<f64>,
    pub reactions: Mat<f64>,
    /// K⁻¹ e_g for every measured free DOF g (n_free x measured), from one factorization.
    measured_inverse: Mat<f64>,
    measured_dofs: Vec<usize>,
    /// Per reading: its column in `measured_inverse` (None for a fixed DOF).
    reading_slot: Vec<Option<usize>>,
    pub h: Vec<f64>,
    pub sigma: Vec<f64>,
    pub reading_dof: Vec<usize>,
    pub reading_case: Vec<usize>,
}

impl Baseline<'_> {
    /// dh/dd for each column's right-hand sides (global DOF, case, value): the readings of
    /// K⁻¹ rhs. K is symmetric, so a reading of K⁻¹ rhs is zᵀ rhs with z = K⁻¹ e_reading:
    /// `measured_inverse` holds those z for the measured DOFs (one solve per measured DOF,
    /// done once), and every candidate column then costs a sparse dot product, not a solve.
    pub fn solve_columns(&self, cols: &[Vec<(usize, usize, f64)>]) -> Mat<f64> {
        let s = self.s;
        let nc = s.n_cases();
        let nd = self.measured_dofs.len();
        let mut out = Mat::<f64>::zeros(self.h.len(), cols.len());
        let mut y = vec![0.0f64; nc * nd];
        for (q, col) in cols.iter().enumerate() {
            y.iter_mut().for_each(|v| *v = 0.0);
            for &(g, c, v) in col {
                if let Some(a) = s.free_index[g] {
                    for d in 0..nd {
                        y[c * nd + d] += self.measured_inverse[(a, d)] * v;
                    }
                }
            }
            for i in 0..self.h.len() {
                if let Some(d) = self.reading_slot[i] {
                    out[(i, q)] = y[self.reading_case[i] * nd + d];
                }
            }
        }
        out
    }
}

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
    /// Joint score test over all of the family's columns.
    pub family_statistic: Option<f64>,
    pub family_rank: usize,
    pub family_p_raw: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct NotTestable {
    pub effect: &'static str,
    pub location: String,
    pub reason: &'static str,
}

#[derive(Debug, Clone, Serialize)]
pub struct Step {
    pub effect: &'static str,
    pub location: String,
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
    pub fitted: Vec<adopt::Fitted>,
    pub joint_shift_in_std: BTreeMap<String, Option<f64>>,
    pub loo_before: Option<refit::HeldOut>,
    pub loo_after: Option<refit::HeldOut>,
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
    pub location: Option<String>,
    pub localized_near: Vec<u64>,
    pub adopted: Vec<String>,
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
    pub readings: Vec<ReadingResidual>,
    pub per_sensor: Vec<GroupStat>,
    pub per_node: Vec<GroupStat>,
    pub per_case: Vec<GroupStat>,
    pub per_type: Vec<GroupStat>,
    pub families: Vec<FamilySummary>,
    pub ranking: Vec<RankEntry>,
    pub not_testable: Vec<NotTestable>,
    pub verdict: Verdict,
    pub shrinkage: Shrinkage,
    /// Every exact refit tried, with its status and reason when it failed.
    pub refits: Vec<adopt::RefitRecord>,
    /// The model with every adopted effect written in and its joints at the final estimate.
    pub adapted_model: Option<crate::frame::model::Model>,
    /// Findings about the baseline fit itself (a spring run to its bound, no convergence).
    pub notes: Vec<String>,
    /// Report fields whose value came out NaN or infinite and is written as null.
    pub undefined: Vec<String>,
    pub monte_carlo_draws: usize,
}

/// Report fields that came out NaN or infinite: written as null and listed by name.
#[derive(Default)]
struct Undefined(std::cell::RefCell<Vec<String>>);

impl Undefined {
    fn check(&self, what: impl FnOnce() -> String, x: f64) -> Option<f64> {
        if x.is_finite() {
            Some(x)
        } else {
            self.0.borrow_mut().push(what());
            None
        }
    }
}

fn group_stats(keys: &[String], w: &[f64]) -> Vec<GroupStat> {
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

/// Run the diagnosis. `extra` adds user-defined candidates (family `Custom`).
pub fn diagnose(
    s: &Structure,
    readings: &[Reading],
    V_m: Option<Mat<f64>>,
    initial: Option<Vec<Vec<f64>>>,
    extra: Vec<Candidate>,
    opts: &DiagnoseOptions,
) -> Result<Report, Error> {
    opts.validate()?;
    let undefined = Undefined::default();
    let V_in = V_m.clone();
    let problem = Problem::new(s, readings, V_m)?;
    let init = initial.unwrap_or_else(|| s.nominal_parameters());
    let est = identify(&problem, &init, &Options::default())?;
    let params = problem.split(&est.values);
    // Full solution at k̂ (all model cases), one factorization reused for every candidate.
    let mut t = s.structure_triplets();
    t.extend(s.joint_triplets(&params));
    let llt = factor_restricted(s, s.n_free(), &t, &s.free_index, &s.free)?;
    let nc = s.n_cases();
    let mut rhs = Mat::<f64>::from_fn(s.n_free(), nc, |a, c| s.F[(s.free[a], c)]);
    llt.solve_in_place(rhs.as_mut());
    let mut U = Mat::<f64>::zeros(s.n_dofs(), nc);
    for (a, &g) in s.free.iter().enumerate() {
        for c in 0..nc {
            U[(g, c)] = rhs[(a, c)];
        }
    }
    let sol = postprocess(s, &params, U);
    let reading_dof: Vec<usize> = readings
        .iter()
        .map(|r| s.dof_of("reading", &r.label))
        .collect::<Result<_, _>>()?;
    let reading_case: Vec<usize> = readings
        .iter()
        .map(|r| s.case_names.iter().position(|c| *c == r.case).expect("checked"))
        .collect();
    let h: Vec<f64> = reading_dof
        .iter()
        .zip(&reading_case)
        .map(|(&g, &c)| sol.U[(g, c)])
        .collect();
    let L = &problem.L;
    let sigma: Vec<f64> = (0..readings.len())
        .map(|i| (0..=i).map(|j| L[(i, j)] * L[(i, j)]).sum::<f64>().sqrt())
        .collect();
    // z = K⁻¹ e_g for each measured free DOF: the only solves the whole library needs.
    let mut measured_dofs: Vec<usize> = reading_dof
        .iter()
        .copied()
        .filter(|&g| s.free_index[g].is_some())
        .collect();
    measured_dofs.sort_unstable();
    measured_dofs.dedup();
    let mut measured_inverse = Mat::<f64>::zeros(s.n_free(), measured_dofs.len());
    for (d, &g) in measured_dofs.iter().enumerate() {
        measured_inverse[(s.free_index[g].expect("free"), d)] = 1.0;
    }
    if !measured_dofs.is_empty() {
        llt.solve_in_place(measured_inverse.as_mut());
    }
    let reading_slot = reading_dof
        .iter()
        .map(|g| measured_dofs.binary_search(g).ok())
        .collect();
    let base = Baseline {
        s,
        problem,
        est,
        params,
        U: sol.U,
        reactions: sol.reactions,
        measured_inverse,
        measured_dofs,
        reading_slot,
        h,
        sigma,
        reading_dof,
        reading_case,
    };
    let n = readings.len();
    let p = base.est.values.len();

    // 1. Detection.
    let crate::identify::covariance::WhitenedJacobian { Js: Jw, scales: sc, .. } =
        crate::identify::covariance::whitened_scaled_jacobian(&base.problem, &base.est.values)?;
    let Q = score::projector_basis(&Jw);
    let r = Mat::<f64>::from_fn(n, 1, |i, _| base.est.residuals[i]);
    let chi2 = base.est.chi2;
    let dof = base.est.dof;
    let p_value = chi2_sf(chi2, dof);
    let redundancy: Vec<f64> = (0..n)
        .map(|i| (1.0 - (0..Q.ncols()).map(|j| Q[(i, j)] * Q[(i, j)]).sum::<f64>()).max(1e-12))
        .collect();
    let w: Vec<f64> = (0..n).map(|i| r[(i, 0)] / redundancy[i].sqrt()).collect();
    let rd = |i: usize| &readings[i];
    let key_sensor: Vec<String> = (0..n).map(|i| rd(i).label.to_string()).collect();
    let key_node: Vec<String> = (0..n).map(|i| format!("node {}", rd(i).label.node)).collect();
    let key_case: Vec<String> = (0..n).map(|i| rd(i).case.clone()).collect();
    let key_type: Vec<String> = (0..n)
        .map(|i| {
            if rd(i).label.dof.is_rotation() {
                "rotation".into()
            } else {
                "translation".into()
            }
        })
        .collect();

    // 2-3. Library and screening.
    let mut cands = effects::enumerate(&base);
    cands.extend(extra);
    if let Some(fams) = &opts.families {
        cands.retain(|c| fams.contains(&c.family) || c.family == Family::Custom);
    }
    let whitened: Vec<Mat<f64>> = cands.iter().map(|c| score::whiten(c, &base.problem)).collect();
    let screen = |Q: &Mat<f64>, r: &Mat<f64>, seed: u64| -> (Vec<Scored>, Vec<f64>) {
        let scored: Vec<Scored> = whitened
            .iter()
            .enumerate()
            .map(|(i, Cw)| score::score(i, Cw, Q, r, cands[i].family.prior_scale()))
            .collect();
        let null = score::null_min_p(&scored, Q, n, opts.draws, seed);
        (scored, null)
    };
    let (scored, null) = screen(&Q, &r, opts.seed);
    let calib: Vec<f64> = scored
        .iter()
        .map(|x| {
            if x.status == Status::Testable {
                score::calibrated(x.p_raw, &null)
            } else {
                1.0
            }
        })
        .collect();
    let mut order: Vec<usize> = (0..scored.len())
        .filter(|&i| scored[i].status == Status::Testable)
        .collect();
    order.sort_by(|&a, &b| {
        calib[a]
            .total_cmp(&calib[b])
            .then(scored[a].log_p.total_cmp(&scored[b].log_p))
    });
    let screening_p_value = order.first().map(|&i| calib[i]).unwrap_or(1.0);

    // Families.
    let mut families = vec![];
    let mut best_of: BTreeMap<Family, usize> = BTreeMap::new();
    for fam in Family::ALL.iter().chain([Family::Custom].iter()) {
        let idx: Vec<usize> = (0..cands.len()).filter(|&i| cands[i].family == *fam).collect();
        if idx.is_empty() {
            continue;
        }
        let test: Vec<usize> = idx
            .iter()
            .copied()
            .filter(|&i| scored[i].status == Status::Testable)
            .collect();
        let best = test
            .iter()
            .copied()
            .min_by(|&a, &b| scored[a].log_p.total_cmp(&scored[b].log_p));
        if let Some(b) = best {
            best_of.insert(*fam, b);
        }
        // Whole-family joint test (columns of every location stacked).
        let (fs, fr, fp) = if test.is_empty() {
            (0.0, 0, 1.0)
        } else {
            let q: usize = test.iter().map(|&i| whitened[i].ncols()).sum();
            let mut Cf = Mat::<f64>::zeros(n, q);
            let mut off = 0;
            for &i in &test {
                Cf.as_mut()
                    .submatrix_mut(0, off, n, whitened[i].ncols())
                    .copy_from(whitened[i].as_ref());
                off += whitened[i].ncols();
            }
            let sc = score::score(usize::MAX, &Cf, &Q, &r, fam.prior_scale());
            (sc.statistic, sc.rank, sc.p_raw)
        };
        families.push(FamilySummary {
            effect: fam.name(),
            locations: idx.len(),
            testable: test.len(),
            best_location: best.map(|b| cands[b].location.clone()),
            p_value: best.map(|b| calib[b]).unwrap_or(1.0),
            p_raw: best.map(|b| scored[b].p_raw).unwrap_or(1.0),
            log_p_raw: best
                .and_then(|b| undefined.check(|| format!("families.{}.log_p_raw", fam.name()), scored[b].log_p)),
            family_statistic: undefined.check(|| format!("families.{}.family_statistic", fam.name()), fs),
            family_rank: fr,
            family_p_raw: fp,
        });
    }
    families.sort_by(|a, b| {
        let lp = |x: &FamilySummary| x.log_p_raw.unwrap_or(f64::INFINITY);
        a.p_value.total_cmp(&b.p_value).then(lp(a).total_cmp(&lp(b)))
    });

    // 4. Ranking with clusters.
    let scale_k = sc.clone();
    let bias_in_std = |sc: &Scored, Cw: &Mat<f64>, at: &str| -> Vec<Option<f64>> {
        use faer::linalg::solvers::SolveLstsq;
        let eff = Cw * Mat::<f64>::from_fn(sc.size.len(), 1, |i, _| sc.size[i]);
        let dk = Jw.col_piv_qr().solve_lstsq(&eff);
        (0..p)
            .map(|j| {
                undefined.check(
                    || format!("ranking.{at}.joint_bias_in_std[{j}]"),
                    dk[(j, 0)] * scale_k[j] / base.est.std[j].max(1e-300),
                )
            })
            .collect()
    };
    let signature = |i: usize| -> Mat<f64> {
        &scored[i].MC * Mat::<f64>::from_fn(scored[i].size.len(), 1, |a, _| scored[i].size[a])
    };
    let separate = |a: usize, b: usize| -> (Vec<String>, Vec<String>) {
        let (ga, gb) = (signature(a), signature(b));
        let mut by_case: BTreeMap<String, f64> = BTreeMap::new();
        let mut by_sensor: BTreeMap<String, f64> = BTreeMap::new();
        for i in 0..n {
            let d = (ga[(i, 0)] - gb[(i, 0)]).powi(2);
            *by_case.entry(key_case[i].clone()).or_default() += d;
            *by_sensor.entry(key_sensor[i].clone()).or_default() += d;
        }
        let top = |m: BTreeMap<String, f64>| {
            let mut v: Vec<(String, f64)> = m.into_iter().collect();
            v.sort_by(|x, y| y.1.total_cmp(&x.1));
            v.into_iter().take(3).map(|x| x.0).collect()
        };
        (top(by_case), top(by_sensor))
    };
    let mut ranking = vec![];
    let mut listed: Vec<usize> = order.iter().copied().take(opts.ranking_top).collect();
    for &b in best_of.values() {
        if !listed.contains(&b) {
            listed.push(b);
        }
    }
    listed.sort_by(|&a, &b| {
        calib[a]
            .total_cmp(&calib[b])
            .then(scored[a].log_p.total_cmp(&scored[b].log_p))
    });
    for &i in &listed {
        let sc = &scored[i];
        let c = &cands[i];
        let mut members = vec![];
        let mut cluster = vec![c.family.name()];
        for (&fam, &j) in &best_of {
            if fam == c.family {
                continue;
            }
            let rho = score::canonical_correlation(sc, &scored[j]);
            if rho >= opts.cluster_threshold {
                let (cs, ss) = separate(i, j);
                cluster.push(fam.name());
                members.push(ClusterMember {
                    effect: fam.name(),
                    location: cands[j].location.clone(),
                    canonical_correlation: rho,
                    separating_cases: cs,
                    separating_sensors: ss,
                });
            }
        }
        ranking.push(RankEntry {
            effect: c.family.name(),
            location: c.location.clone(),
            nodes: c.nodes.clone(),
            parameters: c.names.clone(),
            statistic: undefined.check(|| format!("ranking.{}.statistic", c.location), sc.statistic),
            rank: sc.rank,
            p_raw: sc.p_raw,
            log_p_raw: undefined.check(|| format!("ranking.{}.log_p_raw", c.location), sc.log_p),
            p_value: calib[i],
            size: sc
                .size
                .iter()
                .map(|&x| undefined.check(|| format!("ranking.{}.size", c.location), x))
                .collect(),
            size_std: sc
                .size_std
                .iter()
                .map(|&x| undefined.check(|| format!("ranking.{}.size_std", c.location), x))
                .collect(),
            bic_change: undefined.check(
                || format!("ranking.{}.bic_change", c.location),
                -sc.statistic + sc.rank as f64 * (n as f64).ln(),
            ),
            log_bayes_factor: undefined.check(
                || format!("ranking.{}.log_bayes_factor", c.location),
                sc.log_bayes_factor,
            ),
            prior_scale: c.family.prior_scale(),
            unabsorbed_share_min: sc.unabsorbed.first().copied(),
            unabsorbed_share_max: sc.unabsorbed.last().copied(),
            joint_bias_in_std: bias_in_std(sc, &whitened[i], &c.location),
            cluster,
            cluster_members: members,
        });
    }
    let not_testable = scored
        .iter()
        .filter(|x| x.status != Status::Testable)
        .map(|x| NotTestable {
            effect: cands[x.index].family.name(),
            location: cands[x.index].location.clone(),
            reason: match x.status {
                Status::NoSensitivity => "no sensitivity at the given sensors",
                _ => "absorbed by the joint parameters: not detectable with this design",
            },
        })
        .collect();

    let gap_detected = p_value.min(screening_p_value) < opts.alpha / 2.0;

    // 5. Exact adaptation on the model with each effect written in (adopt.rs).
    let mut notes = baseline_notes(&base);
    let base_model = baseline_model(&base);
    let pool = refit_pool(&base, &cands, &scored, &calib, &order, &ranking, opts);
    let adoption = if gap_detected {
        let mut screening_cluster: BTreeMap<&'static str, Vec<&'static str>> = BTreeMap::new();
        for r in &ranking {
            screening_cluster.entry(r.effect).or_insert_with(|| r.cluster.clone());
        }
        adopt::adopt(
            &base_model,
            &pool,
            readings,
            V_in.as_ref(),
            chi2,
            p,
            &screening_cluster,
            opts,
        )
    } else {
        adopt::Adoption {
            refits: vec![],
            adopted: vec![],
            cluster: vec![],
            fits: vec![],
            loo_initial: None,
            loo_after: vec![],
        }
    };
    let excess0 = (chi2 - dof as f64).max(0.0);
    let share = |before: f64, after: f64| (excess0 > 0.0).then(|| (before - after) / excess0);
    let mut steps = vec![];
    let mut chi2_prev = chi2;
    let mut est_prev = &base.est;
    for (si, (&(pi, ri), f)) in adoption.adopted.iter().zip(&adoption.fits).enumerate() {
        let rec = &adoption.refits[ri];
        let e = &pool[pi];
        let shift = est_prev
            .names
            .iter()
            .enumerate()
            .filter_map(|(j, nm)| {
                let a = f.estimate.names.iter().position(|x| x == nm)?;
                Some((
                    nm.clone(),
                    undefined.check(
                        || format!("shrinkage.steps[{si}].joint_shift_in_std.{nm}"),
                        (f.estimate.values[a] - est_prev.values[j]) / est_prev.std[j],
                    ),
                ))
            })
            .collect();
        let score_statistic = cands
            .iter()
            .position(|c| c.family == e.family && c.site == e.site)
            .and_then(|ci| {
                undefined.check(
                    || format!("shrinkage.steps[{si}].score_statistic"),
                    scored[ci].statistic,
                )
            });
        steps.push(Step {
            effect: e.family.name(),
            location: e.location.clone(),
            method: "exact",
            chi2_before: chi2_prev,
            chi2_after: f.chi2,
            chi2_drop: chi2_prev - f.chi2,
            score_statistic,
            share_of_excess_explained: share(chi2_prev, f.chi2),
            fitted_size: rec.fitted.iter().map(|x| x.value).collect(),
            fitted: rec.fitted.clone(),
            joint_shift_in_std: shift,
            loo_before: if si == 0 {
                adoption.loo_initial.clone()
            } else {
                adoption.loo_after[si - 1].clone()
            },
            loo_after: adoption.loo_after[si].clone(),
            p_value_after: chi2_sf(f.chi2, f.dof),
            lr_p_value: rec.lr_p_value,
            bic: rec.bic,
            converged: f.converged,
        });
        chi2_prev = f.chi2;
        est_prev = &f.estimate;
    }
    let last = adoption.fits.last();
    let chi2_cur = last.map(|f| f.chi2).unwrap_or(chi2);
    let dof_final = last.map(|f| f.dof).unwrap_or(dof);
    let p_final = chi2_sf(chi2_cur, dof_final);
    let share_total = share(chi2, chi2_cur);
    let accepted = p_final >= opts.alpha;
    let failed = adoption.refits.iter().filter(|r| r.status != "ok").count();
    if failed > 0 {
        notes.push(format!(
            "{failed} of {} exact refits failed (see refits[].reason)",
            adoption.refits.len()
        ));
    }

    // 6. Verdict.
    let mut node_rank: Vec<(u64, f64)> = {
        let mut m: BTreeMap<u64, (f64, usize)> = BTreeMap::new();
        for i in 0..n {
            let e = m.entry(readings[i].label.node).or_insert((0.0, 0));
            e.0 += w[i] * w[i];
            e.1 += 1;
        }
        m.into_iter().map(|(k, (s, c))| (k, s / c as f64)).collect()
    };
    node_rank.sort_by(|a, b| b.1.total_cmp(&a.1));
    let loo_final = adoption.loo_after.last().cloned().flatten();
    let verdict = verdict::verdict(verdict::Inputs {
        gap_detected,
        pool: &pool,
        adopted: &adoption.adopted,
        cluster: &adoption.cluster,
        accepted,
        share_total,
        loo_final: loo_final.as_ref(),
        node_rank: &node_rank,
        opts,
    });

    // (value, std) per joint parameter, by name; an undefined std is null and listed.
    let joint_table = |est: &Estimate, key: &str| -> BTreeMap<String, (f64, Option<f64>)> {
        est.names
            .iter()
            .zip(est.values.iter().zip(&est.std))
            .map(|(nm, (&v, &sd))| (nm.clone(), (v, undefined.check(|| format!("{key}.{nm}"), sd))))
            .collect()
    };
    let joint_parameters = joint_table(&base.est, "joint_parameters");
    let (joint_parameters_after, adapted_model, r_final) = match last {
        Some(f) => (
            joint_table(&f.estimate, "joint_parameters_after"),
            Some(f.model.clone()),
            f.estimate.residuals.clone(),
        ),
        None => (joint_parameters.clone(), None, base.est.residuals.clone()),
    };
    let reading_rows = (0..n)
        .map(|i| ReadingResidual {
            case: readings[i].case.clone(),
            node: readings[i].label.node,
            branch: readings[i].label.branch,
            dof: readings[i].label.dof.name().to_string(),
            residual: r[(i, 0)],
            standardized: w[i],
            redundancy: redundancy[i],
            residual_after: r_final[i],
        })
        .collect();
    Ok(Report {
        format: "flexjoint.diagnosis/1",
        gap_detected,
        alpha: opts.alpha,
        chi2,
        dof,
        p_value,
        screening_p_value,
        joint_parameters,
        joint_parameters_after,
        readings: reading_rows,
        per_sensor: group_stats(&key_sensor, &w),
        per_node: group_stats(&key_node, &w),
        per_case: group_stats(&key_case, &w),
        per_type: group_stats(&key_type, &w),
        families,
        ranking,
        not_testable,
        verdict,
        shrinkage: Shrinkage {
            steps,
            chi2_initial: chi2,
            chi2_final: chi2_cur,
            dof_final,
            p_value_final: p_final,
            accepted,
            share_of_excess_explained: share_total,
        },
        refits: adoption.refits,
        adapted_model,
        notes,
        undefined: undefined.0.into_inner(),
        monte_carlo_draws: opts.draws,
    })
}
