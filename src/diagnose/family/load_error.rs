//! A load error of one case: its loads scaled by one factor exp θ. First order its column is
//! the model's readings of that case ([`crate::diagnose::candidates`]' direct candidates).

use super::load_scale::push_load_factor;
use super::{Change, Prepare, Reason};
use crate::diagnose::effects::Site;
use crate::diagnose::transform::Effect;
use crate::frame::model::Model;

/// The load error family.
pub(in crate::diagnose) struct LoadError;

impl Change for LoadError {
    fn prepare(&self, e: &mut Effect, p: &Prepare<'_>) -> Result<(), Reason> {
        if !matches!(p.c.site, Site::Case(_)) {
            return Err(super::NOT_PREPARABLE.into());
        }
        push_load_factor(e, p);
        Ok(())
    }

    fn apply(&self, e: &Effect, m: &mut Model, theta: &[f64]) -> Result<(), Reason> {
        let Site::Case(c) = e.site else {
            return Err(super::NOT_APPLICABLE.into());
        };
        let lc = m.load_cases.get_mut(c).ok_or("load case gone")?;
        lc.loads.iter_mut().for_each(|l| l.value *= theta[0].exp());
        Ok(())
    }
}
