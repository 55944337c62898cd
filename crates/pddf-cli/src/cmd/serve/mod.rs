//! `pddf serve`: the live field station in a browser. The same process reads the
//! bearings (a recorded run replayed at its own pace, or a file another pddf appends to),
//! fuses them with the track in the online localizer, and serves a page that shows the
//! compass, the strip chart and the map, with feeds for other tools (`http`): KrakenSDR's
//! `/doa.xml`, GeoJSON for QGIS, and Cursor-on-Target over UDP where asked.
//!
//! Data flow: source rows → [`hub::Hub`] (each row recorded; thinned for the browser
//! every 100 ms by the broadcaster) and → the online localizer → estimates and the cloud
//! into the hub. The server binds to 127.0.0.1 unless `--listen` says otherwise.

mod http;
mod hub;

use crate::cmd::locate::FrameArg;
use anyhow::{Context, Result, bail};
use clap::Args;
use hub::{BearingEvent, EstimateEvent, Hub, PoseEvent, now_us};
use pddf::bearing::BearingRecord;
use pddf::gps::pose::HeadingMode;
use pddf::gps::{PoseTrack, TrackOptions, load_track};
use pddf::localize::Estimate;
use pddf::localize::job::Search;
use pddf::localize::locate::LocateConfig;
use pddf::localize::online::Online;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Options of `pddf serve`.
#[derive(Args, Debug)]
pub struct ServeArgs {
    /// A recorded bearings CSV, replayed at its own pace (times --speed).
    #[arg(long, conflicts_with = "bearings", required_unless_present = "bearings")]
    pub replay: Option<PathBuf>,
    /// A bearings CSV another program appends to (`pddf live -o FILE`, `pddf bearings -
    /// -o FILE`), followed as it grows.
    #[arg(long)]
    pub bearings: Option<PathBuf>,
    /// The track: CSV, GPX or NMEA, or with --bearings a live NMEA source tcp://HOST:PORT.
    #[arg(long)]
    pub track: PathBuf,
    /// Replay speed: 10 plays ten seconds of the run each second; 0 as fast as it goes.
    #[arg(long, default_value_t = 1.0, value_parser = super::finite_in(0.0, 1e6))]
    pub speed: f64,
    /// Address to serve on (loopback unless told otherwise; port 0 picks a free one).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub listen: String,
    /// Map tiles from the disk, no network: a folder in the XYZ layout (DIR/Z/X/Y.png) or
    /// an MBTiles file.
    #[arg(long)]
    pub tiles: Option<PathBuf>,
    /// Send Cursor-on-Target events (bearing lines, the estimate) over UDP to HOST:PORT.
    #[arg(long)]
    pub cot: Option<String>,
    /// The tags' names on the page and in the feeds, in the order of --tag-freq (repeat
    /// it: --name fox --name badger).
    #[arg(long)]
    pub name: Vec<String>,
    /// This station's name (the feeds' STATION_ID, the rays' label).
    #[arg(long, default_value = "pddf")]
    pub station: String,
    /// The tags to show, in a bearings file of several (a `tag_hz` column): their
    /// frequencies, e.g. 150.1M,150.2M. Without it, every tag the file holds (up to
    /// eight), each with a localizer of its own.
    #[arg(long, value_parser = crate::cmd::radio_freq, value_delimiter = ',')]
    pub tag_freq: Vec<f64>,
    /// What the bearings are measured from.
    #[arg(long, value_enum, default_value_t = FrameArg::Relative)]
    pub bearing_frame: FrameArg,
    /// Particles of the online localizer.
    #[arg(long, default_value_t = 20_000, value_parser = clap::builder::TypedValueParser::map(clap::value_parser!(u64).range(100..=2_000_000), |v| v as usize))]
    pub particles: usize,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Seconds to go on serving once the input has ended (default: until Ctrl-C).
    #[arg(long, value_parser = super::finite_in(0.0, 1e7))]
    pub linger: Option<f64>,
}

