//! The rigid-zone joint model (docs/joint-models.md): the joint's springs k (Eq. 2's K_J, or
//! the coupled matrix) and, per branch, the length ℓ of a rigid zone along the member axis (or
//! a full offset vector e), optionally with translational springs kt, identified together by
//! weighted least squares. ℓ and e enter K through the branch element (a rigid link and a
//! flexible part between the link's end and the far node), kt through the two-DOF springs
//! between the joint centre and each branch end, so the estimator is weighted least squares on
//! (k, ℓ | e, kt) (Eq. 9; Eq. 11's Jacobian with X = [∂U/∂k, ∂U/∂p], ∂U/∂p = −K⁻¹ (∂K/∂p) U,
//! [`params::dK`]), started from the paper's estimate of k at the initial zone and finished by
//! the estimator's one driver ([`fit::minimize`]) through `ZoneResidual`'s coordinates (springs
//! in ln k, lengths scaled, both boxed; a coupled matrix in its compliance's Cholesky factor,
//! `identify/factor.rs`). The covariance is Eq. 10's, from one thin SVD of the whitened, scaled Jacobian
//! of all parameters.
#![allow(non_snake_case)]

mod covariance;
pub mod params;

use super::factor::ComplianceFactor;
use super::fit::{self, Evaluation, Residual};
use super::{covariance_factor, identify, IdentifyError, Options, Problem};
use crate::frame::model::{JointModelKind, Model};
use crate::frame::Structure;
use crate::io::Reading;
use crate::solver::SolverOptions;
use crate::Error;
use faer::Mat;
pub use params::{Extra, ZoneModel, MAX_ZONE_FRACTION, ZONE_START};

