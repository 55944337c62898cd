//! `pddf serve` benchmark (issue 14's figures), on the release binary:
//!
//! - **latency**: a 330 bearings/s survey replayed at its own pace; a client on
//!   `/events` takes, for every bearing it is sent, its arrival time less the time the
//!   row entered the pipeline (`recv_us`, the same host clock): p50, p99 and max;
//! - **throughput**: the same rows replayed as fast as they go (`--speed 0`), with no
//!   client and with ten reading clients, alternating: rows/s and the ratio;
//! - **memory**: an hour's run at 330 bearings/s replayed at 100× with a client
//!   connected: the server's resident memory sampled every second;
//! - **events**: a minute's survey replayed at 20× (3 s) with three stalled clients
//!   that never read and one that does: updates per second on the reader's stream
//!   (the hub ticks every 100 ms: about 10), and how long the replay took against its
//!   3 s (the stalled clients must not stretch it). The timing figures that the test
//!   `the_stream_is_thinned_and_stalled_clients_hold_nothing_up` no longer holds.
//!
//! - **viewer**: the bytes a second one viewer's `/events` stream takes at 1×, after
//!   its first snapshot (30 s of a survey's steady state);
//! - **online**: a minute's survey (a 40 m circle, the tag 10,20 m from its centre)
//!   replayed at 1×: every second, the page's estimate's error from the truth, against
//!   `pddf locate`'s on the rows up to the same time.
//!
//! `cargo bench -p pddf-cli --bench serve` (about four minutes). Arguments `latency`,
//! `throughput`, `memory`, `events`, `viewer`, `online` run one part.

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_pddf");

fn now_us() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_micros() as i64
}

fn survey(dir: &Path, name: &str, secs: u32) -> PathBuf {
    let base = dir.join(name);
    let o = Command::new(BIN)
        .args(["simulate", "survey", "--path-size", "60", "--duration", &secs.to_string(), "--out"])
        .arg(&base)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    base
}

/// A server replaying `base` at `speed`; its address, and a channel that says when the
/// input has ended.
fn serve(base: &Path, speed: &str) -> (Child, String, std::sync::mpsc::Receiver<Instant>) {
    let mut child = Command::new(BIN)
        .arg("serve")
        .arg("--replay")
        .arg(format!("{}.bearings.csv", base.display()))
        .arg("--track")
        .arg(format!("{}.track.csv", base.display()))
        .args(["--listen", "127.0.0.1:0", "--linger", "3", "--speed", speed])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    let addr = line.split("http://").nth(1).and_then(|s| s.split('/').next()).unwrap().to_string();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in err.lines().map_while(Result::ok) {
            if l.contains("input has ended") {
                let _ = tx.send(Instant::now());
            }
        }
    });
    (child, addr, rx)
}

/// Reads `/events` until `until`, calling `each` with every bearing's `recv_us` and the
/// arrival time.
fn listen(addr: &str, until: Instant, each: &mut dyn FnMut(i64, i64)) {
    let mut c = TcpStream::connect(addr).unwrap();
    write!(c, "GET /events HTTP/1.0\r\n\r\n").unwrap();
    c.set_read_timeout(Some(Duration::from_millis(500))).unwrap();
    let mut r = BufReader::new(c);
    let mut line = String::new();
    while Instant::now() < until {
        line.clear();
        match r.read_line(&mut line) {
            Ok(0) => break,
            Ok(_) => {}
            Err(_) => continue,
        }
        let arrived = now_us();
        if let Some(d) = line.strip_prefix("data: ")
            && let Ok(v) = serde_json::from_str::<serde_json::Value>(d)
            && v.get("tag").is_none()
        {
            for b in v["bearings"].as_array().into_iter().flatten() {
                each(b["recv_us"].as_i64().unwrap_or(arrived), arrived);
            }
        }
    }
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn latency(dir: &Path) {
    let base = survey(dir, "lat", 40);
    let (mut child, addr, _) = serve(&base, "1");
    let mut lat = Vec::new();
    listen(&addr, Instant::now() + Duration::from_secs(25), &mut |recv, arrived| {
        lat.push((arrived - recv) as f64 / 1000.0)
    });
    let _ = child.kill();
    let n = lat.len();
    println!(
        "latency, row into the pipeline → client, 330 bearings/s at 1×: p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms \
         ({n} bearings sent of about {}; thinned to ≤ 40 per 100 ms update)",
        pct(&mut lat, 0.5),
        pct(&mut lat, 0.99),
        pct(&mut lat, 1.0),
        25 * 330
    );
}

/// Rows/s of a `--speed 0` replay with `clients` reading clients.
fn run_fast(base: &Path, rows: usize, clients: usize) -> f64 {
    let t0 = Instant::now();
    let (mut child, addr, ended) = serve(base, "0");
    let readers: Vec<_> = (0..clients)
        .map(|_| {
            let a = addr.clone();
            std::thread::spawn(move || listen(&a, Instant::now() + Duration::from_secs(120), &mut |_, _| {}))
        })
        .collect();
    let end = ended.recv_timeout(Duration::from_secs(300)).expect("the replay ended");
    let _ = child.kill();
    let _ = child.wait();
    drop(readers);
    rows as f64 / end.duration_since(t0).as_secs_f64()
}

fn throughput(dir: &Path) {
    let base = survey(dir, "fast", 300);
    let rows = std::fs::read_to_string(format!("{}.bearings.csv", base.display())).unwrap().lines().count() - 1;
    let (mut none, mut ten) = (Vec::new(), Vec::new());
    for _ in 0..2 {
        none.push(run_fast(&base, rows, 0));
        ten.push(run_fast(&base, rows, 10));
    }
    let (a, b) = (none.iter().sum::<f64>() / 2.0, ten.iter().sum::<f64>() / 2.0);
    println!(
        "throughput, {rows} rows as fast as they go (localizer included): no client {:.0} / {:.0} rows/s, \
         10 clients {:.0} / {:.0} rows/s; ratio {:.3}",
        none[0],
        none[1],
        ten[0],
        ten[1],
        b / a
    );
}

fn rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines().find(|l| l.starts_with("VmRSS:"))?.split_whitespace().nth(1)?.parse().ok()
}

