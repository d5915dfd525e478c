//! The estimator driver: a bounded trust-region (Levenberg-Marquardt) minimization of the
//! whitened misfit χ²(x) = ‖r(x)‖² (Eq. 9 weighted by V_m⁻¹) in the estimator's own
//! coordinates x, with a certificate of first-order optimality.
//!
//! The paper finishes with plain Gauss-Newton (Eq. 11). On a test that determines every spring
//! (the paper's layouts: rotations measured at the joint's branch ends) that is enough. On a rig
//! laid out as a test engineer lays one out (translational gauges away from the joint, a few
//! inclinometers) several springs are poorly determined, χ² is flat or curved the wrong way
//! along them, and a Gauss-Newton step halved until it lowers χ² stalls short of the minimum.
//! This driver is the globally convergent alternative (Moré 1978, MINPACK `lmder`; bounds as
//! in Coleman & Li's reflective trust region, here by projection):
//!
//! * coordinates: x = ln k for a positive spring (a factor is a step, the positivity bound is
//!   at −∞ and the box [ln k_nom − ln B, ln k_nom + ln B] holds a spring that the data would
//!   send to a hinge or to rigid), x = k / s for a coupled matrix entry (admissibility, a
//!   positive definite joint matrix, is checked at every trial point);
//! * step: min ‖A_F s − r‖² + λ ‖D_F s‖² on the free coordinates F (those not held at a bound
//!   by a gradient pointing outward), by QR of the stacked matrix — no normal equations; the
//!   trial point is projected onto the box;
//! * acceptance: the gain ratio ρ = (χ²(x) − χ²(x+s)) / (χ²(x) − ‖r − A s‖²) of the projected
//!   step; λ follows Nielsen's update (shrinks by up to 3 on a good step, doubles and doubles
//!   again on a rejected one);
//! * certificate: converged only when the projected gradient (scaled: the cosine between r and
//!   each free column of A, MINPACK's gtol test, for columns of norm above 1) and the decrease the
//!   undamped Gauss-Newton step on F predicts are both below their tolerances. A run that ends
//!   otherwise says why ([`StopReason`]).
//!
//! A prior (a log-normal around the nominal spring, σ_ln = ln F) enters as one extra whitened
//! row per spring, (ln k_nom − ln k)/ln F: the maximum a-posteriori estimate is a least-squares
//! problem of the same kind.
#![allow(non_snake_case)]

use super::covariance::IterRecord;
use super::Problem;
use crate::frame::model::JointModelKind;
use crate::Error;
use faer::linalg::solvers::SolveLstsq;
use faer::Mat;
use serde::Serialize;

/// What [`Residual::evaluate`] returns at an admissible point: r(x) and, when asked, A(x).
pub type Evaluation = (Vec<f64>, Option<Mat<f64>>);

/// A whitened least-squares problem in the estimator's coordinates x: the residual r(x) and
/// A(x) = −∂r/∂x, the box bounds on x. The driver minimizes ‖r‖² over the box.
pub trait Residual {
    /// Number of coordinates x.
    fn n_params(&self) -> usize;
    /// (lower, upper) bounds on x (±∞ where there is none).
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    /// r(x) and, when asked, A(x) = −∂r/∂x; `Ok(None)` where x is not admissible (a joint
    /// matrix not positive definite, a mechanism): the driver rejects such a trial point.
    ///
    /// # Errors
    ///
    /// An implementation returns `Err` for a failure that is not an inadmissible point (a value
    /// that is not finite, a solve that fails); the driver passes it on.
    fn evaluate(&self, x: &[f64], jacobian: bool) -> Result<Option<Evaluation>, Error>;
    /// When r's trailing rows are one prior row per coordinate (row n_d + t acting on column
    /// `cols[t]` alone, every column once), those columns; the driver then solves its steps in
    /// the readings' dimension (`prior_block_step`). None by default.
    fn prior_block(&self) -> Option<Vec<usize>> {
        None
    }
    /// After an accepted step to x: the same point in coordinates taken again there (a new
    /// chart, as a compliance factor's reference: [`super::compliance`]), with A there when the
    /// residual can form it without a new evaluation; or None to keep the coordinates. The
    /// driver then takes the bounds again (and evaluates r and A in the new coordinates unless
    /// given A); its damping and radius carry over. None by default.
    ///
    /// # Errors
    ///
    /// An implementation returns `Err` when the new coordinates cannot be formed; the default
    /// never does.
    fn recentre(&self, _x: &[f64]) -> Result<Option<Recentred>, Error> {
        Ok(None)
    }
}

/// What [`Residual::recentre`] returns: x in the new coordinates (within the new bounds), and
/// A = −∂r/∂x there if formed, which the residual may give only when x is the same point as
/// before (r unchanged); where the new bounds moved it, None, and the driver evaluates there.
pub type Recentred = (Vec<f64>, Option<Mat<f64>>);

/// Why the driver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum StopReason {
    /// First-order optimality certified: the projected gradient and the decrease the
    /// Gauss-Newton step predicts are both below tolerance.
    FirstOrder,
    /// The iteration budget ran out before the certificate held.
    MaxIterations,
    /// No trial step lowers χ² although the certificate does not hold (λ beyond 1e16).
    Stalled,
}

impl StopReason {
    /// Whether the stop is a certified first-order optimum ([`StopReason::FirstOrder`]).
    pub fn converged(self) -> bool {
        self == StopReason::FirstOrder
    }

    /// The reason in words, for notes.
    pub fn describe(self) -> &'static str {
        match self {
            StopReason::FirstOrder => {
                "first-order optimality certified (projected gradient and predicted decrease below tolerance)"
            }
            StopReason::MaxIterations => "the iteration limit was reached before first-order optimality was certified",
            StopReason::Stalled => "no step lowers the objective although first-order optimality is not certified",
        }
    }
}

