//! Exact refit of the model with effects added (docs/diagnosis.md, "Exact adaptation"):
//! minimize χ²(k, θ) = ‖L⁻¹(y − h(model'(θ), k))‖² over the joint parameters k and the effect
//! parameters θ of [`super::transform`], on the transformed model itself.
//!
//! Both stages run on the estimator's one bounded trust-region driver
//! ([`crate::identify::fit::minimize`], with its certificate of first-order optimality):
//!
//! 1. **Variable projection** (Golub & Pereyra 1973; `Profiled`): for each θ the joint
//!    parameters are the paper's estimator on model'(θ) (Eqs. 6-11, analytic in k, warm-started);
//!    θ moves on the profiled residual, whose Jacobian is Kaufman's (I − QQᵀ) ∂r/∂θ with Q an
//!    orthonormal basis of the whitened ∂r/∂k. Robust far from the optimum; near it the joint
//!    fit's own tolerance makes the gain ratio noise, so this stage may stop uncertified.
//! 2. **(k, θ) together** (`Joint`): the driver from the first stage's end, in the joint fit's
//!    coordinates (ln k in its box) and θ, to the certificate.
//! 3. **Polish**: the joint fit at θ̂ from the nominal springs with the estimator's restarts;
//!    where it ends lower (the warm starts followed a basin of the poorly determined springs
//!    that the baseline's distortion chose), stage 2 goes on from there.
//!
//! ∂r/∂θ is by forward differences of the exact response at fixed k (each column one model
//! build and condensation). Every step solves a least-squares problem by QR; the covariance
//! comes from the SVD of the full whitened Jacobian [∂r/∂k · D, ∂r/∂θ]. Checked against an
//! independent SciPy fit of (ln k, θ) on realistic rig layouts
//! (`tests/python/realistic/test_refit_reference.py`).
#![allow(non_snake_case)]

use super::invalid;
use super::transform::{apply_all, relabel_all, Effect};
use crate::frame::model::Model;
use crate::frame::Structure;
use crate::identify::fit::{minimize, DriverOptions, Evaluation, JointResidual, Residual};
use crate::identify::{covariance_factor, identify, Estimate, Options, Problem};
use crate::io::Reading;
use crate::Error;
use faer::Mat;
use rayon::prelude::*;
use serde::Serialize;
use std::cell::RefCell;

/// Refit options. θ moves by the estimator's own bounded trust-region driver
/// ([`crate::identify::fit::minimize`]) with its certificate: converged only where the scaled
/// projected gradient and the decrease the Gauss-Newton step predicts are both below tolerance
/// (and the joint fit at the end is itself converged); a stall is reported, not called converged.
#[derive(Debug, Clone)]
pub struct RefitOptions {
    /// The driver's iteration limit, per stage (variable projection; (k, θ) together).
    pub max_iterations: usize,
    /// The certificate's projected-gradient tolerance ([`DriverOptions::gradient_tol`])...
    pub gradient_tol: f64,
    /// ...and its predicted-decrease tolerance, relative to max(1, χ²)
    /// ([`DriverOptions::decrease_tol`]).
    pub decrease_tol: f64,
    /// Forward-difference step in θ (times 1 + |θ|).
    pub fd_step: f64,
    /// Sparse-solver settings of every changed model the refit builds (the diagnosis passes
    /// its structure's own, so a user's ordering and threads reach the refits).
    pub solver: crate::solver::SolverOptions,
    /// Progress of the held-out folds (stage "held-out folds"); none by default.
    pub progress: crate::progress::Progress,
}

impl RefitOptions {
    /// The options' own checks (in the core, so that a Rust caller gets the same errors).
    ///
    /// # Errors
    ///
    /// [`DiagnoseError::InvalidOption`](crate::diagnose::DiagnoseError::InvalidOption) when
    /// `max_iterations` is 0 or a tolerance or step is not positive and finite.
    pub fn validate(&self) -> Result<(), Error> {
        if self.max_iterations == 0 {
            return Err(invalid(
                "refit.max_iterations",
                0,
                "at least 1 (at least one iteration is needed)",
            ));
        }
        for (what, v) in [
            ("refit.gradient_tol", self.gradient_tol),
            ("refit.decrease_tol", self.decrease_tol),
            ("refit.fd_step", self.fd_step),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(what, v, "positive and finite"));
            }
        }
        Ok(())
    }
}

impl Default for RefitOptions {
    fn default() -> Self {
        RefitOptions {
            max_iterations: 30,
            gradient_tol: GRADIENT_TOL,
            decrease_tol: DriverOptions::default().decrease_tol,
            fd_step: 1e-6,
            solver: crate::solver::SolverOptions::default(),
            progress: crate::progress::Progress::default(),
        }
    }
}

