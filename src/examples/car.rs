//! A body-in-white stick model of a car with the counts of the paper's section VI-B
//! (Fig. 7, Table 3): 63 nodes, 115 identical beam elements, one 3-branch uncoupled
//! flexible joint with all nine springs 1.15e5 N·m, 384 DOFs. The paper does not give the
//! geometry, so this one is a plausible sedan (see docs/car.md and docs/car.png).
//!
//! Numbering: the 29 nodes of one side are listed once in [`SIDE_NODES`]; the left side
//! (y > 0) gets ids 1..=29 in that order, the right side (y < 0) ids 30..=58 (left id + 29),
//! and the 5 centre-line nodes of [`CENTRE_NODES`] ids 59..=63. Elements: the 42 members of
//! one side in [`SIDE_MEMBERS`] are 1..=42 on the left and 43..=84 on the right (left
//! id + 42); the 31 cross members of [`CROSS_MEMBERS`] are 85..=115.
//!
//! Joint J1 is the left B-pillar-to-sill junction, node 12, where exactly three members
//! meet. Branch order: 1 = element 16 (front sill, far end node 11), 2 = element 19
//! (B-pillar, far end node 15), 3 = element 17 (rear sill, far end node 13).

use super::joint_sensor_sets;
use crate::frame::model::*;
use crate::simulate::{joint_load_cases, Layout};

/// One side of the body: (name, x, |y|, z) in metres; x rearwards from the front bumper,
/// z up from the ground. The left copy has y = +|y|, the right copy y = -|y|.
pub const SIDE_NODES: [(&str, f64, f64, f64); 29] = [
    ("FB", 0.00, 0.50, 0.45),  //  1 front bumper beam end / crash box front
    ("FR1", 0.25, 0.50, 0.45), //  2 front rail at the radiator support
    ("FR2", 0.80, 0.50, 0.45), //  3 front rail at the front wheel centre (support)
    ("FR3", 1.20, 0.50, 0.30), //  4 front rail kick-down at the dash (torque box)
    ("AP", 0.25, 0.70, 0.75),  //  5 upper apron rail front / radiator support top corner
    ("ST", 0.80, 0.68, 0.85),  //  6 front shock-tower top
    ("CW", 1.30, 0.75, 0.85),  //  7 cowl / A-pillar base
    ("HP", 1.30, 0.75, 0.25),  //  8 hinge-pillar foot = sill front end
    ("AM", 1.60, 0.72, 1.10),  //  9 A-pillar middle
    ("AT", 1.90, 0.68, 1.35),  // 10 A-pillar top / windshield header corner
    ("S1", 1.85, 0.75, 0.25),  // 11 sill at the front-seat cross member
    ("SB", 2.45, 0.75, 0.25),  // 12 sill at the B-pillar foot (left one: joint J1)
    ("S2", 2.95, 0.75, 0.25),  // 13 sill at the rear-seat cross member
    ("S3", 3.30, 0.75, 0.25),  // 14 sill rear end / rear-door shut-pillar foot
    ("BM", 2.45, 0.75, 0.85),  // 15 B-pillar at the belt line
    ("BT", 2.45, 0.68, 1.38),  // 16 B-pillar top on the roof rail
    ("RF", 2.17, 0.68, 1.37),  // 17 roof rail between A and B pillars
    ("RM", 2.80, 0.67, 1.36),  // 18 roof rail between B and C pillars
    ("CT", 3.10, 0.66, 1.33),  // 19 C-pillar top / rear header corner
    ("QP", 3.30, 0.75, 0.85),  // 20 rear-door shut pillar at the belt line
    ("CM", 3.50, 0.70, 1.10),  // 21 C-pillar middle
    ("CB", 3.85, 0.72, 0.90),  // 22 C-pillar base / rear deck corner
    ("WT", 3.60, 0.70, 0.80),  // 23 rear wheelhouse / shock top
    ("RR", 3.30, 0.55, 0.35),  // 24 rear rail front (kick-up from the floor)
    ("RS", 3.60, 0.55, 0.45),  // 25 rear rail at the rear wheel centre (support)
    ("RE", 4.20, 0.55, 0.45),  // 26 rear rail end / rear bumper beam end
    ("TP", 4.20, 0.70, 0.85),  // 27 tail-panel top corner
    ("FA", 1.85, 0.45, 0.22),  // 28 floor rail at the front-seat cross member
    ("FC", 2.95, 0.45, 0.22),  // 29 floor rail at the rear-seat cross member
];

