//! Diagnosis at scale (issue 12): the screening (200 Monte Carlo draws, no adaptation, no
//! leave-one-out) against one baseline identification, on the car and on lattice frames of
//! about 1e3, 1e4 and 1e5 DOF, with the time of each stage (the profile). One-shot timings
//! (the large sizes are too slow for criterion's samples): the median of `--reps` runs (3 by
//! default, 1 for the 1e5 lattice). Figures in docs/benchmarks.md.
//!
//! `cargo bench --bench diagnose_scale [-- car 1e3 1e4 1e5] [--reps N]`, with
//! `FAMILY_COLUMNS=N` for `family_statistic_max_columns` (default 100: the whole-family tests of
//! the larger families are not computed) and `SENS=1` for the distribution of the candidates' sensitivities. Peak
//! memory: run the binary under `/usr/bin/time -v` (the stages' results are released before
//! the whole screening runs).
//!
//! The lattice case: `examples::lattice::lattice(nx, ny, nz, 1)` (one uncoupled 6-branch joint
//! at an interior node, base clamped), its load cases replaced by 12: a 1 kN force at each
//! branch's far-end node along each of the two axes across the branch; the `away` sensors of
//! the joint (its translations, the branch-end rotations, all six DOFs of the six far ends:
//! 57 labels, 684 readings); 5% noise, seed 1, the reference-point scheme.

use flexjoint::diagnose::{baseline::Baseline, candidates, cluster, detect, diagnose, screen, DiagnoseOptions};
use flexjoint::examples;
use flexjoint::frame::model::Model;
use flexjoint::identify::{identify, Options, Problem};
use flexjoint::simulate::{simulate, SimulateOptions, Simulated};
use flexjoint::Structure;
use std::time::Instant;

fn data(s: &Structure) -> Simulated {
    let sens = s.sensor_set("away").unwrap();
    simulate(
        s,
        &s.nominal_parameters(),
        &sens,
        &SimulateOptions {
            seed: 1,
            cases: Some(s.n_cases().min(20)),
            ..Default::default()
        },
    )
    .unwrap()
}

