//! What the report page draws (`flexjoint.report`, docs/diagnosis.md, "The report page"),
//! computed here so that the page does no numerics of its own: the localization statistic of
//! every member, the adopted effects' places in the model, the joint parameters' flags and the
//! deflected shapes at the baseline estimate and on the adapted model.

use super::adapt::Adoption;
use super::baseline::Baseline;
use super::candidates::Library;
use super::effects::{Family, Site};
use super::screen::Screening;
use super::transform::Effect;
use crate::analysis::solve;
use crate::frame::model::{Dof, DofLabel, Model};
use crate::frame::Structure;
use crate::identify::Estimate;
use serde::Serialize;
use std::collections::BTreeMap;

/// Node-cases (nodes x load cases) above which the deflected shapes are not written (the
/// report would grow by ~50 bytes per node-case and side; `shapes_omitted` says so).
pub const MAX_SHAPE_NODE_CASES: usize = 200_000;

/// One member and its localization statistic: the screening's score statistic of a stiffness
/// error of that member (`member_stiffness_error` at it), with its calibrated p.
#[derive(Debug, Clone, Serialize)]
pub struct MemberStat {
    /// The member's element id.
    pub element: u64,
    /// Its end nodes.
    pub nodes: [u64; 2],
    /// Null where the member's candidate was not screened (left out by `min_sensitivity`,
    /// not testable, or that family not in the library).
    pub statistic: Option<f64>,
    /// Rank of the member's score test; None where not screened.
    pub rank: Option<usize>,
    /// Calibrated p of the member's score test; None where not screened.
    pub p_value: Option<f64>,
}

/// Where an adopted effect sits in the model, in the terms the drawing needs.
#[derive(Debug, Clone, Serialize)]
pub struct AdoptedSite {
    /// As `verdict.adopted` names it.
    pub label: String,
    /// Family name of the adopted effect.
    pub effect: &'static str,
    /// "element", "section", "joint", "branch", "node", "support", "supports", "case",
    /// "sensor", "sensors" or "global".
    pub kind: &'static str,
    /// Members to highlight (an element, a section's members, a joint branch).
    pub elements: Vec<u64>,
    /// Nodes to mark (a joint, a support, a node, a sensor's node).
    pub nodes: Vec<u64>,
    /// The load case, for a load error.
    pub case: Option<String>,
    /// The sensor channel, for a gain or bias (`node 3 rz`, or "all rotation channels").
    pub sensor: Option<String>,
}

/// Translations of every node (`View::nodes` order) in one load case, at the baseline
/// estimate and on the adapted model (null when nothing was adopted or it could not be solved).
#[derive(Debug, Clone, Serialize)]
pub struct Shape {
    /// The load case.
    pub case: String,
    /// Node translations (m) at the baseline estimate, one [ux, uy, uz] per node.
    pub before: Vec<[f64; 3]>,
    /// Node translations (m) on the adapted model; None when nothing was adopted or it could not be
    /// solved.
    pub after: Option<Vec<[f64; 3]>>,
}

/// A joint's place, for its marker.
#[derive(Debug, Clone, Serialize)]
pub struct JointMark {
    /// The joint's id.
    pub id: String,
    /// The joint's node.
    pub node: u64,
}

/// The loads of one load case, as the diagnosed model has them.
#[derive(Debug, Clone, Serialize)]
pub struct CaseLoads {
    /// The load case's name.
    pub case: String,
    /// Its loads.
    pub loads: Vec<crate::frame::model::Load>,
}

/// What the report page draws ([`super::report::Report::view`]).
#[derive(Debug, Clone, Serialize)]
pub struct View {
    /// Each member with its localization statistic.
    pub members: Vec<MemberStat>,
    /// Where each adopted effect sits, in adoption order.
    pub adopted: Vec<AdoptedSite>,
    /// Node ids, the order of every shape's rows and of `xyz`.
    pub nodes: Vec<u64>,
    /// The diagnosed model's geometry and marks: node coordinates, joints, supported nodes and
    /// the loads of every case.
    pub xyz: Vec<[f64; 3]>,
    /// The joints, for their markers.
    pub joints: Vec<JointMark>,
    /// The supported nodes.
    pub supports: Vec<u64>,
    /// The loads of every load case.
    pub loads: Vec<CaseLoads>,
    /// The deflected shapes, one per load case (empty when omitted: `shapes_omitted`).
    pub shapes: Vec<Shape>,
    /// Why `shapes` is empty, when it is.
    pub shapes_omitted: Option<String>,
}

/// Flags of each joint parameter of `est`, by name: `at_bound`, `poorly_determined`,
/// `not_determined` (empty list for a well-determined interior estimate).
pub fn joint_flags(est: &Estimate) -> BTreeMap<String, Vec<&'static str>> {
    est.names
        .iter()
        .enumerate()
        .map(|(i, nm)| {
            let mut f = vec![];
            for (flag, set) in [
                ("at_bound", &est.at_bound),
                ("poorly_determined", &est.poorly_determined),
                ("not_determined", &est.not_determined),
            ] {
                if set.contains(&i) {
                    f.push(flag);
                }
            }
            (nm.clone(), f)
        })
        .collect()
}

