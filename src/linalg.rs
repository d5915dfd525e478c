//! Thin wrappers over faer: the sparse Cholesky factorization every solve goes through
//! (ordering and threads from [`crate::solver`], exact zeros dropped, symbolic analyses reused
//! for a repeated pattern), and the small dense helpers (factor-and-solve, never explicit
//! inverses). Dense work stays sequential: the systems after condensation are small.
#![allow(non_snake_case)]

use crate::solver::{NodeGraph, Ordering, SolverError, SolverOptions};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use faer::{Conj, Mat, MatMut, MatRef, Par, Side};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Failure of a Cholesky factorization, with the index (in the caller's numbering)
/// of the pivot that was not positive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NotPositiveDefinite {
    pub index: usize,
}

/// Why a sparse factorization failed: a pivot, or the solver settings (threads, METIS).
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum FactorError {
    NotPositiveDefinite(NotPositiveDefinite),
    Solver(SolverError),
}

/// How one sparse factorization went: sizes, the fill and where the time went.
#[derive(Debug, Clone, PartialEq)]
pub struct FactorStats {
    /// Unknowns of the factored matrix.
    pub n: usize,
    /// Stored entries of its lower triangle (after dropping exact zeros).
    pub nnz_lower: usize,
    /// Off-diagonal entries of the lower triangle that summed to exactly 0.0 and were dropped.
    pub zeros_dropped: usize,
    /// Entries of the Cholesky factor L (lower triangle with the diagonal).
    pub nnz_l: usize,
    /// The ordering used (`auto` resolved).
    pub ordering: Ordering,
    /// Threads of the numeric factorization (1: sequential).
    pub threads: usize,
    /// Whether the symbolic analysis came from the cache (same pattern and ordering).
    pub symbolic_reused: bool,
    /// Seconds in ordering + symbolic analysis (≈ 0 when reused).
    pub analyse_seconds: f64,
    /// Seconds in the numeric factorization.
    pub numeric_seconds: f64,
}

/// Sparse LL^T of a symmetric positive definite matrix (lower triangle used), ordered as
/// the [`SolverOptions`] say.
pub(crate) struct SparseLlt {
    symbolic: Arc<SymbolicCholesky<usize>>,
    values: Vec<f64>,
    n: usize,
    /// Symmetric scaling D: the factor is of D A D, so A⁻¹ b = D (DAD)⁻¹ D b.
    scale: Option<Vec<f64>>,
    pub stats: FactorStats,
}

/// The lower triangle of an n x n matrix in CSC form from triplets: duplicates summed, rows
/// sorted, and off-diagonal entries that sum to exactly 0.0 dropped (cancelling couplings of
/// a regular frame are ~15 % of K_CC and only add fill). Returns the count dropped.
fn lower_csc(n: usize, triplets: &[(usize, usize, f64)]) -> (SparseColMat<usize, f64>, usize) {
    let mut count = vec![0usize; n + 1];
    for &(r, c, _) in triplets {
        if r >= c {
            count[c + 1] += 1;
        }
    }
    for j in 0..n {
        count[j + 1] += count[j];
    }
    let mut next = count.clone();
    let mut slot = vec![(0usize, 0.0f64); count[n]];
    for &(r, c, v) in triplets {
        if r >= c {
            slot[next[c]] = (r, v);
            next[c] += 1;
        }
    }
    let mut col_ptr = Vec::with_capacity(n + 1);
    col_ptr.push(0usize);
    let mut row_idx = Vec::with_capacity(slot.len());
    let mut values = Vec::with_capacity(slot.len());
    let mut dropped = 0;
    for j in 0..n {
        let col = &mut slot[count[j]..count[j + 1]];
        col.sort_unstable_by_key(|e| e.0);
        let mut k = 0;
        while k < col.len() {
            let r = col[k].0;
            let mut v = 0.0;
            while k < col.len() && col[k].0 == r {
                v += col[k].1;
                k += 1;
            }
            if v != 0.0 || r == j {
                row_idx.push(r);
                values.push(v);
            } else {
                dropped += 1;
            }
        }
        col_ptr.push(row_idx.len());
    }
    let sym = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    (SparseColMat::new(sym, values), dropped)
}

/// A symbolic analysis kept for reuse: the pattern and ordering it was made for.
struct CachedSymbolic {
    ordering: Ordering,
    groups: Vec<usize>,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    symbolic: Arc<SymbolicCholesky<usize>>,
}

/// The symbolic analyses one solver context keeps for reuse (most recent first): repeated
/// factorizations of one pattern with new values — a refit's model rebuilds, load changes, a
/// solve followed by its sensitivities — then skip the ordering and the symbolic
/// factorization. Bounded in count. Each [`SolverOptions`] holds one, shared by its clones (a
/// structure's, and every structure built with them: [`crate::Structure::with_solver`]); the
/// library keeps no cache of its own.
#[derive(Default)]
pub(crate) struct SymbolicCache {
    entries: Mutex<Vec<Arc<CachedSymbolic>>>,
}

