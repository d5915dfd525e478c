//! Static condensation (paper section III) of the structure *without* its joints onto a
//! retained DOF set R (measured DOFs plus every joint rotation), once:
//!
//! K_R = K_RR − K_RC K_CC⁻¹ K_CR,   F_R = F_R − K_RC K_CC⁻¹ F_C
//!
//! with one sparse factorization of K_CC (ordered and threaded as `Structure::solver` says,
//! [`crate::solver`]) and all retained columns solved at once. Any
//! joint parameter vector is then solved on the small system (K_R + K_J) U_R = F_R (Eq. 4).
//!
//! Condensed onto one DOF, a cantilever's tip deflection, K_R is the tip's stiffness 3 E I / L³
//! (every other DOF free to follow, unloaded), and U_R is the full solve's there:
//!
//! ```
//! use flexjoint::{analysis, condense::condense, io, Dof, DofLabel, Structure};
//!
//! let json = r#"{"format": "flexjoint.model/1",
//!   "nodes": [{"id": 1, "xyz": [0, 0, 0]}, {"id": 2, "xyz": [0.4, 0, 0]}, {"id": 3, "xyz": [1, 0, 0]}],
//!   "sections": [{"id": "s", "E": 2e11, "G": 8e10, "A": 1e-3, "Iy": 2e-7, "Iz": 3e-7, "J": 4e-7}],
//!   "elements": [{"id": 1, "nodes": [1, 2], "section": "s"}, {"id": 2, "nodes": [2, 3], "section": "s"}],
//!   "supports": [{"node": 1, "fixed": ["ux", "uy", "uz", "rx", "ry", "rz"]}],
//!   "load_cases": [{"name": "tip", "loads": [{"node": 3, "dof": "uz", "value": -1000}]}]}"#;
//! let s = Structure::build(&io::model_from_json(json, "cantilever")?)?;
//! let tip = s.dof_of("tip", &DofLabel { node: 3, branch: None, dof: Dof::Uz })?;
//! let c = condense(&s, &[tip])?;
//! let EI = 2e11 * 2e-7;
//! assert_eq!(c.retained, vec![tip]);
//! assert!((c.K_R[(0, 0)] - 3.0 * EI).abs() < 1e-9 * EI); // L = 1 m
//! let U_R = c.solve(&s, &s.nominal_parameters())?;
//! let U = analysis::solve(&s, &s.nominal_parameters())?.U;
//! assert!((U_R[(0, 0)] - U[(tip, 0)]).abs() < 1e-12 * U[(tip, 0)].abs());
//! # Ok::<(), flexjoint::Error>(())
//! ```
#![allow(non_snake_case)]

use crate::frame::{FrameError, Structure};
use crate::linalg::{dense_llt_checked, FactorStats};
use crate::Error;
use faer::linalg::solvers::Solve;
use faer::Mat;

/// One joint's rotations in retained numbering (None where the rotation is fixed).
#[derive(Debug, Clone)]
pub struct CondensedJoint {
    /// Per joint DOF (the order of `JointData::dofs`), its index among the retained DOFs;
    /// None where the rotation is fixed.
    pub dofs: Vec<Option<usize>>,
}

/// The condensed system. Immutable; cheap to solve for any joint parameters.
#[derive(Debug, Clone)]
pub struct Condensed {
    /// Retained global DOFs, in retained order.
    pub retained: Vec<usize>,
    /// Reduced stiffness of the structure without joints, r x r.
    pub K_R: Mat<f64>,
    /// Reduced loads, r x n_cases.
    pub F_R: Mat<f64>,
    /// One per joint of the structure, in joint order.
    pub joints: Vec<CondensedJoint>,
    /// Condensed (eliminated) free global DOFs.
    pub condensed: Vec<usize>,
    /// K_CC⁻¹ K_CR (n_c x r), to recover U_C = Y − X U_R.
    pub recover_X: Mat<f64>,
    /// K_CC⁻¹ F_C (n_c x n_cases), to recover U_C = Y − X U_R.
    pub recover_Y: Mat<f64>,
    /// How K_CC was factored (ordering, fill nnz(L), times); None when nothing was condensed.
    pub factor: Option<FactorStats>,
}

