//! The rigid-zone joint model (docs/joint-models.md): the joint's springs k (Eq. 2's K_J)
//! and, per branch, the length ℓ of a rigid zone along the member axis, identified together
//! by weighted least squares. ℓ enters K through the branch element (a rigid link of length
//! ℓ and a flexible part shortened to L − ℓ), so the estimator is Gauss-Newton on (k, ℓ)
//! (Eq. 11 with X = [∂U/∂k, ∂U/∂ℓ]), started from the paper's estimate of k at the initial
//! zone; ∂U/∂ℓ = −K⁻¹ (∂K/∂ℓ) U with ∂K/∂ℓ analytic ([`element::rigid_link_dl`],
//! [`element::k_local_dL`]). The covariance is Eq. 10's, from one thin SVD of the whitened,
//! scaled Jacobian of all parameters.
#![allow(non_snake_case)]

use super::gauss_newton::lm_step;
use super::{covariance_factor, identify, IdentifyError, Options, Problem};
use crate::frame::assembly::{member_axis, member_length};
use crate::frame::element;
use crate::frame::model::Model;
use crate::frame::Structure;
use crate::io::Reading;
use crate::Error;
use faer::Mat;
use std::collections::HashMap;

/// A zone length may not exceed this fraction of its branch member.
pub const MAX_ZONE_FRACTION: f64 = 0.85;

/// The joint estimate with its zone lengths.
#[derive(Debug, Clone)]
pub struct ZoneEstimate {
    /// `<joint>.<spring>` for the springs, then `<joint>.zone<branch>`.
    pub names: Vec<String>,
    pub values: Vec<f64>,
    /// Eq. 10 standard deviations (None for a zone length at a bound, where it does not apply).
    pub std: Vec<Option<f64>>,
    pub correlation: Mat<f64>,
    pub chi2: f64,
    pub dof: usize,
    pub iterations: usize,
    pub converged: bool,
    pub condition: f64,
    pub notes: Vec<String>,
    /// Indices (into `names`) of the parameters in a direction of the information matrix
    /// whose std exceeds [`super::covariance::POORLY_DETERMINED`] of the parameter scales
    /// (the plain estimate's criterion; zone lengths scaled by themselves, at least 1 % of
    /// the member): their std is honest, and large.
    pub poorly_determined: Vec<usize>,
    /// The model with k̂ and ℓ̂ written in.
    pub model: Model,
}

/// (joint index, branch position, element id, member length) of every identified zone length.
fn zone_layout(m: &Model) -> Vec<(usize, usize, u64, f64)> {
    let xyz: HashMap<u64, [f64; 3]> = m.nodes.iter().map(|n| (n.id, n.xyz)).collect();
    let mut out = vec![];
    for (ji, j) in m.joints.iter().enumerate() {
        if j.known || j.zone.is_empty() {
            continue;
        }
        for (p, &b) in j.branches.iter().enumerate() {
            let e = m.elements.iter().find(|e| e.id == b).expect("validated");
            out.push((ji, p, b, member_length(&xyz, e)));
        }
    }
    out
}

fn with_zone(m: &Model, layout: &[(usize, usize, u64, f64)], z: &[f64]) -> Model {
    let mut m = m.clone();
    for (&(ji, p, _, _), &l) in layout.iter().zip(z) {
        m.joints[ji].zone[p] = l;
    }
    m
}

/// ∂K/∂ℓ of each zone length as global triplets.
fn dK_dzone(s: &Structure, layout: &[(usize, usize, u64, f64)]) -> Vec<Vec<(usize, usize, f64)>> {
    let xyz: HashMap<u64, [f64; 3]> = s.model.nodes.iter().map(|n| (n.id, n.xyz)).collect();
    layout
        .iter()
        .map(|&(ji, _, b, _)| {
            let node = s.model.joints[ji].node;
            let ed = s.elements.iter().find(|e| e.id == b).expect("assembled");
            let (spec, sec) = s.element_section(b).expect("a branch is a model element");
            let end = if ed.nodes[0] == node { 0 } else { 1 };
            let u = member_axis(&xyz, spec, node);
            let K_g = element::k_global(&ed.k_local, &ed.lam);
            // The flexible length is L − ℓ: dk/dℓ = −dk/dL.
            let mut dk = element::k_local_dL(sec, ed.L);
            dk.iter_mut().flatten().for_each(|v| *v = -*v);
            let dK_g = element::k_global(&dk, &ed.lam);
            let dKe = element::rigid_link_dl(&K_g, &dK_g, &ed.offsets, end, u);
            let mut t = vec![];
            for (row, &gi) in dKe.iter().zip(&ed.dofs) {
                for (&v, &gj) in row.iter().zip(&ed.dofs) {
                    if v != 0.0 {
                        t.push((gi, gj, v));
                    }
                }
            }
            t
        })
        .collect()
}

