//! Flexible joints (paper section II). A joint at a node joins n branch elements; each
//! branch end has its own three rotations, translations are shared, and every branch
//! rotates about the node. The joint stiffness on the 3n branch rotations
//! [θx1 θy1 θz1 θx2 ... θzn] is linear in its parameters:
//! K_J = Σ_i k_i G_i, the G_i being what identification differentiates against.
//! The `full` joint ([`full`], beyond the paper) acts instead on the six DOFs of each branch
//! element's far node (6n), with the branch elements rigid.
//!
//! The cube's corner joint (three branches, nine uncoupled springs, Eq. 2): K_J is symmetric,
//! and a rigid rotation of the whole joint (every branch end turned alike) stores no energy,
//! while turning one branch against the others does (closed forms of Eq. 2):
//!
//! ```
//! use flexjoint::{examples, Structure};
//!
//! let s = Structure::build(&examples::cube::cube())?;
//! let joint = &s.joints()[0].model;
//! assert_eq!((joint.n_branches, joint.n_params()), (3, 9));
//! let k: Vec<f64> = (1..=9).map(|i| 1e4 * i as f64).collect();
//! let K = joint.stiffness(&k);
//! assert!((0..9).all(|a| (0..9).all(|b| K[(a, b)] == K[(b, a)])));
//! let rigid = [1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0]; // θx of all three branches
//! let energy = |v: &[f64]| (0..9).map(|a| (0..9).map(|b| v[a] * K[(a, b)] * v[b]).sum::<f64>()).sum::<f64>();
//! assert!(energy(&rigid).abs() < 1e-9 * K.norm_max());
//! assert!(energy(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]) > 0.0);
//! # Ok::<(), flexjoint::Error>(())
//! ```
#![allow(non_snake_case)]

pub mod coupled;
pub mod full;
pub mod select;
pub mod switch;
pub mod uncoupled;

use crate::frame::model::JointModelKind;
use faer::Mat;