/// `FAMILY_COLUMNS=N` sets `family_statistic_max_columns` (default 100: the families of at
/// most 100 columns; `FAMILY_COLUMNS=1000000000` computes them all, as before it was an option).
fn family_columns() -> usize {
    std::env::var("FAMILY_COLUMNS")
        .map(|v| v.parse().expect("FAMILY_COLUMNS: a whole number"))
        .unwrap_or(DiagnoseOptions::default().family_statistic_max_columns)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> f64 {
    median(
        (0..reps)
            .map(|_| {
                let t = Instant::now();
                std::hint::black_box(f());
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

fn run(name: &str, m: &Model, reps: usize) {
    let s = Structure::build(m).unwrap();
    let sim = data(&s);
    let opts = DiagnoseOptions {
        draws: 200,
        loo: false,
        max_steps: 0,
        family_statistic_max_columns: family_columns(),
        ..Default::default()
    };
    let t_ident = time(reps, || {
        let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
        identify(&p, &s.nominal_parameters(), &Options::default()).unwrap()
    });
    // The stages one by one (the profile), then the whole screening as a user calls it.
    let t = Instant::now();
    let base = Baseline::fit(&s, &sim.readings, Some(sim.V_m.clone()), None).unwrap();
    let t_base = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let det = detect::detect(&base, &sim.readings).unwrap();
    let t_det = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let lib = candidates::library(&base, vec![], None, opts.min_sensitivity);
    let t_lib = t.elapsed().as_secs_f64();
    let u = Default::default();
    let t = Instant::now();
    let scr = screen::screen(&lib, &det, &opts, &u);
    let t_scr = t.elapsed().as_secs_f64();
    let st = scr.timings;
    let t = Instant::now();
    let ranking = cluster::rank(&base, &lib, &det, &scr, &opts, &u);
    let t_rank = t.elapsed().as_secs_f64();
    let (n_cands, n_left, n_test) = (
        lib.cands.len(),
        lib.dropped.iter().map(|d| d.count).sum::<usize>(),
        scr.order.len(),
    );
    let n_params = base.est.values.len();
    if std::env::var("SENS").is_ok() {
        sensitivity_summary(&lib);
    }
    // Released before the whole screening runs, so that the process' peak resident memory
    // (`/usr/bin/time -v`) is that of one screening.
    drop((ranking, scr, lib, det, base));
    let t_diag = time(reps, || {
        diagnose(&s, &sim.readings, Some(sim.V_m.clone()), None, vec![], &opts).unwrap()
    });
    println!(
        "{name}: {} DOF, {} readings, {n_params} joint parameters, {n_cands} candidates screened ({n_left} left out by sensitivity), {n_test} testable",
        s.n_dofs(),
        sim.readings.len(),
    );
    println!(
        "  baseline identification {:.4} s; screening (diagnose, max_steps 0) {:.4} s; ratio {:.1}",
        t_ident,
        t_diag,
        t_diag / t_ident
    );
    println!(
        "  stages: baseline fit + K^-1 e_g {t_base:.4} s, detect {t_det:.4} s, library {t_lib:.4} s, screen {t_scr:.4} s \
         (scores {:.4}, Monte Carlo {:.4}, family statistics {:.4}), rank {t_rank:.4} s",
        st.scores, st.monte_carlo, st.families
    );
}

/// The distribution of τ‖L⁻¹C‖_F over the library (with `SENS` set).
fn sensitivity_summary(lib: &candidates::Library) {
    let mut v: Vec<f64> = lib
        .cands
        .iter()
        .zip(&lib.whitened)
        .map(|(c, w)| c.family.prior_scale() * w.norm_l2())
        .collect();
    v.sort_by(|a, b| a.total_cmp(b));
    let below = |t: f64| v.iter().filter(|&&x| x < t).count();
    println!(
        "  tau*|Cw|_F: min {:.3e}, median {:.3e}; below 1e-3: {}, 1e-2: {}, 0.1: {}, 0.3: {}, 1: {}",
        v[0],
        v[v.len() / 2],
        below(1e-3),
        below(1e-2),
        below(0.1),
        below(0.3),
        below(1.0)
    );
}

/// The report of benches/diagnose.rs's softened-member case (member 21 of the car at 0.75 E
/// and G, `away` sensors, seed 1, 20 cases; 200 draws, one adoption step, no leave-one-out),
/// written as JSON to compare two versions of the code (`FAMILY_COLUMNS` as for the timings).
fn car_report(path: &str) {
    let mut truth = examples::by_name("car").unwrap();
    let mut weak = truth.sections[0].clone();
    weak.id = "weak".into();
    weak.E *= 0.75;
    weak.G *= 0.75;
    truth.sections.push(weak);
    truth.elements[20].section = "weak".into();
    let s = Structure::build(&examples::by_name("car").unwrap()).unwrap();
    let simw = data(&Structure::build(&truth).unwrap());
    let opts = DiagnoseOptions {
        draws: 200,
        loo: false,
        max_steps: 1,
        family_statistic_max_columns: family_columns(),
        ..Default::default()
    };
    let rep = diagnose(&s, &simw.readings, Some(simw.V_m.clone()), None, vec![], &opts).unwrap();
    std::fs::write(path, serde_json::to_string_pretty(&rep).unwrap()).unwrap();
}

fn main() {
    // As the figures in docs/benchmarks.md were taken (and as the Python module runs).
    flexjoint::solver::dense_sequential();
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    if let Some(i) = args.iter().position(|a| a == "--car-report") {
        car_report(&args[i + 1]);
        return;
    }
    let reps = args
        .iter()
        .position(|a| a == "--reps")
        .map(|i| args[i + 1].parse().unwrap())
        .unwrap_or(3);
    let wanted: Vec<&str> = args
        .iter()
        .filter(|a| ["car", "1e3", "1e4", "1e5"].contains(&a.as_str()))
        .map(|a| a.as_str())
        .collect();
    let all = wanted.is_empty();
    let want = |n: &str| all || wanted.contains(&n);
    if want("car") {
        run("car (away, 20 cases)", &examples::by_name("car").unwrap(), reps);
    }
    for (label, (nx, ny, nz), r) in [
        ("1e3", (6, 6, 5), reps),
        ("1e4", (12, 12, 12), reps),
        ("1e5", (26, 26, 25), 1),
    ] {
        if want(label) {
            run(
                &format!("lattice {nx}x{ny}x{nz}"),
                &examples::lattice::with_far_loads(nx, ny, nz),
                r,
            );
        }
    }
}
