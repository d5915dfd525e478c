//! The uncoupled joint model (paper section II-A): 3·C(n,2) torsional springs, each on
//! the difference of one rotation component of two branches,
//! U_E = ½ Σ k_cab (θ_ca − θ_cb)².
//! Springs are named `k{c}{a}{b}` (`kx12`); pairs are ordered cyclically first
//! (12, 23, ..., n1 — so the pair 1-3 of a 3-branch joint is written `31`), then the
//! remaining pairs in lexicographic order; within a pair the order is x, y, z.
#![allow(non_snake_case)]

use super::{pair_label, JointError, JointModel};
use crate::frame::model::JointModelKind;
use faer::Mat;

/// Branch pairs (0-based) in the paper's order.
pub fn pairs(n: usize) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = (0..n - 1).map(|a| (a, a + 1)).collect();
    if n > 2 {
        out.push((n - 1, 0));
    }
    for a in 0..n {
        for b in a + 2..n {
            if !(a == 0 && b == n - 1) {
                out.push((a, b));
            }
        }
    }
    out
}

/// Spring names in parameter order for an n-branch joint without rigid pairs.
pub fn names(n: usize) -> Vec<String> {
    let mut out = vec![];
    for (a, b) in pairs(n) {
        for c in ["x", "y", "z"] {
            out.push(format!("k{c}{}", pair_label(a + 1, b + 1, n)));
        }
    }
    out
}

pub(super) fn model(joint: &str, n: usize, rigid: &[String]) -> Result<JointModel, JointError> {
    let all = names(n);
    for r in rigid {
        if !all.contains(r) {
            return Err(JointError::UnknownSpring {
                joint: joint.into(),
                name: r.clone(),
                known: all.join(", "),
            });
        }
    }
    let m = 3 * n;
    let mut names_out = vec![];
    let mut G = vec![];
    let mut ties = vec![];
    let mut idx = 0;
    for (a, b) in pairs(n) {
        for c in 0..3 {
            let name = &all[idx];
            idx += 1;
            if rigid.contains(name) {
                ties.push((a, b, c));
                continue;
            }
            let (i, j) = (3 * a + c, 3 * b + c);
            let mut g = Mat::<f64>::zeros(m, m);
            g[(i, i)] = 1.0;
            g[(j, j)] = 1.0;
            g[(i, j)] = -1.0;
            g[(j, i)] = -1.0;
            names_out.push(name.clone());
            G.push(g);
        }
    }
    Ok(JointModel {
        kind: JointModelKind::Uncoupled,
        n_branches: n,
        dofs_per_branch: 3,
        names: names_out,
        G,
        ties,
        relative_map: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_order_for_three_branches() {
        assert_eq!(
            names(3),
            ["kx12", "ky12", "kz12", "kx23", "ky23", "kz23", "kx31", "ky31", "kz31"]
        );
        assert_eq!(names(2), ["kx12", "ky12", "kz12"]);
        assert_eq!(pairs(4), [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3)]);
    }
}
