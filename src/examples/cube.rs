//! The paper's cube (section VI-A, Fig. 3, Table 1): eight nodes, twelve 0.2 m members,
//! node 1 clamped, a 3-branch uncoupled joint at node 7 with all nine springs 1e4 N·m.

use super::joint_sensor_sets;
use crate::frame::model::*;
use crate::simulate::{joint_load_cases, Layout};

/// The cube model: geometry, section, the clamp at node 1, joint J7 (nine springs of 1e4 N·m/rad),
/// 20 seeded load cases at and away from the joint (`Layout::Both`) and the joint's sensor sets.
///
/// # Panics
///
/// If [`joint_load_cases`] refuses the built model (no joint `J7`, or a branch that is not
/// one of its elements); the model built here always has both, and the load options are
/// valid constants, so this does not happen.
pub fn cube() -> Model {
    let mut m = Model::new("cube");
    m.description = "Cube frame of the paper's section VI-A: 0.2 m members, node 1 clamped, \
        3-branch flexible joint at node 7 (branches: element 6 (6-7), element 7 (7-8), element 11 (3-7))."
        .into();
    let a = 0.2;
    let xyz = [[0.0, 0.0], [a, 0.0], [a, a], [0.0, a]];
    for (lvl, z) in [0.0, a].iter().enumerate() {
        for (i, p) in xyz.iter().enumerate() {
            m.nodes.push(Node {
                id: (4 * lvl + i + 1) as u64,
                xyz: [p[0], p[1], *z],
            });
        }
    }
    m.sections.push(Section {
        id: "table1".into(),
        E: 200e9,
        G: 80e9,
        A: 4.0e-4,
        Iy: 1.333e-8,
        Iz: 1.333e-8,
        Iyz: 0.0,
        J: 0.4e-8,
        Asy: None,
        Asz: None,
    });
    let conn = [
        (1, 2),
        (2, 3),
        (3, 4),
        (4, 1),
        (5, 6),
        (6, 7),
        (7, 8),
        (8, 5),
        (1, 5),
        (2, 6),
        (3, 7),
        (4, 8),
    ];
    for (i, &(p, q)) in conn.iter().enumerate() {
        let vertical = i >= 8;
        m.elements.push(Element {
            id: i as u64 + 1,
            nodes: [p, q],
            section: "table1".into(),
            orientation: Some(if vertical { [1.0, 0.0, 0.0] } else { [0.0, 0.0, 1.0] }),
        });
    }
    m.supports.push(Support {
        node: 1,
        fixed: Dof::ALL.to_vec(),
        springs: vec![],
    });
    m.joints.push(JointSpec {
        id: "J7".into(),
        node: 7,
        branches: vec![6, 7, 11],
        model: JointModelKind::Uncoupled,
        parameters: vec![1.0e4; 9],
        rigid: vec![],
        offsets: vec![],
        kt: vec![],
        zone: vec![],
        known: false,
    });
    // Section VI: "the loads consist of forces and/or moments that are applied to the nodes
    // corresponding to the ends of the beams that are attached to the joint": both ends of
    // the three branch members (at the joint and at nodes 6, 8, 3).
    m.load_cases = joint_load_cases(&m, "J7", Layout::Both, 20, 100.0, 10.0, 1).expect("J7 is the cube's joint");
    m.sensors = joint_sensor_sets(7, &[6, 7, 11], &[6, 8, 3]);
    m
}
