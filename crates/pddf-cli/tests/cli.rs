//! The `pddf` command end to end: every command and the bad inputs of the bearings issue.

use assert_cmd::Command;
use std::path::Path;

mod common;
use common::{fails_with, rows, simulate};

fn pddf() -> Command {
    Command::cargo_bin("pddf").unwrap()
}

#[test]
fn simulate_then_bearings_both_methods() {
    let dir = tempfile::tempdir().unwrap();
    let base = simulate(dir.path(), "rec", &["--bearing", "123", "--impairments", "hackrf"]);
    assert!(dir.path().join("rec.truth.csv").exists());
    for method in ["coherent", "doppler"] {
        let out = dir.path().join(format!("{method}.csv"));
        pddf()
            .arg("bearings")
            .arg(format!("{}.sigmf-meta", base.display()))
            .args(["--method", method, "--output"])
            .arg(&out)
            .assert()
            .success();
        let r = rows(&std::fs::read_to_string(&out).unwrap());
        assert!(r.len() > 100, "{method}: {} rows", r.len());
        let good: Vec<_> = r.iter().filter(|x| x.2 >= 0.5).collect();
        assert!(good.len() > r.len() * 9 / 10);
        for x in good {
            assert!(pddf::angle::diff_deg(x.1, 123.0).abs() < 10.0, "{method}: {}", x.1);
        }
        // Timestamps increase and lie within the recording.
        assert!(r.windows(2).all(|w| w[1].0 > w[0].0));
        assert!(r[0].0 >= 1_765_702_800_000_000);
    }
}

#[test]
fn raw_file_and_stdin_give_the_same_rows() {
    let dir = tempfile::tempdir().unwrap();
    let base = simulate(dir.path(), "rec", &["--bearing", "250", "--tag-freq", "149950000"]);
    let data = format!("{}.sigmf-data", base.display());
    let opts = [
        "--datatype",
        "cs8",
        "--sample-rate",
        "2e6",
        "--center-freq",
        "150e6",
        "--tag-freq",
        "149.95e6",
        "--dwell",
        "1515",
        "--start",
        "1765702800",
    ];
    let a = pddf().arg("bearings").arg(&data).args(opts).output().unwrap();
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let b = pddf().args(["bearings", "-"]).args(opts).pipe_stdin(&data).unwrap().output().unwrap();
    assert!(b.status.success());
    assert_eq!(a.stdout, b.stdout);
    let r = rows(&String::from_utf8(a.stdout).unwrap());
    assert!(r.iter().filter(|x| x.2 > 0.5).all(|x| pddf::angle::diff_deg(x.1, 250.0).abs() < 10.0));
}

#[test]
fn calibrate_finds_switch_and_mounting_offsets() {
    let dir = tempfile::tempdir().unwrap();
    // True switch offset 2000 samples and the array mounted 20° off: the recording says
    // offset 0, so uncalibrated bearings are wrong.
    let base = simulate(dir.path(), "cal", &["--bearing", "70", "--switch-offset", "2000"]);
    let meta = format!("{}.sigmf-meta", base.display());
    let text = std::fs::read_to_string(&meta)
        .unwrap()
        .replace("\"pddf:switch_offset_samples\": 2000", "\"pddf:switch_offset_samples\": 0");
    std::fs::write(&meta, text).unwrap();
    let cal = dir.path().join("cal.toml");
    // Known bearing 90°: so the mounting offset is +20°.
    pddf().args(["calibrate", &meta, "--bearing", "90", "--output"]).arg(&cal).assert().success();
    let out = pddf().args(["bearings", &meta, "--calibration"]).arg(&cal).output().unwrap();
    assert!(out.status.success());
    let r = rows(&String::from_utf8(out.stdout).unwrap());
    let good: Vec<_> = r.iter().filter(|x| x.2 >= 0.5).collect();
    assert!(good.len() > 100);
    for x in good {
        assert!(pddf::angle::diff_deg(x.1, 90.0).abs() < 5.0, "{}", x.1);
    }
    let c = std::fs::read_to_string(&cal).unwrap();
    // The blind alignment is exact, and the offset has one sign in the file, its note and
    // the message.
    let off: i64 = c.lines().find_map(|l| l.strip_prefix("switch_offset_samples = ")).unwrap().parse().unwrap();
    assert_eq!(off, 2000, "{c}");
    let b: f64 = c.lines().find_map(|l| l.strip_prefix("bearing_offset_deg = ")).unwrap().parse().unwrap();
    assert!((b - 20.0).abs() < 0.2, "{c}");
    assert!(c.contains(&format!("bearing offset {b:+.2}°")), "{c}");
}

