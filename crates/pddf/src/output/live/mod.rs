//! The live state a field station's page and feeds are drawn from (`pddf serve`), and
//! the clients it is pushed to.
//!
//! The pipeline only records into the [`Hub`] (one short lock per row: a push onto a
//! bounded ring). A broadcaster thread wakes every [`TICK`], turns what came in since the
//! last tick into one server-sent event (bearings thinned to at most [`MAX_PER_TICK`], the
//! latest estimate and cloud, the status) and offers it to every client's bounded queue.
//! A client whose queue is full (slow, or stalled) loses that event, counted, and is sent
//! a whole snapshot once it has room again; nothing waits for it. So the pipeline's cost
//! does not grow with the clients, and a stalled one holds up nothing.

mod events;

pub use events::*;

use super::feeds::StationReport;
use std::collections::VecDeque;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// How often the clients are sent what is new.
pub const TICK: Duration = Duration::from_millis(100);
/// At most this many bearings of each tag per tick go to the page (the most recent and
/// the most confident are kept): 60 a second, enough for the strip chart and the trail.
pub const MAX_PER_TICK: usize = 6;
/// The shapes of an estimate (its cloud, its ellipse, the pulses) go out at most this
/// often, and only when they changed: they are most of the bytes.
pub const SHAPES_EVERY: Duration = Duration::from_secs(1);
/// Particles of the cloud drawn on the page.
pub const CLOUD_POINTS: usize = 200;
/// Data time the needle and the station feeds summarise, µs: a confidence-weighted
/// circular median of this much of the newest bearings, so that a wild row cannot swing
/// them.
pub const NEEDLE_US: i64 = 1_000_000;
/// Without a new row for this long, the data are stale (the page greys the compass).
pub const STALE_AFTER: Duration = Duration::from_secs(3);
/// The window of the rows/s rate: rows that arrived in it, over its length.
const RATE_WINDOW: Duration = Duration::from_secs(5);
/// Bearings kept for a page that connects (its trail and strip chart).
const RECENT: usize = 1500;
/// Data time of the history a page gets when it connects, µs.
const HISTORY_US: i64 = 65_000_000;
/// Track points kept: past it, the spacing doubles and the whole track is thinned again.
const TRACK_MAX: usize = 4000;
/// The track's first spacing: a point at least this far (m) or this long (µs) from the last
/// kept one.
const TRACK_STEP_M: f64 = 1.0;
const TRACK_STEP_US: i64 = 5_000_000;
/// Events a client may have waiting before it loses some.
const QUEUE: usize = 64;

/// Unix time now, µs.
pub fn now_us() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_micros() as i64).unwrap_or(0)
}

/// What the hub holds.
#[derive(Debug, Default)]
pub struct Live {
    pub tags: Vec<TagLive>,
    pub station: String,
    /// Whether the server has map tiles (`--tiles`).
    pub tiles: bool,
    pub recent: VecDeque<BearingEvent>,
    /// The bearings sent to the pages (thinned), over the last [`HISTORY_US`]: what a page
    /// that connects draws its strip chart from.
    history: VecDeque<BearingEvent>,
    /// Bearings since the last tick.
    pending: Vec<BearingEvent>,
    /// The platform's path, [lon, lat], thinned by distance and time over the whole run.
    pub track: Vec<[f64; 2]>,
    /// Each track point's time, µs (for thinning).
    track_t: Vec<i64>,
    /// The track's spacing now: m, µs.
    track_step: (f64, i64),
    /// The track's last point is the newest pose, not one kept by the spacing.
    track_open: bool,
    pub pose: Option<PoseEvent>,
    pub status: Status,
    last_t_us: i64,
    /// When rows arrived (the host's clock), over the last [`RATE_WINDOW`].
    rate_window: VecDeque<Instant>,
    /// When the first and the last row arrived.
    first_row_at: Option<Instant>,
    last_row_at: Option<Instant>,
    changed: bool,
    /// The shapes changed since they last went out.
    shapes_changed: bool,
    /// When the last update went out (one goes at least every second: the status moves).
    last_sent: Option<Instant>,
    /// When the shapes last went out.
    shapes_sent: Option<Instant>,
}

