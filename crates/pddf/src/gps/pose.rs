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
    /// The receiver's stated error by fix time, 1-σ per axis, m ([`Track::fix_sd_m`]).
    stated_sd: Vec<(i64, f64)>,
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
            let d = opts.declination_deg;
            let note = if d == 0.0 {
                "bearings are world azimuths: no heading used".to_string()
            } else {
                format!("bearings are magnetic world azimuths: {d:+.2}° of declination added, no heading used")
            };
            heading_use = HeadingUse::World;
            (t_us.clone(), vec![d.to_radians(); t_us.len()], note, i64::MAX, Vec::new())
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

/// The course over ground from the receiver's own courses ([`super::CourseSample`]: NMEA
/// RMC or VTG, GPX, which a receiver measures from the satellites' Doppler shifts), in the
/// form [`course_over_ground`] gives it from the fixes: every sample moving at least
/// `min_speed_mps` with a course, and per fix whether the receiver's speed there (its
/// sample within half a second) was slower. `from_fixes` is that course from the fixes.
///
/// `Err(None)` where the file has no usable courses (fewer samples than half the fixes
/// have, or none moving): the course is then the fixes'. `Err(Some(why))` where the
/// receiver's course disagrees with its own fixes, a median of more than 30° at the
/// fixes both call moving (a logger that writes a placeholder course): it is not trusted.
pub fn receiver_course(
    t_us: &[i64],
    courses: &[super::CourseSample],
    opts: &TrackOptions,
    from_fixes: &Course,
) -> std::result::Result<Course, Option<String>> {
    const NEAR_US: i64 = 500_000;
    let near = |t: i64| {
        let k = courses.partition_point(|c| c.timestamp_us < t - NEAR_US);
        courses.get(k).filter(|c| c.timestamp_us <= t + NEAR_US)
    };
    let at_fix: Vec<Option<&super::CourseSample>> = t_us.iter().map(|&t| near(t)).collect();
    if at_fix.iter().flatten().count() * 2 < t_us.len() {
        return Err(None);
    }
    let moving_course = |c: &super::CourseSample| c.course_deg.filter(|_| c.speed_mps >= opts.min_speed_mps);
    let slow: Vec<bool> = at_fix.iter().map(|c| c.is_some_and(|c| moving_course(c).is_none())).collect();
    // A fix without a sample of its own is not judged slow: the heading runs through it.
    let moving = slow.iter().filter(|s| !**s).count();
    if at_fix.iter().flatten().all(|c| moving_course(c).is_none()) {
        return Err(None);
    }
    let (first, last) = (t_us[0] - NEAR_US, t_us[t_us.len() - 1] + NEAR_US);
    let (hd_t, rad): (Vec<i64>, Vec<f64>) = courses
        .iter()
        .filter(|c| (first..=last).contains(&c.timestamp_us))
        .filter_map(|c| moving_course(c).map(|d| (c.timestamp_us, d.to_radians())))
        .unzip();
    // Against the fixes' own course, at the fixes both call moving.
    let mut diffs: Vec<f64> = Vec::new();
    for (c, &t) in at_fix.iter().zip(t_us) {
        let Some(deg) = c.and_then(moving_course) else { continue };
        let k = from_fixes.t_us.partition_point(|&x| x < t);
        if from_fixes.t_us.get(k) == Some(&t) {
            diffs.push(crate::angle::wrap_pi(deg.to_radians() - from_fixes.rad[k]).abs().to_degrees());
        }
    }
    if !diffs.is_empty() {
        diffs.sort_by(f64::total_cmp);
        let median = diffs[diffs.len() / 2];
        if median > 30.0 {
            return Err(Some(format!(
                "the receiver's own course disagrees with them by a median {median:.0}°, so it is not used"
            )));
        }
    }
    Ok(Course { t_us: hd_t, rad, moving, slow })
}

/// How far the course window may widen, as multiples of `cog_window_s` ([`course_over_ground`]).
pub const COG_WIDENINGS: [f64; 3] = [1.0, 2.0, 3.0];

