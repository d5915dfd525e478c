//! Stage 2, the candidates: every effect of the library ([`super::effects`]) at every
//! location of the model, with its analytic first-order sensitivity dh/dd at the fitted
//! baseline, whitened for the score tests.
//!
//! Structural effects are stiffness perturbations or inserted compliances; their columns are
//! right-hand sides on the full structure (−B U for ΔK = Σ d B, K_e e_i f_i for a compliance),
//! read at the sensors through [`Baseline::solve_columns`] (one factorization for the whole
//! library). Load, gain and bias effects act on h directly.
#![allow(non_snake_case)]

use super::baseline::Baseline;
use super::effects::{Candidate, Family, Site};
use super::family::{joint_coupling, joint_region, member, second_joint, shear, support};
use crate::frame::assembly::{ElementData, Structure};
use crate::frame::element::{k_local_parts, shear_derivatives, Mat12};
use crate::frame::DofLabel;
use faer::Mat;
use std::collections::{BTreeMap, HashMap};

/// The library at the baseline: candidates and their whitened sensitivities L⁻¹ dh/dd, and
/// what was left out because the sensors cannot see it.
pub struct Library {
    /// The candidates, each with its raw sensitivity `C` released (0 x q) once whitened: no
    /// later stage reads it, and on a 1e5-DOF model the raw copy of the library is gigabytes
    /// (C = L · `whitened[i]` where it is ever needed; [`enumerate`] hands them out whole).
    pub cands: Vec<Candidate>,
    /// Per candidate, its whitened sensitivity L⁻¹ C (readings x q).
    pub whitened: Vec<Mat<f64>>,
    /// Candidates left out by [`Library`]'s sensitivity floor, per family (families with none
    /// left out are not listed).
    pub dropped: Vec<Dropped>,
    /// The floor applied (`DiagnoseOptions::min_sensitivity`; 0: none).
    pub min_sensitivity: f64,
}

/// Candidates of one family left out because their whitened signal at the prior scale,
/// τ‖L⁻¹ C‖_F, is below the floor: an effect whose parameter vector has the norm of one prior
/// standard deviation moves the readings by less than the floor, in units of the noise.
#[derive(Debug, Clone)]
pub struct Dropped {
    /// The family.
    pub family: Family,
    /// Number of its candidates left out.
    pub count: usize,
    /// The largest τ‖L⁻¹ C‖_F among them, or an upper bound of it where the cheap bound already
    /// decided (see [`library`]); always below the floor.
    pub largest: f64,
}

/// Enumerate the library, add the user's candidates, keep the requested families (user
/// candidates always stay), leave out the candidates the sensors cannot see, and whiten every
/// column.
///
/// The sensitivity floor `min_sensitivity` (t) restricts the locations to what the sensors
/// can see: a candidate is left out when τ‖L⁻¹C‖_F < t (τ its family's prior sd; ‖L⁻¹Cd‖ ≤
/// ‖L⁻¹C‖_F ‖d‖, so no parameter vector of norm τ changes χ² by more than t²). Left out are
/// only candidates with some sensitivity: one with none stays, listed as not testable, and user
/// candidates always stay. The candidates are streamed from the enumeration and decided one by
/// one, so the library of a large model is never held whole. Past the first 1000, most are
/// decided without whitening: with D = diag(σ) (σ_i the row norms of L) and L̃ = D⁻¹L,
/// ‖L⁻¹C‖_F ≤ ‖L̃⁻¹‖₂ ‖D⁻¹C‖_F, ‖L̃⁻¹‖₂ = 1/σ_min(L̃) from one SVD of L̃ per diagnosis.
pub fn library(b: &Baseline<'_>, extra: Vec<Candidate>, families: Option<&[Family]>, min_sensitivity: f64) -> Library {
    let mut f = Floor {
        b,
        families,
        floor: min_sensitivity,
        kappa: None,
        offered: 0,
        lib: Library {
            cands: vec![],
            whitened: vec![],
            dropped: vec![],
            min_sensitivity,
        },
        dropped: BTreeMap::new(),
        pending: vec![],
        pending_cols: 0,
    };
    enumerate(b, &mut |c| f.offer(c));
    for c in extra {
        f.offer(c);
    }
    f.flush();
    let mut lib = f.lib;
    lib.dropped = f
        .dropped
        .into_iter()
        .map(|(family, (count, largest))| Dropped { family, count, largest })
        .collect();
    lib
}

