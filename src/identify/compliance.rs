//! The full joint's estimator in the joint's compliance C_f = K_f⁻¹ (docs/joint-models.md,
//! "The full joint"), on the estimator's one driver ([`super::fit::minimize`]). A full joint's
//! region carries each branch's wrench into the clamped branch, so for a tree-like structure
//! the readings are linear in C_f (a far node moves by C_f times the wrench it carries,
//! transported) and strongly nonlinear in K_f: on the shell T-joint with 5 % noise a
//! Gauss-Newton step in K_f's entries (Eq. 11) raises χ² from 3.2e6 to 3.0e6 only, and the fixed
//! point (Eqs. 6-8) diverges, where a step in C_f lands at the minimum.
//!
//! The coordinates (`FullResidual`): each full joint's compliance in its Cholesky factor in
//! the eigenvectors of a reference point (`identify/factor.rs`), taken
//! again after every accepted step ([`fit::Residual::recentre`]); the factor's diagonal in
//! units of the compliance along each direction, boxed a factor [`STIFFER_LIMIT`] either side
//! of the start's; the other joints' parameters as the plain estimator has them (ln k, boxed).
//! At the reference the factor is an invertible linear change of C_f's entries, so each step is
//! a Gauss-Newton step in C_f, and every trial point is positive definite. With noise the
//! unconstrained least-squares compliance need not be positive definite (on the shell T-joint
//! its smallest eigenvalue is about −1e-2 of the largest: a direction of the region far stiffer
//! than the readings can resolve): the fit then ends on the edge of the cone, and the note says
//! so (the unconstrained Gauss-Newton step from the estimate leaves it). `converged` is the
//! driver's certificate, or a stall at the round-off floor [`ROUND_OFF_DECREASE`]. Where the
//! design leaves directions blind (`refuse_undetermined` false), a compliance nearing the edge
//! is moved along them at re-centring, χ² unchanged (`centred_in_blind`).
//!
//! Measured against the barrier method this replaces (docs/joint-models.md, "The full joint"):
//! on the beam tee's 8 noisy seeds the same χ² or up to 8.2e-4 above it (1.1e-6 of χ²), in
//! 29-116 iterations where the barrier took 13-31; on the 16-case shell T-joint 1.3e-4 below it,
//! in 19 times the barrier's time (docs/benchmarks.md).
//!
//! The Jacobian columns are ∂h/∂c, formed directly (`set_dh_dc`), and chained to the factor's
//! coordinates. Parameters of joints that are not full keep their own coordinates. The estimate
//! is reported in K_f's entries (the model's parameters); its covariance (Eq. 10) and the
//! identifiability check are taken in the compliance entries (`information`), where the
//! information matrix is as well conditioned as the design (in K_f's entries it was
//! numerically singular at every noisy shell estimate), and carried to K_f's entries by ∂k/∂c;
//! the compliance entries' own estimate and covariance are reported too
//! (`Estimate::information_coordinates`): they are the honest ones. Inverses of C_f and K_f
//! go through the eigendecomposition, which refuses eigenvalue spreads above 1e14.
#![allow(non_snake_case)]

use super::covariance;
use super::factor::ComplianceFactor;
use super::fit;
use super::{Estimate, IdentifyError, Options, Problem};
use crate::frame::model::JointModelKind;
use crate::joint::{coupled, full, upper_pairs};
use crate::Error;
use faer::linalg::solvers::{Solve, SolveLstsq};
use faer::{Mat, Side};
use std::cell::RefCell;

/// How much stiffer or softer than the start any direction of a full joint's compliance may
/// become in the fit: the box of each diagonal coordinate of its factor (`identify/factor.rs`:
/// M_aa² within a factor this either side of the start's compliance along the reference's
/// direction a). A direction on the stiff side of the box is, to the readings, rigid.
pub const STIFFER_LIMIT: f64 = 1e8;

/// The progress stage of the full joint's compliance fit ([`super::Options::progress`]): the
/// driver's iterations done of [`super::Options::max_iterations`], reported at the start, every
/// [`fit::PROGRESS_EVERY`] iterations and as all done when the fit ends, converged or not.
pub const PROGRESS_STAGE: &str = "full-joint fit iterations";

/// The round-off floor of a stall of the full joint's fit ([`fit::converged_or_below`]), a
/// fraction of χ²: the relative round-off of χ² grows with the condition of K, and a direction
/// of the region allowed [`STIFFER_LIMIT`] times stiffer than at the start raises it by up to
/// that: 1e-16 x 1e8. Measured: the stalls on the shell T-joint end with the Gauss-Newton step
/// predicting 1.6e-10 to 1.2e-9 of χ², within 1.4e-7 of χ² of the independent fit over positive
/// definite compliances (tests/python/full_joint_check.py).
pub const ROUND_OFF_DECREASE: f64 = 1e-8;

/// The iteration limit the bindings and the command line use for a model with a full joint
/// (`max_iterations=None`); the Rust `Options` default stays 100.
pub const MAX_ITERATIONS: usize = 300;

/// One full joint in the flat parameter vector.
struct FullBlock {
    /// Its joint's index in the structure.
    joint: usize,
    n: usize,
    /// Flat positions of its parameters (upper triangle of K_f, row-major).
    pos: Vec<usize>,
}