/// The joint estimate with its zone lengths (or offsets) and translational springs.
#[derive(Debug, Clone)]
pub struct ZoneEstimate {
    /// `<joint>.<spring>` for the springs, then the extra parameters in [`params::layout`]'s
    /// order: `<joint>.zone<branch>`, `<joint>.offset<branch><x|y|z>`, `<joint>.kt<branch><x|y|z>`.
    pub names: Vec<String>,
    /// The estimates in `names` order (springs in N·m/rad, zone lengths and offsets in m, kt in
    /// N/m).
    pub values: Vec<f64>,
    /// Eq. 10 standard deviations (None for a parameter at a bound, where it does not apply).
    pub std: Vec<Option<f64>>,
    /// Eq. 10's V_b = S W Σ⁻² Wᵀ S of all parameters (S the parameter scales, J S = U Σ Wᵀ). The
    /// rows and columns of a parameter whose `std` is None (at a bound) are not an
    /// interior-point covariance: the bindings write them as None.
    pub covariance: Mat<f64>,
    /// Correlation matrix of the estimates, from `covariance`.
    pub correlation: Mat<f64>,
    /// χ² = ‖L⁻¹(y − h(θ̂))‖² at the estimate.
    pub chi2: f64,
    /// Degrees of freedom: readings minus parameters (springs and extras).
    pub dof: usize,
    /// The driver's iterations.
    pub iterations: usize,
    /// The driver's certificate holds at the end ([`fit::StopReason::FirstOrder`]: projected
    /// gradient and predicted decrease below [`Options::gradient_tol`] and
    /// [`Options::decrease_tol`]), or it stalled at the round-off floor
    /// ([`ROUND_OFF_DECREASE`]); the notes say which, or why not.
    pub converged: bool,
    /// Why the driver stopped.
    pub stop: fit::StopReason,
    /// The scaled projected gradient at the estimate ([`fit::Outcome::optimality`]).
    pub optimality: f64,
    /// Whitened residuals L⁻¹(y − h(θ̂)), one per reading.
    pub residuals: Vec<f64>,
    /// Condition number (σ_max/σ_min)² of the scaled information matrix (J S)ᵀ(J S) at the
    /// estimate (σ the singular values of the scaled whitened Jacobian J S), as
    /// [`super::Estimate::condition`].
    pub condition: f64,
    /// Findings about the fit (how it stopped, parameters at a bound or poorly determined).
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
/// Rust callers set [`Options::max_iterations`]). Fits on the shell joints need 11 to 320
/// iterations on the driver (docs/joint-models.md, "On the driver"): their poorly determined
/// directions (a zone traded against the coupled matrix, std 0.1-1 m on the knee) make curved
/// valleys. The plain estimator's 100 would stop some of them unconverged.
pub const MAX_ITERATIONS: usize = 1000;

pub use super::fit::ROUND_OFF_DECREASE;

/// ∂U/∂p of every zone length of `s`'s model at its parameters (one n_dofs x n_cases matrix
/// per length, in the order of [`ZoneEstimate::names`]'s zone entries).
///
/// # Errors
///
/// The errors of [`dU_dextra`].
pub fn dU_dzone(s: &Structure, params: &[Vec<f64>]) -> Result<Vec<Mat<f64>>, Error> {
    Ok(dU_dextra(s, params, &ZoneModel::default())?.1)
}

/// ∂U/∂p of every extra parameter of `s`'s model with the extensions `zm` (the model must
/// already carry them: its `offsets` for `zm.offsets`, its `kt` for `zm.kt`): the parameters
/// and one n_dofs x n_cases matrix each.
///
/// # Errors
///
/// The errors of [`solve_with_sensitivities`](crate::analysis::solve_with_sensitivities) at
/// `params` and of [`params::dK`].
pub fn dU_dextra(s: &Structure, params: &[Vec<f64>], zm: &ZoneModel) -> Result<(Vec<Extra>, Vec<Mat<f64>>), Error> {
    let (_, extras, _) = params::layout(&s.model, zm);
    let (_, dU) = crate::analysis::solve_with_sensitivities(s, params, &params::dK(s, &extras)?)?;
    Ok((extras, dU))
}

/// h(k) and ∂h/∂θ (unwhitened) with θ = k except for the coupled joints of `blocks`, whose
/// columns are ∂h/∂c of their compliance's entries (A = T, the coupled joint's relative map).
fn response_and_compliance_jacobian(
    problem: &Problem<'_>,
    k: &[f64],
    blocks: &[ComplianceFactor],
) -> Result<(Vec<f64>, Mat<f64>), Error> {
    let T: Vec<Mat<f64>> = blocks
        .iter()
        .map(|b| crate::joint::coupled::relative_map(b.branches))
        .collect();
    let joints: Vec<super::compliance::CompliantJoint<'_>> = blocks
        .iter()
        .zip(&T)
        .map(|(b, T)| super::compliance::CompliantJoint {
            joint: b.joint,
            A: T,
            Kb: b.stiffness(k),
            pos: &b.pos,
        })
        .collect();
    super::compliance::response_and_compliance_jacobian(problem, k, &joints)
}

/// One evaluation at (k, p): whitened residual and, on request, the whitened Jacobian
/// [∂h/∂k, ∂h/∂p] (with `compliance`, those joints' columns in their compliance's entries) and
/// the spring scales (None where k is not admissible: a joint matrix not positive definite).
struct Point {
    r: Mat<f64>,
    J: Option<Mat<f64>>,
    scales: Vec<f64>,
    chi2: f64,
}

#[allow(clippy::too_many_arguments)]
fn evaluate(
    m0: &Model,
    extras: &[Extra],
    readings: &[Reading],
    L: &Mat<f64>,
    k: &[f64],
    x: &[f64],
    with_jacobian: bool,
    compliance: &[ComplianceFactor],
    solver: &SolverOptions,
) -> Result<Option<Point>, Error> {
    let m = params::apply(m0, extras, x);
    // With the start structure's solver context: every trial point has the same pattern, so its
    // symbolic analysis is reused.
    let s = Structure::build(&m)?.with_solver(solver.clone());
    let problem = Problem::with_factor(&s, readings, L.clone())?;
    if !problem.admissible(k) {
        return Ok(None);
    }
    let (h, Jk) = if with_jacobian && !compliance.is_empty() {
        let (h, J) = response_and_compliance_jacobian(&problem, k, compliance)?;
        (h, Some(J))
    } else {
        problem.response_and_jacobian(k, with_jacobian)?
    };
    let r = problem.whitened_residual(&h);
    let chi2 = r.squared_norm_l2();
    let scales = problem.scales(k);
    let J = match Jk {
        None => None,
        Some(Jk) => {
            let prm = problem.split(k);
            let (_, dU) = crate::analysis::solve_with_sensitivities(&s, &prm, &params::dK(&s, extras)?)?;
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
    Ok(Some(Point { r, J, scales, chi2 }))
}

/// Identify springs and zone lengths of every joint with a `zone` (not `known`), starting at
/// the model's parameters and zones ([`identify_zone_with`] without extensions).
///
/// # Errors
///
/// The errors of [`identify_zone_with`].
pub fn identify_zone(
    model: &Model,
    readings: &[Reading],
    V: Option<Mat<f64>>,
    opts: &Options,
) -> Result<ZoneEstimate, Error> {
    identify_zone_with(model, readings, V, opts, &ZoneModel::default())
}

/// How one parameter of the rigid-zone fit is represented in the driver's coordinates x.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ZoneCoordinate {
    /// x = ln p: an uncoupled rotational spring or a translational spring (a factor is a step,
    /// positivity is never at stake).
    Log,
    /// x = p / s, s its scale at the start: a zone length or an offset component.
    Linear { scale: f64 },
    /// An entry of a coupled joint's compliance factor ([`super::factor::ComplianceFactor`]): the
    /// joint's entries are set together from x.
    Compliance,
}

/// Eq. 9's whitened residual of the rigid-zone model in the driver's coordinates
/// ([`crate::identify::fit::Residual`]): the springs first (the plain estimator's layout), then
/// the extra parameters in [`params::layout`]'s order, each as [`ZoneCoordinate`] says. Boxes: an
/// uncoupled rotational spring within [`params::SPRING_RANGE`] of its joint's bending reference,
/// a zone length, an axial offset and a translational spring within [`Extra::bounds`]; a
/// coupled joint's compliance has none (positive definiteness is checked at every trial point).
struct ZoneResidual<'a> {
    m0: &'a Model,
    extras: &'a [Extra],
    readings: &'a [Reading],
    L: &'a Mat<f64>,
    /// The number of springs (the leading coordinates).
    nk: usize,
    coords: Vec<ZoneCoordinate>,
    blocks: Vec<ComplianceFactor>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// The start structure's solver settings and context, for every trial point's structure.
    solver: SolverOptions,
}

impl<'a> ZoneResidual<'a> {
    /// The coordinates of `p0`'s springs (at `k`, whose compliance sets a coupled joint's
    /// scales) and of `extras` (at their start values `x`).
    fn new(
        m0: &'a Model,
        extras: &'a [Extra],
        readings: &'a [Reading],
        L: &'a Mat<f64>,
        p0: &Problem<'_>,
        k: &[f64],
        x: &[f64],
    ) -> Result<ZoneResidual<'a>, Error> {
        let nk = p0.layout.len();
        let (mut coords, mut lo, mut hi) = (vec![], vec![], vec![]);
        let mut blocks = vec![];
        for (j, &(ji, _)) in p0.layout.iter().enumerate() {
            if m0.joints[ji].model == JointModelKind::Uncoupled {
                let r = params::bending_reference(m0, ji);
                coords.push(ZoneCoordinate::Log);
                lo.push((r / params::SPRING_RANGE).ln());
                hi.push((r * params::SPRING_RANGE).ln());
                continue;
            }
            coords.push(ZoneCoordinate::Compliance);
            // The block's bounds are set below, by position.
            lo.push(f64::NEG_INFINITY);
            hi.push(f64::INFINITY);
            if blocks.iter().any(|b: &ComplianceFactor| b.joint == ji) {
                continue;
            }
            let pos: Vec<usize> = (j..nk).filter(|&i| p0.layout[i].0 == ji).collect();
            let r = params::bending_reference(m0, ji);
            let block = ComplianceFactor::coupled(ji, m0.joints[ji].branches.len(), pos, k, r, params::SPRING_RANGE)
                .ok_or(IdentifyError::InadmissibleStart)?;
            blocks.push(block);
        }
        for b in &blocks {
            for (&p, (l, h)) in b.pos.iter().zip(b.bounds()) {
                lo[p] = l;
                hi[p] = h;
            }
        }
        for (e, &v) in extras.iter().zip(x) {
            let (l, h) = e.bounds().unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
            if e.positive() {
                coords.push(ZoneCoordinate::Log);
                lo.push(l.ln());
                hi.push(h.ln());
            } else {
                let scale = e.scale(v);
                coords.push(ZoneCoordinate::Linear { scale });
                lo.push(l / scale);
                hi.push(h / scale);
            }
        }
        Ok(ZoneResidual {
            m0,
            extras,
            readings,
            L,
            nk,
            coords,
            blocks,
            lo,
            hi,
            solver: p0.s.solver.clone(),
        })
    }