/// Candidates offered before the cheap bound is used (its SVD costs more than whitening a
/// library this small).
const BOUND_AFTER: usize = 1000;

/// Columns whitened together, by one triangular solve with many right-hand sides.
const WHITEN_BLOCK: usize = 512;

/// The library being built: the family filter, the sensitivity floor and the batched whitening.
struct Floor<'b, 'a, 'f> {
    b: &'b Baseline<'a>,
    families: Option<&'f [Family]>,
    floor: f64,
    /// ‖L̃⁻¹‖₂, computed once BOUND_AFTER candidates have been offered (a small library is
    /// whitened whole, without the SVD the bound costs).
    kappa: Option<f64>,
    offered: usize,
    lib: Library,
    dropped: BTreeMap<Family, (usize, f64)>,
    /// Candidates the bound did not decide, waiting for their block's whitening (in order).
    pending: Vec<Candidate>,
    pending_cols: usize,
}

impl Floor<'_, '_, '_> {
    fn drop(&mut self, f: Family, v: f64) {
        let e = self.dropped.entry(f).or_insert((0, 0.0));
        e.0 += 1;
        e.1 = e.1.max(v);
    }

    fn offer(&mut self, c: Candidate) {
        if c.family != Family::Custom && self.families.is_some_and(|fams| !fams.contains(&c.family)) {
            return;
        }
        self.offered += 1;
        if c.family != Family::Custom && self.floor > 0.0 && self.offered > BOUND_AFTER {
            let b = self.b;
            let kappa = *self.kappa.get_or_insert_with(|| whitening_bound(b));
            let sigma = &self.b.sigma;
            let scaled: f64 = (0..c.C.ncols())
                .map(|j| (0..c.C.nrows()).map(|i| (c.C[(i, j)] / sigma[i]).powi(2)).sum::<f64>())
                .sum::<f64>()
                .sqrt();
            let bound = c.family.prior_scale() * kappa * scaled;
            if bound > 0.0 && bound < self.floor {
                self.drop(c.family, bound);
                return;
            }
        }
        self.pending_cols += c.C.ncols();
        self.pending.push(c);
        if self.pending_cols >= WHITEN_BLOCK {
            self.flush();
        }
    }

    /// Whiten the pending candidates as one block, then apply the floor to the exact values.
    fn flush(&mut self) {
        if self.pending.is_empty() {
            return;
        }
        let n = self.b.h.len();
        let mut X = Mat::<f64>::zeros(n, self.pending_cols);
        let mut off = 0;
        for c in &self.pending {
            X.as_mut().submatrix_mut(0, off, n, c.C.ncols()).copy_from(c.C.as_ref());
            off += c.C.ncols();
        }
        let W = self.b.problem.whiten(X);
        let mut off = 0;
        for mut c in std::mem::take(&mut self.pending) {
            let q = c.C.ncols();
            let w = W.as_ref().submatrix(0, off, n, q).to_owned();
            off += q;
            let exact = c.family.prior_scale() * w.norm_l2();
            if c.family != Family::Custom && exact > 0.0 && exact < self.floor {
                self.drop(c.family, exact);
                continue;
            }
            c.C = Mat::zeros(0, q);
            self.lib.whitened.push(w);
            self.lib.cands.push(c);
        }
        self.pending_cols = 0;
    }
}

impl Library {
    /// The report's `left_out` rows.
    pub fn left_out(&self) -> Vec<super::report::LeftOut> {
        self.dropped
            .iter()
            .map(|d| super::report::LeftOut {
                effect: d.family.name(),
                count: d.count,
                largest_sensitivity: d.largest,
                reason: "below min_sensitivity: an effect of one prior sd moves the whitened readings by less than it",
            })
            .collect()
    }
}