/// Options of the driver, validated by [`DriverOptions::validate`].
#[derive(Debug, Clone)]
pub struct DriverOptions {
    /// The iteration budget of one run (0 returns the start as the estimate).
    pub max_iterations: usize,
    /// Certificate: the scaled projected gradient max_j |A_jᵀ r| / (max(‖A_j‖, 1) max(‖r‖, 1)) over the
    /// free coordinates at most `gradient_tol` (MINPACK's gtol cosine for seen columns) ...
    pub gradient_tol: f64,
    /// ... and the undamped Gauss-Newton step predicts a decrease of χ² of at most
    /// `decrease_tol` · max(1, χ²).
    pub decrease_tol: f64,
    /// Where to report the iterations (None: nothing reported): the progress callback and the
    /// stage's name; `(stage, done, max_iterations)` at the start, every
    /// [`PROGRESS_EVERY`] iterations, and as all done at the end, converged or not.
    pub progress: Option<(crate::progress::Progress, &'static str)>,
}

/// How many of the driver's iterations pass between two progress reports
/// ([`DriverOptions::progress`]).
pub const PROGRESS_EVERY: usize = 10;

impl Default for DriverOptions {
    fn default() -> Self {
        DriverOptions {
            max_iterations: 200,
            gradient_tol: 1e-6,
            decrease_tol: 1e-10,
            progress: None,
        }
    }
}

impl DriverOptions {
    /// Report `done` of `max_iterations` iterations where [`DriverOptions::progress`] asks.
    fn report(&self, done: usize) {
        if let Some((p, stage)) = &self.progress {
            p.report(stage, done, self.max_iterations);
        }
    }
}

impl DriverOptions {
    /// Every tolerance positive and finite (`max_iterations` 0 is the estimate at the start).
    ///
    /// # Errors
    ///
    /// [`IdentifyError::InvalidOption`](super::IdentifyError::InvalidOption) naming the first
    /// tolerance that is not positive and finite.
    pub fn validate(&self) -> Result<(), super::IdentifyError> {
        for (name, v) in [("gradient_tol", self.gradient_tol), ("decrease_tol", self.decrease_tol)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(super::IdentifyError::InvalidOption {
                    option: name,
                    value: crate::util::num(v).to_string(),
                    expected: "positive and finite",
                });
            }
        }
        Ok(())
    }
}

/// What one run of [`minimize`] ends with.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The coordinates x at the end.
    pub x: Vec<f64>,
    /// ‖r(x)‖² (with a prior: data and prior rows).
    pub objective: f64,
    /// Number of iterations taken (each tries damped steps until one is accepted or the driver
    /// stops).
    pub iterations: usize,
    /// Why the driver stopped.
    pub reason: StopReason,
    /// Per coordinate: held at a bound at the end (on the bound, gradient pointing outward).
    pub held: Vec<bool>,
    /// The scaled projected gradient at the end (max_j |A_jᵀ r| / (max(‖A_j‖, 1) max(‖r‖, 1)),
    /// free j).
    pub optimality: f64,
    /// The decrease the undamped Gauss-Newton step on the free coordinates predicts at the end.
    pub predicted_decrease: f64,
    /// One record per accepted step.
    pub history: Vec<IterRecord>,
}

/// A coordinate this close to a bound (in x: for ln k a relative change of 1e-7) is on it: a
/// step of that size changes χ² by less than its round-off, so without snapping, a coordinate
/// a hair inside the box stalls the driver with an outward gradient it cannot follow.
pub const ON_BOUND: f64 = 1e-7;

/// x with every coordinate within [`ON_BOUND`] of a bound moved onto it.
fn snap(x: &mut [f64], lo: &[f64], hi: &[f64]) {
    for i in 0..x.len() {
        if x[i] <= lo[i] + ON_BOUND {
            x[i] = lo[i];
        } else if x[i] >= hi[i] - ON_BOUND {
            x[i] = hi[i];
        }
    }
}

/// Coordinates held at a bound: on it, with the descent direction Aᵀr pointing out of the box
/// (or not into it).
fn held_at_bounds(x: &[f64], g: &[f64], lo: &[f64], hi: &[f64]) -> Vec<bool> {
    (0..x.len())
        .map(|i| (x[i] <= lo[i] && g[i] <= 0.0) || (x[i] >= hi[i] && g[i] >= 0.0))
        .collect()
}

/// The initial trust-region radius ‖s‖∞ in x (ln k: a factor e per step at first), and its
/// largest value.
const RADIUS: (f64, f64) = (2.0, 32.0);

/// Least squares of [A_F; √λ D_F] s = [r; 0] by QR with column pivoting, zeros on the held
/// coordinates (λ = 0: the Gauss-Newton step).
fn lm_step(A: &Mat<f64>, r: &[f64], D: &[f64], lambda: f64, held: &[bool], block: Option<&[usize]>) -> Vec<f64> {
    let free: Vec<usize> = (0..A.ncols()).filter(|&j| !held[j]).collect();
    let mut s = vec![0.0; A.ncols()];
    if free.is_empty() {
        return s;
    }
    let (n, q) = (A.nrows(), free.len());
    if let Some(cols) = block.filter(|c| c.len() == A.ncols() && n - c.len() < q) {
        return prior_block_step(A, r, D, lambda, &free, cols);
    }
    if lambda <= 0.0 {
        return gauss_newton_step(A, r, &free);
    }
    let M = Mat::<f64>::from_fn(n + q, q, |i, j| {
        if i < n {
            A[(i, free[j])]
        } else if i - n == j {
            lambda.sqrt() * D[free[j]]
        } else {
            0.0
        }
    });
    let rhs = Mat::<f64>::from_fn(n + q, 1, |i, _| if i < n { r[i] } else { 0.0 });
    let z = M.col_piv_qr().solve_lstsq(&rhs);
    for (j, &f) in free.iter().enumerate() {
        s[f] = z[(j, 0)];
    }
    s
}

/// [`lm_step`] with the bounds' active set completed: a coordinate on a bound whose step points
/// out of the box is held too and the step recomputed, until none is left. The gradient alone
/// ([`held_at_bounds`]) does not settle it: with correlated coordinates the step of one on its
/// bound can point outwards although its own gradient points inwards, and projecting that step
/// onto the bound afterwards leaves the others' part of it, which assumed the held one moves: a
/// step that predicts no decrease (the shell T-joint's coupled zone fit stalled so, with the
/// projected gradient at 5e-2).
#[allow(clippy::too_many_arguments)]
fn active_step(
    A: &Mat<f64>,
    r: &[f64],
    D: &[f64],
    lambda: f64,
    held: &[bool],
    block: Option<&[usize]>,
    (x, lo, hi): (&[f64], &[f64], &[f64]),
) -> Vec<f64> {
    let mut held = held.to_vec();
    loop {
        let s = lm_step(A, r, D, lambda, &held, block);
        let mut more = false;
        for j in 0..s.len() {
            if !held[j] && ((x[j] <= lo[j] && s[j] < 0.0) || (x[j] >= hi[j] && s[j] > 0.0)) {
                held[j] = true;
                more = true;
            }
        }
        if !more {
            return s;
        }
    }
}

