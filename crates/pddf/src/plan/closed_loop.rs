//! The planner in a closed loop: a simulated vehicle flies where it is told, bearings are
//! made along the path actually flown, the tag is estimated again, and the next leg
//! planned, until the fix is reached; against fixed patterns flown the same way.
//!
//! The bearings here are the localizer's windows, one a second: the world azimuth to the
//! tag plus the array's heading offset (a constant turn) and white noise of `sigma_deg`;
//! the estimate is the batch fit ([`crate::localize::batch::fit`]) of all the windows so
//! far, with the offset estimated under its 10° prior. A run is fixed at the first leg's
//! end where the batch fit's 95 % ellipse has its semi-major axis under `target_m` and its
//! error is under `target_m` too.

use super::{Criterion, Limits, PlanInput, leg_path, plan};
use crate::localize::batch::{BatchConfig, fit};
use crate::localize::{NoiseModel, Window};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// What the vehicle flies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pattern {
    /// The planner, with this criterion, each leg.
    Planner(Criterion),
    /// Straight on from the start.
    Line,
    /// A circle of this radius, m, about the start.
    Circle(f64),
    /// Lanes of this spacing, m, across a square of side 10 spacings ahead of the start.
    Lawnmower(f64),
}

/// One case: the tag, the vehicle, the bearings' noise.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// The tag, (east, north) m from the start.
    pub tag: (f64, f64),
    /// The vehicle's limits.
    pub limits: Limits,
    /// The start's heading, radians.
    pub heading_rad: f64,
    /// One window's 1-σ, degrees.
    pub sigma_deg: f64,
    /// The array's true heading offset, degrees.
    pub offset_deg: f64,
    /// The fix wanted, m.
    pub target_m: f64,
    /// A leg, s.
    pub leg_s: f64,
    /// The longest run, s.
    pub max_s: f64,
}

/// How one run went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Run {
    /// Seconds to the fix (`None`: not within `max_s`).
    pub time_s: Option<f64>,
    /// The path flown until then, m.
    pub path_m: f64,
    /// The error at the end, m.
    pub error_m: f64,
    /// Whether the truth was inside the 95 % ellipse at the end.
    pub covered: bool,
    /// The planner's predicted time to the fix at its first plan, s (planner runs only).
    pub predicted_s: Option<f64>,
}

/// The path of pattern `p` for the leg starting `t0` s into the run, from `at`.
fn pattern_leg(p: Pattern, case: &Case, at: (f64, f64, f64), t0: f64) -> super::Path {
    let l = &case.limits;
    match p {
        Pattern::Line | Pattern::Planner(_) => leg_path(at, at.2, l.speed_mps, l.turn_radius_m, case.leg_s),
        Pattern::Circle(r) => {
            // Steer towards the circle's tangent point ahead.
            let mut out = Vec::new();
            let mut pos = at;
            let steps = (case.leg_s / 0.5) as usize;
            for k in 1..=steps {
                let (e, n) = (pos.0, pos.1);
                let ang = e.atan2(n);
                let d = e.hypot(n);
                let tangent = ang + std::f64::consts::FRAC_PI_2 + ((d - r) / r.max(1.0)).clamp(-1.0, 1.0) * 0.8;
                let seg = leg_path(pos, tangent, l.speed_mps, l.turn_radius_m, 0.5);
                let q = seg[0];
                pos = (q.1, q.2, (q.1 - e).atan2(q.2 - n));
                out.push((k as f64 * 0.5, q.1, q.2));
            }
            out
        }
        Pattern::Lawnmower(s) => {
            // Lanes east-west, s apart, northward: the lane is the time's.
            let lane_len = 10.0 * s;
            let lane_s = lane_len / l.speed_mps;
            let lane = ((t0 / lane_s) as i64).rem_euclid(20);
            let to = if lane % 2 == 0 { std::f64::consts::FRAC_PI_2 } else { -std::f64::consts::FRAC_PI_2 };
            leg_path(at, to, l.speed_mps, l.turn_radius_m.min(s / 2.0), case.leg_s)
        }
    }
}

