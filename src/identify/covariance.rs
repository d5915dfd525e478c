//! Covariance of the estimates V_b = (Jᵀ V_m⁻¹ J)⁻¹ (Eq. 10 with the Newton X), standard
//! deviations, correlations, chi-square, and the identifiability check of the information
//! matrix.
#![allow(non_snake_case)]

use super::{IdentifyError, Problem};
use crate::{Error, NumericalError};
use faer::Mat;
use serde::{Deserialize, Serialize};

/// One iteration of the history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterRecord {
    /// The iteration's number (counting from the first of the estimate's iterations).
    pub iteration: usize,
    /// `fixed-point`, `newton`, `trust-region` (or the diagnosis' `exact`).
    pub method: std::borrow::Cow<'static, str>,
    /// Weighted residual sum of squares (chi-square) after the step.
    pub objective: f64,
    /// The largest step of a parameter relative to its scale (the largest change of ln k in the
    /// trust-region driver's coordinates).
    pub max_relative_step: f64,
    /// Step fraction taken (1 = full step).
    pub damping: f64,
    /// The parameters after the step, in `Estimate::names` order.
    pub values: Vec<f64>,
}

/// The estimate with its uncertainty.
#[derive(Debug, Clone)]
pub struct Estimate {
    /// Parameter names `<joint id>.<name>`.
    pub names: Vec<String>,
    /// The estimated parameters k̂ in `names` order (N·m/rad for the rotational springs).
    pub values: Vec<f64>,
    /// Covariance V_b = (Jᵀ V_m⁻¹ J)⁻¹ of the estimates (Eq. 10).
    pub covariance: Mat<f64>,
    /// Standard deviation of each estimate, √ of V_b's diagonal (the parameter's unit); NaN where
    /// withheld (`not_determined`).
    pub std: Vec<f64>,
    /// Correlation matrix of the estimates, from V_b.
    pub correlation: Mat<f64>,
    /// Whitened residuals L⁻¹(y − h(k̂)).
    pub residuals: Vec<f64>,
    /// χ² = ‖L⁻¹(y − h(k̂))‖², the weighted residual sum of squares at the estimate.
    pub chi2: f64,
    /// Degrees of freedom of χ²: n readings less the parameters fitted (the rank of the free
    /// columns; with a prior, the effective number the readings fit).
    pub dof: usize,
    /// Number of iterations taken.
    pub iterations: usize,
    /// Whether the iteration converged (for the trust-region driver: its certificate, or a stall
    /// at the round-off floor; `stop` and `notes` say which).
    pub converged: bool,
    /// The iteration history, one record per accepted step.
    pub history: Vec<IterRecord>,
    /// Condition number of the scaled information matrix at the estimate (on the directions
    /// the readings see, where some are reported as not determined).
    pub condition: f64,
    /// Findings about the iteration and the estimate (`n_iteration_notes` of them about the
    /// iteration first).
    pub notes: Vec<String>,
    /// How many of `notes`, from the first, are about the iteration (its steps and stops); the
    /// others describe the estimate itself (poorly determined, at a bound) and hold for this
    /// point only: [`Estimate::iteration_notes`].
    pub n_iteration_notes: usize,
    /// Flat indices of parameters that ran to their lower bound ([`at_bound`]): a finding (an
    /// unmodelled effect the joint absorbs), whose `std` is not an interior-point std.
    pub at_bound: Vec<usize>,
    /// Flat indices of parameters in a poorly determined direction of the information matrix
    /// ([`POORLY_DETERMINED`]; named in `notes`): their std is honest, and large.
    pub poorly_determined: Vec<usize>,
    /// With full joints, the estimate in the coordinates its covariance is taken in: each full
    /// joint's compliance entries C_f = K_f⁻¹ (`J.c..`), every other parameter as itself, with
    /// Eq. 10's covariance there. For a full joint these are the honest uncertainties: `std`
    /// of its stiffness entries comes from them by the first-order map ∂k/∂c, which is
    /// conservative, by orders of magnitude where a direction of the region is nearly rigid
    /// (docs/joint-models.md, "The full joint"). None without a full joint.
    pub information_coordinates: Option<InformationCoordinates>,
    /// Why the trust-region driver stopped (None for the paper's iterations without it:
    /// `Schedule::FixedPoint`, undamped Eq. 11).
    pub stop: Option<super::fit::StopReason>,
    /// The scaled projected gradient at the estimate ([`super::fit::Outcome::optimality`]; None
    /// as for `stop`).
    pub optimality: Option<f64>,
    /// Restarts of the driver along poorly determined directions ([`super::RESTART_SD`]).
    pub restarts: usize,
    /// Flat indices of free parameters in a direction that carries no information at all
    /// (eigenvalue ratio at most [`NOT_IDENTIFIABLE`] at the estimate): std withheld (NaN).
    pub not_determined: Vec<usize>,
}

/// An estimate in its information coordinates ([`Estimate::information_coordinates`]).
#[derive(Debug, Clone)]
pub struct InformationCoordinates {
    /// The parameter names in these coordinates (a full joint's compliance entries `J.c..`).
    pub names: Vec<String>,
    /// The values in these coordinates.
    pub values: Vec<f64>,
    /// Their standard deviations, from `covariance`; NaN where withheld (`not_determined`).
    pub std: Vec<f64>,
    /// Eq. 10's covariance in these coordinates (NaN in a withheld coordinate's row and column).
    pub covariance: Mat<f64>,
    /// The coordinates in a direction the readings do not see (`covariance::finish` with
    /// undetermined directions reported): their std withheld.
    pub not_determined: Vec<usize>,
}

/// An uncoupled spring this far below the median of its joint has run to the positivity bound.
pub const AT_BOUND: f64 = 1e-3;

/// The median of one joint's parameters: the reference of [`AT_BOUND`] (and the value the
/// diagnosis restarts a spring at its bound from).
pub fn joint_median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

