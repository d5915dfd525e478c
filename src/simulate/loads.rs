//! Load layouts for simulated tests (paper section VI: "the loads consist of forces and/or
//! moments that are applied to the nodes corresponding to the ends of the beams that are
//! attached to the joint"; Fig. 6's text: loads "applied at the joint" and "away from the
//! joint").

use super::SimulateError;
use crate::frame::model::{Dof, Load, LoadCase, Model};
use rand::{Rng, SeedableRng};

/// Where the seeded loads of [`joint_load_cases`] act.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Layout {
    /// At the joint: the three forces at the joint node and the three moments on each
    /// branch end (the branch-end rotation DOFs the joint springs connect).
    AtJoint,
    /// Away from the joint: all six DOFs of the far-end node of each branch member.
    Away,
    /// Both of the above: the two ends of every member attached to the joint.
    Both,
}

impl Layout {
    /// The layouts' names, in the order of the variants.
    pub const NAMES: [&'static str; 3] = ["at_joint", "away", "both"];

    /// The layout's name (`at_joint`, `away`, `both`).
    pub fn name(self) -> &'static str {
        match self {
            Layout::AtJoint => "at_joint",
            Layout::Away => "away",
            Layout::Both => "both",
        }
    }

    /// The layout named `s`, else [`SimulateError::UnknownLayout`].
    ///
    /// # Errors
    ///
    /// [`SimulateError::UnknownLayout`] for any other name.
    pub fn parse(s: &str) -> Result<Layout, SimulateError> {
        match s {
            "at_joint" => Ok(Layout::AtJoint),
            "away" => Ok(Layout::Away),
            "both" => Ok(Layout::Both),
            _ => Err(SimulateError::UnknownLayout { name: s.to_string() }),
        }
    }
}

/// One load point: (node, branch end or None, the DOFs loaded there).
type LoadPoint = (u64, Option<u64>, Vec<Dof>);

/// The load points of `layout` for joint `joint` of `model`. Far ends come in branch order.
fn load_points(model: &Model, joint: &str, layout: Layout) -> Result<Vec<LoadPoint>, SimulateError> {
    let spec = model
        .joints
        .iter()
        .find(|j| j.id == joint)
        .ok_or_else(|| SimulateError::UnknownJoint {
            joint: joint.to_string(),
        })?;
    let mut points = vec![];
    if layout != Layout::Away {
        points.push((spec.node, None, Dof::ALL[..3].to_vec()));
        for &b in &spec.branches {
            points.push((spec.node, Some(b), Dof::ALL[3..].to_vec()));
        }
    }
    if layout != Layout::AtJoint {
        for &b in &spec.branches {
            let e = model
                .elements
                .iter()
                .find(|e| e.id == b)
                .ok_or(SimulateError::UnknownBranch {
                    joint: joint.to_string(),
                    element: b,
                })?;
            let far = if e.nodes[0] == spec.node {
                e.nodes[1]
            } else {
                e.nodes[0]
            };
            points.push((far, None, Dof::ALL.to_vec()));
        }
    }
    Ok(points)
}

/// The seeded load cases of one of section VI's layouts, as [`with_load_layout`] writes them
/// ([`joint_load_cases`] for the loads themselves).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct LoadLayout {
    /// Where the loads act.
    pub layout: Layout,
    /// The number of load cases (20: section VI's count for the cube).
    pub cases: usize,
    /// The joint the layout is for; None: the model's one joint.
    pub joint: Option<String>,
    /// Bound of each force component, N (100).
    pub force: f64,
    /// Bound of each moment component, N·m (10).
    pub moment: f64,
    /// Seed of the loads (1).
    pub seed: u64,
}

impl LoadLayout {
    /// `layout` with the defaults: 20 cases, the model's one joint, forces within ±100 N,
    /// moments within ±10 N·m, seed 1.
    pub fn new(layout: Layout) -> Self {
        LoadLayout {
            layout,
            cases: 20,
            joint: None,
            force: 100.0,
            moment: 10.0,
            seed: 1,
        }
    }
}

/// A copy of `model` whose load cases are those of `l` instead of its own.
///
/// # Errors
///
/// [`SimulateError::JointRequired`] when `l.joint` is None and the model has not exactly one
/// joint, and the errors of [`joint_load_cases`].
pub fn with_load_layout(model: &Model, l: &LoadLayout) -> Result<Model, SimulateError> {
    let joint = match (&l.joint, model.joints.as_slice()) {
        (Some(j), _) => j.clone(),
        (None, [j]) => j.id.clone(),
        (None, js) => return Err(SimulateError::JointRequired { joints: js.len() }),
    };
    let mut m = model.clone();
    m.load_cases = joint_load_cases(model, &joint, l.layout, l.cases, l.force, l.moment, l.seed)?;
    Ok(m)
}

