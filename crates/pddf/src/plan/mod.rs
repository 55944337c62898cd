//! The next leg: where the vehicle should go to find the tag sooner.
//!
//! The input is the posterior over the tag's position (samples of it: the particle
//! cloud, or draws from the batch fit's Gaussian), the vehicle's state and limits, and the
//! information one second of bearings carries (from the noise model the localizer
//! learned). Candidate legs turn at the vehicle's minimum radius towards one of
//! [`HEADINGS`] headings, then fly straight, for `leg_s` seconds; a leg that leaves the
//! geofence or enters a keep-out circle is not flown. Each is scored by a criterion of the
//! information it is expected to bring, averaged over the posterior:
//! - [`Criterion::Fisher`]: the expected log-determinant of the tag's Fisher information
//!   after the leg (D-optimal design): the prior information (the current covariance's
//!   inverse) plus each bearing's `g gᵀ / σ²`, `g` the bearing's gradient at the
//!   sample's position. Where the bearings are relative to the array, the array's
//!   heading offset is a nuisance with its own information (its current σ): the
//!   criterion is that of the position's marginal, so a leg is worth what it tells apart
//!   from a turned array (only a change of viewing angle does);
//! - [`Criterion::Entropy`]: the expected entropy of the cloud after the leg, found by
//!   simulation: for each of a few samples taken as the truth, the bearings the leg would
//!   see are drawn with their noise, the whole cloud is weighted by them, and the weighted
//!   cloud's Gaussian entropy is averaged. It needs no linearisation, at a few thousand
//!   times the cost;
//! - [`Criterion::TimeToFix`] (what `pddf plan` uses by default): the expected seconds to
//!   a fix, flying the leg and then homing on the posterior's mean, the Fisher
//!   information gathered along the way, averaged over a few samples taken as the truth.
//!   It scores the user's aim (a small ellipse soon) and looks past the one leg, where
//!   the log-determinant values information along the range and across it alike and so
//!   flies at the tag.
//!
//! The time to a fix is, under [`Criterion::TimeToFix`], the chosen leg's own score;
//! under the others it is predicted by flying the best leg, then the best from where it
//! ends, and so on, until the 95 % ellipse of the information gathered (at the posterior's
//! mean) has its semi-major axis under `target_m`; it is also given for the current
//! heading held (flown straight on, or circled at the turn radius where the fence stops
//! it).
//!
//! Units: metres in the local east-north frame, radians clockwise from north, seconds.

pub mod closed_loop;

use crate::error::{Error, Result};

/// Candidate headings for a leg (every 22.5°).
pub const HEADINGS: usize = 16;
/// Time step along a leg, s.
const DT_S: f64 = 0.5;
/// Longest time to a fix predicted, s (beyond: `None`).
pub const MAX_FIX_S: f64 = 3600.0;

/// What the vehicle can do, and where it may go.
#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Smallest turn radius, m.
    pub turn_radius_m: f64,
    /// The geofence, a polygon of (east, north) m (empty: none).
    pub geofence: Vec<(f64, f64)>,
    /// Keep-out circles: (east, north, radius), m.
    pub keep_out: Vec<(f64, f64, f64)>,
}

/// How legs are scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Criterion {
    /// Expected log-determinant of the Fisher information after the leg.
    Fisher,
    /// Expected entropy of the cloud after the leg (by simulation).
    Entropy,
    /// The expected time to a fix: the leg, then homing on the posterior's mean, until
    /// the 95 % ellipse of the information gathered is under the target, averaged over
    /// posterior samples taken as the truth (negated: larger is better).
    TimeToFix,
}

/// What the planner starts from.
#[derive(Debug, Clone)]
pub struct PlanInput<'a> {
    /// Samples of the tag's position, (east, north) m.
    pub samples: &'a [(f64, f64)],
    /// Their covariance, m² (the prior information is its inverse).
    pub cov: [[f64; 2]; 2],
    /// The vehicle: (east, north) m and heading, radians clockwise from north.
    pub at: (f64, f64, f64),
    /// One second of bearings' information about the bearing: `Σ 1/σ²` per second,
    /// rad⁻² s⁻¹ (the localizer's windows per second over their tempered variance).
    pub info_per_s: f64,
    /// The heading offset's current 1-σ, radians, where the bearings are relative to the
    /// array (`None`: world azimuths, no offset).
    pub offset_sd_rad: Option<f64>,
    /// The vehicle's limits.
    pub limits: Limits,
    /// A leg's length, s.
    pub leg_s: f64,
    /// The fix wanted: the 95 % ellipse's semi-major axis under this, m.
    pub target_m: f64,
}