/// Flat indices of the uncoupled springs at `k` below [`AT_BOUND`] times their joint's median.
pub fn at_bound(problem: &Problem<'_>, k: &[f64]) -> Vec<usize> {
    let params = problem.split(k);
    problem
        .layout
        .iter()
        .enumerate()
        .filter(|&(_, &(ji, pi))| {
            let j = &problem.s.joints[ji];
            j.model.kind == crate::frame::model::JointModelKind::Uncoupled
                && params[ji][pi] < AT_BOUND * joint_median(&params[ji])
        })
        .map(|(p, _)| p)
        .collect()
}

/// The whitened, scaled Jacobian J_s = L⁻¹ (∂h/∂k) D (D = diag of the parameter scales) by its
/// thin SVD J_s = U Σ Vᵀ, and the model response. The information matrix J_sᵀJ_s = V Σ² Vᵀ is
/// never formed: its eigenvalues are σ², its inverse V Σ⁻² Vᵀ (Eq. 10), both accurate to the
/// precision of J_s rather than of its square.
struct Whitened {
    /// Singular values of J_s.
    sigma: Vec<f64>,
    V: Mat<f64>,
    h: Vec<f64>,
    /// With full joints, the coordinates of J_s ([`super::compliance::information`]); None:
    /// the parameters themselves, scaled by D.
    coords: Option<Coordinates>,
    /// With full joints, the thin SVD (σ, V) of J_s with unit columns: what the
    /// identifiability check judges.
    equilibrated: Option<(Vec<f64>, Mat<f64>)>,
    /// With full joints, J_s itself (what [`Seen`] equilibrates again, its blind columns zero).
    Js: Option<Mat<f64>>,
}

/// The information coordinates θ with full joints: T = ∂k/∂θ D_θ of J_s = L⁻¹ (∂h/∂θ) D_θ,
/// the coordinates' names, θ and D_θ.
struct Coordinates {
    T: Mat<f64>,
    names: Vec<String>,
    theta: Vec<f64>,
    scales: Vec<f64>,
}

impl Whitened {
    /// The names of J_s's columns.
    fn names<'a>(&'a self, problem: &'a Problem<'_>) -> &'a [String] {
        self.coords.as_ref().map_or(&problem.names, |c| &c.names)
    }

    /// The right singular vectors as directions of the parameters themselves: V, or with full
    /// joints T V with unit columns (a direction of the compliance entries is the change T v of
    /// the stiffness entries, which the report names).
    fn parameter_directions(&self) -> std::borrow::Cow<'_, Mat<f64>> {
        match &self.coords {
            None => std::borrow::Cow::Borrowed(&self.V),
            Some(c) => {
                let TV = &c.T * &self.V;
                let norms: Vec<f64> = (0..TV.ncols()).map(|j| TV.col(j).norm_l2().max(1e-300)).collect();
                std::borrow::Cow::Owned(Mat::<f64>::from_fn(TV.nrows(), TV.ncols(), |i, j| {
                    TV[(i, j)] / norms[j]
                }))
            }
        }
    }
}

/// Columns of `M` multiplied by `scale` (M D, D = diag(scale)).
pub(crate) fn scale_columns(M: &Mat<f64>, scale: &[f64]) -> Mat<f64> {
    Mat::<f64>::from_fn(M.nrows(), M.ncols(), |i, j| M[(i, j)] * scale[j])
}

/// The model response h(k), the whitened, scaled Jacobian J_s = L⁻¹ (∂h/∂k) D and the scales
/// D = diag([`Problem::scales`]): the one place J is whitened and scaled (the covariance and
/// identifiability check here, the diagnosis baseline and its refits all use it).
///
/// # Errors
///
/// The errors of [`Problem::response_and_jacobian`] at `k` (a mechanism among them).
///
/// # Panics
///
/// If [`Problem::response_and_jacobian`] returns no Jacobian when asked for one; it always
/// does, so this does not happen.
pub fn whitened_scaled_jacobian(problem: &Problem<'_>, k: &[f64]) -> Result<WhitenedJacobian, Error> {
    let (h, J) = problem.response_and_jacobian(k, true)?;
    let Jw = problem.whiten(J.expect("requested"));
    let scales = problem.scales(k);
    let Js = scale_columns(&Jw, &scales);
    Ok(WhitenedJacobian { h, Js, scales })
}

/// What [`whitened_scaled_jacobian`] returns.
pub struct WhitenedJacobian {
    /// The model response h(k), in reading order.
    pub h: Vec<f64>,
    /// J_s = L⁻¹ (∂h/∂k) D.
    pub Js: Mat<f64>,
    /// The diagonal of D.
    pub scales: Vec<f64>,
}

fn whitened(problem: &Problem<'_>, k: &[f64]) -> Result<Whitened, Error> {
    let (h, Js, coords) = match super::compliance::information(problem, k) {
        // Full joints: the information matrix in their compliance entries.
        Some(info) => {
            let info = info?;
            let coords = Coordinates {
                T: info.T,
                names: info.names,
                theta: info.theta,
                scales: info.scales,
            };
            (info.h, info.Js, Some(coords))
        }
        None => {
            let WhitenedJacobian { h, Js, .. } = whitened_scaled_jacobian(problem, k)?;
            (h, Js, None)
        }
    };
    let svd = Js.thin_svd().map_err(|_| NumericalError::NoConvergence {
        what: "the identifiability check's whitened Jacobian".into(),
        operation: "the SVD",
    })?;
    let S = svd.S().column_vector();
    // With full joints the refusal is judged on J_s with unit columns (equilibrated, which
    // brings the condition number within a factor √p of the best diagonal scaling, van der
    // Sluis): a full joint's entries span orders of magnitude that no parameter scale
    // captures (its axial compliances are 1e-4 of its bending ones), and a scaling artefact is
    // not a design that cannot determine its parameters.
    let equilibrated = match &coords {
        Some(_) => {
            let (E, _) = unit_columns(&Js, 0.0);
            Some(singular_values_and_V(
                &E,
                "the identifiability check's equilibrated Jacobian",
            )?)
        }
        None => None,
    };
    Ok(Whitened {
        sigma: (0..S.nrows()).map(|i| S[i]).collect(),
        V: svd.V().to_owned(),
        h,
        Js: coords.as_ref().map(|_| Js.clone()),
        coords,
        equilibrated,
    })
}

