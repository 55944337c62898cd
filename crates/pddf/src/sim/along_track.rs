//! Bearings along a real track: a virtual tag beside a path somebody really walked, sailed
//! or flew, and the bearings an array carried along it would have given. The bar on
//! real tracks compares pddf, reading the heading as a user's run would, with a batch fit
//! given the true heading; [`against_reference`] is that comparison, used by the tests on
//! the files in `tests/data` and by `examples/track_probe.rs` on any other track.
//!
//! This generator is independent of [`super::survey`]'s: the platform moves along the
//! straight leg between the two fixes it is between, the array points where the platform
//! truly faces (the file's heading where it has one, turning evenly between its samples,
//! else the leg's direction) plus a hand-held sway of ±6° at 0.9 Hz, and each bearing has
//! 4° of white error.

use crate::bearing::BearingRecord;
use crate::geo::{LatLon, LocalFrame};
use crate::gps::pose::HeadingMode;
use crate::gps::{PoseTrack, Track, TrackOptions};
use crate::localize::batch::BatchConfig;
use crate::localize::clock::{ClockOffset, estimate_clock_offset};
use crate::localize::job::{AUTO_RANGE_S, shift_bearings};
use crate::localize::locate::{LocateConfig, LocateResult, Method, locate};
use crate::localize::observe::WindowOptions;
use crate::{Error, Result};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// Bearing rate of [`survey_along`], Hz.
pub const RATE_HZ: f64 = 10.0;
/// White bearing error of [`survey_along`], degrees (1σ).
pub const WHITE_DEG: f64 = 4.0;

/// A survey along a real track.
#[derive(Debug, Clone)]
pub struct AlongTrack {
    /// The part of the track the survey used (its heading samples kept).
    pub track: Track,
    /// Bearings relative to the array, degrees clockwise from its forward axis.
    pub relative: Vec<BearingRecord>,
    /// The same bearings as world azimuths (the true heading added), degrees from north.
    pub world: Vec<BearingRecord>,
    /// The tag, metres east and north of the survey's first fix.
    pub tag_en: (f64, f64),
}

