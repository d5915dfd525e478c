//! The full joint (beyond the paper; docs/joint-models.md, "The full joint"): the joint
//! region, from the joint centre x₀ out along each branch element to its far node (the
//! region's interface), is rigid in itself and flexible only through one symmetric positive
//! definite 6(n−1) x 6(n−1) stiffness K_f on **all six** relative DOFs of branches 1..n−1
//! with respect to branch n, taken at the centre. It generalizes the paper's coupled model
//! (section II-B, Table 6: 3(n−1) rotations, translations shared) to the translations too.
//!
//! Each far node's motion w_b = [u_b; θ_b] is carried rigidly to the centre,
//! R_b w_b = [u_b + a_b × θ_b; θ_b] with a_b = x_b − x₀ (the arm from the centre to the far
//! node; u(x₀) = u_b + θ_b × (x₀ − x_b)), and d = T R w with T = [I 0 .. −I; 0 I .. −I; ...] (6(n−1) x 6n). The joint
//! stiffness on the 6n far-node DOFs [u_1 θ_1 ... u_n θ_n] is K_U = (T R)ᵀ K_f (T R), linear
//! in the upper triangle of K_f (the parameters, row-major), so the paper's estimator
//! (Eqs. 6-11) applies unchanged with G_i = (T R)ᵀ (E_ij + E_ji) (T R). A rigid motion of the
//! whole region gives d = 0 and stores no energy.
//!
//! Because the region is rigid out to the far nodes, the branch elements are not assembled
//! and the centre node has no DOFs of its own: model the joint region's extent with the
//! branch elements (a node where the region ends, e.g. a shell model's interface).
#![allow(non_snake_case)]

use super::{symmetric_from_upper, JointModel};
use crate::frame::model::JointModelKind;
use faer::{Mat, MatRef};

/// Size of K_f for n branches: 6(n−1).
pub fn size(n: usize) -> usize {
    6 * (n - 1)
}

/// Parameter names for an n-branch joint: `k<i><j>` (`k<i>_<j>` from 10 rows on) over
/// the rows [ux uy uz rx ry rz] of branch 1, then branch 2, ... (branch n is the reference).
pub fn names(n: usize) -> Vec<String> {
    super::upper_names(size(n))
}

/// K_f from its upper-triangle parameters.
pub fn matrix(n: usize, k: &[f64]) -> Mat<f64> {
    symmetric_from_upper(size(n), k)
}

/// A natural scale of each parameter, √(K_ii K_jj) for entry (i, j) (|K_ii| on the
/// diagonal): the entries of K_f mix N/m, N and N·m/rad, which differ by orders of magnitude,
/// and an SPD matrix's off-diagonal entries are bounded by exactly this.
pub fn entry_scales(n: usize, k: &[f64]) -> Vec<f64> {
    let K = matrix(n, k);
    super::upper_pairs(size(n))
        .into_iter()
        .map(|(i, j)| (K[(i, i)] * K[(j, j)]).abs().sqrt())
        .collect()
}

/// The skew matrix [a]× with [a]× b = a × b.
fn skew(a: [f64; 3]) -> [[f64; 3]; 3] {
    [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]
}

/// T R (6(n−1) x 6n): the relative motions at the centre of branches 1..n−1 with respect
/// to branch n, from the far nodes' motions; `arms[b]` = a_b = x_b − x₀.
pub fn relative_map(arms: &[[f64; 3]]) -> Mat<f64> {
    let n = arms.len();
    let m = size(n);
    // R_b = [[I, [a_b]×], [0, I]]: u_centre = u_b + a_b × θ_b.
    let block = |b: usize, row: usize, col: usize| -> f64 {
        if row == col {
            1.0
        } else if row < 3 && col >= 3 {
            skew(arms[b])[row][col - 3]
        } else {
            0.0
        }
    };
    let mut A = Mat::<f64>::zeros(m, 6 * n);
    for b in 0..n - 1 {
        for r in 0..6 {
            for c in 0..6 {
                A[(6 * b + r, 6 * b + c)] = block(b, r, c);
                A[(6 * b + r, 6 * (n - 1) + c)] = -block(n - 1, r, c);
            }
        }
    }
    A
}

/// The parametrization: G_i = (T R)ᵀ (E_ij + E_ji) (T R) on the 6n far-node DOFs.
pub(super) fn model(n: usize, arms: &[[f64; 3]]) -> JointModel {
    let A = relative_map(arms);
    let G = super::congruence_basis(&A);
    JointModel {
        kind: JointModelKind::Full,
        n_branches: n,
        dofs_per_branch: 6,
        names: names(n),
        G,
        ties: vec![],
        relative_map: Some(A),
    }
}

