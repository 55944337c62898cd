//! Live runs: a stream stopped by a signal, the radio (absent, and faked from a recording),
//! and `pddf locate --follow` on growing files and a TCP NMEA source.

use assert_cmd::Command;
use std::path::Path;

mod common;
use common::{
    assert_whole_csv, f, fails_with, final_error_m, last_time_us, nmea_from_track_csv, rows, simulate, survey, wait_for,
};
use std::process::Stdio;
use std::time::Duration;

fn pddf() -> Command {
    Command::cargo_bin("pddf").unwrap()
}

#[test]
fn ctrl_c_on_a_stalled_stream_keeps_every_row() {
    use std::io::Write as _;
    let dir = tempfile::tempdir().unwrap();
    let base = simulate(dir.path(), "live", &["--bearing", "100", "--tag-freq", "149950000"]);
    let data = std::fs::read(format!("{}.sigmf-data", base.display())).unwrap();
    let out = dir.path().join("live.csv");
    let bin = assert_cmd::cargo::cargo_bin("pddf");
    let mut child = std::process::Command::new(bin)
        .args(["bearings", "-", "--datatype", "cs8", "--sample-rate", "2e6", "--center-freq", "150e6"])
        // The switch offset given: found blind, the last second would wait for more
        // samples to be checked against (docs/reference.md, "The switch phase found blind").
        .args(["--tag-freq", "149.95e6", "--dwell", "1515", "--switch-offset", "0", "--start", "1765702800", "-o"])
        .arg(&out)
        .stdin(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Half a second of samples, then the stream stalls (stdin stays open).
    let mut stdin = child.stdin.take().unwrap();
    stdin.write_all(&data).unwrap();
    stdin.flush().unwrap();
    // Ctrl-C once its rows are on disk (however long a busy machine takes to get there).
    let kept = || std::fs::read_to_string(&out).map(|t| rows(&t).len()).unwrap_or(0);
    assert!(common::wait_for(300.0, || kept() >= 100), "{} rows in 300 s", kept());
    let _ = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        // It ends by itself 3 s after the signal (docs/reference.md): a minute is a hang.
        assert!(t0.elapsed().as_secs() < 60, "still running 60 s after Ctrl-C");
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    drop(stdin);
    assert_eq!(status.code(), Some(130));
    let csv = std::fs::read_to_string(&out).unwrap();
    let r = rows(&csv);
    // 0.5 s at 330 rows/s, less the few still waiting for look-ahead.
    assert!(r.len() >= 120, "{} rows kept", r.len());
    assert!(r.iter().filter(|x| x.2 > 0.5).all(|x| pddf::angle::diff_deg(x.1, 100.0).abs() < 10.0));
}

#[test]
fn live_without_a_radio_says_so() {
    // Built without the feature, or with it on a machine with no HackRF attached: an
    // error, and no bearings file left behind.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b.csv");
    let o = pddf().args(["live", "--center-freq", "149.85e6", "--tag-freq", "150e6", "-o"]).arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!out.exists());
    fails_with(&["live", "--ports", "A1,Z9", "--center-freq", "150M", "--tag-freq", "150.1M"], &["Z9", "--ports"]);
    // The station needs a track, and a track is for the station.
    fails_with(&["live", "--center-freq", "150M", "--tag-freq", "150.1M", "--serve", "127.0.0.1:0"], &["--track"]);
    fails_with(&["live", "--center-freq", "150M", "--tag-freq", "150.1M", "--track", "t.csv"], &["--serve"]);
}