/// Errors in a joint's definition or parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum JointError {
    /// A joint with fewer than two branches.
    #[error("joint '{joint}': needs at least 2 branches, has {count}")]
    TooFewBranches {
        /// The joint's id.
        joint: String,
        /// The number of branches given.
        count: usize,
    },
    /// A branch element that does not end at the joint's node.
    #[error("joint '{joint}': branch element {element} is not attached to node {node}")]
    BranchNotAttached {
        /// The joint's id.
        joint: String,
        /// The branch element's id.
        element: u64,
        /// The joint's node.
        node: u64,
    },
    /// The same branch element listed twice.
    #[error("joint '{joint}': branch element {element} is listed twice")]
    DuplicateBranch {
        /// The joint's id.
        joint: String,
        /// The element listed twice.
        element: u64,
    },
    /// An element at the joint's node that is not one of its branches.
    #[error("joint '{joint}': element {element} is attached to joint node {node} but is not one of its branches")]
    UnlistedElement {
        /// The joint's id.
        joint: String,
        /// The unlisted element's id.
        element: u64,
        /// The joint's node.
        node: u64,
    },
    /// The number of parameters given does not match the joint model.
    #[error("joint '{joint}' ({model}): expected {expected} parameters, got {got}")]
    ParameterCount {
        /// The joint's id.
        joint: String,
        /// The joint's model.
        model: JointModelKind,
        /// The number of parameters the model has.
        expected: usize,
        /// The number given.
        got: usize,
    },
    /// A spring stiffness that is zero, negative or not finite.
    #[error("joint '{joint}': parameter {name} = {} must be positive and finite", crate::util::num(.value))]
    NonPositiveSpring {
        /// The joint's id.
        joint: String,
        /// The parameter's name.
        name: String,
        /// The value given (N·m/rad).
        value: f64,
    },
    /// A coupled or full joint's stiffness matrix whose Cholesky factorization fails.
    #[error("joint '{joint}': the joint's stiffness matrix (coupled or full) is not positive definite (pivot {pivot} of {size})")]
    NotPositiveDefinite {
        /// The joint's id.
        joint: String,
        /// Index of the pivot that failed.
        pivot: usize,
        /// Order of the matrix factored.
        size: usize,
    },
    /// A name in a joint's rigid list that is none of its springs.
    #[error("joint '{joint}': unknown spring '{name}' in rigid list (springs: {known})")]
    UnknownSpring {
        /// The joint's id.
        joint: String,
        /// The name given.
        name: String,
        /// The joint's spring names, listed.
        known: String,
    },
    /// A spring between two rotations the rigid springs already tie together.
    #[error(
        "joint '{joint}': spring {name} joins two rotations that the rigid springs already tie; declare it rigid too"
    )]
    VacuousSpring {
        /// The joint's id.
        joint: String,
        /// The spring's name.
        name: String,
    },
    /// Rigid springs given for a model other than the uncoupled one.
    #[error("joint '{joint}': rigid pairs are only defined for the uncoupled model")]
    RigidInCoupled {
        /// The joint's id.
        joint: String,
    },
    /// A per-branch field with a number of entries other than the joint's branch count.
    #[error("joint '{joint}': {field} has {got} entries, expected one per branch ({expected})")]
    PerBranchCount {
        /// The joint's id.
        joint: String,
        /// The field (`offsets`, `kt`, `zone`, or a full joint's `arms`).
        field: &'static str,
        /// The joint's branch count.
        expected: usize,
        /// The number of entries given.
        got: usize,
    },
    /// A per-branch value that breaks its constraint.
    #[error("joint '{joint}': {field} of branch {branch} component {component} = {} must be {must}", crate::util::num(.value))]
    BadPerBranchValue {
        /// The joint's id.
        joint: String,
        /// The field (`offsets`, `kt` or `zone`).
        field: &'static str,
        /// The branch element's id.
        branch: u64,
        /// The component (`x`, `y`, `z`, or `length` for a zone).
        component: &'static str,
        /// The value given (m for offsets and zones, N/m for kt).
        value: f64,
        /// What the value must be.
        must: &'static str,
    },
    /// Both a rigid zone and offsets given for one joint.
    #[error("joint '{joint}': both a rigid zone and offsets are given (a zone is an offset along each member axis; give one)")]
    ZoneAndOffsets {
        /// The joint's id.
        joint: String,
    },
    /// Two joints at one node.
    #[error("node {node} carries more than one joint ('{first}' and '{second}')")]
    TwoJointsAtNode {
        /// The node.
        node: u64,
        /// The first joint's id.
        first: String,
        /// The second joint's id.
        second: String,
    },
    /// A field that a full joint does not take.
    #[error("joint '{joint}': a full joint's region is rigid out to its branches' far nodes, so it takes no {field} (the 6(n-1) x 6(n-1) matrix already holds every stiffness of the region)")]
    NotForFull {
        /// The joint's id.
        joint: String,
        /// The field given.
        field: &'static str,
    },
    /// A full joint's branch whose far node cannot carry the region's boundary.
    #[error("joint '{joint}': branch element {element}'s far node {node} {why}; a full joint needs each branch to end at a node of its own outside any joint (mesh a node where the joint region ends)")]
    FullBranchEnd {
        /// The joint's id.
        joint: String,
        /// The branch element's id.
        element: u64,
        /// The branch element's far node.
        node: u64,
        /// What is wrong with that node.
        why: &'static str,
    },
    /// An operation that does not take full joints.
    #[error("joint '{joint}' is a full joint, which {operation} does not take (not built: docs/joint-models.md, \"The full joint\")")]
    FullUnsupported {
        /// The joint's id.
        joint: String,
        /// The operation refused.
        operation: &'static str,
    },
    /// A model conversion that needs the joint's geometry (to or from the full model).
    #[error("joint '{joint}': no conversion between the {from} and {to} models without the joint's geometry (a full joint acts on its branches' far nodes; convert a model with frame::region::with_full_joints, in Python Model.with_full_joints)")]
    NoConversion {
        /// The joint's id.
        joint: String,
        /// The joint's model.
        from: JointModelKind,
        /// The model asked for.
        to: JointModelKind,
    },
    /// A node that `with_joints` cannot turn into a joint.
    #[error("with_joints: node {node} {reason}")]
    NotJointable {
        /// The node asked for.
        node: u64,
        /// Why it cannot carry a joint.
        reason: String,
    },
    /// `with_joints` found no node that can carry a new joint.
    #[error("with_joints: no node of the model can carry a new joint (each joins fewer than three members, is supported, is a joint already, or carries a rotation load or sensor)")]
    NoJointableNode,
    /// `with_joints` found no identified uncoupled joint to take the nominal spring stiffness from.
    #[error("with_joints: the model has no identified uncoupled joint to take the nominal spring stiffness from; give the stiffness")]
    NoNominalStiffness,
    /// A joint model name other than `uncoupled`, `coupled` or `full`.
    #[error("joint model '{name}' is not 'uncoupled', 'coupled' or 'full'")]
    UnknownModel {
        /// The name given.
        name: String,
    },
    /// A target of [`switch::with_joint_model`] other than the four joint models.
    #[error("joint model '{name}' is not 'uncoupled', 'coupled', 'rigid-zone' or 'full'")]
    UnknownTarget {
        /// The name given.
        name: String,
    },
    /// A per-joint list of [`switch::with_joint_model`] without one entry per joint.
    #[error(
        "with_joint_model: {field} has {got} entries, expected one per joint ({expected}; or a mapping by joint id)"
    )]
    PerJointCount {
        /// `parameters` or `zone`.
        field: &'static str,
        /// The model's joint count.
        expected: usize,
        /// The entries given.
        got: usize,
    },
    /// An argument of [`switch::with_joint_model`] that its target does not take.
    #[error("with_joint_model(kind='{target}'): {why}")]
    ConversionArgument {
        /// The target model.
        target: String,
        /// What does not apply, and why.
        why: &'static str,
    },
    /// A full joint asked to become another model ([`switch::with_joint_model`]).
    #[error("joint '{joint}' is a full joint, whose matrix acts on its branches' far nodes: there is no conversion to the {to} model (start the {to} model from the beam model instead)")]
    FullNotConverted {
        /// The joint's id.
        joint: String,
        /// The target model.
        to: String,
    },
    /// A joint with more branches than its model's limit ([`max_branches`]).
    #[error("joint '{joint}': {count} branches is more than the {max} supported (a {model} joint of that size has {params} parameters)")]
    TooManyBranches {
        /// The joint's id.
        joint: String,
        /// The number of branches.
        count: usize,
        /// The model's branch limit.
        max: usize,
        /// The joint's model.
        model: JointModelKind,
        /// The model's parameter count at that size, written out (or "too many to count").
        params: String,
    },
}

