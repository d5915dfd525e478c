//! Stage 3, screening: a score test of every candidate at the baseline ([`super::score`],
//! no refit), calibrated family-wise by Monte Carlo on the min-p over the whole library, the
//! candidates in order of evidence, and one summary per family (its best location and a joint
//! test over all of its locations).
#![allow(non_snake_case)]

use super::candidates::Library;
use super::detect::Detection;
use super::effects::Family;
use super::report::{FamilySummary, Undefined};
use super::score::{self, Scored, Status};
use super::DiagnoseOptions;
use faer::Mat;
use rayon::prelude::*;
use std::collections::BTreeMap;

/// What the screening finds: every candidate's score test, its calibrated p and the family
/// summaries.
pub struct Screening {
    /// Every candidate's score test, in library order.
    pub scored: Vec<Scored>,
    /// Family-wise calibrated p per candidate (1 for an untestable one).
    pub calib: Vec<f64>,
    /// Testable candidates, best first (calibrated p, ties by ln p_raw).
    pub order: Vec<usize>,
    /// The best calibrated p (the screening's own detection).
    pub p_value: f64,
    /// Per family, its screening summary.
    pub families: Vec<FamilySummary>,
    /// Each family's best testable candidate.
    pub best_of: BTreeMap<Family, usize>,
    /// Wall time of the screening's parts (benches/diagnose_scale.rs reads it).
    pub timings: Timings,
}

/// Seconds spent in each part of [`screen`]: the per-candidate score tests, the Monte Carlo
/// calibration and the whole-family statistics.
#[derive(Debug, Clone, Copy, Default)]
pub struct Timings {
    /// Seconds in the per-candidate score tests.
    pub scores: f64,
    /// Seconds in the Monte Carlo calibration.
    pub monte_carlo: f64,
    /// Seconds in the whole-family statistics.
    pub families: f64,
}

impl Screening {
    /// Candidate order of evidence: calibrated p, then ln p_raw (it breaks ties at the
    /// Monte Carlo floor 1/(draws + 1)).
    pub fn by_evidence(&self, a: usize, b: usize) -> std::cmp::Ordering {
        self.calib[a]
            .total_cmp(&self.calib[b])
            .then(self.scored[a].log_p.total_cmp(&self.scored[b].log_p))
    }
}

/// Score every candidate of `lib`, calibrate family-wise, order by evidence and summarize per
/// family. The library is scored in parts of `SCORE_PART` candidates, each part's bases added to
/// the Monte Carlo calibration ([`score::NullMinP`]) and then released: of every candidate the
/// screening keeps its small results only, and the basis and M C of the candidates the ranking
/// reads (`fill_ranked`).
pub fn screen(lib: &Library, det: &Detection, opts: &DiagnoseOptions, undefined: &Undefined) -> Screening {
    let n = det.n();
    let mut timings = Timings::default();
    let clock = std::time::Instant::now();
    let mut null = score::NullMinP::new(&det.Q, n, opts.draws, opts.seed);
    timings.monte_carlo += clock.elapsed().as_secs_f64();
    let mut scored: Vec<Scored> = Vec::with_capacity(lib.whitened.len());
    for start in (0..lib.whitened.len()).step_by(SCORE_PART) {
        let clock = std::time::Instant::now();
        let end = lib.whitened.len().min(start + SCORE_PART);
        // Independent per candidate: on rayon's pool, collected in order.
        let mut part: Vec<Scored> = (start..end).into_par_iter().map(|i| score_one(lib, det, i)).collect();
        timings.scores += clock.elapsed().as_secs_f64();
        let clock = std::time::Instant::now();
        null.add(&part);
        timings.monte_carlo += clock.elapsed().as_secs_f64();
        for sc in &mut part {
            sc.basis = Mat::zeros(0, 0);
        }
        scored.extend(part);
    }
    let clock = std::time::Instant::now();
    let null = null.sorted_minima();
    timings.monte_carlo += clock.elapsed().as_secs_f64();
    let calib: Vec<f64> = scored
        .iter()
        .map(|x| {
            if x.status == Status::Testable {
                score::calibrated(x.p_raw, &null)
            } else {
                1.0
            }
        })
        .collect();
    let mut out = Screening {
        order: (0..scored.len())
            .filter(|&i| scored[i].status == Status::Testable)
            .collect(),
        scored,
        calib,
        p_value: 1.0,
        families: vec![],
        best_of: BTreeMap::new(),
        timings,
    };
    let mut order = std::mem::take(&mut out.order);
    order.sort_by(|&a, &b| out.by_evidence(a, b));
    out.p_value = order.first().map(|&i| out.calib[i]).unwrap_or(1.0);
    out.order = order;
    let clock = std::time::Instant::now();
    family_summaries(lib, det, &mut out, opts.family_statistic_max_columns, undefined);
    out.timings.families = clock.elapsed().as_secs_f64();
    fill_ranked(lib, det, &mut out, opts.ranking_top);
    out
}

/// Candidates scored at a time: their bases (n x rank each) are held until the part is added
/// to the Monte Carlo calibration.
const SCORE_PART: usize = 4096;

