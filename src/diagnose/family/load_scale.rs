//! A load scale error: every load of every case scaled by one factor exp θ (a load cell's
//! calibration). First order its column is the model's readings h themselves
//! ([`crate::diagnose::candidates`]' direct candidates).

use super::{Change, Prepare, Reason, NO_TARGET};
use crate::diagnose::effects::Site;
use crate::diagnose::transform::{Effect, Scale};
use crate::frame::model::Model;

/// The load scale family.
pub(in crate::diagnose) struct LoadScale;

/// The one load-factor parameter of a load scale or a load error, from the first-order size.
pub(in crate::diagnose) fn push_load_factor(e: &mut Effect, p: &Prepare<'_>) {
    let start = (1.0 + p.d(0).clamp(-0.5, 1.0)).ln();
    e.push_param(
        "f_load".into(),
        Scale::Log,
        start,
        0.1f64.ln(),
        10f64.ln(),
        1.0,
        NO_TARGET,
    );
}

impl Change for LoadScale {
    fn prepare(&self, e: &mut Effect, p: &Prepare<'_>) -> Result<(), Reason> {
        if p.c.site != Site::Global {
            return Err(super::NOT_PREPARABLE.into());
        }
        push_load_factor(e, p);
        Ok(())
    }

    fn apply(&self, _e: &Effect, m: &mut Model, theta: &[f64]) -> Result<(), Reason> {
        for lc in &mut m.load_cases {
            lc.loads.iter_mut().for_each(|l| l.value *= theta[0].exp());
        }
        Ok(())
    }
}