    /// The parameters θ (springs, then the extras) at x; None where a coupled joint's
    /// compliance is not positive definite.
    fn to_theta(&self, x: &[f64]) -> Option<Vec<f64>> {
        let mut theta: Vec<f64> = self
            .coords
            .iter()
            .zip(x)
            .map(|(c, &v)| match c {
                ZoneCoordinate::Log => v.exp(),
                ZoneCoordinate::Linear { scale } => v * scale,
                ZoneCoordinate::Compliance => f64::NAN,
            })
            .collect();
        for b in &self.blocks {
            for (&p, v) in b.pos.iter().zip(b.to_k(x)?) {
                theta[p] = v;
            }
        }
        theta.iter().all(|v| v.is_finite()).then_some(theta)
    }

    /// x at the parameters θ, projected onto the box (the paper's start may have run a spring
    /// past it, towards 0 or rigid: the fit then starts on the bound); None where a coupled
    /// joint's matrix is not positive definite.
    fn to_x(&self, theta: &[f64]) -> Option<Vec<f64>> {
        let mut x: Vec<f64> = self
            .coords
            .iter()
            .zip(theta)
            .enumerate()
            .map(|(j, (c, &v))| {
                let x = match c {
                    ZoneCoordinate::Log => v.ln(),
                    ZoneCoordinate::Linear { scale } => v / scale,
                    ZoneCoordinate::Compliance => 0.0,
                };
                x.clamp(self.lo[j], self.hi[j])
            })
            .collect();
        for b in &self.blocks {
            for (&p, v) in b.pos.iter().zip(b.to_x(theta)?) {
                x[p] = v;
            }
        }
        Some(x)
    }

