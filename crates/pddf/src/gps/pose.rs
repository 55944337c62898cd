//! The platform pose (position in the local frame and heading) at any time.
//!
//! Positions are interpolated linearly between fixes; headings circularly (unwrapped)
//! between heading samples. Where the file has no heading, the heading is the course
//! over ground: the direction of a least-squares velocity over `cog_window_s` about each
//! fix, fitted to the fixes in that window, or, where the receiver wrote them further
//! apart (a watch that thins them to one every 5–12 s), to the path through them,
//! straight between fixes. Along a leg longer than the window the course is also taken
//! half a window inside each end, so the heading keeps the leg's direction along it and
//! turns within half a window of the fix where the path bends. The window is one of
//! time, not of a count of fixes; it widens, to three times that, along a leg whose
//! fixes are noisy for their spacing ([`course_over_ground`]). While the platform moves
//! slower than `min_speed_mps` its course means nothing, and bearings there get no pose
//! (a boat at anchor, a hovering drone, a walker who stops): they are not fused, and
//! counted. Where the file carries the receiver's own course and speed over ground (NMEA
//! RMC or VTG, GPX `<course>`/`<speed>`, measured from the satellites' Doppler shifts),
//! that is the course instead, and its speed says when the platform is too slow
//! ([`receiver_course`]), unless it disagrees with the fixes. A bearing inside a gap of
//! more than `max_gap_s` between fixes (or heading samples), or outside the track's span,
//! gets no pose either: the localizer stops fusing there rather than guess where the
//! platform was.

use super::Track;
use super::attitude::{Quat, Tilt};
pub use super::course::{COG_WIDENINGS, Course, course_over_ground, fix_noise_m, receiver_course};
use crate::error::{Error, Result};
use crate::geo::{LatLon, LocalFrame};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Where the heading comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum HeadingMode {
    /// The file's heading when it has one, else the course over ground.
    #[default]
    Auto,
    /// The file's heading only (an error when there is none).
    File,
    /// The course over ground, even when the file has a heading.
    Cog,
    /// No heading: the bearings are world azimuths already (`--bearing-frame world`), so
    /// the pose's heading is 0 (north) everywhere, and a standing platform (a tower, an
    /// observer with a hand-held Yagi) keeps its poses.
    North,
}

/// How a track is turned into poses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrackOptions {
    /// Longest interval between fixes (or heading samples) interpolated across, s.
    pub max_gap_s: f64,
    /// Slowest speed at which the course over ground gives the heading, m/s.
    pub min_speed_mps: f64,
    /// Width of the window the course over ground is fitted over, s.
    pub cog_window_s: f64,
    /// Where the heading comes from.
    pub heading: HeadingMode,
    /// Origin of the local frame (default: the first fix).
    #[serde(skip)]
    pub origin: Option<LatLon>,
    /// With [`HeadingMode::North`]: magnetic declination, degrees east of true north,
    /// for world azimuths read off a magnetic compass (the pose's heading is then the
    /// declination, so heading + bearing is a true azimuth). 0 for true azimuths.
    pub declination_deg: f64,
    /// How the array sits on the body, roll, pitch and yaw in degrees (`--mount`): the
    /// rotation from the array's frame to the body's. Used with an attitude.
    pub mount_deg: [f64; 3],
    /// The tag's altitude, m above mean sea level (`--tag-alt`); by default the track's
    /// home position where the log has one, else its first fix's altitude (the ground a
    /// drone takes off from). Used with an attitude.
    pub tag_alt_m: Option<f64>,
    /// Use only the yaw of an attitude, as if the array were level (what trackers that
    /// ignore roll and pitch do; for comparison).
    pub yaw_only: bool,
}

impl Default for TrackOptions {
    fn default() -> Self {
        TrackOptions {
            max_gap_s: 15.0,
            min_speed_mps: 0.3,
            cog_window_s: 4.0,
            heading: HeadingMode::Auto,
            origin: None,
            declination_deg: 0.0,
            mount_deg: [0.0; 3],
            tag_alt_m: None,
            yaw_only: false,
        }
    }
}

/// The platform at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// East of the origin, m.
    pub east_m: f64,
    /// North of the origin, m.
    pub north_m: f64,
    /// Heading of the array's forward axis, radians clockwise from true north, `[0, 2π)`
    /// (with a tilted array, that of the axis projected on the ground).
    pub heading_rad: f64,
    /// The array's whole attitude, where the track has one and it is used: a bearing is
    /// then a ray from a displaced start ([`Pose::ray`]).
    pub tilt: Option<Tilt>,
}

