//! JSON model files.

use super::IoError;
use crate::frame::model::{Model, MODEL_FORMAT};
use crate::frame::FrameError;
use crate::Error;

/// Parse a model from JSON text; `source_name` names it in errors.
///
/// # Errors
///
/// - [`FrameError::Format`] when the JSON has a `format` other than the model format, or
///   none.
/// - [`IoError::Json`] with the line and column when the text is not JSON or not a model.
pub fn model_from_json(text: &str, source_name: &str) -> Result<Model, Error> {
    // Check the format tag first, so a wrong version reads as such rather than as a
    // missing field.
    if let Ok(v) = serde_json::from_str::<serde_json::Value>(text) {
        match v.get("format").and_then(|f| f.as_str()) {
            Some(MODEL_FORMAT) => {}
            Some(other) => {
                return Err(FrameError::Format {
                    found: other.into(),
                    expected: MODEL_FORMAT,
                }
                .into())
            }
            None => {
                return Err(FrameError::Format {
                    found: "(missing)".into(),
                    expected: MODEL_FORMAT,
                }
                .into())
            }
        }
    }
    serde_json::from_str::<Model>(text).map_err(|e| {
        IoError::Json {
            source_name: source_name.into(),
            line: e.line(),
            column: e.column(),
            message: json_message(&e),
        }
        .into()
    })
}

/// serde_json's message without its trailing " at line L column C" (the error says the position
/// once, in front).
pub fn json_message(e: &serde_json::Error) -> String {
    let full = e.to_string();
    let tail = format!(" at line {} column {}", e.line(), e.column());
    full.strip_suffix(&tail).unwrap_or(&full).to_string()
}

/// Read a model file (read-only).
///
/// # Errors
///
/// [`IoError::Read`] when the file cannot be read, else the errors of [`model_from_json`].
pub fn read_model(path: &str) -> Result<Model, Error> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::Read {
        what: "model",
        path: path.into(),
        message: e.to_string(),
    })?;
    model_from_json(&text, path)
}

/// Pretty JSON of a model.
///
/// # Panics
///
/// If serde_json refuses to serialize the model; a `Model`'s maps have string keys, so this
/// does not happen.
pub fn model_to_json(model: &Model) -> String {
    serde_json::to_string_pretty(model).expect("a Model always serializes")
}