/// Condense onto `extra` (global DOFs, e.g. the measured ones) plus every free joint
/// rotation. Fixed DOFs in `extra` are an error: they have no unknown to retain.
///
/// The static condensation of the paper's section III (the reduced stiffness matrix that replaces
/// Eq. 2's): with the free DOFs split into retained R and condensed C,
/// K_R = K_RR − K_RC K_CC⁻¹ K_CR and F_R = F_R − K_RC K_CC⁻¹ F_C.
///
/// # Errors
///
/// - [`FrameError::DofOutOfRange`] or [`FrameError::FixedDof`] for an `extra` DOF out of
///   range or supported.
/// - [`FrameError::Mechanism`] when K_CC is singular, and [`Error::Solver`] when its sparse
///   factorization fails otherwise.
pub fn condense(s: &Structure, extra: &[usize]) -> Result<Condensed, Error> {
    let retained = retained_dofs(s, extra)?;
    let p = Partition::new(s, &retained);
    let (r, nc_dof, ncase) = (retained.len(), p.condensed.len(), s.n_cases());
    let t = s.structure_triplets();
    let (mut K_R, K_CR, cr_entries) = p.blocks(&t, r);
    let mut F_R = Mat::<f64>::zeros(r, ncase);
    for (a, &g) in retained.iter().enumerate() {
        for c in 0..ncase {
            F_R[(a, c)] = s.F[(g, c)];
        }
    }
    let mut factor = None;
    let (recover_X, recover_Y) = if nc_dof > 0 {
        let llt = crate::analysis::factor_restricted(s, nc_dof, &t, &p.c_index, &p.condensed)?;
        factor = Some(llt.stats.clone());
        let mut rhs = Mat::<f64>::zeros(nc_dof, r + ncase);
        rhs.as_mut().submatrix_mut(0, 0, nc_dof, r).copy_from(K_CR.as_ref());
        for (ci, &g) in p.condensed.iter().enumerate() {
            for c in 0..ncase {
                rhs[(ci, r + c)] = s.F[(g, c)];
            }
        }
        llt.solve_in_place(rhs.as_mut());
        let X = rhs.as_ref().submatrix(0, 0, nc_dof, r).to_owned();
        let Y = rhs.as_ref().submatrix(0, r, nc_dof, ncase).to_owned();
        // K_RC X and K_RC Y through the sparse K_CR entries only.
        for &(ci, b, v) in &cr_entries {
            for a in 0..r {
                K_R[(b, a)] -= v * X[(ci, a)];
            }
            for c in 0..ncase {
                F_R[(b, c)] -= v * Y[(ci, c)];
            }
        }
        (X, Y)
    } else {
        (Mat::zeros(0, r), Mat::zeros(0, ncase))
    };
    symmetrize(&mut K_R);
    let joints = s
        .joints
        .iter()
        .map(|j| CondensedJoint {
            dofs: j.dofs.iter().map(|&g| p.r_index[g]).collect(),
        })
        .collect();
    Ok(Condensed {
        retained,
        K_R,
        F_R,
        joints,
        condensed: p.condensed,
        recover_X,
        recover_Y,
        factor,
    })
}

/// The retained DOFs in order: every free joint DOF, then `extra` (each once); an `extra` DOF
/// out of range or fixed is a named error.
fn retained_dofs(s: &Structure, extra: &[usize]) -> Result<Vec<usize>, Error> {
    let n_dofs = s.n_dofs();
    let mut is_ret = vec![false; n_dofs];
    let mut retained = vec![];
    let mut add = |g: usize| {
        if !is_ret[g] {
            is_ret[g] = true;
            retained.push(g);
        }
    };
    for j in &s.joints {
        for &g in j.dofs.iter() {
            if !s.fixed[g] {
                add(g);
            }
        }
    }
    for &g in extra {
        if g >= n_dofs {
            return Err(FrameError::DofOutOfRange {
                dof: g,
                n_dofs,
                role: "retained",
            }
            .into());
        }
        if s.fixed[g] {
            return Err(FrameError::FixedDof {
                label: s.labels[g].to_string(),
                role: "retained",
            }
            .into());
        }
        add(g);
    }
    Ok(retained)
}

/// The free DOFs split into retained (R) and condensed (C), each global DOF's index in its part.
struct Partition {
    r_index: Vec<Option<usize>>,
    c_index: Vec<Option<usize>>,
    condensed: Vec<usize>,
}

impl Partition {
    fn new(s: &Structure, retained: &[usize]) -> Partition {
        let n_dofs = s.n_dofs();
        let mut r_index = vec![None; n_dofs];
        for (a, &g) in retained.iter().enumerate() {
            r_index[g] = Some(a);
        }
        let mut c_index = vec![None; n_dofs];
        let mut condensed = vec![];
        for &g in &s.free {
            if r_index[g].is_none() {
                c_index[g] = Some(condensed.len());
                condensed.push(g);
            }
        }
        Partition {
            r_index,
            c_index,
            condensed,
        }
    }

