//! A coupled joint in the rigid-zone fit's coordinates: its compliance C = K_c⁻¹ in the
//! eigenvectors Q₀ of a reference point (the start, or where the fit re-centres), by a Cholesky
//! factor, C = Q₀ M Mᵀ Q₀ᵀ, with x = ln M_ii on the diagonal and x = M_ij / √λ_i below it (λ the
//! eigenvalues of C at the reference, where M = diag(√λ)).
//!
//! Why not K_c's entries (the plain estimator's coordinates): on the shell joints the data
//! want one combination of the joint rigid, K_c's eigenvalue in that direction runs towards
//! infinity and the fit crawls after it (720 iterations on the shell T-joint). In C's entries
//! the valley is straight (docs/joint-models.md, "Iterations"), but the same direction is C's
//! eigenvalue running to 0, the edge of the positive definite cone, where every trial step is
//! inadmissible and the driver stalls. In the factor's log-diagonal every x is admissible, and
//! in the reference's eigenvectors the rigid limit of a direction is one coordinate's bound, as
//! an uncoupled spring's is: ln M_ii² within [1/(r R), R/r] (r the joint's bending reference,
//! R = [`super::params::SPRING_RANGE`]), i.e. K_c's eigenvalue there within [r/R, r R]. A
//! direction that turns during the fit is met by re-centring (a new reference at the end point).
#![allow(non_snake_case)]

use super::params::SPRING_RANGE;
use faer::Mat;

/// One coupled joint's block of the parameter vector.
pub(super) struct CoupledBlock {
    /// Its joint's index.
    pub joint: usize,
    /// Its number of branches (K_c is 3(n−1) square).
    pub branches: usize,
    /// Positions of its entries in the parameter vector: K_c's upper triangle, row-major, and
    /// in x the factor's entry M_(b,a) of the same pair (a ≤ b).
    pub pos: Vec<usize>,
    /// The eigenvectors Q₀ of C at the reference.
    Q: Mat<f64>,
    /// √λ_b at the reference, the scale of M_(b,a) below the diagonal.
    scale: Vec<f64>,
    /// ln √(1/(r R)) and ln √(R/r): the box of each ln M_aa.
    bounds: (f64, f64),
}

/// The lower Cholesky factor of a symmetric positive definite matrix; None if it is not.
fn cholesky(C: &Mat<f64>) -> Option<Mat<f64>> {
    let m = C.nrows();
    let mut M = Mat::<f64>::zeros(m, m);
    for j in 0..m {
        let d = C[(j, j)] - (0..j).map(|q| M[(j, q)] * M[(j, q)]).sum::<f64>();
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        M[(j, j)] = d.sqrt();
        for i in j + 1..m {
            M[(i, j)] = (C[(i, j)] - (0..j).map(|q| M[(i, q)] * M[(j, q)]).sum::<f64>()) / M[(j, j)];
        }
    }
    Some(M)
}

/// C = K_c⁻¹ of the coupled joint (`branches` branches) whose entries sit at `pos` of `k`; None
/// where K_c is not positive definite.
fn compliance_at(branches: usize, pos: &[usize], k: &[f64]) -> Option<Mat<f64>> {
    let K = crate::joint::coupled::matrix(branches, &pos.iter().map(|&p| k[p]).collect::<Vec<_>>());
    crate::identify::compliance::spd_inverse(&K)
}

impl CoupledBlock {
    /// The block of joint `joint` (bending reference `r`) with its reference at the parameters
    /// `pos` of `k`; None if its K_c is not positive definite there.
    pub fn new(joint: usize, branches: usize, pos: Vec<usize>, k: &[f64], r: f64) -> Option<CoupledBlock> {
        let C = compliance_at(branches, &pos, k)?;
        let evd = C.self_adjoint_eigen(faer::Side::Lower).ok()?;
        let m = C.nrows();
        let lambda: Vec<f64> = (0..m).map(|i| evd.S().column_vector()[i]).collect();
        if !lambda.iter().all(|&l| l > 0.0 && l.is_finite()) {
            return None;
        }
        let ln_range = SPRING_RANGE.ln();
        Some(CoupledBlock {
            joint,
            branches,
            pos,
            Q: evd.U().to_owned(),
            scale: crate::joint::upper_pairs(m)
                .iter()
                .map(|&(_, b)| lambda[b].sqrt())
                .collect(),
            bounds: (-0.5 * (r.ln() + ln_range), 0.5 * (ln_range - r.ln())),
        })
    }

    /// Its x from the parameters k; None if K_c is not positive definite.
    pub fn to_x(&self, k: &[f64]) -> Option<Vec<f64>> {
        let C = compliance_at(self.branches, &self.pos, k)?;
        let M = cholesky(&(self.Q.transpose() * &C * &self.Q))?;
        let pairs = crate::joint::upper_pairs(M.nrows());
        Some(
            pairs
                .iter()
                .zip(&self.scale)
                .map(|(&(a, b), s)| if a == b { M[(a, a)].ln() } else { M[(b, a)] / s })
                .collect(),
        )
    }

