//! `pddf simulate survey` and `pddf locate` end to end, and the localizer's bad inputs.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

mod common;
use common::{f, read_summary, summary_error_m, survey};
use serde_json::Value;

fn pddf() -> Command {
    Command::cargo_bin("pddf").unwrap()
}

/// A fresh path for a run summary in `dir`.
fn summary_path(dir: &Path) -> PathBuf {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    dir.join(format!("summary-{}.json", N.fetch_add(1, std::sync::atomic::Ordering::Relaxed)))
}

/// Runs `pddf locate` on a survey's bearings and track with the truth; returns its run
/// summary.
fn locate_on(b: &Path, extra: &[&str]) -> Value {
    let sum = summary_path(b.parent().unwrap());
    pddf()
        .arg("locate")
        .args(extra)
        .arg("--summary")
        .arg(&sum)
        .arg("--bearings")
        .arg(f(b, "bearings.csv"))
        .arg("--track")
        .arg(f(b, "track.csv"))
        .arg("--truth")
        .arg(f(b, "truth.csv"))
        .assert()
        .success();
    read_summary(&sum)
}

/// Runs `pddf locate --particles 20000` on these files with the truth, expects success;
/// returns the run summary and the messages (for the warnings that name files and lines).
fn locate_files(bearings: &Path, track: &Path, truth: &Path, extra: &[&str]) -> (Value, String) {
    let sum = summary_path(bearings.parent().unwrap());
    let out = pddf()
        .args(["locate", "--particles", "20000", "--summary"])
        .arg(&sum)
        .arg("--bearings")
        .arg(bearings)
        .arg("--track")
        .arg(track)
        .arg("--truth")
        .arg(truth)
        .args(extra)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(0), "{err}");
    (read_summary(&sum), err)
}

fn error_m(s: &Value) -> f64 {
    summary_error_m(s)
}

