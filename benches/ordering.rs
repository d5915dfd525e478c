//! One-shot comparison of the sparse orderings and threads on the condensation of the car and
//! of lattice frames onto their joints (issue 12): per size and ordering, nnz(L), the time of
//! ordering and symbolic analysis, the numeric factorization on 1 and 2 threads, and condense end to end; then
//! the symbolic reuse (a second condensation of the same pattern). Figures in
//! docs/benchmarks.md ("Ordering and threads").
//!
//! `cargo bench --bench ordering -- [MAX_DOF] [--dump DIR]`: sizes up to MAX_DOF (default
//! 110000); `--dump DIR` writes each lattice's K_CC (lower triangle, exact zeros dropped, the
//! matrix flexjoint factors) as Matrix Market files DIR/kcc_<n>.mtx and the flexjoint figures
//! as DIR/flexjoint_<n>.json, for benches/alternatives.py to factor the same matrices.
//!
//! For one big lattice (the 4e5-DOF row, one solver per process under a memory limit):
//! `--lattice NXxNYxNZ` factors only that lattice (no car), `--orderings metis,node-amd`
//! and `--threads 1` restrict the runs, `--no-reuse` skips the symbolic-reuse pair.

use flexjoint::condense::condense;
use flexjoint::solver::{Ordering, SolverOptions};
use flexjoint::{examples, Structure};
use std::collections::HashMap;
use std::io::Write;
use std::time::Instant;

fn kcc_lower(s: &Structure) -> (usize, Vec<(usize, usize, f64)>) {
    let mut retained = vec![false; s.n_dofs()];
    for j in s.joints() {
        for &g in &j.dofs {
            retained[g] = true;
        }
    }
    let mut index = vec![None; s.n_dofs()];
    let mut n = 0;
    for &g in s.free() {
        if !retained[g] {
            index[g] = Some(n);
            n += 1;
        }
    }
    let mut sum: HashMap<(usize, usize), f64> = HashMap::new();
    for (i, j, v) in s.structure_triplets() {
        if let (Some(a), Some(b)) = (index[i], index[j]) {
            if a >= b {
                *sum.entry((a, b)).or_insert(0.0) += v;
            }
        }
    }
    let mut t: Vec<_> = sum
        .into_iter()
        .filter(|&((a, b), v)| v != 0.0 || a == b)
        .map(|((a, b), v)| (a, b, v))
        .collect();
    t.sort_unstable_by_key(|&(a, b, _)| (b, a));
    (n, t)
}

fn dump(dir: &str, s: &Structure, rows: &[String]) {
    let (n, t) = kcc_lower(s);
    let path = format!("{dir}/kcc_{n}.mtx");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&path).expect("create dump"));
    writeln!(f, "%%MatrixMarket matrix coordinate real symmetric").unwrap();
    writeln!(f, "{n} {n} {}", t.len()).unwrap();
    for (a, b, v) in t {
        writeln!(f, "{} {} {:e}", a + 1, b + 1, v).unwrap();
    }
    std::fs::write(format!("{dir}/flexjoint_{n}.json"), format!("[{}]\n", rows.join(",\n"))).unwrap();
    eprintln!("wrote {path}");
}