/// The LM step (Gauss-Newton at λ = 0) when A = [A_d; P] with P one prior row per column
/// (c_j at column j, residual r_p): minimize ‖A_d s − r_d‖² + ‖C s − r_p‖² + λ‖D s‖² over the
/// free columns. The two diagonal terms are one, ‖E s − t‖² + const with E = √(c² + λ D²) and
/// t = c r_p / E; with u = E s and B = A_d E⁻¹ the step is u = t + Bᵀ w, w the least-squares
/// solution of [Bᵀ; I] w ≈ [0; r_d − B t] (the push-through identity, by QR): an
/// (q + n_d) x n_d problem where the stacked one is (n_d + 2q) x q. With hundreds of springs and
/// a few dozen readings (`joint::select::with_joints`) that is the difference between seconds
/// and milliseconds per step. E ≥ c > 0, so no direction needs the SVD's truncation.
fn prior_block_step(A: &Mat<f64>, r: &[f64], D: &[f64], lambda: f64, free: &[usize], cols: &[usize]) -> Vec<f64> {
    let nd = A.nrows() - cols.len();
    let mut row_of = vec![0usize; A.ncols()];
    for (t, &j) in cols.iter().enumerate() {
        row_of[j] = nd + t;
    }
    let q = free.len();
    let c: Vec<f64> = free.iter().map(|&j| A[(row_of[j], j)]).collect();
    let d: Vec<f64> = free.iter().map(|&j| lambda.sqrt() * D[j]).collect();
    let e: Vec<f64> = (0..q).map(|a| (c[a] * c[a] + d[a] * d[a]).sqrt()).collect();
    let B = Mat::<f64>::from_fn(nd, q, |i, a| A[(i, free[a])] / e[a]);
    let M = Mat::<f64>::from_fn(q + nd, nd, |i, k| {
        if i < q {
            B[(k, i)]
        } else if i - q == k {
            1.0
        } else {
            0.0
        }
    });
    let qr = M.qr();
    // One solve for right-hand sides (data rows, prior rows, damping rows) of the stacked problem.
    let solve = |rd: &[f64], rp: &[f64], rl: &[f64]| -> Vec<f64> {
        let t: Vec<f64> = (0..q).map(|a| (c[a] * rp[a] + d[a] * rl[a]) / e[a]).collect();
        let rhs = Mat::<f64>::from_fn(q + nd, 1, |i, _| {
            if i < q {
                0.0
            } else {
                let k = i - q;
                rd[k] - (0..q).map(|a| B[(k, a)] * t[a]).sum::<f64>()
            }
        });
        let w = qr.solve_lstsq(&rhs);
        (0..q)
            .map(|a| (t[a] + (0..nd).map(|k| B[(k, a)] * w[(k, 0)]).sum::<f64>()) / e[a])
            .collect()
    };
    let rd: Vec<f64> = r[..nd].to_vec();
    let rp: Vec<f64> = free.iter().map(|&j| r[row_of[j]]).collect();
    let mut z = solve(&rd, &rp, &vec![0.0; q]);
    // u = t + Bᵀw cancels to a small step near the optimum (t is O(the prior residual)), so
    // the step is refined on the stacked problem's own residual, computed directly: two
    // rounds of iterative refinement restore the accuracy of the stacked QR.
    for _ in 0..2 {
        let ed: Vec<f64> = (0..nd)
            .map(|i| rd[i] - (0..q).map(|a| A[(i, free[a])] * z[a]).sum::<f64>())
            .collect();
        let ep: Vec<f64> = (0..q).map(|a| rp[a] - c[a] * z[a]).collect();
        let el: Vec<f64> = (0..q).map(|a| -d[a] * z[a]).collect();
        let dz = solve(&ed, &ep, &el);
        z.iter_mut().zip(&dz).for_each(|(v, dv)| *v += dv);
    }
    let mut s = vec![0.0; A.ncols()];
    for (a, &j) in free.iter().enumerate() {
        s[j] = z[a];
    }
    s
}

/// The Gauss-Newton step on the `free` columns by the thin SVD of A_F, directions with an
/// eigenvalue ratio at most [`super::covariance::NOT_IDENTIFIABLE`] left out (a column of zeros,
/// a combination the readings do not see: a pivoted QR would divide by round-off there).
fn gauss_newton_step(A: &Mat<f64>, r: &[f64], free: &[usize]) -> Vec<f64> {
    let mut s = vec![0.0; A.ncols()];
    let Af = Mat::<f64>::from_fn(A.nrows(), free.len(), |i, j| A[(i, free[j])]);
    let Ok(svd) = Af.thin_svd() else { return s };
    let S = svd.S().column_vector();
    let hi = (0..S.nrows()).map(|a| S[a]).fold(0.0f64, f64::max);
    for a in 0..S.nrows() {
        if !(hi > 0.0 && (S[a] / hi).powi(2) > super::covariance::NOT_IDENTIFIABLE) {
            continue;
        }
        let c: f64 = (0..r.len()).map(|i| svd.U()[(i, a)] * r[i]).sum::<f64>() / S[a];
        for (j, &f) in free.iter().enumerate() {
            s[f] += c * svd.V()[(j, a)];
        }
    }
    s
}

/// ‖r‖² − ‖r − A s‖²: the decrease the linear model predicts for step s.
fn predicted(A: &Mat<f64>, r: &[f64], s: &[f64]) -> f64 {
    let mut before = 0.0;
    let mut after = 0.0;
    for (i, &ri) in r.iter().enumerate() {
        let As: f64 = (0..s.len()).map(|j| A[(i, j)] * s[j]).sum();
        before += ri * ri;
        after += (ri - As) * (ri - As);
    }
    before - after
}