/// Refuse a design whose information matrix is numerically singular (eigenvalue ratio
/// (σ_min/σ_max)² ≤ [`NOT_IDENTIFIABLE`]), naming the combination of parameters it cannot determine (the
/// right singular vector of σ_min). Returns the information matrix's condition number.
///
/// # Errors
///
/// - The errors of the whitened Jacobian at `k` ([`whitened_scaled_jacobian`], or the full
///   joints' information matrix).
/// - [`NumericalError::NoConvergence`] when its SVD does not converge.
/// - [`IdentifyError::NotIdentifiable`] naming the combination when the eigenvalue ratio is at
///   most [`NOT_IDENTIFIABLE`] (or NaN).
/// - [`IdentifyError::NoParameters`] when the problem has no parameter.
pub fn check_identifiable(problem: &Problem<'_>, k: &[f64]) -> Result<f64, Error> {
    condition_of(problem, &whitened(problem, k)?)
}

fn condition_of(problem: &Problem<'_>, w: &Whitened) -> Result<f64, Error> {
    match &w.equilibrated {
        Some((sigma, V)) => refuse_if_singular(sigma, V, w.names(problem)).map_err(|e| match e {
            Error::Identify(IdentifyError::NotIdentifiable { combination, ratio }) => IdentifyError::NotIdentifiable {
                combination: format!(
                    "{combination}; a full joint needs load cases whose wrenches on its region span all 6(n-1) \
                     relative directions (at least 6(n-1) independent cases: 12 for three branches), and \
                     sensors that see them"
                ),
                ratio,
            }
            .into(),
            other => other,
        }),
        None => refuse_if_singular(&w.sigma, &w.V, w.names(problem)),
    }
}

/// The check of [`check_identifiable`] on the thin SVD (`sigma`, `V`) of any scaled, whitened
/// Jacobian whose columns are `names` (the zone estimator's too): the condition number, or a
/// [`IdentifyError::NotIdentifiable`] naming the combination of σ_min.
pub(crate) fn refuse_if_singular(sigma: &[f64], V: &Mat<f64>, names: &[String]) -> Result<f64, Error> {
    // No parameter (every joint known): check_identifiable is public, so named here too.
    let Some((imin, lo)) = sigma.iter().copied().enumerate().min_by(|a, b| a.1.total_cmp(&b.1)) else {
        return Err(IdentifyError::NoParameters.into());
    };
    let hi = sigma.iter().copied().fold(0.0f64, f64::max);
    let ratio = if hi > 0.0 { (lo / hi).powi(2) } else { 0.0 };
    if ratio.is_nan() || ratio <= NOT_IDENTIFIABLE {
        let (combination, _) = combination_of(V, imin, names);
        return Err(IdentifyError::NotIdentifiable {
            combination: format!("the combination {combination} (changes relative to the parameter scales)"),
            ratio,
        }
        .into());
    }
    Ok(1.0 / ratio)
}

/// The information matrix J_sᵀJ_s is numerically singular, and the design refused
/// ([`check_identifiable`]), when its eigenvalue ratio λ_min/λ_max is at most this.
pub const NOT_IDENTIFIABLE: f64 = 1e-13;

/// A direction of the scaled information matrix J_sᵀJ_s whose eigenvalue λ = σ² gives a
/// standard deviation 1/σ above this, in units of the parameter scales ([`Problem::scales`]:
/// |k|, floored at 1e-2 of the joint's largest), is poorly determined: the data pin that
/// combination to no better than half its own size. The same eigen-decomposition and the same
/// naming of the combination as the identifiability check ([`check_identifiable`]), which
/// refuses a direction whose eigenvalue ratio is at most [`NOT_IDENTIFIABLE`]; this flag is its
/// soft form, on the eigenvalue itself, and is reported, not refused.
pub const POORLY_DETERMINED: f64 = 0.5;

/// The parameters of eigen-direction `a` with a component above 0.2 (flat indices), and the
/// direction written as a combination of parameter names, largest first.
fn combination(problem: &Problem<'_>, w: &Whitened, a: usize) -> (String, Vec<usize>) {
    combination_of(&w.parameter_directions(), a, &problem.names)
}

/// [`combination`] for column `a` of any right-singular-vector matrix `V` (rows: `names`).
fn combination_of(V: &Mat<f64>, a: usize, names: &[String]) -> (String, Vec<usize>) {
    let v = V.col(a);
    let mut terms: Vec<(f64, usize)> = (0..V.nrows())
        .map(|i| (v[i], i))
        .filter(|(c, _)| c.abs() > 0.2)
        .collect();
    terms.sort_by(|a, b| b.0.abs().total_cmp(&a.0.abs()));
    let text = terms
        .iter()
        .map(|(c, i)| format!("{:+.2}*{}", c, names[*i]))
        .collect::<Vec<_>>()
        .join(" ");
    (text, terms.iter().map(|&(_, i)| i).collect())
}

/// Flat indices of the parameters in directions of (`sigma`, `V`) whose std 1/σ exceeds
/// [`POORLY_DETERMINED`] (a component above 0.2, as [`combination`] counts), sorted.
pub(crate) fn poorly_determined_indices(sigma: &[f64], V: &Mat<f64>) -> Vec<usize> {
    let mut flagged = std::collections::BTreeSet::new();
    for (a, &s) in sigma.iter().enumerate() {
        if 1.0 / s > POORLY_DETERMINED {
            flagged.extend((0..V.nrows()).filter(|&i| V[(i, a)].abs() > 0.2));
        }
    }
    flagged.into_iter().collect()
}

/// The first sentence of the poorly-determined note: the `flagged` parameters by name and the
/// criterion.
fn poorly_named(problem: &Problem<'_>, flagged: &[usize]) -> String {
    let names: Vec<&str> = flagged.iter().map(|&i| problem.names[i].as_str()).collect();
    format!(
        "poorly determined: {} (each in a direction of the information matrix whose std exceeds {:.0}% of the \
         parameter scales)",
        names.join(", "),
        100.0 * POORLY_DETERMINED
    )
}