fn score_one(lib: &Library, det: &Detection, i: usize) -> Scored {
    score::score(i, &lib.whitened[i], &det.Q, &det.r, lib.cands[i].family.prior_scale())
}

/// The basis and M C of the candidates the ranking reads them for ([`super::cluster::rank`]:
/// the `ranking_top` best and each family's best, for the canonical correlations and the
/// separating cases and sensors), recomputed by the same score test on the same columns
/// (identical results), M C as [`score::score`] projects it. Every other candidate keeps a
/// 0 x 0 basis and a 0 x q M C (released: at 1e5 DOF the library's are gigabytes each).
fn fill_ranked(lib: &Library, det: &Detection, scr: &mut Screening, ranking_top: usize) {
    let listed: Vec<usize> = scr
        .order
        .iter()
        .copied()
        .take(ranking_top)
        .chain(scr.best_of.values().copied())
        .collect();
    for i in listed {
        if scr.scored[i].MC.nrows() == 0 {
            scr.scored[i].basis = score_one(lib, det, i).basis;
            scr.scored[i].MC = score::project(&det.Q, &lib.whitened[i]);
        }
    }
}

/// The whole-family test of one family: (T, rank, p_raw), or why it was not computed.
type WholeFamily = Result<(f64, usize, f64), String>;

/// A family's locations, its testable ones, and its whole-family test.
type FamilyStat = (Vec<usize>, Vec<usize>, WholeFamily);

/// One summary per family: its best location and the whole-family joint score test (the
/// columns of every testable location stacked), computed only for a family of at most
/// `max_columns` stacked columns (`DiagnoseOptions::family_statistic_max_columns`): it costs
/// O(n² · columns), decides nothing later (the ranking, the refit pool and the verdict read the
/// per-location tests), and on a large library was most of the screening's time.
fn family_summaries(lib: &Library, det: &Detection, scr: &mut Screening, max_columns: usize, undefined: &Undefined) {
    let (cands, whitened, scored) = (&lib.cands, &lib.whitened, &scr.scored);
    // The families are independent: their statistics run on rayon's pool, collected in order.
    let fams: Vec<Family> = Family::ALL.iter().chain([Family::Custom].iter()).copied().collect();
    let stats: Vec<Option<FamilyStat>> = fams
        .par_iter()
        .map(|fam| {
            let idx: Vec<usize> = (0..cands.len()).filter(|&i| cands[i].family == *fam).collect();
            if idx.is_empty() {
                return None;
            }
            let test: Vec<usize> = idx
                .iter()
                .copied()
                .filter(|&i| scored[i].status == Status::Testable)
                .collect();
            let columns: usize = test.iter().map(|&i| whitened[i].ncols()).sum();
            let stat = if test.is_empty() {
                Ok((0.0, 0, 1.0))
            } else if columns > max_columns {
                Err(format!(
                    "not computed: {columns} stacked columns > family_statistic_max_columns = {max_columns} \
                     (the whole-family test costs O(readings² x columns) and decides nothing; set the option \
                     to {columns} or more to compute it)"
                ))
            } else {
                // The whitened columns of every testable location, stacked, projected block by
                // block (score::family_statistic_whitened, never formed as one matrix).
                let ws: Vec<&Mat<f64>> = test.iter().map(|&i| &whitened[i]).collect();
                Ok(score::family_statistic_whitened(&ws, &det.Q, &det.r))
            };
            Some((idx, test, stat))
        })
        .collect();
    let mut families = vec![];
    for (fam, st) in fams.iter().zip(stats) {
        let Some((idx, test, whole)) = st else {
            continue;
        };
        let best = test
            .iter()
            .copied()
            .min_by(|&a, &b| scored[a].log_p.total_cmp(&scored[b].log_p));
        if let Some(b) = best {
            scr.best_of.insert(*fam, b);
        }
        families.push(FamilySummary {
            effect: fam.name(),
            locations: idx.len(),
            testable: test.len(),
            best_location: best.map(|b| cands[b].location.clone()),
            p_value: best.map(|b| scr.calib[b]).unwrap_or(1.0),
            p_raw: best.map(|b| scored[b].p_raw).unwrap_or(1.0),
            log_p_raw: best
                .and_then(|b| undefined.check(|| format!("families.{}.log_p_raw", fam.name()), scored[b].log_p)),
            family_statistic: whole
                .as_ref()
                .ok()
                .and_then(|w| undefined.check(|| format!("families.{}.family_statistic", fam.name()), w.0)),
            family_rank: whole.as_ref().ok().map(|w| w.1),
            family_p_raw: whole.as_ref().ok().map(|w| w.2),
            family_statistic_not_computed: whole.err(),
        });
    }
    families.sort_by(|a, b| {
        let lp = |x: &FamilySummary| x.log_p_raw.unwrap_or(f64::INFINITY);
        a.p_value.total_cmp(&b.p_value).then(lp(a).total_cmp(&lp(b)))
    });
    scr.families = families;
}