impl Live {
    /// Tag `k`'s needle: the robust summary of its newest bearings ([`needle`]).
    pub fn needle(&self, k: usize) -> Option<Needle> {
        needle(&self.recent, k, NEEDLE_US)
    }

    /// Tag `k`'s bearing now as a KrakenSDR station report: the needle's (a robust summary
    /// of the last second, not one raw row), from the newest pose (`None` before a
    /// bearing with a pose).
    pub fn station_report(&self, k: usize) -> Option<StationReport> {
        let n = self.needle(k)?;
        let (lat, lon, heading) = (n.lat?, n.lon?, n.heading_deg);
        Some(StationReport {
            station: self.station.clone(),
            t_us: n.t_us,
            freq_hz: self.tags.get(k).map_or(0.0, |t| t.freq_hz),
            lat_deg: lat,
            lon_deg: lon,
            heading_deg: crate::angle::wrap_360(heading),
            bearing_deg: n.rel_deg,
            confidence: n.confidence,
            snr_db: n.snr_db.unwrap_or(f64::NAN),
        })
    }
}

/// Tag `k`'s needle from `recent` (time order): over the newest `span_us` of its
/// bearings that have a pose, the confidence-weighted circular median of the world
/// azimuths (of the relative bearings where there is no world frame), the relative
/// bearing that median makes from the newest heading, the mean confidence, the median SNR
/// and the newest position. `None` before a bearing of `k` with a pose.
pub fn needle(recent: &VecDeque<BearingEvent>, k: usize, span_us: i64) -> Option<Needle> {
    let newest = recent.iter().rev().find(|b| b.tag == k && b.lat.is_some())?;
    let from = newest.t_us - span_us;
    let rows: Vec<&BearingEvent> = recent
        .iter()
        .rev()
        .take_while(|b| b.t_us >= from || b.tag != k)
        .filter(|b| b.tag == k && b.lat.is_some())
        .collect();
    let weight = |b: &BearingEvent| b.confidence.clamp(0.0, 1.0).max(1e-3);
    let heading = newest.world_deg.map(|w| w - newest.rel_deg);
    let (rel_deg, world_deg) = match heading {
        Some(h) => {
            let pairs: Vec<(f64, f64)> = rows.iter().filter_map(|b| Some((b.world_deg?, weight(b)))).collect();
            let w = crate::angle::weighted_circular_median_deg(&pairs).unwrap_or(newest.world_deg.unwrap_or(0.0));
            (crate::angle::wrap_360(w - h), Some(w))
        }
        None => {
            let pairs: Vec<(f64, f64)> = rows.iter().map(|b| (b.rel_deg, weight(b))).collect();
            (crate::angle::weighted_circular_median_deg(&pairs).unwrap_or(newest.rel_deg), None)
        }
    };
    let n = rows.len();
    let mut snr: Vec<f64> = rows.iter().filter_map(|b| b.snr_db).filter(|v| v.is_finite()).collect();
    snr.sort_by(f64::total_cmp);
    Some(Needle {
        t_us: newest.t_us,
        rel_deg,
        world_deg,
        heading_deg: heading.unwrap_or(0.0),
        confidence: rows.iter().map(|b| b.confidence).sum::<f64>() / n as f64,
        snr_db: snr.get(snr.len() / 2).copied(),
        rows: n,
        lat: newest.lat,
        lon: newest.lon,
    })
}

/// One client's queue.
struct Client {
    tx: SyncSender<Arc<String>>,
    /// It lost an event: send it a whole snapshot next.
    stale: bool,
}

/// The live state and its clients.
pub struct Hub {
    live: Mutex<Live>,
    clients: Mutex<Vec<Client>>,
}

