//! Exact refit of the model with effects added (docs/diagnosis.md, "Exact adaptation"):
//! minimize χ²(k, θ) = ‖L⁻¹(y − h(model'(θ), k))‖² over the joint parameters k and the effect
//! parameters θ of [`super::transform`], on the transformed model itself.
//!
//! Variable projection (Golub & Pereyra 1973): for each θ the joint parameters are the
//! paper's estimator on model'(θ) (fixed point + Gauss-Newton, Eqs. 6-11, analytic in k);
//! θ moves by Levenberg-Marquardt on the profiled residual, whose Jacobian is Kaufman's
//! (I − QQᵀ) ∂r/∂θ with Q an orthonormal basis of the whitened ∂r/∂k, and ∂r/∂θ by forward
//! differences of the exact response (each costs one model build and condensation). Every
//! step solves a least-squares problem by QR; the covariance comes from the SVD of the full
//! whitened Jacobian [∂r/∂k · D, ∂r/∂θ].
#![allow(non_snake_case)]

use super::transform::{apply_all, relabel_all, Effect};
use crate::frame::model::Model;
use crate::frame::Structure;
use crate::identify::gauss_newton::lm_step;
use crate::identify::{covariance_factor, identify, Estimate, Options, Problem};
use crate::io::Reading;
use crate::Error;
use faer::Mat;
use rayon::prelude::*;
use serde::Serialize;

/// Refit options (the same convergence rules as the joint fit: a relative χ² change or a step
/// below tolerance; a stall is reported, not called converged).
#[derive(Debug, Clone)]
pub struct RefitOptions {
    pub max_iterations: usize,
    /// Converged when χ² falls by less than this fraction in an accepted step...
    pub chi2_tol: f64,
    /// ...or the largest step in θ is below this.
    pub step_tol: f64,
    /// Forward-difference step in θ (times 1 + |θ|).
    pub fd_step: f64,
}

impl RefitOptions {
    /// The options' own checks (in the core, so that a Rust caller gets the same errors).
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |m: String| Err(Error::InvalidArgument(m));
        if self.max_iterations == 0 {
            return bad("refit.max_iterations = 0: at least one iteration is needed".into());
        }
        for (what, v) in [
            ("refit.chi2_tol", self.chi2_tol),
            ("refit.step_tol", self.step_tol),
            ("refit.fd_step", self.fd_step),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{what} = {v} must be positive and finite"));
            }
        }
        Ok(())
    }
}

impl Default for RefitOptions {
    fn default() -> Self {
        RefitOptions {
            max_iterations: 30,
            chi2_tol: 1e-9,
            step_tol: 1e-7,
            fd_step: 1e-6,
        }
    }
}

/// The result of one exact refit.
#[derive(Debug, Clone)]
pub struct Refit {
    pub theta: Vec<f64>,
    /// Standard deviations of θ from the full Jacobian (None where not determined).
    pub theta_std: Vec<Option<f64>>,
    /// The paper's estimate on the adapted model at θ̂ (conditional on θ̂).
    pub estimate: Estimate,
    /// The adapted model: effects at θ̂, joint parameters at k̂.
    pub model: Model,
    /// The readings as the adapted model names them.
    pub readings: Vec<Reading>,
    pub chi2: f64,
    /// Readings − joint parameters − effect parameters.
    pub dof: usize,
    pub converged: bool,
    pub iterations: usize,
    /// θ components that ended on a bound (names).
    pub at_bound: Vec<String>,
    pub notes: Vec<String>,
}

/// One evaluation of the profile: model'(θ) with the joint parameters refitted.
struct Profile {
    model: Model,
    readings: Vec<Reading>,
    est: Estimate,
    /// Whitened, scaled ∂r/∂k at k̂.
    Jk: Mat<f64>,
}

/// Write joint parameters into `m` where the shapes agree (an added joint keeps its start; a
/// known joint keeps what the effect parameters set).
fn with_joints(mut m: Model, k: Option<&[Vec<f64>]>) -> Model {
    if let Some(k) = k {
        for (j, kv) in m.joints.iter_mut().zip(k) {
            if kv.len() == j.parameters.len() && !j.known {
                j.parameters = kv.clone();
            }
        }
    }
    m
}

fn sub_covariance(V: Option<&Mat<f64>>, idx: &[usize]) -> Option<Mat<f64>> {
    V.map(|V| Mat::from_fn(idx.len(), idx.len(), |a, b| V[(idx[a], idx[b])]))
}