impl Pose {
    /// A bearing `bearing_rad` (in the array's frame) as a ray on the tag's plane: its
    /// start (east, north, m), its azimuth (radians clockwise from true north, zero
    /// heading offset) and the scale of its noise against the bearing's
    /// ([`super::attitude`]). A level array's starts at the platform, along heading +
    /// bearing, at scale 1.
    pub fn ray(&self, bearing_rad: f64) -> (f64, f64, f64, f64) {
        match &self.tilt {
            None => (self.east_m, self.north_m, self.heading_rad + bearing_rad, 1.0),
            Some(t) => {
                let r = t.ray(bearing_rad);
                (self.east_m + r.de_m, self.north_m + r.dn_m, r.azimuth_rad, r.scale)
            }
        }
    }
}

/// The attitude series of a pose track: samples at their own rate, the mount, the tag's
/// height.
#[derive(Debug, Clone)]
struct AttitudeTrack {
    t_us: Vec<i64>,
    q: Vec<Quat>,
    mount: Quat,
    /// The tag's altitude, m (`None`: the track has no altitude; the tag is taken level
    /// with the array).
    tag_alt_m: Option<f64>,
    yaw_only: bool,
    /// Where the tag's altitude came from, for the note.
    tag_alt_note: String,
}

/// Where a pose track's heading comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeadingUse {
    /// None: the bearings are world azimuths.
    World,
    /// The track's heading column or a heading file.
    File,
    /// The course over ground, from this many fixes moving fast enough.
    CourseOverGround { moving_fixes: usize },
}

/// A track in the local frame, ready to interpolate.
#[derive(Debug, Clone)]
pub struct PoseTrack {
    /// The local frame.
    pub frame: LocalFrame,
    t_us: Vec<i64>,
    e: Vec<f64>,
    n: Vec<f64>,
    /// Altitude of each fix, m (NaN where the file gives none).
    u: Vec<f64>,
    hd_t_us: Vec<i64>,
    /// Unwrapped heading, radians.
    hd: Vec<f64>,
    hd_max_gap_us: i64,
    max_gap_us: i64,
    /// With the course over ground: whether each fix was too slow for its course to mean
    /// anything (empty with a heading from the file).
    slow: Vec<bool>,
    /// Where the heading comes from, said in words.
    pub heading_note: String,
    /// Where the heading comes from.
    pub heading_use: HeadingUse,
    /// The latest time whose pose later fixes cannot change, UNIX µs.
    settled_us: i64,
    /// The receiver's stated error by fix time, 1-σ per axis, m ([`Track::fix_sd_m`]).
    stated_sd: Vec<(i64, f64)>,
    /// The attitude, where the track has one and the heading comes from it.
    attitude: Option<AttitudeTrack>,
}

