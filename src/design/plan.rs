//! Stage 4: the plan, a serializable test design (`flexjoint design --out PLAN.json`), and the
//! same figures for a given layout (`--compare LAYOUT.json`).
//!
//! A layout's figures come from the thin SVD of its stacked whitened Jacobian J = U Σ Vᵀ (rows
//! a_{i,c} of [`super::information`]): the predicted covariance of x = ln k is V Σ⁻² Vᵀ (Eq. 10,
//! never formed as an inverse of JᵀJ), std_p = (Σ_j V_pj² / σ_j²)^½, ln det I = 2 Σ ln σ_j, and
//! a right singular vector with 1/σ_j > [`POORLY_DETERMINED`] is a combination the test pins to
//! no better than half its size (the estimator's own threshold).
#![allow(non_snake_case)]

use super::candidates::{Candidates, ChannelKind};
use super::discriminate::{self, Discrimination, Discriminator};
use super::greedy::{self, Budget, Criterion, Selection};
use super::information::{information, Information, Noise};
use super::DesignError;
use crate::frame::model::DofLabel;
use crate::frame::{Model, Structure};
use crate::identify::covariance::{NOT_IDENTIFIABLE, POORLY_DETERMINED};
use crate::progress::Progress;
use crate::util::num;
use crate::Error;
use faer::Mat;
use serde::{Deserialize, Serialize};

/// The plan format's name and version.
pub const FORMAT: &str = "flexjoint-design-plan/1";

/// The default target on every spring's predicted std in ln k (issue 23: 0.1, ≈ 10 %).
pub const TARGET_STD: f64 = 0.1;

/// At most this many bisection steps in the search for the smallest budget that meets the target.
pub const MAX_BUDGET_TRIES: usize = 20;

/// The progress stage of the search for the smallest budget ([`design_with`]): the layouts
/// optimized, of at most 1 + [`MAX_BUDGET_TRIES`].
pub const BUDGET_SEARCH: &str = "smallest budget search";

fn default_target() -> f64 {
    TARGET_STD
}

fn default_goal() -> String {
    "identify".into()
}

fn yes() -> bool {
    true
}

fn default_alpha() -> f64 {
    discriminate::DEFAULT_ALPHA
}

/// What `fj.design` and `flexjoint design` ask for.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Request {
    /// The channels and load cases the design may choose from (default: every unsupported node
    /// translation and joint branch rotation, every load case).
    #[serde(default)]
    pub candidates: Candidates,
    /// How many channels and load cases the test may use.
    #[serde(default)]
    pub budget: Budget,
    /// identify (D-, A-, E- or MV-optimal for the joint parameters) | discriminate (T-optimal
    /// separation of the effect families, [`discriminate`]) | both (the compound DT criterion).
    #[serde(default = "default_goal")]
    pub goal: String,
    /// The level at which a pair of families counts as separable (discriminate, both).
    #[serde(default = "default_alpha")]
    pub alpha: f64,
    /// The optimality criterion of the goal identify (default D).
    #[serde(default)]
    pub criterion: Criterion,
    /// The noise model that gives each reading's σ.
    #[serde(default)]
    pub noise: Noise,
    /// The target on every spring's predicted std in ln k (default [`TARGET_STD`], ≈ 10 %).
    #[serde(default = "default_target")]
    pub target: f64,
    /// A layout to evaluate beside the design (`--compare`).
    #[serde(default)]
    pub compare: Option<Layout>,
    /// Search larger budgets for the smallest that meets `target` when this one does not.
    #[serde(default = "yes")]
    pub search_budget: bool,
}

impl Default for Request {
    /// Every field's default, the ones a request (JSON) that omits it gets: the default
    /// candidates and budget, goal identify, alpha [`discriminate::DEFAULT_ALPHA`], criterion D,
    /// the default noise, target [`TARGET_STD`], the budget search on. The bindings export it
    /// (`flexjoint.DESIGN_DEFAULTS`), so that the Python signatures and the command line show
    /// these values and state none of their own.
    fn default() -> Self {
        Request {
            candidates: Candidates::default(),
            budget: Budget::default(),
            goal: default_goal(),
            alpha: default_alpha(),
            criterion: Criterion::default(),
            noise: Noise::default(),
            target: default_target(),
            compare: None,
            search_budget: yes(),
        }
    }
}

