//! Stage 0, the baseline: the paper's estimate of the joint parameters (Eqs. 6-11) on the
//! model as given, the full static solution at k̂ and K⁻¹ e_g at every measured DOF — one
//! factorization that every candidate's sensitivity is then read from.
#![allow(non_snake_case)]

use super::DiagnoseError;
use crate::analysis::{factor_restricted, postprocess};
use crate::frame::model::Model;
use crate::frame::{DofLabel, Readout, Structure};
use crate::identify::covariance::joint_median;
use crate::identify::{identify, Estimate, Options, Problem};
use crate::io::Reading;
use crate::Error;
use faer::Mat;

/// The fitted baseline everything is evaluated at.
pub struct Baseline<'a> {
    /// The structure diagnosed.
    pub s: &'a Structure,
    /// The identification problem of the readings on it.
    pub problem: Problem<'a>,
    /// The baseline estimate k̂ (the paper's estimator).
    pub est: Estimate,
    /// k̂ split per joint (one parameter vector per joint, in joint order).
    pub params: Vec<Vec<f64>>,
    /// Full displacements at k̂, n_dofs x n_model_cases.
    pub U: Mat<f64>,
    /// Support reactions at k̂ (fixed DOFs and springs to ground), n_dofs x n_model_cases (N, N·m).
    pub reactions: Mat<f64>,
    /// (K⁻¹ e_g)ᵀ for every measured free DOF g (measured x n_free, so that the values of one
    /// free DOF for all measured DOFs are contiguous), from one factorization.
    measured_inverse: Mat<f64>,
    measured_dofs: Vec<usize>,
    /// Per reading: its terms as (column in `measured_inverse`, coefficient), the fixed DOFs'
    /// (zero) left out: one term but at a full joint's branch end ([`Readout`]).
    reading_slot: Vec<Vec<(usize, f64)>>,
    /// Per row of every sensitivity column: the reading's label, its model value at k̂, its
    /// σ, what it reads (global DOFs) and model case. The rows are the readings', or the pairs given to
    /// [`Baseline::read_at`].
    pub labels: Vec<DofLabel>,
    /// Per row, the model value at k̂ (m or rad).
    pub h: Vec<f64>,
    /// Per row, the reading's σ (m or rad).
    pub sigma: Vec<f64>,
    /// Per row, what it reads in global DOFs.
    pub reading_dof: Vec<Readout>,
    /// Per row, its load case's index in the structure.
    pub reading_case: Vec<usize>,
}

/// A readout's terms as (column of `measured_inverse`, coefficient); the terms on DOFs that
/// are not measured free DOFs (fixed: zero) are left out.
fn slots_of(g: &Readout, measured_dofs: &[usize]) -> Vec<(usize, f64)> {
    g.terms
        .iter()
        .filter_map(|&(d, c)| measured_dofs.binary_search(&d).ok().map(|slot| (slot, c)))
        .collect()
}

