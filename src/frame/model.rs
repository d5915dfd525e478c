//! The frame model as the user writes it: nodes, sections, elements, supports, joints,
//! load cases and sensor sets. These types are also the JSON model format
//! (`flexjoint.model/1`, see docs/model-format.md); validation happens in [`crate::frame::assembly`].
#![allow(non_snake_case)]

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

/// The model-file format tag this version reads and writes.
pub const MODEL_FORMAT: &str = "flexjoint.model/1";

/// One of the six DOFs of a node, in the order ux, uy, uz, rx, ry, rz.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "lowercase")]
pub enum Dof {
    /// Translation along global x (m).
    Ux,
    /// Translation along global y (m).
    Uy,
    /// Translation along global z (m).
    Uz,
    /// Rotation about global x (rad).
    Rx,
    /// Rotation about global y (rad).
    Ry,
    /// Rotation about global z (rad).
    Rz,
}

impl Dof {
    /// The six DOFs in index order.
    pub const ALL: [Dof; 6] = [Dof::Ux, Dof::Uy, Dof::Uz, Dof::Rx, Dof::Ry, Dof::Rz];

    /// 0..6 in the order ux, uy, uz, rx, ry, rz.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The DOF with index 0..6; `None` for any other index.
    pub fn from_index(i: usize) -> Option<Dof> {
        Dof::ALL.get(i).copied()
    }

    /// Whether this is a rotation (rx, ry, rz) rather than a translation.
    pub fn is_rotation(self) -> bool {
        self.index() >= 3
    }

    /// The DOF's name as the model format and the readings CSV write it (`ux` ... `rz`).
    pub fn name(self) -> &'static str {
        ["ux", "uy", "uz", "rx", "ry", "rz"][self.index()]
    }

    /// The DOF named `s` (trimmed, case-insensitive); `None` for anything else.
    pub fn parse(s: &str) -> Option<Dof> {
        Dof::ALL
            .iter()
            .copied()
            .find(|d| d.name() == s.trim().to_ascii_lowercase())
    }
}

impl fmt::Display for Dof {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A DOF as a user names it: node, DOF, and for a rotation at a flexible joint the
/// branch element whose end rotation is meant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
// The reader ignores unknown keys in a DOF label (serde has no deny_unknown_fields here, and
// adding it would change what loads); the format defines none, so the schema rejects them:
// a misspelt `branch` is then caught by a validator instead of silently read as absent.
#[cfg_attr(feature = "schema", schemars(deny_unknown_fields))]
pub struct DofLabel {
    /// The node's id.
    pub node: u64,
    /// The branch element whose end rotation is meant: required for a rotation at a flexible
    /// joint; None (absent) at any other node and for a joint's translations, which its
    /// branches share.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub branch: Option<u64>,
    /// Which of the node's six DOFs.
    pub dof: Dof,
}

impl fmt::Display for DofLabel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.branch {
            Some(b) => write!(f, "node {} branch {} {}", self.node, b, self.dof),
            None => write!(f, "node {} {}", self.node, self.dof),
        }
    }
}

/// A node of the frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Node {
    /// The node's id (unique among nodes).
    pub id: u64,
    /// The node's position in global coordinates (m).
    pub xyz: [f64; 3],
}