/// The result of one exact refit.
#[derive(Debug, Clone)]
pub struct Refit {
    /// The fitted effect parameters θ̂, in the estimator's coordinates (log or linear per
    /// `Effect::scale`).
    pub theta: Vec<f64>,
    /// Standard deviations of θ from the full Jacobian (None where not determined).
    pub theta_std: Vec<Option<f64>>,
    /// P = W Wᵀ, the covariance of (k/D, θ) from the full Jacobian (see `covariance_root`);
    /// None when its SVD failed.
    pub cov_root: Option<Mat<f64>>,
    /// D: the scales of the joint parameters in `cov_root`'s coordinates.
    pub k_scales: Vec<f64>,
    /// An orthonormal basis of the whitened Jacobian's column space at the refit (the left
    /// singular vectors of `covariance_root`'s kept singular values): its tangent space, for
    /// Cox's test of non-nested refits ([`super::cox`]). None when the SVD failed.
    pub tangent: Option<Mat<f64>>,
    /// The paper's estimate on the adapted model at θ̂ (conditional on θ̂).
    pub estimate: Estimate,
    /// The adapted model: effects at θ̂, joint parameters at k̂.
    pub model: Model,
    /// The readings as the adapted model names them.
    pub readings: Vec<Reading>,
    /// χ² of the refit.
    pub chi2: f64,
    /// Readings − joint parameters − effect parameters.
    pub dof: usize,
    /// The driver certified first-order optimality in (k, θ) and the joint fit at θ̂ converged.
    pub converged: bool,
    /// The driver's iterations, both stages and the polish's together.
    pub iterations: usize,
    /// θ components that ended on a bound (names).
    pub at_bound: Vec<String>,
    /// Findings about the refit (reruns, the polish, bounds).
    pub notes: Vec<String>,
}

/// One evaluation of the profile: model'(θ) with the joint parameters refitted.
struct Profile {
    model: Model,
    readings: Vec<Reading>,
    est: Estimate,
    /// Whitened, scaled ∂h/∂k at k̂ and its column scales D.
    Jk: Mat<f64>,
    scales: Vec<f64>,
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
    solver: crate::solver::SolverOptions,
}

impl Setup<'_> {
    fn model_at(&self, theta: &[f64], k: Option<&[Vec<f64>]>) -> Result<(Model, Vec<Reading>), Error> {
        let m = apply_all(self.base, self.effects, theta)?;
        let m = with_joints(m, k);
        let rd = relabel_all(self.effects, self.readings, &m);
        Ok((m, rd))
    }

    /// The joint fit on model'(θ) from the joints `k` (None: those written in `base`), with
    /// `restarts` of the estimator's restarts relative to them.
    fn profile(&self, theta: &[f64], k: Option<&[Vec<f64>]>) -> Result<Profile, Error> {
        // Warm-started from the current joints at every trial θ: the driver's restarts (a global
        // search for the baseline) would multiply the cost of every profile point.
        self.profile_with(theta, k, 0)
    }

    fn profile_with(&self, theta: &[f64], k: Option<&[Vec<f64>]>, restarts: usize) -> Result<Profile, Error> {
        let (mut m, rd) = self.model_at(theta, k)?;
        let s = Structure::build(&m)?.with_solver(self.solver.clone());
        let prob = Problem::with_factor(&s, &rd, self.L.clone())?;
        let inner = Options {
            restarts,
            // What the readings cannot see is named, not refused, except in a full joint's
            // compliance (the `joint_region` variant): a refit that cannot determine it is
            // refused as the graded diagnosis has it, and the rigid-zone variants answer.
            refuse_undetermined: crate::identify::compliance::applies(&prob),
            ..Options::default()
        };
        let est = identify(&prob, &s.nominal_parameters(), &inner)?;
        let wj = crate::identify::covariance::whitened_scaled_jacobian(&prob, &est.values)?;
        for (j, kv) in m.joints.iter_mut().zip(prob.split(&est.values)) {
            j.parameters = kv;
        }
        Ok(Profile {
            model: m,
            readings: rd,
            est,
            Jk: wj.Js,
            scales: wj.scales,
        })
    }

    /// Whitened residual at θ with the joint parameters held at `k`.
    fn residual(&self, theta: &[f64], k: &[Vec<f64>]) -> Result<Vec<f64>, Error> {
        let (m, rd) = self.model_at(theta, Some(k))?;
        let s = Structure::build(&m)?.with_solver(self.solver.clone());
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

/// The refit as one least-squares problem for the estimator's driver: x = (x_k, θ), x_k the
/// joint parameters in the joint fit's own coordinates ([`JointResidual`]: ln k for a spring,
/// in the box ln k_ref ± ln [`crate::identify::fit::SPRING_BOUND_FACTOR`]; k / s for a coupled
/// entry), θ the effect parameters in their bounds. r(x) is the whitened residual of model'(θ)
/// with joints k; A = −∂r/∂x is analytic in x_k (Eq. 11's sensitivities) and by forward
/// differences of the exact response in θ (one model build and condensation per column).
struct Joint<'s, 'a> {
    setup: &'s Setup<'a>,
    opts: &'s RefitOptions,
    /// The joints that fix the coordinates: the box's centre and the coupled entries' scales.
    k_ref: Vec<Vec<f64>>,
    n_k: usize,
    bounds: (Vec<f64>, Vec<f64>),
}

impl<'s, 'a> Joint<'s, 'a> {
    fn new(setup: &'s Setup<'a>, opts: &'s RefitOptions, theta: &[f64], k_ref: Vec<Vec<f64>>) -> Result<Self, Error> {
        let (m, rd) = setup.model_at(theta, Some(&k_ref))?;
        let s = Structure::build(&m)?.with_solver(setup.solver.clone());
        let prob = Problem::with_factor(&s, &rd, setup.L.clone())?;
        let (mut lo, mut hi) = JointResidual::new(&prob, &prob.flatten(&k_ref), None).bounds();
        let n_k = lo.len();
        let (tlo, thi) = bounds(setup.effects);
        lo.extend(tlo);
        hi.extend(thi);
        Ok(Joint {
            setup,
            opts,
            k_ref,
            n_k,
            bounds: (lo, hi),
        })
    }

    /// The problem of model'(θ) with the reference joints written in (its nominal parameters
    /// fix [`JointResidual`]'s coordinates); None where the model cannot be built.
    fn problem_at(&self, theta: &[f64]) -> Result<Option<(Structure, Vec<Reading>)>, Error> {
        let Ok((m, rd)) = self.setup.model_at(theta, Some(&self.k_ref)) else {
            return Ok(None);
        };
        match Structure::build(&m) {
            Ok(s) => Ok(Some((s.with_solver(self.setup.solver.clone()), rd))),
            Err(_) => Ok(None),
        }
    }

    /// The joint fit's residual on `prob`, its coordinates fixed by the reference joints.
    fn residual<'p>(&self, prob: &'p Problem<'a>) -> JointResidual<'p, 'a> {
        JointResidual::new(prob, &prob.flatten(&self.k_ref), None)
    }

    /// x at (k, θ).
    fn to_x(&self, k: &[Vec<f64>], theta: &[f64]) -> Result<Vec<f64>, Error> {
        let (s, rd) = self
            .problem_at(theta)?
            .ok_or(crate::identify::IdentifyError::InadmissibleStart)?;
        let prob = Problem::with_factor(&s, &rd, self.setup.L.clone())?;
        let jr = self.residual(&prob);
        let mut x = jr.to_x(&prob.flatten(k));
        x.extend_from_slice(theta);
        Ok(x)
    }

    /// (k, θ) at x, k per joint.
    fn split(&self, x: &[f64]) -> Result<(Vec<Vec<f64>>, Vec<f64>), Error> {
        let (xk, theta) = x.split_at(self.n_k);
        let (s, rd) = self
            .problem_at(theta)?
            .ok_or(crate::identify::IdentifyError::InadmissibleEstimate)?;
        let prob = Problem::with_factor(&s, &rd, self.setup.L.clone())?;
        let jr = self.residual(&prob);
        Ok((prob.split(&jr.to_k(xk)), theta.to_vec()))
    }
}