/// A layout given by name: channels and load cases (the `--compare` file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layout {
    /// The channels read, as DOF labels.
    pub channels: Vec<DofLabel>,
    /// The load cases run, by name.
    pub cases: Vec<String>,
}

/// One chosen channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedChannel {
    /// The channel's DOF.
    #[serde(flatten)]
    pub label: DofLabel,
    /// A gauge (translation) or an inclinometer (rotation).
    pub kind: ChannelKind,
    /// A channel the rig already has (outside the budget).
    pub fixed: bool,
}

/// A combination of parameters that the layout determines poorly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Combination {
    /// Its predicted std in ln k (1/σ_j); None where the layout carries no information on it.
    pub std: Option<f64>,
    /// Unit direction over the parameters, entries below 0.05 in magnitude left out.
    pub direction: Vec<(String, f64)>,
}

/// The predicted figures of one layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Figures {
    /// The parameter names, in the order of `std`.
    pub names: Vec<String>,
    /// Predicted std of each parameter in ln k; None where the layout does not determine it.
    pub std: Vec<Option<f64>>,
    /// The largest entry of `std` (in ln k); None when some parameter is not determined.
    pub worst_std: Option<f64>,
    /// ln det I; None when I is singular.
    pub log_det: Option<f64>,
    /// Right singular vectors with 1/σ_j above [`POORLY_DETERMINED`] or in the null space:
    /// combinations the layout pins to no better than half their size.
    pub poorly_determined: Vec<Combination>,
    /// Number of readings: (channel, load case) pairs, the rows of J.
    pub readings: usize,
    /// How well the layout tells the effect families apart (goals discriminate and both).
    #[serde(default)]
    pub discrimination: Option<Discrimination>,
}

/// The test design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The plan format's name and version, [`FORMAT`].
    pub format: String,
    /// The goal designed for: `identify`, `discriminate` or `both`.
    pub goal: String,
    /// The criterion used.
    pub criterion: Criterion,
    /// The noise model used.
    pub noise: Noise,
    /// The budget given.
    pub budget: Budget,
    /// Number of selectable candidate channels (the rig's fixed ones not counted).
    pub candidate_channels: usize,
    /// Number of candidate load cases.
    pub candidate_cases: usize,
    /// The chosen channels, the rig's fixed ones included.
    pub channels: Vec<PlannedChannel>,
    /// The chosen load cases.
    pub cases: Vec<String>,
    /// The predicted figures of the chosen layout.
    pub figures: Figures,
    /// The target on the worst predicted std in ln k.
    pub target: f64,
    /// Whether the chosen layout's worst std meets `target`.
    pub target_met: bool,
    /// The worst std with every candidate channel read in every candidate case: no layout of
    /// these candidates can do better (the information only grows with readings).
    pub bound_worst_std: Option<f64>,
    /// When the budget misses the target: the smallest budget found that meets it (the given
    /// budget scaled up in proportion), None when no layout of the candidates does.
    pub smallest_budget: Option<Budget>,
    /// The figures of the `compare` layout under the same noise model; None without one.
    pub compare: Option<Figures>,
    /// How the design was made (passes, exchanges, the budget search) and what to know about it.
    pub notes: Vec<String>,
}