struct Setup<'a> {
    base: &'a Model,
    effects: &'a [Effect],
    readings: &'a [Reading],
    /// Cholesky factor of the readings' covariance: the readings are the same at every θ
    /// (only relabelled), so V_m is checked and factored once per refit, not per evaluation.
    L: Mat<f64>,
}

impl Setup<'_> {
    fn model_at(&self, theta: &[f64], k: Option<&[Vec<f64>]>) -> Result<(Model, Vec<Reading>), Error> {
        let m = apply_all(self.base, self.effects, theta).map_err(Error::InvalidArgument)?;
        let m = with_joints(m, k);
        let rd = relabel_all(self.effects, self.readings, &m);
        Ok((m, rd))
    }

    fn profile(&self, theta: &[f64], k: Option<&[Vec<f64>]>) -> Result<Profile, Error> {
        let (mut m, rd) = self.model_at(theta, k)?;
        let s = Structure::build(&m)?;
        let prob = Problem::with_factor(&s, &rd, self.L.clone())?;
        let est = identify(&prob, &s.nominal_parameters(), &Options::default())?;
        let Jk = crate::identify::covariance::whitened_scaled_jacobian(&prob, &est.values)?.Js;
        for (j, kv) in m.joints.iter_mut().zip(prob.split(&est.values)) {
            j.parameters = kv;
        }
        Ok(Profile {
            model: m,
            readings: rd,
            est,
            Jk,
        })
    }

    /// Whitened residual at θ with the joint parameters held at `k`.
    fn residual(&self, theta: &[f64], k: &[Vec<f64>]) -> Result<Vec<f64>, Error> {
        let (m, rd) = self.model_at(theta, Some(k))?;
        let s = Structure::build(&m)?;
        let prob = Problem::with_factor(&s, &rd, self.L.clone())?;
        let (h, _) = prob.response_and_jacobian(&prob.flatten(k), false)?;
        let r = prob.whitened_residual(&h);
        Ok((0..r.nrows()).map(|i| r[(i, 0)]).collect())
    }

    /// ∂r/∂θ by forward differences at fixed k (steps pointing into the box).
    fn jacobian_theta(
        &self,
        theta: &[f64],
        k: &[Vec<f64>],
        r0: &[f64],
        opts: &RefitOptions,
    ) -> Result<Mat<f64>, Error> {
        let (lo, hi) = bounds(self.effects);
        let n = r0.len();
        let mut J = Mat::<f64>::zeros(n, theta.len());
        for j in 0..theta.len() {
            let mut h = opts.fd_step * (1.0 + theta[j].abs());
            if theta[j] + h > hi[j] {
                h = -h;
            }
            let mut t = theta.to_vec();
            t[j] = (theta[j] + h).max(lo[j]);
            let rj = self.residual(&t, k)?;
            for i in 0..n {
                J[(i, j)] = (rj[i] - r0[i]) / h;
            }
        }
        Ok(J)
    }
}

fn bounds(effects: &[Effect]) -> (Vec<f64>, Vec<f64>) {
    (
        effects.iter().flat_map(|e| e.lower.iter().copied()).collect(),
        effects.iter().flat_map(|e| e.upper.iter().copied()).collect(),
    )
}

/// Standard deviations of the θ columns from the SVD of X = [Jk, Jθ]:
/// cov = V Σ⁻² Vᵀ, so std_j = ‖V_j,: / σ‖; None when X is rank deficient there.
fn theta_std(Jk: &Mat<f64>, Jt: &Mat<f64>) -> Vec<Option<f64>> {
    let (n, p, q) = (Jk.nrows(), Jk.ncols(), Jt.ncols());
    let X = Mat::<f64>::from_fn(n, p + q, |i, j| if j < p { Jk[(i, j)] } else { Jt[(i, j - p)] });
    let Ok(svd) = X.thin_svd() else {
        return vec![None; q];
    };
    let s = svd.S().column_vector();
    let V = svd.V();
    let smax = (0..s.nrows()).map(|i| s[i]).fold(0.0f64, f64::max);
    (0..q)
        .map(|j| {
            let mut v = 0.0;
            for a in 0..s.nrows() {
                if s[a] <= 1e-10 * smax {
                    if V[(p + j, a)].abs() > 1e-8 {
                        return None;
                    }
                    continue;
                }
                v += (V[(p + j, a)] / s[a]).powi(2);
            }
            Some(v.sqrt())
        })
        .collect()
}