/// Centre-line nodes (y = 0): (name, x, z).
pub const CENTRE_NODES: [(&str, f64, f64); 5] = [
    ("FBc", 0.00, 0.45), // 59 front bumper beam centre
    ("LRc", 0.25, 0.45), // 60 lower radiator support centre
    ("URc", 0.25, 0.75), // 61 upper radiator support centre (hood latch)
    ("HDc", 1.90, 1.38), // 62 windshield header centre
    ("RBc", 4.20, 0.45), // 63 rear bumper beam centre
];

/// Members of one side, by node name (element id = position + 1 on the left, + 43 on the right).
pub const SIDE_MEMBERS: [(&str, &str); 42] = [
    ("FB", "FR1"),  //  1 front rail (crash box)
    ("FR1", "FR2"), //  2 front rail
    ("FR2", "FR3"), //  3 front rail
    ("FR1", "AP"),  //  4 radiator support side post
    ("AP", "ST"),   //  5 upper apron rail
    ("ST", "CW"),   //  6 upper apron rail
    ("FR2", "ST"),  //  7 shock tower
    ("FR2", "AP"),  //  8 front wheelhouse diagonal
    ("FR3", "ST"),  //  9 rear wheelhouse diagonal
    ("FR3", "HP"),  // 10 torque box (rail to sill)
    ("FR3", "CW"),  // 11 dash side
    ("HP", "CW"),   // 12 hinge pillar
    ("CW", "AM"),   // 13 A-pillar
    ("AM", "AT"),   // 14 A-pillar
    ("HP", "S1"),   // 15 sill
    ("S1", "SB"),   // 16 sill (left: J1 branch 1)
    ("SB", "S2"),   // 17 sill (left: J1 branch 3)
    ("S2", "S3"),   // 18 sill
    ("SB", "BM"),   // 19 B-pillar lower (left: J1 branch 2)
    ("BM", "BT"),   // 20 B-pillar upper
    ("AT", "RF"),   // 21 roof rail
    ("RF", "BT"),   // 22 roof rail
    ("BT", "RM"),   // 23 roof rail
    ("RM", "CT"),   // 24 roof rail
    ("CT", "QP"),   // 25 rear-door shut pillar upper
    ("QP", "S3"),   // 26 rear-door shut pillar lower
    ("CT", "CM"),   // 27 C-pillar
    ("CM", "CB"),   // 28 C-pillar
    ("QP", "CM"),   // 29 quarter-window post
    ("QP", "WT"),   // 30 quarter-panel belt
    ("WT", "CB"),   // 31 quarter-panel belt
    ("S3", "RR"),   // 32 rear-rail kick-up
    ("RR", "RS"),   // 33 rear rail
    ("RS", "RE"),   // 34 rear rail
    ("RS", "WT"),   // 35 rear shock tower
    ("S3", "WT"),   // 36 rear wheel-arch front
    ("RR", "WT"),   // 37 rear inner wheelhouse
    ("CB", "TP"),   // 38 rear deck side
    ("TP", "RE"),   // 39 tail-panel side
    ("FR3", "FA"),  // 40 floor rail
    ("FA", "FC"),   // 41 floor rail
    ("FC", "RR"),   // 42 floor rail
];

/// Cross members: a side node name with ".L"/".R", or a centre node name (ids 85..=115).
pub const CROSS_MEMBERS: [(&str, &str); 31] = [
    ("FB.L", "FBc"),    //  85 front bumper beam
    ("FBc", "FB.R"),    //  86 front bumper beam
    ("FR1.L", "LRc"),   //  87 lower radiator support
    ("LRc", "FR1.R"),   //  88 lower radiator support
    ("AP.L", "URc"),    //  89 upper radiator support
    ("URc", "AP.R"),    //  90 upper radiator support
    ("LRc", "URc"),     //  91 hood-latch post
    ("ST.L", "ST.R"),   //  92 strut-tower brace
    ("FR2.L", "FR2.R"), //  93 front subframe cross member
    ("FR3.L", "FR3.R"), //  94 dash lower cross member (toe board)
    ("CW.L", "CW.R"),   //  95 cowl / dash top
    ("AT.L", "HDc"),    //  96 windshield header
    ("HDc", "AT.R"),    //  97 windshield header
    ("RF.L", "RF.R"),   //  98 roof bow
    ("BT.L", "BT.R"),   //  99 roof bow over the B-pillars
    ("RM.L", "RM.R"),   // 100 roof bow
    ("CT.L", "CT.R"),   // 101 rear header
    ("S1.L", "FA.L"),   // 102 front-seat floor cross member
    ("FA.L", "FA.R"),   // 103 front-seat floor cross member
    ("FA.R", "S1.R"),   // 104 front-seat floor cross member
    ("S2.L", "FC.L"),   // 105 rear-seat floor cross member
    ("FC.L", "FC.R"),   // 106 rear-seat floor cross member
    ("FC.R", "S2.R"),   // 107 rear-seat floor cross member
    ("RR.L", "RR.R"),   // 108 kick-up cross member (rear seat pan)
    ("RS.L", "RS.R"),   // 109 rear suspension cross member
    ("RE.L", "RBc"),    // 110 rear bumper beam
    ("RBc", "RE.R"),    // 111 rear bumper beam
    ("TP.L", "TP.R"),   // 112 tail-panel top
    ("CB.L", "CB.R"),   // 113 rear deck / parcel shelf rear
    ("QP.L", "QP.R"),   // 114 rear seat back
    ("WT.L", "WT.R"),   // 115 rear shock-tower brace
];