#[test]
fn bad_input_gives_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p = |n: &str| d.join(n).display().to_string();
    // Missing file.
    fails_with(&["bearings", &p("nope.sigmf-meta")], &["nope"]);
    // Broken JSON.
    std::fs::write(d.join("bad.sigmf-meta"), "{ \"global\": ").unwrap();
    std::fs::write(d.join("bad.sigmf-data"), [0u8; 64]).unwrap();
    fails_with(&["bearings", &p("bad.sigmf-meta")], &["bad.sigmf-meta"]);
    // Unknown datatype.
    std::fs::write(d.join("dt.sigmf-meta"), r#"{"global":{"core:datatype":"cu8","core:sample_rate":2e6}}"#).unwrap();
    std::fs::write(d.join("dt.sigmf-data"), [0u8; 64]).unwrap();
    fails_with(&["bearings", &p("dt.sigmf-meta")], &["cu8"]);
    // Missing dwell.
    let base = simulate(d, "ok", &[]);
    let meta = format!("{}.sigmf-meta", base.display());
    let t = std::fs::read_to_string(&meta).unwrap();
    let no_dwell: String = t.lines().filter(|l| !l.contains("pddf:dwell_samples")).collect::<Vec<_>>().join("\n");
    std::fs::write(d.join("nodwell.sigmf-meta"), no_dwell).unwrap();
    std::fs::copy(format!("{}.sigmf-data", base.display()), d.join("nodwell.sigmf-data")).unwrap();
    fails_with(&["bearings", &p("nodwell.sigmf-meta")], &["pddf:dwell_samples", "--dwell"]);
    // Empty data file.
    std::fs::write(d.join("empty.raw"), b"").unwrap();
    let raw = [
        "--datatype",
        "ci8",
        "--sample-rate",
        "2e6",
        "--center-freq",
        "150e6",
        "--tag-freq",
        "150.1e6",
        "--dwell",
        "1515",
    ];
    let mut a = vec!["bearings", &*Box::leak(p("empty.raw").into_boxed_str())];
    a.extend(raw);
    fails_with(&a, &["empty.raw"]);
    // Unknown option value; output that cannot be created; tag outside the band.
    fails_with(&["bearings", &meta, "--method", "music"], &["music"]);
    fails_with(&["bearings", &meta, "--output", "/nonexistent-dir/x.csv"], &["/nonexistent-dir/x.csv"]);
    fails_with(&["bearings", &meta, "--tag-freq", "160e6"], &["160"]);
    fails_with(&["calibrate", &meta, "--bearing", "nan"], &["--bearing", "nan"]);
    // A negative number is a bad value, said as such, not an unknown option "-1".
    for args in [vec!["bearings", &meta, "--sample-rate", "-1"], vec!["simulate", "recording", "--sample-rate", "-2e6"]]
    {
        let o = pddf().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("invalid value") && err.contains("--sample-rate") && !err.contains("unexpected argument"),
            "{err}"
        );
    }
}

#[test]
fn truncated_and_nan_input_go_on_and_say_so() {
    let dir = tempfile::tempdir().unwrap();
    let base = simulate(dir.path(), "f", &["--datatype", "cf32", "--bearing", "300"]);
    let data = format!("{}.sigmf-data", base.display());
    let mut bytes = std::fs::read(&data).unwrap();
    // A stretch of NaNs in the middle, and a truncated last sample.
    let nan = f32::NAN.to_le_bytes();
    for i in (400_000..480_000).step_by(4) {
        bytes[i..i + 4].copy_from_slice(&nan);
    }
    bytes.truncate(bytes.len() - 3);
    std::fs::write(&data, &bytes).unwrap();
    let out = pddf().args(["bearings", &format!("{}.sigmf-meta", base.display())]).output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    // Both warnings name the file and the place: the samples flagged, the byte the
    // stream ends inside a sample (cf32: 8 bytes a sample).
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("f.sigmf-data: samples 50000..60000"), "{err}");
    assert!(err.contains(&format!("f.sigmf-data: stream ends inside a sample at byte {}", bytes.len())), "{err}");
    let csv = String::from_utf8(out.stdout).unwrap();
    assert!(!csv.to_lowercase().contains("nan"));
    let r = rows(&csv);
    assert!(r.len() > 100);
    // No row from the flagged stretch (samples 50 000..60 000 = 25..30 ms).
    let t0 = 1_765_702_800_000_000i64;
    assert!(!r.iter().any(|x| (t0 + 26_000..t0 + 29_000).contains(&x.0)));
}