/// The figures of a stacked whitened Jacobian `J` whose columns are `names` (module doc).
///
/// # Errors
///
/// [`NumericalError::NoConvergence`](crate::NumericalError::NoConvergence) when the SVD of
/// `J` does not converge.
pub fn figures(J: &Mat<f64>, names: &[String]) -> Result<Figures, Error> {
    let p = names.len();
    // Pad to at least p rows so the thin SVD has p singular values (the missing ones are 0).
    let Jp = Mat::<f64>::from_fn(J.nrows().max(p), p, |i, j| if i < J.nrows() { J[(i, j)] } else { 0.0 });
    let svd = Jp.thin_svd().map_err(|_| crate::NumericalError::NoConvergence {
        what: "design figures".into(),
        operation: "the SVD",
    })?;
    let s: Vec<f64> = (0..p).map(|j| svd.S()[j]).collect();
    let V = svd.V();
    let smax = s.iter().copied().fold(0.0f64, f64::max);
    let null = |j: usize| s[j] <= 0.0 || (s[j] / smax).powi(2) <= NOT_IDENTIFIABLE;
    let std: Vec<Option<f64>> = (0..p)
        .map(|i| {
            let mut var = 0.0;
            for j in 0..p {
                if null(j) {
                    if V[(i, j)].abs() > 1e-8 {
                        return None;
                    }
                } else {
                    var += (V[(i, j)] / s[j]).powi(2);
                }
            }
            Some(var.sqrt())
        })
        .collect();
    let worst_std = std.iter().try_fold(0.0f64, |m, v| v.map(|v| m.max(v)));
    let log_det = (!(0..p).any(null)).then(|| s.iter().map(|v| 2.0 * v.ln()).sum());
    let poorly_determined = (0..p)
        .filter(|&j| null(j) || 1.0 / s[j] > POORLY_DETERMINED)
        .map(|j| Combination {
            std: (!null(j)).then(|| 1.0 / s[j]),
            direction: (0..p)
                .filter(|&i| V[(i, j)].abs() >= 0.05)
                .map(|i| (names[i].clone(), V[(i, j)]))
                .collect(),
        })
        .collect();
    Ok(Figures {
        names: names.to_vec(),
        std,
        worst_std,
        log_det,
        poorly_determined,
        readings: J.nrows(),
        discrimination: None,
    })
}

/// The figures of a selection of the candidates.
///
/// # Errors
///
/// The errors of [`figures`].
pub fn selection_figures(inf: &Information, sel: &Selection) -> Result<Figures, Error> {
    let channels: Vec<usize> = sel
        .channels
        .iter()
        .copied()
        .chain(inf.n_channels() - inf.n_fixed..inf.n_channels())
        .collect();
    figures(&inf.stacked(&channels, &sel.cases), &inf.names)
}

/// The figures of a given layout (`--compare`), under the same noise model.
///
/// # Errors
///
/// The errors of [`Candidates::validate`] on the layout's channels and cases, of
/// [`information`] and of [`figures`].
pub fn evaluate(s: &Structure, layout: &Layout, noise: &Noise) -> Result<Figures, Error> {
    let cand = Candidates {
        channels: Some(layout.channels.clone()),
        cases: Some(layout.cases.clone()),
        fixed: vec![],
    }
    .validate(s)?;
    let inf = information(s, &cand, noise)?;
    let all: Vec<usize> = (0..inf.n_channels()).collect();
    let cases: Vec<usize> = (0..inf.cases.len()).collect();
    figures(&inf.stacked(&all, &cases), &inf.names)
}

fn check_request(req: &Request, inf: &Information) -> Result<(), DesignError> {
    if !["identify", "discriminate", "both"].contains(&req.goal.as_str()) {
        return Err(DesignError::BadOption {
            name: "goal",
            value: req.goal.clone(),
            why: "must be identify, discriminate or both",
        });
    }
    if !(req.alpha > 0.0 && req.alpha < 1.0) {
        return Err(DesignError::BadOption {
            name: "alpha",
            value: req.alpha.to_string(),
            why: "must lie in (0, 1)",
        });
    }
    if !(req.target.is_finite() && req.target > 0.0) {
        return Err(DesignError::BadOption {
            name: "target",
            value: num(req.target).to_string(),
            why: "must be positive and finite",
        });
    }
    let count = |k: ChannelKind| {
        (0..inf.n_channels() - inf.n_fixed)
            .filter(|&i| inf.kind(i) == k)
            .count()
    };
    let b = &req.budget;
    for (what, asked, have) in [
        ("gauges", b.gauges, count(ChannelKind::Gauge)),
        ("inclinometers", b.inclinometers, count(ChannelKind::Inclinometer)),
        ("load cases", b.cases, inf.cases.len()),
    ] {
        if asked > have {
            return Err(DesignError::BudgetTooLarge { what, asked, have });
        }
    }
    if b.cases == 0 {
        return Err(DesignError::BadOption {
            name: "budget.cases",
            value: "0".into(),
            why: "a test needs at least one load case",
        });
    }
    Ok(())
}

/// Design the test (module doc of [`super`]): validate, compute the candidates' rows, optimize,
/// and report the layout's figures; with `compare`, the given layout's too.
///
/// # Errors
///
/// The errors of [`design_with`].
pub fn design(s: &Structure, req: &Request) -> Result<Plan, Error> {
    design_with(s, req, &Progress::default())
}