    /// Whether parameter j is on a bound of its box at x (a coupled joint's entries never are:
    /// their factor's bounds are named by [`ZoneResidual::bound_notes`]).
    fn at_bound(&self, x: &[f64], j: usize) -> bool {
        self.coords[j] != ZoneCoordinate::Compliance && (x[j] <= self.lo[j] || x[j] >= self.hi[j])
    }

    /// A note for each coupled joint whose compliance factor has a diagonal on its bound at x.
    fn bound_notes(&self, x: &[f64]) -> Vec<String> {
        self.blocks
            .iter()
            .filter(|b| b.on_bound(x))
            .map(|b| {
                format!(
                    "{}: a direction of the coupled matrix is at its rigid or soft limit (a diagonal of its \
                     compliance's Cholesky factor a factor {:e} from the start, its bound): the matrix's std there \
                     are not interior-point std",
                    self.m0.joints[b.joint].id,
                    params::SPRING_RANGE
                )
            })
            .collect()
    }

    /// [`evaluate`] at the parameters θ; with `in_compliance`, the coupled joints' columns in
    /// their compliance's entries (what [`ZoneResidual::chain`] takes), else in their stiffness
    /// entries (as the covariance reports them).
    fn point(&self, theta: &[f64], jacobian: bool, in_compliance: bool) -> Result<Option<Point>, Error> {
        let (k, p) = theta.split_at(self.nk);
        let blocks: &[ComplianceFactor] = if in_compliance { &self.blocks } else { &[] };
        evaluate(
            self.m0,
            self.extras,
            self.readings,
            self.L,
            k,
            p,
            jacobian,
            blocks,
            &self.solver,
        )
    }