#[test]
fn locate_filter_batch_and_paper_on_a_circle() {
    let dir = tempfile::tempdir().unwrap();
    let b = survey(dir.path(), "c", &["--duration", "90", "--seed", "4", "--bias", "3"]);
    let est = dir.path().join("est.csv");
    let map = dir.path().join("map.png");
    let sum = dir.path().join("run.json");
    pddf()
        .args(["locate", "--particles", "20000", "--crlb", "--summary"])
        .arg(&sum)
        .arg("--bearings")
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
    let s = read_summary(&sum);
    let ours = error_m(&s);
    assert!(ours < 3.0, "{s}");
    // The summary's estimate is the estimates file's last row; the bound is at the truth.
    let e = &s["estimate"];
    assert!(e["ellipse95_major_m"].as_f64().unwrap() >= e["ellipse95_minor_m"].as_f64().unwrap());
    assert_eq!(s["crlb"]["at_truth"], true, "{s}");
    let crlb = s["crlb"]["rms_position_m"].as_f64().unwrap();
    assert!(crlb > 0.0 && ours < 3.0 * crlb, "{s}");
    let csv = std::fs::read_to_string(&est).unwrap();
    let last: Vec<&str> = csv.lines().last().unwrap().split(',').collect();
    assert_eq!(last[0], e["timestamp_us"].to_string());
    assert!((last[3].parse::<f64>().unwrap() - e["east_m"].as_f64().unwrap()).abs() < 1e-3);
    // DESIGN.md's nine columns in their places, then the line of position's four.
    assert!(csv.starts_with(
        "timestamp_us,lat_deg,lon_deg,east_m,north_m,sd_east_m,sd_north_m,cov_en_m2,ess,\
         range_observed,line_bearing_deg,range_min_m,range_max_m\n"
    ));
    assert_eq!(last.len(), 13, "{last:?}");
    assert_eq!(last[9], "1", "a survey around the tag observes its range: {last:?}");
    assert_eq!(s["range"]["range_observed"], true, "{s}");
    assert!(s["gps"]["var_m2"].as_f64().is_some(), "{s}");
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
    let s = locate_on(&b, &["--particles", "20000", "-o", e.to_str().unwrap()]);
    assert!(error_m(&s) < 3.0 && s["truth"]["inside_ellipse95"] == true, "{s}");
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
    std::fs::write(&nocol, "timestamp_us,confidence\n1,0.5\n").unwrap();
    let out =
        pddf().args(["locate", "--bearings"]).arg(&nocol).arg("--track").arg(f(&b, "track.csv")).assert().failure();
    let err = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(err.contains("nocol.csv") && err.contains("bearing_deg"), "{err}");
    // An empty track, and bearings that lie outside the track's span.
    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, "timestamp_us,lat_deg,lon_deg,alt_m,heading_deg\n").unwrap();
    let out = pddf().args(["locate", "--bearings"]).arg(&bearings).arg("--track").arg(&empty).assert().failure();
    assert!(String::from_utf8_lossy(&out.get_output().stderr).contains("empty.csv"));
    let walk = Path::new(env!("CARGO_MANIFEST_DIR")).join("../pddf/tests/data/garmin-stroll-2017.gpx");
    let out = pddf().args(["locate", "--bearings"]).arg(&bearings).arg("--track").arg(&walk).assert().failure();
    let err = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    // Bearings from another year than the track: said with both spans.
    assert_eq!(out.get_output().status.code(), Some(1));
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("2025-12-06T05:46") && err.contains("2017-07-29T14:46:35"), "{err}");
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
    // (The line of position's columns are empty where the range is observed.)
    let last: Vec<f64> = rows.last().unwrap().split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect();
    let j = lines.last().unwrap();
    assert_eq!(j["range_observed"].as_bool(), Some(last[9] == 1.0), "{j}");
    assert_eq!(j["timestamp_us"].as_i64().unwrap(), last[0] as i64);
    assert!((j["east_m"].as_f64().unwrap() - last[3]).abs() < 1e-3);
    assert!((j["north_m"].as_f64().unwrap() - last[4]).abs() < 1e-3);
    assert!(j["ellipse95"]["major_m"].as_f64().unwrap() >= j["ellipse95"]["minor_m"].as_f64().unwrap());
}

/// The real walk (fixes thinned by the watch to 1–12 s apart, no heading): its course over
/// ground comes from fixes at their own spacing, and a tag 40 m beside the middle of the
/// 12.8 km walk, 4.7 km from the first fix, is found with no options.
#[test]
fn a_tag_beside_the_middle_of_a_real_walk_is_found_with_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let walk = Path::new(env!("CARGO_MANIFEST_DIR")).join("../pddf/tests/data/garmin-stroll-2017.gpx");
    let base = dir.path().join("w");
    pddf()
        .args(["simulate", "survey", "--track"])
        .arg(&walk)
        .args(["--tag=-1326.2,-4485.3", "--rate", "10", "--out"])
        .arg(&base)
        .assert()
        .success();
    let (s, _) = locate_files(&f(&base, "bearings.csv"), &walk, &f(&base, "truth.csv"), &[]);
    // The walker never stops: every fix, or all but one (987 with the 4 s course window
    // alone, 988 where it widens along the legs), moves faster than 0.3 m/s.
    let moving = s["inputs"]["moving_fixes"].as_u64().unwrap();
    assert!(s["inputs"]["track_fixes"] == 988 && moving >= 987, "{s}");
    assert_eq!(s["inputs"]["heading_source"], "course_over_ground");
    assert!(error_m(&s) < 10.0 && s["truth"]["inside_ellipse95"] == true, "{s}");
}

