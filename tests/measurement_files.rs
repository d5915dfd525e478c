//! A readings file and its covariance sidecar read together (`io::read_measurements`): what a
//! Rust caller gets is what the Python `read_csv` gets, the same reader and checks. Simulated
//! reference-point readings (V_m not diagonal) written by the crate's two writers and read back.
#![allow(non_snake_case)]

use flexjoint::io::covariance::{sha256_hex, sidecar_path, write_covariance};
use flexjoint::io::{read_measurements, write_readings, CovarianceSource, IoError};
use flexjoint::simulate::{simulate, SimulateOptions};
use flexjoint::{examples, Error, Structure};

/// A fresh directory under the system's temporary one (removed at the end of each test).
fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("flexjoint-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn the_pair_reads_back_and_a_stale_or_missing_sidecar_is_named() {
    let dir = scratch("pair");
    let s = Structure::build(&examples::cube::cube()).unwrap();
    let opts = SimulateOptions {
        cases: Some(3),
        seed: 11,
        ..Default::default()
    };
    let sim = simulate(&s, &s.nominal_parameters(), &s.sensor_set("joint").unwrap(), &opts).unwrap();
    assert!(
        (0..sim.V_m.nrows()).any(|i| (0..i).any(|j| sim.V_m[(i, j)] != 0.0)),
        "V_m is diagonal"
    );
    let csv = write_readings(&sim.readings).unwrap();
    let path = dir.join("m.csv").to_string_lossy().into_owned();
    std::fs::write(&path, &csv).unwrap();
    std::fs::write(
        sidecar_path(&path),
        write_covariance(sim.V_m.as_ref(), &csv, "m.csv").unwrap(),
    )
    .unwrap();

    let m = read_measurements(&path, &CovarianceSource::Auto).unwrap();
    assert_eq!(m.readings, sim.readings);
    assert_eq!(m.V_m.as_ref(), Some(&sim.V_m), "17 digits round-trip to the bit");
    assert_eq!(m.sha256, sha256_hex(csv.as_bytes()));
    assert_eq!(
        m.lines,
        (2..2 + sim.readings.len()).collect::<Vec<_>>(),
        "the header is line 1"
    );
    assert!(m.notes.is_empty() && m.covariance.as_ref().unwrap().path == sidecar_path(&path));
    let real = std::fs::canonicalize(&path).unwrap().to_string_lossy().into_owned();
    assert_eq!(m.realpath.as_deref(), Some(real.as_str()));
    let d = read_measurements(&path, &CovarianceSource::Diagonal).unwrap();
    assert!(d.V_m.is_none() && d.covariance.is_none() && d.notes.is_empty());

    // The readings changed under their sidecar: refused, and neither file touched.
    let changed = csv.replacen(",7,", ",7, ", 1);
    std::fs::write(&path, &changed).unwrap();
    let before = std::fs::read(sidecar_path(&path)).unwrap();
    let e = read_measurements(&path, &CovarianceSource::Auto).unwrap_err();
    assert!(matches!(&e, Error::Io(IoError::CovarianceStale { .. })), "{e}");
    assert!(e.to_string().contains("written for other readings"), "{e}");
    assert_eq!(std::fs::read(sidecar_path(&path)).unwrap(), before);
    assert_eq!(std::fs::read_to_string(&path).unwrap(), changed);

    // No sidecar: V_m from the sigma column, and a note that says so.
    std::fs::remove_file(sidecar_path(&path)).unwrap();
    let n = read_measurements(&path, &CovarianceSource::Auto).unwrap();
    assert!(
        n.V_m.is_none() && n.notes.len() == 1 && n.notes[0].contains("V_m is diagonal"),
        "{:?}",
        n.notes
    );
    // A Rust caller hands the note to the estimator, which puts it first.
    let p = flexjoint::identify::Problem::new(&s, &n.readings, n.V_m.clone()).unwrap();
    let o = flexjoint::identify::Options {
        input_notes: n.notes.clone(),
        ..Default::default()
    };
    let est = flexjoint::identify::identify(&p, &s.nominal_parameters(), &o).unwrap();
    assert_eq!(est.notes.first(), n.notes.first());
    let e = read_measurements(&path, &CovarianceSource::File(sidecar_path(&path))).unwrap_err();
    assert!(matches!(&e, Error::Io(IoError::Read { what: "covariance", .. })), "{e}");
    assert!(e.to_string().starts_with("cannot read covariance '"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bytes_that_are_not_utf8_are_named_with_their_offset() {
    let dir = scratch("utf8");
    let path = dir.join("m.csv").to_string_lossy().into_owned();
    std::fs::write(&path, b"case,node,branch,dof,value,sigma\n\xff\n").unwrap();
    let e = read_measurements(&path, &CovarianceSource::Diagonal).unwrap_err();
    assert!(matches!(&e, Error::Io(IoError::NotUtf8 { byte: 33, .. })), "{e}");
    assert!(e.to_string().contains("m.csv"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
