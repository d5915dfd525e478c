//! Stage 2: the whitened sensitivity rows of every candidate (channel, load case) pair.
//!
//! For channel i read in case c, the row is a_{i,c} = g_i (∂u_i,c/∂x) / σ_{i,c}, x = ln k (for an
//! uncoupled spring; a coupled entry is scaled by its parameter scale, [`Problem::scales`]),
//! g_i the channel's gain, and σ_{i,c} the simulate noise model ([`crate::simulate`]: σ =
//! max(rel·|u|, floor), the floor per translation/rotation) at the nominal response u. A layout
//! reading channels S in cases C has the Fisher information I = Σ_{i∈S, c∈C} a_{i,c} a_{i,c}ᵀ,
//! the information matrix of Eq. 10 that identify inverts for its covariance.
//!
//! The sensitivities come from the estimator's own condensed problem ([`Problem`]: one
//! condensation onto every candidate DOF, then Eq. 11, ∂U/∂k_p = −K⁻¹ G_p U, on the small
//! system for every candidate case at once). Above [`FULL_FIELD_ABOVE`] candidate channels
//! the condensed system (dense, one row and column per candidate DOF) costs more than it saves,
//! and Eq. 11 is solved on the whole sparse structure instead
//! ([`crate::analysis::solve_with_sensitivities`]): the same rows, from one sparse
//! factorization, with the estimator's parameter layout and scales and no condensation.
#![allow(non_snake_case)]

use super::candidates::{ChannelKind, Validated};
use super::DesignError;
use crate::frame::model::DofLabel;
use crate::frame::Structure;
use crate::identify::Problem;
use crate::io::Reading;
use crate::simulate::SimulateOptions;
use crate::Error;
use faer::linalg::solvers::Solve;
use faer::Mat;
use serde::{Deserialize, Serialize};

/// The noise model of the designed test: σ = max(`relative`·|u|, floor), as `simulate` draws
/// it (its `--noise` and `--floor`), rotations without the reference-point scheme (each
/// inclinometer reads its own rotation: `simulate --no-reference`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Noise {
    /// Relative σ as a fraction of the nominal reading's magnitude (default 0.05, the paper's 5 %).
    #[serde(default = "default_relative")]
    pub relative: f64,
    /// [translations (m), rotations (rad)]; None (JSON null): purely relative. Absent: the
    /// default's.
    #[serde(default = "default_floor")]
    pub floor: Option<[f64; 2]>,
}

// Per field, so that a request that sets one keeps the other's default (one source: Default).
fn default_relative() -> f64 {
    Noise::default().relative
}

fn default_floor() -> Option<[f64; 2]> {
    Noise::default().floor
}

impl Default for Noise {
    /// The paper's 5 %, with floors of 1 µm and 10 µrad (a dial gauge's and a precision
    /// inclinometer's resolution): without one a reading whose nominal value is 0 would carry
    /// infinite weight.
    fn default() -> Self {
        Noise {
            relative: 0.05,
            floor: Some([1e-6, 1e-5]),
        }
    }
}

impl Noise {
    fn options(&self) -> Result<SimulateOptions, DesignError> {
        let opts = SimulateOptions {
            relative: self.relative,
            floor: self.floor,
            reference: false,
            ..Default::default()
        };
        opts.validate().map_err(|e| DesignError::BadOption {
            name: "noise",
            value: format!("{self:?}"),
            why: match e {
                crate::simulate::SimulateError::BadOption { why, .. } => why,
                _ => "out of range",
            },
        })?;
        if self.relative == 0.0 && self.floor.is_none() {
            return Err(DesignError::BadOption {
                name: "noise",
                value: "relative 0 without a floor".into(),
                why: "a test needs a noise level: give a relative level or a floor",
            });
        }
        Ok(opts)
    }
}

