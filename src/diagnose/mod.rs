//! Sim-to-real gap diagnosis (beyond the paper): where the fitted model and the
//! measurements disagree, which unmodelled effect explains it, and how far the gap shrinks
//! once that effect is added (docs/diagnosis.md). One file per stage, each with a typed
//! result, data flowing one way:
//!
//! 0. [`baseline`]: the paper's estimate k̂ and the structure solved at it;
//! 1. [`detect`]: the global χ² test and standardized residuals;
//! 2. [`candidates`]: the library of effects ([`effects`]) with analytic sensitivities;
//! 3. [`screen`]: score tests at the baseline ([`score`]), calibrated by Monte Carlo;
//! 4. [`cluster`]: ranking, confounding clusters, separating cases and sensors;
//! 5. [`adapt`]: exact refits on the model with each effect written in ([`pool`],
//!    [`transform`], [`refit`]), adoption while significant, held-out errors;
//! 6. [`verdict`]: identified, partly explained or unidentified, with the localization;
//!
//! assembled into a [`Report`] ([`report`]).
//!
//! A test of the cube whose loads were all 20 % larger than the model says (a load-cell scale,
//! simulated as a force bias): the gap is detected, and the verdict names the load scale:
//!
//! ```
//! use flexjoint::diagnose::{diagnose, DiagnoseOptions};
//! use flexjoint::simulate::{simulate, SimulateOptions};
//! use flexjoint::{examples, Structure};
//!
//! let s = Structure::build(&examples::cube::cube())?;
//! let opts = SimulateOptions { bias: 1.2, cases: Some(8), seed: 3, ..Default::default() };
//! let sim = simulate(&s, &s.nominal_parameters(), &s.sensor_set("away")?, &opts)?;
//! let dopts = DiagnoseOptions { draws: 200, loo: false, ..Default::default() };
//! let report = diagnose(&s, &sim.readings, Some(sim.V_m.clone()), None, vec![], &dopts)?;
//! assert!(report.gap_detected && report.p_value < 1e-6, "p = {}", report.p_value);
//! assert_eq!(report.verdict.effect, "load_scale", "{:?}", report.verdict);
//! # Ok::<(), flexjoint::Error>(())
//! ```
#![allow(non_snake_case)]

pub mod adapt;
pub mod baseline;
pub mod candidates;
pub mod cluster;
pub mod cox;
pub mod detect;
pub mod effects;
pub mod error;
mod family;
pub mod joint_baseline;
pub mod odds;
pub mod one_sided;
pub mod pool;
pub mod refit;
pub mod report;
pub mod score;
pub mod screen;
pub mod separate;
pub mod transform;
pub mod verdict;
pub mod view;

pub use error::DiagnoseError;
pub use report::{
    ClusterMember, FamilySummary, GroupStat, LeftOut, NotTestable, RankEntry, ReadingResidual, Report, Shrinkage, Step,
    Verdict,
};

use crate::frame::Structure;
use crate::io::Reading;
use crate::Error;
use baseline::Baseline;
use effects::{Candidate, Family};
use faer::Mat;
use refit::RefitOptions;
use report::Undefined;
use std::collections::BTreeMap;

/// The most Monte Carlo draws [`DiagnoseOptions::draws`] may ask for: the calibration holds
/// every draw's null residual at once (n readings x draws doubles, 0.8 GB for 1000 readings),
/// and 1e5 draws resolve a family-wise p-value of 1e-4 to 3 %, far below any level in use.
pub const MAX_DRAWS: usize = 100_000;

/// The most readings x draws the calibration may hold (2 GB of doubles): [`MAX_DRAWS`] bounds
/// one factor, this the product, which a large test layout reaches first.
pub const MAX_NULL_ENTRIES: usize = 250_000_000;

