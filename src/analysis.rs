//! Static analysis of the full structure with its joints: displacements for every load
//! case (Eq. 1, K(k_J) U = F), reactions and strain energies (½ uᵀ K u per element and
//! per joint, the form of Eqs. 12b-12c).
#![allow(non_snake_case)]

use crate::frame::Structure;
use crate::linalg::{FactorError, SparseLlt};
use crate::Error;
use faer::Mat;

/// Result of a full static solve.
#[derive(Debug, Clone)]
pub struct Solution {
    /// Displacements, n_dofs x n_cases (fixed DOFs are zero).
    pub U: Mat<f64>,
    /// Support reactions (fixed DOFs and springs to ground), n_dofs x n_cases.
    pub reactions: Mat<f64>,
    /// ½ u_eᵀ K_e u_e, one row per model element in the model's order x n_cases (a full
    /// joint's branch elements, its rigid region, store none: 0).
    pub element_energy: Mat<f64>,
    /// ½ θᵀ K_J θ, n_joints x n_cases.
    pub joint_energy: Mat<f64>,
    /// ½ k u² summed over springs to ground, per case.
    pub ground_energy: Vec<f64>,
    /// Total strain energy ½ Uᵀ K U = ½ Fᵀ U per case.
    pub total_energy: Vec<f64>,
}

/// Factor K restricted to the free DOFs of `dofs` (global numbers, `index` maps global to
/// local or None), reporting a mechanism by node and DOF. Ordered and threaded as
/// `s.solver` says, the node-graph orderings grouping the DOFs of each node.
pub(crate) fn factor_restricted(
    s: &Structure,
    n: usize,
    triplets: &[(usize, usize, f64)],
    index: &[Option<usize>],
    local_to_global: &[usize],
) -> Result<SparseLlt, Error> {
    let mut local = Vec::with_capacity(triplets.len());
    let mut diag = vec![0.0f64; n];
    for &(i, j, v) in triplets {
        if let (Some(a), Some(b)) = (index[i], index[j]) {
            local.push((a, b, v));
            if a == b {
                diag[a] += v;
            }
        }
    }
    // A DOF with no stiffness at all is the common mechanism; name it before factoring.
    if let Some(a) = diag.iter().position(|&d| d <= 0.0) {
        return Err(s.mechanism(local_to_global[a]).into());
    }
    // Symmetric diagonal scaling makes the pivot test below relative.
    let scale: Vec<f64> = diag.iter().map(|d| 1.0 / d.sqrt()).collect();
    for t in &mut local {
        t.2 *= scale[t.0] * scale[t.1];
    }
    let groups = node_groups(s, local_to_global);
    let llt = SparseLlt::factor_with(n, &local, &s.solver, Some(&groups)).map_err(|e| match e {
        FactorError::NotPositiveDefinite(e) => Error::from(s.mechanism(local_to_global[e.index])),
        FactorError::Solver(e) => Error::from(e),
    })?;
    Ok(SparseLlt::with_scaling(llt, scale))
}

/// The node of each local unknown, numbered densely (a joint node's branches share it).
fn node_groups(s: &Structure, local_to_global: &[usize]) -> Vec<usize> {
    let mut ids = std::collections::HashMap::new();
    local_to_global
        .iter()
        .map(|&g| {
            let k = ids.len();
            *ids.entry(s.labels[g].node).or_insert(k)
        })
        .collect()
}

/// Solve K(k_J) U = F for every load case on the full structure.
///
/// # Errors
///
/// - The errors of [`Structure::check_parameters`](crate::Structure::check_parameters) when
///   `params` is not one valid parameter vector per joint.
/// - [`FrameError::Mechanism`](crate::frame::FrameError::Mechanism) when K(k_J) is singular
///   on the free DOFs (a free DOF without stiffness, a failed pivot, or a residual showing
///   the solve is not accurate).
/// - [`Error::Solver`] when the sparse factorization fails otherwise.
/// - [`NumericalError::Overflow`](crate::NumericalError::Overflow) when a displacement,
///   reaction or energy is not finite.
pub fn solve(s: &Structure, params: &[Vec<f64>]) -> Result<Solution, Error> {
    let (t, llt) = factored(s, params)?;
    solve_factored(s, params, &t, &llt)
}

/// [`solve`] and [`sensitivities`] at the same `params` from one factorization of K(k_J)
/// (Eq. 1 and Eq. 11's ∂U/∂p = −K⁻¹ (∂K/∂p) U): the solution and one n_dofs x n_cases matrix
/// per entry of `dK`.
///
/// # Errors
///
/// Those of [`solve`] and of [`sensitivities`].
pub fn solve_with_sensitivities(
    s: &Structure,
    params: &[Vec<f64>],
    dK: &[Vec<(usize, usize, f64)>],
) -> Result<(Solution, Vec<Mat<f64>>), Error> {
    let (t, llt) = factored(s, params)?;
    let sol = solve_factored(s, params, &t, &llt)?;
    let dU = sensitivities_factored(s, &llt, &sol.U, dK)?;
    Ok((sol, dU))
}

/// Global (row, column, value) triplets of a stiffness matrix.
type Triplets = Vec<(usize, usize, f64)>;

