//! A generated regular 3-D lattice frame for benchmarks: nodes on an nx x ny x nz grid at
//! 0.5 m spacing, beams along x, y and z, the base (z = 0) clamped, and uncoupled
//! flexible joints at `n_joints` interior nodes (every attached member a branch).

use crate::frame::model::*;

/// The lattice of nx x ny x nz nodes with up to `n_joints` joints `J1`, `J2`, ... (a node drawn
/// twice gets one), each with springs of 1e5 N·m/rad, and four load cases of 1 kN (along x, y, z,
/// x) at the top-layer node (nx/2, ny/2). Needs nx, ny, nz of at least 3 (interior nodes).
///
/// # Panics
///
/// If `n_joints` > 0 and nx, ny or nz is below 3.
pub fn lattice(nx: usize, ny: usize, nz: usize, n_joints: usize) -> Model {
    let mut m = Model::new(&format!("lattice-{nx}x{ny}x{nz}"));
    let id = |i: usize, j: usize, k: usize| (1 + i + nx * (j + ny * k)) as u64;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                m.nodes.push(Node {
                    id: id(i, j, k),
                    xyz: [0.5 * i as f64, 0.5 * j as f64, 0.5 * k as f64],
                });
            }
        }
    }
    m.sections.push(tube());
    m.elements = members([nx, ny, nz], id);
    for j in 0..ny {
        for i in 0..nx {
            m.supports.push(Support {
                node: id(i, j, 0),
                fixed: Dof::ALL.to_vec(),
                springs: vec![],
            });
        }
    }
    add_diagonal_joints(&mut m, [nx, ny, nz], n_joints, id);
    let top = id(nx / 2, ny / 2, nz - 1);
    m.load_cases = (0..4)
        .map(|c| LoadCase {
            name: format!("case{}", c + 1),
            loads: vec![Load {
                node: top,
                branch: None,
                dof: Dof::ALL[c % 3],
                value: 1e3,
            }],
        })
        .collect();
    m
}

/// The lattice's one section, a small steel tube.
fn tube() -> Section {
    Section {
        id: "tube".into(),
        E: 2.1e11,
        G: 8.1e10,
        A: 3e-4,
        Iy: 2e-7,
        Iz: 3e-7,
        Iyz: 0.0,
        J: 4e-7,
        Asy: None,
        Asz: None,
    }
}

/// The beams between grid neighbours along x, y and z, numbered from 1 node by node; local
/// z along global Z for the horizontal ones, along global X for the vertical ones.
fn members(n: [usize; 3], id: impl Fn(usize, usize, usize) -> u64) -> Vec<Element> {
    let mut elements = vec![];
    let mut add = |a: u64, b: u64, o: [f64; 3]| {
        elements.push(Element {
            id: elements.len() as u64 + 1,
            nodes: [a, b],
            section: "tube".into(),
            orientation: Some(o),
        });
    };
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                if i + 1 < n[0] {
                    add(id(i, j, k), id(i + 1, j, k), [0.0, 0.0, 1.0]);
                }
                if j + 1 < n[1] {
                    add(id(i, j, k), id(i, j + 1, k), [0.0, 0.0, 1.0]);
                }
                if k + 1 < n[2] {
                    add(id(i, j, k), id(i, j, k + 1), [1.0, 0.0, 0.0]);
                }
            }
        }
    }
    elements
}

