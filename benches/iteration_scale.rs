//! One-shot timing of the identification against model size (issue 12: "per-iteration cost
//! flat from 1e3 to 4e5 DOF; end to end = one factorization + O(r³) dense work").
//!
//! `cargo bench --bench iteration_scale -- [NXxNYxNZ ...] [--reps N]` (default: 6x6x5, 12x12x12,
//! 26x26x25; the 4e5 row is `41x41x41`, about 8 GB: guard it with `prlimit`). Each lattice is
//! `examples::lattice::with_far_loads` (one uncoupled 6-branch joint, 45 parameters, 12 load
//! cases, the `away` sensors: 684 readings), simulated with 5 % noise, σ floored at 1e-11 m and
//! 1e-11 rad (seed 1). Per size it
//! prints the build, the problem set-up (`Problem::new`: the readings mapped, one static
//! condensation onto the joint and sensor DOFs with its sparse factorization, V_m's Cholesky),
//! the identification on the set-up problem (fixed point + Gauss-Newton + covariance), and one
//! undamped Gauss-Newton step (Eq. 9 on the condensed system, median of `--reps`, default 20).

use flexjoint::examples;
use flexjoint::identify::{gauss_newton, identify, Options, Problem};
use flexjoint::simulate::{simulate, SimulateOptions};
use flexjoint::Structure;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn run(dims: [usize; 3], reps: usize) {
    let m = examples::lattice::with_far_loads(dims[0], dims[1], dims[2]);
    let t = Instant::now();
    let s = Structure::build(&m).unwrap();
    let t_build = t.elapsed().as_secs_f64();
    let sensors = s.sensor_set("away").unwrap();
    let nominal = s.nominal_parameters();
    // A σ floor of 1e-11 m and 1e-11 rad (the largest readings are ~1e-4): with the paper's
    // purely relative σ, readings that are ~0 get σ ~0, and at 4e5 DOF the round-off of the
    // sparse solves is then many σ (χ²/n = 12150 at the nominal parameters, and the design
    // "not identifiable"). A floor of 1e-8 (1e-4 of the largest) removes so much of what
    // the small readings say that the fits at 1e4 and 1e5 stop unconverged at 18-20 iterations.
    let opts = SimulateOptions {
        seed: 1,
        floor: Some([1e-11, 1e-11]),
        ..Default::default()
    };
    let sim = simulate(&s, &nominal, &sensors, &opts).unwrap();
    let t = Instant::now();
    let p = Problem::new(&s, &sim.readings, Some(sim.V_m.clone())).unwrap();
    let t_setup = t.elapsed().as_secs_f64();
    let f = p.c.factor.as_ref();
    let t_factor = f.map(|f| f.analyse_seconds + f.numeric_seconds).unwrap_or(0.0);
    let k0 = p.flatten(&nominal);
    // The data are simulated at the nominal parameters: χ²/n ≈ 1 there says the condensed
    // response equals the full solve's; the Jacobian's column norms say what the design sees.
    let (h, jac) = p.response_and_jacobian(&k0, true).unwrap();
    let chi2 = p.whitened_residual(&h).squared_norm_l2();
    let jac = p.whiten(jac.expect("asked for the Jacobian"));
    let norms: Vec<f64> = (0..jac.ncols()).map(|c| jac.col(c).norm_l2()).collect();
    let (lo, hi) = norms
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    eprintln!(
        "{}x{}x{}: chi2/n at nominal {:.3}, whitened Jacobian column norms {lo:.3e}..{hi:.3e}, non-finite {}",
        dims[0],
        dims[1],
        dims[2],
        chi2 / h.len() as f64,
        norms.iter().filter(|x| !x.is_finite()).count()
    );
    let t = Instant::now();
    let est = match identify(&p, &nominal, &Options::default()) {
        Ok(e) => e,
        Err(e) => return eprintln!("identify failed: {e}"),
    };
    let t_identify = t.elapsed().as_secs_f64();
    let steps: Vec<f64> = (0..reps)
        .map(|i| {
            let t = Instant::now();
            let rec = gauss_newton::step(&p, &k0, i + 1, false).unwrap();
            std::hint::black_box(rec);
            t.elapsed().as_secs_f64()
        })
        .collect();
    println!(
        "{:>9} {:>8} {:>5} {:>5} {:>3} {:>8.3}s {:>9.3}s {:>9.3}s {:>9.2}ms {:>4} {:>5} {:>9.1}µs",
        format!("{}x{}x{}", dims[0], dims[1], dims[2]),
        s.n_dofs(),
        p.c.n_retained(),
        sim.readings.len(),
        p.n_params(),
        t_build,
        t_setup,
        t_factor,
        t_identify * 1e3,
        est.iterations,
        est.converged,
        median(steps) * 1e6,
    );
}

fn parse(a: &str) -> Option<[usize; 3]> {
    let v: Vec<usize> = a.split('x').map(|x| x.parse().ok()).collect::<Option<_>>()?;
    (v.len() == 3).then(|| [v[0], v[1], v[2]])
}

fn main() {
    // As the figures in docs/benchmarks.md were taken (and as the Python module runs).
    flexjoint::solver::dense_sequential();
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let mut reps = 20;
    let mut sizes = vec![];
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--reps" {
            reps = it.next().and_then(|x| x.parse().ok()).expect("--reps N");
        } else if let Some(d) = parse(a) {
            sizes.push(d);
        } else {
            panic!("unknown argument '{a}': NXxNYxNZ or --reps N");
        }
    }
    if sizes.is_empty() {
        sizes = vec![[6, 6, 5], [12, 12, 12], [26, 26, 25]];
    }
    println!(
        "{:>9} {:>8} {:>5} {:>5} {:>3} {:>9} {:>10} {:>10} {:>11} {:>4} {:>5} {:>11}",
        "lattice", "DOF", "r", "n", "p", "build", "set-up", "factor", "identify", "it", "conv", "GN step"
    );
    for d in sizes {
        run(d, reps);
    }
}
