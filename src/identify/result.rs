//! The one result of the estimators: [`Fit`], what [`super::identify`] (section IV's weighted
//! least squares, Eqs. 6-11, with Eq. 10's covariance) and [`super::zone::identify_zone`] (the
//! rigid-zone model) report, in one serializable shape, and [`Document`], the RESULT.json of
//! `flexjoint identify` built from it.
//!
//! A standard deviation Eq. 10 does not give is withheld, in one way everywhere: `None` in
//! [`Fit::std`] and in its parameter's row and column of [`Fit::covariance`] and
//! [`Fit::correlation`] (`null` in JSON, NaN in the Python arrays), the parameter named in
//! [`Fit::at_bound`] (held on its bound: not an interior point) or [`Fit::not_determined`] (a
//! combination the readings do not see at all). Every other entry is finite: a non-finite one is a
//! [`crate::error::NumericalError`], never written out.
//!
//! The cube's joint identified from simulated readings at its branch ends, its result as a
//! [`Fit`], read back from its JSON form unchanged, and its RESULT.json document:
//!
//! ```
//! use flexjoint::identify::{identify, Fit, Options, Problem};
//! use flexjoint::simulate::{simulate, SimulateOptions};
//! use flexjoint::{examples, Structure};
//!
//! let cube = examples::cube::cube();
//! let s = Structure::build(&cube)?;
//! let opts = SimulateOptions { cases: Some(10), seed: 2, ..Default::default() };
//! let sim = simulate(&s, &s.nominal_parameters(), &s.sensor_set("joint")?, &opts)?;
//! let problem = Problem::new(&s, &sim.readings, Some(sim.V_m.clone()))?;
//! let fit = Fit::try_from(&identify(&problem, &s.nominal_parameters(), &Options::default())?)?;
//! assert!(fit.converged && fit.at_bound.is_empty() && fit.std.iter().all(Option::is_some));
//! let back = Fit::from_value(serde_json::to_value(&fit).unwrap())?;
//! assert_eq!(back, fit);
//! let doc = fit.document(&cube)?;
//! let (joint, parameters) = (&doc.joints.0[0].0, &doc.joints.0[0].1.parameters.0);
//! assert_eq!((joint.as_str(), parameters.len()), ("J7", 9));
//! assert_eq!(parameters[0].1.value, fit.values[0]);
//! # Ok::<(), flexjoint::Error>(())
//! ```
#![allow(non_snake_case)]

use super::covariance::{Estimate, IterRecord};
use super::fit::StopReason;
use super::zone::ZoneEstimate;
use super::IdentifyError;
use crate::frame::model::{JointModelKind, Model};
use crate::Error;
use faer::Mat;
use serde::ser::SerializeMap;
use serde::{Deserialize, Serialize, Serializer};
use std::collections::BTreeSet;

/// Which estimator produced a [`Fit`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Estimator {
    /// [`super::identify`]: the joint parameters by weighted least squares (Eqs. 6-11), full
    /// joints in their compliance.
    WeightedLeastSquares,
    /// [`super::zone::identify_zone`]: the springs with the rigid zones (or offsets and
    /// translational springs) of the joints.
    RigidZone,
}

/// With full joints, the estimate in the coordinates its covariance is taken in
/// ([`super::covariance::InformationCoordinates`]): the honest uncertainties of a full joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComplianceEntries {
    /// `<joint>.c<i><j>` for a full joint's compliance entries C_f = K_f⁻¹ (upper triangle,
    /// row-major), every other parameter's own name.
    pub names: Vec<String>,
    /// The entries at the estimate (a compliance entry in the inverse units of its stiffness).
    pub values: Vec<f64>,
    /// Eq. 10's standard deviations in these coordinates; None for an entry in a direction the
    /// readings do not see (`not_determined`, [`super::covariance::NULL_PROJECTION`]).
    pub std: Vec<Option<f64>>,
    /// Eq. 10's covariance in these coordinates (None in a withheld entry's row and column).
    pub covariance: Vec<Vec<Option<f64>>>,
}

