//! Gauss-Newton for full joints in their compliance C_f = K_f⁻¹ (docs/joint-models.md,
//! "The full joint"). A full joint's region carries each branch's wrench into the clamped
//! branch, so for a tree-like structure the readings are linear in C_f (a far node moves by
//! C_f times the wrench it carries, transported) and strongly nonlinear in K_f: on the shell
//! T-joint with 5 % noise a Gauss-Newton step in K_f's entries (Eq. 11) raises χ² from
//! 3.2e6 to 3.0e6 only, and the fixed point (Eqs. 6-8) diverges, where a step in C_f's
//! entries lands at the minimum.
//!
//! The steps are Gauss-Newton steps (Eq. 11) with the Jacobian chained through
//! dK_f = −K_f dC_f K_f (∂k_(a,b)/∂c_(i,j) = −(K_ai K_jb + K_aj K_ib), once for i = j), the
//! unknowns being C_f's entries. With noise the unconstrained least-squares compliance need
//! not be positive definite (on the shell T-joint its smallest eigenvalue is about −1e-2 of
//! the largest: a direction of the region far stiffer than the readings can resolve), so C_f
//! is kept above a floor F = C₀/[`STIFFER_LIMIT`] (C₀ the start's compliance) by a
//! logarithmic barrier: each step minimizes χ² + μ B, B = tr(X₀⁻¹ X) − ln det X with
//! X = C_f − F and X₀ its start, to second order, which is the least-squares problem
//!
//!   [L⁻¹J; √(μ/2) M] δ ≈ [r; √(μ/2) vec(I − X^½ X₀⁻¹ X^½)],   M δ = vec(X^-½ δC X^-½),
//!
//! solved by QR like every other step (no normal equations); the step is halved until C_f
//! stays above F and the barrier objective falls strictly. μ starts at 1e-3 χ²/m and falls
//! tenfold each time a step predicts less than [`CENTRED`] μ, until the estimated distance to
//! the constrained minimum (`Layout::gap`, m = 6(n−1)) is 1e-12 of max(χ², dof). Where it
//! ends inside the set (every direction of C_f − F above 10 F), plain Gauss-Newton steps then
//! polish it to the unconstrained minimum; where the bound is active, the note says so.
//!
//! Parameters of joints that are not full keep their own entries (no barrier). The estimate
//! is reported in K_f's entries (the model's parameters); its covariance (Eq. 10) and the
//! identifiability check are taken in the compliance entries (`information`), where the
//! information matrix is as well conditioned as the design (in K_f's entries it was
//! numerically singular at every noisy shell estimate), and carried to K_f's entries by ∂k/∂c;
//! the compliance entries' own estimate and covariance are reported too
//! (`Estimate::information_coordinates`): they are the honest ones. Inverses of C_f and K_f
//! go through the eigendecomposition, which refuses eigenvalue spreads above 1e14.
#![allow(non_snake_case)]

use super::covariance::{self, IterRecord};
use super::gauss_newton::objective;
use super::{Estimate, IdentifyError, Options, Problem};
use crate::frame::model::JointModelKind;
use crate::joint::{coupled, full, upper_pairs};
use crate::Error;
use faer::linalg::solvers::{Solve, SolveLstsq};
use faer::{Mat, Side};

/// How much stiffer than the start any direction of a full joint may become
/// (C_f ≥ C₀ / this, in the sense of quadratic forms).
pub const STIFFER_LIMIT: f64 = 1e8;

/// Steps at one barrier weight after which a level that does not centre (its predictions
/// round-off) ends the fit, when the gap estimate and the prediction are within
/// [`GAP_ON_STALL`].
pub const LEVEL_STEPS: usize = 20;

/// The iteration limit the bindings and the command line use for a model with a full joint
/// (`max_iterations=None`): the barrier takes 22 (noise-free) to 36 (noisy) steps on the
/// shell joints (docs/joint-models.md); the Rust `Options` default stays 100.
pub const MAX_ITERATIONS: usize = 300;

/// The polishing Gauss-Newton steps (inside the set, μ = 0) end, converged, when a step
/// predicts at most this fraction of max(χ², dof).
pub const POLISHED: f64 = 1e-12;

/// A barrier level ends (μ falls tenfold) when the step predicts a decrease of χ² + μ B of at
/// most this times μ: a squared Newton decrement of the normalized problem χ²/μ + B of 1/4,
/// close enough to the central path for the long-step barrier method (the suboptimality stays
/// of order m μ); a tighter centring only costs iterations.
pub const CENTRED: f64 = 0.25;

/// A barrier iteration that can no longer lower its objective counts as converged when both
/// the gap estimate (`Layout::gap`: how far χ² is above its minimum over the admissible set)
/// and the decrease its step predicts are at most this fraction of max(χ², dof).
pub const GAP_ON_STALL: f64 = 1e-5;

