//! Stage 5, exact adaptation: refit the screened candidates on the model with the effect
//! really added ([`super::transform`], [`super::refit`]), rank them by the exact χ² drop and
//! BIC, adopt the best while its likelihood-ratio test is significant (several effects at
//! once are the normal case), and measure the leave-one-load-case-out error of every adopted
//! model. Nothing is dropped: a refit that fails or cannot be written as a model change is a
//! record with its reason.
#![allow(non_snake_case)]

use super::refit::{held_out, refit, HeldOut, Refit, RefitOptions};
use super::transform::Effect;
use super::DiagnoseOptions;
use crate::frame::model::Model;
use crate::io::Reading;
use crate::stats::chi2_sf;
use faer::Mat;
use serde::Serialize;
use std::collections::BTreeMap;

/// One fitted effect parameter in physical terms.
#[derive(Debug, Clone, Serialize)]
pub struct Fitted {
    pub name: String,
    pub value: f64,
    pub std: Option<f64>,
    pub unit: &'static str,
}

/// One exact refit (of a candidate, with the effects adopted before it).
#[derive(Debug, Clone, Serialize)]
pub struct RefitRecord {
    pub step: usize,
    pub effect: &'static str,
    pub location: String,
    /// Effects already adopted and refitted together with this one.
    pub with: Vec<String>,
    /// "ok", or "failed" (the refit raised: see `reason`). Candidates with no model change
    /// never reach the pool (see `pool::refit_pool`).
    pub status: &'static str,
    pub reason: Option<String>,
    pub converged: Option<bool>,
    pub iterations: Option<usize>,
    pub chi2: Option<f64>,
    pub chi2_drop: Option<f64>,
    /// Parameters this effect adds (effect parameters plus any change of the joint's).
    pub added_parameters: usize,
    pub bic: Option<f64>,
    /// Likelihood-ratio p-value of the drop, χ²(added_parameters).
    pub lr_p_value: Option<f64>,
    pub fitted: Vec<Fitted>,
    pub notes: Vec<String>,
}

/// What the adaptation adopted, in order, with the final refit.
pub struct Adoption {
    pub refits: Vec<RefitRecord>,
    /// (pool index, record index) of each adopted effect.
    pub adopted: Vec<(usize, usize)>,
    /// Families whose exact refits the data cannot tell apart from the first adopted one
    /// (χ² within `cluster_chi2` of the adopted refit's), by BIC.
    pub cluster: Vec<&'static str>,
    pub fits: Vec<Refit>,
    pub loo_initial: Option<HeldOut>,
    pub loo_after: Vec<Option<HeldOut>>,
}

fn label(e: &Effect) -> String {
    format!("{} at {}", e.family.name(), e.location)
}

