//! The model-format extensions that carry the diagnosis' effects, against closed forms:
//! rigid branch-end offsets of a joint (a rigid zone), translational joint springs `kt`,
//! and the measurement model (`sensor_corrections`, reading = gain·u + bias).
//!
//! The structure: a straight cantilever along x, clamped at node 1, of two elements
//! (A: node 1 -> 2, B: node 2 -> 3) joined at node 2 by a 2-branch joint with stiff
//! rotational springs k_J (their compliance M/k_J enters every closed form: a moment M at the
//! joint adds M/k_J to B's rotation). Tip load P at node 3. With a rigid zone a of branch B at the joint, the flexible parts are
//! [0, L1] and [L1 + a, L]; by the unit-load method (M = P(L − x) on the flexible parts):
//! δ = P/(3EI) [L³ − (L − L1)³ + (L − L1 − a)³], θ = P/(2EI) [L² − (L − L1)² + (L − L1 − a)²].
//! With translational springs k_A, k_B at the two branch ends in series, δ gains P/k_A + P/k_B.
#![allow(non_snake_case)]

use flexjoint::analysis::solve;
use flexjoint::frame::model::*;
use flexjoint::Structure;

const E: f64 = 200e9;
const I: f64 = 2e-8;
const A: f64 = 4e-4;
const L1: f64 = 0.6;
const L2: f64 = 0.9;
const L: f64 = L1 + L2;
const P: f64 = 50.0;
const K_J: f64 = 1e9;

fn model(offset_b: f64, kt: Option<([f64; 3], [f64; 3])>, load: Dof) -> Model {
    let mut m = Model::new("two-element cantilever");
    m.nodes = vec![
        Node { id: 1, xyz: [0.0; 3] },
        Node {
            id: 2,
            xyz: [L1, 0.0, 0.0],
        },
        Node {
            id: 3,
            xyz: [L, 0.0, 0.0],
        },
    ];
    m.sections = vec![Section {
        id: "s".into(),
        E,
        G: 80e9,
        A,
        Iy: I,
        Iz: I,
        Iyz: 0.0,
        J: 1e-8,
        Asy: None,
        Asz: None,
    }];
    m.elements = (0..2)
        .map(|i| Element {
            id: i + 1,
            nodes: [i + 1, i + 2],
            section: "s".into(),
            orientation: None,
        })
        .collect();
    m.supports = vec![Support {
        node: 1,
        fixed: Dof::ALL.to_vec(),
        springs: vec![],
    }];
    m.joints = vec![JointSpec {
        id: "J".into(),
        node: 2,
        branches: vec![1, 2],
        model: JointModelKind::Uncoupled,
        parameters: vec![K_J; 3],
        rigid: vec![],
        offsets: if offset_b != 0.0 {
            vec![[0.0; 3], [offset_b, 0.0, 0.0]]
        } else {
            vec![]
        },
        kt: kt.map(|(a, b)| vec![a, b]).unwrap_or_default(),
        zone: vec![],
        known: false,
    }];
    m.load_cases = vec![LoadCase {
        name: "P".into(),
        loads: vec![Load {
            node: 3,
            branch: None,
            dof: load,
            value: P,
        }],
    }];
    m
}

fn tip(m: &Model, dof: Dof) -> f64 {
    let s = Structure::build(m).unwrap();
    let sol = solve(&s, &s.nominal_parameters()).unwrap();
    let g = s
        .dof_of(
            "test",
            &DofLabel {
                node: 3,
                branch: None,
                dof,
            },
        )
        .unwrap();
    sol.U[(g, 0)]
}

fn close(got: f64, want: f64, rel: f64) {
    assert!(
        (got - want).abs() <= rel * want.abs(),
        "got {got:e}, want {want:e} (rel err {:e})",
        (got - want).abs() / want.abs()
    );
}

#[test]
fn rigid_zone_shortens_the_flexible_length_in_bending() {
    for a in [0.0, 0.05, 0.2] {
        let m = model(a, None, Dof::Uy);
        // The joint carries M = P·L2.
        let d = P / (3.0 * E * I) * (L.powi(3) - (L - L1).powi(3) + (L - L1 - a).powi(3)) + P * L2 * L2 / K_J;
        let t = P / (2.0 * E * I) * (L.powi(2) - (L - L1).powi(2) + (L - L1 - a).powi(2)) + P * L2 / K_J;
        close(tip(&m, Dof::Uy), d, 1e-9);
        close(tip(&m, Dof::Rz), t, 1e-9);
    }
}

#[test]
fn rigid_zone_shortens_the_flexible_length_axially() {
    let a = 0.1;
    let m = model(a, None, Dof::Ux);
    close(tip(&m, Dof::Ux), P * (L - a) / (E * A), 1e-9);
}