/// The joint node (J1, the left B-pillar-to-sill junction).
pub const JOINT_NODE: u64 = 12;
/// The joint's branch elements, in parameter order: front sill, B-pillar, rear sill.
pub const JOINT_BRANCHES: [u64; 3] = [16, 19, 17];
/// The far-end nodes of those branches, in the same order.
pub const FAR_ENDS: [u64; 3] = [11, 15, 13];
/// Supports: (node, fixed DOFs). Front rails at the front wheel centres (x = 0.8),
/// rear rails at the rear wheel centres (x = 3.6).
pub const SUPPORTS: [(u64, &[Dof]); 4] = [
    (3, &[Dof::Ux, Dof::Uy, Dof::Uz]), // front left
    (32, &[Dof::Ux, Dof::Uz]),         // front right
    (25, &[Dof::Uz]),                  // rear left
    (54, &[Dof::Uz]),                  // rear right
];

const N_SIDE: u64 = SIDE_NODES.len() as u64;
const N_SIDE_MEMBERS: u64 = SIDE_MEMBERS.len() as u64;

/// Node id of a side node name on side `left` / right, or of a centre node name.
fn node_id(name: &str, left: bool) -> u64 {
    if let Some(i) = SIDE_NODES.iter().position(|n| n.0 == name) {
        return i as u64 + 1 + if left { 0 } else { N_SIDE };
    }
    match CENTRE_NODES.iter().position(|n| n.0 == name) {
        Some(i) => 2 * N_SIDE + i as u64 + 1,
        None => panic!("car: unknown node name {name}"),
    }
}

/// Node id of a cross-member end: "NAME.L", "NAME.R" or a centre name.
fn cross_node_id(name: &str) -> u64 {
    match name.rsplit_once('.') {
        Some((n, "L")) => node_id(n, true),
        Some((n, "R")) => node_id(n, false),
        _ => node_id(name, true),
    }
}

/// vecxz: global Z, or global X for members within about 25 degrees of vertical.
fn orientation(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if d[2].abs() > 0.9 * len {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    }
}

