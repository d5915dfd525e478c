//! The library of candidate unmodelled effects. Each is an extension of the model with
//! parameters d that vanish in the baseline, given by its analytic first-order sensitivity
//! dh/dd at d = 0 on the full structure:
//!
//! - a stiffness perturbation ΔK = Σ d_j B_j gives dU/dd_j = −K⁻¹ B_j U;
//! - a compliance c inserted at an element end DOF i (translational or rotational
//!   connection flexibility) gives dU/dc = K⁻¹ K_e e_i f_i, f_i = (K_e u_e)_i the force the
//!   node transmits there (first order of a dislocation −c f_i);
//! - a compliance at a fixed DOF g moves it by −c R_g: dU_f/dc = K_ff⁻¹ K_fg R_g;
//! - load, gain and bias effects act on h directly.
//!
//! Every d is made dimensionless by a stated reference (docs/diagnosis.md) so that one
//! physical prior scale per family applies.
#![allow(non_snake_case)]

use super::Baseline;
use crate::frame::element::{k_local_parts, shear_derivatives, Mat12};
use crate::frame::model::JointModelKind;
use crate::frame::DofLabel;
use crate::joint::JointModel;
use faer::Mat;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};

/// Effect families, named as in the report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    JointCoupling,
    JointTranslationalFlexibility,
    JointOffset,
    SupportFlexibility,
    MemberStiffnessError,
    ShearDeformation,
    LoadScale,
    LoadError,
    SensorGain,
    SensorBias,
    SecondFlexibleJoint,
    /// A user-supplied effect.
    Custom,
}

impl Family {
    pub const ALL: [Family; 11] = [
        Family::JointCoupling,
        Family::JointTranslationalFlexibility,
        Family::JointOffset,
        Family::SupportFlexibility,
        Family::MemberStiffnessError,
        Family::ShearDeformation,
        Family::LoadScale,
        Family::LoadError,
        Family::SensorGain,
        Family::SensorBias,
        Family::SecondFlexibleJoint,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Family::JointCoupling => "joint_coupling",
            Family::JointTranslationalFlexibility => "joint_translational_flexibility",
            Family::JointOffset => "joint_offset",
            Family::SupportFlexibility => "support_flexibility",
            Family::MemberStiffnessError => "member_stiffness_error",
            Family::ShearDeformation => "shear_deformation",
            Family::LoadScale => "load_scale",
            Family::LoadError => "load_error",
            Family::SensorGain => "sensor_gain",
            Family::SensorBias => "sensor_bias",
            Family::SecondFlexibleJoint => "second_flexible_joint",
            Family::Custom => "custom",
        }
    }

    /// Prior standard deviation of each dimensionless parameter (the "physical prior").
    pub fn prior_scale(self) -> f64 {
        match self {
            Family::JointCoupling => 0.2,
            Family::JointTranslationalFlexibility => 0.05,
            Family::JointOffset => 0.05,
            Family::SupportFlexibility => 0.1,
            Family::MemberStiffnessError => 0.1,
            Family::ShearDeformation => 0.1,
            Family::LoadScale => 0.05,
            Family::LoadError => 0.05,
            Family::SensorGain => 0.05,
            Family::SensorBias => 1.0,
            Family::SecondFlexibleJoint => 0.1,
            Family::Custom => 1.0,
        }
    }
}

/// Where a candidate acts, in model terms (what [`super::transform`] needs to add it).
#[derive(Debug, Clone, PartialEq)]
pub enum Site {
    Global,
    Element(u64),
    Section(String),
    /// Joint index in the structure.
    Joint(usize),
    /// Joint index and branch element id.
    JointBranch(usize, u64),
    /// A node that is not a joint (for a second flexible joint).
    Node(u64),
    /// The supported node.
    Support(u64),
    /// Every support together (one common compliance factor: a test-rig compliance).
    AllSupports,
    /// Load-case index in the structure.
    Case(usize),
    Channel(DofLabel),
    /// Every channel of one kind together (rotations when true, translations when false).
    ChannelGroup(bool),
    /// A user effect: no model transformation, first-order only.
    Custom,
}

/// One candidate: a family at a location with its raw sensitivities (readings x q).
#[derive(Debug, Clone)]
pub struct Candidate {
    pub family: Family,
    pub site: Site,
    pub location: String,
    /// Nodes the candidate sits at (for localization and drawing).
    pub nodes: Vec<u64>,
    pub names: Vec<String>,
    /// dh/dd, one row per reading, unwhitened.
    pub C: Mat<f64>,
}