/// Flies one run of `pattern` on `case` (see the module docs).
pub fn fly(case: &Case, pattern: Pattern, seed: u64) -> Run {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    let g = Normal::new(0.0, case.sigma_deg.to_radians()).unwrap();
    let noise = NoiseModel::default();
    let offset = case.offset_deg.to_radians();
    let mut windows: Vec<Window> = Vec::new();
    let mut at = (0.0, 0.0, case.heading_rad);
    let (mut t, mut path_m, mut predicted) = (0.0, 0.0, None);
    let extent = case.tag.0.hypot(case.tag.1).max(200.0);
    let cfg = BatchConfig { center_en: (0.0, 0.0), size_m: 6.0 * extent, ..BatchConfig::default() };
    let mut last: Option<(f64, f64, [[f64; 2]; 2])> = None;
    while t < case.max_s {
        // The leg: planned from the estimate, or the pattern's.
        let path = match (pattern, &last) {
            (Pattern::Planner(c), Some((e, n, cov))) => {
                let mut draws = Vec::with_capacity(200);
                let (a, b, d) = (cov[0][0], cov[0][1], cov[1][1]);
                let l11 = a.max(1e-9).sqrt();
                let l21 = b / l11;
                let l22 = (d - l21 * l21).max(1e-9).sqrt();
                let s = Normal::new(0.0, 1.0).unwrap();
                for _ in 0..200 {
                    let (u, v) = (s.sample(&mut rng), s.sample(&mut rng));
                    draws.push((e + l11 * u, n + l21 * u + l22 * v));
                }
                let input = PlanInput {
                    samples: &draws,
                    cov: *cov,
                    at,
                    info_per_s: 1.0 / (case.sigma_deg.to_radians().powi(2) + noise.floor_rad.powi(2)),
                    offset_sd_rad: Some(10f64.to_radians()),
                    limits: case.limits.clone(),
                    leg_s: case.leg_s,
                    target_m: case.target_m,
                };
                match plan(&input, c) {
                    Ok(p) => {
                        if predicted.is_none() {
                            predicted = p.time_to_fix_s.map(|s| s + t);
                        }
                        leg_path(at, p.heading_rad, case.limits.speed_mps, case.limits.turn_radius_m, case.leg_s)
                    }
                    Err(_) => pattern_leg(Pattern::Line, case, at, t),
                }
            }
            _ => pattern_leg(pattern, case, at, t),
        };
        let mut prev = (at.0, at.1);
        for &(dt, e, n) in &path {
            path_m += (e - prev.0).hypot(n - prev.1);
            prev = (e, n);
            // One window a second.
            if ((t + dt) * 2.0).round() as i64 % 2 == 0 {
                let z = (case.tag.0 - e).atan2(case.tag.1 - n) - offset + g.sample(&mut rng);
                windows.push(Window {
                    t_us: ((t + dt) * 1e6) as i64,
                    east_m: e,
                    north_m: n,
                    z_rad: crate::angle::wrap_pi(z),
                    sigma_rad: case.sigma_deg.to_radians(),
                    n: 1,
                    confidence: 0.9,
                    platform: 0,
                });
            }
        }
        let (&(dt, e, n), q) = (path.last().unwrap(), path[path.len().saturating_sub(2)]);
        at = (e, n, (e - q.1).atan2(n - q.2));
        t += dt;
        if let Some(f) = fit(&windows, &noise, &cfg) {
            let cov = f.cov_en();
            let err = (f.east_m - case.tag.0).hypot(f.north_m - case.tag.1);
            let el = crate::localize::Ellipse::from_cov(&cov, 0.95);
            let covered = crate::localize::Ellipse::contains(&cov, 0.95, f.east_m - case.tag.0, f.north_m - case.tag.1);
            if el.major_m < case.target_m && err < case.target_m {
                return Run { time_s: Some(t), path_m, error_m: err, covered, predicted_s: predicted };
            }
            last = Some((f.east_m, f.north_m, cov));
        }
    }
    let (error_m, covered) = last.map_or((f64::INFINITY, false), |(e, n, cov)| {
        (
            (e - case.tag.0).hypot(n - case.tag.1),
            crate::localize::Ellipse::contains(&cov, 0.95, e - case.tag.0, n - case.tag.1),
        )
    });
    Run { time_s: None, path_m, error_m, covered, predicted_s: predicted }
}

