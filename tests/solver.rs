//! Orderings and threads of the sparse factorization (issue 12): every ordering gives the
//! solution of the previous one (faer's AMD on the DOF graph) to a size-scaled tolerance on
//! several structures and seeded load sets, threads do too, and bad settings are named errors.
#![allow(non_snake_case)]

use faer::Mat;
use flexjoint::analysis::solve;
use flexjoint::condense::condense;
use flexjoint::simulate::{joint_load_cases, Layout};
use flexjoint::solver::{Ordering, SolverError, SolverOptions};
use flexjoint::{examples, Error, Model, Structure};

/// max |A − B| / max |B|.
fn rel(A: &Mat<f64>, B: &Mat<f64>) -> f64 {
    assert_eq!((A.nrows(), A.ncols()), (B.nrows(), B.ncols()));
    (A - B).norm_max() / B.norm_max()
}

/// The models: cube and car with seeded joint load sets, and lattices of several sizes.
fn models() -> Vec<(String, Model)> {
    let mut out = vec![];
    for (name, seed) in [("cube", 1u64), ("cube", 7), ("car", 2), ("car", 11)] {
        let mut m = examples::by_name(name).unwrap();
        let joint = m.joints[0].id.clone();
        m.load_cases = joint_load_cases(&m, &joint, Layout::Both, 6, 100.0, 10.0, seed).unwrap();
        out.push((format!("{name} seed {seed}"), m));
    }
    for (nx, ny, nz, j) in [(4, 4, 4, 2), (6, 5, 4, 4), (9, 8, 7, 4)] {
        out.push((
            format!("lattice {nx}x{ny}x{nz}"),
            examples::lattice::lattice(nx, ny, nz, j),
        ));
    }
    out
}

/// Round-off of one sparse solve grows with the size; a condition-number-free bound that the
/// old ordering's own results meet (1e-14 per sqrt of unknown, at least 1e-12).
fn tol(s: &Structure) -> f64 {
    (1e-13 * (s.n_free() as f64).sqrt()).max(1e-12)
}

#[test]
fn every_ordering_gives_the_amd_solution() {
    for (name, m) in models() {
        let base = Structure::build(&m).unwrap();
        let p = base.nominal_parameters();
        let amd = base.clone().with_solver(SolverOptions::new("amd", Some(1)).unwrap());
        let ret: Vec<usize> = base.free().iter().copied().step_by(7).take(12).collect();
        let c0 = condense(&amd, &ret).unwrap();
        let u0 = solve(&amd, &p).unwrap().U;
        for o in [Ordering::Metis, Ordering::NodeAmd, Ordering::Auto] {
            let s = base.clone().with_solver(SolverOptions {
                ordering: o,
                threads: Some(1),
                ..Default::default()
            });
            let c = condense(&s, &ret).unwrap();
            assert_eq!(c.retained, c0.retained);
            let t = tol(&s);
            assert!(rel(&c.K_R, &c0.K_R) < t, "{name} {o}: K_R {:e}", rel(&c.K_R, &c0.K_R));
            assert!(rel(&c.F_R, &c0.F_R) < t, "{name} {o}: F_R {:e}", rel(&c.F_R, &c0.F_R));
            let u = solve(&s, &p).unwrap().U;
            assert!(rel(&u, &u0) < t, "{name} {o}: U {:e}", rel(&u, &u0));
            let f = c.factor.unwrap();
            assert_eq!(f.ordering, o.resolve(f.n), "{name}");
            assert_ne!(f.ordering, Ordering::Auto);
        }
    }
}

#[test]
fn threads_give_the_sequential_solution() {
    // parallel_above = 0 forces faer's rayon path on these small matrices.
    for (name, m) in models()
        .into_iter()
        .filter(|(n, _)| n.starts_with("lattice") || n.starts_with("car"))
    {
        let base = Structure::build(&m).unwrap();
        let p = base.nominal_parameters();
        for o in [Ordering::Metis, Ordering::Amd] {
            let seq = base.clone().with_solver(SolverOptions {
                ordering: o,
                threads: Some(1),
                parallel_above: 0,
                ..Default::default()
            });
            let par = base.clone().with_solver(SolverOptions {
                ordering: o,
                threads: Some(2),
                parallel_above: 0,
                ..Default::default()
            });
            let (c1, c2) = (condense(&seq, &[]).unwrap(), condense(&par, &[]).unwrap());
            assert_eq!(c1.factor.as_ref().unwrap().threads, 1);
            assert_eq!(c2.factor.as_ref().unwrap().threads, 2, "{name}");
            assert!(rel(&c2.K_R, &c1.K_R) < tol(&seq), "{name} {o}");
            let (u1, u2) = (solve(&seq, &p).unwrap().U, solve(&par, &p).unwrap().U);
            assert!(rel(&u2, &u1) < tol(&seq), "{name} {o}");
        }
    }
}

#[test]
fn exact_zeros_are_dropped_and_fill_is_lower_than_dof_amd() {
    let s = Structure::build(&examples::lattice::lattice(9, 8, 7, 4)).unwrap();
    let f = |o: &str| {
        let s = s.clone().with_solver(SolverOptions::new(o, Some(1)).unwrap());
        condense(&s, &[]).unwrap().factor.unwrap()
    };
    let (amd, node, nd) = (f("amd"), f("node-amd"), f("metis"));
    assert!(amd.zeros_dropped > 0, "the regular lattice has cancelling couplings");
    assert_eq!(amd.nnz_lower, node.nnz_lower);
    // the node graph orders fill less than faer's AMD on the DOF graph (measured 1.6x-1.9x)
    assert!(
        node.nnz_l < amd.nnz_l && nd.nnz_l < amd.nnz_l,
        "{} {} {}",
        amd.nnz_l,
        node.nnz_l,
        nd.nnz_l
    );
    assert!(amd.nnz_l >= amd.nnz_lower);
}

#[test]
fn unknown_ordering_and_zero_threads_are_named_errors() {
    assert_eq!(
        SolverOptions::new("nested", None),
        Err(SolverError::UnknownOrdering { name: "nested".into() })
    );
    assert_eq!(
        SolverOptions::new("metis", Some(0)),
        Err(SolverError::BadThreads { value: 0 })
    );
    let e: Error = SolverOptions::new("AMD", None).unwrap_err().into();
    assert!(matches!(e, Error::Solver(SolverError::UnknownOrdering { .. })));
    assert!(e.to_string().contains("unknown ordering 'AMD'"), "{e}");
    // a zero set directly on the options is refused at the factorization
    let s = Structure::build(&examples::cube::cube())
        .unwrap()
        .with_solver(SolverOptions {
            threads: Some(0),
            ..Default::default()
        });
    assert!(matches!(
        condense(&s, &[]),
        Err(Error::Solver(SolverError::BadThreads { value: 0 }))
    ));
}

#[test]
fn a_mechanism_is_named_under_every_ordering() {
    let mut m = examples::cube::cube();
    m.supports.clear();
    for o in ["amd", "node-amd", "metis"] {
        let s = Structure::build(&m)
            .unwrap()
            .with_solver(SolverOptions::new(o, None).unwrap());
        let e = solve(&s, &s.nominal_parameters()).unwrap_err();
        assert!(
            matches!(e, Error::Frame(flexjoint::frame::FrameError::Mechanism { .. })),
            "{o}: {e}"
        );
    }
}
