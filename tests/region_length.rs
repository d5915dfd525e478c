//! `region_length` (issue 24 item 1): a joint's region ends at a given distance from the
//! joint node on each branch, an interface node inserted there and the branch element split.
//! Splitting a prismatic beam element at an interior node leaves every nodal displacement of a
//! nodally loaded frame unchanged (the cubic Hermite element is exact there), so the split
//! model equals the original; and a model of whole members with the region length gives the
//! full joint of the model meshed with the interface node already.
#![allow(non_snake_case)]

use flexjoint::analysis::solve;
use flexjoint::examples;
use flexjoint::frame::model::{Dof, DofLabel, Model};
use flexjoint::frame::region::{with_full_joints, with_region_length};
use flexjoint::frame::FrameError;
use flexjoint::{Error, Structure};

fn displacement(m: &Model, node: u64, dof: Dof, case: usize) -> f64 {
    let s = Structure::build(m).unwrap();
    let U = solve(&s, &s.nominal_parameters()).unwrap().U;
    let g = s
        .dof_of(
            "t",
            &DofLabel {
                node,
                branch: None,
                dof,
            },
        )
        .unwrap();
    U[(g, case)]
}

#[test]
fn splitting_the_branches_leaves_the_cube_unchanged() {
    let cube = examples::cube::cube();
    let split = with_region_length(&cube, None, &[0.1]).unwrap();
    assert_eq!(split.nodes.len(), cube.nodes.len() + 3);
    assert_eq!(split.elements.len(), cube.elements.len() + 3);
    assert_eq!(split.joints[0].branches, cube.joints[0].branches);
    // Each new node lies 0.1 m from the joint along its branch.
    let xyz = |m: &Model, id: u64| m.nodes.iter().find(|n| n.id == id).unwrap().xyz;
    let x0 = xyz(&split, 7);
    for &b in &split.joints[0].branches {
        let e = split.elements.iter().find(|e| e.id == b).unwrap();
        let n = if e.nodes[0] == 7 { e.nodes[1] } else { e.nodes[0] };
        let x = xyz(&split, n);
        let d = ((x[0] - x0[0]).powi(2) + (x[1] - x0[1]).powi(2) + (x[2] - x0[2]).powi(2)).sqrt();
        assert!((d - 0.1).abs() < 1e-12, "branch {b}: {d}");
    }
    let (a, b) = (Structure::build(&cube).unwrap(), Structure::build(&split).unwrap());
    let (Ua, Ub) = (
        solve(&a, &a.nominal_parameters()).unwrap().U,
        solve(&b, &b.nominal_parameters()).unwrap().U,
    );
    let scale = Ua.norm_max();
    let mut compared = 0;
    for g in 0..a.n_dofs() {
        let h = b.dof_of("t", &a.labels()[g]).unwrap();
        for c in 0..a.n_cases() {
            assert!((Ua[(g, c)] - Ub[(h, c)]).abs() <= 1e-10 * scale, "{}", a.labels()[g]);
            compared += 1;
        }
    }
    assert!(compared > 100);
}

/// A T of square tubes: `interface` true meshes the region's edge (0.16, 0.16, 0.14 m from
/// the centre) as nodes 11, 21, 31; false gives each arm as one whole member.
fn tee(interface: bool) -> Model {
    let node = |id: u64, x: f64, y: f64| serde_json::json!({"id": id, "xyz": [x, y, 0.0]});
    let el = |id: u64, a: u64, b: u64| serde_json::json!({"id": id, "nodes": [a, b], "section": "t", "orientation": [0.0, 0.0, 1.0]});
    let (nodes, elements) = if interface {
        (
            vec![
                node(1, 0.0, 0.0),
                node(11, -0.16, 0.0),
                node(13, -0.5, 0.0),
                node(21, 0.16, 0.0),
                node(23, 0.5, 0.0),
                node(31, 0.0, 0.14),
                node(33, 0.0, 0.6),
            ],
            vec![
                el(11, 1, 11),
                el(12, 11, 13),
                el(21, 1, 21),
                el(22, 21, 23),
                el(31, 1, 31),
                el(32, 31, 33),
            ],
        )
    } else {
        (
            vec![
                node(1, 0.0, 0.0),
                node(13, -0.5, 0.0),
                node(23, 0.5, 0.0),
                node(33, 0.0, 0.6),
            ],
            vec![el(11, 1, 13), el(21, 1, 23), el(31, 1, 33)],
        )
    };
    let text = serde_json::json!({
        "format": "flexjoint.model/1", "name": "tee", "nodes": nodes,
        "sections": [{"id": "t", "E": 2.1e11, "G": 8.08e10, "A": 9.24e-4, "Iy": 9.13e-7, "Iz": 9.13e-7, "J": 1.37e-6}],
        "elements": elements,
        "supports": [{"node": 13, "fixed": ["ux", "uy", "uz", "rx", "ry", "rz"]}],
        "joints": [{"id": "J1", "node": 1, "branches": [11, 21, 31], "model": "uncoupled", "parameters": vec![1e5; 9]}],
        "load_cases": [{"name": "c", "loads": [{"node": 23, "dof": "uy", "value": 300.0},
                                              {"node": 33, "dof": "ux", "value": -200.0},
                                              {"node": 33, "dof": "rz", "value": 20.0}]}],
        "sensors": {},
    })
    .to_string();
    flexjoint::io::model_from_json(&text, "tee").unwrap()
}

