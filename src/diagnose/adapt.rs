//! Stage 5, exact adaptation: refit the screened candidates on the model with the effect
//! really added ([`super::transform`], [`super::refit`]), adopt, among the refits whose
//! likelihood-ratio test is significant, the one with the smallest p (several effects at
//! once are the normal case: repeat while the model fails the χ² test), and measure the leave-one-load-case-out error of every adopted
//! model. Nothing is dropped: a refit that fails or cannot be written as a model change is a
//! record with its reason.
#![allow(non_snake_case)]

use super::candidates::Library;
use super::cluster::ScreeningClusters;
use super::effects::{Family, Site};
use super::refit::{held_out, refit, HeldOut, JointStarts, Refit};
use super::report::{Shrinkage, Step, Undefined};
use super::screen::Screening;
use super::transform::Effect;
use super::DiagnoseOptions;
use crate::frame::model::Model;
use crate::identify::Estimate;
use crate::io::Reading;
use crate::stats::{chi2_log_sf, chi2_sf};
use faer::Mat;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// One fitted effect parameter in physical terms.
#[derive(Debug, Clone, Serialize)]
pub struct Fitted {
    /// The parameter's name.
    pub name: String,
    /// Its fitted value in physical terms (a factor, a compliance ratio, m, N·m/rad, reading units:
    /// see `unit`).
    pub value: f64,
    /// Its standard deviation in the same unit; None where not determined.
    pub std: Option<f64>,
    /// The unit of `value` and `std` ("1" for a dimensionless factor, "m", "N·m/rad", "K_ref/k",
    /// "reading units").
    pub unit: &'static str,
}

/// Whether an exact refit ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum RefitStatus {
    /// The refit ran (converged or not: see `converged`).
    Ok,
    /// The refit raised an error (see `reason`).
    Failed,
}

/// One exact refit (of a candidate, with the effects adopted before it).
#[derive(Debug, Clone, Serialize)]
pub struct RefitRecord {
    /// The adoption step it was tried at (0-based).
    pub step: usize,
    /// Family name of the refitted effect.
    pub effect: &'static str,
    /// Location label of the refitted effect.
    pub location: String,
    /// The family's coarse, nested parameterization this refit used, if any
    /// ("one factor per branch", "modulus only"); null for the full one.
    pub variant: Option<&'static str>,
    /// Effects already adopted and refitted together with this one.
    pub with: Vec<String>,
    /// Whether the refit ran ([`RefitStatus`]; JSON "ok" or "failed": see `reason`).
    /// Candidates with no model change never reach the pool (see `pool::refit_pool`).
    pub status: RefitStatus,
    /// Why the refit failed; None when it is ok.
    pub reason: Option<String>,
    /// Whether the refit was certified converged; None when it failed.
    pub converged: Option<bool>,
    /// Iterations the refit took; None when it failed.
    pub iterations: Option<usize>,
    /// χ² of the refit; None when it failed.
    pub chi2: Option<f64>,
    /// χ² drop from the step's model without this effect; None when it failed.
    pub chi2_drop: Option<f64>,
    /// Parameters this effect adds (effect parameters plus any change of the joint's).
    pub added_parameters: usize,
    /// BIC = χ² + (p + q) ln n of the refit (all its joint and effect parameters); None when it
    /// failed.
    pub bic: Option<f64>,
    /// Likelihood-ratio p-value of the drop, χ²(added_parameters).
    pub lr_p_value: Option<f64>,
    /// Its natural logarithm, accurate where the p-value underflows (drops of thousands):
    /// the criterion that chooses among significant refits.
    pub lr_log_p_value: Option<f64>,
    /// The fitted effect parameters in physical terms (empty when it failed).
    pub fitted: Vec<Fitted>,
    /// Findings about this refit (a rerun from the effect's null, a polish that ended lower, ...).
    pub notes: Vec<String>,
    /// Vuong's statistic of this refit against the adopted one of its step (positive: the
    /// adopted fits better; [`vuong`]), where the cluster was decided; null otherwise.
    pub vuong_z: Option<f64>,
    /// The Laplace log evidence of the refit over its effect parameters under the family's
    /// stated prior ([`super::odds::log_evidence`]): what decides between two families this test
    /// cannot tell apart; null for a family without a normal prior about zero (the one-sided
    /// compliances, the joint-model changes), a refit not certified converged, or a parameter
    /// not determined, on a bound, or of a std above `odds::MAX_STD_OVER_PRIOR` of its prior sd.
    pub log_evidence: Option<f64>,
    /// On the adopted refit, where the posterior odds chose it ([`DiagnoseOptions::prior_odds`]):
    /// the family the likelihood ratio alone would have adopted (the note says more); null
    /// otherwise.
    pub odds_over: Option<&'static str>,
    /// The whitened residuals at the refit (the pointwise log-likelihoods of [`vuong`]).
    #[serde(skip)]
    pub residuals: Option<Vec<f64>>,
    /// Cox's bootstrap p-value of this refit among the first step's ok refits ([`super::cox`]:
    /// small, it falls behind the best by more than the noise would put it there were it the
    /// truth), where `cluster_bootstrap` is set; null otherwise and for the adopted refit.
    pub cox_p: Option<f64>,
    /// An orthonormal basis of the refit's whitened Jacobian (its tangent space, [`super::cox`]).
    #[serde(skip)]
    pub tangent: Option<faer::Mat<f64>>,
}

