//! Several platforms in one run, end to end (docs/reference.md: repeated `--bearings B --track T`
//! pairs, in order, and `--stations` beside them): two vehicles, towers beside them, and
//! towers alone through the filter with a walking animal; the bad inputs of such runs.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

mod common;
use common::{f, fails_with, read_summary, summary_error_m, survey};

fn pddf() -> Command {
    Command::cargo_bin("pddf").unwrap()
}

/// Metres per degree of latitude and of longitude at 52° N (flat earth, good to a few
/// centimetres over a kilometre): the towers' bearings below are made here, not by pddf.
const M_LAT: f64 = 111_320.0;
fn m_lon() -> f64 {
    111_320.0 * 52f64.to_radians().cos()
}

/// Two vehicles (a line south of the tag, one east of it, their own mounting biases and
/// noise) as `simulate survey` makes them, and three towers 600 m out whose bearings this
/// test writes itself (a 2° compass error on one, 3° of noise from a fixed list), all
/// seeing a tag at the survey's origin (52° N, 5° E).
fn inputs(dir: &Path) -> (PathBuf, PathBuf, PathBuf, PathBuf) {
    let a = survey(
        dir,
        "a",
        &["--path", "waypoints", "--waypoints=-100,-250;100,-250", "--tag", "0,0", "--bias", "3", "--white", "5"],
    );
    let b = survey(
        dir,
        "b",
        &["--path", "waypoints", "--waypoints", "250,-100;250,100", "--tag", "0,0", "--bias=-4", "--white", "8"],
    );
    let towers = [("T1", 600.0, 0.0), ("T2", -520.0, 300.0), ("T3", -300.0, -520.0)];
    let mut st = String::from("station,lat_deg,lon_deg\n");
    for (name, n, e) in towers {
        st.push_str(&format!("{name},{:.8},{:.8}\n", 52.0 + n / M_LAT, 5.0 + e / m_lon()));
    }
    let noise = [1.2, -2.9, 4.1, -0.7, 2.2, -3.6, 0.4, 5.0, -1.8, 2.7, -4.4, 0.9];
    let mut tb = String::from("timestamp_us,station,bearing_deg\n");
    for k in 0..12 {
        let (name, n, e) = towers[k % 3];
        let az = (0.0 - e).atan2(0.0 - n).to_degrees();
        let bias = if name == "T2" { 2.0 } else { 0.0 };
        let t = 1_765_000_000_000_000i64 + k as i64 * 9_000_000;
        tb.push_str(&format!("{t},{name},{:.3}\n", (az + bias + noise[k]).rem_euclid(360.0)));
    }
    let (sp, tp) = (dir.join("stations.csv"), dir.join("tower-bearings.csv"));
    std::fs::write(&sp, st).unwrap();
    std::fs::write(&tp, tb).unwrap();
    (a, b, sp, tp)
}

fn locate(dir: &Path, name: &str, args: &[&Path], extra: &[&str]) -> serde_json::Value {
    let summary = dir.join(format!("{name}.json"));
    let mut c = pddf();
    c.arg("locate");
    for a in args {
        c.arg(a);
    }
    let o = c
        .args(extra)
        .args(["--particles", "20000", "--summary"])
        .arg(&summary)
        .arg("-o")
        .arg(dir.join(format!("{name}.csv")))
        .output()
        .unwrap();
    assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
    read_summary(&summary)
}

#[test]
fn two_vehicles_and_towers_in_one_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (a, b, st, tb) = inputs(d);
    let (ab, at, bb, bt, truth) =
        (f(&a, "bearings.csv"), f(&a, "track.csv"), f(&b, "bearings.csv"), f(&b, "track.csv"), f(&a, "truth.csv"));
    let opt = |s: &'static str| -> &'static Path { Path::new(s) };
    let both = [
        opt("--bearings"),
        &ab,
        opt("--track"),
        &at,
        opt("--bearings"),
        &bb,
        opt("--track"),
        &bt,
        opt("--truth"),
        &truth,
    ];
    let geo = d.join("both.geojson");
    let s = locate(d, "both", &both, &["--geojson", geo.to_str().unwrap()]);
    let err = summary_error_m(&s);
    eprintln!("two vehicles: {err:.2} m; {}", s["platforms"]);
    assert!(err < 25.0, "two vehicles: {err:.1} m");
    let p = s["platforms"].as_array().unwrap();
    assert_eq!(p.len(), 2, "{s}");
    // The second vehicle's offset against the first: truly −4 − 3 = −7° (the alignment
    // measures it to a few degrees).
    let rel = p[1]["relative_offset_deg"].as_f64().unwrap();
    assert!((rel + 7.0).abs() < 3.0 * p[1]["relative_offset_sd_deg"].as_f64().unwrap().max(1.0), "{rel}");
    let g: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&geo).unwrap()).unwrap();
    let tracks = g["features"].as_array().unwrap().iter().filter(|f| f["properties"]["name"] == "track").count();
    assert_eq!(tracks, 2);
    // Towers beside them, their bearings file anywhere among the --bearings.
    let mut with = vec![opt("--stations"), &st, opt("--bearings"), &tb];
    with.extend_from_slice(&both);
    let s2 = locate(d, "with-towers", &with, &[]);
    assert_eq!(s2["platforms"].as_array().unwrap().len(), 5, "{s2}");
    let err2 = summary_error_m(&s2);
    eprintln!("vehicles and towers: {err2:.2} m; {}", s2["notes"]);
    assert!(err2 < 25.0, "vehicles and towers: {err2:.1} m");
    assert_eq!(s2["bearings"]["read"].as_u64(), Some(s["bearings"]["read"].as_u64().unwrap() + 12));
}

