//! Comparison of two joint models by the maximum-difference-in-strain-energy (MDSE) load
//! (paper section VII). With flexibilities C = K⁻¹, the load maximizing
//! ΔE = (E_complex − E_simple) / FᵀF (Eq. 12a), E = ½ Fᵀ K⁻¹ F (Eqs. 12b-12c), is the
//! eigenvector of the largest eigenvalue λ of C_complex − C_simple, and ΔE = λ/2.
//!
//! Note on the paper's printed energies: its joint-level figures (0.3358e-5 and
//! 0.0808e-5 N·m from the Table 6 matrices) equal Fᵀ K⁻¹ F for the unit MDSE load, i.e.
//! twice Eq. (12b); we report both (docs/reproduction.md).
//!
//! Two diagonal stiffnesses, the simple model twice as stiff: C_complex − C_simple =
//! diag(1/2, 1/8), so the MDSE load is the first unit vector, λ = 1/2, and the energies are
//! ½ · 1 and ½ · ½:
//!
//! ```
//! use flexjoint::compare::mdse;
//! use flexjoint::faer::Mat;
//!
//! let K_complex = Mat::<f64>::from_fn(2, 2, |i, j| if i == j { [1.0, 4.0][i] } else { 0.0 });
//! let K_simple = &K_complex * 2.0;
//! let m = mdse(K_complex.as_ref(), K_simple.as_ref())?;
//! assert!((m.eigenvalue - 0.5).abs() < 1e-14 && m.dominant == 0);
//! assert!((m.load[0] - 1.0).abs() < 1e-14 && m.load[1].abs() < 1e-14);
//! assert!((m.energy_complex - 0.5).abs() < 1e-14 && (m.energy_simple - 0.25).abs() < 1e-14);
//! assert!((m.energy_complex - m.energy_simple - m.eigenvalue / 2.0).abs() < 1e-14); // ΔE = λ/2
//! # Ok::<(), flexjoint::Error>(())
//! ```
#![allow(non_snake_case)]

use crate::condense::condense;
use crate::error::{all_finite, finite_or_overflow, NumericalError};
use crate::frame::Structure;
use crate::linalg::{dense_llt, dense_llt_checked};
use crate::Error;
use faer::{Mat, MatRef, Side};
use serde::Serialize;

/// Errors of the comparison.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CompareError {
    /// A matrix that is not square or not the size of the other.
    #[error("{which} matrix is {rows}x{cols}; both must be square and of the same size ({n}x{n})")]
    Shape {
        /// Which matrix (e.g. `complex stiffness`, `simple stiffness`).
        which: &'static str,
        /// Its number of rows.
        rows: usize,
        /// Its number of columns.
        cols: usize,
        /// The size expected.
        n: usize,
    },
    /// A matrix with an infinite or NaN entry.
    #[error("{which} matrix has a non-finite entry at ({row}, {col})")]
    NonFinite {
        /// Which matrix.
        which: &'static str,
        /// The entry's row (0-based).
        row: usize,
        /// The entry's column (0-based).
        col: usize,
    },
    /// A matrix whose relative asymmetry exceeds 1e-10.
    #[error("{which} matrix is not symmetric (relative asymmetry {asymmetry:.2e})")]
    NotSymmetric {
        /// Which matrix.
        which: &'static str,
        /// Its relative asymmetry (`linalg::asymmetry`).
        asymmetry: f64,
    },
    /// A stiffness matrix whose Cholesky factorization fails.
    #[error("{which} stiffness matrix is not positive definite (pivot {pivot})")]
    NotPositiveDefinite {
        /// Which matrix.
        which: &'static str,
        /// Index of the pivot that failed.
        pivot: usize,
    },
    /// An assembly-level comparison without loaded DOFs.
    #[error("no loaded DOFs given for the assembly-level comparison")]
    NoLoadedDofs,
    /// Two 0x0 matrices.
    #[error("empty matrices (0x0): nothing to compare")]
    Empty,
}

/// The MDSE load and the energies under it.
#[derive(Debug, Clone, Serialize)]
pub struct Mdse {
    /// Unit-norm load vector (sign fixed so that its largest component is positive).
    pub load: Vec<f64>,
    /// Largest eigenvalue of C_complex − C_simple (= 2 ΔE).
    pub eigenvalue: f64,
    /// ½ Fᵀ C F for the complex model (Eqs. 12b-12c).
    pub energy_complex: f64,
    /// ½ Fᵀ C F for the simple model (as `energy_complex`).
    pub energy_simple: f64,
    /// Index of the load's dominant component.
    pub dominant: usize,
}

