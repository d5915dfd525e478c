//! The full joint (docs/joint-models.md, "The full joint"): a joint's region as one
//! 6(n−1) x 6(n−1) matrix on its branches' far nodes. Its region conversion reproduces the
//! beam model exactly, its estimator recovers a full joint from exact readings of a
//! structure with loops (the cube), and the inputs it does not take are named errors.
#![allow(non_snake_case)]

use flexjoint::analysis::solve;
use flexjoint::examples;
use flexjoint::frame::model::{Dof, DofLabel, JointModelKind, Load, LoadCase, Model};
use flexjoint::frame::region::{full_parameters, region_stiffness, with_full_joints};
use flexjoint::identify::{identify, Options, Problem};
use flexjoint::joint::{convert_parameters, full, JointError};
use flexjoint::simulate::{joint_load_cases, simulate, Layout, SimulateOptions};
use flexjoint::{Error, Structure};

/// The paper's cube with loads on the far nodes of the joint's branches only (nodes 6, 8, 3;
/// node 7, the joint, is inside a full joint's region) and one sensor set of every DOF of
/// every other node.
fn cube_away(cases: usize, seed: u64) -> Model {
    let mut m = examples::cube::cube();
    m.load_cases = joint_load_cases(&m, "J7", Layout::Away, cases, 100.0, 10.0, seed).unwrap();
    let labels: Vec<DofLabel> = (1..=8u64)
        .filter(|&n| n != 7 && n != 1)
        .flat_map(|node| {
            Dof::ALL.into_iter().map(move |dof| DofLabel {
                node,
                branch: None,
                dof,
            })
        })
        .collect();
    m.sensors = [("far".to_string(), labels)].into_iter().collect();
    m
}

#[test]
fn the_region_as_a_full_joint_reproduces_the_beam_model() {
    let beams = cube_away(6, 3);
    let s = Structure::build(&beams).unwrap();
    let U = solve(&s, &s.nominal_parameters()).unwrap().U;
    let fm = with_full_joints(&beams, None).unwrap();
    assert_eq!(fm.joints[0].model, JointModelKind::Full);
    assert_eq!(fm.joints[0].parameters.len(), 78);
    let f = Structure::build(&fm).unwrap();
    let Uf = solve(&f, &f.nominal_parameters()).unwrap().U;
    let scale = U.norm_max();
    let mut compared = 0;
    for node in (1..=8u64).filter(|&n| n != 7) {
        for dof in Dof::ALL {
            let l = DofLabel {
                node,
                branch: None,
                dof,
            };
            let (a, b) = (s.dof_of("t", &l).unwrap(), f.dof_of("t", &l).unwrap());
            for c in 0..s.n_cases() {
                assert!(
                    (U[(a, c)] - Uf[(b, c)]).abs() <= 1e-10 * scale,
                    "{l} case {c}: {} vs {}",
                    U[(a, c)],
                    Uf[(b, c)]
                );
                compared += 1;
            }
        }
    }
    assert_eq!(compared, 7 * 6 * 6);
    // Energies: one row per model element (the rigid branches store none), and the total is the
    // beam model's (the region's energy is now the joint's).
    let (sol, solf) = (
        solve(&s, &s.nominal_parameters()).unwrap(),
        solve(&f, &f.nominal_parameters()).unwrap(),
    );
    assert_eq!(solf.element_energy.nrows(), beams.elements.len());
    for (i, e) in beams.elements.iter().enumerate() {
        if [6, 7, 11].contains(&e.id) {
            assert_eq!(solf.element_energy[(i, 0)], 0.0);
        } else {
            let (a, b) = (sol.element_energy[(i, 0)], solf.element_energy[(i, 0)]);
            assert!(
                (a - b).abs() <= 1e-9 * a.abs().max(1e-300),
                "element {}: {a} vs {b}",
                e.id
            );
        }
    }
    for c in 0..s.n_cases() {
        let (a, b) = (sol.total_energy[c], solf.total_energy[c]);
        assert!((a - b).abs() <= 1e-9 * a.abs(), "case {c}: {a} vs {b}");
    }
    // The region has no support, so it is exactly (T R)ᵀ K_f (T R).
    let (K_region, arms) = region_stiffness(&s, 0).unwrap();
    let Kf = full::matrix(3, &full_parameters(&s, 0).unwrap());
    assert!(full::region_residual(K_region.as_ref(), Kf.as_ref(), &arms) < 1e-12);
    assert_eq!(arms[0], [0.0, -0.2, 0.0]); // element 6, node 7 (0.2, 0.2, 0.2) to node 6 (0.2, 0, 0.2)
}

