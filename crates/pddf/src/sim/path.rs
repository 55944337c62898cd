//! The platform's path in a survey: the polyline of each path kind, the position and
//! heading a distance along it, and the position on a timed (real) track.

use super::survey::{PathKind, SurveyScenario};
use crate::error::{Error, Result};
use crate::geo::{LatLon, LocalFrame};
use crate::gps::{PoseTrack, Track, TrackOptions};
use std::f64::consts::TAU;

/// Position and heading (radians) at time `t` on a timed path: the heading from
/// `headings` where given (`[t_s, heading_rad]`, interpolated the short way round), else
/// the path's own column, else the direction of travel (a pause's that of the last
/// movement, or of the next at the start).
pub(super) fn on_timed_path(path: &[[f64; 4]], headings: &[[f64; 2]], t: f64) -> (f64, f64, f64) {
    let i = path.partition_point(|p| p[0] <= t).clamp(1, path.len().max(2) - 1);
    let (a, b) = (path[i - 1], path[i.min(path.len() - 1)]);
    let u = if b[0] > a[0] { ((t - a[0]) / (b[0] - a[0])).clamp(0.0, 1.0) } else { 0.0 };
    let (e, n) = (a[1] + u * (b[1] - a[1]), a[2] + u * (b[2] - a[2]));
    let moved = |j: usize| {
        let (p, q) = (path[j - 1], path[j]);
        ((q[1] - p[1]).hypot(q[2] - p[2]) > 0.05).then(|| (q[1] - p[1]).atan2(q[2] - p[2]))
    };
    if let (Some(first), Some(last)) = (headings.first(), headings.last()) {
        let k = headings.partition_point(|h| h[0] <= t);
        let h = match (k.checked_sub(1).map(|j| headings[j]), headings.get(k)) {
            (Some(a), Some(b)) if b[0] > a[0] => {
                let u = (t - a[0]) / (b[0] - a[0]);
                a[1] + u * crate::angle::wrap_pi(b[1] - a[1])
            }
            (Some(_), _) => last[1],
            (None, _) => first[1],
        };
        return (e, n, h);
    }
    if a[3].is_finite() && b[3].is_finite() {
        // The given heading, interpolated the short way round.
        let d = crate::angle::wrap_pi(b[3] - a[3]);
        return (e, n, a[3] + u * d);
    }
    let h = (1..=i.min(path.len() - 1)).rev().find_map(moved).or_else(|| (i + 1..path.len()).find_map(moved));
    (e, n, h.unwrap_or(0.0))
}

/// The path as a polyline (east, north) and whether it loops.
pub fn path_polyline(s: &SurveyScenario) -> Vec<(f64, f64)> {
    let (ce, cn) = s.path_center_en;
    let r = s.path_size_m;
    let mut pts = Vec::new();
    match s.path {
        PathKind::Line => {
            pts.push((ce - r / 2.0, cn));
            pts.push((ce + r / 2.0, cn));
            pts.push((ce - r / 2.0, cn));
        }
        PathKind::Circle => {
            for k in 0..=720 {
                let a = k as f64 / 720.0 * TAU;
                pts.push((ce + r * a.sin(), cn - r * a.cos()));
            }
        }
        PathKind::Figure8 => {
            for k in 0..=1440 {
                let a = k as f64 / 1440.0 * TAU;
                pts.push((ce + r * a.sin(), cn + r * a.sin() * a.cos()));
            }
        }
        PathKind::Lawnmower => {
            let lanes = 9;
            for i in 0..lanes {
                let n = cn - r / 2.0 + r * i as f64 / (lanes - 1) as f64;
                let (a, b) = (ce - r / 2.0, ce + r / 2.0);
                if i % 2 == 0 {
                    pts.push((a, n));
                    pts.push((b, n));
                } else {
                    pts.push((b, n));
                    pts.push((a, n));
                }
            }
            let back: Vec<_> = pts.iter().rev().skip(1).copied().collect();
            pts.extend(back);
        }
        PathKind::Waypoints => {
            pts = s.waypoints.clone();
            if let Some(&f) = pts.first() {
                pts.push(f);
            }
        }
    }
    pts
}

/// Position and heading (radians) at arc length `d` along a looping polyline.
pub(super) fn along(pts: &[(f64, f64)], cum: &[f64], d: f64) -> (f64, f64, f64) {
    let total = *cum.last().unwrap_or(&0.0);
    if pts.len() < 2 || total <= 0.0 {
        return (pts.first().map_or(0.0, |p| p.0), pts.first().map_or(0.0, |p| p.1), 0.0);
    }
    let d = d.rem_euclid(total);
    let i = cum.partition_point(|&c| c <= d).clamp(1, pts.len() - 1);
    let seg = cum[i] - cum[i - 1];
    let u = if seg > 0.0 { (d - cum[i - 1]) / seg } else { 0.0 };
    let (a, b) = (pts[i - 1], pts[i]);
    (a.0 + u * (b.0 - a.0), a.1 + u * (b.1 - a.1), (b.0 - a.0).atan2(b.1 - a.1))
}

/// Makes the survey `s` follow a real track (`name` names it in errors): origin at its
/// first fix, its start time, its span as the duration (or `duration_s`, if shorter),
/// positions as they are (no GPS noise added: the file's own noise is in them), and the
/// heading `pddf locate` will read from the same file (its heading sentences or column,
/// else the course over ground), at every sample it interpolates between; the written
/// track has no heading column.
pub fn follow_track(s: &mut SurveyScenario, track: &Track, name: &str, duration_s: Option<f64>) -> Result<()> {
    let f0 = *track.fixes.first().ok_or_else(|| Error::format(name, "track has no fix"))?;
    let frame = LocalFrame::new(LatLon { lat_deg: f0.lat_deg, lon_deg: f0.lon_deg, alt_m: 0.0 });
    let poses = PoseTrack::new(track, &TrackOptions::default(), name)?;
    let timed: Vec<[f64; 4]> = track
        .fixes
        .iter()
        .map(|f| {
            let (e, n) = frame.en(f.lat_deg, f.lon_deg);
            let h = poses.pose_at(f.timestamp_us).map_or(f64::NAN, |p| p.heading_rad);
            [(f.timestamp_us - f0.timestamp_us) as f64 * 1e-6, e, n, h]
        })
        .collect();
    let span = timed.last().map_or(0.0, |p| p[0]);
    if timed.len() < 2 || span <= 0.0 {
        return Err(Error::format(name, "the track needs at least two fixes at different times"));
    }
    s.origin_lat_deg = f0.lat_deg;
    s.origin_lon_deg = f0.lon_deg;
    s.start_us = f0.timestamp_us;
    s.timed_path = timed;
    // Every heading sample pddf will interpolate between, inside the span.
    s.timed_headings = poses
        .heading_times_us()
        .iter()
        .filter_map(|&t| {
            let p = poses.pose_at(t)?;
            let s = (t - f0.timestamp_us) as f64 * 1e-6;
            (0.0..=span).contains(&s).then_some([s, p.heading_rad])
        })
        .collect();
    s.duration_s = duration_s.map_or(span, |d| d.min(span));
    s.gps_noise_m = 0.0;
    s.heading_noise_deg = 0.0;
    s.write_heading = false;
    Ok(())
}