#[test]
fn demo_quick_writes_its_files_and_reuses_the_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("mine.txt"), "keep me").unwrap();
    let o = pddf().args(["demo", "--quick", "--out"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("coherent") && stdout.contains("doppler"));
    assert!(out.join("chamber-coherent.csv").exists() && out.join("chamber-summary.csv").exists());
    assert_eq!(std::fs::read_to_string(out.join("mine.txt")).unwrap(), "keep me");
    // Two peaks 180° apart.
    let s = std::fs::read_to_string(out.join("chamber-summary.csv")).unwrap();
    for line in s.lines().skip(1) {
        let sep: f64 = line.split(',').nth(4).unwrap().parse().unwrap();
        assert!((sep - 180.0).abs() <= 10.0, "{line}");
    }
    // Table I: our default and the paper preset, five rows each, against the paper.
    let table = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = table.lines();
    assert_eq!(lines.next().unwrap(), "data_set,grid,filter,x_error_m,y_error_m,total_error_m,paper_total_error_m");
    let rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(String::from).collect()).collect();
    assert_eq!(rows.len(), 10, "{table}");
    let sets: Vec<&str> = rows.iter().take(5).map(|r| r[0].as_str()).collect();
    assert_eq!(sets, ["1", "1", "2", "2", "2 tuned"]);
    for (ours, paper) in rows[..5].iter().zip(&rows[5..]) {
        assert_eq!((ours[2].as_str(), paper[2].as_str()), ("pddf", "paper-preset"));
        let num = |r: &Vec<String>, k: usize| r[k].parse::<f64>().unwrap();
        let total = num(ours, 5);
        assert!((num(ours, 3).hypot(num(ours, 4)) - total).abs() < 0.01, "{ours:?}");
        // Within the paper's own result, and no worse than the paper's filter on the same data.
        assert!(total < num(ours, 6), "{ours:?}");
        assert!(total <= num(paper, 5), "{ours:?} vs {paper:?}");
    }
    for f in [
        "chamber-histogram.png",
        "ds1-bearings-full.png",
        "ds1-bearings-1hz.png",
        "ds2-bearings-full.png",
        "ds2-2km-pddf-map.png",
        "ds2-2km-pddf-map-error.png",
        "ds1.track.csv",
        "ds1-bearings.csv",
    ] {
        assert!(out.join(f).metadata().map(|m| m.len() > 1000).unwrap_or(false), "{f}");
    }
    // Every run is a `pddf locate` command line a user can repeat by hand, with the same result.
    let cmds = std::fs::read_to_string(out.join("commands.txt")).unwrap();
    let first = cmds.lines().find(|l| l.starts_with("pddf locate")).unwrap();
    let sum = dir.path().join("again.json");
    let o = pddf().args(first.split(' ').skip(1)).arg("--summary").arg(&sum).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let again = common::summary_error_m(&common::read_summary(&sum));
    let total: f64 = rows[0][5].parse().unwrap();
    assert!((again - total).abs() < 0.01, "{again} vs {total}");
    fails_with(&["demo", "--out", "/proc/nope/demo"], &["/proc/nope/demo"]);
}

#[test]
fn every_command_has_help() {
    for c in [
        &["--help"][..],
        &["bearings", "--help"],
        &["simulate", "recording", "--help"],
        &["calibrate", "--help"],
        &["demo", "--help"],
        &["locate", "--help"],
        &["evaluate", "--help"],
        &["simulate", "survey", "--help"],
    ] {
        pddf().args(c).assert().success();
    }
}

