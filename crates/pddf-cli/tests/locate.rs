//! `pddf simulate survey` and `pddf locate` end to end, and the localizer's bad inputs.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn pddf() -> Command {
    Command::cargo_bin("pddf").unwrap()
}

fn survey(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let base = dir.join(name);
    pddf().args(["simulate", "survey", "--out"]).arg(&base).args(extra).assert().success();
    base
}

fn f(base: &Path, ext: &str) -> PathBuf {
    PathBuf::from(format!("{}.{ext}", base.display()))
}

/// Runs `pddf locate` on a survey's bearings and track with the truth; returns stderr.
fn locate_on(b: &Path, extra: &[&str]) -> String {
    let out = pddf()
        .arg("locate")
        .args(extra)
        .arg("--bearings")
        .arg(f(b, "bearings.csv"))
        .arg("--track")
        .arg(f(b, "track.csv"))
        .arg("--truth")
        .arg(f(b, "truth.csv"))
        .assert()
        .success();
    String::from_utf8_lossy(&out.get_output().stderr).to_string()
}

fn error_m(stderr: &str) -> f64 {
    let l = stderr.lines().find(|l| l.contains("error against truth")).unwrap_or_else(|| panic!("{stderr}"));
    l.split("truth: ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap()
}

#[test]
fn locate_filter_batch_and_paper_on_a_circle() {
    let dir = tempfile::tempdir().unwrap();
    let b = survey(dir.path(), "c", &["--duration", "90", "--seed", "4", "--bias", "3"]);
    let est = dir.path().join("est.csv");
    let map = dir.path().join("map.png");
    let out = pddf()
        .args(["locate", "--particles", "20000", "--crlb", "--bearings"])
        .arg(f(&b, "bearings.csv"))
        .arg("--track")
        .arg(f(&b, "track.csv"))
        .arg("--truth")
        .arg(f(&b, "truth.csv"))
        .arg("-o")
        .arg(&est)
        .arg("--map")
        .arg(&map)
        .arg("--geojson")
        .arg(dir.path().join("m.geojson"))
        .arg("--kml")
        .arg(dir.path().join("m.kml"))
        .assert()
        .success();
    let err = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    let ours = error_m(&err);
    assert!(ours < 3.0, "{err}");
    assert!(err.contains("95 % ellipse") && err.contains("Cramér–Rao"), "{err}");
    let csv = std::fs::read_to_string(&est).unwrap();
    assert!(csv.starts_with("timestamp_us,lat_deg,lon_deg,east_m,north_m,sd_east_m,sd_north_m,cov_en_m2,ess\n"));
    assert!(csv.lines().count() > 100 && !csv.contains("NaN"));
    assert!(std::fs::metadata(&map).unwrap().len() > 10_000);
    assert!(dir.path().join("map-error.png").exists());
    let gj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("m.geojson")).unwrap()).unwrap();
    assert_eq!(gj["type"], "FeatureCollection");
    assert!(error_m(&locate_on(&b, &["--method", "batch"])) < 3.0);
    let p = error_m(&locate_on(&b, &["--preset", "paper", "--particles", "20000", "-o", "/dev/null"]));
    assert!(ours < p, "ours {ours} m, paper preset {p} m");
}

#[test]
fn signal_off_and_outliers_do_not_drag_the_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let b = survey(dir.path(), "o", &["--duration", "180", "--off", "60,120", "--outliers", "0.1", "--seed", "9"]);
    let e = dir.path().join("e.csv");
    let err = locate_on(&b, &["--particles", "20000", "-o", e.to_str().unwrap()]);
    assert!(error_m(&err) < 3.0 && err.contains("truth inside"), "{err}");
}

#[test]
fn real_walk_track_and_bad_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let b = survey(dir.path(), "g", &["--duration", "90"]);
    let bearings = f(&b, "bearings.csv");
    // A garbage line, a NaN and a confidence out of range: warnings naming the lines.
    let mut text = std::fs::read_to_string(&bearings).unwrap();
    text.insert_str(text.find('\n').unwrap() + 1, "garbage\n1765000000000001,NaN,0.9,1,\n1765000000000002,10,7,1,\n");
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, text).unwrap();
    let out = pddf()
        .args(["locate", "--particles", "5000", "--bearings"])
        .arg(&bad)
        .arg("--track")
        .arg(f(&b, "track.csv"))
        .arg("-o")
        .arg(dir.path().join("e.csv"))
        .assert()
        .success();
    let err = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(err.contains("bad.csv:2") && err.contains("bad.csv:3") && err.contains("bad.csv:4"), "{err}");
    // A missing column is an error naming the file.
    let nocol = dir.path().join("nocol.csv");
    std::fs::write(&nocol, "timestamp_us,bearing_deg\n1,2\n").unwrap();
    let out =
        pddf().args(["locate", "--bearings"]).arg(&nocol).arg("--track").arg(f(&b, "track.csv")).assert().failure();
    let err = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(err.contains("nocol.csv") && err.contains("confidence"), "{err}");
    // An empty track, and bearings that lie outside the track's span.
    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, "timestamp_us,lat_deg,lon_deg,alt_m,heading_deg\n").unwrap();
    let out = pddf().args(["locate", "--bearings"]).arg(&bearings).arg("--track").arg(&empty).assert().failure();
    assert!(String::from_utf8_lossy(&out.get_output().stderr).contains("empty.csv"));
    let walk = Path::new(env!("CARGO_MANIFEST_DIR")).join("../pddf/tests/data/garmin-stroll-2017.gpx");
    let out = pddf().args(["locate", "--bearings"]).arg(&bearings).arg("--track").arg(&walk).assert().failure();
    let err = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(err.contains("usable observation windows") && !err.contains("panicked"), "{err}");
}

#[test]
fn json_lines_carry_the_same_estimates_as_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let b = survey(dir.path(), "j", &["--duration", "40", "--path-size", "30"]);
    let csv = dir.path().join("j-est.csv");
    let jsonl = dir.path().join("j-est.jsonl");
    locate_on(&b, &["--particles", "5000", "-o", csv.to_str().unwrap()]);
    locate_on(&b, &["--particles", "5000", "--format", "jsonl", "-o", jsonl.to_str().unwrap()]);
    let csv = std::fs::read_to_string(csv).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    let lines: Vec<serde_json::Value> =
        std::fs::read_to_string(jsonl).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(rows.len(), lines.len());
    let last: Vec<f64> = rows.last().unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    let j = lines.last().unwrap();
    assert_eq!(j["timestamp_us"].as_i64().unwrap(), last[0] as i64);
    assert!((j["east_m"].as_f64().unwrap() - last[3]).abs() < 1e-3);
    assert!((j["north_m"].as_f64().unwrap() - last[4]).abs() < 1e-3);
    assert!(j["ellipse95"]["major_m"].as_f64().unwrap() >= j["ellipse95"]["minor_m"].as_f64().unwrap());
}