fn sq(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// The descent direction Aᵀr (half the negative gradient of ‖r‖²).
fn descent(A: &Mat<f64>, r: &[f64]) -> Vec<f64> {
    (0..A.ncols())
        .map(|j| (0..r.len()).map(|i| A[(i, j)] * r[i]).sum())
        .collect()
}

/// The first-order state at x: held coordinates; the optimality, max over the free coordinates
/// of |A_jᵀ r| / (max(‖A_j‖, 1) max(‖r‖, 1)) (MINPACK's gradient test, the cosine between the residual
/// and a column, for the columns of well-determined coordinates, where it is immune to the
/// round-off that their large columns amplify; the gradient relative to ‖r‖ for the others); and the decrease the undamped Gauss-Newton step on the free coordinates,
/// projected onto the box, predicts (the Newton decrement, invariant to the coordinates).
fn first_order(
    A: &Mat<f64>,
    r: &[f64],
    x: &[f64],
    lo: &[f64],
    hi: &[f64],
    block: Option<&[usize]>,
) -> (Vec<bool>, f64, f64) {
    let g = descent(A, r);
    let held = held_at_bounds(x, &g, lo, hi);
    // ‖r‖ floored at 1 (one σ): with exact readings r is round-off and its direction
    // meaningless, so there the test is on the gradient itself.
    let rn = sq(r).sqrt().max(1.0);
    let optimality = (0..g.len())
        .filter(|&j| !held[j])
        .map(|j| {
            // A column below 1 (the whitened residual moves less than one σ per unit of x: a
            // direction the data barely see) is measured absolutely: its cosine can be large
            // while the decrease it offers is far below round-off.
            g[j].abs() / (A.col(j).norm_l2().max(1.0) * rn)
        })
        .fold(0.0, f64::max);
    let ones = vec![1.0; x.len()];
    let gn = active_step(A, r, &ones, 0.0, &held, block, (x, lo, hi));
    // The GN step projected onto the box: a step the bounds forbid is not a predicted decrease.
    let s: Vec<f64> = (0..x.len())
        .map(|j| (x[j] + gn[j]).clamp(lo[j], hi[j]) - x[j])
        .collect();
    (held, optimality, predicted(A, r, &s).max(0.0))
}

/// Whether the certificate holds at the state (`optimality`, `predicted decrease`) with
/// objective `f`.
fn certified(state: &(Vec<bool>, f64, f64), f: f64, opts: &DriverOptions) -> bool {
    state.1 <= opts.gradient_tol && state.2 <= opts.decrease_tol * f.max(1.0)
}

/// Minimize ‖r(x)‖² over the box from `x0` (projected onto it). The history's records are
/// numbered from `first_iteration`; `values` maps x to the recorded parameters.
///
/// # Errors
///
/// - [`IdentifyError::InadmissibleStart`](super::IdentifyError::InadmissibleStart) when `res`
///   is not admissible at the projected start.
/// - [`NumericalError::Overflow`](crate::NumericalError::Overflow) when χ² or the parameters
///   of an accepted step are not finite.
/// - [`IdentifyError::InadmissibleEstimate`](super::IdentifyError::InadmissibleEstimate) when
///   an accepted point, re-centred by [`Residual::recentre`], is not admissible there.
/// - The errors of [`Residual::evaluate`] and [`Residual::recentre`].
pub fn minimize(
    res: &dyn Residual,
    x0: &[f64],
    opts: &DriverOptions,
    first_iteration: usize,
    values: &dyn Fn(&[f64]) -> Vec<f64>,
) -> Result<Outcome, Error> {
    let mut lm = Lm::start(res, x0)?;
    let mut history = vec![];
    let mut reason = StopReason::MaxIterations;
    let mut it = 0;
    let block = res.prior_block();
    let mut state = lm.first_order(block.as_deref());
    opts.report(0);
    while it < opts.max_iterations {
        if certified(&state, lm.f, opts) {
            reason = StopReason::FirstOrder;
            break;
        }
        it += 1;
        let accepted = lm.iterate(res, &state.0, block.as_deref(), first_iteration + it)?;
        if accepted {
            history.push(IterRecord {
                iteration: first_iteration + it,
                method: "trust-region".into(),
                objective: lm.f,
                max_relative_step: lm.last_step,
                damping: 1.0,
                values: values(&lm.x),
            });
            if it % PROGRESS_EVERY == 0 {
                opts.report(it);
            }
        }
        state = lm.first_order(block.as_deref());
        if !accepted {
            reason = if certified(&state, lm.f, opts) {
                StopReason::FirstOrder
            } else {
                StopReason::Stalled
            };
            break;
        }
    }
    if reason == StopReason::MaxIterations && certified(&state, lm.f, opts) {
        reason = StopReason::FirstOrder;
    }
    // The stage ends here, converged or not: all of the budget is done.
    opts.report(opts.max_iterations);
    Ok(Outcome {
        x: lm.x,
        objective: lm.f,
        iterations: it,
        reason,
        held: state.0,
        optimality: state.1,
        predicted_decrease: state.2,
        history,
    })
}

/// The driver's state between iterations: the point in its box, its residual, Jacobian and
/// objective, the Levenberg-Marquardt damping (λ, and ν, its growth on rejection) and the
/// trust radius on ‖s‖∞.
struct Lm {
    x: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    r: Vec<f64>,
    A: Mat<f64>,
    f: f64,
    lambda: f64,
    /// λ's scale at the start: the damping gives up 1e16 above it.
    lambda_scale: f64,
    nu: f64,
    radius: f64,
    /// The largest coordinate change of the last accepted step.
    last_step: f64,
}

impl Lm {
    /// The start: `x0` projected onto the box and evaluated with its Jacobian, λ at 1e-3 of
    /// the largest squared column norm.
    fn start(res: &dyn Residual, x0: &[f64]) -> Result<Lm, Error> {
        let (lo, hi) = res.bounds();
        let mut x: Vec<f64> = x0.iter().enumerate().map(|(i, v)| v.clamp(lo[i], hi[i])).collect();
        snap(&mut x, &lo, &hi);
        let (r, A) = res.evaluate(&x, true)?.ok_or(super::IdentifyError::InadmissibleStart)?;
        let A = A.expect("requested");
        let f = sq(&r);
        let lambda = 1e-3 * column_norms(&A).iter().fold(0.0f64, |m, c| m.max(c * c));
        Ok(Lm {
            x,
            lo,
            hi,
            r,
            A,
            f,
            lambda,
            lambda_scale: lambda.max(1e-300) / 1e-3,
            nu: 2.0,
            radius: RADIUS.0,
            last_step: 0.0,
        })
    }

    /// The held set, the projected gradient and the predicted decrease at the current point.
    fn first_order(&self, block: Option<&[usize]>) -> (Vec<bool>, f64, f64) {
        first_order(&self.A, &self.r, &self.x, &self.lo, &self.hi, block)
    }

    /// One iteration: trial steps, more damped or shorter after each rejection, until one is
    /// accepted (true) or the damping and the radius are exhausted (false).
    fn iterate(
        &mut self,
        res: &dyn Residual,
        held: &[bool],
        block: Option<&[usize]>,
        iteration: usize,
    ) -> Result<bool, Error> {
        // x is dimensionless and already scaled (ln k: a unit is a factor e; a coupled entry
        // over its scale), so the damping is isotropic, D = I. MINPACK's D (the largest column
        // norms so far) would not do here: the column of a spring heading for rigid or hinge
        // decays like e^(−|x|), and damping scaled by its early norm all but freezes it.
        let D = vec![1.0; self.x.len()];
        while self.lambda <= 1e16 * self.lambda_scale && self.radius >= 1e-12 {
            let (xt, limited) = self.trial_point(&D, held, block);
            let s: Vec<f64> = (0..self.x.len()).map(|j| xt[j] - self.x[j]).collect();
            let pred = predicted(&self.A, &self.r, &s);
            // The trial is evaluated with its Jacobian: most trials are accepted, and the
            // factorization of K_R + K_J at x + s is then reused instead of repeated.
            let trial = if pred > 0.0 && s.iter().any(|v| *v != 0.0) {
                res.evaluate(&xt, true)?
            } else {
                None
            };
            let rho = trial
                .as_ref()
                .map_or(f64::NEG_INFINITY, |(rt, _)| (self.f - sq(rt)) / pred);
            if let (true, Some(trial)) = (rho > 1e-4, trial) {
                self.accept(res, xt, trial, iteration)?;
                self.update_damping(rho, limited);
                return Ok(true);
            }
            // A rejected step: more damping, and a shorter limit where the limit bit.
            if limited {
                self.radius *= 0.5;
            } else {
                self.lambda *= self.nu;
                self.nu *= 2.0;
            }
        }
        Ok(false)
    }

    /// The LM step with the held coordinates, within the radius, projected onto the box; and
    /// whether the radius shortened it.
    fn trial_point(&self, D: &[f64], held: &[bool], block: Option<&[usize]>) -> (Vec<f64>, bool) {
        let (x, lo, hi) = (&self.x, &self.lo, &self.hi);
        let mut step = active_step(&self.A, &self.r, D, self.lambda, held, block, (x, lo, hi));
        // The radius keeps the first steps of a flat problem from shooting a poorly
        // determined spring to a bound in one Gauss-Newton step (a basin the data do not
        // choose): the LM step is shortened to ‖s‖∞ ≤ radius, still a descent direction.
        let len = step.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let limited = len > self.radius;
        if limited {
            step.iter_mut().for_each(|v| *v *= self.radius / len);
        }
        let mut xt: Vec<f64> = (0..x.len()).map(|j| (x[j] + step[j]).clamp(lo[j], hi[j])).collect();
        snap(&mut xt, lo, hi);
        (xt, limited)
    }

    /// Move to the accepted trial point (after checking that it is finite), then let the
    /// residual re-centre its coordinates there.
    fn accept(&mut self, res: &dyn Residual, xt: Vec<f64>, trial: Evaluation, iteration: usize) -> Result<(), Error> {
        let (rn, An) = trial;
        let fn_ = sq(&rn);
        crate::error::finite_or_overflow(|| format!("chi-square at iteration {iteration}"), fn_)?;
        crate::error::all_finite(&format!("parameters at iteration {iteration}"), &xt)?;
        self.last_step = (0..self.x.len())
            .map(|j| (xt[j] - self.x[j]).abs())
            .fold(0.0f64, f64::max);
        self.x = xt;
        self.r = rn;
        self.A = An.expect("requested");
        self.f = fn_;
        if let Some((xn, An)) = res.recentre(&self.x)? {
            (self.lo, self.hi) = res.bounds();
            self.x = (0..xn.len()).map(|j| xn[j].clamp(self.lo[j], self.hi[j])).collect();
            snap(&mut self.x, &self.lo, &self.hi);
            match An {
                // The same point, and snapping moved nothing: r stands, A is given.
                Some(An) if self.x == xn => self.A = An,
                _ => {
                    let (rn, An) = res
                        .evaluate(&self.x, true)?
                        .ok_or(super::IdentifyError::InadmissibleEstimate)?;
                    self.f = sq(&rn);
                    (self.r, self.A) = (rn, An.expect("requested"));
                }
            }
        }
        Ok(())
    }

    /// After an accepted step of gain ratio ρ: Nielsen's damping update, and the radius
    /// doubled after a good step the radius shortened, halved after a poor one.
    fn update_damping(&mut self, rho: f64, limited: bool) {
        self.lambda *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
        self.nu = 2.0;
        if rho > 0.75 && limited {
            self.radius = (2.0 * self.radius).min(RADIUS.1);
        } else if rho < 0.25 {
            self.radius *= 0.5;
        }
    }
}

/// A stall of the driver (no step lowers χ², [`StopReason::Stalled`]) where the Gauss-Newton
/// step predicts a decrease of at most this fraction of max(1, χ²) is convergence at the
/// round-off floor of χ², for the rigid-zone fit ([`converged_or_round_off`]; the full joint's
/// estimator has its own, `compliance::ROUND_OFF_DECREASE`, through [`converged_or_below`]). On the
/// shell joints, whose matrices hold directions near rigid, steps that the linear model credits
/// with 1e-10 of χ² are not realized (the zone fit's residual also comes from a structure
/// rebuilt at every trial point), and the driver stops with the projected gradient at 1e-6 to
/// 1e-5 (docs/joint-models.md, "Convergence"). Every fit said to converge so is checked against
/// an independent optimizer (tests/python/zone_minimum.py, full_joint_check.py): it lowers χ² by
/// less than 1e-6 of itself.
pub const ROUND_OFF_DECREASE: f64 = 1e-9;

/// Whether a run of [`minimize`] that took `iterations` in all converged: the certificate, or
/// a stall at the round-off floor ([`ROUND_OFF_DECREASE`]); the note that says which (or why
/// not) is pushed onto `notes`.
pub fn converged_or_round_off(out: &Outcome, iterations: usize, notes: &mut Vec<String>) -> bool {
    converged_or_below(out, iterations, ROUND_OFF_DECREASE, notes)
}

/// [`converged_or_round_off`] with the round-off floor `floor` (a fraction of max(1, χ²)).
pub fn converged_or_below(out: &Outcome, iterations: usize, floor: f64, notes: &mut Vec<String>) -> bool {
    let round_off = out.reason == StopReason::Stalled && out.predicted_decrease <= floor * out.objective.max(1.0);
    if round_off {
        notes.push(format!(
            "converged at the round-off floor of chi2 after {} iterations: no step lowers chi2, and the Gauss-Newton \
             step predicts a decrease of {:.3e}, at most {floor:e} of chi2 (projected gradient {:.3e})",
            iterations, out.predicted_decrease, out.optimality
        ));
    } else if !out.reason.converged() {
        notes.push(format!(
            "not converged after {} iterations: {} (projected gradient {:.3e}, predicted decrease {:.3e})",
            iterations,
            out.reason.describe(),
            out.optimality,
            out.predicted_decrease
        ));
    }
    out.reason.converged() || round_off
}

/// Column norms of A, 1 for a zero column.
fn column_norms(A: &Mat<f64>) -> Vec<f64> {
    (0..A.ncols())
        .map(|j| {
            let c = A.col(j).norm_l2();
            if c > 0.0 {
                c
            } else {
                1.0
            }
        })
        .collect()
}

/// How a joint parameter is represented in the estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Coordinate {
    /// x = ln k (a positive spring).
    Log,
    /// x = k / scale (a coupled matrix entry, of either sign).
    Linear {
        /// The scale of k in this coordinate (the parameter scale at the start, in k's unit).
        scale: f64,
    },
}