/// Up to `n_joints` uncoupled joints `J1`, `J2`, ... spread along the grid diagonal at
/// interior nodes (a node drawn twice gets one), every attached member a branch, springs of
/// 1e5 N·m/rad.
fn add_diagonal_joints(m: &mut Model, n: [usize; 3], n_joints: usize, id: impl Fn(usize, usize, usize) -> u64) {
    for q in 0..n_joints {
        let t = (q + 1) as f64 / (n_joints + 1) as f64;
        let [i, j, k] = n.map(|nd| 1 + ((nd - 2) as f64 * t) as usize % (nd - 2));
        let node = id(i, j, k);
        if m.joints.iter().any(|jn| jn.node == node) {
            continue;
        }
        let branches: Vec<u64> = m
            .elements
            .iter()
            .filter(|e| e.nodes.contains(&node))
            .map(|e| e.id)
            .collect();
        let b = branches.len();
        m.joints.push(JointSpec {
            id: format!("J{}", q + 1),
            node,
            branches,
            model: JointModelKind::Uncoupled,
            parameters: vec![1e5; 3 * b * (b - 1) / 2],
            rigid: vec![],
            offsets: vec![],
            kt: vec![],
            zone: vec![],
            known: false,
        });
    }
}

/// The scale benchmarks' lattice (`benches/diagnose_scale.rs`, `benches/iteration_scale.rs`):
/// [`lattice`] with one joint, one load case per far end of each branch and per axis across the
/// branch (1 kN, 12 cases for the six branches), and the joint's sensor sets
/// ([`super::joint_sensor_sets`]: `away` reads the joint's translations, the branch-end
/// rotations and all six DOFs of the six far ends).
///
/// # Panics
///
/// If nx, ny or nz is below 3 (the lattice has no interior node for its joint).
pub fn with_far_loads(nx: usize, ny: usize, nz: usize) -> Model {
    let mut m = lattice(nx, ny, nz, 1);
    let j = m.joints[0].clone();
    let far: Vec<u64> = j
        .branches
        .iter()
        .map(|b| {
            let e = m.elements.iter().find(|e| e.id == *b).expect("a branch is an element");
            if e.nodes[0] == j.node {
                e.nodes[1]
            } else {
                e.nodes[0]
            }
        })
        .collect();
    let xyz = |n: u64| m.nodes.iter().find(|x| x.id == n).expect("a lattice node").xyz;
    let mut cases = vec![];
    for &f in &far {
        let (a, b) = (xyz(j.node), xyz(f));
        let axis = (0..3)
            .max_by(|&p, &q| (a[p] - b[p]).abs().total_cmp(&(a[q] - b[q]).abs()))
            .expect("three axes");
        for d in (0..3).filter(|&d| d != axis) {
            cases.push(LoadCase {
                name: format!("F{}-{f}", ["x", "y", "z"][d]),
                loads: vec![Load {
                    node: f,
                    branch: None,
                    dof: Dof::ALL[d],
                    value: 1e3,
                }],
            });
        }
    }
    m.load_cases = cases;
    m.sensors = super::joint_sensor_sets(j.node, &j.branches, &far);
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The six branches of the interior joint give 12 load cases, each 1 kN at a far end
    /// across its branch, and `away` reads 57 labels: the joint's three translations, the six
    /// branch-end rotations (18) and all six DOFs of the six far ends (36).
    #[test]
    fn far_loads_lattice_has_its_cases_and_sensors() {
        let m = with_far_loads(6, 6, 5);
        assert_eq!(m.joints.len(), 1);
        assert_eq!(m.joints[0].branches.len(), 6);
        assert_eq!(m.load_cases.len(), 12);
        let j = &m.joints[0];
        for lc in &m.load_cases {
            let ld = &lc.loads[0];
            assert_eq!((lc.loads.len(), ld.value), (1, 1e3));
            // The load's node is a far end of a branch, and the load is across that branch.
            let e = m
                .elements
                .iter()
                .find(|e| j.branches.contains(&e.id) && e.nodes.contains(&ld.node) && ld.node != j.node)
                .expect("loaded at a branch's far end");
            let xyz = |n: u64| m.nodes.iter().find(|x| x.id == n).unwrap().xyz;
            let (a, b) = (xyz(e.nodes[0]), xyz(e.nodes[1]));
            let d = Dof::ALL.iter().position(|x| *x == ld.dof).unwrap();
            assert!(d < 3 && (a[d] - b[d]).abs() < 1e-12, "{}: along the branch", lc.name);
        }
        assert_eq!(m.sensors["away"].len(), 57);
    }
}
