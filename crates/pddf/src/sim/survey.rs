//! Survey simulator: a platform moving along a path, a tag, and bearings with the errors
//! the field has — for testing the localizer against truth.
//!
//! The platform follows a closed or back-and-forth polyline at constant speed (line,
//! circle, figure-8, a UAS lawnmower over a square, or waypoints), heading along its
//! motion. Bearings at `bearing_rate_hz` are the true relative bearing plus: white error
//! (`white_deg`), a slow AR(1) error of 1-σ `corr_deg` and time constant `corr_time_s`
//! (vibration, array flex), a mounting bias (`bias_deg`: the array's forward axis is
//! `heading + bias`), wild bearings at `outlier_rate`, multipath episodes (an offset of
//! `multipath_deg` for `multipath_s` seconds, starting at `multipath_rate_hz`), signal-off
//! intervals and a pulsed tag (between pulses the bearings are noise with confidence
//! near 0). GPS fixes at `gps_rate_hz` carry white position noise `gps_noise_m`; the
//! track's heading column carries `heading_noise_deg` (or is left empty, so the course
//! over ground stands in). Seeded and reproducible.

use crate::angle::wrap_360;
use crate::bearing::BearingRecord;
use crate::doa::confidence::confidence_from_sigma;
use crate::geo::{LatLon, LocalFrame};
use crate::gps::{Fix, HeadingSample, Track};
use crate::sim::{BearingSchedule, Pulse, RecordingScenario};
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

pub use super::path::path_polyline;
use super::path::{along, on_timed_path};

/// The platform's path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PathKind {
    /// Back and forth along a line `path_size_m` long, west to east, centred on the origin.
    Line,
    /// A circle of radius `path_size_m` around the origin, clockwise.
    #[default]
    Circle,
    /// A figure-8 (lemniscate of Gerono) `2·path_size_m` wide.
    Figure8,
    /// A lawnmower over a square `path_size_m` on a side, lanes `path_size_m/8` apart.
    Lawnmower,
    /// Through `waypoints` (east, north in metres), back to the first.
    Waypoints,
}

/// A survey scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SurveyScenario {
    /// Seed.
    pub seed: u64,
    /// Origin of the local frame.
    pub origin_lat_deg: f64,
    /// Origin of the local frame.
    pub origin_lon_deg: f64,
    /// Start time, UNIX µs.
    pub start_us: i64,
    /// Duration, s.
    pub duration_s: f64,
    /// Path shape.
    pub path: PathKind,
    /// Size of the path, m (see [`PathKind`]).
    pub path_size_m: f64,
    /// Path centre (east, north), m.
    pub path_center_en: (f64, f64),
    /// Waypoints (east, north), m, for [`PathKind::Waypoints`].
    pub waypoints: Vec<(f64, f64)>,
    /// Platform speed, m/s.
    pub speed_mps: f64,
    /// Tag east, m.
    pub tag_east_m: f64,
    /// Tag north, m.
    pub tag_north_m: f64,
    /// Tag random-walk speed scale, m/√s (0: stationary).
    pub tag_speed_mps: f64,
    /// Bearings per second.
    pub bearing_rate_hz: f64,
    /// White bearing error, degrees.
    pub white_deg: f64,
    /// Slow correlated error, degrees (1-σ).
    pub corr_deg: f64,
    /// Its time constant, s.
    pub corr_time_s: f64,
    /// Vibration ripple amplitude, degrees (a sinusoid: wheels over a rough path).
    pub ripple_deg: f64,
    /// Its frequency, Hz.
    pub ripple_hz: f64,
    /// Mounting bias, degrees.
    pub bias_deg: f64,
    /// Share of wild bearings.
    pub outlier_rate: f64,
    /// Multipath episodes per second.
    pub multipath_rate_hz: f64,
    /// Length of an episode, s.
    pub multipath_s: f64,
    /// Offset during an episode, degrees.
    pub multipath_deg: f64,
    /// Signal-off intervals `[start, end)`, s from the start.
    pub off_intervals_s: Vec<(f64, f64)>,
    /// Pulsed tag: (period, width) in seconds.
    pub pulse: Option<(f64, f64)>,
    /// GPS fixes per second.
    pub gps_rate_hz: f64,
    /// GPS white position noise per axis, m.
    pub gps_noise_m: f64,
    /// Write the heading column (else left empty: course over ground).
    pub write_heading: bool,
    /// Heading noise, degrees.
    pub heading_noise_deg: f64,
    /// A real track to follow instead of `path`: `[t_s, east_m, north_m, heading_rad]`
    /// from the start, in time order (a GPX, NMEA or track CSV file in the local frame).
    /// The platform is where the track puts it at each instant, facing `heading_rad` (NaN:
    /// its direction of travel); GPS fixes are written at the track's own times. Empty:
    /// use `path`.
    pub timed_path: Vec<[f64; 4]>,
    /// The heading along `timed_path` where the track gives it more often than at its
    /// fixes: `[t_s, heading_rad]` from the start, in time order, interpolated the short
    /// way round, as `pddf locate` reads the same file (the heading sentences at their own
    /// times; a course over ground kept along a long leg). Empty: `timed_path`'s column.
    pub timed_headings: Vec<[f64; 2]>,
    /// A flying platform, its array tilting with it (`None`: a level array on the ground).
    pub flight: Option<Flight>,
}

