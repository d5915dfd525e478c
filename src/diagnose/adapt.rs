//! Adaptation: refit the joint parameters together with the adopted effects' parameters d
//! on the first-order extended model h(k) + A d (A = ∂h/∂d at the baseline), by
//! Gauss-Newton on (k, d) with the same damping rules as the baseline fit, and with weak
//! Gaussian priors d ~ N(0, τ²) (τ = 100 x the family's prior scale) as ridge rows so that
//! directions the data barely see stay bounded; and leave-one-load-case-out prediction of the
//! held-out case.
#![allow(non_snake_case)]

use crate::identify::Problem;
use crate::io::Reading;
use crate::Error;
use faer::linalg::solvers::SolveLstsq;
use faer::Mat;

/// A fit of the extended model.
#[derive(Debug, Clone)]
pub struct ExtendedFit {
    pub k: Vec<f64>,
    pub d: Vec<f64>,
    pub chi2: f64,
}

impl ExtendedFit {
    /// Standard deviations of (k, d) from the extended information matrix at the fit.
    pub fn std(&self, problem: &Problem<'_>, A: &Mat<f64>, prior: &[f64]) -> Result<(Vec<f64>, Vec<f64>), Error> {
        use faer::linalg::solvers::Solve;
        let p = self.k.len();
        let q = self.d.len();
        let (_, J) = problem.response_and_jacobian(&self.k, true)?;
        let Jw = problem.whiten(J.expect("jacobian"));
        let Aw = problem.whiten(A.clone());
        let sc = problem.scales(&self.k);
        let X = Mat::<f64>::from_fn(Jw.nrows(), p + q, |i, j| {
            if j < p {
                Jw[(i, j)] * sc[j]
            } else {
                Aw[(i, j - p)]
            }
        });
        let mut F = X.transpose() * &X;
        for j in 0..q {
            F[(p + j, p + j)] += 1.0 / (prior[j] * prior[j]);
        }
        let llt =
            crate::linalg::dense_llt(F.as_ref()).map_err(|_| crate::identify::IdentifyError::NotIdentifiable {
                combination: "the joint parameters together with the adopted effects".into(),
                ratio: 0.0,
            })?;
        let V = llt.solve(Mat::<f64>::identity(p + q, p + q).as_ref());
        Ok((
            (0..p).map(|j| V[(j, j)].sqrt() * sc[j]).collect(),
            (0..q).map(|j| V[(p + j, p + j)].sqrt()).collect(),
        ))
    }
}

fn residual(problem: &Problem<'_>, A: &Mat<f64>, k: &[f64], d: &[f64]) -> Result<(Mat<f64>, Option<Mat<f64>>), Error> {
    let (h, J) = problem.response_and_jacobian(k, true)?;
    let n = h.len();
    let raw = Mat::<f64>::from_fn(n, 1, |i, _| {
        problem.y[i] - h[i] - (0..d.len()).map(|j| A[(i, j)] * d[j]).sum::<f64>()
    });
    Ok((problem.whiten(raw), J))
}

/// Fit (k, d) from `k0`, d = 0. `A` has one row per reading of `problem`; `prior` holds the
/// prior standard deviation τ of each column's parameter.
pub fn fit(
    problem: &Problem<'_>,
    A: &Mat<f64>,
    prior: &[f64],
    k0: &[f64],
    max_iterations: usize,
) -> Result<ExtendedFit, Error> {
    let p = k0.len();
    let q = A.ncols();
    let n = A.nrows();
    let Aw = problem.whiten(A.clone());
    let mut k = k0.to_vec();
    let mut d = vec![0.0; q];
    let penalty = |d: &[f64]| -> f64 { d.iter().zip(prior).map(|(x, t)| (x / t).powi(2)).sum() };
    let (mut r, mut J) = residual(problem, A, &k, &d)?;
    let mut f = r.squared_norm_l2() + penalty(&d);
    for _ in 0..max_iterations {
        let Jw = problem.whiten(J.take().expect("jacobian"));
        let sc = problem.scales(&k);
        // Data rows, then one prior row per effect parameter (ridge from d ~ N(0, τ²)).
        let X = Mat::<f64>::from_fn(n + q, p + q, |i, j| match (i < n, j < p) {
            (true, true) => Jw[(i, j)] * sc[j],
            (true, false) => Aw[(i, j - p)],
            (false, _) if j == p + (i - n) => 1.0 / prior[i - n],
            _ => 0.0,
        });
        let rr = Mat::<f64>::from_fn(
            n + q,
            1,
            |i, _| if i < n { r[(i, 0)] } else { -d[i - n] / prior[i - n] },
        );
        let z = X.col_piv_qr().solve_lstsq(&rr);
        let mut t = 1.0;
        let mut accepted = false;
        for _ in 0..30 {
            let kc: Vec<f64> = (0..p).map(|j| k[j] + t * z[(j, 0)] * sc[j]).collect();
            let dc: Vec<f64> = (0..q).map(|j| d[j] + t * z[(p + j, 0)]).collect();
            if problem.admissible(&kc) {
                let (rc, Jc) = residual(problem, A, &kc, &dc)?;
                let fc = rc.squared_norm_l2() + penalty(&dc);
                if fc <= f * (1.0 + 1e-12) {
                    let step = problem.relative_step(&k, &kc);
                    let dstep = (0..q).map(|j| (dc[j] - d[j]).abs()).fold(0.0, f64::max);
                    k = kc;
                    d = dc;
                    r = rc;
                    J = Jc;
                    let done = (f - fc).abs() <= 1e-12 * f.max(1e-300) || (step < 1e-9 && dstep < 1e-9);
                    f = fc;
                    accepted = true;
                    if done {
                        let chi2 = r.squared_norm_l2();
                        return Ok(ExtendedFit { k, d, chi2 });
                    }
                    break;
                }
            }
            t *= 0.5;
        }
        if !accepted {
            break;
        }
        if J.is_none() {
            let (_, Jn) = residual(problem, A, &k, &d)?;
            J = Jn;
        }
    }
    let chi2 = r.squared_norm_l2();
    Ok(ExtendedFit { k, d, chi2 })
}

