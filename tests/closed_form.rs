//! Closed-form checks of the 12-DOF element through the whole pipeline (model -> solve):
//! cantilever tip deflection and rotation about both local axes, with and without shear
//! (Timoshenko: δ = PL³/3EI + PL/(G As)); axial PL/EA; torsion TL/GJ; a skewed element
//! through its orientation vector; a section with a product of inertia.
#![allow(non_snake_case)]

use flexjoint::analysis::solve;
use flexjoint::frame::model::*;
use flexjoint::Structure;

const E: f64 = 210e9;
const G: f64 = 81e9;
const L: f64 = 1.7;

fn section(Asy: Option<f64>, Asz: Option<f64>, Iyz: f64) -> Section {
    Section {
        id: "s".into(),
        E,
        G,
        A: 3e-3,
        Iy: 4e-6,
        Iz: 9e-6,
        Iyz,
        J: 2e-6,
        Asy,
        Asz,
    }
}

/// Cantilever from the origin to `tip`, clamped at node 1, loads at node 2.
fn cantilever(sec: Section, tip: [f64; 3], vecxz: [f64; 3], loads: &[(Dof, f64)]) -> Vec<f64> {
    let mut m = Model::new("cantilever");
    m.nodes = vec![Node { id: 1, xyz: [0.0; 3] }, Node { id: 2, xyz: tip }];
    m.sections = vec![sec];
    m.elements = vec![Element {
        id: 1,
        nodes: [1, 2],
        section: "s".into(),
        orientation: Some(vecxz),
    }];
    m.supports = vec![Support {
        node: 1,
        fixed: Dof::ALL.to_vec(),
        springs: vec![],
    }];
    m.load_cases = vec![LoadCase {
        name: "P".into(),
        loads: loads
            .iter()
            .map(|&(dof, value)| Load {
                node: 2,
                branch: None,
                dof,
                value,
            })
            .collect(),
    }];
    let s = Structure::build(&m).unwrap();
    let sol = solve(&s, &[]).unwrap();
    (0..6)
        .map(|d| {
            sol.U[(
                s.dof_of(
                    "t",
                    &DofLabel {
                        node: 2,
                        branch: None,
                        dof: Dof::ALL[d],
                    },
                )
                .unwrap(),
                0,
            )]
        })
        .collect()
}

fn close(a: f64, b: f64, rel: f64) {
    assert!((a - b).abs() <= rel * b.abs(), "{a} vs {b}");
}

#[test]
fn bending_about_both_axes_euler_bernoulli() {
    let s = section(None, None, 0.0);
    let P = 1234.0;
    // Element along x, vecxz = Z: local y = global Y, local z = global Z.
    let u = cantilever(s.clone(), [L, 0.0, 0.0], [0.0, 0.0, 1.0], &[(Dof::Uy, P)]);
    close(u[1], P * L.powi(3) / (3.0 * E * s.Iz), 1e-10);
    close(u[5], P * L * L / (2.0 * E * s.Iz), 1e-10);
    let u = cantilever(s.clone(), [L, 0.0, 0.0], [0.0, 0.0, 1.0], &[(Dof::Uz, P)]);
    close(u[2], P * L.powi(3) / (3.0 * E * s.Iy), 1e-10);
    close(u[4], -P * L * L / (2.0 * E * s.Iy), 1e-10);
    // Tip moments: θ = ML/EI.
    let M = 321.0;
    let u = cantilever(s.clone(), [L, 0.0, 0.0], [0.0, 0.0, 1.0], &[(Dof::Rz, M)]);
    close(u[5], M * L / (E * s.Iz), 1e-10);
    close(u[1], M * L * L / (2.0 * E * s.Iz), 1e-10);
}