impl ComplianceEntries {
    /// One name, value, std and covariance row and column per parameter (`n` of them), every
    /// number finite, and a covariance entry withheld only in the row or column of a withheld
    /// std ([`Fit::validate`]'s rules for the estimate).
    fn validate(&self, n: usize) -> Result<(), Error> {
        if self.names.len() != n || self.values.len() != n || self.std.len() != n {
            return Err(IdentifyError::ResultShape {
                part: "the compliance entries",
                parameters: n,
                names: self.names.len(),
                values: self.values.len(),
                std: self.std.len(),
            }
            .into());
        }
        let M = &self.covariance;
        if M.len() != n || M.iter().any(|r| r.len() != n) {
            return Err(IdentifyError::ResultMatrixShape {
                matrix: "the compliance covariance",
                rows: M.len(),
                cols: M.iter().map(Vec::len).find(|&c| c != n).unwrap_or(n),
                n,
            }
            .into());
        }
        crate::error::all_finite("the compliance values", &self.values)?;
        let kept: Vec<f64> = self.std.iter().flatten().copied().collect();
        crate::error::all_finite("the compliance std", &kept)?;
        for (i, row) in M.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                match v {
                    Some(x) => {
                        crate::error::finite_or_overflow(|| format!("the compliance covariance[{i}][{j}]"), *x)?;
                    }
                    None if self.std[i].is_none() || self.std[j].is_none() => {}
                    None => {
                        return Err(IdentifyError::ResultEntryWithheld {
                            matrix: "the compliance covariance",
                            row: i,
                            col: j,
                        }
                        .into())
                    }
                }
            }
        }
        Ok(())
    }
}

/// An estimate with its uncertainty (Eq. 10) and how the fit ended: the result of every
/// estimator (see the module doc for the rule of a withheld std).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// The estimator that produced it.
    #[serde(default = "weighted_least_squares")]
    pub estimator: Estimator,
    /// Parameter names `<joint id>.<name>`.
    pub names: Vec<String>,
    /// The estimates (a rotational spring in N·m/rad, a zone length or offset in m, a
    /// translational spring in N/m), in the order of `names`.
    pub values: Vec<f64>,
    /// Eq. 10's standard deviations; None where withheld.
    pub std: Vec<Option<f64>>,
    /// Eq. 10's V_b; None in a withheld parameter's row and column.
    pub covariance: Vec<Vec<Option<f64>>>,
    /// The correlation matrix of V_b; None where `covariance` is.
    pub correlation: Vec<Vec<Option<f64>>>,
    /// Whitened residuals L⁻¹(y − h(θ̂)), one per reading.
    #[serde(default)]
    pub residuals: Vec<f64>,
    /// The readings' weighted residual sum of squares (without a prior's part).
    pub chi2: f64,
    /// Readings less the parameters the fit determines.
    pub dof: usize,
    /// Iterations of the estimator in all (the paper's first stage, the driver and its
    /// restarts).
    pub iterations: usize,
    /// The driver's certificate holds ([`StopReason::FirstOrder`]), or the estimator's own
    /// criterion for the paper's iterations; the notes say why not.
    pub converged: bool,
    /// Why the trust-region driver stopped (None: the paper's iterations without it).
    #[serde(default)]
    pub stop_reason: Option<StopReason>,
    /// The scaled projected gradient at the estimate ([`super::fit::Outcome::optimality`]).
    #[serde(default)]
    pub optimality: Option<f64>,
    /// Restarts of the driver along poorly determined directions.
    #[serde(default)]
    pub restarts: usize,
    /// Condition number of the scaled information matrix; None where it is singular.
    pub condition: Option<f64>,
    /// What the user should know about the iteration and the estimate, the readings' own
    /// notes first where the caller gave them.
    pub notes: Vec<String>,
    /// Parameters held on their bound: std withheld.
    #[serde(default)]
    pub at_bound: Vec<String>,
    /// Parameters in a combination the readings do not see: std withheld.
    #[serde(default)]
    pub not_determined: Vec<String>,
    /// Parameters in a direction whose std exceeds [`super::covariance::POORLY_DETERMINED`] of
    /// the parameter scales: honest, large std.
    #[serde(default)]
    pub poorly_determined: Vec<String>,
    /// One record per iteration (empty for the rigid-zone fit, which keeps none).
    pub history: Vec<IterRecord>,
    /// With full joints, the estimate in their compliance entries (None without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compliance: Option<ComplianceEntries>,
}

/// `M` with the rows and columns of `withheld` as None; any other entry must be finite.
fn withhold(M: &Mat<f64>, withheld: &BTreeSet<usize>, what: &str) -> Result<Vec<Vec<Option<f64>>>, Error> {
    (0..M.nrows())
        .map(|i| {
            (0..M.ncols())
                .map(|j| {
                    if withheld.contains(&i) || withheld.contains(&j) {
                        return Ok(None);
                    }
                    crate::error::finite_or_overflow(|| format!("{what}[{i}][{j}]"), M[(i, j)])
                        .map(Some)
                        .map_err(Error::from)
                })
                .collect()
        })
        .collect()
}