    /// A = −∂r/∂x from the whitened J of [`ZoneResidual::point`] (∂h/∂p for a log or linear
    /// coordinate, ∂h/∂c for a coupled joint's compliance entries): J times ∂(p or c)/∂x.
    fn chain(&self, J: &Mat<f64>, x: &[f64], theta: &[f64]) -> Mat<f64> {
        let mut A = Mat::<f64>::from_fn(J.nrows(), J.ncols(), |i, j| match self.coords[j] {
            ZoneCoordinate::Log => J[(i, j)] * theta[j],
            ZoneCoordinate::Linear { scale } => J[(i, j)] * scale,
            ZoneCoordinate::Compliance => 0.0,
        });
        for b in &self.blocks {
            b.chain(J, x, &mut A);
        }
        A
    }
}

impl Residual for ZoneResidual<'_> {
    fn n_params(&self) -> usize {
        self.coords.len()
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (self.lo.clone(), self.hi.clone())
    }

    /// r = L⁻¹ (y − h(θ(x))) and A = −∂r/∂x = J ∂θ/∂x. A trial point whose model cannot be
    /// built or solved (a joint matrix not positive definite, a mechanism) is not admissible.
    fn evaluate(&self, x: &[f64], jacobian: bool) -> Result<Option<Evaluation>, Error> {
        let Some(theta) = self.to_theta(x) else {
            return Ok(None);
        };
        let p = match self.point(&theta, jacobian, true) {
            Ok(Some(p)) => p,
            Ok(None) | Err(Error::Frame(_) | Error::Joint(_)) => return Ok(None),
            Err(e) => return Err(e),
        };
        let r: Vec<f64> = p.r.col(0).iter().copied().collect();
        if !r.iter().all(|v| v.is_finite()) {
            return Ok(None);
        }
        Ok(Some((r, p.J.map(|J| self.chain(&J, x, &theta)))))
    }
}

/// Identify springs and, per branch, zone lengths (or offset vectors) and translational
/// springs (with `zm`) of every joint that is not `known`, from the model's values: the
/// paper's estimate of the springs first (fixed point, then Gauss-Newton), then
/// Levenberg-Marquardt on everything together (springs in ln k, zone lengths bounded to
/// [0, [`MAX_ZONE_FRACTION`] L] by a projected step with the active bounds held).
///
/// # Errors
///
/// - The errors of [`Structure::build`] on `model` and on the start model.
/// - [`JointError::FullUnsupported`](crate::joint::JointError::FullUnsupported) when the
///   model has a full joint.
/// - [`IdentifyError::NoOffsetsToIdentify`] or [`IdentifyError::NoZone`] when there is no
///   offset or no extra parameter to identify.
/// - The errors of [`covariance_factor`], [`Problem::with_factor`] and the paper's estimate
///   of the springs ([`identify`]).
/// - [`IdentifyError::TooFewReadings`] when there are no more readings than parameters.
/// - [`IdentifyError::InadmissibleStart`] or [`IdentifyError::InadmissibleEstimate`] when
///   the start or the end point is not admissible, [`IdentifyError::InvalidOption`] for a
///   driver tolerance out of range, a prior, or `refuse_undetermined` false (options of
///   [`identify`] this estimator does not take), and the errors of the driver and of the
///   covariance at the estimate.
pub fn identify_zone_with(
    model: &Model,
    readings: &[Reading],
    V: Option<Mat<f64>>,
    opts: &Options,
    zm: &ZoneModel,
) -> Result<ZoneEstimate, Error> {
    identify_zone_on(&Structure::build(model)?, readings, V, opts, zm)
}

/// Two options of [`identify`] that this estimator cannot honour, refused by name rather than
/// ignored: a prior (the maximum a-posteriori fit is the uncoupled springs' driver's) and
/// `refuse_undetermined` false (the zone fit's design check always refuses a combination the
/// readings cannot determine; reporting one is the driver's and the full joint's). (The
/// restarts are not run here either; the Python and command-line layers do not pass them.)
fn refuse_options(opts: &Options) -> Result<(), IdentifyError> {
    if let Some(p) = &opts.prior {
        return Err(IdentifyError::InvalidOption {
            option: "prior",
            value: format!("factor {}", crate::util::num(p.factor)),
            expected: "absent with a rigid zone (the rigid-zone estimator takes no prior; a prior applies to \
                       identify's uncoupled springs)",
        });
    }
    if !opts.refuse_undetermined {
        return Err(IdentifyError::InvalidOption {
            option: "refuse_undetermined",
            value: "false".into(),
            expected: "true with a rigid zone (the rigid-zone estimator always refuses a design it cannot \
                       determine; reporting one applies to identify's driver and full joints)",
        });
    }
    Ok(())
}

