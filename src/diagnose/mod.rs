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

pub mod adapt;
pub mod effects;
pub mod score;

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
        }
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
    pub statistic: f64,
    pub rank: usize,
    pub p_raw: f64,
    pub log_p_raw: f64,
    pub p_value: f64,
    pub size: Vec<f64>,
    pub size_std: Vec<f64>,
    pub bic_change: f64,
    pub log_bayes_factor: f64,
    pub prior_scale: f64,
    pub unabsorbed_share_min: f64,
    pub unabsorbed_share_max: f64,
    /// Bias the effect at its expected size would induce in the joint estimates, in units of
    /// their standard deviations.
    pub joint_bias_in_std: Vec<f64>,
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
    pub log_p_raw: f64,
    /// Joint score test over all of the family's columns.
    pub family_statistic: f64,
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
pub struct Loo {
    pub normalized: f64,
    pub translation_mm: f64,
    pub rotation_mrad: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Step {
    pub effect: &'static str,
    pub location: String,
    pub chi2_before: f64,
    pub chi2_after: f64,
    pub chi2_drop: f64,
    pub score_statistic: f64,
    pub share_of_excess_explained: f64,
    pub fitted_size: Vec<f64>,
    pub joint_shift_in_std: BTreeMap<String, f64>,
    pub loo_before: Option<Loo>,
    pub loo_after: Option<Loo>,
    pub p_value_after: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Shrinkage {
    pub steps: Vec<Step>,
    pub chi2_initial: f64,
    pub chi2_final: f64,
    pub dof_final: usize,
    pub p_value_final: f64,
    pub accepted: bool,
    pub share_of_excess_explained: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// Family name, "none" or "unidentified".
    pub effect: String,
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
    pub joint_parameters: BTreeMap<String, (f64, f64)>,
    /// Joint estimates and standard deviations after adaptation (value, std).
    pub joint_parameters_after: BTreeMap<String, (f64, f64)>,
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
    pub monte_carlo_draws: usize,
}

fn finite(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        0.0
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
    let V = L * L.transpose();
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
    let (_, J) = base.problem.response_and_jacobian(&base.est.values, true)?;
    let sc = base.problem.scales(&base.est.values);
    let Jw0 = base.problem.whiten(J.expect("jacobian"));
    let Jw = Mat::<f64>::from_fn(n, p, |i, j| Jw0[(i, j)] * sc[j]);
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
            log_p_raw: best.map(|b| finite(scored[b].log_p)).unwrap_or(0.0),
            family_statistic: finite(fs),
            family_rank: fr,
            family_p_raw: fp,
        });
    }
    families.sort_by(|a, b| {
        a.p_value
            .total_cmp(&b.p_value)
            .then(a.log_p_raw.total_cmp(&b.log_p_raw))
    });

    // 4. Ranking with clusters.
    let scale_k = sc.clone();
    let bias_in_std = |sc: &Scored, Cw: &Mat<f64>| -> Vec<f64> {
        use faer::linalg::solvers::SolveLstsq;
        let eff = Cw * Mat::<f64>::from_fn(sc.size.len(), 1, |i, _| sc.size[i]);
        let dk = Jw.col_piv_qr().solve_lstsq(&eff);
        (0..p)
            .map(|j| finite(dk[(j, 0)] * scale_k[j] / base.est.std[j].max(1e-300)))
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
    let mut listed: Vec<usize> = order.iter().copied().take(25).collect();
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
            statistic: finite(sc.statistic),
            rank: sc.rank,
            p_raw: sc.p_raw,
            log_p_raw: finite(sc.log_p),
            p_value: calib[i],
            size: sc.size.iter().map(|&x| finite(x)).collect(),
            size_std: sc.size_std.iter().map(|&x| finite(x)).collect(),
            bic_change: finite(-sc.statistic + sc.rank as f64 * (n as f64).ln()),
            log_bayes_factor: finite(sc.log_bayes_factor),
            prior_scale: c.family.prior_scale(),
            unabsorbed_share_min: sc.unabsorbed.first().copied().unwrap_or(0.0),
            unabsorbed_share_max: sc.unabsorbed.last().copied().unwrap_or(0.0),
            joint_bias_in_std: bias_in_std(sc, &whitened[i]),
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

    // 5. Adaptation.
    let excess0 = (chi2 - dof as f64).max(0.0);
    let mut adopted: Vec<usize> = vec![];
    let mut A = Mat::<f64>::zeros(n, 0);
    let mut tau: Vec<f64> = vec![];
    let mut steps = vec![];
    let mut k_cur = base.est.values.clone();
    let mut chi2_cur = chi2;
    let mut cur_scored = scored.clone();
    let mut cur_calib = calib.clone();
    let mut r_final = r.clone();
    let mut std_final = base.est.std.clone();
    let loo_of = |A: &Mat<f64>, tau: &[f64], k: &[f64]| -> Option<Loo> {
        if !opts.loo {
            return None;
        }
        adapt::loo(&base.problem, readings, &V, A, tau, k)
            .ok()
            .map(|(nz, t, rr)| Loo {
                normalized: nz,
                translation_mm: 1e3 * t,
                rotation_mrad: 1e3 * rr,
            })
    };
    let mut loo_cur = if gap_detected { loo_of(&A, &tau, &k_cur) } else { None };
    if gap_detected {
        for _ in 0..opts.max_steps {
            let dof_cur = n.saturating_sub(p + A.ncols());
            if !steps.is_empty() && chi2_sf(chi2_cur, dof_cur) >= opts.alpha {
                break;
            }
            let next = (0..cur_scored.len())
                .filter(|&i| {
                    cur_scored[i].status == Status::Testable
                        && !adopted.contains(&i)
                        && cur_calib[i] < opts.alpha
                        // keep at least one degree of freedom for the χ² test after adopting it
                        && p + A.ncols() + cands[i].C.ncols() < n
                })
                .min_by(|&a, &b| {
                    cur_calib[a]
                        .total_cmp(&cur_calib[b])
                        .then(cur_scored[a].log_p.total_cmp(&cur_scored[b].log_p))
                });
            let Some(i) = next else { break };
            let q0 = A.ncols();
            let qi = cands[i].C.ncols();
            let mut A2 = Mat::<f64>::zeros(n, q0 + qi);
            A2.as_mut().submatrix_mut(0, 0, n, q0).copy_from(A.as_ref());
            A2.as_mut().submatrix_mut(0, q0, n, qi).copy_from(cands[i].C.as_ref());
            let mut tau2 = tau.clone();
            // Weakly informative: 100x the prior scale only bounds directions the data barely see.
            tau2.extend(std::iter::repeat_n(100.0 * cands[i].family.prior_scale(), qi));
            let fitx = adapt::fit(&base.problem, &A2, &tau2, &k_cur, 50)?;
            let loo_after = loo_of(&A2, &tau2, &fitx.k);
            let dof_after = n.saturating_sub(p + A2.ncols());
            let shift: BTreeMap<String, f64> = base
                .est
                .names
                .iter()
                .enumerate()
                .map(|(j, nm)| {
                    (
                        nm.clone(),
                        finite((fitx.k[j] - base.est.values[j]) / base.est.std[j].max(1e-300)),
                    )
                })
                .collect();
            steps.push(Step {
                effect: cands[i].family.name(),
                location: cands[i].location.clone(),
                chi2_before: chi2_cur,
                chi2_after: fitx.chi2,
                chi2_drop: chi2_cur - fitx.chi2,
                score_statistic: finite(cur_scored[i].statistic),
                share_of_excess_explained: if excess0 > 0.0 {
                    (chi2_cur - fitx.chi2) / excess0
                } else {
                    0.0
                },
                fitted_size: fitx.d[q0..].to_vec(),
                joint_shift_in_std: shift,
                loo_before: loo_cur.clone(),
                loo_after: loo_after.clone(),
                p_value_after: chi2_sf(fitx.chi2, dof_after),
            });
            if let Ok((sk, _)) = fitx.std(&base.problem, &A2, &tau2) {
                std_final = sk;
            }
            adopted.push(i);
            A = A2;
            tau = tau2;
            k_cur = fitx.k.clone();
            chi2_cur = fitx.chi2;
            loo_cur = loo_after;
            // Re-screen at the adapted fit.
            let (h1, J1) = base.problem.response_and_jacobian(&k_cur, true)?;
            let raw = Mat::<f64>::from_fn(n, 1, |a, _| {
                readings[a].value - h1[a] - (0..A.ncols()).map(|j| A[(a, j)] * fitx.d[j]).sum::<f64>()
            });
            let r1 = base.problem.whiten(raw);
            r_final = r1.clone();
            let sc1 = base.problem.scales(&k_cur);
            let J1w = base.problem.whiten(J1.expect("jacobian"));
            let Aw = base.problem.whiten(A.clone());
            let X = Mat::<f64>::from_fn(n, p + A.ncols(), |a, j| {
                if j < p {
                    J1w[(a, j)] * sc1[j]
                } else {
                    Aw[(a, j - p)]
                }
            });
            let Q1 = score::projector_basis(&X);
            let (s1, null1) = screen(&Q1, &r1, opts.seed + steps.len() as u64);
            cur_calib = s1
                .iter()
                .map(|x| {
                    if x.status == Status::Testable {
                        score::calibrated(x.p_raw, &null1)
                    } else {
                        1.0
                    }
                })
                .collect();
            cur_scored = s1;
        }
    }
    let dof_final = n.saturating_sub(p + A.ncols());
    let p_final = chi2_sf(chi2_cur, dof_final);
    let share_total = if excess0 > 0.0 {
        (chi2 - chi2_cur) / excess0
    } else {
        0.0
    };
    let accepted = p_final >= opts.alpha;

    // Verdict.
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
    let verdict = if !gap_detected {
        Verdict {
            effect: "none".into(),
            cluster: vec![],
            location: None,
            localized_near: vec![],
            adopted: vec![],
        }
    } else if let Some(&first) = adopted.first() {
        let identified = accepted || share_total >= 0.7;
        let entry = ranking
            .iter()
            .find(|e| e.effect == cands[first].family.name() && e.location == cands[first].location);
        let cluster = entry
            .map(|e| e.cluster.clone())
            .unwrap_or_else(|| vec![cands[first].family.name()]);
        let near = if cands[first].nodes.is_empty() {
            node_rank.iter().take(2).map(|x| x.0).collect()
        } else {
            cands[first].nodes.clone()
        };
        Verdict {
            effect: if identified {
                cands[first].family.name().to_string()
            } else {
                "unidentified".into()
            },
            cluster: if identified { cluster } else { vec![] },
            location: Some(cands[first].location.clone()),
            localized_near: near,
            adopted: adopted
                .iter()
                .map(|&i| format!("{} at {}", cands[i].family.name(), cands[i].location))
                .collect(),
        }
    } else {
        Verdict {
            effect: "unidentified".into(),
            cluster: vec![],
            location: None,
            localized_near: node_rank.iter().take(2).map(|x| x.0).collect(),
            adopted: vec![],
        }
    };

    let joint_parameters_after = base
        .est
        .names
        .iter()
        .enumerate()
        .map(|(j, nm)| (nm.clone(), (k_cur[j], finite(std_final[j]))))
        .collect();
    let joint_parameters = base
        .est
        .names
        .iter()
        .enumerate()
        .map(|(j, nm)| (nm.clone(), (finite(base.est.values[j]), finite(base.est.std[j]))))
        .collect();
    let reading_rows = (0..n)
        .map(|i| ReadingResidual {
            case: readings[i].case.clone(),
            node: readings[i].label.node,
            branch: readings[i].label.branch,
            dof: readings[i].label.dof.name().to_string(),
            residual: r[(i, 0)],
            standardized: w[i],
            redundancy: redundancy[i],
            residual_after: r_final[(i, 0)],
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
            share_of_excess_explained: finite(share_total),
        },
        monte_carlo_draws: opts.draws,
    })
}