#[test]
fn off_axis_offset_is_an_eccentricity() {
    // Branch B starts e above the joint centre (offset (0, 0, e)) and runs along x to
    // node 3 at (L, 0, e). An axial tip load P: B carries P; the rigid link puts the moment
    // M_y = eP on cantilever A at node 2, so θy2 = ePL1/EI, uz2 = −ePL1²/2EI, and the link
    // moves B's end by θy2·e in x: ux3 = PL/EA + Pe²L1/EI, uz3 = uz2 − θy2·L2.
    let e = 0.03;
    let mut m = model(0.0, None, Dof::Ux);
    m.nodes[2].xyz = [L, 0.0, e];
    m.joints[0].offsets = vec![[0.0; 3], [0.0, 0.0, e]];
    // B's rotation: A's θy2 plus the joint spring's Pe/k_J.
    let th = e * P * L1 / (E * I) + e * P / K_J;
    close(tip(&m, Dof::Ux), P * L / (E * A) + th * e, 1e-9);
    close(tip(&m, Dof::Uz), -e * P * L1 * L1 / (2.0 * E * I) - th * L2, 1e-9);
    close(tip(&m, Dof::Ry), th, 1e-9);
}

#[test]
fn translational_springs_add_series_compliance() {
    let ka = [3e6, 2e6, 4e6];
    let kb = [5e6, 7e6, 9e6];
    let m = model(0.0, Some((ka, kb)), Dof::Uy);
    let d = P * L.powi(3) / (3.0 * E * I) + P * L2 * L2 / K_J + P / ka[1] + P / kb[1];
    close(tip(&m, Dof::Uy), d, 1e-9);
    let m = model(0.0, Some((ka, kb)), Dof::Ux);
    close(tip(&m, Dof::Ux), P * L / (E * A) + P / ka[0] + P / kb[0], 1e-9);
}

#[test]
fn translational_springs_and_rigid_zone_together() {
    let a = 0.1;
    let ka = [3e6; 3];
    let kb = [5e6; 3];
    let m = model(a, Some((ka, kb)), Dof::Uy);
    // The spring forces act at the joint centre; the rigid zone of B starts there.
    let d = P / (3.0 * E * I) * (L.powi(3) - (L - L1).powi(3) + (L - L1 - a).powi(3))
        + P * L2 * L2 / K_J
        + P / ka[1]
        + P / kb[1];
    close(tip(&m, Dof::Uy), d, 1e-9);
}

#[test]
fn branch_translation_labels_resolve_to_the_branch_end() {
    let m = model(0.0, Some(([3e6; 3], [5e6; 3])), Dof::Uy);
    let s = Structure::build(&m).unwrap();
    let centre = s
        .dof_of(
            "t",
            &DofLabel {
                node: 2,
                branch: None,
                dof: Dof::Uy,
            },
        )
        .unwrap();
    let end_b = s
        .dof_of(
            "t",
            &DofLabel {
                node: 2,
                branch: Some(2),
                dof: Dof::Uy,
            },
        )
        .unwrap();
    assert_ne!(centre, end_b);
    let sol = solve(&s, &s.nominal_parameters()).unwrap();
    // The shear P crosses B's spring: end B moves P/k_B more than the centre.
    close(sol.U[(end_b, 0)] - sol.U[(centre, 0)], P / 5e6, 1e-9);
    // Without kt the branch label is the centre.
    let s0 = Structure::build(&model(0.0, None, Dof::Uy)).unwrap();
    assert_eq!(
        s0.dof_of(
            "t",
            &DofLabel {
                node: 2,
                branch: None,
                dof: Dof::Uy
            }
        )
        .unwrap(),
        s0.dof_of(
            "t",
            &DofLabel {
                node: 2,
                branch: Some(2),
                dof: Dof::Uy
            }
        )
        .unwrap()
    );
}

#[test]
fn per_branch_lists_are_validated() {
    let mut m = model(0.0, None, Dof::Uy);
    m.joints[0].kt = vec![[1e6; 3]];
    let e = Structure::build(&m).unwrap_err().to_string();
    assert!(e.contains("kt has 1 entries, expected one per branch (2)"), "{e}");
    m.joints[0].kt = vec![[1e6; 3], [1e6, -1.0, 1e6]];
    let e = Structure::build(&m).unwrap_err().to_string();
    assert!(e.contains("kt of branch 2 component y = -1"), "{e}");
    m.joints[0].kt = vec![];
    m.joints[0].offsets = vec![[0.0; 3], [f64::NAN, 0.0, 0.0]];
    let e = Structure::build(&m).unwrap_err().to_string();
    assert!(e.contains("offsets of branch 2 component x"), "{e}");
}

#[test]
fn sensor_corrections_are_validated() {
    let mut m = model(0.0, None, Dof::Uy);
    m.sensor_corrections = vec![SensorCorrection {
        node: 3,
        branch: None,
        dof: Dof::Uy,
        gain: 0.0,
        bias: 0.0,
    }];
    let e = Structure::build(&m).unwrap_err().to_string();
    assert!(
        e.contains("sensor correction 0 (node 3 uy): gain = 0 must be positive"),
        "{e}"
    );
    m.sensor_corrections[0].gain = 1.1;
    m.sensor_corrections.push(m.sensor_corrections[0].clone());
    let e = Structure::build(&m).unwrap_err().to_string();
    assert!(e.contains("duplicate sensor correction for id node 3 uy"), "{e}");
    m.sensor_corrections.pop();
    m.sensor_corrections[0].node = 99;
    assert!(Structure::build(&m).is_err());
}