/// The candidates' whitened sensitivity rows at the nominal model.
#[derive(Debug, Clone)]
pub struct Information {
    /// Joint parameter names `<joint>.<name>` (the columns of every row).
    pub names: Vec<String>,
    /// Candidate channels: the selectable ones, then `n_fixed` fixed ones.
    pub channels: Vec<DofLabel>,
    /// Number of fixed channels (the rig's own), at the end of `channels`.
    pub n_fixed: usize,
    /// Candidate load-case names.
    pub cases: Vec<String>,
    /// Per candidate case, a channels x parameters matrix of rows a_{i,c}.
    pub rows: Vec<Mat<f64>>,
    /// Per case and channel: the nominal reading u (m or rad).
    pub response: Vec<Vec<f64>>,
    /// Per case and channel: the reading's σ (m or rad).
    pub sigma: Vec<Vec<f64>>,
}

impl Information {
    /// Candidate channels, fixed ones included.
    pub fn n_channels(&self) -> usize {
        self.channels.len()
    }

    /// Joint parameters p (the length of every row).
    pub fn n_params(&self) -> usize {
        self.names.len()
    }

    /// The kind of channel `i` (which budget it counts against).
    pub fn kind(&self, i: usize) -> ChannelKind {
        ChannelKind::of(&self.channels[i])
    }

    /// Row a_{i,c} of channel `i` in candidate case `c`.
    pub fn row(&self, i: usize, c: usize) -> Vec<f64> {
        (0..self.n_params()).map(|p| self.rows[c][(i, p)]).collect()
    }

    /// The stacked whitened Jacobian of a layout, one row per (case, channel), cases outer.
    pub fn stacked(&self, channels: &[usize], cases: &[usize]) -> Mat<f64> {
        let pairs: Vec<(usize, usize)> = cases
            .iter()
            .flat_map(|&c| channels.iter().map(move |&i| (c, i)))
            .collect();
        Mat::from_fn(pairs.len(), self.n_params(), |r, p| {
            let (c, i) = pairs[r];
            self.rows[c][(i, p)]
        })
    }
}

/// Above this many candidate channels the rows come from the whole structure's sparse system,
/// not from a condensation onto every candidate DOF (whose dense K_R has one row and column per
/// candidate: 0.8 GB at 1e4).
pub const FULL_FIELD_ABOVE: usize = 2000;

/// The displacements and their sensitivities that the rows read: U (DOFs x candidate cases) and
/// per parameter K⁻¹ G_p U (Eq. 11 without its sign), over the condensed system's retained DOFs
/// or the whole structure's, with each channel's readout over the same DOFs.
struct Field {
    readouts: Vec<crate::frame::Readout>,
    U: Mat<f64>,
    dU: Vec<Mat<f64>>,
}

/// The rows of every candidate (channel, case) pair at the nominal parameters.
///
/// # Errors
///
/// The errors of [`information_at`] at the nominal parameters.
pub fn information(s: &Structure, cand: &Validated, noise: &Noise) -> Result<Information, Error> {
    information_at(s, cand, noise, &s.nominal_parameters())
}

/// The rows at given joint parameters (the diagnosis asks at its fitted baseline).
///
/// # Errors
///
/// - [`DesignError::BadOption`] for a noise model that is not valid.
/// - The errors of condensing the estimator's problem onto the candidate DOFs (a mechanism,
///   a solver failure).
/// - [`DesignError::NoParameters`] when the structure has no parameter to identify.
/// - The errors of [`Structure::check_parameters`](crate::Structure::check_parameters) for
///   invalid `params`.
/// - [`DesignError::ZeroSigma`] when the noise model gives a reading a σ that is not finite
///   and positive.
/// - [`NumericalError::Overflow`](crate::NumericalError::Overflow) when a row is not finite.
pub fn information_at(
    s: &Structure,
    cand: &Validated,
    noise: &Noise,
    params: &[Vec<f64>],
) -> Result<Information, Error> {
    information_by(s, cand, noise, params, cand.channels.len() > FULL_FIELD_ABOVE)
}

