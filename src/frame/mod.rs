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
#[cfg(feature = "schema")]
pub mod schema;

pub use assembly::Structure;

/// The most load-vector entries (load cases x DOFs) a model may have: 2.5e8, 2 GB for F and
/// as much again for U, the solves' right-hand sides and results (a 4e5-DOF model with 600
/// cases). Above it the build refuses the model before allocating
/// ([`FrameError::TooManyLoadEntries`]) rather than aborting on the allocation.
pub const MAX_LOAD_ENTRIES: usize = 250_000_000;
pub use model::{Dof, DofLabel, Model};
pub use readout::Readout;

/// Errors in the frame model: ids, properties, geometry, supports, loads, singularity.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FrameError {
    /// Two items of one kind with the same id.
    #[error("duplicate {kind} id {id}")]
    DuplicateId {
        /// What kind of item (`node`, `section`, `element`, `joint`, `load case`, ...).
        kind: &'static str,
        /// The repeated id.
        id: String,
    },
    /// A reference to an id that the model does not define.
    #[error("{owner}: unknown {kind} id {id}")]
    UnknownId {
        /// The item holding the reference.
        owner: String,
        /// What kind of item the reference names.
        kind: &'static str,
        /// The unknown id.
        id: String,
    },
    /// A section property (E, G, A, Iy, Iz, J, a shear area, or Iy·Iz − Iyz²) that is zero,
    /// negative or not finite.
    #[error("section '{section}': {property} = {} must be positive and finite", crate::util::num(.value))]
    NonPositiveProperty {
        /// The section's id.
        section: String,
        /// The property's name.
        property: &'static str,
        /// The value (N/m² for E and G, m² for A and the shear areas, m⁴ for Iy, Iz and J, m⁸ for
        /// Iy·Iz − Iyz²).
        value: f64,
    },
    /// A value that must be positive and finite and is not.
    #[error("{what} = {} must be positive and finite", crate::util::num(.value))]
    NonPositiveValue {
        /// What the value is, and where.
        what: String,
        /// The value given.
        value: f64,
    },
    /// A value that is not finite.
    #[error("{what}: value {value} is not finite")]
    NonFinite {
        /// What the value is, and where.
        what: String,
        /// The value given.
        value: f64,
    },
    /// An element whose two end nodes are at the same point.
    #[error("element {element}: zero length (nodes {a} and {b} coincide)")]
    ZeroLength {
        /// The element's id.
        element: u64,
        /// Its first node.
        a: u64,
        /// Its second node.
        b: u64,
    },
    /// An element whose orientation vector is parallel to its axis, so that its local y and z axes
    /// are undefined.
    #[error("element {element}: orientation vector is parallel to the element axis")]
    OrientationParallel {
        /// The element's id.
        element: u64,
    },
    /// An element with both ends on one node.
    #[error("element {element}: both ends on node {node}")]
    SameNodes {
        /// The element's id.
        element: u64,
        /// The node.
        node: u64,
    },
    /// A DOF label at a flexible joint's node without the branch its rotation belongs to.
    #[error("{what}: {label} needs a branch (node {node} is a flexible joint)")]
    BranchRequired {
        /// Where the label was given (a load, sensor, ...).
        what: String,
        /// The label.
        label: String,
        /// The joint's node.
        node: u64,
    },
    /// A branch given in a DOF label at a node that is not a flexible joint.
    #[error("{what}: node {node} is not a flexible joint, a branch ({branch}) is not allowed")]
    BranchNotAllowed {
        /// Where the label was given.
        what: String,
        /// The node.
        node: u64,
        /// The branch element given.
        branch: u64,
    },
    /// A branch in a DOF label that is not a branch of the joint at that node.
    #[error("{what}: element {branch} is not a branch of the joint at node {node}")]
    NotABranch {
        /// Where the label was given.
        what: String,
        /// The joint's node.
        node: u64,
        /// The element given as the branch.
        branch: u64,
    },
    /// A model without nodes.
    #[error("the model has no nodes")]
    Empty,
    /// A model file whose `format` is not the supported one.
    #[error("model format '{found}' is not supported (expected '{expected}')")]
    Format {
        /// The format given.
        found: String,
        /// The format expected.
        expected: &'static str,
    },
    /// A DOF that nothing restrains: the stiffness matrix K is singular there.
    #[error("mechanism: {label} is unrestrained (the stiffness matrix is singular there)")]
    Mechanism {
        /// The DOF's label, written out.
        label: String,
        /// The DOF's node.
        node: u64,
        /// The branch of a joint rotation; None for a node DOF.
        branch: Option<u64>,
        /// Which of the six DOFs.
        dof: model::Dof,
    },
    /// A sensor set name the model does not define.
    #[error("unknown sensor set '{name}' (model has: {known})")]
    UnknownSensorSet {
        /// The name asked for.
        name: String,
        /// The model's sensor sets, listed.
        known: String,
    },
    /// A load case name that the readings CSV could not carry.
    #[error("load case name {name:?} {reason}: the readings CSV could not carry it (rename the load case)")]
    BadCaseName {
        /// The load case's name.
        name: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A fixed (supported) DOF used where only a free DOF can be (measured, retained, ...).
    #[error("{label} is a fixed DOF and cannot be {role}")]
    FixedDof {
        /// The DOF's label.
        label: String,
        /// What it was to be.
        role: &'static str,
    },
    /// A node at the centre of a full joint (inside its rigid region, without DOFs) used as a node
    /// with DOFs.
    #[error("{what}: node {node} is the centre of the full joint '{joint}', inside its rigid region, and has no DOFs (use a branch's far node, or name a branch: a rotation or a load at a branch end is carried to its far node)")]
    InsideFullJoint {
        /// Where the node was given.
        what: String,
        /// The joint's centre node.
        node: u64,
        /// The full joint's id.
        joint: String,
    },
    /// A region length on a joint branch that is not positive or not shorter than the branch
    /// element.
    #[error("region length {length} m on branch {branch} of joint '{joint}' must be positive and shorter than the branch element ({member} m)")]
    RegionLength {
        /// The joint's id.
        joint: String,
        /// The branch element's id.
        branch: u64,
        /// The length given (m).
        length: f64,
        /// The branch element's length (m).
        member: f64,
    },
    /// A number of region lengths that is neither one nor one per branch.
    #[error("joint '{joint}': {given} region lengths for {branches} branches (give one for every branch, or one per branch)")]
    RegionLengthCount {
        /// The joint's id.
        joint: String,
        /// The number of lengths given.
        given: usize,
        /// The joint's number of branches.
        branches: usize,
    },
    /// A branch-end translation at a full joint's centre used where a single DOF is needed: it is
    /// the combination u_far + a × θ_far of the branch's far node.
    #[error("{what}: {label} is the translation of branch {branch}'s end at the centre of the full joint '{joint}' (node {node}), u_far + a × θ_far of its far node {far}, not one DOF: readings and loads there are read as that combination, but {what} needs one DOF (use the far node's translations)")]
    FullJointBranchTranslation {
        /// Where it was used.
        what: String,
        /// The full joint's centre node.
        node: u64,
        /// The branch element's id.
        branch: u64,
        /// The branch element's far node.
        far: u64,
        /// The full joint's id.
        joint: String,
        /// The DOF's label.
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
        /// The number of values given.
        given: usize,
        /// The number of identified parameters.
        identified: usize,
        /// The number of parameters of every joint together.
        every: usize,
    },
    /// [`Structure::check_parameters`]: not one parameter vector per joint.
    #[error("expected parameters for {joints} joint(s), got {given}")]
    JointParameterSets {
        /// The number of joints.
        joints: usize,
        /// The number of parameter vectors given.
        given: usize,
    },
    /// The model's load vectors would hold more than [`MAX_LOAD_ENTRIES`] numbers: every load
    /// case is a dense right-hand side (n_dofs long) of every solve.
    #[error(
        "the model has {cases} load cases on {dofs} DOFs: {cases} x {dofs} exceeds {} entries \
         (MAX_LOAD_ENTRIES; every case is a dense right-hand side of every solve, 8 bytes per entry): \
         fewer cases per model (split the model's load cases over several models, or ask a generated load \
         layout for fewer)",
        crate::util::num(MAX_LOAD_ENTRIES as f64)
    )]
    TooManyLoadEntries {
        /// The model's load cases.
        cases: usize,
        /// The structure's DOFs.
        dofs: usize,
    },
    /// A global DOF number beyond the structure's DOFs ([`crate::condense::condense`]).
    #[error("{role} DOF {dof} out of range (n_dofs = {n_dofs})")]
    DofOutOfRange {
        /// The DOF number given (0-based).
        dof: usize,
        /// The structure's number of DOFs.
        n_dofs: usize,
        /// What the DOF was to be (e.g. `retained`).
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
