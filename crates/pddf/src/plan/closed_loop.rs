//! The planner in a closed loop: a simulated vehicle flies where it is told, the bearings
//! are made along the path actually flown, the live localizer takes them as they come,
//! and the next leg is planned from its cloud, until the fix is reached; against fixed
//! patterns and a greedy baseline flown the same way.
//!
//! The chain is the one `pddf live` runs. Each leg's bearings and GPS fixes come from the
//! survey simulator ([`crate::sim::survey`]) over the leg's path (330 bearings a second,
//! with the errors of the case's [`NoisePreset`], continuous or pulsed); the online
//! localizer ([`crate::localize::online::Online`]) pools them into windows, learns its
//! noise model and steps its particle filter; the estimate at a leg's end is the one it
//! shows ([`Online::shown`]), and the planner plans from its cloud, its covariance, its
//! learned information rate ([`Online::information_rate`]) and its heading offset's σ.
//! A run is fixed at the first leg's end where that estimate's 95 % ellipse has its
//! semi-major axis under `target_m` and its error is under `target_m` too.
//!
//! Each leg's errors are drawn afresh from the case's seed and the leg's number: the slow
//! correlated error starts again from its stationary law at every leg, and a pulsed tag's
//! phase is new each leg (a leg is 15 s, five times the correlation time).

use super::{Criterion, Limits, PlanInput, leg_path, plan};
use crate::geo::LatLon;
use crate::gps::{PoseTrack, TrackOptions};
use crate::localize::locate::LocateConfig;
use crate::localize::online::Online;
use crate::localize::{Ellipse, Estimate};
use crate::sim::survey::{SurveyScenario, simulate_survey};

/// What the vehicle flies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pattern {
    /// The planner, with this criterion, each leg.
    Planner(Criterion),
    /// The greedy baseline: each leg, straight at the current estimate (homing, as a
    /// tracker on foot follows the bearing).
    Homing,
    /// Straight on from the start.
    Line,
    /// A circle of this radius, m, about the first estimate (about the start until there
    /// is one).
    Circle(f64),
    /// Lanes `1/6` of the search square apart across it, east-west, from its south-west
    /// corner northward and back.
    Lawnmower,
}

/// The bearing errors of a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoisePreset {
    /// White error of 5° per bearing, a 3° mounting offset, GPS of 0.5 m, a heading of 0.5°.
    Clean,
    /// As the survey simulator's default (5° white, a correlated 1.5° of 3 s, 1 % wild
    /// bearings) with a 3° mounting offset, multipath episodes of 15° for 3 s every 50 s on
    /// average, GPS of 2 m and a heading of 1°.
    Field,
}