impl Residual for Joint<'_, '_> {
    fn n_params(&self) -> usize {
        self.bounds.0.len()
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.bounds.clone()
    }

    fn evaluate(&self, x: &[f64], jacobian: bool) -> Result<Option<Evaluation>, Error> {
        let (xk, theta) = x.split_at(self.n_k);
        // A θ at which the changed model cannot be built (a mechanism) is not admissible: the
        // driver rejects the trial.
        let Some((s, rd)) = self.problem_at(theta)? else {
            return Ok(None);
        };
        let prob = Problem::with_factor(&s, &rd, self.setup.L.clone())?;
        let jr = self.residual(&prob);
        let Some((r, Ak)) = jr.evaluate(xk, jacobian)? else {
            return Ok(None);
        };
        let Some(Ak) = Ak else {
            return Ok(Some((r, None)));
        };
        let k = prob.split(&jr.to_k(xk));
        // A forward-difference point the model cannot take is a trial the driver rejects.
        let Ok(Jt) = self.setup.jacobian_theta(theta, &k, &r, self.opts) else {
            return Ok(None);
        };
        let n_k = self.n_k;
        let A = Mat::<f64>::from_fn(
            r.len(),
            x.len(),
            |i, j| {
                if j < n_k {
                    Ak[(i, j)]
                } else {
                    -Jt[(i, j - n_k)]
                }
            },
        );
        Ok(Some((r, Some(A))))
    }
}

/// The profiled problem in θ alone, for the estimator's driver: r(θ) is the whitened residual
/// with the joint parameters refitted at θ (variable projection), A(θ) = −(I − Q Qᵀ) ∂r/∂θ
/// (Kaufman's Jacobian, Q an orthonormal basis of the whitened ∂r/∂k at the refitted joints;
/// ∂r/∂θ by forward differences at fixed k).
struct Profiled<'s, 'a> {
    setup: &'s Setup<'a>,
    opts: &'s RefitOptions,
    bounds: (Vec<f64>, Vec<f64>),
    /// The lowest-χ² profile evaluated so far and its θ: its joint parameters warm-start the
    /// next trial's joint fit (a cold start at every trial would multiply the cost and could
    /// change basin between neighbouring θ).
    best: RefCell<(Vec<f64>, Profile)>,
}