/// [`design`], reporting its stages to `progress` ([`crate::progress`]): "candidate rows" (0
/// then 1 of 1), the greedy and exchange passes ([`greedy::PASSES`], [`greedy::optimize_with`]),
/// with goal discriminate or both "effect columns" (0 then 1 of 1) and the discrimination's
/// exchange passes ([`discriminate::EXCHANGE_PASSES`]), and, when the budget misses the
/// target, the layouts tried in the search for the smallest budget ([`BUDGET_SEARCH`]).
///
/// # Errors
///
/// - The errors of [`Candidates::validate`] on `req.candidates` and of [`information`].
/// - [`DesignError::BadOption`] for a goal, `alpha`, target or other request field out of
///   range.
/// - With goal discriminate or both, the errors of [`discriminate::effects`].
/// - The errors of [`figures`], of the budget search when it runs, and with `compare`, those
///   of [`evaluate`] on that layout.
pub fn design_with(s: &Structure, req: &Request, progress: &Progress) -> Result<Plan, Error> {
    let cand = req.candidates.validate(s)?;
    progress.report("candidate rows", 0, 1);
    let inf = information(s, &cand, &req.noise)?;
    progress.report("candidate rows", 1, 1);
    check_request(req, &inf)?;
    let (mut sel, rounds) = greedy::optimize_with(&inf, &req.budget, req.criterion, progress);
    let mut notes = vec![format!(
        "greedy, then exchange; {rounds} alternation(s) of cases and channels; criterion {:?}",
        req.criterion
    )];
    let discrimination = if req.goal == "identify" {
        None
    } else {
        Some(discriminate_layout(
            s, &cand, &inf, req, &mut sel, &mut notes, progress,
        )?)
    };
    let mut figs = selection_figures(&inf, &sel)?;
    let met = |f: &Figures| f.worst_std.is_some_and(|w| w <= req.target);
    let target_met = met(&figs);
    let every = Selection {
        channels: (0..inf.n_channels() - inf.n_fixed).collect(),
        cases: (0..inf.cases.len()).collect(),
    };
    let bound_worst_std = selection_figures(&inf, &every)?.worst_std;
    let smallest_budget = if target_met || !req.search_budget {
        None
    } else {
        search_budget(&inf, req, &met, &mut notes, progress)?
    };
    let mut compare = req.compare.as_ref().map(|l| evaluate(s, l, &req.noise)).transpose()?;
    if let Some((designed, compared)) = discrimination {
        figs.discrimination = Some(designed);
        if let (Some(c), Some(d)) = (compare.as_mut(), compared) {
            c.discrimination = Some(d);
        }
    }
    let channels = sel
        .channels
        .iter()
        .map(|&i| (i, false))
        .chain((inf.n_channels() - inf.n_fixed..inf.n_channels()).map(|i| (i, true)))
        .map(|(i, fixed)| PlannedChannel {
            label: inf.channels[i],
            kind: inf.kind(i),
            fixed,
        })
        .collect();
    Ok(Plan {
        format: FORMAT.into(),
        goal: req.goal.clone(),
        criterion: req.criterion,
        noise: req.noise,
        budget: req.budget,
        candidate_channels: inf.n_channels() - inf.n_fixed,
        candidate_cases: inf.cases.len(),
        channels,
        cases: sel.cases.iter().map(|&c| inf.cases[c].clone()).collect(),
        figures: figs,
        target: req.target,
        target_met,
        bound_worst_std,
        smallest_budget,
        compare,
        notes,
    })
}

