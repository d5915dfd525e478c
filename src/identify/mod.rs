//! Weighted least-squares identification of joint parameters (paper section IV):
//! fixed-point iteration (Eqs. 6-10), Gauss-Newton with analytic sensitivities (Eq. 11),
//! the covariance of the estimates (Eq. 10), and the deterministic square solve of
//! section VI-A for comparison.
//!
//! Everything works on the condensed system: after [`Problem::new`] an iteration costs
//! only dense work on the retained DOFs, independent of the size of the full model.
//!
//! On exact readings (σ written as 5 % for the weighting) of a cube whose joint has one spring
//! twice as stiff as the others, the estimator, started at the nominal 1e4 N·m/rad, recovers
//! every spring to round-off and certifies its convergence:
//!
//! ```
//! use flexjoint::identify::{identify, Options, Problem};
//! use flexjoint::simulate::{simulate, SimulateOptions};
//! use flexjoint::{examples, Structure};
//!
//! let s = Structure::build(&examples::cube::cube())?;
//! let mut truth = s.nominal_parameters();
//! truth[0][4] = 2e4;
//! let opts = SimulateOptions { relative: 0.0, cases: Some(6), ..Default::default() };
//! let sim = simulate(&s, &truth, &s.sensor_set("joint")?, &opts)?;
//! let problem = Problem::new(&s, &sim.readings, Some(sim.V_m.clone()))?;
//! let est = identify(&problem, &s.nominal_parameters(), &Options::default())?;
//! assert!(est.converged && est.chi2 < 1e-8, "chi2 {}", est.chi2);
//! for (k, t) in est.values.iter().zip(&truth[0]) {
//!     assert!((k - t).abs() < 1e-6 * t, "{k} vs {t}");
//! }
//! # Ok::<(), flexjoint::Error>(())
//! ```
#![allow(non_snake_case)]

pub mod compliance;
pub mod covariance;
pub mod deterministic;
mod factor;
pub mod fit;
pub mod fixed_point;
pub mod gauss_newton;
pub mod result;
pub mod zone;

use crate::condense::{condense, Condensed};
use crate::frame::model::JointModelKind;
use crate::frame::{Readout, Structure};
use crate::io::Reading;
use crate::linalg::{dense_llt, dense_llt_checked};
use crate::Error;
use faer::linalg::solvers::Solve;
use faer::Mat;
use serde::Serialize;

pub use covariance::Estimate;
pub use deterministic::{deterministic, DeterministicEstimate};
pub use result::{Document, Estimator, Fit};

/// Errors of the estimator and its inputs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IdentifyError {
    /// No readings at all.
    #[error("no readings given")]
    NoReadings,
    /// A model without a flexible joint (nothing to identify).
    #[error("the model has no flexible joints: there are no parameters to identify")]
    NoParameters,
    /// No more readings than parameters (Eq. 9 needs redundancy).
    #[error(
        "{readings} readings for {parameters} parameters: the probabilistic method needs more readings than parameters{remedy}"
    )]
    TooFewReadings {
        /// How many readings were given.
        readings: usize,
        /// How many parameters the model has to identify.
        parameters: usize,
        /// What would make it work with this estimator (empty where nothing but more readings).
        remedy: &'static str,
    },
    /// A reading without σ, and no V_m to weight it.
    #[error("reading {index} ({label}, case '{case}') has no sigma and no covariance matrix was given")]
    MissingSigma {
        /// The reading's position in the readings given (from 0).
        index: usize,
        /// The reading's node and DOF.
        label: String,
        /// Its load case's name.
        case: String,
    },
    /// A reading whose σ is not positive and finite.
    #[error("reading {index}: {label} in case '{case}' has sigma = {}; a standard deviation must be positive and finite", crate::util::num(.value))]
    BadSigma {
        /// The reading's position in the readings given (from 0).
        index: usize,
        /// The reading's node and DOF.
        label: String,
        /// Its load case's name.
        case: String,
        /// The σ given.
        value: f64,
    },
    /// A reading whose value is NaN or infinite.
    #[error("reading {index}: {label} in case '{case}' has the non-finite value {value}")]
    NonFiniteReading {
        /// The reading's position in the readings given (from 0).
        index: usize,
        /// The reading's node and DOF.
        label: String,
        /// Its load case's name.
        case: String,
        /// The value given.
        value: f64,
    },
    /// A reading of a load case the model does not have.
    #[error("reading {index}: load case '{case}' is not in the model")]
    UnknownCase {
        /// The reading's position in the readings given (from 0).
        index: usize,
        /// Its load case's name.
        case: String,
    },
    /// The same DOF read twice in one case.
    #[error("reading {index}: {label} in case '{case}' is measured twice")]
    DuplicateReading {
        /// The reading's position in the readings given (from 0).
        index: usize,
        /// The reading's node and DOF.
        label: String,
        /// Its load case's name.
        case: String,
    },
    /// A V_m that is not one row and column per reading.
    #[error("covariance matrix is {rows}x{cols}, expected {n}x{n} (one row per reading)")]
    CovarianceShape {
        /// Rows of V_m given.
        rows: usize,
        /// Columns of V_m given.
        cols: usize,
        /// The number of readings.
        n: usize,
    },
    /// A V_m that is not positive definite.
    #[error("covariance matrix V_m is not positive definite (pivot {pivot} of {n})")]
    CovarianceNotPositiveDefinite {
        /// The Cholesky pivot at which V_m stopped being positive definite.
        pivot: usize,
        /// The size of V_m.
        n: usize,
    },
    /// A V_m that is not symmetric.
    #[error("covariance matrix V_m is not symmetric: V[{row}][{col}] = {upper:e} but V[{col}][{row}] = {lower:e} (relative asymmetry {asymmetry:.2e})")]
    CovarianceNotSymmetric {
        /// Row of the upper entry.
        row: usize,
        /// Column of the upper entry.
        col: usize,
        /// `V[row][col]`.
        upper: f64,
        /// `V[col][row]`.
        lower: f64,
        /// |upper − lower| relative to the larger of the two.
        asymmetry: f64,
    },
    /// A V_m with a NaN or infinite entry.
    #[error("covariance matrix V_m has a non-finite entry V[{row}][{col}] = {value}")]
    CovarianceNonFinite {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// The entry.
        value: f64,
    },
    /// A design whose information matrix is numerically singular (Eq. 10 cannot be formed).
    #[error("the data cannot determine {combination} (information-matrix eigenvalue ratio {ratio:.2e})")]
    NotIdentifiable {
        /// The combination of parameters the data cannot determine (the weakest eigenvector).
        combination: String,
        /// The smallest over the largest eigenvalue of the scaled information matrix.
        ratio: f64,
    },
    /// The rigid-zone fit asked of a model without a zone, offsets or kt to identify.
    #[error("no joint has a rigid zone, offsets or translational springs to identify (give `zone` lengths, or use the joint model rigid-zone)")]
    NoZone,
    /// Offsets to identify, but no joint with a zone or offsets to start from.
    #[error("offsets are to be identified, but no joint has a rigid zone or offsets to start from (use the joint model rigid-zone)")]
    NoOffsetsToIdentify,
    /// A full joint's compliance fit cannot start.
    #[error("full joint(s) {joints}: cannot start the fit: {reason}")]
    FullJointStart {
        /// The full joints concerned, by id.
        joints: String,
        /// Why the fit cannot start.
        reason: &'static str,
    },
    /// The fixed point (Eqs. 6-8) asked of readings that do not measure every retained DOF in every case.
    #[error("the fixed point (Eqs. 6-8) needs every retained DOF measured in every case: {reason}")]
    FixedPointNotApplicable {
        /// Which DOF or case is missing.
        reason: String,
    },
    /// A schedule name that is not one of [`Schedule::ALL`].
    #[error("schedule '{name}' is not one of combined, newton, fixed-point")]
    UnknownSchedule {
        /// The name given.
        name: String,
    },
    /// An estimator option out of its range.
    #[error("estimator option {option} = {value}: must be {expected}")]
    InvalidOption {
        /// The option's name.
        option: &'static str,
        /// The value given.
        value: String,
        /// The range it must be in.
        expected: &'static str,
    },
    /// The driver's start leaves the admissible set ([`fit::minimize`]).
    #[error("the estimator's start is not admissible (a joint matrix not positive definite)")]
    InadmissibleStart,
    /// The end point of a run is not admissible when evaluated again for its covariance.
    #[error("the estimate is not admissible on re-evaluation")]
    InadmissibleEstimate,
    /// A [`result::Fit`] (such as one read back from Python) whose parts disagree in length:
    /// its estimate, or its compliance entries (one per parameter too).
    #[error("result: {part}: {names} names, {values} values and {std} std for {parameters} parameters (one of each per parameter)")]
    ResultShape {
        /// `the estimate` or `the compliance entries`.
        part: &'static str,
        /// The parameters of the result (its names for the estimate).
        parameters: usize,
        /// Names in the result.
        names: usize,
        /// Values in the result.
        values: usize,
        /// Standard deviations in the result.
        std: usize,
    },
    /// A [`result::Fit`] matrix that is not one row and column per parameter.
    #[error("result: {matrix} is {rows}x{cols}, expected {n}x{n} (one row and column per parameter)")]
    ResultMatrixShape {
        /// `covariance`, `correlation` or `the compliance covariance`.
        matrix: &'static str,
        /// Its rows.
        rows: usize,
        /// Its columns (of the first row of another length).
        cols: usize,
        /// The number of parameters.
        n: usize,
    },
    /// A name in one of a [`result::Fit`]'s lists that is not one of its parameters.
    #[error("result: {list} names '{name}', which is not one of the result's parameters")]
    ResultUnknownName {
        /// `at_bound`, `not_determined` or `poorly_determined`.
        list: &'static str,
        /// The name that is not a parameter.
        name: String,
    },
    /// A [`result::Fit`] std withheld (None) for a parameter neither at a bound nor undetermined.
    #[error("result: the std of {name} is withheld, but {name} is neither in at_bound nor in not_determined")]
    ResultStdWithheld {
        /// The parameter.
        name: String,
    },
    /// A [`result::Fit`] covariance or correlation entry withheld (None) outside the rows and
    /// columns of a withheld std (the compliance covariance's: of a withheld compliance std).
    #[error("result: {matrix} entry ({row}, {col}) is withheld, but neither parameter's std is")]
    ResultEntryWithheld {
        /// `covariance`, `correlation` or `the compliance covariance`.
        matrix: &'static str,
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
    },
    /// A [`result::Fit`] read back from something that is not an object.
    #[error("result: expected the dict flexjoint.identify returns (a JSON object), got {found}")]
    ResultNotObject {
        /// What was given instead (a list, a number, ...).
        found: &'static str,
    },
    /// A [`result::Fit`] read back without one of [`result::REQUIRED_KEYS`].
    #[error("result: missing key(s) {keys} (expected the dict flexjoint.identify returns)")]
    ResultMissingKeys {
        /// The missing keys, comma-separated.
        keys: String,
    },
    /// A [`result::Fit`] read back with a key of the wrong type.
    #[error("result: {reason}")]
    ResultFormat {
        /// What the reader found wrong.
        reason: String,
    },
    /// A [`result::Fit`] parameter of a joint the model does not have ([`result::Fit::document`]).
    #[error("result: parameter '{name}' is not a parameter of a joint of model '{model}' (joints: {joints})")]
    ResultUnknownParameter {
        /// The parameter's name.
        name: String,
        /// The model's name.
        model: String,
        /// The model's joints, comma-separated.
        joints: String,
    },
}

