//! Identification benchmarks (paper section IV): cube (10 load cases) and car (20 load cases)
//! end to end (condensation + fixed point + Gauss-Newton + covariance), the problem setup
//! (`Problem::new` = mapping the readings + one static condensation + Cholesky of V_m) on its
//! own, one Gauss-Newton step on the condensed system (also for the car with 10 cases, the
//! cube's condensed size), and the car's full and condensed solves (the Rust side of the
//! Python call-overhead comparison). The data are the same as the Python
//! benches': `fj.simulate(model, "joint", seed=1, cases=N)`. Figures in docs/benchmarks.md.
//!
//! `cargo bench --bench identify -- --warm-up-time 1 --measurement-time 3`

use criterion::{criterion_group, criterion_main, Criterion};
use flexjoint::condense::condense;
use flexjoint::identify::{gauss_newton, identify, Options, Problem};
use flexjoint::simulate::{simulate, SimulateOptions};
use flexjoint::{analysis, examples, Structure};
use std::hint::black_box;

/// (model, load cases) pairs of the identification benchmarks.
const CASES: [(&str, usize); 2] = [("cube", 10), ("car", 20)];

fn bench_identify(c: &mut Criterion) {
    // As the figures in docs/benchmarks.md were taken (and as the Python module runs).
    flexjoint::solver::dense_sequential();
    let mut g = c.benchmark_group("identify");
    for (name, ncase) in CASES {
        let m = examples::by_name(name).unwrap();
        let s = Structure::build(&m).unwrap();
        let sensors = s.sensor_set("joint").unwrap();
        let nominal = s.nominal_parameters();
        let opts = SimulateOptions {
            seed: 1,
            cases: Some(ncase),
            ..Default::default()
        };
        let sim = simulate(&s, &nominal, &sensors, &opts).unwrap();
        let label = format!(
            "{name} ({ncase} cases, {} readings, {} DOF)",
            sim.readings.len(),
            s.n_dofs()
        );

        // Sanity: what is being timed converges, and one step from the nominal values is a
        // full (undamped) step, so the per-step figure is one linearization + one objective.
        let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
        let est = identify(&p, &nominal, &Options::default()).unwrap();
        assert!(est.converged, "{name}: identification did not converge");
        let k0 = p.flatten(&nominal);
        let rec = gauss_newton::step(&p, &k0, 1, true).unwrap();
        assert_eq!(rec.damping, 1.0, "{name}: first Gauss-Newton step was damped");
        eprintln!(
            "{label}: {} retained DOFs, {} parameters, {} iterations ({})",
            p.c.n_retained(),
            p.n_params(),
            est.iterations,
            est.history.iter().map(|h| &*h.method).collect::<Vec<_>>().join(", ")
        );

        g.bench_function(format!("{label}/end to end (Problem::new + identify)"), |b| {
            b.iter(|| {
                let p = Problem::new(black_box(&s), &sim.readings, Some(sim.V_m.clone())).unwrap();
                identify(&p, &nominal, &Options::default()).unwrap()
            })
        });
        g.bench_function(format!("{label}/problem setup (Problem::new = condensation)"), |b| {
            b.iter(|| Problem::new(black_box(&s), &sim.readings, Some(sim.V_m.clone())).unwrap())
        });
        g.bench_function(format!("{label}/identify on a set-up problem"), |b| {
            b.iter(|| identify(black_box(&p), &nominal, &Options::default()).unwrap())
        });
        g.bench_function(format!("{label}/one Gauss-Newton step"), |b| {
            b.iter(|| gauss_newton::step(black_box(&p), &k0, 1, true).unwrap())
        });
    }
    g.finish();
}

/// One Gauss-Newton step of the car with 10 cases: the cube's condensed size (12 retained DOFs,
/// 120 readings, 9 parameters) on a 7x larger model.
fn bench_step_car10(c: &mut Criterion) {
    // As the figures in docs/benchmarks.md were taken (and as the Python module runs).
    flexjoint::solver::dense_sequential();
    let m = examples::by_name("car").unwrap();
    let s = Structure::build(&m).unwrap();
    let nominal = s.nominal_parameters();
    let opts = SimulateOptions {
        seed: 1,
        cases: Some(10),
        ..Default::default()
    };
    let sim = simulate(&s, &nominal, &s.sensor_set("joint").unwrap(), &opts).unwrap();
    let p = Problem::new(&s, &sim.readings, Some(sim.V_m)).unwrap();
    let k0 = p.flatten(&nominal);
    assert_eq!(gauss_newton::step(&p, &k0, 1, true).unwrap().damping, 1.0);
    c.bench_function(
        &format!(
            "identify/car (10 cases, {} readings, {} DOF)/one Gauss-Newton step",
            sim.readings.len(),
            s.n_dofs()
        ),
        |b| b.iter(|| gauss_newton::step(black_box(&p), &k0, 1, true).unwrap()),
    );
}

/// The Rust side of the Python call-overhead benches (benches/python/test_bench_overhead.py).
fn bench_car_solve(c: &mut Criterion) {
    // As the figures in docs/benchmarks.md were taken (and as the Python module runs).
    flexjoint::solver::dense_sequential();
    let m = examples::by_name("car").unwrap();
    let s = Structure::build(&m).unwrap();
    let p = s.nominal_parameters();
    c.bench_function("overhead/car full solve (20 cases)", |b| {
        b.iter(|| analysis::solve(black_box(&s), &p).unwrap())
    });
    let away: Vec<usize> = s
        .sensor_set("away")
        .unwrap()
        .iter()
        .map(|l| s.dof_of("away", l).unwrap())
        .collect();
    let cs = condense(&s, &away).unwrap();
    c.bench_function("overhead/car condensed solve (away set, 20 cases)", |b| {
        b.iter(|| cs.solve(black_box(&s), &p).unwrap())
    });
}

criterion_group!(benches, bench_identify, bench_step_car10, bench_car_solve);
criterion_main!(benches);