/// The discriminate and both goals: the D-optimal layout `sel` exchanged for the families'
/// separation (Atkinson-Fedorov's T criterion, maximin over pairs; with "both", the DT
/// compound), its figures, and the compared layout's (noted where it is judged against itself).
#[allow(clippy::type_complexity)]
fn discriminate_layout(
    s: &Structure,
    cand: &super::candidates::Validated,
    inf: &Information,
    req: &Request,
    sel: &mut Selection,
    notes: &mut Vec<String>,
    progress: &Progress,
) -> Result<(Discrimination, Option<Discrimination>), Error> {
    progress.report("effect columns", 0, 1);
    let eff = discriminate::effects(s, cand, inf)?;
    progress.report("effect columns", 1, 1);
    let d = Discriminator::new(inf, &eff, req.alpha);
    let swaps = d.exchange_with(sel, req.goal == "both", progress);
    notes.push(format!(
        "goal {}: {swaps} exchange(s) from the {:?}-optimal layout; the families it discriminates between (the pairs \
         no layout of the candidates separates are listed in `inseparable`): {}",
        req.goal,
        req.criterion,
        eff.families.iter().map(|f| f.name()).collect::<Vec<_>>().join(", ")
    ));
    let figures = d.figures(&sel.channels, &sel.cases);
    let compare = req
        .compare
        .as_ref()
        .map(|l| compare_discrimination(s, inf, &d, l, req))
        .transpose()?;
    let compare = compare.map(|(c, own)| {
        if own {
            notes.push(
                "the compared layout's channels or cases are not all among the candidates: its \
                 discrimination is judged against itself, so its `inseparable` lists the pairs it does not \
                 separate"
                    .into(),
            );
        }
        c
    });
    Ok((figures, compare))
}

/// Where the budget misses the target std: the smallest budget found that meets it
/// ([`smallest_budget`]), or None where even every candidate in every case misses it; a note
/// says which.
fn search_budget(
    inf: &Information,
    req: &Request,
    met: &dyn Fn(&Figures) -> bool,
    notes: &mut Vec<String>,
    progress: &Progress,
) -> Result<Option<Budget>, Error> {
    let found = smallest_budget(inf, req, met, progress)?;
    notes.push(match &found {
        Some(b) => format!(
            "the budget misses the target std {}: the smallest found that meets it is {} gauges, {} inclinometers, {} cases",
            num(req.target), b.gauges, b.inclinometers, b.cases
        ),
        None => format!(
            "no layout of these candidates meets the target std {}: even every candidate channel in every \
             candidate case misses it (more candidate load cases or channels are needed)",
            num(req.target)
        ),
    });
    Ok(found)
}

/// The discrimination figures of a given layout: on the design's candidates where the layout's
/// channels and cases are among them (so that its pairs are judged against the same bound),
/// else on the layout alone (then its own bound; `true` says so).
fn compare_discrimination(
    s: &Structure,
    inf: &Information,
    d: &Discriminator<'_>,
    layout: &Layout,
    req: &Request,
) -> Result<(Discrimination, bool), Error> {
    let channels: Option<Vec<usize>> = layout
        .channels
        .iter()
        .map(|l| inf.channels.iter().position(|c| c == l))
        .collect();
    let cases: Option<Vec<usize>> = layout
        .cases
        .iter()
        .map(|n| inf.cases.iter().position(|c| c == n))
        .collect();
    if let (Some(ch), Some(cs)) = (channels, cases) {
        // Fixed channels are always read: leave them out of the selectable list.
        let ch: Vec<usize> = ch.into_iter().filter(|&i| i < inf.n_channels() - inf.n_fixed).collect();
        return Ok((d.figures(&ch, &cs), false));
    }
    let own = Candidates {
        channels: Some(layout.channels.clone()),
        cases: Some(layout.cases.clone()),
        fixed: vec![],
    }
    .validate(s)?;
    let own_inf = information(s, &own, &req.noise)?;
    let eff = discriminate::effects(s, &own, &own_inf)?;
    let own_d = Discriminator::new(&own_inf, &eff, req.alpha);
    let all: Vec<usize> = (0..own_inf.n_channels()).collect();
    let cases: Vec<usize> = (0..own_inf.cases.len()).collect();
    Ok((own_d.figures(&all, &cases), true))
}

/// The smallest budget found that meets the target, along the proportional scaling b(t) =
/// min(candidates, ⌈t·budget⌉) of the given budget (each kind and the cases scaled by the same
/// t ≥ 1), by bisection on t; None when even every candidate channel in every candidate case
/// misses it (adding readings never raises a std: I only grows in the Loewner order, so then no
/// layout of these candidates can meet it), or b(t) at its largest does.
fn smallest_budget(
    inf: &Information,
    req: &Request,
    met: &dyn Fn(&Figures) -> bool,
    progress: &Progress,
) -> Result<Option<Budget>, Error> {
    // The layouts optimized: the largest budget, then the bisection's.
    let total = 1 + MAX_BUDGET_TRIES;
    let tried = std::cell::Cell::new(0);
    progress.report(BUDGET_SEARCH, 0, total);
    let result = smallest_budget_search(inf, req, met, &|| {
        tried.set(tried.get() + 1);
        progress.report(BUDGET_SEARCH, tried.get(), total);
    });
    progress.report(BUDGET_SEARCH, total, total);
    result
}