/// Vuong's test of two non-nested fits to the same n readings (Vuong 1989, Econometrica 57):
/// with the whitened residuals r_a (the adopted) and r_b, the pointwise log-likelihood ratios
/// l_i = ½(r_b,i² − r_a,i²) sum to LR = ½(χ²_b − χ²_a); with Schwarz's correction for the
/// parameter counts, LR_c = LR − ½(q_a − q_b) ln n, and ω² the variance of the l_i,
/// z = LR_c / (√n ω) is standard normal when the two are equally close to the truth. Large z:
/// the adopted one fits significantly better. None where the two fits predict the readings
/// alike (ω² at round-off: no test can tell them apart).
pub fn vuong(r_a: &[f64], r_b: &[f64], q_a: usize, q_b: usize) -> Option<f64> {
    let n = r_a.len();
    if n != r_b.len() || n < 2 {
        return None;
    }
    let l: Vec<f64> = r_a.iter().zip(r_b).map(|(a, b)| 0.5 * (b * b - a * a)).collect();
    let mean = l.iter().sum::<f64>() / n as f64;
    let var = l.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
    let scale = r_a.iter().chain(r_b).map(|v| v * v).fold(0.0, f64::max).max(1.0);
    if var <= (1e-12 * scale).powi(2) {
        return None;
    }
    let lr = l.iter().sum::<f64>() - 0.5 * (q_a as f64 - q_b as f64) * (n as f64).ln();
    Some(lr / ((n as f64).sqrt() * var.sqrt()))
}

/// What the adaptation adopted, in order, with the final refit.
pub struct Adoption {
    /// Every exact refit tried, in order.
    pub refits: Vec<RefitRecord>,
    /// (pool index, record index) of each adopted effect.
    pub adopted: Vec<(usize, usize)>,
    /// Families whose exact refits the data cannot tell apart from the first adopted one
    /// (χ² within `cluster_chi2` of the adopted refit's), strongest evidence first.
    pub cluster: Vec<&'static str>,
    /// Why each family of `cluster` other than the adopted one is there.
    pub cluster_reasons: Vec<String>,
    /// The refit of each adopted step, in order (the last is the final model).
    pub fits: Vec<Refit>,
    /// Held-out error of the baseline model refitted without any effect; None without leave-one-out
    /// or adoption.
    pub loo_initial: Option<HeldOut>,
    /// Held-out error after each adopted step; None where leave-one-out is off.
    pub loo_after: Vec<Option<HeldOut>>,
}

impl Adoption {
    /// Nothing refitted (no gap detected).
    pub fn none() -> Adoption {
        Adoption {
            refits: vec![],
            adopted: vec![],
            cluster: vec![],
            cluster_reasons: vec![],
            fits: vec![],
            loo_initial: None,
            loo_after: vec![],
        }
    }
}

/// The adopted state the next step's refits start from.
struct State {
    effects: Vec<Effect>,
    theta: Vec<f64>,
    k: Option<Vec<Vec<f64>>>,
    chi2: f64,
    /// Joint parameters of the current model.
    p: usize,
    /// The baseline estimate as a second start of the first step's joint fits, when `base`
    /// restarted a spring that ran to its bound ([`super::baseline::Baseline::model`]).
    k_baseline: Option<Vec<Vec<f64>>>,
    /// The model's nominal joint parameters: every refit's polish ([`JointStarts::nominal`]).
    k_nominal: Option<Vec<Vec<f64>>>,
}

impl State {
    /// The second start of the joint fits: the baseline estimate, at the first step only
    /// (later steps start from the adopted fit's joints, `k`).
    fn k_alt(&self) -> Option<&[Vec<f64>]> {
        if self.k.is_none() {
            self.k_baseline.as_deref()
        } else {
            None
        }
    }

    /// The joint starts of this step's refits.
    fn starts(&self) -> JointStarts<'_> {
        JointStarts {
            k0: self.k.as_deref(),
            alt: self.k_alt(),
            nominal: self.k_nominal.as_deref(),
        }
    }
}

/// The record of one refit of candidate `e` (with the adopted effects `with`).
fn record(step: usize, e: &Effect, st: &State, res: &Result<Refit, crate::Error>, n: usize) -> RefitRecord {
    let mut rec = RefitRecord {
        step,
        effect: e.family.name(),
        location: e.location.clone(),
        variant: e.variant(),
        with: st.effects.iter().map(Effect::label).collect(),
        status: RefitStatus::Failed,
        reason: None,
        converged: None,
        iterations: None,
        chi2: None,
        chi2_drop: None,
        added_parameters: e.n_params(),
        bic: None,
        lr_p_value: None,
        lr_log_p_value: None,
        fitted: vec![],
        notes: vec![],
        vuong_z: None,
        log_evidence: None,
        odds_over: None,
        residuals: None,
        cox_p: None,
        tangent: None,
    };
    let f = match res {
        Err(err) => {
            rec.reason = Some(err.to_string());
            return rec;
        }
        Ok(f) => f,
    };
    let p_new = f.estimate.values.len();
    // A coupled or added joint brings joint parameters of its own.
    let added = e.n_params() + p_new.saturating_sub(st.p);
    let q_total = f.theta.len() + p_new;
    let drop = st.chi2 - f.chi2;
    rec.status = RefitStatus::Ok;
    rec.converged = Some(f.converged);
    rec.iterations = Some(f.iterations);
    rec.chi2 = Some(f.chi2);
    rec.chi2_drop = Some(drop);
    rec.added_parameters = added;
    rec.bic = Some(f.chi2 + q_total as f64 * (n as f64).ln());
    rec.lr_p_value = Some(if added > 0 { chi2_sf(drop.max(0.0), added) } else { 1.0 });
    rec.lr_log_p_value = Some(if added > 0 {
        chi2_log_sf(drop.max(0.0), added)
    } else {
        0.0
    });
    let off = st.theta.len();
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
    rec.log_evidence = super::odds::log_evidence(e, f, off);
    rec.residuals = Some(f.estimate.residuals.clone());
    rec.tangent = f.tangent.clone();
    rec
}