fn memory(dir: &Path) {
    let t = Instant::now();
    let base = survey(dir, "hour", 3600);
    let size = std::fs::metadata(format!("{}.bearings.csv", base.display())).unwrap().len();
    eprintln!(
        "(an hour's survey, {:.0} MB of bearings, made in {:.0} s)",
        size as f64 / 1e6,
        t.elapsed().as_secs_f64()
    );
    let (mut child, addr, ended) = serve(&base, "100");
    let a = addr.clone();
    std::thread::spawn(move || listen(&a, Instant::now() + Duration::from_secs(100), &mut |_, _| {}));
    let mut samples = Vec::new();
    let t0 = Instant::now();
    loop {
        if let Some(kb) = rss_kb(child.id()) {
            samples.push((t0.elapsed().as_secs_f64(), kb));
        }
        if ended.try_recv().is_ok() || t0.elapsed() > Duration::from_secs(120) {
            break;
        }
        std::thread::sleep(Duration::from_secs(1));
    }
    let _ = child.kill();
    let at = |f: f64| samples[((samples.len() - 1) as f64 * f) as usize];
    let peak = samples.iter().map(|s| s.1).max().unwrap_or(0);
    println!(
        "memory, one hour at 330 bearings/s replayed at 100× ({:.0} s) with a client: resident {} MB at 10 %, \
         {} MB at 50 %, {} MB at the end; peak {} MB",
        t0.elapsed().as_secs_f64(),
        at(0.1).1 / 1024,
        at(0.5).1 / 1024,
        at(1.0).1 / 1024,
        peak / 1024
    );
}