/// An aircraft carrying the array: its height over the tag, its bank in turns, its pitch.
/// The array is fixed to the body (no mount rotation); the bearings are what a tilted
/// array measures (the direction to the tag projected on its plane,
/// [`crate::gps::attitude::Tilt::bearing_of`]), and the track holds the attitude at
/// `attitude_rate_hz`, the fixes' altitude, and a home position at the tag's altitude.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Flight {
    /// Height above the tag, m (the tag is at altitude 0).
    pub altitude_m: f64,
    /// The steepest bank, degrees: in a turn at rate ω and speed v the aircraft rolls by
    /// `atan(v·ω/g)` (a coordinated turn), up to this. 0: no bank.
    pub max_bank_deg: f64,
    /// Pitch along the path, degrees (negative: nose down, as a multirotor flies forward).
    pub pitch_deg: f64,
    /// Attitude samples per second in the track.
    pub attitude_rate_hz: f64,
}

impl Default for Flight {
    fn default() -> Self {
        Flight { altitude_m: 60.0, max_bank_deg: 30.0, pitch_deg: 0.0, attitude_rate_hz: 50.0 }
    }
}

impl Flight {
    /// The attitude (body to NED) at heading `yaw` (radians) turning at `rate` (rad/s)
    /// at `speed_mps`.
    pub fn attitude(&self, yaw: f64, rate: f64, speed_mps: f64) -> crate::gps::attitude::Quat {
        let lim = self.max_bank_deg.to_radians();
        let roll = (speed_mps * rate / 9.80665).atan().clamp(-lim, lim);
        crate::gps::attitude::Quat::from_euler(roll, self.pitch_deg.to_radians(), yaw)
    }
}

impl SurveyScenario {
    /// Places the tag at `lat_deg, lon_deg` (WGS84), in the scenario's local frame.
    pub fn place_tag_at(&mut self, lat_deg: f64, lon_deg: f64) -> crate::Result<()> {
        if !(lat_deg.abs() <= 90.0 && lon_deg.abs() <= 180.0) {
            return Err(crate::Error::config(format!(
                "tag at {lat_deg},{lon_deg}: latitude must be within ±90° and longitude within ±180°"
            )));
        }
        let frame = LocalFrame::new(LatLon { lat_deg: self.origin_lat_deg, lon_deg: self.origin_lon_deg, alt_m: 0.0 });
        (self.tag_east_m, self.tag_north_m) = frame.en(lat_deg, lon_deg);
        Ok(())
    }

