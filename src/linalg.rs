//! Thin wrappers over faer: the sparse Cholesky factorization every solve goes through,
//! and the small dense helpers (factor-and-solve, never explicit inverses).
#![allow(non_snake_case)]

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, Mat, MatMut, MatRef, Par, Side};

/// Sequential throughout: the systems after condensation are small, and faer is built
/// without rayon to keep the build lean (see docs/benchmarks.md).
fn par_for(_n: usize) -> Par {
    Par::Seq
}

/// Failure of a Cholesky factorization, with the index (in the caller's numbering)
/// of the pivot that was not positive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NotPositiveDefinite {
    pub index: usize,
}

/// Sparse LL^T of a symmetric positive definite matrix (lower triangle used), AMD ordering.
pub(crate) struct SparseLlt {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    n: usize,
    /// Symmetric scaling D: the factor is of D A D, so A⁻¹ b = D (DAD)⁻¹ D b.
    scale: Option<Vec<f64>>,
}

impl SparseLlt {
    /// Factor an n x n matrix given as triplets (duplicates summed; only `row >= col` kept).
    pub fn factor(n: usize, triplets: &[(usize, usize, f64)]) -> Result<Self, NotPositiveDefinite> {
        let lower: Vec<Triplet<usize, usize, f64>> = triplets
            .iter()
            .filter(|t| t.0 >= t.1)
            .map(|&(r, c, v)| Triplet::new(r, c, v))
            .collect();
        let A = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &lower)
            .expect("triplet indices are in range by construction");
        Self::factor_csc(&A)
    }

    pub fn factor_csc(A: &SparseColMat<usize, f64>) -> Result<Self, NotPositiveDefinite> {
        let n = A.nrows();
        let symbolic =
            factorize_symbolic_cholesky(A.symbolic(), Side::Lower, SymmetricOrdering::Amd, Default::default())
                .expect("symbolic analysis of a square matrix");
        let par = par_for(n);
        let mut values = vec![0.0; symbolic.len_val()];
        let mut mem = MemBuffer::new(symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()));
        let res = symbolic.factorize_numeric_llt(
            &mut values,
            A.as_ref(),
            Side::Lower,
            LltRegularization::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        );
        match res {
            Ok(_) => Ok(SparseLlt {
                symbolic,
                values,
                n,
                scale: None,
            }),
            Err(faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index }) => {
                // faer 0.24 reports the simplicial failure 1-based (k + 1), the supernodal one 0-based.
                let index = match symbolic.raw() {
                    faer::sparse::linalg::cholesky::SymbolicCholeskyRaw::Simplicial(_) => index - 1,
                    faer::sparse::linalg::cholesky::SymbolicCholeskyRaw::Supernodal(_) => index,
                };
                let original = match symbolic.perm() {
                    Some(p) => p.arrays().0[index],
                    None => index,
                };
                Err(NotPositiveDefinite { index: original })
            }
        }
    }

    /// Wrap a factor of D A D so that solves are with A.
    pub fn with_scaling(mut llt: SparseLlt, scale: Vec<f64>) -> SparseLlt {
        llt.scale = Some(scale);
        llt
    }

    /// Solve A X = B in place for all columns of B at once.
    pub fn solve_in_place(&self, mut rhs: MatMut<'_, f64>) {
        if let Some(d) = &self.scale {
            for j in 0..rhs.ncols() {
                for (i, di) in d.iter().enumerate() {
                    rhs[(i, j)] *= di;
                }
            }
        }
        self.solve_unscaled(rhs.as_mut());
        if let Some(d) = &self.scale {
            for j in 0..rhs.ncols() {
                for (i, di) in d.iter().enumerate() {
                    rhs[(i, j)] *= di;
                }
            }
        }
    }

    fn solve_unscaled(&self, rhs: MatMut<'_, f64>) {
        let par = par_for(self.n);
        let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(rhs.ncols(), par));
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(Conj::No, rhs, par, MemStack::new(&mut mem));
    }

    pub fn solve(&self, rhs: MatRef<'_, f64>) -> Mat<f64> {
        let mut x = rhs.to_owned();
        self.solve_in_place(x.as_mut());
        x
    }
}

/// Dense Cholesky factor of a small SPD matrix; `Err` carries the failing pivot.
pub(crate) fn dense_llt(A: MatRef<'_, f64>) -> Result<faer::linalg::solvers::Llt<f64>, NotPositiveDefinite> {
    faer::linalg::solvers::Llt::new(A, Side::Lower).map_err(|e| match e {
        faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => NotPositiveDefinite { index },
    })
}

/// Dense Cholesky with a relative pivot test: a pivot L_ii² below 1e-13 K_ii (a nearly
/// singular direction, e.g. an unrestrained rotation lost in round-off) is reported as not
/// positive definite at that index, as an exactly zero pivot would be.
pub(crate) fn dense_llt_checked(A: MatRef<'_, f64>) -> Result<faer::linalg::solvers::Llt<f64>, NotPositiveDefinite> {
    let llt = dense_llt(A)?;
    let L = llt.L();
    for i in 0..A.nrows() {
        if L[(i, i)] * L[(i, i)] <= 1e-13 * A[(i, i)].abs() {
            return Err(NotPositiveDefinite { index: i });
        }
    }
    Ok(llt)
}

/// Whether a symmetric matrix is positive definite (by attempting its Cholesky factor).
pub fn is_positive_definite(A: MatRef<'_, f64>) -> bool {
    A.nrows() == A.ncols() && dense_llt(A).is_ok()
}

/// Largest absolute asymmetry |A - A^T| relative to max |A|.
pub fn asymmetry(A: MatRef<'_, f64>) -> f64 {
    let n = A.nrows();
    let mut scale = 0.0f64;
    let mut asym = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            scale = scale.max(A[(i, j)].abs());
            asym = asym.max((A[(i, j)] - A[(j, i)]).abs());
        }
    }
    if scale == 0.0 {
        0.0
    } else {
        asym / scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pivot_indices_name_the_failing_row() {
        // Dense and sparse (simplicial for such a small matrix) agree on the 0-based index.
        let d = [4.0, 1.0, -1.0, 2.0];
        let A = Mat::<f64>::from_fn(4, 4, |i, j| if i == j { d[i] } else { 0.0 });
        assert_eq!(dense_llt(A.as_ref()).unwrap_err().index, 2);
        let t: Vec<(usize, usize, f64)> = (0..4).map(|i| (i, i, d[i])).collect();
        assert_eq!(SparseLlt::factor(4, &t).err().unwrap().index, 2);
        // the last row failing must not run off the end
        let t: Vec<(usize, usize, f64)> = (0..4).map(|i| (i, i, if i == 3 { -1.0 } else { 1.0 })).collect();
        assert_eq!(SparseLlt::factor(4, &t).err().unwrap().index, 3);
        let near = Mat::<f64>::from_fn(2, 2, |i, j| if i == j { 1.0 } else { 1.0 - 1e-15 });
        assert!(dense_llt_checked(near.as_ref()).is_err());
    }
}
