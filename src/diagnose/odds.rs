//! Stage 5b, explanations the test cannot tell apart: their posterior odds under the library's
//! stated priors.
//!
//! Two families whose whitened sensitivities, the joint parameters projected out, reproduce
//! each other's fitted change (cosine ≥ `collinear_correlation`) explain the same readings
//! equally well: on a model with one section, scaling every load by s and the section's
//! modulus by 1/s change the readings alike once the joint springs are refitted (the design's
//! separator names the pair nested: no displacement layout separates them). Their exact refits
//! then reach χ² that differ by a fraction of one unit, by the noise, and a choice by the
//! likelihood ratio alone is a coin toss. The data cannot decide there; what can is what the
//! library already states about each family, its prior sd τ on the dimensionless size d of the
//! effect (docs/diagnosis.md, the library's table). The Laplace approximation of each refit's
//! marginal likelihood over its effect parameters θ,
//!
//!   ln Z ≈ −½ χ²(θ̂) + Σ_j [ln N(d_j(θ̂_j); 0, τ²) + ln |∂d_j/∂θ_j|] + (q/2) ln 2π + ½ ln det Σ_θθ,
//!
//! with Σ_θθ the θ block of the refit's covariance (its own whitened Jacobian, the joints free,
//! `Refit::cov_root`), compares them: the difference of two ln Z is the log posterior odds at
//! equal prior probabilities of the two causes. The joint parameters, common to both refits
//! with a flat prior, are left out (their conditional covariance changes little between two
//! nearly equivalent effects). A small effect is more probable under the family with the
//! narrower prior, a large one under the wider: at equal χ², a load scale (τ = 0.05) is
//! preferred to a section modulus (τ = 0.1) up to |ln f| ≈ 0.069, the modulus beyond.
//!
//! Only families whose parameters are sizes about zero with a normal prior on d have an
//! evidence here: the factors (member stiffness, load scale and load error, sensor gain:
//! d = exp θ − 1) and the linear offsets (sensor bias in σ, joint offset per branch length:
//! d = θ). The one-sided compliances (a half-normal prior on a quantity that is zero in the
//! baseline) and the joint-model changes (their parameters are joint parameters) have none, and
//! a refit with a parameter the data do not determine, on a bound, or of a std above 0.3 of its
//! prior sd has none, nor has a refit not certified converged. Left out of Z, besides the joints'
//! flat prior: ½ ln det of the joints' conditional covariance, which differs between two refits
//! only through their adapted models' joint Jacobians (small between two nearly equivalent
//! effects, not bounded here).
#![allow(non_snake_case)]

use super::effects::Family;
use super::refit::Refit;
use super::transform::{Effect, Scale};

/// A parameter whose std (in the prior's coordinate d) exceeds this share of the prior sd τ has
/// no evidence here: the Laplace approximation at θ̂ needs the posterior much narrower than the
/// prior (on the car's load-scale ties the ratio is about 0.09).
pub const MAX_STD_OVER_PRIOR: f64 = 0.3;

/// The prior coordinate of one θ: the dimensionless size d the family's prior is stated on, and
/// ln |∂d/∂θ|; None for a family without a normal prior about zero on its parameters.
fn prior_coordinate(family: Family, scale: Scale, theta: f64) -> Option<(f64, f64)> {
    match (family, scale) {
        (Family::MemberStiffnessError | Family::LoadScale | Family::LoadError | Family::SensorGain, Scale::Log) => {
            Some((theta.exp_m1(), theta))
        }
        (Family::SensorBias | Family::JointOffset, Scale::Linear) => Some((theta, 0.0)),
        _ => None,
    }
}

/// ln N(d; 0, τ²).
fn ln_normal(d: f64, tau: f64) -> f64 {
    -0.5 * (d / tau).powi(2) - tau.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
}

