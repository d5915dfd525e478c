//! A sensor gain error: one channel's readings, or every rotation (or every translation)
//! channel's, scaled by one factor exp θ, written as the model's `sensor_corrections`. First
//! order its column is the model's readings of those channels
//! ([`crate::diagnose::candidates`]' direct candidates).

use super::{correction_of, Change, Prepare, Reason};
use crate::diagnose::effects::Site;
use crate::diagnose::transform::{Effect, Scale};
use crate::frame::model::Model;

/// The sensor gain family.
pub(in crate::diagnose) struct SensorGain;

impl Change for SensorGain {
    fn prepare(&self, e: &mut Effect, p: &Prepare<'_>) -> Result<(), Reason> {
        let start = (1.0 + p.d(0).clamp(-0.5, 1.0)).ln();
        match &p.c.site {
            Site::Channel(l) => {
                e.push_param("gain".into(), Scale::Log, start, 0.1f64.ln(), 10f64.ln(), 1.0, *l);
            }
            Site::ChannelGroup(rot) => e.push_shared_param(
                "gain",
                Scale::Log,
                start,
                (0.1f64.ln(), 10f64.ln()),
                p.channels
                    .iter()
                    .filter(|(l, _)| l.dof.is_rotation() == *rot)
                    .map(|(l, _)| (*l, 1.0)),
            ),
            _ => return Err(super::NOT_PREPARABLE.into()),
        }
        Ok(())
    }

    fn apply(&self, e: &Effect, m: &mut Model, theta: &[f64]) -> Result<(), Reason> {
        for l in &e.targets {
            correction_of(m, l).gain *= theta[0].exp();
        }
        Ok(())
    }
}