#[test]
fn bending_with_shear_timoshenko() {
    let (Asy, Asz) = (1.1e-3, 0.7e-3);
    let s = section(Some(Asy), Some(Asz), 0.0);
    let P = 5000.0;
    let Ls = 0.4; // short, so that shear matters
    let u = cantilever(s.clone(), [Ls, 0.0, 0.0], [0.0, 0.0, 1.0], &[(Dof::Uy, P)]);
    close(u[1], P * Ls.powi(3) / (3.0 * E * s.Iz) + P * Ls / (G * Asy), 1e-10);
    close(u[5], P * Ls * Ls / (2.0 * E * s.Iz), 1e-10);
    let u = cantilever(s.clone(), [Ls, 0.0, 0.0], [0.0, 0.0, 1.0], &[(Dof::Uz, P)]);
    close(u[2], P * Ls.powi(3) / (3.0 * E * s.Iy) + P * Ls / (G * Asz), 1e-10);
    close(u[4], -P * Ls * Ls / (2.0 * E * s.Iy), 1e-10);
}

#[test]
fn axial_and_torsion() {
    let s = section(None, None, 0.0);
    let u = cantilever(
        s.clone(),
        [L, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        &[(Dof::Ux, 1e5), (Dof::Rx, 250.0)],
    );
    close(u[0], 1e5 * L / (E * s.A), 1e-10);
    close(u[3], 250.0 * L / (G * s.J), 1e-10);
}

#[test]
fn skewed_element_through_orientation_vector() {
    let s = section(None, None, 0.0);
    let d = [0.6, -0.48, 0.64]; // unit vector
    let tip = d.map(|c| c * L);
    // vecxz chosen so that local y is a known unit vector perpendicular to d.
    let ey = [0.8, 0.6, 0.0]; // ey·d = 0.48 - 0.288 = 0.192 -> orthogonalize below
    let dot = ey[0] * d[0] + ey[1] * d[1] + ey[2] * d[2];
    let mut y = [ey[0] - dot * d[0], ey[1] - dot * d[1], ey[2] - dot * d[2]];
    let ny = (y[0] * y[0] + y[1] * y[1] + y[2] * y[2]).sqrt();
    y = y.map(|c| c / ny);
    // local z = x × y; vecxz = z works (it lies in the x-z plane).
    let z = [
        d[1] * y[2] - d[2] * y[1],
        d[2] * y[0] - d[0] * y[2],
        d[0] * y[1] - d[1] * y[0],
    ];
    let P = 800.0;
    let u = cantilever(
        s.clone(),
        tip,
        z,
        &[(Dof::Ux, P * y[0]), (Dof::Uy, P * y[1]), (Dof::Uz, P * y[2])],
    );
    let along_y = u[0] * y[0] + u[1] * y[1] + u[2] * y[2];
    let along_z = u[0] * z[0] + u[1] * z[1] + u[2] * z[2];
    let along_x = u[0] * d[0] + u[1] * d[1] + u[2] * d[2];
    close(along_y, P * L.powi(3) / (3.0 * E * s.Iz), 1e-9);
    assert!(along_z.abs() < 1e-9 * along_y.abs() && along_x.abs() < 1e-9 * along_y.abs());
    // Same load along local z bends with Iy.
    let u = cantilever(
        s.clone(),
        tip,
        z,
        &[(Dof::Ux, P * z[0]), (Dof::Uy, P * z[1]), (Dof::Uz, P * z[2])],
    );
    let along_z = u[0] * z[0] + u[1] * z[1] + u[2] * z[2];
    close(along_z, P * L.powi(3) / (3.0 * E * s.Iy), 1e-9);
}

#[test]
fn product_of_inertia_unsymmetric_bending() {
    // Energy ½E∫[v'' w''] T [v'' w'']ᵀ with T = [[Iz, Iyz], [Iyz, Iy]] gives a cantilever
    // tip deflection δ = L³/(3E) T⁻¹ P.
    let Iyz = 3e-6;
    let s = section(None, None, Iyz);
    let (Py, Pz) = (700.0, -300.0);
    let u = cantilever(
        s.clone(),
        [L, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        &[(Dof::Uy, Py), (Dof::Uz, Pz)],
    );
    let det = s.Iz * s.Iy - Iyz * Iyz;
    let c = L.powi(3) / (3.0 * E * det);
    close(u[1], c * (s.Iy * Py - Iyz * Pz), 1e-9);
    close(u[2], c * (-Iyz * Py + s.Iz * Pz), 1e-9);
}