/// Each std as itself (finite, or an overflow error naming it), None at the `withheld` indices
/// (NaN in the estimate there).
fn std_or_withheld(std: &[f64], names: &[String], withheld: &BTreeSet<usize>) -> Result<Vec<Option<f64>>, Error> {
    (0..std.len())
        .map(|i| {
            if withheld.contains(&i) {
                return Ok(None);
            }
            crate::error::finite_or_overflow(|| format!("the std of {}", names[i]), std[i])
                .map(Some)
                .map_err(Error::from)
        })
        .collect()
}

fn names_of(names: &[String], idx: &[usize]) -> Vec<String> {
    idx.iter().map(|&i| names[i].clone()).collect()
}

impl TryFrom<&Estimate> for Fit {
    type Error = Error;

    /// The estimate of [`super::identify`]; withheld: [`Estimate::at_bound`] and
    /// [`Estimate::not_determined`] (their std is NaN there).
    fn try_from(e: &Estimate) -> Result<Fit, Error> {
        let withheld: BTreeSet<usize> = e.at_bound.iter().chain(&e.not_determined).copied().collect();
        let std = std_or_withheld(&e.std, &e.names, &withheld)?;
        let compliance = match &e.information_coordinates {
            None => None,
            Some(c) => {
                let held: BTreeSet<usize> = c.not_determined.iter().copied().collect();
                Some(ComplianceEntries {
                    names: c.names.clone(),
                    values: c.values.clone(),
                    std: std_or_withheld(&c.std, &c.names, &held)?,
                    covariance: withhold(&c.covariance, &held, "the compliance covariance")?,
                })
            }
        };
        let fit = Fit {
            estimator: Estimator::WeightedLeastSquares,
            names: e.names.clone(),
            values: e.values.clone(),
            std,
            covariance: withhold(&e.covariance, &withheld, "the covariance")?,
            correlation: withhold(&e.correlation, &withheld, "the correlation")?,
            residuals: e.residuals.clone(),
            chi2: e.chi2,
            dof: e.dof,
            iterations: e.iterations,
            converged: e.converged,
            stop_reason: e.stop,
            optimality: e.optimality,
            restarts: e.restarts,
            condition: Some(e.condition).filter(|c| c.is_finite()),
            notes: e.notes.clone(),
            at_bound: names_of(&e.names, &e.at_bound),
            not_determined: names_of(&e.names, &e.not_determined),
            poorly_determined: names_of(&e.names, &e.poorly_determined),
            history: e.history.clone(),
            compliance,
        };
        fit.validate()?;
        Ok(fit)
    }
}

impl TryFrom<&ZoneEstimate> for Fit {
    type Error = Error;

    /// The estimate of [`super::zone::identify_zone`]; withheld: every parameter whose std is
    /// None (on its box's bound, or a spring run to its lower bound), all in `at_bound`.
    fn try_from(e: &ZoneEstimate) -> Result<Fit, Error> {
        let withheld: BTreeSet<usize> = (0..e.std.len()).filter(|&i| e.std[i].is_none()).collect();
        let fit = Fit {
            estimator: Estimator::RigidZone,
            names: e.names.clone(),
            values: e.values.clone(),
            std: e.std.clone(),
            covariance: withhold(&e.covariance, &withheld, "the covariance")?,
            correlation: withhold(&e.correlation, &withheld, "the correlation")?,
            residuals: e.residuals.clone(),
            chi2: e.chi2,
            dof: e.dof,
            iterations: e.iterations,
            converged: e.converged,
            stop_reason: Some(e.stop),
            optimality: Some(e.optimality),
            restarts: 0,
            condition: Some(e.condition).filter(|c| c.is_finite()),
            notes: e.notes.clone(),
            at_bound: withheld.iter().map(|&i| e.names[i].clone()).collect(),
            not_determined: vec![],
            poorly_determined: names_of(&e.names, &e.poorly_determined),
            history: vec![],
            compliance: None,
        };
        fit.validate()?;
        Ok(fit)
    }
}

/// The keys a [`Fit`] read back must have ([`Fit::from_value`]); the others default (no
/// bounds, no driver, no compliance: the `#[serde(default)]` fields of [`Fit`]).
pub const REQUIRED_KEYS: [&str; 12] = [
    "names",
    "values",
    "std",
    "covariance",
    "correlation",
    "chi2",
    "dof",
    "iterations",
    "converged",
    "condition",
    "notes",
    "history",
];