impl Residual for Profiled<'_, '_> {
    fn n_params(&self) -> usize {
        self.bounds.0.len()
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.bounds.clone()
    }

    fn evaluate(&self, theta: &[f64], jacobian: bool) -> Result<Option<Evaluation>, Error> {
        let fresh = {
            let best = self.best.borrow();
            if best.0 == theta {
                None
            } else {
                let k = joints_of(&best.1);
                // A θ at which the changed model cannot be built or its joints not fitted (a
                // mechanism, a failed joint fit) is not admissible: the driver rejects the trial.
                match self.setup.profile(theta, Some(&k)) {
                    Ok(p) => Some(p),
                    Err(_) => return Ok(None),
                }
            }
        };
        let with = |p: &Profile| -> Result<Evaluation, Error> {
            let r = p.est.residuals.clone();
            if !jacobian {
                return Ok((r, None));
            }
            let k = joints_of(p);
            let J = self.setup.jacobian_theta(theta, &k, &r, self.opts)?;
            let Qk = p.Jk.qr().compute_thin_Q();
            let Jp = &J - &Qk * (Qk.transpose() * &J);
            Ok((r, Some(-Jp)))
        };
        match fresh {
            None => with(&self.best.borrow().1).map(Some),
            Some(p) => {
                let out = with(&p)?;
                let mut best = self.best.borrow_mut();
                if p.est.chi2 < best.1.est.chi2 {
                    *best = (theta.to_vec(), p);
                }
                Ok(Some(out))
            }
        }
    }
}

fn bounds(effects: &[Effect]) -> (Vec<f64>, Vec<f64>) {
    (
        effects.iter().flat_map(|e| e.lower.iter().copied()).collect(),
        effects.iter().flat_map(|e| e.upper.iter().copied()).collect(),
    )
}

/// The parameter covariance of (k/D, θ) as P = W Wᵀ from the SVD of the full whitened
/// Jacobian X = [Jk, Jθ] = U Σ Vᵀ: W = V Σ⁻¹ over the singular values above 1e-10 σ_max
/// (no normal equations). Also returns, per column of X, whether it touches a direction the
/// data do not determine (a null direction with a non-negligible component), and the kept
/// columns of U (an orthonormal basis of X's column space).
fn covariance_root(Jk: &Mat<f64>, Jt: &Mat<f64>) -> Option<(Mat<f64>, Vec<bool>, Mat<f64>)> {
    let (n, p, q) = (Jk.nrows(), Jk.ncols(), Jt.ncols());
    let X = Mat::<f64>::from_fn(n, p + q, |i, j| if j < p { Jk[(i, j)] } else { Jt[(i, j - p)] });
    let svd = X.thin_svd().ok()?;
    let s = svd.S().column_vector();
    let V = svd.V();
    let smax = (0..s.nrows()).map(|i| s[i]).fold(0.0f64, f64::max);
    let kept: Vec<usize> = (0..s.nrows()).filter(|&a| s[a] > 1e-10 * smax).collect();
    let undetermined = (0..p + q)
        .map(|j| (0..s.nrows()).any(|a| s[a] <= 1e-10 * smax && V[(j, a)].abs() > 1e-8))
        .collect();
    let W = Mat::<f64>::from_fn(p + q, kept.len(), |j, c| V[(j, kept[c])] / s[kept[c]]);
    let U = svd.U();
    let basis = Mat::<f64>::from_fn(n, kept.len(), |i, c| U[(i, kept[c])]);
    Some((W, undetermined, basis))
}

/// Standard deviations of the θ columns: std_j = ‖W_{p+j,:}‖; None where not determined.
fn theta_std(root: Option<&(Mat<f64>, Vec<bool>, Mat<f64>)>, p: usize, q: usize) -> Vec<Option<f64>> {
    let Some((W, undetermined, _)) = root else {
        return vec![None; q];
    };
    (0..q)
        .map(|j| (!undetermined[p + j]).then(|| (0..W.ncols()).map(|c| W[(p + j, c)].powi(2)).sum::<f64>().sqrt()))
        .collect()
}

/// Rounds of the refit's polish: the joint fit at θ̂ from the nominal springs with restarts,
/// then θ on from there when it ended lower ([`JointStarts::nominal`]).
const POLISH_ROUNDS: usize = 2;

/// A polish is taken when it lowers χ² by more than this fraction of max(1, χ²) (below it the
/// two basins are one to the driver's tolerance).
const POLISH_GAIN: f64 = 1e-9;

fn joints_of(p: &Profile) -> Vec<Vec<f64>> {
    p.model.joints.iter().map(|j| j.parameters.clone()).collect()
}

/// The refit's default certificate on the projected gradient: ten times the driver's own
/// (1e-6), because the θ columns of the Jacobian are forward differences with a relative step
/// of `fd_step` = 1e-6, accurate to about that much; a certificate at 1e-6 would test the
/// difference's truncation error (the cube's member refit stalled at 2.1e-6 on it).
pub const GRADIENT_TOL: f64 = 1e-5;

/// Stage 1's stop ([`DriverOptions`]): the scaled projected gradient at most this...
const STAGE1_GRADIENT_TOL: f64 = 1e-3;