/// A full joint that is not the beams' region: the cube's region with a rigid zone and
/// softer springs, converted.
/// Exact readings of the "far" sensor set at the full joint's parameters `truth`, weighted as
/// 5 % of each reading.
fn exact_far_readings(s: &Structure, truth: &[f64]) -> flexjoint::simulate::Simulated {
    simulate(
        s,
        &[truth.to_vec()],
        &s.sensor_set("far").unwrap(),
        &SimulateOptions {
            relative: 0.0,
            weight_relative: 0.05,
            ..Default::default()
        },
    )
    .unwrap()
}

fn cube_full_truth() -> (Model, Vec<f64>) {
    let mut m = cube_away(20, 5);
    m.joints[0].zone = vec![0.02, 0.03, 0.015];
    m.joints[0].parameters = m.joints[0].parameters.iter().map(|k| 0.3 * k).collect();
    let t = with_full_joints(&m, None).unwrap();
    let k = t.joints[0].parameters.clone();
    (t, k)
}

#[test]
fn exact_readings_recover_a_full_joint_in_a_structure_with_loops() {
    let (truth_model, truth) = cube_full_truth();
    let s = Structure::build(&truth_model).unwrap();
    let sim = exact_far_readings(&s, &truth);
    // Start: the region of the plain cube (no zone, the paper's springs), 1e4 N·m/rad.
    let start = with_full_joints(&cube_away(20, 5), None).unwrap().joints[0]
        .parameters
        .clone();
    let p = Problem::new(&s, &sim.readings, None).unwrap();
    // Exact readings: the default certificate (a predicted decrease of at most 1e-10) leaves a
    // few 1e-6 of the entries' scale in the poorly determined directions; a tighter one
    // reaches round-off.
    let opts = Options {
        decrease_tol: 1e-18,
        ..Options::default()
    };
    let est = identify(&p, std::slice::from_ref(&start), &opts).unwrap();
    assert!(est.converged, "{:?}", est.notes);
    assert!(
        est.chi2 / (est.dof as f64) < 1e-12,
        "chi2/dof {}",
        est.chi2 / est.dof as f64
    );
    let sc_true = full::entry_scales(3, &truth);
    let worst = truth
        .iter()
        .zip(&est.values)
        .zip(&sc_true)
        .map(|((t, e), s)| (t - e).abs() / s)
        .fold(0.0, f64::max);
    let moved = truth
        .iter()
        .zip(&start)
        .zip(&sc_true)
        .map(|((t, e), s)| (t - e).abs() / s)
        .fold(0.0, f64::max);
    assert!(moved > 0.1, "the start is the truth ({moved})");
    assert!(worst < 1e-6, "largest error {worst} of sqrt(K_ii K_jj)");
    // Eq. 10 in the stiffness entries: symmetric, finite, positive on the diagonal.
    assert!(est.std.iter().all(|v| v.is_finite() && *v > 0.0));
}

