//! The frame: model description ([`model`]), the 12-DOF element ([`element`]), and the
//! validated, numbered, assembled structure ([`assembly`]) that every later step uses.
//!
//! A cantilever of two elements, clamped at node 1 and loaded by P at its tip: the
//! Euler-Bernoulli closed forms (exact for the element's cubic shape functions under end
//! loads) are the tip deflection P L³/(3 E I) and rotation P L²/(2 E I):
//!
//! ```
//! use flexjoint::{analysis, io, Dof, DofLabel, Structure};
//!
//! let json = r#"{"format": "flexjoint.model/1",
//!   "nodes": [{"id": 1, "xyz": [0, 0, 0]}, {"id": 2, "xyz": [0.5, 0, 0]}, {"id": 3, "xyz": [1, 0, 0]}],
//!   "sections": [{"id": "s", "E": 2e11, "G": 8e10, "A": 1e-3, "Iy": 2e-7, "Iz": 3e-7, "J": 4e-7}],
//!   "elements": [{"id": 1, "nodes": [1, 2], "section": "s"}, {"id": 2, "nodes": [2, 3], "section": "s"}],
//!   "supports": [{"node": 1, "fixed": ["ux", "uy", "uz", "rx", "ry", "rz"]}],
//!   "load_cases": [{"name": "tip", "loads": [{"node": 3, "dof": "uz", "value": -1000}]}]}"#;
//! let s = Structure::build(&io::model_from_json(json, "cantilever")?)?;
//! let U = analysis::solve(&s, &s.nominal_parameters())?.U;
//! let at = |dof| s.dof_of("tip", &DofLabel { node: 3, branch: None, dof }).map(|g| U[(g, 0)]);
//! let (P, L, EI): (f64, f64, f64) = (-1000.0, 1.0, 2e11 * 2e-7); // bending in x-z: about local y
//! assert!((at(Dof::Uz)? - P * L.powi(3) / (3.0 * EI)).abs() < 1e-9 * (P / EI).abs());
//! // a downward tip load turns the tip about +y (right-hand rule): θy = −P L² / (2 E I)
//! assert!((at(Dof::Ry)? + P * L.powi(2) / (2.0 * EI)).abs() < 1e-9 * (P / EI).abs());
//! # Ok::<(), flexjoint::Error>(())
//! ```

pub mod assembly;
// The phases of `Structure::build` (validation, numbering, assembly).
mod build;
pub mod element;
pub mod model;
pub mod readout;
pub mod region;

pub use assembly::Structure;
pub use model::{Dof, DofLabel, Model};
pub use readout::Readout;

/// Errors in the frame model: ids, properties, geometry, supports, loads, singularity.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FrameError {
    #[error("duplicate {kind} id {id}")]
    DuplicateId { kind: &'static str, id: String },
    #[error("{owner}: unknown {kind} id {id}")]
    UnknownId {
        owner: String,
        kind: &'static str,
        id: String,
    },
    #[error("section '{section}': {property} = {} must be positive and finite", crate::util::num(.value))]
    NonPositiveProperty {
        section: String,
        property: &'static str,
        value: f64,
    },
    #[error("{what} = {} must be positive and finite", crate::util::num(.value))]
    NonPositiveValue { what: String, value: f64 },
    #[error("{what}: value {value} is not finite")]
    NonFinite { what: String, value: f64 },
    #[error("element {element}: zero length (nodes {a} and {b} coincide)")]
    ZeroLength { element: u64, a: u64, b: u64 },
    #[error("element {element}: orientation vector is parallel to the element axis")]
    OrientationParallel { element: u64 },
    #[error("element {element}: both ends on node {node}")]
    SameNodes { element: u64, node: u64 },
    #[error("{what}: {label} needs a branch (node {node} is a flexible joint)")]
    BranchRequired { what: String, label: String, node: u64 },
    #[error("{what}: node {node} is not a flexible joint, a branch ({branch}) is not allowed")]
    BranchNotAllowed { what: String, node: u64, branch: u64 },
    #[error("{what}: element {branch} is not a branch of the joint at node {node}")]
    NotABranch { what: String, node: u64, branch: u64 },
    #[error("the model has no nodes")]
    Empty,
    #[error("model format '{found}' is not supported (expected '{expected}')")]
    Format { found: String, expected: &'static str },
    #[error("mechanism: {label} is unrestrained (the stiffness matrix is singular there)")]
    Mechanism {
        label: String,
        node: u64,
        branch: Option<u64>,
        dof: model::Dof,
    },
    #[error("unknown sensor set '{name}' (model has: {known})")]
    UnknownSensorSet { name: String, known: String },
    #[error("load case name {name:?} {reason}: the readings CSV could not carry it (rename the load case)")]
    BadCaseName { name: String, reason: &'static str },
    #[error("{label} is a fixed DOF and cannot be {role}")]
    FixedDof { label: String, role: &'static str },
    #[error("{what}: node {node} is the centre of the full joint '{joint}', inside its rigid region, and has no DOFs (use a branch's far node, or name a branch: a rotation or a load at a branch end is carried to its far node)")]
    InsideFullJoint { what: String, node: u64, joint: String },
    #[error("region length {length} m on branch {branch} of joint '{joint}' must be positive and shorter than the branch element ({member} m)")]
    RegionLength {
        joint: String,
        branch: u64,
        length: f64,
        member: f64,
    },
    #[error("joint '{joint}': {given} region lengths for {branches} branches (give one for every branch, or one per branch)")]
    RegionLengthCount {
        joint: String,
        given: usize,
        branches: usize,
    },
    #[error("{what}: {label} is the translation of branch {branch}'s end at the centre of the full joint '{joint}' (node {node}), u_far + a × θ_far of its far node {far}, not one DOF: readings and loads there are read as that combination, but {what} needs one DOF (use the far node's translations)")]
    FullJointBranchTranslation {
        what: String,
        node: u64,
        branch: u64,
        far: u64,
        joint: String,
        label: String,
    },
    /// [`Structure::parameters_from_flat`]: a length that is neither the identified
    /// parameters' nor every joint's.
    #[error(
        "a flat parameter vector of {given} values; expected {identified} (the identified parameters, in the \
         order of an estimate's names){}",
        or_every(*identified, *every)
    )]
    FlatParameterCount {
        given: usize,
        identified: usize,
        every: usize,
    },
    /// [`Structure::check_parameters`]: not one parameter vector per joint.
    #[error("expected parameters for {joints} joint(s), got {given}")]
    JointParameterSets { joints: usize, given: usize },
    /// A global DOF number beyond the structure's DOFs ([`crate::condense::condense`]).
    #[error("{role} DOF {dof} out of range (n_dofs = {n_dofs})")]
    DofOutOfRange {
        dof: usize,
        n_dofs: usize,
        role: &'static str,
    },
}

/// The second length [`FrameError::FlatParameterCount`] accepts, when it differs.
fn or_every(identified: usize, every: usize) -> String {
    if every != identified {
        format!(" or {every} (every joint's, in joint order)")
    } else {
        String::new()
    }
}

impl FrameError {
    /// The error for element `e` (nodes `nodes`) whose local axes could not be built.
    pub fn from_axes(err: element::AxesError, e: u64, nodes: [u64; 2]) -> FrameError {
        match err {
            element::AxesError::ZeroLength => FrameError::ZeroLength {
                element: e,
                a: nodes[0],
                b: nodes[1],
            },
            element::AxesError::OrientationParallel => FrameError::OrientationParallel { element: e },
        }
    }
}