/// Flat indices (sorted) of the parameters in a poorly determined direction
/// ([`POORLY_DETERMINED`]), and a note naming them and the weakest combination (None when
/// every direction is well determined).
fn poorly_determined(problem: &Problem<'_>, w: &Whitened) -> (Vec<usize>, Option<String>) {
    let flagged = poorly_determined_indices(&w.sigma, &w.parameter_directions());
    let mut weakest: Option<(f64, usize)> = None;
    for (a, &s) in w.sigma.iter().enumerate() {
        let sd = 1.0 / s;
        if sd > POORLY_DETERMINED && weakest.is_none_or(|(b, _)| sd > b) {
            weakest = Some((sd, a));
        }
    }
    let Some((sd, a)) = weakest else { return (vec![], None) };
    let hi = w.sigma.iter().copied().fold(0.0f64, f64::max);
    let note = format!(
        "{}; the weakest is {} with a std of {:.0}% (eigenvalue ratio {:.2e}): more load cases or sensors, or a \
         simpler joint model",
        poorly_named(problem, &flagged),
        combination(problem, w, a).0,
        100.0 * sd,
        (w.sigma[a] / hi).powi(2)
    );
    (flagged, Some(note))
}

/// Eq. 10 at the estimate `k` of the paper's iterations or the full joint's compliance fit: the
/// covariance from the SVD of the whitened, scaled Jacobian (with full joints in their
/// compliance entries, carried to K_f's entries by ∂k/∂c).
///
/// With `undetermined` (Rust [`super::Options::refuse_undetermined`] false) a design the
/// identifiability check would refuse is reported instead: the directions whose eigenvalue
/// ratio is at most [`NOT_IDENTIFIABLE`] (judged as the check judges them) are left out of the
/// covariance (its pseudo-inverse on the others), χ²'s degrees of freedom count the others
/// only, and every parameter those directions touch has its std withheld (`not_determined`):
/// a coordinate whose unit vector has a projection above [`NULL_PROJECTION`] on them, and with
/// full joints every stiffness entry of a joint with such a compliance entry (K_f = C_f⁻¹ mixes
/// them all).
///
/// # Errors
///
/// The errors of the whitened Jacobian and of [`check_identifiable`] (not
/// [`IdentifyError::NotIdentifiable`] with `undetermined`), and an overflow of a number of
/// the estimate that is not withheld.
pub(crate) fn finish(
    problem: &Problem<'_>,
    k: Vec<f64>,
    history: Vec<IterRecord>,
    converged: bool,
    iterations: usize,
    notes: Vec<String>,
    undetermined: bool,
) -> Result<Estimate, Error> {
    let w = whitened(problem, &k)?;
    let (condition, seen) = match condition_of(problem, &w) {
        Ok(c) => (c, None),
        Err(Error::Identify(IdentifyError::NotIdentifiable { .. })) if undetermined => {
            let seen = Seen::of(&w)?;
            (seen.condition, Some(seen))
        }
        Err(e) => return Err(e),
    };
    let null: &[usize] = seen.as_ref().map_or(&[], |s| &s.null);
    let h = w.h.clone();
    let p = k.len();
    // Eq. (10) in scaled form: V_s = (J_sᵀ J_s)⁻¹ = V Σ⁻² Vᵀ (on the determined directions).
    let withheld_theta = seen.as_ref().map_or_else(|| vec![false; p], Seen::touched);
    let Vs = match &seen {
        None => Mat::<f64>::from_fn(p, p, |i, j| {
            (0..w.sigma.len())
                .map(|a| w.V[(i, a)] * w.V[(j, a)] / (w.sigma[a] * w.sigma[a]))
                .sum()
        }),
        Some(s) => s.scaled_covariance(&withheld_theta),
    };
    let withheld: Vec<bool> = match &w.coords {
        // K_f = C_f⁻¹: every stiffness entry of a block depends on each of its compliance
        // entries (T's block is full), so one withheld compliance entry withholds them all.
        Some(c) => (0..p)
            .map(|i| (0..p).any(|j| withheld_theta[j] && c.T[(i, j)] != 0.0))
            .collect(),
        None => withheld_theta.clone(),
    };
    let nan_if = |flags: &[bool], i: usize, j: usize, v: f64| if flags[i] || flags[j] { f64::NAN } else { v };
    let covariance = match &w.coords {
        // Cov_k = T V_s Tᵀ: carried from the compliance entries by ∂k/∂c.
        Some(c) => {
            let C = &c.T * &Vs * c.T.transpose();
            Mat::<f64>::from_fn(p, p, |i, j| nan_if(&withheld, i, j, 0.5 * (C[(i, j)] + C[(j, i)])))
        }
        None => {
            let sc = problem.scales(&k);
            Mat::<f64>::from_fn(p, p, |i, j| nan_if(&withheld, i, j, Vs[(i, j)] * sc[i] * sc[j]))
        }
    };
    let std: Vec<f64> = (0..p).map(|i| covariance[(i, i)].sqrt()).collect();
    let correlation = Mat::<f64>::from_fn(p, p, |i, j| covariance[(i, j)] / (std[i] * std[j]));
    let r = problem.whitened_residual(&h);
    let residuals: Vec<f64> = (0..r.nrows()).map(|i| r[(i, 0)]).collect();
    let chi2 = r.squared_norm_l2();
    check_finite(&k, &std, &covariance, &residuals, &withheld, chi2, condition)?;
    for j in 0..p {
        for i in 0..p {
            if !(withheld[i] || withheld[j]) {
                crate::error::finite_or_overflow(
                    || format!("correlation of the estimates ({i}, {j})"),
                    correlation[(i, j)],
                )?;
            }
        }
    }
    let bound = at_bound(problem, &k);
    let n_iteration_notes = notes.len();
    let mut notes = notes;
    let not_determined: Vec<usize> = (0..p).filter(|&i| withheld[i]).collect();
    let poorly = if null.is_empty() {
        let (poorly, note) = poorly_determined(problem, &w);
        notes.extend(note);
        poorly
    } else {
        let seen = seen.as_ref().expect("null directions come from it");
        notes.push(seen.note(w.names(problem), w.coords.is_some(), not_determined.len()));
        // The directions the readings see: a parameter whose std is reported and exceeds half
        // its scale in one of them is flagged as without blind directions.
        let flagged: Vec<usize> = poorly_determined_indices(&w.sigma, &w.parameter_directions())
            .into_iter()
            .filter(|&i| !withheld[i])
            .collect();
        if !flagged.is_empty() {
            notes.push(poorly_named(problem, &flagged));
        }
        flagged
    };
    for &j in &bound {
        notes.push(format!(
            "{} = {:.3e} ran to its lower bound (below {AT_BOUND:.0e} of its joint's median): a symptom of \
             an unmodelled effect, not a stiffness; its std is not an interior-point std and is withheld",
            problem.names[j], k[j]
        ));
    }
    let information_coordinates = w.coords.as_ref().map(|c| {
        let cov = Mat::<f64>::from_fn(p, p, |i, j| {
            nan_if(&withheld_theta, i, j, Vs[(i, j)] * c.scales[i] * c.scales[j])
        });
        InformationCoordinates {
            names: c.names.clone(),
            values: c.theta.clone(),
            std: (0..p).map(|i| cov[(i, i)].sqrt()).collect(),
            covariance: cov,
            not_determined: (0..p).filter(|&i| withheld_theta[i]).collect(),
        }
    });
    Ok(Estimate {
        information_coordinates,
        names: problem.names.clone(),
        values: k,
        covariance,
        std,
        correlation,
        residuals,
        chi2,
        dof: problem.n_readings() - (p - null.len()),
        iterations,
        converged,
        history,
        condition,
        notes,
        n_iteration_notes,
        at_bound: bound,
        poorly_determined: poorly,
        stop: None,
        optimality: None,
        restarts: 0,
        not_determined,
    })
}