/// ‖L̃⁻¹‖₂ for L̃ = D⁻¹L, D = diag(σ): 1/σ_min(L̃) (infinite when L̃ is singular or its SVD
/// fails, so that nothing is left out on the bound alone).
fn whitening_bound(b: &Baseline<'_>) -> f64 {
    let L = &b.problem.L;
    let Lt = Mat::<f64>::from_fn(L.nrows(), L.ncols(), |i, j| L[(i, j)] / b.sigma[i]);
    match Lt.singular_values() {
        Ok(sv) => {
            let smin = sv.iter().copied().fold(f64::INFINITY, f64::min);
            if smin > 0.0 {
                1.0 / smin
            } else {
                f64::INFINITY
            }
        }
        Err(_) => f64::INFINITY,
    }
}

/// Where the enumeration hands each candidate, one at a time.
pub(super) type Sink<'s> = &'s mut dyn FnMut(Candidate);

/// Per-element right-hand sides for one column: (global DOF, case, value).
pub(super) type Rhs = Vec<(usize, usize, f64)>;

/// Per section: member-stiffness and shear sensitivities, nodes (sums over its members).
type SectionCols = (Mat<f64>, Mat<f64>, Vec<u64>);

/// A structural candidate before its columns are read at the sensors.
pub(super) struct StructCol {
    pub family: Family,
    pub site: Site,
    pub location: String,
    pub nodes: Vec<u64>,
    pub names: Vec<String>,
    pub cols: Vec<Rhs>,
}

pub(super) fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

/// rhs −= scale · B u_e for every case (the first-order right-hand side of ΔK = scale · B).
pub(super) fn add_matrix_action(rhs: &mut Rhs, dofs: &[usize], B: &[Vec<f64>], U: &Mat<f64>, scale: f64) {
    for c in 0..U.ncols() {
        for (a, &ga) in dofs.iter().enumerate() {
            let v: f64 = dofs.iter().enumerate().map(|(b, &gb)| B[a][b] * U[(gb, c)]).sum();
            if v != 0.0 {
                rhs.push((ga, c, -scale * v));
            }
        }
    }
}

pub(super) fn mat12_rows(m: &Mat12) -> Vec<Vec<f64>> {
    m.iter().map(|r| r.to_vec()).collect()
}

/// Enumerate the whole library for the baseline, each candidate handed to `sink` as soon as
/// its sensitivity is read at the sensors.
pub fn enumerate(b: &Baseline<'_>, sink: Sink<'_>) {
    member_columns(b, sink);
    for x in joint_columns(b) {
        emit(b, sink, x);
    }
    second_joint::columns(b, sink);
    for x in support::columns(b) {
        emit(b, sink, x);
    }
    for c in direct_candidates(b) {
        sink(c);
    }
}

/// Read a structural candidate's columns at the sensors and hand it on.
pub(super) fn emit(b: &Baseline<'_>, sink: Sink<'_>, x: StructCol) {
    sink(Candidate {
        C: b.solve_columns(&x.cols),
        family: x.family,
        site: x.site,
        location: x.location,
        nodes: x.nodes,
        names: x.names,
    })
}