    /// The factor M at this block's part of x.
    fn factor(&self, x: &[f64]) -> Mat<f64> {
        let m = 3 * (self.branches - 1);
        let mut M = Mat::<f64>::zeros(m, m);
        for ((&(a, b), s), &p) in crate::joint::upper_pairs(m).iter().zip(&self.scale).zip(&self.pos) {
            M[(b, a)] = if a == b { x[p].exp() } else { x[p] * s };
        }
        M
    }

    /// K_c's upper-triangle entries at x (C = M Mᵀ inverted); None where C is numerically
    /// singular.
    pub fn to_k(&self, x: &[f64]) -> Option<Vec<f64>> {
        let G = &self.Q * self.factor(x);
        let K = crate::identify::compliance::spd_inverse(&(&G * G.transpose()))?;
        Some(crate::joint::coupled::parameters(K.as_ref()))
    }

    /// Bounds of its coordinates: each ln M_aa in its box, the rest free.
    pub fn bounds(&self) -> Vec<(f64, f64)> {
        let m = 3 * (self.branches - 1);
        crate::joint::upper_pairs(m)
            .iter()
            .map(|&(a, b)| {
                if a == b {
                    self.bounds
                } else {
                    (f64::NEG_INFINITY, f64::INFINITY)
                }
            })
            .collect()
    }

    /// Whether x is on the bound of one of its diagonal coordinates (a direction run to the
    /// rigid or the soft limit).
    pub fn on_bound(&self, x: &[f64]) -> bool {
        let b = self.bounds();
        self.pos.iter().zip(&b).any(|(&p, &(lo, hi))| x[p] <= lo || x[p] >= hi)
    }

    /// Its columns of A = J ∂c/∂x from J's columns ∂h/∂c (`Jc`, at `pos`): with
    /// C = Q M Mᵀ Qᵀ and G = Q M, ∂C_uv/∂M_pq = Q_up G_vq + Q_vp G_uq, times M_pp for ln M_pp
    /// and the scale below the diagonal. Written into `A`'s columns `pos`.
    pub fn chain(&self, Jc: &Mat<f64>, x: &[f64], A: &mut Mat<f64>) {
        let M = self.factor(x);
        let G = &self.Q * &M;
        let Q = &self.Q;
        let pairs = crate::joint::upper_pairs(M.nrows());
        for (t, &(a, b)) in pairs.iter().enumerate() {
            // The coordinate of M_(p, q) = M_(b, a).
            let (p, q) = (b, a);
            let dx = if p == q { M[(p, p)] } else { self.scale[t] };
            let d: Vec<f64> = pairs
                .iter()
                .map(|&(u, v)| Q[(u, p)] * G[(v, q)] + Q[(v, p)] * G[(u, q)])
                .collect();
            for i in 0..Jc.nrows() {
                let v: f64 = d.iter().zip(&self.pos).map(|(dw, &pw)| Jc[(i, pw)] * dw).sum();
                A[(i, self.pos[t])] = v * dx;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// to_x and to_k are inverse; the chain rule matches central differences of C(x) contracted
    /// with a random Jc (h linear in c: h = Jc c).
    #[test]
    fn coordinates_round_trip_and_the_chain_matches_differences() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        for seed in 0..3u64 {
            let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
            let mut g = || -> f64 { StandardNormal.sample(&mut rng) };
            let m = 6;
            let B = Mat::<f64>::from_fn(m, m, |_, _| g());
            let K = &B * B.transpose() + Mat::<f64>::from_fn(m, m, |i, j| if i == j { 0.5 } else { 0.0 });
            let k = crate::joint::coupled::parameters(K.as_ref());
            let n = k.len();
            let pos: Vec<usize> = (0..n).collect();
            let blk = CoupledBlock::new(0, 3, pos.clone(), &k, 1.0).unwrap();
            let x = blk.to_x(&k).unwrap();
            let back = blk.to_k(&x).unwrap();
            for (a, b) in k.iter().zip(&back) {
                assert!((a - b).abs() <= 1e-9 * K.norm_max(), "seed {seed}: {a} vs {b}");
            }
            let Jc = Mat::<f64>::from_fn(4, n, |_, _| g());
            let c_of = |x: &[f64]| {
                let G = &blk.Q * blk.factor(x);
                crate::joint::coupled::parameters((&G * G.transpose()).as_ref())
            };
            let h_of = |x: &[f64]| -> Vec<f64> {
                let c = c_of(x);
                (0..4).map(|i| (0..n).map(|j| Jc[(i, j)] * c[j]).sum()).collect()
            };
            let mut A = Mat::<f64>::zeros(4, n);
            blk.chain(&Jc, &x, &mut A);
            for j in 0..n {
                let e = 1e-6;
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[j] += e;
                xm[j] -= e;
                let (hp, hm) = (h_of(&xp), h_of(&xm));
                for i in 0..4 {
                    let fd = (hp[i] - hm[i]) / (2.0 * e);
                    assert!(
                        (fd - A[(i, j)]).abs() <= 1e-6 * (1.0 + fd.abs()),
                        "seed {seed} ({i}, {j}): {fd} vs {}",
                        A[(i, j)]
                    );
                }
            }
        }
    }
}