/// A log-normal prior on every positive spring: ln k ~ N(ln k_nom, (ln F)²), F the spring's
/// factor: `factor` unless `factors` names the spring (`J1.kx12`) or its joint (`J1`), the
/// spring's own name winning over its joint's.
#[derive(Debug, Clone, PartialEq)]
pub struct Prior {
    /// The factor F > 1 of every spring `factors` does not name: ln k has std ln F about
    /// ln k_nom (k within a factor F either side at one σ).
    pub factor: f64,
    /// Own factors, each by a joint id (every spring of that joint) or a parameter name
    /// `<joint id>.<name>`: what the nominal design knows better or worse about some springs.
    pub factors: Vec<(String, f64)>,
}

impl Prior {
    /// The same factor on every spring.
    pub fn new(factor: f64) -> Prior {
        Prior {
            factor,
            factors: vec![],
        }
    }

    /// σ of ln k of a spring `factors` does not name.
    pub fn sigma_ln(&self) -> f64 {
        self.factor.ln()
    }

    /// The factor of parameter `name` of joint `joint`: its own, else its joint's, else
    /// `factor`.
    pub fn factor_of(&self, joint: &str, name: &str) -> f64 {
        let own = |key: &str| self.factors.iter().rev().find(|(k, _)| k == key).map(|&(_, f)| f);
        own(name).or_else(|| own(joint)).unwrap_or(self.factor)
    }