/// Diagnosis options; every threshold of the stages is here, with its default.
#[derive(Debug, Clone)]
pub struct DiagnoseOptions {
    /// Significance level of detection and screening.
    pub alpha: f64,
    /// Monte Carlo draws for the family-wise calibration.
    pub draws: usize,
    /// Seed of the Monte Carlo calibration's draws and of Cox's bootstrap.
    pub seed: u64,
    /// Most effects adopted in the adaptation loop.
    pub max_steps: usize,
    /// Canonical correlation at or above which two effects form a cluster.
    pub cluster_threshold: f64,
    /// Leave-one-load-case-out prediction errors (costs one refit per case and step).
    pub loo: bool,
    /// Restrict the library to these families (all when None).
    pub families: Option<Vec<Family>>,
    /// Candidates refitted exactly: the best of each family in the top candidate's cluster,
    /// the best `refit_top` overall, and each family's best when significant, at most this many.
    pub max_refits: usize,
    /// How many of the best screened candidates are refitted exactly whatever their family (default
    /// 5).
    pub refit_top: usize,
    /// For a family whose parameters can move one way only (compliances: [`Family::one_sided`]),
    /// the refit pool takes, of its best `one_sided_locations` screened locations, the one with
    /// the largest sign-constrained first-order drop ([`one_sided`]) rather than the best
    /// score; 1 keeps the screening's order.
    pub one_sided_locations: usize,
    /// Exact refits whose χ² is within this of the adopted refit's form the verdict's cluster
    /// (6: a likelihood ratio e³ ≈ 20, "strong evidence" on Kass & Raftery's scale; closer than
    /// that the data cannot tell them apart).
    pub cluster_chi2: f64,
    /// Beyond `cluster_chi2`: an exact refit that Vuong's one-sided test of the two non-nested
    /// refits does not find significantly worse than the adopted one at this level is in the
    /// cluster too ([`adapt::vuong`]; None, 0 in [`DiagnoseOptions::set`]: the χ² rule alone).
    /// Off by default: the test's variance is that of the pointwise log-likelihood ratios, so a
    /// refit whose extra misfit sits in one or two readings is never significantly worse, however
    /// large (docs/diagnosis.md).
    pub cluster_alpha: Option<f64>,
    /// Beyond `cluster_chi2`: an exact refit that Cox's test of non-nested refits, by a
    /// parametric bootstrap under that refit's own model ([`cox`]; `draws` draws), does not
    /// reject at this level is in the cluster too (default 0.05, the diagnosis' `alpha`; None,
    /// 0 in [`DiagnoseOptions::set`]: off, the χ² rule alone; docs/diagnosis.md gives its
    /// measured effect).
    pub cluster_bootstrap: Option<f64>,
    /// A family of the adopted family's first-order cluster whose best screened location's
    /// whitened sensitivities, the joint parameters projected out, reproduce the adopted one's
    /// fitted change, or the other way round, to a cosine of at least this
    /// ([`score::signature_cosine`]; 0.99: 8.1°) is
    /// in the verdict's cluster whatever its exact refit reached: to first order the test
    /// cannot tell them apart, and a refit that ends higher may only have stopped in another
    /// minimum or lack a parameter (issue 24, "honest clusters"). The canonical correlation
    /// alone is not the test: one direction of two many-parameter families reaches 0.99
    /// easily (a member's modulus and a second joint at its end node on the cube).
    pub collinear_correlation: f64,
    /// Identified only when the adapted fit passes the χ² test and its leave-one-case-out
    /// rms, normalized by each held-out case's predictive covariance (noise plus the
    /// uncertainty of the parameters fitted without it), is at most this (1 is the noise
    /// level: tests/held_out.rs).
    pub loo_noise_level: f64,
    /// Below identification, "partly explained" needs at least this share of the excess misfit.
    pub partial_share: f64,
    /// Ranking entries listed besides each family's best.
    pub ranking_top: usize,
    /// Iterations, tolerances and the finite-difference step of every exact refit, and the
    /// diagnosis' progress callback (`refit.progress`: stages "baseline fit", "screening",
    /// "exact refits, step N" per refit, "held-out folds" per fold; [`crate::progress`]).
    pub refit: RefitOptions,
    /// Sensitivity floor of the library (candidates::library): a candidate whose whitened
    /// signal at its prior scale, τ‖L⁻¹C‖_F, is below it is left out of the screening (the
    /// sensors cannot see it) and counted in the report's `left_out`; 0 keeps every candidate.
    pub min_sensitivity: f64,
    /// The whole-family score test (the report's `families[].family_statistic`) is computed
    /// only for families of at most this many stacked testable columns (default 100: on the
    /// car every family but the per-member and per-node ones, which have hundreds of columns
    /// there and ~1e4-1e5 at 1e4-1e5 DOF; on the lattices also not the clamped base's
    /// supports); 0 never computes it.
    /// It costs O(n² · columns) (n readings), was 57-78 % of the screening on the car and the
    /// lattices (docs/benchmarks.md, "Diagnosis at scale"), and decides nothing: the ranking,
    /// the refit pool and the verdict read the per-location tests. A family not tested whole
    /// has a null statistic, rank and p, and the reason in `family_statistic_not_computed`.
    pub family_statistic_max_columns: usize,
    /// Name, for the adopted effect and each other family of the verdict's cluster, the one
    /// added channel or load case that would separate them best ([`separate`]); 0 in
    /// [`DiagnoseOptions::set`] switches it off.
    pub separators: bool,
    /// Where the chosen refit's family and another significant one cannot be told apart by
    /// this test (first-order cosine ≥ `collinear_correlation`, refits within `cluster_chi2`), adopt the one of the larger
    /// posterior odds under the library's prior sds ([`odds`]; the Laplace evidence of each
    /// refit) rather than of the smaller likelihood-ratio p; 0 in [`DiagnoseOptions::set`]
    /// switches it off (the likelihood ratio alone).
    pub prior_odds: bool,
    /// The joint model of the baseline ([`joint_baseline`]): the model's own (default), or the
    /// rigid-zone model, its zones identified first and held.
    pub baseline: joint_baseline::JointBaseline,
    /// The readings' own notes ([`crate::io::Measurements::notes`], such as the fallback to a
    /// diagonal V_m), in the report's notes after the baseline's and before the diagnosis'.
    pub input_notes: Vec<String>,
}