/// Runs `pddf serve`.
pub fn run(a: ServeArgs) -> Result<()> {
    let server = tiny_http::Server::http(&a.listen).map_err(|e| anyhow::anyhow!("--listen {}: {e}", a.listen))?;
    let addr = server.server_addr().to_ip().context("--listen: not an IP address")?;
    let source = match (&a.replay, &a.bearings) {
        (Some(p), _) => format!("replay of {} at {}×", p.display(), a.speed),
        (_, Some(p)) => format!("following {}", p.display()),
        _ => unreachable!("clap requires one"),
    };
    let tags: Vec<(String, f64)> = if a.tag_freq.is_empty() {
        vec![(a.name.first().cloned().unwrap_or_else(|| "tag".into()), 0.0)]
    } else {
        a.tag_freq.iter().enumerate().map(|(i, &f)| (tag_name(&a.name, i, f), f)).collect()
    };
    let hub = Hub::new(&tags, &a.station, &source);
    hub.live().tiles = a.tiles.is_some();
    let stop = Arc::new(AtomicBool::new(false));
    let tiles = a.tiles.as_deref().map(http::Tiles::open).transpose()?;
    let site = http::Site::new(hub.clone(), tiles, stop.clone());
    let web = std::thread::spawn(move || http::serve(server, site));
    let (h2, s2) = (hub.clone(), stop.clone());
    let ticker = std::thread::spawn(move || hub::broadcast(h2, s2));
    eprintln!("pddf serve: http://{addr}/ ({source}; Ctrl-C ends)");
    let cot = a.cot.as_deref().map(Cot::new).transpose()?;
    let mut p = Pipeline {
        a: &a,
        hub: hub.clone(),
        cot,
        tags: Vec::new(),
        pulses: Vec::new(),
        last_cot: 0,
        last_cot_bearing: 0,
    };
    let result = match &a.replay {
        Some(path) => p.replay(path),
        None => p.follow(a.bearings.as_deref().unwrap_or(std::path::Path::new("-"))),
    };
    hub.ended();
    if result.is_ok() {
        eprintln!("pddf serve: the input has ended; still serving");
        let t = Instant::now();
        while !crate::interrupted() && a.linger.is_none_or(|l| t.elapsed().as_secs_f64() < l) {
            std::thread::sleep(Duration::from_millis(100));
        }
    }
    stop.store(true, Ordering::Relaxed);
    let _ = ticker.join();
    let _ = web.join();
    result
}

/// The `i`-th tag's name: the `i`-th --name, else its frequency.
fn tag_name(names: &[String], i: usize, freq_hz: f64) -> String {
    names.get(i).cloned().unwrap_or_else(|| format!("{:.3} MHz", freq_hz / 1e6))
}

/// At most this many tags are followed at once.
const MAX_TAGS: usize = 8;

/// Cursor-on-Target over UDP.
struct Cot {
    sock: std::net::UdpSocket,
    to: String,
}

impl Cot {
    fn new(to: &str) -> Result<Cot> {
        use std::net::ToSocketAddrs;
        to.to_socket_addrs().with_context(|| format!("--cot {to}: not HOST:PORT"))?;
        let sock = std::net::UdpSocket::bind("0.0.0.0:0").context("--cot: a UDP socket")?;
        Ok(Cot { sock, to: to.into() })
    }

    /// Sends one event; a failed send is not worth stopping for (UDP, best effort).
    fn send(&self, xml: &str) {
        let _ = self.sock.send_to(xml.as_bytes(), &self.to);
    }
}

/// The source → hub → localizer loop.
struct Pipeline<'a> {
    a: &'a ServeArgs,
    hub: Arc<Hub>,
    cot: Option<Cot>,
    /// Each tag's localizer (built once the track is known) and its rows not yet fused.
    tags: Vec<(Option<Online>, Vec<BearingRecord>)>,
    /// Each tag's pulse detector (a pulsed tag's pulses, from its rows).
    pulses: Vec<pddf::bearing::PulseDetector>,
    /// Times of the last CoT estimate and bearing sent (at most one of each a second).
    last_cot: i64,
    last_cot_bearing: i64,
}