/// The car model: 63 nodes, 115 members, joint J1 at [`JOINT_NODE`] (nine springs of 1.15e5
/// N·m/rad), the four wheel-centre supports, 20 seeded load cases away from the joint
/// (`Layout::Away`) and the joint's sensor sets.
///
/// # Panics
///
/// If [`joint_load_cases`] refuses the built model (no joint `J1`, or a branch that is not
/// one of its elements); the model built here always has both, and the load options are
/// valid constants, so this does not happen.
pub fn car() -> Model {
    let mut m = Model::new("car");
    m.description = "Body-in-white space-frame stick model of a sedan (after the paper's section VI-B, \
        Fig. 7): 4.2 m long (x rearwards from the front bumper), 1.5 m wide over the sills (y, symmetric \
        about y = 0, left side y > 0), 1.38 m tall (z up from the ground). Front rails (y = ±0.5, z = 0.45) \
        run from the front bumper beam (x = 0) to the dash (x = 1.2), where they kick down into floor rails \
        that join the rear rails (y = ±0.55) at the kick-up (x = 3.3); rear rails end at the rear bumper \
        beam (x = 4.2). Upper apron rails and shock towers sit above the front rails; sills (y = ±0.75, \
        z = 0.25) run from the hinge pillars (x = 1.3) to x = 3.3. A-pillars rise from the cowl (x = 1.3, \
        z = 0.85) to the windshield header (x = 1.9, z = 1.35); roof rails run from there over the \
        B-pillars (x = 2.45) to the C-pillar tops (x = 3.1), with three roof bows and a rear header; \
        C-pillars come down to the rear deck (x = 3.85, z = 0.9) and rear-door shut pillars to the sill \
        ends. Cross members: bumper beams, radiator support, strut-tower braces, front subframe, toe board, \
        cowl, two floor cross members, kick-up, rear suspension, rear seat back, parcel shelf and tail \
        panel. 63 nodes, 115 identical elements (Table 3). Supports at the four suspension points on the \
        rails (front x = 0.8, rear x = 3.6; all uz, plus ux, uy front left and ux front right). Flexible \
        joint J1 (uncoupled, 9 springs of 1.15e5 N·m) at the left B-pillar foot, node 12; branches \
        16 (front sill), 19 (B-pillar), 17 (rear sill)."
        .into();

    m.sections.push(Section {
        id: "beam".into(),
        E: 206.85e9,
        G: 82.7e9,
        A: 2.99e-4,
        Iy: 16.65e-8,
        Iz: 77.42e-8,
        Iyz: 0.0,
        J: 35.4e-8,
        Asy: None,
        Asz: None,
    });

    for left in [true, false] {
        let s = if left { 1.0 } else { -1.0 };
        for &(name, x, y, z) in &SIDE_NODES {
            m.nodes.push(Node {
                id: node_id(name, left),
                xyz: [x, s * y, z],
            });
        }
    }
    for &(name, x, z) in &CENTRE_NODES {
        m.nodes.push(Node {
            id: node_id(name, true),
            xyz: [x, 0.0, z],
        });
    }
    let xyz = |id: u64| m.nodes[id as usize - 1].xyz;

    let mut ends: Vec<[u64; 2]> = vec![];
    for left in [true, false] {
        for &(a, b) in &SIDE_MEMBERS {
            ends.push([node_id(a, left), node_id(b, left)]);
        }
    }
    for &(a, b) in &CROSS_MEMBERS {
        ends.push([cross_node_id(a), cross_node_id(b)]);
    }
    let elements: Vec<Element> = ends
        .iter()
        .enumerate()
        .map(|(i, &nodes)| Element {
            id: i as u64 + 1,
            nodes,
            section: "beam".into(),
            orientation: Some(orientation(xyz(nodes[0]), xyz(nodes[1]))),
        })
        .collect();
    m.elements = elements;
    debug_assert_eq!(m.elements.len() as u64, 2 * N_SIDE_MEMBERS + CROSS_MEMBERS.len() as u64);

    for &(node, fixed) in &SUPPORTS {
        m.supports.push(Support {
            node,
            fixed: fixed.to_vec(),
            springs: vec![],
        });
    }
    m.joints.push(JointSpec {
        id: "J1".into(),
        node: JOINT_NODE,
        branches: JOINT_BRANCHES.to_vec(),
        model: JointModelKind::Uncoupled,
        parameters: vec![1.15e5; 9],
        rigid: vec![],
        offsets: vec![],
        kt: vec![],
        zone: vec![],
        known: false,
    });
    // Section VI-B does not say where the car's loads act; far from the joint, as first built.
    m.load_cases = joint_load_cases(&m, "J1", Layout::Away, 20, 1000.0, 100.0, 2026).expect("J1 is the car's joint");
    m.sensors = joint_sensor_sets(JOINT_NODE, &JOINT_BRANCHES, &FAR_ENDS);
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn counts_and_ids() {
        let m = car();
        assert_eq!(m.nodes.len(), 63);
        assert_eq!(m.elements.len(), 115);
        let node_ids: Vec<u64> = m.nodes.iter().map(|n| n.id).collect();
        assert_eq!(node_ids, (1..=63).collect::<Vec<u64>>());
        let elem_ids: Vec<u64> = m.elements.iter().map(|e| e.id).collect();
        assert_eq!(elem_ids, (1..=115).collect::<Vec<u64>>());
        assert!(m.elements.iter().all(|e| e.section == "beam"));
        assert_eq!(m.sections.len(), 1);
    }

    #[test]
    fn geometry_is_sound() {
        let m = car();
        let xyz = |id: u64| m.nodes.iter().find(|n| n.id == id).unwrap().xyz;
        let mut attached = HashSet::new();
        let mut pairs = HashSet::new();
        for e in &m.elements {
            let [a, b] = e.nodes;
            assert_ne!(a, b, "element {} has both ends on node {a}", e.id);
            assert!(
                pairs.insert((a.min(b), a.max(b))),
                "element {} duplicates nodes {a}-{b}",
                e.id
            );
            attached.insert(a);
            attached.insert(b);
            let (p, q) = (xyz(a), xyz(b));
            let d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            assert!(len > 0.05, "element {} is too short ({len} m)", e.id);
            // orientation not parallel to the element: |d x v| / (|d||v|) well away from 0
            let v = e.orientation.expect("explicit orientation");
            let c = [
                d[1] * v[2] - d[2] * v[1],
                d[2] * v[0] - d[0] * v[2],
                d[0] * v[1] - d[1] * v[0],
            ];
            let s = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt() / len;
            assert!(s > 0.4, "element {} orientation nearly parallel (sin = {s})", e.id);
        }
        for n in &m.nodes {
            assert!(attached.contains(&n.id), "node {} has no element", n.id);
        }
        // bounding box: about 4.2 x 1.5 x 1.4 m, symmetric about y = 0
        let max = |c: usize| m.nodes.iter().map(|n| n.xyz[c]).fold(f64::MIN, f64::max);
        let min = |c: usize| m.nodes.iter().map(|n| n.xyz[c]).fold(f64::MAX, f64::min);
        assert!((max(0) - min(0) - 4.2).abs() < 1e-12);
        assert!((max(1) - min(1) - 1.5).abs() < 1e-12);
        assert!(max(2) <= 1.4);
        for n in &m.nodes {
            let mirror = [n.xyz[0], -n.xyz[1], n.xyz[2]];
            assert!(
                m.nodes.iter().any(|o| o.xyz == mirror),
                "node {} has no mirror image",
                n.id
            );
        }
    }

    #[test]
    fn joint_supports_loads_sensors() {
        let m = car();
        let at_joint: Vec<u64> = m
            .elements
            .iter()
            .filter(|e| e.nodes.contains(&JOINT_NODE))
            .map(|e| e.id)
            .collect();
        assert_eq!(at_joint.len(), 3);
        let j = &m.joints[0];
        assert_eq!(m.joints.len(), 1);
        let mut b = j.branches.clone();
        b.sort();
        assert_eq!(b, at_joint);
        // far ends are the other ends of the branches, in branch order
        for (&br, &far) in j.branches.iter().zip(&FAR_ENDS) {
            let e = &m.elements[br as usize - 1];
            assert!(e.nodes.contains(&JOINT_NODE) && e.nodes.contains(&far));
        }
        // branch 1 front sill, 2 B-pillar (vertical), 3 rear sill
        let xyz = |id: u64| m.nodes[id as usize - 1].xyz;
        let p = xyz(JOINT_NODE);
        assert!(xyz(FAR_ENDS[0])[0] < p[0] && xyz(FAR_ENDS[2])[0] > p[0]);
        assert!(xyz(FAR_ENDS[1])[2] > p[2] + 0.5);

        assert_eq!(m.supports.len(), 4);
        assert!(m.supports.iter().all(|s| s.fixed.iter().all(|d| !d.is_rotation())));

        assert_eq!(m.load_cases.len(), 20);
        for (i, c) in m.load_cases.iter().enumerate() {
            assert_eq!(c.name, format!("case{:02}", i + 1));
            assert_eq!(c.loads.len(), 18);
            for l in &c.loads {
                assert!(FAR_ENDS.contains(&l.node) && l.branch.is_none());
                let lim = if l.dof.is_rotation() { 100.0 } else { 1000.0 };
                assert!(l.value.abs() <= lim);
            }
        }
        assert_eq!(car().load_cases, m.load_cases, "loads must be deterministic");

        assert_eq!(m.sensors["joint"].len(), 12);
        assert_eq!(m.sensors["away"].len(), 30);
        assert_eq!(m.sensors["away"][..12], m.sensors["joint"][..]);
    }

    #[test]
    fn builds_with_384_dofs_and_solves() {
        let m = car();
        let s = crate::frame::Structure::build(&m).expect("car model builds");
        assert_eq!(s.n_dofs(), 384);
        assert_eq!(s.n_cases(), 20);
        let sol = crate::analysis::solve(&s, &s.nominal_parameters()).expect("no mechanism");
        assert!(sol.total_energy.iter().all(|e| e.is_finite() && *e > 0.0));
    }

    /// Writes the model as JSON for docs/scripts/car_figure.py:
    /// `CAR_JSON=/tmp/car.json cargo test --lib examples::car::tests::dump_json`.
    #[test]
    fn dump_json() {
        if let Ok(path) = std::env::var("CAR_JSON") {
            std::fs::write(path, serde_json::to_string_pretty(&car()).unwrap()).unwrap();
        }
    }
}
