//! Simulated measurements (paper section V): exact FE responses at a sensor set,
//! contaminated with seeded Gaussian noise; optional systematic force bias (true loads =
//! nominal × factor, Fig. 5) and the reference-point scheme for rotations.
#![allow(non_snake_case)]

use crate::analysis::solve;
use crate::frame::{DofLabel, Structure};
use crate::io::Reading;
use crate::Error;
use faer::Mat;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// How readings are simulated.
#[derive(Debug, Clone)]
pub struct SimulateOptions {
    /// Relative standard deviation (paper: 0.05), used unless `absolute` is set.
    pub relative: f64,
    /// Absolute standard deviation for every reading (overrides `relative`).
    pub absolute: Option<f64>,
    /// Floor on sigma, as a fraction of the largest |response| of the same kind
    /// (translation or rotation), so that a zero response does not get zero sigma.
    pub floor_fraction: f64,
    pub seed: u64,
    /// True loads = nominal × bias (1 = no bias; the paper uses 0.9).
    pub bias: f64,
    /// Reference-point scheme: per case and rotation component, the first rotation
    /// sensor is measured absolutely and the others relative to it (V_m non-diagonal).
    /// On by default, as in the paper: without it the rigid-body rotation of the joint
    /// swamps the relative rotations that carry the information.
    pub reference: bool,
    /// Use only the first `cases` load cases (all when None).
    pub cases: Option<usize>,
}

impl Default for SimulateOptions {
    fn default() -> Self {
        SimulateOptions {
            relative: 0.05,
            absolute: None,
            floor_fraction: 1e-3,
            seed: 0,
            bias: 1.0,
            reference: true,
            cases: None,
        }
    }
}

/// Simulated readings with their covariance V_m and the exact (noise-free) values.
#[derive(Debug, Clone)]
pub struct Simulated {
    pub readings: Vec<Reading>,
    pub V_m: Mat<f64>,
    pub exact: Vec<f64>,
}

pub fn simulate(
    s: &Structure,
    params: &[Vec<f64>],
    sensors: &[DofLabel],
    opts: &SimulateOptions,
) -> Result<Simulated, Error> {
    let bad = |m: String| Error::InvalidArgument(m);
    if !(opts.relative.is_finite() && opts.relative >= 0.0) {
        return Err(bad(format!("relative noise {} must be >= 0", opts.relative)));
    }
    if let Some(a) = opts.absolute {
        if !(a.is_finite() && a > 0.0) {
            return Err(bad(format!("absolute noise {a} must be > 0")));
        }
    }
    if opts.absolute.is_none() && !(opts.floor_fraction.is_finite() && opts.floor_fraction > 0.0) {
        return Err(bad(format!(
            "floor_fraction {} must be > 0 (it keeps zero responses from zero sigma)",
            opts.floor_fraction
        )));
    }
    if !(opts.bias.is_finite() && opts.bias > 0.0) {
        return Err(bad(format!("force bias {} must be > 0", opts.bias)));
    }
    let ncase = opts.cases.unwrap_or(s.n_cases());
    if ncase == 0 || ncase > s.n_cases() {
        return Err(bad(format!(
            "asked for {ncase} load cases, the model has {}",
            s.n_cases()
        )));
    }
    let all: Vec<usize> = sensors
        .iter()
        .map(|l| s.dof_of("sensor", l))
        .collect::<Result<_, _>>()?;
    // Labels tied into one DOF by rigid joint springs measure the same thing: keep the first.
    let mut seen = std::collections::HashSet::new();
    let keep: Vec<usize> = (0..all.len()).filter(|&i| seen.insert(all[i])).collect();
    let sensors: Vec<DofLabel> = keep.iter().map(|&i| sensors[i]).collect();
    let dofs: Vec<usize> = keep.iter().map(|&i| all[i]).collect();
    let U = solve(s, params)?.U;
    let mut exact = vec![];
    let mut meta = vec![];
    for c in 0..ncase {
        for (l, &g) in sensors.iter().zip(&dofs) {
            exact.push(opts.bias * U[(g, c)]);
            meta.push((c, *l));
        }
    }
    let max_of = |rot: bool| {
        exact
            .iter()
            .zip(&meta)
            .filter(|(_, m)| m.1.dof.is_rotation() == rot)
            .map(|(v, _)| v.abs())
            .fold(0.0, f64::max)
    };
    let floor = [opts.floor_fraction * max_of(false), opts.floor_fraction * max_of(true)];
    let sig = |v: f64, rot: bool| -> f64 {
        match opts.absolute {
            Some(a) => a,
            None => (opts.relative * v.abs())
                .max(floor[rot as usize])
                .max(f64::MIN_POSITIVE),
        }
    };
    let mut rng = rand::rngs::StdRng::seed_from_u64(opts.seed);
    let mut z = || -> f64 { StandardNormal.sample(&mut rng) };
    let n = exact.len();
    let mut value = vec![0.0; n];
    let mut V = Mat::<f64>::zeros(n, n);
    let mut done = vec![false; n];
    if opts.reference {
        for c in 0..ncase {
            for comp in [3usize, 4, 5] {
                let group: Vec<usize> = (0..n)
                    .filter(|&i| meta[i].0 == c && meta[i].1.dof.index() == comp)
                    .collect();
                let Some(&r) = group.first() else { continue };
                let sr = sig(exact[r], true);
                let ref_meas = exact[r] + sr * z();
                for &i in &group {
                    done[i] = true;
                    for &j in &group {
                        V[(i, j)] = sr * sr;
                    }
                    if i == r {
                        value[i] = ref_meas;
                    } else {
                        let rel = exact[i] - exact[r];
                        let si = sig(rel, true);
                        value[i] = ref_meas + rel + si * z();
                        V[(i, i)] += si * si;
                    }
                }
            }
        }
    }
    for i in 0..n {
        if !done[i] {
            let si = sig(exact[i], meta[i].1.dof.is_rotation());
            value[i] = exact[i] + si * z();
            V[(i, i)] = si * si;
        }
    }
    for i in 0..n {
        let what = || {
            format!(
                "simulated reading {i} ({}, case '{}')",
                meta[i].1, s.case_names[meta[i].0]
            )
        };
        crate::error::finite_or_overflow(|| format!("{}: exact value", what()), exact[i])?;
        crate::error::finite_or_overflow(|| format!("{}: noisy value", what()), value[i])?;
        for j in 0..n {
            crate::error::finite_or_overflow(|| format!("{}: covariance V_m[{i}][{j}]", what()), V[(i, j)])?;
        }
    }
    let readings = (0..n)
        .map(|i| Reading {
            case: s.case_names[meta[i].0].clone(),
            label: meta[i].1,
            value: value[i],
            sigma: Some(V[(i, i)].sqrt()),
        })
        .collect();
    Ok(Simulated {
        readings,
        V_m: V,
        exact,
    })
}
