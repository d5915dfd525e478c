//! How the sparse stiffness matrices are factored: the fill-reducing ordering and the
//! threads of the numeric factorization (issue 12). Every sparse Cholesky of a
//! [`crate::Structure`] (condensation, full solve, sensitivities, the diagnosis' baseline)
//! uses the structure's [`SolverOptions`] (`Structure::solver`).
//!
//! Orderings (all feed faer's supernodal/simplicial Cholesky as a custom permutation, except
//! [`Ordering::Amd`], faer's own):
//! - `metis`: nested dissection (METIS_NodeND of the vendored METIS 5.2) on the node graph —
//!   the DOFs of one node merged into one vertex weighted by their count — expanded to DOFs;
//! - `node-amd`: approximate minimum degree (faer's AMD) on the same node graph, expanded;
//! - `amd`: faer's AMD on the DOF graph (the ordering used before issue 12);
//! - `auto`: `node-amd` below [`METIS_ABOVE`] unknowns, `metis` from there on (the crossover
//!   measured on the lattice benchmarks, docs/benchmarks.md).
#![allow(non_snake_case)]

use crate::linalg::SymbolicCache;
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

/// Sizes (unknowns of the factored matrix) from which `auto` orders with METIS rather than
/// AMD on the node graph (docs/benchmarks.md, "Ordering").
pub const METIS_ABOVE: usize = 15_000;

/// Default size (unknowns) from which the numeric factorization runs on threads
/// (docs/benchmarks.md, "Threads"); below it threads measured slower or no faster.
pub const PARALLEL_ABOVE: usize = 30_000;

/// The environment variable read for the thread count when [`SolverOptions::threads`] is None.
pub const THREADS_ENV: &str = "FLEXJOINT_THREADS";

/// Errors of the solver settings.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SolverError {
    /// An ordering name other than `auto`, `metis`, `amd`, `node-amd`.
    #[error("unknown ordering '{name}' (known: auto, metis, amd, node-amd)")]
    UnknownOrdering {
        /// The name given.
        name: String,
    },
    /// A thread count of 0.
    #[error("threads = {value} is not a thread count (a positive integer)")]
    BadThreads {
        /// The value given.
        value: usize,
    },
    /// A `FLEXJOINT_THREADS` value that is not a positive integer.
    #[error("environment variable FLEXJOINT_THREADS = '{value}' is not a thread count (a positive integer)")]
    BadThreadsEnv {
        /// The variable's value.
        value: String,
    },
    /// METIS failed to order a graph.
    #[error("METIS_NodeND failed on a graph of {vertices} vertices (status {status})")]
    Metis {
        /// The graph's number of vertices.
        vertices: usize,
        /// The status METIS returned.
        status: i32,
    },
}

/// The fill-reducing ordering of a sparse factorization (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[non_exhaustive]
pub enum Ordering {
    /// `node-amd` below [`METIS_ABOVE`] unknowns, `metis` from there on.
    #[default]
    Auto,
    /// METIS nested dissection of the node graph.
    Metis,
    /// faer's AMD on the DOF graph (the ordering before issue 12).
    Amd,
    /// faer's AMD on the node graph.
    NodeAmd,
}

impl Ordering {
    /// Every ordering, in the order of their names.
    pub const ALL: [Ordering; 4] = [Ordering::Auto, Ordering::Metis, Ordering::Amd, Ordering::NodeAmd];

    /// The name used in options, the CLI and Python (`auto`, `metis`, `amd`, `node-amd`).
    pub fn name(self) -> &'static str {
        match self {
            Ordering::Auto => "auto",
            Ordering::Metis => "metis",
            Ordering::Amd => "amd",
            Ordering::NodeAmd => "node-amd",
        }
    }

    /// The concrete ordering for a matrix of `n` unknowns (`auto` resolved by size).
    pub fn resolve(self, n: usize) -> Ordering {
        match self {
            Ordering::Auto if n >= METIS_ABOVE => Ordering::Metis,
            Ordering::Auto => Ordering::NodeAmd,
            o => o,
        }
    }
}