/// `J` with unit columns (van der Sluis' equilibration), and its column norms: a column of norm
/// at most `cut` times the largest (or zero, or not a number) is left zero ([`SEEN_COLUMN`];
/// `cut` 0: only a zero column).
pub(crate) fn unit_columns(J: &Mat<f64>, cut: f64) -> (Mat<f64>, Vec<f64>) {
    let norms: Vec<f64> = (0..J.ncols()).map(|j| J.col(j).norm_l2()).collect();
    let floor = if cut > 0.0 {
        cut * norms.iter().copied().fold(0.0f64, f64::max)
    } else {
        0.0
    };
    let E = Mat::<f64>::from_fn(J.nrows(), J.ncols(), |i, j| {
        if norms[j] > floor {
            J[(i, j)] / norms[j]
        } else {
            0.0
        }
    });
    (E, norms)
}

/// The singular values and right singular vectors of `M` (its thin SVD); `what` names it in
/// the error when the SVD does not converge.
pub(crate) fn singular_values_and_V(M: &Mat<f64>, what: &str) -> Result<(Vec<f64>, Mat<f64>), Error> {
    let svd = M.thin_svd().map_err(|_| NumericalError::NoConvergence {
        what: what.into(),
        operation: "the SVD",
    })?;
    let S = svd.S().column_vector();
    Ok(((0..S.nrows()).map(|i| S[i]).collect(), svd.V().to_owned()))
}

/// The directions of singular values `sigma` that carry no information (eigenvalue ratio
/// (σ_a/σ_max)² at most [`NOT_IDENTIFIABLE`], or not a number; all of them when σ_max is not
/// positive), and the condition number (σ_max/σ_min)² over the others (1 when none is left).
pub(crate) fn null_and_condition(sigma: &[f64]) -> (Vec<usize>, f64) {
    let hi = sigma.iter().copied().fold(0.0f64, f64::max);
    let null: Vec<usize> = (0..sigma.len())
        .filter(|&a| hi <= 0.0 || sigma[a].is_nan() || (sigma[a] / hi).powi(2) <= NOT_IDENTIFIABLE)
        .collect();
    let lo = (0..sigma.len())
        .filter(|a| !null.contains(a))
        .map(|a| sigma[a])
        .fold(f64::INFINITY, f64::min);
    let condition = if lo.is_finite() && lo > 0.0 {
        (hi / lo).powi(2)
    } else {
        1.0
    };
    (null, condition)
}

/// A coordinate whose unit vector has a projection of at least this norm on the directions the
/// readings do not see (`covariance::finish` with `undetermined`) is not determined: its variance is
/// unbounded however small the projection. The threshold sits well above the SVD's round-off
/// (about 1e-9 here): a coordinate projecting by less than it keeps the finite std of the
/// directions seen, its blind part (below 1e-6 of its unit vector) ignored.
pub const NULL_PROJECTION: f64 = 1e-6;

/// A column of J_s whose norm is at most this share of the largest column's is round-off, not
/// a reading's sensitivity: the directions seen (`covariance::Seen`) treat it as zero before
/// the others are equilibrated.
/// Scaling such a column to unit norm, as the identifiability check does, would blow its
/// round-off up into a direction of its own (on a full joint loaded at one branch only, the
/// blind compliance entries' columns are 1e-18 to 2e-14 of the largest, and equilibrated they
/// mixed the determined cross entries into the blind directions). Far below any sensitivity the
/// equilibrated check counts as seen: a column scaled down by 1e-7 against the others, and
/// determined, stays determined (`tests/python/test_joint_models.py`).
pub const SEEN_COLUMN: f64 = 1e-11;

/// The directions the readings see, for a fit that reports the others ([`finish`] with
/// `undetermined`): the thin SVD of J_s with unit columns (with full joints; J_s itself
/// otherwise), columns of norm at most [`SEEN_COLUMN`] of the largest set to zero, and its
/// directions of eigenvalue ratio at most [`NOT_IDENTIFIABLE`] (`null`).
struct Seen {
    sigma: Vec<f64>,
    V: Mat<f64>,
    /// The column norms of J_s (ones without full joints).
    norms: Vec<f64>,
    null: Vec<usize>,
    /// The condition number on the directions seen.
    condition: f64,
}

impl Seen {
    fn of(w: &Whitened) -> Result<Seen, Error> {
        let (sigma, V, norms) = match &w.Js {
            Some(Js) => {
                let (E, norms) = unit_columns(Js, SEEN_COLUMN);
                let (sigma, V) = singular_values_and_V(&E, "the seen directions' equilibrated Jacobian")?;
                (sigma, V, norms)
            }
            None => (w.sigma.clone(), w.V.clone(), vec![1.0; w.V.nrows()]),
        };
        let (null, condition) = null_and_condition(&sigma);
        Ok(Seen {
            sigma,
            V,
            norms,
            null,
            condition,
        })
    }