/// K(k_J)'s global triplets and its factorization on the free DOFs, `params` checked first
/// (a short `params` would otherwise be cut short silently by joint_triplets' zip).
fn factored(s: &Structure, params: &[Vec<f64>]) -> Result<(Triplets, SparseLlt), Error> {
    s.check_parameters(params)?;
    let mut t = s.structure_triplets();
    t.extend(s.joint_triplets(params));
    let llt = factor_restricted(s, s.n_free(), &t, &s.free_index, &s.free)?;
    Ok((t, llt))
}

/// Eq. 1 solved with K's factorization `llt` (of the triplets `t`), checked and post-processed.
fn solve_factored(
    s: &Structure,
    params: &[Vec<f64>],
    t: &[(usize, usize, f64)],
    llt: &SparseLlt,
) -> Result<Solution, Error> {
    let n = s.n_free();
    let nc = s.n_cases();
    let mut rhs = Mat::<f64>::zeros(n, nc);
    for (a, &g) in s.free.iter().enumerate() {
        for c in 0..nc {
            rhs[(a, c)] = s.F[(g, c)];
        }
    }
    let x = llt.solve(rhs.as_ref());
    let mut U = Mat::<f64>::zeros(s.n_dofs(), nc);
    for (a, &g) in s.free.iter().enumerate() {
        for c in 0..nc {
            U[(g, c)] = x[(a, c)];
        }
    }
    check_finite_field(s, "displacement", &U)?;
    check_not_near_singular(s, t, &U)?;
    let sol = postprocess(s, params, U);
    check_finite_field(s, "reaction", &sol.reactions)?;
    for (what, m) in [
        ("element energy", &sol.element_energy),
        ("joint energy", &sol.joint_energy),
    ] {
        for c in 0..m.ncols() {
            for i in 0..m.nrows() {
                crate::error::finite_or_overflow(
                    || format!("{what} [{i}] in load case '{}'", s.case_names[c]),
                    m[(i, c)],
                )?;
            }
        }
    }
    crate::error::all_finite("ground-spring energy per load case", &sol.ground_energy)?;
    crate::error::all_finite("total strain energy per load case", &sol.total_energy)?;
    Ok(sol)
}

/// Displacement sensitivities ∂U/∂p = −K⁻¹ (∂K/∂p) U for parameters that enter K outside
/// K_J (Eq. 11's ∂U/∂k for, e.g., a rigid-zone length): one factorization of K(k_J), one
/// solve per parameter and load case. `dK[p]` holds global triplets; `U` is [`solve`]'s.
/// Returns one n_dofs x n_cases matrix per parameter (fixed DOFs zero).
///
/// # Errors
///
/// - [`FrameError::Mechanism`](crate::frame::FrameError::Mechanism) when K(k_J) is singular
///   on the free DOFs, and [`Error::Solver`] when the sparse factorization fails otherwise.
/// - [`NumericalError::Overflow`](crate::NumericalError::Overflow) when a sensitivity is not
///   finite.
/// - The errors of [`Structure::check_parameters`] for `params`, as in [`solve`].
pub fn sensitivities(
    s: &Structure,
    params: &[Vec<f64>],
    U: &Mat<f64>,
    dK: &[Vec<(usize, usize, f64)>],
) -> Result<Vec<Mat<f64>>, Error> {
    let (_, llt) = factored(s, params)?;
    sensitivities_factored(s, &llt, U, dK)
}

/// Eq. 11's −K⁻¹ (∂K/∂p) U with K's factorization `llt`.
fn sensitivities_factored(
    s: &Structure,
    llt: &SparseLlt,
    U: &Mat<f64>,
    dK: &[Vec<(usize, usize, f64)>],
) -> Result<Vec<Mat<f64>>, Error> {
    let n = s.n_free();
    let nc = U.ncols();
    let mut out = Vec::with_capacity(dK.len());
    for d in dK {
        let mut rhs = Mat::<f64>::zeros(n, nc);
        for &(i, j, v) in d {
            if let Some(a) = s.free_index[i] {
                for c in 0..nc {
                    rhs[(a, c)] -= v * U[(j, c)];
                }
            }
        }
        let x = llt.solve(rhs.as_ref());
        let mut dU = Mat::<f64>::zeros(s.n_dofs(), nc);
        for (a, &g) in s.free.iter().enumerate() {
            for c in 0..nc {
                dU[(g, c)] = x[(a, c)];
            }
        }
        check_finite_field(s, "displacement sensitivity", &dU)?;
        out.push(dU);
    }
    Ok(out)
}

/// Every entry of an n_dofs x n_cases field finite, else an overflow naming DOF and case.
fn check_finite_field(s: &Structure, what: &str, U: &Mat<f64>) -> Result<(), Error> {
    for c in 0..U.ncols() {
        for g in 0..U.nrows() {
            crate::error::finite_or_overflow(
                || format!("{what} at {} in load case '{}'", s.labels[g], s.case_names[c]),
                U[(g, c)],
            )?;
        }
    }
    Ok(())
}

