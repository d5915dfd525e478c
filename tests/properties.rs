//! Structural properties: symmetric K, six rigid-body modes of an unsupported structure,
//! joints store no energy under a rigid rotation, parameter counts, and condensation
//! reproducing the full solution (section III).
#![allow(non_snake_case)]

use faer::{Mat, Side};
use flexjoint::analysis::solve;
use flexjoint::condense::condense;
use flexjoint::examples;
use flexjoint::frame::model::JointModelKind;
use flexjoint::joint::{coupled, JointModel};
use flexjoint::Structure;
use rand::{Rng, SeedableRng};

fn dense_structure_K(s: &Structure, params: &[Vec<f64>]) -> Mat<f64> {
    let n = s.n_dofs();
    let mut K = Mat::<f64>::zeros(n, n);
    for (i, j, v) in s.structure_triplets().into_iter().chain(s.joint_triplets(params)) {
        K[(i, j)] += v;
    }
    K
}

#[test]
fn stiffness_is_symmetric_for_both_examples() {
    for name in ["cube", "car"] {
        let s = Structure::build(&examples::by_name(name).unwrap()).unwrap();
        let K = dense_structure_K(&s, &s.nominal_parameters());
        assert!(flexjoint::asymmetry(K.as_ref()) < 1e-13, "{name}");
    }
}

#[test]
fn unsupported_cube_has_exactly_six_rigid_body_modes() {
    let mut m = examples::cube::cube();
    m.supports.clear();
    let s = Structure::build(&m).unwrap();
    let K = dense_structure_K(&s, &s.nominal_parameters());
    let ev = K.self_adjoint_eigenvalues(Side::Lower).unwrap();
    let top = ev.last().copied().unwrap();
    let zero = ev.iter().filter(|&&e| e.abs() < 1e-9 * top).count();
    assert_eq!(zero, 6, "eigenvalues: {:?}", &ev[..8]);
    assert!(ev[6] > 1e-7 * top);
    // and the solver reports it as a mechanism instead of returning garbage
    let err = solve(&s, &s.nominal_parameters()).unwrap_err().to_string();
    assert!(err.contains("mechanism") && err.contains("node"), "{err}");
}

fn random_spd(m: usize, rng: &mut impl Rng) -> Mat<f64> {
    let A = Mat::<f64>::from_fn(m, m, |_, _| rng.random_range(-1.0..1.0));
    let mut K = &A * A.transpose();
    for i in 0..m {
        K[(i, i)] += m as f64;
    }
    K
}

#[test]
fn rigid_rotation_of_a_joint_stores_no_energy() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for n in 2..=4 {
        for kind in [JointModelKind::Uncoupled, JointModelKind::Coupled] {
            let jm = JointModel::new("j", kind, n, &[], &[]).unwrap();
            let k: Vec<f64> = match kind {
                JointModelKind::Uncoupled => (0..jm.n_params()).map(|_| rng.random_range(1e3..1e5)).collect(),
                JointModelKind::Coupled => coupled::parameters(random_spd(3 * (n - 1), &mut rng).as_ref()),
                JointModelKind::Full => unreachable!("rotations only (the full joint: joint::full::tests)"),
                _ => unreachable!("the uncoupled and coupled models only"),
            };
            jm.check("j", &k).unwrap();
            let K = jm.stiffness(&k);
            let w: [f64; 3] = [rng.random(), rng.random(), rng.random()];
            let theta = Mat::<f64>::from_fn(3 * n, 1, |i, _| w[i % 3]);
            let e = (theta.transpose() * &K * &theta)[(0, 0)];
            let scale = K.norm_max() * theta.norm_max().powi(2);
            assert!(e.abs() < 1e-12 * scale, "n={n} {kind}: {e}");
            // a relative rotation does store energy
            let mut rel = theta.clone();
            rel[(0, 0)] += 0.1;
            assert!((rel.transpose() * &K * &rel)[(0, 0)] > 0.0);
        }
    }
}

