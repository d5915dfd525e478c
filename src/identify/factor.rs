//! A joint matrix in its compliance's Cholesky factor, the coordinates in which the estimator's
//! driver ([`super::fit`]) fits a coupled joint of the rigid-zone model and a full joint: the
//! compliance C = K_b⁻¹ in the eigenvectors Q₀ of a reference point (the start, or where the
//! fit re-centres), C = Q₀ M Mᵀ Q₀ᵀ, with x = M_ij / √λ_i below the diagonal (λ the eigenvalues
//! of C at the reference, where M = diag(√λ)) and on it x = ln M_ii (a coupled joint) or
//! x = M_ii²/λ_i (a full joint; 1 at the reference).
//!
//! Why not K_b's entries (the plain estimator's coordinates): on the shell joints the data
//! want one combination of the joint rigid, K_b's eigenvalue in that direction runs towards
//! infinity and the fit crawls after it (720 iterations on the shell T-joint). In C's entries
//! the valley is straight (docs/joint-models.md, "Iterations"), but the same direction is C's
//! eigenvalue running to 0, the edge of the positive definite cone, where every trial step is
//! inadmissible and the driver stalls. In the factor every x inside its box is admissible
//! (ln M_ii: every x; M_ii²/λ_i: the box keeps it positive), and in the reference's
//! eigenvectors the rigid limit of a direction is one coordinate's bound, as an uncoupled
//! spring's is. A direction that turns during the fit is met by re-centring (a new reference at
//! the end point). The box of each diagonal coordinate:
//! * a coupled joint of the zone fit ([`ComplianceFactor::coupled`]): M_aa² within
//!   [1/(r R), R/r] (r the joint's bending reference, R its range), i.e. K_c's eigenvalue there
//!   within [r/R, r R];
//! * a full joint ([`ComplianceFactor::full`]), whose translational and rotational directions
//!   have no common reference: M_aa² within [ρ_a/R, ρ_a R], ρ_a = q_aᵀ C_s q_a the compliance
//!   of the fit's start C_s along the reference's a-th eigenvector (at the start itself, its
//!   eigenvalue), so that the box stays the start's when the fit re-centres. (M_aa² is the
//!   compliance along q_a at the reference; away from it, the Cholesky pivot.)
#![allow(non_snake_case)]

use crate::joint::{coupled, full, upper_pairs};
use faer::Mat;

/// How many iterations the driver runs before a factor's reference is taken again at the
/// current point (re-centring: its eigenvectors anew, so that a direction running rigid stays
/// one coordinate, whose bound then holds it): the rigid-zone fit's coupled joints. (The full
/// joint's estimator takes its reference again after every accepted step instead.)
pub const RECENTRE_EVERY: usize = 100;

/// Which joint matrix a block holds (it sets K_b's size and how its entries are laid out).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Matrix {
    /// A coupled joint's K_c, 3(n−1) square.
    Coupled,
    /// A full joint's K_f, 6(n−1) square.
    Full,
}

impl Matrix {
    fn size(self, branches: usize) -> usize {
        match self {
            Matrix::Coupled => 3 * (branches - 1),
            Matrix::Full => full::size(branches),
        }
    }

    /// K_b from its upper-triangle entries.
    fn of(self, branches: usize, k: &[f64]) -> Mat<f64> {
        match self {
            Matrix::Coupled => coupled::matrix(branches, k),
            Matrix::Full => full::matrix(branches, k),
        }
    }
}

