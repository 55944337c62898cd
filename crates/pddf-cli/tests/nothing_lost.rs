//! Nothing lost, nothing panics: outputs that name inputs are refused and leave them as
//! they were; a failed run leaves an earlier result as it was; runs killed at random
//! points leave whole files (SIGINT 130, SIGTERM 143); hostile options and metadata give
//! one clear error naming the option or key; a full disk is named.

use assert_cmd::Command;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

mod common;
use common::{assert_whole_csv, fails_with_in, wait_for};

/// [`fails_with_in`] `dir`.
fn fails_with(args: &[&str], dir: &Path, needles: &[&str]) -> String {
    fails_with_in(Some(dir), args, needles)
}

fn pddf() -> Command {
    Command::cargo_bin("pddf").unwrap()
}

fn bin() -> PathBuf {
    assert_cmd::cargo::cargo_bin("pddf")
}

fn sum(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap()
}

fn recording(dir: &Path) {
    pddf()
        .current_dir(dir)
        .args(["simulate", "recording", "--out", "x", "--duration", "0.3", "--snr", "25"])
        .assert()
        .success();
}

fn survey(dir: &Path) {
    pddf()
        .current_dir(dir)
        .args(["simulate", "survey", "--out", "s", "--path", "circle", "--duration", "60"])
        .assert()
        .success();
}

#[test]
fn outputs_that_name_inputs_are_refused_and_inputs_kept() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    recording(p);
    survey(p);
    std::fs::hard_link(p.join("x.sigmf-data"), p.join("link.dat")).unwrap();
    let keep: Vec<PathBuf> = ["x.sigmf-data", "x.sigmf-meta", "s.bearings.csv", "s.track.csv", "s.truth.csv"]
        .iter()
        .map(|f| p.join(f))
        .collect();
    let before: Vec<Vec<u8>> = keep.iter().map(|f| sum(f)).collect();
    let cases: &[&[&str]] = &[
        &["bearings", "x.sigmf-meta", "-o", "x.sigmf-data"],
        &["bearings", "x.sigmf-meta", "-o", "x.sigmf-meta"],
        &["bearings", "x.sigmf-meta", "-o", "./x.sigmf-meta"],
        &["bearings", "x.sigmf-meta", "-o", "link.dat"],
        &["bearings", "x.sigmf-meta", "-o", "p.csv", "--pulses", "p.csv"],
        &["calibrate", "x.sigmf-meta", "--bearing", "0", "-o", "x.sigmf-meta"],
        &["locate", "--bearings", "s.bearings.csv", "--track", "s.track.csv", "-o", "s.track.csv"],
        &["locate", "--bearings", "s.bearings.csv", "--track", "s.track.csv", "-o", "s.bearings.csv"],
        &["locate", "--bearings", "s.bearings.csv", "--track", "s.track.csv", "--kml", "s.bearings.csv"],
        &[
            "locate",
            "--bearings",
            "s.bearings.csv",
            "--track",
            "s.track.csv",
            "--geojson",
            "s.truth.csv",
            "--truth",
            "s.truth.csv",
        ],
        &["locate", "--bearings", "s.bearings.csv", "--track", "s.track.csv", "-o", "e.csv", "--kml", "e.csv"],
        &["locate", "--follow", "--bearings", "s.bearings.csv", "--track", "s.track.csv", "-o", "s.track.csv"],
        &[
            "live",
            "--ports",
            "A1,A2,A3,A4",
            "--center-freq",
            "150M",
            "--tag-freq",
            "150.1M",
            "--calibration",
            "s.truth.csv",
            "-o",
            "s.truth.csv",
        ],
    ];
    for c in cases {
        fails_with(c, p, &[]);
    }
    for (f, b) in keep.iter().zip(&before) {
        assert_eq!(&sum(f), b, "{} changed", f.display());
    }
    assert!(!p.join("p.csv").exists() && !p.join("e.csv").exists());
}