impl Hub {
    /// A hub for `tags` (name, frequency in Hz or 0) heard by `station`; more tags may
    /// be added as they are heard.
    pub fn new(tags: &[(String, f64)], station: &str, source: &str) -> Arc<Hub> {
        let live = Live {
            tags: tags.iter().map(|(n, f)| TagLive { name: n.clone(), freq_hz: *f, ..Default::default() }).collect(),
            station: station.into(),
            status: Status { source: source.into(), ..Default::default() },
            ..Default::default()
        };
        Arc::new(Hub { live: Mutex::new(live), clients: Mutex::new(Vec::new()) })
    }

    /// The state, locked (a poisoned lock is taken as it is: the state is plain data).
    pub fn live(&self) -> MutexGuard<'_, Live> {
        self.live.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Records one bearing (the pipeline's per-row cost: this lock and a ring push).
    pub fn bearing(&self, b: BearingEvent) {
        let mut l = self.live();
        l.status.rows_in += 1;
        if let Some(t) = l.tags.get_mut(b.tag) {
            t.rows += 1;
        }
        if b.lat.is_none() {
            l.status.rows_without_pose += 1;
        }
        if b.t_us < l.last_t_us {
            l.status.rows_late += 1;
        }
        l.last_t_us = l.last_t_us.max(b.t_us);
        let now = Instant::now();
        l.rate_window.push_back(now);
        prune_rate(&mut l.rate_window, now);
        l.first_row_at.get_or_insert(now);
        l.last_row_at = Some(now);
        if l.recent.len() == RECENT {
            l.recent.pop_front();
        }
        l.recent.push_back(b);
        if l.pending.len() < 4 * RECENT {
            l.pending.push(b);
        }
        l.changed = true;
    }

    /// Records the platform's pose; its path keeps a point every [`TRACK_STEP_M`] or
    /// [`TRACK_STEP_US`] at first, and when [`TRACK_MAX`] are kept, twice the spacing,
    /// over the whole run again (so a page that connects late sees the whole path, its
    /// detail even along it).
    pub fn pose(&self, p: PoseEvent) {
        let mut l = self.live();
        if l.track_step.0 == 0.0 {
            l.track_step = (TRACK_STEP_M, TRACK_STEP_US);
        }
        let point = [round7(p.lon), round7(p.lat)];
        // The last point is the newest pose, kept or not: drop it if it was not.
        if l.track_open {
            l.track.pop();
            l.track_t.pop();
        }
        let keep = match (l.track.last(), l.track_t.last()) {
            (Some(q), Some(&t)) => far_enough(*q, t, point, p.t_us, l.track_step),
            _ => true,
        };
        l.track.push(point);
        l.track_t.push(p.t_us);
        l.track_open = !keep;
        if keep {
            while l.track.len() > TRACK_MAX {
                l.track_step = (2.0 * l.track_step.0, 2 * l.track_step.1);
                let (track, track_t) = thin_track(&l.track, &l.track_t, l.track_step);
                (l.track, l.track_t) = (track, track_t);
            }
        }
        l.pose = Some(PoseEvent { lat: round7(p.lat), lon: round7(p.lon), ..p });
        l.changed = true;
    }

    /// Records a pulse of tag `k` (the last 60 are kept).
    pub fn pulse(&self, k: usize, p: PulseEvent) {
        let mut l = self.live();
        if let Some(t) = l.tags.get_mut(k) {
            if t.pulses.len() == 60 {
                t.pulses.pop_front();
            }
            t.pulses.push_back(p);
        }
        l.changed = true;
        l.shapes_changed = true;
    }

    /// Adds a tag heard for the first time; returns its index.
    pub fn add_tag(&self, name: String, freq_hz: f64) -> usize {
        let mut l = self.live();
        l.tags.push(TagLive { name, freq_hz, ..Default::default() });
        l.changed = true;
        l.tags.len() - 1
    }

    /// Sets tag `k`'s frequency (first heard), and its name where given.
    pub fn set_freq(&self, k: usize, freq_hz: f64, name: Option<String>) {
        let mut l = self.live();
        if let Some(t) = l.tags.get_mut(k) {
            t.freq_hz = freq_hz;
            if let Some(n) = name {
                t.name = n;
            }
        }
        l.changed = true;
    }

    /// Records tag `k`'s estimate, its ellipse ring and a thinned cloud (all [lon, lat]).
    pub fn estimate(&self, k: usize, e: EstimateEvent, ellipse: Vec<[f64; 2]>, cloud: Vec<[f64; 2]>, noise: String) {
        let mut l = self.live();
        if let Some(t) = l.tags.get_mut(k) {
            t.estimate = Some(e);
            t.ellipse = ellipse;
            t.cloud = cloud;
        }
        l.status.noise_model = noise;
        l.changed = true;
        l.shapes_changed = true;
    }

    /// Tag `k`'s planned next leg (`None`: none any more).
    pub fn plan(&self, k: usize, plan: Option<serde_json::Value>) {
        let mut l = self.live();
        if let Some(t) = l.tags.get_mut(k) {
            t.plan = plan;
        }
        l.changed = true;
        l.shapes_changed = true;
    }

    /// Tag `k`'s planned leg, as `/plan.json` serves it.
    pub fn plan_of(&self, k: usize) -> Option<serde_json::Value> {
        self.live().tags.get(k).and_then(|t| t.plan.clone())
    }

    /// The input has ended.
    pub fn ended(&self) {
        let mut l = self.live();
        l.status.ended = true;
        l.changed = true;
    }

    /// A new client: its queue, first a whole snapshot.
    pub fn subscribe(&self) -> Receiver<Arc<String>> {
        let (tx, rx) = sync_channel(QUEUE);
        let snap = Arc::new(sse("snapshot", &self.snapshot_json()));
        let _ = tx.try_send(snap);
        let mut c = self.clients.lock().unwrap_or_else(|p| p.into_inner());
        c.push(Client { tx, stale: false });
        rx
    }

    /// Clients connected.
    pub fn clients(&self) -> usize {
        self.clients.lock().unwrap_or_else(|p| p.into_inner()).len()
    }

    /// Everything a page needs to draw from scratch, as JSON.
    pub fn snapshot_json(&self) -> String {
        // (Called with the clients' lock held, by the tick: the count is the last tick's.)
        let mut l = self.live();
        let clients = l.status.clients;
        l.refresh_status(Instant::now(), clients);
        l.refresh_tags();
        let recent: Vec<&BearingEvent> = l.history.iter().collect();
        serde_json::json!({
            "tags": l.tags,
            "station": l.station,
            "tiles": l.tiles,
            "bearings": recent,
            "track": l.track,
            "pose": l.pose,
            "status": l.status,
        })
        .to_string()
    }

    /// One tick: what is new since the last, to every client (a snapshot to those that
    /// lost an event), or the status alone after a second without news. The update
    /// carries the thinned bearings, the pose, the status and each tag's estimate and
    /// needle; the shapes (cloud, ellipse, pulses) only when they changed, at most every
    /// [`SHAPES_EVERY`]. Returns whether anything was sent.
    pub fn tick(&self) -> bool {
        let update = {
            let mut l = self.live();
            let now = Instant::now();
            let quiet = l.last_sent.is_some_and(|t| t.elapsed() < Duration::from_secs(1));
            if !l.changed && quiet {
                return false;
            }
            l.changed = false;
            l.last_sent = Some(now);
            l.refresh_status(now, self.clients());
            l.refresh_tags();
            // Thinned tag by tag: each keeps its newest and its most confident.
            let all = std::mem::take(&mut l.pending);
            let mut pending: Vec<BearingEvent> = Vec::new();
            for k in 0..l.tags.len().max(1) {
                pending.extend(thin(all.iter().filter(|b| b.tag == k).copied().collect(), MAX_PER_TICK));
            }
            pending.sort_by_key(|b| b.t_us);
            l.history.extend(pending.iter().copied());
            let newest = l.history.back().map_or(0, |b| b.t_us);
            while l.history.front().is_some_and(|b| b.t_us < newest - HISTORY_US) || l.history.len() > 40_000 {
                l.history.pop_front();
            }
            let shapes_due = l.shapes_changed && l.shapes_sent.is_none_or(|t| t.elapsed() >= SHAPES_EVERY);
            let tags: Vec<serde_json::Value> = l.tags.iter().map(TagLive::light_json).collect();
            let mut msg = serde_json::json!({
                "bearings": pending,
                "pose": l.pose,
                "tags": tags,
                "status": l.status,
            });
            if shapes_due {
                l.shapes_changed = false;
                l.shapes_sent = Some(now);
                msg["shapes"] = l.tags.iter().map(TagLive::shapes_json).collect();
            }
            msg.to_string()
        };
        let msg = Arc::new(sse("update", &update));
        let mut snapshot: Option<Arc<String>> = None;
        let mut dropped = 0u64;
        {
            let mut clients = self.clients.lock().unwrap_or_else(|p| p.into_inner());
            clients.retain_mut(|c| {
                let m = if c.stale {
                    snapshot.get_or_insert_with(|| Arc::new(sse("snapshot", &self.snapshot_json()))).clone()
                } else {
                    msg.clone()
                };
                match c.tx.try_send(m) {
                    Ok(()) => {
                        c.stale = false;
                        true
                    }
                    Err(TrySendError::Full(_)) => {
                        c.stale = true;
                        dropped += 1;
                        true
                    }
                    Err(TrySendError::Disconnected(_)) => false,
                }
            });
        }
        if dropped > 0 {
            self.live().status.events_dropped += dropped;
        }
        true
    }
}

/// At most `max` of `v`: every bearing when few, else the most confident, in time order.
fn thin(mut v: Vec<BearingEvent>, max: usize) -> Vec<BearingEvent> {
    if v.len() <= max {
        return v;
    }
    // Keep the newest always (the compass shows it), and the most confident of the rest.
    let newest = v.pop();
    v.sort_by(|a, b| b.confidence.total_cmp(&a.confidence));
    v.truncate(max - 1);
    v.sort_by_key(|b| b.t_us);
    v.extend(newest);
    v
}

impl Live {
    /// Each tag's needle and guidance now.
    fn refresh_tags(&mut self) {
        for k in 0..self.tags.len() {
            let n = self.needle(k);
            let pose = self.pose;
            let t = &mut self.tags[k];
            t.needle = n;
            t.guidance = t.estimate.as_ref().zip(pose.as_ref()).map(|(e, p)| Guidance::of(e, p));
        }
    }