    /// Every factor finite and above 1 and every key once, else
    /// [`super::IdentifyError::InvalidOption`].
    ///
    /// # Errors
    ///
    /// [`IdentifyError::InvalidOption`](super::IdentifyError::InvalidOption) when the factor or
    /// one of the own factors is not finite or not above 1, or a key is given twice.
    pub fn validate(&self) -> Result<(), super::IdentifyError> {
        let bad = |value: String| super::IdentifyError::InvalidOption {
            option: "prior factor",
            value,
            expected: "finite and above 1 (the prior's std of ln k is ln F)",
        };
        if !(self.factor.is_finite() && self.factor > 1.0) {
            return Err(bad(self.factor.to_string()));
        }
        if let Some((k, f)) = self.factors.iter().find(|(_, f)| !(f.is_finite() && *f > 1.0)) {
            return Err(bad(format!("{f} (of '{k}')")));
        }
        // A key given twice would leave one of its factors unused without a word.
        if let Some((i, (k, _))) = self
            .factors
            .iter()
            .enumerate()
            .find(|(i, (k, _))| self.factors[..*i].iter().any(|(e, _)| e == k))
        {
            return Err(super::IdentifyError::InvalidOption {
                option: "prior factors",
                value: format!("'{k}' (entry {i}, given before)"),
                expected: "each joint id or spring name at most once",
            });
        }
        Ok(())
    }

    /// Every key of `factors` names an identified uncoupled joint or one of its springs, else
    /// [`super::IdentifyError::InvalidOption`] naming the key (a prior applies to the uncoupled
    /// springs only: a key naming nothing would silently leave its springs at `factor`).
    ///
    /// # Errors
    ///
    /// [`IdentifyError::InvalidOption`](super::IdentifyError::InvalidOption) for the first key
    /// that names no identified uncoupled joint or spring.
    pub fn check_names(&self, problem: &Problem<'_>) -> Result<(), super::IdentifyError> {
        let uncoupled = |ji: usize| problem.s.joints[ji].model.kind == JointModelKind::Uncoupled;
        for (key, _) in &self.factors {
            let named = problem
                .layout
                .iter()
                .zip(&problem.names)
                .any(|(&(ji, _), name)| uncoupled(ji) && (name == key || problem.s.joints[ji].id == *key));
            if !named {
                return Err(super::IdentifyError::InvalidOption {
                    option: "prior factors",
                    value: format!("'{key}'"),
                    expected: "a joint id or a parameter name (J1, J1.kx12) of an identified uncoupled joint",
                });
            }
        }
        Ok(())
    }
}

/// The default box of a spring in ln k: a factor [`SPRING_BOUND_FACTOR`] either side of the
/// model's nominal value. Beyond it the joint is a hinge or rigid to any static test of the
/// frame, and χ² no longer changes.
pub const SPRING_BOUND_FACTOR: f64 = 1e6;

/// Eq. 9's whitened residual of the joint parameters in the estimator's coordinates, with an
/// optional prior's rows: the [`Residual`] of [`super::identify`].
pub struct JointResidual<'p, 'a> {
    /// The identification problem whose readings and joints the residual is of.
    pub problem: &'p Problem<'a>,
    /// Per parameter, how it is represented in x (log for uncoupled springs, linear for the
    /// other models' matrix entries).
    pub coords: Vec<Coordinate>,
    /// ln k_nom (for [`Coordinate::Log`]), the centre of the box and of the prior.
    pub centre: Vec<f64>,
    /// The prior whose rows are appended to the residual; None: the readings only (set by
    /// [`JointResidual::new`] only, with `prior_sigma`, which it must agree with).
    pub(crate) prior: Option<Prior>,
    /// Per coordinate, σ of ln k under the prior ([`Prior::factor_of`]; used for the log
    /// coordinates only, empty without a prior).
    prior_sigma: Vec<f64>,
}

