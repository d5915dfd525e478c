//! Reading back a RESULT.json ([`crate::identify::Fit::document`], what `flexjoint identify`
//! writes): each joint's model and its parameters **by name** (`joints.ID.parameters.NAME.value`),
//! put in the joint model's own parameter order, and the rigid-zone lengths (`zone<branch>`) of
//! a zone fit. The MDSE comparison (paper section VII) and `export --result` read results this
//! way; every error names the file and the key.

use super::IoError;
use crate::frame::model::{JointModelKind, Model};
use crate::joint::{parameter_names, MAX_BRANCHES};
use crate::Error;
use serde_json::Value;
use std::collections::BTreeMap;

/// One joint of a RESULT.json.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultJoint {
    /// The joint's id.
    pub id: String,
    /// Its joint model.
    pub model: JointModelKind,
    /// Its parameters in the model's order ([`parameter_names`]).
    pub values: Vec<f64>,
    /// Its rigid-zone lengths (m) in the model's branch order, where the result has them (read
    /// only against a model, whose branches they need).
    pub zone: Option<Vec<f64>>,
}

/// The joints of a RESULT.json document `doc` (`source` names it in errors). With `model`,
/// every joint must be one of its joints (the branch count is the model's) and rigid-zone
/// lengths are read; without it, the branch count is the one whose parameter count matches
/// (2 to [`MAX_BRANCHES`]) and zone lengths are skipped.
///
/// # Errors
///
/// - [`IoError::ResultFormat`] naming the key: not an object, a missing key, a joint model
///   that is not `uncoupled`, `coupled` or `full`, a missing or unexpected parameter name, a
///   value that is not a finite number, zone lengths not for every branch.
/// - [`IoError::ResultJoint`] for a joint that `model` does not have.
/// - The [`JointError`](crate::joint::JointError) of [`parameter_names`] for a joint beyond its model's branch limit.
pub fn read_result(doc: &Value, source: &str, model: Option<&Model>) -> Result<Vec<ResultJoint>, Error> {
    let bad = |at: &str, what: String| -> Error {
        IoError::ResultFormat {
            source_name: source.into(),
            at: at.into(),
            what,
        }
        .into()
    };
    let Value::Object(top) = doc else {
        return Err(bad(
            "top level",
            format!("expected a JSON object, found {}", type_name(doc)),
        ));
    };
    let Some(joints) = top.get("joints") else {
        return Err(bad(
            "top level",
            "missing key 'joints' (is this a RESULT.json of flexjoint identify?)".into(),
        ));
    };
    let joints = match joints {
        Value::Object(j) if !j.is_empty() => j,
        _ => {
            return Err(bad(
                "'joints'",
                "expected a non-empty object {joint id: {model, parameters}}".into(),
            ))
        }
    };
    joints
        .iter()
        .map(|(id, j)| read_joint(id, j, source, model, &bad))
        .collect()
}