/// The course over ground as heading samples: at each fix, and, along a leg longer than
/// `cog_window_s` (a watch that thins its fixes to one every 5–12 s), also half a window
/// after the leg's first fix and half a window before its last.
#[derive(Debug, Clone, PartialEq)]
pub struct Course {
    /// Sample times, UNIX µs, increasing: those moving at least `min_speed_mps` (every
    /// such fix's among them).
    pub t_us: Vec<i64>,
    /// Course at each sample, radians clockwise from north.
    pub rad: Vec<f64>,
    /// How many fixes were moving fast enough for their course to mean anything.
    pub moving: usize,
    /// Per fix: whether it was too slow.
    pub slow: Vec<bool>,
}

/// Course over ground ([`Course`]) from a least-squares velocity over the fixes within
/// `cog_window_s` of each sample time (or, where fixes lie further apart, to the path
/// through them: [`window_velocity`]), none where slower than `min_speed_mps`.
///
/// Along a long leg the samples inside it are the leg's own direction, so the heading
/// turns within half a window of the fix where the path bends, as the path through the
/// fixes does; a course at the fixes alone, interpolated between them, would spread each
/// turn over the two legs beside it (a reversal 8 s after the last fix would swing the
/// heading through the whole 8 s before it).
///
/// Where the fixes are noisy for their spacing (1 m of white noise on a walker's 1 s
/// fixes: a 4 s course errs by 13°) the window widens, to two and three times
/// `cog_window_s` ([`COG_WIDENINGS`]), as long as each wider velocity agrees with every
/// narrower one within twice their noise (the intersection of confidence intervals,
/// Katkovnik 1999): along a straight leg it widens, at a turn or a reversal it does not.
/// The noise is the fixes' own, from their departures from the line through their
/// neighbours ([`fix_noise_m`]: for a sample the median over every fix up to the end of
/// its widest window, so that a growing track's course settles); a receiver whose errors
/// drift slowly (most do) shows little of it, and its course keeps the narrow window.
/// At 1 m of noise on 1 s fixes the wider windows agree with the narrow one right up to
/// a sharp turn, and the course lags it for about 3 s.
pub fn course_over_ground(t_us: &[i64], e: &[f64], n: &[f64], opts: &TrackOptions) -> Course {
    let reach = (opts.max_gap_s * 1e6) as i64;
    let window_us = (opts.cog_window_s * 1e6) as i64;
    let widest = (opts.cog_window_s * COG_WIDENINGS[COG_WIDENINGS.len() - 1] * 0.5e6) as i64;
    let dep = departures(t_us, e, n, reach);
    // The sample times: every fix (marked), and half a window inside each end of a long leg.
    let mut at: Vec<(i64, bool)> = Vec::with_capacity(t_us.len());
    for (i, &t) in t_us.iter().enumerate() {
        at.push((t, true));
        if let Some(&next) = t_us.get(i + 1)
            && next - t > window_us
            && next - t <= reach
        {
            at.push((t + window_us / 2, false));
            at.push((next - window_us / 2, false));
        }
    }
    // The noise from every fix up to the end of a sample's widest window (each fix's
    // departure needs its next neighbour): a growing track's course then settles as its
    // windows fill ([`PoseTrack::settled_until_us`]), and a long one's is its whole noise.
    let mut noise = RunningMedian::default();
    let mut added = 0;
    let mut course: Vec<Option<f64>> = Vec::with_capacity(at.len());
    for &(t, _) in &at {
        let hi = t_us.partition_point(|&x| x <= t + widest).saturating_sub(1);
        while added < hi {
            for d in dep[added] {
                if !d.is_nan() {
                    noise.push(d);
                }
            }
            added += 1;
        }
        let sigma = noise.normal_sigma();
        // The widest window whose velocity every narrower one's interval still holds.
        let (mut lo, mut hi) = ([f64::NEG_INFINITY; 2], [f64::INFINITY; 2]);
        let mut v = None;
        for k in COG_WIDENINGS {
            let Some((vel, sd)) = window_velocity(t_us, e, n, t, (opts.cog_window_s * k * 0.5e6) as i64, reach, sigma)
            else {
                break;
            };
            let agrees = (0..2).all(|a| vel[a] - 2.0 * sd <= hi[a] && vel[a] + 2.0 * sd >= lo[a]);
            if v.is_some() && !agrees {
                break;
            }
            for a in 0..2 {
                lo[a] = lo[a].max(vel[a] - 2.0 * sd);
                hi[a] = hi[a].min(vel[a] + 2.0 * sd);
            }
            v = Some(vel);
            if sd == 0.0 {
                break;
            }
        }
        course.push(v.and_then(|[ve, vn]| (ve.hypot(vn) >= opts.min_speed_mps).then(|| ve.atan2(vn))));
    }
    let fixes = || at.iter().zip(&course).filter(|((_, fix), _)| *fix).map(|(_, c)| c);
    let moving = fixes().flatten().count();
    let slow = fixes().map(Option::is_none).collect();
    // A sample too slow for its course (a reversal's fix, where the legs' mean velocity
    // is near zero) is left out, and the heading turns between the samples either side
    // of it, centred on it; held instead, the turn would wait until after the fix.
    let (t_us, rad) = at.iter().zip(&course).filter_map(|(&(t, _), c)| c.map(|c| (t, c))).unzip();
    Course { t_us, rad, moving, slow }
}

