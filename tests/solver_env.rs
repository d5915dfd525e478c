//! Process-wide solver state, in its own test binary (one test, so nothing runs beside it):
//! `FLEXJOINT_THREADS` and the reuse of symbolic analyses across rebuilt structures.

use flexjoint::condense::condense;
use flexjoint::solver::{SolverError, SolverOptions};
use flexjoint::{examples, Error, Structure};

#[test]
fn threads_from_the_environment_and_symbolic_reuse() {
    let m = examples::lattice::lattice(6, 5, 4, 4);
    let s = Structure::build(&m).unwrap();
    let forced = |t: Option<usize>| {
        s.clone().with_solver(SolverOptions {
            threads: t,
            parallel_above: 0,
            ..Default::default()
        })
    };
    // SAFETY (edition 2021: set_var is safe): this binary runs this one test only.
    std::env::set_var("FLEXJOINT_THREADS", "2");
    assert_eq!(condense(&forced(None), &[]).unwrap().factor.unwrap().threads, 2);
    // an explicit count wins over the environment
    assert_eq!(condense(&forced(Some(1)), &[]).unwrap().factor.unwrap().threads, 1);
    for bad in ["0", "two", "-1", ""] {
        std::env::set_var("FLEXJOINT_THREADS", bad);
        match condense(&forced(None), &[]) {
            Err(Error::Solver(SolverError::BadThreadsEnv { value })) => assert_eq!(value, bad),
            other => panic!("FLEXJOINT_THREADS={bad:?}: {:?}", other.map(|c| c.factor)),
        }
    }
    // A value that is not Unicode is refused too, not read as unset (unix: arbitrary bytes).
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        std::env::set_var("FLEXJOINT_THREADS", std::ffi::OsStr::from_bytes(b"2\xff"));
        match condense(&forced(None), &[]) {
            Err(Error::Solver(SolverError::BadThreadsEnv { value })) => assert_eq!(value, "2\u{fffd}"),
            other => panic!("non-Unicode FLEXJOINT_THREADS: {:?}", other.map(|c| c.factor)),
        }
    }
    std::env::remove_var("FLEXJOINT_THREADS");

    // A structure rebuilt with the first one's solver context (what a refit or a load change
    // makes) reuses the symbolic analysis, with bitwise the same result; one built afresh has a
    // context of its own (the library keeps no process-wide cache), and so does the first one
    // after its cache is cleared.
    s.solver().clear_symbolic_cache();
    let c1 = condense(&s, &[]).unwrap();
    let c2 = condense(&Structure::build(&m).unwrap().with_solver(s.solver()), &[]).unwrap();
    let fresh = condense(&Structure::build(&m).unwrap(), &[]).unwrap();
    assert!(!c1.factor.as_ref().unwrap().symbolic_reused);
    assert!(c2.factor.as_ref().unwrap().symbolic_reused);
    assert!(!fresh.factor.as_ref().unwrap().symbolic_reused);
    assert_eq!(fresh.K_R, c1.K_R);
    assert_eq!(c1.K_R, c2.K_R);
    // another ordering is another analysis
    let s3 = s.clone().with_solver(SolverOptions::new("amd", None).unwrap());
    assert!(!condense(&s3, &[]).unwrap().factor.unwrap().symbolic_reused);
}
