//! Flight logs and MAVLink with peers on the other side (issue 30): a simulated UAS flight
//! written as a telemetry log by pymavlink, and as an ArduPilot DataFlash log by a writer
//! of its own that pymavlink's DFReader reads back, each read by pddf; and the same flight
//! played by pymavlink as a vehicle over loopback UDP at 10× its pace, to `pddf locate
//! --follow --track mavlink:udpin:…`, which fuses it live, asks for the streams, and
//! sends the estimate back.

mod common;

use common::{peer_python, peer_script};
use pddf::sim::survey::{Flight, PathKind, SurveyScenario, simulate_survey};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> PathBuf {
    assert_cmd::cargo::cargo_bin("pddf")
}

/// A UAS flight (a figure-8 at 12 m/s, 60 m above a tag 150 m off, banking to 30°),
/// written as the peer's message CSV and a bearings CSV in `dir`; returns the tag's
/// position (lat, lon).
fn flight(dir: &Path) -> (f64, f64) {
    let s = SurveyScenario {
        seed: 3,
        duration_s: 120.0,
        path: PathKind::Figure8,
        path_size_m: 120.0,
        speed_mps: 12.0,
        tag_east_m: 0.0,
        tag_north_m: 60.0 + 150.0,
        bearing_rate_hz: 50.0,
        white_deg: 5.0,
        corr_deg: 0.0,
        outlier_rate: 0.0,
        gps_rate_hz: 10.0,
        gps_noise_m: 0.0,
        write_heading: false,
        heading_noise_deg: 0.0,
        flight: Some(Flight::default()),
        ..Default::default()
    };
    let sv = simulate_survey(&s);
    // The autopilot booted 100 s before the flight; SYSTEM_TIME once a second.
    let boot0 = s.start_us - 100_000_000;
    let ms = |t: i64| (t - boot0) / 1000;
    let mut lines: Vec<(i64, String)> = Vec::new();
    for f in &sv.track.fixes {
        let alt = (f.alt_m.unwrap() * 1e3).round() as i64;
        lines.push((
            f.timestamp_us,
            format!(
                "pos,{},{},{},{},{alt},{alt},0",
                f.timestamp_us,
                ms(f.timestamp_us),
                (f.lat_deg * 1e7).round() as i64,
                (f.lon_deg * 1e7).round() as i64
            ),
        ));
    }
    for a in &sv.track.attitudes {
        let (r, p, y) = a.q.to_euler();
        lines.push((a.timestamp_us, format!("att,{},{},{r},{p},{y}", a.timestamp_us, ms(a.timestamp_us))));
    }
    let (t0, t1) = sv.track.span_us();
    let mut t = t0;
    while t <= t1 {
        lines.push((t, format!("sys,{t},{}", ms(t))));
        t += 1_000_000;
    }
    // The home position (the ground the aircraft took off from, at the tag's altitude),
    // as autopilots send it, first.
    let (hlat, hlon) = sv.frame.latlon(0.0, 0.0);
    lines.push((
        t0 - 1,
        format!("home,{},{},{},{},0", t0, ms(t0), (hlat * 1e7).round() as i64, (hlon * 1e7).round() as i64),
    ));
    lines.sort_by_key(|l| l.0);
    let mut f = std::fs::File::create(dir.join("flight.csv")).unwrap();
    for (_, l) in &lines {
        writeln!(f, "{l}").unwrap();
    }
    let mut b = std::fs::File::create(dir.join("b.csv")).unwrap();
    writeln!(b, "timestamp_us,bearing_deg,confidence,sigma_deg").unwrap();
    for r in &sv.bearings {
        writeln!(b, "{},{:.3},{:.4},{:.3}", r.timestamp_us, r.bearing_deg, r.confidence, r.sigma_deg.unwrap()).unwrap();
    }
    sv.frame.latlon(s.tag_east_m, s.tag_north_m)
}