/// Cross-section and material. `Iy`, `Iz`, `Iyz` are about the element's local axes
/// (Iy = ∫z² dA, Iz = ∫y² dA, Iyz = ∫yz dA); with `Iyz != 0` the element bends about the
/// principal axes of that tensor. Shear areas `Asy`, `Asz` (along the principal axes)
/// switch the element to Timoshenko theory; absent means Euler-Bernoulli.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Section {
    /// The section's id, referenced by elements.
    pub id: String,
    /// Young's modulus E (N/m²), positive.
    #[cfg_attr(feature = "schema", schemars(extend("exclusiveMinimum" = 0)))]
    pub E: f64,
    /// Shear modulus G (N/m²), positive.
    #[cfg_attr(feature = "schema", schemars(extend("exclusiveMinimum" = 0)))]
    pub G: f64,
    /// Cross-section area A (m²), positive.
    #[cfg_attr(feature = "schema", schemars(extend("exclusiveMinimum" = 0)))]
    pub A: f64,
    /// Second moment of area Iy = ∫z² dA about the local y axis (m⁴), positive.
    #[cfg_attr(feature = "schema", schemars(extend("exclusiveMinimum" = 0)))]
    pub Iy: f64,
    /// Second moment of area Iz = ∫y² dA about the local z axis (m⁴), positive.
    #[cfg_attr(feature = "schema", schemars(extend("exclusiveMinimum" = 0)))]
    pub Iz: f64,
    /// Product of inertia Iyz = ∫yz dA (m⁴); 0 (the default) when y and z are principal axes.
    /// Iy·Iz − Iyz² must be positive.
    #[serde(default)]
    pub Iyz: f64,
    /// Torsion constant J (m⁴), positive.
    #[cfg_attr(feature = "schema", schemars(extend("exclusiveMinimum" = 0)))]
    pub J: f64,
    /// Shear area A_sy for shear along local y (the first principal axis) (m²), positive;
    /// present: Timoshenko in that plane; None (absent): no shear deformation in that plane
    /// (Euler-Bernoulli).
    #[cfg_attr(feature = "schema", schemars(extend("exclusiveMinimum" = 0)))]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub Asy: Option<f64>,
    /// Shear area A_sz for shear along local z (the second principal axis) (m²), positive;
    /// present: Timoshenko in that plane; None (absent): no shear deformation in that plane
    /// (Euler-Bernoulli).
    #[cfg_attr(feature = "schema", schemars(extend("exclusiveMinimum" = 0)))]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub Asz: Option<f64>,
}

/// A 2-node space-frame element. `orientation` is a vector in the local x-z plane
/// (OpenSees' `vecxz`): local y = orientation x local x. Default: global Z, or global X
/// for an element parallel to Z.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Element {
    /// The element's id (unique among elements).
    pub id: u64,
    /// The element's end nodes [i, j]; local x runs from i to j.
    pub nodes: [u64; 2],
    /// The id of the element's section.
    pub section: String,
    /// A vector in the local x-z plane (global axes), not zero; None (absent): global Z, or
    /// global X for an element parallel to Z.
    #[cfg_attr(feature = "schema", schemars(extend("not" = {"const": [0.0, 0.0, 0.0]})))]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<[f64; 3]>,
}

/// A linear spring to ground on one DOF.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct GroundSpring {
    /// The DOF the spring acts on.
    pub dof: Dof,
    /// The spring's stiffness (N/m for a translation, N·m/rad for a rotation), positive.
    #[cfg_attr(feature = "schema", schemars(extend("exclusiveMinimum" = 0)))]
    pub k: f64,
}

/// Support at a node: fixed DOFs and springs to ground. At a flexible joint, a fixed or
/// sprung rotation acts on every branch's rotation (a support holds the whole joint).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Support {
    /// The supported node.
    pub node: u64,
    /// The DOFs held fixed, each once (none by default).
    #[serde(default)]
    #[cfg_attr(feature = "schema", schemars(extend("uniqueItems" = true)))]
    pub fixed: Vec<Dof>,
    /// Springs to ground at the node (none by default).
    #[serde(default)]
    pub springs: Vec<GroundSpring>,
}

/// Which joint model a flexible joint uses (paper section II).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum JointModelKind {
    /// The paper's uncoupled model (section II-A): 3·C(n,2) torsional springs, each on the
    /// difference of one rotation component of two branches.
    Uncoupled,
    /// The paper's coupled model (section II-B): a symmetric (3n−3) x (3n−3) stiffness on the
    /// branch rotations relative to the last branch.
    Coupled,
    /// Beyond the paper: one 6(n−1) x 6(n−1) matrix on all six relative DOFs of the
    /// branches' far nodes, the branch elements rigid ([`crate::joint::full`]).
    Full,
}

impl JointModelKind {
    /// Every joint model, in the order the documentation lists them.
    pub const ALL: [JointModelKind; 3] = [JointModelKind::Uncoupled, JointModelKind::Coupled, JointModelKind::Full];
}