/// The largest joint accepted: every G_i is stored dense (3n x 3n), so a coupled joint costs
/// O(n⁴) memory (about 20 MB at n = 16). Welded car-body joints have 2 to 6 branches.
pub const MAX_BRANCHES: usize = 16;

/// The largest full joint accepted: its G_i are 6n x 6n and there are 18(n−1)² of them,
/// about 16 MB at n = 8.
pub const MAX_FULL_BRANCHES: usize = 8;

/// The branch limit of a model.
pub fn max_branches(kind: JointModelKind) -> usize {
    match kind {
        JointModelKind::Full => MAX_FULL_BRANCHES,
        _ => MAX_BRANCHES,
    }
}

/// Check a branch count against 2..=[`max_branches`] before anything is allocated.
///
/// # Errors
///
/// [`JointError::TooFewBranches`] when `n < 2`, [`JointError::TooManyBranches`] when `n`
/// exceeds [`max_branches`].
pub fn check_branches(joint: &str, kind: JointModelKind, n: usize) -> Result<(), JointError> {
    if n < 2 {
        return Err(JointError::TooFewBranches {
            joint: joint.into(),
            count: n,
        });
    }
    let max = max_branches(kind);
    if n > max {
        return Err(JointError::TooManyBranches {
            joint: joint.into(),
            count: n,
            max,
            model: kind,
            params: JointModel::count(kind, n).map_or("too many to count".into(), |c| c.to_string()),
        });
    }
    Ok(())
}

