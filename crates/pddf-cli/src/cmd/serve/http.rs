//! The web server of `pddf serve`: the page (inside the binary), its event stream, the
//! feeds, and map tiles from a local folder. Only these paths are served; nothing else
//! on the disk is reachable (a tile path is four numbers, checked, under `--tiles`).
//!
//! | path | what |
//! | --- | --- |
//! | `/` | the page |
//! | `/events` | server-sent events: `snapshot` (everything), then `update` every 100 ms |
//! | `/state.json` | the snapshot, once |
//! | `/doa.xml`, `/doa.json` | the KrakenSDR-compatible station feed (`output::feeds`); `?tag=K` for the K-th tag (from 0) |
//! | `/estimate.geojson` | the estimate, its 95 % ellipse and the recent rays |
//! | `/tiles/Z/X/Y.png` | a tile of `--tiles` (a folder in the XYZ layout, or an MBTiles file), where given |

use super::hub::Hub;
use super::wire::{Request, Response, send};
use pddf::output::feeds::{doa_json, doa_xml};
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The page, with its script and style inline: it needs nothing from outside.
const PAGE: &str = include_str!("page.html");

/// At most this many event streams at once (each holds a thread).
const MAX_STREAMS: usize = 64;

/// Map tiles from the disk: a folder `Z/X/Y.png` (XYZ), or an MBTiles file (SQLite, TMS
/// rows: `y` flipped).
pub enum Tiles {
    Dir(PathBuf),
    MbTiles { db: std::sync::Mutex<rusqlite::Connection>, mime: &'static str },
}

impl Tiles {
    /// Opens `--tiles PATH`: a folder, or an `.mbtiles` file (read only, its `tiles`
    /// table checked now).
    pub fn open(path: &std::path::Path) -> anyhow::Result<Tiles> {
        use anyhow::Context;
        if path.is_dir() {
            return Ok(Tiles::Dir(path.to_path_buf()));
        }
        let db = rusqlite::Connection::open_with_flags(path, rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY)
            .with_context(|| format!("--tiles {}: neither a folder nor an MBTiles file", path.display()))?;
        db.query_row("SELECT count(*) FROM tiles", [], |r| r.get::<_, i64>(0))
            .with_context(|| format!("--tiles {}: not an MBTiles file (no tiles table)", path.display()))?;
        let format: Option<String> =
            db.query_row("SELECT value FROM metadata WHERE name = 'format'", [], |r| r.get(0)).ok();
        let mime = match format.as_deref() {
            Some("jpg" | "jpeg") => "image/jpeg",
            Some("webp") => "image/webp",
            _ => "image/png",
        };
        Ok(Tiles::MbTiles { db: std::sync::Mutex::new(db), mime })
    }