/// ...and the predicted decrease at most this fraction of max(1, χ²).
const STAGE1_DECREASE_TOL: f64 = 1e-6;

/// Where one run of the θ driver ended.
struct Run {
    theta: Vec<f64>,
    profile: Profile,
    iterations: usize,
    reason: crate::identify::fit::StopReason,
    optimality: f64,
}

/// The first stage: θ by the estimator's driver on the profiled residual from (`theta`, its
/// profile `at`). The joint fit at each trial is only as accurate as its own tolerance, so near
/// the optimum the gain ratio is noise and this stage may stop without its certificate; the
/// joint stage ([`drive`]) finishes from its end.
fn drive_profiled(setup: &Setup<'_>, theta: Vec<f64>, at: Profile, opts: &RefitOptions) -> Result<Run, Error> {
    let profiled = Profiled {
        setup,
        opts,
        bounds: bounds(setup.effects),
        best: RefCell::new((theta.clone(), at)),
    };
    // Its end is only a start for stage 2: stopped once the Gauss-Newton step predicts less
    // than the profile's own noise (the joint fit's tolerance), not at stage 2's certificate.
    let driver = DriverOptions {
        max_iterations: opts.max_iterations,
        gradient_tol: STAGE1_GRADIENT_TOL.max(opts.gradient_tol),
        decrease_tol: STAGE1_DECREASE_TOL.max(opts.decrease_tol),
        progress: None,
    };
    let out = minimize(&profiled, &theta, &driver, 0, &|t: &[f64]| t.to_vec())?;
    let (best_theta, best) = profiled.best.into_inner();
    // The driver ends at its last accepted point; a rejected trial may have gone lower by
    // less than the gain ratio accepts, so the profile at the end is re-evaluated unless it
    // is the lowest one kept.
    let profile = if best_theta == out.x {
        best
    } else {
        setup.profile(&out.x, Some(&joints_of(&best)))?
    };
    Ok(Run {
        theta: out.x,
        profile,
        iterations: out.iterations,
        reason: out.reason,
        optimality: out.optimality,
    })
}

/// (k, θ) by the estimator's driver from (`theta`, the joint fit `at` there), the
/// coordinates fixed by `k_ref`; the joint fit at the end is the profile there (warm-started
/// at the driver's k: its estimate, covariance and sensitivities).
fn drive(
    setup: &Setup<'_>,
    theta: Vec<f64>,
    at: Profile,
    k_ref: &[Vec<f64>],
    opts: &RefitOptions,
) -> Result<Run, Error> {
    let joint = Joint::new(setup, opts, &theta, k_ref.to_vec())?;
    let driver = DriverOptions {
        max_iterations: opts.max_iterations,
        gradient_tol: opts.gradient_tol,
        decrease_tol: opts.decrease_tol,
        progress: None,
    };
    let x0 = joint.to_x(&joints_of(&at), &theta)?;
    let out = minimize(&joint, &x0, &driver, 0, &|x: &[f64]| x.to_vec())?;
    let (k, theta) = joint.split(&out.x)?;
    let profile = setup.profile(&theta, Some(&k))?;
    Ok(Run {
        theta,
        profile,
        iterations: out.iterations,
        reason: out.reason,
        optimality: out.optimality,
    })
}

/// Where the joint fits of a refit start.
#[derive(Debug, Clone, Copy, Default)]
pub struct JointStarts<'a> {
    /// The joints at θ0, one vector per joint of the changed model (None: those written in
    /// `base`).
    pub k0: Option<&'a [Vec<f64>]>,
    /// A second start at θ0, kept when its fit ends lower (the baseline estimate itself,
    /// where `base` has a spring that ran to its bound restarted at its joint's median: from
    /// there the joint fit can fall into a worse minimum, and every refit then ends above the
    /// baseline χ²).
    pub alt: Option<&'a [Vec<f64>]>,
    /// The model's nominal joint parameters: at θ̂ the joint fit is run again from them with
    /// the estimator's restarts, and when it ends lower θ moves on from there (at most
    /// two times). None: no polish.
    pub nominal: Option<&'a [Vec<f64>]>,
}