/// Parameter names of an n-branch joint without rigid pairs, without building any G_i.
///
/// # Errors
///
/// The errors of [`check_branches`] for a branch count out of range.
pub fn parameter_names(joint: &str, kind: JointModelKind, n: usize) -> Result<Vec<String>, JointError> {
    check_branches(joint, kind, n)?;
    Ok(match kind {
        JointModelKind::Uncoupled => uncoupled::names(n),
        JointModelKind::Coupled => coupled::names(n),
        JointModelKind::Full => full::names(n),
    })
}

/// Check a parameter vector of an n-branch joint without rigid pairs: count, finiteness,
/// positivity (uncoupled), symmetric positive definiteness (coupled).
///
/// # Errors
///
/// - The errors of [`check_branches`] for a branch count out of range.
/// - [`JointError::ParameterCount`] when `k` does not have one entry per parameter.
/// - [`JointError::NonPositiveSpring`] for a non-finite entry, or an uncoupled spring that is
///   not positive.
/// - [`JointError::NotPositiveDefinite`] when a coupled or full joint's matrix is not
///   positive definite.
pub fn check_parameters(joint: &str, kind: JointModelKind, n: usize, k: &[f64]) -> Result<(), JointError> {
    let names = parameter_names(joint, kind, n)?;
    check_against(joint, kind, n, &names, k)
}

fn check_against(joint: &str, kind: JointModelKind, n: usize, names: &[String], k: &[f64]) -> Result<(), JointError> {
    if k.len() != names.len() {
        return Err(JointError::ParameterCount {
            joint: joint.into(),
            model: kind,
            expected: names.len(),
            got: k.len(),
        });
    }
    match kind {
        JointModelKind::Uncoupled => {
            for (name, &v) in names.iter().zip(k) {
                if !(v.is_finite() && v > 0.0) {
                    return Err(JointError::NonPositiveSpring {
                        joint: joint.into(),
                        name: name.clone(),
                        value: v,
                    });
                }
            }
            Ok(())
        }
        JointModelKind::Coupled | JointModelKind::Full => {
            if let Some((i, &v)) = k.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(JointError::NonPositiveSpring {
                    joint: joint.into(),
                    name: names[i].clone(),
                    value: v,
                });
            }
            let Kc = reduced_unchecked(kind, n, k);
            crate::linalg::dense_llt(Kc.as_ref())
                .map(|_| ())
                .map_err(|e| JointError::NotPositiveDefinite {
                    joint: joint.into(),
                    pivot: e.index,
                    size: Kc.nrows(),
                })
        }
    }
}

/// The reduced (branch n clamped) (3n-3)x(3n-3) stiffness of an n-branch joint without
/// rigid pairs, built directly from the parameters (no G_i): for the coupled model it is
/// K_c itself (for the full one K_f, 6(n−1) x 6(n−1), at the joint centre); for the uncoupled one each spring k_cab adds k to (a,a), (b,b) and −k to
/// (a,b), (b,a) of component c, dropping the rows of branch n.
///
/// # Errors
///
/// The errors of [`check_parameters`] for a branch count or parameter vector that is not
/// valid.
pub fn reduced_stiffness(joint: &str, kind: JointModelKind, n: usize, k: &[f64]) -> Result<Mat<f64>, JointError> {
    check_parameters(joint, kind, n, k)?;
    Ok(reduced_unchecked(kind, n, k))
}

fn reduced_unchecked(kind: JointModelKind, n: usize, k: &[f64]) -> Mat<f64> {
    let m = 3 * (n - 1);
    match kind {
        JointModelKind::Coupled => coupled::matrix(n, k),
        JointModelKind::Full => full::matrix(n, k),
        JointModelKind::Uncoupled => {
            let mut K = Mat::<f64>::zeros(m, m);
            let mut idx = 0;
            for (a, b) in uncoupled::pairs(n) {
                for c in 0..3 {
                    let v = k[idx];
                    idx += 1;
                    let (i, j) = (3 * a + c, 3 * b + c);
                    if i < m {
                        K[(i, i)] += v;
                    }
                    if j < m {
                        K[(j, j)] += v;
                    }
                    if i < m && j < m {
                        K[(i, j)] -= v;
                        K[(j, i)] -= v;
                    }
                }
            }
            K
        }
    }
}