/// Refit (k, θ) of `effects` added to `base`, from θ = `theta0` and the joint parameters
/// written in `base` (or `k0`, one vector per joint of the changed model).
pub fn refit(
    base: &Model,
    effects: &[Effect],
    theta0: &[f64],
    k0: Option<&[Vec<f64>]>,
    readings: &[Reading],
    V: Option<&Mat<f64>>,
    opts: &RefitOptions,
) -> Result<Refit, Error> {
    let setup = Setup {
        base,
        effects,
        readings,
        L: covariance_factor(readings, V.cloned())?,
    };
    let (lo, hi) = bounds(effects);
    let mut theta: Vec<f64> = theta0
        .iter()
        .zip(lo.iter().zip(&hi))
        .map(|(t, (l, h))| t.clamp(*l, *h))
        .collect();
    let mut cur = setup.profile(&theta, k0)?;
    let q = theta.len();
    let mut notes = vec![];
    let mut converged = q == 0 && cur.est.converged;
    let mut iterations = 0;
    let mut lambda = 1e-3;
    let k_of = |p: &Profile| -> Vec<Vec<f64>> { p.model.joints.iter().map(|j| j.parameters.clone()).collect() };
    while q > 0 && iterations < opts.max_iterations {
        iterations += 1;
        let k = k_of(&cur);
        let r0 = &cur.est.residuals;
        let J = setup.jacobian_theta(&theta, &k, r0, opts)?;
        let Qk = cur.Jk.qr().compute_thin_Q();
        let Jp = &J - &Qk * (Qk.transpose() * &J);
        let mut accepted = None;
        let mut last_step = f64::INFINITY;
        for _ in 0..12 {
            // Projected Levenberg-Marquardt: [Jp; √λ D] δ = [−r; 0].
            let d = lm_step(&Jp, &r0.iter().map(|v| -v).collect::<Vec<_>>(), lambda);
            let t: Vec<f64> = (0..q).map(|j| (theta[j] + d[j]).clamp(lo[j], hi[j])).collect();
            last_step = (0..q).map(|j| (t[j] - theta[j]).abs()).fold(0.0, f64::max);
            if last_step == 0.0 {
                break;
            }
            match setup.profile(&t, Some(&k)) {
                Ok(p) if p.est.chi2 < cur.est.chi2 => {
                    lambda = (lambda / 3.0).max(1e-12);
                    accepted = Some((t, p));
                    break;
                }
                _ => lambda *= 5.0,
            }
        }
        let Some((t, p)) = accepted else {
            // No step lowers χ²: a stationary point when the last trial step was negligible.
            converged = last_step < opts.step_tol.sqrt() && cur.est.converged;
            if !converged {
                notes.push(format!(
                    "iteration {iterations}: no step in the effect parameters lowers chi2; stopped without convergence"
                ));
            }
            break;
        };
        let drop = cur.est.chi2 - p.est.chi2;
        let step = (0..q).map(|j| (t[j] - theta[j]).abs()).fold(0.0, f64::max);
        theta = t;
        cur = p;
        if drop <= opts.chi2_tol * cur.est.chi2.max(1.0) || step < opts.step_tol {
            converged = cur.est.converged;
            break;
        }
    }
    if q > 0 && iterations >= opts.max_iterations && !converged {
        notes.push(format!("no convergence in {} iterations", opts.max_iterations));
    }
    if !cur.est.converged {
        notes.push("the joint fit at the final effect parameters did not converge".into());
    }
    let std = if q > 0 {
        let k = k_of(&cur);
        let J = setup.jacobian_theta(&theta, &k, &cur.est.residuals, opts)?;
        theta_std(&cur.Jk, &J)
    } else {
        vec![]
    };
    let names: Vec<&String> = effects.iter().flat_map(|e| e.names.iter()).collect();
    let at_bound: Vec<String> = (0..q)
        .filter(|&j| theta[j] <= lo[j] + 1e-9 || theta[j] >= hi[j] - 1e-9)
        .map(|j| names[j].clone())
        .collect();
    if !at_bound.is_empty() {
        notes.push(format!("effect parameters at their bounds: {}", at_bound.join(", ")));
    }
    let n = readings.len();
    let p = cur.est.values.len();
    Ok(Refit {
        theta,
        theta_std: std,
        chi2: cur.est.chi2,
        dof: n.saturating_sub(p + q),
        estimate: cur.est,
        model: cur.model,
        readings: cur.readings,
        converged,
        iterations,
        at_bound,
        notes,
    })
}

/// One leave-one-load-case-out fold.
#[derive(Debug, Clone, Serialize)]
pub struct Fold {
    pub case: String,
    pub used: bool,
    /// Why the fold was skipped (its refit or prediction failed).
    pub reason: Option<String>,
    /// Whitened rms of the held-out case's prediction error.
    pub rms: Option<f64>,
}