/// Refit (k, θ) of `effects` added to `base`, from θ = `theta0` and the joints of `starts`
/// ([`JointStarts`]).
///
/// # Errors
///
/// The errors of [`covariance_factor`] on `readings` and `V`, and of building, fitting and
/// solving the changed models on the way (an effect that cannot be applied, a model that does
/// not build, a joint fit or solve that fails).
pub fn refit(
    base: &Model,
    effects: &[Effect],
    theta0: &[f64],
    starts: JointStarts<'_>,
    readings: &[Reading],
    V: Option<&Mat<f64>>,
    opts: &RefitOptions,
) -> Result<Refit, Error> {
    let setup = Setup {
        base,
        effects,
        readings,
        L: covariance_factor(readings, V.cloned())?,
        solver: opts.solver.clone(),
    };
    let (lo, hi) = bounds(effects);
    let mut theta: Vec<f64> = theta0
        .iter()
        .zip(lo.iter().zip(&hi))
        .map(|(t, (l, h))| t.clamp(*l, *h))
        .collect();
    let mut notes = vec![];
    let mut cur = start_profile(&setup, &theta, starts, &mut notes)?;
    let q = theta.len();
    let (mut converged, mut iterations) = (q == 0 && cur.est.converged, 0);
    if q > 0 {
        let run = drive_to_certificate(&setup, theta, cur, starts, opts, &mut notes)?;
        iterations = run.iterations;
        converged = run.reason.converged() && run.profile.est.converged;
        if !run.reason.converged() {
            notes.push(format!(
                "effect parameters after {iterations} iterations: {} (scaled projected gradient {:.1e})",
                run.reason.describe(),
                run.optimality
            ));
        }
        theta = run.theta;
        cur = run.profile;
    }
    if !cur.est.converged {
        notes.push("the joint fit at the final effect parameters did not converge".into());
    }
    finish(&setup, theta, cur, (&lo, &hi), converged, iterations, notes, opts)
}

/// The joint fit at θ0 from the joints of `starts`, or from its second start where that ends
/// lower (said in a note).
fn start_profile(
    setup: &Setup<'_>,
    theta: &[f64],
    starts: JointStarts<'_>,
    notes: &mut Vec<String>,
) -> Result<Profile, Error> {
    let cur = setup.profile(theta, starts.k0)?;
    if let Some(Ok(alt)) = starts.alt.map(|ka| setup.profile(theta, Some(ka))) {
        if alt.est.chi2 < cur.est.chi2 {
            notes.push(format!(
                "joints started at the baseline estimate, springs on their bounds included (chi2 {:.6e} there against {:.6e} from the restarted springs)",
                alt.est.chi2, cur.est.chi2
            ));
            return Ok(alt);
        }
    }
    Ok(cur)
}

/// Variable projection first (each trial's joints refitted: robust far from the optimum),
/// then (k, θ) together to the certificate, then the polish from the nominal springs.
fn drive_to_certificate(
    setup: &Setup<'_>,
    theta: Vec<f64>,
    cur: Profile,
    starts: JointStarts<'_>,
    opts: &RefitOptions,
    notes: &mut Vec<String>,
) -> Result<Run, Error> {
    // The coordinates' reference: the nominal springs where given (the box of `identify`
    // itself), else the joints at the start.
    let k_ref: Vec<Vec<f64>> = joints_of(&cur)
        .into_iter()
        .enumerate()
        .map(|(j, k)| match starts.nominal.and_then(|n| n.get(j)) {
            Some(n) if n.len() == k.len() => n.clone(),
            _ => k,
        })
        .collect();
    let first = drive_profiled(setup, theta, cur, opts)?;
    let mut run = drive(setup, first.theta, first.profile, &k_ref, opts)?;
    run.iterations += first.iterations;
    // The warm-started joint fits follow one basin of the poorly determined springs from
    // θ0 to θ̂; the joint fit at θ̂ from the nominal springs, with the estimator's restarts
    // (the baseline's own search), can end in a lower one. Then θ moves on from there.
    for _ in 0..POLISH_ROUNDS {
        let Some(nominal) = starts.nominal else { break };
        let Ok(cold) = setup.profile_with(&run.theta, Some(nominal), Options::default().restarts) else {
            break;
        };
        // Both χ² are finite (the driver refuses an overflow).
        if cold.est.chi2 >= run.profile.est.chi2 - POLISH_GAIN * run.profile.est.chi2.max(1.0) {
            break;
        }
        notes.push(format!(
            "the joint fit at the effect parameters reached, from the nominal springs with restarts, ended lower (chi2 {:.6e} against {:.6e}); the refit went on from there",
            cold.est.chi2, run.profile.est.chi2
        ));
        let before = run.iterations;
        run = drive(setup, run.theta, cold, &k_ref, opts)?;
        run.iterations += before;
    }
    Ok(run)
}