impl<'a> Baseline<'a> {
    /// Fit the joint parameters from `initial` (the model's own when None) and solve the
    /// structure at the estimate.
    ///
    /// # Errors
    ///
    /// The errors of [`Problem::new`] on `readings` and `V_m`, of [`identify`] from the start,
    /// and of solving the structure at the estimate (a mechanism, a solver failure).
    pub fn fit(
        s: &'a Structure,
        readings: &[Reading],
        V_m: Option<Mat<f64>>,
        initial: Option<Vec<Vec<f64>>>,
    ) -> Result<Baseline<'a>, Error> {
        let problem = Problem::new(s, readings, V_m)?;
        let init = initial.unwrap_or_else(|| s.nominal_parameters());
        // A clean test that cannot see some combination is diagnosed on what it can see: the
        // baseline names the rest (`not_determined`) instead of refusing.
        let opts = Options {
            // A full joint's compliance is refused where undetermined (as in the refits).
            refuse_undetermined: crate::identify::compliance::applies(&problem),
            ..Options::default()
        };
        let est = identify(&problem, &init, &opts)?;
        Baseline::solved(s, problem, est, readings)
    }

    /// The baseline at the model's nominal joint parameters, without a fit (`max_iterations`
    /// 0: the estimate at the start): what the test design evaluates a layout at before any
    /// reading exists ([`crate::design::discriminate`]).
    ///
    /// # Errors
    ///
    /// The errors of [`Baseline::at`] at the nominal parameters.
    pub fn nominal(s: &'a Structure, readings: &[Reading]) -> Result<Baseline<'a>, Error> {
        Baseline::at(s, readings, &s.nominal_parameters())
    }

    /// The baseline at given joint parameters, without a fit (as [`Baseline::nominal`]).
    ///
    /// # Errors
    ///
    /// The errors of [`Problem::new`] on `readings`, of [`identify`] at `params` (an invalid
    /// parameter set among them), and of solving the structure there (a mechanism, a solver
    /// failure).
    pub fn at(s: &'a Structure, readings: &[Reading], params: &[Vec<f64>]) -> Result<Baseline<'a>, Error> {
        let problem = Problem::new(s, readings, None)?;
        let opts = Options {
            refuse_undetermined: crate::identify::compliance::applies(&problem),
            max_iterations: 0,
            restarts: 0,
            ..Options::default()
        };
        let est = identify(&problem, params, &opts)?;
        Baseline::solved(s, problem, est, readings)
    }

    /// The full solution at the estimate and K⁻¹ e_g at every measured DOF.
    fn solved(
        s: &'a Structure,
        problem: Problem<'a>,
        est: Estimate,
        readings: &[Reading],
    ) -> Result<Baseline<'a>, Error> {
        let params = problem.split(&est.values);
        // Full solution at k̂ (all model cases), one factorization reused for every candidate.
        let mut t = s.structure_triplets();
        t.extend(s.joint_triplets(&params));
        let llt = factor_restricted(s, s.n_free(), &t, &s.free_index, &s.free)?;
        let nc = s.n_cases();
        let mut rhs = Mat::<f64>::from_fn(s.n_free(), nc, |a, c| s.F[(s.free[a], c)]);
        llt.solve_in_place(rhs.as_mut());
        let mut U = Mat::<f64>::zeros(s.n_dofs(), nc);
        for (a, &g) in s.free.iter().enumerate() {
            for c in 0..nc {
                U[(g, c)] = rhs[(a, c)];
            }
        }
        let sol = postprocess(s, &params, U);
        let reading_dof: Vec<Readout> = readings
            .iter()
            .map(|r| s.readout("reading", &r.label))
            .collect::<Result<_, _>>()?;
        let reading_case: Vec<usize> = problem.index.iter().map(|(col, _)| problem.cases[*col]).collect();
        let h: Vec<f64> = reading_dof
            .iter()
            .zip(&reading_case)
            .map(|(g, &c)| g.eval(|d| sol.U[(d, c)]))
            .collect();
        let L = &problem.L;
        let sigma: Vec<f64> = (0..readings.len())
            .map(|i| (0..=i).map(|j| L[(i, j)] * L[(i, j)]).sum::<f64>().sqrt())
            .collect();
        // z = K⁻¹ e_g for each measured free DOF: the only solves the whole library needs.
        let mut measured_dofs: Vec<usize> = reading_dof
            .iter()
            .flat_map(|g| g.terms.iter().map(|&(d, _)| d))
            .filter(|&g| s.free_index[g].is_some())
            .collect();
        measured_dofs.sort_unstable();
        measured_dofs.dedup();
        let mut measured_inverse = Mat::<f64>::zeros(s.n_free(), measured_dofs.len());
        for (d, &g) in measured_dofs.iter().enumerate() {
            measured_inverse[(s.free_index[g].expect("measured DOFs are free"), d)] = 1.0;
        }
        if !measured_dofs.is_empty() {
            llt.solve_in_place(measured_inverse.as_mut());
        }
        let measured_inverse = measured_inverse.transpose().to_owned();
        let reading_slot = reading_dof.iter().map(|g| slots_of(g, &measured_dofs)).collect();
        Ok(Baseline {
            s,
            problem,
            est,
            params,
            U: sol.U,
            reactions: sol.reactions,
            measured_inverse,
            measured_dofs,
            reading_slot,
            labels: readings.iter().map(|r| r.label).collect(),
            h,
            sigma,
            reading_dof,
            reading_case,
        })
    }

    /// dh/dd for each column's right-hand sides (global DOF, case, value): the readings of
    /// K⁻¹ rhs. K is symmetric, so a reading of K⁻¹ rhs is zᵀ rhs with z = K⁻¹ e_reading:
    /// `measured_inverse` holds those z for the measured DOFs (one solve per measured DOF,
    /// done once), and every candidate column then costs a sparse dot product, not a solve.
    pub fn solve_columns(&self, cols: &[Vec<(usize, usize, f64)>]) -> Mat<f64> {
        let s = self.s;
        let nc = s.n_cases();
        let nd = self.measured_dofs.len();
        let mut out = Mat::<f64>::zeros(self.h.len(), cols.len());
        let mut y = vec![0.0f64; nc * nd];
        for (q, col) in cols.iter().enumerate() {
            y.iter_mut().for_each(|v| *v = 0.0);
            for &(g, c, v) in col {
                if let Some(a) = s.free_index[g] {
                    let z = self.measured_inverse.col(a);
                    for (d, yd) in y[c * nd..(c + 1) * nd].iter_mut().enumerate() {
                        *yd += z[d] * v;
                    }
                }
            }
            for i in 0..self.h.len() {
                let at = self.reading_case[i] * nd;
                out[(i, q)] = self.reading_slot[i].iter().map(|&(d, c)| c * y[at + d]).sum();
            }
        }
        out
    }

    /// The same baseline with its sensitivity rows moved to other (channel, model case) pairs,
    /// each channel one of the measured DOFs (so that K⁻¹ e_g is at hand), with σ per pair:
    /// the candidates' columns are then read at every pair of a test design, not only at the
    /// readings. `problem` and `est` stay those of the readings.
    ///
    /// # Errors
    ///
    /// - [`DiagnoseError::SigmaCount`] when `sigma` does not have one entry per pair.
    /// - The [`FrameError`](crate::frame::FrameError) of
    ///   [`Structure::readout`](crate::Structure::readout) for a channel that is not a DOF of the
    ///   structure.
    /// - [`DiagnoseError::UnreadChannel`] for a channel that reads a free DOF no reading
    ///   measures.
    pub fn read_at(mut self, pairs: &[(DofLabel, usize)], sigma: Vec<f64>) -> Result<Baseline<'a>, Error> {
        if sigma.len() != pairs.len() {
            return Err(DiagnoseError::SigmaCount {
                sigmas: sigma.len(),
                pairs: pairs.len(),
            }
            .into());
        }
        let mut slots = Vec::with_capacity(pairs.len());
        let mut dofs = Vec::with_capacity(pairs.len());
        for (i, (label, _)) in pairs.iter().enumerate() {
            let g = self.s.readout("design channel", label)?;
            let missing = g
                .terms
                .iter()
                .any(|&(d, _)| self.s.free_index[d].is_some() && self.measured_dofs.binary_search(&d).is_err());
            if missing {
                return Err(DiagnoseError::UnreadChannel {
                    index: i,
                    label: *label,
                }
                .into());
            }
            slots.push(slots_of(&g, &self.measured_dofs));
            dofs.push(g);
        }
        self.h = pairs
            .iter()
            .zip(&dofs)
            .map(|(&(_, c), g)| g.eval(|d| self.U[(d, c)]))
            .collect();
        self.labels = pairs.iter().map(|p| p.0).collect();
        self.reading_case = pairs.iter().map(|p| p.1).collect();
        self.reading_dof = dofs;
        self.reading_slot = slots;
        self.sigma = sigma;
        Ok(self)
    }

    /// Findings about the baseline fit: no convergence, and the estimator's own notes, among
    /// them springs run to their bound (a symptom of an unmodelled effect: the joint absorbs
    /// what the model lacks).
    pub fn notes(&self) -> Vec<String> {
        let mut notes = vec![];
        if !self.est.converged {
            notes.push(format!(
                "baseline: the joint fit did not converge in {} iterations",
                self.est.iterations
            ));
        }
        notes.extend(self.est.notes.iter().map(|n| format!("baseline: {n}")));
        notes
    }

    /// The model the exact refits start from: the joints at the baseline estimate, a spring
    /// at its bound restarted at its joint's median so that the refit can leave the bound.
    pub fn model(&self) -> Model {
        let mut m = self.s.model.clone();
        let mut params = self.params.clone();
        for &p in &self.est.at_bound {
            let (ji, pi) = self.problem.layout[p];
            params[ji][pi] = joint_median(&self.params[ji]);
        }
        for (spec, k) in m.joints.iter_mut().zip(params) {
            spec.parameters = k;
        }
        m
    }
}