    /// Checks every number: finite and in its physical range, and a survey that fits in
    /// memory (at most 5·10⁷ bearings). An error names the field, the value and the range.
    pub fn validate(&self) -> crate::Result<()> {
        let check = |what: &str, v: f64, lo: f64, hi: f64| -> crate::Result<()> {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(crate::Error::config(format!(
                    "survey: {what} must be within {lo}–{hi}, got {}",
                    crate::error::show(v)
                )))
            }
        };
        check("the origin's latitude", self.origin_lat_deg, -89.0, 89.0)?;
        check("the origin's longitude", self.origin_lon_deg, -180.0, 180.0)?;
        check("the duration (s)", self.duration_s, 1e-3, 1e6)?;
        check("the bearing rate (per s)", self.bearing_rate_hz, 1e-3, 1e5)?;
        check("the number of bearings", self.duration_s * self.bearing_rate_hz, 1.0, 5e7)?;
        check("the GPS rate (per s)", self.gps_rate_hz, 1e-3, 100.0)?;
        check("the speed (m/s)", self.speed_mps, 0.0, 1000.0)?;
        check("the path size (m)", self.path_size_m, 1e-3, 1e6)?;
        check("the path centre's east (m)", self.path_center_en.0, -1e7, 1e7)?;
        check("the path centre's north (m)", self.path_center_en.1, -1e7, 1e7)?;
        check("the tag's east (m)", self.tag_east_m, -1e7, 1e7)?;
        check("the tag's north (m)", self.tag_north_m, -1e7, 1e7)?;
        check("the tag's walk (m/√s)", self.tag_speed_mps, 0.0, 100.0)?;
        check("the white error (°)", self.white_deg, 0.0, 180.0)?;
        check("the correlated error (°)", self.corr_deg, 0.0, 180.0)?;
        check("its time constant (s)", self.corr_time_s, 1e-6, 1e6)?;
        check("the ripple (°)", self.ripple_deg, 0.0, 180.0)?;
        check("the ripple's frequency (Hz)", self.ripple_hz, 0.0, 1e3)?;
        check("the mounting bias (°)", self.bias_deg, -360.0, 360.0)?;
        check("the share of wild bearings", self.outlier_rate, 0.0, 1.0)?;
        check("the multipath rate (per s)", self.multipath_rate_hz, 0.0, 100.0)?;
        check("a multipath episode (s)", self.multipath_s, 0.0, 1e4)?;
        check("the multipath offset (°)", self.multipath_deg, -360.0, 360.0)?;
        check("the GPS noise (m)", self.gps_noise_m, 0.0, 1e4)?;
        check("the heading noise (°)", self.heading_noise_deg, 0.0, 180.0)?;
        if !(crate::iq::TIME_RANGE_US.0..=crate::iq::TIME_RANGE_US.1).contains(&self.start_us) {
            return Err(crate::Error::config("survey: the start time must lie between 1970 and 2200"));
        }
        for &(a, b) in &self.off_intervals_s {
            if !(a.is_finite() && b.is_finite() && a < b) {
                return Err(crate::Error::config(format!(
                    "survey: an off interval must be START,END with START < END, got {a},{b}"
                )));
            }
        }
        if let Some((period, width)) = self.pulse
            && !(width > 0.0 && period > width && period.is_finite())
        {
            return Err(crate::Error::config("survey: a pulse must be shorter than its period, both positive"));
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite() && x.abs() < 1e7);
        if !self.waypoints.iter().all(|w| finite(&[w.0, w.1]))
            || !self.timed_path.iter().all(|p| finite(&p[..3]))
            || !self.timed_headings.iter().all(|h| finite(h))
        {
            return Err(crate::Error::config("survey: waypoints and track points must be finite metres"));
        }
        Ok(())
    }
}

impl Default for SurveyScenario {
    fn default() -> Self {
        SurveyScenario {
            seed: 1,
            origin_lat_deg: 52.0,
            origin_lon_deg: 5.0,
            start_us: 1_765_000_000_000_000,
            duration_s: 300.0,
            path: PathKind::Circle,
            path_size_m: 60.0,
            path_center_en: (0.0, 0.0),
            waypoints: Vec::new(),
            speed_mps: 1.4,
            tag_east_m: 10.0,
            tag_north_m: 20.0,
            tag_speed_mps: 0.0,
            bearing_rate_hz: 330.0,
            white_deg: 5.0,
            corr_deg: 1.5,
            corr_time_s: 3.0,
            ripple_deg: 0.0,
            ripple_hz: 0.7,
            bias_deg: 0.0,
            outlier_rate: 0.01,
            multipath_rate_hz: 0.0,
            multipath_s: 3.0,
            multipath_deg: 15.0,
            off_intervals_s: Vec::new(),
            pulse: None,
            gps_rate_hz: 1.0,
            gps_noise_m: 1.0,
            write_heading: true,
            heading_noise_deg: 1.0,
            timed_path: Vec::new(),
            timed_headings: Vec::new(),
            flight: None,
        }
    }
}

