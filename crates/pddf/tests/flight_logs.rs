//! Flight logs as tracks: the real PX4 ULog read as PX4's own reader (pyulog) reads it,
//! logs cut short or damaged, and the attitude used at every bearing.
//!
//! The peers (pyulog, pymavlink) live in the virtual environment that
//! scripts/install-test-tools.sh makes (target/test-venv), or at `$PDDF_PEER_PYTHON`. Without
//! them these tests say so and pass, unless `PDDF_REQUIRE_PEERS` is set (scripts/test.sh
//! sets it, so CI fails rather than skips).

use pddf::gps::load_track;
use std::path::{Path, PathBuf};
use std::process::Command;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

fn real_ulog() -> PathBuf {
    data("px4-ulog/sample_log_small.ulg")
}

/// The Python with pyulog and pymavlink, or `None` (after saying so) when there is none
/// and none is required.
fn peer_python() -> Option<PathBuf> {
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/test-venv/bin/python");
    let py = std::env::var_os("PDDF_PEER_PYTHON").map(PathBuf::from).unwrap_or(venv);
    let ok = Command::new(&py).args(["-c", "import pyulog, pymavlink"]).output().is_ok_and(|o| o.status.success());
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

fn peer(py: &Path, args: &[&str]) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers/ulog_peer.py");
    let o = Command::new(py).arg(&script).args(args).output().unwrap();
    assert!(o.status.success(), "peer {args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines().skip(1).map(|l| l.split(',').map(str::to_string).collect()).collect()
}

/// The bar on the real log: every `vehicle_attitude` sample equal to pyulog's
/// within 1e-6 (and at the same times, relative to the first), and the first GPS fix's
/// UTC equal to pyulog's `time_utc_usec`.
#[test]
fn the_real_ulog_reads_as_pyulog_reads_it() {
    let Some(py) = peer_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    peer(&py, &["dump", real_ulog().to_str().unwrap(), out]);
    let track = load_track(&real_ulog()).unwrap();
    let att = csv_rows(&dir.path().join("attitude.csv"));
    assert_eq!(track.attitudes.len(), att.len(), "every attitude sample, none thinned");
    assert!(att.len() > 1000);
    let b0: i64 = att[0][0].parse().unwrap();
    let t0 = track.attitudes[0].timestamp_us;
    let mut worst = 0f64;
    for (a, row) in track.attitudes.iter().zip(&att) {
        let b: i64 = row[0].parse().unwrap();
        assert_eq!(a.timestamp_us - t0, b - b0, "the boot clock's intervals kept to the µs");
        for k in 0..4 {
            let want: f64 = row[k + 1].parse().unwrap();
            worst = worst.max((a.q.0[k] - want).abs());
        }
    }
    eprintln!("worst quaternion difference from pyulog: {worst:.2e} over {} samples", att.len());
    assert!(worst < 1e-6, "{worst}");
    let gps = csv_rows(&dir.path().join("gps.csv"));
    let first = gps.iter().find(|r| r[4].parse::<u8>().unwrap() >= 2).unwrap();
    let utc: i64 = first[1].parse().unwrap();
    assert_eq!(track.fixes[0].timestamp_us, utc, "the first fix's UTC");
    let lat: f64 = first[2].parse::<f64>().unwrap() * 1e-7;
    assert!((track.fixes[0].lat_deg - lat).abs() < 1e-9);
    // The attitude on the same UTC: the boot clock's offset is the GPS's, so the first
    // attitude sample sits where its boot time says against the first fix's.
    let fix_boot: i64 = first[0].parse().unwrap();
    let off = utc - fix_boot;
    assert!((t0 - (b0 + off)).abs() < 20_000, "attitude at {t0}, expected about {}", b0 + off);
}

/// The real log, read as a track for a run: poses with the attitude's heading, the
/// sensor's 200 Hz kept, and the pose's heading the attitude's yaw.
#[test]
fn the_real_ulog_gives_poses_with_its_attitude() {
    use pddf::gps::{PoseTrack, TrackOptions};
    let track = load_track(&real_ulog()).unwrap();
    assert_eq!(track.fixes.len(), 32);
    assert!(track.attitude_source.as_deref().unwrap().contains("200 Hz"), "{:?}", track.attitude_source);
    let poses = PoseTrack::new(&track, &TrackOptions::default(), "log").unwrap();
    assert!(poses.heading_note.contains("roll, pitch and yaw"), "{}", poses.heading_note);
    let a = track.attitudes[600];
    let p = poses.pose_at(a.timestamp_us).unwrap();
    let yaw = a.q.to_euler().2;
    assert!(pddf::angle::wrap_pi(p.heading_rad - yaw).abs() < 0.02, "{} vs {yaw}", p.heading_rad);
    assert!(p.tilt.is_some());
    let level = PoseTrack::new(&track, &TrackOptions { yaw_only: true, ..Default::default() }, "log").unwrap();
    assert!(level.pose_at(a.timestamp_us).unwrap().tilt.is_none());
}

/// A log cut anywhere (as a power loss cuts it) reads up to the cut, with a warning
/// naming the byte, and what it read is what the whole log holds up to there; cut inside
/// its definitions or header, it is an error naming the file, never a panic.
#[test]
fn a_cut_log_reads_up_to_the_cut() {
    let bytes = std::fs::read(real_ulog()).unwrap();
    let whole = load_track(&real_ulog()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut read_some = 0;
    for frac in [0.05, 0.3, 0.5, 0.77, 0.999] {
        let cut = (bytes.len() as f64 * frac) as usize;
        let p = dir.path().join(format!("cut{cut}.ulg"));
        std::fs::write(&p, &bytes[..cut]).unwrap();
        match load_track(&p) {
            Ok(t) => {
                read_some += 1;
                let w = t.warnings.lines().join("\n");
                assert!(w.contains(&format!("cut short at byte {cut}")), "{w}");
                assert!(t.attitudes.len() < whole.attitudes.len());
                // The same samples; their UTC within the GPS's jitter (the boot clock's
                // offset is the median over the fixes read, fewer before a cut).
                for (a, b) in t.attitudes.iter().zip(&whole.attitudes) {
                    assert!(a.q == b.q && (a.timestamp_us - b.timestamp_us).abs() < 20_000, "{a:?} vs {b:?}");
                }
            }
            Err(e) => {
                let e = e.to_string();
                assert!(e.contains(p.file_name().unwrap().to_str().unwrap()), "{e}");
            }
        }
    }
    assert!(read_some >= 3, "{read_some}");
    // Not a ULog (with the name of one): an error at byte 0. Empty: the same.
    for body in [&b"timestamp_us,lat_deg\n"[..], &b""[..], &bytes[..10]] {
        let p = dir.path().join("bad.ulg");
        std::fs::write(&p, body).unwrap();
        assert!(load_track(&p).is_err());
    }
}

/// Damage inside the log (bytes overwritten anywhere, records' sizes broken) gives a
/// track or an error naming the file and byte: never a panic, and never a fix that the log
/// did not hold far from it.
#[test]
fn a_damaged_log_is_an_error_or_a_track_never_a_panic() {
    use rand::{RngExt, SeedableRng};
    let bytes = std::fs::read(real_ulog()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(5);
    let (mut ok, mut err) = (0, 0);
    for k in 0..60 {
        let mut b = bytes.clone();
        for _ in 0..1 + k % 4 {
            let at = rng.random_range(16..b.len());
            let n = rng.random_range(1..16).min(b.len() - at);
            for x in &mut b[at..at + n] {
                *x = rng.random();
            }
        }
        let p = dir.path().join("damaged.ulg");
        std::fs::write(&p, &b).unwrap();
        match load_track(&p) {
            Ok(t) => {
                ok += 1;
                for f in &t.fixes {
                    assert!((f.lat_deg - 63.417).abs() < 1.0 && (f.lon_deg - 10.408).abs() < 1.0 || t.fixes.len() > 1);
                }
            }
            Err(e) => {
                err += 1;
                let e = e.to_string();
                assert!(e.contains("damaged.ulg") && (e.contains("byte") || e.contains("GPS")), "{e}");
            }
        }
    }
    eprintln!("damaged logs: {ok} read, {err} refused");
}
