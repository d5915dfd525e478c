//! Diagnosis on the car (20 load cases, `away` sensors): the whole screening of the effect
//! library against the baseline identification alone, to show that screening costs a few
//! baseline solves, not one refit per candidate; and the exact adaptation (every candidate of
//! the refit pool refitted on the changed model) on data with a hidden softened member.
//! Figures in docs/benchmarks.md.

use criterion::{criterion_group, criterion_main, Criterion};
use flexjoint::diagnose::{diagnose, DiagnoseOptions};
use flexjoint::identify::{identify, Options, Problem};
use flexjoint::simulate::{simulate, SimulateOptions};
use flexjoint::{examples, Structure};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    // As the figures in docs/benchmarks.md were taken (and as the Python module runs).
    flexjoint::solver::dense_sequential();
    let s = Structure::build(&examples::by_name("car").unwrap()).unwrap();
    let sens = s.sensor_set("away").unwrap();
    let sim = simulate(
        &s,
        &s.nominal_parameters(),
        &sens,
        &SimulateOptions {
            seed: 1,
            cases: Some(20),
            ..Default::default()
        },
    )
    .unwrap();
    let mut g = c.benchmark_group("car diagnosis (20 cases, 600 readings)");
    g.sample_size(10);
    g.bench_function("baseline identification only", |b| {
        b.iter(|| {
            let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
            identify(&p, &s.nominal_parameters(), &Options::default()).unwrap()
        })
    });
    for draws in [200usize, 2000] {
        let opts = DiagnoseOptions {
            draws,
            loo: false,
            max_steps: 0,
            ..Default::default()
        };
        g.bench_function(format!("screen whole library, {draws} Monte Carlo draws"), |b| {
            b.iter(|| diagnose(black_box(&s), &sim.readings, Some(sim.V_m.clone()), None, vec![], &opts).unwrap())
        });
    }
    // A hidden effect: one member of the car 25% softer (E and G).
    let mut truth = examples::by_name("car").unwrap();
    let mut weak = truth.sections[0].clone();
    weak.id = "weak".into();
    weak.E *= 0.75;
    weak.G *= 0.75;
    truth.sections.push(weak);
    truth.elements[20].section = "weak".into();
    let st = Structure::build(&truth).unwrap();
    let simw = simulate(
        &st,
        &st.nominal_parameters(),
        &sens,
        &SimulateOptions {
            seed: 1,
            cases: Some(20),
            ..Default::default()
        },
    )
    .unwrap();
    let screen_only = DiagnoseOptions {
        draws: 200,
        loo: false,
        max_steps: 0,
        ..Default::default()
    };
    let one_step = DiagnoseOptions {
        max_steps: 1,
        ..screen_only.clone()
    };
    let rep = diagnose(&s, &simw.readings, Some(simw.V_m.clone()), None, vec![], &one_step).unwrap();
    println!(
        "softened member: {} exact refits, verdict {} at {:?}",
        rep.refits.len(),
        rep.verdict.effect,
        rep.verdict.location
    );
    g.bench_function("softened member: screening only, 200 draws", |b| {
        b.iter(|| {
            diagnose(
                black_box(&s),
                &simw.readings,
                Some(simw.V_m.clone()),
                None,
                vec![],
                &screen_only,
            )
            .unwrap()
        })
    });
    // The refits of the pool are independent and run on rayon's pool: timed on one thread and
    // on all of this machine's (the default).
    let one_thread = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    for (label, pool) in [("1 thread", Some(&one_thread)), ("all threads", None)] {
        let run = || {
            diagnose(
                black_box(&s),
                &simw.readings,
                Some(simw.V_m.clone()),
                None,
                vec![],
                &one_step,
            )
            .unwrap()
        };
        g.bench_function(
            format!("softened member: screening + exact refits of the pool, 200 draws, {label}"),
            |b| {
                b.iter(|| match pool {
                    Some(p) => p.install(run),
                    None => run(),
                })
            },
        );
    }
    g.finish();
    let opts = DiagnoseOptions {
        draws: 200,
        loo: false,
        max_steps: 0,
        ..Default::default()
    };
    let rep = diagnose(&s, &sim.readings, Some(sim.V_m.clone()), None, vec![], &opts).unwrap();
    let n: usize = rep.families.iter().map(|f| f.locations).sum();
    println!(
        "car library: {n} candidate locations in {} families",
        rep.families.len()
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