/// [`identify_zone_with`] on a built structure: every structure of the fit (the start's, each
/// trial point's) solves with `s`'s solver settings and context ([`Structure::with_solver`]).
///
/// # Errors
///
/// Those of [`identify_zone_with`], but for `s`'s own build.
pub fn identify_zone_on(
    s: &Structure,
    readings: &[Reading],
    V: Option<Mat<f64>>,
    opts: &Options,
    zm: &ZoneModel,
) -> Result<ZoneEstimate, Error> {
    let model = s.model();
    crate::joint::refuse_full(model, "the rigid-zone fit")?;
    refuse_options(opts)?;
    let (m0, extras, x0) = params::layout(model, zm);
    if zm.offsets && !extras.iter().any(|x| matches!(x, Extra::Offset { .. })) {
        return Err(IdentifyError::NoOffsetsToIdentify.into());
    }
    if extras.is_empty() {
        return Err(IdentifyError::NoZone.into());
    }
    let s0 = Structure::build(&m0)?.with_solver(s.solver());
    // V_m is checked and factored once: every evaluation below has the same readings.
    let L = covariance_factor(readings, V)?;
    let p0 = Problem::with_factor(&s0, readings, L.clone())?;
    // The springs-only start by the paper's iterations, as this estimator was calibrated with.
    let paper = Options {
        driver: false,
        progress: Default::default(),
        input_notes: vec![],
        ..opts.clone()
    };
    let start = identify(&p0, &s0.nominal_parameters(), &paper)?;
    let nk = start.values.len();
    let mut names = start.names.clone();
    names.extend(extras.iter().map(|x| s0.joints[x.joint()].qualified_name(&x.name())));
    if readings.len() <= names.len() {
        return Err(IdentifyError::TooFewReadings {
            readings: readings.len(),
            parameters: names.len(),
            remedy: "",
        }
        .into());
    }
    // The springs-only start's springs and the extras' start values, in the driver's
    // coordinates (onto the box: the paper's estimate may have run a spring past it).
    let res = ZoneResidual::new(&m0, &extras, readings, &L, &p0, &start.values, &x0)?;
    let theta0: Vec<f64> = start.values.iter().chain(&x0).copied().collect();
    let x_start = res.to_x(&theta0).ok_or(IdentifyError::InadmissibleStart)?;
    check_design(
        &m0,
        &extras,
        readings,
        &L,
        &p0.flatten(&s0.nominal_parameters()),
        &x0,
        &names,
        &s0.solver,
    )?;
    // The start evaluated with its errors: a model that cannot be built there is the caller's
    // to hear of, where a trial point's is only rejected.
    let theta_start = res.to_theta(&x_start).ok_or(IdentifyError::InadmissibleStart)?;
    res.point(&theta_start, false, true)?
        .ok_or(IdentifyError::InadmissibleStart)?;
    let mut notes = opts.input_notes.clone();
    notes.extend(start_notes(&start));
    // The estimator's one driver (identify::fit), on everything together.
    let dopts = opts.driver();
    dopts.validate()?;
    let (res, out, iterations, recentred) = drive(res, x_start, &dopts, &p0, &x0, &opts.progress)?;
    if recentred > 0 {
        notes.push(format!(
            "the coupled joints' coordinates were re-centred {recentred} time(s) (every {RECENTRE_EVERY} iterations)"
        ));
    }
    let converged = fit::converged_or_round_off(&out, iterations, &mut notes);
    notes.extend(res.bound_notes(&out.x));
    let theta = res.to_theta(&out.x).ok_or(IdentifyError::InadmissibleEstimate)?;
    let cur = res
        .point(&theta, true, false)?
        .ok_or(IdentifyError::InadmissibleEstimate)?;
    let bounded = Bookkeeping {
        positive: res.coords.iter().map(|c| *c == ZoneCoordinate::Log).collect(),
        at_bound: (0..out.x.len()).map(|j| res.at_bound(&out.x, j)).collect(),
    };
    let run = Run {
        converged,
        stop: out.reason,
        optimality: out.optimality,
        iterations,
    };
    let solver = res.solver.clone();
    finish(
        model, m0, extras, names, theta, cur, bounded, nk, run, notes, readings, L, &solver,
    )
}