/// A T-joint of square tubes (the shell generator's ladder-frame T as a beam model): a chord
/// along x clamped at x = −0.5, a branch along +y; the joint's branch elements end at the
/// interfaces 0.16 m (chord) and 0.14 m (branch) from the centre; 16 load cases on all six
/// DOFs of the interfaces, every DOF of every other node measured.
fn tee(zone: Option<[f64; 3]>, k: f64) -> Model {
    let node = |id: u64, x: f64, y: f64| serde_json::json!({"id": id, "xyz": [x, y, 0.0]});
    let el = |id: u64, a: u64, b: u64, sec: &str| serde_json::json!({"id": id, "nodes": [a, b], "section": sec, "orientation": [0.0, 0.0, 1.0]});
    let shs = |id: &str, a: f64, i: f64| {
        serde_json::json!({"id": id, "E": 2.1e11, "G": 8.08e10, "A": a, "Iy": i, "Iz": i, "J": 1.5 * i,
                           "Asy": 0.42 * a, "Asz": 0.42 * a})
    };
    let measured: Vec<u64> = vec![11, 12, 21, 22, 23, 31, 32, 33];
    let mut joint = serde_json::json!({"id": "J1", "node": 1, "branches": [11, 21, 31], "model": "uncoupled",
                                       "parameters": vec![k; 9]});
    if let Some(z) = zone {
        joint["zone"] = serde_json::json!(z);
    }
    let text = serde_json::json!({
        "format": "flexjoint.model/1", "name": "tee",
        "nodes": [node(1, 0.0, 0.0), node(11, -0.16, 0.0), node(12, -0.33, 0.0), node(13, -0.5, 0.0),
                  node(21, 0.16, 0.0), node(22, 0.33, 0.0), node(23, 0.5, 0.0),
                  node(31, 0.0, 0.14), node(32, 0.0, 0.37), node(33, 0.0, 0.6)],
        "sections": [shs("chord", 9.24e-4, 9.13e-7), shs("branch", 3.84e-4, 1.47e-7)],
        "elements": [el(11, 1, 11, "chord"), el(12, 11, 12, "chord"), el(13, 12, 13, "chord"),
                     el(21, 1, 21, "chord"), el(22, 21, 22, "chord"), el(23, 22, 23, "chord"),
                     el(31, 1, 31, "branch"), el(32, 31, 32, "branch"), el(33, 32, 33, "branch")],
        "supports": [{"node": 13, "fixed": ["ux", "uy", "uz", "rx", "ry", "rz"]}],
        "joints": [joint],
        "load_cases": [],
        "sensors": {"far": measured.iter().flat_map(|&n| ["ux", "uy", "uz", "rx", "ry", "rz"]
            .map(|d| serde_json::json!({"node": n, "dof": d}))).collect::<Vec<_>>()},
    })
    .to_string();
    let mut m = flexjoint::io::model_from_json(&text, "tee").unwrap();
    m.load_cases = joint_load_cases(&m, "J1", Layout::Away, 16, 300.0, 30.0, 4).unwrap();
    m
}

/// vech(K_f⁻¹) of a full joint's parameters (12 x 12), by NumPy-free Gauss-Jordan here: the
/// test's own inverse, not the estimator's.
#[allow(clippy::needless_range_loop)] // an index-for-index Gauss-Jordan reads best
fn compliance_of(k: &[f64]) -> Vec<f64> {
    let m = 12;
    let mut a = vec![vec![0.0; 2 * m]; m];
    let mut p = 0;
    for i in 0..m {
        for j in i..m {
            a[i][j] = k[p];
            a[j][i] = k[p];
            p += 1;
        }
        a[i][m + i] = 1.0;
    }
    for c in 0..m {
        let piv = (c..m).max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs())).unwrap();
        a.swap(c, piv);
        let d = a[c][c];
        for v in a[c].iter_mut() {
            *v /= d;
        }
        for r in 0..m {
            if r != c {
                let f = a[r][c];
                let row = a[c].clone();
                for (x, y) in a[r].iter_mut().zip(row) {
                    *x -= f * y;
                }
            }
        }
    }
    (0..m)
        .flat_map(|i| (i..m).map(move |j| (i, j)))
        .map(|(i, j)| 0.5 * (a[i][m + j] + a[j][m + i]))
        .collect()
}

/// Over eight noise draws (5 %): the estimate's χ²/dof is where a correct model's must be
/// (4 std of the χ² distribution), the compliance entries' std (`information_coordinates`)
/// are honest (the mean of ((truth − estimate)/std)² over all seeds and entries within
/// 0.6-1.4: over 24 seeds its per-seed value has a spread of 0.37, so 8 seeds give 0.13 and the
/// band is 3 of those; a std off by 1.5x moves it to 0.44 or 2.25), and the stiffness entries' std are
/// conservative, never overconfident (that mean at most 1.5; it is far below 1 where a
/// direction of the region is nearly rigid, docs/joint-models.md).
#[test]
fn noisy_readings_fit_to_the_noise_level_with_honest_std() {
    let (mc, mk) = noisy_tee_fits(1..=8);
    assert!((0.6..1.4).contains(&mc), "compliance: mean z^2 = {mc}");
    assert!(mk <= 1.5, "stiffness: mean z^2 = {mk}");
}