/// Iteration schedule (Fig. 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Schedule {
    /// `fixed_point_steps` fixed-point iterations, then Gauss-Newton (the paper's choice).
    Combined,
    /// Gauss-Newton (Eq. 11) from the start.
    Newton,
    /// The fixed point (Eqs. 6-8) alone, without the driver.
    FixedPoint,
}

impl Schedule {
    /// Every schedule, in the order the documentation lists them.
    pub const ALL: [Schedule; 3] = [Schedule::Combined, Schedule::Newton, Schedule::FixedPoint];

    /// The name the bindings and the command line use.
    pub fn name(self) -> &'static str {
        match self {
            Schedule::Combined => "combined",
            Schedule::Newton => "newton",
            Schedule::FixedPoint => "fixed-point",
        }
    }
}

impl std::str::FromStr for Schedule {
    type Err = IdentifyError;
    /// [`Schedule::name`]; `fixed_point` is accepted for `fixed-point`.
    fn from_str(s: &str) -> Result<Self, IdentifyError> {
        let name = if s == "fixed_point" { "fixed-point" } else { s };
        Schedule::ALL
            .into_iter()
            .find(|x| x.name() == name)
            .ok_or_else(|| IdentifyError::UnknownSchedule { name: s.to_string() })
    }
}

/// Estimator options with the paper's defaults.
#[derive(Debug, Clone)]
pub struct Options {
    /// The paper's first stage ([`Schedule`]; default [`Schedule::Combined`]).
    pub schedule: Schedule,
    /// Fixed-point steps before switching to Newton in the combined schedule (paper: 3).
    pub fixed_point_steps: usize,
    /// The iteration budget ([`default_max_iterations`]).
    pub max_iterations: usize,
    /// Converged when every relative parameter step is below this...
    pub step_tol: f64,
    /// ...or the relative change of the objective is below this.
    pub objective_tol: f64,
    /// Halve a Gauss-Newton step that raises the objective or leaves the admissible set
    /// (default). `false` runs Eq. 11 as the paper writes it: every full step is taken, and a
    /// step to a non-positive spring ends the run without convergence.
    pub damped: bool,
    /// A log-normal prior on every uncoupled spring around the model's nominal value
    /// ([`fit::Prior`]): the maximum a-posteriori estimate and its posterior covariance.
    pub prior: Option<fit::Prior>,
    /// The trust-region driver's certificate ([`fit::DriverOptions`]): projected gradient...
    pub gradient_tol: f64,
    /// ...and predicted decrease, both relative to max(1, χ²).
    pub decrease_tol: f64,
    /// Restarts along poorly determined directions after the first run ([`RESTART_SD`]).
    pub restarts: usize,
    /// Refuse a design whose information matrix at the start is numerically singular
    /// ([`covariance::check_identifiable`]; the default). `false` (the diagnosis' baseline and
    /// refits, except with a full joint) fits
    /// what the readings determine and names the rest in `not_determined`; it needs the driver
    /// (the combined or Newton schedule, damped), or a full joint (whose compliance fit always
    /// runs on it; `covariance::finish`: the pseudo-inverse on the determined directions).
    pub refuse_undetermined: bool,
    /// Finish with the trust-region driver (the default). `false` runs the paper's iterations
    /// (fixed point, then Gauss-Newton halved until it lowers χ², or undamped with `damped:
    /// false`), as the rigid-zone estimator's first stage does: its springs-only start was
    /// calibrated on them, and the zone fit finishes the job.
    pub driver: bool,
    /// The driver's progress ([`crate::progress`]): stage "trust-region driver" (0 then 1 of 1:
    /// the first run) and, when there are restart points, "restarts" (done of the points found,
    /// each tried or skipped). None by default: nothing reported and nothing spent. The other
    /// estimators (the paper's iterations, the compliance and rigid-zone ones) report nothing.
    pub progress: crate::progress::Progress,
    /// The readings' own notes ([`crate::io::Measurements::notes`], such as the fallback to a
    /// diagonal V_m), first in the estimate's notes (the plain and the rigid-zone estimator).
    pub input_notes: Vec<String>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            schedule: Schedule::Combined,
            fixed_point_steps: 3,
            max_iterations: 100,
            step_tol: 1e-9,
            objective_tol: 1e-14,
            damped: true,
            prior: None,
            gradient_tol: fit::DriverOptions::default().gradient_tol,
            decrease_tol: fit::DriverOptions::default().decrease_tol,
            restarts: 2,
            refuse_undetermined: true,
            driver: true,
            progress: crate::progress::Progress::default(),
            input_notes: vec![],
        }
    }
}