/// A refit from the first-order start that ends above the current model's χ² (or fails) is
/// run again (`run`) from the effect's null ([`Effect::null_start`]), where it starts at
/// about that χ², and the better of the two is kept, with a note. For an effect far beyond
/// first order (a joint coupling at λ = 38,642 on the independent generator's hard seed 29)
/// the first-order start lies so far off that 10 of 17 first-step refits ended above the
/// baseline.
fn restart_from_null(
    first: Result<Refit, crate::Error>,
    e: &Effect,
    st: &State,
    run: impl Fn(&[f64]) -> Result<Refit, crate::Error>,
) -> Result<Refit, crate::Error> {
    if first.as_ref().is_ok_and(|f| f.chi2 <= st.chi2) || e.start.is_empty() {
        return first;
    }
    let mut t0 = st.theta.clone();
    t0.extend(e.null_start());
    match (first, run(&t0)) {
        (Ok(a), Ok(mut b)) if b.chi2 < a.chi2 => {
            b.notes.push(format!(
                "restarted from the null effect: the first-order start ended at chi2 {:.6e}, above the model's {:.6e}",
                a.chi2, st.chi2
            ));
            Ok(b)
        }
        (Err(why), Ok(mut b)) => {
            b.notes.push(format!(
                "restarted from the null effect: the first-order start failed ({why})"
            ));
            Ok(b)
        }
        (a, _) => a,
    }
}

/// Refit every pool candidate not yet adopted together with the adopted effects. The refits
/// are independent: they run in parallel and are recorded in pool order.
fn refit_step(
    step: usize,
    base: &Model,
    pool: &[Effect],
    st: &State,
    data: (&[Reading], Option<&Mat<f64>>),
    out: &mut Adoption,
    opts: &DiagnoseOptions,
) -> Vec<(usize, usize, Refit)> {
    let (readings, V) = data;
    let jobs: Vec<(usize, Vec<Effect>, Vec<f64>)> = pool
        .iter()
        .enumerate()
        .filter(|(_, e)| {
            !out.adopted
                .iter()
                .any(|&(a, _)| pool[a].family == e.family && pool[a].site == e.site)
        })
        .map(|(pi, e)| {
            let mut all = st.effects.clone();
            all.push(e.clone());
            let mut t0 = st.theta.clone();
            t0.extend(e.start.iter().copied());
            (pi, all, t0)
        })
        .collect();
    let counter = opts
        .refit
        .progress
        .counter(format!("exact refits, step {}", step + 1), jobs.len());
    let results: Vec<_> = jobs
        .par_iter()
        .map(|(pi, all, t0)| {
            let run = |t: &[f64]| refit(base, all, t, st.starts(), readings, V, &opts.refit);
            let out = restart_from_null(run(t0), &pool[*pi], st, run);
            counter.tick();
            out
        })
        .collect();
    let mut tried = vec![];
    for ((pi, _, _), res) in jobs.into_iter().zip(results) {
        out.refits.push(record(step, &pool[pi], st, &res, readings.len()));
        if let Ok(f) = res {
            tried.push((pi, out.refits.len() - 1, f));
        }
    }
    tried
}

/// The refit to adopt among `ok` (records that lowered χ²; a refit that stopped without
/// convergence still bounds what the effect can explain, and its flag stays in the record):
/// of those whose likelihood-ratio test is significant after a Bonferroni correction over the
/// `tried` refits (p < α / tried), the one with the smallest p — the exact counterpart of the
/// screening's order by the score test's p. BIC, which charges ln n per parameter, would
/// choose a one-parameter effect that explains a tenth of the excess over a 12-parameter
/// coupling that explains all of it (docs/diagnosis.md, "Fourth pass"). None: nothing is
/// significant, and the adaptation stops.
fn choose(refits: &[RefitRecord], ok: &[usize], tried: usize, alpha: f64) -> Option<usize> {
    significant(refits, ok, tried, alpha).min_by(|&a, &b| by_evidence(&refits[a], &refits[b]))
}

/// The records of `ok` whose likelihood-ratio test is significant after the Bonferroni
/// correction over the `tried` refits ([`choose`]).
fn significant<'a>(
    refits: &'a [RefitRecord],
    ok: &'a [usize],
    tried: usize,
    alpha: f64,
) -> impl Iterator<Item = usize> + 'a {
    let level = (alpha / tried.max(1) as f64).ln();
    ok.iter()
        .copied()
        .filter(move |&ri| refits[ri].lr_log_p_value.is_some_and(|l| l < level))
}

/// The prior sd of the family named `name` (NaN for a name outside the library: custom).
fn prior_sd(name: &str) -> f64 {
    Family::ALL
        .iter()
        .find(|f| f.name() == name)
        .map_or(f64::NAN, |f| f.prior_scale())
}

/// How far family `b`'s best screened location reproduces `a`'s fitted change after the joint
/// parameters are projected out, or the other way round, whichever is larger (the cosines of
/// [`ScreeningClusters`]); None when neither is in the other's first-order cluster.
fn first_order_cosine(sc: &ScreeningClusters, a: &str, b: &str) -> Option<f64> {
    let one = |x: &str, y: &str| sc.get(x).and_then(|v| v.iter().find(|e| e.0 == y)).map(|e| e.2);
    match (one(a, b), one(b, a)) {
        (Some(u), Some(v)) => Some(u.max(v)),
        (u, v) => u.or(v),
    }
}

