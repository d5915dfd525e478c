//! The rigid-zone joint model (docs/joint-models.md): the joint's springs k (Eq. 2's K_J, or
//! the coupled matrix) and, per branch, the length ℓ of a rigid zone along the member axis (or
//! a full offset vector e), optionally with translational springs kt, identified together by
//! weighted least squares. ℓ and e enter K through the branch element (a rigid link and a
//! flexible part between the link's end and the far node), kt through the two-DOF springs
//! between the joint centre and each branch end, so the estimator is Levenberg-Marquardt on
//! (k, ℓ | e, kt) (Eq. 11 with X = [∂U/∂k, ∂U/∂p], ∂U/∂p = −K⁻¹ (∂K/∂p) U, [`params::dK`]),
//! started from the paper's estimate of k at the initial zone. Zone lengths are bounded
//! (a projected step with the active bounds held, convergence by the first-order test on the
//! free parameters); the covariance is Eq. 10's, from one thin SVD of the whitened, scaled
//! Jacobian of all parameters.
#![allow(non_snake_case)]

mod covariance;
pub mod params;

use super::covariance::NOT_IDENTIFIABLE;
use super::{covariance_factor, identify, IdentifyError, Options, Problem};
use crate::frame::model::{JointModelKind, Model};
use crate::frame::Structure;
use crate::io::Reading;
use crate::Error;
use faer::linalg::solvers::SolveLstsq;
use faer::Mat;
pub use params::{Extra, ZoneModel, MAX_ZONE_FRACTION, ZONE_START};

/// The joint estimate with its zone lengths (or offsets) and translational springs.
#[derive(Debug, Clone)]
pub struct ZoneEstimate {
    /// `<joint>.<spring>` for the springs, then the extra parameters in [`params::layout`]'s
    /// order: `<joint>.zone<branch>`, `<joint>.offset<branch><x|y|z>`, `<joint>.kt<branch><x|y|z>`.
    pub names: Vec<String>,
    pub values: Vec<f64>,
    /// Eq. 10 standard deviations (None for a parameter at a bound, where it does not apply).
    pub std: Vec<Option<f64>>,
    /// Eq. 10's V_b = S W Σ⁻² Wᵀ S of all parameters (S the parameter scales, J S = U Σ Wᵀ). The
    /// rows and columns of a parameter whose `std` is None (at a bound) are not an
    /// interior-point covariance: the bindings write them as None.
    pub covariance: Mat<f64>,
    pub correlation: Mat<f64>,
    pub chi2: f64,
    pub dof: usize,
    pub iterations: usize,
    /// The first-order test holds at the end (the Gauss-Newton step on the parameters not held
    /// at a bound, without the numerically undetermined directions, predicts a χ² reduction below
    /// [`STATIONARY`] (relative) of χ²), or the relative-reduction test [`FTOL`] held.
    pub converged: bool,
    pub condition: f64,
    pub notes: Vec<String>,
    /// Indices (into `names`) of the parameters in a direction of the information matrix
    /// whose std exceeds [`super::covariance::POORLY_DETERMINED`] of the parameter scales
    /// (the plain estimate's criterion; zone lengths scaled by themselves, at least 1 % of
    /// the member): their std is honest, and large.
    pub poorly_determined: Vec<usize>,
    /// The model with the estimates written in.
    pub model: Model,
}

/// The default iteration limit of the zone fit (the Python binding's and the command line's;
/// Rust callers set [`Options::max_iterations`]). Fits that do converge on the shell joints need
/// 108 (the cube corner's zone, all three lengths on their bound) to 447 (the knee's coupled matrix
/// with offsets, noise-free) iterations: their poorly determined directions (a zone traded against
/// the coupled matrix, std 0.1-1 m on the knee) make curved valleys in which every
/// Levenberg-Marquardt variant tried crawls, MINPACK's with its column scaling included
/// (docs/joint-models.md, "Convergence"). The plain estimator's 100 stopped those fits unconverged.
pub const MAX_ITERATIONS: usize = 1000;

/// Converged, too, when an accepted Levenberg-Marquardt step lowered χ² by at most this fraction of
/// χ², its linear model predicted no more, and the realized reduction is at most twice the predicted
/// one (MINPACK's `ftol` test, Moré 1978): where the Gauss-Newton step's prediction lies in a
/// direction its linear model does not describe (a nearly degenerate pair of springs, in ln k a
/// curved valley), the first-order test cannot be met, while no step lowers χ² by more.
pub const FTOL: f64 = 1e-10;