/// The least-squares velocity (east, north, m/s) over ±`half_us` of `t`, and its 1-σ
/// per axis for fixes of white noise `sigma_m`; `None` where there is no leg to fit.
///
/// Where the window holds a fix on either side of `t` (a fix at `t` counts for neither),
/// the velocity is fitted to those fixes. Where one side holds none (fixes further apart
/// than the window), it is fitted to the path through the fixes, straight between them,
/// over the window ([`path_velocity`]): at a fix between two long legs that is the mean of
/// their velocities, inside a long leg the leg's own. (A fit to the fixes the window
/// would have to reach instead weighs the longer leg more, and moves each turn towards it.)
fn window_velocity(
    t_us: &[i64],
    e: &[f64],
    n: &[f64],
    t: i64,
    half_us: i64,
    reach_us: i64,
    sigma_m: f64,
) -> Option<([f64; 2], f64)> {
    let lo = t_us.partition_point(|&x| x < t - half_us);
    let hi = t_us.partition_point(|&x| x <= t + half_us);
    let before = t_us[lo..hi].iter().any(|&x| x < t);
    let after = t_us[lo..hi].iter().any(|&x| x > t);
    if !(before && after) {
        return path_velocity(t_us, e, n, t, half_us, reach_us, sigma_m);
    }
    let m = (hi - lo) as f64;
    let tm = (lo..hi).map(|j| (t_us[j] - t) as f64 * 1e-6).sum::<f64>() / m;
    let (mut stt, mut ste, mut stn) = (0.0, 0.0, 0.0);
    for j in lo..hi {
        let dt = (t_us[j] - t) as f64 * 1e-6 - tm;
        stt += dt * dt;
        ste += dt * e[j];
        stn += dt * n[j];
    }
    (stt > 0.0).then(|| ([ste / stt, stn / stt], sigma_m / stt.sqrt()))
}

/// The least-squares velocity (east, north, m/s) of the path through the fixes (straight
/// between each two, as [`PoseTrack::pose_at`] interpolates it) over `t` ± `half_us`, cut
/// short at the track's ends and where a gap between fixes exceeds `reach_us`; with its
/// 1-σ per axis for fixes of white noise `sigma_m` (the velocity is a linear combination
/// of the fixes, whose squared weights give it). `None` where the window holds no leg.
fn path_velocity(
    t_us: &[i64],
    e: &[f64],
    n: &[f64],
    t: i64,
    half_us: i64,
    reach_us: i64,
    sigma_m: f64,
) -> Option<([f64; 2], f64)> {
    let k = t_us.len();
    if k < 2 {
        return None;
    }
    // The legs that hold `t`'s window: back from the fix at or before `t`, on from the
    // one after it, stopping at a gap.
    let split = t_us.partition_point(|&x| x <= t);
    let mut first = split.saturating_sub(1);
    while first > 0 && t_us[first] > t - half_us && t_us[first] - t_us[first - 1] <= reach_us {
        first -= 1;
    }
    let mut last = split.min(k - 1);
    if split > 0 && split < k && t_us[split] - t_us[split - 1] > reach_us {
        last = split - 1;
    }
    while last + 1 < k && t_us[last] < t + half_us && t_us[last + 1] - t_us[last] <= reach_us {
        last += 1;
    }
    let a = (t - half_us).max(t_us[first]);
    let b = (t + half_us).min(t_us[last]);
    if b <= a {
        return None;
    }
    // Seconds from the window's middle.
    let mid = a + (b - a) / 2;
    let x = |u: i64| (u - mid) as f64 * 1e-6;
    let denom = (x(b).powi(3) - x(a).powi(3)) / 3.0;
    let (mut ve, mut vn, mut sumsq, mut pending) = (0.0, 0.0, 0.0, 0.0);
    for j in first..last {
        let (lo, hi) = (a.max(t_us[j]), b.min(t_us[j + 1]));
        if hi <= lo {
            sumsq += pending * pending;
            pending = 0.0;
            continue;
        }
        // On this leg p(s) = p_j + (p_j+1 − p_j)·(s − t_j)/Δ: the weight of each end in
        // ∫ x·p(s) ds over [lo, hi], with s − t_j = x + d.
        let span = (t_us[j + 1] - t_us[j]) as f64 * 1e-6;
        let d = (mid - t_us[j]) as f64 * 1e-6;
        let (xa, xb) = (x(lo), x(hi));
        let i1 = (xb * xb - xa * xa) / 2.0;
        let i2 = ((xb.powi(3) - xa.powi(3)) / 3.0 + d * i1) / span;
        let (wj, wk) = (i1 - i2, i2);
        ve += wj * e[j] + wk * e[j + 1];
        vn += wj * n[j] + wk * n[j + 1];
        let cj = pending + wj;
        sumsq += cj * cj;
        pending = wk;
    }
    sumsq += pending * pending;
    (denom > 0.0).then(|| ([ve / denom, vn / denom], sigma_m * sumsq.sqrt() / denom))
}