/// One entry of `joints`.
fn read_joint(
    id: &str,
    j: &Value,
    source: &str,
    model: Option<&Model>,
    bad: &dyn Fn(&str, String) -> Error,
) -> Result<ResultJoint, Error> {
    let at = format!("joints.{id}");
    let Value::Object(j) = j else {
        return Err(bad(&at, format!("expected an object, found {}", type_name(j))));
    };
    for key in ["model", "parameters"] {
        if !j.contains_key(key) {
            return Err(bad(&at, format!("missing key '{key}'")));
        }
    }
    let kind = match &j["model"] {
        Value::String(s) => s.parse::<JointModelKind>().ok(),
        _ => None,
    }
    .ok_or_else(|| {
        bad(
            &format!("{at}.model"),
            format!("{} is not 'uncoupled', 'coupled' or 'full'", repr(&j["model"])),
        )
    })?;
    let Value::Object(params) = &j["parameters"] else {
        return Err(bad(
            &format!("{at}.parameters"),
            format!(
                "expected an object {{name: {{value, std}}}}, found {}",
                type_name(&j["parameters"])
            ),
        ));
    };
    let springs: BTreeMap<&str, &Value> = params
        .iter()
        .filter(|(nm, _)| zone_branch(nm).is_none())
        .map(|(nm, v)| (nm.as_str(), v))
        .collect();
    let branches: Option<&Vec<u64>> = match model {
        Some(m) => Some(
            &m.joints
                .iter()
                .find(|x| x.id == id)
                .ok_or_else(|| IoError::ResultJoint {
                    source_name: source.into(),
                    joint: id.into(),
                    model: m.name.clone(),
                    joints: m.joints.iter().map(|x| x.id.clone()).collect::<Vec<_>>().join(", "),
                })?
                .branches,
        ),
        None => None,
    };
    let n = match branches {
        Some(b) => b.len(),
        None => branches_for(kind, springs.len()).ok_or_else(|| {
            bad(
                &format!("{at}.parameters"),
                format!("{} parameters is no {kind} joint's count", springs.len()),
            )
        })?,
    };
    let names = parameter_names(id, kind, n)?;
    let missing: Vec<&str> = names
        .iter()
        .filter(|nm| !springs.contains_key(nm.as_str()))
        .map(String::as_str)
        .collect();
    let extra: Vec<&str> = params
        .keys()
        .filter(|nm| !names.contains(nm) && zone_branch(nm).is_none())
        .map(String::as_str)
        .collect();
    if !missing.is_empty() || !extra.is_empty() {
        let mut what = format!("the {n}-branch {kind} joint has parameters {}; ", names.join(", "));
        if !missing.is_empty() {
            what += &format!("missing {}", missing.join(", "));
        }
        if !missing.is_empty() && !extra.is_empty() {
            what += "; ";
        }
        if !extra.is_empty() {
            what += &format!("unexpected {}", extra.join(", "));
        }
        return Err(bad(&format!("{at}.parameters"), what));
    }
    let values = names
        .iter()
        .map(|nm| value_of(springs[nm.as_str()], &format!("{at}.parameters.{nm}"), bad))
        .collect::<Result<_, _>>()?;
    let zone = match branches {
        Some(b) => read_zone(params, b, &format!("{at}.parameters"), bad)?,
        None => None,
    };
    Ok(ResultJoint {
        id: id.into(),
        model: kind,
        values,
        zone,
    })
}

/// The `zone<branch>` lengths of one joint, one per branch in `branches`' order (None when
/// the joint has none).
fn read_zone(
    params: &serde_json::Map<String, Value>,
    branches: &[u64],
    at: &str,
    bad: &dyn Fn(&str, String) -> Error,
) -> Result<Option<Vec<f64>>, Error> {
    let zones: BTreeMap<u64, &Value> = params
        .iter()
        .filter_map(|(nm, v)| zone_branch(nm).map(|b| (b, v)))
        .collect();
    if zones.is_empty() {
        return Ok(None);
    }
    let unknown: Vec<u64> = zones.keys().copied().filter(|b| !branches.contains(b)).collect();
    let missing: Vec<u64> = branches.iter().copied().filter(|b| !zones.contains_key(b)).collect();
    if !unknown.is_empty() || !missing.is_empty() {
        let list = |bs: &[u64]| bs.iter().map(|b| format!("zone{b}")).collect::<Vec<_>>().join(", ");
        let mut what = format!(
            "rigid-zone lengths are needed for every branch of the joint ({})",
            list(branches)
        );
        if !missing.is_empty() {
            what += &format!("; missing {}", list(&missing));
        }
        if !unknown.is_empty() {
            what += &format!("; unexpected {}", list(&unknown));
        }
        return Err(bad(at, what));
    }
    branches
        .iter()
        .map(|b| {
            let v = zones[b].get("value").unwrap_or(&Value::Null);
            number(v).ok_or_else(|| {
                bad(
                    &format!("{at}.zone{b}.value"),
                    format!("{} is not a finite number", repr(v)),
                )
            })
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Some)
}

/// A parameter entry's `value`.
fn value_of(p: &Value, at: &str, bad: &dyn Fn(&str, String) -> Error) -> Result<f64, Error> {
    let Some(v) = p.as_object().and_then(|o| o.get("value")) else {
        return Err(bad(at, "missing key 'value'".into()));
    };
    number(v).ok_or_else(|| bad(&format!("{at}.value"), format!("{} is not a finite number", repr(v))))
}

/// A JSON number as f64 (a bool or a string is not one; JSON numbers are finite).
fn number(v: &Value) -> Option<f64> {
    v.as_f64().filter(|x| x.is_finite())
}

/// The branch of a `zone<branch>` name (the whole name: digits after `zone`).
fn zone_branch(name: &str) -> Option<u64> {
    let digits = name.strip_prefix("zone")?;
    (!digits.is_empty() && digits.bytes().all(|c| c.is_ascii_digit()))
        .then(|| digits.parse().ok())
        .flatten()
}

/// The branch count whose `kind` model has `count` parameters, if any (2 to [`MAX_BRANCHES`]).
fn branches_for(kind: JointModelKind, count: usize) -> Option<usize> {
    (2..=MAX_BRANCHES)
        .map_while(|n| parameter_names("joint", kind, n).ok().map(|names| (n, names.len())))
        .find(|&(_, c)| c == count)
        .map(|(n, _)| n)
}

/// A JSON value's type as the Python reader named it.
fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "NoneType",
        Value::Bool(_) => "bool",
        Value::Number(n) if n.is_f64() => "float",
        Value::Number(_) => "int",
        Value::String(_) => "str",
        Value::Array(_) => "list",
        Value::Object(_) => "dict",
    }
}

