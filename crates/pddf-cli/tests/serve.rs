//! `pddf serve` end to end: a replayed survey, its feeds checked against the simulator's
//! truth (the KrakenSDR station feed in Kraken's own angle convention, the estimate's
//! GeoJSON, Cursor-on-Target over UDP), the event stream, stalled clients, what the
//! server refuses to serve, and the page in a real browser (Debian's chromium, installed
//! by scripts/install-test-tools.sh).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::f;

fn bin() -> PathBuf {
    assert_cmd::cargo::cargo_bin("pddf")
}

/// A survey: a cart on a 40 m circle for `secs` s, the tag at (10, 20) m.
fn survey(dir: &Path, secs: &str) -> PathBuf {
    survey_named(dir, "s", secs, "10,20")
}

/// A survey `name` with the tag at `tag` (east,north m): the same track for every tag.
fn survey_named(dir: &Path, name: &str, secs: &str, tag: &str) -> PathBuf {
    let base = dir.join(name);
    let o = Command::new(bin())
        .args(["simulate", "survey", "--path-size", "40", "--duration", secs, "--seed", "3", "--out"])
        .arg(&base)
        .arg(format!("--tag={tag}"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    base
}

/// A running `pddf serve` and the address it bound.
struct Served {
    child: Child,
    addr: String,
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts `pddf serve --replay` of the survey on a free loopback port.
fn serve(base: &Path, extra: &[&str]) -> Served {
    let mut args: Vec<std::ffi::OsString> = vec!["--replay".into(), f(base, "bearings.csv").into()];
    args.extend(["--track".into(), f(base, "track.csv").into()]);
    args.extend(["--linger", "60", "--particles", "5000"].map(Into::into));
    args.extend(extra.iter().map(Into::into));
    serve_with(&args)
}

/// Starts `pddf serve ARGS` on a free loopback port; its address from its first line.
fn serve_with(args: &[std::ffi::OsString]) -> Served {
    let mut child = Command::new(bin())
        .arg("serve")
        .args(["--listen", "127.0.0.1:0"])
        .args(args)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    let addr = line.split("http://").nth(1).and_then(|s| s.split('/').next()).unwrap_or_else(|| panic!("{line}"));
    // Keep draining its messages so it never blocks on a full pipe.
    std::thread::spawn(move || for _ in err.lines() {});
    Served { child, addr: addr.to_string() }
}

/// A GET: status code, headers and body.
fn get(addr: &str, path: &str) -> (u16, String, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    // HTTP/1.0: the whole body, never chunked.
    write!(s, "GET {path} HTTP/1.0\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).unwrap();
    let split = buf.windows(4).position(|w| w == b"\r\n\r\n").unwrap_or(buf.len());
    let head = String::from_utf8_lossy(&buf[..split]).to_string();
    let code = head.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    (code, head, buf[(split + 4).min(buf.len())..].to_vec())
}

fn json(addr: &str, path: &str) -> serde_json::Value {
    let (code, _, body) = get(addr, path);
    assert_eq!(code, 200, "{path}");
    serde_json::from_slice(&body).unwrap()
}

/// Waits (at most `secs`) until the replay has ended.
fn wait_ended(addr: &str, secs: f64) -> serde_json::Value {
    let t = Instant::now();
    loop {
        let s = json(addr, "/state.json");
        if s["status"]["ended"] == true {
            return s;
        }
        assert!(t.elapsed().as_secs_f64() < secs, "the replay did not end in {secs} s: {}", s["status"]);
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Waits (at most `secs` of wall time) until tag 0's estimate is `data_s` seconds of data
/// time into the survey at `base` (from its truth CSV's first row).
fn wait_data_time(addr: &str, base: &Path, data_s: f64, secs: f64) {
    let truth = std::fs::read_to_string(f(base, "truth.csv")).unwrap();
    let t0: i64 = truth.lines().nth(1).and_then(|l| l.split(',').next()).unwrap().parse().unwrap();
    let t = Instant::now();
    loop {
        let s = json(addr, "/state.json");
        let at = s["tags"][0]["estimate"]["t_us"].as_i64().map(|t_us| (t_us - t0) as f64 / 1e6);
        if at.is_some_and(|a| a >= data_s) || s["status"]["ended"] == true {
            return;
        }
        assert!(t.elapsed().as_secs_f64() < secs, "no estimate {data_s} s into the data in {secs} s: {s}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The tag's position (lat, lon) from the truth CSV.
fn truth(base: &Path) -> (f64, f64) {
    let t = std::fs::read_to_string(f(base, "truth.csv")).unwrap();
    let v: Vec<f64> = t.lines().nth(1).unwrap().split(',').skip(1).take(2).map(|x| x.parse().unwrap()).collect();
    (v[0], v[1])
}

/// Distance (m) and azimuth (degrees from north) from `a` to `b`, flat earth (exact to
/// millimetres over these distances), computed here rather than by pddf.
fn towards(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let k = std::f64::consts::PI / 180.0;
    let (dn, de) = ((b.0 - a.0) * k * 6_371_008.8, (b.1 - a.1) * k * 6_371_008.8 * (a.0 * k).cos());
    (de.hypot(dn), de.atan2(dn).to_degrees().rem_euclid(360.0))
}

fn tag<'a>(xml: &'a str, k: &str) -> &'a str {
    xml.split(&format!("<{k}>")).nth(1).and_then(|s| s.split(&format!("</{k}>")).next()).unwrap_or("")
}

/// The KrakenSDR feed, read as df-aggregator reads it (HEADING + 360 − DOA), points from
/// the station at the true tag; the estimate's GeoJSON lies on it; a CoT listener hears
/// bearing lines and the estimate.
#[test]
fn the_feeds_point_at_the_tag() {
    let dir = tempfile::tempdir().unwrap();
    let base = survey(dir.path(), "60");
    let cot = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    cot.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let cot_addr = cot.local_addr().unwrap().to_string();
    let s = serve(&base, &["--speed", "12", "--station", "cart 1", "--tag-freq", "150.1M", "--cot", &cot_addr]);
    let tag_ll = truth(&base);
    let mut errs = Vec::new();
    let t = Instant::now();
    // Read until 15 readings (after the replay the feed keeps its last): no figure of time.
    while errs.len() < 15 && t.elapsed() < Duration::from_secs(300) {
        std::thread::sleep(Duration::from_millis(200));
        let (code, head, body) = get(&s.addr, "/doa.xml");
        if code != 200 {
            continue;
        }
        assert!(head.contains("application/xml"), "{head}");
        let x = String::from_utf8(body).unwrap();
        assert_eq!(tag(&x, "STATION_ID"), "cart 1");
        assert_eq!(tag(&x, "FREQUENCY"), "150.100000");
        let conf: i64 = tag(&x, "CONF").parse().expect("CONF is an integer");
        assert!((0..=100).contains(&conf));
        let num = |k: &str| tag(&x, k).parse::<f64>().unwrap();
        let (lat, lon) = (num("LATITUDE"), num("LONGITUDE"));
        let world = (num("HEADING") + 360.0 - num("DOA")).rem_euclid(360.0);
        let (_, want) = towards((lat, lon), tag_ll);
        errs.push(pddf::angle::diff_deg(world, want).abs());
    }
    assert!(errs.len() >= 10, "only {} feed readings", errs.len());
    errs.sort_by(f64::total_cmp);
    assert!(errs[errs.len() / 2] < 8.0, "median feed error {:.1}°: {errs:?}", errs[errs.len() / 2]);
    let st = wait_ended(&s.addr, 300.0);
    assert!(st["status"]["rows_in"].as_u64().unwrap() > 10_000);
    // The planner's next leg: 15 s of waypoints from the vehicle, in time order, at the
    // cart's own speed (it circles at about 1.4 m/s), and the time to a fix.
    let (code, _, body) = get(&s.addr, "/plan.json");
    assert_eq!(code, 200, "{}", String::from_utf8_lossy(&body));
    let plan: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(plan["criterion"], "time-to-fix");
    let wps = plan["waypoints"].as_array().unwrap();
    let ts: Vec<f64> = wps.iter().map(|w| w["t_offset_s"].as_f64().unwrap()).collect();
    assert!(ts.windows(2).all(|w| w[1] > w[0]) && (ts[ts.len() - 1] - 15.0).abs() < 1e-9, "{ts:?}");
    let speed = plan["speed_mps"].as_f64().unwrap();
    assert!((0.8..2.5).contains(&speed), "speed {speed}");
    let from = (plan["from"]["lat_deg"].as_f64().unwrap(), plan["from"]["lon_deg"].as_f64().unwrap());
    let end = (wps[wps.len() - 1]["lat_deg"].as_f64().unwrap(), wps[wps.len() - 1]["lon_deg"].as_f64().unwrap());
    let (leg, _) = towards(from, end);
    assert!(leg <= speed * 15.0 + 1.0, "a 15 s leg of {leg:.1} m at {speed} m/s");
    assert!(plan["time_to_fix_s"].as_f64().is_some_and(|t| t >= 0.0), "{plan}");
    let (code, _, _) = get(&s.addr, "/plan.json?tag=3");
    assert_eq!(code, 404);
    let gj = json(&s.addr, "/estimate.geojson");
    let feats = gj["features"].as_array().unwrap();
    let est = feats.iter().find(|f| f["properties"]["kind"] == "estimate").expect("an estimate");
    let c = &est["geometry"]["coordinates"];
    let (d, _) = towards((c[1].as_f64().unwrap(), c[0].as_f64().unwrap()), tag_ll);
    assert!(d < 10.0, "estimate {d:.1} m from the tag");
    assert!(feats.iter().any(|f| f["properties"]["kind"] == "ellipse95"));
    assert!(feats.iter().any(|f| f["properties"]["kind"] == "ray" && f["properties"]["station"] == "cart 1"));
    // CoT: both kinds of event, well-formed enough to name their type and a point; each
    // stamped with when it was sent (the host's clock, not the replay's data time), stale
    // after that, at most one of a kind a second at 12×, uids without spaces.
    let (mut rb, mut est) = (Vec::new(), Vec::new());
    let mut buf = [0u8; 65536];
    let t = Instant::now();
    let attr =
        |x: &str, k: &str| x.split(&format!(" {k}=\"")).nth(1).and_then(|v| v.split('"').next()).map(String::from);
    let when = |v: &str| chrono::DateTime::parse_from_rfc3339(v).unwrap().timestamp_millis();
    let now_ms = || std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_millis() as i64;
    cot.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    while t.elapsed() < Duration::from_secs(120) {
        let Ok(n) = cot.recv(&mut buf) else { break };
        let x = String::from_utf8_lossy(&buf[..n]).to_string();
        assert!(x.contains("<event version=\"2.0\"") && x.contains("<point lat=\""), "{x}");
        let (sent, stale) = (when(&attr(&x, "time").unwrap()), when(&attr(&x, "stale").unwrap()));
        assert!((now_ms() - sent).abs() < 120_000 && stale > sent, "{x}");
        assert!(!attr(&x, "uid").unwrap().contains(' '), "{x}");
        if x.contains("type=\"u-rb-a\"") {
            assert!(x.contains("<northRef value=\"0\"/>"), "{x}");
            rb.push(sent);
        } else if x.contains("type=\"a-u-G\"") {
            est.push(sent);
        }
    }
    assert!(!rb.is_empty() && !est.is_empty(), "CoT bearings {}, estimates {}", rb.len(), est.len());
    for v in [&rb, &est] {
        assert!(v.windows(2).all(|w| w[1] - w[0] >= 990), "more than one a second: {v:?}");
    }
}

/// Two tags in one bearings file (a `tag_hz` column), each named, each its own
/// localizer: both estimates near their own truths, told apart by name.
#[test]
fn two_tags_are_located_apart_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (survey_named(dir.path(), "a", "60", "10,20"), survey_named(dir.path(), "b", "60", "-30,50"));
    assert_eq!(std::fs::read(f(&a, "track.csv")).unwrap(), std::fs::read(f(&b, "track.csv")).unwrap());
    let mut rows: Vec<(i64, String)> = Vec::new();
    for (base, hz) in [(&a, "150100000"), (&b, "150200000")] {
        let text = std::fs::read_to_string(f(base, "bearings.csv")).unwrap();
        for l in text.lines().skip(1) {
            rows.push((l.split(',').next().unwrap().parse().unwrap(), format!("{l},{hz}")));
        }
    }
    rows.sort_by_key(|r| r.0);
    let mut both = String::from("timestamp_us,bearing_deg,confidence,sigma_deg,snr_db_1khz,tag_hz\n");
    for (_, l) in &rows {
        both.push_str(l);
        both.push('\n');
    }
    let merged = dir.path().join("m");
    std::fs::write(f(&merged, "bearings.csv"), both).unwrap();
    std::fs::copy(f(&a, "track.csv"), f(&merged, "track.csv")).unwrap();
    let s = serve(&merged, &["--speed", "30", "--tag-freq", "150.1M,150.2M", "--name", "fox", "--name", "badger"]);
    wait_ended(&s.addr, 300.0);
    let gj = json(&s.addr, "/estimate.geojson");
    for (name, base) in [("fox", &a), ("badger", &b)] {
        let est = gj["features"]
            .as_array()
            .unwrap()
            .iter()
            .find(|f| f["properties"]["kind"] == "estimate" && f["properties"]["tag"] == name)
            .unwrap_or_else(|| panic!("no estimate of {name}: {gj}"));
        let c = &est["geometry"]["coordinates"];
        let (d, _) = towards((c[1].as_f64().unwrap(), c[0].as_f64().unwrap()), truth(base));
        assert!(d < 10.0, "{name}: {d:.1} m from its tag");
    }
    // The station feed of each tag, by ?tag=K.
    let (code, _, x) = get(&s.addr, "/doa.xml?tag=1");
    assert_eq!(code, 200);
    assert_eq!(tag(&String::from_utf8(x).unwrap(), "FREQUENCY"), "150.200000");
}

/// A pulsed tag (20 ms every second): the page is given its pulses, with their width and
/// the period, as the simulator made them.
#[test]
fn a_pulsed_tags_pulses_reach_the_page() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("p");
    let o = Command::new(bin())
        .args(["simulate", "survey", "--duration", "20", "--pulse", "0.02,1", "--seed", "4", "--out"])
        .arg(&base)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = serve(&base, &["--speed", "40"]);
    let st = wait_ended(&s.addr, 300.0);
    let pulses = st["tags"][0]["pulses"].as_array().unwrap();
    assert!((17..=21).contains(&pulses.len()), "{} pulses", pulses.len());
    for p in pulses {
        let w = p["width_ms"].as_f64().unwrap();
        assert!((15.0..30.0).contains(&w), "{p}");
    }
    let period = pulses.last().unwrap()["period_s"].as_f64().unwrap();
    assert!((period - 1.0).abs() < 0.02, "period {period}");
}

/// The event stream: a snapshot, then updates, each with at most 40 bearings however fast
/// the rows come (here 330 × 20 a second); three stalled clients hold nothing up: the
/// replay ends while they never read. Waits for conditions only (the stream's own
/// "ended"), so a busy machine passes; the rate of updates (about 10 a second) and how
/// long the replay takes are figures of `cargo bench -p pddf-cli --bench serve events`.
#[test]
fn the_stream_is_thinned_and_stalled_clients_hold_nothing_up() {
    let dir = tempfile::tempdir().unwrap();
    let base = survey(dir.path(), "60");
    let rows = std::fs::read_to_string(f(&base, "bearings.csv")).unwrap().lines().count() - 1;
    let s = serve(&base, &["--speed", "20"]);
    // Stalled clients: they ask for the stream and never read it.
    let stalled: Vec<TcpStream> = (0..3)
        .map(|_| {
            let mut c = TcpStream::connect(&s.addr).unwrap();
            write!(c, "GET /events HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
            c
        })
        .collect();
    let mut c = TcpStream::connect(&s.addr).unwrap();
    write!(c, "GET /events HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    // Generous: a status event comes at least once a second even without news.
    c.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let mut r = BufReader::new(c);
    let (mut events, mut kinds) = (Vec::new(), Vec::new());
    let mut line = String::new();
    let mut kind = String::new();
    let ended = |e: &serde_json::Value| e["status"]["ended"] == true;
    let mut update_bytes = Vec::new();
    while !events.last().is_some_and(ended) {
        line.clear();
        let n = r.read_line(&mut line).expect("the stream went quiet for 60 s");
        if kind == "update" && line.starts_with("data: ") {
            update_bytes.push((n + "event: update\n\n".len(), line.contains("\"shapes\":")));
        }
        assert!(n > 0, "the stream closed before the replay ended, after {} events", events.len());
        if let Some(k) = line.strip_prefix("event: ") {
            kind = k.trim().to_string();
        } else if let Some(d) = line.strip_prefix("data: ") {
            kinds.push(kind.clone());
            events.push(serde_json::from_str::<serde_json::Value>(d).unwrap());
        }
    }
    assert_eq!(kinds.first().map(String::as_str), Some("snapshot"), "{kinds:?}");
    let updates: Vec<&serde_json::Value> = events.iter().skip(1).collect();
    assert!(updates.len() >= 3, "{} updates over the whole replay", updates.len());
    let sent: usize = updates.iter().map(|u| u["bearings"].as_array().unwrap().len()).sum();
    for u in &updates {
        assert!(u["bearings"].as_array().unwrap().len() <= 6);
    }
    // Thinned: a few of the rows, not all of them.
    assert!(sent > 0 && sent < rows / 4, "{sent} of {rows} rows sent");
    // One viewer's bytes a second in the steady state (after the first 10 updates), at
    // most: ten updates a second (the broadcaster's tick) and the shapes (cloud,
    // ellipse) at most once a second of the host's clock, whatever the replay's speed
    // or the machine's load. So the bound is 9 updates without shapes and 1 with.
    let steady: Vec<(usize, bool)> = update_bytes.iter().copied().skip(10).collect();
    let mean = |shapes: bool| {
        let v: Vec<usize> = steady.iter().filter(|s| s.1 == shapes).map(|s| s.0).collect();
        v.iter().sum::<usize>() as f64 / v.len().max(1) as f64
    };
    let per_s = 9.0 * mean(false) + mean(true);
    eprintln!(
        "one viewer: {:.0} B an update, {:.0} B with the shapes: at most {:.1} KB/s",
        mean(false),
        mean(true),
        per_s / 1e3
    );
    assert!(per_s <= 30e3, "{:.1} KB/s", per_s / 1e3);
    // The shapes are not in every update.
    let with_shapes = updates.iter().filter(|u| u.get("shapes").is_some()).count();
    assert!(with_shapes > 0 && with_shapes < updates.len(), "{with_shapes} of {} updates had shapes", updates.len());
    // The replay ended with the stalled clients still connected and unread.
    assert_eq!(wait_ended(&s.addr, 300.0)["status"]["ended"], true);
    drop(stalled);
}

/// Only the page's own paths are served: no file by a path with `..`, none outside
/// `--tiles`, whose tiles are found by number; and the page asks for nothing outside.
#[test]
fn nothing_outside_what_the_page_needs_is_served() {
    let dir = tempfile::tempdir().unwrap();
    let base = survey(dir.path(), "20");
    let tiles = dir.path().join("tiles");
    std::fs::create_dir_all(tiles.join("3/4")).unwrap();
    std::fs::write(tiles.join("3/4/5.png"), b"\x89PNG tile").unwrap();
    std::fs::write(dir.path().join("secret.png"), b"secret").unwrap();
    let s = serve(&base, &["--speed", "50", "--tiles", tiles.to_str().unwrap()]);
    let (code, _, body) = get(&s.addr, "/tiles/3/4/5.png");
    assert_eq!((code, body.as_slice()), (200, &b"\x89PNG tile"[..]));
    for p in [
        "/tiles/../secret.png",
        "/tiles/3/4/../../../secret.png",
        "/../secret.png",
        "/%2e%2e/secret.png",
        "/tiles/3/4/5.png/../../../../secret.png",
        "/s.truth.csv",
        "/etc/passwd",
    ] {
        let (code, _, body) = get(&s.addr, p);
        assert_eq!(code, 404, "{p}");
        assert!(!String::from_utf8_lossy(&body).contains("secret"), "{p}");
    }
    let (code, head, page) = get(&s.addr, "/");
    assert_eq!(code, 200);
    assert!(head.contains("Content-Security-Policy: default-src 'self'"), "{head}");
    let page = String::from_utf8(page).unwrap();
    assert!(
        !page.contains("http://") && !page.contains("https://") && !page.contains("src=\"//"),
        "the page links out"
    );
    let (code, _, _) = get(&s.addr, "/nope");
    assert_eq!(code, 404);
    drop(s);
    // The same tile from an MBTiles file (TMS rows: y = 2^z − 1 − 5 = 2 at z = 3).
    let mb = dir.path().join("t.mbtiles");
    let db = rusqlite::Connection::open(&mb).unwrap();
    db.execute_batch(
        "CREATE TABLE metadata (name TEXT, value TEXT); INSERT INTO metadata VALUES ('format', 'png');
         CREATE TABLE tiles (zoom_level INTEGER, tile_column INTEGER, tile_row INTEGER, tile_data BLOB);",
    )
    .unwrap();
    db.execute("INSERT INTO tiles VALUES (3, 4, 2, ?1)", [&b"\x89PNG mb"[..]]).unwrap();
    drop(db);
    let s = serve(&base, &["--speed", "50", "--tiles", mb.to_str().unwrap()]);
    let (code, head, body) = get(&s.addr, "/tiles/3/4/5.png");
    assert_eq!((code, body.as_slice()), (200, &b"\x89PNG mb"[..]), "{head}");
    assert_eq!(get(&s.addr, "/tiles/3/4/4.png").0, 404);
    // Not a folder and not an MBTiles file: an error naming it.
    let o = Command::new(bin())
        .args(["serve", "--replay"])
        .arg(f(&base, "bearings.csv"))
        .arg("--track")
        .arg(f(&base, "track.csv"))
        .args(["--listen", "127.0.0.1:0", "--tiles"])
        .arg(dir.path().join("secret.png"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("secret.png"));
}

/// The page in headless Chromium, fed by a replay: the compass's bearing, the estimate
/// and its ellipse near the truth, and a tag name with markup in it shown as text.
#[test]
fn the_page_shows_the_bearing_and_the_estimate_in_a_real_browser() {
    let Some(browser) = ["chromium", "chromium-browser"]
        .into_iter()
        .find(|b| Command::new(b).arg("--version").stdout(Stdio::null()).stderr(Stdio::null()).status().is_ok())
    else {
        let msg = "NO BROWSER: chromium not found; the browser test of `pddf serve` did NOT run \
                   (scripts/install-test-tools.sh installs it)";
        eprintln!("\n{}\n{msg}\n{}\n", "!".repeat(72), "!".repeat(72));
        assert!(std::env::var_os("PDDF_REQUIRE_BROWSER").is_none(), "{msg}");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let base = survey(dir.path(), "60");
    let name = "fox <script>alert(1)</script> & co";
    // 60 s at 5×: still replaying while the browser looks (8 updates, 0.8 s, each time).
    let s = serve(&base, &["--speed", "5", "--name", name]);
    // The browser looks once the estimate has 30 s of the circle behind it, whatever the
    // machine's load: a wall-clock sleep let a busy CI machine look at 15 s, while the
    // estimate was still 18 m off.
    wait_data_time(&s.addr, &base, 30.0, 300.0);
    let profile = dir.path().join("profile");
    let o = Command::new(browser)
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--virtual-time-budget=10000"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--dump-dom")
        .arg(format!("http://{}/?updates=8", s.addr))
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&o.stdout).to_string();
    let text = |id: &str| -> String {
        let at = dom.find(&format!("id=\"{id}\"")).unwrap_or_else(|| panic!("no #{id} in {dom}"));
        let rest = &dom[at..];
        rest[rest.find('>').unwrap() + 1..rest.find('<').unwrap()].to_string()
    };
    // The name is text: escaped in the DOM, never a script element.
    assert_eq!(text("tag-name"), "fox &lt;script&gt;alert(1)&lt;/script&gt; &amp; co");
    assert!(!dom.contains("<script>alert"), "the name became markup");
    // The compass shows a bearing; the last one the replay sent.
    let rel = text("bearing-rel");
    let rel: f64 = rel.trim_end_matches('°').parse().unwrap_or_else(|_| panic!("bearing {rel:?}"));
    assert!((0.0..360.0).contains(&rel));
    // The estimate near the truth, with its ellipse.
    let est = text("estimate");
    let ll: Vec<f64> = est.split(", ").map(|v| v.parse().unwrap()).collect();
    let (d, _) = towards((ll[0], ll[1]), truth(&base));
    assert!(d < 15.0, "the page's estimate is {d:.1} m from the tag ({est})");
    let el = text("ellipse");
    assert!(el.starts_with("±") && el.ends_with(" m (semi-axes)") && el.contains(" m × ±"), "{el}");
    // The instruction: "go …" once the ellipse deserves it, "not yet" while its
    // semi-major axis is above 20 m (and half the distance).
    let go = text("go");
    let major: f64 = el.trim_start_matches('±').split(" m × ").next().unwrap().parse().unwrap();
    assert!(go.starts_with("go ") || go.starts_with("not yet: ") && major > 20.0, "{go} with the ellipse {el}");
    // The planner's next leg, with the time to a fix.
    let plan = text("plan");
    assert!(
        plan.starts_with("steer ") && plan.contains("° true for 15 s") && plan.contains("fix under 20 m in "),
        "{plan}"
    );
    // What is drawn: a screenshot of the same page, read back. The map panel (the right
    // column's upper part) holds the estimate's cross and ellipse in the tag's red and
    // the rays in blue; the compass (the left column) its blue needle.
    let shot = dir.path().join("page.png");
    let o = Command::new(browser)
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--hide-scrollbars"])
        .args(["--virtual-time-budget=10000", "--window-size=1600,1000"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("http://{}/?updates=8", s.addr))
        .output()
        .unwrap();
    assert!(shot.exists(), "no screenshot: {}", String::from_utf8_lossy(&o.stderr));
    let dec = png::Decoder::new(std::fs::File::open(&shot).unwrap());
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let (w, h, ch) = (info.width as usize, info.height as usize, info.color_type.samples());
    let count = |x0: f64, x1: f64, y0: f64, y1: f64, want: &dyn Fn(u8, u8, u8) -> bool| {
        let mut n = 0;
        for y in (y0 * h as f64) as usize..(y1 * h as f64) as usize {
            for x in (x0 * w as f64) as usize..(x1 * w as f64) as usize {
                let i = (y * w + x) * ch;
                n += want(buf[i], buf[i + 1], buf[i + 2]) as usize;
            }
        }
        n
    };
    let red = |r: u8, g: u8, b: u8| r > 150 && g < 60 && b < 60;
    let blue = |r: u8, g: u8, b: u8| b > 180 && r < 90 && g < 90;
    let (map_red, map_blue) = (count(0.47, 1.0, 0.12, 0.6, &red), count(0.47, 1.0, 0.12, 0.6, &blue));
    let compass_blue = count(0.0, 0.45, 0.08, 0.7, &blue);
    assert!(map_red > 600, "estimate and ellipse on the map: {map_red} red pixels");
    assert!(map_blue > 1500, "rays on the map: {map_blue} blue pixels");
    assert!(compass_blue > 2000, "the compass needle: {compass_blue} blue pixels");
}

/// Bad input: a missing file, an address that cannot be bound, a CoT target that is not
/// HOST:PORT — exit code 1 and a message naming it, and no server left running.
#[test]
fn bad_input_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let base = survey(dir.path(), "10");
    let run = |args: &[&str]| {
        let o = Command::new(bin())
            .arg("serve")
            .args(["--track"])
            .arg(f(&base, "track.csv"))
            .args(["--linger", "0"])
            .args(args)
            .output()
            .unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).to_string())
    };
    let bearings = f(&base, "bearings.csv");
    let b = bearings.to_str().unwrap();
    for (args, needle) in [
        (vec!["--replay", "missing.csv", "--listen", "127.0.0.1:0"], "missing.csv"),
        (vec!["--replay", b, "--listen", "203.0.113.7:1"], "--listen"),
        (vec!["--replay", b, "--listen", "127.0.0.1:0", "--cot", "nohost"], "--cot"),
        (vec!["--replay", b, "--listen", "127.0.0.1:0", "--tiles", "missing.mbtiles"], "missing.mbtiles"),
    ] {
        let (code, err) = run(&args);
        assert_eq!(code, Some(1), "{args:?}: {err}");
        assert!(err.contains(needle) && !err.contains("panicked"), "{args:?}: {err}");
    }
}

/// One malformed (or odd) request of the HTTP fuzz, from `rng`: what to send, and
/// whether a complete head went out (so an answer is owed).
fn odd_request(rng: &mut rand_xoshiro::Xoshiro256PlusPlus) -> (Vec<u8>, bool) {
    use rand::RngExt;
    let paths = ["/", "/doa.json", "/doa.xml?tag=0", "/events", "/state.json", "/tiles/1/2/3.png", "/x?tag=-1"];
    let path = paths[rng.random_range(0..paths.len())];
    let methods = ["GET", "HEAD", "POST", "PUT", "DELETE", "PATCH", "BREW", "get", "OPTIONS", "CONNECT"];
    let method = methods[rng.random_range(0..methods.len())];
    let junk = |rng: &mut rand_xoshiro::Xoshiro256PlusPlus, n: usize| -> Vec<u8> {
        (0..n).map(|_| rng.random::<u8>()).collect()
    };
    let mut v = Vec::new();
    let complete = match rng.random_range(0..10) {
        // The request that ended tiny_http: a huge declared body, never sent.
        0 => {
            let len = ["99999999999", "18446744073709551615", "99999999999999999999999", "-5", "0x10", "1, 2"]
                [rng.random_range(0..6)];
            write!(v, "{method} {path} HTTP/1.1\r\nHost: x\r\nContent-Length: {len}\r\n\r\n").unwrap();
            true
        }
        1 => {
            write!(v, "{method} {path} HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\nffffffff\r\n").unwrap();
            true
        }
        // Binary junk, then a blank line.
        2 => {
            let n = rng.random_range(1..3000);
            v = junk(rng, n);
            v.extend_from_slice(b"\r\n\r\n");
            true
        }
        // Versions that are not HTTP/1.x.
        3 => {
            let ver = ["HTTP/2.0", "HTTP/0.9", "HTTP/9.9", "HTCPCP/1.0", ""][rng.random_range(0..5)];
            write!(v, "{method} {path} {ver}\r\n\r\n").unwrap();
            true
        }
        // A head too large, or too many headers.
        4 => {
            let n = rng.random_range(10_000..40_000);
            write!(v, "GET {path} HTTP/1.1\r\nX-Big: {}\r\n\r\n", "a".repeat(n)).unwrap();
            true
        }
        5 => {
            write!(v, "GET {path} HTTP/1.1\r\n").unwrap();
            for i in 0..rng.random_range(60..500) {
                write!(v, "X-{i}: y\r\n").unwrap();
            }
            v.extend_from_slice(b"\r\n");
            true
        }
        // A head cut short, the connection closed.
        6 => {
            let full = format!("{method} {path} HTTP/1.1\r\nHost: x\r\n\r\n");
            let cut = rng.random_range(0..full.len() - 1);
            v.extend_from_slice(&full.as_bytes()[..cut]);
            false
        }
        // Odd targets and queries.
        7 => {
            let t = ["*", "http://evil/", "//x", "/%00", "/?tag=999", "/doa.xml?tag=abc", "/\u{1F98A}", ""]
                [rng.random_range(0..8)];
            write!(v, "{method} {t} HTTP/1.1\r\n\r\n").unwrap();
            true
        }
        // A well-formed request with random bytes in a header value.
        8 => {
            write!(v, "{method} {path} HTTP/1.1\r\nX-J: ").unwrap();
            let n = rng.random_range(1..200);
            v.extend(junk(rng, n).into_iter().filter(|b| *b != b'\n' && *b != b'\r'));
            v.extend_from_slice(b"\r\n\r\n");
            true
        }
        _ => {
            write!(v, "{method} {path} HTTP/1.0\r\n\r\n").unwrap();
            true
        }
    };
    (v, complete)
}

/// Reads what the server answers on `s` (at most 64 KiB, for at most 30 s): its status
/// code, `None` when it closed without one.
fn answer(s: &mut TcpStream) -> Option<u16> {
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let mut buf = Vec::new();
    let mut chunk = [0u8; 4096];
    while buf.len() < 65536 && !buf.windows(4).any(|w| w == b"\r\n\r\n") {
        match s.read(&mut chunk) {
            Ok(0) | Err(_) => break,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
        }
    }
    let line = String::from_utf8_lossy(&buf[..buf.len().min(64)]).to_string();
    line.strip_prefix("HTTP/1.1 ").and_then(|r| r.get(..3)).and_then(|c| c.parse().ok())
}

/// The server's peak resident memory so far, KiB (Linux).
fn peak_kib(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

/// No request ends the server: thousands of malformed ones on loopback (the huge
/// `Content-Length` that made tiny_http allocate it, junk, other HTTP versions, heads too
/// large, bodies, odd methods and targets, heads cut short), from 4 clients at once.
/// Every complete head is answered with a status (and a refused one with 4xx/5xx), the
/// server stays up, answers the page after, and its memory stays bounded.
#[test]
fn no_request_ends_the_server() {
    use rand::SeedableRng;
    let dir = tempfile::tempdir().unwrap();
    let base = survey(dir.path(), "30");
    let mut s = serve(&base, &["--speed", "2"]);
    let pid = s.child.id();
    let before = peak_kib(pid);
    const EACH: usize = 750;
    let workers: Vec<_> = (0..4u64)
        .map(|w| {
            let addr = s.addr.clone();
            std::thread::spawn(move || {
                let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(w);
                let mut codes = std::collections::BTreeMap::<u16, usize>::new();
                for _ in 0..EACH {
                    let (req, complete) = odd_request(&mut rng);
                    let mut c = TcpStream::connect(&addr).expect("the server is gone");
                    let _ = c.write_all(&req);
                    if !complete {
                        drop(c);
                        continue;
                    }
                    let code = answer(&mut c);
                    let text = String::from_utf8_lossy(&req[..req.len().min(80)]).to_string();
                    let code = code.unwrap_or_else(|| panic!("no answer to {text:?}"));
                    // What the server must refuse, it refuses.
                    if text.contains("Content-Length: 9") || text.contains("HTTP/2.0") || text.starts_with("POST") {
                        assert!(code >= 400, "{code} to {text:?}");
                    }
                    *codes.entry(code).or_default() += 1;
                }
                codes
            })
        })
        .collect();
    let mut codes = std::collections::BTreeMap::<u16, usize>::new();
    for w in workers {
        for (k, v) in w.join().unwrap() {
            *codes.entry(k).or_default() += v;
        }
    }
    let answered: usize = codes.values().sum();
    eprintln!("HTTP fuzz: {} requests sent, {answered} answered: {codes:?}", 4 * EACH);
    assert!(codes.keys().all(|c| [200, 204, 400, 404, 405, 413, 431, 503, 505].contains(c)), "{codes:?}");
    assert!(codes.get(&413).is_some_and(|n| *n > 50) && codes.get(&505).is_some_and(|n| *n > 10), "{codes:?}");
    // Idle connections that never send a byte (more than the server serves at once):
    // a request meanwhile is answered (503 when every place is taken), never left hanging.
    let idle: Vec<TcpStream> = (0..300).filter_map(|_| TcpStream::connect(&s.addr).ok()).collect();
    std::thread::sleep(Duration::from_millis(300));
    let mut c = TcpStream::connect(&s.addr).unwrap();
    c.write_all(b"GET / HTTP/1.0\r\n\r\n").unwrap();
    let code = answer(&mut c).expect("no answer while idle connections hold the server");
    assert!(code == 200 || code == 503, "{code}");
    drop(idle);
    // Alive, and answering.
    assert!(s.child.try_wait().is_ok_and(|st| st.is_none()), "the server ended");
    assert_eq!(get(&s.addr, "/").0, 200);
    assert_eq!(get(&s.addr, "/state.json").0, 200);
    let (code, head, _) = get(&s.addr, "/doa.xml?tag=1");
    assert_eq!(code, 404, "{head}");
    let peak = peak_kib(pid);
    eprintln!("HTTP fuzz: server peak memory {before} KiB before, {peak} KiB after");
    assert!(peak < 400 * 1024, "the server's peak memory reached {peak} KiB");
}

/// The methods and heads a client may send: 405 with `Allow`, HEAD without a body,
/// `HEAD /events` without a stream, bad `?tag=` answered 400 and an unknown tag 404.
#[test]
fn methods_and_queries_are_answered_by_the_book() {
    let dir = tempfile::tempdir().unwrap();
    let base = survey(dir.path(), "20");
    let s = serve(&base, &["--speed", "5"]);
    let raw = |req: &str| -> String {
        let mut c = TcpStream::connect(&s.addr).unwrap();
        c.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
        c.write_all(req.as_bytes()).unwrap();
        let mut out = Vec::new();
        let _ = c.read_to_end(&mut out);
        String::from_utf8_lossy(&out).to_string()
    };
    let r = raw("DELETE /state.json HTTP/1.1\r\n\r\n");
    assert!(r.starts_with("HTTP/1.1 405") && r.contains("\r\nAllow: GET, HEAD\r\n"), "{r}");
    let r = raw("POST /events HTTP/1.1\r\nContent-Length: 0\r\n\r\n");
    assert!(r.starts_with("HTTP/1.1 405"), "{r}");
    let r = raw("HEAD / HTTP/1.1\r\n\r\n");
    let (head, body) = r.split_once("\r\n\r\n").unwrap();
    assert!(head.starts_with("HTTP/1.1 200") && body.is_empty(), "{r}");
    let len: usize = head.lines().find_map(|l| l.strip_prefix("Content-Length: ")).unwrap().parse().unwrap();
    assert_eq!(len, get(&s.addr, "/").2.len(), "HEAD's length is GET's");
    let r = raw("HEAD /events HTTP/1.1\r\n\r\n");
    assert!(r.starts_with("HTTP/1.1 200") && r.contains("text/event-stream") && r.ends_with("\r\n\r\n"), "{r}");
    for (q, code) in [("tag=-1", 400), ("tag=abc", 400), ("tag=999", 404), ("tag=0", 200)] {
        wait_data_time(&s.addr, &base, 1.0, 300.0);
        assert_eq!(get(&s.addr, &format!("/doa.json?{q}")).0, code, "{q}");
    }
    let r = raw("GET / HTTP/2.0\r\n\r\n");
    assert!(r.starts_with("HTTP/1.1 505"), "{r}");
    // Binary junk with no end of head is answered at once, not after the 10 s deadline
    // (the read above waits a minute at most).
    let t = Instant::now();
    let mut c = TcpStream::connect(&s.addr).unwrap();
    c.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    c.write_all(b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03").unwrap();
    let mut out = Vec::new();
    let _ = c.read_to_end(&mut out);
    assert!(out.starts_with(b"HTTP/1.1 400"), "{}", String::from_utf8_lossy(&out));
    eprintln!("a TLS hello on the plain port: 400 after {:.2} s", t.elapsed().as_secs_f64());
}

/// Rows appended after a pause longer than any timeout are read; the status says how long
/// since the last row, goes stale, and its rate drops to 0 while nothing comes; a file
/// replaced by another is read from the top.
#[test]
fn following_never_gives_up_on_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let base = survey(dir.path(), "30");
    let all = std::fs::read_to_string(f(&base, "bearings.csv")).unwrap();
    let lines: Vec<&str> = all.lines().collect();
    let live = dir.path().join("live.csv");
    let half = lines.len() / 2;
    std::fs::write(&live, lines[..half].join("\n") + "\n").unwrap();
    let s = serve_with(&[
        "--bearings".into(),
        live.clone().into(),
        "--track".into(),
        f(&base, "track.csv").into(),
        "--particles".into(),
        "2000".into(),
    ]);
    let wait = |what: &str, ok: &dyn Fn(&serde_json::Value) -> bool| -> serde_json::Value {
        let t = Instant::now();
        loop {
            let st = json(&s.addr, "/state.json");
            if ok(&st["status"]) {
                return st;
            }
            assert!(t.elapsed().as_secs() < 300, "{what}: {}", st["status"]);
            std::thread::sleep(Duration::from_millis(200));
        }
    };
    let first = (half - 1) as u64;
    wait("the first half", &|st| st["rows_in"] == first);
    // Nothing new: stale, and the rate falls to 0.
    let st = wait("stale", &|st| st["stale"] == true && st["rate_hz"] == 0.0);
    assert!(st["status"]["last_row_s_ago"].as_f64().unwrap() >= 3.0, "{}", st["status"]);
    // Past the old 10 s give-up, the rest arrives, and is read.
    wait("12 s since the last row", &|st| st["last_row_s_ago"].as_f64().is_some_and(|a| a >= 12.0));
    let mut fh = std::fs::OpenOptions::new().append(true).open(&live).unwrap();
    writeln!(fh, "{}", lines[half..].join("\n")).unwrap();
    drop(fh);
    let total = (lines.len() - 1) as u64;
    let st = wait("the rest", &|st| st["rows_in"] == total);
    assert_eq!(st["status"]["stale"], false, "{}", st["status"]);
    // Replaced by a new file (a new inode): read again from the top.
    let tmp = dir.path().join("new.csv");
    std::fs::write(&tmp, lines[..100].join("\n") + "\n").unwrap();
    std::fs::rename(&tmp, &live).unwrap();
    wait("the replaced file", &|st| st["rows_in"] == total + 99);
}

/// The page at phone size (412×915) and at a laptop's (1280×800), in the browser: one
/// column on the phone with the map at least 60 % of the width, the instruction on two
/// lines at most, and no sideways scroll at either size. The page's `?measure=1` bars
/// say it in the screenshot (green over the map's share, red for a sideways scroll or a
/// long instruction). `PDDF_SCREENSHOTS=DIR` keeps the plain screenshots (docs/).
#[test]
fn the_page_fits_a_phone_and_a_laptop() {
    let Some(browser) = ["chromium", "chromium-browser"]
        .into_iter()
        .find(|b| Command::new(b).arg("--version").stdout(Stdio::null()).stderr(Stdio::null()).status().is_ok())
    else {
        assert!(std::env::var_os("PDDF_REQUIRE_BROWSER").is_none(), "NO BROWSER: chromium not found");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let base = survey(dir.path(), "60");
    let s = serve(&base, &["--speed", "2", "--name", "fox"]);
    wait_data_time(&s.addr, &base, 40.0, 300.0);
    let profile = dir.path().join("profile");
    let shoot = |w: u32, h: u32, query: &str, out: &Path| {
        let o = Command::new(browser)
            .args(["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--hide-scrollbars"])
            .arg("--virtual-time-budget=10000")
            .arg(format!("--window-size={w},{h}"))
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg(format!("--screenshot={}", out.display()))
            .arg(format!("http://{}/?updates=8{query}", s.addr))
            .output()
            .unwrap();
        assert!(out.exists(), "no screenshot: {}", String::from_utf8_lossy(&o.stderr));
        let mut reader = png::Decoder::new(std::fs::File::open(out).unwrap()).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        (info.width as usize, info.color_type.samples(), buf)
    };
    let keep = std::env::var_os("PDDF_SCREENSHOTS").map(PathBuf::from);
    for (w, h, name) in [(412u32, 915u32, "phone"), (1280, 800, "desktop")] {
        let (pw, ch, px) = shoot(w, h, "&measure=1", &dir.path().join(format!("{name}-m.png")));
        let at = |x: usize, y: usize| {
            let i = (y * pw + x) * ch;
            (px[i], px[i + 1], px[i + 2])
        };
        let green = |p: (u8, u8, u8)| p.0 < 40 && p.1 > 200 && p.2 < 40;
        let red = |p: (u8, u8, u8)| p.0 > 200 && p.1 < 40 && p.2 < 40;
        let row: Vec<(u8, u8, u8)> = (0..pw).map(|x| at(x, 5)).collect();
        assert!(!row.iter().any(|p| red(*p)), "{name}: the page scrolls sideways");
        let share = row.iter().filter(|p| green(**p)).count() as f64 / pw as f64;
        assert!(green(at(pw / 2, 17)) || green(at(5, 17)), "{name}: the instruction takes more than two lines");
        if name == "phone" {
            assert!(share >= 0.6, "phone: the map is {:.0} % of the width", 100.0 * share);
        }
        eprintln!("{name} {w}x{h}: the map {:.0} % of the width", 100.0 * share);
        if let Some(d) = &keep {
            std::fs::create_dir_all(d).unwrap();
            shoot(w, h, "", &d.join(format!("serve-{name}.png")));
        }
    }
}