/// Among the significant refits of families this test cannot tell from the chosen `best`'s
/// (first-order cosine ≥ `collinear_correlation`, χ² within `cluster_chi2`), the one of the
/// largest Laplace log evidence under the library's priors ([`super::odds`]): where the data
/// cannot decide between two causes, their stated prior sizes do. Returns the refit to adopt
/// and, per other family of that tie, the sentence that gives the odds; `best` itself when no
/// such family has a strictly larger evidence (or `best` has none).
fn by_prior_odds(
    refits: &[RefitRecord],
    candidates: &[usize],
    best: usize,
    sc: &ScreeningClusters,
    opts: &DiagnoseOptions,
) -> (usize, BTreeMap<&'static str, String>) {
    let mut said = BTreeMap::new();
    if refits[best].log_evidence.is_none() {
        return (best, said);
    }
    let fam0 = refits[best].effect;
    let chi2_best = refits[best].chi2.unwrap_or(f64::NAN);
    // Per family of the tie, its refit of the largest evidence; of the chosen family, the chosen
    // refit itself (the odds decide between families, not between one family's variants). A
    // family joins when it is collinear with the chosen one to first order (the screening's
    // best locations) and its refit explains the data as well as the chosen one's by the
    // cluster's own rule (χ² within `cluster_chi2`): the cosine is of the families' best
    // screened locations, and the χ² rule keeps a refit elsewhere from riding on it.
    let mut tie: BTreeMap<&'static str, (usize, f64, f64)> = BTreeMap::new();
    for &ri in candidates {
        let r = &refits[ri];
        let Some(z) = r.log_evidence else { continue };
        if r.effect == fam0 || !r.chi2.is_some_and(|c| c <= chi2_best + opts.cluster_chi2) {
            continue;
        }
        let Some(cos) = first_order_cosine(sc, fam0, r.effect).filter(|&c| c >= opts.collinear_correlation) else {
            continue;
        };
        let e = tie.entry(r.effect).or_insert((ri, z, cos));
        if z > e.1 {
            *e = (ri, z, cos);
        }
    }
    let z_best = refits[best].log_evidence.unwrap_or(f64::NEG_INFINITY);
    // The chosen refit stays unless another family's evidence is strictly larger.
    let (fam, pick, z_pick) = tie
        .iter()
        .filter(|x| x.1 .1 > z_best)
        .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
        .map_or((fam0, best, z_best), |(&f, &(ri, z, _))| (f, ri, z));
    tie.insert(fam0, (best, z_best, 1.0));
    for (&other, &(ri, z, _)) in tie.iter().filter(|x| *x.0 != fam) {
        let (r, a) = (&refits[ri], &refits[pick]);
        // Every member of the tie is collinear with the chosen family (fam0), not
        // necessarily with the pick: the cosine quoted is with fam0.
        let cos = if other == fam0 { tie[fam].2 } else { tie[other].2 };
        let ln_odds = z_pick - z;
        let odds = if ln_odds < 700.0 {
            format!("{:.2}:1", ln_odds.exp())
        } else {
            format!("e^{ln_odds:.1}:1")
        };
        said.insert(
            other,
            format!(
                "this test cannot tell {other} from {fam} (to first order {} reproduces {fam0}'s fitted change, or the \
                 other way round, to a cosine of {cos:.4} once the joints are refitted) and their refits reach χ² \
                 {:.3} and {:.3}: under the library's prior sds ({} for {other}, {} for {fam}) the posterior odds \
                 are {odds} for {fam} (Laplace evidence {z:.3} and {z_pick:.3}, refits[].log_evidence), which decides \
                 the verdict",
                if other == fam0 { fam } else { other },
                r.chi2.unwrap_or(f64::NAN),
                a.chi2.unwrap_or(f64::NAN),
                crate::util::num(prior_sd(other)),
                crate::util::num(prior_sd(fam)),
            ),
        );
    }
    (pick, said)
}