/// One joint's block of the parameter vector.
#[derive(Clone)]
pub(crate) struct ComplianceFactor {
    /// Its joint's index.
    pub joint: usize,
    /// Its number of branches.
    pub branches: usize,
    pub matrix: Matrix,
    /// Positions of its entries in the parameter vector: K_b's upper triangle, row-major, and
    /// in x the factor's entry M_(b,a) of the same pair (a ≤ b).
    pub pos: Vec<usize>,
    /// The eigenvectors Q₀ of C at the reference.
    Q: Mat<f64>,
    /// √λ_b at the reference, the scale of M_(b,a) below the diagonal.
    scale: Vec<f64>,
    /// The box of each diagonal coordinate, by a.
    bounds: Vec<(f64, f64)>,
    /// The diagonal coordinates: ln M_aa (a coupled joint of the zone fit), or M_aa²/λ_a (a
    /// full joint; at the reference, the compliance along its direction a over its value there:
    /// linear in C at the reference, so that with the reference taken at every step the fit's steps are
    /// Gauss-Newton steps in C, whose readings are linear in it, and a direction running rigid
    /// meets its bound at a finite distance instead of down an exponential tail).
    square: bool,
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

/// The reference at the parameters `pos` of `k`: C's eigenvectors and eigenvalues; None where
/// K_b is not positive definite.
fn reference(matrix: Matrix, branches: usize, pos: &[usize], k: &[f64]) -> Option<(Mat<f64>, Vec<f64>)> {
    let C = compliance_at(matrix, branches, pos, k)?;
    let evd = C.self_adjoint_eigen(faer::Side::Lower).ok()?;
    let lambda: Vec<f64> = (0..C.nrows()).map(|i| evd.S().column_vector()[i]).collect();
    lambda
        .iter()
        .all(|&l| l > 0.0 && l.is_finite())
        .then(|| (evd.U().to_owned(), lambda))
}

/// C = K_b⁻¹ of the joint (`branches` branches) whose entries sit at `pos` of `k`; None where
/// K_b is not positive definite.
fn compliance_at(matrix: Matrix, branches: usize, pos: &[usize], k: &[f64]) -> Option<Mat<f64>> {
    let K = matrix.of(branches, &pos.iter().map(|&p| k[p]).collect::<Vec<_>>());
    super::compliance::spd_inverse(&K)
}

impl ComplianceFactor {
    fn with_reference(
        joint: usize,
        branches: usize,
        matrix: Matrix,
        pos: Vec<usize>,
        (Q, lambda): (Mat<f64>, Vec<f64>),
        bounds: Vec<(f64, f64)>,
    ) -> ComplianceFactor {
        ComplianceFactor {
            joint,
            branches,
            matrix,
            pos,
            Q,
            scale: upper_pairs(lambda.len())
                .iter()
                .map(|&(_, b)| lambda[b].sqrt())
                .collect(),
            bounds,
            square: matrix == Matrix::Full,
        }
    }

    /// A coupled joint `joint` (bending reference `r`, range `range`) with its reference at the
    /// parameters `pos` of `k`; None if its K_c is not positive definite there.
    pub fn coupled(joint: usize, branches: usize, pos: Vec<usize>, k: &[f64], r: f64, range: f64) -> Option<Self> {
        let refp = reference(Matrix::Coupled, branches, &pos, k)?;
        let ln_range = range.ln();
        let bounds = vec![(-0.5 * (r.ln() + ln_range), 0.5 * (ln_range - r.ln())); refp.1.len()];
        Some(Self::with_reference(
            joint,
            branches,
            Matrix::Coupled,
            pos,
            refp,
            bounds,
        ))
    }

    /// A full joint `joint` with its reference at the parameters `pos` of `k` and each
    /// direction's box a factor `range` either side of the start's compliance `C_start` along
    /// it; None if its K_f is not positive definite there.
    pub fn full(
        joint: usize,
        branches: usize,
        pos: Vec<usize>,
        k: &[f64],
        C_start: &Mat<f64>,
        range: f64,
    ) -> Option<Self> {
        let (Q, lambda) = reference(Matrix::Full, branches, &pos, k)?;
        let bounds = (0..lambda.len())
            .map(|a| {
                let q = Q.col(a);
                let rho: f64 = (0..q.nrows())
                    .flat_map(|i| (0..q.nrows()).map(move |j| (i, j)))
                    .map(|(i, j)| q[i] * C_start[(i, j)] * q[j])
                    .sum();
                (rho / (range * lambda[a]), rho * range / lambda[a])
            })
            .collect::<Vec<_>>();
        if !bounds.iter().all(|&(l, h)| l > 0.0 && h.is_finite()) {
            return None;
        }
        Some(Self::with_reference(
            joint,
            branches,
            Matrix::Full,
            pos,
            (Q, lambda),
            bounds,
        ))
    }

    /// K_b at the parameters k (its entries at `pos`).
    pub fn stiffness(&self, k: &[f64]) -> Mat<f64> {
        self.matrix
            .of(self.branches, &self.pos.iter().map(|&q| k[q]).collect::<Vec<_>>())
    }

    /// Its x from the parameters k; None if K_b is not positive definite.
    pub fn to_x(&self, k: &[f64]) -> Option<Vec<f64>> {
        let C = compliance_at(self.matrix, self.branches, &self.pos, k)?;
        let M = cholesky(&(self.Q.transpose() * &C * &self.Q))?;
        let pairs = upper_pairs(M.nrows());
        Some(
            pairs
                .iter()
                .zip(&self.scale)
                .map(|(&(a, b), s)| {
                    if a != b {
                        M[(b, a)] / s
                    } else if self.square {
                        M[(a, a)] * M[(a, a)] / (s * s)
                    } else {
                        M[(a, a)].ln()
                    }
                })
                .collect(),
        )
    }

    /// The factor M at this block's part of x.
    fn factor(&self, x: &[f64]) -> Mat<f64> {
        let m = self.matrix.size(self.branches);
        let mut M = Mat::<f64>::zeros(m, m);
        for ((&(a, b), s), &p) in upper_pairs(m).iter().zip(&self.scale).zip(&self.pos) {
            M[(b, a)] = if a != b {
                x[p] * s
            } else if self.square {
                // Inside its box x > 0; outside it (a trial the driver projects back) no factor.
                x[p].max(0.0).sqrt() * s
            } else {
                x[p].exp()
            };
        }
        M
    }