/// Member stiffness (EA, GJ, EIz', EIy') and shear (Φy', Φz'), per member and per section.
/// A section's sensitivity is the sum of its members' (the columns are linear in ΔK), added up
/// as the members are read so that no section-wide right-hand side is ever held.
fn member_columns(b: &Baseline<'_>, sink: Sink<'_>) {
    let s = b.s;
    let U = &b.U;
    let sections: HashMap<&str, &crate::frame::model::Section> =
        s.model.sections.iter().map(|x| (x.id.as_str(), x)).collect();
    let elem_section: HashMap<u64, &str> = s.model.elements.iter().map(|e| (e.id, e.section.as_str())).collect();
    let part_names = member::PARTS;
    let columns = |e: &ElementData, mats: &[Mat12]| -> Vec<Rhs> {
        mats.iter()
            .map(|p| {
                let mut rhs = vec![];
                add_matrix_action(&mut rhs, &e.dofs, &mat12_rows(&e.to_global(p)), U, 1.0);
                rhs
            })
            .collect()
    };
    let n = b.h.len();
    let mut by_section: BTreeMap<&str, SectionCols> = BTreeMap::new();
    for e in &s.elements {
        let sec = sections[elem_section[&e.id]];
        let C = b.solve_columns(&columns(e, &k_local_parts(sec, e.L)));
        // Euler-Bernoulli members have Φ = 0 as baseline; the derivative applies either way.
        let S = b.solve_columns(&columns(e, &shear_derivatives(sec, e.L)));
        let entry = by_section
            .entry(elem_section[&e.id])
            .or_insert_with(|| (Mat::zeros(n, 4), Mat::zeros(n, 2), vec![]));
        entry.0 += &C;
        entry.1 += &S;
        entry.2.extend(e.nodes);
        sink(Candidate {
            family: Family::MemberStiffnessError,
            site: Site::Element(e.id),
            location: format!("element {}", e.id),
            nodes: e.nodes.to_vec(),
            names: names(&part_names),
            C,
        });
        sink(Candidate {
            family: Family::ShearDeformation,
            site: Site::Element(e.id),
            location: format!("element {}", e.id),
            nodes: e.nodes.to_vec(),
            names: names(&shear::PARTS),
            C: S,
        });
    }
    if s.elements.len() > 1 {
        for (sec, (C, S, mut nodes)) in by_section {
            nodes.sort_unstable();
            nodes.dedup();
            sink(Candidate {
                family: Family::MemberStiffnessError,
                site: Site::Section(sec.to_string()),
                location: format!("section {sec}"),
                nodes: nodes.clone(),
                names: names(&part_names),
                C,
            });
            sink(Candidate {
                family: Family::ShearDeformation,
                site: Site::Section(sec.to_string()),
                location: format!("section {sec}"),
                nodes,
                names: names(&shear::PARTS),
                C: S,
            });
        }
    }
}

/// A compliance c inserted at element end DOFs (`end`, local components `dofs`), made
/// dimensionless by the element's own diagonal stiffness there: dU/dc = K⁻¹ K_e e_i f_i / K_ii.
pub(super) fn end_compliance(e: &ElementData, U: &Mat<f64>, end: usize, dofs: std::ops::Range<usize>) -> Vec<Rhs> {
    dofs.map(|t| {
        let i = 6 * end + t;
        let kref = e.K[i][i];
        let mut rhs = vec![];
        for c in 0..U.ncols() {
            let f: f64 = (0..12).map(|j| e.K[i][j] * U[(e.dofs[j], c)]).sum();
            for m in 0..12 {
                let v = e.K[m][i] * f / kref;
                if v != 0.0 {
                    rhs.push((e.dofs[m], c, v));
                }
            }
        }
        rhs
    })
    .collect()
}

/// ∂K_e/∂e for an offset e of the branch end `end` along global axis `axis`: the derivative
/// of the element's own matrix ([`Structure::offset_derivative`]), since an offset
/// moves the rigid link, the flexible length and the member's axes together (the rigid-link
/// term dTᵀ K + K dT alone misses the other two and, on members loaded at the joint,
/// understates the score several times over).
fn offset_derivative(s: &Structure, e: &ElementData, end: usize, axis: usize) -> Vec<Vec<f64>> {
    let mut dir = [0.0; 3];
    dir[axis] = 1.0;
    let d = s
        .offset_derivative(e, end, dir, 1e-6 * e.L)
        .expect("the assembled element has valid axes, and a step of 1e-6 L keeps them");
    mat12_rows(&d)
}