/// ∂U/∂ℓ of every identified zone length of `s`'s model at its parameters (one n_dofs x
/// n_cases matrix per length, in the order of [`ZoneEstimate::names`]'s zone entries).
pub fn dU_dzone(s: &Structure, params: &[Vec<f64>]) -> Result<Vec<Mat<f64>>, Error> {
    let layout = zone_layout(&s.model);
    let U = crate::analysis::solve(s, params)?.U;
    crate::analysis::sensitivities(s, params, &U, &dK_dzone(s, &layout))
}

/// One evaluation at (k, ℓ): whitened residual and, on request, the whitened Jacobian
/// [∂h/∂k, ∂h/∂ℓ] and the spring scales.
struct Point {
    r: Mat<f64>,
    J: Option<Mat<f64>>,
    scales: Vec<f64>,
    chi2: f64,
}

fn evaluate(
    m: &Model,
    layout: &[(usize, usize, u64, f64)],
    readings: &[Reading],
    L: &Mat<f64>,
    k: &[f64],
    with_jacobian: bool,
) -> Result<Point, Error> {
    let s = Structure::build(m)?;
    let problem = Problem::with_factor(&s, readings, L.clone())?;
    s.check_parameters(&problem.split(k))?;
    let (h, Jk) = problem.response_and_jacobian(k, with_jacobian)?;
    let r = problem.whitened_residual(&h);
    let chi2 = r.squared_norm_l2();
    let scales = problem.scales(k);
    let J = match Jk {
        None => None,
        Some(Jk) => {
            let params = problem.split(k);
            let U = crate::analysis::solve(&s, &params)?.U;
            let dU = crate::analysis::sensitivities(&s, &params, &U, &dK_dzone(&s, layout))?;
            let n = problem.n_readings();
            let mut Jz = Mat::<f64>::zeros(n, layout.len());
            for (i, rd) in problem.readings.iter().enumerate() {
                let g = s.dof_of("reading", &rd.label)?;
                let c = problem.cases[problem.index[i].0];
                for (q, d) in dU.iter().enumerate() {
                    Jz[(i, q)] = d[(g, c)];
                }
            }
            let (Jkw, Jzw) = (problem.whiten(Jk), problem.whiten(Jz));
            let p = Jkw.ncols();
            Some(Mat::from_fn(n, p + layout.len(), |i, j| {
                if j < p {
                    Jkw[(i, j)]
                } else {
                    Jzw[(i, j - p)]
                }
            }))
        }
    };
    Ok(Point { r, J, scales, chi2 })
}