impl PoseTrack {
    /// Builds the poses of `track`; `name` names the file in errors.
    pub fn new(track: &Track, opts: &TrackOptions, name: &str) -> Result<PoseTrack> {
        let first = track.fixes.first().ok_or_else(|| Error::format(name, "track has no fix"))?;
        let origin = opts.origin.unwrap_or(LatLon {
            lat_deg: first.lat_deg,
            lon_deg: first.lon_deg,
            alt_m: first.alt_m.unwrap_or(0.0),
        });
        let frame = LocalFrame::new(origin);
        let t_us: Vec<i64> = track.fixes.iter().map(|f| f.timestamp_us).collect();
        let (e, n): (Vec<f64>, Vec<f64>) = track.fixes.iter().map(|f| frame.en(f.lat_deg, f.lon_deg)).unzip();
        let max_gap_us = (opts.max_gap_s * 1e6) as i64;
        let u: Vec<f64> = track.fixes.iter().map(|f| f.alt_m.unwrap_or(f64::NAN)).collect();
        let has_attitude = !track.attitudes.is_empty();
        let use_file = match opts.heading {
            HeadingMode::File if track.headings.is_empty() && !has_attitude => {
                return Err(Error::format(name, "the track has no heading and --heading file was asked"));
            }
            HeadingMode::File => true,
            HeadingMode::Auto => !track.headings.is_empty() || has_attitude,
            HeadingMode::Cog | HeadingMode::North => false,
        };
        let mut heading_use = HeadingUse::File;
        let attitude = (use_file && has_attitude).then(|| {
            let [r, p, y] = opts.mount_deg.map(f64::to_radians);
            let tag_alt_m = opts.tag_alt_m.or(track.home_alt_m).or(first.alt_m);
            let from = if opts.tag_alt_m.is_some() {
                "--tag-alt"
            } else if track.home_alt_m.is_some() {
                "the log's home position"
            } else {
                "the first fix's altitude; give --tag-alt where the track starts in the air"
            };
            let tag_alt_note = match tag_alt_m {
                Some(a) => format!("the tag at {a:.1} m ({from})"),
                None => "the tag level with the array (the track has no altitude; give --tag-alt)".to_string(),
            };
            AttitudeTrack {
                t_us: track.attitudes.iter().map(|a| a.timestamp_us).collect(),
                q: track.attitudes.iter().map(|a| a.q).collect(),
                mount: Quat::from_euler(r, p, y),
                tag_alt_m,
                yaw_only: opts.yaw_only,
                tag_alt_note,
            }
        });
        let (hd_t_us, raw, note, hd_gap, slow) = if opts.heading == HeadingMode::North {
            let d = opts.declination_deg;
            let note = if d == 0.0 {
                "bearings are world azimuths: no heading used".to_string()
            } else {
                format!("bearings are magnetic world azimuths: {d:+.2}° of declination added, no heading used")
            };
            heading_use = HeadingUse::World;
            (t_us.clone(), vec![d.to_radians(); t_us.len()], note, i64::MAX, Vec::new())
        } else if let Some(a) = &attitude {
            // The heading of the array's forward axis at each attitude sample (the yaw
            // plus the mount's, for a level array).
            let h: Vec<f64> = a.q.iter().map(|q| a.heading_of(*q)).collect();
            let src = track.attitude_source.clone().unwrap_or_else(|| "the file's attitude".into());
            let note = if a.yaw_only {
                format!("heading from {src} (its yaw only, the array taken as level)")
            } else {
                format!("heading and tilt from {src} (roll, pitch and yaw; {})", a.tag_alt_note)
            };
            (a.t_us.clone(), h, note, max_gap_us, Vec::new())
        } else if use_file {
            let t: Vec<i64> = track.headings.iter().map(|h| h.timestamp_us).collect();
            let h: Vec<f64> = track.headings.iter().map(|h| h.heading_deg.to_radians()).collect();
            let src = track.heading_source.clone().unwrap_or_else(|| "the file".into());
            (t, h, format!("heading from {src}"), max_gap_us, Vec::new())
        } else {
            let fixes_course = course_over_ground(&t_us, &e, &n, opts);
            let (course, from) = match receiver_course(&t_us, &track.courses, opts, &fixes_course) {
                Ok(c) => (c, "the receiver's own course over ground, from the file's course and speed".to_string()),
                Err(Some(why)) => (fixes_course, format!("the course over ground of the fixes ({why})")),
                Err(None) => (fixes_course, "the course over ground".to_string()),
            };
            let Course { t_us: hd_t, rad: h, moving, slow } = course;
            if moving == 0 {
                return Err(Error::format(
                    name,
                    format!(
                        "no heading in the track and the platform never moves faster than {} m/s, \
                         so the course over ground cannot stand in for it",
                        opts.min_speed_mps
                    ),
                ));
            }
            heading_use = HeadingUse::CourseOverGround { moving_fixes: moving };
            let why = if track.headings.is_empty() { "no heading in the file" } else { "asked for" };
            let note = format!(
                "heading from {from} ({why}; {moving} of {} fixes moving faster than {} m/s{})",
                t_us.len(),
                opts.min_speed_mps,
                if moving < t_us.len() { "; bearings while slower are not used" } else { "" }
            );
            (hd_t, h, note, i64::MAX, slow)
        };
        let hd = unwrap(&raw);
        let cog = !use_file && opts.heading != HeadingMode::North;
        let widest = COG_WIDENINGS[COG_WIDENINGS.len() - 1];
        let settled_us = settled_until(&t_us, &hd_t_us, cog, (opts.cog_window_s * widest * 0.5e6) as i64);
        Ok(PoseTrack {
            frame,
            t_us,
            e,
            n,
            hd_t_us,
            hd,
            hd_max_gap_us: hd_gap,
            max_gap_us,
            slow,
            heading_note: note,
            heading_use,
            settled_us,
            stated_sd: track.fix_sd_m.clone(),
            u,
            attitude,
        })
    }

