//! The joint model the diagnosis starts from (`baseline`): the model's own, or the
//! rigid-zone model (docs/joint-models.md) whose zone lengths and springs are identified first
//! ([`crate::identify::zone::identify_zone_on`]) and then **held at their estimates** while the
//! diagnosis refits the springs (their uncertainty is not propagated into the screening; the
//! notes say so).

use super::invalid;
use crate::frame::Structure;
use crate::identify::zone::{identify_zone_on, ZoneModel, MAX_ITERATIONS};
use crate::io::Reading;
use crate::joint::switch::{with_joint_model, Conversion, Target};
use crate::Error;
use faer::Mat;
use serde::Serialize;
use std::collections::BTreeMap;

/// Which joint model the diagnosis' baseline uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum JointBaseline {
    /// The joint model written in the model (the default).
    #[default]
    Model,
    /// The rigid-zone model, its zones identified first and then held.
    RigidZone,
}

impl std::str::FromStr for JointBaseline {
    type Err = Error;
    /// `model` or `rigid-zone`, as the bindings and the CLI spell them.
    fn from_str(s: &str) -> Result<Self, Error> {
        match s {
            "model" => Ok(JointBaseline::Model),
            "rigid-zone" => Ok(JointBaseline::RigidZone),
            _ => Err(invalid("baseline", format!("'{s}'"), "'model' or 'rigid-zone'")),
        }
    }
}

/// The report's `baseline`: the joint model, and for the rigid-zone baseline its zone fit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BaselineReport {
    /// The joint model of the baseline.
    pub joint_model: JointBaseline,
    /// The rigid-zone fit the zones come from (None for the model's own joint model).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub zone_fit: Option<ZoneFitSummary>,
}

/// The rigid-zone fit that set the baseline's zones.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZoneFitSummary {
    /// Its χ² (Eq. 9) at the estimate.
    pub chi2: f64,
    /// Its degrees of freedom.
    pub dof: usize,
    /// Whether the fit met its convergence test.
    pub converged: bool,
    /// The zone lengths held (m), by parameter name (`J7.zone6`).
    pub zones_m: BTreeMap<String, f64>,
    /// The parameters on a bound of the zone fit.
    pub at_bound: Vec<String>,
}

/// The structure the diagnosis runs on, the notes on how it was made, and the report's
/// `baseline`: `s` itself for [`JointBaseline::Model`]; for [`JointBaseline::RigidZone`], `s`
/// with its joints' zones (the model's own where every joint has one, else
/// [`crate::identify::zone::ZONE_START`] of each branch member) and springs identified from
/// the readings (default zone-fit options), built with `s`'s solver settings.
///
/// # Errors
///
/// Those of [`with_joint_model`], of [`identify_zone_on`], of the zone estimate's
/// [`crate::identify::Fit`] and of [`Structure::build`] on the fitted model.
pub(super) fn baseline_structure(
    s: &Structure,
    which: JointBaseline,
    readings: &[Reading],
    V_m: Option<Mat<f64>>,
) -> Result<(Option<Structure>, Vec<String>, BaselineReport), Error> {
    let JointBaseline::RigidZone = which else {
        let report = BaselineReport {
            joint_model: which,
            zone_fit: None,
        };
        return Ok((None, vec![], report));
    };
    let model = s.model();
    let converted = if model.joints.iter().all(|j| !j.zone.is_empty()) {
        None
    } else {
        let m = with_joint_model(model, Target::RigidZone, &Conversion::default())?;
        Some(Structure::build(&m)?.with_solver(s.solver()))
    };
    let start = converted.as_ref().unwrap_or(s);
    let opts = crate::identify::Options {
        max_iterations: MAX_ITERATIONS,
        ..Default::default()
    };
    let zm = ZoneModel {
        offsets: false,
        kt: false,
    };
    let fit = identify_zone_on(start, readings, V_m, &opts, &zm)?;
    // In the fit's order for the note, by name in the report.
    let zones: Vec<(&String, f64)> = fit
        .names
        .iter()
        .zip(fit.values.iter().copied())
        .filter(|(n, _)| n.contains(".zone"))
        .collect();
    let mut notes = vec![format!(
        "baseline: rigid-zone joint model; zone lengths identified first and held fixed: {}",
        zones
            .iter()
            .map(|(n, v)| format!("{n} = {:.1} mm", 1e3 * v))
            .collect::<Vec<_>>()
            .join(", ")
    )];
    if !fit.converged {
        notes.push(format!(
            "baseline: the rigid-zone fit did not meet its convergence test ({} iterations); the zones are its last iterate",
            fit.iterations
        ));
    }
    notes.extend(fit.notes.iter().map(|n| format!("baseline: {n}")));
    // The zone estimate's result type says which are withheld (on a bound): one rule.
    let at_bound = crate::identify::Fit::try_from(&fit)?.at_bound;
    let summary = ZoneFitSummary {
        chi2: fit.chi2,
        dof: fit.dof,
        converged: fit.converged,
        zones_m: zones.iter().map(|(n, v)| ((*n).clone(), *v)).collect(),
        at_bound,
    };
    let zoned = Structure::build(&fit.model)?.with_solver(s.solver());
    let report = BaselineReport {
        joint_model: which,
        zone_fit: Some(summary),
    };
    Ok((Some(zoned), notes, report))
}