/// Bearings from another tool: 1 Hz, no confidence and no σ, as world azimuths. The
/// localizer learns their noise itself and, told the frame, needs no heading.
#[test]
fn bare_world_azimuths_at_one_hertz_locate_like_our_own() {
    let dir = tempfile::tempdir().unwrap();
    let b = survey(dir.path(), "w", &["--duration", "240", "--rate", "1", "--white", "4"]);
    let track = std::fs::read_to_string(f(&b, "track.csv")).unwrap();
    let heads: Vec<(i64, f64)> = track
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            (v[0].parse().unwrap(), v[4].parse().unwrap())
        })
        .collect();
    let bearings = std::fs::read_to_string(f(&b, "bearings.csv")).unwrap();
    let (mut rel, mut world) = (String::from("timestamp_us,bearing_deg\n"), String::from("bearing_deg,timestamp_us\n"));
    for l in bearings.lines().skip(1) {
        let v: Vec<&str> = l.split(',').collect();
        let (t, brg): (i64, f64) = (v[0].parse().unwrap(), v[1].parse().unwrap());
        let h = heads.iter().min_by_key(|(ht, _)| (ht - t).abs()).unwrap().1;
        rel.push_str(&format!("{t},{brg}\n"));
        world.push_str(&format!("{:.3},{t}\n", (brg + h).rem_euclid(360.0)));
    }
    let (pr, pw) = (dir.path().join("rel.csv"), dir.path().join("world.csv"));
    std::fs::write(&pr, rel).unwrap();
    std::fs::write(&pw, world).unwrap();
    let run = |p: &Path, extra: &[&str]| locate_files(p, &f(&b, "track.csv"), &f(&b, "truth.csv"), extra);
    let ((er, _), (ew, _)) = (run(&pr, &[]), run(&pw, &["--bearing-frame", "world"]));
    assert_eq!((&er["inputs"]["heading_source"], &ew["inputs"]["heading_source"]), (&"file".into(), &"world".into()));
    let (a, b) = (error_m(&er), error_m(&ew));
    assert!(a < 3.0 && b < 3.0, "relative {a} m, world {b} m\n{er}\n{ew}");
    // The learned floor stands in for the missing σ: near the 4° the bearings really have.
    let floor = ew["noise"]["floor_deg"].as_f64().unwrap();
    assert!((2.5..6.0).contains(&floor), "{ew}");
    // The ellipse's own sizing is said, and is the same whichever frame the bearings came in.
    let (wr, ww) =
        (er["noise"]["ellipse_widening"].as_f64().unwrap(), ew["noise"]["ellipse_widening"].as_f64().unwrap());
    assert!(wr >= 1.0 && (wr - ww).abs() < 0.05 * wr, "ellipse widened ×{wr} and ×{ww}");
}

/// A radio host whose clock runs 4.2 s behind GPS: `--time-offset auto` finds it on a path
/// that turns, and the estimate is as good as with the clocks agreeing.
#[test]
fn a_clock_offset_is_estimated_from_the_data() {
    let dir = tempfile::tempdir().unwrap();
    let b = survey(dir.path(), "c", &["--path", "figure8", "--path-size", "40", "--duration", "300", "--rate", "50"]);
    let text = std::fs::read_to_string(f(&b, "bearings.csv")).unwrap();
    let mut late = String::new();
    for (i, l) in text.lines().enumerate() {
        if i == 0 {
            late.push_str(l);
        } else {
            let (t, rest) = l.split_once(',').unwrap();
            late.push_str(&format!("{},{rest}", t.parse::<i64>().unwrap() - 4_200_000));
        }
        late.push('\n');
    }
    let p = dir.path().join("late.csv");
    std::fs::write(&p, late).unwrap();
    let (s, _) = locate_files(&p, &f(&b, "track.csv"), &f(&b, "truth.csv"), &["--time-offset", "auto"]);
    let v = s["inputs"]["time_offset_s"].as_f64().unwrap();
    let sd = s["inputs"]["time_offset_sd_s"].as_f64().unwrap();
    assert!((v - 4.2).abs() < 0.3 && sd > 0.0 && sd < 0.3, "{s}");
    assert!(error_m(&s) < 2.0, "{s}");
}