impl fmt::Display for Ordering {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Ordering {
    type Err = SolverError;
    fn from_str(s: &str) -> Result<Self, SolverError> {
        Ordering::ALL
            .into_iter()
            .find(|o| o.name() == s)
            .ok_or_else(|| SolverError::UnknownOrdering { name: s.to_string() })
    }
}

/// Settings of every sparse factorization of a structure, and the [`SolverContext`] they run in
/// (shared by every clone of the options, so a structure's refits and rebuilt models reuse its
/// orderings; the library keeps no process-wide cache). Two options are equal when their
/// settings are.
#[derive(Debug, Clone)]
pub struct SolverOptions {
    /// The fill-reducing ordering (default [`Ordering::Auto`]).
    pub ordering: Ordering,
    /// Threads of the numeric factorization: None reads `FLEXJOINT_THREADS`, else uses every
    /// thread of rayon's pool; 1 is sequential. Solves stay sequential (threads measured
    /// slower there, docs/benchmarks.md).
    pub threads: Option<usize>,
    /// Matrices with fewer unknowns are factored sequentially whatever `threads` says.
    pub parallel_above: usize,
    /// The context the factorizations run in (a new, empty one per [`SolverOptions::default`];
    /// clones of the options share it).
    pub context: SolverContext,
}

/// A solver context the caller can hold: the symbolic analyses (ordering and symbolic
/// factorization of a sparsity pattern) kept for reuse by every factorization run with it, at
/// most a few, most recent first. Clones share it; a new one is empty. The library keeps none
/// of its own: a structure gets a fresh context when it is built, and every structure built
/// with its options ([`crate::Structure::with_solver`]: a refit's changed models, a rebuilt
/// model) shares that one.
#[derive(Debug, Clone, Default)]
pub struct SolverContext {
    cache: Arc<SymbolicCache>,
}

impl SolverContext {
    /// Forget every kept symbolic analysis: the next factorization of each pattern orders and
    /// analyses it again (benchmarks time cold factorizations with it).
    pub fn clear(&self) {
        self.cache.clear();
    }
}

impl PartialEq for SolverOptions {
    fn eq(&self, other: &Self) -> bool {
        (self.ordering, self.threads, self.parallel_above) == (other.ordering, other.threads, other.parallel_above)
    }
}

impl Eq for SolverOptions {}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            ordering: Ordering::Auto,
            threads: None,
            parallel_above: PARALLEL_ABOVE,
            context: SolverContext::default(),
        }
    }
}

impl SolverOptions {
    /// Forget every symbolic analysis of these options' context ([`SolverContext::clear`]).
    pub fn clear_symbolic_cache(&self) {
        self.context.clear();
    }

    /// The context's cache of symbolic analyses.
    pub(crate) fn symbolic_cache(&self) -> &SymbolicCache {
        &self.context.cache
    }

    /// Validated options from an ordering name and an optional thread count.
    ///
    /// # Errors
    ///
    /// [`SolverError::BadThreads`] when `threads` is `Some(0)`, [`SolverError::UnknownOrdering`]
    /// when `ordering` is not a known ordering name.
    pub fn new(ordering: &str, threads: Option<usize>) -> Result<Self, SolverError> {
        if threads == Some(0) {
            return Err(SolverError::BadThreads { value: 0 });
        }
        Ok(SolverOptions {
            ordering: ordering.parse()?,
            threads,
            ..Default::default()
        })
    }

    /// The thread count in force: `threads`, else `FLEXJOINT_THREADS`, else 0 (rayon's pool).
    ///
    /// # Errors
    ///
    /// [`SolverError::BadThreads`] when `threads` is `Some(0)`, and
    /// [`SolverError::BadThreadsEnv`] when `threads` is None and [`THREADS_ENV`] is set to
    /// anything but a positive integer (a value that is not Unicode shown lossily).
    pub fn thread_count(&self) -> Result<usize, SolverError> {
        match self.threads {
            Some(0) => Err(SolverError::BadThreads { value: 0 }),
            Some(t) => Ok(t),
            None => match std::env::var(THREADS_ENV) {
                Err(std::env::VarError::NotPresent) => Ok(0),
                Err(std::env::VarError::NotUnicode(raw)) => Err(SolverError::BadThreadsEnv {
                    value: raw.to_string_lossy().into_owned(),
                }),
                Ok(v) => match v.trim().parse::<usize>() {
                    Ok(t) if t > 0 => Ok(t),
                    _ => Err(SolverError::BadThreadsEnv { value: v }),
                },
            },
        }
    }

