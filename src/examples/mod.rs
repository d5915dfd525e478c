//! Bundled example models, loadable by name: `cube` (paper section VI-A) and `car`
//! (a body-in-white stick model with the counts of section VI-B; see docs/car.md).

pub mod car;
pub mod cube;
pub mod lattice;

use crate::frame::model::{Dof, DofLabel, Model};
use std::collections::BTreeMap;

/// Names of the bundled examples.
pub const NAMES: [&str; 2] = ["cube", "car"];

/// A bundled example by name.
pub fn by_name(name: &str) -> Option<Model> {
    match name {
        "cube" => Some(cube::cube()),
        "car" => Some(car::car()),
        _ => None,
    }
}

/// Sensor sets `joint` (the joint's 3 translations and 3 rotations per branch) and
/// `away` (those plus all six DOFs of each far-end node).
pub fn joint_sensor_sets(node: u64, branches: &[u64], far: &[u64]) -> BTreeMap<String, Vec<DofLabel>> {
    let mut joint: Vec<DofLabel> = Dof::ALL[..3]
        .iter()
        .map(|&dof| DofLabel {
            node,
            branch: None,
            dof,
        })
        .collect();
    for &b in branches {
        joint.extend(Dof::ALL[3..].iter().map(|&dof| DofLabel {
            node,
            branch: Some(b),
            dof,
        }));
    }
    let mut away = joint.clone();
    for &f in far {
        away.extend(Dof::ALL.iter().map(|&dof| DofLabel {
            node: f,
            branch: None,
            dof,
        }));
    }
    BTreeMap::from([("joint".to_string(), joint), ("away".to_string(), away)])
}