impl Default for DiagnoseOptions {
    fn default() -> Self {
        DiagnoseOptions {
            alpha: 0.05,
            draws: 2000,
            seed: 0,
            max_steps: 3,
            cluster_threshold: 0.9,
            loo: true,
            families: None,
            max_refits: 14,
            refit_top: 5,
            one_sided_locations: 8,
            cluster_chi2: 6.0,
            cluster_alpha: None,
            cluster_bootstrap: Some(0.05),
            collinear_correlation: 0.99,
            loo_noise_level: 1.25,
            partial_share: 0.5,
            ranking_top: 25,
            refit: RefitOptions::default(),
            min_sensitivity: 0.1,
            family_statistic_max_columns: 100,
            separators: true,
            prior_odds: true,
            baseline: joint_baseline::JointBaseline::Model,
            input_notes: vec![],
        }
    }
}

impl DiagnoseOptions {
    /// The numeric options [`DiagnoseOptions::set`] knows, by name.
    pub const TUNABLE: [&'static str; 18] = [
        "max_refits",
        "refit_top",
        "one_sided_locations",
        "cluster_chi2",
        "cluster_alpha",
        "cluster_bootstrap",
        "collinear_correlation",
        "loo_noise_level",
        "partial_share",
        "ranking_top",
        "refit_max_iterations",
        "refit_gradient_tol",
        "refit_decrease_tol",
        "refit_fd_step",
        "min_sensitivity",
        "family_statistic_max_columns",
        "separators",
        "prior_odds",
    ];

    /// Set one of the [`DiagnoseOptions::TUNABLE`] options by name (the bindings' and the
    /// CLI's way in); counts must be whole non-negative numbers. [`DiagnoseOptions::validate`]
    /// then checks the values.
    ///
    /// # Errors
    ///
    /// [`DiagnoseError::UnknownOption`] when `name` is not in [`DiagnoseOptions::TUNABLE`], and
    /// [`DiagnoseError::InvalidOption`] when a count is not a whole number in 0..=`u32::MAX`
    /// (or, for `separators` and `prior_odds`, not 0 or 1).
    pub fn set(&mut self, name: &str, v: f64) -> Result<(), Error> {
        let Some(&option) = Self::TUNABLE.iter().find(|&&t| t == name) else {
            return Err(DiagnoseError::UnknownOption { name: name.to_string() }.into());
        };
        let count = |v: f64| -> Result<usize, Error> {
            if v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v <= u32::MAX as f64 {
                Ok(v as usize)
            } else {
                Err(invalid(option, v, "a whole number >= 0"))
            }
        };
        let flag = |v: f64| -> Result<bool, Error> {
            match count(v)? {
                0 => Ok(false),
                1 => Ok(true),
                _ => Err(invalid(option, v, "0 or 1")),
            }
        };
        match option {
            "max_refits" => self.max_refits = count(v)?,
            "refit_top" => self.refit_top = count(v)?,
            "one_sided_locations" => self.one_sided_locations = count(v)?,
            "ranking_top" => self.ranking_top = count(v)?,
            "family_statistic_max_columns" => self.family_statistic_max_columns = count(v)?,
            "refit_max_iterations" => self.refit.max_iterations = count(v)?,
            "cluster_chi2" => self.cluster_chi2 = v,
            "cluster_alpha" => self.cluster_alpha = (v != 0.0).then_some(v),
            "cluster_bootstrap" => self.cluster_bootstrap = (v != 0.0).then_some(v),
            "collinear_correlation" => self.collinear_correlation = v,
            "loo_noise_level" => self.loo_noise_level = v,
            "partial_share" => self.partial_share = v,
            "refit_gradient_tol" => self.refit.gradient_tol = v,
            "refit_decrease_tol" => self.refit.decrease_tol = v,
            "refit_fd_step" => self.refit.fd_step = v,
            "min_sensitivity" => self.min_sensitivity = v,
            "separators" => self.separators = flag(v)?,
            "prior_odds" => self.prior_odds = flag(v)?,
            _ => unreachable!("every name of TUNABLE has an arm: {option}"),
        }
        Ok(())
    }