#[test]
fn whole_members_with_a_region_length_give_the_meshed_full_joint() {
    let meshed = with_full_joints(&tee(true), None).unwrap();
    let coarse = with_region_length(&tee(false), Some("J1"), &[0.16, 0.16, 0.14]).unwrap();
    let coarse = with_full_joints(&coarse, None).unwrap();
    let (ka, kb) = (&meshed.joints[0].parameters, &coarse.joints[0].parameters);
    let kmax = ka.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (i, (a, b)) in ka.iter().zip(kb).enumerate() {
        assert!((a - b).abs() <= 1e-9 * kmax, "K_f parameter {i}: {a} vs {b}");
    }
    for (node, dof) in [(23, Dof::Uy), (33, Dof::Ux), (33, Dof::Rz), (23, Dof::Rz)] {
        let (a, b) = (displacement(&meshed, node, dof, 0), displacement(&coarse, node, dof, 0));
        assert!(
            (a - b).abs() <= 1e-9 * a.abs().max(1e-12),
            "node {node} {dof}: {a} vs {b}"
        );
    }
}

#[test]
fn bad_region_lengths_are_named_errors() {
    let m = tee(false);
    for l in [0.0, -0.1, 0.5, 0.7, f64::NAN, f64::INFINITY] {
        let e = with_region_length(&m, None, &[l]).unwrap_err();
        assert!(
            matches!(e, Error::Frame(FrameError::RegionLength { branch: 11, .. })),
            "{l}: {e}"
        );
    }
    // Per branch: 0.65 m is beyond branch 31 (0.6 m), which is named.
    let e = with_region_length(&m, None, &[0.1, 0.1, 0.65]).unwrap_err();
    assert!(
        matches!(e, Error::Frame(FrameError::RegionLength { branch: 31, .. })),
        "{e}"
    );
    assert!(e.to_string().contains("shorter than the branch element (0.6"), "{e}");
    assert!(matches!(
        with_region_length(&m, None, &[0.1, 0.1]).unwrap_err(),
        Error::Frame(FrameError::RegionLengthCount {
            given: 2,
            branches: 3,
            ..
        })
    ));
    assert!(matches!(
        with_region_length(&m, Some("J9"), &[0.1]).unwrap_err(),
        Error::Frame(FrameError::UnknownId { kind: "joint", .. })
    ));
}

#[test]
fn a_member_between_two_joints_is_split_at_both_ends() {
    // The car with every node of three or more members a joint: many members join two joints.
    use flexjoint::joint::select::{with_joints, Selection};
    let many = with_joints(&examples::by_name("car").unwrap(), &Selection::All, None).unwrap();
    let joint_nodes: Vec<u64> = many.joints.iter().map(|j| j.node).collect();
    let shared: Vec<u64> = many
        .elements
        .iter()
        .filter(|e| e.nodes.iter().all(|n| joint_nodes.contains(n)))
        .map(|e| e.id)
        .collect();
    assert!(!shared.is_empty());
    let split = with_region_length(&many, None, &[0.05]).unwrap();
    // Every branch of every joint ends at its joint's node, and each shared member is three
    // elements now (two regions and the part between).
    for j in &split.joints {
        for b in &j.branches {
            let e = split.elements.iter().find(|e| e.id == *b).unwrap();
            assert!(e.nodes.contains(&j.node), "joint {} branch {b}", j.id);
        }
    }
    let added: usize = many.joints.iter().map(|j| j.branches.len()).sum();
    assert_eq!(split.elements.len(), many.elements.len() + added);
    // Splitting a nodally loaded prismatic element leaves the nodal displacements unchanged
    // (the cubic Hermite element is exact at the new node), so the car's own nodes move as
    // before, with the joints' nominal springs: to 1e-7 relative, since the 0.05 m pieces
    // raise K's condition number by about (L / 0.05 m)³ ~ 1e4 for the car's 1 m members.
    for &(node, dof) in &[(joint_nodes[0], Dof::Ux), (shared_far_node(&many), Dof::Uz)] {
        let (a, b) = (displacement(&many, node, dof, 0), displacement(&split, node, dof, 0));
        assert!(
            (a - b).abs() <= 1e-7 * a.abs().max(1e-12),
            "node {node} {dof}: {a} vs {b}"
        );
    }
}

/// A node of the car that is not a joint and not supported.
fn shared_far_node(m: &Model) -> u64 {
    m.nodes
        .iter()
        .map(|n| n.id)
        .find(|&n| !m.joints.iter().any(|j| j.node == n) && !m.supports.iter().any(|s| s.node == n))
        .unwrap()
}