impl NoisePreset {
    /// The presets, with their names.
    pub const ALL: [(&'static str, NoisePreset); 2] = [("clean", NoisePreset::Clean), ("field", NoisePreset::Field)];

    fn scenario(self) -> SurveyScenario {
        let base = SurveyScenario { bias_deg: 3.0, ..SurveyScenario::default() };
        match self {
            NoisePreset::Clean => SurveyScenario {
                white_deg: 5.0,
                corr_deg: 0.0,
                outlier_rate: 0.0,
                gps_noise_m: 0.5,
                heading_noise_deg: 0.5,
                ..base
            },
            NoisePreset::Field => {
                SurveyScenario { multipath_rate_hz: 0.02, gps_noise_m: 2.0, heading_noise_deg: 1.0, ..base }
            }
        }
    }
}

/// One case: the tag, the vehicle, the bearings.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// The tag, (east, north) m from the start.
    pub tag: (f64, f64),
    /// The vehicle's limits.
    pub limits: Limits,
    /// The start's heading, radians.
    pub heading_rad: f64,
    /// The bearing errors.
    pub noise: NoisePreset,
    /// A pulsed tag (20 ms every 1.1 s) rather than a continuous one.
    pub pulsed: bool,
    /// The side of the search square about the start, m (the localizer's prior, the
    /// lawnmower's region).
    pub region_m: f64,
    /// The fix wanted, m.
    pub target_m: f64,
    /// A leg, s.
    pub leg_s: f64,
    /// The longest run, s.
    pub max_s: f64,
    /// The localizer's particles.
    pub particles: usize,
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

/// The path of pattern `p` for the leg starting `t0` s into the run, from `at`; `first`:
/// the first estimate, where there is one.
fn pattern_leg(p: Pattern, case: &Case, at: (f64, f64, f64), t0: f64, first: Option<(f64, f64)>) -> super::Path {
    let l = &case.limits;
    match p {
        Pattern::Line | Pattern::Planner(_) | Pattern::Homing => {
            leg_path(at, at.2, l.speed_mps, l.turn_radius_m, case.leg_s)
        }
        Pattern::Circle(r) => {
            // Steer towards the circle's tangent point ahead.
            let c = first.unwrap_or((0.0, 0.0));
            let mut out = Vec::new();
            let mut pos = at;
            let steps = (case.leg_s / 0.5) as usize;
            for k in 1..=steps {
                let (e, n) = (pos.0 - c.0, pos.1 - c.1);
                let ang = e.atan2(n);
                let d = e.hypot(n);
                let tangent = ang + std::f64::consts::FRAC_PI_2 + ((d - r) / r.max(1.0)).clamp(-1.0, 1.0) * 0.8;
                let seg = leg_path(pos, tangent, l.speed_mps, l.turn_radius_m, 0.5);
                let q = seg[0];
                pos = (q.1, q.2, (q.1 - pos.0).atan2(q.2 - pos.1));
                out.push((k as f64 * 0.5, q.1, q.2));
            }
            out
        }
        Pattern::Lawnmower => {
            // First to the south-west corner, then lanes east and west, northward.
            let half = case.region_m / 2.0;
            let s = case.region_m / 6.0;
            let (corner_s, lane_s) = (half * std::f64::consts::SQRT_2 / l.speed_mps, case.region_m / l.speed_mps);
            let to = if t0 < corner_s {
                (-half - at.0).atan2(-half - at.1)
            } else {
                let lane = (((t0 - corner_s) / (lane_s + s / l.speed_mps)) as i64).rem_euclid(12);
                let north = -half + s * (lane % 6) as f64 + s / 2.0;
                let east = if lane % 2 == 0 { half } else { -half };
                // Along the lane, pulled back onto it.
                let along = if east > 0.0 { std::f64::consts::FRAC_PI_2 } else { -std::f64::consts::FRAC_PI_2 };
                along + ((north - at.1) / s).clamp(-1.0, 1.0) * east.signum() * -0.8
            };
            leg_path(at, to, l.speed_mps, l.turn_radius_m.min(s / 2.0), case.leg_s)
        }
    }
}

/// The information rate a fresh run assumes before its localizer has learned one: a
/// 2° window every 0.1 s.
const PRIOR_INFO_PER_S: f64 = 10.0 / (2.0 * std::f64::consts::PI / 180.0) / (2.0 * std::f64::consts::PI / 180.0);

/// How often a run looks for its fix, s.
pub const CHECK_S: f64 = 1.0;

/// Flies one run of `pattern` on `case` (see the module docs).
pub fn fly(case: &Case, pattern: Pattern, seed: u64) -> Run {
    let base = SurveyScenario {
        seed,
        tag_east_m: case.tag.0,
        tag_north_m: case.tag.1,
        duration_s: case.leg_s,
        pulse: case.pulsed.then_some((1.1, 0.02)),
        ..case.noise.scenario()
    };
    let origin = LatLon { lat_deg: base.origin_lat_deg, lon_deg: base.origin_lon_deg, alt_m: 0.0 };
    let opts = TrackOptions { origin: Some(origin), ..TrackOptions::default() };
    let cfg = LocateConfig {
        particles: case.particles,
        seed,
        grid_size_m: case.region_m,
        grid_center_en: Some((0.0, 0.0)),
        ..LocateConfig::default()
    };
    let mut online = Online::new(&cfg);
    let mut track = crate::gps::Track::default();
    let mut at = (0.0, 0.0, case.heading_rad);
    let (mut t, mut path_m, mut predicted) = (0.0, 0.0, None);
    let mut newest: Option<Estimate> = None;
    let mut shown: Option<Estimate> = None;
    let mut first: Option<(f64, f64)> = None;
    let mut leg = 0u64;
    while t < case.max_s {
        // The leg: planned from the estimate, or the pattern's.
        let path = match (pattern, &shown) {
            (Pattern::Planner(c), Some(e)) => {
                let cloud = online.cloud(400);
                let samples = if cloud.is_empty() { vec![(e.east_m, e.north_m)] } else { cloud };
                let input = PlanInput {
                    samples: &samples,
                    cov: e.cov,
                    at,
                    info_per_s: online.information_rate().unwrap_or(PRIOR_INFO_PER_S),
                    offset_sd_rad: cfg.heading_offset.then_some(e.heading_offset_sd_rad),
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
                    Err(_) => pattern_leg(Pattern::Line, case, at, t, first),
                }
            }
            (Pattern::Homing, Some(e)) => {
                let to = (e.east_m - at.0).atan2(e.north_m - at.1);
                leg_path(at, to, case.limits.speed_mps, case.limits.turn_radius_m, case.leg_s)
            }
            _ => pattern_leg(pattern, case, at, t, first),
        };
        // The leg's bearings and fixes, along the path flown.
        // The heading at each point: the direction from the point before to the point
        // after (exact on an arc at a constant rate), so that it turns smoothly, as the
        // vehicle's does, not by a step per chord. The path flown by each point.
        let mut timed = vec![[0.0, at.0, at.1, at.2]];
        let mut flown = Vec::with_capacity(path.len());
        let mut prev = (at.0, at.1);
        for (k, &(dt, e, n)) in path.iter().enumerate() {
            let before = if k == 0 { (at.0, at.1) } else { (path[k - 1].1, path[k - 1].2) };
            let h = match path.get(k + 1) {
                Some(&(_, e2, n2)) => (e2 - before.0).atan2(n2 - before.1),
                None => (e - prev.0).atan2(n - prev.1),
            };
            flown.push(path_m + (e - prev.0).hypot(n - prev.1));
            path_m = *flown.last().unwrap();
            prev = (e, n);
            timed.push([dt, e, n, h]);
        }
        let s = SurveyScenario {
            seed: seed.wrapping_mul(1_000_003).wrapping_add(leg),
            start_us: base.start_us + (t * 1e6).round() as i64,
            gps_rate_hz: 2.0,
            timed_path: timed,
            ..base.clone()
        };
        let sv = simulate_survey(&s);
        track.fixes.extend(sv.track.fixes);
        track.headings.extend(sv.track.headings);
        track.fix_sd_m.extend(sv.track.fix_sd_m);
        track.heading_source = sv.track.heading_source;
        let t0 = t;
        let (&(dt, e, n), q) = (path.last().unwrap(), path[path.len().saturating_sub(2)]);
        at = (e, n, (e - q.1).atan2(n - q.2));
        t += dt;
        leg += 1;
        let Ok(poses) = PoseTrack::new(&track, &opts, "closed loop") else { continue };
        // The bearings as they come, the fix looked for every CHECK_S s.
        let mut from = 0;
        for (k, &(pt, ..)) in path.iter().enumerate() {
            let last = k + 1 == path.len();
            if !last && (pt / CHECK_S).fract().abs() > 1e-9 {
                continue;
            }
            let until = s.start_us + (pt * 1e6).round() as i64;
            let to = if last { sv.bearings.len() } else { sv.bearings.partition_point(|b| b.timestamp_us < until) };
            if let Some(e) = online.push(&sv.bearings[from..to], &poses).last() {
                newest = Some(*e);
            }
            from = to;
            let Some(e) = newest.map(|e| online.shown(&e)) else { continue };
            shown = Some(e);
            let err = (e.east_m - case.tag.0).hypot(e.north_m - case.tag.1);
            if Ellipse::from_cov(&e.cov, 0.95).major_m < case.target_m && err < case.target_m {
                let covered = Ellipse::contains(&e.cov, 0.95, e.east_m - case.tag.0, e.north_m - case.tag.1);
                return Run { time_s: Some(t0 + pt), path_m: flown[k], error_m: err, covered, predicted_s: predicted };
            }
        }
        if let Some(e) = shown {
            first.get_or_insert((e.east_m, e.north_m));
        }
    }
    let (error_m, covered) = shown.map_or((f64::INFINITY, false), |e| {
        (
            (e.east_m - case.tag.0).hypot(e.north_m - case.tag.1),
            Ellipse::contains(&e.cov, 0.95, e.east_m - case.tag.0, e.north_m - case.tag.1),
        )
    });
    Run { time_s: None, path_m, error_m, covered, predicted_s: predicted }
}

/// The case `pddf evaluate --planner` flies: a tag `range_m` away in a direction that
/// turns with the seed (golden-angle steps, so no fixed pattern knows it), a vehicle at
/// 10 m/s with a 20 m turn radius starting north, a search square of three times the
/// range (at least 600 m) about the start, 15 s legs, a fix under 20 m, at most 1,800 s,
/// 5,000 particles.
pub fn case(range_m: f64, noise: NoisePreset, pulsed: bool, seed: u64) -> Case {
    let az = (seed as f64 * 2.399_963_229_728_653).rem_euclid(std::f64::consts::TAU);
    Case {
        tag: (range_m * az.sin(), range_m * az.cos()),
        limits: Limits { speed_mps: 10.0, turn_radius_m: 20.0, geofence: Vec::new(), keep_out: Vec::new() },
        heading_rad: 0.0,
        noise,
        pulsed,
        region_m: (3.0 * range_m).max(600.0),
        target_m: 20.0,
        leg_s: 15.0,
        max_s: 1800.0,
        particles: 5000,
    }
}

/// The patterns compared: the planner under both criteria, the greedy baseline, a
/// straight line, a circle of 150 m about the first estimate, the lawnmower.
pub const PATTERNS: [(&str, Pattern); 7] = [
    ("planner (time to fix)", Pattern::Planner(Criterion::TimeToFix)),
    ("planner (fisher)", Pattern::Planner(Criterion::Fisher)),
    ("planner (entropy)", Pattern::Planner(Criterion::Entropy)),
    ("homing (greedy)", Pattern::Homing),
    ("line", Pattern::Line),
    ("circle 150 m", Pattern::Circle(150.0)),
    ("lawnmower", Pattern::Lawnmower),
];

/// A summary of runs: time p50 and p90, path p50 and p90 (runs not fixed counted as
/// never: infinite), how many fixed, how many covered, and the median of the predicted
/// time over the time taken (planner runs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Median time to the fix, s.
    pub time_p50_s: f64,
    /// 90th percentile, s.
    pub time_p90_s: f64,
    /// Median path to the fix, m.
    pub path_p50_m: f64,
    /// 90th percentile, m.
    pub path_p90_m: f64,
    /// Runs fixed.
    pub fixed: usize,
    /// Runs whose ellipse held the truth at the end.
    pub covered: usize,
    /// Runs.
    pub runs: usize,
    /// Median of predicted over taken.
    pub predicted_over_taken: Option<f64>,
}

fn quantile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(((v.len().max(1) - 1) as f64 * p).round() as usize).copied().unwrap_or(f64::NAN)
}

