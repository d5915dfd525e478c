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
    #[error("joint '{joint}': both a rigid zone and offsets are given (a zone is an offset along each member axis; give one)")]
    ZoneAndOffsets { joint: String },
    #[error("node {node} carries more than one joint ('{first}' and '{second}')")]
    TwoJointsAtNode { node: u64, first: String, second: String },
    #[error("joint '{joint}': {count} branches is more than the {max} supported (a {model} joint of that size has {params} parameters)")]
    TooManyBranches {
        joint: String,
        count: usize,
        max: usize,
        model: JointModelKind,
        params: String,
    },
}

/// The largest joint accepted: every G_i is stored dense (3n x 3n), so a coupled joint costs
/// O(n⁴) memory (about 20 MB at n = 16). Welded car-body joints have 2 to 6 branches.
pub const MAX_BRANCHES: usize = 16;

/// Check a branch count against 2..=[`MAX_BRANCHES`] before anything is allocated.
pub fn check_branches(joint: &str, kind: JointModelKind, n: usize) -> Result<(), JointError> {
    if n < 2 {
        return Err(JointError::TooFewBranches {
            joint: joint.into(),
            count: n,
        });
    }
    if n > MAX_BRANCHES {
        return Err(JointError::TooManyBranches {
            joint: joint.into(),
            count: n,
            max: MAX_BRANCHES,
            model: kind,
            params: JointModel::count(kind, n).map_or("too many to count".into(), |c| c.to_string()),
        });
    }
    Ok(())
}

/// Parameter names of an n-branch joint without rigid pairs, without building any G_i.
pub fn parameter_names(joint: &str, kind: JointModelKind, n: usize) -> Result<Vec<String>, JointError> {
    check_branches(joint, kind, n)?;
    Ok(match kind {
        JointModelKind::Uncoupled => uncoupled::names(n),
        JointModelKind::Coupled => coupled::names(n),
    })
}

/// Check a parameter vector of an n-branch joint without rigid pairs: count, finiteness,
/// positivity (uncoupled), symmetric positive definiteness (coupled).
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
        JointModelKind::Coupled => {
            if let Some((i, &v)) = k.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(JointError::NonPositiveSpring {
                    joint: joint.into(),
                    name: names[i].clone(),
                    value: v,
                });
            }
            let Kc = coupled::matrix(n, k);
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
/// K_c itself; for the uncoupled one each spring k_cab adds k to (a,a), (b,b) and −k to
/// (a,b), (b,a) of component c, dropping the rows of branch n.
pub fn reduced_stiffness(joint: &str, kind: JointModelKind, n: usize, k: &[f64]) -> Result<Mat<f64>, JointError> {
    check_parameters(joint, kind, n, k)?;
    Ok(reduced_unchecked(kind, n, k))
}

fn reduced_unchecked(kind: JointModelKind, n: usize, k: &[f64]) -> Mat<f64> {
    let m = 3 * (n - 1);
    match kind {
        JointModelKind::Coupled => coupled::matrix(n, k),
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
pub fn convert_parameters(
    joint: &str,
    from: JointModelKind,
    n: usize,
    k: &[f64],
    to: JointModelKind,
) -> Result<Vec<f64>, JointError> {
    let target = reduced_stiffness(joint, from, n, k)?;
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
        check_branches(joint, kind, n)?;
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
        check_against(joint, self.kind, self.n_branches, &self.names, k)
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
