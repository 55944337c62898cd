//! The course over ground: the platform's heading where the track has none, from the
//! fixes ([`course_over_ground`]: a least-squares velocity over `cog_window_s` about each
//! fix, or along the path through fixes further apart, widened along a straight leg) or
//! from the receiver's own courses ([`receiver_course`]); and the fixes' white noise
//! ([`fix_noise_m`]) that sizes those velocities. [`super::pose::PoseTrack`] turns these
//! into headings at any time (the module's comment there says how they are used).

use super::pose::TrackOptions;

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
    // windows fill ([`super::pose::PoseTrack::settled_until_us`]), and a long one's is its whole noise.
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
/// between each two, as [`super::pose::PoseTrack::pose_at`] interpolates it) over `t` ± `half_us`, cut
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
