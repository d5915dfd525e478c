//! Flexible joints (paper section II). A joint at a node joins n branch elements; each
//! branch end has its own three rotations, translations are shared, and every branch
//! rotates about the node. The joint stiffness on the 3n branch rotations
//! [θx1 θy1 θz1 θx2 ... θzn] is linear in its parameters:
//! K_J = Σ_i k_i G_i, the G_i being what identification differentiates against.
#![allow(non_snake_case)]

pub mod coupled;
pub mod uncoupled;

use crate::frame::model::JointModelKind;
use faer::Mat;

/// Errors in a joint's definition or parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JointError {
    #[error("joint '{joint}': needs at least 2 branches, has {count}")]
    TooFewBranches { joint: String, count: usize },
    #[error("joint '{joint}': branch element {element} is not attached to node {node}")]
    BranchNotAttached { joint: String, element: u64, node: u64 },
    #[error("joint '{joint}': branch element {element} is listed twice")]
    DuplicateBranch { joint: String, element: u64 },
    #[error("joint '{joint}': element {element} is attached to joint node {node} but is not one of its branches")]
    UnlistedElement { joint: String, element: u64, node: u64 },
    #[error("joint '{joint}' ({model}): expected {expected} parameters, got {got}")]
    ParameterCount {
        joint: String,
        model: JointModelKind,
        expected: usize,
        got: usize,
    },
    #[error("joint '{joint}': parameter {name} = {value} must be positive and finite")]
    NonPositiveSpring { joint: String, name: String, value: f64 },
    #[error("joint '{joint}': coupled stiffness matrix is not positive definite (pivot {pivot} of {size})")]
    NotPositiveDefinite { joint: String, pivot: usize, size: usize },
    #[error("joint '{joint}': unknown spring '{name}' in rigid list (springs: {known})")]
    UnknownSpring { joint: String, name: String, known: String },
    #[error(
        "joint '{joint}': spring {name} joins two rotations that the rigid springs already tie; declare it rigid too"
    )]
    VacuousSpring { joint: String, name: String },
    #[error("joint '{joint}': rigid pairs are only defined for the uncoupled model")]
    RigidInCoupled { joint: String },
    #[error("joint '{joint}': {field} has {got} entries, expected one per branch ({expected})")]
    PerBranchCount {
        joint: String,
        field: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("joint '{joint}': {field} of branch {branch} component {component} = {value} must be {must}")]
    BadPerBranchValue {
        joint: String,
        field: &'static str,
        branch: u64,
        component: &'static str,
        value: f64,
        must: &'static str,
    },
    #[error("node {node} carries more than one joint ('{first}' and '{second}')")]
    TwoJointsAtNode { node: u64, first: String, second: String },
}

/// The parametrization of one joint: names and G_i on its 3n branch rotations.
#[derive(Debug, Clone)]
pub struct JointModel {
    pub kind: JointModelKind,
    pub n_branches: usize,
    /// Parameter names in order (`kx12`, ... or `k11`, `k12`, ...).
    pub names: Vec<String>,
    /// G_i, each 3n x 3n, symmetric, with K_J = Σ k_i G_i.
    pub G: Vec<Mat<f64>>,
    /// Rotation ties (branch a, branch b, component) from rigid uncoupled springs.
    pub ties: Vec<(usize, usize, usize)>,
}

impl JointModel {
    /// Build the parametrization; `rigid` lists uncoupled springs tied rigid.
    pub fn new(joint: &str, kind: JointModelKind, n: usize, rigid: &[String]) -> Result<JointModel, JointError> {
        if n < 2 {
            return Err(JointError::TooFewBranches {
                joint: joint.into(),
                count: n,
            });
        }
        match kind {
            JointModelKind::Uncoupled => uncoupled::model(joint, n, rigid),
            JointModelKind::Coupled => {
                if !rigid.is_empty() {
                    return Err(JointError::RigidInCoupled { joint: joint.into() });
                }
                Ok(coupled::model(n))
            }
        }
    }

    pub fn n_params(&self) -> usize {
        self.G.len()
    }

    /// Number of parameters of a model with n branches and no rigid pairs:
    /// 3·C(n,2) uncoupled, 3(n-1)(3n-2)/2 coupled.
    pub fn count(kind: JointModelKind, n: usize) -> usize {
        match kind {
            JointModelKind::Uncoupled => 3 * n * (n - 1) / 2,
            JointModelKind::Coupled => 3 * (n - 1) * (3 * n - 2) / 2,
        }
    }

    /// K_J = Σ k_i G_i on the 3n branch rotations (the unconstrained joint, K_U).
    pub fn stiffness(&self, k: &[f64]) -> Mat<f64> {
        let m = 3 * self.n_branches;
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
    /// clamped: the leading block of K_U (Table 6's form, for either model).
    pub fn reduced(&self, k: &[f64]) -> Mat<f64> {
        let m = 3 * (self.n_branches - 1);
        self.stiffness(k).as_ref().submatrix(0, 0, m, m).to_owned()
    }

    /// Check a parameter vector: count, finiteness, positivity (uncoupled springs),
    /// symmetric positive definiteness (coupled matrix).
    pub fn check(&self, joint: &str, k: &[f64]) -> Result<(), JointError> {
        if k.len() != self.n_params() {
            return Err(JointError::ParameterCount {
                joint: joint.into(),
                model: self.kind,
                expected: self.n_params(),
                got: k.len(),
            });
        }
        match self.kind {
            JointModelKind::Uncoupled => {
                for (name, &v) in self.names.iter().zip(k) {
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
            JointModelKind::Coupled => {
                if let Some((i, &v)) = k.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                    return Err(JointError::NonPositiveSpring {
                        joint: joint.into(),
                        name: self.names[i].clone(),
                        value: v,
                    });
                }
                let Kc = coupled::matrix(self.n_branches, k);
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
pub fn convert(from: &JointModel, k: &[f64], to: &JointModel) -> Vec<f64> {
    let target = from.reduced(k);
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