/// A survey over the `minutes` of `track` centred on its middle fix, at [`RATE_HZ`], to a
/// tag `side_m` to the right of the path there (left when negative), square to the leg
/// between the nearest fixes a metre or more away on either side of it. Seeded: the same
/// inputs give the same bearings.
///
/// Errors when that span holds fewer than three fixes, or when the path does not move
/// around its middle fix (no leg to put the tag beside).
pub fn survey_along(track: &Track, minutes: f64, side_m: f64, seed: u64) -> Result<AlongTrack> {
    if track.fixes.is_empty() {
        return Err(Error::config("the track has no fixes"));
    }
    let mid = track.fixes[track.fixes.len() / 2].timestamp_us;
    let half = (minutes * 30e6) as i64;
    let mut sub = track.clone();
    sub.fixes.retain(|f| (f.timestamp_us - mid).abs() <= half);
    sub.headings.retain(|h| (h.timestamp_us - mid).abs() <= half);
    sub.courses.retain(|c| (c.timestamp_us - mid).abs() <= half);
    if sub.fixes.len() < 3 {
        return Err(Error::config(format!(
            "{minutes} minutes around the track's middle hold {} fixes; a survey needs three",
            sub.fixes.len()
        )));
    }
    let f0 = sub.fixes[0];
    let frame = LocalFrame::new(LatLon { lat_deg: f0.lat_deg, lon_deg: f0.lon_deg, alt_m: 0.0 });
    let en: Vec<(i64, f64, f64)> = sub
        .fixes
        .iter()
        .map(|f| {
            let (e, n) = frame.en(f.lat_deg, f.lon_deg);
            (f.timestamp_us, e, n)
        })
        .collect();
    // The tag beside the middle fix, square to the leg there: the nearest fixes on either
    // side that are a metre or more away (a receiver that repeats its last position writes
    // the same place twice).
    let m = en.len() / 2;
    let away = |k: usize| (en[k].1 - en[m].1).hypot(en[k].2 - en[m].2) >= 1.0;
    let before = (0..m).rev().find(|&k| away(k));
    let after = (m + 1..en.len()).find(|&k| away(k));
    let (Some(a), Some(b)) = (before, after) else {
        return Err(Error::config("the track does not move around its middle fix: no leg to put a tag beside"));
    };
    let (dx, dy) = (en[b].1 - en[a].1, en[b].2 - en[a].2);
    let l = dx.hypot(dy);
    let tag = (en[m].1 + side_m * dy / l, en[m].2 - side_m * dx / l);
    // The file's heading between its samples: the shorter way round from one to the
    // next, in proportion to time (a platform turns continuously; holding the last
    // sample instead would lag every turn by half a sample interval, a bias a fast
    // turner's bearings to a far tag magnify).
    let file_heading = |t_us: i64| -> Option<f64> {
        let h = &sub.headings;
        let k = h.partition_point(|s| s.timestamp_us <= t_us);
        if k == 0 {
            return None;
        }
        let a = h[k - 1];
        let Some(b) = h.get(k) else { return Some(a.heading_deg.to_radians()) };
        let u = (t_us - a.timestamp_us) as f64 / (b.timestamp_us - a.timestamp_us) as f64;
        let turn = (b.heading_deg - a.heading_deg + 180.0).rem_euclid(360.0) - 180.0;
        Some((a.heading_deg + u * turn).to_radians())
    };
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    let white = Normal::new(0.0, WHITE_DEG.to_radians()).expect("a positive σ");
    let step_us = (1e6 / RATE_HZ) as i64;
    let (mut relative, mut world) = (Vec::new(), Vec::new());
    for w in en.windows(2) {
        let ((ta, ea, na), (tb, eb, nb)) = (w[0], w[1]);
        let leg = (eb - ea).atan2(nb - na);
        let mut t_us = ta;
        while t_us < tb {
            let u = (t_us - ta) as f64 / (tb - ta) as f64;
            let (e, n) = (ea + u * (eb - ea), na + u * (nb - na));
            let sway = 6f64.to_radians() * (std::f64::consts::TAU * 0.9 * (t_us - en[0].0) as f64 * 1e-6).sin();
            let heading = file_heading(t_us).unwrap_or(leg) + sway;
            let az = (tag.0 - e).atan2(tag.1 - n);
            let b = az - heading + white.sample(&mut rng);
            let rec = |deg: f64| BearingRecord {
                timestamp_us: t_us,
                bearing_deg: deg.rem_euclid(360.0),
                confidence: 0.9,
                sigma_deg: None,
                tag_hz: None,
                snr_db: None,
            };
            relative.push(rec(b.to_degrees()));
            world.push(rec((b + heading).to_degrees()));
            t_us += step_us;
        }
    }
    Ok(AlongTrack { track: sub, relative, world, tag_en: tag })
}

/// pddf against the reference on one [`survey_along`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Versus {
    /// pddf's error, m: its final estimate's distance from the tag.
    pub ours_m: f64,
    /// The reference's, m.
    pub reference_m: f64,
    /// Whether pddf's 95 % ellipse holds the tag.
    pub inside: bool,
    /// Whether pddf found the range unobserved ([`crate::localize::range`]).
    pub range_unobserved: bool,
}

/// pddf against the reference on one [`survey_along`] ([`Versus`]). pddf reads the
/// relative bearings with the track as a user's run would (the file's heading, or the
/// course over ground where it has none), searching the region `pddf locate` derives from
/// the track; the reference is the batch fit of the world azimuths, given the true heading
/// and no heading offset to learn. `label` names the track in messages.
pub fn against_reference(survey: &AlongTrack, label: &str, particles: usize, seed: u64) -> Result<Versus> {
    let poses = PoseTrack::new(&survey.track, &TrackOptions::default(), label)?;
    let (center, size) = crate::localize::checks::search_region(&poses);
    let cfg = LocateConfig { particles, seed, grid_center_en: Some(center), grid_size_m: size, ..Default::default() };
    let tag = survey.tag_en;
    let last = |r: &LocateResult| -> Result<crate::localize::Estimate> {
        r.last().copied().ok_or_else(|| Error::config(format!("{label}: no estimate")))
    };
    let ours = locate(&survey.relative, &poses, &cfg, &mut |_, _, _| {})?;
    let e = last(&ours)?;
    let north = TrackOptions { heading: HeadingMode::North, ..Default::default() };
    let wposes = PoseTrack::new(&survey.track, &north, label)?;
    let refc = LocateConfig { method: Method::Batch, heading_offset: false, ..cfg };
    let r = last(&locate(&survey.world, &wposes, &refc, &mut |_, _, _| {})?)?;
    let (dx, dy) = (e.east_m - tag.0, e.north_m - tag.1);
    Ok(Versus {
        ours_m: dx.hypot(dy),
        reference_m: (r.east_m - tag.0).hypot(r.north_m - tag.1),
        inside: crate::localize::Ellipse::contains(&e.cov, 0.95, dx, dy),
        range_unobserved: ours.line.is_some_and(|l| !l.range_observed),
    })
}