/// `run` over every seed, on as many threads as there are cores, in seed order.
pub fn fly_seeds(seeds: std::ops::Range<u64>, run: impl Fn(u64) -> Run + Sync) -> Vec<Run> {
    let seeds: Vec<u64> = seeds.collect();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, seeds.len().max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut out: Vec<Option<Run>> = vec![None; seeds.len()];
    let done: Vec<Vec<(usize, Run)>> = std::thread::scope(|sc| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                sc.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(&s) = seeds.get(i) else { break };
                        mine.push((i, run(s)));
                    }
                    mine
                })
            })
            .collect();
        workers.into_iter().map(|w| w.join().expect("a closed-loop run panicked")).collect()
    });
    for (i, r) in done.into_iter().flatten() {
        out[i] = Some(r);
    }
    out.into_iter().flatten().collect()
}

/// Summarises `runs`.
pub fn summarize(runs: &[Run]) -> Summary {
    let mut t: Vec<f64> = runs.iter().map(|r| r.time_s.unwrap_or(f64::INFINITY)).collect();
    let mut d: Vec<f64> = runs.iter().map(|r| if r.time_s.is_some() { r.path_m } else { f64::INFINITY }).collect();
    let mut ratio: Vec<f64> = runs.iter().filter_map(|r| Some(r.predicted_s? / r.time_s?)).collect();
    Summary {
        time_p50_s: quantile(&mut t, 0.5),
        time_p90_s: quantile(&mut t, 0.9),
        path_p50_m: quantile(&mut d, 0.5),
        path_p90_m: quantile(&mut d, 0.9),
        fixed: runs.iter().filter(|r| r.time_s.is_some()).count(),
        covered: runs.iter().filter(|r| r.covered).count(),
        runs: runs.len(),
        predicted_over_taken: (!ratio.is_empty()).then(|| quantile(&mut ratio, 0.5)),
    }
}