#[test]
fn a_failed_run_leaves_the_earlier_result_as_it_was() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    recording(p);
    survey(p);
    for f in ["est.csv", "b.csv", "cal.toml", "m.geojson"] {
        std::fs::write(p.join(f), "a good result\n").unwrap();
    }
    // Bearings from another year than the track: nothing to locate from.
    let other = "timestamp_us,bearing_deg,confidence\n1000000,10,0.9\n2000000,20,0.9\n";
    std::fs::write(p.join("other.csv"), other).unwrap();
    let cases: &[&[&str]] = &[
        &["locate", "--bearings", "s.bearings.csv", "--track", "missing.csv", "-o", "est.csv"],
        &["locate", "--bearings", "other.csv", "--track", "s.track.csv", "-o", "est.csv", "--geojson", "m.geojson"],
        &[
            "locate",
            "--bearings",
            "s.bearings.csv",
            "--track",
            "s.track.csv",
            "-o",
            "est.csv",
            "--truth",
            "s.track.csv",
        ],
        &["locate", "--follow", "--bearings", "s.bearings.csv", "--track", "tcp://127.0.0.1:9", "-o", "est.csv"],
        &["bearings", "x.sigmf-meta", "-o", "b.csv", "--tag-freq", "300M"],
        &["bearings", "x.sigmf-meta", "-o", "b.csv", "--calibration", "missing.toml"],
        &["calibrate", "x.sigmf-meta", "--bearing", "0", "-o", "cal.toml", "--dwell", "2000000"],
    ];
    for c in cases {
        fails_with(c, p, &[]);
    }
    for f in ["est.csv", "b.csv", "cal.toml", "m.geojson"] {
        assert_eq!(std::fs::read_to_string(p.join(f)).unwrap(), "a good result\n", "{f}");
    }
    // A map folder that does not exist is said before the work, not after: before even
    // the inputs are read (a missing bearings file is not what is said).
    let e = fails_with(
        &["locate", "--bearings", "missing.csv", "--track", "s.track.csv", "--map", "nodir/m.png", "-o", "est.csv"],
        p,
        &["nodir"],
    );
    assert!(!e.contains("missing.csv"), "{e}");
    // No temporary file is left behind by any of it.
    for e in std::fs::read_dir(p).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().to_string();
        assert!(!n.starts_with('.') && !n.ends_with(".part"), "left behind: {n}");
    }
}

#[test]
fn hostile_options_and_metadata_name_what_is_wrong() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    recording(p);
    survey(p);
    let loc = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = ["locate", "--bearings", "s.bearings.csv", "--track", "s.track.csv"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let opts: &[(&[&str], &str)] = &[
        (&["--speed-scale", "nan"], "--speed-scale"),
        (&["--grid-size", "1e308"], "--grid-size"),
        (&["--grid-size=-5"], "--grid-size"),
        (&["--center", "91,0"], "--center"),
        (&["--center", "0,181"], "--center"),
        (&["--follow", "--follow-timeout", "nan"], "--follow-timeout"),
        (&["--particles", "0"], "--particles"),
        (&["--min-confidence", "2"], "--min-confidence"),
        (&["--heading-offset-sd", "inf"], "--heading-offset-sd"),
    ];
    for (extra, needle) in opts {
        let args = loc(extra);
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        fails_with(&a, p, &[needle]);
    }
    let raw = ["bearings", "x.sigmf-data", "--datatype", "ci8", "--sample-rate", "2e6", "--dwell", "1515"];
    let with = |extra: &[&'static str]| -> Vec<&str> { raw.iter().copied().chain(extra.iter().copied()).collect() };
    fails_with(
        &with(&["--center-freq", "149.95", "--tag-freq", "150.1M", "--start", "0"]),
        p,
        &["149.95", "--center-freq"],
    );
    fails_with(
        &with(&["--center-freq", "149.95M", "--tag-freq", "150.1", "--start", "0"]),
        p,
        &["150.1", "--tag-freq"],
    );
    fails_with(
        &with(&["--center-freq", "149.95M", "--tag-freq", "150.1M", "--start", "1e30"]),
        p,
        &["1e30", "--start"],
    );
    fails_with(&with(&["--center-freq", "149.95M", "--tag-freq", "150.1M", "--dwell", "0"]), p, &["--dwell"]);
    fails_with(&with(&["--center-freq", "149.95M", "--tag-freq", "150.1M", "--antennas", "99"]), p, &["--antennas"]);
    // Metadata: each hostile value is refused, named (its key or the value), quickly and in
    // little memory.
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("x.sigmf-meta")).unwrap()).unwrap();
    let hostile: &[(&str, serde_json::Value, &str)] = &[
        ("core:sample_rate", serde_json::json!(1e308), "1e308"),
        ("pddf:dwell_samples", serde_json::json!(9.3e18), "pddf:dwell_samples"),
        ("pddf:dwell_samples", serde_json::json!(1e9), "1000000000"),
        ("pddf:dwell_samples", serde_json::json!(100_000_000u64), "100000000"),
        ("pddf:dwell_samples", serde_json::json!(500_000u64), "500000"),
        ("pddf:antennas", serde_json::json!(1e20), "pddf:antennas"),
        ("pddf:array_radius_m", serde_json::json!(-1), "-1"),
        ("pddf:tag_frequency_hz", serde_json::json!(150.1), "150.1"),
    ];
    std::fs::copy(p.join("x.sigmf-data"), p.join("y.sigmf-data")).unwrap();
    for (k, v, needle) in hostile {
        let mut m = meta.clone();
        m["global"][*k] = v.clone();
        std::fs::write(p.join("y.sigmf-meta"), m.to_string()).unwrap();
        let err = fails_with(&["bearings", "y.sigmf-meta", "-o", "y.csv"], p, &[needle, "y.sigmf-meta"]);
        assert!(err.len() < 400, "{err}");
    }
    let mut m = meta.clone();
    m["captures"][0]["core:datetime"] = serde_json::json!(12345);
    std::fs::write(p.join("y.sigmf-meta"), m.to_string()).unwrap();
    fails_with(&["bearings", "y.sigmf-meta", "-o", "y.csv"], p, &["core:datetime"]);
}