/// Convert the parameters `k` of an n-branch `from` joint into the `to` model by least
/// squares on the reduced stiffness (see [`convert`]), without building any G_i.
///
/// # Errors
///
/// - The errors of [`check_parameters`] for `from`, `n` and `k`.
/// - [`JointError::NoConversion`] when exactly one of `from` and `to` is a full joint.
///
/// # Panics
///
/// If the parameter count of `to` with `n` branches does not fit in a `usize`; `n` is
/// checked to be in 2..=[`max_branches`] first, so this does not happen.
pub fn convert_parameters(
    joint: &str,
    from: JointModelKind,
    n: usize,
    k: &[f64],
    to: JointModelKind,
) -> Result<Vec<f64>, JointError> {
    let target = reduced_stiffness(joint, from, n, k)?;
    if (from == JointModelKind::Full) != (to == JointModelKind::Full) {
        return Err(JointError::NoConversion {
            joint: joint.into(),
            from,
            to,
        });
    }
    let p = JointModel::count(to, n).expect("branch count checked");
    Ok(fit_reduced(&target, to, n, p))
}

/// Least-squares (Frobenius) parameters of an n-branch `to` joint for a reduced stiffness.
fn fit_reduced(target: &Mat<f64>, to: JointModelKind, n: usize, p: usize) -> Vec<f64> {
    let m = target.nrows();
    let basis: Vec<Mat<f64>> = (0..p)
        .map(|i| {
            let mut e = vec![0.0; p];
            e[i] = 1.0;
            reduced_unchecked(to, n, &e)
        })
        .collect();
    let A = Mat::<f64>::from_fn(m * m, p, |r, c| basis[c][(r % m, r / m)]);
    let b = Mat::<f64>::from_fn(m * m, 1, |r, _| target[(r % m, r / m)]);
    use faer::linalg::solvers::SolveLstsq;
    let x = A.col_piv_qr().solve_lstsq(&b);
    let mut out: Vec<f64> = (0..p).map(|i| x[(i, 0)]).collect();
    if to == JointModelKind::Uncoupled {
        let big = out.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for v in &mut out {
            *v = v.max(1e-6 * big);
        }
    }
    out
}

/// The parametrization of one joint: names and G_i on its 3n branch rotations (a full
/// joint: on the 6n DOFs of its branches' far nodes).
#[derive(Debug, Clone)]
pub struct JointModel {
    /// The joint model: uncoupled (paper Eq. 2), coupled or full.
    pub kind: JointModelKind,
    /// Number of branches n.
    pub n_branches: usize,
    /// 3 (the branch rotations) or 6 (a full joint: the far node's six DOFs).
    pub dofs_per_branch: usize,
    /// Parameter names in order (`kx12`, ... or `k11`, `k12`, ...).
    pub names: Vec<String>,
    /// G_i, each 3n x 3n, symmetric, with K_J = Σ k_i G_i.
    pub G: Vec<Mat<f64>>,
    /// Rotation ties (branch a, branch b, component) from rigid uncoupled springs.
    pub ties: Vec<(usize, usize, usize)>,
    /// A full joint's T R (6(n−1) x 6n, [`full::relative_map`]): K_U = (T R)ᵀ K_f (T R).
    pub relative_map: Option<Mat<f64>>,
}

impl JointModel {
    /// Build the parametrization; `rigid` lists uncoupled springs tied rigid; `arms` (a
    /// full joint only, else ignored) the vectors from the joint centre to each branch's far
    /// node.
    ///
    /// # Errors
    ///
    /// - The errors of [`check_branches`] for a branch count out of range.
    /// - [`JointError::RigidInCoupled`] when `rigid` is not empty for a coupled or full joint.
    /// - [`JointError::UnknownSpring`] when `rigid` names a spring the uncoupled joint does not
    ///   have.
    /// - [`JointError::PerBranchCount`] when a full joint's `arms` does not have `n` entries.
    pub fn new(
        joint: &str,
        kind: JointModelKind,
        n: usize,
        rigid: &[String],
        arms: &[[f64; 3]],
    ) -> Result<JointModel, JointError> {
        check_branches(joint, kind, n)?;
        if kind != JointModelKind::Uncoupled && !rigid.is_empty() {
            return Err(JointError::RigidInCoupled { joint: joint.into() });
        }
        match kind {
            JointModelKind::Uncoupled => uncoupled::model(joint, n, rigid),
            JointModelKind::Coupled => Ok(coupled::model(n)),
            JointModelKind::Full if arms.len() != n => Err(JointError::PerBranchCount {
                joint: joint.into(),
                field: "arms",
                expected: n,
                got: arms.len(),
            }),
            JointModelKind::Full => Ok(full::model(n, arms)),
        }
    }