/// The clock offset recovered on one [`survey_along`]: the bearings' stamps moved by
/// `-tau_s` (a radio host whose clock is `tau_s` behind the track's), then estimated as
/// `--time-offset auto` does, with the track read as a user's run would and the region
/// `pddf locate` derives from it. The estimate should come back near `tau_s`.
pub fn clock_recovered(survey: &AlongTrack, label: &str, tau_s: f64) -> Result<ClockOffset> {
    let poses = PoseTrack::new(&survey.track, &TrackOptions::default(), label)?;
    let mut late = survey.relative.clone();
    shift_bearings(&mut late, -tau_s);
    let (center, size) = crate::localize::checks::search_region(&poses);
    let bcfg = BatchConfig { center_en: center, size_m: size, ..Default::default() };
    estimate_clock_offset(&late, &poses, &WindowOptions::default(), &bcfg, AUTO_RANGE_S)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gps::{Fix, HeadingSample};

    /// A walk due north at 1.5 m/s, a fix a second, for `secs` seconds; with a heading
    /// column of 90° (an array turned to face east) when `east_facing`.
    fn north_walk(secs: usize, east_facing: bool) -> Track {
        let frame = LocalFrame::new(LatLon { lat_deg: 52.0, lon_deg: 5.0, alt_m: 0.0 });
        let mut t = Track::default();
        for k in 0..secs {
            let (lat_deg, lon_deg) = frame.latlon(0.0, 1.5 * k as f64);
            let timestamp_us = 1_700_000_000_000_000 + k as i64 * 1_000_000;
            t.fixes.push(Fix { timestamp_us, lat_deg, lon_deg, alt_m: None });
            if east_facing {
                t.headings.push(HeadingSample { timestamp_us, heading_deg: 90.0 });
            }
        }
        t
    }

    /// The conventions: the tag lies `side_m` to the right of the path (east, walking
    /// north); each world azimuth is its relative bearing plus the heading the array
    /// faced (the file's or the path's, swaying within 6°), and scatters about the true
    /// azimuth by the 4° white error alone, centred on it.
    #[test]
    fn the_tag_is_to_the_right_and_the_bearings_point_at_it() {
        for (east_facing, heading_deg) in [(false, 0.0), (true, 90.0)] {
            let s = survey_along(&north_walk(121, east_facing), 2.0, 40.0, 3).unwrap();
            let (te, tn) = s.tag_en;
            assert!((te - 40.0).abs() < 1e-6 && (tn - 90.0).abs() < 1e-6, "tag at {te:.3},{tn:.3}");
            assert_eq!(s.relative.len(), s.world.len());
            assert!(s.relative.len() >= 1190, "{} bearings", s.relative.len());
            let (mut sum, mut sum2) = (0.0, 0.0);
            for (r, w) in s.relative.iter().zip(&s.world) {
                let turned = crate::angle::diff_deg(w.bearing_deg, r.bearing_deg);
                // The heading faced: the file's (or the path's), and the sway within 6°.
                assert!(crate::angle::diff_deg(turned, heading_deg).abs() <= 6.0 + 1e-6, "{r:?} {w:?}");
                let k = (w.timestamp_us - s.track.fixes[0].timestamp_us) as f64 * 1e-6;
                let az = (te - 0.0).atan2(tn - 1.5 * k).to_degrees();
                let e = crate::angle::diff_deg(w.bearing_deg, az);
                (sum, sum2) = (sum + e, sum2 + e * e);
            }
            let n = s.world.len() as f64;
            let (mean, rms) = (sum / n, (sum2 / n).sqrt());
            assert!(mean.abs() < 0.5 && (3.6..4.4).contains(&rms), "mean {mean:.2}°, RMS {rms:.2}°");
        }
    }

    #[test]
    fn a_track_too_short_or_standing_still_is_refused() {
        assert!(survey_along(&north_walk(2, false), 2.0, 40.0, 1).is_err());
        let mut still = north_walk(30, false);
        for f in &mut still.fixes {
            (f.lat_deg, f.lon_deg) = (52.0, 5.0);
        }
        assert!(survey_along(&still, 2.0, 40.0, 1).is_err());
        assert!(survey_along(&Track::default(), 2.0, 40.0, 1).is_err());
    }
}