#[test]
fn a_full_disk_is_named_and_leaves_no_half_line() {
    if !Path::new("/dev/full").exists() {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    recording(p);
    survey(p);
    fails_with(&["bearings", "x.sigmf-meta", "-o", "/dev/full"], p, &["/dev/full"]);
    fails_with(
        &["locate", "--bearings", "s.bearings.csv", "--track", "s.track.csv", "--particles", "2000", "-o", "/dev/full"],
        p,
        &["/dev/full"],
    );
    fails_with(
        &[
            "locate",
            "--bearings",
            "s.bearings.csv",
            "--track",
            "s.track.csv",
            "--particles",
            "2000",
            "--geojson",
            "/dev/full",
        ],
        p,
        &["/dev/full"],
    );
}

fn kill(child: &mut std::process::Child, sig: i32) {
    // SAFETY-free: send the signal with the `kill` command.
    std::process::Command::new("kill").arg(format!("-{sig}")).arg(child.id().to_string()).status().unwrap();
}

#[test]
fn runs_killed_at_random_points_leave_whole_files() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    pddf()
        .current_dir(p)
        .args(["simulate", "survey", "--out", "s", "--path", "circle", "--duration", "300"])
        .assert()
        .success();
    recording(p);
    let est_header = pddf::output::ESTIMATES_HEADER;
    let b_header = "timestamp_us,bearing_deg,confidence,sigma_deg,snr_db_1khz";
    // A fixed sequence of "random" moments, different for every run.
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    for (k, sig) in [2, 15, 9, 2, 15, 9].into_iter().enumerate() {
        let wait_ms = 200 + next() % 1500;
        // locate: a long filter run, killed part-way.
        let est = p.join(format!("est{k}.csv"));
        std::fs::write(&est, "previous\n").unwrap();
        let mut child = std::process::Command::new(bin())
            .current_dir(p)
            .args(["locate", "--bearings", "s.bearings.csv", "--track", "s.track.csv", "--particles", "200000", "-o"])
            .arg(&est)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(wait_ms));
        kill(&mut child, sig);
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{err}");
        let text = std::fs::read_to_string(&est).unwrap();
        match sig {
            9 => assert!(text == "previous\n" || text.starts_with(est_header), "{text}"),
            s => {
                // Finished before the signal, or stopped by it: either way whole. Stopped
                // before its first estimate (a busy machine may not have reached it), it
                // has nothing to write and the earlier result stays as it was.
                let code = out.status.code();
                assert!(code == Some(128 + s) || code == Some(0), "signal {s}: {code:?} {err}");
                if text != "previous\n" {
                    assert_whole_csv(&est, est_header);
                } else {
                    assert_eq!(code, Some(128 + s), "finished, yet the earlier file is kept: {err}");
                }
            }
        }
        // bearings from a stream that is fed slowly, killed part-way.
        let b = p.join(format!("b{k}.csv"));
        let mut child = std::process::Command::new(bin())
            .current_dir(p)
            .args(["bearings", "-", "--datatype", "ci8", "--sample-rate", "2e6", "--center-freq", "149.9M"])
            // The offset given: the recording is fed looped, and each loop moves the switch
            // phase (0.3 s is not whole dwells), which a blind lock rightly reads as drops.
            .args(["--tag-freq", "150M", "--dwell", "1515", "--switch-offset", "0", "-o"])
            .arg(&b)
            .stdin(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let data = std::fs::read(p.join("x.sigmf-data")).unwrap();
        let mut stdin = child.stdin.take().unwrap();
        let feeder = std::thread::spawn(move || {
            use std::io::Write;
            // Until the run is killed (the pipe then breaks): never an end of input first.
            for c in data.chunks(40_000).cycle() {
                if stdin.write_all(c).is_err() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        });
        // Killed part-way: once its first rows are on disk (however busy the machine),
        // then at a random moment after.
        let rows = || std::fs::read_to_string(&b).map(|t| t.lines().count()).unwrap_or(0);
        assert!(wait_for(120.0, || rows() > 1), "no bearing row in 120 s");
        std::thread::sleep(Duration::from_millis(wait_ms));
        kill(&mut child, sig);
        let out = child.wait_with_output().unwrap();
        let _ = feeder.join();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{err}");
        if sig != 9 {
            assert_eq!(out.status.code(), Some(128 + sig), "bearings after signal {sig}: {err}");
        }
        assert_whole_csv(&b, b_header);
        let rows = std::fs::read_to_string(&b).unwrap().lines().count();
        assert!(rows > 1, "signal {sig} after {wait_ms} ms: no bearing row kept");
    }
    for e in std::fs::read_dir(p).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().to_string();
        // SIGKILL cannot be caught: its temporary files may stay, nothing else.
        assert!(!n.ends_with(".part") || n.starts_with(".est"), "left behind: {n}");
    }
}

