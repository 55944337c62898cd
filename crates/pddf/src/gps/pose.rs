//! The platform pose (position in the local frame and heading) at any time.
//!
//! Positions are interpolated linearly between fixes; headings circularly (unwrapped)
//! between heading samples. Where the file has no heading, the heading is the course
//! over ground: the direction of a least-squares velocity fitted to the fixes within
//! `cog_window_s` of each fix, widened to reach its neighbours when the receiver wrote
//! fixes further apart (a watch that thins them to one every 5–12 s), so the window is
//! one of time, not of a count of fixes. While the platform moves slower than
//! `min_speed_mps` its course means nothing, and bearings there get no pose (a boat at
//! anchor, a hovering drone, a walker who stops): they are not fused, and counted. A
//! bearing inside a gap of more than `max_gap_s` between fixes (or heading samples), or
//! outside the track's span, gets no pose either: the localizer stops fusing there
//! rather than guess where the platform was.

use super::Track;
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
}

impl Default for TrackOptions {
    fn default() -> Self {
        TrackOptions {
            max_gap_s: 15.0,
            min_speed_mps: 0.3,
            cog_window_s: 4.0,
            heading: HeadingMode::Auto,
            origin: None,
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
    /// Heading of the array's forward axis, radians clockwise from true north, `[0, 2π)`.
    pub heading_rad: f64,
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
        let use_file = match opts.heading {
            HeadingMode::File if track.headings.is_empty() => {
                return Err(Error::format(name, "the track has no heading and --heading file was asked"));
            }
            HeadingMode::File => true,
            HeadingMode::Auto => !track.headings.is_empty(),
            HeadingMode::Cog | HeadingMode::North => false,
        };
        let mut heading_use = HeadingUse::File;
        let (hd_t_us, raw, note, hd_gap, slow) = if opts.heading == HeadingMode::North {
            let note = "bearings are world azimuths: no heading used".to_string();
            heading_use = HeadingUse::World;
            (t_us.clone(), vec![0.0; t_us.len()], note, i64::MAX, Vec::new())
        } else if use_file {
            let t: Vec<i64> = track.headings.iter().map(|h| h.timestamp_us).collect();
            let h: Vec<f64> = track.headings.iter().map(|h| h.heading_deg.to_radians()).collect();
            let src = track.heading_source.clone().unwrap_or_else(|| "the file".into());
            (t, h, format!("heading from {src}"), max_gap_us, Vec::new())
        } else {
            let (h, moving, slow) = course_over_ground(&t_us, &e, &n, opts);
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
                "heading from the course over ground ({why}; {moving} of {} fixes moving faster than {} m/s{})",
                t_us.len(),
                opts.min_speed_mps,
                if moving < t_us.len() { "; bearings while slower are not used" } else { "" }
            );
            (t_us.clone(), h, note, i64::MAX, slow)
        };
        let hd = unwrap(&raw);
        let cog = !use_file && opts.heading != HeadingMode::North;
        let settled_us = settled_until(&t_us, &hd_t_us, cog, (opts.cog_window_s * 0.5e6) as i64);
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
        })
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
        Some(Pose { east_m: e, north_m: n, heading_rad: h.rem_euclid(TAU) })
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

/// Course over ground at each fix (radians clockwise from north) from a least-squares
/// velocity over `cog_window_s` (widened to take in the neighbouring fixes when they lie
/// further apart, up to `max_gap_s`), held where slower than `min_speed_mps`; also returns
/// how many fixes were fast enough, and which were not.
pub fn course_over_ground(t_us: &[i64], e: &[f64], n: &[f64], opts: &TrackOptions) -> (Vec<f64>, usize, Vec<bool>) {
    let half = (opts.cog_window_s * 0.5e6) as i64;
    let reach = (opts.max_gap_s * 1e6) as i64;
    let mut course: Vec<Option<f64>> = Vec::with_capacity(t_us.len());
    let (mut lo, mut hi) = (0usize, 0usize);
    for i in 0..t_us.len() {
        while t_us[lo] < t_us[i] - half {
            lo += 1;
        }
        while hi + 1 < t_us.len() && t_us[hi + 1] <= t_us[i] + half {
            hi += 1;
        }
        // Sparse fixes: the window reaches at least the fix before and the fix after.
        let lo = if lo == i && i > 0 && t_us[i] - t_us[i - 1] <= reach { i - 1 } else { lo };
        let hi = if hi == i && i + 1 < t_us.len() && t_us[i + 1] - t_us[i] <= reach { i + 1 } else { hi };
        let m = (hi + 1 - lo) as f64;
        let tm = (lo..=hi).map(|j| (t_us[j] - t_us[i]) as f64 * 1e-6).sum::<f64>() / m;
        let (mut stt, mut ste, mut stn) = (0.0, 0.0, 0.0);
        for j in lo..=hi {
            let dt = (t_us[j] - t_us[i]) as f64 * 1e-6 - tm;
            stt += dt * dt;
            ste += dt * e[j];
            stn += dt * n[j];
        }
        let c = if stt > 0.0 {
            let (ve, vn) = (ste / stt, stn / stt);
            (ve.hypot(vn) >= opts.min_speed_mps).then(|| ve.atan2(vn))
        } else {
            None
        };
        course.push(c);
    }
    let moving = course.iter().flatten().count();
    let slow = course.iter().map(Option::is_none).collect();
    let first = course.iter().flatten().next().copied().unwrap_or(0.0);
    let mut last = first;
    let out = course
        .into_iter()
        .map(|c| {
            if let Some(c) = c {
                last = c;
            }
            last
        })
        .collect();
    (out, moving, slow)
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
}
