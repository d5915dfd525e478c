//! Section V's third error source: "for each branch, we should measure the rotations of a
//! number of nodes in the vicinity of the branch end. We can consider their average as
//! measured rotations of the node at the branch end in the joint model." A branch-end
//! rotation reading becomes the mean of the rotations at `points` stations along the branch
//! member, `spacing` apart from the branch end (the first station is the branch end itself);
//! the model still predicts the branch-end rotation, so the mean's departure from it is the
//! representation error the paper names, and the mean of `points` independent readings has
//! 1/√points of one reading's noise.

use super::SimulateError;
use crate::frame::{DofLabel, Structure};
use faer::Mat;

/// Several stations averaged into one branch-end rotation reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Averaging {
    /// Stations per reading (1 = the branch end alone).
    pub points: usize,
    /// Distance between stations along the member (m).
    pub spacing: f64,
}

impl Averaging {
    /// At least one station and a finite, positive spacing, else [`SimulateError::BadOption`].
    ///
    /// # Errors
    ///
    /// [`SimulateError::BadOption`] when `points` is 0 or `spacing` is not finite and positive.
    pub fn validate(&self) -> Result<(), SimulateError> {
        if self.points == 0 {
            return Err(SimulateError::BadOption {
                name: "averaging points",
                value: 0.0,
                why: "must be at least 1",
            });
        }
        if !(self.spacing.is_finite() && self.spacing > 0.0) {
            return Err(SimulateError::BadOption {
                name: "averaging spacing",
                value: self.spacing,
                why: "must be finite and > 0 (m)",
            });
        }
        Ok(())
    }
}

/// Rotations (local θx, θy, θz) at ξ = x/L of an Euler-Bernoulli element from its local end
/// displacements: torsion linear, bending slopes from the derivatives of the cubic Hermite
/// shape functions (exact for end-loaded members, which is every member here).
fn local_rotation(u: &[f64; 12], L: f64, xi: f64) -> [f64; 3] {
    let (a, b, c) = (
        (6.0 * xi * xi - 6.0 * xi) / L,
        1.0 - 4.0 * xi + 3.0 * xi * xi,
        3.0 * xi * xi - 2.0 * xi,
    );
    [
        (1.0 - xi) * u[3] + xi * u[9],
        // θy = −dw/dx
        -a * (u[2] - u[8]) + b * u[4] + c * u[10],
        // θz = dv/dx
        a * (u[1] - u[7]) + b * u[5] + c * u[11],
    ]
}

/// The noise-free averaged reading of `label` (a branch-end rotation) in load case column
/// `case` of the displacements `U` (the caller counts `avg.points` stations).
///
/// # Errors
///
/// [`SimulateError::Averaging`] when the branch has a rigid offset, its section has shear
/// areas, or the stations do not fit inside the member.
///
/// # Panics
///
/// If `label` has no branch or is not a rotation, or its branch is not an element of `s`;
/// [`simulate`](super::simulate) calls it only for a branch-end rotation that
/// [`Structure::readout`] has accepted, whose branch is an element of the model. With
/// `avg.points` 0 (refused by [`Averaging::validate`]) the station count underflows, a panic
/// when overflow checks are on.
pub(crate) fn averaged_rotation(
    s: &Structure,
    U: &Mat<f64>,
    case: usize,
    label: &DofLabel,
    avg: &Averaging,
) -> Result<f64, SimulateError> {
    let b = label.branch.expect("averaging applies to branch-end rotations");
    let e = s
        .elements
        .iter()
        .find(|e| e.id == b)
        .expect("a joint branch is an assembled element");
    let why = |why: String| SimulateError::Averaging { element: b, why };
    if e.offsets.iter().any(|o| o.iter().any(|&x| x != 0.0)) {
        return Err(why(
            "the branch has a rigid offset; stations along it are not interpolated".into(),
        ));
    }
    let (_, sec) = s.element_section(b).expect("a branch is a model element");
    if sec.Asy.is_some() || sec.Asz.is_some() {
        return Err(why(
            "its section has shear areas; the Euler-Bernoulli interpolation does not apply".into(),
        ));
    }
    let reach = (avg.points - 1) as f64 * avg.spacing;
    if reach >= e.L {
        return Err(why(format!(
            "{} stations {} m apart reach {reach} m, not inside the member of length {} m",
            avg.points, avg.spacing, e.L
        )));
    }
    let mut ue = [0.0; 12];
    for (k, &g) in e.dofs.iter().enumerate() {
        ue[k] = U[(g, case)];
    }
    let ul = crate::frame::element::to_local(&ue, &e.lam);
    let at_i = e.nodes[0] == label.node;
    let comp = label.dof.index() - 3;
    let mut sum = 0.0;
    for j in 0..avg.points {
        let x = j as f64 * avg.spacing / e.L;
        let th = local_rotation(&ul, e.L, if at_i { x } else { 1.0 - x });
        // global = λᵀ local
        sum += (0..3).map(|i| e.lam[i][comp] * th[i]).sum::<f64>();
    }
    Ok(sum / avg.points as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_slopes_of_a_cantilever_with_a_tip_moment_are_constant_curvature() {
        // Tip moment M on a cantilever (end i clamped): θz(x) = M x / EI, v(L) = M L²/2EI.
        let (L, k) = (2.0, 0.01); // k = M/EI
        let mut u = [0.0; 12];
        u[7] = k * L * L / 2.0;
        u[11] = k * L;
        for xi in [0.0, 0.25, 0.5, 1.0] {
            let th = local_rotation(&u, L, xi);
            assert!((th[2] - k * xi * L).abs() < 1e-15, "xi {xi}: {th:?}");
            assert_eq!(th[1], 0.0);
        }
        // Tip force P (end i clamped): θz(x) = P/EI (L x − x²/2), v(L) = P L³/3EI.
        let p = 0.003;
        let mut u = [0.0; 12];
        u[7] = p * L.powi(3) / 3.0;
        u[11] = p * L * L / 2.0;
        for xi in [0.0, 0.3, 0.7, 1.0] {
            let x = xi * L;
            let th = local_rotation(&u, L, xi);
            assert!((th[2] - p * (L * x - x * x / 2.0)).abs() < 1e-15);
        }
        // The x-z plane with the sign of θy = −dw/dx: tip force in +z.
        let mut u = [0.0; 12];
        u[8] = p * L.powi(3) / 3.0;
        u[10] = -p * L * L / 2.0;
        let th = local_rotation(&u, L, 0.5);
        assert!((th[1] + p * (L * 1.0 - 0.5)).abs() < 1e-15);
    }
}