/// A [`Fit`] read back without `estimator` is the plain estimator's.
fn weighted_least_squares() -> Estimator {
    Estimator::WeightedLeastSquares
}

impl Fit {
    /// A fit read back from its JSON value (what [`Fit`] serializes to, NaN written as null:
    /// a withheld std), with [`REQUIRED_KEYS`] and [`Fit::validate`] checked; any other key
    /// is ignored. The parameters named in `at_bound` and `not_determined` have their std
    /// withheld, whatever the value holds there.
    ///
    /// # Errors
    ///
    /// - [`IdentifyError::ResultNotObject`] when `v` is not a JSON object, and
    ///   [`IdentifyError::ResultMissingKeys`] when it lacks one of [`REQUIRED_KEYS`].
    /// - [`IdentifyError::ResultFormat`] when a field does not have its type.
    /// - The errors of [`Fit::validate`].
    pub fn from_value(v: serde_json::Value) -> Result<Fit, Error> {
        let serde_json::Value::Object(map) = &v else {
            return Err(IdentifyError::ResultNotObject { found: json_kind(&v) }.into());
        };
        let missing: Vec<&str> = REQUIRED_KEYS
            .iter()
            .copied()
            .filter(|k| !map.contains_key(*k))
            .collect();
        if !missing.is_empty() {
            return Err(IdentifyError::ResultMissingKeys {
                keys: missing.join(", "),
            }
            .into());
        }
        let mut fit: Fit =
            serde_json::from_value(v).map_err(|e| IdentifyError::ResultFormat { reason: e.to_string() })?;
        fit.withhold_listed();
        fit.validate()?;
        Ok(fit)
    }

    /// The std, covariance and correlation of the parameters named in `at_bound` and
    /// `not_determined` set to None (withheld, whatever was there: those lists are what says
    /// a std does not apply).
    fn withhold_listed(&mut self) {
        let withheld: BTreeSet<usize> = (0..self.names.len())
            .filter(|&i| self.at_bound.contains(&self.names[i]) || self.not_determined.contains(&self.names[i]))
            .collect();
        for &i in &withheld {
            if let Some(s) = self.std.get_mut(i) {
                *s = None;
            }
            for M in [&mut self.covariance, &mut self.correlation] {
                if let Some(row) = M.get_mut(i) {
                    row.iter_mut().for_each(|v| *v = None);
                }
                for row in M.iter_mut() {
                    if let Some(v) = row.get_mut(i) {
                        *v = None;
                    }
                }
            }
        }
    }

