//! The JSON Schema (draft 2020-12) of the model file, `flexjoint.model/1`, generated from the
//! serde types of [`crate::frame::model`]: their doc comments are its descriptions, their
//! `schemars` attributes its constraints, so the schema cannot drift from what the reader
//! reads. The Python package ships the result as `python/flexjoint/model.schema.json`;
//! `tests/model_schema.rs` checks that file against [`model_schema_text`], and
//! `FLEXJOINT_BLESS_SCHEMA=1 cargo test --test model_schema` rewrites it.
//!
//! Only built with the `schema` feature (on in every `cargo test`).

use super::model::{JointModelKind, Model, MODEL_FORMAT};
use crate::joint::JointModel;
use schemars::generate::SchemaSettings;
use schemars::transform::RecursiveTransform;
use schemars::Schema;
use serde_json::{json, Map, Value};

/// The schema's `$id`: names the format version, not a download location.
pub const SCHEMA_ID: &str = "urn:flexjoint:model:1";

/// The schema states each joint model's parameter count for 2..=`COUNTED_BRANCHES` branches
/// (one rule per count: welded car-body joints have 2 to 6 branches); above, only the loader
/// checks the count. The [`Model`] doc comment names this bound.
pub const COUNTED_BRANCHES: usize = 6;

/// The schema of a model file, with `$schema`, `$id` and `title` set.
pub fn model_schema() -> Schema {
    let generator = SchemaSettings::draft2020_12()
        .with_transform(RecursiveTransform(u64_maximum))
        .with_transform(RecursiveTransform(plain_description))
        .into_generator();
    let mut schema = generator.into_root_schema_for::<Model>();
    schema.insert("$id".into(), SCHEMA_ID.into());
    schema.insert("title".into(), format!("flexjoint model file ({MODEL_FORMAT})").into());
    schema
}

/// [`model_schema`] as the shipped file holds it: pretty-printed, with a trailing newline.
///
/// # Panics
///
/// Not in practice: the `expect` is on serializing a JSON value, whose keys are strings.
pub fn model_schema_text() -> String {
    // A Schema is a serde_json::Value (string keys only): serializing it cannot fail.
    let mut text = serde_json::to_string_pretty(&model_schema()).expect("a JSON value serializes");
    text.push('\n');
    text
}

/// An id is a u64: schemars states `minimum: 0` and the format `uint64`, which validators do
/// not check by default; the maximum makes an id the reader cannot hold invalid.
fn u64_maximum(schema: &mut Schema) {
    if schema.get("format").and_then(Value::as_str) == Some("uint64") {
        schema.insert("maximum".into(), u64::MAX.into());
    }
}

/// A doc comment as a plain description: its wrapped lines joined (paragraphs kept), and
/// rustdoc's link brackets (`` [`MODEL_FORMAT`] ``) dropped, which mean nothing outside rustdoc.
fn plain_description(schema: &mut Schema) {
    if let Some(Value::String(doc)) = schema.get_mut("description") {
        let joined: Vec<String> = doc
            .split("\n\n")
            .map(|p| p.lines().map(str::trim).collect::<Vec<_>>().join(" "))
            .collect();
        *doc = joined.join("\n\n").replace("[`", "`").replace("`]", "`");
    }
}

/// `kt`: every stiffness of every branch's triple is positive (`inner` reaches one level only).
pub(crate) fn positive_triples(schema: &mut Schema) {
    let Some(Value::Object(number)) = schema.pointer_mut("/items/items") else {
        // Only reached if schemars stops inlining [f64; 3]: fail the generation, not the rule.
        panic!("kt's schema is not an array of arrays: {}", schema.as_value());
    };
    number.insert("exclusiveMinimum".into(), 0.into());
}

/// The rules of a joint across its fields, as `allOf` of if/then: uncoupled springs are
/// positive; a coupled joint has no rigid springs; a full joint none of the uncoupled
/// model's extras (rigid, zone, offsets, kt); and for 2..=[`COUNTED_BRANCHES`] branches the
/// parameter count, from [`JointModel::count`] (for an uncoupled joint only without rigid
/// springs, which drop out of `parameters`).
pub(crate) fn joint_rules(schema: &mut Schema) {
    let kind =
        |k: JointModelKind| json!({ "properties": { "model": { "const": k.to_string() } }, "required": ["model"] });
    let rule = |cond: Value, then: Value| json!({ "if": cond, "then": then });
    let empty = json!({ "maxItems": 0 });
    let count_rule = |k: JointModelKind, n: usize| {
        let count = JointModel::count(k, n).expect("2..=6 branches have a parameter count");
        let mut cond = json!({
            "properties": {
                "model": { "const": k.to_string() },
                "branches": { "minItems": n, "maxItems": n }
            },
            "required": ["model", "branches"]
        });
        if k == JointModelKind::Uncoupled {
            cond["anyOf"] = json!([{ "not": { "required": ["rigid"] } }, { "properties": { "rigid": empty } }]);
        }
        rule(
            cond,
            json!({ "properties": { "parameters": { "minItems": count, "maxItems": count } } }),
        )
    };
    let mut rules = vec![
        rule(
            kind(JointModelKind::Uncoupled),
            json!({ "properties": { "parameters": { "items": { "exclusiveMinimum": 0 } } } }),
        ),
        rule(
            kind(JointModelKind::Coupled),
            json!({ "properties": { "rigid": empty } }),
        ),
    ];
    for n in 2..=COUNTED_BRANCHES {
        rules.push(count_rule(JointModelKind::Uncoupled, n));
        rules.push(count_rule(JointModelKind::Coupled, n));
    }
    let extras: Map<String, Value> = ["rigid", "zone", "offsets", "kt"]
        .into_iter()
        .map(|f| (f.to_string(), empty.clone()))
        .collect();
    rules.push(rule(kind(JointModelKind::Full), json!({ "properties": extras })));
    for n in 2..=COUNTED_BRANCHES {
        rules.push(count_rule(JointModelKind::Full, n));
    }
    schema.insert("allOf".into(), rules.into());
}