    /// A generalized inverse of J_sᵀ J_s on the directions seen: with J_s = E N (E of unit
    /// columns, N their norms), N⁻¹ V_E Σ_E⁻² V_Eᵀ N⁻¹ over them (any generalized inverse gives
    /// the same variance for what the readings determine), with the rows and columns of the
    /// `withheld` coordinates zero (their std is withheld, and a column of zero norm must not
    /// carry 0/0 into the others through T V_s Tᵀ).
    fn scaled_covariance(&self, withheld: &[bool]) -> Mat<f64> {
        let p = self.V.nrows();
        Mat::<f64>::from_fn(p, p, |i, j| {
            if withheld[i] || withheld[j] {
                return 0.0;
            }
            let s: f64 = (0..self.sigma.len())
                .filter(|a| !self.null.contains(a))
                .map(|a| self.V[(i, a)] * self.V[(j, a)] / (self.sigma[a] * self.sigma[a]))
                .sum();
            s / (self.norms[i] * self.norms[j])
        })
    }

    /// Which coordinates the directions not seen touch ([`NULL_PROJECTION`]).
    fn touched(&self) -> Vec<bool> {
        (0..self.V.nrows())
            .map(|i| {
                self.null
                    .iter()
                    .map(|&a| self.V[(i, a)] * self.V[(i, a)])
                    .sum::<f64>()
                    .sqrt()
                    >= NULL_PROJECTION
            })
            .collect()
    }

    /// The note of a fit with directions the readings do not see (`names`: J_s's columns).
    fn note(&self, names: &[String], full: bool, withheld: usize) -> String {
        let hi = self.sigma.iter().copied().fold(0.0f64, f64::max);
        let weakest = self
            .null
            .iter()
            .copied()
            .min_by(|&a, &b| self.sigma[a].total_cmp(&self.sigma[b]))
            .expect("called with a direction");
        let ratio = if hi > 0.0 {
            (self.sigma[weakest] / hi).powi(2)
        } else {
            0.0
        };
        format!(
            "not determined by this test: {} of the {} directions of the parameters{} (eigenvalue ratio at most \
             {NOT_IDENTIFIABLE:.0e}; the weakest, at {ratio:.2e}, is {}); the fit reaches the minimum of chi2 along \
             the others, chi2's dof count those only, and the std of the {withheld} parameters they touch is \
             withheld",
            self.null.len(),
            self.sigma.len(),
            if full {
                " in their information coordinates (a full joint's compliance entries)"
            } else {
                ""
            },
            combination_of(&self.V, weakest, names).0,
        )
    }
}

/// χ²'s degrees of freedom at the estimate. Without a prior, n less the rank of the free
/// columns: a direction the readings do not see is not fitted. With a prior (whose rows are
/// stacked below the readings' in `U`, the left singular vectors of the free columns), n less
/// the effective number of parameters the readings fit, tr(H) over the readings' rows of the
/// hat matrix H = U Uᵀ (Spiegelhalter et al.'s p_D, rounded): a spring the prior holds costs no
/// degree of freedom, and a test with fewer readings than springs keeps its dof ≥ 0.
fn degrees_of_freedom(n: usize, rank: usize, prior: bool, U: &Mat<f64>, null: &[usize]) -> usize {
    if !prior {
        return n.saturating_sub(rank);
    }
    let leverage: f64 = (0..U.ncols())
        .filter(|a| !null.contains(a))
        .map(|a| (0..n).map(|i| U[(i, a)] * U[(i, a)]).sum::<f64>())
        .sum();
    n.saturating_sub(leverage.round() as usize)
}

