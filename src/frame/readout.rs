//! What a reading reads: a linear functional of the DOFs, y = Σ_t c_t u\[g_t\].
//!
//! Every label but one is one DOF with c = 1. The exception is a translation at a full
//! joint's branch end (issue 24): the branch's arm from the joint's centre to its far node is
//! rigid ([`crate::joint::full`]), so the branch end (at the centre) moves as
//! u_b = u_far + θ_far × (x_centre − x_far) = u_far + a_b × θ_far, with a_b = x_far − x_centre
//! ([`Structure::full_branch`]). That is the transpose of how a load there is carried to the
//! far node (F and the moment (x_centre − x_far) × F = −a_b × F), so a test that measures and loads at
//! the branch ends, as the paper's does, reads the same work-conjugate quantity the load acts on.

use super::model::{Dof, DofLabel};
use super::{FrameError, Structure};

/// A reading as Σ_t c_t u\[g_t\]. The indices are global DOFs from [`Structure::readout`], or
/// retained indices inside [`crate::identify::Problem`] (the same functional, renumbered).
#[derive(Debug, Clone, PartialEq)]
pub struct Readout {
    /// The terms (DOF index g_t, coefficient c_t) of the sum.
    pub terms: Vec<(usize, f64)>,
}

impl Readout {
    /// The reading of one DOF.
    pub fn single(g: usize) -> Readout {
        Readout { terms: vec![(g, 1.0)] }
    }

    /// The DOF when the reading is that DOF itself (one term, coefficient 1).
    pub fn as_single(&self) -> Option<usize> {
        match self.terms.as_slice() {
            [(g, c)] if *c == 1.0 => Some(*g),
            _ => None,
        }
    }

    /// Σ_t c_t u(g_t) for a displacement field given by `u`.
    pub fn eval(&self, u: impl Fn(usize) -> f64) -> f64 {
        self.terms.iter().map(|&(g, c)| c * u(g)).sum()
    }

    /// The same functional with its indices renumbered by `f` (global → retained).
    pub fn renumber(&self, f: impl Fn(usize) -> usize) -> Readout {
        Readout {
            terms: self.terms.iter().map(|&(g, c)| (f(g), c)).collect(),
        }
    }
}

/// What makes two readings of one load case the same reading ([`Structure::reading_key`]).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum ReadingKey {
    /// The functional read (its DOFs and coefficients, bit for bit): two labels of one point,
    /// such as a joint's translation with and without a branch, or rotations tied by rigid
    /// springs.
    Functional(Vec<(usize, u64)>),
    /// A reading at a full joint's branch end, by its label (node, branch, DOF).
    BranchEnd(u64, Option<u64>, Dof),
}

/// The coefficients of (a × θ)_t on θ = (θx, θy, θz), for translation component t.
fn cross_row(a: [f64; 3], t: usize) -> [f64; 3] {
    match t {
        0 => [0.0, -a[2], a[1]],
        1 => [a[2], 0.0, -a[0]],
        _ => [-a[1], a[0], 0.0],
    }
}

impl Structure {
    /// The key under which a reading of `l` (read as `g`, [`Structure::readout`]) is one
    /// reading: two labels with equal keys in one load case are one gauge named twice
    /// (identify refuses them, simulate keeps the first). Equal functionals are, except at a
    /// full joint's branch end: its region is rigid in the model, not on the rig, so a gauge
    /// there reads what one at the far node reads only through the model (θ_b = θ_far), and
    /// the two are two gauges (found by a new-user test: the diagnosis' full-joint refit of
    /// the cube's `away` readings refused them as measured twice).
    pub fn reading_key(&self, l: &DofLabel, g: &Readout) -> ReadingKey {
        match self.full_branch(l) {
            Some(_) => ReadingKey::BranchEnd(l.node, l.branch, l.dof),
            None => ReadingKey::Functional(g.terms.iter().map(|&(d, c)| (d, c.to_bits())).collect()),
        }
    }

    /// For a translation at a full joint's branch end, u_far + a_b × θ_far as (far-node DOF,
    /// coefficient), zero coefficients left out; None for every other label. A reading there
    /// is these terms, and a load there acts through the same terms (its transpose:
    /// [`Structure::load_targets`] scales them by the force), so that the two cannot disagree.
    pub(super) fn branch_end_terms(&self, what: &str, l: &DofLabel) -> Result<Option<Vec<(usize, f64)>>, FrameError> {
        let Some((far, arm)) = self.full_branch(l).filter(|_| !l.dof.is_rotation()) else {
            return Ok(None);
        };
        let at = |dof: Dof| {
            self.dof_of(
                what,
                &DofLabel {
                    node: far,
                    branch: None,
                    dof,
                },
            )
        };
        let t = l.dof as usize;
        let mut terms = vec![(at(l.dof)?, 1.0)];
        for (r, c) in cross_row(arm, t).into_iter().enumerate() {
            if c != 0.0 {
                terms.push((at(Dof::ALL[3 + r])?, c));
            }
        }
        Ok(Some(terms))
    }

    /// What the label `l` reads ([`Readout`]): its DOF ([`Structure::dof_of`]), or, for a
    /// translation at a full joint's branch end, u_far + a_b × θ_far of the branch's far node
    /// (module doc). Terms on a supported DOF of the far node are zero and dropped; a branch
    /// end whose far node is supported in every DOF the sum needs is [`FrameError::FixedDof`].
    ///
    /// # Errors
    ///
    /// - [`FrameError::UnknownId`] for a node that is not in the model, and the other errors of
    ///   [`Structure::dof_of`] for a label that names no DOF of the structure.
    /// - [`FrameError::FixedDof`] for a branch-end translation whose far node is supported in
    ///   every DOF the sum needs.
    pub fn readout(&self, what: &str, l: &DofLabel) -> Result<Readout, FrameError> {
        let Some(mut terms) = self.branch_end_terms(what, l)? else {
            return Ok(Readout::single(self.dof_of(what, l)?));
        };
        terms.retain(|&(g, _)| !self.fixed[g]);
        if terms.is_empty() {
            return Err(FrameError::FixedDof {
                label: l.to_string(),
                role: "measured (its far node is supported)",
            });
        }
        Ok(Readout { terms })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cross_rows_are_the_cross_product() {
        let a = [0.3, -1.7, 2.2];
        let th = [0.11, -0.4, 0.9];
        let axt = [
            a[1] * th[2] - a[2] * th[1],
            a[2] * th[0] - a[0] * th[2],
            a[0] * th[1] - a[1] * th[0],
        ];
        for (t, want) in axt.into_iter().enumerate() {
            let row = cross_row(a, t);
            let v: f64 = row.iter().zip(&th).map(|(r, x)| r * x).sum();
            assert!((v - want).abs() < 1e-15, "component {t}: {v} vs {want}");
        }
    }

    #[test]
    fn a_single_dof_is_its_own_readout() {
        let r = Readout::single(7);
        assert_eq!(r.as_single(), Some(7));
        assert_eq!(r.eval(|g| g as f64 * 2.0), 14.0);
        let c = Readout {
            terms: vec![(1, 1.0), (4, -0.5)],
        };
        assert_eq!(c.as_single(), None);
        assert_eq!(c.eval(|g| g as f64), 1.0 - 2.0);
        assert_eq!(c.renumber(|g| g + 10).terms, vec![(11, 1.0), (14, -0.5)]);
    }
}