impl std::str::FromStr for JointModelKind {
    type Err = crate::joint::JointError;
    /// The model's name as the model format and the bindings spell it (`uncoupled`,
    /// `coupled`, `full`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        JointModelKind::ALL
            .into_iter()
            .find(|k| k.to_string() == s)
            .ok_or_else(|| crate::joint::JointError::UnknownModel { name: s.to_string() })
    }
}

impl fmt::Display for JointModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            JointModelKind::Uncoupled => "uncoupled",
            JointModelKind::Coupled => "coupled",
            JointModelKind::Full => "full",
        })
    }
}

/// A flexible joint at `node`, joining the ordered `branches` (element ids).
/// `parameters` are the nominal (true or initial) stiffnesses in the model's own order
/// (see [`crate::joint`]); `rigid` lists uncoupled springs (`"kx23"`) that are practically
/// rigid: the spring is removed and the two rotations are tied.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
// The rules across fields (which model allows which fields, the parameter count of each
// branch count) are not expressible per field; they are built from the joint models' own
// counts in crate::frame::schema.
#[cfg_attr(feature = "schema", schemars(transform = crate::frame::schema::joint_rules))]
pub struct JointSpec {
    /// The joint's id (unique among joints).
    pub id: String,
    /// The joint's node (its centre).
    pub node: u64,
    /// The branch element ids: every element attached to the node, each once, at least two;
    /// their order numbers the branches 1..n, which the joint's parameters refer to.
    #[cfg_attr(feature = "schema", schemars(length(min = 2), extend("uniqueItems" = true)))]
    pub branches: Vec<u64>,
    /// The joint model.
    pub model: JointModelKind,
    /// Nominal stiffnesses, one per parameter of the model in its order (N·m/rad for the
    /// rotational springs of the uncoupled and coupled models); the uncoupled springs are
    /// positive.
    pub parameters: Vec<f64>,
    /// Uncoupled springs (`"kx23"`) taken as rigid, each once (removed from `parameters`,
    /// their two rotations tied); empty: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[cfg_attr(
        feature = "schema",
        schemars(
            inner(regex(pattern = r"^k[xyz]([1-9][1-9]|[1-9][0-9]*_[1-9][0-9]*)$")),
            extend("uniqueItems" = true),
            !skip_serializing_if
        )
    )]
    pub rigid: Vec<String>,
    /// Rigid branch-end offsets (an effective rigid zone, beyond the paper's assumption 3):
    /// per branch, the vector e_b in global axes (m) from the joint centre to the start of the
    /// branch element's flexible part (its joint-side end, where the element now begins); the
    /// branch end moves as u + θ_b × e_b. Empty: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[cfg_attr(feature = "schema", schemars(!skip_serializing_if))]
    pub offsets: Vec<[f64; 3]>,
    /// Translational springs (global x, y, z; N/m) between the joint centre and each branch
    /// end (relaxes the paper's assumption 1, rigid in translation), positive. Empty: rigid.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[cfg_attr(
        feature = "schema",
        schemars(transform = crate::frame::schema::positive_triples, !skip_serializing_if)
    )]
    pub kt: Vec<[f64; 3]>,
    /// The rigid-zone joint model (docs/joint-models.md): per branch, the length (m) along
    /// the branch member's axis from the joint centre to the start of its flexible part; the
    /// zone is rigid, the springs act at its ends; each length at least 0 and below 0.9 x
    /// the member. Identified with the springs (unless the joint is `known`). Empty: no zone.
    /// Excludes `offsets` (a zone is an axial offset).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[cfg_attr(feature = "schema", schemars(inner(range(min = 0)), !skip_serializing_if))]
    pub zone: Vec<f64>,
    /// The parameters are known: used as given, not identified (a joint whose stiffness
    /// comes from elsewhere, or one the diagnosis added with its own effect parameters).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    #[cfg_attr(feature = "schema", schemars(!skip_serializing_if))]
    pub known: bool,
}

/// A nodal force or moment. At a flexible joint a moment needs the branch it acts on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Load {
    /// The loaded node.
    pub node: u64,
    /// The branch element a moment acts on: required for a moment at a flexible joint; None
    /// (absent) for a force and for a moment at any other node.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub branch: Option<u64>,
    /// The DOF loaded.
    pub dof: Dof,
    /// The force (N) on ux, uy, uz or the moment (N·m) on rx, ry, rz.
    pub value: f64,
}