    /// Whether the parts agree: one value and one std per name, square matrices of that
    /// size, every std withheld exactly for the names of `at_bound` and `not_determined`, and
    /// every number finite (what a result read back, such as a Python dict, must hold too).
    ///
    /// # Errors
    ///
    /// - [`IdentifyError::ResultShape`] or [`IdentifyError::ResultMatrixShape`] when a vector or
    ///   matrix does not have one entry per name.
    /// - [`IdentifyError::ResultUnknownName`] for a name in `at_bound` or `not_determined` that is
    ///   not a parameter.
    /// - [`IdentifyError::ResultStdWithheld`] or [`IdentifyError::ResultEntryWithheld`] when a
    ///   std or matrix entry is withheld where it should not be.
    /// - [`NumericalError::Overflow`](crate::NumericalError::Overflow) for a value, std, matrix
    ///   entry, χ², residual or compliance number that is not finite.
    pub fn validate(&self) -> Result<(), Error> {
        let n = self.names.len();
        if self.values.len() != n || self.std.len() != n {
            return Err(IdentifyError::ResultShape {
                part: "the estimate",
                parameters: n,
                names: n,
                values: self.values.len(),
                std: self.std.len(),
            }
            .into());
        }
        for (what, M) in [("covariance", &self.covariance), ("correlation", &self.correlation)] {
            if M.len() != n || M.iter().any(|r| r.len() != n) {
                return Err(IdentifyError::ResultMatrixShape {
                    matrix: what,
                    rows: M.len(),
                    cols: M.iter().map(Vec::len).find(|&c| c != n).unwrap_or(n),
                    n,
                }
                .into());
            }
        }
        for (list, names) in [
            ("at_bound", &self.at_bound),
            ("not_determined", &self.not_determined),
            ("poorly_determined", &self.poorly_determined),
        ] {
            if let Some(name) = names.iter().find(|m| !self.names.contains(m)) {
                return Err(IdentifyError::ResultUnknownName {
                    list,
                    name: name.clone(),
                }
                .into());
            }
        }
        let withheld: BTreeSet<usize> = (0..n)
            .filter(|&i| self.at_bound.contains(&self.names[i]) || self.not_determined.contains(&self.names[i]))
            .collect();
        for i in 0..n {
            crate::error::finite_or_overflow(|| format!("the value of {}", self.names[i]), self.values[i])?;
            match self.std[i] {
                Some(s) => {
                    crate::error::finite_or_overflow(|| format!("the std of {}", self.names[i]), s)?;
                }
                None if withheld.contains(&i) => {}
                None => {
                    return Err(IdentifyError::ResultStdWithheld {
                        name: self.names[i].clone(),
                    }
                    .into())
                }
            }
        }
        for (what, M) in [("covariance", &self.covariance), ("correlation", &self.correlation)] {
            for (i, row) in M.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    match v {
                        Some(x) => {
                            crate::error::finite_or_overflow(|| format!("the {what}[{i}][{j}]"), *x)?;
                        }
                        None if withheld.contains(&i) || withheld.contains(&j) => {}
                        None => {
                            return Err(IdentifyError::ResultEntryWithheld {
                                matrix: what,
                                row: i,
                                col: j,
                            }
                            .into())
                        }
                    }
                }
            }
        }
        crate::error::finite_or_overflow(|| "chi2".into(), self.chi2)?;
        crate::error::all_finite("the residuals", &self.residuals)?;
        if let Some(c) = &self.compliance {
            c.validate(n)?;
        }
        Ok(())
    }

    /// The RESULT.json document of this fit of `model` ([`Document`]); a parameter whose
    /// joint `model` does not have is an error naming it.
    ///
    /// # Errors
    ///
    /// The errors of [`Fit::validate`], and [`IdentifyError::ResultUnknownParameter`] for a
    /// parameter whose joint `model` does not have.
    pub fn document(&self, model: &Model) -> Result<Document, Error> {
        self.validate()?;
        let mut joints: Vec<(String, DocumentJoint)> = vec![];
        for (i, name) in self.names.iter().enumerate() {
            let (jid, pname) = name.split_once('.').unwrap_or((name, ""));
            let Some(joint) = model.joints.iter().find(|j| j.id == jid).filter(|_| !pname.is_empty()) else {
                return Err(IdentifyError::ResultUnknownParameter {
                    name: name.clone(),
                    model: model.name.clone(),
                    joints: model
                        .joints
                        .iter()
                        .map(|j| j.id.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                }
                .into());
            };
            let at = match joints.iter().position(|(id, _)| id == jid) {
                Some(at) => at,
                None => {
                    joints.push((
                        jid.to_string(),
                        DocumentJoint {
                            model: joint.model,
                            label: String::new(),
                            parameters: Ordered(vec![]),
                        },
                    ));
                    joints.len() - 1
                }
            };
            let entry = ParameterEntry {
                value: self.values[i],
                std: self.std[i],
                at_bound: self.at_bound.contains(name).then_some(true),
                not_determined: self.not_determined.contains(name).then_some(true),
                poorly_determined: self.poorly_determined.contains(name).then_some(true),
            };
            joints[at].1.parameters.0.push((pname.to_string(), entry));
        }
        for (_, j) in &mut joints {
            j.label = label(j.model, j.parameters.0.iter().any(|(p, _)| p.starts_with("zone")));
        }
        let sorted = |v: &[String]| {
            let mut v = v.to_vec();
            v.sort();
            v
        };
        let driven = self.stop_reason.is_some();
        Ok(Document {
            estimator: self.estimator,
            joints: Ordered(joints),
            names: self.names.clone(),
            parameter_order: self.names.clone(),
            covariance: self.covariance.clone(),
            correlation: self.correlation.clone(),
            chi2: self.chi2,
            dof: self.dof,
            iterations: self.iterations,
            converged: self.converged,
            condition: self.condition,
            notes: self.notes.clone(),
            at_bound: sorted(&self.at_bound),
            not_determined: sorted(&self.not_determined),
            poorly_determined: self.poorly_determined.clone(),
            stop_reason: self.stop_reason,
            optimality: if driven { Some(self.optimality) } else { None },
            restarts: driven.then_some(self.restarts),
            history: self.history.clone(),
            compliance: self.compliance.as_ref().map(|c| {
                Ordered(
                    c.names
                        .iter()
                        .zip(c.values.iter().zip(&c.std))
                        .map(|(n, (&value, &std))| (n.clone(), ComplianceEntry { value, std }))
                        .collect(),
                )
            }),
        })
    }
}

