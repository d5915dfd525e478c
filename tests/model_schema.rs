//! The shipped JSON Schema of the model file is the one generated from the Rust types
//! (flexjoint::frame::schema), byte for byte. This test is the CI check; with
//! FLEXJOINT_BLESS_SCHEMA=1 it rewrites the file instead.

use flexjoint::frame::schema::{model_schema_text, COUNTED_BRANCHES};
use std::path::{Path, PathBuf};

const BLESS: &str = "FLEXJOINT_BLESS_SCHEMA=1 cargo test --test model_schema";

fn shipped() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("python/flexjoint/model.schema.json")
}

/// Write `text` to `path` so that a reader (or an interrupted run) never sees half a file:
/// a temporary file in the same directory (same file system), then a rename over the target.
fn write_atomically(path: &Path, text: &str) {
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text).unwrap_or_else(|e| panic!("writing {}: {e}", tmp.display()));
    std::fs::rename(&tmp, path).unwrap_or_else(|e| panic!("renaming {} to {}: {e}", tmp.display(), path.display()));
}

#[test]
fn shipped_schema_is_the_generated_one() {
    let generated = model_schema_text();
    let path = shipped();
    if std::env::var("FLEXJOINT_BLESS_SCHEMA").as_deref() == Ok("1") {
        write_atomically(&path, &generated);
        return;
    }
    let on_disk =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("reading {}: {e}; run `{BLESS}`", path.display()));
    if on_disk != generated {
        let line = on_disk
            .lines()
            .zip(generated.lines())
            .position(|(a, b)| a != b)
            .unwrap_or_else(|| on_disk.lines().count().min(generated.lines().count()))
            + 1;
        panic!(
            "{} is not the schema generated from the model types (src/frame/model.rs), first difference at line {line}; \
             regenerate it with `{BLESS}` and commit the result",
            path.display()
        );
    }
}

#[test]
fn generated_schema_has_the_files_header() {
    let schema: serde_json::Value = serde_json::from_str(&model_schema_text()).unwrap();
    assert_eq!(schema["$schema"], "https://json-schema.org/draft/2020-12/schema");
    assert_eq!(schema["$id"], "urn:flexjoint:model:1");
    assert_eq!(
        schema["title"],
        format!("flexjoint model file ({})", flexjoint::frame::model::MODEL_FORMAT)
    );
    assert_eq!(
        schema["properties"]["format"]["const"],
        flexjoint::frame::model::MODEL_FORMAT
    );
    assert!(model_schema_text().ends_with("}\n"));
    // The Model doc comment (the schema's description) names the bound of the count rules.
    let bound = format!("joints of up to {COUNTED_BRANCHES} branches");
    assert!(
        schema["description"].as_str().unwrap().contains(&bound),
        "the description does not say '{bound}'"
    );
}