/// The closed-loop table over `seeds` for tags at `ranges` (m), each noise preset,
/// continuous and pulsed: a row per pattern ([`Summary`]); `patterns` picks from
/// [`PATTERNS`] by name (all when empty). Each row goes to `row` as it is done (a full
/// table takes hours).
pub fn table(seeds: std::ops::Range<u64>, ranges: &[f64], patterns: &[&str], row: &mut dyn FnMut(&str)) {
    let show = |x: f64| if x.is_finite() { format!("{x:.0}") } else { "never".into() };
    row(
        "| tag | noise | signal | pattern | time p50 (s) | time p90 (s) | path p50 (m) | path p90 (m) | fixed | covered | predicted / taken |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for &range in ranges {
        for (noise_name, noise) in NoisePreset::ALL {
            for pulsed in [false, true] {
                for (name, p) in PATTERNS.iter().filter(|(n, _)| patterns.is_empty() || patterns.contains(n)) {
                    let runs = fly_seeds(seeds.clone(), |s| fly(&case(range, noise, pulsed, s), *p, s));
                    let s = summarize(&runs);
                    let pred = s.predicted_over_taken.map_or(String::new(), |r| format!("{r:.2}"));
                    row(&format!(
                        "| {range:.0} m | {noise_name} | {} | {name} | {} | {} | {} | {} | {}/{n} | {}/{n} | {pred} |\n",
                        if pulsed { "pulsed" } else { "continuous" },
                        show(s.time_p50_s),
                        show(s.time_p90_s),
                        show(s.path_p50_m),
                        show(s.path_p90_m),
                        s.fixed,
                        s.covered,
                        n = s.runs
                    ));
                }
            }
        }
    }
}