impl Options {
    /// Every option in its domain: positive finite tolerances, a prior factor above 1
    /// (`max_iterations` 0 is the estimate at the start). The core's check: a Rust caller gets
    /// the errors a Python one does.
    ///
    /// # Errors
    ///
    /// [`IdentifyError::InvalidOption`] naming the first option out of its domain: a tolerance
    /// of the options or of the driver that is not positive and finite, or a prior factor that is
    /// not finite and above 1.
    pub fn validate(&self) -> Result<(), IdentifyError> {
        for (option, v) in [("step_tol", self.step_tol), ("objective_tol", self.objective_tol)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(IdentifyError::InvalidOption {
                    option,
                    value: crate::util::num(v).to_string(),
                    expected: "positive and finite",
                });
            }
        }
        self.driver().validate()?;
        if let Some(p) = &self.prior {
            p.validate()?;
        }
        Ok(())
    }

    /// The trust-region driver's options.
    pub fn driver(&self) -> fit::DriverOptions {
        fit::DriverOptions {
            max_iterations: self.max_iterations,
            gradient_tol: self.gradient_tol,
            decrease_tol: self.decrease_tol,
            progress: None,
        }
    }
}

/// A free direction of the estimate whose std in the estimator's coordinates (ln k for a
/// spring) exceeds this is restarted along: χ² is too flat there for the first run's end to be
/// trusted as the global minimum along it.
pub const RESTART_SD: f64 = 1.0;

/// A coordinate that ends farther than this from the nominal value (in ln k: a factor 20) is put
/// back at the nominal value by the first restart (`restart_points`).
pub const RESTART_FAR: f64 = 3.0;

/// How far a restart starts along a poorly determined direction, in the estimator's
/// coordinates (ln k: a factor e² ≈ 7.4), or two prior std with a prior.
pub const RESTART_STEP: f64 = 2.0;

/// A restart first runs to a loose stop — the scaled projected gradient at most
/// [`RESTART_SCOUT_GRADIENT`] and a predicted Gauss-Newton decrease of at most
/// [`RESTART_SCOUT_DECREASE`] · max(1, χ²) — and is finished to the certificate only if it ends
/// below the best point so far. A restart that ends in the first run's basin (most do) is then
/// dropped without the walk along the flat tails that the certificate needs, which was most of
/// the restarts' iterations (72 → 41 per call on the realistic car layouts, docs/benchmarks.md).
/// A looser gradient (1e-3) stopped a restart before it left a flat start in 1 of the 4 of 481
/// redraws where restarts matter, 0.044 short of the full restarts' χ².
pub const RESTART_SCOUT_GRADIENT: f64 = 1e-4;

/// See [`RESTART_SCOUT_GRADIENT`].
pub const RESTART_SCOUT_DECREASE: f64 = 1e-5;

/// The iteration limit when the caller gives none (the bindings, the command line): the
/// compliance estimator's [`compliance::MAX_ITERATIONS`] for a model with a full joint, else
/// [`Options::default`]'s.
pub fn default_max_iterations(s: &Structure) -> usize {
    if s.joints.iter().any(|j| j.model.kind == JointModelKind::Full) {
        compliance::MAX_ITERATIONS
    } else {
        Options::default().max_iterations
    }
}

/// Readings mapped onto a condensed system, with their whitening factor.
#[derive(Debug)]
pub struct Problem<'a> {
    /// The structure the readings are of.
    pub s: &'a Structure,
    /// Its condensation onto the measured and joint DOFs (Eqs. 3-5).
    pub c: Condensed,
    /// Per reading: (column in `cases`, what it reads over the retained DOFs): one retained
    /// index with coefficient 1, or a combination for a translation at a full joint's branch
    /// end ([`crate::frame::Readout`]).
    pub index: Vec<(usize, Readout)>,
    /// Model load-case indices used, in order.
    pub cases: Vec<usize>,
    /// Readings corrected by the model's measurement model ((y − bias)/gain).
    pub y: Vec<f64>,
    /// Lower Cholesky factor L of V_m = L Lᵀ.
    pub L: Mat<f64>,
    /// The readings, as given.
    pub readings: Vec<Reading>,
    /// Flat parameter layout: (joint, local parameter index).
    pub layout: Vec<(usize, usize)>,
    /// Parameter names `<joint id>.<name>`, in `layout`'s order.
    pub names: Vec<String>,
}