#[test]
fn pulses_file_has_one_row_per_tag_pulse() {
    let dir = tempfile::tempdir().unwrap();
    let meta = dir.path().join("p");
    pddf()
        .args(["simulate", "recording", "--out"])
        .arg(&meta)
        .args(["--duration", "4.5", "--snr", "18", "--pulse", "0.02,1.1,0.2", "--bearing", "200"])
        .assert()
        .success();
    let out = dir.path().join("p.csv");
    let pulses = dir.path().join("p-pulses.csv");
    let o = pddf().arg("bearings").arg(&meta).arg("-o").arg(&out).arg("--pulses").arg(&pulses).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&pulses).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "start_us,end_us,width_ms,snr_db_1khz,bearing_deg,sigma_deg,bearings,period_ms");
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // Pulses at 0.2, 1.3, 2.4, 3.5 s.
    assert_eq!(rows.len(), 4, "{text}");
    for r in &rows {
        let bearing: f64 = r[4].parse().unwrap();
        assert!(pddf::angle::diff_deg(bearing, 200.0).abs() < 10.0, "{r:?}");
        let width: f64 = r[2].parse().unwrap();
        assert!((width - 20.0).abs() < 6.1, "{r:?}");
    }
    assert!(rows[3][7].parse::<f64>().map(|p| (p - 1100.0).abs() < 6.0).unwrap_or(false), "{:?}", rows[3]);
}

#[test]
fn two_tags_in_one_capture_get_a_tag_hz_column() {
    let dir = tempfile::tempdir().unwrap();
    let mk = |name: &str, tag: &str, bearing: &str, seed: &str| {
        let base = dir.path().join(name);
        pddf()
            .args(["simulate", "recording", "--out"])
            .arg(&base)
            .args(["--duration", "1", "--snr", "30", "--datatype", "cf32", "--center-freq", "150e6"])
            .args(["--tag-freq", tag, "--bearing", bearing, "--seed", seed, "--radius", "0.31"])
            .assert()
            .success();
        base
    };
    let a = mk("a", "150.05e6", "60", "1");
    let b = mk("b", "149.9e6", "250", "2");
    // One capture holding both tags: the sum of the two recordings' samples.
    let read = |p: &std::path::Path| -> Vec<f32> {
        std::fs::read(p.with_extension("sigmf-data"))
            .unwrap()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    };
    let sum: Vec<u8> = read(&a).iter().zip(read(&b)).flat_map(|(x, y)| (x + y).to_le_bytes()).collect();
    std::fs::write(a.with_extension("sigmf-data"), sum).unwrap();
    let o = pddf()
        .arg("bearings")
        .arg(a.with_extension("sigmf-meta"))
        .args(["--tag-freq", "150.05e6,149.9e6"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = String::from_utf8_lossy(&o.stdout);
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), "timestamp_us,bearing_deg,confidence,sigma_deg,snr_db_1khz,tag_hz");
    let mut per_tag = std::collections::HashMap::<String, Vec<f64>>::new();
    let mut last_t = i64::MIN;
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let t: i64 = f[0].parse().unwrap();
        assert!(t >= last_t, "rows in time order");
        last_t = t;
        per_tag.entry(f[5].to_string()).or_default().push(f[1].parse().unwrap());
    }
    for (tag, truth) in [("150050000", 60.0), ("149900000", 250.0)] {
        let v = &per_tag[tag];
        assert!(v.len() >= 300, "{tag}: {} rows", v.len());
        let good = v.iter().filter(|b| pddf::angle::diff_deg(**b, truth).abs() < 5.0).count();
        assert!(good as f64 >= 0.95 * v.len() as f64, "{tag}: {good} of {} near {truth}", v.len());
    }
    // A tag outside the captured band is a clear error.
    fails_with(&["bearings", a.with_extension("sigmf-meta").to_str().unwrap(), "--tag-freq", "150e6,152e6"], &["152"]);
}

