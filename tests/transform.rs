//! The diagnosis' effects as model changes (`diagnose::transform`), each against a closed form
//! on a cantilever of length L along x, clamped at node 1, tip load P (y) at node 2:
//! δ = PL³/3EI + P/k_uy + PL·L/k_rz once the support's uy and rz become springs, δ/f for a
//! bending factor f, and P(L − a)/EA axially with a rigid zone a (two-element cantilever with a
//! stiff joint, as in tests/model_extensions.rs).
#![allow(non_snake_case)]

use faer::Mat;
use flexjoint::analysis::solve;
use flexjoint::diagnose::effects::{Candidate, Family, Site};
use flexjoint::diagnose::transform::{apply_all, Effect};
use flexjoint::diagnose::DiagnoseError;
use flexjoint::frame::model::*;
use flexjoint::Structure;

const E: f64 = 200e9;
const I: f64 = 2e-8;
const A: f64 = 4e-4;
const L: f64 = 1.2;
const P: f64 = 40.0;

fn cantilever(load: Dof) -> Model {
    let mut m = Model::new("cantilever");
    m.nodes = vec![
        Node { id: 1, xyz: [0.0; 3] },
        Node {
            id: 2,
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
    m.elements = vec![Element {
        id: 1,
        nodes: [1, 2],
        section: "s".into(),
        orientation: None,
    }];
    m.supports = vec![Support {
        node: 1,
        fixed: Dof::ALL.to_vec(),
        springs: vec![],
    }];
    m.load_cases = vec![LoadCase {
        name: "P".into(),
        loads: vec![Load {
            node: 2,
            branch: None,
            dof: load,
            value: P,
        }],
    }];
    m
}

fn candidate(family: Family, site: Site, nodes: Vec<u64>) -> Candidate {
    Candidate {
        family,
        site,
        location: "test".into(),
        nodes,
        names: vec![],
        C: Mat::zeros(0, 0),
    }
}

/// The effect of `family` at `site`, prepared on `s` from a zero first-order size (the
/// refit's start) with no measured channels.
fn prepared(family: Family, site: Site, nodes: Vec<u64>, s: &Structure) -> Effect {
    Effect::prepare(&candidate(family, site, nodes), &[], s, &[]).unwrap()
}

fn tip(m: &Model, node: u64, dof: Dof) -> f64 {
    let s = Structure::build(m).unwrap();
    let sol = solve(&s, &s.nominal_parameters()).unwrap();
    sol.U[(
        s.dof_of(
            "t",
            &DofLabel {
                node,
                branch: None,
                dof,
            },
        )
        .unwrap(),
        0,
    )]
}

fn close(got: f64, want: f64) {
    assert!((got - want).abs() <= 1e-9 * want.abs(), "got {got:e}, want {want:e}");
}

#[test]
fn support_flexibility_turns_fixed_dofs_into_springs() {
    let m = cantilever(Dof::Uy);
    let s = Structure::build(&m).unwrap();
    let e = prepared(Family::SupportFlexibility, Site::Support(1), vec![1], &s);
    assert_eq!(e.names, ["c_ux", "c_uy", "c_uz", "c_rx", "c_ry", "c_rz"]);
    // c = 0.5 on every DOF: k = K_gg / 0.5, K_gg the element's own diagonal there.
    let theta = vec![0.5f64.ln(); 6];
    let mut m2 = m.clone();
    e.apply(&mut m2, &theta).unwrap();
    let k_uy = 12.0 * E * I / L.powi(3) / 0.5;
    let k_rz = 4.0 * E * I / L / 0.5;
    let want = P * L.powi(3) / (3.0 * E * I) + P / k_uy + P * L * L / k_rz;
    close(tip(&m2, 2, Dof::Uy), want);
    assert!(m2.supports[0].fixed.is_empty() && m2.supports[0].springs.len() == 6);
}

#[test]
fn one_factor_support_variant_ties_every_dof_of_the_support() {
    let m = cantilever(Dof::Uy);
    let s = Structure::build(&m).unwrap();
    let full = prepared(Family::SupportFlexibility, Site::Support(1), vec![1], &s);
    let e = full.coarse().unwrap();
    assert_eq!(
        (e.names.as_slice(), e.variant()),
        (&["c_support".to_string()][..], Some("one factor"))
    );
    assert!(e.coarse().is_none());
    // One θ: the same as c = 0.5 on every DOF of the full effect.
    let mut m2 = m.clone();
    e.apply(&mut m2, &[0.5f64.ln()]).unwrap();
    let k_uy = 12.0 * E * I / L.powi(3) / 0.5;
    let k_rz = 4.0 * E * I / L / 0.5;
    close(
        tip(&m2, 2, Dof::Uy),
        P * L.powi(3) / (3.0 * E * I) + P / k_uy + P * L * L / k_rz,
    );
    assert!(m2.supports[0].fixed.is_empty() && m2.supports[0].springs.len() == 6);
}

#[test]
fn all_supports_share_one_compliance_factor() {
    // Two cantilevers side by side, each clamped: the group effect softens both alike.
    let mut m = cantilever(Dof::Uy);
    m.nodes.extend([
        Node {
            id: 3,
            xyz: [0.0, 0.0, 1.0],
        },
        Node {
            id: 4,
            xyz: [L, 0.0, 1.0],
        },
    ]);
    m.elements.push(Element {
        id: 2,
        nodes: [3, 4],
        section: "s".into(),
        orientation: None,
    });
    m.supports.push(Support {
        node: 3,
        fixed: Dof::ALL.to_vec(),
        springs: vec![],
    });
    m.load_cases[0].loads.push(Load {
        node: 4,
        branch: None,
        dof: Dof::Uy,
        value: P,
    });
    let s = Structure::build(&m).unwrap();
    let e = prepared(Family::SupportFlexibility, Site::AllSupports, vec![1, 3], &s);
    assert_eq!(e.names, ["c_all"]);
    let mut m2 = m.clone();
    e.apply(&mut m2, &[0.25f64.ln()]).unwrap();
    let k_uy = 12.0 * E * I / L.powi(3) / 0.25;
    let k_rz = 4.0 * E * I / L / 0.25;
    let want = P * L.powi(3) / (3.0 * E * I) + P / k_uy + P * L * L / k_rz;
    close(tip(&m2, 2, Dof::Uy), want);
    close(tip(&m2, 4, Dof::Uy), want);
}

#[test]
fn member_factors_scale_the_section_of_one_member_only() {
    let m = cantilever(Dof::Uy);
    let s = Structure::build(&m).unwrap();
    let e = prepared(Family::MemberStiffnessError, Site::Element(1), vec![1, 2], &s);
    assert_eq!(e.names, ["f_EA", "f_GJ", "f_EIz", "f_EIy"]);
    let mut m2 = m.clone();
    e.apply(&mut m2, &[0.0, 0.0, 0.6f64.ln(), 0.0]).unwrap();
    close(tip(&m2, 2, Dof::Uy), P * L.powi(3) / (3.0 * E * I * 0.6));
    // The member got its own section; the nominal one is untouched.
    assert_eq!(m2.sections.len(), 2);
    assert_eq!(m2.sections[0], m.sections[0]);
}

#[test]
fn modulus_only_member_factor_scales_bending_and_axial_but_not_torsion() {
    let s_of = |load| {
        let m = cantilever(load);
        let s = Structure::build(&m).unwrap();
        let e = prepared(Family::MemberStiffnessError, Site::Element(1), vec![1, 2], &s)
            .coarse()
            .unwrap();
        assert_eq!(e.names, ["f_E"]);
        assert_eq!(e.variant(), Some("modulus only"));
        let mut m2 = m.clone();
        e.apply(&mut m2, &[0.6f64.ln()]).unwrap();
        m2
    };
    // δ = PL³/3(fE)I, P L/(fE)A, and the twist T L/GJ unchanged.
    close(tip(&s_of(Dof::Uy), 2, Dof::Uy), P * L.powi(3) / (3.0 * E * I * 0.6));
    close(tip(&s_of(Dof::Ux), 2, Dof::Ux), P * L / (E * 0.6 * A));
    close(tip(&s_of(Dof::Rx), 2, Dof::Rx), P * L / (80e9 * 1e-8));
}

#[test]
fn one_plane_member_factor_scales_that_planes_inertia_only() {
    // The plane is the one whose first-order size is the larger: EI_z for `size` [0; 4], EI_y
    // when the EI_y part dominates.
    let tips = |size: &[f64], want: &str| {
        let m = cantilever(Dof::Uy);
        let s = Structure::build(&m).unwrap();
        let full = Effect::prepare(
            &candidate(Family::MemberStiffnessError, Site::Element(1), vec![1, 2]),
            size,
            &s,
            &[],
        )
        .unwrap();
        let variants = full.coarser();
        let e = variants
            .iter()
            .find(|v| v.names.len() == 1 && v.names[0] != "f_E")
            .unwrap();
        assert_eq!(e.variant(), Some(want));
        assert!(e.coarser().is_empty(), "a variant has no variants of its own");
        let at = |load| {
            let mut m2 = cantilever(load);
            e.apply(&mut m2, &[0.6f64.ln()]).unwrap();
            tip(&m2, 2, load)
        };
        (at(Dof::Uy), at(Dof::Uz), at(Dof::Ux))
    };
    let bend = |f: f64| P * L.powi(3) / (3.0 * E * I * f);
    let (uy, uz, ux) = tips(&[], "EI_z only");
    close(uy, bend(0.6));
    close(uz, bend(1.0));
    close(ux, P * L / (E * A));
    let (uy, uz, _) = tips(&[0.0, 0.0, 0.05, -0.2], "EI_y only");
    close(uy, bend(1.0));
    close(uz, bend(0.6));
}

#[test]
fn shear_deformation_sets_the_shear_areas_from_phi() {
    let m = cantilever(Dof::Uy);
    let s = Structure::build(&m).unwrap();
    let e = prepared(Family::ShearDeformation, Site::Element(1), vec![1, 2], &s);
    let phi: f64 = 0.3;
    let mut m2 = m.clone();
    e.apply(&mut m2, &[phi.ln(), phi.ln()]).unwrap();
    // Timoshenko cantilever: δ = PL³/3EI + PL/(G A_s), A_s = 12EI/(GΦL²).
    let As = 12.0 * E * I / (80e9 * phi * L * L);
    close(
        tip(&m2, 2, Dof::Uy),
        P * L.powi(3) / (3.0 * E * I) + P * L / (80e9 * As),
    );
}

#[test]
fn load_scale_and_sensor_gain_are_exact() {
    let m = cantilever(Dof::Uy);
    let s = Structure::build(&m).unwrap();
    let e = prepared(Family::LoadScale, Site::Global, vec![], &s);
    let mut m2 = m.clone();
    e.apply(&mut m2, &[0.9f64.ln()]).unwrap();
    close(tip(&m2, 2, Dof::Uy), 0.9 * tip(&m, 2, Dof::Uy));
    let l = DofLabel {
        node: 2,
        branch: None,
        dof: Dof::Uy,
    };
    let g = Effect::prepare(
        &candidate(Family::SensorGain, Site::Channel(l), vec![2]),
        &[],
        &s,
        &[(l, 1e-4)],
    )
    .unwrap();
    let b = Effect::prepare(
        &candidate(Family::SensorBias, Site::Channel(l), vec![2]),
        &[],
        &s,
        &[(l, 1e-4)],
    )
    .unwrap();
    let mut m3 = m.clone();
    g.apply(&mut m3, &[1.1f64.ln()]).unwrap();
    b.apply(&mut m3, &[3.0]).unwrap();
    assert_eq!(m3.sensor_corrections.len(), 1);
    assert!((m3.sensor_corrections[0].gain - 1.1).abs() < 1e-12);
    assert!((m3.sensor_corrections[0].bias - 3e-4).abs() < 1e-15);
}

#[test]
fn joint_offset_and_translational_springs_through_the_effect() {
    // Two-element cantilever joined at node 2 by a stiff 2-branch joint (k_J = 1e9).
    let kj = 1e9;
    let L1 = 0.5;
    let mut m = cantilever(Dof::Ux);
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
    m.elements.push(Element {
        id: 2,
        nodes: [2, 3],
        section: "s".into(),
        orientation: None,
    });
    m.load_cases[0].loads[0].node = 3;
    m.joints = vec![JointSpec {
        id: "J".into(),
        node: 2,
        branches: vec![1, 2],
        model: JointModelKind::Uncoupled,
        parameters: vec![kj; 3],
        rigid: vec![],
        offsets: vec![],
        kt: vec![],
        zone: vec![],
        known: false,
    }];
    let s = Structure::build(&m).unwrap();
    let off = prepared(Family::JointOffset, Site::JointBranch(0, 2), vec![2], &s);
    // θ_x = a / L_b along the branch axis: a rigid zone a = 0.1 m of branch 2.
    let a = 0.1;
    let mut m2 = m.clone();
    off.apply(&mut m2, &[a / (L - L1), 0.0, 0.0]).unwrap();
    close(tip(&m2, 3, Dof::Ux), P * (L - a) / (E * A));
    let kt = prepared(Family::JointTranslationalFlexibility, Site::Joint(0), vec![2], &s);
    assert_eq!(kt.n_params(), 6);
    let mut m3 = m.clone();
    kt.apply(&mut m3, &[1.0f64.ln(); 6]).unwrap();
    // c = 1: each branch end's axial spring equals its element's own EA/L.
    let want = P * L / (E * A) + P / (E * A / L1) + P / (E * A / (L - L1));
    close(tip(&m3, 3, Dof::Ux), want);
    // The nested variant, one factor per branch, gives the same springs for the same factors.
    let coarse = kt.coarse().unwrap();
    assert_eq!(coarse.names, ["c_b1", "c_b2"]);
    let mut m4 = m.clone();
    coarse.apply(&mut m4, &[1.0f64.ln(); 2]).unwrap();
    assert_eq!(m4.joints[0].kt, m3.joints[0].kt);
    close(tip(&m4, 3, Dof::Ux), want);
}

/// A cantilever of two members (nodes 1-2-3 along x), tip moment M about z at node 3.
fn two_member_cantilever() -> Model {
    let mut m = cantilever(Dof::Rz);
    m.nodes.push(Node {
        id: 3,
        xyz: [2.0 * L, 0.0, 0.0],
    });
    m.elements.push(Element {
        id: 2,
        nodes: [2, 3],
        section: "s".into(),
        orientation: None,
    });
    m.load_cases[0].loads[0].node = 3;
    m
}

#[test]
fn second_joint_adds_a_rotational_spring_at_the_node_in_each_plane() {
    let m = two_member_cantilever();
    let s = Structure::build(&m).unwrap();
    let full = prepared(Family::SecondFlexibleJoint, Site::Node(2), vec![2], &s);
    assert_eq!(full.names, ["kx", "ky", "kz"]);
    let k0 = full.physical(&[0.0; 3])[2].1;
    // The springs of the pair 1-2, in series with the members: θ_tip = M·2L/EI + M/k_z.
    let kz = 0.5 * 4.0 * E * I / L;
    let theta = [0.0, 0.0, (kz / k0).ln()];
    let mut m2 = m.clone();
    full.apply(&mut m2, &theta).unwrap();
    close(tip(&m2, 3, Dof::Rz), P * 2.0 * L / (E * I) + P / kz);
    // The one-spring variant at the same factor as the full effect's three equal factors.
    let one = full.coarse().unwrap();
    assert_eq!(
        (one.names.as_slice(), one.variant()),
        (&["k".to_string()][..], Some("one spring for every plane"))
    );
    let (mut a, mut b) = (m.clone(), m.clone());
    one.apply(&mut a, &[(kz / k0).ln()]).unwrap();
    full.apply(&mut b, &[(kz / k0).ln(); 3]).unwrap();
    assert_eq!(a.joints, b.joints);
    close(tip(&a, 3, Dof::Rz), P * 2.0 * L / (E * I) + P / kz);
}

/// `Effect::null_start` is where the effect vanishes: applied there, each family leaves the
/// tip displacement of the model without it unchanged, exactly for a factor, a load scale and
/// a sensor-free change, to the bounds' 1e-6 compliance or 1e3-times-stiff springs otherwise.
#[test]
fn null_start_leaves_the_model_as_it_was() {
    let check = |m: &Model, e: &Effect, node: u64, dof: Dof, rel: f64| {
        let mut m2 = m.clone();
        e.apply(&mut m2, &e.null_start()).unwrap();
        let (got, want) = (tip(&m2, node, dof), tip(m, node, dof));
        assert!(
            (got - want).abs() <= rel * want.abs(),
            "{}: {got:e} against {want:e}",
            e.label()
        );
    };
    let m = cantilever(Dof::Uy);
    let s = Structure::build(&m).unwrap();
    for (family, site, rel) in [
        (Family::MemberStiffnessError, Site::Element(1), 1e-12),
        (Family::LoadScale, Site::Global, 1e-12),
        (Family::ShearDeformation, Site::Element(1), 1e-3),
        (Family::SupportFlexibility, Site::Support(1), 1e-3),
    ] {
        let e = prepared(family, site, vec![1, 2], &s);
        check(&m, &e, 2, Dof::Uy, rel);
    }
    // The second joint: its springs at the upper bound, 1e3 x the members' 4EI/L.
    let m = two_member_cantilever();
    let s = Structure::build(&m).unwrap();
    let e = prepared(Family::SecondFlexibleJoint, Site::Node(2), vec![2], &s);
    check(&m, &e, 3, Dof::Rz, 1e-3);
    // The first-order start of a sizeable effect is not the null: the check can fail.
    let mut moved = m.clone();
    e.apply(&mut moved, &[0.0; 3]).unwrap();
    assert!((tip(&moved, 3, Dof::Rz) - tip(&m, 3, Dof::Rz)).abs() > 1e-3 * tip(&m, 3, Dof::Rz).abs());
}

/// An effect with no exact model change (a first-order-only family), or one whose site the
/// model it is applied to no longer has, is `NotApplicable`, naming the family, the location
/// and why.
#[test]
fn an_effect_without_a_model_change_is_a_named_error() {
    let m = cantilever(Dof::Uy);
    let s = Structure::build(&m).unwrap();
    let e = Effect::prepare(&candidate(Family::Custom, Site::Custom, vec![]), &[], &s, &[]).unwrap_err();
    assert!(
        matches!(&e, DiagnoseError::NotApplicable { family: Family::Custom, location, reason }
            if location == "test" && reason.contains("first order only")),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "custom at test: no exact model change for this effect (first order only)"
    );
    // Prepared on the cantilever, applied to a model without its support.
    let support = prepared(Family::SupportFlexibility, Site::Support(1), vec![1], &s);
    let mut free = m.clone();
    free.supports.clear();
    let theta = vec![0.0; support.n_params()];
    let e = apply_all(&free, std::slice::from_ref(&support), &theta).unwrap_err();
    assert!(
        matches!(&e, DiagnoseError::NotApplicable { family: Family::SupportFlexibility, reason, .. }
            if reason == "support gone"),
        "{e:?}"
    );
    assert_eq!(e.to_string(), "support_flexibility at test: support gone");
    let as_crate: flexjoint::Error = e.into();
    assert!(matches!(
        as_crate,
        flexjoint::Error::Diagnose(DiagnoseError::NotApplicable { .. })
    ));
}
