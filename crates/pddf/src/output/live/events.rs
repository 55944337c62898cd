//! What the live state is made of, as the page receives it (JSON): a bearing, a pose,
//! an estimate, a pulse, a tag, the status.

use super::{now_us, round7};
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
    #[serde(skip_serializing_if = "Option::is_none")]
    pub snr_db: Option<f64>,
    /// The platform at the bearing, WGS84 degrees.
    pub lat: Option<f64>,
    pub lon: Option<f64>,
}

/// The needle of a tag: what its newest bearings say, robustly (a confidence-weighted
/// circular median over [`super::NEEDLE_US`]), for the compass, `/doa.xml` and CoT.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Needle {
    /// Time of the newest bearing summarised, UNIX µs.
    pub t_us: i64,
    /// Relative to the vehicle's newest heading, degrees clockwise from its forward axis.
    pub rel_deg: f64,
    /// World azimuth, degrees clockwise from true north (`None` without a world frame).
    pub world_deg: Option<f64>,
    /// The vehicle's newest heading, degrees clockwise from true north (0 without one).
    pub heading_deg: f64,
    /// The mean confidence of the rows summarised.
    pub confidence: f64,
    /// Their median SNR in 1 kHz, dB, where they have one.
    pub snr_db: Option<f64>,
    /// How many rows it summarises.
    pub rows: usize,
    /// The newest position, WGS84 degrees.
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
    /// Where the range is not observed: the line of position that is the answer
    /// ([`crate::localize::range`]); `None` where the range is observed.
    pub line: Option<LineEvent>,
}

/// A line of position for the page: from the platform, at a bearing, the stretch the
/// 95 % ellipse spans, and the leg that would fix the range.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct LineEvent {
    /// Degrees clockwise from true north.
    pub bearing_deg: f64,
    /// The stretch, m from the platform.
    pub range_min_m: f64,
    pub range_max_m: f64,
    /// The platform, and the stretch's ends, [lon, lat].
    pub from: [f64; 2],
    pub near: [f64; 2],
    pub far: [f64; 2],
    /// The fixing leg's length, m, and its two headings square to the line, degrees.
    pub leg_m: f64,
    pub leg_headings_deg: [f64; 2],
}

impl LineEvent {
    /// `l` in `frame`; `None` where its range is observed (or its stretch has no end).
    pub fn of(l: &crate::localize::range::LineOfPosition, frame: &crate::geo::LocalFrame) -> Option<LineEvent> {
        let (leg_m, a, b) = l.fixing_leg()?;
        if !l.range_max_m.is_finite() {
            return None;
        }
        let th = l.line_bearing_deg.to_radians();
        let at = |r: f64| lonlat(frame, (l.from_en.0 + r * th.sin(), l.from_en.1 + r * th.cos()));
        Some(LineEvent {
            bearing_deg: round2(l.line_bearing_deg),
            range_min_m: round2(l.range_min_m),
            range_max_m: round2(l.range_max_m),
            from: lonlat(frame, l.from_en),
            near: at(l.range_min_m),
            far: at(l.range_max_m),
            leg_m: round2(leg_m),
            leg_headings_deg: [round2(a), round2(b)],
        })
    }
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
            rel_deg: round2(r.bearing_deg),
            world_deg: match (&pose, world) {
                (_, true) => Some(round2(r.bearing_deg)),
                (Some((_, q)), false) => {
                    Some(round2(crate::angle::wrap_360(q.ray(r.bearing_deg.to_radians()).2.to_degrees())))
                }
                _ => None,
            },
            confidence: (r.confidence * 1e3).round() / 1e3,
            snr_db: r.snr_db.map(|v| (v * 10.0).round() / 10.0),
            lat: pose.as_ref().map(|p| round7(p.0.0)),
            lon: pose.as_ref().map(|p| round7(p.0.1)),
        }
    }
}