/// The fixes' white position noise per axis, m: the median departure of each fix from
/// the line through its two neighbours (when both lie within `reach_us`), scaled for a
/// normal error (each departure holds the fix's noise and its neighbours' shares); 0 for
/// fewer than three fixes. A turn between neighbours adds to few departures, which the
/// median passes over; an error that drifts slowly cancels in them.
pub fn fix_noise_m(t_us: &[i64], e: &[f64], n: &[f64], reach_us: i64) -> f64 {
    let mut m = RunningMedian::default();
    for d in departures(t_us, e, n, reach_us).into_iter().flatten().filter(|d| !d.is_nan()) {
        m.push(d);
    }
    m.normal_sigma()
}

/// The running median of non-negative values (two heaps of their bit patterns, which
/// order as the values do for non-negative floats).
#[derive(Default)]
struct RunningMedian {
    lower: std::collections::BinaryHeap<u64>,
    upper: std::collections::BinaryHeap<std::cmp::Reverse<u64>>,
}

impl RunningMedian {
    fn push(&mut self, x: f64) {
        let b = x.max(0.0).to_bits();
        if self.lower.peek().is_some_and(|&top| b > top) {
            self.upper.push(std::cmp::Reverse(b));
        } else {
            self.lower.push(b);
        }
        if self.lower.len() > self.upper.len() + 1 {
            let m = self.lower.pop().unwrap_or_default();
            self.upper.push(std::cmp::Reverse(m));
        } else if self.upper.len() > self.lower.len() {
            let std::cmp::Reverse(m) = self.upper.pop().unwrap_or_default();
            self.lower.push(m);
        }
    }

    /// The σ of a normal error whose absolute values have the median so far (the lower
    /// of the middle two); 0 when empty.
    fn normal_sigma(&self) -> f64 {
        self.lower.peek().map_or(0.0, |&b| f64::from_bits(b)) / 0.674_49
    }
}

/// Each fix's departures (east, north) from the line through its neighbours, scaled to
/// the fixes' own noise ([`fix_noise_m`]); NaN where a neighbour is missing or further
/// than `reach_us`.
fn departures(t_us: &[i64], e: &[f64], n: &[f64], reach_us: i64) -> Vec<[f64; 2]> {
    (0..t_us.len())
        .map(|i| {
            if i == 0 || i + 1 >= t_us.len() {
                return [f64::NAN; 2];
            }
            let (a, b) = (t_us[i] - t_us[i - 1], t_us[i + 1] - t_us[i]);
            if a <= 0 || b <= 0 || a > reach_us || b > reach_us {
                return [f64::NAN; 2];
            }
            let w = a as f64 / (a + b) as f64;
            let scale = (1.0 + (1.0 - w).powi(2) + w * w).sqrt();
            [e, n].map(|x| ((x[i] - (1.0 - w) * x[i - 1] - w * x[i + 1]) / scale).abs())
        })
        .collect()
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
