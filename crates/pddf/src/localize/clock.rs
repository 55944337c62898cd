//! The offset between the bearings' clock and the track's, estimated from the data.
//!
//! A radio's host clock and GPS time can differ by seconds. A bearing stamped `τ` too
//! early is placed where the platform was `τ` earlier, facing the way it faced then:
//! while the platform turns, that heading is wrong by the turn rate times `τ`, and the
//! bearings stop meeting at one point. The estimate is the `τ` (seconds added to every
//! bearing's timestamp) that minimises the robust batch cost of the windows built with
//! it: the profile cost over `τ`, from a 1 s grid over the range, refined to 0.01 s by
//! golden-section search, on up to 1500 confident bearings each its own window (so the
//! profile is smooth in `τ`); the noise model is learned once at the grid's best and held,
//! so every `τ` is judged on the same scale. Its 1-σ is `1/√C''(τ)` from the cost's
//! curvature (the cost is a tempered negative log-likelihood). Only the bearings that
//! have a pose for every `τ` in the range are used, so each is scored on the same set.
//! Not every path shows the offset: on a straight line at constant speed it only slides
//! the platform along it, and on a circle at constant speed it is the same as rotating
//! the tag about the circle's centre; a path whose turn rate changes (a figure-8, a
//! lawnmower's turns, a walk) does.

use super::NoiseModel;
use super::batch::{self, BatchConfig, Loss};
use super::observe::{WindowOptions, build_windows};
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
    // At most 1500 bearings, evenly spread, each a window of its own: pooled windows would
    // change their boundaries with `τ` and make the profile jagged.
    let usable: Vec<BearingRecord> = inside.iter().step_by(inside.len().div_ceil(1500).max(1)).copied().collect();
    let wopts = &WindowOptions { pool: false, ..wopts.clone() };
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
    // Again with the learned noise, near the first grid's best.
    let (_, best) = grid(&noise, best, 3);
    // Golden-section refinement within a grid step either side.
    let cost = |t: f64| profile(&usable, poses, wopts, &noise, bcfg, t);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (best - 1.0, best + 1.0);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (cost(c), cost(d));
    while b - a > 0.01 {
        if fc < fd {
            (b, d, fd) = (d, c, fc);
            c = b - g * (b - a);
            fc = cost(c);
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + g * (b - a);
            fd = cost(d);
        }
    }
    let tau = 0.5 * (a + b);
    let h = 0.1;
    let curv = (cost(tau + h) - 2.0 * cost(tau) + cost(tau - h)) / (h * h);
    let sd_s = if curv > 0.0 && curv.is_finite() { 1.0 / curv.sqrt() } else { f64::INFINITY };
    Ok(ClockOffset { offset_s: tau, sd_s })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gps::TrackOptions;
    use crate::sim::survey::{SurveyScenario, simulate_survey};

    #[test]
    fn recovers_offsets_on_a_path_that_turns() {
        for (seed, tau) in [(1u64, 3.7f64), (2, -8.2), (4, 9.6)] {
            // A figure-8: its turn rate changes sign, so a shift in time cannot be taken up
            // by rotating the tag about a circle's centre, as it can on a circle at constant
            // speed (where the offset is not observable).
            let s = SurveyScenario {
                duration_s: 300.0,
                bearing_rate_hz: 20.0,
                seed,
                path: crate::sim::survey::PathKind::Figure8,
                path_size_m: 40.0,
                ..Default::default()
            };
            let sv = simulate_survey(&s);
            let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
            // The bearings' clock runs `tau` behind: their stamps are `tau` early.
            let late = shifted(&sv.bearings, -tau);
            let bcfg = BatchConfig { center_en: poses.frame.en(52.0, 5.0), size_m: 600.0, ..Default::default() };
            let c = estimate_clock_offset(&late, &poses, &WindowOptions::default(), &bcfg, 10.0).unwrap();

            // Within three of its own σ, which is about 0.1 s here (the bearings' 3 s
            // correlated error against a turn rate of about 2°/s sets it).
            let err = (c.offset_s - tau).abs();
            assert!(err < 3.0 * c.sd_s && c.sd_s < 0.2 && err < 0.25, "seed {seed}: {c:?} for {tau}");
        }
    }
}