#[test]
fn raw_streams_carry_the_host_clock_and_raw_files_need_a_start() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    recording(p);
    let opts = ["--datatype", "ci8", "--sample-rate", "2M", "--center-freq", "149.9M", "--tag-freq", "150M"];
    let now_us = || std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_micros() as i64;
    let t0 = now_us();
    let out = pddf()
        .current_dir(p)
        .args(["bearings", "-", "--dwell", "1515"])
        .args(opts)
        .pipe_stdin(p.join("x.sigmf-data"))
        .unwrap()
        .output()
        .unwrap();
    let t1 = now_us();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let csv = String::from_utf8(out.stdout).unwrap();
    let first: i64 = csv.lines().nth(1).unwrap().split(',').next().unwrap().parse().unwrap();
    // The first bearing is a few ms into the stream, which began between t0 and t1.
    assert!(first > t0 - 1_000_000 && first < t1 + 1_000_000, "{first} not in [{t0}, {t1}]");
    // A raw file's time cannot be known: refused without --start, stamped with it.
    std::fs::copy(p.join("x.sigmf-data"), p.join("raw.cs8")).unwrap();
    fails_with(
        &[
            "bearings",
            "raw.cs8",
            "--dwell",
            "1515",
            "--datatype",
            "ci8",
            "--sample-rate",
            "2M",
            "--center-freq",
            "149.9M",
            "--tag-freq",
            "150M",
        ],
        p,
        &["--start"],
    );
    let out = pddf()
        .current_dir(p)
        .args(["bearings", "raw.cs8", "--dwell", "1515", "--start", "2026-12-14T09:00:00Z"])
        .args(opts)
        .output()
        .unwrap();
    let csv = String::from_utf8(out.stdout).unwrap();
    let first: i64 = csv.lines().nth(1).unwrap().split(',').next().unwrap().parse().unwrap();
    assert!((first - 1_797_238_800_000_000).abs() < 100_000, "{first}");
}