/// The Laplace log evidence of the refit `f` of effect `e` (module doc), its effect parameters
/// the θ columns from `off` (the effects adopted before it come first); None where the family
/// has no normal prior about zero, the refit has no covariance or no effect parameter, was not
/// certified converged, or a parameter is not determined, on a bound, or has a std above
/// [`MAX_STD_OVER_PRIOR`] of the prior sd.
pub fn log_evidence(e: &Effect, f: &Refit, off: usize) -> Option<f64> {
    let theta = f.theta.get(off..)?;
    let q = theta.len();
    if q == 0 || e.scale.len() != q || e.lower.len() != q || e.upper.len() != q || !f.converged {
        return None;
    }
    let tau = e.family.prior_scale();
    let mut prior = 0.0;
    for (j, (&t, &s)) in theta.iter().zip(&e.scale).enumerate() {
        // At a bound θ̂ is no stationary point, and the Laplace approximation does not hold.
        if t <= e.lower[j] + 1e-9 || t >= e.upper[j] - 1e-9 {
            return None;
        }
        let (d, ln_jac) = prior_coordinate(e.family, s, t)?;
        // The approximation evaluates the prior at θ̂ with the likelihood's curvature alone:
        // good while the posterior is much narrower than the prior (std in d well below τ).
        let sd_d = f.theta_std.get(off + j).copied().flatten()? * ln_jac.exp();
        if sd_d > MAX_STD_OVER_PRIOR * tau {
            return None;
        }
        prior += ln_normal(d, tau) + ln_jac;
    }
    let W = f.cov_root.as_ref()?;
    let p = W.nrows().checked_sub(f.theta.len())? + off;
    let Wt = faer::Mat::<f64>::from_fn(q, W.ncols(), |i, c| W[(p + i, c)]);
    let half_ln_det = half_ln_det_gram(&Wt)?;
    let value = -0.5 * f.chi2 + prior + 0.5 * q as f64 * (2.0 * std::f64::consts::PI).ln() + half_ln_det;
    value.is_finite().then_some(value)
}

/// ½ ln det(W Wᵀ) = Σ ln σ_i(W) for a q × r matrix of rank q (from its singular values, not
/// the Gram matrix); None when it is rank-deficient.
fn half_ln_det_gram(W: &faer::Mat<f64>) -> Option<f64> {
    if W.ncols() < W.nrows() {
        return None;
    }
    let s = W.singular_values().ok()?;
    let smax = s.iter().copied().fold(0.0f64, f64::max);
    if s.len() < W.nrows() || s.iter().any(|&v| v <= 1e-12 * smax || v <= 0.0) {
        return None;
    }
    Some(s.iter().map(|v| v.ln()).sum())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ½ ln det(W Wᵀ) against the closed form of a 2 × 3 matrix (det of its 2 × 2 Gram).
    #[test]
    fn half_ln_det_matches_the_gram_determinant() {
        let W = faer::mat![[1.0, 2.0, 0.5], [0.0, 1.5, -1.0]];
        // W Wᵀ = [[5.25, 2.5], [2.5, 3.25]], det = 17.0625 − 6.25 = 10.8125.
        let got = half_ln_det_gram(&W).unwrap();
        assert!((got - 0.5 * 10.8125f64.ln()).abs() < 1e-13, "{got}");
        assert!(
            half_ln_det_gram(&faer::mat![[1.0, 2.0], [2.0, 4.0]]).is_none(),
            "rank 1"
        );
    }

    /// The prior coordinates: a factor's d = exp θ − 1 with ln |∂d/∂θ| = θ; an offset's d = θ;
    /// none for the one-sided compliances.
    #[test]
    fn prior_coordinates_of_factors_offsets_and_compliances() {
        let (d, j) = prior_coordinate(Family::LoadScale, Scale::Log, 0.04).unwrap();
        assert!((d - (0.04f64.exp() - 1.0)).abs() < 1e-15 && (j - 0.04).abs() < 1e-15);
        assert_eq!(
            prior_coordinate(Family::SensorBias, Scale::Linear, 3.0),
            Some((3.0, 0.0))
        );
        assert_eq!(prior_coordinate(Family::SupportFlexibility, Scale::Log, 0.0), None);
        assert_eq!(prior_coordinate(Family::LoadScale, Scale::Linear, 0.0), None);
        let want = -0.5 * 4.0 - 0.05f64.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln();
        assert!((ln_normal(0.1, 0.05) - want).abs() < 1e-14);
    }
}
