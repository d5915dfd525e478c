//! Translations read at a full joint's branch ends (issue 24; src/frame/readout.rs): the branch
//! end at the centre moves rigidly with its far node, u_b = u_far + a_b × θ_far, so the paper's
//! layout (readings and loads at the joint's branch ends) applies to a full joint. Checked by
//! reciprocity against the loads' carriage (Maxwell-Betti: a reading is the transpose of a
//! load), by the Jacobian against central differences, and by identification from exact
//! readings of that layout alone.
#![allow(non_snake_case)]

use flexjoint::analysis::{responses, solve};
use flexjoint::examples;
use flexjoint::frame::model::{Dof, DofLabel, Load, LoadCase, Model};
use flexjoint::frame::region::with_full_joints;
use flexjoint::identify::{identify, Options, Problem};
use flexjoint::joint::full;
use flexjoint::simulate::{simulate, SimulateOptions};
use flexjoint::Structure;
use rand::{Rng, SeedableRng};

/// The paper's cube with joint J7 as a full joint (the region of the cube's springs with
/// small zones, so that the arms are not all equal), and `cases` load cases of random forces
/// and moments at the joint's branch ends.
fn cube_full(cases: usize, seed: u64) -> Model {
    let mut m = examples::cube::cube();
    m.joints[0].zone = vec![0.02, 0.03, 0.015];
    // The cube's own loads act at the joint's centre, inside the full joint's region.
    m.load_cases.clear();
    let mut m = with_full_joints(&m, None).unwrap();
    let (node, branches) = (m.joints[0].node, m.joints[0].branches.clone());
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    m.load_cases = (0..cases)
        .map(|c| LoadCase {
            name: format!("c{c}"),
            loads: branches
                .iter()
                .flat_map(|&b| Dof::ALL.into_iter().map(move |dof| (b, dof)))
                .map(|(b, dof)| Load {
                    node,
                    branch: Some(b),
                    dof,
                    value: rng.random_range(-1.0..1.0) * if dof.is_rotation() { 10.0 } else { 100.0 },
                })
                .collect(),
        })
        .collect();
    m
}

/// Every DOF at every branch end of the full joint: the paper's sensor layout.
fn branch_ends(m: &Model) -> Vec<DofLabel> {
    let j = &m.joints[0];
    j.branches
        .iter()
        .flat_map(|&b| {
            Dof::ALL.into_iter().map(move |dof| DofLabel {
                node: j.node,
                branch: Some(b),
                dof,
            })
        })
        .collect()
}

fn unit_case(l: DofLabel) -> LoadCase {
    LoadCase {
        name: format!("{l}"),
        loads: vec![Load {
            node: l.node,
            branch: l.branch,
            dof: l.dof,
            value: 1.0,
        }],
    }
}

#[test]
fn a_branch_end_reading_is_the_transpose_of_a_branch_end_load() {
    let mut m = cube_full(1, 1);
    let ends = branch_ends(&m);
    m.load_cases = ends.iter().map(|&l| unit_case(l)).collect();
    let s = Structure::build(&m).unwrap();
    let U = solve(&s, &s.nominal_parameters()).unwrap().U;
    let read = responses(&s, &U, Some(&ends)).unwrap();
    // responses is case-major: read[c * n + i] is label i under the unit load at label c.
    let n = ends.len();
    let big = read.iter().fold(0.0f64, |x, r| x.max(r.value.abs()));
    let mut worst = 0.0f64;
    for c in 0..n {
        for i in 0..n {
            worst = worst.max((read[c * n + i].value - read[i * n + c].value).abs());
        }
    }
    assert!(worst <= 1e-10 * big, "flexibility asymmetry {worst:e} of {big:e}");
    // Not trivially symmetric: the translations do see the arms (a branch end's translation
    // under a unit moment at another end is not zero).
    let tr_rot = (0..n)
        .filter(|&c| ends[c].dof.is_rotation())
        .flat_map(|c| (0..n).filter(|&i| !ends[i].dof.is_rotation()).map(move |i| (c, i)))
        .fold(0.0f64, |x, (c, i)| x.max(read[c * n + i].value.abs()));
    assert!(tr_rot > 1e-6 * big, "no translation-rotation coupling ({tr_rot:e})");
}