/// Leave-one-load-case-out prediction error of a refit (its model and θ̂ as the start).
#[derive(Debug, Clone, Serialize)]
pub struct HeldOut {
    /// √(Σ‖r_c‖² / n) over the folds used: ≈ 1 when the model predicts at the noise level.
    pub normalized: Option<f64>,
    pub translation_mm: Option<f64>,
    pub rotation_mrad: Option<f64>,
    pub folds_used: usize,
    pub folds_skipped: usize,
    pub folds: Vec<Fold>,
}

impl HeldOut {
    /// No fold could run: the reason is kept, no number is made up.
    pub fn failed(reason: &str) -> HeldOut {
        HeldOut {
            normalized: None,
            translation_mm: None,
            rotation_mrad: None,
            folds_used: 0,
            folds_skipped: 1,
            folds: vec![Fold {
                case: "(all)".into(),
                used: false,
                reason: Some(reason.to_string()),
                rms: None,
            }],
        }
    }
}

/// A held-out case's prediction: whitened residuals, raw residuals, and which are rotations.
type Prediction = (Vec<f64>, Vec<f64>, Vec<bool>);

/// Leave each load case out, refit (k, θ) on the rest, predict the case.
pub fn held_out(
    base: &Model,
    effects: &[Effect],
    fit: &Refit,
    readings: &[Reading],
    V: Option<&Mat<f64>>,
    opts: &RefitOptions,
) -> HeldOut {
    let mut cases: Vec<&str> = readings.iter().map(|r| r.case.as_str()).collect();
    cases.dedup();
    cases.sort_unstable();
    cases.dedup();
    let k: Vec<Vec<f64>> = fit.model.joints.iter().map(|j| j.parameters.clone()).collect();
    let (mut ss, mut n, mut st, mut nt, mut sr, mut nr) = (0.0, 0usize, 0.0, 0usize, 0.0, 0usize);
    let mut folds = vec![];
    // Folds are independent refits: run them in parallel, account for them in case order.
    let predictions: Vec<(&str, Result<Prediction, Error>)> = cases
        .par_iter()
        .map(|&case| {
            let keep: Vec<usize> = (0..readings.len()).filter(|&i| readings[i].case != case).collect();
            let held: Vec<usize> = (0..readings.len()).filter(|&i| readings[i].case == case).collect();
            let sub = |idx: &[usize]| idx.iter().map(|&i| readings[i].clone()).collect::<Vec<_>>();
            let predict = || -> Result<Prediction, Error> {
                let f = refit(
                    base,
                    effects,
                    &fit.theta,
                    Some(&k),
                    &sub(&keep),
                    sub_covariance(V, &keep).as_ref(),
                    opts,
                )?;
                let rd = relabel_all(effects, &sub(&held), &f.model);
                let s = Structure::build(&f.model)?;
                let prob = Problem::new(&s, &rd, sub_covariance(V, &held))?;
                let kf = prob.flatten(&f.model.joints.iter().map(|j| j.parameters.clone()).collect::<Vec<_>>());
                let (h, _) = prob.response_and_jacobian(&kf, false)?;
                let r = prob.whitened_residual(&h);
                let raw: Vec<f64> = (0..h.len()).map(|i| prob.y[i] - h[i]).collect();
                let rot = rd.iter().map(|x| x.label.dof.is_rotation()).collect();
                Ok(((0..r.nrows()).map(|i| r[(i, 0)]).collect(), raw, rot))
            };
            (case, predict())
        })
        .collect();
    for (case, prediction) in predictions {
        match prediction {
            Ok((w, raw, rot)) => {
                let s2: f64 = w.iter().map(|x| x * x).sum();
                ss += s2;
                n += w.len();
                for (e, is_rot) in raw.iter().zip(rot) {
                    if is_rot {
                        sr += e * e;
                        nr += 1;
                    } else {
                        st += e * e;
                        nt += 1;
                    }
                }
                folds.push(Fold {
                    case: case.to_string(),
                    used: true,
                    reason: None,
                    rms: Some((s2 / w.len() as f64).sqrt()),
                });
            }
            Err(e) => folds.push(Fold {
                case: case.to_string(),
                used: false,
                reason: Some(e.to_string()),
                rms: None,
            }),
        }
    }
    let rms = |s: f64, n: usize, unit: f64| (n > 0).then(|| unit * (s / n as f64).sqrt());
    let used = folds.iter().filter(|f| f.used).count();
    HeldOut {
        normalized: rms(ss, n, 1.0),
        translation_mm: rms(st, nt, 1e3),
        rotation_mrad: rms(sr, nr, 1e3),
        folds_used: used,
        folds_skipped: folds.len() - used,
        folds,
    }
}