/// A JSON value as the Python reader wrote it (`repr`): strings quoted, null as None.
fn repr(v: &Value) -> String {
    match v {
        Value::Null => "None".into(),
        Value::Bool(b) => if *b { "True" } else { "False" }.into(),
        Value::String(s) => format!("'{s}'"),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::examples::cube::cube;
    use serde_json::json;

    fn params(names: &[String], v: f64) -> Value {
        Value::Object(
            names
                .iter()
                .map(|n| (n.clone(), json!({"value": v, "std": 1.0})))
                .collect(),
        )
    }

    #[test]
    fn values_are_read_by_name_in_the_models_order() {
        let names = parameter_names("J7", JointModelKind::Uncoupled, 3).unwrap();
        let mut p = params(&names, 1.0);
        p["kx12"] = json!({"value": 7.0});
        let doc = json!({"joints": {"J7": {"model": "uncoupled", "parameters": p}}});
        let r = read_result(&doc, "r.json", None).unwrap();
        assert_eq!(r[0].values[0], 7.0);
        assert!(r[0].values[1..].iter().all(|&v| v == 1.0) && r[0].zone.is_none());
        // against the cube: its branches 6, 7, 11 (in its order) need a zone each
        p["zone6"] = json!({"value": 0.01});
        let doc = json!({"joints": {"J7": {"model": "uncoupled", "parameters": p}}});
        let e = read_result(&doc, "r.json", Some(&cube())).unwrap_err();
        assert!(e.to_string().contains("missing zone7, zone11"), "{e}");
        assert!(
            read_result(&doc, "r.json", None).is_ok(),
            "zones are skipped without a model"
        );
    }

    #[test]
    fn every_error_names_the_file_and_the_key() {
        let names = parameter_names("J7", JointModelKind::Coupled, 3).unwrap();
        let mut p = params(&names, 1.0);
        p[names[2].as_str()] = json!({"value": "x"});
        let doc = json!({"joints": {"J7": {"model": "coupled", "parameters": p}}});
        let e = read_result(&doc, "r.json", None).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "r.json: joints.J7.parameters.{}.value: 'x' is not a finite number",
                names[2]
            )
        );
        let e = read_result(&json!([1]), "a.json", None).unwrap_err();
        assert_eq!(e.to_string(), "a.json: top level: expected a JSON object, found list");
        let doc = json!({"joints": {"J9": {"model": "coupled", "parameters": params(&names, 1.0)}}});
        let e = read_result(&doc, "r.json", Some(&cube())).unwrap_err();
        assert!(matches!(e, Error::Io(IoError::ResultJoint { .. })), "{e}");
    }
}