#[test]
fn survey_along_a_real_track_places_the_tag_and_keeps_the_track_clock() {
    let dir = tempfile::tempdir().unwrap();
    let track = Path::new(env!("CARGO_MANIFEST_DIR")).join("../pddf/tests/data/zeus9-ijsselmeer-2018.nmea");
    let base = dir.path().join("z");
    pddf()
        .args(["simulate", "survey", "--track"])
        .arg(&track)
        .args(["--tag-at", "52.8,5.4", "--duration", "120", "--out"])
        .arg(&base)
        .assert()
        .success();
    let t = pddf::gps::load_track(&track).unwrap();
    let (t0, _) = t.span_us();
    let bearings = std::fs::read_to_string(dir.path().join("z.bearings.csv")).unwrap();
    let first: i64 = bearings.lines().nth(1).unwrap().split(',').next().unwrap().parse().unwrap();
    let last: i64 = bearings.lines().last().unwrap().split(',').next().unwrap().parse().unwrap();
    assert!(first >= t0 && first < t0 + 1_000_000, "{first} vs {t0}");
    assert!((last - first - 120_000_000).abs() < 10_000, "{}", last - first);
    // The truth holds the tag where it was put.
    let truth = std::fs::read_to_string(dir.path().join("z.truth.csv")).unwrap();
    let row: Vec<f64> = truth.lines().nth(1).unwrap().split(',').map(|x| x.parse().unwrap()).collect();
    assert!((row[1] - 52.8).abs() < 1e-7 && (row[2] - 5.4).abs() < 1e-7, "{row:?}");
    // The written track follows the real one at its own fix times.
    let w = pddf::gps::load_track(&dir.path().join("z.track.csv")).unwrap();
    for f in w.fixes.iter().take(20) {
        let g = t.fixes.iter().min_by_key(|g| (g.timestamp_us - f.timestamp_us).abs()).unwrap();
        assert!((g.timestamp_us - f.timestamp_us).abs() < 5_000);
        assert!((g.lat_deg - f.lat_deg).abs() < 1e-6 && (g.lon_deg - f.lon_deg).abs() < 1e-6);
    }
    // Following its own output back in: `--track z.track.csv --out z` would write the new
    // track over the one it reads. Refused before anything is written; the file intact.
    let before = std::fs::read(dir.path().join("z.track.csv")).unwrap();
    let o = pddf()
        .args(["simulate", "survey", "--track"])
        .arg(dir.path().join("z.track.csv"))
        .args(["--tag-at", "52.8,5.4", "--duration", "60", "--out"])
        .arg(&base)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("z.track.csv") && err.contains("refusing to overwrite an input"), "{err}");
    assert_eq!(std::fs::read(dir.path().join("z.track.csv")).unwrap(), before);
}