impl<'p, 'a> JointResidual<'p, 'a> {
    /// Log coordinates for the uncoupled joints' springs, linear ones (scaled by the start's
    /// parameter scales) for coupled matrix entries.
    pub fn new(problem: &'p Problem<'a>, start: &[f64], prior: Option<Prior>) -> JointResidual<'p, 'a> {
        let scales = problem.scales(start);
        let nominal = problem.flatten(&problem.s.nominal_parameters());
        let coords: Vec<Coordinate> = problem
            .layout
            .iter()
            .zip(&scales)
            .map(|(&(ji, _), &sc)| match problem.s.joints[ji].model.kind {
                JointModelKind::Uncoupled => Coordinate::Log,
                _ => Coordinate::Linear { scale: sc },
            })
            .collect();
        let centre = coords
            .iter()
            .zip(&nominal)
            .map(|(c, &k)| match c {
                Coordinate::Log => k.ln(),
                Coordinate::Linear { scale } => k / scale,
            })
            .collect();
        let prior_sigma = prior.as_ref().map_or_else(Vec::new, |pr| {
            problem
                .layout
                .iter()
                .zip(&problem.names)
                .map(|(&(ji, _), name)| pr.factor_of(&problem.s.joints[ji].id, name).ln())
                .collect()
        });
        JointResidual {
            problem,
            coords,
            centre,
            prior,
            prior_sigma,
        }
    }

    /// The coordinates x of parameters k.
    pub fn to_x(&self, k: &[f64]) -> Vec<f64> {
        self.coords
            .iter()
            .zip(k)
            .map(|(c, &v)| match c {
                Coordinate::Log => v.ln(),
                Coordinate::Linear { scale } => v / scale,
            })
            .collect()
    }

    /// The parameters k at coordinates x.
    pub fn to_k(&self, x: &[f64]) -> Vec<f64> {
        self.coords
            .iter()
            .zip(x)
            .map(|(c, &v)| match c {
                Coordinate::Log => v.exp(),
                Coordinate::Linear { scale } => v * scale,
            })
            .collect()
    }

    /// ∂k/∂x: k for a log coordinate, the scale for a linear one.
    pub fn dk_dx(&self, k: &[f64]) -> Vec<f64> {
        self.coords
            .iter()
            .zip(k)
            .map(|(c, &v)| match c {
                Coordinate::Log => v,
                Coordinate::Linear { scale } => *scale,
            })
            .collect()
    }

    /// The largest σ of ln k the prior gives a spring fitted in ln k (1 without a prior or such a
    /// spring): the scale of the restarts' steps, two prior std of the widest prior a spring has
    /// (a default factor that no spring keeps does not set it).
    pub fn widest_prior_sigma(&self) -> f64 {
        let log = self
            .coords
            .iter()
            .zip(&self.prior_sigma)
            .filter(|(c, _)| **c == Coordinate::Log);
        log.map(|(_, &s)| s).reduce(f64::max).unwrap_or(1.0)
    }

    /// Number of prior rows (one per log coordinate, with a prior).
    pub fn n_prior_rows(&self) -> usize {
        match self.prior {
            Some(_) => self.coords.iter().filter(|c| **c == Coordinate::Log).count(),
            None => 0,
        }
    }

    /// The prior's whitened rows at x: ((x_nom − x)/σ_ln for each log coordinate), and which
    /// coordinate each row belongs to.
    fn prior_rows(&self, x: &[f64]) -> Vec<(usize, f64)> {
        if self.prior.is_none() {
            return vec![];
        }
        (0..x.len())
            .filter(|&j| self.coords[j] == Coordinate::Log)
            .map(|j| (j, (self.centre[j] - x[j]) / self.prior_sigma[j]))
            .collect()
    }
}

impl Residual for JointResidual<'_, '_> {
    fn n_params(&self) -> usize {
        self.coords.len()
    }

    /// With a prior on every coordinate (all springs), its rows are the block, in order.
    fn prior_block(&self) -> Option<Vec<usize>> {
        (self.prior.is_some() && self.coords.iter().all(|c| *c == Coordinate::Log))
            .then(|| (0..self.coords.len()).collect())
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let b = SPRING_BOUND_FACTOR.ln();
        self.coords
            .iter()
            .zip(&self.centre)
            .map(|(c, &m)| match c {
                Coordinate::Log => (m - b, m + b),
                Coordinate::Linear { .. } => (f64::NEG_INFINITY, f64::INFINITY),
            })
            .unzip()
    }

    fn evaluate(&self, x: &[f64], jacobian: bool) -> Result<Option<Evaluation>, Error> {
        let k = self.to_k(x);
        if !k.iter().all(|v| v.is_finite()) || !self.problem.admissible(&k) {
            return Ok(None);
        }
        let (h, J) = match self.problem.response_and_jacobian(&k, jacobian) {
            Ok(v) => v,
            // A trial point where K_R + K_J is singular is not admissible.
            Err(Error::Frame(crate::frame::FrameError::Mechanism { .. })) => return Ok(None),
            Err(e) => return Err(e),
        };
        let rw = self.problem.whitened_residual(&h);
        let prior = self.prior_rows(x);
        let n = rw.nrows();
        let mut r: Vec<f64> = (0..n).map(|i| rw[(i, 0)]).collect();
        r.extend(prior.iter().map(|&(_, v)| v));
        if !r.iter().all(|v| v.is_finite()) {
            return Ok(None);
        }
        let A = J.map(|J| {
            let Jw = self.problem.whiten(J);
            let d = self.dk_dx(&k);
            Mat::<f64>::from_fn(n + prior.len(), x.len(), |i, j| {
                if i < n {
                    Jw[(i, j)] * d[j]
                } else if prior[i - n].0 == j {
                    1.0 / self.prior_sigma[j]
                } else {
                    0.0
                }
            })
        });
        Ok(Some((r, A)))
    }
}

#[cfg(test)]
mod tests {