/// Leave-one-load-case-out prediction errors: for each case, fit on the others and predict
/// it. Returns (whitened rms, rms translation error [m], rms rotation error [rad]) pooled over
/// held-out cases. Columns of `A` whose support is a single case (per-case effects) cannot be
/// predicted for that case and are dropped when it is held out.
pub fn loo(
    problem: &Problem<'_>,
    readings: &[Reading],
    V: &Mat<f64>,
    A: &Mat<f64>,
    prior: &[f64],
    k0: &[f64],
) -> Result<(f64, f64, f64), Error> {
    let s = problem.s;
    let mut cases: Vec<&str> = readings.iter().map(|r| r.case.as_str()).collect();
    cases.dedup();
    let mut uniq: Vec<&str> = vec![];
    for c in cases {
        if !uniq.contains(&c) {
            uniq.push(c);
        }
    }
    let (mut sw, mut nw, mut st, mut nt, mut sr, mut nr) = (0.0, 0usize, 0.0, 0usize, 0.0, 0usize);
    for held in &uniq {
        let train: Vec<usize> = (0..readings.len()).filter(|&i| readings[i].case != *held).collect();
        let test: Vec<usize> = (0..readings.len()).filter(|&i| readings[i].case == *held).collect();
        if train.len() <= k0.len() + A.ncols() {
            continue;
        }
        let cols: Vec<usize> = (0..A.ncols())
            .filter(|&j| train.iter().any(|&i| A[(i, j)] != 0.0))
            .collect();
        let sub = |idx: &[usize]| -> (Vec<Reading>, Mat<f64>) {
            (
                idx.iter().map(|&i| readings[i].clone()).collect(),
                Mat::from_fn(idx.len(), idx.len(), |a, b| V[(idx[a], idx[b])]),
            )
        };
        let (tr, Vtr) = sub(&train);
        let ptr = match Problem::new(s, &tr, Some(Vtr)) {
            Ok(p) => p,
            Err(_) => continue,
        };
        let Atr = Mat::<f64>::from_fn(train.len(), cols.len(), |a, j| A[(train[a], cols[j])]);
        let ptau: Vec<f64> = cols.iter().map(|&j| prior[j]).collect();
        let fitted = match fit(&ptr, &Atr, &ptau, k0, 50) {
            Ok(f) => f,
            Err(_) => continue,
        };
        let (te, Vte) = sub(&test);
        let pte = Problem::new(s, &te, Some(Vte))?;
        let (h, _) = pte.response_and_jacobian(&fitted.k, false)?;
        let raw = Mat::<f64>::from_fn(test.len(), 1, |a, _| {
            te[a].value
                - h[a]
                - cols
                    .iter()
                    .enumerate()
                    .map(|(j, &c)| A[(test[a], c)] * fitted.d[j])
                    .sum::<f64>()
        });
        for a in 0..test.len() {
            if te[a].label.dof.is_rotation() {
                sr += raw[(a, 0)].powi(2);
                nr += 1;
            } else {
                st += raw[(a, 0)].powi(2);
                nt += 1;
            }
        }
        let w = pte.whiten(raw);
        sw += w.squared_norm_l2();
        nw += test.len();
    }
    let rms = |s: f64, n: usize| if n > 0 { (s / n as f64).sqrt() } else { 0.0 };
    Ok((rms(sw, nw), rms(st, nt), rms(sr, nr)))
}
