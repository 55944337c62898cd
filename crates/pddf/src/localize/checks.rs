//! Where to search, and whether to believe the answer: the default search square from
//! the data, the sanity checks an estimate must pass before it is given as a result, and
//! the note given when the filter and its own batch fit disagree.

use super::batch::{self, BatchConfig, BatchFit};
use super::observe::Window;
use super::{Ellipse, Estimate, NoiseModel};
use crate::error::{Error, Result};
use crate::gps::PoseTrack;

/// The reach of a survey's bearings beyond its track, m: the default search square
/// extends this far past the track's extent on every side.
pub const SEARCH_REACH_M: f64 = 1500.0;

/// The default search square from the data: the middle of the track's extent (its fixes'
/// bounding box), and a side of that extent's longer side plus [`SEARCH_REACH_M`] each
/// way, so that a tag beside the middle of a 5 km transect, or 1 km from a short track,
/// lies well inside it. Returns (centre east/north, side), m.
pub fn search_region(poses: &PoseTrack) -> ((f64, f64), f64) {
    search_region_within(poses, None)
}

/// [`search_region`] from the fixes the bearings use: those within a minute of the
/// bearings' span `(first, last)` µs (a day's drive before the survey does not widen the
/// square), all of them where none is.
pub fn search_region_within(poses: &PoseTrack, span_us: Option<(i64, i64)>) -> ((f64, f64), f64) {
    const MARGIN_US: i64 = 60_000_000;
    let near = |t: i64| span_us.is_none_or(|(a, b)| t >= a - MARGIN_US && t <= b + MARGIN_US);
    if span_us.is_some() && !poses.fixes_en().any(|(t, _, _)| near(t)) {
        return search_region_within(poses, None);
    }
    let (mut e0, mut e1, mut n0, mut n1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (_, e, n) in poses.fixes_en().filter(|&(t, _, _)| near(t)) {
        (e0, e1, n0, n1) = (e0.min(e), e1.max(e), n0.min(n), n1.max(n));
    }
    if !(e0.is_finite() && n0.is_finite()) {
        return ((0.0, 0.0), 2.0 * SEARCH_REACH_M);
    }
    (((e0 + e1) / 2.0, (n0 + n1) / 2.0), (e1 - e0).max(n1 - n0) + 2.0 * SEARCH_REACH_M)
}

/// Checks that a final estimate can be right before it is given as a result: a finite
/// position no farther from the search square's centre than its side (half a side
/// beyond its edge), and a finite, positive-definite covariance whose axes are neither
/// below 0.1 mm (a degenerate fit) nor beyond 10,000 km. `what` names the estimator.
pub fn check_estimate(e: &Estimate, center_en: (f64, f64), size_m: f64, what: &str) -> Result<()> {
    let finite = [e.east_m, e.north_m, e.cov[0][0], e.cov[0][1], e.cov[1][1]].iter().all(|v| v.is_finite());
    if !finite {
        return Err(Error::config(format!(
            "{what}: no finite estimate (the bearings do not fix a position: all parallel, or too few directions)"
        )));
    }
    let (a, b, c) = (e.cov[0][0], e.cov[0][1], e.cov[1][1]);
    let det = a * c - b * b;
    let el = e.ellipse95();
    let sound = det > 0.0 && a > 0.0 && c > 0.0 && el.minor_m >= 1e-4 && el.major_m.is_finite() && el.major_m <= 1e7;
    if !sound {
        return Err(Error::config(format!(
            "{what}: degenerate uncertainty (95 % ellipse {} m × {} m): the bearings do not fix a position \
             (parallel or constant bearings, or a constant heading that hides their directions)",
            crate::error::show(el.major_m),
            crate::error::show(el.minor_m)
        )));
    }
    let off = (e.east_m - center_en.0).abs().max((e.north_m - center_en.1).abs());
    if off > size_m {
        return Err(Error::config(format!(
            "{what}: the estimate lies {off:.0} m from the centre of the {size_m:.0} m search square, far outside it: \
             the bearings do not meet inside it (move the square with --center, enlarge it with --grid-size, or \
             check the bearings' frame and the track's heading)"
        )));
    }
    Ok(())
}

/// When the filter's final estimate lies outside its own batch fit's 95 % ellipse (the
/// fit's covariance times `widening`, as the batch method reports it), a note that says
/// so, by how much, and which of the two the data support (the lower robust cost of the
/// windows, the batch fit's own objective, at each).
pub fn disagreement(
    e: &Estimate,
    f: &BatchFit,
    widening: f64,
    windows: &[Window],
    noise: &NoiseModel,
    cfg: &BatchConfig,
) -> Option<String> {
    let (de, dn) = (e.east_m - f.east_m, e.north_m - f.north_m);
    if Ellipse::contains(&f.cov_en().map(|row| row.map(|c| c * widening)), 0.95, de, dn) {
        return None;
    }
    // A batch fit that ran off beyond the search square is no estimate to recommend: the
    // bearings do not fix a position as they were read.
    let (bx, by) = (f.east_m - cfg.center_en.0, f.north_m - cfg.center_en.1);
    let off = bx.abs().max(by.abs());
    if off.is_nan() || off > cfg.size_m {
        return Some(format!(
            "the batch fit ran off {:.0} km from the search square's centre: these bearings do not fix a position as \
             they were read; check their frame (--bearing-frame world for azimuths from north), the clocks \
             (--time-offset) and the track",
            bx.hypot(by) / 1e3
        ));
    }
    let cf = batch::cost(windows, noise, cfg, [e.east_m, e.north_m, e.heading_offset_rad]);
    let cb = batch::cost(windows, noise, cfg, [f.east_m, f.north_m, f.heading_offset_rad]);
    Some(format!(
        "the filter's estimate lies {:.1} m from its batch fit, outside the batch fit's 95 % ellipse; the data \
         favour the {} (robust cost {:.1} against {:.1}){}",
        de.hypot(dn),
        if cf <= cb { "filter's" } else { "batch fit's" },
        cf.min(cb),
        cf.max(cb),
        if cf <= cb { "" } else { ": try --method batch, or more --particles" }
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A drive of 10 km before a survey of a few hundred metres: the default square is
    /// the survey's, from the fixes near the bearings, not the whole day's.
    #[test]
    fn the_search_square_is_where_the_bearings_were() {
        use crate::gps::{Fix, PoseTrack, Track, TrackOptions};
        let fix = |t: i64, e: f64| Fix {
            timestamp_us: t * 1_000_000,
            lat_deg: 52.0,
            lon_deg: 5.0 + e / 68_600.0,
            alt_m: None,
        };
        // 10 km east in 500 s, then 300 s back and forth over 200 m.
        let mut fixes: Vec<Fix> = (0..500).map(|t| fix(t, 20.0 * t as f64)).collect();
        fixes.extend((500..800).map(|t| fix(t, 10_000.0 + 200.0 * ((t - 500) as f64 / 30.0).sin())));
        let poses = PoseTrack::new(&Track { fixes, ..Default::default() }, &TrackOptions::default(), "t").unwrap();
        let (_, whole) = search_region(&poses);
        let ((ce, _), side) = search_region_within(&poses, Some((560_000_000, 780_000_000)));
        assert!(whole > 12_000.0, "{whole}");
        assert!((ce - 10_000.0).abs() < 300.0 && side < 2.0 * SEARCH_REACH_M + 1200.0, "centre {ce}, side {side}");
        // No fix near the bearings: the whole track's square.
        assert_eq!(search_region_within(&poses, Some((5_000_000_000, 5_100_000_000))).1, whole);
    }
    use crate::gps::TrackOptions;
    use crate::localize::locate::{LocateConfig, Method, locate};
    use crate::sim::survey::{SurveyScenario, simulate_survey};

    #[test]
    fn a_filter_far_from_its_batch_fit_is_said() {
        let s = SurveyScenario { duration_s: 60.0, ..Default::default() };
        let sv = simulate_survey(&s);
        let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
        let cfg = LocateConfig { method: Method::Batch, ..Default::default() };
        let r = locate(&sv.bearings, &poses, &cfg, &mut |_, _, _| {}).unwrap();
        let f = r.batch.unwrap();
        let bcfg = BatchConfig::default();
        let at = |de: f64| Estimate {
            t_us: 0,
            east_m: f.east_m + de,
            north_m: f.north_m,
            cov: [[1.0, 0.0], [0.0, 1.0]],
            ess: 1.0,
            heading_offset_rad: f.heading_offset_rad,
            heading_offset_sd_rad: 0.0,
        };
        let sd = f.cov[0][0].sqrt();
        assert!(disagreement(&at(0.5 * sd), &f, r.region_widening, &r.windows, &r.noise, &bcfg).is_none());
        let n = disagreement(&at(20.0 * sd), &f, r.region_widening, &r.windows, &r.noise, &bcfg).unwrap();
        assert!(n.contains("outside the batch fit's 95 % ellipse") && n.contains("batch fit's (robust"), "{n}");
        // A batch fit far beyond the search square is not recommended.
        let far = BatchFit { east_m: f.east_m + 1e7, ..f };
        let n = disagreement(&at(0.0), &far, r.region_widening, &r.windows, &r.noise, &bcfg).unwrap();
        assert!(n.contains("ran off") && n.contains("--bearing-frame world") && !n.contains("try --method"), "{n}");
    }
}