/// `pddf live` end to end without hardware: a fake HackRF from a recording, its switch
/// phase hidden (a random start) and 2 % of its transfers lost. The switch phase is
/// found blind, every drop is made up, and no confident row is more than 10° from the
/// truth (the blind ambiguity, a multiple of 90°, fixed once for the run), on several
/// seeds.
#[test]
fn live_on_a_fake_hackrf_locks_blind_and_survives_drops() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("lv");
    pddf()
        .args(["simulate", "recording", "--out"])
        .arg(&base)
        .args(["--duration", "5", "--snr", "25", "--schedule", "sweep", "--sweep-rate", "10"])
        .args(["--switch-offset", "1234", "--impairments", "hackrf"])
        .assert()
        .success();
    let truth = std::fs::read_to_string(format!("{}.truth.csv", base.display())).unwrap();
    let truth: Vec<(i64, f64)> = truth
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[1].parse().unwrap())
        })
        .collect();
    let at = |t: i64| truth[truth.partition_point(|x| x.0 < t).min(truth.len() - 1)].1;
    for seed in ["1", "2", "3"] {
        let out = dir.path().join(format!("live{seed}.csv"));
        let o = pddf()
            .arg("live")
            .arg("--fake")
            .arg(format!("{}.sigmf-meta", base.display()))
            .args(["--fake-drops", "0.02", "--fake-seed", seed, "-o"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r = rows(&std::fs::read_to_string(&out).unwrap());
        let good: Vec<&(i64, f64, f64)> = r.iter().filter(|x| x.2 >= 0.5).collect();
        let err = |x: &(i64, f64, f64), k: f64| pddf::angle::diff_deg(x.1, at(x.0) + 90.0 * k);
        let k = (0..4).min_by_key(|&k| -(good.iter().filter(|x| err(x, k as f64).abs() < 10.0).count() as i64)).unwrap()
            as f64;
        let bad = good.iter().filter(|x| err(x, k).abs() > 10.0).count();
        // Each drop costs about a second of confident rows (the window that holds it and
        // the one before): gaps in their times, from 2 % drops of the ~76 transfers.
        // Outside the gaps the rows are all kept.
        let (start, end) = (truth[0].0, truth[0].0 + 5_000_000);
        let times: Vec<i64> = [start].into_iter().chain(good.iter().map(|x| x.0)).chain([end]).collect();
        let gaps_s: f64 = times.windows(2).map(|w| (w[1] - w[0]) as f64 * 1e-6).filter(|&g| g > 0.1).sum::<f64>();
        assert!(gaps_s <= 1.3 * 5.0, "seed {seed}: {gaps_s:.2} s of gaps");
        let want = ((5.0 - gaps_s - 0.3).max(0.3) * 330.0 * 0.8) as usize;
        assert!(good.len() >= want, "seed {seed}: {} confident rows, {gaps_s:.2} s of gaps", good.len());
        assert_eq!(bad, 0, "seed {seed}: {bad} of {} confident rows more than 10° off", good.len());
    }
}

#[test]
fn follow_fuses_rows_as_they_are_appended() {
    use std::io::Write as _;
    let dir = tempfile::tempdir().unwrap();
    let b = survey(dir.path(), "live", &["--duration", "90", "--path-size", "40"]);
    let (track, bearings) =
        (std::fs::read_to_string(f(&b, "track.csv")).unwrap(), std::fs::read_to_string(f(&b, "bearings.csv")).unwrap());
    let (tl, bl): (Vec<&str>, Vec<&str>) = (track.lines().collect(), bearings.lines().collect());
    let (t_live, b_live) = (dir.path().join("t.csv"), dir.path().join("b.csv"));
    // The first tenth is there at the start; the rest arrives in four pieces.
    let write = |p: &Path, lines: &[&str], append: bool| {
        let mut f =
            std::fs::OpenOptions::new().create(true).append(append).write(true).truncate(!append).open(p).unwrap();
        for l in lines {
            writeln!(f, "{l}").unwrap();
        }
    };
    write(&t_live, &tl[..tl.len() / 10], false);
    write(&b_live, &bl[..bl.len() / 10], false);
    let out = dir.path().join("est.jsonl");
    let bin = assert_cmd::cargo::cargo_bin("pddf");
    let child = std::process::Command::new(bin)
        .args(["locate", "--follow", "--follow-timeout", "3", "--particles", "20000", "--format", "jsonl"])
        .arg("--bearings")
        .arg(&b_live)
        .arg("--track")
        .arg(&t_live)
        .arg("--truth")
        .arg(f(&b, "truth.csv"))
        .arg("-o")
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut seen = Vec::new();
    for k in 1..=4 {
        let (t0, t1) = (
            tl.len() / 10 + (k - 1) * (tl.len() - tl.len() / 10) / 4,
            tl.len() / 10 + k * (tl.len() - tl.len() / 10) / 4,
        );
        let (b0, b1) = (
            bl.len() / 10 + (k - 1) * (bl.len() - bl.len() / 10) / 4,
            bl.len() / 10 + k * (bl.len() - bl.len() / 10) / 4,
        );
        write(&t_live, &tl[t0..t1], true);
        write(&b_live, &bl[b0..b1], true);
        // Wait for estimates from this piece before the next one arrives (the follower's
        // timeout counts only its idle polls, not the time it spends fusing).
        let before = seen.last().copied().unwrap_or(0);
        let t = std::time::Instant::now();
        let mut now = before;
        while now <= before && t.elapsed().as_secs() < 300 {
            std::thread::sleep(std::time::Duration::from_millis(100));
            now = std::fs::read_to_string(&out).map(|s| s.lines().count()).unwrap_or(0);
        }
        seen.push(now);
    }
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    // Estimates appeared while the files grew, not only at the end.
    let total = std::fs::read_to_string(&out).unwrap().lines().count();
    assert!(seen.windows(2).all(|w| w[1] > w[0]) && seen[0] > 0, "{seen:?}, {total} at the end; {err}");
    let e = final_error_m(&out, &f(&b, "truth.csv"));
    assert!(e < 3.0, "{e} m; {err}");
}

#[test]
fn follow_reads_a_live_nmea_source_over_tcp() {
    use std::io::Write as _;
    let dir = tempfile::tempdir().unwrap();
    let b = survey(dir.path(), "tcp", &["--duration", "60", "--path-size", "40"]);
    let sentences = nmea_from_track_csv(&std::fs::read_to_string(f(&b, "track.csv")).unwrap());
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let server = std::thread::spawn(move || {
        let (mut s, _) = listener.accept().unwrap();
        // A second's worth of fixes every 20 ms, then hold the line open a moment.
        for chunk in sentences.chunks(2) {
            for line in chunk {
                s.write_all(line.as_bytes()).unwrap();
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        std::thread::sleep(std::time::Duration::from_millis(500));
    });
    let out = pddf()
        .args(["locate", "--follow", "--follow-timeout", "2", "--particles", "20000"])
        .arg("--bearings")
        .arg(f(&b, "bearings.csv"))
        .arg("--track")
        .arg(format!("tcp://127.0.0.1:{port}"))
        .arg("--truth")
        .arg(f(&b, "truth.csv"))
        .arg("-o")
        .arg(dir.path().join("tcp-est.csv"))
        .output()
        .unwrap();
    server.join().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let e = final_error_m(&dir.path().join("tcp-est.csv"), &f(&b, "truth.csv"));
    assert!(e < 3.0, "{e} m; {err}");
    // Nothing listening: a clear error naming the address.
    let o = pddf()
        .args(["locate", "--follow", "--bearings"])
        .arg(f(&b, "bearings.csv"))
        .args(["--track", "tcp://127.0.0.1:1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("tcp://127.0.0.1:1"));
}

#[test]
fn follow_survives_truncation_replacement_and_a_dropped_source() {
    use std::io::Write;
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    survey(p, "s", &["--path", "circle", "--duration", "60"]);
    let bearings = std::fs::read_to_string(p.join("s.bearings.csv")).unwrap();
    let lines: Vec<&str> = bearings.lines().collect();
    let live = p.join("live.csv");
    let half = lines.len() / 2;
    std::fs::write(&live, lines[..half].join("\n") + "\n").unwrap();
    let est = p.join("est.csv");
    let child = std::process::Command::new(assert_cmd::cargo::cargo_bin("pddf"))
        .current_dir(p)
        .args(["locate", "--follow", "--follow-timeout", "2", "--particles", "5000", "--bearings", "live.csv"])
        .args(["--track", "s.track.csv", "-o"])
        .arg(&est)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // What it says, as it says it: each step waits for the last to be seen, not for a time.
    let mut child = child;
    let said = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
    let reader = {
        let (said, stderr) = (said.clone(), child.stderr.take().unwrap());
        std::thread::spawn(move || {
            use std::io::BufRead;
            for l in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
                let mut s = said.lock().unwrap();
                s.push_str(&l);
                s.push('\n');
            }
        })
    };
    let heard = |what: &str| said.lock().unwrap().matches(what).count();
    let rows = || std::fs::read_to_string(&est).map(|s| s.lines().count()).unwrap_or(0);
    assert!(wait_for(120.0, || rows() > 1));
    // A garbage line: the warning gives its line in the file.
    let mut f = std::fs::OpenOptions::new().append(true).open(&live).unwrap();
    writeln!(f, "garbage").unwrap();
    drop(f);
    let garbage = format!("live.csv:{}", half + 1);
    assert!(wait_for(120.0, || heard(&garbage) > 0), "{}", said.lock().unwrap());
    // Truncated and written again from the top (a logger restarted in place).
    std::fs::write(&live, lines[..10].join("\n") + "\n").unwrap();
    assert!(wait_for(120.0, || heard("from the top") > 0), "{}", said.lock().unwrap());
    // Replaced by a new file (renamed over it).
    let tmp = p.join("new.csv");
    std::fs::write(&tmp, [&[lines[0]][..], &lines[half..]].concat().join("\n") + "\n").unwrap();
    std::fs::rename(&tmp, &live).unwrap();
    let status = child.wait().unwrap();
    reader.join().unwrap();
    let err = said.lock().unwrap().clone();
    assert!(status.success(), "{err}");
    assert_eq!(heard("from the top"), 2, "{err}");
    assert!(err.contains(&format!("live.csv:{}", half + 1)), "{err}");
    assert_whole_csv(&est, pddf::output::ESTIMATES_HEADER);
    // The file renamed over the first was read from its top, to its end.
    let last_bearing = last_time_us(&p.join("s.bearings.csv"));
    assert!(last_time_us(&est) > last_bearing - 2_000_000, "{} vs {last_bearing}", last_time_us(&est));

    // A TCP NMEA source that drops the connection half-way, then comes back.
    let track = std::fs::read_to_string(p.join("s.track.csv")).unwrap();
    let sentences = nmea_from_track_csv(&track);
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let server = std::thread::spawn(move || {
        let n = sentences.len() / 2;
        for part in [&sentences[..n], &sentences[n..]] {
            let (mut s, _) = listener.accept().unwrap();
            for l in part {
                let _ = s.write_all(l.as_bytes());
            }
            std::thread::sleep(Duration::from_millis(300));
            // dropped here: the source closes
        }
    });
    let out = pddf()
        .current_dir(p)
        .args(["locate", "--follow", "--follow-timeout", "3", "--particles", "5000", "--bearings", "s.bearings.csv"])
        .arg("--track")
        .arg(format!("tcp://127.0.0.1:{port}"))
        .args(["-o", "tcp.csv"])
        .output()
        .unwrap();
    server.join().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    // The second connection's fixes were read: estimates reach the end of the bearings.
    assert_whole_csv(&p.join("tcp.csv"), pddf::output::ESTIMATES_HEADER);
    let last_bearing = last_time_us(&p.join("s.bearings.csv"));
    let last = last_time_us(&p.join("tcp.csv"));
    assert!(last > last_bearing - 2_000_000, "{last} vs {last_bearing}: {err}");
}

/// `pddf live --fake REC --track T --serve ADDR`: samples to position in one process.
/// The recording's bearing sweeps 8° a second for 15 s; the track (written here, from
/// the geometry alone) circles a tag 40 m away so that the tag lies at exactly that
/// bearing from it, heading north. The page's estimate (`/estimate.geojson`) lands on
/// the tag while the bearings CSV is still written whole; the rows the station took are
/// the CSV's.
#[test]
fn live_serves_the_position_from_samples_in_one_process() {
    use std::io::{BufRead, BufReader, Read, Write as _};
    let dir = tempfile::tempdir().unwrap();
    let (secs, rate) = (15.0, 8.0);
    let base = dir.path().join("sweep");
    pddf()
        .args(["simulate", "recording", "--out"])
        .arg(&base)
        .args(["--duration", "15", "--snr", "25", "--schedule", "sweep", "--bearing", "0", "--sweep-rate", "8"])
        .args(["--datatype", "ci8"])
        .assert()
        .success();
    let start_us = 1_765_702_800_000_000i64;
    let frame = pddf::geo::LocalFrame::new(pddf::geo::LatLon { lat_deg: 47.3, lon_deg: 8.5, alt_m: 0.0 });
    let track = dir.path().join("circle.track.csv");
    let mut t = std::fs::File::create(&track).unwrap();
    writeln!(t, "timestamp_us,lat_deg,lon_deg,alt_m,heading_deg").unwrap();
    for k in 0..=(secs as i64 * 10) {
        let b = (rate * k as f64 / 10.0).to_radians();
        let (lat, lon) = frame.latlon(-40.0 * b.sin(), -40.0 * b.cos());
        writeln!(t, "{},{lat:.8},{lon:.8},,0.0", start_us + k * 100_000).unwrap();
    }
    drop(t);
    let out = dir.path().join("live.csv");
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("pddf"))
        .args(["live", "--fake"])
        .arg(f(&base, "sigmf-meta"))
        .args(["--serve", "127.0.0.1:0", "--linger", "120", "--particles", "5000", "--track"])
        .arg(&track)
        .arg("-o")
        .arg(&out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut said = String::new();
    let addr = loop {
        let mut line = String::new();
        assert!(err.read_line(&mut line).unwrap() > 0, "no address: {said}");
        said.push_str(&line);
        if let Some(a) = line.split("http://").nth(1).and_then(|s| s.split('/').next()) {
            break a.to_string();
        }
    };
    std::thread::spawn(move || for _ in err.lines() {});
    let get = |path: &str| -> serde_json::Value {
        let mut s = std::net::TcpStream::connect(&addr).unwrap();
        write!(s, "GET {path} HTTP/1.0\r\nHost: x\r\n\r\n").unwrap();
        let mut buf = Vec::new();
        s.read_to_end(&mut buf).unwrap();
        let at = buf.windows(4).position(|w| w == b"\r\n\r\n").unwrap() + 4;
        serde_json::from_slice(&buf[at..]).unwrap()
    };
    let ended = wait_for(300.0, || get("/state.json")["status"]["ended"] == true);
    let state = get("/state.json");
    let gj = get("/estimate.geojson");
    let _ = child.kill();
    let _ = child.wait();
    assert!(ended, "the station did not end: {}", state["status"]);
    let est = gj["features"].as_array().unwrap().iter().find(|f| f["properties"]["kind"] == "estimate").cloned();
    let c = &est.expect("an estimate on the page")["geometry"]["coordinates"];
    let (e, n) = frame.en(c[1].as_f64().unwrap(), c[0].as_f64().unwrap());
    eprintln!("live --serve: the estimate {:.2} m from the tag; {}", e.hypot(n), state["status"]);
    assert!(e.hypot(n) < 3.0, "the estimate is {:.1} m from the tag", e.hypot(n));
    assert_whole_csv(&out, pddf::bearing::BEARINGS_HEADER);
    let csv = std::fs::read_to_string(&out).unwrap();
    assert_eq!(state["status"]["rows_in"].as_u64(), Some(rows(&csv).len() as u64), "{}", state["status"]);
}

/// A station that cannot start (its address taken) ends `pddf live --serve` at once with
/// that error, not after the whole recording, and with no serving on; the rows made up
/// to then are whole lines.
#[test]
fn live_serve_on_a_taken_address_fails_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let base = simulate(dir.path(), "taken", &["--bearing", "100", "--tag-freq", "149950000"]);
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let track = dir.path().join("t.csv");
    std::fs::write(&track, "timestamp_us,lat_deg,lon_deg,alt_m,heading_deg\n1765702800000000,47.3,8.5,,0\n").unwrap();
    let out = dir.path().join("b.csv");
    let o = pddf()
        .args(["live", "--fake"])
        .arg(f(&base, "sigmf-meta"))
        .args(["--serve", &addr, "--track"])
        .arg(&track)
        .arg("-o")
        .arg(&out)
        .timeout(Duration::from_secs(300))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("--listen") && err.contains(&addr), "{err}");
    assert_whole_csv(&out, pddf::bearing::BEARINGS_HEADER);
    drop(taken);
}