/// The case `pddf evaluate --planner` flies: a tag `range_m` away in a direction that
/// turns with the seed (golden-angle steps, so no fixed pattern knows it), a vehicle at
/// 10 m/s with a 20 m turn radius, 1 Hz windows of 3° with a 3° array offset, 15 s legs,
/// a fix under 20 m, at most 1,800 s.
pub fn case(range_m: f64, seed: u64) -> Case {
    let az = (seed as f64 * 2.399_963_229_728_653).rem_euclid(std::f64::consts::TAU);
    Case {
        tag: (range_m * az.sin(), range_m * az.cos()),
        limits: Limits { speed_mps: 10.0, turn_radius_m: 20.0, geofence: Vec::new(), keep_out: Vec::new() },
        heading_rad: 0.0,
        sigma_deg: 3.0,
        offset_deg: 3.0,
        target_m: 20.0,
        leg_s: 15.0,
        max_s: 1800.0,
    }
}

/// The patterns compared: the planner under both criteria, a straight line, a circle of
/// 150 m about the start, lanes 100 m apart.
pub const PATTERNS: [(&str, Pattern); 5] = [
    ("planner (fisher)", Pattern::Planner(Criterion::Fisher)),
    ("planner (entropy)", Pattern::Planner(Criterion::Entropy)),
    ("line", Pattern::Line),
    ("circle 150 m", Pattern::Circle(150.0)),
    ("lawnmower 100 m", Pattern::Lawnmower(100.0)),
];

/// The closed-loop table over `seeds` for tags at 100 m, 500 m and 1.5 km: per pattern the
/// median and 90th percentile of the time and of the path to the fix (runs not fixed
/// counted as never), how many were fixed, how many ellipses held the truth at the end,
/// and for the planner the median of its first predicted time over the time taken.
pub fn table(seeds: std::ops::Range<u64>) -> String {
    let q = |v: &mut Vec<f64>, p: f64| {
        v.sort_by(f64::total_cmp);
        v.get(((v.len().max(1) - 1) as f64 * p).round() as usize).copied().unwrap_or(f64::NAN)
    };
    let show = |x: f64| if x.is_finite() { format!("{x:.0}") } else { "never".into() };
    let mut out = String::from(
        "| tag | pattern | time p50 (s) | time p90 (s) | path p50 (m) | path p90 (m) | fixed | covered | predicted / taken |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for range in [100.0, 500.0, 1500.0] {
        for (name, p) in PATTERNS {
            let runs: Vec<Run> = seeds.clone().map(|s| fly(&case(range, s), p, s)).collect();
            let mut t: Vec<f64> = runs.iter().map(|r| r.time_s.unwrap_or(f64::INFINITY)).collect();
            let mut d: Vec<f64> =
                runs.iter().map(|r| if r.time_s.is_some() { r.path_m } else { f64::INFINITY }).collect();
            let mut ratio: Vec<f64> = runs.iter().filter_map(|r| Some(r.predicted_s? / r.time_s?)).collect();
            let fixed = runs.iter().filter(|r| r.time_s.is_some()).count();
            let covered = runs.iter().filter(|r| r.covered).count();
            let pred = if ratio.is_empty() { "".to_string() } else { format!("{:.2}", q(&mut ratio, 0.5)) };
            out += &format!(
                "| {range:.0} m | {name} | {} | {} | {} | {} | {fixed}/{n} | {covered}/{n} | {pred} |\n",
                show(q(&mut t, 0.5)),
                show(q(&mut t, 0.9)),
                show(q(&mut d, 0.5)),
                show(q(&mut d, 0.9)),
                n = runs.len()
            );
        }
    }
    out
}
