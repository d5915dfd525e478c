//! The screening's first-order columns (`diagnose::candidates`, dh/dd at the baseline) are
//! the derivatives of the exact model changes the adaptation refits (`diagnose::transform`):
//! each column against central differences of the exact response of the transformed model,
//! joint parameters held at the baseline estimate. A column that is not the derivative of its
//! own model change makes the score test understate (or overstate) that effect.
//!
//! On the paper's cube with loads at the joint's branch ends as well as away from it: a rigid
//! offset of a branch end moves the rigid link, the flexible length and the member's axes
//! at once (an offset along the branch axis shortens it, one across it turns it), and the
//! member factors scale EA, GJ and the two bending stiffnesses.

mod common;

use flexjoint::analysis::solve;
use flexjoint::diagnose::baseline::Baseline;
use flexjoint::diagnose::candidates::enumerate;
use flexjoint::diagnose::effects::{Candidate, Family};
use flexjoint::diagnose::transform::Effect;
use flexjoint::examples;
use flexjoint::frame::model::Model;
use flexjoint::io::Reading;
use flexjoint::Structure;

/// Predicted readings of `m` with its joints at `params`.
fn predict(m: &Model, params: &[Vec<f64>], readings: &[Reading]) -> Vec<f64> {
    let s = Structure::build(m).unwrap();
    let sol = solve(&s, params).unwrap();
    readings
        .iter()
        .map(|r| {
            let c = s.model().load_cases.iter().position(|lc| lc.name == r.case).unwrap();
            sol.U[(s.dof_of("reading", &r.label).unwrap(), c)]
        })
        .collect()
}

/// Largest |C - FD| over a column, relative to the column's largest entry; the differences
/// rounding, ε_mach |h| / ε, is allowed on top (an axial or torsional column can be 1e-5 of
/// the response it perturbs).
fn column_error(base: &Model, params: &[Vec<f64>], e: &Effect, c: &Candidate, readings: &[Reading]) -> f64 {
    let eps = 1e-6;
    let mut worst: f64 = 0.0;
    for q in 0..e.n_params() {
        let at = |t: f64| {
            let mut th = vec![0.0; e.n_params()];
            th[q] = t;
            let mut m = base.clone();
            e.apply(&mut m, &th).unwrap();
            predict(&m, params, readings)
        };
        let (hp, hm) = (at(eps), at(-eps));
        let fd: Vec<f64> = hp.iter().zip(&hm).map(|(a, b)| (a - b) / (2.0 * eps)).collect();
        let scale = (0..fd.len()).map(|i| c.C[(i, q)].abs()).fold(0.0, f64::max);
        assert!(scale > 0.0, "{} at {}: column {q} is zero", c.family.name(), c.location);
        let h_max = hp.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let err = (0..fd.len()).map(|i| (c.C[(i, q)] - fd[i]).abs()).fold(0.0, f64::max);
        worst = worst.max((err - 1e3 * f64::EPSILON * h_max / eps).max(0.0) / scale);
    }
    worst
}

/// The cube's `away` readings (6 cases, seed 1), the baseline fitted to them, and the model
/// with its joints at the baseline estimate (the model every exact change starts from).
fn fitted(s: &Structure) -> (flexjoint::simulate::Simulated, Baseline<'_>, Model) {
    let sens = s.sensor_set("away").unwrap();
    let sim = common::readings(s, &sens, 1, Some(6));
    let b = Baseline::fit(s, &sim.readings, Some(sim.V_m.clone()), None).unwrap();
    let mut base = s.model().clone();
    for (j, p) in base.joints.iter_mut().zip(&b.params) {
        j.parameters = p.clone();
    }
    (sim, b, base)
}

#[test]
fn first_order_columns_are_the_derivatives_of_the_model_changes() {
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let (sim, b, base) = fitted(&s);
    let mut checked = std::collections::BTreeMap::<&str, usize>::new();
    let mut cands = vec![];
    enumerate(&b, &mut |c| cands.push(c));
    for c in cands {
        if !matches!(c.family, Family::JointOffset | Family::MemberStiffnessError) {
            continue;
        }
        // θ = 0 is the baseline; the size only sets the start of a refit.
        let e = Effect::prepare(&c, &vec![0.0; c.names.len()], &s, &[]).unwrap();
        let err = column_error(&base, &b.params, &e, &c, &sim.readings);
        assert!(
            err < 1e-5,
            "{} at {}: first-order column off by {err:e} of its size",
            c.family.name(),
            c.location
        );
        *checked.entry(c.family.name()).or_default() += 1;
    }
    // Every branch of the cube's joint, and every member and section.
    assert_eq!(checked.get("joint_offset"), Some(&3), "{checked:?}");
    assert!(
        checked.get("member_stiffness_error").is_some_and(|&n| n >= 12),
        "{checked:?}"
    );
}