/// At each joint: translational flexibility of its branch ends, rigid offsets per branch,
/// and the coupling terms.
fn joint_columns(b: &Baseline<'_>) -> Vec<StructCol> {
    let s = b.s;
    let elem_by_id: HashMap<u64, &ElementData> = s.elements.iter().map(|e| (e.id, e)).collect();
    let mut out = vec![];
    for (ji, j) in s.joints.iter().enumerate() {
        let (mut tnames, mut tcols) = (vec![], vec![]);
        for &bid in &j.branches {
            let e = elem_by_id[&bid];
            let end = if e.nodes[0] == j.node { 0 } else { 1 };
            for (t, c) in end_compliance(e, &b.U, end, 0..3).into_iter().enumerate() {
                tnames.push(format!("branch {bid} {}", ["x", "y", "z"][t]));
                tcols.push(c);
            }
            // Offset e = d L of the branch end (rigid link) along each global axis.
            let ocols = (0..3)
                .map(|axis| {
                    let mut rhs = vec![];
                    add_matrix_action(&mut rhs, &e.dofs, &offset_derivative(s, e, end, axis), &b.U, e.L);
                    rhs
                })
                .collect();
            out.push(StructCol {
                family: Family::JointOffset,
                site: Site::JointBranch(ji, bid),
                location: format!("joint {} branch {bid}", j.id),
                nodes: vec![j.node],
                names: names(&["ex", "ey", "ez"]),
                cols: ocols,
            });
        }
        out.push(StructCol {
            family: Family::JointTranslationalFlexibility,
            site: Site::Joint(ji),
            location: format!("joint {}", j.id),
            nodes: vec![j.node],
            names: tnames,
            cols: tcols,
        });
        let (cnames, ccols) = joint_coupling::columns(b, ji);
        if let Some(region) = joint_region::column(b, ji, &elem_by_id, (&cnames, &ccols)) {
            out.push(region);
        }
        out.push(StructCol {
            family: Family::JointCoupling,
            site: Site::Joint(ji),
            location: format!("joint {}", j.id),
            nodes: vec![j.node],
            names: cnames,
            cols: ccols,
        });
    }
    out
}

/// Effects on h itself: the global load scale, per-case load factors, per-channel gain and
/// bias, and one gain for every rotation (or every translation) channel.
fn direct_candidates(b: &Baseline<'_>) -> Vec<Candidate> {
    let s = b.s;
    let n = b.h.len();
    let direct = |family, site, location: String, nodes, name: &str, C| Candidate {
        family,
        site,
        location,
        nodes,
        names: names(&[name]),
        C,
    };
    let where_h = |f: &dyn Fn(usize) -> bool| Mat::from_fn(n, 1, |i, _| if f(i) { b.h[i] } else { 0.0 });
    let mut out = vec![direct(
        Family::LoadScale,
        Site::Global,
        "global".into(),
        vec![],
        "scale",
        Mat::from_fn(n, 1, |i, _| b.h[i]),
    )];
    let mut cases: Vec<usize> = b.reading_case.clone();
    cases.sort_unstable();
    cases.dedup();
    for &c in &cases {
        out.push(direct(
            Family::LoadError,
            Site::Case(c),
            format!("case {}", s.case_names[c]),
            vec![],
            "scale",
            where_h(&|i| b.reading_case[i] == c),
        ));
    }
    let mut channels: BTreeMap<DofLabel, Vec<usize>> = BTreeMap::new();
    for (i, label) in b.labels.iter().enumerate() {
        channels.entry(*label).or_default().push(i);
    }
    for (label, idx) in &channels {
        let sig = (idx.iter().map(|&i| b.sigma[i] * b.sigma[i]).sum::<f64>() / idx.len() as f64).sqrt();
        out.push(direct(
            Family::SensorGain,
            Site::Channel(*label),
            format!("sensor {label}"),
            vec![label.node],
            "gain",
            where_h(&|i| idx.contains(&i)),
        ));
        out.push(direct(
            Family::SensorBias,
            Site::Channel(*label),
            format!("sensor {label}"),
            vec![label.node],
            "bias_in_sigma",
            Mat::from_fn(n, 1, |i, _| if idx.contains(&i) { sig } else { 0.0 }),
        ));
    }
    for rot in [true, false] {
        let nch = channels.keys().filter(|l| l.dof.is_rotation() == rot).count();
        if nch > 1 {
            out.push(direct(
                Family::SensorGain,
                Site::ChannelGroup(rot),
                format!("all {} sensors", if rot { "rotation" } else { "translation" }),
                vec![],
                "gain",
                where_h(&|i| b.labels[i].dof.is_rotation() == rot),
            ));
        }
    }
    out
}