/// A named load case: the loads applied together.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct LoadCase {
    /// The load case's name (unique; a readings CSV refers to it).
    pub name: String,
    /// The loads of the case.
    pub loads: Vec<Load>,
}

/// A 3-D frame FE model with flexible joints: the whole of a model file
/// (`flexjoint.model/1`, docs/model-format.md). SI units. `sensors` maps a sensor-set name
/// to the DOFs it measures.
///
/// The format's JSON Schema, generated from these types, checks structure, types, signs and
/// (for joints of up to 6 branches without rigid springs) parameter counts; cross-references
/// (ids, branches attached to the joint node), Iy·Iz − Iyz² > 0, geometry and positive
/// definiteness are checked by the loader only ([`crate::frame::assembly`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Model {
    /// The format tag: exactly `flexjoint.model/1` ([`MODEL_FORMAT`]).
    #[cfg_attr(feature = "schema", schemars(extend("const" = MODEL_FORMAT)))]
    pub format: String,
    /// The model's name.
    #[serde(default)]
    pub name: String,
    /// A free-text description; empty: none.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    // `!skip_serializing_if` (here and on every such field) only for the schema: schemars
    // leaves out the `default` of a field whose default value is not written; the reader's
    // default is worth stating.
    #[cfg_attr(feature = "schema", schemars(!skip_serializing_if))]
    pub description: String,
    /// The nodes (at least one).
    #[cfg_attr(feature = "schema", schemars(length(min = 1)))]
    pub nodes: Vec<Node>,
    /// The sections.
    pub sections: Vec<Section>,
    /// The elements.
    pub elements: Vec<Element>,
    /// The supports (none by default).
    #[serde(default)]
    pub supports: Vec<Support>,
    /// The flexible joints (none by default).
    #[serde(default)]
    pub joints: Vec<JointSpec>,
    /// The load cases.
    #[serde(default)]
    pub load_cases: Vec<LoadCase>,
    /// Sensor sets: name to the DOFs it measures.
    #[serde(default)]
    pub sensors: BTreeMap<String, Vec<DofLabel>>,
    /// Measurement model: a channel with a correction reads gain · u + bias in every load case.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[cfg_attr(feature = "schema", schemars(!skip_serializing_if))]
    pub sensor_corrections: Vec<SensorCorrection>,
}

fn one() -> f64 {
    1.0
}

/// One channel's calibration: the reading is `gain * u + bias` (u the model's response).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct SensorCorrection {
    /// The channel's node.
    pub node: u64,
    /// The branch element of a rotation at a flexible joint (required there); None (absent)
    /// at any other node and for a joint's translations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub branch: Option<u64>,
    /// The channel's DOF.
    pub dof: Dof,
    /// Gain (dimensionless, positive; 1 by default).
    #[cfg_attr(feature = "schema", schemars(extend("exclusiveMinimum" = 0)))]
    #[serde(default = "one")]
    pub gain: f64,
    /// Bias, in the reading's unit (m or rad; 0 by default).
    #[serde(default)]
    pub bias: f64,
}

impl SensorCorrection {
    /// The DOF label of the corrected channel.
    pub fn label(&self) -> DofLabel {
        DofLabel {
            node: self.node,
            branch: self.branch,
            dof: self.dof,
        }
    }
}

impl Element {
    /// The end node that is not `node`: a joint branch's far node when `node` is the
    /// joint's (an element's two end nodes are distinct in a valid model).
    pub fn far_end(&self, node: u64) -> u64 {
        if self.nodes[0] == node {
            self.nodes[1]
        } else {
            self.nodes[0]
        }
    }
}

impl Model {
    /// An empty model named `name`, in the current [`MODEL_FORMAT`].
    pub fn new(name: &str) -> Model {
        Model {
            format: MODEL_FORMAT.to_string(),
            name: name.to_string(),
            description: String::new(),
            nodes: vec![],
            sections: vec![],
            elements: vec![],
            supports: vec![],
            joints: vec![],
            load_cases: vec![],
            sensors: BTreeMap::new(),
            sensor_corrections: vec![],
        }
    }
}