    /// The options' own checks, in the core so that a Rust caller gets the same errors.
    ///
    /// # Errors
    ///
    /// [`DiagnoseError::InvalidOption`] naming the first option out of its range.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(invalid("alpha", self.alpha, "in (0, 1)"));
        }
        if !(100..=MAX_DRAWS).contains(&self.draws) {
            return Err(invalid(
                "draws",
                self.draws,
                "from 100 to 100000 (Monte Carlo draws, MAX_DRAWS)",
            ));
        }
        if !(self.cluster_threshold > 0.0 && self.cluster_threshold <= 1.0) {
            return Err(invalid("cluster_threshold", self.cluster_threshold, "in (0, 1]"));
        }
        for (what, level) in [
            ("cluster_alpha", self.cluster_alpha),
            ("cluster_bootstrap", self.cluster_bootstrap),
        ] {
            if let Some(a) = level {
                if !(a > 0.0 && a < 1.0) {
                    return Err(invalid(what, a, "in (0, 1), or 0 for the χ² rule alone"));
                }
            }
        }
        if !(self.collinear_correlation > 0.0 && self.collinear_correlation <= 1.0) {
            return Err(invalid(
                "collinear_correlation",
                self.collinear_correlation,
                "in (0, 1]",
            ));
        }
        for (what, v) in [
            ("cluster_chi2", self.cluster_chi2),
            ("loo_noise_level", self.loo_noise_level),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(what, v, "positive and finite"));
            }
        }
        if self.one_sided_locations == 0 {
            return Err(invalid(
                "one_sided_locations",
                0,
                "at least 1 (at least one location is compared)",
            ));
        }
        if !(self.min_sensitivity.is_finite() && self.min_sensitivity >= 0.0) {
            return Err(invalid("min_sensitivity", self.min_sensitivity, "finite and >= 0"));
        }
        if !(0.0..=1.0).contains(&self.partial_share) {
            return Err(invalid("partial_share", self.partial_share, "in [0, 1]"));
        }
        self.refit.validate()
    }
}

/// [`DiagnoseError::InvalidOption`] as the crate's error.
pub(crate) fn invalid(option: &'static str, value: impl std::fmt::Display, expected: &'static str) -> Error {
    DiagnoseError::InvalidOption {
        option,
        value: value.to_string(),
        expected,
    }
    .into()
}