    /// K_b's upper-triangle entries at x (C = M Mᵀ inverted); None where C is numerically
    /// singular.
    pub fn to_k(&self, x: &[f64]) -> Option<Vec<f64>> {
        let G = &self.Q * self.factor(x);
        let K = super::compliance::spd_inverse(&(&G * G.transpose()))?;
        Some(coupled::parameters(K.as_ref()))
    }

    /// Bounds of its coordinates: each diagonal coordinate in its box, the rest free.
    pub fn bounds(&self) -> Vec<(f64, f64)> {
        upper_pairs(self.matrix.size(self.branches))
            .iter()
            .map(|&(a, b)| {
                if a == b {
                    self.bounds[a]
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
        let pairs = upper_pairs(M.nrows());
        // D[w, t] = ∂c_w/∂x_t, so that A's block is Jc's block times D: one product, where a
        // column-by-column sum read Jc across its columns (two thirds of a T-joint fit's time).
        let D = Mat::<f64>::from_fn(pairs.len(), pairs.len(), |w, t| {
            let (a, b) = pairs[t];
            // The coordinate of M_(p, q) = M_(b, a).
            let (p, q) = (b, a);
            let dx = if p != q {
                self.scale[t]
            } else if self.square {
                // M_pp = s √x: ∂M_pp/∂x = s² / (2 M_pp).
                self.scale[t] * self.scale[t] / (2.0 * M[(p, p)])
            } else {
                M[(p, p)]
            };
            let (u, v) = pairs[w];
            (Q[(u, p)] * G[(v, q)] + Q[(v, p)] * G[(u, q)]) * dx
        });
        let Jb = Mat::<f64>::from_fn(Jc.nrows(), self.pos.len(), |i, w| Jc[(i, self.pos[w])]);
        let Ab = &Jb * &D;
        for (t, &pt) in self.pos.iter().enumerate() {
            A.col_mut(pt).copy_from(Ab.col(t));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// For a coupled joint (ln M_aa on the diagonal) and a full one (M_aa²/λ_a): to_x and to_k
    /// are inverse; the chain rule matches central differences of C(x) contracted with a random
    /// Jc (h linear in c: h = Jc c), at the reference and away from it; a full joint's box is a
    /// factor `range` either side of its start along each direction (x_aa = 1 at the start).
    #[test]
    fn coordinates_round_trip_and_the_chain_matches_differences() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        for (matrix, seed) in [
            (Matrix::Coupled, 0u64),
            (Matrix::Coupled, 1),
            (Matrix::Coupled, 2),
            (Matrix::Full, 3),
            (Matrix::Full, 4),
        ] {
            let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
            let mut g = || -> f64 { StandardNormal.sample(&mut rng) };
            let m = matrix.size(3);
            let B = Mat::<f64>::from_fn(m, m, |_, _| g());
            let K = &B * B.transpose() + Mat::<f64>::from_fn(m, m, |i, j| if i == j { 0.5 } else { 0.0 });
            let k = crate::joint::coupled::parameters(K.as_ref());
            let n = k.len();
            let pos: Vec<usize> = (0..n).collect();
            let blk = match matrix {
                Matrix::Coupled => ComplianceFactor::coupled(0, 3, pos.clone(), &k, 1.0, 1e4).unwrap(),
                Matrix::Full => {
                    let C = super::super::compliance::spd_inverse(&K).unwrap();
                    let f = ComplianceFactor::full(0, 3, pos.clone(), &k, &C, 1e8).unwrap();
                    let x = f.to_x(&k).unwrap();
                    for (&(a, b), (l, h)) in upper_pairs(m).iter().zip(f.bounds()) {
                        if a == b {
                            let t = upper_pairs(m).iter().position(|&q| q == (a, a)).unwrap();
                            assert!((x[t] - 1.0).abs() < 1e-9, "seed {seed}: x_aa {}", x[t]);
                            assert!((l / 1e-8 - 1.0).abs() < 1e-6 && (h / 1e8 - 1.0).abs() < 1e-6, "{l} {h}");
                        }
                    }
                    f
                }
            };
            let x0 = blk.to_x(&k).unwrap();
            let back = blk.to_k(&x0).unwrap();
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
            // At the reference, and at a point 5 % away from it in every coordinate.
            let away: Vec<f64> = x0.iter().map(|v| v + 0.05 * g() * v.abs().max(0.1)).collect();
            for x in [x0.clone(), away] {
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
                            "{matrix:?} seed {seed} ({i}, {j}): {fd} vs {}",
                            A[(i, j)]
                        );
                    }
                }
            }
        }
    }
}