/// The leg chosen.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Waypoints: (seconds from now, east m, north m), every 2.5 s and the leg's end.
    pub waypoints: Vec<(f64, f64, f64)>,
    /// The heading the leg turns to, radians.
    pub heading_rad: f64,
    /// The covariance expected after the leg, at the posterior's mean, m².
    pub cov_after: [[f64; 2]; 2],
    /// Seconds to a fix along the planned legs (`None`: beyond [`MAX_FIX_S`]).
    pub time_to_fix_s: Option<f64>,
    /// Seconds to a fix holding the current heading.
    pub time_to_fix_holding_s: Option<f64>,
    /// The criterion's value for the leg chosen (nats; larger is better).
    pub value: f64,
    /// Legs tried, and those the fence or a keep-out circle refused.
    pub tried: usize,
    /// Legs refused by the fence or a keep-out circle.
    pub refused: usize,
}

/// Whether (e, n) is inside the polygon (even-odd rule).
pub fn inside(poly: &[(f64, f64)], e: f64, n: f64) -> bool {
    let mut c = false;
    let k = poly.len();
    for i in 0..k {
        let (a, b) = (poly[i], poly[(i + k - 1) % k]);
        if (a.1 > n) != (b.1 > n) && e < (b.0 - a.0) * (n - a.1) / (b.1 - a.1) + a.0 {
            c = !c;
        }
    }
    c
}

impl Limits {
    /// Whether (e, n) may be flown.
    pub fn allows(&self, e: f64, n: f64) -> bool {
        (self.geofence.len() < 3 || inside(&self.geofence, e, n))
            && self.keep_out.iter().all(|&(ce, cn, r)| (e - ce).hypot(n - cn) > r)
    }

    fn check(&self) -> Result<()> {
        if !(self.speed_mps.is_finite() && self.speed_mps > 0.0) {
            return Err(Error::config(format!("planner: the speed must be positive (got {})", self.speed_mps)));
        }
        if !(self.turn_radius_m.is_finite() && self.turn_radius_m >= 0.0) {
            return Err(Error::config(format!("planner: the turn radius must be ≥ 0 (got {})", self.turn_radius_m)));
        }
        if !self.geofence.is_empty() && self.geofence.len() < 3 {
            return Err(Error::config("planner: a geofence needs at least three vertices"));
        }
        Ok(())
    }
}

/// The path of a leg from `at` turning at radius `r` towards heading `to`, then straight,
/// for `secs` s at `v`: points every [`DT_S`] s (not the start).
pub fn leg_path(at: (f64, f64, f64), to: f64, v: f64, r: f64, secs: f64) -> Path {
    let (mut e, mut n, mut h) = at;
    let rate = if r > 0.0 { v / r } else { f64::INFINITY };
    let steps = (secs / DT_S).round().max(1.0) as usize;
    let mut out = Vec::with_capacity(steps);
    for k in 1..=steps {
        let d = crate::angle::wrap_pi(to - h);
        let turn = d.clamp(-rate * DT_S, rate * DT_S);
        // Midpoint heading over the step: the arc's chord.
        let hm = h + turn / 2.0;
        e += v * DT_S * hm.sin();
        n += v * DT_S * hm.cos();
        h += turn;
        out.push((k as f64 * DT_S, e, n));
    }
    out
}

/// Information about (east, north, heading offset), 3×3.
type Info = [[f64; 3]; 3];

/// A path: (seconds from its start, east m, north m) every [`DT_S`] s.
type Path = Vec<(f64, f64, f64)>;

/// A leg scored: the criterion's value, its path, its heading (radians), and the legs
/// the fence refused.
type Scored = (f64, Path, f64, usize);