impl<'a> Problem<'a> {
    /// Map readings to the structure, condense onto the measured plus joint DOFs, and
    /// factor V_m (`None`: diagonal from each reading's sigma).
    ///
    /// # Errors
    ///
    /// The errors of [`covariance_factor`] and of [`Problem::with_factor`].
    pub fn new(s: &'a Structure, readings: &[Reading], V_m: Option<Mat<f64>>) -> Result<Problem<'a>, Error> {
        let L = covariance_factor(readings, V_m)?;
        Problem::with_factor(s, readings, L)
    }

    /// As [`Problem::new`] with the Cholesky factor of V_m already computed by
    /// [`covariance_factor`] for these readings: a caller that builds many problems on the
    /// same readings (the diagnosis' refits, the zone estimator) factors V_m once.
    ///
    /// # Errors
    ///
    /// - [`IdentifyError::NoReadings`] when `readings` is empty, and
    ///   [`IdentifyError::CovarianceShape`] when `L` is not n x n.
    /// - The [`FrameError`](crate::frame::FrameError) of
    ///   [`Structure::readout`](crate::Structure::readout) for a reading that is not a DOF of the
    ///   structure, and [`FrameError::FixedDof`](crate::frame::FrameError::FixedDof) for one that
    ///   reads a supported DOF.
    /// - [`IdentifyError::UnknownCase`] for a load case the model does not have, and
    ///   [`IdentifyError::DuplicateReading`] for a (case, label) read twice.
    /// - [`IdentifyError::NonFiniteReading`] for a reading whose value is not finite.
    /// - The errors of [`condense`] onto the measured and joint DOFs.
    /// - [`NumericalError::Overflow`](crate::NumericalError::Overflow) when a corrected reading
    ///   squared over its variance, or their sum, is not finite.
    pub fn with_factor(s: &'a Structure, readings: &[Reading], L: Mat<f64>) -> Result<Problem<'a>, Error> {
        if readings.is_empty() {
            return Err(IdentifyError::NoReadings.into());
        }
        let n = readings.len();
        if L.nrows() != n || L.ncols() != n {
            return Err(IdentifyError::CovarianceShape {
                rows: L.nrows(),
                cols: L.ncols(),
                n,
            }
            .into());
        }
        let Mapped { dofs, case_of, cases } = map_readings(s, readings)?;
        let (y, L) = corrected(s, readings, &dofs, L)?;
        let measured: Vec<usize> = dofs.iter().flat_map(|g| g.terms.iter().map(|&(d, _)| d)).collect();
        let mut c = condense(s, &measured)?;
        // Keep only the measured cases in F_R.
        let F_R = Mat::<f64>::from_fn(c.n_retained(), cases.len(), |a, j| c.F_R[(a, cases[j])]);
        c.F_R = F_R;
        let pos: std::collections::HashMap<usize, usize> =
            c.retained.iter().enumerate().map(|(a, &g)| (g, a)).collect();
        let index = dofs
            .iter()
            .zip(&case_of)
            .map(|(g, &col)| (col, g.renumber(|d| pos[&d])))
            .collect();
        let (layout, names) = parameter_layout(s);
        let problem = Problem {
            s,
            c,
            index,
            cases,
            y,
            L,
            readings: readings.to_vec(),
            layout,
            names,
        };
        problem.check_representable()?;
        Ok(problem)
    }

    /// Readings scaled by their standard deviations, and their squares (chi-square is a sum
    /// of them), must be representable.
    fn check_representable(&self) -> Result<(), Error> {
        let n = self.readings.len();
        let yw = self.whiten(Mat::<f64>::from_fn(n, 1, |i, _| self.y[i]));
        let mut sum = 0.0;
        for (i, r) in self.readings.iter().enumerate() {
            let sq = yw[(i, 0)] * yw[(i, 0)];
            crate::error::finite_or_overflow(
                || format!("reading {i} ({}, case '{}') squared over its variance", r.label, r.case),
                sq,
            )?;
            sum += sq;
        }
        crate::error::finite_or_overflow(|| "the sum of the readings squared over their variances".into(), sum)?;
        Ok(())
    }

    /// The number of parameters (the length of `layout`).
    pub fn n_params(&self) -> usize {
        self.layout.len()
    }

    /// The number of readings.
    pub fn n_readings(&self) -> usize {
        self.y.len()
    }

    /// Flat vector -> one vector per joint (a known joint at its given parameters).
    pub fn split(&self, k: &[f64]) -> Vec<Vec<f64>> {
        split_flat(self.s, &self.layout, k)
    }

    /// The flat parameter vector (in `layout`'s order) of per-joint parameters: the inverse
    /// of [`Problem::split`] on the joints that are identified.
    pub fn flatten(&self, params: &[Vec<f64>]) -> Vec<f64> {
        self.layout.iter().map(|&(ji, pi)| params[ji][pi]).collect()
    }

    /// Parameter scales for conditioning and relative steps: |k_p|, floored at 1e-2 of the
    /// largest |k| of the same joint (coupled off-diagonal terms may pass through zero).
    ///
    /// A full joint's entries mix units (N/m, N, N·m/rad), so its scales are √(K_ii K_jj)
    /// instead ([`crate::joint::full::entry_scales`]).
    pub fn scales(&self, k: &[f64]) -> Vec<f64> {
        parameter_scales(self.s, &self.layout, k)
    }

    /// Largest step relative to the parameter scales.
    pub fn relative_step(&self, from: &[f64], to: &[f64]) -> f64 {
        let sc = self.scales(from);
        from.iter()
            .zip(to)
            .zip(&sc)
            .map(|((a, b), s)| ((b - a) / s).abs())
            .fold(0.0, f64::max)
    }

    /// Whether a flat parameter vector is admissible (positive springs, SPD coupled matrices).
    pub fn admissible(&self, k: &[f64]) -> bool {
        self.s.check_parameters(&self.split(k)).is_ok()
    }

    /// Apply L⁻¹ to a column vector or matrix with one row per reading.
    pub fn whiten(&self, mut M: Mat<f64>) -> Mat<f64> {
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(self.L.as_ref(), M.as_mut(), faer::Par::Seq);
        M
    }

    /// Gather a retained x cases matrix into reading order.
    pub fn gather(&self, U: &Mat<f64>) -> Vec<f64> {
        self.index.iter().map(|(col, r)| r.eval(|a| U[(a, *col)])).collect()
    }

    /// G_p scattered onto retained DOFs, as (retained indices, 3n x 3n block).
    fn G_retained(&self, p: usize) -> (&[Option<usize>], &Mat<f64>) {
        let (ji, pi) = self.layout[p];
        (&self.c.joints[ji].dofs, &self.s.joints[ji].model.G[pi])
    }

    /// (G_p U) for a retained x cases matrix U.
    pub fn G_times(&self, p: usize, U: &Mat<f64>) -> Mat<f64> {
        let (dofs, G) = self.G_retained(p);
        let mut out = Mat::<f64>::zeros(U.nrows(), U.ncols());
        for (a, ra) in dofs.iter().enumerate() {
            let Some(ra) = *ra else { continue };
            for (b, rb) in dofs.iter().enumerate() {
                let Some(rb) = *rb else { continue };
                let g = G[(a, b)];
                if g != 0.0 {
                    for c in 0..U.ncols() {
                        out[(ra, c)] += g * U[(rb, c)];
                    }
                }
            }
        }
        out
    }

    /// Model response h(k) (reading order), the Jacobian dh/dk (Eq. 11,
    /// dU/dk_p = −K⁻¹ G_p U, no finite differences), both unwhitened.
    ///
    /// # Errors
    ///
    /// [`FrameError::Mechanism`](crate::frame::FrameError::Mechanism) when K_R + K_J(k) has no
    /// Cholesky factor.
    pub fn response_and_jacobian(&self, k: &[f64], with_jacobian: bool) -> Result<(Vec<f64>, Option<Mat<f64>>), Error> {
        let (llt, U) = self.factor_and_solve(k)?;
        let h = self.gather(&U);
        if !with_jacobian {
            return Ok((h, None));
        }
        let measured = self.measured_retained();
        if measured.len() < self.n_params() {
            return Ok((h, Some(self.jacobian_adjoint(&llt, &U, &measured))));
        }
        let mut J = Mat::<f64>::zeros(self.n_readings(), self.n_params());
        for p in 0..self.n_params() {
            self.set_dh_dk(&mut J, p, &llt, &U);
        }
        Ok((h, Some(J)))
    }

    /// The retained indices the readings measure, sorted, each once.
    fn measured_retained(&self) -> Vec<usize> {
        let mut m: Vec<usize> = self
            .index
            .iter()
            .flat_map(|(_, r)| r.terms.iter().map(|&(a, _)| a))
            .collect();
        m.sort_unstable();
        m.dedup();
        m
    }

    /// Eq. 11's Jacobian by the adjoint: K is symmetric, so the reading at retained DOF a of
    /// −K⁻¹ G_p u is −z_aᵀ G_p u with z_a = K⁻¹ e_a. One solve per measured DOF instead of one
    /// per parameter and load case, and G_p touches only its joint's 3n DOFs: a model with
    /// hundreds of joints (`joint::select::with_joints`) and a few dozen gauges costs a few
    /// dozen solves per Jacobian. Used where fewer DOFs are measured than parameters; the
    /// forward form ([`Problem::set_dh_dk`]) elsewhere.
    fn jacobian_adjoint(&self, llt: &faer::linalg::solvers::Llt<f64>, U: &Mat<f64>, measured: &[usize]) -> Mat<f64> {
        let mut Z = Mat::<f64>::zeros(U.nrows(), measured.len());
        for (c, &a) in measured.iter().enumerate() {
            Z[(a, c)] = 1.0;
        }
        llt.solve_in_place(Z.as_mut());
        // Each reading's terms as (column of Z, coefficient): a combination reads Σ c z_a.
        let slots: Vec<Vec<(usize, f64)>> = self
            .index
            .iter()
            .map(|(_, r)| {
                r.terms
                    .iter()
                    .map(|&(a, c)| {
                        let slot = measured
                            .binary_search(&a)
                            .expect("measured_retained holds every reading's DOF");
                        (slot, c)
                    })
                    .collect()
            })
            .collect();
        let mut J = Mat::<f64>::zeros(self.n_readings(), self.n_params());
        for p in 0..self.n_params() {
            let (dofs, G) = self.G_retained(p);
            let idx: Vec<(usize, usize)> = dofs.iter().enumerate().filter_map(|(l, d)| d.map(|r| (l, r))).collect();
            for (i, (col, _)) in self.index.iter().enumerate() {
                let mut v = 0.0;
                for &(la, ra) in &idx {
                    let z: f64 = slots[i].iter().map(|&(slot, c)| c * Z[(ra, slot)]).sum();
                    if z == 0.0 {
                        continue;
                    }
                    let gu: f64 = idx.iter().map(|&(lb, rb)| G[(la, lb)] * U[(rb, *col)]).sum();
                    v += z * gu;
                }
                J[(i, p)] = -v;
            }
        }
        J
    }

    /// K_R + K_J(k) factored (a singular one is the named mechanism) and U_R for every load
    /// case (Eq. 4).
    pub(crate) fn factor_and_solve(&self, k: &[f64]) -> Result<(faer::linalg::solvers::Llt<f64>, Mat<f64>), Error> {
        let params = self.split(k);
        let K = self.c.K_overall(self.s, &params);
        let llt = dense_llt_checked(K.as_ref()).map_err(|e| Error::from(self.s.mechanism(self.c.retained[e.index])))?;
        let U = llt.solve(self.c.F_R.as_ref());
        Ok((llt, U))
    }

    /// Column `p` of J = dh/dk from the factored K and U: −K⁻¹ G_p U in reading order (Eq. 11).
    pub(crate) fn set_dh_dk(&self, J: &mut Mat<f64>, p: usize, llt: &faer::linalg::solvers::Llt<f64>, U: &Mat<f64>) {
        let dU = llt.solve(self.G_times(p, U).as_ref());
        for (i, v) in self.gather(&dU).into_iter().enumerate() {
            J[(i, p)] = -v;
        }
    }

    /// Whitened residual r = L⁻¹(y − h).
    pub fn whitened_residual(&self, h: &[f64]) -> Mat<f64> {
        let r = Mat::<f64>::from_fn(self.n_readings(), 1, |i, _| self.y[i] - h[i]);
        self.whiten(r)
    }
}

/// What [`map_readings`] finds: per reading its readout over the structure's DOFs and its
/// column in `cases`, and the model load-case indices read, in order of first reading.
struct Mapped {
    dofs: Vec<Readout>,
    case_of: Vec<usize>,
    cases: Vec<usize>,
}

/// Each reading's DOFs and load case, checked: a label the structure cannot read, a supported
/// DOF, an unknown case or one reading twice in one case ([`crate::frame::Structure::reading_key`]) is an
/// error naming the reading.
fn map_readings(s: &Structure, readings: &[Reading]) -> Result<Mapped, Error> {
    let (mut dofs, mut case_of, mut cases) = (vec![], vec![], vec![]);
    let mut seen = std::collections::HashSet::new();
    for (i, r) in readings.iter().enumerate() {
        let g = s.readout(&format!("reading {i}"), &r.label)?;
        if let Some(&(d, _)) = g.terms.iter().find(|&&(d, _)| s.fixed[d]) {
            // Named by the reading, as every other reading error is (the CSV reader's callers
            // put the file and line in front of "reading N").
            return Err(crate::frame::FrameError::FixedDof {
                label: format!("reading {i}: {}", s.labels[d]),
                role: "measured (the model holds it at 0; to read a support's give, model it as a spring)",
            }
            .into());
        }
        let ci = s
            .case_names
            .iter()
            .position(|c| *c == r.case)
            .ok_or_else(|| IdentifyError::UnknownCase {
                index: i,
                case: r.case.clone(),
            })?;
        let key = s.reading_key(&r.label, &g);
        if !seen.insert((ci, key)) {
            return Err(IdentifyError::DuplicateReading {
                index: i,
                label: r.label.to_string(),
                case: r.case.clone(),
            }
            .into());
        }
        let col = match cases.iter().position(|&c| c == ci) {
            Some(p) => p,
            None => {
                cases.push(ci);
                cases.len() - 1
            }
        };
        dofs.push(g);
        case_of.push(col);
    }
    Ok(Mapped { dofs, case_of, cases })
}

/// The readings through the model's measurement model y = g·u + b: (y − b)/g, with the factor
/// D⁻¹ L of their covariance D⁻¹ V D⁻¹ (D = diag(g)); χ² is unchanged by the change of
/// variables. A non-finite reading is an error, checked here in the core so that a Rust caller
/// gets the error the CSV reader gives.
fn corrected(
    s: &Structure,
    readings: &[Reading],
    dofs: &[Readout],
    mut L: Mat<f64>,
) -> Result<(Vec<f64>, Mat<f64>), Error> {
    if let Some((i, r)) = readings.iter().enumerate().find(|(_, r)| !r.value.is_finite()) {
        return Err(IdentifyError::NonFiniteReading {
            index: i,
            label: r.label.to_string(),
            case: r.case.clone(),
            value: r.value,
        }
        .into());
    }
    let n = readings.len();
    let mut y: Vec<f64> = readings.iter().map(|r| r.value).collect();
    for (i, g) in dofs.iter().enumerate() {
        // A correction belongs to a label that is one DOF (a combination cannot carry one:
        // the model's corrections are resolved by `Structure::dof_of`).
        if let Some(&(gain, bias)) = g.as_single().and_then(|g| s.corrections.get(&g)) {
            y[i] = (y[i] - bias) / gain;
            for j in 0..n {
                L[(i, j)] /= gain;
            }
        }
    }
    Ok((y, L))
}

/// [`Problem::split`] for any `layout` of `s`'s parameters (a flat vector in its order).
fn split_flat(s: &Structure, layout: &[(usize, usize)], k: &[f64]) -> Vec<Vec<f64>> {
    let mut out: Vec<Vec<f64>> = s
        .joints
        .iter()
        .zip(&s.model.joints)
        .map(|(j, spec)| {
            if spec.known {
                j.nominal.clone()
            } else {
                vec![0.0; j.model.n_params()]
            }
        })
        .collect();
    for (&(ji, pi), &v) in layout.iter().zip(k) {
        out[ji][pi] = v;
    }
    out
}

/// [`Problem::scales`] for any `layout` of `s`'s parameters: what the test design uses where
/// it needs the estimator's scales without its condensed problem.
pub(crate) fn parameter_scales(s: &Structure, layout: &[(usize, usize)], k: &[f64]) -> Vec<f64> {
    let mut big = vec![0.0f64; s.joints.len()];
    for (&(ji, _), v) in layout.iter().zip(k) {
        big[ji] = big[ji].max(v.abs());
    }
    let params = split_flat(s, layout, k);
    let full: Vec<Option<Vec<f64>>> = s
        .joints
        .iter()
        .zip(&params)
        .map(|(j, kj)| {
            (j.model.kind == crate::frame::model::JointModelKind::Full)
                .then(|| crate::joint::full::entry_scales(j.model.n_branches, kj))
        })
        .collect();
    layout
        .iter()
        .zip(k)
        .map(|(&(ji, pi), v)| match &full[ji] {
            Some(sc) => sc[pi].max(1e-300),
            None => v.abs().max(1e-2 * big[ji]).max(1e-300),
        })
        .collect()
}

/// The flat parameter layout (joint, local parameter index) and names `<joint id>.<name>` of
/// the joints identified: known joints keep their parameters (see [`Problem::split`]).
pub(crate) fn parameter_layout(s: &Structure) -> (Vec<(usize, usize)>, Vec<String>) {
    let mut layout = vec![];
    let mut names = vec![];
    for (ji, j) in s.joints.iter().enumerate().filter(|(ji, _)| !s.model.joints[*ji].known) {
        for (pi, nm) in j.model.names.iter().enumerate() {
            layout.push((ji, pi));
            names.push(j.qualified_name(nm));
        }
    }
    (layout, names)
}

/// The lower Cholesky factor L of the readings' covariance V_m = L Lᵀ (the whitening of
/// Eq. 9's weighted least squares), after checking V_m's shape, finiteness and symmetry;
/// `None` builds the diagonal from each reading's sigma.
///
/// # Errors
///
/// - [`IdentifyError::NoReadings`] when `readings` is empty.
/// - With `V_m`: [`IdentifyError::CovarianceShape`] when it is not n x n, and the errors of
///   [`check_covariance`].
/// - Without: [`IdentifyError::MissingSigma`] for a reading without sigma, and
///   [`IdentifyError::BadSigma`] for one that is not positive and finite.
/// - [`IdentifyError::CovarianceNotPositiveDefinite`] when V_m has no Cholesky factor.
pub fn covariance_factor(readings: &[Reading], V_m: Option<Mat<f64>>) -> Result<Mat<f64>, Error> {
    if readings.is_empty() {
        return Err(IdentifyError::NoReadings.into());
    }
    let n = readings.len();
    let V = match V_m {
        Some(V) => {
            if V.nrows() != n || V.ncols() != n {
                return Err(IdentifyError::CovarianceShape {
                    rows: V.nrows(),
                    cols: V.ncols(),
                    n,
                }
                .into());
            }
            check_covariance(V.as_ref())?;
            V
        }
        None => {
            let mut V = Mat::<f64>::zeros(n, n);
            for (i, r) in readings.iter().enumerate() {
                let sg = r.sigma.ok_or_else(|| IdentifyError::MissingSigma {
                    index: i,
                    label: r.label.to_string(),
                    case: r.case.clone(),
                })?;
                if !(sg.is_finite() && sg > 0.0) {
                    return Err(IdentifyError::BadSigma {
                        index: i,
                        label: r.label.to_string(),
                        case: r.case.clone(),
                        value: sg,
                    }
                    .into());
                }
                V[(i, i)] = sg * sg;
            }
            V
        }
    };
    Ok(dense_llt(V.as_ref())
        .map_err(|e| IdentifyError::CovarianceNotPositiveDefinite { pivot: e.index, n })?
        .L()
        .to_owned())
}

/// A finite, symmetric V_m (a relative asymmetry above 1e-12 is refused, naming the
/// worst entry pair); positive definiteness is checked by its Cholesky factor.
///
/// # Errors
///
/// [`IdentifyError::CovarianceNonFinite`] for an entry that is not finite, and
/// [`IdentifyError::CovarianceNotSymmetric`] naming the worst pair when the relative
/// asymmetry exceeds 1e-12.
pub fn check_covariance(V: faer::MatRef<'_, f64>) -> Result<(), IdentifyError> {
    let n = V.nrows();
    let mut scale = 0.0f64;
    for j in 0..n {
        for i in 0..n {
            let v = V[(i, j)];
            if !v.is_finite() {
                return Err(IdentifyError::CovarianceNonFinite {
                    row: i,
                    col: j,
                    value: v,
                });
            }
            scale = scale.max(v.abs());
        }
    }
    let mut worst = (0.0f64, 0, 0);
    for j in 0..n {
        for i in 0..j {
            let d = (V[(i, j)] - V[(j, i)]).abs();
            if d > worst.0 {
                worst = (d, i, j);
            }
        }
    }
    let asymmetry = if scale > 0.0 { worst.0 / scale } else { 0.0 };
    if asymmetry > 1e-12 {
        let (_, i, j) = worst;
        return Err(IdentifyError::CovarianceNotSymmetric {
            row: i,
            col: j,
            upper: V[(i, j)],
            lower: V[(j, i)],
            asymmetry,
        });
    }
    Ok(())
}

/// A model that is a mechanism (no supports, or only translations fixed) has a singular
/// stiffness for every admissible joint parameter set: refuse it before the condensed
/// estimator could return round-off as an estimate, with the same named
/// [`crate::frame::FrameError::Mechanism`] as `solve`. The test runs on the condensed system
/// (Eq. 4, r x r): K_CC does not depend on the joint parameters and was factored when the
/// problem was set up, so K(k) is positive definite exactly when K_R + K_J(k) is (Schur
/// complement), and its dense Cholesky with the relative pivot test says so in O(r³) instead
/// of a second sparse factorization of the whole model.
///
/// # Errors
///
/// The errors of [`Condensed::solve`](crate::condense::Condensed::solve): invalid `params`,
/// or [`FrameError::Mechanism`](crate::frame::FrameError::Mechanism).
pub fn check_not_mechanism(problem: &Problem<'_>, params: &[Vec<f64>]) -> Result<(), Error> {
    problem.c.solve(problem.s, params).map(|_| ())
}

/// Run the estimator from `initial` (one vector per joint) with `opts`.
///
/// The combined schedule (the paper's, Fig. 2) runs `fixed_point_steps` fixed-point
/// iterations (Eqs. 6-10) where every retained DOF is measured, then finishes with the
/// bounded trust-region driver ([`fit::minimize`]) from the best point so far, and restarts it
/// along poorly determined directions ([`RESTART_SD`]). `Schedule::Newton` runs the driver
/// alone. `Schedule::FixedPoint` and `damped: false` (Eq. 11 undamped, as the paper writes it)
/// run the paper's iterations without the driver.
///
/// # Errors
///
/// - The errors of [`Options::validate`] and of
///   [`Structure::check_parameters`](crate::Structure::check_parameters) for `initial`.
/// - [`IdentifyError::NoParameters`] when there is no parameter, and
///   [`IdentifyError::TooFewReadings`] when, without a prior, there are no more readings than
///   parameters.
/// - The errors of [`check_not_mechanism`], and
///   [`IdentifyError::NotIdentifiable`] ([`covariance::check_identifiable`]) when the check
///   applies (no prior, and `refuse_undetermined`, or neither the driver nor a full joint),
///   at the start and, for the paper's iterations and a full joint with `refuse_undetermined`,
///   again at the estimate.
/// - [`IdentifyError::InvalidOption`] for a prior with a full joint, or a prior without the
///   damped trust-region driver.
/// - The errors of the iterations and the driver on the way (a mechanism, a value that is not
///   finite, an inadmissible start or estimate, a fixed point that does not apply).
pub fn identify(problem: &Problem<'_>, initial: &[Vec<f64>], opts: &Options) -> Result<Estimate, Error> {
    let mut est = estimate(problem, initial, opts)?;
    est.notes.splice(0..0, opts.input_notes.iter().cloned());
    Ok(est)
}

/// [`identify`] without the readings' own notes.
fn estimate(problem: &Problem<'_>, initial: &[Vec<f64>], opts: &Options) -> Result<Estimate, Error> {
    opts.validate()?;
    problem.s.check_parameters(initial)?;
    let p = problem.n_params();
    if p == 0 {
        return Err(IdentifyError::NoParameters.into());
    }
    // With a prior its rows determine every spring: fewer readings than springs is a
    // maximum a-posteriori fit, not an error.
    if opts.prior.is_none() && problem.n_readings() <= p {
        return Err(IdentifyError::TooFewReadings {
            readings: problem.n_readings(),
            parameters: p,
            // A full joint's compliance estimator takes no prior (refused below): no remedy there.
            remedy: if compliance::applies(problem) {
                ""
            } else {
                "; a prior on the springs (prior={'factor': F}, --prior-factor F) gives the maximum \
                 a-posteriori estimate from fewer"
            },
        }
        .into());
    }
    check_not_mechanism(problem, initial)?;
    let k = problem.flatten(initial);
    let driver = opts.driver && opts.damped && opts.schedule != Schedule::FixedPoint && !compliance::applies(problem);
    // The full joint's compliance fit runs on the driver too, whatever the schedule: with
    // `refuse_undetermined` false it reports the directions the readings do not see.
    if opts.prior.is_none() && (opts.refuse_undetermined || !(driver || compliance::applies(problem))) {
        covariance::check_identifiable(problem, &k)?;
    }
    if compliance::applies(problem) {
        if let Some(p) = &opts.prior {
            return Err(IdentifyError::InvalidOption {
                option: "prior",
                value: format!("factor {}", p.factor),
                expected: "absent with a full joint (its compliance estimator takes no prior)",
            }
            .into());
        }
        return compliance::run(problem, k, opts, vec![]);
    }
    if let Some(prior) = &opts.prior {
        prior.check_names(problem)?;
    }
    if opts.prior.is_some() && (opts.schedule == Schedule::FixedPoint || !opts.damped || !opts.driver) {
        return Err(IdentifyError::InvalidOption {
            option: "prior",
            value: format!("with schedule {:?}, damped {}", opts.schedule, opts.damped),
            expected: "used with the trust-region driver (the combined or Newton schedule, damped)",
        }
        .into());
    }
    if opts.schedule == Schedule::FixedPoint || !opts.damped || !opts.driver {
        return paper_iterations(problem, k, opts, vec![]);
    }
    let mut history = vec![];
    let mut notes = vec![];
    let initial = k.clone();
    let mut k = k;
    if opts.schedule == Schedule::Combined && opts.fixed_point_steps > 0 && problem.n_readings() <= p {
        // Eq. 11 is a least-squares solve in the springs: with fewer readings than springs
        // (possible only with a prior) it has no unique solution.
        notes.push(format!(
            "fixed-point step skipped: {} readings for {p} parameters (the prior determines the rest); ran the \
             trust-region driver instead",
            problem.n_readings()
        ));
    } else if opts.schedule == Schedule::Combined && opts.fixed_point_steps > 0 {
        match fixed_point::applicable(problem) {
            Ok(()) => k = fixed_point_stage(problem, k, opts, &mut history)?,
            Err(why) => notes.push(format!(
                "fixed-point step skipped: {why}; ran the trust-region driver instead"
            )),
        }
    }
    if !driver_can_start(problem, &k, opts)? {
        if k != initial && driver_can_start(problem, &initial, opts)? {
            // The fixed point may end where K_R + K_J fails the pivot test (it checks the
            // joint matrices only): the driver starts from the initial values instead.
            notes.push(
                "the fixed point ended where the condensed stiffness is numerically singular; the \
                 trust-region driver started from the initial values"
                    .into(),
            );
            k = initial;
        } else {
            // K_R + K_J at the start fails the driver's pivot test (a joint matrix at the edge of
            // definiteness): the paper's iterations, which judge the start by the condensed solve.
            return paper_iterations(
                problem,
                initial,
                opts,
                vec![
                    "the trust-region driver cannot start here (the condensed stiffness at the start is numerically \
                 singular): ran the paper's iterations"
                        .into(),
                ],
            );
        }
    }
    drive(problem, k, opts, history, notes)
}

/// Whether the driver can evaluate its residual at `k` (admissible, not a mechanism).
fn driver_can_start(problem: &Problem<'_>, k: &[f64], opts: &Options) -> Result<bool, Error> {
    use fit::Residual;
    let res = fit::JointResidual::new(problem, k, opts.prior.clone());
    Ok(res.evaluate(&res.to_x(k), false)?.is_some())
}

/// The first stage: up to `fixed_point_steps` fixed-point iterations, stopped early when they
/// settle; returns the best point seen (the fixed point is not a descent method).
fn fixed_point_stage(
    problem: &Problem<'_>,
    k: Vec<f64>,
    opts: &Options,
    history: &mut Vec<covariance::IterRecord>,
) -> Result<Vec<f64>, Error> {
    let mut best = (gauss_newton::objective(problem, &k)?, k.clone());
    let mut k = k;
    for it in 1..=opts.fixed_point_steps.min(opts.max_iterations) {
        let rec = fixed_point::step(problem, &k, it)?;
        crate::error::finite_or_overflow(|| format!("chi-square at iteration {it}"), rec.objective)?;
        crate::error::all_finite(&format!("parameters at iteration {it}"), &rec.values)?;
        let settled = rec.damping == 0.0 || rec.max_relative_step < opts.step_tol;
        k = rec.values.clone();
        if rec.objective < best.0 {
            best = (rec.objective, k.clone());
        }
        history.push(rec);
        if settled {
            break;
        }
    }
    Ok(best.1)
}

/// The driver from `k`, restarts along poorly determined directions, and the estimate at the
/// best end point.
fn drive(
    problem: &Problem<'_>,
    k: Vec<f64>,
    opts: &Options,
    mut history: Vec<covariance::IterRecord>,
    mut notes: Vec<String>,
) -> Result<Estimate, Error> {
    let res = fit::JointResidual::new(problem, &k, opts.prior.clone());
    let values = |x: &[f64]| res.to_k(x);
    let dopts = opts.driver();
    let scout_opts = fit::DriverOptions {
        gradient_tol: RESTART_SCOUT_GRADIENT.max(opts.gradient_tol),
        decrease_tol: RESTART_SCOUT_DECREASE.max(opts.decrease_tol),
        ..dopts.clone()
    };
    let progress = &opts.progress;
    progress.report("trust-region driver", 0, 1);
    let first = fit::minimize(&res, &res.to_x(&k), &dopts, history.len(), &values)?;
    progress.report("trust-region driver", 1, 1);
    let mut iterations = history.len() + first.iterations;
    history.extend(first.history.iter().cloned());
    let mut best = first;
    let mut restarts = 0;
    let step = RESTART_STEP * res.widest_prior_sigma();
    // No restarts without iterations: a restart's start is not an estimate.
    let max_restarts = if opts.max_iterations == 0 { 0 } else { opts.restarts };
    let points = restart_points(&res, &best, step, max_restarts)?;
    let n_points = points.len();
    for (i, x0) in points.into_iter().enumerate() {
        progress.report("restarts", i, n_points);
        // A restart point where a joint matrix is not positive definite is not tried.
        if fit::Residual::evaluate(&res, &x0, false)?.is_none() {
            continue;
        }
        restarts += 1;
        let scout = fit::minimize(&res, &x0, &scout_opts, iterations, &values)?;
        iterations += scout.iterations;
        let tie = 1e-12 * best.objective.max(1.0);
        if scout.objective >= best.objective - tie
            && (best.reason.converged() || scout.objective > best.objective + tie)
        {
            continue;
        }
        let run = fit::minimize(&res, &scout.x, &dopts, iterations, &values)?;
        iterations += run.iterations;
        // Keep the lower end point; a tie (to round-off) keeps the certified one.
        let better = run.objective < best.objective - tie
            || (run.objective <= best.objective + tie && run.reason.converged() && !best.reason.converged());
        if better {
            history.extend(scout.history.iter().cloned());
            history.extend(run.history.iter().cloned());
            best = run;
        }
    }
    if n_points > 0 {
        progress.report("restarts", n_points, n_points);
    }
    if restarts > 0 {
        notes.push(format!(
            "{restarts} restart(s) of the trust-region driver along poorly determined directions (std of ln k above \
             {RESTART_SD}); the lowest end point is kept"
        ));
    }
    if !best.reason.converged() {
        notes.push(format!("not converged: {}", best.reason.describe()));
    }
    covariance::finish_fit(problem, &res, best, history, iterations, restarts, notes)
}

/// Where to restart the driver from its end point `end`, at most `max` points: first, if any
/// coordinate is held at a bound or ended beyond [`RESTART_FAR`] from the box's centre, the end
/// point with the far ones that are not held mirrored about the centre (all far ones when every
/// one is held), and with all far ones back at the centre (the
/// nominal value: a spring that ran towards a hinge or rigid early may sit in a basin the data do
/// not prefer); then ± `step`
/// along the weakest free directions whose std exceeds [`RESTART_SD`], weakest first.
fn restart_points(
    res: &fit::JointResidual<'_, '_>,
    end: &fit::Outcome,
    step: f64,
    max: usize,
) -> Result<Vec<Vec<f64>>, Error> {
    use fit::Residual;
    let mut points = vec![];
    // Springs only (ln k): a coupled entry has no flat tail towards a hinge or rigid.
    let far = |j: usize| {
        res.coords[j] == fit::Coordinate::Log && (end.held[j] || (end.x[j] - res.centre[j]).abs() > RESTART_FAR)
    };
    if (0..end.x.len()).any(far) {
        // The far coordinates on the other side of the nominal value (a spring that went rigid
        // tried as a hinge, and the other way round: the tails of χ² are flat both ways, and
        // which one the first run took is the start's accident), then back at the nominal value.
        // A held coordinate is confirmed at its bound by a gradient pointing out; a far one that
        // is not held sits where χ² is flat, on a side the start chose: those are mirrored
        // (all far ones where none is free).
        let (lo, hi) = res.bounds();
        let free_far = (0..end.x.len()).any(|j| far(j) && !end.held[j]);
        let flip = |j: usize| far(j) && (!free_far || !end.held[j]);
        points.push(
            (0..end.x.len())
                .map(|j| {
                    if flip(j) {
                        (2.0 * res.centre[j] - end.x[j]).clamp(lo[j], hi[j])
                    } else {
                        end.x[j]
                    }
                })
                .collect(),
        );
        points.push(
            (0..end.x.len())
                .map(|j| if far(j) { res.centre[j] } else { end.x[j] })
                .collect(),
        );
    }
    let Some((_, Some(A))) = res.evaluate(&end.x, true)? else {
        return Ok(points);
    };
    let free: Vec<usize> = (0..A.ncols()).filter(|&j| !end.held[j]).collect();
    if !free.is_empty() {
        let Af = Mat::<f64>::from_fn(A.nrows(), free.len(), |i, j| A[(i, free[j])]);
        if let Ok(svd) = Af.thin_svd() {
            let S = svd.S().column_vector();
            let mut weak: Vec<(f64, usize)> = (0..S.nrows())
                .map(|a| (S[a], a))
                .filter(|&(s, _)| s.is_nan() || s <= 0.0 || 1.0 / s > RESTART_SD)
                .collect();
            weak.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (_, a) in weak {
                for sign in [1.0, -1.0] {
                    let mut x = end.x.clone();
                    for (j, &f) in free.iter().enumerate() {
                        x[f] += sign * step * svd.V()[(j, a)];
                    }
                    points.push(x);
                }
            }
        }
    }
    points.truncate(max);
    Ok(points)
}

/// The paper's iterations as it writes them: fixed point (Eqs. 6-10), then Gauss-Newton
/// (Eq. 11), undamped when `damped` is false; no driver, no restarts.
fn paper_iterations(
    problem: &Problem<'_>,
    mut k: Vec<f64>,
    opts: &Options,
    mut notes: Vec<String>,
) -> Result<Estimate, Error> {
    let mut history = vec![];
    let fp_ok = fixed_point::applicable(problem);
    let mut fp_steps = match opts.schedule {
        Schedule::Combined => opts.fixed_point_steps,
        Schedule::Newton => 0,
        Schedule::FixedPoint => opts.max_iterations,
    };
    if fp_steps > 0 {
        if let Err(why) = &fp_ok {
            notes.push(format!("fixed-point step skipped: {why}; ran Newton instead"));
            fp_steps = 0;
        }
    }
    let mut converged = false;
    let mut it = 0;
    while it < opts.max_iterations {
        it += 1;
        let rec = if it <= fp_steps {
            fixed_point::step(problem, &k, it)?
        } else {
            gauss_newton::step(problem, &k, it, opts.damped)?
        };
        let stalled = rec.damping == 0.0;
        let small_step = rec.max_relative_step < opts.step_tol && !stalled;
        let prev = history.last().map(|h: &covariance::IterRecord| h.objective);
        crate::error::finite_or_overflow(|| format!("chi-square at iteration {it}"), rec.objective)?;
        crate::error::all_finite(&format!("parameters at iteration {it}"), &rec.values)?;
        k = rec.values.clone();
        let obj = rec.objective;
        history.push(rec);
        if stalled {
            // No admissible step lowers the objective: report it, do not call it converged.
            notes.push(if opts.damped || it <= fp_steps {
                format!(
                    "iteration {it}: no admissible step lowers the objective (a parameter at the positivity \
                     or definiteness boundary?); stopped without convergence"
                )
            } else {
                format!(
                    "iteration {it}: the undamped Gauss-Newton step (Eq. 11) leaves the admissible set (a \
                     non-positive spring or an indefinite joint matrix); stopped without convergence"
                )
            });
            converged = false;
            break;
        }
        let flat = prev.is_some_and(|p| (p - obj).abs() <= opts.objective_tol * p.max(1e-300));
        converged = small_step || flat;
        if converged {
            if it <= fp_steps && opts.schedule == Schedule::Combined {
                // The fixed point has settled: Newton confirms (and must converge itself).
                fp_steps = it;
                continue;
            }
            break;
        }
    }
    // The paper's iterations refuse an undetermined design up front (`identify`).
    covariance::finish(problem, k, history, converged, it, notes, false)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::joint::select::{with_joints, Selection};
    use crate::simulate::{simulate, SimulateOptions};

    /// The adjoint Jacobian (used where fewer DOFs are measured than parameters) equals the
    /// forward one, column by column, to round-off scaled by the column's size.
    #[test]
    fn adjoint_and_forward_jacobians_agree() {
        let car = crate::examples::by_name("car").expect("bundled");
        let m = with_joints(&car, &Selection::All, None).expect("car");
        let s = Structure::build(&m).expect("builds");
        let sensors: Vec<_> = s.sensor_set("away").expect("set").into_iter().take(8).collect();
        let k: Vec<Vec<f64>> = s
            .nominal_parameters()
            .iter()
            .enumerate()
            .map(|(j, v)| {
                v.iter()
                    .enumerate()
                    .map(|(i, x)| x * (1.0 + 0.3 * ((i + 3 * j) % 5) as f64))
                    .collect()
            })
            .collect();
        let sim = simulate(&s, &k, &sensors, &SimulateOptions::default()).expect("simulates");
        let problem = Problem::new(&s, &sim.readings, Some(sim.V_m)).expect("problem");
        let flat = problem.flatten(&k);
        let measured = problem.measured_retained();
        assert!(measured.len() < problem.n_params(), "the adjoint path is the one taken");
        let (h, J) = problem.response_and_jacobian(&flat, true).expect("evaluates");
        let J = J.expect("requested");
        let (llt, U) = problem.factor_and_solve(&flat).expect("factors");
        assert_eq!(h, problem.gather(&U));
        let mut F = Mat::<f64>::zeros(problem.n_readings(), problem.n_params());
        for p in 0..problem.n_params() {
            problem.set_dh_dk(&mut F, p, &llt, &U);
        }
        for p in 0..problem.n_params() {
            let scale = (0..F.nrows()).map(|i| F[(i, p)].abs()).fold(0.0f64, f64::max);
            for i in 0..F.nrows() {
                assert!(
                    (J[(i, p)] - F[(i, p)]).abs() <= 1e-9 * scale + 1e-300,
                    "parameter {p} reading {i}: {} vs {}",
                    J[(i, p)],
                    F[(i, p)]
                );
            }
        }
    }
}