/// Towers alone, the animal walking: one run of the filter over every bearing gives its
/// path as a series of fixes (docs/reference.md's fix rows: one per group of bearings, here two
/// by `--fix-window 60`: readings every 9 s show no bursts, so `auto` would make one), near
/// the truth.
#[test]
fn towers_alone_through_the_filter_give_a_path() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (a, _, st, tb) = inputs(d);
    let truth = f(&a, "truth.csv");
    let args = [Path::new("--stations"), &st, Path::new("--bearings"), &tb, Path::new("--truth"), &truth];
    let s = locate(d, "walk", &args, &["--motion", "random-walk", "--speed-scale", "0.5", "--fix-window", "60"]);
    let text = std::fs::read_to_string(d.join("walk.csv")).unwrap();
    assert!(text.lines().next().unwrap().ends_with(",fix,n_bearings,status"), "{text}");
    let rows: Vec<Vec<&str>> = text.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2, "{text}");
    assert!(rows.iter().all(|r| r[11] == "ok"), "{text}");
    let counted: usize = rows.iter().map(|r| r[10].parse::<usize>().unwrap()).sum();
    assert_eq!(counted, 12, "every tower bearing in a fix");
    let err = summary_error_m(&s);
    // Twelve bearings of 3° from 600 m: about 30 m from each, a few tens together.
    eprintln!("towers through the filter: {err:.2} m");
    assert!(err < 60.0, "{err:.1} m");
}

#[test]
fn several_platforms_bad_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (a, b, st, tb) = inputs(d);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (ab, at, bb, bt) =
        (s(&f(&a, "bearings.csv")), s(&f(&a, "track.csv")), s(&f(&b, "bearings.csv")), s(&f(&b, "track.csv")));
    let (st, tb) = (s(&st), s(&tb));
    // A pair short of its track.
    fails_with(&["locate", "--bearings", &ab, "--track", &at, "--bearings", &bb], &["--bearings", "--track"]);
    // Bearings from stations without the stations.
    fails_with(&["locate", "--bearings", &ab, "--track", &at, "--bearings", &tb], &[&tb, "--stations"]);
    // Stations with no bearings file of theirs.
    fails_with(&["locate", "--stations", &st, "--bearings", &ab, "--track", &at], &["--stations"]);
    // --follow reads one platform.
    fails_with(
        &["locate", "--bearings", &ab, "--track", &at, "--bearings", &bb, "--track", &bt, "--follow"],
        &["--follow"],
    );
    // Lenth's per-fix estimators do not fuse a track.
    fails_with(
        &["locate", "--stations", &st, "--bearings", &tb, "--bearings", &ab, "--track", &at, "--loss", "mle"],
        &["--loss"],
    );
    // A station the stations file does not have.
    let bad = d.join("bad.csv");
    std::fs::write(&bad, "timestamp_us,station,bearing_deg\n1765000000000000,T9,10\n").unwrap();
    fails_with(
        &["locate", "--stations", &st, "--bearings", bad.to_str().unwrap(), "--bearings", &ab, "--track", &at],
        &["T9", "bad.csv"],
    );
    // Nothing is written over an input.
    fails_with(&["locate", "--bearings", &ab, "--track", &at, "--bearings", &bb, "--track", &bt, "-o", &bb], &[&bb]);
}

/// `pddf evaluate --platforms`: a row per case, each with the joint run and every
/// platform alone.
#[test]
fn evaluate_platforms_prints_every_case() {
    let o = pddf().args(["evaluate", "--platforms", "--runs", "1", "--particles", "3000"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    for (case, alone) in [("2 vehicles", 2), ("cart+towers", 2)] {
        let row = text.lines().find(|l| l.starts_with(case)).unwrap_or_else(|| panic!("{text}"));
        // median, p90, ellipse, then the platforms alone: each a figure in metres.
        assert_eq!(row.matches(" m").count(), 3 + alone, "{row}");
    }
}
