//! The readings CSV reader on arbitrary bytes: `io::parse_readings`. No input may panic;
//! readings that parse have finite values and positive finite sigmas, and the one writer
//! writes them so that they read back identically.
#![no_main]

use flexjoint::io::{parse_readings, write_readings};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // A file that is not UTF-8 is refused by `read_readings` before parsing (a named IoError).
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(rows) = parse_readings(text, "fuzz.csv") else {
        return;
    };
    for r in &rows {
        assert!(r.value.is_finite(), "value {} read from {text:?}", r.value);
        if let Some(s) = r.sigma {
            assert!(s.is_finite() && s > 0.0, "sigma {s} read from {text:?}");
        }
    }
    let written = write_readings(&rows).expect("readings that were read are written");
    let back = parse_readings(&written, "written").expect("written readings read back");
    assert_eq!(back, rows, "write/read round trip");
});