/// pymavlink's tlog of the flight in `dir` (`flight.csv`), as `dir/flight.tlog`.
fn write_tlog(py: &Path, dir: &Path) -> PathBuf {
    let tlog = dir.join("flight.tlog");
    let o = Command::new(py)
        .arg(peer_script("mavlink_peer.py"))
        .args(["tlog", dir.join("flight.csv").to_str().unwrap(), tlog.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    tlog
}

/// `pddf locate` on the flight's bearings in `dir` along `track`, with `extra` options:
/// its final estimate's distance from `tag`, m, and what it said.
fn locate_error(dir: &Path, track: &Path, extra: &[&str], tag: (f64, f64)) -> (f64, String) {
    let est = dir.join("est.csv");
    let err = run_ok(
        Command::new(bin())
            .args(["locate", "--bearings"])
            .arg(dir.join("b.csv"))
            .arg("--track")
            .arg(track)
            .args(extra)
            .arg("--output")
            .arg(&est),
    );
    (metres(last_estimate(&est), tag), err)
}

/// The last row of an estimates CSV: (lat, lon).
fn last_estimate(p: &Path) -> (f64, f64) {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let last = text.lines().last().unwrap();
    let f: Vec<&str> = last.split(',').collect();
    (f[1].parse().unwrap(), f[2].parse().unwrap())
}

/// Waits (at most 5 min) until `child` says a line containing `start` on standard error;
/// the thread that gathers everything it says.
fn said_after(child: &mut std::process::Child, start: &str) -> std::thread::JoinHandle<String> {
    let (tx, rx) = std::sync::mpsc::channel();
    let stderr = child.stderr.take().unwrap();
    let said = std::thread::spawn(move || {
        use std::io::BufRead;
        let mut all = String::new();
        for l in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(l.clone());
            all += &l;
            all.push('\n');
        }
        all
    });
    loop {
        let l = rx.recv_timeout(std::time::Duration::from_secs(300)).unwrap_or_else(|_| panic!("never said '{start}'"));
        if l.contains(start) {
            return said;
        }
    }
}

/// The vehicle: pymavlink plays `dir`'s flight at 10× to pddf on loopback `port`, then
/// listens on (at most 10 min), writing what came back to `got`.
fn play_flight(py: &Path, dir: &Path, port: u16, got: &Path) -> std::process::Child {
    Command::new(py)
        .arg(peer_script("mavlink_peer.py"))
        .args([
            "play",
            dir.join("flight.csv").to_str().unwrap(),
            &format!("udpout:127.0.0.1:{port}"),
            "10",
            "600",
            got.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

fn metres(a: (f64, f64), b: (f64, f64)) -> f64 {
    let k = std::f64::consts::PI / 180.0;
    let dn = (a.0 - b.0) * k * 6_371_008.8;
    let de = (a.1 - b.1) * k * 6_371_008.8 * (a.0 * k).cos();
    de.hypot(dn)
}

fn run_ok(c: &mut Command) -> String {
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{c:?}: {err}");
    err
}

/// pymavlink's tlog of a flight, read by pddf: every fix and attitude, the boot clock on
/// UTC by SYSTEM_TIME, and the tag found from it as from the simulator's own track.
#[test]
fn a_tlog_written_by_pymavlink_localizes_the_tag() {
    let Some(py) = peer_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let tag = flight(dir.path());
    let tlog = write_tlog(&py, dir.path());
    let track = pddf::gps::load_track(&tlog).unwrap();
    assert_eq!(track.fixes.len(), 1201, "every GLOBAL_POSITION_INT");
    assert_eq!(track.attitudes.len(), 6000, "every ATTITUDE");
    assert!(track.attitude_source.as_deref().unwrap().contains("SYSTEM_TIME"), "{:?}", track.attitude_source);
    let (m, err) = locate_error(dir.path(), &tlog, &[], tag);
    eprintln!("{err}\ntlog: {m:.2} m from the tag");
    assert!(m < 3.0, "{m:.2} m");
}

/// The flight played over loopback UDP at 10× its pace, pddf listening as a ground station
/// does (`udpin`): the same estimate as from the flight's tlog, followed the same way,
/// within 1 m; the vehicle's side asked for the streams and received the estimate as an
/// ADS-B vehicle and a status text.
#[test]
fn a_flight_played_over_mavlink_udp_gives_the_tlog_s_estimate_and_gets_it_back() {
    let Some(py) = peer_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let tag = flight(dir.path());
    let tlog = write_tlog(&py, dir.path());
    // The tlog, followed as a file.
    let from_file = dir.path().join("file.csv");
    run_ok(
        Command::new(bin())
            .args(["locate", "--follow", "--follow-timeout", "1", "--bearings"])
            .arg(dir.path().join("b.csv"))
            .arg("--track")
            .arg(&tlog)
            .arg("--output")
            .arg(&from_file),
    );
    // Live: a free loopback port for pddf to listen on.
    let port = std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let live = dir.path().join("live.csv");
    // The follow ends 20 s after the last row or message: far longer than any stall.
    let mut pddf = Command::new(bin())
        .args(["locate", "--follow", "--follow-timeout", "20", "--bearings"])
        .arg(dir.path().join("b.csv"))
        .arg("--track")
        .arg(format!("mavlink:udpin:127.0.0.1:{port}"))
        .arg("--output")
        .arg(&live)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The vehicle starts once pddf listens: it says "following" after opening the link.
    let said = said_after(&mut pddf, "following");
    let got = dir.path().join("got.json");
    let mut vehicle = play_flight(&py, dir.path(), port, &got);
    let status = pddf.wait().unwrap();
    let err = said.join().unwrap();
    assert!(status.success(), "{err}");
    let (a, b) = (last_estimate(&from_file), last_estimate(&live));
    // Wait (up to 2 min) until the vehicle side has written the final estimate it got.
    let read_got = || -> Option<serde_json::Value> { serde_json::from_str(&std::fs::read_to_string(&got).ok()?).ok() };
    let last_back = |g: &serde_json::Value| {
        let l = g["ADSB_VEHICLE"].as_array()?.last()?.clone();
        Some((l["lat"].as_f64()? * 1e-7, l["lon"].as_f64()? * 1e-7))
    };
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while std::time::Instant::now() < deadline
        && !read_got().as_ref().and_then(last_back).is_some_and(|x| metres(x, b) < 0.1)
    {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let _ = vehicle.kill();
    let v = vehicle.wait_with_output().unwrap();
    let d = metres(a, b);
    eprintln!(
        "{err}\nlive against the tlog: {d:.2} m; from the tag: {:.2} m (tlog {:.2} m)",
        metres(b, tag),
        metres(a, tag)
    );
    assert!(d < 1.0, "live {b:?} against the tlog's {a:?}: {d:.2} m");
    let got = read_got().unwrap_or_else(|| panic!("vehicle: {}", String::from_utf8_lossy(&v.stderr)));
    let adsb = got["ADSB_VEHICLE"].as_array().unwrap();
    assert!(!adsb.is_empty(), "no estimate came back: {got}");
    let lastb = adsb.last().unwrap();
    let back = last_back(&got).unwrap();
    assert!(metres(back, b) < 0.1, "the last estimate sent back {back:?} against the written {b:?}");
    assert_eq!(lastb["callsign"].as_str().unwrap(), "TAG1");
    assert!(got["STATUSTEXT"].as_array().unwrap().iter().any(|t| t.as_str().unwrap().starts_with("pddf TAG1")));
    let asked: Vec<f64> =
        got["COMMAND_LONG"].as_array().unwrap().iter().map(|c| c["param1"].as_f64().unwrap()).collect();
    assert!(asked.contains(&33.0) && asked.contains(&30.0), "SET_MESSAGE_INTERVAL for 33 and 30: {asked:?}");
    assert!(got["HEARTBEAT"].as_u64().unwrap() >= 3);
}

/// `pddf serve --guide`: the flight played over MAVLink UDP as in the test above, a
/// station following it with a geofence that leaves the tag outside (the fence stops
/// 60 m short of it). The vehicle's side gets guided targets
/// (`SET_POSITION_TARGET_GLOBAL_INT`: position only, above home, to its autopilot), every
/// one inside the fence, at the aircraft's 60 m; and `--guide` without a fence, or without
/// a MAVLink track, is refused before anything runs.
#[test]
fn guided_targets_reach_the_autopilot_only_inside_the_fence() {
    let Some(py) = peer_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let tag = flight(dir.path());
    // The fence: 300 m east and west of the origin, 150 m south and north (the tag is
    // 210 m north), as lat,lon vertices.
    let frame = pddf::geo::LocalFrame::new(pddf::geo::LatLon { lat_deg: 52.0, lon_deg: 5.0, alt_m: 0.0 });
    let corners = [(-300.0, -150.0), (300.0, -150.0), (300.0, 150.0), (-300.0, 150.0)];
    let mut fence_csv = String::from("lat_deg,lon_deg\n");
    for &(e, n) in &corners {
        let (lat, lon) = frame.latlon(e, n);
        fence_csv += &format!("{lat:.8},{lon:.8}\n");
    }
    let fence = dir.path().join("fence.csv");
    std::fs::write(&fence, fence_csv).unwrap();
    let bearings = dir.path().join("b.csv");
    for (args, needle) in [
        (vec!["--track", "track.csv"], "--guide needs --geofence"),
        (vec!["--track", "track.csv", "--geofence", fence.to_str().unwrap()], "--track mavlink:"),
    ] {
        let o = Command::new(bin())
            .args(["serve", "--listen", "127.0.0.1:0", "--guide", "--bearings", bearings.to_str().unwrap()])
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(needle), "{err}");
    }
    let port = std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let mut pddf = Command::new(bin())
        // The follow ends 60 s after the last row or message: the vehicle's Python may be
        // slow to start on a busy machine, and the rows are all there at once.
        .args(["serve", "--listen", "127.0.0.1:0", "--follow-timeout", "60", "--linger", "0", "--particles", "5000"])
        .arg("--bearings")
        .arg(&bearings)
        .arg("--track")
        .arg(format!("mavlink:udpin:127.0.0.1:{port}"))
        .arg("--guide")
        .arg("--geofence")
        .arg(&fence)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let said = said_after(&mut pddf, "pddf serve: http://");
    let got = dir.path().join("got.json");
    let mut vehicle = play_flight(&py, dir.path(), port, &got);
    let status = pddf.wait().unwrap();
    let err = said.join().unwrap();
    assert!(status.success(), "{err}");
    // Wait (up to 2 min) until the vehicle side has written what it got after pddf ended.
    let read_got = || -> Option<serde_json::Value> { serde_json::from_str(&std::fs::read_to_string(&got).ok()?).ok() };
    let ended = std::time::Instant::now();
    let targets = loop {
        let t = read_got().and_then(|g| g["SET_POSITION_TARGET_GLOBAL_INT"].as_array().cloned()).unwrap_or_default();
        if (!t.is_empty() && ended.elapsed().as_secs_f64() > 1.0) || ended.elapsed().as_secs() > 120 {
            break t;
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    };
    let _ = vehicle.kill();
    let v = vehicle.wait_with_output().unwrap();
    assert!(!targets.is_empty(), "no guided target came: {err}\nvehicle: {}", String::from_utf8_lossy(&v.stderr));
    let poly: Vec<(f64, f64)> = corners.to_vec();
    for t in &targets {
        let (lat, lon) = (t["lat_int"].as_f64().unwrap() * 1e-7, t["lon_int"].as_f64().unwrap() * 1e-7);
        let (e, n) = frame.en(lat, lon);
        assert!(pddf::plan::inside(&poly, e, n), "a target outside the fence: ({e:.1}, {n:.1}) m");
        assert_eq!(t["frame"].as_u64(), Some(3), "{t}");
        // Position only: velocity, acceleration, yaw and yaw rate ignored.
        assert_eq!(t["type_mask"].as_u64(), Some(0b1101_1111_1000), "{t}");
        assert_eq!((t["target_system"].as_u64(), t["target_component"].as_u64()), (Some(1), Some(1)), "{t}");
        assert!((t["alt"].as_f64().unwrap() - 60.0).abs() < 1.0, "{t}");
    }
    eprintln!("{} guided targets, the tag at {tag:?}", targets.len());
}

/// A DataFlash log of the flight, laid out as ArduPilot writes it (GPS with week and ms,
/// ATT in centidegrees, ORGN home) by a writer that pymavlink's DFReader reads back: pddf
/// reads every message, puts the boot clock on UTC by GPS time less the 18 leap seconds,
/// and finds the tag as from the tlog.
#[test]
fn a_dataflash_log_localizes_the_tag() {
    let Some(py) = peer_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let tag = flight(dir.path());
    let log = dir.path().join("flight.bin");
    let peer = peer_script("dataflash_peer.py");
    let o = Command::new(&py)
        .arg(&peer)
        .args(["write", dir.path().join("flight.csv").to_str().unwrap(), log.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(&py).arg(&peer).args(["check", log.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let theirs: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let track = pddf::gps::load_track(&log).unwrap();
    assert_eq!(theirs["GPS"].as_u64().unwrap() as usize, track.fixes.len(), "{theirs}");
    assert_eq!(theirs["ATT"].as_u64().unwrap() as usize, track.attitudes.len(), "{theirs}");
    assert_eq!(track.home_alt_m, Some(0.0));
    // The first fix at the simulator's own first fix time, exactly.
    let first_pos: i64 = std::fs::read_to_string(dir.path().join("flight.csv"))
        .unwrap()
        .lines()
        .find(|l| l.starts_with("pos,"))
        .and_then(|l| l.split(',').nth(1).map(|v| v.parse().unwrap()))
        .unwrap();
    assert_eq!(track.fixes[0].timestamp_us, first_pos);
    let (m, err) = locate_error(dir.path(), &log, &[], tag);
    eprintln!("{err}\nDataFlash: {m:.2} m from the tag");
    assert!(m < 3.0, "{m:.2} m");
}

/// A ULog of the flight written by pyulog (`ULog.write_ulog`, the real log's PX4 formats,
/// the quaternions computed by the peer): pddf reads every sample, and finds the tag with
/// the attitude as from the other logs; with the yaw only, far worse.
#[test]
fn a_ulog_written_by_pyulog_localizes_the_tag() {
    let Some(py) = peer_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let tag = flight(dir.path());
    let log = dir.path().join("flight.ulg");
    let template = Path::new(env!("CARGO_MANIFEST_DIR")).join("../pddf/tests/data/px4-ulog/sample_log_small.ulg");
    let o = Command::new(&py)
        .arg(peer_script("ulog_peer.py"))
        .args([
            "write",
            dir.path().join("flight.csv").to_str().unwrap(),
            template.to_str().unwrap(),
            log.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let track = pddf::gps::load_track(&log).unwrap();
    assert_eq!((track.fixes.len(), track.attitudes.len()), (1201, 6000));
    let mut errs = Vec::new();
    for extra in [&["--tag-alt", "0"][..], &["--tag-alt", "0", "--yaw-only"][..]] {
        let (m, err) = locate_error(dir.path(), &log, extra, tag);
        eprintln!("{err}\nULog {extra:?}: {m:.2} m from the tag");
        errs.push(m);
    }
    assert!(errs[0] < 3.0, "with the attitude: {:.2} m", errs[0]);
    assert!(errs[1] > 3.0 * errs[0], "yaw only {:.2} m against {:.2} m", errs[1], errs[0]);
}

/// `simulate survey --fly` writes the attitude CSV beside the track; `locate --heading`
/// with it fuses the tilted bearings (the truth inside the ellipse, metres off), and
/// `--yaw-only` does not (tens of metres): the whole chain from the command line.
#[test]
fn a_simulated_flight_is_located_with_its_attitude_csv() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f");
    let args = ["--fly", "60", "--path", "figure8", "--path-size", "120", "--speed", "12", "--duration", "120"];
    run_ok(
        Command::new(bin())
            .args(["simulate", "survey", "--out"])
            .arg(&out)
            .args(args)
            .args(["--rate", "50", "--tag", "0,210", "--corr", "0", "--seed", "4"]),
    );
    let p = |ext: &str| dir.path().join(format!("f.{ext}"));
    let att = std::fs::read_to_string(p("attitude.csv")).unwrap();
    assert!(att.starts_with("timestamp_us,heading_deg,roll_deg,pitch_deg\n"));
    let rolls: Vec<f64> = att.lines().skip(1).map(|l| l.split(',').nth(2).unwrap().parse().unwrap()).collect();
    assert!(rolls.iter().cloned().fold(0.0, f64::max) > 29.0 && rolls.iter().cloned().fold(0.0, f64::min) < -29.0);
    let mut errs = Vec::new();
    for extra in [&[][..], &["--yaw-only"][..]] {
        let err = run_ok(
            Command::new(bin())
                .args(["locate", "--tag-alt", "0", "--bearings"])
                .arg(p("bearings.csv"))
                .arg("--track")
                .arg(p("track.csv"))
                .arg("--heading")
                .arg(p("attitude.csv"))
                .arg("--truth")
                .arg(p("truth.csv"))
                .args(extra),
        );
        let line = err.lines().find(|l| l.contains("error against truth")).unwrap().to_string();
        let m: f64 = line.split("truth: ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
        eprintln!("{extra:?}: {line}");
        errs.push((m, line.contains("truth inside")));
    }
    assert!(errs[0].0 < 4.0 && errs[0].1, "with the attitude: {errs:?}");
    assert!(errs[1].0 > 3.0 * errs[0].0, "{errs:?}");
}
