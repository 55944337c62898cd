//! The offset between the bearings' clock and the track's, estimated from the data.
//!
//! A radio's host clock and GPS time can differ by seconds. A bearing stamped `τ` too
//! early is placed where the platform was `τ` earlier, facing the way it faced then:
//! while the platform turns, that heading is wrong by the turn rate times `τ`, and the
//! bearings stop meeting at one point. The estimate is the `τ` (seconds added to every
//! bearing's timestamp) that minimises the robust batch cost of the windows built with
//! it: the profile cost over `τ`, from a 1 s grid over the range, refined by a parabola
//! fitted to the profile near the grid's best, on the confident bearings pooled in the
//! array's frame over bins of their own clock (at most 1500, of irregular lengths, each
//! then a window of its own, so the profile is smooth in `τ`); the noise model is
//! learned once at the grid's best and held, so every `τ` is judged on the same scale.
//! Its 1-σ is `1/√C''(τ)` from the fitted parabola's curvature (the cost is a tempered
//! negative log-likelihood; on smooth paths this σ is about twice the errors measured).
//! Only the bearings that have a pose for every `τ` in the range are used, so each is
//! scored on the same set.
//! Not every path shows the offset: on a straight line at constant speed it only slides
//! the platform along it, and on a circle at constant speed it is the same as rotating
//! the tag about the circle's centre; a path whose turn rate changes (a figure-8, a
//! lawnmower's turns, a walk) does. Where the profile is flat or bumpy over seconds, the
//! curvature at its lowest bump would claim a precision the data do not have: the 95 %
//! likelihood interval on the 1 s grid (cost within 1.92 of the best) is kept too, the 1-σ
//! is at least its half-width over 1.96 where it is wider than the grid resolves, and an
//! interval that spans the whole range says the path does not show the offset
//! ([`ClockOffset::observable`]; `pddf locate` then applies none, with a warning).

use super::NoiseModel;
use super::batch::{self, BatchConfig, Loss};
use super::observe::{WindowOptions, build_windows, pool_in_array_frame};
use crate::bearing::BearingRecord;
use crate::error::{Error, Result};
use crate::gps::PoseTrack;

/// A clock offset found in the data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockOffset {
    /// Seconds to add to every bearing's timestamp.
    pub offset_s: f64,
    /// Its 1-σ, seconds.
    pub sd_s: f64,
    /// The offsets the data cannot tell from the best (profile cost within 1.92, the
    /// 95 % likelihood interval, on the 1 s grid), seconds: where it reaches both ends of
    /// the range, the path does not show the offset at all.
    pub interval_s: (f64, f64),
}

impl ClockOffset {
    /// Whether the data show the offset: its likelihood interval does not span the
    /// whole range searched.
    pub fn observable(&self, range_s: f64) -> bool {
        self.interval_s.0 > -range_s + 0.5 || self.interval_s.1 < range_s - 0.5
    }
}

fn shifted(bearings: &[BearingRecord], tau_s: f64) -> Vec<BearingRecord> {
    let us = (tau_s * 1e6).round() as i64;
    bearings.iter().map(|b| BearingRecord { timestamp_us: b.timestamp_us + us, ..*b }).collect()
}

/// The profile cost at `tau_s`: the batch fit's robust cost of the windows built with it
/// (infinite when there is no fit).
fn profile(
    bearings: &[BearingRecord],
    poses: &PoseTrack,
    wopts: &WindowOptions,
    noise: &NoiseModel,
    bcfg: &BatchConfig,
    tau_s: f64,
) -> f64 {
    let (windows, _) = build_windows(&shifted(bearings, tau_s), poses, wopts);
    match batch::fit(&windows, noise, bcfg) {
        Some(f) => batch::cost(&windows, noise, bcfg, [f.east_m, f.north_m, f.heading_offset_rad]),
        None => f64::INFINITY,
    }
}

/// The least-squares parabola through `cost` at 21 points over `center ± half`: its
/// vertex and its second derivative, `None` unless it curves upwards.
fn parabola(cost: &dyn Fn(f64) -> f64, center: f64, half: f64) -> Option<(f64, f64)> {
    // Normal equations in u = (τ − center) / half, for conditioning.
    let (mut m, mut r) = ([[0.0f64; 3]; 3], [0.0f64; 3]);
    for k in -10..=10 {
        let u = k as f64 / 10.0;
        let y = cost(center + u * half);
        if !y.is_finite() {
            return None;
        }
        let row = [1.0, u, u * u];
        for a in 0..3 {
            for b in 0..3 {
                m[a][b] += row[a] * row[b];
            }
            r[a] += row[a] * y;
        }
    }
    // The normal equations are symmetric: their inverse times the right-hand side.
    let inv = super::linalg::inv3(&m)?;
    let [b, c] = [1, 2].map(|i| (0..3).map(|j| inv[i][j] * r[j]).sum::<f64>());
    (c > 0.0).then(|| (center - b / (2.0 * c) * half, 2.0 * c / (half * half)))
}

