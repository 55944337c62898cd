//! `pddf live --fake REC --fake-realtime --track T --serve` benchmark (issue 31, item 5),
//! on the release binary: samples paced at the radio's rate, bearings, the online
//! localizer and the field station in one process.
//!
//! - **lag**: how old the page's estimate is. Polled every 50 ms from `/state.json`:
//!   the wall time since the fake radio started delivering, less the estimate's data
//!   time since the recording's start. It holds everything between a sample's arrival
//!   and the estimate shown: the bearing estimator's look-ahead, the station's quarter
//!   second of rows, the localizer's step. p50, p99 and max over the run after the
//!   first estimate (the start-up of the process counts against it: an upper bound).
//! - **cpu**: the process's CPU time (user + system, `/proc/PID/stat`) over its wall
//!   time, on one core (`taskset -c 0` where it exists), at 2, 10 and 20 MS/s: the share
//!   of that core it needs to keep up, and so the headroom (1 / share).
//!
//! The recording's bearing sweeps 8°/s; the track circles the tag 40 m away so that it
//! lies at that bearing (as the test `live_serves_the_position_from_samples_in_one_process`).
//!
//! Measured here (2-core machine, idle): lag p50 1.15/1.14/1.13 s, p99 1.87/2.28/1.86 s;
//! CPU 11/22/27 % of one core (8.9, 4.6 and 3.7 times headroom) at 2/10/20 MS/s. Most
//! of the lag is the estimator's look-ahead (up to two 0.5 s windows) and the
//! station's quarter second of rows.
//!
//! `cargo bench -p pddf-cli --bench live` (about three minutes). Arguments `2`, `10` or `20`
//! run one rate (MS/s).

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_pddf");
const START_US: i64 = 1_765_702_800_000_000;

/// A sweeping recording of `secs` s at `rate` S/s (ci8) and the circle track that goes
/// with it. The fake radio starts at a random point of the switch cycle, so which dwell
/// is antenna 0 is found blind, up to a multiple of 90° ([`blind_turn_deg`]): the track
/// puts the tag where the bearings, so turned, say it is.
fn inputs(dir: &Path, rate: f64, secs: f64) -> (PathBuf, PathBuf) {
    let base = dir.join(format!("sweep-{}", rate as u64));
    let dwell = ((1515.0 * rate / 2e6).round() as u64).to_string();
    let o = Command::new(BIN)
        .args(["simulate", "recording", "--out"])
        .arg(&base)
        .args(["--duration", &secs.to_string(), "--snr", "25", "--schedule", "sweep", "--bearing", "0"])
        .args(["--sweep-rate", "8", "--datatype", "ci8", "--sample-rate", &rate.to_string(), "--dwell", &dwell])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rec = PathBuf::from(format!("{}.sigmf-meta", base.display()));
    let turn = blind_turn_deg(dir, &rec);
    let frame = pddf::geo::LocalFrame::new(pddf::geo::LatLon { lat_deg: 47.3, lon_deg: 8.5, alt_m: 0.0 });
    let track = dir.join(format!("circle-{}.track.csv", rate as u64));
    let mut t = std::fs::File::create(&track).unwrap();
    writeln!(t, "timestamp_us,lat_deg,lon_deg,alt_m,heading_deg").unwrap();
    for k in 0..=(secs as i64 * 10) {
        let b = (8.0 * k as f64 / 10.0 + turn).to_radians();
        let (lat, lon) = frame.latlon(-40.0 * b.sin(), -40.0 * b.cos());
        writeln!(t, "{},{lat:.8},{lon:.8},,0.0", START_US + k * 100_000).unwrap();
    }
    (rec, track)
}

