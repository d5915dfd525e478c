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
use std::collections::BTreeMap;

pub struct Screening {
    pub scored: Vec<Scored>,
    /// Family-wise calibrated p per candidate (1 for an untestable one).
    pub calib: Vec<f64>,
    /// Testable candidates, best first (calibrated p, ties by ln p_raw).
    pub order: Vec<usize>,
    /// The best calibrated p (the screening's own detection).
    pub p_value: f64,
    pub families: Vec<FamilySummary>,
    /// Each family's best testable candidate.
    pub best_of: BTreeMap<Family, usize>,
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

pub fn screen(lib: &Library, det: &Detection, opts: &DiagnoseOptions, undefined: &Undefined) -> Screening {
    let n = det.n();
    let scored: Vec<Scored> = lib
        .whitened
        .iter()
        .enumerate()
        .map(|(i, Cw)| score::score(i, Cw, &det.Q, &det.r, lib.cands[i].family.prior_scale()))
        .collect();
    let null = score::null_min_p(&scored, &det.Q, n, opts.draws, opts.seed);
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
    };
    let mut order = std::mem::take(&mut out.order);
    order.sort_by(|&a, &b| out.by_evidence(a, b));
    out.p_value = order.first().map(|&i| out.calib[i]).unwrap_or(1.0);
    out.order = order;
    family_summaries(lib, det, &mut out, undefined);
    out
}

/// One summary per family: its best location and the whole-family joint score test (the
/// columns of every testable location stacked).
fn family_summaries(lib: &Library, det: &Detection, scr: &mut Screening, undefined: &Undefined) {
    let (cands, whitened, scored, n) = (&lib.cands, &lib.whitened, &scr.scored, det.n());
    let mut families = vec![];
    for fam in Family::ALL.iter().chain([Family::Custom].iter()) {
        let idx: Vec<usize> = (0..cands.len()).filter(|&i| cands[i].family == *fam).collect();
        if idx.is_empty() {
            continue;
        }
        let test: Vec<usize> = idx
            .iter()
            .copied()
            .filter(|&i| scored[i].status == Status::Testable)
            .collect();
        let best = test
            .iter()
            .copied()
            .min_by(|&a, &b| scored[a].log_p.total_cmp(&scored[b].log_p));
        if let Some(b) = best {
            scr.best_of.insert(*fam, b);
        }
        let (fs, fr, fp) = if test.is_empty() {
            (0.0, 0, 1.0)
        } else {
            let q: usize = test.iter().map(|&i| whitened[i].ncols()).sum();
            let mut Cf = Mat::<f64>::zeros(n, q);
            let mut off = 0;
            for &i in &test {
                Cf.as_mut()
                    .submatrix_mut(0, off, n, whitened[i].ncols())
                    .copy_from(whitened[i].as_ref());
                off += whitened[i].ncols();
            }
            let sc = score::score(usize::MAX, &Cf, &det.Q, &det.r, fam.prior_scale());
            (sc.statistic, sc.rank, sc.p_raw)
        };
        families.push(FamilySummary {
            effect: fam.name(),
            locations: idx.len(),
            testable: test.len(),
            best_location: best.map(|b| cands[b].location.clone()),
            p_value: best.map(|b| scr.calib[b]).unwrap_or(1.0),
            p_raw: best.map(|b| scored[b].p_raw).unwrap_or(1.0),
            log_p_raw: best
                .and_then(|b| undefined.check(|| format!("families.{}.log_p_raw", fam.name()), scored[b].log_p)),
            family_statistic: undefined.check(|| format!("families.{}.family_statistic", fam.name()), fs),
            family_rank: fr,
            family_p_raw: fp,
        });
    }
    families.sort_by(|a, b| {
        let lp = |x: &FamilySummary| x.log_p_raw.unwrap_or(f64::INFINITY);
        a.p_value.total_cmp(&b.p_value).then(lp(a).total_cmp(&lp(b)))
    });
    scr.families = families;
}