/// Shape, finiteness and symmetry of one of the two matrices (stiffness or flexibility).
fn check_symmetric(which: &'static str, K: MatRef<'_, f64>, n: usize) -> Result<(), CompareError> {
    if K.nrows() != n || K.ncols() != n {
        return Err(CompareError::Shape {
            which,
            rows: K.nrows(),
            cols: K.ncols(),
            n,
        });
    }
    for j in 0..n {
        for i in 0..n {
            if !K[(i, j)].is_finite() {
                return Err(CompareError::NonFinite { which, row: i, col: j });
            }
        }
    }
    let a = crate::linalg::asymmetry(K);
    if a > 1e-10 {
        return Err(CompareError::NotSymmetric { which, asymmetry: a });
    }
    Ok(())
}

/// Flexibility C = K⁻¹ from the Cholesky factor K = L Lᵀ, with the factor's inverse L⁻¹.
///
/// Eq. (12) needs the flexibility itself: the MDSE load is the top eigenvector of the
/// difference C_complex − C_simple, which no solve with a single load gives. It is formed as
/// C = L⁻ᵀ L⁻¹ = (L⁻¹)ᵀ (L⁻¹) from one triangular inverse (not by solving K against the
/// identity), so it is symmetric and positive semidefinite by construction, as a Gram
/// matrix, with no symmetrization. L⁻¹ is returned too: the energies ½ FᵀK⁻¹F = ½ ‖L⁻¹F‖²
/// are taken from it, not from C.
fn flexibility(which: &'static str, K: MatRef<'_, f64>) -> Result<(Mat<f64>, Mat<f64>), CompareError> {
    let n = K.nrows();
    let llt = dense_llt(K).map_err(|e| CompareError::NotPositiveDefinite { which, pivot: e.index })?;
    let mut Linv = Mat::<f64>::zeros(n, n);
    faer::linalg::triangular_inverse::invert_lower_triangular(Linv.as_mut(), llt.L(), faer::Par::Seq);
    let C = Linv.transpose() * &Linv;
    Ok((C, Linv))
}

/// ½ ‖L⁻¹ f‖² = ½ fᵀ K⁻¹ f for K = L Lᵀ.
fn energy_from_factor_inverse(Linv: &Mat<f64>, load: &[f64]) -> f64 {
    let f = Mat::<f64>::from_fn(load.len(), 1, |i, _| load[i]);
    0.5 * (Linv * &f).squared_norm_l2()
}

/// MDSE on two stiffness matrices of the same DOFs.
///
/// # Errors
///
/// - [`CompareError::Empty`] for 0x0 matrices.
/// - [`CompareError::Shape`], [`CompareError::NonFinite`] or [`CompareError::NotSymmetric`]
///   when a matrix is not square of the same size, not finite or not symmetric.
/// - [`CompareError::NotPositiveDefinite`] when a stiffness matrix has no Cholesky factor.
/// - [`NumericalError::Overflow`] when a flexibility entry, C_complex − C_simple, the MDSE
///   load or an energy is not finite, and [`NumericalError::NoConvergence`] when the
///   eigen-decomposition does not converge.
pub fn mdse(K_complex: MatRef<'_, f64>, K_simple: MatRef<'_, f64>) -> Result<Mdse, Error> {
    let n = K_complex.nrows();
    if n == 0 {
        return Err(CompareError::Empty.into());
    }
    check_symmetric("complex stiffness", K_complex, n)?;
    check_symmetric("simple stiffness", K_simple, n)?;
    let (Cc, Lc) = flexibility("complex stiffness", K_complex)?;
    let (Cs, Ls) = flexibility("simple stiffness", K_simple)?;
    for (which, C) in [("complex", &Cc), ("simple", &Cs)] {
        for j in 0..n {
            for i in 0..n {
                finite_or_overflow(|| format!("{which} flexibility K^-1 entry ({i}, {j})"), C[(i, j)])?;
            }
        }
    }
    let (load, eigenvalue, dominant) = mdse_load(&Cc, &Cs)?;
    Ok(Mdse {
        energy_complex: finite_or_overflow(
            || "energy of the complex model under the MDSE load".into(),
            energy_from_factor_inverse(&Lc, &load),
        )?,
        energy_simple: finite_or_overflow(
            || "energy of the simple model under the MDSE load".into(),
            energy_from_factor_inverse(&Ls, &load),
        )?,
        load,
        eigenvalue,
        dominant,
    })
}