/// Run the diagnosis. `extra` adds user-defined candidates (family `Custom`).
///
/// # Errors
///
/// - The errors of [`DiagnoseOptions::validate`].
/// - [`JointError::FullUnsupported`](crate::joint::JointError::FullUnsupported) when the
///   model has a full joint.
/// - The errors of the baseline fit ([`Baseline::fit`]) and of the detection at it
///   ([`detect::detect`]).
///
/// A failed refit or a failed computation of the separators is a note of the report, not an
/// error.
pub fn diagnose(
    s: &Structure,
    readings: &[Reading],
    V_m: Option<Mat<f64>>,
    initial: Option<Vec<Vec<f64>>>,
    extra: Vec<Candidate>,
    opts: &DiagnoseOptions,
) -> Result<Report, Error> {
    opts.validate()?;
    // The calibration's null residuals are n readings x draws doubles, held at once.
    if readings.len().saturating_mul(opts.draws) > MAX_NULL_ENTRIES {
        return Err(invalid(
            "draws",
            format!("{} with {} readings", opts.draws, readings.len()),
            "at most 2.5e8 readings x draws (MAX_NULL_ENTRIES: 2 GB of Monte Carlo residuals)",
        ));
    }
    check_custom(&extra, readings.len())?;
    crate::joint::refuse_full(&s.model, "the diagnosis")?;
    let (zoned, baseline_notes, baseline) =
        joint_baseline::baseline_structure(s, opts.baseline, readings, V_m.clone())?;
    let s = zoned.as_ref().unwrap_or(s);
    // The refits build changed models: with this structure's solver settings.
    let opts = &with_solver(opts, s);
    let u = Undefined::default();
    let progress = &opts.refit.progress;
    progress.report("baseline fit", 0, 1);
    let base = Baseline::fit(s, readings, V_m.clone(), initial)?;
    progress.report("baseline fit", 1, 1);
    let det = detect::detect(&base, readings)?;
    progress.report("screening", 0, 1);
    let lib = candidates::library(&base, extra, opts.families.as_deref(), opts.min_sensitivity);
    let scr = screen::screen(&lib, &det, opts, &u);
    progress.report("screening", 1, 1);
    let ranking = cluster::rank(&base, &lib, &det, &scr, opts, &u);
    let gap_detected = det.p_value.min(scr.p_value) < opts.alpha / 2.0;

    let mut notes = baseline_notes;
    notes.extend(opts.input_notes.iter().cloned());
    notes.extend(base.notes());
    let (pool, pool_notes) = pool::refit_pool(&base, &lib, &scr, &det, &ranking, opts);
    notes.extend(pool_notes);
    let adoption = if gap_detected {
        adopt_effects(&base, &det, &ranking, &pool, readings, V_m.as_ref(), opts)
    } else {
        adapt::Adoption::none()
    };
    let shrinkage = adapt::shrinkage(&base.est, &lib, &scr, &pool, &adoption, opts, &u);
    note_failed_refits(&adoption, &mut notes);
    let loo_final = adoption.loo_after.last().cloned().flatten();
    let verdict = verdict::verdict(verdict::Inputs {
        gap_detected,
        pool: &pool,
        adopted: &adoption.adopted,
        cluster: &adoption.cluster,
        cluster_reasons: &adoption.cluster_reasons,
        accepted: shrinkage.accepted,
        share_total: shrinkage.share_of_excess_explained,
        loo_final: loo_final.as_ref(),
        node_rank: &det.node_rank(readings),
        opts,
    });

    let mut verdict = verdict;
    if verdict.cluster.iter().any(|f| *f != verdict.effect) && opts.separators {
        progress.report("separating channels", 0, 1);
        match separate::separators(&base, &adoption, &pool, opts.alpha) {
            Ok(v) => verdict.separators = v,
            Err(e) => notes.push(format!("what would separate the cluster was not computed: {e}")),
        }
        progress.report("separating channels", 1, 1);
    }
    let joints = JointTables::of(&u, &base, &adoption);
    let reading_rows = reading_residuals(readings, &base, &det, &joints.r_final);
    let [per_sensor, per_node, per_case, per_type] = det.groups();
    let not_testable = cluster::not_testable(&lib, &scr);
    let view = view::view(&base, &lib, &scr, &pool, &adoption);
    Ok(Report {
        format: "flexjoint.diagnosis/1",
        gap_detected,
        alpha: opts.alpha,
        chi2: det.chi2,
        dof: det.dof,
        p_value: det.p_value,
        screening_p_value: scr.p_value,
        joint_parameters: joints.before,
        joint_parameters_after: joints.after,
        joint_flags: joints.flags,
        joint_flags_after: joints.flags_after,
        readings: reading_rows,
        per_sensor,
        per_node,
        per_case,
        per_type,
        families: scr.families,
        not_testable,
        min_sensitivity: lib.min_sensitivity,
        left_out: lib.left_out(),
        ranking,
        verdict,
        shrinkage,
        refits: adoption.refits,
        adapted_model: joints.adapted_model,
        notes,
        baseline,
        undefined: u.into_inner(),
        monte_carlo_draws: opts.draws,
        view,
    })
}

