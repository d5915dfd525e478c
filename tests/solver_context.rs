//! The library keeps no process-wide solver state (issue 27): building and solving a structure
//! leaves faer's global parallelism as the process had it, and `solver::dense_sequential` sets it
//! sequential on request. One test in its own binary: the global belongs to the process.

use flexjoint::{analysis, examples, solver, Structure};

#[test]
fn building_and_solving_leave_faers_global_parallelism_alone() {
    let before = faer::get_global_parallelism();
    assert_ne!(
        before,
        faer::Par::Seq,
        "faer's default with its rayon feature is rayon's pool"
    );
    let s = Structure::build(&examples::cube::cube()).unwrap();
    analysis::solve(&s, &s.nominal_parameters()).unwrap();
    assert_eq!(faer::get_global_parallelism(), before);
    solver::dense_sequential();
    assert_eq!(faer::get_global_parallelism(), faer::Par::Seq);
}