    /// The status's clocks now: the rows/s over the last [`RATE_WINDOW`] (0 once rows stop
    /// coming, right for bursts too), how long since the last row, whether that is stale.
    fn refresh_status(&mut self, now: Instant, clients: usize) {
        prune_rate(&mut self.rate_window, now);
        let span =
            self.first_row_at.map_or(0.0, |t| now.duration_since(t).as_secs_f64()).min(RATE_WINDOW.as_secs_f64());
        self.status.rate_hz = if span > 0.0 { self.rate_window.len() as f64 / span.max(1.0) } else { 0.0 };
        let ago = self.last_row_at.map(|t| now.duration_since(t));
        self.status.last_row_s_ago = ago.map(|d| (d.as_secs_f64() * 10.0).round() / 10.0);
        self.status.stale = ago.is_none_or(|d| d >= STALE_AFTER);
        self.status.clients = clients;
    }
}

/// Forgets arrival times older than [`RATE_WINDOW`].
fn prune_rate(w: &mut VecDeque<Instant>, now: Instant) {
    while w.front().is_some_and(|t| now.duration_since(*t) > RATE_WINDOW) {
        w.pop_front();
    }
}

/// `x` rounded to 7 decimals (1 cm in latitude): what a page needs of a coordinate.
pub fn round7(x: f64) -> f64 {
    (x * 1e7).round() / 1e7
}

/// Distance in metres between two [lon, lat] points (flat earth: the track's steps are
/// short).
fn track_gap_m(a: [f64; 2], b: [f64; 2]) -> f64 {
    let k = std::f64::consts::PI / 180.0;
    let (dn, de) = ((b[1] - a[1]) * k * 6_371_008.8, (b[0] - a[0]) * k * 6_371_008.8 * (a[1] * k).cos());
    de.hypot(dn)
}

/// Whether point `p` at `t` is far enough (in metres or µs, `step`) from the last kept `q`
/// at `tq` to be kept.
fn far_enough(q: [f64; 2], tq: i64, p: [f64; 2], t: i64, step: (f64, i64)) -> bool {
    track_gap_m(q, p) >= step.0 || (t - tq).abs() >= step.1
}

/// The track thinned to `step`, from its first point, its last always kept.
fn thin_track(track: &[[f64; 2]], times: &[i64], step: (f64, i64)) -> (Vec<[f64; 2]>, Vec<i64>) {
    let (mut out, mut out_t) = (Vec::with_capacity(track.len() / 2 + 2), Vec::with_capacity(track.len() / 2 + 2));
    for (i, (&p, &t)) in track.iter().zip(times).enumerate() {
        let last = i + 1 == track.len();
        let keep = match (out.last(), out_t.last()) {
            (Some(&q), Some(&tq)) => last || far_enough(q, tq, p, t, step),
            _ => true,
        };
        if keep {
            out.push(p);
            out_t.push(t);
        }
    }
    (out, out_t)
}

/// One server-sent event.
fn sse(event: &str, data: &str) -> String {
    format!("event: {event}\ndata: {data}\n\n")
}

/// Runs [`Hub::tick`] every [`TICK`] until `stop` says so.
pub fn broadcast(hub: Arc<Hub>, stop: Arc<std::sync::atomic::AtomicBool>) {
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        std::thread::sleep(TICK);
        hub.tick();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(t: i64, c: f64) -> BearingEvent {
        BearingEvent {
            tag: 0,
            t_us: t,
            recv_us: t,
            rel_deg: 10.0,
            world_deg: Some(40.0),
            confidence: c,
            snr_db: None,
            lat: Some(52.0),
            lon: Some(5.0),
        }
    }

    #[test]
    fn thinning_keeps_the_newest_and_the_most_confident_in_order() {
        let v: Vec<BearingEvent> = (0..100).map(|i| b(i, (i % 10) as f64 / 10.0)).collect();
        let t = thin(v, 10);
        assert_eq!(t.len(), 10);
        assert_eq!(t.last().unwrap().t_us, 99);
        assert!(t.windows(2).all(|w| w[0].t_us < w[1].t_us));
        assert!(t[..9].iter().all(|x| x.confidence >= 0.9 - 1e-12));
    }

    /// A client that never reads loses events but never blocks the hub; one that reads
    /// gets every tick. (A blocked hub would never finish the loop: it runs on a thread
    /// of its own, and a minute without its end is a hang, whatever the machine's load.)
    #[test]
    fn a_stalled_client_holds_up_nothing() {
        let hub = std::sync::Arc::new(Hub::new(&[("fox".into(), 150e6)], "cart", "test"));
        let stalled = hub.subscribe();
        let live = hub.subscribe();
        let (done, finished) = std::sync::mpsc::channel();
        let h = hub.clone();
        std::thread::spawn(move || {
            let mut got = 0;
            for i in 0..(QUEUE as i64 * 3) {
                h.bearing(b(i, 0.9));
                assert!(h.tick());
                while live.try_recv().is_ok() {
                    got += 1;
                }
            }
            let _ = done.send((got, live));
        });
        let (got, _live) = finished.recv_timeout(Duration::from_secs(60)).expect("the hub blocked on a stalled client");
        // The reader had the snapshot and every update.
        assert_eq!(got, 1 + QUEUE * 3);
        assert!(hub.live().status.events_dropped > 0);
        drop(stalled);
        hub.bearing(b(1000, 0.9));
        hub.tick();
        assert_eq!(hub.clients(), 1, "the closed client is let go");
    }

    /// A long run's path keeps its whole shape in bounded memory: the start, the end and
    /// points all along it, evenly, however many poses came (not fix 0 and the last
    /// minutes, as halving did).
    #[test]
    fn the_track_is_thinned_over_the_whole_run() {
        let hub = Hub::new(&[("fox".into(), 150e6)], "cart", "test");
        // Two hours at 10 Hz along a 200 m circle at 2 m/s.
        let n = 72_000;
        for i in 0..n {
            let a = i as f64 * 0.1 * 2.0 / 200.0;
            let (e, nn) = (200.0 * a.sin(), 200.0 * a.cos());
            hub.pose(PoseEvent {
                t_us: i * 100_000,
                lat: 52.0 + nn / 111_320.0,
                lon: 5.0 + e / (111_320.0 * 52f64.to_radians().cos()),
                heading_deg: 0.0,
            });
        }
        let l = hub.live();
        assert!(l.track.len() <= TRACK_MAX && l.track.len() > TRACK_MAX / 4, "{}", l.track.len());
        assert_eq!(l.track_t[0], 0);
        assert_eq!(*l.track_t.last().unwrap(), (n - 1) * 100_000);
        // Even along the run: no gap in time far above the mean spacing.
        let gaps: Vec<i64> = l.track_t.windows(2).map(|w| w[1] - w[0]).collect();
        let mean = gaps.iter().sum::<i64>() as f64 / gaps.len() as f64;
        assert!(
            gaps.iter().all(|&g| (g as f64) < 2.5 * mean),
            "max gap {} µs, mean {mean:.0}",
            gaps.iter().max().unwrap()
        );
    }

    /// With 5 % wild rows, the needle and the station feed stay on the tag's bearing
    /// (the raw newest row would not).
    #[test]
    fn the_needle_ignores_wild_rows() {
        let hub = Hub::new(&[("fox".into(), 150e6)], "cart", "test");
        for i in 0..340 {
            let wild = i % 20 == 19;
            let rel = if wild { 224.0 + (i % 7) as f64 * 20.0 } else { 70.0 + 0.5 * ((i % 5) as f64 - 2.0) };
            let mut e = b(i * 3000, if wild { 0.9 } else { 0.8 });
            e.rel_deg = rel;
            e.world_deg = Some(crate::angle::wrap_360(40.0 + rel));
            hub.bearing(e);
        }
        let l = hub.live();
        assert_eq!(l.recent.back().unwrap().rel_deg, 224.0 + (339 % 7) as f64 * 20.0, "the newest row is wild");
        let n = l.needle(0).unwrap();
        assert!((n.rel_deg - 70.0).abs() <= 1.0, "{n:?}");
        assert!((n.world_deg.unwrap() - 110.0).abs() <= 1.0, "{n:?}");
        let r = l.station_report(0).unwrap();
        assert!((r.world_deg() - 110.0).abs() <= 1.0 && (r.heading_deg - 40.0).abs() < 1e-9, "{r:?}");
        assert!(r.snr_db.is_nan(), "no SNR in the rows: the feed's PWR is the neutral one");
    }

    /// "go …" only once the ellipse is small beside the distance, or small outright.
    #[test]
    fn guidance_waits_for_a_meaningful_ellipse() {
        let pose = PoseEvent { t_us: 0, lat: 52.0, lon: 5.0, heading_deg: 90.0 };
        let at = |north_m: f64, major_m: f64| EstimateEvent {
            t_us: 0,
            lat: 52.0 + north_m / 111_195.0,
            lon: 5.0,
            sd_east_m: 1.0,
            sd_north_m: 1.0,
            major_m,
            minor_m: 1.0,
            orientation_deg: 0.0,
            line: None,
        };
        let g = Guidance::of(&at(100.0, 30.0), &pose);
        assert!(g.ready && (g.distance_m - 100.0).abs() < 0.5 && g.toward_deg.abs() < 0.1, "{g:?}");
        assert!((g.from_bow_deg - 270.0).abs() < 0.1, "{g:?}");
        assert!(!Guidance::of(&at(100.0, 60.0), &pose).ready);
        assert!(!Guidance::of(&at(935.0, 757.0), &pose).ready, "the issue's 935 m with a ±757 m ellipse");
        assert!(Guidance::of(&at(10.0, 15.0), &pose).ready, "within 20 m is always good enough");
        assert!(!Guidance::of(&at(10.0, f64::NAN), &pose).ready);
    }
}