/// MDSE on two flexibility matrices (symmetric, finite, same size; positive definite in
/// any meaningful use).
///
/// # Errors
///
/// - [`CompareError::Empty`] for 0x0 matrices.
/// - [`CompareError::Shape`], [`CompareError::NonFinite`] or [`CompareError::NotSymmetric`]
///   when a matrix is not square of the same size, not finite or not symmetric.
/// - [`NumericalError::Overflow`] when C_complex − C_simple, the MDSE load or an energy is
///   not finite, and [`NumericalError::NoConvergence`] when the eigen-decomposition does not
///   converge.
pub fn mdse_flexibility(Cc: &Mat<f64>, Cs: &Mat<f64>) -> Result<Mdse, Error> {
    let n = Cc.nrows();
    if n == 0 {
        return Err(CompareError::Empty.into());
    }
    check_symmetric("complex flexibility", Cc.as_ref(), n)?;
    check_symmetric("simple flexibility", Cs.as_ref(), n)?;
    let (load, eigenvalue, dominant) = mdse_load(Cc, Cs)?;
    Ok(Mdse {
        energy_complex: finite_or_overflow(
            || "energy of the complex model under the MDSE load".into(),
            energy(Cc, &load),
        )?,
        energy_simple: finite_or_overflow(
            || "energy of the simple model under the MDSE load".into(),
            energy(Cs, &load),
        )?,
        load,
        eigenvalue,
        dominant,
    })
}

/// The MDSE load (unit norm, largest component positive), the largest eigenvalue of
/// C_complex − C_simple and the load's dominant component.
fn mdse_load(Cc: &Mat<f64>, Cs: &Mat<f64>) -> Result<(Vec<f64>, f64, usize), Error> {
    let n = Cc.nrows();
    let D = Cc - Cs;
    for j in 0..n {
        for i in 0..n {
            finite_or_overflow(|| format!("C_complex - C_simple entry ({i}, {j})"), D[(i, j)])?;
        }
    }
    let eig = D
        .self_adjoint_eigen(Side::Lower)
        .map_err(|_| NumericalError::NoConvergence {
            what: "MDSE load".into(),
            operation: "symmetric eigen-decomposition of C_complex - C_simple",
        })?;
    let lam = finite_or_overflow(|| "largest eigenvalue of C_complex - C_simple".into(), eig.S()[n - 1])?;
    let v = eig.U().col(n - 1);
    let dominant = (0..n).max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs())).unwrap_or(0);
    let sign = if v[dominant] < 0.0 { -1.0 } else { 1.0 };
    let load: Vec<f64> = (0..n).map(|i| sign * v[i]).collect();
    all_finite("MDSE load", &load)?;
    Ok((load, lam, dominant))
}

/// Energy ½ Fᵀ C F of a load under a flexibility.
pub fn energy(C: &Mat<f64>, load: &[f64]) -> f64 {
    let f = Mat::<f64>::from_fn(load.len(), 1, |i, _| load[i]);
    0.5 * (f.transpose() * C * &f)[(0, 0)]
}