/// One truth row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyTruth {
    /// UNIX µs.
    pub timestamp_us: i64,
    /// Tag east, m.
    pub tag_east_m: f64,
    /// Tag north, m.
    pub tag_north_m: f64,
    /// Platform east, m (true).
    pub platform_east_m: f64,
    /// Platform north, m (true).
    pub platform_north_m: f64,
    /// True bearing relative to the reported heading, degrees.
    pub bearing_deg: f64,
}

/// What a survey produced.
#[derive(Debug, Clone)]
pub struct Survey {
    /// The local frame.
    pub frame: LocalFrame,
    /// GPS track as a file would hold it.
    pub track: Track,
    /// Bearings.
    pub bearings: Vec<BearingRecord>,
    /// Truth at the GPS rate.
    pub truth: Vec<SurveyTruth>,
    /// The bearing the wave arrives from in the array frame, one per bearing time: the
    /// truth plus the physical errors (bias, correlated error, ripple, multipath offset),
    /// without the receiver's white error or outliers. An IQ simulation of the survey
    /// ([`Survey::recording_scenario`]) uses it as its bearing schedule.
    pub schedule: Vec<f64>,
    /// Start of the first pulse of a pulsed tag, s.
    pub pulse_first_s: f64,
}

impl Survey {
    /// A recording scenario of this survey at the IQ level: `template` gives the radio
    /// (sample rate, frequencies, array, SNR, impairments, seed); the bearing schedule,
    /// duration, start time, signal-off intervals and pulses come from the survey.
    pub fn recording_scenario(&self, s: &SurveyScenario, template: &RecordingScenario) -> RecordingScenario {
        RecordingScenario {
            duration_s: s.duration_s,
            start_us: s.start_us,
            bearing: BearingSchedule::Table {
                start_s: 0.0,
                step_s: 1.0 / s.bearing_rate_hz,
                deg: self.schedule.clone(),
            },
            off_intervals_s: s.off_intervals_s.iter().map(|&(a, b)| [a, b]).collect(),
            pulse: s.pulse.map(|(period_s, width_s)| Pulse { width_s, period_s, first_s: self.pulse_first_s }),
            ..template.clone()
        }
    }
}