/// What kind of JSON value `v` is, for an error.
fn json_kind(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "a list",
        serde_json::Value::Object(_) => "an object",
    }
}

/// A joint's model as `--joint-model` names it: its `model`, or `rigid-zone` /
/// `rigid-zone-<model>` when the result holds zone lengths.
fn label(model: JointModelKind, zone: bool) -> String {
    match (zone, model) {
        (false, m) => m.to_string(),
        (true, JointModelKind::Uncoupled) => "rigid-zone".into(),
        (true, m) => format!("rigid-zone-{m}"),
    }
}

/// Pairs written as a JSON object in their order (the model's joints and parameters).
#[derive(Debug, Clone, PartialEq)]
pub struct Ordered<V>(pub Vec<(String, V)>);

impl<V: Serialize> Serialize for Ordered<V> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// The RESULT.json of `flexjoint identify` ([`Fit::document`]): the fit by joint and parameter
/// name, with the flags of a withheld or poorly determined std beside each value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Document {
    /// The estimator that produced the fit.
    pub estimator: Estimator,
    /// Each joint of the fit, by id, in the order of its parameters in `names`.
    pub joints: Ordered<DocumentJoint>,
    /// [`Fit::names`].
    pub names: Vec<String>,
    /// Deprecated alias of `names` (kept for one release).
    pub parameter_order: Vec<String>,
    /// [`Fit::covariance`] (null where withheld).
    pub covariance: Vec<Vec<Option<f64>>>,
    /// [`Fit::correlation`] (null where withheld).
    pub correlation: Vec<Vec<Option<f64>>>,
    /// [`Fit::chi2`].
    pub chi2: f64,
    /// [`Fit::dof`].
    pub dof: usize,
    /// [`Fit::iterations`].
    pub iterations: usize,
    /// [`Fit::converged`].
    pub converged: bool,
    /// [`Fit::condition`] (null where the information matrix is singular).
    pub condition: Option<f64>,
    /// [`Fit::notes`].
    pub notes: Vec<String>,
    /// [`Fit::at_bound`], sorted.
    pub at_bound: Vec<String>,
    /// [`Fit::not_determined`], sorted.
    pub not_determined: Vec<String>,
    /// [`Fit::poorly_determined`].
    pub poorly_determined: Vec<String>,
    /// [`Fit::stop_reason`]; absent for the paper's iterations without the driver.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop_reason: Option<StopReason>,
    /// [`Fit::optimality`], present (possibly null) where `stop_reason` is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub optimality: Option<Option<f64>>,
    /// [`Fit::restarts`], present where `stop_reason` is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub restarts: Option<usize>,
    /// [`Fit::history`].
    pub history: Vec<IterRecord>,
    /// With full joints: their compliance entries C_f = K_f⁻¹ with the honest std
    /// (docs/joint-models.md, "The full joint"); `std` above is the first-order map of these.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub compliance: Option<Ordered<ComplianceEntry>>,
}

/// One joint of a [`Document`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DocumentJoint {
    /// The joint's model (its springs' or matrix's).
    pub model: JointModelKind,
    /// The joint model as `--joint-model` names it: `model`, or `rigid-zone` /
    /// `rigid-zone-<model>` when the fit holds zone lengths.
    pub label: String,
    /// Its parameters by name (without the joint id), in the fit's order.
    pub parameters: Ordered<ParameterEntry>,
}

/// One parameter of a [`DocumentJoint`]: its value, its std (None where withheld) and flags.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParameterEntry {
    /// The estimate.
    pub value: f64,
    /// Its Eq. 10 std; None (null) where withheld.
    pub std: Option<f64>,
    /// `true` where the parameter is in [`Fit::at_bound`]; absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub at_bound: Option<bool>,
    /// `true` where the parameter is in [`Fit::not_determined`]; absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub not_determined: Option<bool>,
    /// `true` where the parameter is in [`Fit::poorly_determined`]; absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub poorly_determined: Option<bool>,
}

/// A compliance entry of a [`Document`]: value and std.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ComplianceEntry {
    /// The entry at the estimate.
    pub value: f64,
    /// Its Eq. 10 std in the compliance coordinates; None (null) where withheld.
    pub std: Option<f64>,
}