#[test]
fn the_jacobian_of_branch_end_translations_matches_central_differences() {
    let m = cube_full(4, 2);
    let s = Structure::build(&m).unwrap();
    // Fewer measured DOFs than parameters (the adjoint form) and more (the forward form).
    let ends = branch_ends(&m);
    let few: Vec<DofLabel> = ends.iter().copied().filter(|l| !l.dof.is_rotation()).take(4).collect();
    let k0 = s.nominal_parameters();
    for labels in [few, ends] {
        let U = solve(&s, &k0).unwrap().U;
        let mut readings = responses(&s, &U, Some(&labels)).unwrap();
        readings.iter_mut().for_each(|r| r.sigma = Some(1e-6));
        let p = Problem::new(&s, &readings, None).unwrap();
        let k = p.flatten(&k0);
        let (_, J) = p.response_and_jacobian(&k, true).unwrap();
        let J = J.unwrap();
        let sc = p.scales(&k);
        let mut worst = 0.0f64;
        let mut big = 0.0f64;
        for q in 0..k.len() {
            let h = 1e-5 * sc[q];
            let (mut kp, mut km) = (k.clone(), k.clone());
            kp[q] += h;
            km[q] -= h;
            let (hp, _) = p.response_and_jacobian(&kp, false).unwrap();
            let (hm, _) = p.response_and_jacobian(&km, false).unwrap();
            for i in 0..hp.len() {
                let fd = (hp[i] - hm[i]) / (2.0 * h) * sc[q];
                let an = J[(i, q)] * sc[q];
                worst = worst.max((fd - an).abs());
                big = big.max(an.abs());
            }
        }
        assert!(big > 0.0);
        assert!(
            worst <= 1e-6 * big,
            "{} readings: FD mismatch {worst:e} of {big:e}",
            labels.len()
        );
    }
}

#[test]
fn exact_branch_end_readings_recover_a_full_joint() {
    // Truth: the region's stiffness scaled by 0.4 (every entry, so still positive definite);
    // start: the nominal region. Readings: every DOF at every branch end, nothing else.
    let m = cube_full(20, 3);
    let nominal = m.joints[0].parameters.clone();
    let mut t = m.clone();
    t.joints[0].parameters = nominal.iter().map(|k| 0.4 * k).collect();
    let truth = t.joints[0].parameters.clone();
    let s = Structure::build(&t).unwrap();
    let sim = simulate(
        &s,
        std::slice::from_ref(&truth),
        &branch_ends(&t),
        &SimulateOptions {
            relative: 0.0,
            weight_relative: 0.05,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(sim
        .readings
        .iter()
        .any(|r| !r.label.dof.is_rotation() && r.label.branch.is_some()));
    let p = Problem::new(&s, &sim.readings, None).unwrap();
    // Exact readings and a direction whose std is 50 times the entries' scale: the default
    // certificate (a predicted decrease of at most 1e-10) leaves about 1e-5 of that scale; two
    // more Gauss-Newton steps reach round-off.
    let opts = Options {
        decrease_tol: 1e-18,
        ..Options::default()
    };
    let est = identify(&p, std::slice::from_ref(&nominal), &opts).unwrap();
    assert!(est.converged, "{:?}", est.notes);
    assert!(
        est.chi2 / (est.dof as f64) < 1e-12,
        "chi2/dof {}",
        est.chi2 / est.dof as f64
    );
    let n = m.joints[0].branches.len();
    let sc = full::entry_scales(n, &truth);
    let worst = truth
        .iter()
        .zip(&est.values)
        .zip(&sc)
        .map(|((a, b), s)| (a - b).abs() / s)
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "largest error {worst} of sqrt(K_ii K_jj)");
}

#[test]
fn a_branch_end_whose_far_node_is_clamped_reads_nothing_and_is_named() {
    // The cube's joint J7 with a branch whose far node is supported in every DOF.
    let mut m = cube_full(1, 4);
    let j = m.joints[0].clone();
    let far = m
        .elements
        .iter()
        .find(|e| e.id == j.branches[0])
        .unwrap()
        .far_end(j.node);
    m.supports.push(flexjoint::frame::model::Support {
        node: far,
        fixed: Dof::ALL.to_vec(),
        springs: vec![],
    });
    let s = Structure::build(&m).unwrap();
    let l = DofLabel {
        node: j.node,
        branch: Some(j.branches[0]),
        dof: Dof::Uy,
    };
    let e = s.readout("reading 0", &l).unwrap_err();
    assert!(matches!(e, flexjoint::frame::FrameError::FixedDof { .. }), "{e}");
}