/// The eigenvectors Q and eigenvalues s of a symmetric positive definite matrix; None when it
/// is not positive definite (smallest eigenvalue at most 1e-14 of the largest, or one not
/// finite): what [`spd_inverse`] and the whitening by a start's compliance are formed from.
fn spd_eigen(A: &Mat<f64>) -> Option<(Mat<f64>, Vec<f64>)> {
    let evd = A.self_adjoint_eigen(Side::Lower).ok()?;
    let s: Vec<f64> = (0..A.nrows()).map(|i| evd.S().column_vector()[i]).collect();
    let big = s.iter().copied().fold(0.0f64, f64::max);
    s.iter()
        .all(|&v| v > 1e-14 * big && v.is_finite())
        .then(|| (evd.U().to_owned(), s))
}

/// The symmetric inverse of a symmetric positive definite matrix by its eigendecomposition
/// (K_f and C_f are model parameters in their own right here, not steps in a solve); None
/// when it is not positive definite ([`spd_eigen`]).
pub(crate) fn spd_inverse(A: &Mat<f64>) -> Option<Mat<f64>> {
    let (Q, s) = spd_eigen(A)?;
    let m = A.nrows();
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

impl Layout {
    /// The full joints of `problem`.
    fn of(problem: &Problem<'_>) -> Layout {
        let mut blocks: Vec<FullBlock> = vec![];
        for (flat, &(ji, _)) in problem.layout.iter().enumerate() {
            let j = &problem.s.joints[ji];
            if j.model.kind != JointModelKind::Full {
                continue;
            }
            match blocks.iter_mut().find(|b| b.joint == ji) {
                Some(b) => b.pos.push(flat),
                None => blocks.push(FullBlock {
                    joint: ji,
                    n: j.model.n_branches,
                    pos: vec![flat],
                }),
            }
        }
        Layout { blocks }
    }

    /// k -> θ: C_f = K_f⁻¹ for every full joint; the index of the first joint whose K_f cannot
    /// be inverted to working accuracy, if one cannot.
    fn to_theta(&self, k: &[f64]) -> Result<Vec<f64>, usize> {
        let mut theta = k.to_vec();
        for b in &self.blocks {
            let C = spd_inverse(&full::matrix(b.n, &gather(&b.pos, k))).ok_or(b.joint)?;
            for (&p, v) in b.pos.iter().zip(coupled::parameters(C.as_ref())) {
                theta[p] = v;
            }
        }
        Ok(theta)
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
        let layout = Layout::of(problem);
        let theta = layout.to_theta(k).map_err(|ji| ill_conditioned_start(problem, ji))?;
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

/// A full joint's compliance nearer the edge of the positive definite cone than this, as the
/// smallest generalized eigenvalue of C_f against the start's C_s (along some direction less
/// than this share of the start's compliance), is moved along the directions the readings do
/// not see (`centred_in_blind`) when it has any, in a fit with `refuse_undetermined` false, up
/// to [`CENTRE_TO`]. Why 0.25: well inside the factor's box (1e-8 of the start, the rigid
/// limit), so that a fit that only passes near the edge is not moved, and far enough out that
/// the steps which approach the edge still have room.
pub const CENTRE_BELOW: f64 = 0.25;

/// How far the move along blind directions goes: until the smallest generalized eigenvalue
/// reaches this (twice [`CENTRE_BELOW`], so that the next steps do not trigger it at once), and
/// no further: a larger move would change the blind part of C_f, which the readings do not
/// determine, more than the fit needs (it shows in the fitted model's response to loads the
/// test did not apply).
pub const CENTRE_TO: f64 = 0.5;

/// The directions of the parameters the readings do not see at the whitened Jacobian `Jw` (the
/// full joints' columns in their compliance entries, [`set_dh_dc`]), as `min_norm_step` finds
/// them: the null directions of J_s = Jw diag(`sc`) with unit columns
/// ([`covariance::null_and_condition`]; a column at most [`covariance::SEEN_COLUMN`] of the
/// largest is not seen at all). Returned as (Z, U): Z's columns the changes of the parameters
/// (p x q), U's the same directions in J_s's unit columns (which parameters they involve, on
/// one scale). None when the SVD fails or there are fewer readings than parameters (the thin
/// SVD would not hold every null direction): the move they serve is optional.
fn blind_directions(Jw: &Mat<f64>, sc: &[f64]) -> Option<(Mat<f64>, Mat<f64>)> {
    if Jw.nrows() < Jw.ncols() {
        return None;
    }
    let (E, norms) = covariance::unit_columns(&covariance::scale_columns(Jw, sc), covariance::SEEN_COLUMN);
    let top = norms.iter().copied().fold(0.0f64, f64::max);
    let (sigma, V) = covariance::singular_values_and_V(&E, "the full joint's blind directions").ok()?;
    let (null, _) = covariance::null_and_condition(&sigma);
    let U = Mat::<f64>::from_fn(Jw.ncols(), null.len(), |j, a| V[(j, null[a])]);
    let Z = Mat::<f64>::from_fn(Jw.ncols(), null.len(), |j, a| {
        let seen = norms[j] > covariance::SEEN_COLUMN * top;
        sc[j] * U[(j, a)] / if seen { norms[j] } else { 1.0 }
    });
    Some((Z, U))
}

/// The blind directions of (Z, U) ([`blind_directions`]) that change only the parameters at
/// `pos` (one full joint's compliance entries), as changes of those: the combinations Z c with
/// U's other rows times c zero, from the null space of those rows (a full SVD: an SVD basis of
/// a repeated null space mixes its vectors freely, so a filter on single basis vectors could
/// miss every one of them).
fn block_directions(Z: &Mat<f64>, U: &Mat<f64>, pos: &[usize]) -> Vec<Vec<f64>> {
    let q = Z.ncols();
    let out: Vec<usize> = (0..Z.nrows()).filter(|j| !pos.contains(j)).collect();
    let combos: Vec<Vec<f64>> = if out.is_empty() {
        (0..q)
            .map(|a| (0..q).map(|b| f64::from(u8::from(a == b))).collect())
            .collect()
    } else {
        let Uo = Mat::<f64>::from_fn(out.len(), q, |i, a| U[(out[i], a)]);
        let Ok(svd) = Uo.svd() else { return vec![] };
        let (S, V) = (svd.S().column_vector(), svd.V());
        // Rows of unit vectors: a combination whose out-of-block part is at round-off.
        (0..q)
            .filter(|&a| a >= S.nrows() || S[a] <= 1e-10)
            .map(|a| (0..q).map(|b| V[(b, a)]).collect())
            .collect()
    };
    combos
        .iter()
        .map(|c| pos.iter().map(|&j| (0..q).map(|a| Z[(j, a)] * c[a]).sum()).collect())
        .collect()
}

/// S^(−1/2) and S^(1/2) of a symmetric positive definite `S` (None if it is not, [`spd_eigen`]).
fn whitening(S: &Mat<f64>) -> Option<(Mat<f64>, Mat<f64>)> {
    let (Q, s) = spd_eigen(S)?;
    let m = S.nrows();
    let root = |p: f64| Mat::<f64>::from_fn(m, m, |a, b| (0..m).map(|i| Q[(a, i)] * s[i].powf(p) * Q[(b, i)]).sum());
    Some((root(-0.5), root(0.5)))
}

/// Whether `C` is nearer the edge of the cone than [`CENTRE_BELOW`] of the start `S` along some
/// direction (its smallest generalized eigenvalue against S).
fn near_edge(C: &Mat<f64>, S: &Mat<f64>) -> bool {
    whitening(S)
        .and_then(|(W, _)| smallest_eigen(&(&W * C * &W)))
        .is_some_and(|(phi, _)| phi < CENTRE_BELOW)
}

/// The smallest eigenvalue and its eigenvector of the symmetric `G`.
fn smallest_eigen(G: &Mat<f64>) -> Option<(f64, Vec<f64>)> {
    let evd = G.self_adjoint_eigen(Side::Lower).ok()?;
    let s = evd.S().column_vector();
    let U = evd.U();
    Some((s[0], (0..G.nrows()).map(|i| U[(i, 0)]).collect()))
}

/// A compliance `C` near the edge of the cone (below [`CENTRE_BELOW`] of the start `S` along
/// some direction) moved along the blind directions `dirs` (compliance changes the readings do
/// not see, so that χ² is unchanged) to raise its smallest generalized eigenvalue against `S`,
/// λ_min(W C W) with W = S^(−1/2): a supergradient ascent of that concave function (its
/// supergradient along N is vᵀ W N W v, v the smallest eigenvector), each step kept only if it
/// raises it and none past [`CENTRE_TO`] (by 5 %: it is halved until it lands), within a move of 10 times the
/// start in W's units. None when it is not near the edge, or no step raises it by half.
///
/// Why: where the design leaves directions blind, the fit's minimum-norm steps do not move
/// along them, and a compliance whose seen part the data push towards a stiffer region can
/// then only approach the edge of the cone, which the factor coordinates reach slowly (on the
/// beam tee loaded at one interface, with a second joint held: 0.08 of χ² above SCS's convex
/// minimum after 300 iterations, 0.006 above with this move: tests/python/test_joint_models.py),
/// although the blind part of C can move it off the edge without changing χ².
fn centred_in_blind(C: &Mat<f64>, S: &Mat<f64>, dirs: &[Mat<f64>]) -> Option<Mat<f64>> {
    let (W, Winv) = whitening(S)?;
    let m = S.nrows();
    let G0 = &W * C * &W;
    let (phi0, v0) = smallest_eigen(&G0)?;
    if phi0 >= CENTRE_BELOW || dirs.is_empty() {
        return None;
    }
    let N: Vec<Mat<f64>> = dirs
        .iter()
        .filter_map(|D| {
            let M = &W * D * &W;
            let f = M.norm_l2();
            (f > 0.0 && f.is_finite()).then(|| M * (1.0 / f))
        })
        .collect();
    let at = |t: &[f64]| {
        let mut G = G0.clone();
        for (Ni, &ti) in N.iter().zip(t) {
            G += Ni * ti;
        }
        G
    };
    let (mut t, mut alpha) = (vec![0.0; N.len()], 0.5 * (1.0 - phi0));
    let (mut phi, mut v) = (phi0, v0);
    for _ in 0..60 {
        if phi >= CENTRE_TO || alpha < 1e-4 {
            break;
        }
        let g: Vec<f64> = N
            .iter()
            .map(|Ni| {
                (0..m)
                    .flat_map(|a| (0..m).map(move |b| (a, b)))
                    .map(|(a, b)| v[a] * Ni[(a, b)] * v[b])
                    .sum()
            })
            .collect();
        let gn = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        if gn <= 1e-12 {
            break;
        }
        let trial: Vec<f64> = t.iter().zip(&g).map(|(ti, gi)| ti + alpha * gi / gn).collect();
        let Some((phi_t, v_t)) =
            smallest_eigen(&at(&trial)).filter(|_| trial.iter().map(|x| x * x).sum::<f64>() <= 100.0)
        else {
            alpha *= 0.5;
            continue;
        };
        if phi_t > 1.05 * CENTRE_TO {
            // Past the target: a shorter step, so that the move is no larger than it needs.
            alpha *= 0.5;
            continue;
        }
        if phi_t > phi {
            (t, phi, v, alpha) = (trial, phi_t, v_t, alpha * 1.5);
        } else {
            alpha *= 0.5;
        }
    }
    (phi > 1.5 * phi0.max(0.0) && phi > phi0).then(|| &Winv * at(&t) * &Winv)
}

/// Eq. 9's whitened residual of a problem with full joints in the driver's coordinates
/// ([`super::fit::Residual`]): each full joint's compliance in its Cholesky factor
/// ([`ComplianceFactor::full`]), re-centred after every accepted step
/// ([`fit::Residual::recentre`]), every other parameter as [`fit::JointResidual`] has it.
///
/// Why re-centred at every step: the box bounds the factor's diagonal, and only near the
/// reference (M nearly diagonal) does that bound the compliance's spectrum; further off, the
/// unbounded entries below the diagonal can take C_f to singular, where every trial point is
/// inadmissible and the driver stalls (measured on the beam tee: 4.3e-3 of χ² above the
/// minimum, and 4 of 8 seeds unconverged with re-centring every 100 iterations). At the
/// reference dC = Q (dM M + M dMᵀ) Qᵀ is an invertible linear change of C's entries, so a
/// step there is the Gauss-Newton step in C_f (in which a tree-like region's readings are
/// linear), and a direction running rigid is one diagonal coordinate meeting its bound.
struct FullResidual<'p, 'a> {
    rest: fit::JointResidual<'p, 'a>,
    layout: Layout,
    /// The coordinates at the current reference (replaced whole by `recentre`).
    chart: RefCell<Chart>,
    /// The start's compliance of each block (the boxes' reference, kept when re-centring).
    starts: Vec<Mat<f64>>,
    /// The last evaluation with a Jacobian.
    last: RefCell<Option<LastJacobian>>,
    /// Whether blind directions are expected ([`Options::refuse_undetermined`] false) and a
    /// compliance near the cone's edge is moved along them (`centred`); with the default the
    /// design was checked identifiable before the fit, and there are none.
    centre: bool,
    /// How many times a compliance was moved along blind directions (`centred`).
    moves: std::cell::Cell<usize>,
}

/// The full joints' factors at one reference and the bounds of every coordinate with them.
struct Chart {
    blocks: Vec<ComplianceFactor>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl Chart {
    /// x projected onto the box.
    fn clamp(&self, x: &[f64]) -> Vec<f64> {
        (0..x.len()).map(|j| x[j].clamp(self.lo[j], self.hi[j])).collect()
    }
}

/// An evaluation's x, k and whitened ∂h/∂(k | c) (the full joints' columns in their compliance).
type LastJacobian = (Vec<f64>, Vec<f64>, Mat<f64>);

impl<'p, 'a> FullResidual<'p, 'a> {
    /// The coordinates with their reference at `k`, the fit's start; `centre`: see the field.
    fn new(problem: &'p Problem<'a>, k: &[f64], centre: bool) -> Result<Self, Error> {
        let layout = Layout::of(problem);
        let starts = layout
            .blocks
            .iter()
            .map(|b| {
                spd_inverse(&full::matrix(b.n, &gather(&b.pos, k)))
                    .ok_or_else(|| ill_conditioned_start(problem, b.joint))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let rest = fit::JointResidual::new(problem, k, None);
        let (lo, hi) = fit::Residual::bounds(&rest);
        let mut res = FullResidual {
            rest,
            layout,
            chart: RefCell::new(Chart { blocks: vec![], lo, hi }),
            starts,
            last: RefCell::new(None),
            centre,
            moves: std::cell::Cell::new(0),
        };
        let chart = res
            .chart_at(k)
            .ok_or_else(|| ill_conditioned_start(problem, res.layout.blocks[0].joint))?;
        *res.chart.get_mut() = chart;
        Ok(res)
    }

    /// The chart with its reference at `k` (the boxes from the start); None where a K_f is not
    /// positive definite there.
    fn chart_at(&self, k: &[f64]) -> Option<Chart> {
        let (mut lo, mut hi) = {
            let c = self.chart.borrow();
            (c.lo.clone(), c.hi.clone())
        };
        let mut blocks = vec![];
        for (b, C) in self.layout.blocks.iter().zip(&self.starts) {
            let f = ComplianceFactor::full(b.joint, b.n, b.pos.clone(), k, C, STIFFER_LIMIT)?;
            for (&p, (l, h)) in f.pos.iter().zip(f.bounds()) {
                (lo[p], hi[p]) = (l, h);
            }
            blocks.push(f);
        }
        Some(Chart { blocks, lo, hi })
    }

    /// The parameters at x; None where a compliance is numerically singular.
    fn to_k(&self, x: &[f64]) -> Option<Vec<f64>> {
        let mut k = self.rest.to_k(x);
        for b in &self.chart.borrow().blocks {
            for (&p, v) in b.pos.iter().zip(b.to_k(x)?) {
                k[p] = v;
            }
        }
        k.iter().all(|v| v.is_finite()).then_some(k)
    }

    /// x at the parameters k in `chart`, not projected onto its box (the same point, to
    /// round-off); None where a K_f is not positive definite.
    fn x_in(&self, chart: &Chart, k: &[f64]) -> Option<Vec<f64>> {
        let mut x: Vec<f64> = self.rest.to_x(k);
        for b in &chart.blocks {
            for (&p, v) in b.pos.iter().zip(b.to_x(k)?) {
                x[p] = v;
            }
        }
        Some(x)
    }

    /// x at the parameters k, projected onto the box; None where a K_f is not positive definite.
    fn to_x(&self, k: &[f64]) -> Option<Vec<f64>> {
        let chart = self.chart.borrow();
        Some(chart.clamp(&self.x_in(&chart, k)?))
    }

    /// A = −∂r/∂x from the whitened Jacobian `Jw` at k (Eq. 11's columns, ∂h/∂c for the full
    /// joints): times ∂k/∂x for the other joints' coordinates, chained to `chart`'s factors at x.
    fn chain(&self, chart: &Chart, Jw: &Mat<f64>, k: &[f64], x: &[f64]) -> Mat<f64> {
        let d = self.rest.dk_dx(k);
        let mut A = Mat::<f64>::from_fn(Jw.nrows(), Jw.ncols(), |i, j| Jw[(i, j)] * d[j]);
        for b in &chart.blocks {
            b.chain(Jw, x, &mut A);
        }
        A
    }

    /// The parameters `k` (at x, whose Jacobian the last evaluation holds) with each full
    /// joint near the edge of the cone moved along the directions the readings do not see
    /// ([`centred_in_blind`]; only directions within its own compliance entries,
    /// [`block_directions`]), when χ² does not rise (to round-off) and the point is admissible;
    /// None otherwise, or without blind directions. The move is optional: a failure on the way
    /// (an SVD, a mechanism at the moved point) leaves the point where it is. Only the moved
    /// blocks' K_f are formed anew.
    fn centred(&self, x: &[f64], k: &[f64]) -> Option<Vec<f64>> {
        if !self.centre {
            return None;
        }
        let last = self.last.borrow();
        let (_, _, Jw) = last.as_ref().filter(|(at, _, _)| at.as_slice() == x)?;
        let problem = self.rest.problem;
        let theta = self.layout.to_theta(k).ok()?;
        let block_C = |i: usize| full::matrix(self.layout.blocks[i].n, &gather(&self.layout.blocks[i].pos, &theta));
        // Cheap first: is any block near the edge? Only then the SVD for the blind directions.
        let near: Vec<usize> = (0..self.layout.blocks.len())
            .filter(|&i| near_edge(&block_C(i), &self.starts[i]))
            .collect();
        if near.is_empty() {
            return None;
        }
        let (Z, U) = blind_directions(Jw, &theta_scales(problem, &self.layout, &theta, k))?;
        let mut kc = k.to_vec();
        let mut moved = false;
        for i in near {
            let b = &self.layout.blocks[i];
            let own: Vec<Mat<f64>> = block_directions(&Z, &U, &b.pos)
                .iter()
                .map(|z| full::matrix(b.n, z))
                .collect();
            let Some(Cc) = centred_in_blind(&block_C(i), &self.starts[i], &own) else {
                continue;
            };
            let K = spd_inverse(&Cc)?;
            for (&p, v) in b.pos.iter().zip(coupled::parameters(K.as_ref())) {
                kc[p] = v;
            }
            moved = true;
        }
        if !moved || !problem.admissible(&kc) {
            return None;
        }
        let chi2 = |k: &[f64]| super::gauss_newton::objective(problem, k).ok();
        let (before, after) = (chi2(k)?, chi2(&kc)?);
        // χ² is unchanged to first order; the driver stays monotone: no rise beyond round-off.
        (after <= before * (1.0 + 1e-12)).then_some(kc)
    }

    /// Whether a full joint's factor has a diagonal on the stiff (lower: C's direction small)
    /// or the soft bound at x.
    fn on_bound(&self, x: &[f64]) -> (bool, bool) {
        let (mut stiff, mut soft) = (false, false);
        for b in &self.chart.borrow().blocks {
            for (&p, (l, h)) in b.pos.iter().zip(b.bounds()) {
                stiff |= x[p] <= l;
                soft |= x[p] >= h;
            }
        }
        (stiff, soft)
    }
}

impl fit::Residual for FullResidual<'_, '_> {
    fn n_params(&self) -> usize {
        self.chart.borrow().lo.len()
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let c = self.chart.borrow();
        (c.lo.clone(), c.hi.clone())
    }

    /// r = L⁻¹ (y − h(k(x))) and A = −∂r/∂x: the joints' columns of Eq. 11 times ∂k/∂x, the
    /// full joints' columns ∂h/∂c chained to their factor. A trial point where K is singular
    /// (a mechanism) or a joint matrix is not positive definite is not admissible.
    fn evaluate(&self, x: &[f64], jacobian: bool) -> Result<Option<fit::Evaluation>, Error> {
        let problem = self.rest.problem;
        let Some(k) = self.to_k(x).filter(|k| problem.admissible(k)) else {
            return Ok(None);
        };
        let evaluated = if jacobian {
            response_and_jacobian(problem, &self.layout, &k).map(|(h, J)| (h, Some(J)))
        } else {
            problem.response_and_jacobian(&k, false)
        };
        let (h, J) = match evaluated {
            Ok(v) => v,
            Err(Error::Frame(crate::frame::FrameError::Mechanism { .. })) => return Ok(None),
            Err(e) => return Err(e),
        };
        let rw = problem.whitened_residual(&h);
        let r: Vec<f64> = (0..rw.nrows()).map(|i| rw[(i, 0)]).collect();
        if !r.iter().all(|v| v.is_finite()) {
            return Ok(None);
        }
        let A = J.map(|J| {
            let Jw = problem.whiten(J);
            let A = self.chain(&self.chart.borrow(), &Jw, &k, x);
            // Kept for `recentre`, which re-expresses it at the new reference without a solve.
            *self.last.borrow_mut() = Some((x.to_vec(), k, Jw));
            A
        });
        Ok(Some((r, A)))
    }

    /// The factors' reference taken again at x (their boxes still the start's), and A there
    /// from the last evaluation's ∂h/∂c when that was at x and the point need not move (no
    /// new solve). The new chart's box can exclude the point (a direction held on its bound
    /// turns, and the start's compliance along it changes at first order where the point's
    /// changes at second): x is then projected onto the box, a different point, and A is left
    /// to the driver's evaluation there. The chart is replaced only when all of it is formed.
    fn recentre(&self, x: &[f64]) -> Result<Option<fit::Recentred>, Error> {
        let k0 = self.to_k(x).ok_or(IdentifyError::InadmissibleEstimate)?;
        // Near the cone's edge, a compliance with blind directions is moved along them first
        // (χ² unchanged, checked): the point then differs, and A is the driver's to evaluate.
        // Where the moved point has no chart, the point stays and is re-centred as it is.
        let centred = self.centred(x, &k0).and_then(|kc| Some((self.chart_at(&kc)?, kc)));
        let moved = centred.is_some();
        // Not positive definite to working accuracy at the new reference: keep the old chart.
        let Some((chart, k)) = centred.or_else(|| Some((self.chart_at(&k0)?, k0))) else {
            return Ok(None);
        };
        if moved {
            self.moves.set(self.moves.get() + 1);
        }
        let Some(exact) = self.x_in(&chart, &k) else {
            return Ok(None);
        };
        let xn = chart.clamp(&exact);
        let A = match &*self.last.borrow() {
            Some((at, k_at, Jw)) if !moved && at.as_slice() == x && xn == exact => {
                Some(self.chain(&chart, Jw, k_at, &xn))
            }
            _ => None,
        };
        *self.chart.borrow_mut() = chart;
        Ok(Some((xn, A)))
    }
}

/// Whether the unconstrained Gauss-Newton step in the compliance's entries from the estimate
/// `k` takes a full joint's C_f below its floor C_s/[`STIFFER_LIMIT`] (C_s the start's).
///
/// With `undetermined` (directions the readings do not see reported, not refused) the step is
/// the minimum-norm one on the directions they see ([`min_norm_step`]): a least-squares solve of
/// the rank-deficient system would put an arbitrary, large step along the blind directions and
/// call every such fit "against its bound".
fn unconstrained_step_leaves_the_cone(
    problem: &Problem<'_>,
    res: &FullResidual<'_, '_>,
    k: &[f64],
    undetermined: bool,
) -> Result<bool, Error> {
    let layout = &res.layout;
    let (h, J) = response_and_jacobian(problem, layout, k)?;
    let Jw = problem.whiten(J);
    let r = problem.whitened_residual(&h);
    let theta = layout.to_theta(k).map_err(|_| IdentifyError::InadmissibleEstimate)?;
    let sc = theta_scales(problem, layout, &theta, k);
    let Js = covariance::scale_columns(&Jw, &sc);
    let z = if undetermined {
        min_norm_step(&Js, &r)?
    } else {
        Js.col_piv_qr().solve_lstsq(&r)
    };
    Ok(layout.blocks.iter().zip(&res.starts).any(|(b, C_s)| {
        let c: Vec<f64> = b.pos.iter().map(|&p| theta[p] + z[(p, 0)] * sc[p]).collect();
        let slack = &full::matrix(b.n, &c) - C_s * (1.0 / STIFFER_LIMIT);
        crate::linalg::dense_llt(slack.as_ref()).is_err()
    }))
}

/// The minimum-norm least-squares solution z of J z ≈ r on the directions the readings see
/// (as `covariance::finish` reports them: J with unit columns, a column of norm at most
/// [`covariance::SEEN_COLUMN`] of the largest zero, its directions of eigenvalue ratio above
/// [`covariance::NOT_IDENTIFIABLE`]), from its thin SVD; zero along the others.
fn min_norm_step(J: &Mat<f64>, r: &Mat<f64>) -> Result<Mat<f64>, Error> {
    let (E, norms) = covariance::unit_columns(J, covariance::SEEN_COLUMN);
    let top = norms.iter().copied().fold(0.0f64, f64::max);
    let svd = E.thin_svd().map_err(|_| crate::error::NumericalError::NoConvergence {
        what: "the full joint's unconstrained step".into(),
        operation: "the SVD",
    })?;
    let (U, S, V) = (svd.U(), svd.S().column_vector(), svd.V());
    let sigma: Vec<f64> = (0..S.nrows()).map(|a| S[a]).collect();
    let (null, _) = covariance::null_and_condition(&sigma);
    let Utr = U.transpose() * r;
    let mut z = Mat::<f64>::zeros(J.ncols(), 1);
    for a in 0..S.nrows() {
        if !null.contains(&a) {
            let c = Utr[(a, 0)] / S[a];
            for j in 0..J.ncols() {
                z[(j, 0)] += V[(j, a)] * c;
            }
        }
    }
    for (j, &n) in norms.iter().enumerate() {
        z[(j, 0)] = if n > covariance::SEEN_COLUMN * top {
            z[(j, 0)] / n
        } else {
            0.0
        };
    }
    Ok(z)
}

/// The estimator for a problem with full joints, from `k` (checked admissible by the caller,
/// and identifiable unless [`Options::refuse_undetermined`] is false): the driver in the compliance factor (`FullResidual`), then
/// Eq. 10 at the estimate. `converged` is the driver's certificate (projected gradient and
/// predicted decrease below [`Options::gradient_tol`] and [`Options::decrease_tol`]), or a
/// stall at the round-off floor of χ² ([`ROUND_OFF_DECREASE`], this module's); the notes say
/// which.
///
/// # Errors
///
/// - [`IdentifyError::InvalidOption`] for a tolerance of `opts` that is not positive and
///   finite.
/// - The errors of setting up the compliance residual at `k`, and
///   [`IdentifyError::FullJointStart`] when a full joint's start has no compliance factor.
/// - The errors of [`fit::minimize`].
/// - [`IdentifyError::InadmissibleEstimate`] when the end point is not admissible, and the
///   errors of the covariance at the estimate.
pub fn run(problem: &Problem<'_>, k: Vec<f64>, opts: &Options, mut notes: Vec<String>) -> Result<Estimate, Error> {
    if !opts.damped {
        notes.push(
            "damped=false does not apply to a full joint: it is fitted by the trust-region driver in its compliance"
                .into(),
        );
    }
    if opts.schedule != super::Schedule::Newton {
        notes.push(
            "full joints: the fixed point (Eqs. 6-8) is not used; the trust-region driver in the compliance instead"
                .into(),
        );
    }
    let dopts = fit::DriverOptions {
        progress: Some((opts.progress.clone(), PROGRESS_STAGE)),
        ..opts.driver()
    };
    dopts.validate()?;
    let res = FullResidual::new(problem, &k, !opts.refuse_undetermined)?;
    let x0 = res
        .to_x(&k)
        .ok_or_else(|| ill_conditioned_start(problem, res.layout.blocks[0].joint))?;
    let values = |x: &[f64]| res.to_k(x).unwrap_or_default();
    let out = fit::minimize(&res, &x0, &dopts, 0, &values)?;
    if res.moves.get() > 0 {
        notes.push(format!(
            "a full joint's compliance was moved {} time(s) along directions the readings do not see, to keep it \
             off the edge of the positive definite cone (chi2 unchanged, checked): its values along them are the \
             fit's choice, not estimates (their std is withheld)",
            res.moves.get()
        ));
    }
    let (history, iterations) = (out.history.clone(), out.iterations);
    let converged = fit::converged_or_below(&out, iterations, ROUND_OFF_DECREASE, &mut notes);
    let k = res.to_k(&out.x).ok_or(IdentifyError::InadmissibleEstimate)?;
    let (_, soft) = res.on_bound(&out.x);
    // The minimum over positive definite compliances lies on the edge of the cone (a direction
    // of the region the readings cannot tell from rigid) when the unconstrained Gauss-Newton
    // step from it leaves the cone, whether or not the factor's diagonal reached its box.
    // The minimum-norm step only where the design is undetermined at the estimate: an
    // identifiable one keeps the least-squares step of the refusing path.
    let undetermined = !opts.refuse_undetermined
        && matches!(
            covariance::check_identifiable(problem, &k),
            Err(Error::Identify(IdentifyError::NotIdentifiable { .. }))
        );
    let stiff = res.on_bound(&out.x).0 || unconstrained_step_leaves_the_cone(problem, &res, &k, undetermined)?;
    if stiff {
        notes.push(format!(
            "a full joint's compliance ends against its bound (the unconstrained Gauss-Newton step from the estimate \
             would take C_f below C_start/{STIFFER_LIMIT:.0e}, i.e. not positive definite): the readings cannot tell a \
             direction of the joint region from rigid; its stiffness entries, which that direction spans, are listed \
             at their bound (no interior-point std), and the compliance entries carry the uncertainty"
        ));
    }
    if soft {
        notes.push(format!(
            "a full joint's compliance ends against its bound (a direction of it {STIFFER_LIMIT:.0e} times softer than \
             at the start, its box): the readings cannot tell a direction of the joint region from a hinge; its \
             stiffness entries are listed at their bound (no interior-point std)"
        ));
    }
    let mut est = covariance::finish(
        problem,
        k,
        history,
        converged,
        iterations,
        notes,
        !opts.refuse_undetermined,
    )?;
    (est.stop, est.optimality) = (Some(out.reason), Some(out.optimality));
    if stiff || soft {
        // The stiffness of a nearly rigid direction is unbounded above and every entry of K_f
        // carries it: no interior-point std for any of them (the compliance's are reported).
        est.at_bound
            .extend(res.layout.blocks.iter().flat_map(|b| b.pos.iter().copied()));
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

    /// The move along blind directions: C = S^(1/2) diag(0.01, 1, 1) S^(1/2) (the generalized
    /// eigenvalue 0.01 along S^(1/2) e1) with the blind direction that raises exactly it is
    /// moved to [`CENTRE_TO`] (within 5 %) along that direction only; a
    /// blind direction along another eigenvector cannot raise it (None), and a compliance
    /// inside [`CENTRE_BELOW`] is left alone. Three seeds of S.
    #[test]
    fn a_compliance_near_the_edge_moves_along_the_blind_direction_that_raises_it() {
        for seed in 1..=3u64 {
            let S = spd(3, seed);
            let (W, R) = whitening(&S).unwrap();
            let G = Mat::<f64>::from_fn(3, 3, |i, j| {
                if i != j {
                    0.0
                } else if i == 0 {
                    0.01
                } else {
                    1.0
                }
            });
            let C = &R * &G * &R;
            let e = |a: usize| Mat::<f64>::from_fn(3, 3, |i, j| if i == a && j == a { 1.0 } else { 0.0 });
            let raising = &R * e(0) * &R;
            let moved =
                centred_in_blind(&C, &S, std::slice::from_ref(&raising)).expect("near the edge, a raising direction");
            let (phi, _) = smallest_eigen(&(&W * &moved * &W)).unwrap();
            assert!((CENTRE_TO..=1.05 * CENTRE_TO).contains(&phi), "seed {seed}: {phi}");
            // The change is a multiple of the direction given.
            let d = &moved - &C;
            let t = d[(0, 0)] / raising[(0, 0)];
            let off = (&d - &raising * t).norm_l2() / d.norm_l2();
            assert!(t > 0.0 && off < 1e-12, "seed {seed}: t {t}, off {off:e}");
            assert!(centred_in_blind(&C, &S, &[&R * e(1) * &R]).is_none(), "seed {seed}");
            assert!(centred_in_blind(&S, &S, &[raising]).is_none(), "seed {seed}");
            assert!(near_edge(&C, &S) && !near_edge(&S, &S));
        }
    }

    /// The block's own blind directions from a null basis that mixes them with another
    /// parameter's: U spans {e0 + e2, e0 − e2, e1} (parameter 2 outside the block {0, 1}), whose
    /// block-only part is span{e0, e1}; a filter on single basis vectors would find only e1.
    #[test]
    fn block_directions_are_found_inside_a_mixed_null_basis() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let U = faer::mat![[h, h, 0.0], [0.0, 0.0, 1.0], [h, -h, 0.0]];
        let Z = &U * 2.0;
        let dirs = block_directions(&Z, &U, &[0, 1]);
        assert_eq!(dirs.len(), 2, "{dirs:?}");
        // Together they span the block's two coordinates.
        let M = faer::Mat::<f64>::from_fn(2, 2, |i, j| dirs[j][i]);
        let det = M[(0, 0)] * M[(1, 1)] - M[(0, 1)] * M[(1, 0)];
        assert!(det.abs() > 1e-6, "{det}");
        // Parameter 2 alone is blind too ((e0 + e2) − (e0 − e2)); with U = {e0 + e2, e1} only
        // (two directions) it is not.
        let only2 = block_directions(&Z, &U, &[2]);
        assert!(only2.len() == 1 && only2[0][0].abs() > 1e-6, "{only2:?}");
        let U2 = faer::Mat::<f64>::from_fn(3, 2, |i, j| U[(i, if j == 0 { 0 } else { 2 })]);
        assert!(block_directions(&(&U2 * 2.0), &U2, &[2]).is_empty());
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
}