/// The estimate at the end of the trust-region driver ([`super::fit::minimize`]), in the
/// driver's coordinates x (ln k for a spring): Eq. 10's covariance V_x = (A_Fᵀ A_F)⁻¹ = V Σ⁻² Vᵀ
/// from the thin SVD of the whitened Jacobian A_F of the free coordinates (with a prior: its
/// rows stacked below, so V_x is the posterior covariance), carried to k by ∂k/∂x. A coordinate
/// held at its bound has no interior-point std: its std and covariance row are NaN (not a
/// number, never a made-up one), it is named in `at_bound`, and χ²'s degrees of freedom count
/// the directions the fit determines only (n − rank of the free columns; the rank leaves out
/// the directions of [`Estimate::not_determined`]).
pub(crate) fn finish_fit(
    problem: &Problem<'_>,
    res: &super::fit::JointResidual<'_, '_>,
    end: super::fit::Outcome,
    history: Vec<IterRecord>,
    iterations: usize,
    restarts: usize,
    mut notes: Vec<String>,
) -> Result<Estimate, Error> {
    use super::fit::Residual;
    // The notes given are about the iteration; the ones added here are about the estimate.
    let n_iteration_notes = notes.len();
    let k = res.to_k(&end.x);
    let (r, A) = res.evaluate(&end.x, true)?.ok_or(IdentifyError::InadmissibleEstimate)?;
    let A = A.expect("requested");
    let p = k.len();
    let n = problem.n_readings();
    let FreeSvd { sigma, V, U, q } = free_svd(&A, &end.held)?;
    let Undetermined {
        null,
        not_determined,
        condition,
    } = undetermined(&sigma, &V);
    let withheld: Vec<bool> = (0..p).map(|i| end.held[i] || not_determined.contains(&i)).collect();
    let covariance = driver_covariance(&sigma, &V, &null, &res.dk_dx(&k), &withheld);
    for &a in &null {
        let hi = sigma.iter().copied().fold(0.0f64, f64::max);
        notes.push(format!(
            "not determined by this test: the combination {} (eigenvalue ratio {:.2e}, below {NOT_IDENTIFIABLE:.0e}); \
             the std of the parameters in it is withheld",
            combination_of(&V, a, &problem.names).0,
            if hi > 0.0 { (sigma[a] / hi).powi(2) } else { 0.0 }
        ));
    }
    let std: Vec<f64> = (0..p).map(|i| covariance[(i, i)].sqrt()).collect();
    let correlation = Mat::<f64>::from_fn(p, p, |i, j| covariance[(i, j)] / (std[i] * std[j]));
    let residuals: Vec<f64> = r[..n].to_vec();
    let chi2: f64 = residuals.iter().map(|v| v * v).sum();
    check_finite(&k, &std, &covariance, &residuals, &withheld, chi2, condition)?;
    // A direction the readings do not see at all is not determined (its note above), not poorly
    // determined, and a parameter whose std is withheld is not listed with one (a new-user test
    // found a spring named "not determined" and then "poorly determined, std 8590845%").
    let seen: Vec<usize> = (0..sigma.len()).filter(|a| !null.contains(a)).collect();
    let sigma_seen: Vec<f64> = seen.iter().map(|&a| sigma[a]).collect();
    let V_seen = Mat::<f64>::from_fn(V.nrows(), seen.len(), |i, c| V[(i, seen[c])]);
    let mut poorly = poorly_determined_indices(&sigma_seen, &V_seen);
    poorly.retain(|i| !not_determined.contains(i));
    if let Some(note) = poorly_note(problem, &sigma_seen, &V_seen, &poorly, res.prior.is_some()) {
        notes.push(note);
    }
    let bound: Vec<usize> = (0..p).filter(|&j| end.held[j]).collect();
    notes.extend(held_notes(problem, res, &end.x, &k, &bound));
    if let Some(prior) = &res.prior {
        let prior_part: f64 = r[n..].iter().map(|v| v * v).sum();
        let own: Vec<String> = prior.factors.iter().map(|(k, f)| format!("{k} {f}")).collect();
        let own = if own.is_empty() {
            String::new()
        } else {
            format!("; own factors: {}", own.join(", "))
        };
        notes.push(format!(
            "maximum a-posteriori estimate: log-normal prior on each spring around its nominal value (factor {}, \
             std of ln k {:.3}{own}); std and covariance are posterior; the prior's rows add {prior_part:.3} to the \
             objective (chi2 {chi2:.3} is the readings' part alone)",
            prior.factor,
            prior.sigma_ln()
        ));
    }
    Ok(Estimate {
        not_determined,
        n_iteration_notes,
        information_coordinates: None,
        names: problem.names.clone(),
        values: k,
        covariance,
        std,
        correlation,
        residuals,
        chi2,
        dof: degrees_of_freedom(n, q - null.len(), res.prior.is_some(), &U, &null),
        iterations,
        converged: end.reason.converged(),
        history,
        condition,
        notes,
        at_bound: bound,
        poorly_determined: poorly,
        stop: Some(end.reason),
        optimality: Some(end.optimality),
        restarts,
    })
}

/// The thin SVD A_F = U Σ Vᵀ of the free columns of A (those not `held`), with V's rows
/// scattered to the full parameter index (zero rows for held coordinates, so that the
/// combinations are named by parameter), and q the number of free columns.
struct FreeSvd {
    sigma: Vec<f64>,
    V: Mat<f64>,
    U: Mat<f64>,
    q: usize,
}

fn free_svd(A: &Mat<f64>, held: &[bool]) -> Result<FreeSvd, Error> {
    let p = held.len();
    let free: Vec<usize> = (0..p).filter(|&j| !held[j]).collect();
    let q = free.len();
    if q == 0 {
        return Ok(FreeSvd {
            sigma: vec![],
            V: Mat::<f64>::zeros(p, 0),
            U: Mat::<f64>::zeros(A.nrows(), 0),
            q,
        });
    }
    let Af = Mat::<f64>::from_fn(A.nrows(), q, |i, j| A[(i, free[j])]);
    let svd = Af.thin_svd().map_err(|_| NumericalError::NoConvergence {
        what: "the covariance's whitened Jacobian".into(),
        operation: "the SVD",
    })?;
    let S = svd.S().column_vector();
    let mut V = Mat::<f64>::zeros(p, q);
    for (j, &f) in free.iter().enumerate() {
        for a in 0..q {
            V[(f, a)] = svd.V()[(j, a)];
        }
    }
    Ok(FreeSvd {
        sigma: (0..S.nrows()).map(|i| S[i]).collect(),
        V,
        U: svd.U().to_owned(),
        q,
    })
}

/// The directions of the free SVD that carry no information at all and what follows from
/// them ([`undetermined`]).
struct Undetermined {
    /// Indices of the singular directions whose eigenvalue ratio is at most
    /// [`NOT_IDENTIFIABLE`].
    null: Vec<usize>,
    /// Parameters with a component above 0.2 in one of them, sorted.
    not_determined: Vec<usize>,
    /// The condition number of the information matrix on the other directions.
    condition: f64,
}

/// Directions whose eigenvalue ratio is at most NOT_IDENTIFIABLE carry no information at all (a
/// spring that went so stiff or so soft that the readings no longer see it, before reaching its
/// bound): they are reported as not determined, and the covariance is the pseudo-inverse on the
/// others; a parameter with a component above 0.2 in such a direction has its std withheld,
/// like one held at its bound.
fn undetermined(sigma: &[f64], V: &Mat<f64>) -> Undetermined {
    let (null, condition) = null_and_condition(sigma);
    let mut not_determined: Vec<usize> = (0..V.nrows())
        .filter(|&i| null.iter().any(|&a| V[(i, a)].abs() > 0.2))
        .collect();
    not_determined.sort_unstable();
    Undetermined {
        null,
        not_determined,
        condition,
    }
}

/// Eq. 10 in k: V_k = diag(∂k/∂x) V Σ⁻² Vᵀ diag(∂k/∂x) on the directions not in `null`,
/// symmetrized; NaN in the rows and columns of a `withheld` parameter.
fn driver_covariance(sigma: &[f64], V: &Mat<f64>, null: &[usize], dkdx: &[f64], withheld: &[bool]) -> Mat<f64> {
    let p = V.nrows();
    let mut covariance = Mat::<f64>::from_fn(p, p, |i, j| {
        if withheld[i] || withheld[j] {
            f64::NAN
        } else {
            dkdx[i]
                * dkdx[j]
                * (0..V.ncols())
                    .filter(|a| !null.contains(a))
                    .map(|a| V[(i, a)] * V[(j, a)] / (sigma[a] * sigma[a]))
                    .sum::<f64>()
        }
    });
    for i in 0..p {
        for j in 0..i {
            let v = 0.5 * (covariance[(i, j)] + covariance[(j, i)]);
            covariance[(i, j)] = v;
            covariance[(j, i)] = v;
        }
    }
    covariance
}