#[test]
fn parameter_counts() {
    for (n, unc, cou) in [(2, 3, 6), (3, 9, 21), (4, 18, 45)] {
        assert_eq!(
            JointModel::new("j", JointModelKind::Uncoupled, n, &[], &[])
                .unwrap()
                .n_params(),
            unc
        );
        assert_eq!(
            JointModel::new("j", JointModelKind::Coupled, n, &[], &[])
                .unwrap()
                .n_params(),
            cou
        );
        assert_eq!(JointModel::count(JointModelKind::Uncoupled, n), Some(unc));
        assert_eq!(JointModel::count(JointModelKind::Coupled, n), Some(cou));
    }
    let r = JointModel::new("j", JointModelKind::Uncoupled, 3, &["kx23".into()], &[]).unwrap();
    assert_eq!(r.n_params(), 8);
    assert!(!r.names.contains(&"kx23".to_string()));
}

fn random_params(s: &Structure, rng: &mut impl Rng) -> Vec<Vec<f64>> {
    s.joints()
        .iter()
        .map(|j| match j.model.kind {
            JointModelKind::Uncoupled => j.nominal.iter().map(|v| v * rng.random_range(0.2..5.0)).collect(),
            JointModelKind::Coupled => {
                let mut K = random_spd(3 * (j.branches.len() - 1), rng);
                K *= faer::Scale(1e5);
                coupled::parameters(K.as_ref())
            }
            JointModelKind::Full => {
                let mut K = random_spd(6 * (j.branches.len() - 1), rng);
                K *= faer::Scale(1e5);
                coupled::parameters(K.as_ref())
            }
            kind => unimplemented!("no random parameters for a {kind:?} joint"),
        })
        .collect()
}

#[test]
fn condensed_solution_equals_full_solution() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    for name in ["cube", "car"] {
        for kind in [JointModelKind::Uncoupled, JointModelKind::Coupled] {
            let mut m = examples::by_name(name).unwrap();
            if kind == JointModelKind::Coupled {
                m.joints[0].model = kind;
                let K = random_spd(6, &mut rng);
                m.joints[0].parameters = coupled::parameters((K * faer::Scale(1e5)).as_ref());
            }
            let s = Structure::build(&m).unwrap();
            let away: Vec<usize> = s
                .sensor_set("away")
                .unwrap()
                .iter()
                .map(|l| s.dof_of("t", l).unwrap())
                .collect();
            let c = condense(&s, &away).unwrap();
            for _ in 0..3 {
                let p = random_params(&s, &mut rng);
                let full = solve(&s, &p).unwrap().U;
                let UR = c.solve(&s, &p).unwrap();
                let scale = full.norm_max();
                for (a, &g) in c.retained.iter().enumerate() {
                    for cse in 0..s.n_cases() {
                        assert!((UR[(a, cse)] - full[(g, cse)]).abs() <= 1e-10 * scale, "{name} {kind}");
                    }
                }
                let U = c.expand(&s, &UR);
                assert!((&U - &full).norm_max() <= 1e-10 * scale, "{name} {kind} expand");
            }
        }
    }
}

/// Global DOF of branch `branch`'s rz at the cube's joint node 7.
fn rz_at_7(s: &Structure, branch: u64) -> usize {
    s.dof_of(
        "t",
        &flexjoint::DofLabel {
            node: 7,
            branch: Some(branch),
            dof: flexjoint::Dof::Rz,
        },
    )
    .unwrap()
}

#[test]
fn rigid_pair_ties_the_two_rotations() {
    let mut m = examples::cube::cube();
    m.joints[0].rigid = vec!["kz12".into()];
    m.joints[0].parameters = vec![1e4; 8];
    let s = Structure::build(&m).unwrap();
    assert_eq!(s.n_dofs(), 53);
    let U = solve(&s, &s.nominal_parameters()).unwrap().U;
    let g6 = rz_at_7(&s, 6);
    let g7 = rz_at_7(&s, 7);
    assert_eq!(g6, g7);
    // very stiff spring converges to the tie
    let mut m2 = examples::cube::cube();
    m2.joints[0].parameters[2] = 1e12;
    let s2 = Structure::build(&m2).unwrap();
    let U2 = solve(&s2, &s2.nominal_parameters()).unwrap().U;
    let h = rz_at_7(&s2, 6);
    assert!((U2[(h, 0)] - U[(g6, 0)]).abs() < 1e-5 * U[(g6, 0)].abs().max(1e-12));
}