/// The design's identifiability, checked as the plain estimator checks it: at the model's own
/// values `k_nom` and `x0` (the springs' start, before a spring can run to its bound, where its
/// ln-scaled column vanishes without the design being at fault), every parameter by its scale.
#[allow(clippy::too_many_arguments)]
fn check_design(
    m0: &Model,
    extras: &[Extra],
    readings: &[Reading],
    L: &Mat<f64>,
    k_nom: &[f64],
    x0: &[f64],
    names: &[String],
    solver: &SolverOptions,
) -> Result<(), Error> {
    let at =
        evaluate(m0, extras, readings, L, k_nom, x0, true, &[], solver)?.ok_or(IdentifyError::InadmissibleStart)?;
    let mut scale = at.scales.clone();
    scale.extend(extras.iter().zip(x0).map(|(x, &v)| x.scale(v)));
    covariance::check_identifiable(at.J.as_ref().expect("requested"), &scale, names)
}

/// The springs-alone start's notes that carry over: its iteration's, as such, and the springs
/// it left at their lower bound, named as where this fit started. (Its notes on its own point, a
/// spring's std withheld or a poorly determined direction, do not hold for the estimate this
/// fit ends at, which `finish` describes itself.)
fn start_notes(start: &super::Estimate) -> Vec<String> {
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
    notes
}

pub use super::factor::RECENTRE_EVERY;

/// The progress stage of the zone fit ([`Options::progress`]): the driver's iterations done of
/// the budget [`Options::max_iterations`], reported at the start, after each run of
/// [`RECENTRE_EVERY`] iterations, and as all done when the fit ends (converged or not). The
/// springs-alone start before it (the paper's iterations) reports nothing.
pub const PROGRESS_STAGE: &str = "rigid-zone fit iterations";

/// The driver from `x` within `opts.max_iterations`, in runs of [`RECENTRE_EVERY`] iterations
/// with the coupled joints re-centred between them (one run when there are none): the last
/// run's residual and outcome, the iterations in all, and the re-centrings.
fn drive<'a>(
    mut res: ZoneResidual<'a>,
    mut x: Vec<f64>,
    opts: &fit::DriverOptions,
    p0: &Problem<'_>,
    x0: &[f64],
    progress: &crate::progress::Progress,
) -> Result<(ZoneResidual<'a>, fit::Outcome, usize, usize), Error> {
    let (mut iterations, mut recentred) = (0, 0);
    progress.report(PROGRESS_STAGE, 0, opts.max_iterations);
    loop {
        let budget = opts.max_iterations - iterations;
        let run = fit::DriverOptions {
            max_iterations: if res.blocks.is_empty() {
                budget
            } else {
                budget.min(RECENTRE_EVERY)
            },
            ..opts.clone()
        };
        // The zone estimate keeps no iteration history: none is recorded.
        let out = fit::minimize(&res, &x, &run, iterations, &|_| Vec::new())?;
        iterations += out.iterations;
        if out.reason != fit::StopReason::MaxIterations || iterations >= opts.max_iterations {
            // The stage ends here, converged or not: all of the budget is done.
            progress.report(PROGRESS_STAGE, opts.max_iterations, opts.max_iterations);
            return Ok((res, out, iterations, recentred));
        }
        progress.report(PROGRESS_STAGE, iterations, opts.max_iterations);
        let theta = res.to_theta(&out.x).ok_or(IdentifyError::InadmissibleEstimate)?;
        res = ZoneResidual::new(res.m0, res.extras, res.readings, res.L, p0, &theta[..res.nk], x0)?;
        x = res.to_x(&theta).ok_or(IdentifyError::InadmissibleEstimate)?;
        recentred += 1;
    }
}