/// The refit at its end point: θ's standard deviations and covariance root from the joint
/// Jacobian [∂r/∂k D, ∂r/∂θ], the parameters at their bounds (noted), the residual dof.
#[allow(clippy::too_many_arguments)]
fn finish(
    setup: &Setup<'_>,
    theta: Vec<f64>,
    cur: Profile,
    (lo, hi): (&[f64], &[f64]),
    converged: bool,
    iterations: usize,
    mut notes: Vec<String>,
    opts: &RefitOptions,
) -> Result<Refit, Error> {
    let (q, n) = (theta.len(), setup.readings.len());
    let Jt = if q > 0 {
        setup.jacobian_theta(&theta, &joints_of(&cur), &cur.est.residuals, opts)?
    } else {
        Mat::<f64>::zeros(n, 0)
    };
    let cov_root = covariance_root(&cur.Jk, &Jt);
    let std = theta_std(cov_root.as_ref(), cur.Jk.ncols(), q);
    let (cov_root, tangent) = match cov_root {
        Some((W, _, basis)) => (Some(W), Some(basis)),
        None => (None, None),
    };
    let names: Vec<&String> = setup.effects.iter().flat_map(|e| e.names.iter()).collect();
    let at_bound: Vec<String> = (0..q)
        .filter(|&j| theta[j] <= lo[j] + 1e-9 || theta[j] >= hi[j] - 1e-9)
        .map(|j| names[j].clone())
        .collect();
    if !at_bound.is_empty() {
        notes.push(format!("effect parameters at their bounds: {}", at_bound.join(", ")));
    }
    let p = cur.est.values.len();
    Ok(Refit {
        theta,
        theta_std: std,
        cov_root,
        k_scales: cur.scales,
        tangent,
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
    /// The held-out load case.
    pub case: String,
    /// Whether the fold's refit and prediction succeeded (else see `reason`).
    pub used: bool,
    /// Why the fold was skipped (its refit or prediction failed).
    pub reason: Option<String>,
    /// Whitened rms of the held-out case's prediction error.
    pub rms: Option<f64>,
    /// The same error normalized by its predictive covariance V_c + G P Gᵀ (noise plus the
    /// uncertainty of the parameters fitted without the case): ≈ 1 for a correct model.
    pub predictive_rms: Option<f64>,
}

/// Leave-one-load-case-out prediction error of a refit (its model and θ̂ as the start).
#[derive(Debug, Clone, Serialize)]
pub struct HeldOut {
    /// √(Σ‖r_c‖² / n) over the folds used, r_c whitened by the noise alone.
    pub normalized: Option<f64>,
    /// √(Σ r_cᵀ S_c⁻¹ r_c / n), S_c = I + G_c P G_cᵀ the whitened predictive covariance of
    /// case c (P from the fit without it): ≈ 1 when the model predicts at the noise level,
    /// whatever the design's leverage. None unless every used fold has it.
    pub predictive: Option<f64>,
    /// Rms of the raw (unwhitened) prediction errors of the held-out translations (mm); None
    /// without translation readings.
    pub translation_mm: Option<f64>,
    /// Rms of the raw prediction errors of the held-out rotations (mrad); None without rotation
    /// readings.
    pub rotation_mrad: Option<f64>,
    /// Number of folds used.
    pub folds_used: usize,
    /// Number of folds skipped (failed).
    pub folds_skipped: usize,
    /// Each fold, one per load case.
    pub folds: Vec<Fold>,
}

impl HeldOut {
    /// No fold could run: the reason is kept, no number is made up.
    pub fn failed(reason: &str) -> HeldOut {
        HeldOut {
            normalized: None,
            predictive: None,
            translation_mm: None,
            rotation_mrad: None,
            folds_used: 0,
            folds_skipped: 1,
            folds: vec![Fold {
                case: "(all)".into(),
                used: false,
                reason: Some(reason.to_string()),
                rms: None,
                predictive_rms: None,
            }],
        }
    }
}

/// A held-out case's prediction.
struct Prediction {
    /// Residuals whitened by the noise, raw residuals, and which are rotations.
    w: Vec<f64>,
    raw: Vec<f64>,
    rotation: Vec<bool>,
    /// r_cᵀ S_c⁻¹ r_c (None when the fold's parameter covariance is not available).
    predictive: Option<f64>,
}

/// r ᵀ S⁻¹ r with S = I + (G W)(G W)ᵀ: the held-out residual against its predictive
/// covariance, G the whitened sensitivities of the held-out readings to (k/D, θ).
fn predictive_statistic(r: &[f64], G: &Mat<f64>, W: &Mat<f64>) -> Option<f64> {
    if G.ncols() != W.nrows() {
        return None;
    }
    let B = G * W;
    let n = r.len();
    let S = Mat::<f64>::from_fn(n, n, |i, j| (i == j) as u8 as f64) + &B * B.transpose();
    let llt = crate::linalg::dense_llt(S.as_ref()).ok()?;
    let mut z = Mat::<f64>::from_fn(n, 1, |i, _| r[i]);
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(llt.L(), z.as_mut(), faer::Par::Seq);
    Some(z.squared_norm_l2())
}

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
    let fold = Folds {
        base,
        effects,
        fit,
        k: &k,
        readings,
        V,
        opts,
    };
    // Folds are independent refits: run them in parallel, account for them in case order.
    let counter = opts.progress.counter("held-out folds", cases.len());
    let predictions: Vec<(&str, Result<Prediction, Error>)> = cases
        .par_iter()
        .map(|&case| {
            let out = (case, fold.predict(case));
            counter.tick();
            out
        })
        .collect();
    summarize(predictions)
}

/// What every leave-one-case-out fold of a refit reads.
struct Folds<'a> {
    base: &'a Model,
    effects: &'a [Effect],
    fit: &'a Refit,
    /// The fit's own joints: each fold starts from them.
    k: &'a [Vec<f64>],
    readings: &'a [Reading],
    V: Option<&'a Mat<f64>>,
    opts: &'a RefitOptions,
}