/// Converged when the Gauss-Newton step on the free parameters predicts a χ² reduction at
/// most this fraction of χ² (or [`STATIONARY_ABS`], in χ² units, for a fit to exact readings):
/// a stationary point, on the bounds where a zone length is held there.
pub const STATIONARY: f64 = 1e-10;
/// The absolute floor of [`STATIONARY`]: a predicted χ² reduction of 1e-12 moves the
/// parameters by about 1e-6 of their std.
pub const STATIONARY_ABS: f64 = 1e-12;

/// ∂U/∂p of every zone length of `s`'s model at its parameters (one n_dofs x n_cases matrix
/// per length, in the order of [`ZoneEstimate::names`]'s zone entries).
pub fn dU_dzone(s: &Structure, params: &[Vec<f64>]) -> Result<Vec<Mat<f64>>, Error> {
    Ok(dU_dextra(s, params, &ZoneModel::default())?.1)
}

/// ∂U/∂p of every extra parameter of `s`'s model with the extensions `zm` (the model must
/// already carry them: its `offsets` for `zm.offsets`, its `kt` for `zm.kt`): the parameters
/// and one n_dofs x n_cases matrix each.
pub fn dU_dextra(s: &Structure, params: &[Vec<f64>], zm: &ZoneModel) -> Result<(Vec<Extra>, Vec<Mat<f64>>), Error> {
    let (_, extras, _) = params::layout(&s.model, zm);
    let U = crate::analysis::solve(s, params)?.U;
    let dU = crate::analysis::sensitivities(s, params, &U, &params::dK(s, &extras)?)?;
    Ok((extras, dU))
}

/// One evaluation at (k, p): whitened residual and, on request, the whitened Jacobian
/// [∂h/∂k, ∂h/∂p] and the spring scales.
struct Point {
    r: Mat<f64>,
    J: Option<Mat<f64>>,
    scales: Vec<f64>,
    chi2: f64,
}

fn evaluate(
    m0: &Model,
    extras: &[Extra],
    readings: &[Reading],
    L: &Mat<f64>,
    k: &[f64],
    x: &[f64],
    with_jacobian: bool,
) -> Result<Point, Error> {
    let m = params::apply(m0, extras, x);
    let s = Structure::build(&m)?;
    let problem = Problem::with_factor(&s, readings, L.clone())?;
    s.check_parameters(&problem.split(k))?;
    let (h, Jk) = problem.response_and_jacobian(k, with_jacobian)?;
    let r = problem.whitened_residual(&h);
    let chi2 = r.squared_norm_l2();
    let scales = problem.scales(k);
    let J = match Jk {
        None => None,
        Some(Jk) => {
            let prm = problem.split(k);
            let U = crate::analysis::solve(&s, &prm)?.U;
            let dU = crate::analysis::sensitivities(&s, &prm, &U, &params::dK(&s, extras)?)?;
            let n = problem.n_readings();
            let mut Jx = Mat::<f64>::zeros(n, extras.len());
            for (i, rd) in problem.readings.iter().enumerate() {
                let g = s.readout("reading", &rd.label)?;
                let c = problem.cases[problem.index[i].0];
                for (q, d) in dU.iter().enumerate() {
                    Jx[(i, q)] = g.eval(|r| d[(r, c)]);
                }
            }
            let (Jkw, Jxw) = (problem.whiten(Jk), problem.whiten(Jx));
            let p = Jkw.ncols();
            Some(Mat::from_fn(n, p + extras.len(), |i, j| {
                if j < p {
                    Jkw[(i, j)]
                } else {
                    Jxw[(i, j - p)]
                }
            }))
        }
    };
    Ok(Point { r, J, scales, chi2 })
}

/// Identify springs and zone lengths of every joint with a `zone` (not `known`), starting at
/// the model's parameters and zones ([`identify_zone_with`] without extensions).
pub fn identify_zone(
    model: &Model,
    readings: &[Reading],
    V: Option<Mat<f64>>,
    opts: &Options,
) -> Result<ZoneEstimate, Error> {
    identify_zone_with(model, readings, V, opts, &ZoneModel::default())
}