/// A heading from a compass file (`--heading FILE`, docs/reference.md's heading CSV) on a track
/// without one: the same estimate as from the track with its heading column.
#[test]
fn a_heading_file_stands_in_for_the_tracks_heading() {
    let dir = tempfile::tempdir().unwrap();
    let b = survey(dir.path(), "h", &["--duration", "120"]);
    let track = std::fs::read_to_string(f(&b, "track.csv")).unwrap();
    let (mut bare, mut heads) = (String::new(), String::from("timestamp_us,heading_deg\n"));
    for (i, l) in track.lines().enumerate() {
        let v: Vec<&str> = l.split(',').collect();
        bare.push_str(&v[..4].join(","));
        bare.push_str(if i == 0 { ",heading_deg\n" } else { ",\n" });
        if i > 0 {
            heads.push_str(&format!("{},{}\n", v[0], v[4]));
        }
    }
    heads.push_str("garbage\n");
    let (pt, ph) = (dir.path().join("bare.csv"), dir.path().join("compass.csv"));
    std::fs::write(&pt, bare).unwrap();
    std::fs::write(&ph, heads).unwrap();
    let run = |t: &Path, extra: &[&str]| locate_files(&f(&b, "bearings.csv"), t, &f(&b, "truth.csv"), extra);
    let (with_file, said) = run(&pt, &["--heading", ph.to_str().unwrap()]);
    // The garbage line is a warning naming the file and line.
    let garbage_line = std::fs::read_to_string(&ph).unwrap().lines().count();
    assert!(said.contains(&format!("compass.csv:{garbage_line}")), "{said}");
    assert_eq!(with_file["inputs"]["heading_source"], "file");
    let (own, _) = run(&f(&b, "track.csv"), &[]);
    assert!((error_m(&with_file) - error_m(&own)).abs() < 0.05, "{with_file}\n{own}");
    // The heading file is an input: never an output.
    let out = pddf()
        .args(["locate", "--bearings"])
        .arg(f(&b, "bearings.csv"))
        .arg("--track")
        .arg(&pt)
        .args(["--heading", ph.to_str().unwrap(), "-o", ph.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("compass.csv"));
    assert!(
        std::fs::read_to_string(&ph).unwrap().starts_with("timestamp_us,heading_deg\n"),
        "the input was overwritten"
    );
}

/// A bearings file of two tags (a `tag_hz` column) is refused without `--tag-freq` (exit
/// 1, no estimates written), and with it the chosen tag's rows locate that tag.
#[test]
fn several_tags_in_one_file_are_located_one_at_a_time() {
    let dir = tempfile::tempdir().unwrap();
    let b = survey(dir.path(), "s", &["--duration", "90"]);
    let text = std::fs::read_to_string(f(&b, "bearings.csv")).unwrap();
    let mut lines = text.lines();
    let mut two = format!("{},tag_hz\n", lines.next().unwrap());
    for (k, l) in lines.enumerate() {
        // The real tag at 150.1 MHz; a second one at 149.9 MHz whose bearings are 90° off.
        two.push_str(&format!("{l},150100000\n"));
        if k % 2 == 0 {
            let mut c: Vec<String> = l.split(',').map(String::from).collect();
            c[1] = format!("{:.3}", (c[1].parse::<f64>().unwrap() + 90.0) % 360.0);
            two.push_str(&format!("{},149900000\n", c.join(",")));
        }
    }
    let tags = dir.path().join("tags.csv");
    std::fs::write(&tags, two).unwrap();
    let out = dir.path().join("est.csv");
    let run = |extra: &[&str]| {
        pddf()
            .args(["locate", "--particles", "5000", "--bearings"])
            .arg(&tags)
            .arg("--track")
            .arg(f(&b, "track.csv"))
            .arg("-o")
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    assert_eq!(run(&[]).status.code(), Some(1));
    assert!(!out.exists());
    assert!(run(&["--tag-freq", "150.1M"]).status.success());
    let est = std::fs::read_to_string(&out).unwrap();
    let last: Vec<f64> = est.lines().last().unwrap().split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect();
    let truth = std::fs::read_to_string(f(&b, "truth.csv")).unwrap();
    let t: Vec<f64> = truth.lines().nth(1).unwrap().split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect();
    let (dn, de) = ((last[1] - t[1]) * 111_320.0, (last[2] - t[2]) * 111_320.0 * t[1].to_radians().cos());
    // The other tag's bearings, 90° off, would put it tens of metres away; this one's
    // 1-σ here is about 5 m (5000 particles, 90 s).
    assert!(de.hypot(dn) < 10.0, "{:.2} m from the tag", de.hypot(dn));
    assert_eq!(run(&["--tag-freq", "151M"]).status.code(), Some(1));
}

/// World azimuths given as relative bearings on a track without a heading (the course
/// over ground): a warning names `--bearing-frame world`; relative bearings on the same
/// track get no such warning.
#[test]
fn world_azimuths_read_as_relative_say_bearing_frame_world() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let run = |args: &[&str]| {
        let o = pddf().current_dir(p).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(o.status.success(), "{args:?}: {err}");
        err
    };
    for (seed, path) in [("1", "figure8"), ("2", "lawnmower")] {
        let common = ["--path", path, "--path-size", "40", "--duration", "240", "--rate", "10", "--seed", seed];
        run(&[&["simulate", "survey", "--out", "bare", "--no-heading"][..], &common].concat());
        run(&[&["simulate", "survey", "--out", "head"][..], &common].concat());
        // The same bearings turned into world azimuths with the true heading.
        let track = std::fs::read_to_string(p.join("head.track.csv")).unwrap();
        let heading: Vec<(i64, f64)> = track
            .lines()
            .skip(1)
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                (f[0].parse().unwrap(), f[4].parse().unwrap())
            })
            .collect();
        let mut world = String::from("timestamp_us,bearing_deg\n");
        for l in std::fs::read_to_string(p.join("head.bearings.csv")).unwrap().lines().skip(1) {
            let f: Vec<&str> = l.split(',').collect();
            let (t, b): (i64, f64) = (f[0].parse().unwrap(), f[1].parse().unwrap());
            let h = heading[heading.partition_point(|x| x.0 <= t).saturating_sub(1)].1;
            world.push_str(&format!("{t},{:.2}\n", (b + h).rem_euclid(360.0)));
        }
        std::fs::write(p.join("world.csv"), world).unwrap();
        let base = ["--track", "bare.track.csv", "--particles", "5000", "-o", "e.csv"];
        let err = run(&[&["locate", "--bearings", "world.csv"][..], &base].concat());
        assert!(err.contains("give --bearing-frame world"), "{path}: {err}");
        let err = run(&[&["locate", "--bearings", "bare.bearings.csv"][..], &base].concat());
        assert!(!err.contains("--bearing-frame world"), "{path}: {err}");
    }
}