fn events(dir: &Path) {
    let base = survey(dir, "events", 60);
    let t0 = Instant::now();
    let (mut child, addr, ended) = serve(&base, "20");
    let stalled: Vec<TcpStream> = (0..3)
        .map(|_| {
            let mut c = TcpStream::connect(&addr).unwrap();
            write!(c, "GET /events HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
            c
        })
        .collect();
    let mut c = TcpStream::connect(&addr).unwrap();
    write!(c, "GET /events HTTP/1.0\r\n\r\n").unwrap();
    c.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut r = BufReader::new(c);
    let (mut line, mut times) = (String::new(), Vec::new());
    while let Ok(n) = r.read_line(&mut line) {
        if n == 0 {
            break;
        }
        if line.starts_with("event: update") {
            times.push(Instant::now());
        }
        if line.starts_with("data: ") && line.contains("\"ended\":true") {
            break;
        }
        line.clear();
    }
    let end = ended.recv_timeout(Duration::from_secs(60)).expect("the replay ended");
    let _ = child.kill();
    let _ = child.wait();
    drop(stalled);
    let span = match (times.first(), times.last()) {
        (Some(a), Some(b)) if times.len() > 1 => b.duration_since(*a).as_secs_f64(),
        _ => 0.0,
    };
    println!(
        "events, 60 s replayed at 20× with 3 stalled clients: {} updates, {:.1} a second; the replay took {:.2} s \
         (3 s of data time)",
        times.len(),
        if span > 0.0 { (times.len() - 1) as f64 / span } else { 0.0 },
        end.duration_since(t0).as_secs_f64()
    );
}

fn viewer(dir: &Path) {
    let base = survey(dir, "viewer", 60);
    let (mut child, addr, _) = serve(&base, "1");
    std::thread::sleep(Duration::from_secs(15));
    let mut c = TcpStream::connect(&addr).unwrap();
    write!(c, "GET /events HTTP/1.0\r\n\r\n").unwrap();
    c.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut r = BufReader::new(c);
    let (mut line, mut snapshot, mut bytes, mut start) = (String::new(), 0usize, 0usize, None);
    while start.is_none_or(|t: Instant| t.elapsed() < Duration::from_secs(30)) {
        line.clear();
        let Ok(n) = r.read_line(&mut line) else { break };
        if n == 0 {
            break;
        }
        match start {
            None => {
                snapshot += n;
                if line.starts_with("data: ") {
                    start = Some(Instant::now());
                }
            }
            Some(_) => bytes += n,
        }
    }
    let secs = start.map_or(1.0, |t| t.elapsed().as_secs_f64());
    let _ = child.kill();
    let _ = child.wait();
    println!(
        "viewer, one /events stream at 1×: snapshot {:.0} KB, then {:.1} KB/s over {secs:.0} s",
        snapshot as f64 / 1e3,
        bytes as f64 / secs / 1e3
    );
}

/// Distance in metres between two (lat, lon) points (flat earth).
fn metres(a: (f64, f64), b: (f64, f64)) -> f64 {
    let k = std::f64::consts::PI / 180.0;
    let (dn, de) = ((b.0 - a.0) * k * 6_371_008.8, (b.1 - a.1) * k * 6_371_008.8 * (a.0 * k).cos());
    de.hypot(dn)
}

fn online(dir: &Path) {
    let base = dir.join("online");
    let o = Command::new(BIN)
        .args(["simulate", "survey", "--path-size", "40", "--duration", "60", "--seed", "3", "--tag=10,20", "--out"])
        .arg(&base)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let truth = std::fs::read_to_string(format!("{}.truth.csv", base.display())).unwrap();
    let row: Vec<&str> = truth.lines().nth(1).unwrap().split(',').collect();
    let (t0, tag): (i64, (f64, f64)) = (row[0].parse().unwrap(), (row[1].parse().unwrap(), row[2].parse().unwrap()));
    let (mut child, addr, ended) = serve(&base, "1");
    let mut seen: Vec<(f64, Option<f64>, f64)> = Vec::new();
    let start = Instant::now();
    while ended.try_recv().is_err() && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_secs(1));
        let mut c = TcpStream::connect(&addr).unwrap();
        write!(c, "GET /state.json HTTP/1.0\r\n\r\n").unwrap();
        let mut body = String::new();
        let _ = std::io::Read::read_to_string(&mut c, &mut body);
        let Some(v) = body.split_once("\r\n\r\n").and_then(|(_, b)| serde_json::from_str::<serde_json::Value>(b).ok())
        else {
            continue;
        };
        let newest = v["bearings"].as_array().and_then(|b| b.last()).and_then(|b| b["t_us"].as_i64());
        let Some(at) = newest else { continue };
        let e = &v["tags"][0]["estimate"];
        let err = e["lat"].as_f64().zip(e["lon"].as_f64()).map(|p| metres(p, tag));
        seen.push(((at - t0) as f64 * 1e-6, err, e["major_m"].as_f64().unwrap_or(f64::NAN)));
    }
    let _ = child.kill();
    let _ = child.wait();
    let rows = std::fs::read_to_string(format!("{}.bearings.csv", base.display())).unwrap();
    let header = rows.lines().next().unwrap().to_string();
    println!("online, 1× replay of a 60 s survey: data time, the page's error, locate's on the same rows (m)");
    for (t, err, major) in seen.iter().filter(|s| s.0 >= 5.0).step_by(5) {
        let cut = t0 + (t * 1e6) as i64;
        let part = dir.join("part.csv");
        let mut text = header.clone() + "\n";
        for l in rows.lines().skip(1) {
            if l.split(',').next().and_then(|v| v.parse::<i64>().ok()).is_some_and(|ts| ts <= cut) {
                text.push_str(l);
                text.push('\n');
            }
        }
        std::fs::write(&part, text).unwrap();
        let out = dir.join("part.jsonl");
        let o = Command::new(BIN)
            .args(["locate", "--particles", "20000", "--format", "jsonl", "--bearings"])
            .arg(&part)
            .arg("--track")
            .arg(format!("{}.track.csv", base.display()))
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        let last = std::fs::read_to_string(&out).ok().and_then(|s| s.lines().last().map(String::from));
        let lerr = o.status.success().then_some(()).and(last).and_then(|l| {
            let v: serde_json::Value = serde_json::from_str(&l).ok()?;
            Some(metres((v["lat_deg"].as_f64()?, v["lon_deg"].as_f64()?), tag))
        });
        let show = |v: Option<f64>| v.map_or("none".to_string(), |x| format!("{x:.1}"));
        println!("  {t:5.1} s: page {:>6} (ellipse ±{major:.0} m), locate {:>6}", show(*err), show(lerr));
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let want = |k: &str| args.is_empty() || args.iter().any(|a| a == k);
    let dir = tempfile::tempdir().unwrap();
    if want("latency") {
        latency(dir.path());
    }
    if want("throughput") {
        throughput(dir.path());
    }
    if want("memory") {
        memory(dir.path());
    }
    if want("events") {
        events(dir.path());
    }
    if want("viewer") {
        viewer(dir.path());
    }
    if want("online") {
        online(dir.path());
    }
}