/// Per-element right-hand sides for one column: (global DOF, case) -> value.
type Rhs = Vec<(usize, usize, f64)>;
/// A structural candidate before solving: family, site, location, nodes, parameter names, columns.
type StructCol = (Family, Site, String, Vec<u64>, Vec<String>, Vec<Rhs>);
/// Per section: member-stiffness columns, shear columns, nodes.
type SectionCols = (Vec<Rhs>, Vec<Rhs>, Vec<u64>);

fn add_matrix_action(rhs: &mut Rhs, dofs: &[usize], B: &[Vec<f64>], U: &Mat<f64>, scale: f64) {
    // rhs -= scale * B u_e, for every case
    for c in 0..U.ncols() {
        for (a, &ga) in dofs.iter().enumerate() {
            let v: f64 = dofs.iter().enumerate().map(|(b, &gb)| B[a][b] * U[(gb, c)]).sum();
            if v != 0.0 {
                rhs.push((ga, c, -scale * v));
            }
        }
    }
}

fn mat12_rows(m: &Mat12) -> Vec<Vec<f64>> {
    m.iter().map(|r| r.to_vec()).collect()
}

/// Enumerate the whole library for the baseline.
#[allow(clippy::needless_range_loop)] // 12x12 element algebra reads best with indices
pub fn enumerate(b: &Baseline<'_>) -> Vec<Candidate> {
    let s = b.s;
    let U = &b.U;
    let mut struct_cols: Vec<StructCol> = vec![];
    let sections: HashMap<&str, &crate::frame::model::Section> =
        s.model.sections.iter().map(|x| (x.id.as_str(), x)).collect();
    let elem_section: HashMap<u64, &str> = s.model.elements.iter().map(|e| (e.id, e.section.as_str())).collect();

    // Member stiffness (EA, GJ, EIz', EIy') and shear (Φy', Φz') per member and per section.
    let part_names = ["EA", "GJ", "EIz", "EIy"];
    let mut by_section: BTreeMap<&str, SectionCols> = BTreeMap::new();
    for e in &s.elements {
        let sec = sections[elem_section[&e.id]];
        let parts = k_local_parts(sec, e.L);
        let shear = shear_derivatives(sec, e.L);
        let mut cols = vec![];
        for p in &parts {
            let mut rhs = vec![];
            add_matrix_action(&mut rhs, &e.dofs, &mat12_rows(&e.to_global(p)), U, 1.0);
            cols.push(rhs);
        }
        let mut scols = vec![];
        for d in &shear {
            let mut rhs = vec![];
            add_matrix_action(&mut rhs, &e.dofs, &mat12_rows(&e.to_global(d)), U, 1.0);
            scols.push(rhs);
        }
        let entry = by_section
            .entry(elem_section[&e.id])
            .or_insert_with(|| (vec![vec![]; 4], vec![vec![]; 2], vec![]));
        for (q, c) in cols.iter().enumerate() {
            entry.0[q].extend(c.iter().copied());
        }
        for (q, c) in scols.iter().enumerate() {
            entry.1[q].extend(c.iter().copied());
        }
        entry.2.extend(e.nodes);
        struct_cols.push((
            Family::MemberStiffnessError,
            Site::Element(e.id),
            format!("element {}", e.id),
            e.nodes.to_vec(),
            part_names.iter().map(|x| x.to_string()).collect(),
            cols,
        ));
        // Euler-Bernoulli members only have Φ = 0 as baseline; the derivative applies either way.
        struct_cols.push((
            Family::ShearDeformation,
            Site::Element(e.id),
            format!("element {}", e.id),
            e.nodes.to_vec(),
            vec!["phi_y".into(), "phi_z".into()],
            scols,
        ));
    }
    if s.elements.len() > 1 {
        for (sec, (cols, scols, mut nodes)) in by_section {
            nodes.sort_unstable();
            nodes.dedup();
            struct_cols.push((
                Family::MemberStiffnessError,
                Site::Section(sec.to_string()),
                format!("section {sec}"),
                nodes.clone(),
                part_names.iter().map(|x| x.to_string()).collect(),
                cols,
            ));
            struct_cols.push((
                Family::ShearDeformation,
                Site::Section(sec.to_string()),
                format!("section {sec}"),
                nodes,
                vec!["phi_y".into(), "phi_z".into()],
                scols,
            ));
        }
    }

    // Connection compliance at element end DOFs: joint translations and unmodelled joints.
    let end_compliance =
        |e: &crate::frame::assembly::ElementData, end: usize, dofs: std::ops::Range<usize>| -> Vec<Rhs> {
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
        };
    let elem_by_id: HashMap<u64, &crate::frame::assembly::ElementData> = s.elements.iter().map(|e| (e.id, e)).collect();
    let joint_nodes: Vec<u64> = s.joints.iter().map(|j| j.node).collect();
    for (ji, j) in s.joints.iter().enumerate() {
        // Translational flexibility and offsets of each branch end.
        let mut tcols = vec![];
        let mut tnames = vec![];
        for &bid in &j.branches {
            let e = elem_by_id[&bid];
            let end = if e.nodes[0] == j.node { 0 } else { 1 };
            let cols = end_compliance(e, end, 0..3);
            for (t, c) in cols.into_iter().enumerate() {
                tnames.push(format!("branch {bid} {}", ["x", "y", "z"][t]));
                tcols.push(c);
            }
            // Offset e of the branch end (rigid link), e = d L along global axis j.
            let mut ocols = vec![];
            for axis in 0..3 {
                let mut ex = [[0.0f64; 3]; 3]; // [e]x for unit axis
                let u = [
                    (axis == 0) as u8 as f64,
                    (axis == 1) as u8 as f64,
                    (axis == 2) as u8 as f64,
                ];
                ex[0][1] = -u[2];
                ex[0][2] = u[1];
                ex[1][0] = u[2];
                ex[1][2] = -u[0];
                ex[2][0] = -u[1];
                ex[2][1] = u[0];
                let mut dT = [[0.0f64; 12]; 12];
                for t in 0..3 {
                    for r in 0..3 {
                        dT[6 * end + t][6 * end + 3 + r] = -ex[t][r];
                    }
                }
                let mut B = vec![vec![0.0; 12]; 12];
                for a in 0..12 {
                    for bb in 0..12 {
                        let mut v = 0.0;
                        for m in 0..12 {
                            v += dT[m][a] * e.K[m][bb] + e.K[a][m] * dT[m][bb];
                        }
                        B[a][bb] = v;
                    }
                }
                let mut rhs = vec![];
                add_matrix_action(&mut rhs, &e.dofs, &B, U, e.L);
                ocols.push(rhs);
            }
            struct_cols.push((
                Family::JointOffset,
                Site::JointBranch(ji, bid),
                format!("joint {} branch {bid}", j.id),
                vec![j.node],
                vec!["ex".into(), "ey".into(), "ez".into()],
                ocols,
            ));
        }
        struct_cols.push((
            Family::JointTranslationalFlexibility,
            Site::Joint(ji),
            format!("joint {}", j.id),
            vec![j.node],
            tnames,
            tcols,
        ));
        // Coupling: the coupled model's terms between different rotation components.
        let n = j.branches.len();
        let cm = JointModel::new(&j.id, JointModelKind::Coupled, n, &[]).expect("n >= 2");
        let kref = {
            let red = j.model.reduced(&b.params[ji]);
            (0..red.nrows()).map(|i| red[(i, i)]).sum::<f64>() / red.nrows() as f64
        };
        let m = 3 * (n - 1);
        let mut ccols = vec![];
        let mut cnames = vec![];
        let mut p = 0;
        for i in 0..m {
            for jj in i..m {
                if i % 3 != jj % 3 {
                    let G = &cm.G[p];
                    let rows: Vec<Vec<f64>> = (0..3 * n).map(|a| (0..3 * n).map(|c| G[(a, c)]).collect()).collect();
                    let mut rhs = vec![];
                    add_matrix_action(&mut rhs, &j.dofs, &rows, U, kref);
                    ccols.push(rhs);
                    cnames.push(cm.names[p].clone());
                }
                p += 1;
            }
        }
        struct_cols.push((
            Family::JointCoupling,
            Site::Joint(ji),
            format!("joint {}", j.id),
            vec![j.node],
            cnames,
            ccols,
        ));
    }
    // Unmodelled flexible joint at any other node joining two or more members.
    let mut at_node: BTreeMap<u64, Vec<(&crate::frame::assembly::ElementData, usize)>> = BTreeMap::new();
    for e in &s.elements {
        for (end, &nd) in e.nodes.iter().enumerate() {
            at_node.entry(nd).or_default().push((e, end));
        }
    }
    for (&nd, list) in &at_node {
        if list.len() < 2 || joint_nodes.contains(&nd) {
            continue;
        }
        let mut cols = vec![];
        let mut names = vec![];
        for (e, end) in list {
            for (r, c) in end_compliance(e, *end, 3..6).into_iter().enumerate() {
                names.push(format!("element {} r{}", e.id, ["x", "y", "z"][r]));
                cols.push(c);
            }
        }
        struct_cols.push((
            Family::SecondFlexibleJoint,
            Site::Node(nd),
            format!("node {nd}"),
            vec![nd],
            names,
            cols,
        ));
    }
    // Supports: compliance c at each fixed DOF (c = d / K_gg).
    let mut fixed_by_node: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
    for g in 0..s.n_dofs() {
        if s.fixed[g] {
            fixed_by_node.entry(s.labels[g].node).or_default().push(g);
        }
    }
    let mut all_supports: Vec<Rhs> = vec![vec![]];
    let mut supported = vec![];
    for (nd, gs) in &fixed_by_node {
        let mut cols = vec![];
        let mut names = vec![];
        for &g in gs {
            let mut kgg = 0.0;
            let mut col: Vec<(usize, f64)> = vec![];
            for e in &s.elements {
                if let Some(a) = e.dofs.iter().position(|&d| d == g) {
                    kgg += e.K[a][a];
                    for m in 0..12 {
                        col.push((e.dofs[m], e.K[m][a]));
                    }
                }
            }
            if kgg <= 0.0 {
                continue;
            }
            let mut rhs = vec![];
            for c in 0..U.ncols() {
                let R = b.reactions[(g, c)];
                for &(gm, v) in &col {
                    rhs.push((gm, c, v * R / kgg));
                }
            }
            names.push(s.labels[g].dof.name().to_string());
            all_supports[0].extend(rhs.iter().copied());
            cols.push(rhs);
        }
        if !cols.is_empty() {
            supported.push(*nd);
            struct_cols.push((
                Family::SupportFlexibility,
                Site::Support(*nd),
                format!("support node {nd}"),
                vec![*nd],
                names,
                cols,
            ));
        }
    }
    if supported.len() > 1 {
        // One dimensionless compliance c for every fixed DOF (c / K_gg each).
        struct_cols.push((
            Family::SupportFlexibility,
            Site::AllSupports,
            "all supports".into(),
            supported,
            vec!["scale".into()],
            all_supports,
        ));
    }

    let mut out: Vec<Candidate> = struct_cols
        .into_iter()
        .map(|(family, site, location, nodes, names, cols)| Candidate {
            family,
            site,
            location,
            nodes,
            names,
            C: b.solve_columns(&cols),
        })
        .collect();

    // Direct effects on h.
    let n = b.h.len();
    out.push(Candidate {
        family: Family::LoadScale,
        site: Site::Global,
        location: "global".into(),
        nodes: vec![],
        names: vec!["scale".into()],
        C: Mat::from_fn(n, 1, |i, _| b.h[i]),
    });
    let mut cases: Vec<usize> = b.reading_case.clone();
    cases.sort_unstable();
    cases.dedup();
    for &c in &cases {
        out.push(Candidate {
            family: Family::LoadError,
            site: Site::Case(c),
            location: format!("case {}", s.case_names[c]),
            nodes: vec![],
            names: vec!["scale".into()],
            C: Mat::from_fn(n, 1, |i, _| if b.reading_case[i] == c { b.h[i] } else { 0.0 }),
        });
    }
    let mut channels: BTreeMap<DofLabel, Vec<usize>> = BTreeMap::new();
    for (i, r) in b.problem.readings.iter().enumerate() {
        channels.entry(r.label).or_default().push(i);
    }
    for (label, idx) in &channels {
        let sig = (idx.iter().map(|&i| b.sigma[i] * b.sigma[i]).sum::<f64>() / idx.len() as f64).sqrt();
        out.push(Candidate {
            family: Family::SensorGain,
            site: Site::Channel(*label),
            location: format!("sensor {label}"),
            nodes: vec![label.node],
            names: vec!["gain".into()],
            C: Mat::from_fn(n, 1, |i, _| if idx.contains(&i) { b.h[i] } else { 0.0 }),
        });
        out.push(Candidate {
            family: Family::SensorBias,
            site: Site::Channel(*label),
            location: format!("sensor {label}"),
            nodes: vec![label.node],
            names: vec!["bias_in_sigma".into()],
            C: Mat::from_fn(n, 1, |i, _| if idx.contains(&i) { sig } else { 0.0 }),
        });
    }
    // Gain of every rotation (or every translation) channel together: one instrument type.
    for rot in [true, false] {
        let idx: Vec<usize> = (0..n)
            .filter(|&i| b.problem.readings[i].label.dof.is_rotation() == rot)
            .collect();
        let nch = channels.keys().filter(|l| l.dof.is_rotation() == rot).count();
        if nch > 1 {
            out.push(Candidate {
                family: Family::SensorGain,
                site: Site::ChannelGroup(rot),
                location: format!("all {} sensors", if rot { "rotation" } else { "translation" }),
                nodes: vec![],
                names: vec!["gain".into()],
                C: Mat::from_fn(n, 1, |i, _| if idx.contains(&i) { b.h[i] } else { 0.0 }),
            });
        }
    }
    out
}