/// [`information_at`] from the whole structure's field (`full_field`) or the condensed one.
fn information_by(
    s: &Structure,
    cand: &Validated,
    noise: &Noise,
    params: &[Vec<f64>],
    full_field: bool,
) -> Result<Information, Error> {
    let opts = noise.options()?;
    // The whole structure's field needs only the estimator's parameter layout, names and
    // scales; the condensed one needs its problem.
    let (layout, names) = crate::identify::parameter_layout(s);
    if layout.is_empty() {
        return Err(DesignError::NoParameters.into());
    }
    s.check_parameters(params)?;
    let k: Vec<f64> = layout.iter().map(|&(ji, pi)| params[ji][pi]).collect();
    let scales = crate::identify::parameter_scales(s, &layout, &k);
    let Field { readouts, U, dU } = if full_field {
        whole_field(s, &layout, cand, params)?
    } else {
        condensed_field(&candidate_problem(s, cand)?, cand, &k)?
    };
    let (nch, ncase, np) = (cand.channels.len(), cand.cases.len(), layout.len());
    let mut rows = vec![Mat::<f64>::zeros(nch, np); ncase];
    let mut response = vec![vec![0.0; nch]; ncase];
    let mut sigma = vec![vec![0.0; nch]; ncase];
    for i in 0..nch {
        let a = &readouts[i];
        let gain = s.corrections.get(&cand.dofs[i]).map_or(1.0, |c| c.0);
        let rotation = cand.channels[i].dof.is_rotation();
        for c in 0..ncase {
            let u = a.eval(|r| U[(r, c)]);
            let sd = opts.sigma(u, rotation, 1);
            if !(sd > 0.0 && sd.is_finite()) {
                return Err(DesignError::ZeroSigma {
                    channel: cand.channels[i].to_string(),
                    case: s.case_names[cand.cases[c]].clone(),
                }
                .into());
            }
            response[c][i] = u;
            sigma[c][i] = sd;
            for p in 0..np {
                rows[c][(i, p)] = -gain * a.eval(|r| dU[p][(r, c)]) * scales[p] / sd;
            }
        }
    }
    for (c, m) in rows.iter().enumerate() {
        for i in 0..nch {
            let row: Vec<f64> = (0..np).map(|p| m[(i, p)]).collect();
            crate::error::all_finite(&format!("design row of {} in case {c}", cand.channels[i]), &row)?;
        }
    }
    Ok(Information {
        names,
        channels: cand.channels.clone(),
        n_fixed: cand.n_fixed,
        cases: cand.cases.iter().map(|&c| s.case_names[c].clone()).collect(),
        rows,
        response,
        sigma,
    })
}

/// Eq. 11 on the condensed system, for every case at once: K⁻¹ G_p U (the row takes ∂U/∂x_p =
/// −K⁻¹ G_p U D_pp).
fn condensed_field(problem: &Problem<'_>, cand: &Validated, k: &[f64]) -> Result<Field, Error> {
    let (llt, U) = problem.factor_and_solve(k)?;
    let dU = (0..problem.n_params())
        .map(|p| llt.solve(problem.G_times(p, &U).as_ref()))
        .collect();
    let readouts = problem.index[..cand.channels.len()]
        .iter()
        .map(|(_, a)| a.clone())
        .collect();
    Ok(Field { readouts, U, dU })
}