/// Per parameter at the end of the fit: whether it is positive (a spring, in ln p) and whether
/// it is on a bound of its box.
struct Bookkeeping {
    positive: Vec<bool>,
    at_bound: Vec<bool>,
}

/// How the driver's run ended.
struct Run {
    converged: bool,
    stop: fit::StopReason,
    optimality: f64,
    iterations: usize,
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
    bounded: Bookkeeping,
    nk: usize,
    run: Run,
    mut notes: Vec<String>,
    readings: &[Reading],
    L: Mat<f64>,
    solver: &SolverOptions,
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
    let s0 = Structure::build(&m0)?.with_solver(solver.clone());
    let p0 = Problem::with_factor(&s0, readings, L)?;
    let held = Held {
        names: &names,
        theta: &theta,
        bounded: &bounded,
        extras: &extras,
        p0: &p0,
        nk,
    };
    held.withhold(&mut std, &mut notes, model.joints.len());
    let mut fitted = params::apply(&m0, &extras, &theta[nk..]);
    for (ji, kv) in p0.split(&theta[..nk]).into_iter().enumerate() {
        if !fitted.joints[ji].known {
            fitted.joints[ji].parameters = kv;
        }
    }
    let dof = readings.len().saturating_sub(theta.len());
    if !poorly_determined.is_empty() {
        notes.push(poorly_determined_note(&names, &poorly_determined));
    }
    Ok(ZoneEstimate {
        names,
        values: theta,
        std,
        covariance,
        correlation,
        chi2: cur.chi2,
        dof,
        iterations: run.iterations,
        converged: run.converged,
        stop: run.stop,
        optimality: run.optimality,
        residuals: cur.r.col(0).iter().copied().collect(),
        condition,
        notes,
        poorly_determined,
        model: fitted,
    })
}

/// What decides which std the zone estimate withholds.
struct Held<'a> {
    names: &'a [String],
    theta: &'a [f64],
    bounded: &'a Bookkeeping,
    extras: &'a [Extra],
    /// The problem of the model at the start, for the springs' joints.
    p0: &'a Problem<'a>,
    /// Number of joint parameters (the extras follow them in θ).
    nk: usize,
}

impl Held<'_> {
    /// Withhold (None, with a note) the std of every parameter at its bound, and of every spring
    /// (rotational or translational) that ran to its lower bound: the plain estimate's
    /// criterion, below [`super::covariance::AT_BOUND`] of the median of its kind at its joint, a
    /// finding with no interior-point std.
    fn withhold(&self, std: &mut [Option<f64>], notes: &mut Vec<String>, n_joints: usize) {
        let (names, theta, nk) = (self.names, self.theta, self.nk);
        for j in 0..theta.len() {
            if self.bounded.at_bound[j] {
                std[j] = None;
                notes.push(format!(
                    "{} at its bound ({}): its std is not an interior-point std",
                    names[j], theta[j]
                ));
            }
        }
        for ji in 0..n_joints {
            for translational in [false, true] {
                let idx: Vec<usize> = (0..theta.len())
                    .filter(|&j| self.bounded.positive[j])
                    .filter(|&j| {
                        if j < nk {
                            !translational && self.p0.layout[j].0 == ji
                        } else {
                            translational && self.extras[j - nk].joint() == ji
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
    }
}

/// The note naming the poorly determined parameters.
fn poorly_determined_note(names: &[String], poorly_determined: &[usize]) -> String {
    format!(
        "poorly determined: {} (each in a direction of the information matrix whose std exceeds {:.0}% of the \
         parameter scales): more load cases at the joint's branch ends, or sensors",
        poorly_determined
            .iter()
            .map(|&i| names[i].as_str())
            .collect::<Vec<_>>()
            .join(", "),
        100.0 * super::covariance::POORLY_DETERMINED
    )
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
            let p = evaluate(
                &m0,
                &extras,
                &sim.readings,
                &L,
                &k,
                &x0,
                true,
                &[],
                &SolverOptions::default(),
            )
            .unwrap()
            .unwrap();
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
                    evaluate(
                        &m0,
                        &extras,
                        &sim.readings,
                        &L,
                        &t[..9],
                        &t[9..],
                        false,
                        &[],
                        &SolverOptions::default(),
                    )
                    .unwrap()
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