/// K_f of a region whose stiffness on the 6n far-node DOFs is `K_region` (free of
/// supports, so its null space holds the rigid motions): K_f = Bᵀ K_region B with
/// B = R⁻¹ S, S = [I; 0] (branch n held), the right inverse of T R. Exact when
/// K_region = (T R)ᵀ K_f (T R) for some K_f, i.e. when the region stores no energy in a
/// rigid motion (`region_residual` measures how far that is from true).
pub fn from_region(K_region: MatRef<'_, f64>, arms: &[[f64; 3]]) -> Mat<f64> {
    let n = arms.len();
    let m = size(n);
    // B (6n x m): column 6b + c is R_b⁻¹ e_c in branch b's rows, R_b⁻¹ = [[I, −[a_b]×], [0, I]].
    let mut B = Mat::<f64>::zeros(6 * n, m);
    for b in 0..n - 1 {
        let s = skew(arms[b]);
        for c in 0..6 {
            B[(6 * b + c, 6 * b + c)] = 1.0;
        }
        for r in 0..3 {
            for c in 0..3 {
                B[(6 * b + r, 6 * b + 3 + c)] = -s[r][c];
            }
        }
    }
    let KB = K_region * &B;
    let Kf = B.transpose() * &KB;
    Mat::<f64>::from_fn(m, m, |i, j| 0.5 * (Kf[(i, j)] + Kf[(j, i)]))
}

/// ‖K_region − (T R)ᵀ K_f (T R)‖_F / ‖K_region‖_F: zero (to round-off) when the region is
/// exactly a full joint, as any support-free linear region is.
pub fn region_residual(K_region: MatRef<'_, f64>, Kf: MatRef<'_, f64>, arms: &[[f64; 3]]) -> f64 {
    let A = relative_map(arms);
    let back = A.transpose() * Kf * &A;
    let diff = &back - K_region;
    diff.norm_l2() / K_region.norm_l2().max(f64::MIN_POSITIVE)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arms() -> Vec<[f64; 3]> {
        vec![[0.16, 0.0, 0.0], [-0.1, -0.02, 0.03], [0.0, -0.14, 0.0]]
    }

    #[test]
    fn names_count_and_order() {
        let n = names(3);
        assert_eq!(n.len(), 78);
        assert_eq!(n[0], "k1_1");
        assert_eq!(n[11], "k1_12");
        assert_eq!(n[77], "k12_12");
        assert_eq!(names(2)[1], "k12");
        assert_eq!(JointModel::count(JointModelKind::Full, 3), Some(78));
    }

    /// A rigid motion u(x) = u₀ + ω × (x − c) of the far nodes gives zero relative motion.
    #[test]
    fn rigid_motions_are_in_the_null_space() {
        let arms = arms();
        let A = relative_map(&arms);
        let (u0, w, c) = ([0.3, -0.2, 0.7], [0.11, -0.5, 0.23], [0.4, 0.1, -0.2]);
        let mut v = Mat::<f64>::zeros(18, 1);
        for (b, r) in arms.iter().enumerate() {
            let x = *r; // far node, centre at the origin
            let d = [x[0] - c[0], x[1] - c[1], x[2] - c[2]];
            let wxd = [
                w[1] * d[2] - w[2] * d[1],
                w[2] * d[0] - w[0] * d[2],
                w[0] * d[1] - w[1] * d[0],
            ];
            for i in 0..3 {
                v[(6 * b + i, 0)] = u0[i] + wxd[i];
                v[(6 * b + 3 + i, 0)] = w[i];
            }
        }
        let d = &A * &v;
        assert!(d.norm_l2() < 1e-14, "{}", d.norm_l2());
        // A non-rigid motion is not: move one far node alone.
        v[(0, 0)] += 1e-3;
        assert!((&A * &v).norm_l2() > 1e-4);
    }

    /// from_region inverts K_U = (T R)ᵀ K_f (T R) for a random SPD K_f.
    #[test]
    fn from_region_inverts_the_expansion() {
        let arms = arms();
        let Kf = crate::linalg::random_spd(12, 7, 1.0);
        let k = super::super::coupled::parameters(Kf.as_ref());
        let jm = model(3, &arms);
        let KU = jm.stiffness(&k);
        let back = from_region(KU.as_ref(), &arms);
        let err = (&back - &Kf).norm_l2() / Kf.norm_l2();
        assert!(err < 1e-13, "{err}");
        assert!(region_residual(KU.as_ref(), back.as_ref(), &arms) < 1e-13);
    }
}