/// The second joint's tied columns (`one_sided::per_plane`) are the derivatives of its exact
/// model change (`transform`: one spring per plane shared by every pair of members) with
/// respect to the physical end compliance φ = 1/(n k) of each plane, at φ = 0 (the rigid
/// node of the baseline): h(φ on plane t) − h(φ/1000 on every plane), over the difference.
/// The tie is a physical claim (equal pair springs k among n members act as end springs n·k);
/// weighting the members' columns by the wrong power of their end stiffness fails it.
#[test]
fn the_second_joints_tied_columns_are_the_derivatives_of_its_model_change() {
    use faer::Mat;
    use flexjoint::diagnose::one_sided::{end_stiffness, per_plane};
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let (sim, b, base) = fitted(&s);
    let mut cands = vec![];
    enumerate(&b, &mut |c| cands.push(c));
    let mut checked = 0;
    for c in cands.iter().filter(|c| c.family == Family::SecondFlexibleJoint) {
        let flexjoint::diagnose::effects::Site::Node(nd) = c.site else {
            unreachable!()
        };
        // A moment loaded at the node goes to its first member in the exact change
        // (`Effect::apply`) where the screening loads the star's centre: the two differ at
        // first order there (noted in docs/diagnosis.md). The tie is checked at the unloaded
        // nodes. (Clamped nodes are not offered: `candidates` leaves them to the supports.)
        let loaded = s
            .model()
            .load_cases
            .iter()
            .any(|lc| lc.loads.iter().any(|l| l.node == nd));
        if loaded {
            continue;
        }
        let k_end = end_stiffness(&s, nd);
        let n_members = k_end.len() / 3;
        let tied = per_plane(&c.C, &k_end);
        let e = Effect::prepare(c, &vec![0.0; c.names.len()], &s, &[]).unwrap();
        let k_ref = k_end.iter().sum::<f64>() / k_end.len() as f64;
        // φ small against the members' own compliance 1/K_ii: the first-order regime.
        // (1e-4: its first-order error is 7e-5 of the column; 1e-6 drowns in the round-off of
        // springs 1e8 times the members' stiffness.)
        let phi = 1e-4 / k_ref;
        let floor = phi * 1e-2;
        let h_at = |phis: [f64; 3]| {
            // spring k = ref · exp(θ) = 1 / (n φ); ref is the physical value at θ = 0.
            let theta: Vec<f64> = (0..3)
                .map(|p| (1.0 / (n_members as f64 * phis[p]) / e.physical(&[0.0; 3])[p].1).ln())
                .collect();
            let mut m = base.clone();
            e.apply(&mut m, &theta).unwrap();
            let mut readings = sim.readings.clone();
            e.relabel(&mut readings, &m);
            let params: Vec<Vec<f64>> = m.joints.iter().map(|j| j.parameters.clone()).collect();
            predict(&m, &params, &readings)
        };
        // The other planes held at a tiny common φ in both runs, so their share cancels.
        let hb = h_at([floor; 3]);
        for t in 0..3 {
            let mut phis = [floor; 3];
            phis[t] = phi;
            let h = h_at(phis);
            let fd = Mat::<f64>::from_fn(h.len(), 1, |i, _| (h[i] - hb[i]) / (phi - floor));
            let col = tied.col(t);
            // A rotation read at the node itself is the star centre's in the screening and
            // the first member's in the changed model (`Effect::relabel`): not compared.
            let compared: Vec<usize> = (0..h.len())
                .filter(|&i| !(sim.readings[i].label.node == nd && sim.readings[i].label.dof.is_rotation()))
                .collect();
            let scale = compared.iter().map(|&i| col[i].abs()).fold(0.0, f64::max);
            let err = compared
                .iter()
                .map(|&i| (col[i] - fd[(i, 0)]).abs())
                .fold(0.0, f64::max)
                / scale;
            assert!(
                err < 5e-4,
                "second joint at node {nd}, plane {t}: tied column off by {err:e}"
            );
        }
        checked += 1;
    }
    // The cube's free, unloaded corners: nodes 2, 4 and 5.
    assert_eq!(checked, 3, "{checked} second-joint sites checked");
}
