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
mod pipeline;
mod wire;

use crate::cmd::locate::FrameArg;
use anyhow::{Context, Result};
use clap::Args;
use pddf::output::live::{self as hub, Hub};
use pipeline::Pipeline;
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
    #[command(flatten)]
    pub attitude: crate::cmd::AttitudeArgs,
    /// Particles of the online localizer.
    #[arg(long, default_value_t = 20_000, value_parser = clap::builder::TypedValueParser::map(clap::value_parser!(u64).range(100..=2_000_000), |v| v as usize))]
    pub particles: usize,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// With --bearings: end after this many seconds without a new row (default: follow
    /// until Ctrl-C, through any pause, and from the top when the file is replaced).
    #[arg(long, value_parser = super::duration_in(0.0, 1e7))]
    pub follow_timeout: Option<f64>,
    /// Seconds to go on serving once the input has ended (default: until Ctrl-C).
    #[arg(long, value_parser = super::finite_in(0.0, 1e7))]
    pub linger: Option<f64>,
    #[command(flatten)]
    pub plan: PlanOptions,
}

/// The planner on a station (`serve` and `live`): the next leg for each tag, on the page
/// and at `/plan.json`.
#[derive(clap::Args, Debug, Clone)]
pub struct PlanOptions {
    /// Plan no next leg.
    #[arg(long)]
    pub no_plan: bool,
    /// Send each plan's leg end to the autopilot as a guided target
    /// (`SET_POSITION_TARGET_GLOBAL_INT`, at its altitude above home), over the
    /// `--track mavlink:ADDRESS` link; needs --geofence, and nothing outside it is ever
    /// sent. Never by default. The autopilot follows it in its guided (offboard) mode only.
    #[arg(long)]
    pub guide: bool,
    /// The vehicle's speed for the plan, m/s (default: its speed over the track's last 10 s).
    #[arg(long, value_parser = super::finite_in(0.1, 200.0))]
    pub vehicle_speed: Option<f64>,
    #[command(flatten)]
    pub planner: super::plan::PlannerArgs,
}

/// Where the station's rows come from.
pub enum Source {
    /// A recorded bearings CSV, replayed at its own pace (`--replay`).
    Replay(PathBuf),
    /// A bearings CSV another program appends to, followed (`--bearings`; `-` for
    /// standard input).
    Follow(PathBuf),
    /// Rows made in this process (`pddf live --serve`), until the sender is dropped;
    /// `label` says what makes them; `failed`, set by their maker when it failed, ends
    /// the station then instead of serving on.
    Fed { rx: std::sync::mpsc::Receiver<pddf::bearing::BearingRecord>, label: String, failed: Arc<AtomicBool> },
}

/// Runs `pddf serve`.
pub fn run(a: ServeArgs) -> Result<()> {
    let source = match (&a.replay, &a.bearings) {
        (Some(p), _) => Source::Replay(p.clone()),
        (_, Some(p)) => Source::Follow(p.clone()),
        _ => unreachable!("clap requires one"),
    };
    run_from(&a, source)
}

/// The field station on `source`: the page and its feeds served while the rows are fused,
/// then served on (`--linger`, or until Ctrl-C) once they end.
pub fn run_from(a: &ServeArgs, source: Source) -> Result<()> {
    if a.plan.guide {
        if a.plan.no_plan {
            anyhow::bail!("--guide follows the plan: it cannot go with --no-plan");
        }
        if a.plan.planner.geofence.is_none() {
            anyhow::bail!("--guide needs --geofence: a guided target is only ever sent inside one");
        }
        if !a.track.to_str().is_some_and(|t| t.starts_with("mavlink:")) {
            anyhow::bail!(
                "--guide needs the track from the autopilot's link (--track mavlink:ADDRESS), to send the target on"
            );
        }
    }
    let server = wire::Server::bind(&a.listen).map_err(|e| anyhow::anyhow!("--listen {}: {e}", a.listen))?;
    let addr = server.local_addr().context("--listen: not an IP address")?;
    let label = match &source {
        Source::Replay(p) => format!("replay of {} at {}×", p.display(), a.speed),
        Source::Follow(p) => format!("following {}", p.display()),
        Source::Fed { label, .. } => label.clone(),
    };
    let tags: Vec<(String, f64)> = if a.tag_freq.is_empty() {
        vec![(a.name.first().cloned().unwrap_or_else(|| "tag".into()), 0.0)]
    } else {
        a.tag_freq.iter().enumerate().map(|(i, &f)| (tag_name(&a.name, i, f), f)).collect()
    };
    let hub = Hub::new(&tags, &a.station, &label);
    hub.live().tiles = a.tiles.is_some();
    let stop = Arc::new(AtomicBool::new(false));
    let tiles = a.tiles.as_deref().map(http::Tiles::open).transpose()?;
    let site = http::Site::new(hub.clone(), tiles, stop.clone());
    let web = std::thread::spawn(move || http::serve(server, site));
    let (h2, s2) = (hub.clone(), stop.clone());
    let ticker = std::thread::spawn(move || hub::broadcast(h2, s2));
    eprintln!("pddf serve: http://{addr}/ ({label}; Ctrl-C ends)");
    let cot = a.cot.as_deref().map(Cot::new).transpose()?;
    let fence = a.plan.planner.fence()?;
    let mut p = Pipeline::new(a, hub.clone(), cot, fence);
    let (result, failed) = match source {
        Source::Replay(path) => (p.replay(&path), Arc::new(AtomicBool::new(false))),
        Source::Follow(path) => (p.follow(&path), Arc::new(AtomicBool::new(false))),
        Source::Fed { rx, failed, .. } => (p.fed(rx), failed),
    };
    hub.ended();
    if result.is_ok() && !crate::interrupted() && !failed.load(Ordering::Relaxed) {
        eprintln!("pddf serve: the input has ended; still serving");
        let t = Instant::now();
        while !crate::interrupted()
            && !failed.load(Ordering::Relaxed)
            && a.linger.is_none_or(|l| t.elapsed().as_secs_f64() < l)
        {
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
