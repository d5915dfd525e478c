//! One-shot timing of the test design (issue 23, docs/design.md) on generated lattices with
//! about 1e3 and 3e3 candidate channels (every unsupported node translation and the branch
//! rotations, 12 candidate load cases): the candidates' rows (one condensation onto every
//! candidate DOF) and the layout (greedy, exchange, alternation). `cargo bench --bench design`.

use flexjoint::design::{self, Budget, Request};
use flexjoint::{examples, Structure};
use std::time::Instant;

fn main() {
    // As the figures in docs/benchmarks.md were taken (and as the Python module runs).
    flexjoint::solver::dense_sequential();
    for (nx, ny, nz) in [(8, 8, 6), (12, 12, 8)] {
        let s = Structure::build(&examples::lattice::with_far_loads(nx, ny, nz)).unwrap();
        let req: Request = serde_json::from_value(serde_json::json!({
            "budget": Budget { gauges: 30, inclinometers: 3, cases: 6 },
            "search_budget": false,
        }))
        .unwrap();
        let t = Instant::now();
        let cand = req.candidates.validate(&s).unwrap();
        let inf = design::information::information(&s, &cand, &req.noise).unwrap();
        let t_rows = t.elapsed();
        let t = Instant::now();
        let plan = design::design(&s, &req).unwrap();
        let t_all = t.elapsed();
        println!(
            "lattice {nx}x{ny}x{nz}: {} DOF, {} parameters, {} candidate channels x {} cases; rows {:.2} s, \
             whole design {:.2} s; worst std {:?}",
            s.n_dofs(),
            inf.n_params(),
            inf.n_channels(),
            inf.cases.len(),
            t_rows.as_secs_f64(),
            t_all.as_secs_f64(),
            plan.figures.worst_std
        );
    }
}