/// One full joint in the flat parameter vector.
struct FullBlock {
    /// Its joint's index in the structure.
    joint: usize,
    n: usize,
    /// Flat positions of its parameters (upper triangle of K_f, row-major).
    pos: Vec<usize>,
    /// F = ε C₀, the lower bound of its compliance.
    floor: Mat<f64>,
    /// (C₀ − F)⁻¹, the reference of the barrier's linear term.
    x0_inv: Mat<f64>,
}

/// The symmetric inverse of a symmetric positive definite matrix by its eigendecomposition
/// (K_f and C_f are model parameters in their own right here, not steps in a solve); None
/// when it is not positive definite (smallest eigenvalue at most 1e-14 of the largest).
pub(crate) fn spd_inverse(A: &Mat<f64>) -> Option<Mat<f64>> {
    let evd = A.self_adjoint_eigen(Side::Lower).ok()?;
    let (Q, s) = (evd.U(), evd.S().column_vector());
    let m = A.nrows();
    let big = (0..m).map(|i| s[i]).fold(0.0f64, f64::max);
    if !(0..m).all(|i| s[i] > 1e-14 * big && s[i].is_finite()) {
        return None;
    }
    Some(Mat::<f64>::from_fn(m, m, |a, b| {
        (0..m).map(|i| Q[(a, i)] * Q[(b, i)] / s[i]).sum()
    }))
}

/// ∂k/∂c: q = (a, b), p = (i, j) upper-triangle pairs, from dK = −K dC K.
fn dk_dc(K: &Mat<f64>) -> Mat<f64> {
    let pr = upper_pairs(K.nrows());
    Mat::<f64>::from_fn(pr.len(), pr.len(), |q, p| {
        let ((a, b), (i, j)) = (pr[q], pr[p]);
        if i == j {
            -K[(a, i)] * K[(i, b)]
        } else {
            -(K[(a, i)] * K[(j, b)] + K[(a, j)] * K[(i, b)])
        }
    })
}

/// A full joint's parameters of the flat vector `v`, as a vector.
fn gather(pos: &[usize], v: &[f64]) -> Vec<f64> {
    pos.iter().map(|&p| v[p]).collect()
}

/// The symmetric square root of an SPD matrix, None when it is not SPD.
fn spd_sqrt(A: &Mat<f64>) -> Option<Mat<f64>> {
    let evd = A.self_adjoint_eigen(Side::Lower).ok()?;
    let (Q, s) = (evd.U(), evd.S().column_vector());
    let m = A.nrows();
    if !(0..m).all(|i| s[i] > 0.0 && s[i].is_finite()) {
        return None;
    }
    Some(Mat::<f64>::from_fn(m, m, |a, b| {
        (0..m).map(|i| Q[(a, i)] * Q[(b, i)] * s[i].sqrt()).sum()
    }))
}

struct Layout {
    blocks: Vec<FullBlock>,
}

/// A start K_f that passes the joint's positive-definiteness check but whose eigenvalues
/// span more than 1e14, so that its compliance cannot be formed to working accuracy.
fn ill_conditioned_start(problem: &Problem<'_>, ji: usize) -> Error {
    IdentifyError::FullJointStart {
        joints: problem.s.joints[ji].id.clone(),
        reason: "its stiffness matrix is too ill-conditioned to invert (eigenvalues spanning more than 1e14); start \
                 from the joint's region (Model.with_full_joints) or a better scaled matrix",
    }
    .into()
}