    /// The median of the receiver's stated errors (1-σ per axis, m) over the fixes within
    /// `span_us`; `None` where the track states none there.
    pub fn stated_sd_m(&self, span_us: (i64, i64)) -> Option<f64> {
        let mut v: Vec<f64> =
            self.stated_sd.iter().filter(|x| (span_us.0..=span_us.1).contains(&x.0)).map(|x| x.1).collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied()
    }

    /// The fixes within `span_us`: their white noise per axis ([`fix_noise_m`], m) and
    /// their median interval, s (1 s with fewer than two).
    pub fn fix_noise_within(&self, span_us: (i64, i64)) -> (f64, f64) {
        let a = self.t_us.partition_point(|&t| t < span_us.0);
        let b = self.t_us.partition_point(|&t| t <= span_us.1);
        let (t, e, n) = (&self.t_us[a..b], &self.e[a..b], &self.n[a..b]);
        let mut gaps: Vec<i64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        gaps.sort_unstable();
        let interval = gaps.get(gaps.len() / 2).map_or(1.0, |&g| g as f64 * 1e-6);
        (fix_noise_m(t, e, n, self.max_gap_us), interval)
    }

    /// Where the platform was at `t_us` (east, north, m): its pose there, else the last fix
    /// at or before it (a gap, a time past the track), else the first fix.
    pub fn position_near(&self, t_us: i64) -> Option<(f64, f64)> {
        if let Some(p) = self.pose_at(t_us) {
            return Some((p.east_m, p.north_m));
        }
        let k = self.t_us.partition_point(|&t| t <= t_us).saturating_sub(1);
        Some((*self.e.get(k)?, *self.n.get(k)?))
    }

    /// Time span covered by fixes, µs.
    pub fn span_us(&self) -> (i64, i64) {
        (self.t_us[0], *self.t_us.last().unwrap_or(&self.t_us[0]))
    }

    /// The latest time whose pose is final, UNIX µs: a track that is still growing (a
    /// live NMEA feed) can change the course over ground at its last fixes when the next
    /// ones arrive (the course is fitted over a window centred on each fix), never before
    /// this. With a heading from the file, the end of both the fixes and the headings.
    pub fn settled_until_us(&self) -> i64 {
        self.settled_us
    }

    /// The times of the heading samples the pose's heading is interpolated between,
    /// UNIX µs (the file's heading samples, or the course over ground's: every fix moving
    /// fast enough, and half a window inside each end of a long leg).
    pub fn heading_times_us(&self) -> &[i64] {
        &self.hd_t_us
    }

    /// Positions of the fixes (east, north), m.
    pub fn fixes_en(&self) -> impl Iterator<Item = (i64, f64, f64)> + '_ {
        self.t_us.iter().zip(self.e.iter().zip(&self.n)).map(|(&t, (&e, &n))| (t, e, n))
    }

    /// The pose at `t_us`, or `None` outside the track or inside a gap.
    pub fn pose_at(&self, t_us: i64) -> Option<Pose> {
        if !self.slow.is_empty() {
            // Between two slow fixes the platform stood still and its course means nothing
            // (one slow fix between moving ones is a pause too short to matter).
            let k = self.t_us.len();
            let i = self.t_us.partition_point(|&x| x <= t_us).clamp(1, k.max(2) - 1).min(k - 1);
            if self.slow[i.saturating_sub(1)] && (self.slow[i] || k == 1) {
                return None;
            }
        }
        let (e, n) = interp2(&self.t_us, &self.e, &self.n, t_us, self.max_gap_us)?;
        let (h, _) = interp2(&self.hd_t_us, &self.hd, &self.hd, t_us, self.hd_max_gap_us)?;
        let tilt = match &self.attitude {
            Some(a) if !a.yaw_only => {
                let q = a.at(t_us)?;
                let dz = match a.tag_alt_m {
                    Some(tag) => interp2(&self.t_us, &self.u, &self.u, t_us, self.max_gap_us)
                        .map(|(u, _)| tag - u)
                        .filter(|d| d.is_finite())
                        .unwrap_or(0.0),
                    None => 0.0,
                };
                // Steeper than MAX_TILT_RAD: no pose (the bearing is not fused).
                Some(Tilt::new(q, a.mount, dz)?)
            }
            _ => None,
        };
        let heading_rad = tilt.map_or(h.rem_euclid(TAU), |t| t.heading_rad());
        Some(Pose { east_m: e, north_m: n, heading_rad, tilt })
    }
}