fn main() {
    // As the figures in docs/benchmarks.md were taken (and as the Python module runs).
    flexjoint::solver::dense_sequential();
    let mut max_dof = 110_000usize;
    let mut dump_dir = None;
    let mut only_lattice: Option<(usize, usize, usize)> = None;
    let mut orderings = vec![Ordering::Amd, Ordering::NodeAmd, Ordering::Metis, Ordering::Auto];
    let mut thread_counts = vec![1usize, 2];
    let mut reuse = true;
    let mut args = std::env::args().skip(1);
    let list = |v: Option<String>| -> Vec<String> {
        v.expect("option needs a value")
            .split(',')
            .map(str::to_string)
            .collect()
    };
    while let Some(a) = args.next() {
        match a.as_str() {
            "--dump" => dump_dir = args.next(),
            "--lattice" => {
                let d: Vec<usize> = args
                    .next()
                    .expect("--lattice NXxNYxNZ")
                    .split('x')
                    .map(|x| x.parse().expect("--lattice NXxNYxNZ"))
                    .collect();
                assert_eq!(d.len(), 3, "--lattice NXxNYxNZ");
                only_lattice = Some((d[0], d[1], d[2]));
            }
            "--orderings" => {
                orderings = list(args.next())
                    .iter()
                    .map(|x| {
                        *Ordering::ALL
                            .iter()
                            .find(|o| o.name() == x)
                            .unwrap_or_else(|| panic!("unknown ordering {x}"))
                    })
                    .collect()
            }
            "--threads" => {
                thread_counts = list(args.next())
                    .iter()
                    .map(|x| x.parse().expect("--threads 1,2"))
                    .collect()
            }
            "--no-reuse" => reuse = false,
            "--bench" => {}
            x => {
                if let Ok(v) = x.parse() {
                    max_dof = v
                }
            }
        }
    }
    let mut models = vec![("car".to_string(), examples::by_name("car").unwrap())];
    let sizes = [
        (6, 6, 6),
        (8, 8, 8),
        (10, 10, 10),
        (12, 12, 12),
        (15, 15, 14),
        (18, 18, 17),
        (22, 22, 21),
        (26, 26, 25),
    ];
    if only_lattice.is_some() {
        models.clear();
    }
    for (nx, ny, nz) in only_lattice.map_or(sizes.to_vec(), |d| vec![d]) {
        let n = nx * ny * nz * 6;
        if n <= max_dof || only_lattice.is_some() {
            models.push((
                format!("lattice {nx}x{ny}x{nz}"),
                examples::lattice::lattice(nx, ny, nz, 4),
            ));
        }
    }
    println!(
        "{:<18} {:>7} {:>9} {:>7} {:>9} {:>11} {:>4} {:>9} {:>9} {:>9}",
        "model", "n(K_CC)", "nnz(A)", "zeros", "ordering", "nnz(L)", "thr", "analyse", "numeric", "condense"
    );
    for (name, m) in &models {
        let base = Structure::build(m).unwrap();
        let n_free = base.n_free();
        let mut rows = vec![];
        for &ordering in &orderings {
            for &threads in &thread_counts {
                // 2 threads only where the size makes them run (parallel_above), else same as 1.
                // The base structure's context: the 2-thread row reuses the 1-thread row's analysis.
                let opts = SolverOptions {
                    ordering,
                    threads: Some(threads),
                    parallel_above: if threads == 2 { 0 } else { usize::MAX },
                    ..base.solver()
                };
                if threads == 2 && n_free < 5_000 {
                    continue;
                }
                let s = base.clone().with_solver(opts);
                // The 1-thread row is timed cold; the 2-thread row reuses its symbolic analysis
                // (threads do not change it) and is there for the numeric time.
                if threads == 1 || !thread_counts.contains(&1) {
                    s.solver().clear_symbolic_cache();
                }
                let t = Instant::now();
                let c = condense(&s, &[]).unwrap();
                let total = t.elapsed().as_secs_f64();
                let f = c.factor.clone().unwrap();
                println!(
                    "{:<18} {:>7} {:>9} {:>7} {:>9} {:>11} {:>4} {:>8.3}s {:>8.3}s {:>8.3}s{}",
                    name,
                    f.n,
                    f.nnz_lower,
                    f.zeros_dropped,
                    format!(
                        "{}{}",
                        ordering.name(),
                        if ordering == Ordering::Auto {
                            format!("={}", f.ordering.name())
                        } else {
                            String::new()
                        }
                    ),
                    f.nnz_l,
                    f.threads,
                    f.analyse_seconds,
                    f.numeric_seconds,
                    total,
                    if f.symbolic_reused { "  (symbolic reused)" } else { "" }
                );
                rows.push(format!(
                    "{{\"ordering\": \"{}\", \"resolved\": \"{}\", \"threads\": {}, \"n\": {}, \"nnz_lower\": {}, \"nnz_l\": {}, \"analyse_s\": {}, \"numeric_s\": {}, \"condense_s\": {}, \"symbolic_reused\": {}}}",
                    ordering.name(), f.ordering.name(), f.threads, f.n, f.nnz_lower, f.nnz_l, f.analyse_seconds, f.numeric_seconds, total, f.symbolic_reused
                ));
            }
        }
        let s = Structure::build(m).unwrap();
        if !reuse {
            if let Some(dir) = &dump_dir {
                dump(dir, &s, &rows);
            }
            continue;
        }
        // Symbolic reuse: a structure rebuilt with the same pattern and the first one's solver
        // context (as a refit or a load change makes), condensed twice with the default options.
        s.solver().clear_symbolic_cache();
        let t = Instant::now();
        let c1 = condense(&s, &[]).unwrap();
        let t1 = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let c2 = condense(&Structure::build(m).unwrap().with_solver(s.solver()), &[]).unwrap();
        let t2 = t.elapsed().as_secs_f64();
        let (f1, f2) = (c1.factor.unwrap(), c2.factor.unwrap());
        println!(
            "{:<18} reuse: condense {:.4}s (analyse {:.4}s, reused {}) then {:.4}s (analyse {:.4}s, reused {}) incl. rebuild",
            name, t1, f1.analyse_seconds, f1.symbolic_reused, t2, f2.analyse_seconds, f2.symbolic_reused
        );
        if let (Some(dir), true) = (&dump_dir, name.starts_with("lattice")) {
            dump(dir, &s, &rows);
        }
    }
}
