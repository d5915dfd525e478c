//! The JSON model reader on arbitrary bytes: `io::model_from_json`, then the loader's
//! validation (`Structure::build`). No input may panic; a model that reads has only finite
//! numbers and survives the writer and the reader again unchanged.
#![no_main]

use flexjoint::io::{model_from_json, model_to_json};
use flexjoint::{Model, Structure};
use libfuzzer_sys::fuzz_target;

/// Every floating-point number of a model, with where it is.
fn numbers(m: &Model) -> Vec<(String, f64)> {
    let mut out = vec![];
    for n in &m.nodes {
        out.extend(n.xyz.iter().map(|&v| (format!("node {} xyz", n.id), v)));
    }
    for s in &m.sections {
        for v in [s.E, s.G, s.A, s.Iy, s.Iz, s.Iyz, s.J] {
            out.push((format!("section {}", s.id), v));
        }
        out.extend(
            s.Asy
                .iter()
                .chain(&s.Asz)
                .map(|&v| (format!("section {} shear area", s.id), v)),
        );
    }
    for e in &m.elements {
        out.extend(
            e.orientation
                .iter()
                .flatten()
                .map(|&v| (format!("element {} orientation", e.id), v)),
        );
    }
    for s in &m.supports {
        out.extend(s.springs.iter().map(|g| (format!("support {} spring", s.node), g.k)));
    }
    for j in &m.joints {
        out.extend(j.parameters.iter().map(|&v| (format!("joint {} parameter", j.id), v)));
        out.extend(
            j.offsets
                .iter()
                .flatten()
                .map(|&v| (format!("joint {} offset", j.id), v)),
        );
        out.extend(j.kt.iter().flatten().map(|&v| (format!("joint {} kt", j.id), v)));
    }
    for c in &m.load_cases {
        out.extend(c.loads.iter().map(|l| (format!("case {} load", c.name), l.value)));
    }
    for c in &m.sensor_corrections {
        out.push((format!("sensor correction at node {}", c.node), c.gain));
        out.push((format!("sensor correction at node {}", c.node), c.bias));
    }
    out
}

fuzz_target!(|data: &[u8]| {
    // A file that is not UTF-8 is refused by `read_model` before parsing (a named IoError).
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(model) = model_from_json(text, "fuzz.json") else {
        return;
    };
    for (what, v) in numbers(&model) {
        assert!(v.is_finite(), "{what}: {v} read from {text:?}");
    }
    let written = model_to_json(&model);
    let back = model_from_json(&written, "written").expect("a model that was read is written readably");
    assert_eq!(back, model, "write/read round trip");
    let _ = Structure::build(&model);
});