/// The user-supplied effects: one sensitivity row per reading, a name per column, finite.
fn check_custom(extra: &[Candidate], readings: usize) -> Result<(), Error> {
    for c in extra {
        let (rows, columns) = (c.C.nrows(), c.C.ncols());
        if rows != readings || columns == 0 || c.names.len() != columns {
            return Err(DiagnoseError::CustomShape {
                name: c.location.clone(),
                rows,
                columns,
                names: c.names.len(),
                readings,
            }
            .into());
        }
        for column in 0..columns {
            if let Some(row) = (0..rows).find(|&i| !c.C[(i, column)].is_finite()) {
                return Err(DiagnoseError::CustomNotFinite {
                    name: c.location.clone(),
                    row,
                    column,
                    value: c.C[(row, column)],
                }
                .into());
            }
        }
    }
    Ok(())
}

/// The options with the structure's solver settings for the refits' changed models.
fn with_solver(opts: &DiagnoseOptions, s: &Structure) -> DiagnoseOptions {
    DiagnoseOptions {
        refit: RefitOptions {
            solver: s.solver.clone(),
            ..opts.refit.clone()
        },
        ..opts.clone()
    }
}

/// Stage 4, where a gap is detected: adopt effects from the refit pool ([`adapt::adopt`]),
/// the refits starting from the baseline's springs (and from its unbounded alternative where
/// some ended on a bound) and from the model's nominal ones.
fn adopt_effects(
    base: &Baseline<'_>,
    det: &detect::Detection,
    ranking: &[RankEntry],
    pool: &[transform::Effect],
    readings: &[Reading],
    V_m: Option<&Mat<f64>>,
    opts: &DiagnoseOptions,
) -> adapt::Adoption {
    let clusters = cluster::screening_clusters(ranking);
    let nominal = base.s.nominal_parameters();
    let starts = refit::JointStarts {
        k0: None,
        alt: (!base.est.at_bound.is_empty()).then_some(base.params.as_slice()),
        nominal: Some(&nominal),
    };
    adapt::adopt(
        &base.model(),
        pool,
        readings,
        V_m,
        det.chi2,
        base.est.values.len(),
        &clusters,
        starts,
        opts,
    )
}

/// A note counting the exact refits that failed, where any did.
fn note_failed_refits(adoption: &adapt::Adoption, notes: &mut Vec<String>) {
    let failed = adoption
        .refits
        .iter()
        .filter(|r| r.status != adapt::RefitStatus::Ok)
        .count();
    if failed > 0 {
        notes.push(format!(
            "{failed} of {} exact refits failed (see refits[].reason)",
            adoption.refits.len()
        ));
    }
}

/// The joint parameters before and after adaptation with their flags, the adapted model and
/// its whitened residuals (the baseline's where nothing was adopted).
struct JointTables {
    before: BTreeMap<String, (f64, Option<f64>)>,
    after: BTreeMap<String, (f64, Option<f64>)>,
    flags: BTreeMap<String, Vec<&'static str>>,
    flags_after: BTreeMap<String, Vec<&'static str>>,
    adapted_model: Option<crate::frame::model::Model>,
    r_final: Vec<f64>,
}

impl JointTables {
    fn of(u: &Undefined, base: &Baseline<'_>, adoption: &adapt::Adoption) -> JointTables {
        let before = u.joint_table(&base.est, "joint_parameters");
        let flags = view::joint_flags(&base.est);
        match adoption.fits.last() {
            Some(f) => JointTables {
                after: u.joint_table(&f.estimate, "joint_parameters_after"),
                flags_after: view::joint_flags(&f.estimate),
                adapted_model: Some(f.model.clone()),
                r_final: f.estimate.residuals.clone(),
                before,
                flags,
            },
            None => JointTables {
                after: before.clone(),
                flags_after: flags.clone(),
                adapted_model: None,
                r_final: base.est.residuals.clone(),
                before,
                flags,
            },
        }
    }
}

/// One row per reading: its residual and standardized residual at the baseline, its
/// redundancy, and its whitened residual after adaptation (`r_final`).
fn reading_residuals(
    readings: &[Reading],
    base: &Baseline<'_>,
    det: &detect::Detection,
    r_final: &[f64],
) -> Vec<ReadingResidual> {
    readings
        .iter()
        .enumerate()
        .map(|(i, rd)| ReadingResidual {
            case: rd.case.clone(),
            node: rd.label.node,
            branch: rd.label.branch,
            dof: rd.label.dof.name().to_string(),
            residual: det.r[(i, 0)],
            standardized: det.w[i],
            redundancy: det.redundancy[i],
            residual_after: r_final[i],
            measured: rd.value,
            model: base.h[i],
            sigma: base.sigma[i],
        })
        .collect()
}