/// The parameter vector's bookkeeping: which entries step in ln p, which are bounded.
struct Kinds {
    /// Steps multiplicatively (uncoupled springs, translational springs).
    positive: Vec<bool>,
    /// Bounds of a zone length or a translational spring ([`Extra::bounds`]), None for the rest.
    bounds: Vec<Option<(f64, f64)>>,
}

impl Kinds {
    fn at_lower(&self, j: usize, v: f64) -> bool {
        self.bounds[j].is_some_and(|(lo, _)| v <= lo)
    }

    fn at_upper(&self, j: usize, v: f64) -> bool {
        self.bounds[j].is_some_and(|(_, hi)| v >= hi)
    }

    /// θ moved by the scaled step δ: θ e^δ for a positive parameter (a step in ln θ, so the
    /// bound θ > 0 is never reached), θ + δ s otherwise, then projected onto its bounds.
    fn moved(&self, theta: &[f64], scale: &[f64], d: &[f64]) -> Vec<f64> {
        (0..theta.len())
            .map(|j| {
                let v = if self.positive[j] {
                    theta[j] * d[j].clamp(-30.0, 30.0).exp()
                } else {
                    theta[j] + d[j] * scale[j]
                };
                self.bounds[j].map_or(v, |(lo, hi)| v.clamp(lo, hi))
            })
            .collect()
    }
}

/// A scaled Jacobian column this small against the largest carries no information: its
/// parameter (a spring that ran towards zero in ln k, whose column k ∂h/∂k vanishes with it)
/// is held. Left in, the Marquardt damping λ‖J_j‖² of such a column vanishes too, and the
/// least-squares solve returns round-off for it that spoils every other component of the step.
pub const NEGLIGIBLE_COLUMN: f64 = 1e-10;

/// The parameters held this iteration: a zone length on a bound whose χ² gradient points out
/// of the admissible interval (g = J_sᵀ r > 0 raises θ, so at the upper bound it is held when
/// g > 0, at the lower when g < 0), and a parameter whose column is negligible
/// ([`NEGLIGIBLE_COLUMN`]).
fn held(kinds: &Kinds, theta: &[f64], Js: &Mat<f64>, r: &[f64]) -> Vec<bool> {
    let norms: Vec<f64> = (0..Js.ncols()).map(|j| Js.col(j).norm_l2()).collect();
    let big = norms.iter().copied().fold(0.0, f64::max);
    (0..theta.len())
        .map(|j| {
            let g: f64 = (0..Js.nrows()).map(|i| Js[(i, j)] * r[i]).sum();
            (kinds.at_upper(j, theta[j]) && g > 0.0)
                || (kinds.at_lower(j, theta[j]) && g < 0.0)
                || norms[j].is_nan()
                || norms[j] <= NEGLIGIBLE_COLUMN * big
        })
        .collect()
}

/// Columns of `Js` not held.
fn free_columns(Js: &Mat<f64>, hold: &[bool]) -> (Mat<f64>, Vec<usize>) {
    let free: Vec<usize> = (0..Js.ncols()).filter(|&j| !hold[j]).collect();
    (Mat::from_fn(Js.nrows(), free.len(), |i, a| Js[(i, free[a])]), free)
}

/// The free parameters and Levenberg's step on them (`lambda` = 0: the Gauss-Newton step) with
/// the bounds' active set: first the parameters [`held`] (a bound whose χ² gradient points
/// outwards, a negligible column); then, until none is left, every free parameter on a bound
/// whose step points out of its interval is held too and the step recomputed. The gradient
/// alone does not settle it: with correlated parameters the step of one on its bound can point
/// outwards although its own gradient points inwards, and projecting that step onto the bound
/// afterwards leaves a step that realizes almost none of the reduction it predicts (the shell
/// cube corner's 100 iterations of 1e-7 of χ² each, docs/joint-models.md, "Convergence").
fn active_step(
    kinds: &Kinds,
    theta: &[f64],
    Js: &Mat<f64>,
    r: &[f64],
    lambda: f64,
) -> (Mat<f64>, Vec<usize>, Vec<f64>) {
    let mut hold = held(kinds, theta, Js, r);
    loop {
        let (Jf, free) = free_columns(Js, &hold);
        let df = if free.is_empty() {
            vec![]
        } else if lambda == 0.0 {
            truncated_gauss_newton(&Jf, r).0
        } else {
            levenberg_step(&Jf, r, lambda)
        };
        let mut more = false;
        for (a, &j) in free.iter().enumerate() {
            if (kinds.at_upper(j, theta[j]) && df[a] > 0.0) || (kinds.at_lower(j, theta[j]) && df[a] < 0.0) {
                hold[j] = true;
                more = true;
            }
        }
        if !more {
            return (Jf, free, df);
        }
    }
}