/// Every number of the estimate that is not withheld must be finite.
fn check_finite(
    k: &[f64],
    std: &[f64],
    covariance: &Mat<f64>,
    residuals: &[f64],
    withheld: &[bool],
    chi2: f64,
    condition: f64,
) -> Result<(), Error> {
    crate::error::finite_or_overflow(|| "chi-square of the estimate".into(), chi2)?;
    crate::error::all_finite("estimated parameters", k)?;
    let kept: Vec<usize> = (0..k.len()).filter(|&i| !withheld[i]).collect();
    let kept_std: Vec<f64> = kept.iter().map(|&j| std[j]).collect();
    crate::error::all_finite("standard deviations of the estimates", &kept_std)?;
    crate::error::all_finite("whitened residuals", residuals)?;
    for &j in &kept {
        for &i in &kept {
            crate::error::finite_or_overflow(|| format!("covariance of the estimates ({i}, {j})"), covariance[(i, j)])?;
        }
    }
    crate::error::finite_or_overflow(|| "condition number of the information matrix".into(), condition)?;
    Ok(())
}

/// A note for each parameter `bound` held at its bound by the driver, naming the side.
fn held_notes(
    problem: &Problem<'_>,
    res: &super::fit::JointResidual<'_, '_>,
    x: &[f64],
    k: &[f64],
    bound: &[usize],
) -> Vec<String> {
    use super::fit::Residual;
    let (lo, hi) = res.bounds();
    bound
        .iter()
        .map(|&j| {
            let side = if x[j] >= hi[j] - 1e-9 * (1.0 + hi[j].abs()) {
                "upper (the joint rigid to this test)"
            } else if x[j] <= lo[j] + 1e-9 * (1.0 + lo[j].abs()) {
                "lower (the joint a hinge to this test)"
            } else {
                "a"
            };
            format!(
                "{} = {:.3e} is held at its {side} bound ({:.0e} times the nominal value either way): not determined \
                 by this test, which keeps improving towards that limit; its std is withheld and chi-square's degrees \
                 of freedom count the free parameters only",
                problem.names[j],
                k[j],
                super::fit::SPRING_BOUND_FACTOR
            )
        })
        .collect()
}

/// The note naming the poorly determined parameters and the weakest combination, for the
/// driver's SVD (`V` rows by parameter).
fn poorly_note(problem: &Problem<'_>, sigma: &[f64], V: &Mat<f64>, flagged: &[usize], prior: bool) -> Option<String> {
    if flagged.is_empty() {
        return None;
    }
    let (sd, a) = sigma
        .iter()
        .enumerate()
        .map(|(a, &s)| (1.0 / s, a))
        .filter(|&(sd, _)| sd > POORLY_DETERMINED)
        .max_by(|x, y| x.0.total_cmp(&y.0))?;
    let hi = sigma.iter().copied().fold(0.0f64, f64::max);
    let names: Vec<&str> = flagged.iter().map(|&i| problem.names[i].as_str()).collect();
    Some(format!(
        "poorly determined{}: {} (each in a direction whose std exceeds {:.0}% of the parameter); the weakest is {} \
         with a std of {:.0}% (eigenvalue ratio {:.2e}): more load cases or sensors where they see it, {}, or a \
         simpler joint model",
        if prior { " even with the prior" } else { "" },
        names.join(", "),
        100.0 * POORLY_DETERMINED,
        combination_of(V, a, &problem.names).0,
        100.0 * sd,
        (sigma[a] / hi).powi(2),
        if prior { "a narrower prior" } else { "a prior" }
    ))
}

impl Estimate {
    /// The notes about the iteration that reached this estimate, without the ones about the
    /// estimate itself (a spring at its lower bound, a poorly determined direction): what a fit
    /// that starts from this estimate may carry over, since those hold at this point only.
    pub fn iteration_notes(&self) -> &[String] {
        &self.notes[..self.n_iteration_notes]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With a prior, χ²'s dof is n − p_D, p_D = tr(A_d (A_dᵀA_d + I/σ²)⁻¹ A_dᵀ) = Σ λ/(λ + 1/σ²)
    /// over the eigenvalues λ of A_dᵀA_d (computed here by nalgebra's symmetric eigensolver,
    /// independently of the SVD the estimator uses); without one, n − rank.
    #[test]
    fn prior_dof_is_the_readings_share_of_the_hat_matrix_trace() {
        let (n, p, sigma) = (6usize, 9usize, 0.7f64);
        let a = |i: usize, j: usize| ((i * 7 + j * 3) % 11) as f64 / 3.0 - 1.5 + if i == j { 2.0 } else { 0.0 };
        let stacked = Mat::<f64>::from_fn(n + p, p, |i, j| {
            if i < n {
                a(i, j)
            } else if i - n == j {
                1.0 / sigma
            } else {
                0.0
            }
        });
        let U = stacked.thin_svd().expect("svd").U().to_owned();
        let Ad = nalgebra::DMatrix::<f64>::from_fn(n, p, a);
        let eig = nalgebra::SymmetricEigen::new(Ad.transpose() * &Ad);
        let p_d: f64 = eig.eigenvalues.iter().map(|l| l / (l + 1.0 / (sigma * sigma))).sum();
        assert!(p_d > 1.0 && p_d < n as f64, "a case where rounding matters: {p_d}");
        assert_eq!(degrees_of_freedom(n, p, true, &U, &[]), n - p_d.round() as usize);
        assert_eq!(degrees_of_freedom(20, 9, false, &U, &[]), 11);
        assert_eq!(degrees_of_freedom(6, 9, false, &U, &[]), 0, "never below zero");
    }
}