const SYMBOLIC_CACHE_LEN: usize = 4;

impl std::fmt::Debug for SymbolicCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.entries.lock().map_or(0, |e| e.len());
        write!(f, "SymbolicCache({n} analyses)")
    }
}

impl SymbolicCache {
    fn lookup(
        &self,
        ordering: Ordering,
        groups: &[usize],
        col_ptr: &[usize],
        row_idx: &[usize],
    ) -> Option<Arc<SymbolicCholesky<usize>>> {
        let mut cache = self.entries.lock().unwrap_or_else(|e| e.into_inner());
        let pos = cache.iter().position(|c| {
            c.ordering == ordering && c.col_ptr == col_ptr && c.row_idx == row_idx && c.groups == groups
        })?;
        let hit = cache.remove(pos);
        let symbolic = hit.symbolic.clone();
        cache.insert(0, hit);
        Some(symbolic)
    }

    /// Forget every kept analysis.
    pub(crate) fn clear(&self) {
        self.entries.lock().unwrap_or_else(|e| e.into_inner()).clear();
    }

    fn remember(&self, entry: CachedSymbolic) {
        let mut cache = self.entries.lock().unwrap_or_else(|e| e.into_inner());
        cache.insert(0, Arc::new(entry));
        cache.truncate(SYMBOLIC_CACHE_LEN);
    }
}

/// Entries of the factor L a symbolic analysis stands for (lower triangle with the diagonal).
fn factor_nnz(symbolic: &SymbolicCholesky<usize>) -> usize {
    match symbolic.raw() {
        SymbolicCholeskyRaw::Simplicial(s) => s.len_val(),
        SymbolicCholeskyRaw::Supernodal(s) => {
            let (begin, end, rows) = (s.supernode_begin(), s.supernode_end(), s.col_ptr_for_row_idx());
            (0..s.n_supernodes())
                .map(|k| {
                    let w = end[k] - begin[k];
                    w * (w + 1) / 2 + w * (rows[k + 1] - rows[k])
                })
                .sum()
        }
    }
}

/// Ordering and symbolic analysis of the pattern of `A` (lower CSC).
fn analyse(
    A: &SparseColMat<usize, f64>,
    ordering: Ordering,
    groups: &[usize],
) -> Result<SymbolicCholesky<usize>, SolverError> {
    let n = A.nrows();
    let (col_ptr, row_idx) = (A.symbolic().col_ptr(), A.symbolic().row_idx());
    let order = match ordering {
        Ordering::Amd | Ordering::Auto => None,
        Ordering::NodeAmd | Ordering::Metis => {
            let g = NodeGraph::new(n, col_ptr, row_idx, groups);
            let vertex_order = if ordering == Ordering::Metis {
                g.metis_order()?
            } else {
                g.amd_order()
            };
            Some(g.expand(&vertex_order))
        }
    };
    let symbolic = match &order {
        None => factorize_symbolic_cholesky(A.symbolic(), Side::Lower, SymmetricOrdering::Amd, Default::default()),
        Some(fwd) => {
            let mut inv = vec![0usize; n];
            for (k, &i) in fwd.iter().enumerate() {
                inv[i] = k;
            }
            let perm = PermRef::new_checked(fwd, &inv, n);
            factorize_symbolic_cholesky(
                A.symbolic(),
                Side::Lower,
                SymmetricOrdering::Custom(perm),
                Default::default(),
            )
        }
    };
    Ok(symbolic.expect("symbolic analysis of a square matrix"))
}

impl SparseLlt {
    /// Factor an n x n matrix given as triplets (duplicates summed; only `row >= col` kept)
    /// with the default [`SolverOptions`] and no node grouping.
    #[cfg(test)]
    pub fn factor(n: usize, triplets: &[(usize, usize, f64)]) -> Result<Self, FactorError> {
        Self::factor_with(n, triplets, &SolverOptions::default(), None)
    }