/// The Gauss-Newton step on the columns `Jf` from their thin SVD, without the directions the
/// data do not determine numerically ((σ/σ_max)² at most the identifiability check's
/// [`NOT_IDENTIFIABLE`], the ratio at which a design is refused), and how many were dropped. In
/// such a direction the least-squares solution is round-off of the Jacobian's weak columns: on
/// the shell T-joint's coupled fit a predicted reduction of 1.7e3 of χ² = 4.4e3 lay in a
/// direction with (σ/σ_max)² below 1e-15, which no Levenberg step (λ down to 1e-15) realizes.
fn truncated_gauss_newton(Jf: &Mat<f64>, r: &[f64]) -> (Vec<f64>, usize) {
    let q = Jf.ncols();
    let Ok(svd) = Jf.thin_svd() else {
        return (levenberg_step(Jf, r, 0.0), 0);
    };
    let (U, S, V) = (svd.U(), svd.S().column_vector(), svd.V());
    let smax = (0..q).map(|i| S[i]).fold(0.0, f64::max);
    let mut d = vec![0.0; q];
    let mut dropped = 0;
    for i in 0..q {
        if smax == 0.0 || (S[i] / smax).powi(2) <= NOT_IDENTIFIABLE {
            dropped += 1;
            continue;
        }
        let c: f64 = (0..Jf.nrows()).map(|a| U[(a, i)] * r[a]).sum::<f64>() / S[i];
        for (j, dj) in d.iter_mut().enumerate() {
            *dj += V[(j, i)] * c;
        }
    }
    (d, dropped)
}

/// The χ² reduction the Gauss-Newton step on the free parameters predicts, ‖J_f δ‖² with δ the
/// [`truncated_gauss_newton`] solution of J_f δ = r on [`active_step`]'s free set: zero exactly
/// at a stationary point of χ² on the face of the bounds that is held (the first-order, KKT,
/// condition of the bounded problem), in the directions the data determine.
fn predicted_reduction(kinds: &Kinds, theta: &[f64], Js: &Mat<f64>, r: &[f64]) -> f64 {
    let (Jf, _, d) = active_step(kinds, theta, Js, r, 0.0);
    (0..Jf.nrows())
        .map(|i| (0..Jf.ncols()).map(|a| Jf[(i, a)] * d[a]).sum::<f64>().powi(2))
        .sum()
}

/// How many directions of the free Jacobian [`truncated_gauss_newton`] leaves out at θ.
fn undetermined_directions(kinds: &Kinds, theta: &[f64], Js: &Mat<f64>, r: &[f64]) -> usize {
    let (Jf, free, _) = active_step(kinds, theta, Js, r, 0.0);
    if free.is_empty() {
        0
    } else {
        truncated_gauss_newton(&Jf, r).1
    }
}

/// The χ² reduction the linear model predicts for the step `d` on the columns `Jf`:
/// ‖r‖² − ‖r − J_f d‖².
fn step_reduction(Jf: &Mat<f64>, r: &[f64], d: &[f64]) -> f64 {
    (0..Jf.nrows())
        .map(|i| {
            let jd: f64 = (0..Jf.ncols()).map(|a| Jf[(i, a)] * d[a]).sum();
            r[i] * r[i] - (r[i] - jd).powi(2)
        })
        .sum()
}

/// Levenberg's step in the scaled parameters: least squares of [J; √μ I] x = [b; 0] by QR,
/// μ = λ max_j ‖J_j‖². The damping is the same for every scaled parameter (a step in ln k, or
/// in a length over its scale): Marquardt's column-norm damping would leave a weak column's
/// step undamped (its damping vanishes with its norm), and a weak ln k or ln kt column then
/// takes steps of e^±30 whatever λ is.
fn levenberg_step(J: &Mat<f64>, b: &[f64], lambda: f64) -> Vec<f64> {
    let (n, q) = (J.nrows(), J.ncols());
    let big = (0..q).map(|j| J.col(j).squared_norm_l2()).fold(0.0, f64::max);
    let mu = (lambda * big).sqrt();
    let A = Mat::<f64>::from_fn(n + q, q, |i, j| {
        if i < n {
            J[(i, j)]
        } else if i - n == j {
            mu
        } else {
            0.0
        }
    });
    let rhs = Mat::<f64>::from_fn(n + q, 1, |i, _| if i < n { b[i] } else { 0.0 });
    let x = A.col_piv_qr().solve_lstsq(&rhs);
    (0..q).map(|j| x[(j, 0)]).collect()
}