    /// Tile `z/x/y` (XYZ numbering) and its type.
    fn get(&self, z: u32, x: u32, y: u32) -> Option<(Vec<u8>, &'static str)> {
        match self {
            Tiles::Dir(dir) => {
                let f = dir.join(z.to_string()).join(x.to_string()).join(format!("{y}.png"));
                std::fs::read(f).ok().map(|b| (b, "image/png"))
            }
            Tiles::MbTiles { db, mime } => {
                let tms_y = (1u64 << z).checked_sub(1 + y as u64)?;
                let db = db.lock().unwrap_or_else(|p| p.into_inner());
                db.query_row(
                    "SELECT tile_data FROM tiles WHERE zoom_level = ?1 AND tile_column = ?2 AND tile_row = ?3",
                    rusqlite::params![z, x, tms_y],
                    |r| r.get::<_, Vec<u8>>(0),
                )
                .ok()
                .map(|b| (b, *mime))
            }
        }
    }
}

/// What the server needs.
pub struct Site {
    pub hub: Arc<Hub>,
    pub tiles: Option<Tiles>,
    pub stop: Arc<AtomicBool>,
    streams: AtomicUsize,
}

impl Site {
    pub fn new(hub: Arc<Hub>, tiles: Option<Tiles>, stop: Arc<AtomicBool>) -> Arc<Site> {
        Arc::new(Site { hub, tiles, stop, streams: AtomicUsize::new(0) })
    }
}

/// Headers on everything: no caching of live data, and a policy that lets the page load
/// nothing from outside this server.
fn common(r: Response) -> Response {
    r.with("Cache-Control", "no-store").with("X-Content-Type-Options", "nosniff").with(
        "Content-Security-Policy",
        "default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' 'unsafe-inline'; img-src 'self' data:",
    )
}

/// Serves until `site.stop` is set (the wire's limits in [`super::wire`]).
pub fn serve(server: super::wire::Server, site: Arc<Site>) {
    let stop = site.stop.clone();
    server.run(stop, Arc::new(move |req| handle(req, &site)));
}

/// One request, checked by the wire: the event stream, or an answer.
fn handle(mut req: Request, site: &Site) {
    if req.path == "/events" {
        if req.head_only {
            let _ = send(&mut req.stream, &common(Response::new(200, "text/event-stream", Vec::new())), true);
            return;
        }
        if site.streams.fetch_add(1, Ordering::Relaxed) >= MAX_STREAMS {
            let _ = send(&mut req.stream, &Response::text(503, "too many streams").with("Retry-After", "5"), false);
        } else {
            stream(req.stream, site);
        }
        site.streams.fetch_sub(1, Ordering::Relaxed);
        return;
    }
    let resp = common(respond(&req, site));
    let _ = send(&mut req.stream, &resp, req.head_only);
}

/// Which tag a query names: `tag=K` (from 0), the first by default. An error answer for
/// a `K` that is not a number (400) or not a tag (404).
fn tag_of(query: &str, site: &Site) -> Result<usize, Response> {
    let Some(v) = query.split('&').find_map(|kv| kv.strip_prefix("tag=")) else { return Ok(0) };
    let k: usize = v.parse().map_err(|_| Response::text(400, "tag= takes a tag's number, from 0"))?;
    let n = site.hub.live().tags.len();
    if k >= n {
        return Err(Response::text(404, &format!("no tag {k}: this station has {n} (from 0)")));
    }
    Ok(k)
}

/// The answer to one request that is not the event stream.
fn respond(req: &Request, site: &Site) -> Response {
    let hub = &site.hub;
    let feed =
        |f: &dyn Fn(&pddf::output::feeds::StationReport) -> (String, &'static str)| match tag_of(&req.query, site) {
            Err(r) => r,
            Ok(k) => match hub.live().station_report(k) {
                Some(r) => {
                    let (body, ctype) = f(&r);
                    Response::new(200, ctype, body)
                }
                None => Response::text(503, "no bearing yet").with("Retry-After", "1"),
            },
        };
    match req.path.as_str() {
        "/" | "/index.html" => Response::new(200, "text/html; charset=utf-8", PAGE),
        "/state.json" => Response::new(200, "application/json", hub.snapshot_json()),
        "/doa.xml" => feed(&|r| (doa_xml(r), "application/xml")),
        "/doa.json" => feed(&|r| (doa_json(r).to_string(), "application/json")),
        "/plan.json" => match tag_of(&req.query, site) {
            Err(r) => r,
            Ok(k) => match hub.plan_of(k) {
                Some(p) => Response::new(200, "application/json", p.to_string()),
                None => Response::text(503, "no plan yet").with("Retry-After", "2"),
            },
        },
        "/estimate.geojson" => Response::new(200, "application/geo+json", estimate_geojson(hub).to_string()),
        u if u.starts_with("/tiles/") => tile(u, site),
        _ => Response::text(404, "not found"),
    }
}

/// A tile of `--tiles`; the path is parsed as numbers, never joined as given.
fn tile(url: &str, site: &Site) -> Response {
    let nums: Vec<u32> = url
        .trim_start_matches("/tiles/")
        .trim_end_matches(".png")
        .split('/')
        .map(|p| p.parse::<u32>())
        .collect::<Result<_, _>>()
        .unwrap_or_default();
    let found = match (&site.tiles, nums.as_slice()) {
        (Some(t), [z, x, y]) if *z <= 24 && url.ends_with(".png") => t.get(*z, *x, *y),
        _ => None,
    };
    match found {
        Some((bytes, mime)) => Response::new(200, mime, bytes),
        None => Response::text(404, "no tile"),
    }
}

/// The estimate, its ellipse and the recent rays, for QGIS.
fn estimate_geojson(hub: &Hub) -> serde_json::Value {
    use serde_json::json;
    let l = hub.live();
    let mut features = Vec::new();
    for t in &l.tags {
        let Some(e) = &t.estimate else { continue };
        features.push(json!({
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": [e.lon, e.lat]},
            "properties": {"kind": "estimate", "tag": t.name, "freq_hz": t.freq_hz, "time_us": e.t_us,
                "ellipse95_major_m": e.major_m, "ellipse95_minor_m": e.minor_m,
                "ellipse95_orientation_deg": e.orientation_deg},
        }));
        if t.ellipse.len() > 3 {
            features.push(json!({
                "type": "Feature",
                "geometry": {"type": "Polygon", "coordinates": [t.ellipse]},
                "properties": {"kind": "ellipse95", "tag": t.name},
            }));
        }
    }
    let ray_m = l.tags.iter().filter_map(|t| t.estimate.as_ref()).map(|e| 3.0 * e.major_m).fold(500.0, f64::max);
    for b in l.recent.iter().rev().filter(|b| b.confidence >= 0.5 && b.lat.is_some() && b.world_deg.is_some()).take(30)
    {
        if let (Some(lat), Some(lon), Some(w)) = (b.lat, b.lon, b.world_deg) {
            let frame = pddf::geo::LocalFrame::new(pddf::geo::LatLon { lat_deg: lat, lon_deg: lon, alt_m: 0.0 });
            let (la2, lo2) = frame.latlon(ray_m * w.to_radians().sin(), ray_m * w.to_radians().cos());
            features.push(json!({
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": [[lon, lat], [lo2, la2]]},
                "properties": {"kind": "ray", "station": l.station, "tag": l.tags.get(b.tag).map(|t| t.name.as_str()),
                    "time_us": b.t_us, "azimuth_deg": w, "confidence": b.confidence},
            }));
        }
    }
    json!({"type": "FeatureCollection", "features": features})
}

/// The event stream: headers, then every event the hub queues for this client, flushed
/// at once; a comment every 10 s keeps proxies from closing it. Ends when the client
/// goes or the server stops.
fn stream(mut w: std::net::TcpStream, site: &Site) {
    let rx = site.hub.subscribe();
    let head = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n\
                Connection: close\r\nX-Accel-Buffering: no\r\n\r\nretry: 1000\n\n";
    if w.write_all(head.as_bytes()).and_then(|_| w.flush()).is_err() {
        return;
    }
    let mut idle = std::time::Instant::now();
    while !site.stop.load(Ordering::Relaxed) {
        match rx.recv_timeout(std::time::Duration::from_millis(250)) {
            Ok(m) => {
                if w.write_all(m.as_bytes()).and_then(|_| w.flush()).is_err() {
                    return;
                }
                idle = std::time::Instant::now();
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                if idle.elapsed().as_secs() >= 10 {
                    if w.write_all(b": keep-alive\n\n").and_then(|_| w.flush()).is_err() {
                        return;
                    }
                    idle = std::time::Instant::now();
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => return,
        }
    }
}
