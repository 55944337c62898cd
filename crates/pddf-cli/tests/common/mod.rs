//! Helpers shared by the CLI's integration tests.
#![allow(dead_code)] // each test file uses some of these

use std::path::{Path, PathBuf};

/// RMC + HDT sentences (with checksums) for a track CSV's rows.
pub fn nmea_from_track_csv(csv: &str) -> Vec<String> {
    let ck = |body: &str| format!("${body}*{:02X}\r\n", body.bytes().fold(0u8, |a, b| a ^ b));
    let mut out = Vec::new();
    for l in csv.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let t_us: i64 = f[0].parse().unwrap();
        let (lat, lon): (f64, f64) = (f[1].parse().unwrap(), f[2].parse().unwrap());
        let secs = t_us.div_euclid(1_000_000);
        let (day, sod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
        let (y, m, d) = civil_date(day);
        let frac = (t_us.rem_euclid(1_000_000)) as f64 / 1e6;
        let hms = format!("{:02}{:02}{:05.2}", sod / 3600, sod / 60 % 60, (sod % 60) as f64 + frac);
        let dm = |v: f64, w: usize| format!("{:0w$}{:08.5}", v.abs().trunc() as i64, v.abs().fract() * 60.0, w = w);
        out.push(ck(&format!(
            "GPRMC,{hms},A,{},{},{},{},0.0,0.0,{:02}{:02}{:02},,,A",
            dm(lat, 2),
            if lat >= 0.0 { "N" } else { "S" },
            dm(lon, 3),
            if lon >= 0.0 { "E" } else { "W" },
            d,
            m,
            y % 100
        )));
        if let Some(h) = f.get(4).filter(|h| !h.is_empty()) {
            out.push(ck(&format!("GPHDT,{h},T")));
        }
    }
    out
}

/// The run summary `pddf locate --summary` wrote (docs/reference.md, "Run summary").
pub fn read_summary(p: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The summary's error against the truth, m.
pub fn summary_error_m(s: &serde_json::Value) -> f64 {
    s["truth"]["error_m"].as_f64().unwrap_or_else(|| panic!("no truth error in {s}"))
}

/// Distance, m, from the last estimate of an estimates file (CSV or JSON lines) to the
/// last tag position of a truth CSV: computed here, on a local flat-earth approximation
/// (mm-exact at these distances), not by pddf.
pub fn final_error_m(estimates: &Path, truth: &Path) -> f64 {
    let est = std::fs::read_to_string(estimates).unwrap();
    let last = est.lines().rfind(|l| !l.trim().is_empty()).unwrap();
    let (lat, lon): (f64, f64) = if last.starts_with('{') {
        let v: serde_json::Value = serde_json::from_str(last).unwrap();
        (v["lat_deg"].as_f64().unwrap(), v["lon_deg"].as_f64().unwrap())
    } else {
        let f: Vec<&str> = last.split(',').collect();
        (f[1].parse().unwrap(), f[2].parse().unwrap())
    };
    let truth = std::fs::read_to_string(truth).unwrap();
    let t: Vec<&str> = truth.lines().rfind(|l| !l.trim().is_empty()).unwrap().split(',').collect();
    let (tlat, tlon): (f64, f64) = (t[1].parse().unwrap(), t[2].parse().unwrap());
    let r = 6_371_008.8;
    let dn = (lat - tlat).to_radians() * r;
    let de = (lon - tlon).to_radians() * r * tlat.to_radians().cos();
    de.hypot(dn)
}

pub fn rows(csv: &str) -> Vec<(i64, f64, f64)> {
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().starts_with("timestamp_us,bearing_deg,confidence"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[1].parse().unwrap(), f[2].parse().unwrap())
        })
        .collect()
}