/// Stray fixes, each at the start, the middle and the end of a track, in CSV, GPX and
/// NMEA: a receiver's `0,0` (before its first fix, 1000 s before the survey at the
/// start), a sign flip of the longitude (a `W` for an `E`), a jump of 5° in latitude.
/// Each is left out with a warning naming the file and its line, and the estimate moves
/// by less than 2 m from the clean track's, with the same seed.
#[test]
fn stray_fixes_are_left_out_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("s");
    let o = pddf()
        .args(["simulate", "survey", "--path-size", "40", "--duration", "60", "--seed", "5", "--tag=25,10", "--out"])
        .arg(&base)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let track = std::fs::read_to_string(f(&base, "track.csv")).unwrap();
    let header = track.lines().next().unwrap().to_string();
    let rows: Vec<Vec<String>> = track.lines().skip(1).map(|l| l.split(',').map(String::from).collect()).collect();
    let locate = |track: &Path| -> (f64, f64, String) {
        let out = dir.path().join("est.csv");
        let o = pddf()
            .args(["locate", "--particles", "5000", "--seed", "3", "--bearings"])
            .arg(f(&base, "bearings.csv"))
            .arg("--track")
            .arg(track)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(o.status.success(), "{}: {err}", track.display());
        let est = std::fs::read_to_string(&out).unwrap();
        let last: Vec<f64> =
            est.lines().last().unwrap().split(',').skip(1).take(2).map(|v| v.parse().unwrap()).collect();
        (last[0], last[1], err)
    };
    let write = |name: &str, rows: &[Vec<String>], fmt: &str| -> PathBuf {
        let csv =
            std::iter::once(header.clone()).chain(rows.iter().map(|r| r.join(","))).collect::<Vec<_>>().join("\n");
        let p = dir.path().join(format!("{name}.{fmt}"));
        let text = match fmt {
            "csv" => csv,
            "nmea" => common::nmea_from_track_csv(&csv).concat(),
            _ => {
                let mut g =
                    String::from("<?xml version=\"1.0\"?>\n<gpx version=\"1.1\" creator=\"test\"><trk><trkseg>\n");
                for r in rows {
                    let t: i64 = r[0].parse().unwrap();
                    let when = chrono::DateTime::from_timestamp_micros(t)
                        .unwrap()
                        .to_rfc3339_opts(chrono::SecondsFormat::Micros, true);
                    g.push_str(&format!("<trkpt lat=\"{}\" lon=\"{}\"><time>{when}</time></trkpt>\n", r[1], r[2]));
                }
                g + "</trkseg></trk></gpx>\n"
            }
        };
        std::fs::write(&p, text).unwrap();
        p
    };
    let dist = |a: (f64, f64), b: (f64, f64)| {
        let k = std::f64::consts::PI / 180.0;
        ((b.0 - a.0) * k * 6_371_008.8).hypot((b.1 - a.1) * k * 6_371_008.8 * (a.0 * k).cos())
    };
    for fmt in ["csv", "gpx", "nmea"] {
        // GPX and NMEA carry no heading column: the clean run of the same format is the
        // reference (the heading then comes from the course over ground).
        let clean = locate(&write("clean", &rows, fmt));
        let n = rows.len();
        for (kind, at) in [
            ("zero", 0),
            ("zero", n / 2),
            ("zero", n),
            ("flip", 0),
            ("flip", n / 2),
            ("flip", n - 1),
            ("jump", 0),
            ("jump", n / 2),
            ("jump", n - 1),
        ] {
            let mut r = rows.clone();
            let line = match kind {
                "zero" => {
                    let t: i64 = if at == 0 {
                        r[0][0].parse::<i64>().unwrap() - 1_000_000_000
                    } else {
                        (r[at - 1][0].parse::<i64>().unwrap() + r[at.min(n - 1)][0].parse::<i64>().unwrap()) / 2 + 1
                    };
                    let t = if at == n { r[n - 1][0].parse::<i64>().unwrap() + 500_000 } else { t };
                    let mut z = r[0].clone();
                    (z[0], z[1], z[2]) = (t.to_string(), "0.0".into(), "0.0".into());
                    r.insert(at, z);
                    at
                }
                "flip" => {
                    let lon: f64 = r[at][2].parse().unwrap();
                    r[at][2] = format!("{}", -lon);
                    at
                }
                _ => {
                    let lat: f64 = r[at][1].parse().unwrap();
                    r[at][1] = format!("{}", lat + 5.0);
                    at
                }
            };
            let p = write(&format!("{kind}{at}"), &r, fmt);
            let (lat, lon, err) = locate(&p);
            let moved = dist((clean.0, clean.1), (lat, lon));
            assert!(moved < 2.0, "{fmt} {kind} at fix {at}: the estimate moved {moved:.1} m; {err}");
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            assert!(err.contains(&name) && err.contains("left out"), "{fmt} {kind} at {line}: no warning: {err}");
        }
    }
}

