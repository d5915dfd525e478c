//! Core benchmarks: assembly + factorization + condensation of `car` and of generated
//! lattice frames with several joints; full solves. Figures in docs/benchmarks.md.

use criterion::{criterion_group, criterion_main, Criterion};
use flexjoint::condense::condense;
use flexjoint::{analysis, examples, Structure};
use std::hint::black_box;

fn retained_away(s: &Structure) -> Vec<usize> {
    s.sensor_set("away")
        .map(|v| v.iter().map(|l| s.dof_of("b", l).unwrap()).collect())
        .unwrap_or_default()
}

fn bench_car(c: &mut Criterion) {
    // As the figures in docs/benchmarks.md were taken (and as the Python module runs).
    flexjoint::solver::dense_sequential();
    let m = examples::by_name("car").unwrap();
    c.bench_function("car/build (validate+number+element matrices)", |b| {
        b.iter(|| Structure::build(black_box(&m)).unwrap())
    });
    let s = Structure::build(&m).unwrap();
    let ret = retained_away(&s);
    c.bench_function("car/condense onto away set (30 + joint DOFs, 20 cases)", |b| {
        b.iter(|| condense(black_box(&s), &ret).unwrap())
    });
    c.bench_function("car/build+condense", |b| {
        b.iter(|| {
            let s = Structure::build(black_box(&m)).unwrap();
            condense(&s, &retained_away(&s)).unwrap()
        })
    });
    // A refit or a load change rebuilds the structure with the first one's solver context and
    // condenses the same pattern again: the symbolic analysis is reused, unless the cache is
    // cleared (the cold case).
    c.bench_function("car/rebuild+condense, symbolic reused", |b| {
        b.iter(|| condense(&Structure::build(black_box(&m)).unwrap().with_solver(s.solver()), &ret).unwrap())
    });
    c.bench_function("car/rebuild+condense, cold symbolic", |b| {
        b.iter(|| {
            s.solver().clear_symbolic_cache();
            condense(&Structure::build(black_box(&m)).unwrap().with_solver(s.solver()), &ret).unwrap()
        })
    });
    let p = s.nominal_parameters();
    c.bench_function("car/full solve, symbolic reused (20 cases)", |b| {
        b.iter(|| analysis::solve(black_box(&s), &p).unwrap())
    });
    c.bench_function("car/full solve, cold symbolic (20 cases)", |b| {
        b.iter(|| {
            s.solver().clear_symbolic_cache();
            analysis::solve(black_box(&s), &p).unwrap()
        })
    });
    c.bench_function("car/full solve (20 cases)", |b| {
        b.iter(|| analysis::solve(black_box(&s), &p).unwrap())
    });
    let cs = condense(&s, &ret).unwrap();
    c.bench_function("car/condensed solve (20 cases)", |b| {
        b.iter(|| cs.solve(black_box(&s), &p).unwrap())
    });
}

fn bench_lattice(c: &mut Criterion) {
    // As the figures in docs/benchmarks.md were taken (and as the Python module runs).
    flexjoint::solver::dense_sequential();
    let mut g = c.benchmark_group("lattice");
    g.sample_size(10);
    for (nx, ny, nz) in [(12, 12, 12), (18, 18, 17)] {
        let m = examples::lattice::lattice(nx, ny, nz, 4);
        let s = Structure::build(&m).unwrap();
        let label = format!("{}dof", s.n_dofs());
        g.bench_function(format!("{label}/build+condense onto joints"), |b| {
            b.iter(|| {
                let s = Structure::build(black_box(&m)).unwrap();
                condense(&s, &[]).unwrap()
            })
        });
        let p = s.nominal_parameters();
        g.bench_function(format!("{label}/full solve"), |b| {
            b.iter(|| analysis::solve(black_box(&s), &p).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench_car, bench_lattice);
criterion_main!(benches);