    /// faer's parallelism for the numeric factorization of an n x n matrix.
    pub(crate) fn factor_par(&self, n: usize) -> Result<faer::Par, SolverError> {
        let t = self.thread_count()?;
        Ok(if t == 1 || n < self.parallel_above {
            faer::Par::Seq
        } else {
            faer::Par::rayon(t)
        })
    }
}

impl crate::Structure {
    /// The same structure with other solver settings (every later factorization uses them).
    pub fn with_solver(mut self, solver: SolverOptions) -> Self {
        self.solver = solver;
        self
    }
}

/// The node graph of a symmetric pattern: `groups[i]` is the vertex of unknown i (the DOFs of
/// one node share one); returns the adjacency (CSR, both directions, no self loops) and the
/// unknowns of each vertex in ascending order.
pub(crate) struct NodeGraph {
    pub xadj: Vec<usize>,
    pub adjncy: Vec<usize>,
    pub members: Vec<Vec<usize>>,
}

impl NodeGraph {
    /// Build from the lower (or full) CSC pattern `col_ptr`/`row_idx` of an n x n matrix.
    pub fn new(n: usize, col_ptr: &[usize], row_idx: &[usize], groups: &[usize]) -> NodeGraph {
        let nv = groups.iter().map(|&g| g + 1).max().unwrap_or(0);
        let mut members = vec![vec![]; nv];
        for (i, &g) in groups.iter().enumerate().take(n) {
            members[g].push(i);
        }
        let mut edges: Vec<(usize, usize)> = Vec::new();
        for j in 0..n {
            let gj = groups[j];
            for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
                let gi = groups[i];
                if gi != gj {
                    edges.push((gi, gj));
                    edges.push((gj, gi));
                }
            }
        }
        edges.sort_unstable();
        edges.dedup();
        let mut xadj = vec![0usize; nv + 1];
        for &(a, _) in &edges {
            xadj[a + 1] += 1;
        }
        for v in 0..nv {
            xadj[v + 1] += xadj[v];
        }
        let adjncy = edges.into_iter().map(|(_, b)| b).collect();
        NodeGraph { xadj, adjncy, members }
    }

    /// Expand a vertex order (`order[k]` = the k-th vertex eliminated) to unknowns.
    pub fn expand(&self, order: &[usize]) -> Vec<usize> {
        order.iter().flat_map(|&v| self.members[v].iter().copied()).collect()
    }

    /// Nested dissection of the graph by METIS_NodeND, vertices weighted by their unknowns.
    pub fn metis_order(&self) -> Result<Vec<usize>, SolverError> {
        let nv = self.members.len();
        if nv <= 1 {
            return Ok((0..nv).collect());
        }
        // idx_t is 32-bit in the vendored build: a graph beyond i32 is an error, not a wrap.
        let too_big = |_| SolverError::Metis {
            vertices: nv,
            status: -2,
        };
        let mut xadj: Vec<metis_sys::idx_t> = self
            .xadj
            .iter()
            .map(|&x| metis_sys::idx_t::try_from(x))
            .collect::<Result<_, _>>()
            .map_err(too_big)?;
        let mut adjncy: Vec<metis_sys::idx_t> = self
            .adjncy
            .iter()
            .map(|&x| metis_sys::idx_t::try_from(x))
            .collect::<Result<_, _>>()
            .map_err(too_big)?;
        let mut vwgt: Vec<metis_sys::idx_t> = self
            .members
            .iter()
            .map(|m| metis_sys::idx_t::try_from(m.len()))
            .collect::<Result<_, _>>()
            .map_err(too_big)?;
        let mut nvtxs = metis_sys::idx_t::try_from(nv).map_err(too_big)?;
        let mut options = [0 as metis_sys::idx_t; metis_sys::METIS_NOPTIONS as usize];
        let mut perm = vec![0 as metis_sys::idx_t; nv];
        let mut iperm = vec![0 as metis_sys::idx_t; nv];
        // SAFETY: every pointer is to a live buffer of the length METIS reads: xadj nv + 1,
        // adjncy xadj[nv], vwgt / perm / iperm nv, options METIS_NOPTIONS; the graph is
        // symmetric without self loops (built above), as METIS_NodeND requires.
        let status = unsafe {
            metis_sys::METIS_SetDefaultOptions(options.as_mut_ptr());
            metis_sys::METIS_NodeND(
                &mut nvtxs,
                xadj.as_mut_ptr(),
                adjncy.as_mut_ptr(),
                vwgt.as_mut_ptr(),
                options.as_mut_ptr(),
                perm.as_mut_ptr(),
                iperm.as_mut_ptr(),
            )
        };
        if status != metis_sys::rstatus_et_METIS_OK {
            return Err(SolverError::Metis { vertices: nv, status });
        }
        // METIS' perm[k] is the vertex placed k-th (iperm its inverse): faer's forward order.
        Ok(perm.into_iter().map(|v| v as usize).collect())
    }

    /// Approximate minimum degree (faer's AMD) of the graph.
    pub fn amd_order(&self) -> Vec<usize> {
        let nv = self.members.len();
        amd_of_pattern(nv, &self.xadj, &self.adjncy)
    }
}

