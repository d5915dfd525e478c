//! Joint coupling: the joint's uncoupled springs replaced by the coupled model of Eq. 2 (its
//! terms between different rotation components, which the uncoupled model lacks), converted by
//! least squares on the reduced joint stiffness. No θ of its own: the refit refits the coupled
//! joint's parameters.

use super::{Change, Prepare, Reason};
use crate::diagnose::baseline::Baseline;
use crate::diagnose::candidates::{add_matrix_action, Rhs};
use crate::diagnose::effects::Site;
use crate::diagnose::transform::Effect;
use crate::frame::model::{JointModelKind, JointSpec, Model};
use crate::joint::{self, JointModel};

/// The joint coupling family.
pub(in crate::diagnose) struct JointCoupling;

impl Change for JointCoupling {
    fn prepare(&self, _e: &mut Effect, p: &Prepare<'_>) -> Result<(), Reason> {
        let Site::Joint(ji) = p.c.site else {
            return Err(super::NOT_PREPARABLE.into());
        };
        let j = &p.s.joints[ji];
        if j.model.kind != JointModelKind::Uncoupled {
            return Err("the joint is already coupled".into());
        }
        if !p.s.model.joints[ji].rigid.is_empty() {
            return Err("a joint with rigid pairs has no coupled equivalent".into());
        }
        Ok(())
    }

    fn apply(&self, e: &Effect, m: &mut Model, _theta: &[f64]) -> Result<(), Reason> {
        let Site::Joint(ji) = e.site else {
            return Err(super::NOT_APPLICABLE.into());
        };
        to_coupled(&mut m.joints[ji])
    }
}

/// Joint `j` as the coupled model, its springs converted by least squares on the reduced
/// joint stiffness (`joint::convert`).
pub(in crate::diagnose) fn to_coupled(j: &mut JointSpec) -> Result<(), Reason> {
    let n = j.branches.len();
    let from = JointModel::new(&j.id, JointModelKind::Uncoupled, n, &[], &[]).map_err(|e| e.to_string())?;
    let to = JointModel::new(&j.id, JointModelKind::Coupled, n, &[], &[]).map_err(|e| e.to_string())?;
    j.parameters = joint::convert(&from, &j.parameters, &to);
    j.model = JointModelKind::Coupled;
    Ok(())
}

/// The coupled model's terms between different rotation components, scaled by the joint's
/// mean reduced stiffness (the uncoupled model lacks exactly these): their names and
/// first-order right-hand sides.
pub(in crate::diagnose) fn columns(b: &Baseline<'_>, ji: usize) -> (Vec<String>, Vec<Rhs>) {
    let j = &b.s.joints[ji];
    let n = j.branches.len();
    let cm = JointModel::new(&j.id, JointModelKind::Coupled, n, &[], &[]).expect("a joint has n >= 2 branches");
    let kref = {
        let red = j.model.reduced(&b.params[ji]);
        (0..red.nrows()).map(|i| red[(i, i)]).sum::<f64>() / red.nrows() as f64
    };
    let m = 3 * (n - 1);
    let (mut cnames, mut ccols) = (vec![], vec![]);
    let mut p = 0;
    for i in 0..m {
        for jj in i..m {
            if i % 3 != jj % 3 {
                let G = &cm.G[p];
                let rows: Vec<Vec<f64>> = (0..3 * n).map(|a| (0..3 * n).map(|c| G[(a, c)]).collect()).collect();
                let mut rhs = vec![];
                add_matrix_action(&mut rhs, &j.dofs, &rows, &b.U, kref);
                ccols.push(rhs);
                cnames.push(cm.names[p].clone());
            }
            p += 1;
        }
    }
    (cnames, ccols)
}