/// A tag 2 km off a 200 m line, the heading taken as exact: the range is not observed,
/// and every output says so. The estimates CSV's last row gives the line (its bearing
/// from the platform, the stretch that holds the tag), the summary the same with the
/// leg that would fix it, the note the sentence; the truth lies on the stretch.
#[test]
fn a_far_tag_is_a_line_of_position_in_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let b = survey(
        dir.path(),
        "far",
        &["--path", "line", "--path-size", "200", "--tag", "0,2000", "--duration", "140", "--seed", "7"],
    );
    let est = dir.path().join("est.csv");
    let sum = dir.path().join("run.json");
    let out = pddf()
        .args(["locate", "--method", "batch", "--no-heading-offset", "--summary"])
        .arg(&sum)
        .arg("--bearings")
        .arg(f(&b, "bearings.csv"))
        .arg("--track")
        .arg(f(&b, "track.csv"))
        .arg("--truth")
        .arg(f(&b, "truth.csv"))
        .arg("-o")
        .arg(&est)
        .assert()
        .success();
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(stderr.contains("range unobserved: the tag is on the line at"), "{stderr}");
    let s = read_summary(&sum);
    let r = &s["range"];
    assert_eq!(r["range_observed"], false, "{s}");
    let (lo, hi) = (r["range_min_m"].as_f64().unwrap(), r["range_max_m"].as_f64().unwrap());
    assert!(r["fixing_leg_m"].as_f64().unwrap() > 200.0, "{s}");
    let csv = std::fs::read_to_string(&est).unwrap();
    let last: Vec<&str> = csv.lines().last().unwrap().split(',').collect();
    assert_eq!(last[9], "0", "{last:?}");
    assert!((last[11].parse::<f64>().unwrap() - lo).abs() < 0.1 && (last[12].parse::<f64>().unwrap() - hi).abs() < 0.1);
    // The truth (2 km north of the origin) from the platform at the end: on the stretch,
    // and along the line's bearing within the ellipse's width.
    let (flat, flon) = (r["from_lat_deg"].as_f64().unwrap(), r["from_lon_deg"].as_f64().unwrap());
    let truth = std::fs::read_to_string(f(&b, "truth.csv")).unwrap();
    let row: Vec<f64> =
        truth.lines().last().unwrap().split(',').filter_map(|x| x.parse::<f64>().ok()).collect::<Vec<_>>();
    let header: Vec<&str> = truth.lines().next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (tlat, tlon) = (row[col("tag_lat_deg")], row[col("tag_lon_deg")]);
    let k = std::f64::consts::PI / 180.0;
    let (dn, de) = ((tlat - flat) * k * 6_371_008.8, (tlon - flon) * k * 6_371_008.8 * (flat * k).cos());
    let range = de.hypot(dn);
    assert!((lo..=hi).contains(&range), "truth at {range:.0} m, stretch {lo:.0}–{hi:.0} m");
    let off = pddf::angle::diff_deg(de.atan2(dn).to_degrees(), r["line_bearing_deg"].as_f64().unwrap());
    assert!(off.abs() < 2.0, "the line is {off:.2}° off the truth");
}

/// The estimates written to standard output into a pipe that is closed at once
/// (`pddf locate … | head -0`): no error and exit 0, as for `head`, where a closed pipe
/// is no fault of the run's (the library's `Error::Io` recognised by its kind).
#[test]
fn a_closed_pipe_downstream_is_not_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let b = survey(dir.path(), "pipe", &["--duration", "60"]);
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("pddf"))
        .args(["locate", "--particles", "2000", "--bearings"])
        .arg(f(&b, "bearings.csv"))
        .arg("--track")
        .arg(f(&b, "track.csv"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(!err.contains("error"), "{err}");
}
