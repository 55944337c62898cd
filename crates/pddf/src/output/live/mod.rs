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
/// the most confident are kept).
pub const MAX_PER_TICK: usize = 40;
/// Bearings kept for a page that connects (its trail and strip chart).
const RECENT: usize = 1500;
/// Data time of the history a page gets when it connects, µs.
const HISTORY_US: i64 = 65_000_000;
/// Track points kept (thinned by two when full).
const TRACK_MAX: usize = 4000;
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
    pub track: Vec<[f64; 2]>,
    pub pose: Option<PoseEvent>,
    pub status: Status,
    last_t_us: i64,
    rate_window: VecDeque<Instant>,
    changed: bool,
    /// When the last update went out (one goes at least every second: the status moves).
    last_sent: Option<Instant>,
}

impl Live {
    /// Tag `k`'s latest bearing as a KrakenSDR station report (`None` before one with a
    /// pose).
    pub fn station_report(&self, k: usize) -> Option<StationReport> {
        let b = self.recent.iter().rev().find(|b| b.lat.is_some() && b.tag == k)?;
        let heading = match b.world_deg {
            Some(w) => w - b.rel_deg,
            None => 0.0,
        };
        Some(StationReport {
            station: self.station.clone(),
            t_us: b.t_us,
            freq_hz: self.tags.get(k).map_or(0.0, |t| t.freq_hz),
            lat_deg: b.lat.unwrap_or(0.0),
            lon_deg: b.lon.unwrap_or(0.0),
            heading_deg: crate::angle::wrap_360(heading),
            bearing_deg: b.rel_deg,
            confidence: b.confidence,
            snr_db: b.snr_db.unwrap_or(0.0),
        })
    }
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
        if b.lat.is_none() {
            l.status.rows_without_pose += 1;
        }
        if b.t_us < l.last_t_us {
            l.status.rows_late += 1;
        }
        l.last_t_us = l.last_t_us.max(b.t_us);
        let now = Instant::now();
        l.rate_window.push_back(now);
        while l.rate_window.front().is_some_and(|t| now.duration_since(*t) > Duration::from_secs(2)) {
            l.rate_window.pop_front();
        }
        if l.recent.len() == RECENT {
            l.recent.pop_front();
        }
        l.recent.push_back(b);
        if l.pending.len() < 4 * RECENT {
            l.pending.push(b);
        }
        l.changed = true;
    }

    /// Records the platform's pose.
    pub fn pose(&self, p: PoseEvent) {
        let mut l = self.live();
        let moved = l.track.last().is_none_or(|q| (q[0] - p.lon).abs() + (q[1] - p.lat).abs() > 1e-7);
        if moved {
            if l.track.len() >= TRACK_MAX {
                l.track = l.track.iter().step_by(2).copied().collect();
            }
            l.track.push([p.lon, p.lat]);
        }
        l.pose = Some(p);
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
        let l = self.live();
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
    /// lost an event), or the status alone after a second without news. Returns whether
    /// anything was sent.
    pub fn tick(&self) -> bool {
        let update = {
            let mut l = self.live();
            let quiet = l.last_sent.is_some_and(|t| t.elapsed() < Duration::from_secs(1));
            if !l.changed && quiet {
                return false;
            }
            l.changed = false;
            l.last_sent = Some(Instant::now());
            let n = l.rate_window.len();
            let span = match (l.rate_window.front(), l.rate_window.back()) {
                (Some(a), Some(b)) if n > 1 => b.duration_since(*a).as_secs_f64(),
                _ => 0.0,
            };
            l.status.rate_hz = if span > 0.0 { (n - 1) as f64 / span } else { 0.0 };
            l.status.clients = self.clients();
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
            serde_json::json!({
                "bearings": pending,
                "pose": l.pose,
                "tags": l.tags,
                "status": l.status,
            })
            .to_string()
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
}