/// Runs the scenario.
pub fn simulate_survey(s: &SurveyScenario) -> Survey {
    let frame = LocalFrame::new(LatLon { lat_deg: s.origin_lat_deg, lon_deg: s.origin_lon_deg, alt_m: 0.0 });
    let pts = path_polyline(s);
    let mut cum = vec![0.0];
    for w in pts.windows(2) {
        let l = (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1);
        cum.push(cum.last().unwrap() + l);
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(s.seed);
    let g = Normal::new(0.0, 1.0).unwrap();
    let dt = 1.0 / s.bearing_rate_hz;
    let n = (s.duration_s * s.bearing_rate_hz).round() as usize;
    let rho = (-dt / s.corr_time_s.max(1e-6)).exp();
    let mut corr = s.corr_deg * g.sample(&mut rng);
    let (mut te, mut tn) = (s.tag_east_m, s.tag_north_m);
    let mut mp_left = 0.0f64;
    let mut mp_sign = 1.0;
    let mut bearings = Vec::with_capacity(n);
    let mut truth = Vec::new();
    let mut track = Track::default();
    let gps_dt = 1.0 / s.gps_rate_hz;
    let mut next_gps = 0.0;
    let pulse_phase = rng.random::<f64>();
    // From the seed, not the stream, so that adding the ripple left every other draw alone.
    let ripple_phase = (s.seed as f64 * 0.618_033_988_749_895).fract() * TAU;
    let mut schedule = Vec::with_capacity(n);
    let timed = s.timed_path.len() >= 2;
    let mut next_fix = 0usize;
    let mut next_att = 0.0;
    for k in 0..n {
        let t = k as f64 * dt;
        let t_us = s.start_us + (t * 1e6).round() as i64;
        let (pe, pn, heading) =
            if timed { on_timed_path(&s.timed_path, &s.timed_headings, t) } else { along(&pts, &cum, s.speed_mps * t) };
        // GPS fixes: at the real track's own times, or at the GPS rate.
        let gps_due = if timed {
            let due = next_fix < s.timed_path.len() && s.timed_path[next_fix][0] <= t;
            while next_fix < s.timed_path.len() && s.timed_path[next_fix][0] <= t {
                next_fix += 1;
            }
            due
        } else {
            t >= next_gps
        };
        if s.tag_speed_mps > 0.0 {
            te += s.tag_speed_mps * dt.sqrt() * g.sample(&mut rng);
            tn += s.tag_speed_mps * dt.sqrt() * g.sample(&mut rng);
        }
        let az = (te - pe).atan2(tn - pn).to_degrees();
        let mut rel = wrap_360(az - heading.to_degrees() - s.bias_deg);
        if let Some(f) = &s.flight {
            // An aircraft's yaw turns smoothly, not segment by segment of the polyline:
            // the direction of its motion over ±0.1 s; its rate over ±0.2 s, for the bank.
            let at = |t: f64| {
                if timed {
                    on_timed_path(&s.timed_path, &s.timed_headings, t)
                } else {
                    along(&pts, &cum, s.speed_mps * t)
                }
            };
            let yaw = |t: f64| {
                let (a, b) = (at(t - 0.1), at(t + 0.1));
                (b.0 - a.0).atan2(b.1 - a.1)
            };
            let q_at =
                |t: f64| f.attitude(yaw(t), crate::angle::wrap_pi(yaw(t + 0.2) - yaw(t - 0.2)) / 0.4, s.speed_mps);
            // The attitude samples at their own rate, up to this bearing.
            while next_att <= t + 1e-9 {
                let ts = s.start_us + (next_att * 1e6).round() as i64;
                track.attitudes.push(crate::gps::attitude::AttitudeSample { timestamp_us: ts, q: q_at(next_att) });
                next_att += 1.0 / f.attitude_rate_hz.max(1e-3);
            }
            let q = q_at(t);
            let tilt = crate::gps::attitude::Tilt::new(q, crate::gps::attitude::Quat::IDENTITY, -f.altitude_m);
            if let Some(tl) = tilt {
                rel = wrap_360(tl.bearing_of(te - pe, tn - pn).to_degrees() - s.bias_deg);
            }
        }
        if gps_due {
            next_gps += gps_dt;
            let at = Truth { t_us, tag: (te, tn), platform: (pe, pn), heading, rel };
            record_fix(s, &frame, &at, &mut rng, &mut track, &mut truth);
        }
        corr = rho * corr + (1.0 - rho * rho).sqrt() * s.corr_deg * g.sample(&mut rng);
        if mp_left <= 0.0 && s.multipath_rate_hz > 0.0 && rng.random::<f64>() < s.multipath_rate_hz * dt {
            mp_left = s.multipath_s;
            mp_sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
        }
        let off = s.off_intervals_s.iter().any(|&(a, b)| t >= a && t < b)
            || s.pulse.is_some_and(|(p, w)| ((t / p + pulse_phase) % 1.0) * p >= w);
        let mp = if mp_left > 0.0 { mp_sign * s.multipath_deg } else { 0.0 };
        let ripple = s.ripple_deg * (TAU * s.ripple_hz * t + ripple_phase).sin();
        schedule.push(wrap_360(rel + corr + ripple + mp));
        let row = bearing_row(s, t_us, rel, [corr, ripple, mp], off, mp_left > 0.0, &mut rng);
        mp_left -= dt;
        bearings.push(row);
    }
    // A last fix at the last bearing, so the track spans every bearing (a receiver logs
    // until it is stopped; a survey's bearings past its last fix were otherwise dropped).
    // Drawn after everything else, so no other draw moves.
    let t_last = n.saturating_sub(1) as f64 * dt;
    let t_last_us = s.start_us + (t_last * 1e6).round() as i64;
    if !timed && n > 0 && track.fixes.last().is_some_and(|f| f.timestamp_us < t_last_us) {
        let (pe, pn, heading) = along(&pts, &cum, s.speed_mps * t_last);
        let az = (te - pe).atan2(tn - pn).to_degrees();
        let rel = wrap_360(az - heading.to_degrees() - s.bias_deg);
        let at = Truth { t_us: t_last_us, tag: (te, tn), platform: (pe, pn), heading, rel };
        record_fix(s, &frame, &at, &mut rng, &mut track, &mut truth);
    }
    if let Some(f) = &s.flight {
        for x in &mut track.fixes {
            x.alt_m = Some(f.altitude_m);
        }
        track.home_alt_m = Some(0.0);
        track.attitude_source = Some(format!("the simulated flight's attitude ({} Hz)", f.attitude_rate_hz));
    }
    if !s.write_heading {
        track.heading_source = None;
    } else {
        track.heading_source = Some("heading_deg column".into());
    }
    let pulse_first_s = s.pulse.map_or(0.0, |(p, _)| (1.0 - pulse_phase) * p % p);
    Survey { frame, track, bearings, truth, schedule, pulse_first_s }
}

/// Where everything is at one instant of a survey.
struct Truth {
    t_us: i64,
    /// The tag, east/north m.
    tag: (f64, f64),
    /// The platform, east/north m.
    platform: (f64, f64),
    /// The platform's heading, radians.
    heading: f64,
    /// The bearing in the array's frame (bias applied), degrees.
    rel: f64,
}

/// A GPS fix (and heading sample) with its noise, and the truth at it.
fn record_fix(
    s: &SurveyScenario,
    frame: &LocalFrame,
    at: &Truth,
    rng: &mut Xoshiro256PlusPlus,
    track: &mut Track,
    truth: &mut Vec<SurveyTruth>,
) {
    let g = Normal::new(0.0, 1.0).unwrap();
    let (pe, pn) = at.platform;
    let (fe, fn_) = (pe + s.gps_noise_m * g.sample(rng), pn + s.gps_noise_m * g.sample(rng));
    let (lat, lon) = frame.latlon(fe, fn_);
    track.fixes.push(Fix { timestamp_us: at.t_us, lat_deg: lat, lon_deg: lon, alt_m: Some(0.0) });
    // The simulated receiver states its error, as one writing GST would: white, no slow part.
    track.fix_sd_m.push((at.t_us, s.gps_noise_m));
    if s.write_heading {
        let h = wrap_360(at.heading.to_degrees() + s.heading_noise_deg * g.sample(rng));
        track.headings.push(HeadingSample { timestamp_us: at.t_us, heading_deg: h });
    }
    truth.push(SurveyTruth {
        timestamp_us: at.t_us,
        tag_east_m: at.tag.0,
        tag_north_m: at.tag.1,
        platform_east_m: pe,
        platform_north_m: pn,
        bearing_deg: wrap_360(at.rel + s.bias_deg),
    });
}

/// One bearing row: noise while the transmitter is off, an outlier at `outlier_rate`,
/// else the arrival bearing `rel` with white error (half as much again during multipath)
/// and the slow errors (correlated, ripple, multipath), summed in that order.
fn bearing_row(
    s: &SurveyScenario,
    t_us: i64,
    rel: f64,
    slow: [f64; 3],
    off: bool,
    multipath: bool,
    rng: &mut Xoshiro256PlusPlus,
) -> BearingRecord {
    let g = Normal::new(0.0, 1.0).unwrap();
    if off {
        BearingRecord {
            timestamp_us: t_us,
            bearing_deg: rng.random_range(0.0..360.0),
            confidence: 0.15 * rng.random::<f64>(),
            sigma_deg: Some(100.0),
            tag_hz: None,
            snr_db: None,
        }
    } else if rng.random::<f64>() < s.outlier_rate {
        BearingRecord {
            timestamp_us: t_us,
            bearing_deg: rng.random_range(0.0..360.0),
            confidence: confidence_from_sigma(s.white_deg),
            sigma_deg: Some(s.white_deg),
            tag_hz: None,
            snr_db: None,
        }
    } else {
        let sigma = if multipath { s.white_deg * 1.5 } else { s.white_deg };
        BearingRecord {
            timestamp_us: t_us,
            bearing_deg: wrap_360(rel + s.white_deg * g.sample(rng) + slow[0] + slow[1] + slow[2]),
            confidence: confidence_from_sigma(sigma),
            sigma_deg: Some(sigma),
            tag_hz: None,
            snr_db: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_bearings_point_at_the_tag() {
        let s = SurveyScenario {
            duration_s: 20.0,
            white_deg: 0.0,
            corr_deg: 0.0,
            outlier_rate: 0.0,
            gps_noise_m: 0.0,
            ..Default::default()
        };
        let sv = simulate_survey(&s);
        assert_eq!(sv.bearings.len(), 6600);
        // One a second, and one more at the last bearing: the track spans them all.
        assert_eq!(sv.track.fixes.len(), 21);
        assert_eq!(sv.track.fixes.last().unwrap().timestamp_us, sv.bearings.last().unwrap().timestamp_us);
        for (tr, b) in sv.truth.iter().zip(sv.bearings.iter().step_by(330)) {
            assert!(crate::angle::diff_deg(tr.bearing_deg, b.bearing_deg).abs() < 1e-9);
            // Heading + bearing points from the platform to the tag.
            let h = sv.track.headings.iter().find(|h| h.timestamp_us == tr.timestamp_us).unwrap().heading_deg;
            let az = (tr.tag_east_m - tr.platform_east_m).atan2(tr.tag_north_m - tr.platform_north_m).to_degrees();
            assert!(crate::angle::diff_deg(h + b.bearing_deg, az).abs() < 4.0, "heading noise only");
        }
    }

    /// Along a real track without a heading whose fixes lie 1–9 s apart (a reversal and a
    /// corner among them), the array faces exactly the heading `pddf locate` reads from
    /// the same track, between fixes as well as at them: each error-free bearing plus
    /// the pose's heading points from the pose to the tag.
    #[test]
    fn a_real_track_is_followed_facing_the_heading_pddf_reads() {
        use crate::gps::{Fix, PoseTrack, TrackOptions};
        let frame = LocalFrame::new(crate::geo::LatLon { lat_deg: 52.0, lon_deg: 5.0, alt_m: 0.0 });
        let mut track = Track::default();
        let pts = [(0.0, 0.0, 0.0), (8.0, 0.0, 12.0), (17.0, 0.0, -1.5), (18.0, 1.5, -1.5), (27.0, 15.0, -1.5)];
        for (t, e, n) in pts {
            let (lat_deg, lon_deg) = frame.latlon(e, n);
            track.fixes.push(Fix {
                timestamp_us: 1_765_000_000_000_000 + (t * 1e6) as i64,
                lat_deg,
                lon_deg,
                alt_m: None,
            });
        }
        let mut s = SurveyScenario {
            white_deg: 0.0,
            corr_deg: 0.0,
            ripple_deg: 0.0,
            outlier_rate: 0.0,
            multipath_rate_hz: 0.0,
            bias_deg: 0.0,
            tag_east_m: 30.0,
            tag_north_m: 20.0,
            ..Default::default()
        };
        super::super::path::follow_track(&mut s, &track, "t", None).unwrap();
        let sv = simulate_survey(&s);
        let poses = PoseTrack::new(&track, &TrackOptions::default(), "t").unwrap();
        assert!(poses.heading_times_us().len() > track.fixes.len(), "samples inside the long legs");
        let mut checked = 0;
        for b in &sv.bearings {
            let Some(p) = poses.pose_at(b.timestamp_us) else { continue };
            let az = (30.0 - p.east_m).atan2(20.0 - p.north_m).to_degrees();
            let d = crate::angle::diff_deg(b.bearing_deg + p.heading_rad.to_degrees(), az);
            assert!(d.abs() < 0.01, "{} s: {d}°", (b.timestamp_us - track.fixes[0].timestamp_us) as f64 * 1e-6);
            checked += 1;
        }
        assert!(checked > sv.bearings.len() * 9 / 10, "{checked} of {}", sv.bearings.len());
    }

    #[test]
    fn every_path_moves_at_the_speed() {
        for path in [PathKind::Line, PathKind::Circle, PathKind::Figure8, PathKind::Lawnmower] {
            let s = SurveyScenario { path, duration_s: 30.0, gps_noise_m: 0.0, ..Default::default() };
            let sv = simulate_survey(&s);
            let f = &sv.truth;
            let d =
                (f[11].platform_east_m - f[10].platform_east_m).hypot(f[11].platform_north_m - f[10].platform_north_m);
            assert!((d - 1.4).abs() < 0.1, "{path:?}: {d}");
        }
    }
}
