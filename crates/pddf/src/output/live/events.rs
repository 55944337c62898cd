//! What the live state is made of, as the page receives it (JSON): a bearing, a pose,
//! an estimate, a pulse, a tag, the status.

use super::now_us;
use serde::Serialize;
use std::collections::VecDeque;

/// One bearing as the page draws it.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BearingEvent {
    /// Which tag (an index into the hub's tags).
    pub tag: usize,
    /// The bearing's own time, UNIX µs.
    pub t_us: i64,
    /// When the row entered the pipeline, UNIX µs (the host's clock; for latency).
    pub recv_us: i64,
    /// Relative to the vehicle, degrees clockwise from its forward axis.
    pub rel_deg: f64,
    /// World azimuth, degrees clockwise from true north (`None` without a pose).
    pub world_deg: Option<f64>,
    pub confidence: f64,
    pub snr_db: Option<f64>,
    /// The platform at the bearing, WGS84 degrees.
    pub lat: Option<f64>,
    pub lon: Option<f64>,
}

/// The platform's latest pose.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PoseEvent {
    pub t_us: i64,
    pub lat: f64,
    pub lon: f64,
    pub heading_deg: f64,
}

/// The localizer's latest estimate.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct EstimateEvent {
    pub t_us: i64,
    pub lat: f64,
    pub lon: f64,
    pub sd_east_m: f64,
    pub sd_north_m: f64,
    pub major_m: f64,
    pub minor_m: f64,
    pub orientation_deg: f64,
}

impl BearingEvent {
    /// Bearing row `r` of tag `k`, with the platform's pose from `poses` where it has one
    /// (`world`: the row is already a world azimuth).
    pub fn of(k: usize, r: &crate::bearing::BearingRecord, poses: Option<&crate::gps::PoseTrack>, world: bool) -> Self {
        let pose = poses.and_then(|p| p.pose_at(r.timestamp_us).map(|q| (p.frame.latlon(q.east_m, q.north_m), q)));
        BearingEvent {
            tag: k,
            t_us: r.timestamp_us,
            recv_us: now_us(),
            rel_deg: r.bearing_deg,
            world_deg: match (&pose, world) {
                (_, true) => Some(r.bearing_deg),
                (Some((_, q)), false) => Some(crate::angle::wrap_360(q.heading_rad.to_degrees() + r.bearing_deg)),
                _ => None,
            },
            confidence: r.confidence,
            snr_db: r.snr_db,
            lat: pose.as_ref().map(|p| p.0.0),
            lon: pose.as_ref().map(|p| p.0.1),
        }
    }
}

impl EstimateEvent {
    /// Estimate `e` in `frame`, with its 95 % ellipse as a ring of [lon, lat].
    pub fn of(e: &crate::localize::Estimate, frame: &crate::geo::LocalFrame) -> (Self, Vec<[f64; 2]>) {
        let el = e.ellipse95();
        let (lat, lon) = frame.latlon(e.east_m, e.north_m);
        let ring = crate::output::ellipse_ring(e, &el, 72).into_iter().map(|p| lonlat(frame, p)).collect();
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
        (ev, ring)
    }
}

/// A point of `frame` (east, north m) as [lon, lat].
pub fn lonlat(frame: &crate::geo::LocalFrame, (e, n): (f64, f64)) -> [f64; 2] {
    let (lat, lon) = frame.latlon(e, n);
    [lon, lat]
}

/// Counters and descriptions for the status panel.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Status {
    pub source: String,
    pub rows_in: u64,
    /// Rows without a pose (outside the track, or in a GPS gap).
    pub rows_without_pose: u64,
    /// Rows whose time was before the last one's.
    pub rows_late: u64,
    /// Input rate over the last seconds, rows/s.
    pub rate_hz: f64,
    pub noise_model: String,
    pub clients: usize,
    /// Events not delivered to slow clients (they got a snapshot instead).
    pub events_dropped: u64,
    /// Whether the input has ended.
    pub ended: bool,
}

/// One tag: its name, frequency, and what the localizer last said of it.
#[derive(Debug, Clone, Default, Serialize)]
pub struct TagLive {
    pub name: String,
    /// Hz (0 when unknown).
    pub freq_hz: f64,
    pub estimate: Option<EstimateEvent>,
    /// The 95 % ellipse as a ring of [lon, lat].
    pub ellipse: Vec<[f64; 2]>,
    /// A thinned particle cloud, [lon, lat].
    pub cloud: Vec<[f64; 2]>,
    /// The last pulses heard (a pulsed tag), oldest first.
    pub pulses: VecDeque<PulseEvent>,
}

/// One pulse of a pulsed tag.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PulseEvent {
    pub start_us: i64,
    pub width_ms: f64,
    pub snr_db: f64,
    pub bearing_deg: f64,
    /// The tag's period so far, s.
    pub period_s: Option<f64>,
}