#[test]
fn sensor_corrections_enter_identification_exactly() {
    use flexjoint::examples;
    use flexjoint::identify::{identify, Options, Problem};
    use flexjoint::simulate::{simulate, SimulateOptions};
    // Readings of the cube; one channel then passes through gain 1.2 and bias b. With the
    // correction declared in the model, identification sees exactly the original problem:
    // same estimate, same χ², same std (y' = (y − b)/g, V' = D⁻¹ V D⁻¹).
    let mut m = examples::cube::cube();
    let s = Structure::build(&m).unwrap();
    let sensors = s.sensor_set("away").unwrap();
    let opts = SimulateOptions {
        cases: Some(8),
        reference: false,
        ..Default::default()
    };
    let sim = simulate(&s, &s.nominal_parameters(), &sensors, &opts).unwrap();
    let p0 = Problem::new(&s, &sim.readings, None).unwrap();
    let e0 = identify(&p0, &s.nominal_parameters(), &Options::default()).unwrap();
    let ch = sim.readings[3].label;
    let (gain, bias) = (1.2, 4e-4);
    let mut readings = sim.readings.clone();
    for r in readings.iter_mut().filter(|r| r.label == ch) {
        r.value = gain * r.value + bias;
        r.sigma = r.sigma.map(|x| gain * x);
    }
    m.sensor_corrections = vec![SensorCorrection {
        node: ch.node,
        branch: ch.branch,
        dof: ch.dof,
        gain,
        bias,
    }];
    let s1 = Structure::build(&m).unwrap();
    let p1 = Problem::new(&s1, &readings, None).unwrap();
    let e1 = identify(&p1, &s1.nominal_parameters(), &Options::default()).unwrap();
    close(e1.chi2, e0.chi2, 1e-9);
    for ((a, b), (sa, sb)) in e1.values.iter().zip(&e0.values).zip(e1.std.iter().zip(&e0.std)) {
        close(*a, *b, 1e-7);
        close(*sa, *sb, 1e-6);
    }
    // Without the correction the same readings fit worse.
    let p2 = Problem::new(&s, &readings, None).unwrap();
    let e2 = identify(&p2, &s.nominal_parameters(), &Options::default()).unwrap();
    assert!(e2.chi2 > e0.chi2 + 10.0, "{} vs {}", e2.chi2, e0.chi2);
}

#[test]
fn a_known_joint_is_used_as_given_and_not_identified() {
    use flexjoint::examples;
    use flexjoint::identify::{identify, Options, Problem};
    use flexjoint::simulate::{simulate, SimulateOptions};
    // The cube with a second, known joint at node 6 (elements 5, 6, 10 meet there). Exact
    // readings from that truth: identification recovers the unknown joint exactly, names only
    // its parameters, and the known joint's springs enter the response as given.
    let mut m = examples::cube::cube();
    let s0 = Structure::build(&m).unwrap();
    let branches: Vec<u64> = m
        .elements
        .iter()
        .filter(|e| e.nodes.contains(&6))
        .map(|e| e.id)
        .collect();
    assert_eq!(branches.len(), 3);
    m.joints.push(JointSpec {
        id: "K".into(),
        node: 6,
        branches,
        model: JointModelKind::Uncoupled,
        parameters: (0..9).map(|i| 2e4 + 1e3 * i as f64).collect(),
        rigid: vec![],
        offsets: vec![],
        kt: vec![],
        zone: vec![],
        known: true,
    });
    // Labels at node 6 now need a branch; the 'away' sensors of the cube do not use node 6.
    let sensors: Vec<DofLabel> = s0
        .sensor_set("away")
        .unwrap()
        .into_iter()
        .filter(|l| l.node != 6)
        .collect();
    m.sensors.clear();
    m.load_cases.iter_mut().for_each(|c| c.loads.retain(|l| l.node != 6));
    let s = Structure::build(&m).unwrap();
    let sim = simulate(
        &s,
        &s.nominal_parameters(),
        &sensors,
        &SimulateOptions {
            cases: Some(10),
            reference: false,
            ..Default::default()
        },
    )
    .unwrap();
    let mut exact = sim.readings.clone();
    for (r, v) in exact.iter_mut().zip(&sim.exact) {
        r.value = *v;
    }
    let p = Problem::new(&s, &exact, None).unwrap();
    assert_eq!(p.n_params(), 9);
    assert!(p.names.iter().all(|n| n.starts_with("J7.")), "{:?}", p.names);
    let mut start = s.nominal_parameters();
    start[0].iter_mut().for_each(|k| *k *= 1.7);
    let e = identify(&p, &start, &Options::default()).unwrap();
    for (a, b) in e.values.iter().zip(&s.nominal_parameters()[0]) {
        close(*a, *b, 1e-6);
    }
    assert!(e.chi2 < 1e-12, "{}", e.chi2);
}
