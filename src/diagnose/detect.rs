//! Stage 1, detection: the global χ² test of the baseline fit (Eq. 9's weighted residual
//! under the paper's error model) and the standardized residuals w_i = r_i / √M_ii, with
//! M = I − J(JᵀJ)⁻¹Jᵀ the projector the fit leaves (M_ii the reading's redundancy), grouped
//! by sensor, node, load case and reading type.
#![allow(non_snake_case)]

use super::baseline::Baseline;
use super::report::{group_stats, GroupStat};
use super::score;
use crate::identify::covariance::{whitened_scaled_jacobian, WhitenedJacobian};
use crate::io::Reading;
use crate::stats::chi2_sf;
use crate::Error;
use faer::Mat;
use std::collections::BTreeMap;

/// What detection finds, and the whitened quantities every later stage needs.
pub struct Detection {
    /// Whitened, scaled Jacobian J_s = L⁻¹ J D at k̂ and its column scales D.
    pub Jw: Mat<f64>,
    /// The column scales D of `Jw` (one per joint parameter).
    pub scales: Vec<f64>,
    /// Orthonormal basis of the columns of J_s: M x = x − Q Qᵀ x.
    pub Q: Mat<f64>,
    /// Whitened residual at k̂ (n x 1).
    pub r: Mat<f64>,
    /// χ² of the baseline fit.
    pub chi2: f64,
    /// Degrees of freedom of the baseline fit's χ² (readings less the parameters fitted).
    pub dof: usize,
    /// p-value of the global χ² test.
    pub p_value: f64,
    /// Per reading, its redundancy M_ii (floored at 1e-12).
    pub redundancy: Vec<f64>,
    /// Per reading, its standardized residual w_i = r_i/√M_ii.
    pub w: Vec<f64>,
    /// Per reading, its sensor key (the DOF label written out).
    pub key_sensor: Vec<String>,
    /// Per reading, its node key (`node <id>`).
    pub key_node: Vec<String>,
    /// Per reading, its load case.
    pub key_case: Vec<String>,
    /// Per reading, its type (`translation` or `rotation`).
    pub key_type: Vec<String>,
}

/// Detection at the baseline: the χ² test and the standardized residuals of `readings` (a spring at
/// its bound or not determined is not projected out).
///
/// # Errors
///
/// The errors of [`whitened_scaled_jacobian`] at the baseline estimate.
pub fn detect(b: &Baseline<'_>, readings: &[Reading]) -> Result<Detection, Error> {
    let n = readings.len();
    let WhitenedJacobian { Js: mut Jw, scales, .. } = whitened_scaled_jacobian(&b.problem, &b.est.values)?;
    // The tangent space of the free parameters: a spring held at its bound, or in a direction
    // the readings do not see, is not fitted, so its column is not projected out (the residual
    // keeps the component the bound prevents, and so do the Monte Carlo draws).
    for j in b.est.at_bound.iter().chain(&b.est.not_determined) {
        Jw.col_mut(*j).fill(0.0);
    }
    let Q = score::projector_basis(&Jw);
    let r = Mat::<f64>::from_fn(n, 1, |i, _| b.est.residuals[i]);
    // A reading the fit reproduces exactly has redundancy 0: floored so w stays finite.
    let redundancy: Vec<f64> = (0..n)
        .map(|i| (1.0 - (0..Q.ncols()).map(|j| Q[(i, j)] * Q[(i, j)]).sum::<f64>()).max(1e-12))
        .collect();
    let w: Vec<f64> = (0..n).map(|i| r[(i, 0)] / redundancy[i].sqrt()).collect();
    let kind = |r: &Reading| {
        if r.label.dof.is_rotation() {
            "rotation"
        } else {
            "translation"
        }
    };
    Ok(Detection {
        Jw,
        scales,
        Q,
        r,
        chi2: b.est.chi2,
        dof: b.est.dof,
        p_value: chi2_sf(b.est.chi2, b.est.dof),
        redundancy,
        w,
        key_sensor: readings.iter().map(|r| r.label.to_string()).collect(),
        key_node: readings.iter().map(|r| format!("node {}", r.label.node)).collect(),
        key_case: readings.iter().map(|r| r.case.clone()).collect(),
        key_type: readings.iter().map(|r| kind(r).to_string()).collect(),
    })
}

impl Detection {
    /// Number of readings n.
    pub fn n(&self) -> usize {
        self.w.len()
    }

    /// Mean w² and max |w| per sensor, node, case and reading type.
    pub fn groups(&self) -> [Vec<GroupStat>; 4] {
        [
            group_stats(&self.key_sensor, &self.w),
            group_stats(&self.key_node, &self.w),
            group_stats(&self.key_case, &self.w),
            group_stats(&self.key_type, &self.w),
        ]
    }

    /// Nodes by mean squared standardized residual, largest first (the localization when no
    /// effect of the library explains the gap).
    pub fn node_rank(&self, readings: &[Reading]) -> Vec<(u64, f64)> {
        let mut m: BTreeMap<u64, (f64, usize)> = BTreeMap::new();
        for (r, w) in readings.iter().zip(&self.w) {
            let e = m.entry(r.label.node).or_insert((0.0, 0));
            e.0 += w * w;
            e.1 += 1;
        }
        let mut v: Vec<(u64, f64)> = m.into_iter().map(|(k, (s, c))| (k, s / c as f64)).collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        v
    }
}