/// The ids of the full joints being identified, for errors that concern them all.
fn full_ids(problem: &Problem<'_>, layout: &Layout) -> String {
    layout
        .blocks
        .iter()
        .map(|b| problem.s.joints[b.joint].id.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

impl Layout {
    /// The full joints of `problem`, their floors from the start `k`.
    fn of(problem: &Problem<'_>, k: &[f64]) -> Result<Layout, Error> {
        let mut blocks: Vec<(usize, FullBlock)> = vec![];
        for (flat, &(ji, _)) in problem.layout.iter().enumerate() {
            let j = &problem.s.joints[ji];
            if j.model.kind != JointModelKind::Full {
                continue;
            }
            match blocks.iter_mut().find(|(x, _)| *x == ji) {
                Some((_, b)) => b.pos.push(flat),
                None => blocks.push((
                    ji,
                    FullBlock {
                        joint: ji,
                        n: j.model.n_branches,
                        pos: vec![flat],
                        floor: Mat::zeros(0, 0),
                        x0_inv: Mat::zeros(0, 0),
                    },
                )),
            }
        }
        for (ji, b) in &mut blocks {
            let C0 = spd_inverse(&full::matrix(b.n, &gather(&b.pos, k)))
                .ok_or_else(|| ill_conditioned_start(problem, *ji))?;
            b.floor = &C0 * (1.0 / STIFFER_LIMIT);
            b.x0_inv = spd_inverse(&(&C0 - &b.floor)).ok_or_else(|| ill_conditioned_start(problem, *ji))?;
        }
        Ok(Layout {
            blocks: blocks.into_iter().map(|(_, b)| b).collect(),
        })
    }

    /// C_f − F of a block at θ, None unless positive definite.
    fn slack(b: &FullBlock, theta: &[f64]) -> Option<Mat<f64>> {
        let X = &full::matrix(b.n, &gather(&b.pos, theta)) - &b.floor;
        crate::linalg::dense_llt(X.as_ref()).ok().map(|_| X)
    }

    /// θ -> k (K_f = C_f⁻¹ for full joints, the same entries otherwise); None when a C_f is
    /// not above its floor.
    fn to_k(&self, theta: &[f64]) -> Option<Vec<f64>> {
        let mut k = theta.to_vec();
        for b in &self.blocks {
            Self::slack(b, theta)?;
            let K = spd_inverse(&full::matrix(b.n, &gather(&b.pos, theta)))?;
            for (&p, v) in b.pos.iter().zip(coupled::parameters(K.as_ref())) {
                k[p] = v;
            }
        }
        Some(k)
    }

    /// k -> θ: C_f = K_f⁻¹ for every full joint.
    fn to_theta(&self, k: &[f64]) -> Option<Vec<f64>> {
        let mut theta = k.to_vec();
        for b in &self.blocks {
            let C = spd_inverse(&full::matrix(b.n, &gather(&b.pos, k)))?;
            for (&p, v) in b.pos.iter().zip(coupled::parameters(C.as_ref())) {
                theta[p] = v;
            }
        }
        Some(theta)
    }

    /// B = Σ [tr(X₀⁻¹ X) − ln det X] over the blocks, X = C_f − F, X₀ = C₀ − F; None
    /// outside the set. The linear term keeps B bounded below where χ² is flat in a growing
    /// compliance (a structure with loops carries its loads round a joint that gives way),
    /// which −ln det X alone would reward without limit; B is smallest at the start.
    fn barrier(&self, theta: &[f64]) -> Option<f64> {
        let mut v = 0.0;
        for b in &self.blocks {
            let X = Self::slack(b, theta)?;
            let llt = crate::linalg::dense_llt(X.as_ref()).ok()?;
            let L = llt.L();
            let m = X.nrows();
            v -= 2.0 * (0..m).map(|i| L[(i, i)].ln()).sum::<f64>();
            v += (0..m)
                .flat_map(|i| (0..m).map(move |j| (i, j)))
                .map(|(i, j)| b.x0_inv[(i, j)] * X[(j, i)])
                .sum::<f64>();
        }
        Some(v)
    }

    /// The barrier's estimate of how far χ² is above its minimum over the admissible set:
    /// μ Σ (m + tr(X₀⁻¹ X)). At the barrier minimizer, for χ² convex in C_f (readings linear in
    /// it: a tree-like region), χ² − χ²* ≤ μ (m + tr(X₀⁻¹ X*)); the current X stands in for the
    /// unknown X*, so this is an estimate, not a bound, and with loops not even that.
    fn gap(&self, theta: &[f64], mu: f64) -> f64 {
        let mut g = 0.0;
        for b in &self.blocks {
            let Some(X) = Self::slack(b, theta) else {
                return f64::INFINITY;
            };
            let m = X.nrows();
            let tr: f64 = (0..m)
                .flat_map(|i| (0..m).map(move |j| (i, j)))
                .map(|(i, j)| b.x0_inv[(i, j)] * X[(j, i)])
                .sum();
            g += m as f64 + tr;
        }
        mu * g
    }

    /// The barrier's rows of the step's least-squares problem: M (Σ m² x p) with
    /// M δ = vec(Y^½ δC Y^½) per block, Y = X⁻¹, and the target vec(I − X^½ X₀⁻¹ X^½)
    /// (B ≈ B₀ + ½‖M δ − target‖² − const to second order).
    fn barrier_rows(&self, theta: &[f64], p: usize) -> Option<(Mat<f64>, Vec<f64>)> {
        let rows: usize = self.blocks.iter().map(|b| full::size(b.n).pow(2)).sum();
        let mut M = Mat::<f64>::zeros(rows, p);
        let mut target = vec![0.0; rows];
        let mut at = 0;
        for b in &self.blocks {
            let m = full::size(b.n);
            let X = Self::slack(b, theta)?;
            let Xh = spd_sqrt(&X)?;
            let Yh = spd_inverse(&Xh)?;
            let G = &Xh * &b.x0_inv * &Xh;
            for (c, (i, j)) in upper_pairs(m).into_iter().enumerate() {
                for a in 0..m {
                    for bb in 0..m {
                        let mut v = Yh[(a, i)] * Yh[(j, bb)];
                        if i != j {
                            v += Yh[(a, j)] * Yh[(i, bb)];
                        }
                        M[(at + a * m + bb, b.pos[c])] = v;
                    }
                }
            }
            for a in 0..m {
                for bb in 0..m {
                    target[at + a * m + bb] = if a == bb { 1.0 } else { 0.0 } - G[(a, bb)];
                }
            }
            at += m * m;
        }
        Some((M, target))
    }

    /// The smallest eigenvalue of F^-½ (C_f − F) F^-½ over the blocks (in units of the
    /// floor: 0 = on it).
    fn above_floor(&self, k: &[f64]) -> f64 {
        let mut lo = f64::INFINITY;
        for b in &self.blocks {
            let Kf = full::matrix(b.n, &gather(&b.pos, k));
            let Some(Lf) = crate::linalg::dense_llt(b.floor.as_ref())
                .ok()
                .map(|l| l.L().to_owned())
            else {
                continue;
            };
            // eig(F^-½ C F^-½) = 1 / eig(Lfᵀ K_f Lf) with F = Lf Lfᵀ, C = K_f⁻¹.
            let Mx = Lf.transpose() * &Kf * &Lf;
            if let Ok(e) = Mx.self_adjoint_eigen(Side::Lower) {
                let s = e.S().column_vector();
                let hi = (0..s.nrows()).map(|i| s[i]).fold(0.0f64, f64::max);
                lo = lo.min(1.0 / hi - 1.0);
            }
        }
        lo
    }
}

/// Whether the problem has a full joint to identify (then [`super::identify`] runs [`run`]).
pub fn applies(problem: &Problem<'_>) -> bool {
    problem
        .layout
        .iter()
        .any(|&(ji, _)| problem.s.joints[ji].model.kind == JointModelKind::Full)
}

/// The information matrix's coordinates for a problem with full joints ([`covariance`] uses
/// them for the identifiability check, Eq. 10 and the poorly determined directions): the
/// response h, the whitened, scaled Jacobian J_s = L⁻¹ (∂h/∂θ) D_θ in the compliance entries of
/// the full joints (scaled by √(C_ii C_jj)) and the parameters' own entries elsewhere (scaled by
/// [`Problem::scales`]), T = ∂k/∂θ D_θ (so Cov_k = T (J_sᵀ J_s)⁻¹ Tᵀ), and the coordinates'
/// names (a full joint's `c..` for its `k..`). None without a full joint.
pub(crate) struct Information {
    pub h: Vec<f64>,
    pub Js: Mat<f64>,
    pub T: Mat<f64>,
    pub names: Vec<String>,
    /// θ and its scales D_θ (the diagonal of J_s's column scaling).
    pub theta: Vec<f64>,
    pub scales: Vec<f64>,
}

pub(crate) fn information(problem: &Problem<'_>, k: &[f64]) -> Option<Result<Information, Error>> {
    if !applies(problem) {
        return None;
    }
    Some((|| {
        let layout = Layout::of(problem, k)?;
        let theta = layout.to_theta(k).ok_or_else(|| IdentifyError::FullJointStart {
            joints: full_ids(problem, &layout),
            reason: "the stiffness matrix at the estimate cannot be inverted to its compliance",
        })?;
        let sc = theta_scales(problem, &layout, &theta, k);
        let (h, J) = response_and_jacobian(problem, &layout, k)?;
        let Js = covariance::scale_columns(&problem.whiten(J), &sc);
        let p = k.len();
        let ks = problem.scales(k);
        let mut T = Mat::<f64>::from_fn(p, p, |i, j| if i == j { ks[i] } else { 0.0 });
        let mut names = problem.names.clone();
        for b in &layout.blocks {
            let D = dk_dc(&full::matrix(b.n, &gather(&b.pos, k)));
            for (q, &pq) in b.pos.iter().enumerate() {
                for (c, &pc) in b.pos.iter().enumerate() {
                    T[(pq, pc)] = D[(q, c)] * sc[pc];
                }
                if let Some((joint, entry)) = names[pq].rsplit_once(".k") {
                    names[pq] = format!("{joint}.c{entry}");
                }
            }
        }
        Ok(Information {
            h,
            Js,
            T,
            names,
            theta,
            scales: sc,
        })
    })())
}

/// h(k) and ∂h/∂θ, unwhitened (θ: C_f's entries for full joints, k elsewhere, whose columns
/// are Eq. 11's). For a full joint dU/dc_(i,j) = K⁻¹ Aᵀ K_f (E_ij + E_ji) K_f A U
/// (dK_f = −K_f dC_f K_f, A = T R), formed from the joint's wrenches Φ = K_f A U and
/// P = Aᵀ K_f: chaining Eq. 11's ∂h/∂k through ∂k/∂c instead multiplies columns of order 1/k²
/// by entries of order k² and loses the stiff directions to cancellation (on the shell knee
/// the Gauss-Newton step from the estimate then ended 5 % of χ² above it, at a positive
/// definite point, where the unconstrained minimum is not positive definite).
fn response_and_jacobian(problem: &Problem<'_>, layout: &Layout, k: &[f64]) -> Result<(Vec<f64>, Mat<f64>), Error> {
    let joints: Vec<CompliantJoint<'_>> = layout
        .blocks
        .iter()
        .map(|b| CompliantJoint {
            joint: b.joint,
            A: problem.s.joints[b.joint]
                .model
                .relative_map
                .as_ref()
                .expect("a full joint carries its T R"),
            Kb: full::matrix(b.n, &gather(&b.pos, k)),
            pos: &b.pos,
        })
        .collect();
    response_and_compliance_jacobian(problem, k, &joints)
}

/// A joint whose Jacobian columns are taken in its compliance's entries
/// ([`response_and_compliance_jacobian`]): its index, A with K_U = Aᵀ K_b A on its DOFs, K_b
/// at the point, and the positions of its entries in the parameter vector.
pub(crate) struct CompliantJoint<'a> {
    pub joint: usize,
    pub A: &'a Mat<f64>,
    pub Kb: Mat<f64>,
    pub pos: &'a [usize],
}

/// h(k) and ∂h/∂θ (unwhitened): Eq. 11's columns ∂h/∂k, except for the entries of `joints`,
/// whose columns are ∂h/∂c of their compliance ([`set_dh_dc`]). The full joint's estimator and
/// the rigid-zone fit's coupled joints share it.
pub(crate) fn response_and_compliance_jacobian(
    problem: &Problem<'_>,
    k: &[f64],
    joints: &[CompliantJoint<'_>],
) -> Result<(Vec<f64>, Mat<f64>), Error> {
    let (llt, U) = problem.factor_and_solve(k)?;
    let h = problem.gather(&U);
    let p = k.len();
    let mut J = Mat::<f64>::zeros(problem.n_readings(), p);
    let mut in_block = vec![false; p];
    for &q in joints.iter().flat_map(|b| b.pos) {
        in_block[q] = true;
    }
    for q in (0..p).filter(|&q| !in_block[q]) {
        problem.set_dh_dk(&mut J, q, &llt, &U);
    }
    for b in joints {
        set_dh_dc(problem, &llt, &U, b.joint, b.A, &b.Kb, b.pos, &mut J);
    }
    Ok((h, J))
}

/// ∂h/∂c of the entries of one joint's compliance C_b = K_b⁻¹, where the joint's stiffness on
/// its DOFs is K_U = Aᵀ K_b A (a full joint: A = T R; a coupled one: A = T): dK_b = −K_b dC_b K_b
/// gives dU/dc_(i,j) = K⁻¹ Aᵀ K_b (E_ij + E_ji) K_b A U, formed from the joint's wrenches
/// Φ = K_b A U and P = Aᵀ K_b, one solve per entry; written (unwhitened) into J's columns `pos`
/// (the upper triangle of C_b, row-major). Formed directly, not as ∂h/∂k ∂k/∂c: see
/// [`response_and_jacobian`] for the cancellation that avoids.
#[allow(clippy::too_many_arguments)]
fn set_dh_dc(
    problem: &Problem<'_>,
    llt: &faer::linalg::solvers::Llt<f64>,
    U: &Mat<f64>,
    joint: usize,
    A: &Mat<f64>,
    Kb: &Mat<f64>,
    pos: &[usize],
    J: &mut Mat<f64>,
) {
    let nc = U.ncols();
    let dofs = &problem.c.joints[joint].dofs;
    let UJ = Mat::<f64>::from_fn(dofs.len(), nc, |a, c| dofs[a].map_or(0.0, |r| U[(r, c)]));
    let Phi = Kb * (A * &UJ);
    let P = A.transpose() * Kb;
    for (&q, (i, j)) in pos.iter().zip(upper_pairs(Kb.nrows())) {
        let mut rhs = Mat::<f64>::zeros(U.nrows(), nc);
        for (a, ra) in dofs.iter().enumerate() {
            let Some(ra) = *ra else { continue };
            for c in 0..nc {
                let mut v = P[(a, i)] * Phi[(j, c)];
                if i != j {
                    v += P[(a, j)] * Phi[(i, c)];
                }
                rhs[(ra, c)] += v;
            }
        }
        let dU = llt.solve(rhs.as_ref());
        for (r, v) in problem.gather(&dU).into_iter().enumerate() {
            J[(r, q)] = v;
        }
    }
}

/// χ² and k at θ, None where C_f leaves the admissible set or K is singular.
fn chi2_at(problem: &Problem<'_>, layout: &Layout, theta: &[f64]) -> Option<(f64, Vec<f64>)> {
    let k = layout.to_k(theta).filter(|k| problem.admissible(k))?;
    let f = objective(problem, &k).ok().filter(|f| f.is_finite())?;
    Some((f, k))
}

/// Column scales of the step's least-squares problem: √(C_ii C_jj) for a full joint's
/// compliance entries, [`Problem::scales`] elsewhere.
fn theta_scales(problem: &Problem<'_>, layout: &Layout, theta: &[f64], k: &[f64]) -> Vec<f64> {
    let mut sc = problem.scales(k);
    for b in &layout.blocks {
        for (&p, v) in b.pos.iter().zip(full::entry_scales(b.n, &gather(&b.pos, theta))) {
            sc[p] = v.max(1e-300);
        }
    }
    sc
}

/// An accepted barrier step: the new θ and k, and χ² there.
struct Accepted {
    theta: Vec<f64>,
    k: Vec<f64>,
    chi2: f64,
}

/// One step of the barrier problem at weight μ (μ = 0: plain Gauss-Newton): the
/// least-squares step of the module doc, halved until C_f stays above its floor and
/// χ² + μ B falls strictly (None when no halving does), and the decrease its quadratic model
/// predicted.
fn barrier_step(
    problem: &Problem<'_>,
    layout: &Layout,
    theta: &[f64],
    k: &[f64],
    f: f64,
    mu: f64,
) -> Result<(Option<Accepted>, f64), Error> {
    let p = theta.len();
    let (h, J) = response_and_jacobian(problem, layout, k)?;
    let Jw = problem.whiten(J);
    let r = problem.whitened_residual(&h);
    let n = Jw.nrows();
    let (M, target) = if mu > 0.0 {
        match layout.barrier_rows(theta, p) {
            Some(rows) => rows,
            // The current point is inside by construction; round-off at the floor is a stall
            // (an infinite prediction: never counted as converged).
            None => return Ok((None, f64::INFINITY)),
        }
    } else {
        (Mat::zeros(0, p), vec![])
    };
    let w = (0.5 * mu).sqrt();
    let sc = theta_scales(problem, layout, theta, k);
    let A = Mat::<f64>::from_fn(n + M.nrows(), p, |i, j| {
        sc[j] * if i < n { Jw[(i, j)] } else { w * M[(i - n, j)] }
    });
    let rhs = Mat::<f64>::from_fn(
        n + M.nrows(),
        1,
        |i, _| if i < n { r[(i, 0)] } else { w * target[i - n] },
    );
    let z = A.col_piv_qr().solve_lstsq(&rhs);
    let resid = &rhs - &A * &z;
    let predicted = rhs.squared_norm_l2() - resid.squared_norm_l2();
    let d: Vec<f64> = (0..p).map(|j| z[(j, 0)] * sc[j]).collect();
    let phi = |f: f64, th: &[f64]| -> Option<f64> {
        if mu > 0.0 {
            layout.barrier(th).map(|b| f + mu * b)
        } else {
            Some(f)
        }
    };
    let Some(phi0) = phi(f, theta) else {
        // The current point is inside by construction; round-off at the floor is a stall.
        return Ok((None, predicted));
    };
    let mut t = 1.0;
    for _ in 0..40 {
        let cand: Vec<f64> = theta.iter().zip(&d).map(|(a, b)| a + t * b).collect();
        if let Some((fc, kc)) = chi2_at(problem, layout, &cand) {
            // A strict decrease only: a step that changes nothing is a stall, not progress.
            if phi(fc, &cand).is_some_and(|v| v < phi0) {
                let step = Accepted {
                    theta: cand,
                    k: kc,
                    chi2: fc,
                };
                return Ok((Some(step), predicted));
            }
        }
        t *= 0.5;
    }
    Ok((None, predicted))
}

/// Whether the bound C_f ≥ F is active at the estimate: the unconstrained Gauss-Newton step
/// (μ = 0, no halving) from it leaves the admissible set.
fn bound_active(problem: &Problem<'_>, layout: &Layout, theta: &[f64], k: &[f64]) -> Result<bool, Error> {
    let (h, J) = response_and_jacobian(problem, layout, k)?;
    let Jw = problem.whiten(J);
    let r = problem.whitened_residual(&h);
    let sc = theta_scales(problem, layout, theta, k);
    let z = covariance::scale_columns(&Jw, &sc).col_piv_qr().solve_lstsq(&r);
    let target: Vec<f64> = (0..theta.len()).map(|j| theta[j] + z[(j, 0)] * sc[j]).collect();
    Ok(layout.blocks.iter().any(|b| Layout::slack(b, &target).is_none()))
}

/// When no step lowers the objective strictly (at its minimum to round-off, or a stall):
/// whether that counts as converged, and the note that says which. Polishing: converged when
/// the step predicts at most [`POLISHED`] of `scale` = max(χ², dof); in the barrier, when the
/// gap estimate and the prediction are both within [`GAP_ON_STALL`] of it.
fn stalled(it: usize, polishing: bool, predicted: f64, gap: f64, mu: f64, scale: f64) -> (bool, Option<String>) {
    if polishing {
        let done = predicted <= POLISHED * scale;
        let note = (!done).then(|| {
            format!(
                "iteration {it}: no Gauss-Newton step in the full joint's compliance lowers chi-square, though one \
                 predicts {predicted:.2e}; stopped without convergence"
            )
        });
        return (done, note);
    }
    let done = gap <= GAP_ON_STALL * scale && predicted <= GAP_ON_STALL * scale;
    let note = if done {
        format!(
            "iteration {it}: the full joint's barrier steps stopped at mu = {mu:.2e} (round-off); chi-square is \
             within about {gap:.2e} of its minimum over the admissible set"
        )
    } else {
        format!(
            "iteration {it}: no step of the full joint's barrier problem (mu = {mu:.2e}) lowers it, one predicting \
             {predicted:.2e}; stopped without convergence (chi-square may be about {gap:.2e} above its minimum over \
             the admissible set)"
        )
    };
    (done, Some(note))
}

/// The estimator for a problem with full joints, from `k` (checked admissible and
/// identifiable by the caller): the barrier iteration of the module doc, then Eq. 10 at the
/// estimate. `converged` means the gap estimate (`Layout::gap`) reached 1e-12 max(χ², dof)
/// with each level centred (a step predicting at most [`CENTRED`] μ), then, inside the set, a
/// polishing step predicting at most [`POLISHED`] of it; or a stall with both the gap estimate
/// and the prediction within [`GAP_ON_STALL`].
pub fn run(problem: &Problem<'_>, k: Vec<f64>, opts: &Options, mut notes: Vec<String>) -> Result<Estimate, Error> {
    if !opts.damped {
        notes.push(
            "damped=false does not apply to a full joint: its Gauss-Newton steps are halved to keep its \
             compliance above its floor"
                .into(),
        );
    }
    if opts.schedule != super::Schedule::Newton {
        notes
            .push("full joints: the fixed point (Eqs. 6-8) is not used; Gauss-Newton in the compliance instead".into());
    }
    let layout = Layout::of(problem, &k)?;
    let bad_start = || IdentifyError::FullJointStart {
        joints: full_ids(problem, &layout),
        reason: "its compliance cannot be formed, or the model has no finite chi-square there",
    };
    let mut theta = layout.to_theta(&k).ok_or_else(bad_start)?;
    let (mut f, mut k) = chi2_at(problem, &layout, &theta).ok_or_else(bad_start)?;
    let m_total: usize = layout.blocks.iter().map(|b| full::size(b.n)).sum();
    let dof = problem.n_readings().saturating_sub(k.len()).max(1) as f64;
    let mut mu = 1e-3 * f / m_total as f64;
    let mut polishing = false;
    let mut level_steps = 0;
    let mut history: Vec<IterRecord> = vec![];
    let mut converged = false;
    let mut it = 0;
    while it < opts.max_iterations {
        it += 1;
        let (accepted, predicted) = barrier_step(problem, &layout, &theta, &k, f, mu)?;
        let gap = layout.gap(&theta, mu);
        let scale = f.max(dof);
        let Some(Accepted {
            theta: cand,
            k: kc,
            chi2: fc,
        }) = accepted
        else {
            let (done, note) = stalled(it, polishing, predicted, gap, mu, scale);
            converged = done;
            notes.extend(note);
            break;
        };
        let step = (0..cand.len())
            .map(|i| (cand[i] - theta[i]).abs() / theta[i].abs().max(1e-300))
            .fold(0.0, f64::max);
        history.push(IterRecord {
            iteration: it,
            method: if polishing {
                "newton (compliance)"
            } else {
                "newton (compliance, barrier)"
            },
            objective: fc,
            max_relative_step: step,
            damping: mu,
            values: kc.clone(),
        });
        (theta, k, f) = (cand, kc, fc);
        if polishing {
            if predicted <= POLISHED * scale || step < opts.step_tol {
                converged = true;
                break;
            }
            continue;
        }
        level_steps += 1;
        if predicted > CENTRED * mu
            && level_steps >= LEVEL_STEPS
            && gap <= GAP_ON_STALL * scale
            && predicted <= GAP_ON_STALL * scale
        {
            // The level does not centre in LEVEL_STEPS steps (its predictions are round-off) and
            // the gap bound is already small: as a stall at that gap.
            converged = true;
            notes.push(format!(
                "iteration {it}: the full joint's barrier steps stopped centring at mu = {mu:.2e} (round-off); \
                 chi-square is within about {gap:.2e} of its minimum over the admissible set"
            ));
            break;
        }
        if predicted <= CENTRED * mu {
            level_steps = 0;
            if gap <= 1e-12 * scale {
                if layout.above_floor(&k) > 10.0 {
                    polishing = true;
                    mu = 0.0;
                } else {
                    converged = true;
                    break;
                }
            } else {
                mu *= 0.1;
            }
        }
    }
    let active = bound_active(problem, &layout, &theta, &k)?;
    if active {
        notes.push(format!(
            "a full joint's compliance ends against its bound (the unconstrained Gauss-Newton step from the estimate \
             would take C_f below C_start/{STIFFER_LIMIT:.0e}, i.e. not positive definite): the readings cannot tell a \
             direction of the joint region from rigid; its stiffness entries, which that direction spans, are listed \
             at their bound (no interior-point std), and the compliance entries carry the uncertainty"
        ));
    }
    let mut est = covariance::finish(problem, k, history, converged, it, notes)?;
    if active {
        // The stiffness of a nearly rigid direction is unbounded above and every entry of K_f
        // carries it: no interior-point std for any of them (the compliance's are reported).
        est.at_bound
            .extend(layout.blocks.iter().flat_map(|b| b.pos.iter().copied()));
        est.at_bound.sort_unstable();
        est.at_bound.dedup();
    }
    Ok(est)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd(m: usize, seed: u64) -> Mat<f64> {
        crate::linalg::random_spd(m, seed, 0.5)
    }

    /// ∂k/∂c against central differences of k(c) = vech((C)⁻¹), two sizes, three seeds.
    #[test]
    fn dk_dc_matches_central_differences() {
        for (m, seed) in [(6, 1u64), (6, 2), (12, 3)] {
            let C = spd(m, seed);
            let c = coupled::parameters(C.as_ref());
            let K = spd_inverse(&C).unwrap();
            let D = dk_dc(&K);
            let kof = |c: &[f64]| {
                coupled::parameters(spd_inverse(&crate::joint::symmetric_from_upper(m, c)).unwrap().as_ref())
            };
            let h = 1e-6;
            let mut worst = 0.0f64;
            for p in 0..c.len() {
                let (mut a, mut b) = (c.clone(), c.clone());
                a[p] += h;
                b[p] -= h;
                let (ka, kb) = (kof(&a), kof(&b));
                for q in 0..c.len() {
                    let fd = (ka[q] - kb[q]) / (2.0 * h);
                    worst = worst.max((fd - D[(q, p)]).abs() / (1.0 + D[(q, p)].abs()));
                }
            }
            assert!(worst < 1e-6, "m = {m}: {worst}");
        }
    }

    /// The barrier rows: B(θ + δ) − B(θ) = ½‖Mδ − t‖² − ½‖t‖² + O(δ³), checked at two step
    /// sizes (the error must fall as the cube of the step), and B is smallest at the start.
    #[test]
    fn barrier_rows_are_its_second_order_model() {
        let m = 6;
        let C0 = spd(m, 5);
        let floor = &C0 * (1.0 / STIFFER_LIMIT);
        let x0_inv = spd_inverse(&(&C0 - &floor)).unwrap();
        let p = m * (m + 1) / 2;
        let layout = Layout {
            blocks: vec![FullBlock {
                joint: 0,
                n: 2,
                pos: (0..p).collect(),
                floor,
                x0_inv,
            }],
        };
        let C = &C0 + spd(m, 6) * 0.3;
        let theta = coupled::parameters(C.as_ref());
        let dir = coupled::parameters(spd(m, 7).as_ref());
        let (M, t) = layout.barrier_rows(&theta, p).unwrap();
        let err = |s: f64| {
            let d: Vec<f64> = dir.iter().map(|v| v * s).collect();
            let moved: Vec<f64> = theta.iter().zip(&d).map(|(a, b)| a + b).collect();
            let actual = layout.barrier(&moved).unwrap() - layout.barrier(&theta).unwrap();
            let Md = &M * Mat::<f64>::from_fn(p, 1, |i, _| d[i]);
            let model = 0.5
                * (0..t.len())
                    .map(|i| (Md[(i, 0)] - t[i]).powi(2) - t[i] * t[i])
                    .sum::<f64>();
            (actual - model).abs()
        };
        let (e1, e2) = (err(1e-2), err(5e-3));
        assert!(
            e2 < 0.2 * e1 && e2 > 0.0,
            "errors {e1:.3e} {e2:.3e} do not fall as the cube"
        );
        let start = coupled::parameters(C0.as_ref());
        assert!(layout.barrier(&start).unwrap() < layout.barrier(&theta).unwrap());
    }
}
