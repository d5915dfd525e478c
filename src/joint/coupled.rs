//! The coupled joint model (paper section II-B): a symmetric (3n-3)x(3n-3) stiffness K_c
//! on the rotations of branches 1..n-1 relative to branch n, φ = T θ with
//! T = [I 0 .. −I; 0 I .. −I; ...], expanded to the unconstrained joint K_U = Tᵀ K_c T
//! (a rigid rotation of the whole joint, θ_a = θ_n for all a, stores no energy).
//! Parameters are the upper triangle of K_c, row-major: `k11, k12, ..., k66` (Table 6).
#![allow(non_snake_case)]

use super::JointModel;
use crate::frame::model::JointModelKind;
use faer::Mat;

/// Parameter names for an n-branch joint.
pub fn names(n: usize) -> Vec<String> {
    super::upper_names(3 * (n - 1))
}

/// K_c from its upper-triangle parameters.
pub fn matrix(n: usize, k: &[f64]) -> Mat<f64> {
    super::symmetric_from_upper(3 * (n - 1), k)
}

/// Upper-triangle parameters of a symmetric K_c (the inverse of [`matrix`]).
pub fn parameters(Kc: faer::MatRef<'_, f64>) -> Vec<f64> {
    let m = Kc.nrows();
    let mut out = vec![];
    for i in 0..m {
        for j in i..m {
            out.push(0.5 * (Kc[(i, j)] + Kc[(j, i)]));
        }
    }
    out
}

/// T (3n-3 x 3n): relative rotations of branches 1..n-1 with respect to branch n.
pub fn relative_map(n: usize) -> Mat<f64> {
    let m = 3 * (n - 1);
    let mut T = Mat::<f64>::zeros(m, 3 * n);
    for r in 0..m {
        T[(r, r)] = 1.0;
        T[(r, m + r % 3)] = -1.0;
    }
    T
}

pub(super) fn model(n: usize) -> JointModel {
    // G = Tᵀ (E_ij + E_ji) T (E_ii once on the diagonal).
    let G = super::congruence_basis(&relative_map(n));
    JointModel {
        kind: JointModelKind::Coupled,
        n_branches: n,
        dofs_per_branch: 3,
        names: names(n),
        G,
        ties: vec![],
        relative_map: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_roundtrip() {
        let n = names(3);
        assert_eq!(n.len(), 21);
        assert_eq!(n[0], "k11");
        assert_eq!(n[5], "k16");
        assert_eq!(n[20], "k66");
        let k: Vec<f64> = (0..21).map(|i| i as f64 + 1.0).collect();
        assert_eq!(parameters(matrix(3, &k).as_ref()), k);
    }
}