/// The 24-seed figures docs/joint-models.md quotes (compliance 1.03, stiffness 0.15), with
/// the band 3 spreads of a 24-seed mean wide:
/// `cargo test --release --test full_joint -- --ignored --nocapture`.
#[test]
#[ignore = "the docs' 24-seed measurement; the 8-seed test above runs in CI"]
fn twenty_four_seeds_of_the_std_honesty_measurement() {
    let (mc, mk) = noisy_tee_fits(1..=24);
    eprintln!("24 seeds: mean ((truth - estimate)/std)^2 compliance {mc:.3}, stiffness {mk:.3}");
    assert!((0.77..1.23).contains(&mc), "compliance: mean z^2 = {mc}");
    assert!(mk <= 1.5, "stiffness: mean z^2 = {mk}");
}

/// The beam tee's full joint fitted from 5 %-noise readings of each seed (each fit must
/// converge with χ²/dof within 4 std of the χ² distribution), and the mean of
/// ((truth − estimate)/std)² over seeds and entries: of the compliance entries, of the stiffness
/// entries.
fn noisy_tee_fits(seeds: std::ops::RangeInclusive<u64>) -> (f64, f64) {
    let truth_model = with_full_joints(&tee(Some([0.06, 0.05, 0.04]), 3e4), None).unwrap();
    let truth = truth_model.joints[0].parameters.clone();
    let truth_c = compliance_of(&truth);
    let s = Structure::build(&truth_model).unwrap();
    let sensors = s.sensor_set("far").unwrap();
    let start = with_full_joints(&tee(None, 1e5), None).unwrap().joints[0]
        .parameters
        .clone();
    let (mut zc2, mut zk2) = (vec![], vec![]);
    for seed in seeds {
        let sim = simulate(
            &s,
            std::slice::from_ref(&truth),
            &sensors,
            &SimulateOptions {
                relative: 0.05,
                seed,
                ..Default::default()
            },
        )
        .unwrap();
        let p = Problem::new(&s, &sim.readings, None).unwrap();
        // The iteration limit the bindings use for a full joint (compliance::MAX_ITERATIONS).
        let opts = Options {
            max_iterations: flexjoint::identify::default_max_iterations(&s),
            ..Options::default()
        };
        let est = identify(&p, std::slice::from_ref(&start), &opts).unwrap();
        assert!(est.converged, "seed {seed}: {:?}", est.notes);
        // The figures docs/joint-models.md quotes (shown with --nocapture).
        eprintln!("seed {seed}: chi2 {:.8} in {} iterations", est.chi2, est.iterations);
        let dof = est.dof as f64;
        let r = est.chi2 / dof;
        assert!(
            (r - 1.0).abs() < 4.0 * (2.0 / dof).sqrt(),
            "seed {seed}: chi2/dof {r}, {:?}",
            est.notes
        );
        let ic = est
            .information_coordinates
            .as_ref()
            .expect("a full joint reports its compliance");
        assert_eq!(ic.names[0], "J1.c1_1");
        zc2.extend(
            truth_c
                .iter()
                .zip(&ic.values)
                .zip(&ic.std)
                .map(|((t, e), sd)| ((t - e) / sd).powi(2)),
        );
        zk2.extend(
            truth
                .iter()
                .zip(&est.values)
                .zip(&est.std)
                .map(|((t, e), sd)| ((t - e) / sd).powi(2)),
        );
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    (mean(&zc2), mean(&zk2))
}

#[test]
fn what_a_full_joint_does_not_take_is_a_named_error() {
    let full_cube = with_full_joints(&cube_away(6, 1), None).unwrap();
    // kt (or a zone, offsets, rigid pairs) on a full joint.
    let mut m = full_cube.clone();
    m.joints[0].kt = vec![[1e8; 3]; 3];
    assert!(matches!(
        Structure::build(&m).unwrap_err(),
        Error::Joint(JointError::NotForFull { field: "kt", .. })
    ));
    // A load at the centre, inside the rigid region.
    let mut m = full_cube.clone();
    m.load_cases.push(LoadCase {
        name: "centre".into(),
        loads: vec![Load {
            node: 7,
            branch: None,
            dof: Dof::Ux,
            value: 1.0,
        }],
    });
    let e = Structure::build(&m).unwrap_err();
    assert!(
        matches!(
            &e,
            Error::Frame(flexjoint::frame::FrameError::InsideFullJoint { node: 7, .. })
        ),
        "{e}"
    );
    // The original cube loads and measures node 7: its conversion says so.
    let e = with_full_joints(&examples::cube::cube(), None).unwrap_err();
    assert!(e.to_string().contains("centre of the full joint 'J7'"), "{e}");
    // A branch whose far node is another joint's node.
    let mut m = cube_away(6, 1);
    m.joints[0].model = JointModelKind::Full;
    m.joints[0].parameters = full_cube.joints[0].parameters.clone();
    let mut second = m.joints[0].clone();
    second.id = "J6".into();
    second.node = 6;
    second.model = JointModelKind::Uncoupled;
    second.branches = m
        .elements
        .iter()
        .filter(|e| e.nodes.contains(&6))
        .map(|e| e.id)
        .collect();
    second.parameters = vec![1e4; 3 * second.branches.len() * (second.branches.len() - 1) / 2];
    m.joints.push(second);
    assert!(matches!(
        Structure::build(&m).unwrap_err(),
        Error::Joint(JointError::FullBranchEnd { node: 6, .. })
    ));
    // No conversion without geometry, and no diagnosis yet.
    assert!(matches!(
        convert_parameters("J", JointModelKind::Uncoupled, 3, &[1e4; 9], JointModelKind::Full),
        Err(JointError::NoConversion { .. })
    ));
    assert!(matches!(
        flexjoint::joint::refuse_full(&full_cube, "the diagnosis"),
        Err(JointError::FullUnsupported { .. })
    ));
    // The region of a joint that is already full is its K_f: refused, not a panic.
    let fs = Structure::build(&full_cube).unwrap();
    assert!(matches!(
        region_stiffness(&fs, 0),
        Err(Error::Joint(JointError::FullUnsupported { .. }))
    ));
    // A start whose stiffness spans 1e15 (positive definite, but its compliance cannot be
    // formed) is refused by name.
    let m = 12;
    let diag: Vec<f64> = (0..m).map(|i| if i == 0 { 1e19 } else { 1e4 }).collect();
    let start: Vec<f64> = (0..m)
        .flat_map(|i| (i..m).map(move |j| (i, j)))
        .map(|(i, j)| if i == j { diag[i] } else { 0.0 })
        .collect();
    let sim_model = with_full_joints(&cube_away(20, 5), None).unwrap();
    let ss = Structure::build(&sim_model).unwrap();
    let sim = simulate(
        &ss,
        &ss.nominal_parameters(),
        &ss.sensor_set("far").unwrap(),
        &SimulateOptions {
            relative: 0.05,
            seed: 1,
            ..Default::default()
        },
    )
    .unwrap();
    let p = Problem::new(&ss, &sim.readings, None).unwrap();
    let e = identify(&p, &[start], &Options::default()).unwrap_err();
    assert!(e.to_string().contains("too ill-conditioned"), "{e}");
    let e = with_full_joints(&cube_away(6, 1), Some("J9")).unwrap_err();
    assert!(e.to_string().contains("J9"), "{e}");
    // A full joint of more branches than MAX_FULL_BRANCHES is refused before allocation.
    assert!(matches!(
        flexjoint::joint::check_branches("J", JointModelKind::Full, flexjoint::joint::MAX_FULL_BRANCHES + 1),
        Err(JointError::TooManyBranches { .. })
    ));
}

/// Two branches, the second's far node clamped, nothing else at the first's far node: the
/// joint alone carries a load at branch 1's end at the centre, so that K_f d = f with d the
/// centre motion of branch 1 (src/joint/full.rs) — the closed form behind the paper's layout
/// on a full joint (issue 24): rotations and loads at (centre, branch) are the far node's.
fn two_branch_full(k: &[f64], loads: Vec<Load>) -> Model {
    let text = serde_json::json!({
        "format": "flexjoint.model/1", "name": "two",
        "nodes": [{"id": 1, "xyz": [0.0, 0.0, 0.0]}, {"id": 2, "xyz": [0.3, 0.1, 0.0]},
                  {"id": 3, "xyz": [-0.4, 0.0, 0.2]}],
        "sections": [{"id": "s", "E": 2.1e11, "G": 8.08e10, "A": 1e-3, "Iy": 1e-6, "Iz": 1e-6, "J": 1.5e-6}],
        "elements": [{"id": 11, "nodes": [1, 2], "section": "s", "orientation": [0.0, 0.0, 1.0]},
                     {"id": 12, "nodes": [1, 3], "section": "s", "orientation": [0.0, 1.0, 0.0]}],
        "supports": [{"node": 3, "fixed": ["ux", "uy", "uz", "rx", "ry", "rz"]}],
        "joints": [{"id": "J", "node": 1, "branches": [11, 12], "model": "full", "parameters": k}],
        "load_cases": [], "sensors": {},
    })
    .to_string();
    let mut m = flexjoint::io::model_from_json(&text, "two").unwrap();
    m.load_cases = vec![LoadCase {
        name: "c".into(),
        loads,
    }];
    m
}

#[test]
fn rotations_and_loads_at_a_branch_end_are_the_far_nodes_through_the_rigid_arm() {
    // An SPD K_f (6 x 6): B Bᵀ + 6 I scaled to N/m, N, N·m/rad by D.
    let d: [f64; 6] = [1e7, 2e7, 1.5e7, 3e4, 2e4, 4e4];
    let b: Vec<f64> = (0..36).map(|i| ((i * 7 % 11) as f64 - 5.0) / 5.0).collect();
    let mut K = [[0.0; 6]; 6];
    for r in 0..6 {
        for c in 0..6 {
            let bb: f64 = (0..6).map(|t| b[6 * r + t] * b[6 * c + t]).sum();
            K[r][c] = (bb + if r == c { 6.0 } else { 0.0 }) * (d[r] * d[c]).sqrt();
        }
    }
    let k: Vec<f64> = (0..6)
        .flat_map(|r| (r..6).map(move |c| (r, c)))
        .map(|(r, c)| K[r][c])
        .collect();
    let (fy, mz) = (100.0, 7.0);
    let at = |dof: Dof, value: f64| Load {
        node: 1,
        branch: Some(11),
        dof,
        value,
    };
    let m = two_branch_full(&k, vec![at(Dof::Uy, fy), at(Dof::Rz, mz)]);
    let s = Structure::build(&m).unwrap();
    let U = solve(&s, &s.nominal_parameters()).unwrap().U;
    // d = K_f⁻¹ f by the test's own Gauss-Jordan on the 6 x 6.
    let f = [0.0, fy, 0.0, 0.0, 0.0, mz];
    let mut a: Vec<Vec<f64>> = (0..6).map(|r| K[r].iter().copied().chain([f[r]]).collect()).collect();
    for p in 0..6 {
        let piv = a[p][p];
        let row = a[p].clone();
        for (r, ar) in a.iter_mut().enumerate() {
            if r != p {
                let t = ar[p] / piv;
                ar.iter_mut().zip(&row).for_each(|(x, y)| *x -= t * y);
            }
        }
    }
    let dvec: Vec<f64> = (0..6).map(|r| a[r][6] / a[r][r]).collect();
    let label = |node: u64, branch: Option<u64>, dof: Dof| DofLabel { node, branch, dof };
    // θ_b at the centre = θ of the far node, read through the branch-end label.
    for r in 0..3 {
        let g = s.dof_of("t", &label(1, Some(11), Dof::ALL[3 + r])).unwrap();
        assert_eq!(g, s.dof_of("t", &label(2, None, Dof::ALL[3 + r])).unwrap());
        let want = dvec[3 + r];
        assert!(
            (U[(g, 0)] - want).abs()
                <= 1e-10
                    * want
                        .abs()
                        .max(1e-3 * dvec[3..].iter().fold(0.0f64, |x, y| x.max(y.abs()))),
            "r{r}: {} vs {want}",
            U[(g, 0)]
        );
    }
    // The far node's translation u_far = d_u − a × θ, a = x_far − x_centre.
    let arm = [0.3, 0.1, 0.0];
    let th = [dvec[3], dvec[4], dvec[5]];
    let cross = [
        arm[1] * th[2] - arm[2] * th[1],
        arm[2] * th[0] - arm[0] * th[2],
        arm[0] * th[1] - arm[1] * th[0],
    ];
    let umax = dvec[..3].iter().fold(0.0f64, |x, y| x.max(y.abs()));
    for t in 0..3 {
        let g = s.dof_of("t", &label(2, None, Dof::ALL[t])).unwrap();
        let want = dvec[t] - cross[t];
        assert!((U[(g, 0)] - want).abs() <= 1e-9 * umax, "u{t}: {} vs {want}", U[(g, 0)]);
    }
    // A translation at the branch end is read as u_far + a × θ_far: the closed form's d_u.
    let ends: Vec<DofLabel> = (0..3).map(|t| label(1, Some(11), Dof::ALL[t])).collect();
    let read = flexjoint::analysis::responses(&s, &U, Some(&ends)).unwrap();
    for t in 0..3 {
        let want = dvec[t];
        assert!(
            (read[t].value - want).abs() <= 1e-9 * umax,
            "branch-end u{t}: {} vs {want}",
            read[t].value
        );
    }
    // It is no one DOF: where one DOF is needed, a named error naming the far node.
    let e = s.dof_of("reading 0", &label(1, Some(11), Dof::Ux)).unwrap_err();
    assert!(
        matches!(
            e,
            flexjoint::frame::FrameError::FullJointBranchTranslation { far: 2, branch: 11, .. }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("far node 2"), "{e}");
    // A branch that is not the joint's is named as such.
    assert!(matches!(
        s.dof_of("t", &label(1, Some(99), Dof::Rx)).unwrap_err(),
        flexjoint::frame::FrameError::NotABranch { branch: 99, .. }
    ));
}

/// Too few load cases for a full joint: the readings of c < 12 independent wrenches determine
/// C_f w for w in their span W only, so the symmetric compliances with C_f W = 0, of dimension
/// (12 − c)(13 − c)/2, are not seen (the closed form this checks, every DOF of every other node
/// measured). By default the design is refused by name; with `refuse_undetermined` false the
/// fit reaches the exact readings to round-off, χ²'s dof count n − (78 − (12 − c)(13 − c)/2),
/// and every stiffness entry's std is withheld (`not_determined`, `covariance::finish`).
#[test]
fn too_few_load_cases_for_a_full_joint_are_fitted_and_their_blind_directions_counted() {
    for cases in [4usize, 6, 9] {
        let mut m = cube_away(cases, 3);
        m.joints[0].parameters = m.joints[0].parameters.iter().map(|k| 0.5 * k).collect();
        let truth_model = with_full_joints(&m, None).unwrap();
        let truth = truth_model.joints[0].parameters.clone();
        let s = Structure::build(&truth_model).unwrap();
        let sim = exact_far_readings(&s, &truth);
        let start = with_full_joints(&cube_away(cases, 3), None).unwrap().joints[0]
            .parameters
            .clone();
        let p = Problem::new(&s, &sim.readings, None).unwrap();
        let refused = identify(&p, std::slice::from_ref(&start), &Options::default());
        assert!(
            matches!(
                refused,
                Err(Error::Identify(
                    flexjoint::identify::IdentifyError::NotIdentifiable { .. }
                ))
            ),
            "{cases} cases: {refused:?}"
        );
        let opts = Options {
            refuse_undetermined: false,
            ..Options::default()
        };
        let est = identify(&p, std::slice::from_ref(&start), &opts).unwrap();
        let blind = (12 - cases) * (13 - cases) / 2;
        assert_eq!(est.dof, sim.readings.len() - (78 - blind), "{cases} cases");
        assert!(est.chi2 / (est.dof as f64) < 1e-12, "{cases} cases: chi2 {}", est.chi2);
        assert_eq!(est.not_determined, (0..78).collect::<Vec<_>>(), "{cases} cases");
        assert!(
            est.std.iter().all(|v| v.is_nan()),
            "{cases} cases: withheld std are NaN"
        );
        let c = est.information_coordinates.as_ref().unwrap();
        assert!(!c.not_determined.is_empty() && c.not_determined.iter().all(|&i| c.std[i].is_nan()));
        assert!(
            est.notes
                .iter()
                .any(|n| n.contains(&format!("{blind} of the 78 directions"))),
            "{:?}",
            est.notes
        );
        // The one result type carries it: std None, the compliance's too. With these generic
        // load cases no single compliance entry is determined (only C_f w for their wrenches).
        let fit = flexjoint::identify::Fit::try_from(&est).unwrap();
        assert!(fit.std.iter().all(Option::is_none));
        assert!(fit.compliance.unwrap().std.iter().all(Option::is_none));
        assert!(
            !est.notes.iter().any(|n| n.contains("against its bound")),
            "{:?}",
            est.notes
        );
    }
}