impl Pipeline<'_> {
    fn track_options(&self) -> TrackOptions {
        let heading = if self.a.bearing_frame == FrameArg::World { HeadingMode::North } else { HeadingMode::Auto };
        TrackOptions { heading, ..Default::default() }
    }

    /// Tag `k`'s localizer, built once the track is known (its search square from the
    /// track).
    fn online(&mut self, k: usize, poses: &PoseTrack) -> Result<&mut Online> {
        while self.tags.len() <= k {
            self.tags.push((None, Vec::new()));
        }
        if self.tags[k].0.is_none() {
            let cfg = LocateConfig { particles: self.a.particles, seed: self.a.seed, ..Default::default() };
            let cfg = Search::default().apply(&cfg, poses)?;
            self.tags[k].0 = Some(Online::new(&cfg));
        }
        Ok(self.tags[k].0.as_mut().expect("just built"))
    }

    /// Which tag a row is of: by its `tag_hz` (within 1 kHz), a new one when the file
    /// holds a tag not yet seen and none were named (up to [`MAX_TAGS`]); `None` for a
    /// tag not asked for.
    fn tag_of(&self, hz: Option<f64>) -> Option<usize> {
        let Some(f) = hz else { return Some(0) };
        let known: Vec<f64> = self.hub.live().tags.iter().map(|t| t.freq_hz).collect();
        if let Some(k) = known.iter().position(|t| (t - f).abs() < 1e3) {
            return Some(k);
        }
        if !self.a.tag_freq.is_empty() {
            return None;
        }
        if known == [0.0] {
            self.hub.set_freq(0, f, self.a.name.is_empty().then(|| tag_name(&[], 0, f)));
            return Some(0);
        }
        (known.len() < MAX_TAGS).then(|| self.hub.add_tag(tag_name(&self.a.name, known.len(), f), f))
    }

    /// Feeds a row to tag `k`'s pulse detector; a pulse that ends goes to the hub.
    fn detect_pulses(&mut self, k: usize, r: &BearingRecord) {
        while self.pulses.len() <= k {
            self.pulses.push(pddf::bearing::PulseDetector::new(pddf::bearing::PulseOptions::default()));
        }
        let row = pddf::doa::BearingEstimate {
            timestamp_us: r.timestamp_us,
            center_sample: 0.0,
            bearing_deg: r.bearing_deg,
            confidence: r.confidence,
            sigma_deg: r.sigma_deg.unwrap_or_else(|| pddf::doa::confidence::sigma_from_confidence(r.confidence)),
            snr_db_1khz: r.snr_db.unwrap_or(f64::NAN),
        };
        let mut out = Vec::new();
        self.pulses[k].process(&row, &mut out);
        for p in out {
            self.hub.pulse(
                k,
                hub::PulseEvent {
                    start_us: p.start_us,
                    width_ms: p.width_s() * 1e3,
                    snr_db: p.snr_db_1khz,
                    bearing_deg: p.bearing_deg,
                    period_s: p.period_s,
                },
            );
        }
    }

    /// Takes rows: each recorded for the page, and queued for its tag's localizer, which
    /// runs on a quarter second (of the run's time) of rows at a time, or on all queued
    /// when `flush`.
    fn take(
        &mut self,
        rows: impl IntoIterator<Item = BearingRecord>,
        poses: Option<&PoseTrack>,
        flush: bool,
    ) -> Result<()> {
        for r in rows {
            let Some(k) = self.tag_of(r.tag_hz) else { continue };
            self.record(k, std::slice::from_ref(&r), poses);
            self.detect_pulses(k, &r);
            while self.tags.len() <= k {
                self.tags.push((None, Vec::new()));
            }
            self.tags[k].1.push(r);
        }
        let Some(p) = poses else { return Ok(()) };
        for k in 0..self.tags.len() {
            let q = &self.tags[k].1;
            let due = q.last().zip(q.first()).is_some_and(|(l, f)| l.timestamp_us - f.timestamp_us >= 250_000);
            if (flush || due) && !q.is_empty() {
                let batch = std::mem::take(&mut self.tags[k].1);
                let made = self.online(k, p)?.push(&batch, p);
                self.publish(k, &made, p);
            }
        }
        Ok(())
    }

    /// Records rows into the hub (with the pose at each, where the track has one).
    fn record(&mut self, k: usize, rows: &[BearingRecord], poses: Option<&PoseTrack>) {
        let world = self.a.bearing_frame == FrameArg::World;
        for r in rows {
            let pose = poses.and_then(|p| p.pose_at(r.timestamp_us).map(|q| (p.frame.latlon(q.east_m, q.north_m), q)));
            let ev = BearingEvent {
                tag: k,
                t_us: r.timestamp_us,
                recv_us: now_us(),
                rel_deg: r.bearing_deg,
                world_deg: match (&pose, world) {
                    (_, true) => Some(r.bearing_deg),
                    (Some((_, q)), false) => Some(pddf::angle::wrap_360(q.heading_rad.to_degrees() + r.bearing_deg)),
                    _ => None,
                },
                confidence: r.confidence,
                snr_db: r.snr_db,
                lat: pose.as_ref().map(|p| p.0.0),
                lon: pose.as_ref().map(|p| p.0.1),
            };
            self.hub.bearing(ev);
            if self.cot.is_some() && r.confidence >= 0.5 && r.timestamp_us - self.last_cot_bearing >= 1_000_000 {
                // One lock, released before sending (the hub's lock is not re-entrant).
                let (rep, name) = {
                    let l = self.hub.live();
                    (l.station_report(k), l.tags.get(k).map(|t| t.name.clone()).unwrap_or_default())
                };
                let (Some(cot), Some(rep)) = (&self.cot, rep) else { continue };
                cot.send(&pddf::output::feeds::cot_bearing(&rep, &name, 2000.0));
                self.last_cot_bearing = r.timestamp_us;
            }
        }
        if let (Some(p), Some(last)) = (poses, rows.last())
            && let Some(q) = p.pose_at(last.timestamp_us)
        {
            let (lat, lon) = p.frame.latlon(q.east_m, q.north_m);
            self.hub.pose(PoseEvent { t_us: last.timestamp_us, lat, lon, heading_deg: q.heading_rad.to_degrees() });
        }
    }

    /// Publishes the newest of tag `k`'s `made` (estimates in time order) with its cloud.
    fn publish(&mut self, k: usize, made: &[Estimate], poses: &PoseTrack) {
        let Some(e) = made.iter().rev().find(|e| pddf::output::is_finite_estimate(e)) else { return };
        let el = e.ellipse95();
        let (lat, lon) = poses.frame.latlon(e.east_m, e.north_m);
        let ll = |(x, y): (f64, f64)| {
            let (la, lo) = poses.frame.latlon(x, y);
            [lo, la]
        };
        let ring = pddf::output::ellipse_ring(e, &el, 72).into_iter().map(ll).collect();
        let cloud = self.tags.get(k).and_then(|t| t.0.as_ref()).map(|o| o.cloud(800)).unwrap_or_default();
        let cloud = cloud.into_iter().map(ll).collect();
        let n = Online::NOISE;
        let noise = format!(
            "floor {:.1}°, λ {:.2}, outliers {:.0} % (fixed while live)",
            n.floor_rad.to_degrees(),
            n.temper,
            100.0 * n.outlier
        );
        let ev = EstimateEvent {
            t_us: e.t_us,
            lat,
            lon,
            sd_east_m: e.cov[0][0].max(0.0).sqrt(),
            sd_north_m: e.cov[1][1].max(0.0).sqrt(),
            major_m: el.major_m,
            minor_m: el.minor_m,
            orientation_deg: el.orientation_deg,
        };
        self.hub.estimate(k, ev, ring, cloud, noise);
        if let Some(cot) = &self.cot
            && e.t_us - self.last_cot >= 1_000_000
        {
            let name = self.hub.live().tags.get(k).map(|t| t.name.clone()).unwrap_or_default();
            cot.send(&pddf::output::feeds::cot_estimate(
                &name,
                e.t_us,
                lat,
                lon,
                el.major_m,
                el.minor_m,
                el.orientation_deg,
            ));
            self.last_cot = e.t_us;
        }
    }

    /// A recorded run, at its own pace times `--speed`.
    fn replay(&mut self, path: &std::path::Path) -> Result<()> {
        let name = self.a.track.display().to_string();
        if name.starts_with("tcp://") {
            bail!("--replay takes a track file, not a live source ({name})");
        }
        let track = load_track(&self.a.track)?;
        for w in track.warnings.lines() {
            eprintln!("pddf: warning: {w}");
        }
        let poses = PoseTrack::new(&track, &self.track_options(), &name)?;
        // Read a megabyte at a time: a recording of days replays in bounded memory.
        let mut tail = pddf::bearing::tail::BearingsTail::new(path).with_max_bytes(1 << 20);
        let (mut t0, start) = (None, Instant::now());
        loop {
            let (rows, warns) = tail.poll(&mut |m| eprintln!("pddf: {m}"))?;
            for w in warns.lines() {
                eprintln!("pddf: warning: {w}");
            }
            if rows.is_empty() && warns.lines().is_empty() {
                break;
            }
            for r in rows {
                if crate::interrupted() {
                    return Ok(());
                }
                let t = r.timestamp_us;
                let first = *t0.get_or_insert(t);
                if self.a.speed > 0.0 {
                    let due = Duration::from_secs_f64(((t - first) as f64 * 1e-6 / self.a.speed).max(0.0));
                    if let Some(wait) = due.checked_sub(start.elapsed()) {
                        std::thread::sleep(wait);
                    }
                }
                self.take(std::iter::once(r), Some(&poses), false)?;
            }
        }
        if t0.is_none() {
            bail!("{}: no bearings to replay", path.display());
        }
        self.take(std::iter::empty(), Some(&poses), true)?;
        for k in 0..self.tags.len() {
            let made = self.online(k, &poses)?.finish(&poses);
            self.publish(k, &made, &poses);
        }
        Ok(())
    }

    /// A bearings file that grows, with a track file or a live NMEA source; ends at
    /// Ctrl-C, or after 10 s of nothing new once the input has started.
    fn follow(&mut self, path: &std::path::Path) -> Result<()> {
        let name = self.a.track.display().to_string();
        let feed = name.strip_prefix("tcp://").map(pddf::gps::live::NmeaFeed::connect).transpose()?;
        let mut tail = pddf::bearing::tail::BearingsTail::new(path);
        let mut idle = 0.0;
        let poll = 0.1;
        while !crate::interrupted() {
            let track = match &feed {
                Some(f) => f.track(&self.a.track).ok(),
                None => load_track(&self.a.track).ok(),
            };
            let poses = track.and_then(|t| PoseTrack::new(&t, &self.track_options(), &name).ok());
            let (rows, warns) = tail.poll(&mut |m| eprintln!("pddf: {m}"))?;
            for w in warns.lines() {
                eprintln!("pddf: warning: {w}");
            }
            idle = if rows.is_empty() { idle + poll } else { 0.0 };
            self.take(rows, poses.as_ref(), true)?;
            if tail.started() && idle >= 10.0 {
                break;
            }
            std::thread::sleep(Duration::from_secs_f64(poll));
        }
        Ok(())
    }
}