/// Identify springs and zone lengths of every joint with a `zone` (not `known`), starting at
/// the model's parameters and zones.
pub fn identify_zone(
    model: &Model,
    readings: &[Reading],
    V: Option<Mat<f64>>,
    opts: &Options,
) -> Result<ZoneEstimate, Error> {
    let layout = zone_layout(model);
    if layout.is_empty() {
        return Err(IdentifyError::NoZone.into());
    }
    let s0 = Structure::build(model)?;
    // V_m is checked and factored once: every evaluation below has the same readings.
    let L = covariance_factor(readings, V)?;
    let p0 = Problem::with_factor(&s0, readings, L.clone())?;
    let start = identify(&p0, &s0.nominal_parameters(), opts)?;
    let names_k = start.names.clone();
    let nk = start.values.len();
    // Uncoupled springs move multiplicatively (k e^{δ/k}: a Gauss-Newton step in ln k), so the
    // positivity bound is never hit and a spring the start left near it can leave it.
    let positive: Vec<bool> = p0
        .layout
        .iter()
        .map(|&(ji, _)| model.joints[ji].model == crate::frame::model::JointModelKind::Uncoupled)
        .collect();
    let mut k = start.values.clone();
    let mut z: Vec<f64> = layout.iter().map(|&(ji, p, _, _)| model.joints[ji].zone[p]).collect();
    let hi: Vec<f64> = layout.iter().map(|l| MAX_ZONE_FRACTION * l.3).collect();
    let mut m = with_zone(model, &layout, &z);
    let mut cur = evaluate(&m, &layout, readings, &L, &k, true)?;
    let (mut converged, mut iterations) = (false, 0);
    let mut lambda = 1e-3;
    let mut notes = start.notes.clone();
    while iterations < opts.max_iterations {
        iterations += 1;
        let J = cur.J.as_ref().expect("requested");
        // Springs scaled by themselves: the step is then one in ln k (see `positive`).
        let mut scale: Vec<f64> = (0..nk)
            .map(|i| if positive[i] { k[i] } else { cur.scales[i] })
            .collect();
        scale.extend(layout.iter().zip(&z).map(|(l, &zl)| zl.max(0.01 * l.3)));
        let Js = Mat::<f64>::from_fn(J.nrows(), J.ncols(), |i, j| J[(i, j)] * scale[j]);
        let mut accepted = None;
        let mut last_step = f64::INFINITY;
        for _ in 0..16 {
            // Levenberg-Marquardt in the scaled parameters: a weak direction (a spring at its
            // bound, a zone traded against a spring) gets a damped step instead of a huge one.
            let zs = lm_step(&Js, &cur.r.col(0).iter().copied().collect::<Vec<_>>(), lambda);
            last_step = zs.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let kt: Vec<f64> = (0..nk)
                .map(|i| {
                    if positive[i] {
                        k[i] * zs[i].clamp(-30.0, 30.0).exp()
                    } else {
                        k[i] + zs[i] * scale[i]
                    }
                })
                .collect();
            let zt: Vec<f64> = (0..z.len())
                .map(|q| (z[q] + zs[nk + q] * scale[nk + q]).clamp(0.0, hi[q]))
                .collect();
            let mt = with_zone(model, &layout, &zt);
            match evaluate(&mt, &layout, readings, &L, &kt, false) {
                Ok(p) if p.chi2.is_finite() && p.chi2 < cur.chi2 => {
                    lambda = (lambda / 3.0).max(1e-12);
                    accepted = Some((kt, zt, mt, p.chi2));
                    break;
                }
                _ => lambda *= 5.0,
            }
        }
        let Some((kt, zt, mt, chi2)) = accepted else {
            // No step lowers χ²: a stationary point (possibly on a zone bound, reported below)
            // when the last damped step was negligible, else a stall.
            converged = last_step < opts.step_tol.sqrt();
            if !converged {
                notes.push(format!(
                    "iteration {iterations}: no step lowers chi2; stopped without convergence"
                ));
            }
            break;
        };
        let step = (0..nk)
            .map(|i| (kt[i] - k[i]).abs() / k[i].abs().max(scale[i]))
            .chain((0..z.len()).map(|q| (zt[q] - z[q]).abs() / scale[nk + q]))
            .fold(0.0, f64::max);
        let drop = cur.chi2 - chi2;
        (k, z, m) = (kt, zt, mt);
        cur = evaluate(&m, &layout, readings, &L, &k, true)?;
        crate::error::finite_or_overflow(|| format!("chi-square at iteration {iterations}"), cur.chi2)?;
        if step < opts.step_tol || drop <= 1e-10 * cur.chi2.max(1.0) {
            converged = true;
            break;
        }
    }
    let Covariance {
        std,
        correlation,
        condition,
        poorly_determined,
    } = covariance(cur.J.as_ref().expect("requested"), &cur.scales, &layout, &z)?;
    let at_bound: Vec<usize> = (0..z.len()).filter(|&q| z[q] <= 0.0 || z[q] >= hi[q]).collect();
    let mut std = std;
    for &q in &at_bound {
        std[nk + q] = None;
        notes.push(format!(
            "zone of branch {} at its bound ({} m): its std is not an interior-point std",
            layout[q].2, z[q]
        ));
    }
    // A spring that ran to its bound (identify::covariance::at_bound's criterion) is a finding,
    // as in the plain estimate: no interior-point std.
    for ji in 0..model.joints.len() {
        let idx: Vec<usize> = (0..nk).filter(|&i| positive[i] && p0.layout[i].0 == ji).collect();
        if idx.is_empty() {
            continue;
        }
        let median = super::covariance::joint_median(&idx.iter().map(|&i| k[i]).collect::<Vec<_>>());
        for &i in &idx {
            if k[i] < super::covariance::AT_BOUND * median {
                std[i] = None;
                notes.push(format!(
                    "{} = {:e} ran to its lower bound (below {} of its joint's median): a symptom of an \
                     unmodelled effect, not a stiffness; its std is withheld",
                    names_k[i],
                    k[i],
                    super::covariance::AT_BOUND
                ));
            }
        }
    }
    let mut names = names_k;
    names.extend(
        layout
            .iter()
            .map(|&(ji, _, b, _)| format!("{}.zone{b}", model.joints[ji].id)),
    );
    let mut fitted = m;
    let s = Structure::build(&fitted)?;
    let problem = Problem::with_factor(&s, readings, L)?;
    for (ji, kv) in problem.split(&k).into_iter().enumerate() {
        if !fitted.joints[ji].known {
            fitted.joints[ji].parameters = kv;
        }
    }
    let mut values = k;
    values.extend(&z);
    let dof = readings.len().saturating_sub(values.len());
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
        values,
        std,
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

/// Eq. 10 for all parameters from the thin SVD of the whitened Jacobian scaled by its
/// parameter scales: V_b = S W Σ⁻² Wᵀ S.
struct Covariance {
    std: Vec<Option<f64>>,
    correlation: Mat<f64>,
    /// σ_max / σ_min.
    condition: f64,
    /// Parameters with a component above 0.2 in a direction whose std 1/σ exceeds
    /// [`super::covariance::POORLY_DETERMINED`] (in the scaled parameters), sorted.
    poorly_determined: Vec<usize>,
}

fn covariance(
    J: &Mat<f64>,
    kscales: &[f64],
    layout: &[(usize, usize, u64, f64)],
    z: &[f64],
) -> Result<Covariance, Error> {
    let mut scale = kscales.to_vec();
    scale.extend(layout.iter().zip(z).map(|(l, &zl)| zl.max(0.01 * l.3)));
    let p = scale.len();
    let Js = Mat::<f64>::from_fn(J.nrows(), p, |i, j| J[(i, j)] * scale[j]);
    let svd = Js.thin_svd().map_err(|_| crate::error::NumericalError::NoConvergence {
        what: "the zone fit's Jacobian".into(),
        operation: "the SVD",
    })?;
    let (W, sig) = (svd.V(), svd.S().column_vector());
    let smax = (0..p).map(|i| sig[i]).fold(0.0, f64::max);
    let smin = (0..p).map(|i| sig[i]).fold(f64::INFINITY, f64::min);
    let Vb = Mat::<f64>::from_fn(p, p, |a, b| {
        scale[a]
            * scale[b]
            * (0..p)
                .filter(|&i| sig[i] > 0.0)
                .map(|i| W[(a, i)] * W[(b, i)] / (sig[i] * sig[i]))
                .sum::<f64>()
    });
    let std: Vec<Option<f64>> = (0..p)
        .map(|a| Some(Vb[(a, a)].sqrt()).filter(|v| v.is_finite()))
        .collect();
    let corr = Mat::<f64>::from_fn(p, p, |a, b| Vb[(a, b)] / (Vb[(a, a)] * Vb[(b, b)]).sqrt());
    let mut poorly = std::collections::BTreeSet::new();
    for i in 0..p {
        if 1.0 / sig[i] > super::covariance::POORLY_DETERMINED {
            poorly.extend((0..p).filter(|&a| W[(a, i)].abs() > 0.2));
        }
    }
    Ok(Covariance {
        std,
        correlation: corr,
        condition: smax / smin,
        poorly_determined: poorly.into_iter().collect(),
    })
}
