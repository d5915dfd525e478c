//! A sensor bias: a constant θ σ added to every reading of one channel (σ its rms noise, so
//! that θ is in units of the noise), written as the model's `sensor_corrections`. First order
//! its column is σ on that channel's readings ([`crate::diagnose::candidates`]' direct
//! candidates).

use super::{correction_of, Change, Prepare, Reason};
use crate::diagnose::effects::Site;
use crate::diagnose::transform::{Effect, Scale};
use crate::frame::model::Model;

/// The sensor bias family.
pub(in crate::diagnose) struct SensorBias;

impl Change for SensorBias {
    fn prepare(&self, e: &mut Effect, p: &Prepare<'_>) -> Result<(), Reason> {
        let Site::Channel(l) = p.c.site else {
            return Err(super::NOT_PREPARABLE.into());
        };
        let sig = p
            .channels
            .iter()
            .find(|(c, _)| *c == l)
            .map(|x| x.1)
            .ok_or("channel not measured")?;
        e.push_param("bias_in_sigma".into(), Scale::Linear, p.d(0), -1e6, 1e6, sig, l);
        Ok(())
    }

    fn apply(&self, e: &Effect, m: &mut Model, theta: &[f64]) -> Result<(), Reason> {
        for (l, r) in e.targets.iter().zip(&e.refs) {
            correction_of(m, l).bias += theta[0] * r;
        }
        Ok(())
    }

    fn physical(&self, e: &Effect, i: usize, v: f64) -> (f64, &'static str) {
        (v * e.refs[i], "reading units")
    }
}