impl Folds<'_> {
    /// Refit (k, θ) without `case`'s readings and predict them.
    fn predict(&self, case: &str) -> Result<Prediction, Error> {
        let (readings, V, opts) = (self.readings, self.V, self.opts);
        let keep: Vec<usize> = (0..readings.len()).filter(|&i| readings[i].case != case).collect();
        let held: Vec<usize> = (0..readings.len()).filter(|&i| readings[i].case == case).collect();
        let sub = |idx: &[usize]| idx.iter().map(|&i| readings[i].clone()).collect::<Vec<_>>();
        // Each fold starts from the fit's own joints, without the polish: the fold
        // measures the fit's prediction, not a second search.
        let starts = JointStarts {
            k0: Some(self.k),
            ..JointStarts::default()
        };
        let f = refit(
            self.base,
            self.effects,
            &self.fit.theta,
            starts,
            &sub(&keep),
            sub_covariance(V, &keep).as_ref(),
            opts,
        )?;
        let held_readings = sub(&held);
        let rd = relabel_all(self.effects, &held_readings, &f.model);
        let s = Structure::build(&f.model)?.with_solver(opts.solver.clone());
        let L_held = covariance_factor(&held_readings, sub_covariance(V, &held))?;
        let prob = Problem::with_factor(&s, &rd, L_held.clone())?;
        let k_f: Vec<Vec<f64>> = f.model.joints.iter().map(|j| j.parameters.clone()).collect();
        let (h, Jh) = prob.response_and_jacobian(&prob.flatten(&k_f), true)?;
        let r = prob.whitened_residual(&h);
        let w: Vec<f64> = (0..r.nrows()).map(|i| r[(i, 0)]).collect();
        let predictive = match (&f.cov_root, Jh) {
            (Some(W), Some(Jh)) => {
                let held_setup = Setup {
                    base: self.base,
                    effects: self.effects,
                    readings: &held_readings,
                    L: L_held,
                    solver: opts.solver.clone(),
                };
                let G = held_sensitivities(&held_setup, &f, &prob.whiten(Jh), &k_f, &w, opts)?;
                predictive_statistic(&w, &G, W)
            }
            _ => None,
        };
        Ok(Prediction {
            raw: (0..h.len()).map(|i| prob.y[i] - h[i]).collect(),
            rotation: rd.iter().map(|x| x.label.dof.is_rotation()).collect(),
            w,
            predictive,
        })
    }
}

/// Sensitivities of the held-out readings to (k/D, θ) in the fold fit's own convention
/// (X = [L⁻¹ J D, ∂r/∂θ]): analytic in k (`Gk`, whitened), forward differences in θ.
fn held_sensitivities(
    held: &Setup<'_>,
    f: &Refit,
    Gk: &Mat<f64>,
    k_f: &[Vec<f64>],
    w: &[f64],
    opts: &RefitOptions,
) -> Result<Mat<f64>, Error> {
    let Gt = held.jacobian_theta(&f.theta, k_f, w, opts)?;
    let (p, q) = (Gk.ncols(), Gt.ncols());
    Ok(Mat::<f64>::from_fn(w.len(), p + q, |i, j| {
        if j < p {
            Gk[(i, j)] * f.k_scales.get(j).copied().unwrap_or(f64::NAN)
        } else {
            Gt[(i, j - p)]
        }
    }))
}

/// The held-out errors of every fold, pooled (whitened, and raw per translation and rotation).
fn summarize(predictions: Vec<(&str, Result<Prediction, Error>)>) -> HeldOut {
    let (mut ss, mut n, mut st, mut nt, mut sr, mut nr) = (0.0, 0usize, 0.0, 0usize, 0.0, 0usize);
    let mut folds = vec![];
    let (mut sp, mut all_predictive) = (0.0, true);
    for (case, prediction) in predictions {
        match prediction {
            Ok(pr) => {
                let s2: f64 = pr.w.iter().map(|x| x * x).sum();
                ss += s2;
                n += pr.w.len();
                for (e, &is_rot) in pr.raw.iter().zip(&pr.rotation) {
                    if is_rot {
                        sr += e * e;
                        nr += 1;
                    } else {
                        st += e * e;
                        nt += 1;
                    }
                }
                match pr.predictive {
                    Some(t) => sp += t,
                    None => all_predictive = false,
                }
                folds.push(Fold {
                    case: case.to_string(),
                    used: true,
                    reason: None,
                    rms: Some((s2 / pr.w.len() as f64).sqrt()),
                    predictive_rms: pr.predictive.map(|t| (t / pr.w.len() as f64).sqrt()),
                });
            }
            Err(e) => folds.push(Fold {
                case: case.to_string(),
                used: false,
                reason: Some(e.to_string()),
                rms: None,
                predictive_rms: None,
            }),
        }
    }
    let rms = |s: f64, n: usize, unit: f64| (n > 0).then(|| unit * (s / n as f64).sqrt());
    let used = folds.iter().filter(|f| f.used).count();
    HeldOut {
        normalized: rms(ss, n, 1.0),
        predictive: if all_predictive { rms(sp, n, 1.0) } else { None },
        translation_mm: rms(st, nt, 1e3),
        rotation_mrad: rms(sr, nr, 1e3),
        folds_used: used,
        folds_skipped: folds.len() - used,
        folds,
    }
}