impl AttitudeTrack {
    /// The heading of the array's forward axis at the attitude `q`, radians: of the axis
    /// projected on the ground, or with [`TrackOptions::yaw_only`] the body's yaw plus
    /// the mount's.
    fn heading_of(&self, q: Quat) -> f64 {
        let level = || q.to_euler().2 + self.mount.to_euler().2;
        if self.yaw_only {
            return level();
        }
        Tilt::new(q, self.mount, 0.0).map_or_else(level, |t| t.heading_rad())
    }

    /// The attitude at `t_us`, slerped between the samples either side; the end samples
    /// held up to half a second beyond the ends; `None` beyond.
    fn at(&self, t_us: i64) -> Option<Quat> {
        const EDGE_US: i64 = 500_000;
        let k = self.t_us.len();
        if k == 0 || t_us < self.t_us[0] - EDGE_US || t_us > self.t_us[k - 1] + EDGE_US {
            return None;
        }
        if k == 1 {
            return Some(self.q[0]);
        }
        let i = self.t_us.partition_point(|&x| x <= t_us).clamp(1, k - 1);
        let (t0, t1) = (self.t_us[i - 1], self.t_us[i]);
        let u = ((t_us - t0) as f64 / (t1 - t0).max(1) as f64).clamp(0.0, 1.0);
        Some(self.q[i - 1].slerp(self.q[i], u))
    }
}

/// Linear interpolation of two series at `t`; `None` outside the span (beyond half a
/// second) or across a gap longer than `max_gap_us`.
fn interp2(ts: &[i64], a: &[f64], b: &[f64], t: i64, max_gap_us: i64) -> Option<(f64, f64)> {
    const EDGE_US: i64 = 500_000;
    let k = ts.len();
    if k == 0 || t < ts[0] - EDGE_US || t > ts[k - 1] + EDGE_US {
        return None;
    }
    if k == 1 {
        return Some((a[0], b[0]));
    }
    let i = ts.partition_point(|&x| x <= t).clamp(1, k - 1);
    let (t0, t1) = (ts[i - 1], ts[i]);
    if t1 - t0 > max_gap_us && t > t0 && t < t1 {
        return None;
    }
    let u = (t - t0) as f64 / (t1 - t0).max(1) as f64;
    // Beyond the ends: hold the end value rather than extrapolate noise.
    let u = u.clamp(0.0, 1.0);
    Some((a[i - 1] + u * (a[i] - a[i - 1]), b[i - 1] + u * (b[i] - b[i - 1])))
}

/// Unwraps radians so consecutive values differ by less than π.
fn unwrap(x: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(x.len());
    let mut off = 0.0;
    for (i, &v) in x.iter().enumerate() {
        if i > 0 {
            let d = v + off - out[i - 1];
            off -= TAU * (d / TAU).round();
        }
        out.push(v + off);
    }
    out
}