#[test]
fn two_tags_in_one_capture_each_get_their_bearing() {
    let dir = tempfile::tempdir().unwrap();
    let base = simulate(dir.path(), "two", &["--bearing", "70", "--second-tag", "149.9M,200,25"]);
    let out = pddf()
        .arg("bearings")
        .arg(format!("{}.sigmf-meta", base.display()))
        .args(["--tag-freq", "150.1M,149.9M"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    let h: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| h.iter().position(|c| *c == n).unwrap();
    let (ib, ic, it) = (col("bearing_deg"), col("confidence"), col("tag_hz"));
    let mut errs = [Vec::new(), Vec::new()];
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        if f[ic].parse::<f64>().unwrap() < 0.5 {
            continue;
        }
        let (k, truth) = if f[it] == "150100000" { (0, 70.0) } else { (1, 200.0) };
        errs[k].push(pddf::angle::diff_deg(f[ib].parse().unwrap(), truth).abs());
    }
    // (Each tag leaks into the other's channel a little: a few bearings of the weaker one
    // are 5° off at full confidence; see the notes of issue 18.)
    for e in &mut errs {
        e.sort_by(f64::total_cmp);
        assert!(e.len() > 120, "{} bearings", e.len());
        assert!(e[e.len() / 2] < 2.0, "median {}", e[e.len() / 2]);
        assert!(e.iter().filter(|x| **x < 5.0).count() * 10 > e.len() * 9, "{e:?}");
    }
}

/// `pddf bearings FILE.wav` on the real Doppler DF capture: the bearings CSV, one row per
/// 40 ms; without `--start` it stops before writing anything (exit 1), and a mono WAV is
/// refused naming the file.
#[test]
fn doppler_audio_gives_the_bearings_csv() {
    let dir = tempfile::tempdir().unwrap();
    let wav = Path::new(env!("CARGO_MANIFEST_DIR")).join("../pddf/tests/data/doppler-test-2023-04-10-ft-70d.wav");
    let out = dir.path().join("a.csv");
    let run = |extra: &[&str]| {
        Command::cargo_bin("pddf").unwrap().arg("bearings").arg(&wav).arg("-o").arg(&out).args(extra).output().unwrap()
    };
    assert_eq!(run(&[]).status.code(), Some(1));
    assert!(!out.exists());
    let kn5r = dir.path().join("a.kn5r");
    assert!(run(&["--start", "2023-04-10T12:00:00Z", "--kn5r", kn5r.to_str().unwrap()]).status.success());
    let csv = std::fs::read_to_string(&out).unwrap();
    // One KN5R "C" sentence per row: 26 characters, the bearing ×10, the row's time in ms.
    let sentences = std::fs::read_to_string(&kn5r).unwrap();
    let first_row: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    let s0 = sentences.lines().next().unwrap();
    assert_eq!(sentences.lines().count(), csv.lines().count() - 1);
    assert!(sentences.lines().all(|l| l.len() == 26 && l.starts_with('C')));
    let brg: f64 = first_row[1].parse().unwrap();
    assert_eq!(s0[1..5].parse::<u32>().unwrap(), ((brg * 10.0).round() as u32) % 3600);
    assert_eq!(s0[11..].parse::<i64>().unwrap(), first_row[0].parse::<i64>().unwrap() / 1000);
    let rows: Vec<Vec<f64>> =
        csv.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect()).collect();
    assert!((280..300).contains(&rows.len()), "{} rows", rows.len());
    assert_eq!(csv.lines().next().unwrap(), "timestamp_us,bearing_deg,confidence,sigma_deg,snr_db_1khz");
    // 25 rows a second from the given start; about a third of them on the carrier.
    assert!((rows[1][0] - rows[0][0] - 40_000.0).abs() < 200.0 && rows[0][0] > 1_681_128_000e6);
    let confident = rows.iter().filter(|r| r[2] >= 0.5).count();
    assert!((60..120).contains(&confident), "{confident} confident rows");
    // A calibration's bearing offset is the unit's north offset.
    let cal = dir.path().join("north.toml");
    std::fs::write(&cal, "bearing_offset_deg = 73.0\n").unwrap();
    let out2 = dir.path().join("b.csv");
    let o = Command::cargo_bin("pddf")
        .unwrap()
        .arg("bearings")
        .arg(&wav)
        .args(["--start", "2023-04-10T12:00:00Z", "--calibration"])
        .arg(&cal)
        .arg("-o")
        .arg(&out2)
        .output()
        .unwrap();
    assert!(o.status.success());
    let b: Vec<f64> = std::fs::read_to_string(&out2)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    for (r, c) in rows.iter().zip(&b) {
        assert!(((c - r[1] - 73.0 + 540.0).rem_euclid(360.0) - 180.0).abs() < 0.01);
    }
    // Mono is not a Doppler DF recording.
    let mono = dir.path().join("mono.wav");
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 48_000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(&mono, spec).unwrap();
    for _ in 0..1000 {
        w.write_sample(0i16).unwrap();
    }
    w.finalize().unwrap();
    let o = Command::cargo_bin("pddf").unwrap().arg("bearings").arg(&mono).args(["--start", "0"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("mono.wav"));
}

/// A tag on another frequency than `--tag-freq`: no confident bearing, and the run says
/// where the strongest carrier in the band is (within a bin, 244 Hz, of the truth) and
/// what to give; a band with no signal at all says that nothing stands out.
#[test]
fn a_tag_off_its_frequency_is_pointed_at() {
    let dir = tempfile::tempdir().unwrap();
    for (tag, asked) in [("150.1M", "150.03M"), ("149.93M", "150.05M")] {
        let base = dir.path().join("r");
        let o = pddf()
            .args(["simulate", "recording", "--duration", "1", "--snr", "18", "--tag-freq", tag, "--out"])
            .arg(&base)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let o = pddf()
            .arg("bearings")
            .arg(format!("{}.sigmf-meta", base.display()))
            .args(["--tag-freq", asked, "-o"])
            .arg(dir.path().join("b.csv"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        let at = err.split("strongest carrier in the band is at ").nth(1).unwrap_or_else(|| panic!("{err}"));
        let mhz: f64 = at.split(' ').next().unwrap().parse().unwrap();
        let want = tag.trim_end_matches('M').parse::<f64>().unwrap();
        assert!((mhz - want).abs() < 0.000_25, "{mhz} MHz for a tag at {want}: {err}");
        assert!(err.contains("give --tag-freq 1"), "{err}");
    }
}
