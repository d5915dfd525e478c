//! Element-level algebra and assembly on the ~1e5-DOF lattice (issue 12, nalgebra): the whole
//! `Structure::build` (validation, numbering, every element matrix), the element matrices
//! alone (principal axes, local stiffness, rotation to global axes), the scatter of the element
//! matrices into triplets, and the rigid-link transformation of one offset element.
//! `cargo bench --bench assembly`; figures in docs/benchmarks.md.

#![allow(non_snake_case)]

use criterion::{criterion_group, criterion_main, Criterion};
use flexjoint::frame::element;
use flexjoint::{examples, Structure};
use std::collections::HashMap;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    // As the figures in docs/benchmarks.md were taken (and as the Python module runs).
    flexjoint::solver::dense_sequential();
    let m = examples::lattice::lattice(26, 26, 25, 6);
    let s = Structure::build(&m).unwrap();
    eprintln!("lattice: {} DOF, {} elements", s.n_dofs(), m.elements.len());
    let mut g = c.benchmark_group("assembly");
    g.sample_size(10);
    g.bench_function("lattice 1e5: Structure::build", |b| {
        b.iter(|| Structure::build(black_box(&m)).unwrap())
    });
    let xyz: HashMap<u64, [f64; 3]> = m.nodes.iter().map(|n| (n.id, n.xyz)).collect();
    let secs: HashMap<&str, _> = m.sections.iter().map(|s| (s.id.as_str(), s)).collect();
    g.bench_function("lattice 1e5: element matrices (axes, k_local, k_global)", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for e in &m.elements {
                let sec = secs[e.section.as_str()];
                let p = element::principal(sec);
                let (L, lam) = element::axes(xyz[&e.nodes[0]], xyz[&e.nodes[1]], e.orientation, p.alpha).unwrap();
                let K = element::k_global(&element::k_local(sec, L), &lam);
                acc += K[0][0];
            }
            black_box(acc)
        })
    });
    g.bench_function("lattice 1e5: structure_triplets", |b| {
        b.iter(|| black_box(s.structure_triplets()))
    });
    g.finish();
    let sec = &m.sections[0];
    let p = element::principal(sec);
    let (L, lam) = element::axes([0.1, 0.2, 0.3], [1.0, -0.5, 0.9], Some([0.3, 0.2, 1.0]), p.alpha).unwrap();
    let K = element::k_global(&element::k_local(sec, L), &lam);
    let offsets = [[0.01, -0.02, 0.03], [0.0, 0.015, -0.01]];
    c.bench_function("element: rigid_link (both ends offset)", |b| {
        b.iter(|| element::rigid_link(black_box(&K), black_box(&offsets)))
    });
    c.bench_function("element: axes + k_local + k_global (one element)", |b| {
        b.iter(|| {
            let (L, lam) = element::axes(
                black_box([0.1, 0.2, 0.3]),
                [1.0, -0.5, 0.9],
                Some([0.3, 0.2, 1.0]),
                p.alpha,
            )
            .unwrap();
            element::k_global(&element::k_local(sec, L), &lam)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