/// Runs `pddf` in `dir` (the current folder when `None`) and expects exit code 1 (an
/// error; 2 for a usage error clap caught), no panic, and every needle (a file, a line, a
/// key, an option or a value: the place, not the wording) in the message; returns it.
pub fn fails_with_in(dir: Option<&Path>, args: &[&str], needles: &[&str]) -> String {
    let mut cmd = assert_cmd::Command::cargo_bin("pddf").unwrap();
    if let Some(d) = dir {
        cmd.current_dir(d);
    }
    let out = cmd.args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(matches!(out.status.code(), Some(1 | 2)), "{args:?}: exit {:?}: {err}", out.status.code());
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: '{err}' lacks '{n}'");
    }
    err
}

/// [`fails_with_in`] the current folder.
pub fn fails_with(args: &[&str], needles: &[&str]) -> String {
    fails_with_in(None, args, needles)
}

/// Every line of a CSV whole: the header's number of fields, each field a number.
pub fn assert_whole_csv(path: &Path, header: &str) {
    let Ok(text) = std::fs::read_to_string(path) else { return };
    if text.is_empty() {
        return;
    }
    assert!(text.ends_with('\n'), "{}: last line cut: {:?}", path.display(), text.lines().last());
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), header, "{}", path.display());
    let n = header.split(',').count();
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f.len(), n, "{}: {l}", path.display());
        for x in f {
            assert!(x.is_empty() || x.parse::<f64>().is_ok_and(f64::is_finite), "{}: {l}", path.display());
        }
    }
}

/// Waits until `cond` holds (at most `secs`).
pub fn wait_for(secs: f64, cond: impl Fn() -> bool) -> bool {
    let t = std::time::Instant::now();
    while t.elapsed().as_secs_f64() < secs {
        if cond() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    cond()
}

/// The last timestamp of a CSV's rows.
pub fn last_time_us(p: &Path) -> i64 {
    let text = std::fs::read_to_string(p).unwrap();
    text.lines().last().and_then(|l| l.split(',').next()).and_then(|t| t.parse().ok()).unwrap_or(i64::MIN)
}

/// `pddf simulate survey --out DIR/NAME EXTRA…`; returns the files' prefix.
pub fn survey(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let base = dir.join(name);
    assert_cmd::Command::cargo_bin("pddf")
        .unwrap()
        .args(["simulate", "survey", "--out"])
        .arg(&base)
        .args(extra)
        .assert()
        .success();
    base
}

/// `BASE.EXT`: one of a survey's or recording's files.
pub fn f(base: &Path, ext: &str) -> PathBuf {
    PathBuf::from(format!("{}.{ext}", base.display()))
}

/// `pddf simulate recording --out DIR/NAME` of 0.5 s at 30 dB, with `extra`; returns the
/// files' prefix.
pub fn simulate(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let base = dir.join(name);
    assert_cmd::Command::cargo_bin("pddf")
        .unwrap()
        .args(["simulate", "recording", "--out"])
        .arg(&base)
        .args(["--duration", "0.5", "--snr", "30"])
        .args(extra)
        .assert()
        .success();
    base
}

/// The civil date (year, month, day) of a day number since 1970-01-01 (Howard Hinnant's
/// algorithm), written here rather than taken from a crate pddf uses.
pub fn civil_date(day: i64) -> (i64, i64, i64) {
    let z = day + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// The Python with pyulog and pymavlink (target/test-venv from scripts/install-test-tools.sh,
/// or `$PDDF_PEER_PYTHON`), or `None` after saying so when there is none and none is
/// required (`PDDF_REQUIRE_PEERS`, set by scripts/test.sh, makes it a failure).
pub fn peer_python() -> Option<PathBuf> {
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/test-venv/bin/python");
    let py = std::env::var_os("PDDF_PEER_PYTHON").map(PathBuf::from).unwrap_or(venv);
    let ok = std::process::Command::new(&py)
        .args(["-c", "import pyulog, pymavlink"])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return Some(py);
    }
    let msg = format!(
        "NO PEERS: {} cannot import pyulog and pymavlink (run scripts/install-test-tools.sh); the peer test did NOT run",
        py.display()
    );
    assert!(std::env::var_os("PDDF_REQUIRE_PEERS").is_none(), "{msg}");
    eprintln!("{msg}");
    None
}

/// A peer script of crates/pddf/tests/peers/.
pub fn peer_script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../pddf/tests/peers").join(name)
}