impl EstimateEvent {
    /// Estimate `e` in `frame`, with its 95 % ellipse as a ring of [lon, lat], and its line
    /// of position where the range is not observed.
    pub fn of(
        e: &crate::localize::Estimate,
        frame: &crate::geo::LocalFrame,
        line: Option<&crate::localize::range::LineOfPosition>,
    ) -> (Self, Vec<[f64; 2]>) {
        let el = e.ellipse95();
        let (lat, lon) = frame.latlon(e.east_m, e.north_m);
        let ring = crate::output::ellipse_ring(e, &el, 72).into_iter().map(|p| lonlat(frame, p)).collect();
        let ev = EstimateEvent {
            t_us: e.t_us,
            lat: round7(lat),
            lon: round7(lon),
            sd_east_m: round2(e.cov[0][0].max(0.0).sqrt()),
            sd_north_m: round2(e.cov[1][1].max(0.0).sqrt()),
            major_m: round2(el.major_m),
            minor_m: round2(el.minor_m),
            orientation_deg: round2(el.orientation_deg),
            line: line.and_then(|l| LineEvent::of(l, frame)),
        };
        (ev, ring)
    }
}

/// A point of `frame` (east, north m) as [lon, lat], to 7 decimals (1 cm).
pub fn lonlat(frame: &crate::geo::LocalFrame, (e, n): (f64, f64)) -> [f64; 2] {
    let (lat, lon) = frame.latlon(e, n);
    [round7(lon), round7(lat)]
}

/// `x` to 2 decimals: angles and metres on the page.
fn round2(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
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
    /// Input rate: rows that arrived over the last 5 s (the host's clock), per second; 0
    /// once they stop.
    pub rate_hz: f64,
    /// Seconds since the last row arrived (`None` before the first).
    pub last_row_s_ago: Option<f64>,
    /// No row for [`super::STALE_AFTER`] or more (or none yet): the page greys the compass.
    pub stale: bool,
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
    /// What its newest bearings say (refreshed every tick).
    pub needle: Option<Needle>,
    /// Where to go, and whether the estimate deserves it yet (refreshed every tick).
    pub guidance: Option<Guidance>,
    /// The planner's next leg (docs/reference.md, "Plan JSON"), refreshed with the
    /// estimate every few seconds; `None` before the first, or where it failed.
    pub plan: Option<serde_json::Value>,
    /// Its rows so far.
    pub rows: u64,
}

/// The instruction the page gives: the way to the estimate from the platform, and
/// whether the estimate is good enough to follow ([`Guidance::of`]).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Guidance {
    /// Whether to show "go …": the 95 % ellipse's semi-major axis is at most
    /// [`Guidance::READY_M`] or half the distance (then the way is known to within about
    /// 30°), and the range is observed. Before that the page says "not yet" (or, with a
    /// line of position, where the tag is on it and which leg would fix the range).
    pub ready: bool,
    /// Distance to the estimate, m.
    pub distance_m: f64,
    /// Its azimuth, degrees clockwise from true north.
    pub toward_deg: f64,
    /// The same from the platform's heading, degrees clockwise.
    pub from_bow_deg: f64,
    /// The 95 % ellipse's semi-major axis, m.
    pub major_m: f64,
}

impl Guidance {
    /// A semi-major axis this small (m) is always good enough to go by.
    pub const READY_M: f64 = 20.0;

    /// The way from `pose` to estimate `e`.
    pub fn of(e: &EstimateEvent, pose: &PoseEvent) -> Guidance {
        let k = std::f64::consts::PI / 180.0;
        let (dn, de) =
            ((e.lat - pose.lat) * k * 6_371_008.8, (e.lon - pose.lon) * k * 6_371_008.8 * (pose.lat * k).cos());
        let d = de.hypot(dn);
        let az = crate::angle::wrap_360(de.atan2(dn).to_degrees());
        let r2 = |x: f64| (x * 10.0).round() / 10.0;
        Guidance {
            ready: e.line.is_none() && e.major_m.is_finite() && (e.major_m <= Self::READY_M || e.major_m <= 0.5 * d),
            distance_m: r2(d),
            toward_deg: r2(az),
            from_bow_deg: r2(crate::angle::wrap_360(az - pose.heading_deg)),
            major_m: e.major_m,
        }
    }
}

impl TagLive {
    /// The tag without its shapes (what every update carries).
    pub fn light_json(&self) -> serde_json::Value {
        serde_json::json!({"name": self.name, "freq_hz": self.freq_hz, "estimate": self.estimate,
            "needle": self.needle, "guidance": self.guidance, "rows": self.rows})
    }

    /// Its shapes: ellipse, cloud, pulses, the planned leg (sent when they change, at
    /// most once a second).
    pub fn shapes_json(&self) -> serde_json::Value {
        serde_json::json!({"ellipse": self.ellipse, "cloud": self.cloud, "pulses": self.pulses, "plan": self.plan})
    }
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