/// The Fisher information that bearings from `path` bring about a tag at `x` (and the
/// array's heading offset), at `info_per_s` (rad⁻² s⁻¹) over [`DT_S`] s per point.
fn path_info(path: &[(f64, f64, f64)], x: (f64, f64), info_per_s: f64) -> Info {
    let mut j = [[0.0; 3]; 3];
    let w = info_per_s * DT_S;
    for &(_, e, n) in path {
        let (de, dn) = (x.0 - e, x.1 - n);
        let r2 = (de * de + dn * dn).max(1.0);
        // The azimuth atan2(de, dn): its gradient in (east, north) is (dn, −de) / r²; the
        // bearing less the offset: −1 in the offset.
        let g = [dn / r2, -de / r2, -1.0];
        for r in 0..3 {
            for c in 0..3 {
                j[r][c] += w * g[r] * g[c];
            }
        }
    }
    j
}

fn add(a: Info, b: Info) -> Info {
    std::array::from_fn(|r| std::array::from_fn(|c| a[r][c] + b[r][c]))
}

fn det(a: &[[f64; 2]; 2]) -> f64 {
    a[0][0] * a[1][1] - a[0][1] * a[1][0]
}

fn inv(a: &[[f64; 2]; 2]) -> Option<[[f64; 2]; 2]> {
    let d = det(a);
    (d.is_finite() && d > 0.0).then(|| [[a[1][1] / d, -a[0][1] / d], [-a[1][0] / d, a[0][0] / d]])
}

/// The position's marginal covariance from the information `j`, m².
fn position_cov(j: &Info) -> Option<[[f64; 2]; 2]> {
    let c = crate::localize::linalg::inv3(j)?;
    let m = [[c[0][0], c[0][1]], [c[1][0], c[1][1]]];
    (det(&m) > 0.0).then_some(m)
}

/// The prior information: the position's covariance inverted, and the offset's σ (a
/// vanishing information, i.e. none to learn, for world azimuths: the offset then stays
/// fixed at its 1e-6 rad).
fn prior_info(cov: &[[f64; 2]; 2], offset_sd_rad: Option<f64>) -> Info {
    let p = inv(cov).unwrap_or([[1e-9, 0.0], [0.0, 1e-9]]);
    let b = offset_sd_rad.map_or(1e12, |s| 1.0 / s.max(1e-6).powi(2));
    [[p[0][0], p[0][1], 0.0], [p[1][0], p[1][1], 0.0], [0.0, 0.0, b]]
}

/// The 95 % ellipse's semi-major axis of covariance `c`, m.
fn major95(c: &[[f64; 2]; 2]) -> f64 {
    let tr = c[0][0] + c[1][1];
    let l = 0.5 * (tr + ((c[0][0] - c[1][1]).powi(2) + 4.0 * c[0][1] * c[0][1]).sqrt());
    (crate::localize::CHI2_2DOF_95 * l.max(0.0)).sqrt()
}

/// The posterior samples the criterion averages over: at most 200, evenly.
fn thin(samples: &[(f64, f64)], k: usize) -> Vec<(f64, f64)> {
    let step = samples.len().div_ceil(k).max(1);
    samples.iter().step_by(step).copied().collect()
}

fn mean(samples: &[(f64, f64)]) -> (f64, f64) {
    let n = samples.len().max(1) as f64;
    let (e, m) = samples.iter().fold((0.0, 0.0), |a, s| (a.0 + s.0, a.1 + s.1));
    (e / n, m / n)
}