    /// K_RR and K_CR (dense) from the structure's triplets `t`, with K_CR's entries as a list
    /// (the Schur complement's update reads only those).
    #[allow(clippy::type_complexity)]
    fn blocks(&self, t: &[(usize, usize, f64)], r: usize) -> (Mat<f64>, Mat<f64>, Vec<(usize, usize, f64)>) {
        let mut K_R = Mat::<f64>::zeros(r, r);
        let mut K_CR = Mat::<f64>::zeros(self.condensed.len(), r);
        let mut cr_entries = vec![];
        for &(i, j, v) in t {
            match (self.r_index[i], self.r_index[j], self.c_index[i]) {
                (Some(a), Some(b), _) => K_R[(a, b)] += v,
                (None, Some(b), Some(ci)) => {
                    K_CR[(ci, b)] += v;
                    cr_entries.push((ci, b, v));
                }
                _ => {}
            }
        }
        (K_R, K_CR, cr_entries)
    }
}

/// Symmetrize away round-off: each pair of mirrored entries set to their mean.
fn symmetrize(K: &mut Mat<f64>) {
    for a in 0..K.nrows() {
        for b in 0..a {
            let m = 0.5 * (K[(a, b)] + K[(b, a)]);
            K[(a, b)] = m;
            K[(b, a)] = m;
        }
    }
}

impl Condensed {
    /// Number r of retained DOFs.
    pub fn n_retained(&self) -> usize {
        self.retained.len()
    }

    /// Scatter Σ_i k_i G_i of every joint into an r x r matrix (added to `K`).
    pub fn add_joints(&self, s: &Structure, params: &[Vec<f64>], K: &mut Mat<f64>) {
        for ((cj, jd), k) in self.joints.iter().zip(&s.joints).zip(params) {
            let KJ = jd.model.stiffness(k);
            self.scatter(cj, KJ.as_ref(), 1.0, K);
        }
    }

    /// K += alpha * M where M lives on the joint's 3n rotations.
    pub fn scatter(&self, cj: &CondensedJoint, M: faer::MatRef<'_, f64>, alpha: f64, K: &mut Mat<f64>) {
        for (a, ra) in cj.dofs.iter().enumerate() {
            let Some(ra) = *ra else { continue };
            for (b, rb) in cj.dofs.iter().enumerate() {
                let Some(rb) = *rb else { continue };
                K[(ra, rb)] += alpha * M[(a, b)];
            }
        }
    }

    /// K_overall = K_R + K_J(k) (Eq. 4).
    pub fn K_overall(&self, s: &Structure, params: &[Vec<f64>]) -> Mat<f64> {
        let mut K = self.K_R.clone();
        self.add_joints(s, params, &mut K);
        K
    }

    /// U_R for every load case: (K_R + K_J) U_R = F_R.
    ///
    /// # Errors
    ///
    /// - The errors of [`Structure::check_parameters`](crate::Structure::check_parameters) for
    ///   invalid `params`.
    /// - [`FrameError::Mechanism`] when K_R + K_J has no Cholesky factor.
    pub fn solve(&self, s: &Structure, params: &[Vec<f64>]) -> Result<Mat<f64>, Error> {
        s.check_parameters(params)?;
        self.solve_unchecked(s, params)
    }

    pub(crate) fn solve_unchecked(&self, s: &Structure, params: &[Vec<f64>]) -> Result<Mat<f64>, Error> {
        let K = self.K_overall(s, params);
        let llt = dense_llt_checked(K.as_ref()).map_err(|e| Error::from(s.mechanism(self.retained[e.index])))?;
        Ok(llt.solve(self.F_R.as_ref()))
    }

    /// Full displacements (n_dofs x n_cases) from retained ones: U_C = K_CC⁻¹(F_C − K_CR U_R).
    pub fn expand(&self, s: &Structure, U_R: &Mat<f64>) -> Mat<f64> {
        let nc = U_R.ncols();
        let mut U = Mat::<f64>::zeros(s.n_dofs(), nc);
        for (a, &g) in self.retained.iter().enumerate() {
            for c in 0..nc {
                U[(g, c)] = U_R[(a, c)];
            }
        }
        if !self.condensed.is_empty() {
            let XU = &self.recover_X * U_R;
            for (ci, &g) in self.condensed.iter().enumerate() {
                for c in 0..nc {
                    U[(g, c)] = self.recover_Y[(ci, c)] - XU[(ci, c)];
                }
            }
        }
        U
    }
}
