//! Eq. 10's covariance of all the rigid-zone model's parameters (springs, zone lengths or
//! offsets, translational springs) from one thin SVD of the whitened Jacobian scaled by the
//! parameter scales, and the identifiability check on the same decomposition.
#![allow(non_snake_case)]

use crate::identify::covariance::{poorly_determined_indices, refuse_if_singular};
use crate::Error;
use faer::Mat;

/// V_b = S W Σ⁻² Wᵀ S with J S = U Σ Wᵀ (S = diag of the scales).
pub(super) struct Covariance {
    /// V_b of all parameters.
    pub covariance: Mat<f64>,
    pub std: Vec<Option<f64>>,
    pub correlation: Mat<f64>,
    /// (σ_max / σ_min)²: the condition number of the scaled information matrix (JS)ᵀ(JS), as
    /// the plain estimator reports it.
    pub condition: f64,
    /// Parameters with a component above 0.2 in a direction whose std 1/σ exceeds
    /// [`crate::identify::covariance::POORLY_DETERMINED`] (in the scaled parameters), sorted.
    pub poorly_determined: Vec<usize>,
}

struct Svd {
    W: Mat<f64>,
    sig: Vec<f64>,
}

fn svd(J: &Mat<f64>, scale: &[f64]) -> Result<Svd, Error> {
    let Js = Mat::<f64>::from_fn(J.nrows(), scale.len(), |i, j| J[(i, j)] * scale[j]);
    let svd = Js.thin_svd().map_err(|_| crate::error::NumericalError::NoConvergence {
        what: "the zone fit's Jacobian".into(),
        operation: "the SVD",
    })?;
    let s = svd.S().column_vector();
    Ok(Svd {
        W: svd.V().to_owned(),
        sig: (0..scale.len()).map(|i| s[i]).collect(),
    })
}

/// Refuse a design whose scaled information matrix is numerically singular, by the plain
/// estimator's check on this decomposition ([`refuse_if_singular`]: eigenvalue ratio at most
/// `NOT_IDENTIFIABLE`, naming the combination of `names` it cannot determine).
pub(super) fn check_identifiable(J: &Mat<f64>, scale: &[f64], names: &[String]) -> Result<(), Error> {
    let Svd { W, sig } = svd(J, scale)?;
    refuse_if_singular(&sig, &W, names).map(|_| ())
}

/// Eq. 10 for all parameters at the estimate.
pub(super) fn covariance(J: &Mat<f64>, scale: &[f64]) -> Result<Covariance, Error> {
    let p = scale.len();
    let Svd { W, sig } = svd(J, scale)?;
    let smax = sig.iter().copied().fold(0.0, f64::max);
    let smin = sig.iter().copied().fold(f64::INFINITY, f64::min);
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
    let correlation = Mat::<f64>::from_fn(p, p, |a, b| Vb[(a, b)] / (Vb[(a, a)] * Vb[(b, b)]).sqrt());
    Ok(Covariance {
        covariance: Vb,
        std,
        correlation,
        condition: (smax / smin).powi(2),
        poorly_determined: poorly_determined_indices(&sig, &W),
    })
}