    /// Number of joint DOFs: 3n, or 6n for a full joint.
    pub fn n_dofs(&self) -> usize {
        self.dofs_per_branch * self.n_branches
    }

    /// Number of parameters k_i (the length of `G` and `names`).
    pub fn n_params(&self) -> usize {
        self.G.len()
    }

    /// Number of parameters of a model with n branches and no rigid pairs:
    /// 3·C(n,2) uncoupled, 3(n-1)(3n-2)/2 coupled; `None` for n < 2 (no such joint) or
    /// when the count does not fit in a `usize`.
    pub fn count(kind: JointModelKind, n: usize) -> Option<usize> {
        if n < 2 {
            return None;
        }
        match kind {
            JointModelKind::Uncoupled => n.checked_mul(n - 1)?.checked_mul(3).map(|v| v / 2),
            JointModelKind::Coupled => (n - 1)
                .checked_mul(3)?
                .checked_mul(n.checked_mul(3)? - 2)
                .map(|v| v / 2),
            JointModelKind::Full => {
                let m = (n - 1).checked_mul(6)?;
                m.checked_mul(m + 1).map(|v| v / 2)
            }
        }
    }

    /// K_J = Σ k_i G_i on the 3n branch rotations (the unconstrained joint, K_U; a full
    /// joint: on its 6n far-node DOFs).
    pub fn stiffness(&self, k: &[f64]) -> Mat<f64> {
        let m = self.n_dofs();
        let mut K = Mat::<f64>::zeros(m, m);
        for (ki, G) in k.iter().zip(&self.G) {
            for j in 0..m {
                for i in 0..m {
                    K[(i, j)] += ki * G[(i, j)];
                }
            }
        }
        K
    }

    /// The (3n-3)x(3n-3) stiffness on the rotations of branches 1..n-1 with branch n
    /// clamped: the leading block of K_U (Table 6's form, for either model); for a full
    /// joint K_f itself (its far-node K_U's leading block is K_f carried along the arms).
    pub fn reduced(&self, k: &[f64]) -> Mat<f64> {
        if self.kind == JointModelKind::Full {
            return full::matrix(self.n_branches, k);
        }
        let m = 3 * (self.n_branches - 1);
        self.stiffness(k).as_ref().submatrix(0, 0, m, m).to_owned()
    }

    /// Check a parameter vector: count, finiteness, positivity (uncoupled springs),
    /// symmetric positive definiteness (coupled matrix).
    ///
    /// # Errors
    ///
    /// - [`JointError::ParameterCount`] when `k` does not have one entry per parameter.
    /// - [`JointError::NonPositiveSpring`] for a non-finite entry, or an uncoupled spring that is
    ///   not positive.
    /// - [`JointError::NotPositiveDefinite`] when a coupled or full joint's matrix is not
    ///   positive definite.
    pub fn check(&self, joint: &str, k: &[f64]) -> Result<(), JointError> {
        check_against(joint, self.kind, self.n_branches, &self.names, k)
    }
}

/// The upper-triangle index pairs (i, j), i ≤ j, of an m x m matrix, row-major: the order of
/// a coupled or full joint's parameters.
pub(crate) fn upper_pairs(m: usize) -> Vec<(usize, usize)> {
    (0..m).flat_map(|i| (i..m).map(move |j| (i, j))).collect()
}