/// Eq. 11 on the whole structure ([`crate::analysis::solve_with_sensitivities`], one sparse
/// factorization for U and every K⁻¹ G_p U):
/// K⁻¹ G_p U on every DOF for every candidate case, G_p scattered onto the joint's global DOFs
/// as the condensed problem scatters it onto its retained ones.
fn whole_field(
    s: &Structure,
    layout: &[(usize, usize)],
    cand: &Validated,
    params: &[Vec<f64>],
) -> Result<Field, Error> {
    let dK: Vec<Vec<(usize, usize, f64)>> = layout
        .iter()
        .map(|&(ji, pi)| {
            let mut t = vec![];
            s.joints[ji].push_triplets(s.joints[ji].model.G[pi].as_ref(), &mut t);
            t
        })
        .collect();
    // sensitivities returns −K⁻¹ G_p U (Eq. 11's sign); the field holds K⁻¹ G_p U.
    let pick =
        |m: &Mat<f64>, sign: f64| Mat::<f64>::from_fn(m.nrows(), cand.cases.len(), |r, c| sign * m[(r, cand.cases[c])]);
    let (sol, dU) = crate::analysis::solve_with_sensitivities(s, params, &dK)?;
    let all = sol.U;
    let dU = dU.iter().map(|m| pick(m, -1.0)).collect();
    let readouts = cand
        .channels
        .iter()
        .map(|l| s.readout("design candidate", l))
        .collect::<Result<_, _>>()?;
    Ok(Field {
        readouts,
        U: pick(&all, 1.0),
        dU,
    })
}

/// The estimator's problem condensed onto every candidate's DOFs, with every candidate case
/// as a column of its loads: each channel read once in the first case, the first channel once
/// in each other case (the readings' values and σ are placeholders: only the condensation, the
/// reading-to-DOF map and the case columns are used).
fn candidate_problem<'a>(s: &'a Structure, cand: &Validated) -> Result<Problem<'a>, Error> {
    let case = |c: usize| s.case_names[cand.cases[c]].clone();
    let mut readings: Vec<Reading> = cand
        .channels
        .iter()
        .map(|l| Reading {
            case: case(0),
            label: *l,
            value: 0.0,
            sigma: Some(1.0),
        })
        .collect();
    for c in 1..cand.cases.len() {
        readings.push(Reading {
            case: case(c),
            label: cand.channels[0],
            value: 0.0,
            sigma: Some(1.0),
        });
    }
    let n = readings.len();
    let L = Mat::<f64>::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.0 });
    let problem = Problem::with_factor(s, &readings, L)?;
    debug_assert_eq!(problem.cases, cand.cases, "cases appear in candidate order");
    Ok(problem)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two fields give the same rows (both are Eq. 11, exact, on the condensed and on the
    /// whole system), on the car with every default candidate and its own load cases.
    #[test]
    fn the_whole_structures_rows_are_the_condensed_ones() {
        let s = Structure::build(&crate::examples::by_name("car").unwrap()).unwrap();
        let cand = super::super::candidates::Candidates::defaults(&s).validate(&s).unwrap();
        let noise = Noise::default();
        let p = s.nominal_parameters();
        let a = information_by(&s, &cand, &noise, &p, false).unwrap();
        let b = information_by(&s, &cand, &noise, &p, true).unwrap();
        assert_eq!((a.names.clone(), a.cases.clone()), (b.names.clone(), b.cases.clone()));
        let biggest = a
            .rows
            .iter()
            .flat_map(|m| m.col_iter().flat_map(|c| c.iter().copied()))
            .fold(0.0f64, |x, v| x.max(v.abs()));
        for (ma, mb) in a.rows.iter().zip(&b.rows) {
            for i in 0..ma.nrows() {
                for j in 0..ma.ncols() {
                    assert!(
                        (ma[(i, j)] - mb[(i, j)]).abs() <= 1e-8 * biggest,
                        "{} vs {}",
                        ma[(i, j)],
                        mb[(i, j)]
                    );
                }
            }
        }
        // Responses to 1e-9 of each case's largest (a reading near zero keeps no relative digits).
        for (ra, rb) in a.response.iter().zip(&b.response) {
            let top = ra.iter().fold(0.0f64, |x, v| x.max(v.abs()));
            for (x, y) in ra.iter().zip(rb) {
                assert!((x - y).abs() <= 1e-9 * top, "{x} vs {y}");
            }
        }
    }
}