/// See [`PoseTrack::settled_until_us`]: with the course over ground (`cog`, fitted over
/// ±`half_us` and at least the neighbouring fixes) the fix `j` before the last whose
/// window no later fix can join (`t_j + half < t_last`); otherwise the end of the fixes
/// and of the heading samples.
fn settled_until(t_us: &[i64], hd_t_us: &[i64], cog: bool, half_us: i64) -> i64 {
    let last = *t_us.last().unwrap_or(&i64::MIN);
    if !cog {
        return last.min(*hd_t_us.last().unwrap_or(&last));
    }
    let j = t_us.partition_point(|&t| t.saturating_add(half_us) < last);
    // `j` fixes have final windows; the pose between fixes j−1 and j needs both.
    if j == 0 { i64::MIN } else { t_us[j - 1] }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gps::{Fix, HeadingSample};

    fn walk(n: usize, heading: Option<f64>) -> Track {
        let f = LocalFrame::new(LatLon { lat_deg: 52.0, lon_deg: 5.0, alt_m: 0.0 });
        let mut t = Track::default();
        for i in 0..n {
            // 1.5 m/s towards the north-east.
            let d = 1.5 * i as f64 / 2f64.sqrt();
            let (lat, lon) = f.latlon(d, d);
            let ts = 1_000_000 * i as i64;
            t.fixes.push(Fix { timestamp_us: ts, lat_deg: lat, lon_deg: lon, alt_m: None });
            if let Some(h) = heading {
                t.headings
                    .push(HeadingSample { timestamp_us: ts, heading_deg: h + if i % 2 == 0 { 0.0 } else { 359.0 } });
            }
        }
        t
    }

    #[test]
    fn course_over_ground_and_interpolation() {
        let pt = PoseTrack::new(&walk(20, None), &TrackOptions::default(), "w").unwrap();
        assert!(pt.heading_note.contains("course over ground"));
        let p = pt.pose_at(5_500_000).unwrap();
        assert!((p.heading_rad.to_degrees() - 45.0).abs() < 1e-6, "{p:?}");
        let d = 1.5 * 5.5 / 2f64.sqrt();
        assert!((p.east_m - d).abs() < 1e-3 && (p.north_m - d).abs() < 1e-3);
        assert!(pt.pose_at(-2_000_000).is_none());
        assert!(pt.pose_at(40_000_000).is_none());
    }

    /// The receiver's course (NMEA RMC/VTG) stands in for the heading where the file has
    /// none: on fixes with 2 m of white noise a second apart it is the course, where the
    /// fixes' own course errs by degrees; its speed says when the walker stood, though the
    /// noisy fixes seem to move; a placeholder course that disagrees with the fixes (a
    /// logger writing 0°) is not trusted; and too few samples leave the fixes' course.
    #[test]
    fn the_receivers_course_stands_in_for_a_missing_heading() {
        use crate::gps::CourseSample;
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let f = LocalFrame::new(LatLon { lat_deg: 52.0, lon_deg: 5.0, alt_m: 0.0 });
        let noise = Normal::new(0.0, 2.0).unwrap();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        // North-east at 1.5 m/s for 60 s, standing 30 s, then on for 60 s.
        let mut t = Track::default();
        for i in 0..150 {
            let walked = 1.5 * (i.min(60) + (i.max(90) - 90)) as f64 / 2f64.sqrt();
            let (lat, lon) = f.latlon(walked + noise.sample(&mut rng), walked + noise.sample(&mut rng));
            let ts = 1_000_000 * i as i64;
            t.fixes.push(Fix { timestamp_us: ts, lat_deg: lat, lon_deg: lon, alt_m: None });
            let standing = (61..90).contains(&i);
            t.courses.push(CourseSample {
                timestamp_us: ts,
                course_deg: (!standing).then_some(45.0),
                speed_mps: if standing { 0.05 } else { 1.5 },
            });
        }
        let err = |pt: &PoseTrack, ts: i64| {
            pt.pose_at(ts).map(|p| ((p.heading_rad.to_degrees() - 45.0 + 180.0).rem_euclid(360.0) - 180.0).abs())
        };
        let pt = PoseTrack::new(&t, &TrackOptions::default(), "r.nmea").unwrap();
        assert!(pt.heading_note.contains("receiver's own course"), "{}", pt.heading_note);
        for ts in (2..58).chain(93..148).map(|s| s * 1_000_000 + 300_000) {
            assert!(err(&pt, ts).unwrap() < 1e-6, "at {ts}: {:?}", pt.pose_at(ts));
        }
        assert!(pt.pose_at(75_000_000).is_none(), "standing, by the receiver's speed");
        let mut fixes_only = t.clone();
        fixes_only.courses.clear();
        let pf = PoseTrack::new(&fixes_only, &TrackOptions::default(), "r.nmea").unwrap();
        let worst = (5..55).filter_map(|s| err(&pf, s * 1_000_000)).fold(0.0, f64::max);
        assert!(worst > 5.0, "the fixes' own course errs: {worst:.1}°");
        // A placeholder course of 0° while moving north-east: the fixes' course, said why.
        let mut placeholder = t.clone();
        for c in &mut placeholder.courses {
            c.course_deg = Some(0.0);
            c.speed_mps = 1.5;
        }
        let pp = PoseTrack::new(&placeholder, &TrackOptions::default(), "r.nmea").unwrap();
        assert!(pp.heading_note.contains("disagrees"), "{}", pp.heading_note);
        assert!(err(&pp, 30_000_000).unwrap() < 30.0);
        // Courses at fewer than half the fixes: the fixes' course.
        let mut few = t.clone();
        few.courses.retain(|c| c.timestamp_us < 40_000_000);
        let pw = PoseTrack::new(&few, &TrackOptions::default(), "r.nmea").unwrap();
        assert!(!pw.heading_note.contains("receiver"), "{}", pw.heading_note);
    }

    #[test]
    fn file_heading_interpolates_across_north() {
        let pt = PoseTrack::new(&walk(10, Some(0.5)), &TrackOptions::default(), "w").unwrap();
        // Headings alternate 0.5° and 359.5°: halfway is 0°, not 180°.
        let h = pt.pose_at(1_500_000).unwrap().heading_rad.to_degrees();
        assert!(!(1e-6..=360.0 - 1e-6).contains(&h), "{h}");
    }

    #[test]
    fn gaps_and_standing_still() {
        let mut t = walk(30, None);
        t.fixes.drain(3..20);
        let pt = PoseTrack::new(&t, &TrackOptions::default(), "w").unwrap();
        assert!(pt.pose_at(10_000_000).is_none());
        assert!(pt.pose_at(1_500_000).is_some());
        let mut still = walk(5, None);
        for f in &mut still.fixes {
            f.lat_deg = 52.0;
            f.lon_deg = 5.0;
        }
        let e = PoseTrack::new(&still, &TrackOptions::default(), "still.gpx").unwrap_err().to_string();
        assert!(e.contains("still.gpx") && e.contains("never moves"), "{e}");
    }

    #[test]
    fn sparse_fixes_give_a_course_and_stops_give_none() {
        // Fixes 5 s apart at 1.5 m/s: every one moving, though the 4 s window holds one fix.
        let mut t = walk(40, None);
        t.fixes.retain(|f| f.timestamp_us % 5_000_000 == 0);
        let pt = PoseTrack::new(&t, &TrackOptions::default(), "w").unwrap();
        assert!(pt.heading_note.contains("8 of 8 fixes moving"), "{}", pt.heading_note);
        assert!((pt.pose_at(12_000_000).unwrap().heading_rad.to_degrees() - 45.0).abs() < 1e-6);
        // A stop of 20 s in the middle of a walk: no pose while standing, poses either side.
        let mut t = walk(60, None);
        let stop = t.fixes[20];
        for f in &mut t.fixes[20..40] {
            (f.lat_deg, f.lon_deg) = (stop.lat_deg, stop.lon_deg);
        }
        let f = LocalFrame::new(LatLon { lat_deg: 52.0, lon_deg: 5.0, alt_m: 0.0 });
        for (k, fx) in t.fixes[40..].iter_mut().enumerate() {
            let d = 1.5 * (20 + k) as f64 / 2f64.sqrt();
            (fx.lat_deg, fx.lon_deg) = f.latlon(d, d);
        }
        let pt = PoseTrack::new(&t, &TrackOptions::default(), "w").unwrap();
        assert!(pt.pose_at(30_000_000).is_none(), "standing still");
        assert!(pt.pose_at(10_000_000).is_some() && pt.pose_at(50_000_000).is_some());
        assert!(pt.heading_note.contains("not used"), "{}", pt.heading_note);
    }

    /// Sparse fixes without noise (a watch's): along a leg longer than the window the
    /// heading is the leg's own, and each turn is centred on the fix where the path bends.
    /// A reversal 8 s after one fix and 9 s before the next turns within 2 s either side
    /// of its fix, as far before as after; a corner between a 1 s leg and a 9 s one is
    /// halfway round at its fix, not pulled towards the longer leg.
    #[test]
    fn sparse_fixes_keep_each_leg_and_centre_each_turn_on_its_fix() {
        let f = LocalFrame::new(LatLon { lat_deg: 52.0, lon_deg: 5.0, alt_m: 0.0 });
        let track = |pts: &[(f64, f64, f64)]| {
            let mut t = Track::default();
            for &(s, e, n) in pts {
                let (lat_deg, lon_deg) = f.latlon(e, n);
                t.fixes.push(Fix { timestamp_us: (s * 1e6) as i64, lat_deg, lon_deg, alt_m: None });
            }
            PoseTrack::new(&t, &TrackOptions::default(), "w").unwrap()
        };
        let heading = |pt: &PoseTrack, s: f64| pt.pose_at((s * 1e6) as i64).unwrap().heading_rad.to_degrees();
        // North at 1.5 m/s for 8 s, back south for 9 s, then on south.
        let pt = track(&[(0.0, 0.0, 0.0), (8.0, 0.0, 12.0), (17.0, 0.0, -1.5), (26.0, 0.0, -15.0)]);
        for s in [0.5, 3.0, 5.9] {
            assert!(crate::angle::diff_deg(heading(&pt, s), 0.0).abs() < 1e-6, "{s} s: {}", heading(&pt, s));
        }
        for s in [10.1, 12.0, 14.9, 20.0] {
            assert!(crate::angle::diff_deg(heading(&pt, s), 180.0).abs() < 1e-6, "{s} s: {}", heading(&pt, s));
        }
        for d in [0.5, 1.0, 1.5] {
            let (early, late) = (heading(&pt, 8.0 - d), heading(&pt, 8.0 + d));
            let (turned, to_go) = (crate::angle::diff_deg(early, 0.0).abs(), crate::angle::diff_deg(late, 180.0).abs());
            assert!((turned - to_go).abs() < 1.0, "±{d} s: {early:.1}° then {late:.1}°");
        }
        // East for 1 s, then north for 9 s: halfway round (45°) at the corner.
        let pt = track(&[(0.0, -15.0, 0.0), (9.0, -1.5, 0.0), (10.0, 0.0, 0.0), (19.0, 0.0, 13.5), (28.0, 0.0, 27.0)]);
        let at = heading(&pt, 10.0);
        assert!((at - 45.0).abs() < 2.0, "{at:.1}° at the corner");
        assert!(crate::angle::diff_deg(heading(&pt, 14.0), 0.0).abs() < 0.01, "{}", heading(&pt, 14.0));
    }

    /// An L-shaped walk at 1.4 m/s, 1 s fixes with 1 m of white noise (north 120 s, then
    /// east): the fixes' noise is measured (within 15 %) and the course widens along each
    /// leg (RMS error under 6°; the 4 s window alone: 11.9°). At that noise the wider
    /// windows agree with the narrow one up to the corner, so the course is 20–45° off
    /// for the 3 s after it, as a fixed 12 s window would be. Without noise the window
    /// stays narrow: exact 2 s after the corner (a fixed 12 s window: 21° off).
    #[test]
    fn the_course_widens_along_a_leg_and_not_across_a_turn() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let g = Normal::new(0.0, 1.0).unwrap();
        for (seed, noise) in [(1u64, 1.0), (2, 1.0), (3, 0.0)] {
            let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
            let (mut t_us, mut e, mut n, mut truth) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for k in 0..240 {
                let (pe, pn, h) =
                    if k < 120 { (0.0, 1.4 * k as f64, 0.0) } else { (1.4 * (k - 120) as f64, 168.0, 90.0) };
                t_us.push(k * 1_000_000);
                e.push(pe + noise * g.sample(&mut rng));
                n.push(pn + noise * g.sample(&mut rng));
                truth.push(f64::to_radians(h));
            }
            let sigma = fix_noise_m(&t_us, &e, &n, 15_000_000);
            assert!((sigma - noise).abs() <= 0.15 * noise.max(0.01), "seed {seed}: noise {sigma}");
            let c = course_over_ground(&t_us, &e, &n, &TrackOptions::default());
            assert_eq!(c.t_us, t_us, "1 s fixes: a sample at each fix, none between");
            let c = c.rad;
            let legs: Vec<usize> = (10..110).chain(130..230).collect();
            let rms = (legs.iter().map(|&k| crate::angle::wrap_pi(c[k] - truth[k]).powi(2)).sum::<f64>()
                / legs.len() as f64)
                .sqrt()
                .to_degrees();
            assert!(rms < 6.0 * noise.max(0.01), "seed {seed}: course RMS {rms:.1}°");
            if noise == 0.0 {
                let after = crate::angle::wrap_pi(c[122] - truth[122]).to_degrees().abs();
                assert!(after < 1.0, "{after:.1}° off the new leg 2 s after the turn");
            }
        }
    }
}