/// Flexibility of a structure at `loaded` global DOFs with the given joint parameters
/// (`None`: infinitely flexible joints, K_J = 0), through the condensed system.
///
/// # Errors
///
/// - [`CompareError::NoLoadedDofs`] when `loaded` is empty.
/// - The errors of [`condense`]: a `loaded` DOF out of range
///   ([`FrameError::DofOutOfRange`](crate::frame::FrameError::DofOutOfRange)) or supported
///   ([`FrameError::FixedDof`](crate::frame::FrameError::FixedDof)), or a mechanism in the
///   condensed DOFs.
/// - The errors of [`Structure::check_parameters`](crate::Structure::check_parameters) for
///   invalid `params`.
/// - [`FrameError::Mechanism`](crate::frame::FrameError::Mechanism) when the condensed
///   stiffness (K_R alone with `None`) has no Cholesky factor.
///
/// # Panics
///
/// If a `loaded` DOF is not among the retained DOFs of the condensation; [`condense`]
/// retains every `extra` DOF it accepts, so this does not happen.
pub fn assembly_flexibility(s: &Structure, loaded: &[usize], params: Option<&[Vec<f64>]>) -> Result<Mat<f64>, Error> {
    if loaded.is_empty() {
        return Err(CompareError::NoLoadedDofs.into());
    }
    let c = condense(s, loaded)?;
    let K = match params {
        Some(p) => {
            s.check_parameters(p)?;
            c.K_overall(s, p)
        }
        None => c.K_R.clone(),
    };
    let llt = dense_llt_checked(K.as_ref()).map_err(|e| Error::from(s.mechanism(c.retained[e.index])))?;
    let pos: Vec<usize> = loaded
        .iter()
        .map(|g| c.retained.iter().position(|r| r == g).expect("retained"))
        .collect();
    // The flexibility at the loaded DOFs is the object of Eq. (12) (the MDSE load is an
    // eigenvector of its difference), so it is formed, from the factor K = L Lᵀ:
    // C = Eᵀ K⁻¹ E = YᵀY with Y = L⁻¹ E (E the unit columns of the loaded DOFs), one forward
    // triangular solve instead of a full solve, and symmetric by construction.
    let mut Y = Mat::<f64>::zeros(c.n_retained(), loaded.len());
    for (j, &p) in pos.iter().enumerate() {
        Y[(p, j)] = 1.0;
    }
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(llt.L(), Y.as_mut(), faer::Par::Seq);
    Ok(Y.transpose() * &Y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonal_case_is_closed_form() {
        // K_c = diag(1, 2, 4), K_s = diag(2, 2, 8): C_c − C_s = diag(0.5, 0, 0.125).
        let Kc = Mat::<f64>::from_fn(3, 3, |i, j| if i == j { [1.0, 2.0, 4.0][i] } else { 0.0 });
        let Ks = Mat::<f64>::from_fn(3, 3, |i, j| if i == j { [2.0, 2.0, 8.0][i] } else { 0.0 });
        let m = mdse(Kc.as_ref(), Ks.as_ref()).unwrap();
        assert!((m.eigenvalue - 0.5).abs() < 1e-14);
        assert_eq!(m.dominant, 0);
        assert!((m.energy_complex - 0.5).abs() < 1e-14 && (m.energy_simple - 0.25).abs() < 1e-14);
    }

    #[test]
    fn extreme_matrices_are_named_errors_not_panics() {
        let diag = |d: f64| Mat::<f64>::from_fn(3, 3, |i, j| if i == j { d } else { 0.0 });
        // K = 1e308 I and 1e-308 I: flexibilities 1e-308 I and 1e308 I are representable, and
        // so is everything the comparison computes from them (closed form: λ = ±(1e308 − 1e-308)).
        let m = mdse(diag(1e308).as_ref(), diag(1e-308).as_ref()).unwrap();
        assert!((m.eigenvalue / -1e308 - 1.0).abs() < 1e-14, "{m:?}");
        assert!((m.energy_simple / 0.5e308 - 1.0).abs() < 1e-14, "{m:?}");
        let m = mdse(diag(1e-308).as_ref(), diag(1e308).as_ref()).unwrap();
        assert!((m.eigenvalue / 1e308 - 1.0).abs() < 1e-14, "{m:?}");
        assert!((m.energy_complex / 0.5e308 - 1.0).abs() < 1e-14, "{m:?}");
        // K = 1e-320 I (subnormal, positive definite): its flexibility 1e320 overflows.
        for (a, b) in [(diag(1e-320), diag(1.0)), (diag(1.0), diag(1e-320))] {
            let e = mdse(a.as_ref(), b.as_ref()).unwrap_err();
            assert!(matches!(e, Error::Numerical(_)), "{e}");
            assert!(e.to_string().contains("flexibility K^-1"), "{e}");
        }
    }

    #[test]
    fn flexibility_matrices_are_checked_for_symmetry() {
        let c = Mat::<f64>::from_fn(2, 2, |i, j| if i == j { 1.0 } else { 0.0 });
        let a = Mat::<f64>::from_fn(2, 2, |i, j| {
            if i == j {
                1.0
            } else if i < j {
                0.5
            } else {
                0.0
            }
        });
        let e = mdse_flexibility(&a, &c).unwrap_err();
        assert!(matches!(e, Error::Compare(CompareError::NotSymmetric { .. })), "{e}");
        assert!(e.to_string().contains("complex flexibility"), "{e}");
    }
}