/// The expected entropy criterion (see the module docs), negated so larger is better.
fn entropy_value(path: &[(f64, f64, f64)], cloud: &[(f64, f64)], info_per_s: f64, seed: u64) -> f64 {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    // One point every DT_S s carries info_per_s·DT_S: its σ.
    let sigma = 1.0 / (info_per_s * DT_S).sqrt();
    let g = Normal::new(0.0, sigma).unwrap();
    let truths = thin(cloud, 16);
    let mut ln_w = vec![0.0; cloud.len()];
    let mut total = 0.0;
    for t in &truths {
        ln_w.iter_mut().for_each(|w| *w = 0.0);
        for &(_, e, n) in path {
            let z = (t.0 - e).atan2(t.1 - n) + g.sample(&mut rng);
            for (w, x) in ln_w.iter_mut().zip(cloud) {
                let r = crate::angle::wrap_pi(z - (x.0 - e).atan2(x.1 - n));
                *w -= 0.5 * (r / sigma).powi(2);
            }
        }
        let m = ln_w.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let (mut sw, mut se, mut sn) = (0.0, 0.0, 0.0);
        for (w, x) in ln_w.iter().zip(cloud) {
            let p = (w - m).exp();
            sw += p;
            se += p * x.0;
            sn += p * x.1;
        }
        let (me, mn) = (se / sw, sn / sw);
        let mut c = [[0.0; 2]; 2];
        for (w, x) in ln_w.iter().zip(cloud) {
            let p = (w - m).exp() / sw;
            let (de, dn) = (x.0 - me, x.1 - mn);
            c[0][0] += p * de * de;
            c[0][1] += p * de * dn;
            c[1][1] += p * dn * dn;
        }
        c[1][0] = c[0][1];
        // A cloud collapsed onto one sample has no spread left to measure: floor it.
        total += 0.5 * det(&c).max(1e-6).ln();
    }
    -total / truths.len().max(1) as f64
}

/// The best leg from `at` with prior information `j0` (see the module docs).
fn best_leg(
    input: &PlanInput,
    at: (f64, f64, f64),
    j0: Info,
    pts: &[(f64, f64)],
    criterion: Criterion,
) -> Option<Scored> {
    let l = &input.limits;
    let mut best: Option<(f64, Path, f64)> = None;
    let mut refused = 0;
    for k in 0..HEADINGS {
        let to = k as f64 * std::f64::consts::TAU / HEADINGS as f64;
        let path = leg_path(at, to, l.speed_mps, l.turn_radius_m, input.leg_s);
        if !path.iter().all(|&(_, e, n)| l.allows(e, n)) {
            refused += 1;
            continue;
        }
        let value = match criterion {
            Criterion::Fisher => {
                pts.iter()
                    .map(|&x| {
                        position_cov(&add(j0, path_info(&path, x, input.info_per_s)))
                            .map_or(-1e300, |c| -det(&c).max(1e-300).ln())
                    })
                    .sum::<f64>()
                    / pts.len() as f64
            }
            Criterion::Entropy => entropy_value(&path, pts, input.info_per_s, k as u64),
            Criterion::TimeToFix => -rollout_time(input, at, j0, &path, pts),
        };
        if best.as_ref().is_none_or(|b| value > b.0) {
            best = Some((value, path, to));
        }
    }
    best.map(|(v, p, to)| (v, p, to, refused))
}

/// Samples of the posterior a [`Criterion::TimeToFix`] rollout takes as the truth.
const ROLLOUT_TRUTHS: usize = 12;

/// The mean over a few samples of `pts` taken as the truth of the seconds to a fix
/// flying `path` from `at`, then homing on the samples' mean (a leg of the homing refused
/// by the fence: the best Fisher leg instead); beyond [`MAX_FIX_S`]: that.
fn rollout_time(input: &PlanInput, at: (f64, f64, f64), j0: Info, path: &Path, pts: &[(f64, f64)]) -> f64 {
    let l = &input.limits;
    let m = mean(pts);
    let truths = thin(pts, ROLLOUT_TRUTHS);
    let fpts = thin(pts, 24);
    let end = match path.as_slice() {
        [.., q, p] => (p.1, p.2, (p.1 - q.1).atan2(p.2 - q.2)),
        [p] => (p.1, p.2, (p.1 - at.0).atan2(p.2 - at.1)),
        [] => at,
    };
    let leg_s = path.last().map_or(0.0, |p| p.0);
    let mut total = 0.0;
    for &x in &truths {
        let mut j = j0;
        let mut done = None;
        for &(dt, e, n) in path {
            j = add(j, path_info(&[(dt, e, n)], x, input.info_per_s));
            if position_cov(&j).is_some_and(|c| major95(&c) < input.target_m) {
                done = Some(dt);
                break;
            }
        }
        let t = done.or_else(|| {
            time_to_fix(input, end, j, x, &mut |at, j| {
                let home = leg_path(at, (m.0 - at.0).atan2(m.1 - at.1), l.speed_mps, l.turn_radius_m, input.leg_s);
                if home.iter().all(|&(_, e, n)| l.allows(e, n)) {
                    return Some(home);
                }
                best_leg(input, at, j, &fpts, Criterion::Fisher).map(|b| b.1)
            })
            .map(|t| t + leg_s)
        });
        total += t.unwrap_or(MAX_FIX_S);
    }
    total / truths.len().max(1) as f64
}