/// The standard normal quantile z_{1−α} by bisection on the survival function (χ²₁ of z²).
pub fn normal_quantile(alpha: f64) -> f64 {
    let (mut lo, mut hi) = (-40.0f64, 40.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        // P(Z > mid) = ½ P(χ²₁ > mid²) for mid ≥ 0, 1 − that below.
        let tail = if mid >= 0.0 {
            0.5 * chi2_sf(mid * mid, 1)
        } else {
            1.0 - 0.5 * chi2_sf(mid * mid, 1)
        };
        if tail > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Stronger evidence first: the smaller log p of the likelihood-ratio test, then the smaller
/// BIC (p-values equal to the last bit are the same drop on the same parameter count).
fn by_evidence(a: &RefitRecord, b: &RefitRecord) -> std::cmp::Ordering {
    let key = |r: &RefitRecord| (r.lr_log_p_value.unwrap_or(0.0), r.bic.unwrap_or(f64::INFINITY));
    let (ka, kb) = (key(a), key(b));
    ka.0.total_cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
}

/// Cox's bootstrap p-value ([`super::cox::bootstrap_p`]) of every ok refit of the first step
/// but the adopted one, among all of them, `draws` draws each, seeded from the diagnosis' seed
/// and the refit's index (reproducible, independent between refits).
fn cox_against(refits: &mut [RefitRecord], ok: &[usize], best: usize, opts: &DiagnoseOptions) {
    let p: Vec<(usize, Option<f64>)> = {
        let (with, fits): (Vec<usize>, Vec<super::cox::Fitted<'_>>) = ok
            .iter()
            .filter_map(|&ri| {
                let r = refits[ri].residuals.as_deref()?;
                let Q = refits[ri].tangent.as_ref()?;
                Some((ri, super::cox::Fitted { r, Q }))
            })
            .unzip();
        // Independent per refit (own seed): in parallel, as the refits themselves are.
        with.par_iter()
            .enumerate()
            .filter(|&(_, &ri)| ri != best)
            .map(|(b, &ri)| {
                let seed = opts.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(ri as u64);
                (ri, super::cox::bootstrap_p(b, &fits, opts.draws, seed))
            })
            .collect()
    };
    for (ri, v) in p {
        refits[ri].cox_p = v;
    }
}

/// The verdict's cluster: fit, not parsimony, decides who cannot be told apart — an effect
/// whose exact refit reaches the adopted one's χ² (within `cluster_chi2`) explains the data
/// as well, whatever its parameter count; [`by_evidence`] only orders them. A family the screening cannot
/// separate from the best (canonical correlation) and whose exact refit failed is not
/// excluded by the data: it stays in the cluster.
fn exact_cluster(
    out: &Adoption,
    ok: &[usize],
    best: usize,
    screening_cluster: &ScreeningClusters,
    opts: &DiagnoseOptions,
) -> (Vec<&'static str>, Vec<String>) {
    let best_chi2 = out.refits[best].chi2.expect("an ok refit has chi2");
    let z_level = opts.cluster_alpha.map(normal_quantile);
    let z_of = |r: &RefitRecord| match (&out.refits[best].residuals, &r.residuals) {
        (Some(a), Some(b)) => vuong(a, b, out.refits[best].added_parameters, r.added_parameters),
        _ => None,
    };
    let mut fams: BTreeMap<&'static str, (&RefitRecord, Option<f64>)> = BTreeMap::new();
    for &ri in ok {
        let r = &out.refits[ri];
        let z = z_of(r);
        let close = r.chi2.expect("ok") <= best_chi2 + opts.cluster_chi2;
        // Not significantly worse by Vuong's one-sided test (or predicting the readings alike).
        let not_worse = z_level.is_some_and(|zl| z.is_none_or(|z| z < zl));
        // Not rejected by Cox's bootstrap under this refit's own model.
        let not_rejected = opts
            .cluster_bootstrap
            .is_some_and(|level| ri != best && r.cox_p.is_some_and(|p| p > level));
        if close || not_worse || not_rejected {
            let e = fams.entry(r.effect).or_insert((r, z));
            if by_evidence(r, e.0).is_lt() {
                *e = (r, z);
            }
        }
    }
    let mut v: Vec<(&'static str, (&RefitRecord, Option<f64>))> = fams.into_iter().collect();
    v.sort_by(|a, b| by_evidence(a.1 .0, b.1 .0));
    let adopted = out.refits[best].effect;
    let mut reasons: Vec<String> = v
        .iter()
        .filter(|(fam, _)| *fam != adopted)
        .map(|(fam, (r, z))| refit_reason(fam, r, *z, adopted, best_chi2, opts))
        .collect();
    let v: Vec<(&'static str, &RefitRecord)> = v.into_iter().map(|(f, (r, _))| (f, r)).collect();
    let mut cluster: Vec<&'static str> = v.into_iter().map(|x| x.0).collect();
    first_order_neighbours(out, adopted, screening_cluster, opts, &mut cluster, &mut reasons);
    (cluster, reasons)
}

/// Each odds sentence of [`by_prior_odds`] added to its family's reason in the cluster (the
/// reasons are in the cluster's order, the adopted family left out; every family of the tie is
/// in the cluster, its refit being within `cluster_chi2` of the chosen one's), and the adopted
/// family put first (the odds may have adopted one whose likelihood-ratio p is not the
/// smallest; the others keep their order).
fn with_odds(
    cluster: &mut Vec<&'static str>,
    reasons: &mut [String],
    adopted: &'static str,
    odds: &BTreeMap<&'static str, String>,
) {
    for (fam, why) in cluster.iter().filter(|f| **f != adopted).zip(reasons.iter_mut()) {
        if let Some(s) = odds.get(fam) {
            why.push_str("; ");
            why.push_str(s);
        }
    }
    if let Some(i) = cluster.iter().position(|f| *f == adopted) {
        let a = cluster.remove(i);
        cluster.insert(0, a);
    }
}

/// Why family `fam`'s exact refit `r` (Vuong's z where computed) is in the cluster of the
/// adopted family's refit of χ² `best_chi2`: within `cluster_chi2` of it, not rejected by Cox's
/// bootstrap, or not significantly worse by Vuong's test.
fn refit_reason(
    fam: &str,
    r: &RefitRecord,
    z: Option<f64>,
    adopted: &str,
    best_chi2: f64,
    opts: &DiagnoseOptions,
) -> String {
    let chi2 = r.chi2.expect("ok");
    let cox = opts.cluster_bootstrap.zip(r.cox_p).filter(|(level, p)| p > level);
    if chi2 <= best_chi2 + opts.cluster_chi2 {
        format!(
            "{fam}: its exact refit ({}) reaches χ² {chi2:.2}, within {} (cluster_chi2) of the adopted {adopted}'s {best_chi2:.2}",
            r.location,
            crate::util::num(opts.cluster_chi2)
        )
    } else if let Some((level, p)) = cox {
        format!(
            "{fam}: its exact refit ({}) reaches χ² {chi2:.2} against the adopted {adopted}'s {best_chi2:.2}, \
             no more than the noise would leave were {fam} the truth (Cox's test by a parametric bootstrap \
             under its refit: p = {p:.3} > {})",
            r.location,
            crate::util::num(level)
        )
    } else {
        format!(
            "{fam}: its exact refit ({}) reaches χ² {chi2:.2} against the adopted {adopted}'s {best_chi2:.2}, \
             not significantly worse by Vuong's test of the two non-nested refits ({}; one-sided level {})",
            r.location,
            z.map_or("they predict the readings alike".to_string(), |z| format!("z = {z:.2}")),
            crate::util::num(opts.cluster_alpha.unwrap_or(0.0))
        )
    }
}

/// The screening's first-order neighbours of the adopted family added to the cluster, with
/// their reasons: a family whose whitened span reproduces the adopted one's fitted change (or
/// the other way round) to `collinear_correlation` after the joint parameters are projected
/// out, or one whose exact refit failed and that is close to the adopted one to first order.
fn first_order_neighbours(
    out: &Adoption,
    adopted: &'static str,
    screening_cluster: &ScreeningClusters,
    opts: &DiagnoseOptions,
    cluster: &mut Vec<&'static str>,
    reasons: &mut Vec<String>,
) {
    let Some(sc) = screening_cluster.get(adopted) else {
        return;
    };
    for &(fam, rho, cos) in sc {
        if cluster.contains(&fam) {
            continue;
        }
        let refit_failed = out
            .refits
            .iter()
            .any(|r| r.step == 0 && r.effect == fam && r.status != RefitStatus::Ok);
        let angle = rho.clamp(-1.0, 1.0).acos().to_degrees();
        // Either way round: the adopted family's fitted change in this one's span, or this
        // one's (its own best entry's) in the adopted one's.
        let back = screening_cluster
            .get(fam)
            .and_then(|v| v.iter().find(|x| x.0 == adopted))
            .map_or(0.0, |x| x.2);
        let cos = if back > cos { back } else { cos };
        if cos >= opts.collinear_correlation {
            let off = cos.clamp(-1.0, 1.0).acos().to_degrees();
            cluster.push(fam);
            reasons.push(format!(
                "{fam}: to first order one reproduces the other's fitted change after the joint parameters \
                 are projected out ({off:.1}° from its span; canonical correlation {rho:.4}, principal angle \
                 {angle:.1}°): this test cannot tell {fam} and {adopted} apart"
            ));
        } else if refit_failed {
            cluster.push(fam);
            reasons.push(format!(
                "{fam}: an exact refit of it failed (refits[].reason), and to first order it is close to {adopted} (canonical \
                 correlation {rho:.4}, principal angle {angle:.1}°)"
            ));
        }
    }
}

/// When the adopted effect changes a member that is a joint's branch element (its stiffness
/// or shear), the joint region explains it as well: the full joint of the region condenses the
/// branch elements, so it reproduces any change of them exactly (issue 24: a shell-modelled
/// joint region was named a branch member's stiffness error, and a test engineer would change
/// a section that is right). The reason, or None.
fn inside_a_joint_region(base: &Model, e: &Effect) -> Option<String> {
    if !matches!(e.family, Family::MemberStiffnessError | Family::ShearDeformation) {
        return None;
    }
    let Site::Element(id) = e.site else {
        return None;
    };
    let j = base.joints.iter().find(|j| j.branches.contains(&id))?;
    Some(format!(
        "joint_region: element {id} is a branch element of joint {}, inside its region: the full joint of the \
         region reproduces any change of it exactly, so this test cannot tell a stiffness error of the element \
         from the joint region's",
        j.id
    ))
}

/// Run the adaptation over `pool` (prepared effects, in screening order) from the baseline
/// model `base` (its joints at the baseline estimate, χ² `chi2_0` with `p_0` joint
/// parameters). `screening_cluster` maps a family to the families its best screened location
/// cannot be separated from at first order. `starts.alt`: the baseline estimate, when `base`
/// restarted a spring at its bound (a second start of the first step's joint fits);
/// `starts.nominal`: the model's nominal joint parameters (the refits' polish).
///
/// # Panics
///
/// If the chosen refit is not among the step's tried refits; `choose` picks from the tried
/// refits only, so this does not happen.
#[allow(clippy::too_many_arguments)]
pub fn adopt(
    base: &Model,
    pool: &[Effect],
    readings: &[Reading],
    V: Option<&Mat<f64>>,
    chi2_0: f64,
    p_0: usize,
    screening_cluster: &ScreeningClusters,
    starts: JointStarts<'_>,
    opts: &DiagnoseOptions,
) -> Adoption {
    let n = readings.len();
    let mut out = Adoption::none();
    let mut st = State {
        k_baseline: starts.alt.map(|k| k.to_vec()),
        k_nominal: starts.nominal.map(|k| k.to_vec()),
        effects: vec![],
        theta: vec![],
        k: None,
        chi2: chi2_0,
        p: p_0,
    };
    for step in 0..opts.max_steps {
        let dof_cur = n.saturating_sub(st.p + st.theta.len());
        if step > 0 && chi2_sf(st.chi2, dof_cur) >= opts.alpha {
            break;
        }
        let mut tried = refit_step(step, base, pool, &st, (readings, V), &mut out, opts);
        let ok: Vec<usize> = tried
            .iter()
            .map(|x| x.1)
            .filter(|&ri| out.refits[ri].chi2_drop.is_some_and(|d| d > 0.0))
            .collect();
        let Some(mut best) = choose(&out.refits, &ok, tried.len(), opts.alpha) else {
            break;
        };
        let mut odds = BTreeMap::new();
        if step == 0 && opts.prior_odds {
            let sig: Vec<usize> = significant(&out.refits, &ok, tried.len(), opts.alpha).collect();
            let chosen = best;
            (best, odds) = by_prior_odds(&out.refits, &sig, chosen, screening_cluster, opts);
            if best != chosen {
                let (r, c) = (&out.refits[chosen], &out.refits[best]);
                let note = format!(
                    "adopted over {} ({}), which the likelihood ratio chose (its refit χ² {:.3}, this one's {:.3}): \
                     this test cannot tell the two apart, and their posterior odds under the library's priors decide \
                     (the verdict's cluster_reasons)",
                    r.effect,
                    r.location,
                    r.chi2.unwrap_or(f64::NAN),
                    c.chi2.unwrap_or(f64::NAN)
                );
                out.refits[best].notes.push(note);
                out.refits[best].odds_over = Some(out.refits[chosen].effect);
            }
        }
        let pos = tried.iter().position(|x| x.1 == best).expect("best is tried");
        if step == 0 {
            if opts.cluster_bootstrap.is_some() {
                cox_against(&mut out.refits, &ok, best, opts);
            }
            (out.cluster, out.cluster_reasons) = exact_cluster(&out, &ok, best, screening_cluster, opts);
            with_odds(
                &mut out.cluster,
                &mut out.cluster_reasons,
                out.refits[best].effect,
                &odds,
            );
            let adopted = (out.refits[best].residuals.clone(), out.refits[best].added_parameters);
            for &ri in &ok {
                if let (Some(a), Some(b)) = (&adopted.0, &out.refits[ri].residuals) {
                    out.refits[ri].vuong_z = if ri == best {
                        None
                    } else {
                        vuong(a, b, adopted.1, out.refits[ri].added_parameters)
                    };
                }
            }
            if let Some(why) = inside_a_joint_region(base, &pool[tried[pos].0]) {
                if !out.cluster.contains(&Family::JointRegion.name()) {
                    out.cluster.push(Family::JointRegion.name());
                    out.cluster_reasons.push(why);
                }
            }
        }
        let (pi, ri, f) = tried.swap_remove(pos);
        st.effects.push(pool[pi].clone());
        st.theta = f.theta.clone();
        st.chi2 = f.chi2;
        st.p = f.estimate.values.len();
        st.k = Some(f.model.joints.iter().map(|j| j.parameters.clone()).collect());
        out.adopted.push((pi, ri));
        out.loo_after.push(
            opts.loo
                .then(|| held_out(base, &st.effects, &f, readings, V, &opts.refit)),
        );
        out.fits.push(f);
    }
    if opts.loo && !out.adopted.is_empty() {
        let starts = JointStarts {
            alt: st.k_baseline.as_deref(),
            ..JointStarts::default()
        };
        out.loo_initial = Some(match refit(base, &[], &[], starts, readings, V, &opts.refit) {
            Ok(f) => held_out(base, &[], &f, readings, V, &opts.refit),
            Err(e) => HeldOut::failed(&e.to_string()),
        });
    }
    out
}

/// The shrinkage report from the adoption: one step per adopted effect, measured on the
/// model with the effect written in (χ² before and after, share of the excess misfit, the
/// joint parameters' shift, held-out errors before and after).
pub fn shrinkage(
    base: &Estimate,
    lib: &Library,
    scr: &Screening,
    pool: &[Effect],
    adoption: &Adoption,
    opts: &DiagnoseOptions,
    u: &Undefined,
) -> Shrinkage {
    let (chi2, dof) = (base.chi2, base.dof);
    let excess0 = (chi2 - dof as f64).max(0.0);
    let share = |before: f64, after: f64| (excess0 > 0.0).then(|| (before - after) / excess0);
    let mut steps = vec![];
    let (mut chi2_prev, mut est_prev) = (chi2, base);
    for (si, (&(pi, ri), f)) in adoption.adopted.iter().zip(&adoption.fits).enumerate() {
        let rec = &adoption.refits[ri];
        let e = &pool[pi];
        let shift = est_prev
            .names
            .iter()
            .enumerate()
            .filter_map(|(j, nm)| {
                let a = f.estimate.names.iter().position(|x| x == nm)?;
                let z = (f.estimate.values[a] - est_prev.values[j]) / est_prev.std[j];
                Some((
                    nm.clone(),
                    u.check(|| format!("shrinkage.steps[{si}].joint_shift_in_std.{nm}"), z),
                ))
            })
            .collect();
        let score_statistic = lib
            .cands
            .iter()
            .position(|c| c.family == e.family && c.site == e.site)
            .and_then(|ci| {
                u.check(
                    || format!("shrinkage.steps[{si}].score_statistic"),
                    scr.scored[ci].statistic,
                )
            });
        steps.push(Step {
            effect: e.family.name(),
            location: e.location.clone(),
            variant: e.variant(),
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
    let chi2_final = last.map(|f| f.chi2).unwrap_or(chi2);
    let dof_final = last.map(|f| f.dof).unwrap_or(dof);
    let p_value_final = chi2_sf(chi2_final, dof_final);
    Shrinkage {
        steps,
        chi2_initial: chi2,
        chi2_final,
        dof_final,
        p_value_final,
        accepted: p_value_final >= opts.alpha,
        share_of_excess_explained: share(chi2, chi2_final),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A record with only what the choice reads, its p-values and BIC from the closed forms.
    #[test]
    fn vuongs_statistic_and_the_normal_quantile_match_hand_values() {
        // l = ½(b² − a²) = [−½, ½, ½, ½]: LR = 1, ω² = 3/16, z = 1 / (2 · √(3/16)) = 2/√3.
        let (a, b) = ([1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 1.0, 1.0]);
        let z = vuong(&a, &b, 1, 1).unwrap();
        assert!((z - 2.0 / 3f64.sqrt()).abs() < 1e-12, "{z}");
        // Schwarz's correction for one more parameter in the adopted fit: LR − ½ ln 4.
        let z = vuong(&a, &b, 2, 1).unwrap();
        assert!((z - (1.0 - 0.5 * 4f64.ln()) / (2.0 * (3.0f64 / 16.0).sqrt())).abs() < 1e-12);
        // Equal fits: no test.
        assert!(vuong(&a, &a, 1, 1).is_none());
        // z_{0.95} and z_{0.975} from the tables.
        assert!((normal_quantile(0.05) - 1.6448536269514722).abs() < 1e-9);
        assert!((normal_quantile(0.025) - 1.959963984540054).abs() < 1e-9);
    }

    fn rec(drop: f64, q: usize, chi2_0: f64, n: usize) -> RefitRecord {
        RefitRecord {
            step: 0,
            effect: "x",
            location: String::new(),
            variant: None,
            with: vec![],
            status: RefitStatus::Ok,
            reason: None,
            converged: Some(true),
            iterations: Some(1),
            chi2: Some(chi2_0 - drop),
            chi2_drop: Some(drop),
            added_parameters: q,
            bic: Some(chi2_0 - drop + q as f64 * (n as f64).ln()),
            lr_p_value: Some(chi2_sf(drop, q)),
            lr_log_p_value: Some(chi2_log_sf(drop, q)),
            fitted: vec![],
            notes: vec![],
            vuong_z: None,
            log_evidence: None,
            odds_over: None,
            residuals: None,
            cox_p: None,
            tangent: None,
        }
    }

    /// Seed 17 hard h14's numbers (130 readings, χ² 146.9, six refits): a 12-parameter
    /// coupling that drops χ² by 40.6 (p = 5e-5) is chosen over a one-parameter bias that
    /// drops it by 4.2 (p = 0.04), which BIC prefers and which is not significant at α/6.
    #[test]
    fn the_most_significant_refit_is_chosen_not_the_best_bic() {
        let (chi2_0, n) = (146.9, 130);
        let refits = vec![rec(40.6, 12, chi2_0, n), rec(4.2, 1, chi2_0, n), rec(2.5, 1, chi2_0, n)];
        assert!(
            refits[1].bic < refits[0].bic,
            "BIC prefers the bias: the case discriminates"
        );
        assert!(refits[0].lr_p_value.unwrap() < 0.05 / 6.0 && refits[1].lr_p_value.unwrap() > 0.05 / 6.0);
        assert_eq!(choose(&refits, &[0, 1, 2], 6, 0.05), Some(0));
        // Without the coupling nothing is significant: the adaptation stops.
        assert_eq!(choose(&refits, &[1, 2], 6, 0.05), None);
    }

    /// Past underflow (drops of thousands) the log p still orders: the larger drop on the same
    /// parameter count wins, and one parameter beats three for nearly the same drop.
    #[test]
    fn the_choice_orders_past_underflow() {
        let refits = vec![
            rec(3000.0, 3, 4000.0, 600),
            rec(3010.0, 3, 4000.0, 600),
            rec(3000.0, 1, 4000.0, 600),
        ];
        assert_eq!(refits[0].lr_p_value, Some(0.0), "the p-value itself underflows");
        assert_eq!(choose(&refits, &[0, 1], 10, 0.05), Some(1));
        assert_eq!(choose(&refits, &[0, 2], 10, 0.05), Some(2));
    }

    /// The odds decide only between families collinear to first order: the larger evidence
    /// wins there (with its odds in the other's sentence), while a family of larger evidence
    /// that the test can tell apart (cosine 0.9 < 0.99), or another variant of the chosen
    /// family, changes nothing.
    #[test]
    fn the_odds_decide_between_collinear_families_only() {
        let with = |effect: &'static str, drop: f64, z: f64| RefitRecord {
            effect,
            log_evidence: Some(z),
            ..rec(drop, 1, 100.0, 50)
        };
        // The modulus has the larger drop (chosen by the likelihood ratio), the load scale the
        // larger evidence; the sensor gain larger still, but separable.
        let refits = vec![
            with("member_stiffness_error", 60.2, -41.2),
            with("load_scale", 60.1, -40.7),
            with("sensor_gain", 40.0, -30.0),
            // Another variant of the chosen family: never picked by the odds.
            with("member_stiffness_error", 59.0, -35.0),
            // Collinear, of larger evidence, but its refit is 30 χ² units worse: the data decide.
            with("load_error", 30.0, -20.0),
        ];
        let mut sc = ScreeningClusters::new();
        sc.insert(
            "member_stiffness_error",
            vec![("load_scale", 1.0, 0.9999), ("sensor_gain", 0.95, 0.9)],
        );
        let opts = DiagnoseOptions::default();
        let (pick, said) = by_prior_odds(&refits, &[0, 1, 2, 3, 4], 0, &sc, &opts);
        assert_eq!(pick, 1);
        let s = &said["member_stiffness_error"];
        assert!(s.contains(&format!("{:.2}:1 for load_scale", (0.5f64).exp())), "{s}");
        assert!(!said.contains_key("sensor_gain") && !said.contains_key("load_error"));
        // Equal evidence: the likelihood ratio's choice stays.
        let mut equal = refits.clone();
        equal[1].log_evidence = equal[0].log_evidence;
        assert_eq!(by_prior_odds(&equal, &[0, 1, 2, 3, 4], 0, &sc, &opts).0, 0);
        // Without an evidence for the chosen refit (a one-sided family), nothing changes.
        let mut none = refits.clone();
        none[0].log_evidence = None;
        assert_eq!(by_prior_odds(&none, &[0, 1, 2], 0, &sc, &opts).0, 0);
        // The cosine read either way round.
        let mut back = ScreeningClusters::new();
        back.insert("load_scale", vec![("member_stiffness_error", 1.0, 0.995)]);
        assert_eq!(by_prior_odds(&refits, &[0, 1, 2], 0, &back, &opts).0, 1);
    }
}