/// Parameter names `k<i><j>` (`k<i>_<j>` from 10 rows on) of an m x m symmetric matrix's upper
/// triangle, row-major (the coupled joint's Table 6 names, and the full joint's).
pub(crate) fn upper_names(m: usize) -> Vec<String> {
    upper_pairs(m)
        .into_iter()
        .map(|(i, j)| format!("k{}", pair_label(i + 1, j + 1, m)))
        .collect()
}

/// G_(i,j) = Aᵀ (E_ij + E_ji) A (E_ii once on the diagonal) for every upper-triangle pair of
/// the rows of `A`: the basis of K_U = Aᵀ K A, linear in K's upper triangle (the coupled
/// joint with A = T, the full joint with A = T R).
pub(crate) fn congruence_basis(A: &Mat<f64>) -> Vec<Mat<f64>> {
    let q = A.ncols();
    upper_pairs(A.nrows())
        .into_iter()
        .map(|(i, j)| {
            Mat::<f64>::from_fn(q, q, |a, b| {
                let mut v = A[(i, a)] * A[(j, b)];
                if i != j {
                    v += A[(j, a)] * A[(i, b)];
                }
                v
            })
        })
        .collect()
}

/// The symmetric m x m matrix whose upper triangle, row-major, is `k`.
pub(crate) fn symmetric_from_upper(m: usize, k: &[f64]) -> Mat<f64> {
    let mut K = Mat::<f64>::zeros(m, m);
    let mut p = 0;
    for i in 0..m {
        for j in i..m {
            K[(i, j)] = k[p];
            K[(j, i)] = k[p];
            p += 1;
        }
    }
    K
}

/// Refuse a model with a full joint where `operation` is not built for one.
///
/// # Errors
///
/// [`JointError::FullUnsupported`] naming the first full joint of `model`.
pub fn refuse_full(model: &crate::frame::Model, operation: &'static str) -> Result<(), JointError> {
    match model.joints.iter().find(|j| j.model == JointModelKind::Full) {
        Some(j) => Err(JointError::FullUnsupported {
            joint: j.id.clone(),
            operation,
        }),
        None => Ok(()),
    }
}

/// Label "ij" for a 1-based index pair; separated by '_' once indices reach two digits.
pub(crate) fn pair_label(a: usize, b: usize, size: usize) -> String {
    if size >= 10 {
        format!("{a}_{b}")
    } else {
        format!("{a}{b}")
    }
}

/// Parameters of `to` that best reproduce the reduced (branch-n-clamped) stiffness of
/// `from` at `k`, in the least-squares (Frobenius) sense; exact from uncoupled to coupled.
/// Uncoupled results are floored at 1e-6 of the largest, to stay admissible.
///
/// Panics when exactly one of the two is a full joint (their reduced matrices differ in
/// size); [`convert_parameters`] refuses that case with a named error.
///
/// # Panics
///
/// When exactly one of `from` and `to` is a full joint.
pub fn convert(from: &JointModel, k: &[f64], to: &JointModel) -> Vec<f64> {
    assert_eq!(
        from.kind == JointModelKind::Full,
        to.kind == JointModelKind::Full,
        "no conversion between a full joint and a paper model"
    );
    let target = from.reduced(k);
    if to.ties.is_empty() {
        return fit_reduced(&target, to.kind, to.n_branches, to.n_params());
    }
    let m = target.nrows();
    let p = to.n_params();
    let unit = |i: usize| {
        let mut e = vec![0.0; p];
        e[i] = 1.0;
        to.reduced(&e)
    };
    let basis: Vec<Mat<f64>> = (0..p).map(unit).collect();
    let A = Mat::<f64>::from_fn(m * m, p, |r, c| basis[c][(r % m, r / m)]);
    let b = Mat::<f64>::from_fn(m * m, 1, |r, _| target[(r % m, r / m)]);
    use faer::linalg::solvers::SolveLstsq;
    let x = A.col_piv_qr().solve_lstsq(&b);
    let mut out: Vec<f64> = (0..p).map(|i| x[(i, 0)]).collect();
    if to.kind == JointModelKind::Uncoupled {
        let big = out.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for v in &mut out {
            *v = v.max(1e-6 * big);
        }
    }
    out
}
