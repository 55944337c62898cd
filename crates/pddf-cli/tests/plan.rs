//! `pddf plan`: the next leg as docs/reference.md's Plan JSON, kept inside a geofence, and
//! bad input refused with a clear error.

use std::path::Path;
use std::process::Command;

fn pddf() -> Command {
    Command::new(assert_cmd::cargo::cargo_bin("pddf"))
}

/// A cart's 40 s along a line, the tag 400 m to the north: the range is poorly seen.
fn survey(dir: &Path) {
    let o = pddf()
        .args(["simulate", "survey", "--path", "line", "--path-size", "100", "--speed", "5", "--duration", "40"])
        .args(["--tag", "0,400", "--out"])
        .arg(dir.join("s"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn plan(dir: &Path, extra: &[&str]) -> std::process::Output {
    pddf()
        .args(["plan", "--bearings"])
        .arg(dir.join("s.bearings.csv"))
        .arg("--track")
        .arg(dir.join("s.track.csv"))
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn the_plan_is_json_inside_the_fence_and_beats_holding_the_course() {
    let dir = tempfile::tempdir().unwrap();
    survey(dir.path());
    // A fence 300 m wide, from 60 m south of the line to 600 m north.
    let fence = dir.path().join("fence.csv");
    std::fs::write(&fence, "lat_deg,lon_deg\n51.99946,4.99781\n51.99946,5.00219\n52.0054,5.00219\n52.0054,4.99781\n")
        .unwrap();
    for criterion in ["time-to-fix", "fisher", "entropy"] {
        let out = dir.path().join(format!("plan-{criterion}.json"));
        let o = plan(
            dir.path(),
            &["--geofence", fence.to_str().unwrap(), "--criterion", criterion, "--output", out.to_str().unwrap()],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        let wps = j["waypoints"].as_array().unwrap();
        assert!(wps.len() >= 6, "{j}");
        let mut last_t = 0.0;
        for w in wps {
            let (lat, lon, t) =
                (w["lat_deg"].as_f64().unwrap(), w["lon_deg"].as_f64().unwrap(), w["t_offset_s"].as_f64().unwrap());
            assert!((51.99946..52.0054).contains(&lat) && (4.99781..5.00219).contains(&lon), "{w} outside the fence");
            assert!(t > last_t);
            last_t = t;
        }
        assert!((last_t - 15.0).abs() < 1e-9, "a 15 s leg: {last_t}");
        let after = j["ellipse95_after"]["major_m"].as_f64().unwrap();
        let now = j["estimate"]["ellipse95"]["major_m"].as_f64().unwrap();
        assert!(after < now, "{criterion}: {after} m after against {now} m now");
        let fix = j["time_to_fix_s"].as_f64().unwrap();
        let hold = j["time_to_fix_holding_s"].as_f64().unwrap_or(f64::INFINITY);
        eprintln!("{criterion}: heading {} fix {fix} s, holding {hold} s; {err}", j["heading_deg"]);
        assert!(fix < hold, "{criterion}: {fix} s against {hold} s holding");
        assert_eq!(j["criterion"].as_str().unwrap(), criterion);
    }
}

/// A keep-out circle across the way the planner took: the new leg keeps out of it.
#[test]
fn a_keep_out_circle_is_kept_out_of() {
    let dir = tempfile::tempdir().unwrap();
    survey(dir.path());
    let first: serde_json::Value = serde_json::from_slice(&plan(dir.path(), &[]).stdout).unwrap();
    let wps = first["waypoints"].as_array().unwrap();
    let mid = &wps[wps.len() / 2];
    let (lat, lon) = (mid["lat_deg"].as_f64().unwrap(), mid["lon_deg"].as_f64().unwrap());
    let circle = format!("{lat},{lon},25");
    let o = plan(dir.path(), &["--keep-out", &circle]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let frame = pddf::geo::LocalFrame::new(pddf::geo::LatLon { lat_deg: lat, lon_deg: lon, alt_m: 0.0 });
    for w in j["waypoints"].as_array().unwrap() {
        let (e, n) = frame.en(w["lat_deg"].as_f64().unwrap(), w["lon_deg"].as_f64().unwrap());
        assert!(e.hypot(n) > 25.0, "{w} is {:.1} m from the keep-out circle's centre", e.hypot(n));
    }
    let o = plan(dir.path(), &["--keep-out", "52,5"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--keep-out"));
}

#[test]
fn bad_plans_are_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    survey(dir.path());
    let away = dir.path().join("away.csv");
    std::fs::write(&away, "52.1,5.1\n52.2,5.1\n52.2,5.2\n").unwrap();
    let o = plan(dir.path(), &["--geofence", away.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("outside the geofence"), "{err}");
    let two = dir.path().join("two.csv");
    std::fs::write(&two, "52.1,5.1\n52.2,5.1\n").unwrap();
    let err = String::from_utf8_lossy(&plan(dir.path(), &["--geofence", two.to_str().unwrap()]).stderr).into_owned();
    assert!(err.contains("two.csv") && err.contains("three vertices"), "{err}");
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "52.1,5.1\nnorth,5.1\n52.2,5.2\n").unwrap();
    let err = String::from_utf8_lossy(&plan(dir.path(), &["--geofence", bad.to_str().unwrap()]).stderr).into_owned();
    assert!(err.contains("bad.csv:2"), "{err}");
    // The plan never written over an input.
    let track = dir.path().join("s.track.csv");
    let err = String::from_utf8_lossy(&plan(dir.path(), &["--output", track.to_str().unwrap()]).stderr).into_owned();
    assert!(err.contains("--output"), "{err}");
}

/// `pddf evaluate --planner`: a row per noise preset and signal for the patterns asked
/// for, a tag 100 m off found by the greedy baseline; an unknown pattern named.
#[test]
fn the_closed_loop_table_prints_its_rows() {
    let o = pddf()
        .args(["evaluate", "--planner", "--runs", "2", "--ranges", "100", "--patterns", "homing (greedy)"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8(o.stdout).unwrap();
    let rows: Vec<&str> = out.lines().filter(|l| l.starts_with("| 100 m |")).collect();
    assert_eq!(rows.len(), 4, "{out}");
    for r in &rows {
        let cells: Vec<&str> = r.split('|').map(str::trim).collect();
        assert_eq!(cells[4], "homing (greedy)", "{r}");
        let t: f64 = cells[5].parse().unwrap_or_else(|_| panic!("no median time: {r}"));
        // 100 m at 10 m/s: found within a few legs, and not before the localizer starts.
        assert!((5.0..300.0).contains(&t), "{r}");
    }
    let o = pddf().args(["evaluate", "--planner", "--patterns", "spiral"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("--patterns") && err.contains("spiral") && err.contains("homing (greedy)"),
        "{err}"
    );
}