/// Estimates the offset within `±range_s` (see the module docs).
pub fn estimate_clock_offset(
    bearings: &[BearingRecord],
    poses: &PoseTrack,
    wopts: &WindowOptions,
    bcfg: &BatchConfig,
    range_s: f64,
) -> Result<ClockOffset> {
    let (t0, t1) = poses.span_us();
    let r_us = (range_s * 1e6) as i64;
    let inside: Vec<BearingRecord> = bearings
        .iter()
        .filter(|b| b.timestamp_us - r_us >= t0 && b.timestamp_us + r_us <= t1 && b.confidence >= 0.5)
        .copied()
        .collect();
    // Every bearing, pooled in the array's frame over bins of the bearings' own clock (at
    // most 1500 bins, of 0.2 s or more), each bin then a window of its own: windows pooled
    // after the pose is looked up would change their boundaries with `τ` and make the
    // profile jagged. (One bearing in 66 of a 330 Hz stream, as before, left the estimate
    // 0.12 s RMS off on figure-8s; pooled, 0.08 s.)
    let span_s = match (inside.first(), inside.last()) {
        (Some(a), Some(b)) => (b.timestamp_us - a.timestamp_us) as f64 * 1e-6,
        _ => 0.0,
    };
    let usable = pool_in_array_frame(&inside, (span_s / 1500.0).max(0.2), wopts.min_sigma_deg);
    let wopts = &WindowOptions { pool: false, min_sigma_deg: 0.0, ..wopts.clone() };
    if usable.len() < 10 {
        return Err(Error::config(format!(
            "--time-offset auto: only {} bearings lie {range_s} s inside the track's span; a clock offset \
             cannot be estimated",
            usable.len()
        )));
    }
    // A cautious noise model for the grid, then the one the grid's best supports.
    let base = NoiseModel::default();
    let mut noise = base;
    let steps = range_s.round() as i64;
    let grid = |noise: &NoiseModel, around: f64, steps: i64| {
        (-steps..=steps)
            .map(|k| {
                let tau = around + k as f64;
                (profile(&usable, poses, wopts, noise, bcfg, tau), tau)
            })
            .fold((f64::INFINITY, 0.0), |a, b| if b.0 < a.0 { b } else { a })
    };
    let (_, best) = grid(&noise, 0.0, steps);
    let (w, _) = build_windows(&shifted(&usable, best), poses, wopts);
    if let Some(f) = batch::fit(&w, &noise, bcfg) {
        noise = batch::learn_noise(&w, [f.east_m, f.north_m, f.heading_offset_rad], &base, Loss::Huber);
    }
    // Again with the learned noise, over the whole range: its best, and the offsets the
    // data cannot tell from it (a flat or bumpy profile where the path does not show the
    // offset, as on a straight line, where the curvature at a bump would claim a
    // precision the data do not have).
    let profile_grid: Vec<(f64, f64)> = (-steps..=steps)
        .map(|k| k as f64)
        .map(|tau| (profile(&usable, poses, wopts, &noise, bcfg, tau), tau))
        .collect();
    let (c_min, best) = profile_grid.iter().copied().fold((f64::INFINITY, 0.0), |a, b| if b.0 < a.0 { b } else { a });
    let near: Vec<f64> = profile_grid.iter().filter(|p| p.0 <= c_min + 1.92).map(|p| p.1).collect();
    let interval_s = (near.iter().copied().fold(best, f64::min), near.iter().copied().fold(best, f64::max));
    // The profile near the grid's best: a parabola fitted by least squares to it over a
    // grid step either side, then over twice the first fit's σ either side of its vertex
    // (0.3 s at least); its vertex is the estimate and its curvature C''(τ). The profile
    // is bumpy at the scale of the fixes' spacing (each shift moves the bins past
    // different noisy fixes): at 10 Hz fixes a search for its lowest point (golden
    // section, as before) stopped in a bump 0.35 s from the truth, and the curvature at a
    // bump claimed a σ of 0.06 s.
    let cost = |t: f64| profile(&usable, poses, wopts, &noise, bcfg, t);
    let mut fit = parabola(&cost, best, 1.0);
    if let Some((vertex, curv)) = fit {
        let half = (2.0 / curv.sqrt()).clamp(0.3, 1.0);
        if (vertex - best).abs() <= 1.0 {
            fit = parabola(&cost, vertex, half).or(fit);
        }
    }
    let (tau, mut sd_s) = match fit {
        Some((v, curv)) if (v - best).abs() <= 1.5 => (v, 1.0 / curv.sqrt()),
        _ => (best, f64::INFINITY),
    };
    // An interval wider than the grid can resolve (more than a step either side) is the
    // honest spread: its half-width over 1.96, and half a step for the grid.
    if interval_s.1 - interval_s.0 > 2.0 {
        sd_s = sd_s.max((interval_s.1 - interval_s.0) / 3.92 + 0.5);
    }
    Ok(ClockOffset { offset_s: tau, sd_s, interval_s })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gps::TrackOptions;
    use crate::sim::survey::{SurveyScenario, simulate_survey};

    /// The offset estimated on a 300 s figure-8 (40 m) whose bearings' clock runs `tau`
    /// behind (their stamps `tau` early), searched within ±10 s.
    fn figure8_offset(seed: u64, tau: f64, bearing_rate_hz: f64, gps_rate_hz: f64) -> ClockOffset {
        // A figure-8: its turn rate changes sign, so a shift in time cannot be taken up by
        // rotating the tag about a circle's centre, as it can on a circle at constant
        // speed (where the offset is not observable).
        let s = SurveyScenario {
            duration_s: 300.0,
            bearing_rate_hz,
            seed,
            path: crate::sim::survey::PathKind::Figure8,
            path_size_m: 40.0,
            gps_rate_hz,
            ..Default::default()
        };
        let sv = simulate_survey(&s);
        let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
        let late = shifted(&sv.bearings, -tau);
        let bcfg = BatchConfig { center_en: poses.frame.en(52.0, 5.0), size_m: 600.0, ..Default::default() };
        let c = estimate_clock_offset(&late, &poses, &WindowOptions::default(), &bcfg, 10.0).unwrap();
        eprintln!("seed {seed}: error {:.3} s, σ {:.3} s", (c.offset_s - tau).abs(), c.sd_s);
        c
    }

    #[test]
    fn recovers_offsets_on_a_path_that_turns() {
        for (seed, tau) in [(1u64, 3.7f64), (2, -8.2), (4, 9.6)] {
            let c = figure8_offset(seed, tau, 20.0, 1.0);
            // Within three of its own σ, which is 0.17–0.34 s here (the bearings' 3 s
            // correlated error against a turn rate of about 2°/s sets it; at 20 Hz every
            // bearing counts, four to a 0.2 s bin, and the learned inflation has the
            // correlated part's whole weight). Errors 0.02, 0.10, 0.03 s (0.05, 0.15,
            // 0.01 s with the golden-section search; its σ 0.12–0.22 s from the
            // curvature over ±0.1 s, where the profile's bumps add to it).
            let err = (c.offset_s - tau).abs();
            assert!(err < 3.0 * c.sd_s && c.sd_s < 0.4 && err < 0.25, "seed {seed}: {c:?} for {tau}");
            assert!(c.observable(10.0) && c.interval_s.1 - c.interval_s.0 <= 2.0, "seed {seed}: {c:?}");
        }
    }

    /// Fixes at 10 Hz: the pose between two fixes is interpolated, its noise smaller
    /// between them than at one, and with bins as regular as the fixes the profile swung
    /// by ±10 with the fixes' 0.1 s period, more than its own rise over 0.5 s; the lowest
    /// point a golden-section search found could lie in a bump (seed 4: 0.24 s off, its
    /// curvature claiming σ 0.07 s). With irregular bins and a parabola fitted over the
    /// profile near its best: errors 0.20, 0.01, 0.08, 0.14 s, each within three of its σ.
    #[test]
    fn fixes_at_ten_hertz_do_not_make_the_profile_bumpy() {
        for (seed, tau) in [(1u64, 8.83f64), (3, 0.91), (4, 5.11), (5, -7.47)] {
            let c = figure8_offset(seed, tau, 40.0, 10.0);
            let err = (c.offset_s - tau).abs();
            assert!(err < 0.25 && err < 3.0 * c.sd_s, "seed {seed}: {c:?} for {tau}");
        }
    }

    /// Back and forth along a 200 m line 250 m from the tag the offset barely shows: the
    /// estimate says so, with a spread of seconds, not the tenth of a second the curvature
    /// at a bump of its profile would claim (0.23 s for a 5.5 s error, before).
    #[test]
    fn a_far_line_does_not_claim_a_precision_it_lacks() {
        for seed in [3u64, 5] {
            let s = SurveyScenario {
                duration_s: 120.0,
                bearing_rate_hz: 20.0,
                seed,
                path: crate::sim::survey::PathKind::Waypoints,
                waypoints: vec![(-100.0, -250.0), (100.0, -250.0)],
                tag_east_m: 0.0,
                tag_north_m: 0.0,
                bias_deg: 3.0,
                white_deg: 5.0,
                ..Default::default()
            };
            let sv = simulate_survey(&s);
            let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
            let late = shifted(&sv.bearings, -2.0);
            let bcfg = BatchConfig { center_en: poses.frame.en(52.0, 5.0), size_m: 600.0, ..Default::default() };
            let c = estimate_clock_offset(&late, &poses, &WindowOptions::default(), &bcfg, 10.0).unwrap();
            let err = (c.offset_s - 2.0).abs();
            assert!(!c.observable(10.0) || (c.sd_s > 1.0 && err < 3.0 * c.sd_s), "seed {seed}: {c:?}");
        }
    }
}