    /// The prior-block step equals the stacked least-squares step (pivoted QR of
    /// [A_d; C; √λ D]) on a wide problem (more free columns than readings), for λ = 0 and λ > 0,
    /// with a held column left out.
    #[test]
    fn prior_block_step_is_the_stacked_least_squares_step() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        for seed in 0..4u64 {
            let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
            let (nd, p) = (5usize, 12usize);
            let mut g = || -> f64 { StandardNormal.sample(&mut rng) };
            let c: Vec<f64> = (0..p).map(|_| 0.5 + g().abs()).collect();
            let A = Mat::<f64>::from_fn(nd + p, p, |i, j| {
                if i < nd {
                    3.0 * g()
                } else if i - nd == j {
                    c[j]
                } else {
                    0.0
                }
            });
            let r: Vec<f64> = (0..nd + p).map(|_| g()).collect();
            let D: Vec<f64> = (0..p).map(|_| 0.5 + g().abs()).collect();
            let mut held = vec![false; p];
            held[(seed as usize) % p] = true;
            let cols: Vec<usize> = (0..p).collect();
            for lambda in [0.0, 0.3, 40.0] {
                let fast = lm_step(&A, &r, &D, lambda, &held, Some(&cols));
                let free: Vec<usize> = (0..p).filter(|&j| !held[j]).collect();
                let q = free.len();
                let M = Mat::<f64>::from_fn(nd + p + q, q, |i, a| {
                    if i < nd + p {
                        A[(i, free[a])]
                    } else if i - nd - p == a {
                        lambda.sqrt() * D[free[a]]
                    } else {
                        0.0
                    }
                });
                let rhs = Mat::<f64>::from_fn(nd + p + q, 1, |i, _| if i < nd + p { r[i] } else { 0.0 });
                let z = M.col_piv_qr().solve_lstsq(&rhs);
                for (a, &j) in free.iter().enumerate() {
                    assert!(
                        (fast[j] - z[(a, 0)]).abs() <= 1e-10 * (1.0 + z[(a, 0)].abs()),
                        "seed {seed} λ {lambda} column {j}"
                    );
                }
                assert_eq!(fast[(seed as usize) % p], 0.0, "a held column does not move");
            }
        }
    }
    use super::*;

    /// Rosenbrock as least squares, r = (10 (x₁ − x₀²), 1 − x₀), with a box.
    struct Rosenbrock {
        lo: Vec<f64>,
        hi: Vec<f64>,
    }

    impl Residual for Rosenbrock {
        fn n_params(&self) -> usize {
            2
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (self.lo.clone(), self.hi.clone())
        }
        fn evaluate(&self, x: &[f64], jacobian: bool) -> Result<Option<Evaluation>, Error> {
            let r = vec![10.0 * (x[1] - x[0] * x[0]), 1.0 - x[0]];
            // A = −∂r/∂x.
            let A = jacobian.then(|| {
                let mut A = Mat::<f64>::zeros(2, 2);
                A[(0, 0)] = 20.0 * x[0];
                A[(0, 1)] = -10.0;
                A[(1, 0)] = 1.0;
                A
            });
            Ok(Some((r, A)))
        }
    }

    fn run(lo: [f64; 2], hi: [f64; 2], x0: [f64; 2]) -> Outcome {
        let p = Rosenbrock {
            lo: lo.to_vec(),
            hi: hi.to_vec(),
        };
        minimize(&p, &x0, &DriverOptions::default(), 0, &|x| x.to_vec()).unwrap()
    }

    #[test]
    fn unconstrained_minimum_from_the_classic_start() {
        // Closed form: the minimum is (1, 1) with χ² = 0; plain Gauss-Newton from (−1.2, 1)
        // needs damping to get there. The certificate stops where the Gauss-Newton step
        // predicts at most 1e-10 more (with χ² below 1, an absolute 1e-10): along the valley's
        // smallest curvature (about 0.4) that is within 2e-5 of the minimum.
        let o = run([-10.0, -10.0], [10.0, 10.0], [-1.2, 1.0]);
        assert_eq!(o.reason, StopReason::FirstOrder, "{o:?}");
        assert!(o.objective < 1e-10, "{}", o.objective);
        assert!((o.x[0] - 1.0).abs() < 2e-5 && (o.x[1] - 1.0).abs() < 2e-5, "{:?}", o.x);
        assert!(o.held.iter().all(|h| !h));
    }

    #[test]
    fn a_bound_is_held_with_the_constrained_minimum() {
        // x₀ ≤ 0.5: the constrained minimum is x₀ = 0.5, x₁ = x₀² = 0.25 (χ² = 0.25), with
        // x₀ held at its upper bound by a gradient pointing out of the box.
        let o = run([-10.0, -10.0], [0.5, 10.0], [-1.2, 1.0]);
        assert_eq!(o.reason, StopReason::FirstOrder, "{o:?}");
        assert!((o.x[0] - 0.5).abs() < 1e-12, "{:?}", o.x);
        assert!((o.x[1] - 0.25).abs() < 1e-8, "{:?}", o.x);
        assert!((o.objective - 0.25).abs() < 1e-10);
        assert_eq!(o.held, vec![true, false]);
    }

    #[test]
    fn an_exhausted_budget_is_not_convergence() {
        let p = Rosenbrock {
            lo: vec![-10.0; 2],
            hi: vec![10.0; 2],
        };
        let opts = DriverOptions {
            max_iterations: 2,
            ..Default::default()
        };
        let o = minimize(&p, &[-1.2, 1.0], &opts, 0, &|x| x.to_vec()).unwrap();
        assert_eq!(o.reason, StopReason::MaxIterations);
        assert!(!o.reason.converged());
    }

    #[test]
    fn options_are_validated() {
        let bad = DriverOptions {
            gradient_tol: f64::NAN,
            ..Default::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(super::super::IdentifyError::InvalidOption {
                option: "gradient_tol",
                ..
            })
        ));
        assert!(Prior::new(1.0).validate().is_err());
        assert!(Prior::new(2.0).validate().is_ok());
        let own = |f: f64| Prior {
            factor: 2.0,
            factors: vec![("J1.kx12".into(), f)],
        };
        assert!(own(3.0).validate().is_ok());
        assert!(own(0.5).validate().is_err() && own(f64::NAN).validate().is_err());
        let twice = Prior {
            factor: 2.0,
            factors: vec![("J1".into(), 3.0), ("J1.kx12".into(), 3.0), ("J1".into(), 4.0)],
        };
        assert!(matches!(
            twice.validate(),
            Err(super::super::IdentifyError::InvalidOption {
                option: "prior factors",
                ..
            })
        ));
    }

    /// A spring's own factor wins over its joint's, which wins over the default.
    #[test]
    fn a_springs_factor_is_its_own_then_its_joints_then_the_default() {
        let p = Prior {
            factor: 2.0,
            factors: vec![("J1".into(), 1.5), ("J1.kx12".into(), 4.0)],
        };
        assert_eq!(p.factor_of("J1", "J1.kx12"), 4.0);
        assert_eq!(p.factor_of("J1", "J1.ky12"), 1.5);
        assert_eq!(p.factor_of("J2", "J2.kx12"), 2.0);
    }
}