fn smallest_budget_search(
    inf: &Information,
    req: &Request,
    met: &dyn Fn(&Figures) -> bool,
    tick: &dyn Fn(),
) -> Result<Option<Budget>, Error> {
    let count = |k: ChannelKind| {
        (0..inf.n_channels() - inf.n_fixed)
            .filter(|&i| inf.kind(i) == k)
            .count()
    };
    let full = [
        count(ChannelKind::Gauge),
        count(ChannelKind::Inclinometer),
        inf.cases.len(),
    ];
    let every = Selection {
        channels: (0..inf.n_channels() - inf.n_fixed).collect(),
        cases: (0..inf.cases.len()).collect(),
    };
    if !met(&selection_figures(inf, &every)?) {
        return Ok(None);
    }
    let b = req.budget;
    let given = [b.gauges, b.inclinometers, b.cases];
    let scaled = |t: f64| {
        let v: Vec<usize> = (0..3)
            .map(|i| full[i].min((given[i] as f64 * t).ceil() as usize))
            .collect();
        Budget {
            gauges: v[0],
            inclinometers: v[1],
            cases: v[2],
        }
    };
    let meets = |b: &Budget| -> Result<bool, Error> {
        let sel = greedy::optimize(inf, b, req.criterion).0;
        tick();
        Ok(met(&selection_figures(inf, &sel)?))
    };
    let t_max = (0..3)
        .filter(|&i| given[i] > 0)
        .map(|i| full[i] as f64 / given[i] as f64)
        .fold(1.0, f64::max);
    if !meets(&scaled(t_max))? {
        return Ok(None);
    }
    let (mut lo, mut hi) = (1.0, t_max);
    for _ in 0..MAX_BUDGET_TRIES {
        if scaled(lo) == scaled(hi)
            || (0..3).all(|i| {
                let (a, z) = (scaled(lo), scaled(hi));
                let (a, z) = (
                    [a.gauges, a.inclinometers, a.cases],
                    [z.gauges, z.inclinometers, z.cases],
                );
                z[i] <= a[i] + 1
            })
        {
            break;
        }
        let mid = 0.5 * (lo + hi);
        if meets(&scaled(mid))? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(Some(scaled(hi)))
}

/// The model with the plan's load cases only (in the plan's order) and a sensor set `design`
/// of its channels: `flexjoint simulate PLAN.model.json --sensors design` runs the test.
///
/// # Errors
///
/// [`DesignError::UnknownCase`] for a plan case that is not a load case of `model`.
pub fn designed_model(model: &Model, plan: &Plan) -> Result<Model, DesignError> {
    let mut m = model.clone();
    let mut cases = vec![];
    for (index, name) in plan.cases.iter().enumerate() {
        let c = model
            .load_cases
            .iter()
            .find(|c| &c.name == name)
            .ok_or_else(|| DesignError::UnknownCase {
                index,
                case: name.clone(),
            })?;
        cases.push(c.clone());
    }
    m.load_cases = cases;
    m.sensors
        .insert("design".into(), plan.channels.iter().map(|c| c.label).collect());
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The serde defaults of an omitted field and `Request::default()` are one source: an empty
    /// request reads as the default; a noise that sets only `relative` keeps the default floor,
    /// and an explicit null floor is purely relative.
    #[test]
    fn an_empty_request_is_the_default_and_noise_keeps_its_floor() {
        let empty: Request = serde_json::from_str("{}").unwrap();
        assert_eq!(
            serde_json::to_value(&empty).unwrap(),
            serde_json::to_value(Request::default()).unwrap()
        );
        let r: Request = serde_json::from_str(r#"{"noise": {"relative": 0.1}}"#).unwrap();
        assert_eq!(r.noise.relative, 0.1);
        assert_eq!(r.noise.floor, Noise::default().floor);
        assert!(r.noise.floor.is_some());
        let r: Request = serde_json::from_str(r#"{"noise": {"relative": 0.1, "floor": null}}"#).unwrap();
        assert_eq!(r.noise.floor, None);
        assert_eq!(r.budget, Budget::default());
    }
}