/// Identify springs and, per branch, zone lengths (or offset vectors) and translational
/// springs (with `zm`) of every joint that is not `known`, from the model's values: the
/// paper's estimate of the springs first (fixed point, then Gauss-Newton), then
/// Levenberg-Marquardt on everything together (springs in ln k, zone lengths bounded to
/// [0, [`MAX_ZONE_FRACTION`] L] by a projected step with the active bounds held).
pub fn identify_zone_with(
    model: &Model,
    readings: &[Reading],
    V: Option<Mat<f64>>,
    opts: &Options,
    zm: &ZoneModel,
) -> Result<ZoneEstimate, Error> {
    Structure::build(model)?;
    crate::joint::refuse_full(model, "the rigid-zone fit")?;
    let (m0, extras, x0) = params::layout(model, zm);
    if zm.offsets && !extras.iter().any(|x| matches!(x, Extra::Offset { .. })) {
        return Err(IdentifyError::NoOffsetsToIdentify.into());
    }
    if extras.is_empty() {
        return Err(IdentifyError::NoZone.into());
    }
    let s0 = Structure::build(&m0)?;
    // V_m is checked and factored once: every evaluation below has the same readings.
    let L = covariance_factor(readings, V)?;
    let p0 = Problem::with_factor(&s0, readings, L.clone())?;
    // The springs-only start by the paper's iterations, as this estimator was calibrated with.
    let paper = Options {
        driver: false,
        ..opts.clone()
    };
    let start = identify(&p0, &s0.nominal_parameters(), &paper)?;
    let nk = start.values.len();
    let mut names = start.names.clone();
    names.extend(
        extras
            .iter()
            .map(|x| format!("{}.{}", m0.joints[x.joint()].id, x.name())),
    );
    if readings.len() <= names.len() {
        return Err(IdentifyError::TooFewReadings {
            readings: readings.len(),
            parameters: names.len(),
        }
        .into());
    }
    // Uncoupled springs move multiplicatively (k e^{δ}: a step in ln k), so the positivity
    // bound is never hit and a spring the start left near it can leave it.
    let kinds = Kinds {
        positive: p0
            .layout
            .iter()
            .map(|&(ji, _)| model.joints[ji].model == JointModelKind::Uncoupled)
            .chain(extras.iter().map(Extra::positive))
            .collect(),
        // Uncoupled rotational springs within SPRING_RANGE of their joint's bending reference
        // (params::SPRING_RANGE); the coupled matrix's entries have no box.
        bounds: p0
            .layout
            .iter()
            .map(|&(ji, _)| {
                (model.joints[ji].model == JointModelKind::Uncoupled).then(|| {
                    let r = params::bending_reference(&m0, ji);
                    (r / params::SPRING_RANGE, r * params::SPRING_RANGE)
                })
            })
            .chain(extras.iter().map(Extra::bounds))
            .collect(),
    };
    // The paper's estimate may have run a spring past the bounds (towards 0 or rigid): it starts on them.
    let mut theta: Vec<f64> = start
        .values
        .iter()
        .chain(&x0)
        .enumerate()
        .map(|(j, &v)| kinds.bounds[j].map_or(v, |(lo, hi)| v.clamp(lo, hi)))
        .collect();
    let eval = |theta: &[f64], jac: bool| evaluate(&m0, &extras, readings, &L, &theta[..nk], &theta[nk..], jac);
    let scales_of = |theta: &[f64], p: &Point| -> Vec<f64> {
        (0..theta.len())
            .map(|j| match j {
                j if j < nk && kinds.positive[j] => theta[j],
                j if j < nk => p.scales[j],
                j => extras[j - nk].scale(theta[j]),
            })
            .collect()
    };
    // The design's identifiability, checked as the plain estimator checks it: at the model's
    // own values (the springs' start, before a spring can run to its bound, where its ln-scaled
    // column vanishes without the design being at fault), every parameter by its scale.
    {
        let k_nom = p0.flatten(&s0.nominal_parameters());
        let at = evaluate(&m0, &extras, readings, &L, &k_nom, &x0, true)?;
        let mut scale = at.scales.clone();
        scale.extend(extras.iter().zip(&x0).map(|(x, &v)| x.scale(v)));
        covariance::check_identifiable(at.J.as_ref().expect("requested"), &scale, &names)?;
    }
    let mut cur = eval(&theta, true)?;
    let r_of = |p: &Point| p.r.col(0).iter().copied().collect::<Vec<_>>();
    let (mut converged, mut iterations) = (false, 0);
    let mut lambda = 1e-3;
    // The start's notes on its own point (a spring at its lower bound, std withheld; a poorly
    // determined direction) do not hold for the estimate this fit ends at, which `finish`
    // describes itself: only the notes of the start's iteration are carried over, as such, and
    // the springs the start left at their lower bound are named as where this fit started.
    let mut notes: Vec<String> = start
        .iteration_notes()
        .iter()
        .map(|n| format!("start (the springs alone, at the initial zones): {n}"))
        .collect();
    if !start.at_bound.is_empty() {
        notes.push(format!(
            "start (the springs alone, at the initial zones): {} ran to the lower bound there; this fit starts from \
             those values",
            start
                .at_bound
                .iter()
                .map(|&j| start.names[j].as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let y_w: f64 = {
        let yw = p0.whiten(Mat::<f64>::from_fn(readings.len(), 1, |i, _| p0.y[i]));
        yw.squared_norm_l2()
    };
    let stationary = |p: &Point, theta: &[f64]| -> bool {
        let J = p.J.as_ref().expect("requested");
        let scale = scales_of(theta, p);
        let Js = Mat::<f64>::from_fn(J.nrows(), J.ncols(), |i, j| J[(i, j)] * scale[j]);
        let r = r_of(p);
        let pr = predicted_reduction(&kinds, theta, &Js, &r);
        pr <= STATIONARY * p.chi2 || pr <= STATIONARY_ABS || p.chi2 <= 1e-24 * y_w
    };
    while iterations < opts.max_iterations {
        if stationary(&cur, &theta) {
            converged = true;
            break;
        }
        iterations += 1;
        let J = cur.J.as_ref().expect("requested");
        // Springs scaled by themselves: the step is then one in ln k (see `kinds.positive`).
        let scale = scales_of(&theta, &cur);
        let Js = Mat::<f64>::from_fn(J.nrows(), J.ncols(), |i, j| J[(i, j)] * scale[j]);
        let r = r_of(&cur);
        // A zone length on its bound whose gradient points outwards is held for this step:
        // projecting the full step instead would turn the other parameters' part of it (which
        // assumes the held one moves) into a step that need not lower χ².
        let mut accepted = None;
        for _ in 0..30 {
            // Levenberg-Marquardt in the scaled parameters: a weak direction (a spring at its
            // bound, a zone traded against a spring) gets a damped step instead of a huge one.
            let (Jf, free, df) = active_step(&kinds, &theta, &Js, &r, lambda);
            let mut d = vec![0.0; theta.len()];
            for (a, &j) in free.iter().enumerate() {
                d[j] = df[a];
            }
            let trial = kinds.moved(&theta, &scale, &d);
            match eval(&trial, false) {
                Ok(p) if p.chi2.is_finite() && p.chi2 < cur.chi2 => {
                    let predicted = step_reduction(&Jf, &r, &df);
                    let actual = cur.chi2 - p.chi2;
                    // The gain ratio sets the damping (Moré's rule): a step that realizes
                    // little of its predicted reduction was taken where the linear model does
                    // not hold, and the next one is shorter.
                    let rho = actual / predicted;
                    if rho > 0.75 {
                        lambda = (lambda / 3.0).max(1e-15);
                    } else if rho < 0.25 {
                        lambda *= 2.0;
                    }
                    accepted = Some((trial, actual, predicted));
                    break;
                }
                _ => lambda *= 5.0,
            }
        }
        let Some((trial, actual, predicted)) = accepted else {
            // No step lowers χ² although the first-order test failed above: a stall.
            notes.push(format!(
                "iteration {iterations}: no step lowers chi2 although the Gauss-Newton step predicts a reduction of \
                 {:.3e} (chi2 {:.6e}); stopped without convergence",
                predicted_reduction(&kinds, &theta, &Js, &r),
                cur.chi2
            ));
            break;
        };
        // MINPACK's relative-reduction test: the step lowered χ² by at most FTOL of itself, it
        // predicted no more, and its linear model held (ratio at most 2): no step within the
        // region where the model is valid lowers χ² by more.
        if actual <= FTOL * cur.chi2 && predicted <= FTOL * cur.chi2 && actual <= 2.0 * predicted {
            theta = trial;
            cur = eval(&theta, true)?;
            converged = true;
            notes.push(format!(
                "converged by the relative-reduction test at iteration {iterations}: the last step lowered chi2 by \
                 {actual:.3e} and predicted {predicted:.3e} (at most {FTOL:e} of chi2)"
            ));
            break;
        }
        theta = trial;
        cur = eval(&theta, true)?;
        crate::error::finite_or_overflow(|| format!("chi-square at iteration {iterations}"), cur.chi2)?;
    }
    if !converged && iterations >= opts.max_iterations {
        converged = stationary(&cur, &theta);
        if !converged {
            notes.push(format!(
                "{iterations} iterations (max_iterations) without meeting the first-order test; stopped without \
                 convergence"
            ));
        }
    }
    {
        let J = cur.J.as_ref().expect("requested");
        let scale = scales_of(&theta, &cur);
        let Js = Mat::<f64>::from_fn(J.nrows(), J.ncols(), |i, j| J[(i, j)] * scale[j]);
        let n = undetermined_directions(&kinds, &theta, &Js, &r_of(&cur));
        if n > 0 {
            notes.push(format!(
                "{n} direction(s) of the free parameters numerically undetermined at the estimate ((sigma/sigma_max)^2 \
                 <= {NOT_IDENTIFIABLE:e}, the identifiability check's ratio): the first-order test is on the others"
            ));
        }
    }
    finish(
        model, m0, extras, names, theta, cur, kinds, nk, converged, iterations, notes, readings, L,
    )
}

/// Covariance, bounds, notes and the fitted model at the final point.
#[allow(clippy::too_many_arguments)]
fn finish(
    model: &Model,
    m0: Model,
    extras: Vec<Extra>,
    names: Vec<String>,
    theta: Vec<f64>,
    cur: Point,
    kinds: Kinds,
    nk: usize,
    converged: bool,
    iterations: usize,
    mut notes: Vec<String>,
    readings: &[Reading],
    L: Mat<f64>,
) -> Result<ZoneEstimate, Error> {
    let mut scale: Vec<f64> = cur.scales.clone();
    scale.extend(extras.iter().zip(&theta[nk..]).map(|(x, &v)| x.scale(v)));
    let covariance::Covariance {
        covariance,
        mut std,
        correlation,
        condition,
        poorly_determined,
    } = covariance::covariance(cur.J.as_ref().expect("requested"), &scale)?;
    for j in 0..theta.len() {
        if kinds.at_lower(j, theta[j]) || kinds.at_upper(j, theta[j]) {
            std[j] = None;
            notes.push(format!(
                "{} at its bound ({}): its std is not an interior-point std",
                names[j], theta[j]
            ));
        }
    }
    // A spring (rotational or translational) that ran to its lower bound (the plain estimate's
    // criterion, below 1e-3 of the median of its kind at its joint) is a finding: no
    // interior-point std.
    let s0 = Structure::build(&m0)?;
    let p0 = Problem::with_factor(&s0, readings, L)?;
    for ji in 0..model.joints.len() {
        for translational in [false, true] {
            let idx: Vec<usize> = (0..theta.len())
                .filter(|&j| kinds.positive[j])
                .filter(|&j| {
                    if j < nk {
                        !translational && p0.layout[j].0 == ji
                    } else {
                        translational && extras[j - nk].joint() == ji
                    }
                })
                .collect();
            if idx.is_empty() {
                continue;
            }
            let median = super::covariance::joint_median(&idx.iter().map(|&i| theta[i]).collect::<Vec<_>>());
            for &i in &idx {
                if theta[i] < super::covariance::AT_BOUND * median && std[i].is_some() {
                    std[i] = None;
                    notes.push(format!(
                        "{} = {:e} ran to its lower bound (below {} of its joint's median): a symptom of an \
                         unmodelled effect, not a stiffness; its std is withheld",
                        names[i],
                        theta[i],
                        super::covariance::AT_BOUND
                    ));
                }
            }
        }
    }
    let mut fitted = params::apply(&m0, &extras, &theta[nk..]);
    for (ji, kv) in p0.split(&theta[..nk]).into_iter().enumerate() {
        if !fitted.joints[ji].known {
            fitted.joints[ji].parameters = kv;
        }
    }
    let dof = readings.len().saturating_sub(theta.len());
    if !poorly_determined.is_empty() {
        notes.push(format!(
            "poorly determined: {} (each in a direction of the information matrix whose std exceeds {:.0}% of the \
             parameter scales): more load cases at the joint's branch ends, or sensors",
            poorly_determined
                .iter()
                .map(|&i| names[i].as_str())
                .collect::<Vec<_>>()
                .join(", "),
            100.0 * super::covariance::POORLY_DETERMINED
        ));
    }
    Ok(ZoneEstimate {
        names,
        values: theta,
        std,
        covariance,
        correlation,
        chi2: cur.chi2,
        dof,
        iterations,
        converged,
        condition,
        notes,
        poorly_determined,
        model: fitted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::{joint_load_cases, simulate, Layout, SimulateOptions};

    /// The whitened Jacobian [∂h/∂k, ∂h/∂p] of one evaluation against central differences of
    /// the whitened residual (−∂r/∂θ), with zone lengths, offsets and translational springs.
    #[test]
    fn the_whitened_jacobian_matches_central_differences() {
        let mut truth = crate::examples::cube::cube();
        truth.load_cases = joint_load_cases(&truth, "J7", Layout::Both, 6, 100.0, 10.0, 1).unwrap();
        truth.joints[0].offsets = vec![[0.004, -0.02, 0.003], [-0.03, 0.005, -0.002], [0.002, -0.003, -0.015]];
        let s = Structure::build(&truth).unwrap();
        let sens = s.sensor_set("away").unwrap();
        let opts = SimulateOptions {
            relative: 0.05,
            seed: 3,
            ..Default::default()
        };
        let sim = simulate(&s, &s.nominal_parameters(), &sens, &opts).unwrap();
        let L = covariance_factor(&sim.readings, Some(sim.V_m.clone())).unwrap();
        for zm in [
            ZoneModel {
                offsets: false,
                kt: true,
            },
            ZoneModel {
                offsets: true,
                kt: true,
            },
        ] {
            let mut start = truth.clone();
            if !zm.offsets {
                start.joints[0].offsets.clear();
                start.joints[0].zone = vec![0.01, 0.02, 0.015];
            }
            let (m0, extras, x0) = params::layout(&start, &zm);
            let k: Vec<f64> = (0..9).map(|i| 1e4 * (1.0 + 0.1 * i as f64)).collect();
            let p = evaluate(&m0, &extras, &sim.readings, &L, &k, &x0, true).unwrap();
            let J = p.J.unwrap();
            let theta: Vec<f64> = k.iter().chain(&x0).copied().collect();
            for j in 0..theta.len() {
                // Springs by 1e-6 of themselves, lengths by 1e-5 m (5e-5 of a member).
                let h = if j >= 9 && !extras[j - 9].positive() {
                    1e-5
                } else {
                    1e-6 * theta[j]
                };
                let at = |d: f64| {
                    let mut t = theta.clone();
                    t[j] += d;
                    evaluate(&m0, &extras, &sim.readings, &L, &t[..9], &t[9..], false)
                        .unwrap()
                        .r
                };
                let fd = (at(-h) - at(h)) * (1.0 / (2.0 * h));
                let col = Mat::<f64>::from_fn(J.nrows(), 1, |i, _| J[(i, j)]);
                // Relative to the column, floored at 1e-9 of the whole Jacobian: a stiff
                // translational spring's column is ~1e-10 of the others, and its solve's
                // round-off is of the others' size.
                let scale = fd.norm_max();
                assert!(scale > 0.0, "{zm:?} parameter {j}");
                let err = (&col - &fd).norm_max();
                assert!(
                    err <= 1e-5 * scale + 1e-9 * J.norm_max(),
                    "{zm:?} parameter {j}: {err} vs {scale}"
                );
            }
        }
    }
}
