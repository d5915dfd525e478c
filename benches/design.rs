//! One-shot timing of the test design (issue 23, docs/design.md) on generated lattices with
//! about 1e3 and 3e3 candidate channels (every unsupported node translation and the branch
//! rotations, 12 candidate load cases), and about 1e4 (every free DOF of an 11340-DOF lattice):
//! the candidates' rows (one condensation onto every candidate DOF, or above 2000 candidates Eq.
//! 11 on the whole sparse structure) and the layout (greedy, exchange, alternation).
//! `cargo bench --bench design`.

use flexjoint::design::{self, Budget, Request};
use flexjoint::frame::model::{Dof, DofLabel};
use flexjoint::{examples, Structure};
use std::time::Instant;

fn main() {
    // As the figures in docs/benchmarks.md were taken (and as the Python module runs).
    flexjoint::solver::dense_sequential();
    // The last: about 1e4 DOF with every free DOF a candidate (issue 23: 1e4 channels), whose
    // rows come from the whole sparse structure (information::FULL_FIELD_ABOVE).
    for (nx, ny, nz, every_dof) in [(8, 8, 6, false), (12, 12, 8, false), (15, 14, 9, true)] {
        let s = Structure::build(&examples::lattice::with_far_loads(nx, ny, nz)).unwrap();
        let mut req: Request = serde_json::from_value(serde_json::json!({
            "budget": Budget { gauges: 30, inclinometers: 3, cases: 6 },
            "search_budget": false,
        }))
        .unwrap();
        if every_dof {
            req.candidates.channels = Some(every_free_dof(&s));
        }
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

/// The default candidates and every other node's rotations: each free DOF of the lattice once.
fn every_free_dof(s: &Structure) -> Vec<DofLabel> {
    let mut out = design::candidates::Candidates::default_channels(s);
    for n in &s.model().nodes {
        if s.joints().iter().any(|j| j.node == n.id) {
            continue;
        }
        for dof in [Dof::Rx, Dof::Ry, Dof::Rz] {
            let l = DofLabel {
                node: n.id,
                branch: None,
                dof,
            };
            if s.dof_of("candidate", &l).is_ok_and(|g| !s.fixed()[g]) {
                out.push(l);
            }
        }
    }
    out
}