    /// Factor an n x n matrix given as triplets (duplicates summed, exact zeros dropped, only
    /// `row >= col` kept). `groups[i]` is the node of unknown i for the node-graph orderings
    /// (None: every unknown its own node).
    pub fn factor_with(
        n: usize,
        triplets: &[(usize, usize, f64)],
        opts: &SolverOptions,
        groups: Option<&[usize]>,
    ) -> Result<Self, FactorError> {
        let (A, zeros_dropped) = lower_csc(n, triplets);
        let ordering = opts.ordering.resolve(n);
        let own: Vec<usize>;
        let groups = match (ordering, groups) {
            (Ordering::Amd, _) => &[][..],
            (_, Some(g)) => g,
            (_, None) => {
                own = (0..n).collect();
                &own
            }
        };
        let par = opts.factor_par(n).map_err(FactorError::Solver)?;
        let t0 = Instant::now();
        let (col_ptr, row_idx) = (A.symbolic().col_ptr(), A.symbolic().row_idx());
        let cache = opts.symbolic_cache();
        let (symbolic, symbolic_reused) = match cache.lookup(ordering, groups, col_ptr, row_idx) {
            Some(s) => (s, true),
            None => {
                let s = Arc::new(analyse(&A, ordering, groups).map_err(FactorError::Solver)?);
                cache.remember(CachedSymbolic {
                    ordering,
                    groups: groups.to_vec(),
                    col_ptr: col_ptr.to_vec(),
                    row_idx: row_idx.to_vec(),
                    symbolic: s.clone(),
                });
                (s, false)
            }
        };
        let analyse_seconds = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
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
        let numeric_seconds = t1.elapsed().as_secs_f64();
        match res {
            Ok(_) => {
                let stats = FactorStats {
                    n,
                    nnz_lower: A.compute_nnz(),
                    zeros_dropped,
                    nnz_l: factor_nnz(&symbolic),
                    ordering,
                    threads: par.degree(),
                    symbolic_reused,
                    analyse_seconds,
                    numeric_seconds,
                };
                Ok(SparseLlt {
                    symbolic,
                    values,
                    n,
                    scale: None,
                    stats,
                })
            }
            Err(faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index }) => {
                // faer 0.24 reports the simplicial failure 1-based (k + 1), the supernodal one 0-based.
                let index = match symbolic.raw() {
                    SymbolicCholeskyRaw::Simplicial(_) => index - 1,
                    SymbolicCholeskyRaw::Supernodal(_) => index,
                };
                let original = match symbolic.perm() {
                    Some(p) => p.arrays().0[index],
                    None => index,
                };
                Err(FactorError::NotPositiveDefinite(NotPositiveDefinite {
                    index: original,
                }))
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

    /// Triangular solves: sequential (with rayon they measured slower, docs/benchmarks.md).
    fn solve_unscaled(&self, rhs: MatMut<'_, f64>) {
        debug_assert_eq!(rhs.nrows(), self.n);
        let par = Par::Seq;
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

/// A random symmetric positive definite m x m matrix X Xᵀ + shift I (X uniform on
/// [−0.5, 0.5), seeded): the unit tests' stand-in for a joint matrix.
#[cfg(test)]
pub(crate) fn random_spd(m: usize, seed: u64, shift: f64) -> Mat<f64> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let X = Mat::<f64>::from_fn(m, m, |_, _| rng.random_range(-0.5..0.5));
    &X * X.transpose() + Mat::<f64>::identity(m, m) * shift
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
        assert_eq!(
            SparseLlt::factor(4, &t).err().unwrap(),
            FactorError::NotPositiveDefinite(NotPositiveDefinite { index: 2 })
        );
        // the last row failing must not run off the end
        let t: Vec<(usize, usize, f64)> = (0..4).map(|i| (i, i, if i == 3 { -1.0 } else { 1.0 })).collect();
        assert_eq!(
            SparseLlt::factor(4, &t).err().unwrap(),
            FactorError::NotPositiveDefinite(NotPositiveDefinite { index: 3 })
        );
        let near = Mat::<f64>::from_fn(2, 2, |i, j| if i == j { 1.0 } else { 1.0 - 1e-15 });
        assert!(dense_llt_checked(near.as_ref()).is_err());
    }

    #[test]
    fn node_graph_orderings_are_node_contiguous_permutations_of_the_dofs() {
        let s = crate::Structure::build(&crate::examples::lattice::lattice(5, 4, 4, 2)).unwrap();
        let n = s.n_free();
        let t: Vec<_> = s
            .structure_triplets()
            .into_iter()
            .filter_map(|(i, j, v)| Some((s.free_index[i]?, s.free_index[j]?, v)))
            .collect();
        let mut ids = std::collections::HashMap::new();
        let groups: Vec<usize> = s
            .free
            .iter()
            .map(|&g| {
                let k = ids.len();
                *ids.entry(s.labels[g].node).or_insert(k)
            })
            .collect();
        for o in [Ordering::NodeAmd, Ordering::Metis] {
            let opts = SolverOptions {
                ordering: o,
                ..Default::default()
            };
            let llt = SparseLlt::factor_with(n, &t, &opts, Some(&groups)).unwrap();
            let (fwd, inv) = llt.symbolic.perm().expect("a custom order").arrays();
            assert!(crate::solver::is_permutation(fwd, n), "{o}");
            assert!((0..n).all(|i| fwd[inv[i]] == i), "{o}");
            // each node's DOFs are eliminated one after another
            let mut seen = vec![false; ids.len()];
            let mut prev = usize::MAX;
            for &i in fwd {
                if groups[i] != prev {
                    assert!(!seen[groups[i]], "{o}: node split");
                    seen[groups[i]] = true;
                    prev = groups[i];
                }
            }
            assert_eq!(llt.stats.ordering, o);
        }
    }
}