/// Run the adaptation over `pool` (prepared effects, in screening order) from the baseline
/// model `base` (its joints at the baseline estimate). `screening_cluster` maps a family to
/// the families its best screened location cannot be separated from at first order.
#[allow(clippy::too_many_arguments)]
pub fn adopt(
    base: &Model,
    pool: &[Effect],
    readings: &[Reading],
    V: Option<&Mat<f64>>,
    chi2_0: f64,
    p_0: usize,
    screening_cluster: &BTreeMap<&'static str, Vec<&'static str>>,
    opts: &DiagnoseOptions,
) -> Adoption {
    let n = readings.len();
    let ropts = RefitOptions::default();
    let mut out = Adoption {
        refits: vec![],
        adopted: vec![],
        cluster: vec![],
        fits: vec![],
        loo_initial: None,
        loo_after: vec![],
    };
    let mut chi2_cur = chi2_0;
    let mut p_cur = p_0;
    let mut effects: Vec<Effect> = vec![];
    let mut theta: Vec<f64> = vec![];
    let mut k_cur: Option<Vec<Vec<f64>>> = None;
    for step in 0..opts.max_steps {
        let dof_cur = n.saturating_sub(p_cur + theta.len());
        if step > 0 && chi2_sf(chi2_cur, dof_cur) >= opts.alpha {
            break;
        }
        let mut tried: Vec<(usize, usize, Refit)> = vec![];
        for (pi, e) in pool.iter().enumerate() {
            if out
                .adopted
                .iter()
                .any(|&(a, _)| pool[a].family == e.family && pool[a].site == e.site)
            {
                continue;
            }
            let mut all = effects.clone();
            all.push(e.clone());
            let mut t0 = theta.clone();
            t0.extend(e.start.iter().copied());
            let res = refit(base, &all, &t0, k_cur.as_deref(), readings, V, &ropts);
            let mut rec = RefitRecord {
                step,
                effect: e.family.name(),
                location: e.location.clone(),
                with: effects.iter().map(label).collect(),
                status: "failed",
                reason: None,
                converged: None,
                iterations: None,
                chi2: None,
                chi2_drop: None,
                added_parameters: e.n_params(),
                bic: None,
                lr_p_value: None,
                fitted: vec![],
                notes: vec![],
            };
            match res {
                Err(err) => rec.reason = Some(err.to_string()),
                Ok(f) => {
                    let p_new = f.estimate.values.len();
                    let added = e.n_params() + p_new.saturating_sub(p_cur);
                    let q_total = f.theta.len() + p_new;
                    let drop = chi2_cur - f.chi2;
                    rec.status = "ok";
                    rec.converged = Some(f.converged);
                    rec.iterations = Some(f.iterations);
                    rec.chi2 = Some(f.chi2);
                    rec.chi2_drop = Some(drop);
                    rec.added_parameters = added;
                    rec.bic = Some(f.chi2 + q_total as f64 * (n as f64).ln());
                    rec.lr_p_value = Some(if added > 0 { chi2_sf(drop.max(0.0), added) } else { 1.0 });
                    let off = theta.len();
                    rec.fitted = e
                        .physical(&f.theta[off..])
                        .into_iter()
                        .zip(&f.theta_std[off..])
                        .enumerate()
                        .map(|(i, ((name, value, unit), sd))| Fitted {
                            std: sd.map(|s| match e.scale[i] {
                                // δ(exp θ) = exp θ · δθ; linear parameters carry their reference.
                                super::transform::Scale::Log => s * value,
                                super::transform::Scale::Linear => s * value.abs() / f.theta[off + i].abs().max(1e-300),
                            }),
                            name,
                            value,
                            unit,
                        })
                        .collect();
                    rec.notes = f.notes.clone();
                    tried.push((pi, out.refits.len(), f));
                }
            }
            out.refits.push(rec);
        }
        // Best by BIC among refits that ran and lower χ² (a refit that stopped without
        // convergence still bounds what the effect can explain; its flag stays in the record).
        let ok = |ri: usize| {
            let r = &out.refits[ri];
            r.status == "ok" && r.chi2_drop.is_some_and(|d| d > 0.0)
        };
        let Some(best) = tried
            .iter()
            .filter(|(_, ri, _)| ok(*ri))
            .min_by(|a, b| out.refits[a.1].bic.unwrap().total_cmp(&out.refits[b.1].bic.unwrap()))
            .map(|x| x.1)
        else {
            break;
        };
        let m_tried = tried.len().max(1);
        let lr = out.refits[best].lr_p_value.unwrap_or(1.0);
        if lr >= opts.alpha / m_tried as f64 {
            break;
        }
        if step == 0 {
            // Fit, not parsimony, decides who cannot be told apart: an effect whose exact refit
            // reaches the adopted one's χ² (within `cluster_chi2`) explains the data as well,
            // whatever its parameter count; BIC only chose which of them the verdict names.
            let best_chi2 = out.refits[best].chi2.unwrap();
            let mut fams: BTreeMap<&'static str, f64> = BTreeMap::new();
            for &(_, ri, _) in tried.iter().filter(|(_, ri, _)| ok(*ri)) {
                let (c, b) = (out.refits[ri].chi2.unwrap(), out.refits[ri].bic.unwrap());
                if c <= best_chi2 + opts.cluster_chi2 {
                    let e = fams.entry(out.refits[ri].effect).or_insert(b);
                    *e = e.min(b);
                }
            }
            let mut v: Vec<(&'static str, f64)> = fams.into_iter().collect();
            v.sort_by(|a, b| a.1.total_cmp(&b.1));
            out.cluster = v.into_iter().map(|x| x.0).collect();
            // A family the screening cannot separate from the best (canonical correlation) and
            // whose exact refit failed is not excluded by the data: it stays in the cluster.
            let best_family = out.refits[best].effect;
            if let Some(sc) = screening_cluster.get(best_family) {
                for fam in sc {
                    let refit_failed = out
                        .refits
                        .iter()
                        .any(|r| r.step == 0 && r.effect == *fam && r.status != "ok");
                    if refit_failed && !out.cluster.contains(fam) {
                        out.cluster.push(fam);
                    }
                }
            }
        }
        let pos = tried.iter().position(|x| x.1 == best).expect("best is tried");
        let (pi, ri, f) = tried.swap_remove(pos);
        effects.push(pool[pi].clone());
        theta = f.theta.clone();
        chi2_cur = f.chi2;
        p_cur = f.estimate.values.len();
        k_cur = Some(f.model.joints.iter().map(|j| j.parameters.clone()).collect());
        out.adopted.push((pi, ri));
        out.loo_after
            .push(opts.loo.then(|| held_out(base, &effects, &f, readings, V, &ropts)));
        out.fits.push(f);
    }
    if opts.loo && !out.adopted.is_empty() {
        out.loo_initial = Some(match refit(base, &[], &[], None, readings, V, &ropts) {
            Ok(f) => held_out(base, &[], &f, readings, V, &ropts),
            Err(e) => HeldOut::failed(&e.to_string()),
        });
    }
    out
}