fn site(s: &Structure, model: &Model, e: &Effect) -> AdoptedSite {
    let none = |kind| (kind, vec![], e.nodes(), None, None);
    let (kind, elements, nodes, case, sensor) = match &e.site {
        Site::Global => none("global"),
        Site::Element(id) => ("element", vec![*id], e.nodes(), None, None),
        Site::Section(sec) => (
            "section",
            model
                .elements
                .iter()
                .filter(|x| &x.section == sec)
                .map(|x| x.id)
                .collect(),
            e.nodes(),
            None,
            None,
        ),
        Site::Joint(j) => ("joint", vec![], vec![s.joints[*j].node], None, None),
        Site::JointBranch(j, b) => ("branch", vec![*b], vec![s.joints[*j].node], None, None),
        Site::Node(_) => none("node"),
        Site::Support(_) => none("support"),
        Site::AllSupports => none("supports"),
        Site::Case(c) => ("case", vec![], vec![], Some(s.case_names[*c].clone()), None),
        Site::Channel(l) => ("sensor", vec![], vec![l.node], None, Some(l.to_string())),
        Site::ChannelGroup(rot) => (
            "sensors",
            vec![],
            vec![],
            None,
            Some(
                if *rot {
                    "all rotation channels"
                } else {
                    "all translation channels"
                }
                .to_string(),
            ),
        ),
        Site::Custom => none("global"),
    };
    AdoptedSite {
        label: e.label(),
        effect: e.family.name(),
        kind,
        elements,
        nodes,
        case,
        sensor,
    }
}

/// Node translations (rows in `nodes` order) of every load case of `s` from its displacements.
fn translations(s: &Structure, nodes: &[u64], U: &faer::Mat<f64>) -> Vec<(String, Vec<[f64; 3]>)> {
    let dofs: Vec<[Option<usize>; 3]> = nodes
        .iter()
        .map(|&n| {
            [Dof::Ux, Dof::Uy, Dof::Uz].map(|dof| {
                s.dof_of(
                    "view",
                    &DofLabel {
                        node: n,
                        branch: None,
                        dof,
                    },
                )
                .ok()
            })
        })
        .collect();
    s.case_names
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let rows = dofs.iter().map(|d| d.map(|g| g.map_or(0.0, |g| U[(g, c)]))).collect();
            (name.clone(), rows)
        })
        .collect()
}

/// The report page's [`View`] of a diagnosis: member statistics from the screening, the adopted
/// effects' sites, the model's geometry and marks, and the deflected shapes at the baseline and on
/// the adapted model (omitted past [`MAX_SHAPE_NODE_CASES`]).
pub fn view(b: &Baseline<'_>, lib: &Library, scr: &Screening, pool: &[Effect], adoption: &Adoption) -> View {
    let s = b.s;
    let model = &s.model;
    let mut by_element: BTreeMap<u64, usize> = BTreeMap::new();
    for (i, c) in lib.cands.iter().enumerate() {
        if let (Family::MemberStiffnessError, Site::Element(id)) = (c.family, &c.site) {
            by_element.insert(*id, i);
        }
    }
    let members = model
        .elements
        .iter()
        .map(|e| {
            // The screening's rows are the library's candidates, in order.
            let hit = by_element.get(&e.id).and_then(|&i| scr.scored.get(i).map(|x| (i, x)));
            let (statistic, rank, p_value) = match hit {
                Some((i, x)) if x.statistic.is_finite() && x.rank > 0 => (
                    Some(x.statistic),
                    Some(x.rank),
                    scr.calib.get(i).copied().filter(|p| p.is_finite()),
                ),
                _ => (None, None, None),
            };
            MemberStat {
                element: e.id,
                nodes: e.nodes,
                statistic,
                rank,
                p_value,
            }
        })
        .collect();
    let adopted = adoption
        .adopted
        .iter()
        .map(|&(pi, _)| site(s, model, &pool[pi]))
        .collect();
    let nodes: Vec<u64> = model.nodes.iter().map(|n| n.id).collect();
    let mut out = View {
        members,
        adopted,
        xyz: model.nodes.iter().map(|n| n.xyz).collect(),
        joints: model
            .joints
            .iter()
            .map(|j| JointMark {
                id: j.id.clone(),
                node: j.node,
            })
            .collect(),
        supports: model.supports.iter().map(|x| x.node).collect(),
        loads: model
            .load_cases
            .iter()
            .map(|c| CaseLoads {
                case: c.name.clone(),
                loads: c.loads.clone(),
            })
            .collect(),
        nodes,
        shapes: vec![],
        shapes_omitted: None,
    };
    let nodes = &out.nodes;
    let node_cases = nodes.len() * s.n_cases();
    if node_cases > MAX_SHAPE_NODE_CASES {
        return View {
            shapes_omitted: Some(format!(
                "{node_cases} node-cases, above {MAX_SHAPE_NODE_CASES}: the deflected shapes are not written"
            )),
            ..out
        };
    }
    let before = translations(s, nodes, &b.U);
    let after = adoption.fits.last().and_then(|f| {
        let mut s2 = Structure::build(&f.model).ok()?;
        s2.solver = s.solver.clone();
        let sol = solve(&s2, &s2.nominal_parameters()).ok()?;
        Some(translations(&s2, nodes, &sol.U))
    });
    out.shapes = before
        .into_iter()
        .map(|(case, rows)| Shape {
            after: after
                .as_ref()
                .and_then(|a| a.iter().find(|(c, _)| *c == case).map(|(_, r)| r.clone())),
            case,
            before: rows,
        })
        .collect();
    out
}