/// Seconds until the information at `x` reaches a 95 % semi-major axis under `target_m`,
/// flying `next(at, j)`'s legs from `at`; `None` beyond [`MAX_FIX_S`] or when no leg is left.
fn time_to_fix(
    input: &PlanInput,
    mut at: (f64, f64, f64),
    mut j: Info,
    x: (f64, f64),
    next: &mut dyn FnMut((f64, f64, f64), Info) -> Option<Path>,
) -> Option<f64> {
    let mut t = 0.0;
    if position_cov(&j).is_some_and(|c| major95(&c) < input.target_m) {
        return Some(0.0);
    }
    while t < MAX_FIX_S {
        let path = next(at, j)?;
        for &(dt, e, n) in &path {
            j = add(j, path_info(&[(dt, e, n)], x, input.info_per_s));
            if position_cov(&j).is_some_and(|c| major95(&c) < input.target_m) {
                return Some(t + dt);
            }
        }
        let (&(dt, e, n), prev) = (path.last()?, path.get(path.len().saturating_sub(2)).copied());
        let h = prev.map_or(at.2, |p| (e - p.1).atan2(n - p.2));
        at = (e, n, h);
        t += dt;
    }
    None
}

/// Plans the next leg (see the module docs).
pub fn plan(input: &PlanInput, criterion: Criterion) -> Result<Plan> {
    input.limits.check()?;
    if input.samples.is_empty() {
        return Err(Error::config("planner: no posterior to plan from (an empty cloud)"));
    }
    if !(input.info_per_s.is_finite() && input.info_per_s > 0.0) {
        return Err(Error::config("planner: the bearings carry no information (no noise model learned)"));
    }
    if !(input.leg_s > 0.0 && input.target_m > 0.0) {
        return Err(Error::config("planner: the leg length and the target size must be positive"));
    }
    if !input.limits.allows(input.at.0, input.at.1) {
        return Err(Error::config("planner: the vehicle is outside the geofence (or in a keep-out circle)"));
    }
    let j0 = prior_info(&input.cov, input.offset_sd_rad);
    let pts = thin(input.samples, if criterion == Criterion::Entropy { 400 } else { 200 });
    let Some((value, path, to, refused)) = best_leg(input, input.at, j0, &pts, criterion) else {
        return Err(Error::config("planner: no leg stays inside the geofence and out of the keep-out circles"));
    };
    let x = mean(input.samples);
    let cov_after = position_cov(&add(j0, path_info(&path, x, input.info_per_s))).unwrap_or(input.cov);
    // The planned legs: the chosen leg's own rollout under TimeToFix; else the Fisher
    // criterion's best from each leg's end (cheap, and what the planner will do again).
    let fpts = thin(input.samples, 50);
    let time_to_fix_s = if criterion == Criterion::TimeToFix {
        (-value < MAX_FIX_S).then_some(-value)
    } else {
        time_to_fix(input, input.at, j0, x, &mut |at, j| best_leg(input, at, j, &fpts, Criterion::Fisher).map(|b| b.1))
    };
    let l = &input.limits;
    let time_to_fix_holding_s = time_to_fix(input, input.at, j0, x, &mut |at, _| {
        let straight = leg_path(at, at.2, l.speed_mps, l.turn_radius_m, input.leg_s);
        if straight.iter().all(|&(_, e, n)| l.allows(e, n)) {
            return Some(straight);
        }
        // Where the fence stops it: circle at the turn radius.
        let circle = leg_path(at, at.2 + std::f64::consts::PI * 0.999, l.speed_mps, l.turn_radius_m, input.leg_s);
        circle.iter().all(|&(_, e, n)| l.allows(e, n)).then_some(circle)
    });
    let waypoints =
        path.iter().enumerate().filter(|(i, _)| (i + 1) % 5 == 0 || i + 1 == path.len()).map(|(_, p)| *p).collect();
    Ok(Plan {
        waypoints,
        heading_rad: to,
        cov_after,
        time_to_fix_s,
        time_to_fix_holding_s,
        value,
        tried: HEADINGS,
        refused,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> Limits {
        Limits { speed_mps: 10.0, turn_radius_m: 20.0, geofence: Vec::new(), keep_out: Vec::new() }
    }

    /// A cloud stretched along the line of sight (range unknown, bearing known): the
    /// planner turns across the line, not along it, under both criteria.
    #[test]
    fn a_range_unknown_cloud_sends_the_vehicle_across_the_line() {
        // The tag due north, 300–700 m away; the vehicle heading north at the origin.
        let samples: Vec<(f64, f64)> = (0..400).map(|k| ((k % 7) as f64 - 3.0, 300.0 + k as f64)).collect();
        let cov = [[4.0, 0.0], [0.0, 400f64.powi(2) / 12.0]];
        for c in [Criterion::Fisher, Criterion::Entropy] {
            let input = PlanInput {
                samples: &samples,
                cov,
                at: (0.0, 0.0, 0.0),
                info_per_s: 1.0 / 2f64.to_radians().powi(2),
                offset_sd_rad: Some(3f64.to_radians()),
                limits: limits(),
                leg_s: 15.0,
                target_m: 20.0,
            };
            let p = plan(&input, c).unwrap();
            let across = (p.heading_rad.sin()).abs();
            assert!(across > 0.7, "{c:?}: heading {:.0}°", p.heading_rad.to_degrees());
            let (a, b) = (major95(&input.cov), major95(&p.cov_after));
            assert!(b < a, "{c:?}: {b} against {a}");
            let fix = p.time_to_fix_s.unwrap();
            let hold = p.time_to_fix_holding_s.map_or(f64::INFINITY, |t| t);
            assert!(fix < hold, "{c:?}: {fix} s planned against {hold} s holding north");
        }
    }

    /// The fence: no waypoint outside it; the vehicle outside it, an empty cloud, or a
    /// negative speed: clear errors.
    #[test]
    fn the_fence_is_kept_and_bad_input_refused() {
        let samples = vec![(0.0, 500.0), (5.0, 520.0), (-5.0, 480.0)];
        let fence = vec![(-30.0, -30.0), (30.0, -30.0), (30.0, 1000.0), (-30.0, 1000.0)];
        let mut l = limits();
        l.geofence = fence.clone();
        let input = PlanInput {
            samples: &samples,
            cov: [[100.0, 0.0], [0.0, 10_000.0]],
            at: (0.0, 0.0, 0.0),
            info_per_s: 100.0,
            offset_sd_rad: None,
            limits: l.clone(),
            leg_s: 15.0,
            target_m: 20.0,
        };
        let p = plan(&input, Criterion::Fisher).unwrap();
        assert!(p.waypoints.iter().all(|&(_, e, n)| inside(&fence, e, n)));
        assert!(p.refused > 0);
        let outside = PlanInput { at: (100.0, 0.0, 0.0), ..input.clone() };
        assert!(plan(&outside, Criterion::Fisher).unwrap_err().to_string().contains("outside the geofence"));
        let empty = PlanInput { samples: &[], ..input.clone() };
        assert!(plan(&empty, Criterion::Fisher).unwrap_err().to_string().contains("empty cloud"));
        let slow = PlanInput { limits: Limits { speed_mps: -1.0, ..l }, ..input };
        assert!(plan(&slow, Criterion::Fisher).is_err());
    }

    #[test]
    fn legs_turn_no_tighter_than_the_radius() {
        let p = leg_path((0.0, 0.0, 0.0), std::f64::consts::PI, 10.0, 50.0, 60.0);
        // Half a circle of radius 50 m takes π·50/10 = 15.7 s and ends 100 m east.
        let at = p.iter().find(|q| q.0 >= 15.5).unwrap();
        assert!((at.1 - 100.0).abs() < 3.0 && at.2.abs() < 3.0, "{at:?}");
        assert!(inside(&[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)], 0.5, 0.5));
        assert!(!inside(&[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)], 1.5, 0.5));
    }
}