/// The most load cases [`joint_load_cases`] writes: a static test has a few dozen, and every
/// case is a right-hand side of every solve after it (a column of n_dofs doubles).
pub const MAX_LOAD_CASES: usize = 10_000;

/// `n` seeded load cases (`case01`, ...) of independent uniform loads, forces in
/// [−`force`, `force`] N and moments in [−`moment`, `moment`] N·m, at the load points of
/// `layout` for joint `joint`.
///
/// # Errors
///
/// - [`SimulateError::BadOption`] when `force` or `moment` is not finite and positive, or
///   `n` is 0 or above [`MAX_LOAD_CASES`].
/// - [`SimulateError::UnknownJoint`] when `model` has no joint `joint`, and
///   [`SimulateError::UnknownBranch`] when one of its branches is not an element of `model`
///   (`Layout::AtJoint` does not look at the branches).
pub fn joint_load_cases(
    model: &Model,
    joint: &str,
    layout: Layout,
    n: usize,
    force: f64,
    moment: f64,
    seed: u64,
) -> Result<Vec<LoadCase>, SimulateError> {
    for (name, v) in [("force", force), ("moment", moment)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(SimulateError::BadOption {
                name,
                value: v,
                why: "must be finite and > 0",
            });
        }
    }
    if n == 0 || n > MAX_LOAD_CASES {
        return Err(SimulateError::BadOption {
            name: "cases",
            value: n as f64,
            why: "must be from 1 to 10000 (MAX_LOAD_CASES)",
        });
    }
    let points = load_points(model, joint, layout)?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    Ok((0..n)
        .map(|c| LoadCase {
            name: format!("case{:02}", c + 1),
            loads: points
                .iter()
                .flat_map(|(node, branch, dofs)| dofs.iter().map(move |&dof| (*node, *branch, dof)))
                .map(|(node, branch, dof)| {
                    let s = if dof.is_rotation() { moment } else { force };
                    Load {
                        node,
                        branch,
                        dof,
                        value: rng.random_range(-s..s),
                    }
                })
                .collect(),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_load_layout_defaults_to_the_models_one_joint_and_names_a_missing_choice() {
        let cube = crate::examples::cube::cube();
        let m = with_load_layout(&cube, &LoadLayout::new(Layout::Away)).unwrap();
        assert_eq!(
            m.load_cases,
            joint_load_cases(&cube, "J7", Layout::Away, 20, 100.0, 10.0, 1).unwrap()
        );
        let two = crate::examples::lattice::lattice(5, 5, 5, 2);
        assert_eq!(two.joints.len(), 2);
        let e = with_load_layout(&two, &LoadLayout::new(Layout::Both)).unwrap_err();
        assert!(matches!(e, SimulateError::JointRequired { joints: 2 }), "{e:?}");
        let named = LoadLayout {
            joint: Some(two.joints[1].id.clone()),
            cases: 3,
            ..LoadLayout::new(Layout::Both)
        };
        assert_eq!(with_load_layout(&two, &named).unwrap().load_cases.len(), 3);
    }

    #[test]
    fn layouts_load_the_paper_points_of_the_cube() {
        let m = crate::examples::cube::cube();
        let count = |l: Layout| -> Vec<(u64, Option<u64>, usize)> {
            load_points(&m, "J7", l)
                .unwrap()
                .into_iter()
                .map(|(n, b, d)| (n, b, d.len()))
                .collect()
        };
        assert_eq!(
            count(Layout::AtJoint),
            vec![(7, None, 3), (7, Some(6), 3), (7, Some(7), 3), (7, Some(11), 3)]
        );
        assert_eq!(count(Layout::Away), vec![(6, None, 6), (8, None, 6), (3, None, 6)]);
        assert_eq!(count(Layout::Both).len(), 7);
        let cases = joint_load_cases(&m, "J7", Layout::Both, 4, 100.0, 10.0, 3).unwrap();
        assert_eq!(cases.len(), 4);
        assert_eq!(cases[0].loads.len(), 12 + 18);
        assert!(cases
            .iter()
            .flat_map(|c| &c.loads)
            .all(|l| l.value.abs() < if l.dof.is_rotation() { 10.0 } else { 100.0 }));
        assert!(matches!(
            load_points(&m, "nope", Layout::Away),
            Err(SimulateError::UnknownJoint { .. })
        ));
        assert!(matches!(Layout::parse("far"), Err(SimulateError::UnknownLayout { .. })));
    }
}
