//! A copy of a model with every joint switched to another joint model (paper section V's
//! comparison of the uncoupled and coupled models needs both on one mesh): the uncoupled
//! (Eq. 3) or coupled (Eq. 5) model, with the parameters converted by least squares on the
//! reduced joint stiffness ([`super::convert_parameters`]) unless given; the rigid-zone model
//! (docs/joint-models.md: the springs kept, a rigid zone on every branch); or the full joint
//! of each region ([`crate::frame::region::with_full_joints`]). Python's
//! `flexjoint.with_joint_model` and the CLI's `--joint-model` call this.

use super::JointError;
use crate::frame::assembly::member_length;
use crate::frame::model::{JointModelKind, Model};
use crate::frame::region::{with_full_joints, with_region_length};
use crate::frame::Structure;
use crate::identify::zone::ZONE_START;
use crate::Error;
use std::collections::HashMap;
use std::fmt;

/// The joint model [`with_joint_model`] switches every joint to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// The uncoupled, coupled or full model.
    Model(JointModelKind),
    /// The joint's own model and springs, with a rigid zone on every branch.
    RigidZone,
}

impl std::str::FromStr for Target {
    type Err = JointError;
    /// `uncoupled`, `coupled`, `full` or `rigid-zone`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "rigid-zone" {
            return Ok(Target::RigidZone);
        }
        s.parse()
            .map(Target::Model)
            .map_err(|_| JointError::UnknownTarget { name: s.into() })
    }
}

impl fmt::Display for Target {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Target::Model(k) => k.fmt(f),
            Target::RigidZone => f.write_str("rigid-zone"),
        }
    }
}

/// What [`with_joint_model`] writes into the joints besides their model: None gives nothing
/// for any joint; a list holds one entry per joint in the model's joint order (None: that
/// joint's own, converted, or the default).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Conversion {
    /// Each joint's parameters in the target model's order (the rigid-zone target: in the
    /// joint's own model's order, its start for the zone fit).
    pub parameters: Option<Vec<Option<Vec<f64>>>>,
    /// Each joint's zone lengths, one per branch (m; the rigid-zone target only); None:
    /// [`ZONE_START`] x each branch member's length.
    pub zone: Option<Vec<Option<Vec<f64>>>>,
    /// First end each joint's region this far from the joint node on every branch (one
    /// length, or one per branch: [`with_region_length`]), for a mesh whose branch elements
    /// are whole members.
    pub region_length: Option<Vec<f64>>,
}