/// The multiple of 90° by which the blind switch lock turns this recording's bearings
/// on the fake radio (its default seed, as the timed run uses): from an accelerated run,
/// the first confident bearing against the sweep's 0° start.
fn blind_turn_deg(dir: &Path, rec: &Path) -> f64 {
    let out = dir.join("pre.csv");
    let o = Command::new(BIN).args(["live", "--fake"]).arg(rec).arg("-o").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(&out).unwrap();
    let first = csv.lines().skip(1).find_map(|l| {
        let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect();
        (f.get(2).is_some_and(|&c| c >= 0.5)).then(|| f[1])
    });
    (first.unwrap_or(0.0) / 90.0).round() * 90.0
}

fn get_json(addr: &str, path: &str) -> Option<serde_json::Value> {
    let mut s = std::net::TcpStream::connect(addr).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(10))).ok()?;
    write!(s, "GET {path} HTTP/1.0\r\nHost: x\r\n\r\n").ok()?;
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).ok()?;
    let at = buf.windows(4).position(|w| w == b"\r\n\r\n")? + 4;
    serde_json::from_slice(&buf[at..]).ok()
}

/// CPU seconds (user + system) of process `pid` so far.
fn cpu_s(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn run(dir: &Path, rate: f64, secs: f64) {
    let (rec, track) = inputs(dir, rate, secs);
    let one_core = Command::new("taskset").arg("--version").output().is_ok();
    let mut cmd = if one_core {
        let mut c = Command::new("taskset");
        c.args(["-c", "0", BIN]);
        c
    } else {
        Command::new(BIN)
    };
    let t0 = Instant::now();
    let mut child = cmd
        .args(["live", "--fake"])
        .arg(&rec)
        .args(["--fake-realtime", "--serve", "127.0.0.1:0", "--linger", "1", "--track"])
        .arg(&track)
        .arg("-o")
        .arg(dir.join("live.csv"))
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let addr = loop {
        let mut line = String::new();
        if err.read_line(&mut line).unwrap() == 0 {
            panic!("pddf live ended before serving");
        }
        if let Some(a) = line.split("http://").nth(1).and_then(|s| s.split('/').next()) {
            break a.to_string();
        }
    };
    std::thread::spawn(move || for _ in err.lines() {});
    let mut lags = Vec::new();
    let mut cpu = 0.0;
    loop {
        std::thread::sleep(Duration::from_millis(50));
        let Some(s) = get_json(&addr, "/state.json") else { break };
        cpu = cpu_s(pid).unwrap_or(cpu);
        if s["status"]["ended"] == true {
            break;
        }
        if let Some(t_us) = s["tags"][0]["estimate"]["t_us"].as_i64() {
            lags.push(t0.elapsed().as_secs_f64() - (t_us - START_US) as f64 * 1e-6);
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let _ = child.kill();
    let _ = child.wait();
    let share = cpu / wall;
    if lags.is_empty() {
        println!("live {:>2} MS/s: no estimate shown; CPU {:.0} % of one core", rate / 1e6, 100.0 * share);
        return;
    }
    let n = lags.len();
    let (p50, p99, max) = (pct(&mut lags, 0.5), pct(&mut lags, 0.99), lags[n - 1]);
    println!(
        "live {:>2} MS/s{}: estimate lag p50 {p50:.2} s, p99 {p99:.2} s, max {max:.2} s ({n} polls); CPU {:.0} % of \
         one core over {wall:.1} s ({:.1}x headroom)",
        rate / 1e6,
        if one_core { " on core 0" } else { "" },
        100.0 * share,
        1.0 / share.max(1e-9)
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let want = |k: &str| args.is_empty() || args.iter().any(|a| a == k);
    let dir = tempfile::tempdir().unwrap();
    // 30 s each: the online localizer starts after 10 s of windows (and learns again at
    // 15 s), so a shorter run shows an estimate only once it has ended.
    for (k, rate, secs) in [("2", 2e6, 30.0), ("10", 10e6, 30.0), ("20", 20e6, 30.0)] {
        if want(k) {
            run(dir.path(), rate, secs);
        }
    }
}