/// faer's AMD of a symmetric pattern given column-wise (CSC or CSR of a symmetric matrix).
pub(crate) fn amd_of_pattern(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Vec<usize> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::sparse::linalg::amd;
    use faer::sparse::SymbolicSparseColMatRef;
    if n == 0 {
        return vec![];
    }
    let A = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
    let mut perm = vec![0usize; n];
    let mut perm_inv = vec![0usize; n];
    let mut mem = MemBuffer::new(amd::order_maybe_unsorted_scratch::<usize>(n, row_idx.len()));
    amd::order_maybe_unsorted(
        &mut perm,
        &mut perm_inv,
        A,
        amd::Control::default(),
        MemStack::new(&mut mem),
    )
    .expect("AMD of a valid pattern");
    perm
}

/// Run faer's dense operations sequentially in this process (`faer::set_global_parallelism`
/// to `Par::Seq`): the dense systems after condensation are small, and rayon's pool costs
/// more than it saves there (the Python module does this when it loads). The library never
/// sets faer's process-wide parallelism itself; the sparse factorizations take their threads
/// from [`SolverOptions`] whatever this says.
pub fn dense_sequential() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| faer::set_global_parallelism(faer::Par::Seq));
}

/// Whether `p` is a permutation of 0..n.
pub fn is_permutation(p: &[usize], n: usize) -> bool {
    if p.len() != n {
        return false;
    }
    let mut seen = vec![false; n];
    for &i in p {
        if i >= n || seen[i] {
            return false;
        }
        seen[i] = true;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_is_named() {
        for o in Ordering::ALL {
            assert_eq!(o.name().parse::<Ordering>().unwrap(), o);
        }
        let e = "nd".parse::<Ordering>().unwrap_err();
        assert_eq!(e, SolverError::UnknownOrdering { name: "nd".into() });
        assert!(e.to_string().contains("node-amd"));
        assert_eq!(
            SolverOptions::new("amd", Some(0)),
            Err(SolverError::BadThreads { value: 0 })
        );
    }

    #[test]
    fn node_graph_orders_are_permutations() {
        // A 1-D chain of 5 nodes with 3 unknowns each, tridiagonal in blocks.
        let (nn, d) = (5usize, 3usize);
        let n = nn * d;
        let groups: Vec<usize> = (0..n).map(|i| i / d).collect();
        let mut col_ptr = vec![0];
        let mut row_idx = vec![];
        for j in 0..n {
            for i in j..n {
                if groups[i] <= groups[j] + 1 {
                    row_idx.push(i);
                }
            }
            col_ptr.push(row_idx.len());
        }
        let g = NodeGraph::new(n, &col_ptr, &row_idx, &groups);
        assert_eq!(g.members.len(), nn);
        assert_eq!(g.xadj[nn], 2 * (nn - 1));
        for order in [g.amd_order(), g.metis_order().unwrap()] {
            assert!(is_permutation(&order, nn));
            let p = g.expand(&order);
            assert!(is_permutation(&p, n));
            // a node's unknowns stay together
            for k in 0..nn {
                assert!(p[k * d..(k + 1) * d].iter().all(|&i| groups[i] == groups[p[k * d]]));
            }
        }
    }
}