/// A copy of `model` with every joint switched to `to` (see the module's doc). A joint that
/// is full already converts only to the full model; the parameters given replace the
/// converted ones; a joint whose model changes loses its rigid springs (the uncoupled model's),
/// one that keeps it keeps them; the rigid-zone target replaces any offsets by the zone. The copy is built before it is
/// returned, so every error of the result (a parameter count, a zone length) is named here.
///
/// # Errors
///
/// - Those of [`Structure::build`] on `model` and on the copy, of [`with_region_length`] and
///   of [`with_full_joints`].
/// - [`JointError::PerJointCount`] for a `parameters` or `zone` list (an empty one too) that
///   does not hold one entry per joint.
/// - [`JointError::ConversionArgument`] for a zone given to a target other than the
///   rigid-zone model.
/// - [`JointError::FullNotConverted`] for a full joint and a target other than the full one.
/// - [`JointError`]'s errors of [`super::convert_parameters`].
pub fn with_joint_model(model: &Model, to: Target, conv: &Conversion) -> Result<Model, Error> {
    Structure::build(model)?;
    let n = model.joints.len();
    for (field, list) in [("parameters", &conv.parameters), ("zone", &conv.zone)] {
        if let Some(list) = list.as_ref().filter(|l| l.len() != n) {
            return Err(JointError::PerJointCount {
                field,
                expected: n,
                got: list.len(),
            }
            .into());
        }
    }
    if to != Target::RigidZone && conv.zone.is_some() {
        return Err(JointError::ConversionArgument {
            target: to.to_string(),
            why: if to == Target::Model(JointModelKind::Full) {
                "a full joint's region is rigid out to its branches' far nodes; zone= does not apply"
            } else {
                "zone= gives rigid-zone lengths; switch to kind='rigid-zone' for a zone"
            },
        }
        .into());
    }
    let mut out = match &conv.region_length {
        Some(l) => with_region_length(model, None, l)?,
        None => model.clone(),
    };
    if to == Target::Model(JointModelKind::Full) {
        if out.joints.iter().any(|j| j.model != JointModelKind::Full) {
            out = with_full_joints(&out, None)?;
        }
    } else if let Some(j) = out.joints.iter().find(|j| j.model == JointModelKind::Full) {
        return Err(JointError::FullNotConverted {
            joint: j.id.clone(),
            to: to.to_string(),
        }
        .into());
    }
    let given = |list: &Option<Vec<Option<Vec<f64>>>>, j: usize| list.as_ref().and_then(|l| l[j].clone());
    match to {
        Target::RigidZone => {
            let xyz: HashMap<u64, [f64; 3]> = out.nodes.iter().map(|n| (n.id, n.xyz)).collect();
            let elements: HashMap<u64, &crate::frame::model::Element> =
                out.elements.iter().map(|e| (e.id, e)).collect();
            let zones: Vec<Vec<f64>> = (0..n)
                .map(|j| {
                    given(&conv.zone, j).unwrap_or_else(|| {
                        let branches = &out.joints[j].branches;
                        branches
                            .iter()
                            .map(|b| ZONE_START * member_length(&xyz, elements[b]))
                            .collect()
                    })
                })
                .collect();
            for (j, (jt, zone)) in out.joints.iter_mut().zip(zones).enumerate() {
                jt.offsets.clear();
                jt.zone = zone;
                if let Some(k) = given(&conv.parameters, j) {
                    jt.parameters = k;
                }
            }
        }
        Target::Model(kind) => {
            for (j, jt) in out.joints.iter_mut().enumerate() {
                let changed = jt.model != kind;
                if let Some(k) = given(&conv.parameters, j) {
                    jt.parameters = k;
                } else if changed {
                    jt.parameters =
                        super::convert_parameters(&jt.id, jt.model, jt.branches.len(), &jt.parameters, kind)?;
                }
                // Rigid springs are the uncoupled model's: kept where the model stays.
                if changed {
                    jt.rigid.clear();
                }
                jt.model = kind;
            }
        }
    }
    Structure::build(&out)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::examples::cube::cube;

    #[test]
    fn the_targets_read_and_print_as_the_bindings_spell_them() {
        for name in ["uncoupled", "coupled", "full", "rigid-zone"] {
            assert_eq!(name.parse::<Target>().unwrap().to_string(), name);
        }
        assert_eq!(
            "zone".parse::<Target>(),
            Err(JointError::UnknownTarget { name: "zone".into() })
        );
    }

    /// The default zone is ZONE_START of each branch member (the cube's members are 1 m),
    /// the springs kept; given parameters are written as the zone fit's start.
    #[test]
    fn the_rigid_zone_starts_at_a_quarter_of_each_member() {
        let m = cube();
        let z = with_joint_model(&m, Target::RigidZone, &Conversion::default()).unwrap();
        let xyz: HashMap<u64, [f64; 3]> = m.nodes.iter().map(|n| (n.id, n.xyz)).collect();
        for b in &m.joints[0].branches {
            let el = m.elements.iter().find(|e| e.id == *b).unwrap();
            let i = m.joints[0].branches.iter().position(|x| x == b).unwrap();
            assert_eq!(z.joints[0].zone[i], ZONE_START * member_length(&xyz, el));
        }
        assert_eq!(z.joints[0].parameters, m.joints[0].parameters);
        let k: Vec<f64> = (1..=9).map(|i| 1e4 * i as f64).collect();
        let conv = Conversion {
            parameters: Some(vec![Some(k.clone())]),
            ..Default::default()
        };
        assert_eq!(
            with_joint_model(&m, Target::RigidZone, &conv).unwrap().joints[0].parameters,
            k
        );
    }

    #[test]
    fn a_list_that_is_not_one_per_joint_is_named() {
        let conv = Conversion {
            zone: Some(vec![None, None]),
            ..Default::default()
        };
        let e = with_joint_model(&cube(), Target::RigidZone, &conv).unwrap_err();
        assert!(
            matches!(
                e,
                Error::Joint(JointError::PerJointCount {
                    field: "zone",
                    expected: 1,
                    got: 2
                })
            ),
            "{e}"
        );
    }

    /// An empty list is a list: not one per joint.
    #[test]
    fn an_empty_list_is_not_one_per_joint() {
        let empty = Conversion {
            parameters: Some(vec![]),
            ..Default::default()
        };
        let e = with_joint_model(&cube(), Target::Model(JointModelKind::Coupled), &empty).unwrap_err();
        assert!(
            matches!(e, Error::Joint(JointError::PerJointCount { got: 0, .. })),
            "{e}"
        );
    }

    /// A joint that keeps its model keeps its rigid springs (and its parameters, which
    /// exclude them); a change of model drops them with the conversion.
    #[test]
    fn rigid_springs_stay_where_the_model_stays() {
        let mut m = cube();
        m.joints[0].rigid = vec!["kx12".into()];
        m.joints[0].parameters.remove(0);
        let same = with_joint_model(&m, Target::Model(JointModelKind::Uncoupled), &Conversion::default()).unwrap();
        assert_eq!(same.joints[0], m.joints[0]);
    }
}