/// A nearly singular K passes the pivot test but gives a residual far above round-off;
/// report it as a mechanism at the DOF with the largest scaled displacement.
fn check_not_near_singular(s: &Structure, t: &[(usize, usize, f64)], U: &Mat<f64>) -> Result<(), Error> {
    let n = s.n_dofs();
    for c in 0..U.ncols() {
        let mut r = vec![0.0f64; n];
        let mut mag = vec![0.0f64; n];
        for &(i, j, v) in t {
            r[i] += v * U[(j, c)];
            mag[i] += (v * U[(j, c)]).abs();
        }
        let fnorm: f64 = (0..n).map(|g| s.F[(g, c)].abs()).fold(0.0, f64::max);
        let worst = s
            .free
            .iter()
            .map(|&g| ((r[g] - s.F[(g, c)]).abs(), mag[g]))
            .fold(0.0f64, |acc, (res, m)| {
                acc.max(res / (m + fnorm).max(f64::MIN_POSITIVE))
            });
        if worst.is_nan() || worst >= 1e-6 {
            let g = s
                .free
                .iter()
                .copied()
                .max_by(|&a, &b| {
                    U[(a, c)]
                        .abs()
                        .partial_cmp(&U[(b, c)].abs())
                        .unwrap_or(std::cmp::Ordering::Equal)
                })
                .unwrap_or(0);
            return Err(s.mechanism(g).into());
        }
    }
    Ok(())
}

/// Reactions and energies from displacements.
pub fn postprocess(s: &Structure, params: &[Vec<f64>], U: Mat<f64>) -> Solution {
    let n = s.n_dofs();
    let nc = U.ncols();
    let mut internal = Mat::<f64>::zeros(n, nc);
    // One row per model element, in the model's order: a full joint's branch elements are its
    // rigid region, are not assembled, and store no energy (their rows stay 0).
    let row: std::collections::HashMap<u64, usize> =
        s.model.elements.iter().enumerate().map(|(i, e)| (e.id, i)).collect();
    let mut element_energy = Mat::<f64>::zeros(s.model.elements.len(), nc);
    for e in &s.elements {
        let ei = row[&e.id];
        for c in 0..nc {
            let mut en = 0.0;
            for i in 0..12 {
                let f: f64 = (0..12).map(|j| e.K[i][j] * U[(e.dofs[j], c)]).sum();
                internal[(e.dofs[i], c)] += f;
                en += 0.5 * f * U[(e.dofs[i], c)];
            }
            element_energy[(ei, c)] = en;
        }
    }
    let mut joint_energy = Mat::<f64>::zeros(s.joints.len(), nc);
    for (ji, (j, k)) in s.joints.iter().zip(params).enumerate() {
        let KJ = j.model.stiffness(k);
        for c in 0..nc {
            let mut en = 0.0;
            for a in 0..j.dofs.len() {
                let f: f64 = (0..j.dofs.len()).map(|b| KJ[(a, b)] * U[(j.dofs[b], c)]).sum();
                internal[(j.dofs[a], c)] += f;
                en += 0.5 * f * U[(j.dofs[a], c)];
            }
            joint_energy[(ji, c)] = en;
        }
    }
    let mut reactions = Mat::<f64>::zeros(n, nc);
    let mut ground_energy = vec![0.0; nc];
    for c in 0..nc {
        for g in 0..n {
            if s.fixed[g] {
                reactions[(g, c)] = internal[(g, c)] - s.F[(g, c)];
            }
        }
        for &(g, k) in &s.ground {
            reactions[(g, c)] -= k * U[(g, c)];
            ground_energy[c] += 0.5 * k * U[(g, c)] * U[(g, c)];
        }
    }
    let total_energy = (0..nc)
        .map(|c| (0..n).map(|g| 0.5 * s.F[(g, c)] * U[(g, c)]).sum())
        .collect();
    Solution {
        U,
        reactions,
        element_energy,
        joint_energy,
        ground_energy,
        total_energy,
    }
}

/// Readings of `U` (n_dofs x n_cases) at `labels` (every DOF when None), case-major.
///
/// # Errors
///
/// The [`FrameError`](crate::frame::FrameError) of
/// [`Structure::readout`](crate::Structure::readout) for a label it cannot read (an unknown
/// node, a branch missing or not allowed, a full joint's centre, a branch end whose far node
/// is supported).
pub fn responses(
    s: &Structure,
    U: &Mat<f64>,
    labels: Option<&[crate::DofLabel]>,
) -> Result<Vec<crate::io::Reading>, Error> {
    let all: Vec<crate::DofLabel>;
    let labels = match labels {
        Some(l) => l,
        None => {
            all = s.labels.clone();
            &all
        }
    };
    let dofs: Vec<crate::frame::Readout> = labels
        .iter()
        .map(|l| s.readout("responses", l))
        .collect::<Result<_, _>>()?;
    let mut out = vec![];
    for (c, name) in s.case_names.iter().enumerate() {
        for (l, g) in labels.iter().zip(&dofs) {
            out.push(crate::io::Reading {
                case: name.clone(),
                label: *l,
                value: g.eval(|d| U[(d, c)]),
                sigma: None,
            });
        }
    }
    Ok(out)
}
