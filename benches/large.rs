//! One-shot timing of the ~1e5-DOF lattice (too slow for criterion's 10 samples on 2
//! cores): build, condensation onto the joints' DOFs, full solve. `cargo bench --bench large`.

use flexjoint::condense::condense;
use flexjoint::{analysis, examples, Structure};
use std::time::Instant;

fn main() {
    // As the figures in docs/benchmarks.md were taken (and as the Python module runs).
    flexjoint::solver::dense_sequential();
    let m = examples::lattice::lattice(26, 26, 25, 6);
    let t = Instant::now();
    let s = Structure::build(&m).unwrap();
    let t_build = t.elapsed();
    let t = Instant::now();
    let c = condense(&s, &[]).unwrap();
    let t_cond = t.elapsed();
    let t = Instant::now();
    let sol = analysis::solve(&s, &s.nominal_parameters()).unwrap();
    let t_solve = t.elapsed();
    println!(
        "lattice 26x26x25: {} DOF ({} free), {} joints, {} retained; build {:.3} s, condense {:.3} s, full solve ({} cases) {:.3} s; max |u| {:.3e}",
        s.n_dofs(), s.n_free(), s.joints().len(), c.n_retained(), t_build.as_secs_f64(), t_cond.as_secs_f64(), s.n_cases(), t_solve.as_secs_f64(),
        sol.U.norm_max()
    );
}
