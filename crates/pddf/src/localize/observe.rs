//! From bearings and poses to observation windows: every bearing used, none counted twice.
//!
//! Each bearing is placed at the platform's pose at its own timestamp and turned into a
//! world azimuth `z = heading + bearing` (radians clockwise from true north; the array's
//! heading offset is the localizer's to estimate). Consecutive bearings are pooled into
//! a window while the platform moves less than `window_max_move_m` and the window spans
//! less than `window_max_s`: over so short a baseline every bearing sees the tag from the
//! same place, so the window's robust mean carries all their information (for white
//! errors the mean of `n` bearings of σ has σ/√n) at a fraction of the filter's cost.
//!
//! Within a window each bearing weighs `1/σᵢ²`, σᵢ from its `sigma_deg` or, without it,
//! from its confidence ([`sigma_from_confidence`]); bearings below `min_confidence` are
//! dropped (docs/reference.md: 0.5 is the line between use and don't; the default keeps weaker
//! ones, which their weight already discounts). The mean is re-weighted by each row's
//! probability of being the tag's rather than noise (EM on a mixture of the row's own
//! error, scaled to the window's scatter, and a uniform), so neither a stray bearing nor
//! the noise rows of another tool between a pulsed tag's pulses can pull it, and its σ
//! is the larger of the sandwich (empirical) and the model variance. A window whose
//! bearings are uniform (Rayleigh test) carries no direction and is dropped.

use crate::angle::wrap_pi;
use crate::bearing::BearingRecord;
use crate::doa::confidence::sigma_from_confidence;
use crate::gps::PoseTrack;
use serde::{Deserialize, Serialize};

/// How bearings are pooled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct WindowOptions {
    /// Longest window, s.
    pub window_max_s: f64,
    /// Farthest the platform may move within a window, m.
    pub window_max_move_m: f64,
    /// Bearings below this confidence are not used.
    pub min_confidence: f64,
    /// Smallest σ credited to one bearing, degrees.
    pub min_sigma_deg: f64,
    /// Pool at all (false: one window per bearing, as the paper preset does after its own
    /// down-sampling).
    pub pool: bool,
}

impl Default for WindowOptions {
    fn default() -> Self {
        WindowOptions { window_max_s: 1.0, window_max_move_m: 1.0, min_confidence: 0.2, min_sigma_deg: 0.5, pool: true }
    }
}

/// One observation: a pooled bearing from one place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Centre time (weighted), UNIX µs.
    pub t_us: i64,
    /// Platform east, m.
    pub east_m: f64,
    /// Platform north, m.
    pub north_m: f64,
    /// World azimuth of the tag with zero heading offset, radians, `(-π, π]`.
    pub z_rad: f64,
    /// 1-σ of `z_rad` from the bearings' own scatter and predicted errors, radians.
    pub sigma_rad: f64,
    /// Bearings pooled.
    pub n: u32,
    /// Mean confidence of the pooled bearings.
    pub confidence: f64,
    /// Which platform or station took it (0 for a run of one): windows of one platform
    /// share a heading offset and are pooled together in the filter's history
    /// ([`super::platforms`]).
    pub platform: u16,
}

/// What pooling saw.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WindowStats {
    /// Bearings read.
    pub bearings: usize,
    /// Bearings used in a window.
    pub used: usize,
    /// Bearings without a pose (outside the track, or in a GPS gap).
    pub no_pose: usize,
    /// Bearings below the confidence threshold.
    pub low_confidence: usize,
    /// Windows dropped because their bearings had no common direction.
    pub uniform_windows: usize,
}

/// Pools `bearings` (in time order) into windows along `poses`.
pub fn build_windows(
    bearings: &[BearingRecord],
    poses: &PoseTrack,
    opts: &WindowOptions,
) -> (Vec<Window>, WindowStats) {
    let (out, stats, _) = pool_windows(bearings, poses, opts, true);
    (out, stats)
}

/// [`build_windows`] for a stream that goes on: with `close_last` false the last window,
/// which later bearings may still join, is left open and not returned. Also returns how
/// many leading bearings the returned windows are final for (all of them when
/// `close_last`): the rest are to be pooled again with the bearings that follow, so a
/// stream cut anywhere gives the windows the whole would.
pub fn pool_windows(
    bearings: &[BearingRecord],
    poses: &PoseTrack,
    opts: &WindowOptions,
    close_last: bool,
) -> (Vec<Window>, WindowStats, usize) {
    let mut stats = WindowStats { bearings: bearings.len(), ..Default::default() };
    let mut out = Vec::new();
    let mut acc = Pool::default();
    let mut open_from = 0;
    let max_us = (opts.window_max_s * 1e6) as i64;
    for (i, b) in bearings.iter().enumerate() {
        let Some(p) = poses.pose_at(b.timestamp_us) else {
            stats.no_pose += 1;
            acc.flush(&mut out, &mut stats);
            continue;
        };
        if b.confidence < opts.min_confidence {
            stats.low_confidence += 1;
            continue;
        }
        let sigma_deg = b.sigma_deg.unwrap_or_else(|| sigma_from_confidence(b.confidence)).max(opts.min_sigma_deg);
        // A tilted array's bearing is a ray from a displaced start, its noise scaled
        // (gps::attitude); a level array's starts at the platform.
        let (re, rn, z, scale) = p.ray(b.bearing_deg.to_radians());
        let sigma = (sigma_deg.to_radians() * scale).min(std::f64::consts::PI);
        if let Some(&(t0, e0, n0)) = acc.start.as_ref() {
            let moved = (re - e0).hypot(rn - n0);
            if !opts.pool || b.timestamp_us - t0 >= max_us || moved >= opts.window_max_move_m {
                acc.flush(&mut out, &mut stats);
            }
        }
        if acc.start.is_none() {
            acc.start = Some((b.timestamp_us, re, rn));
            open_from = i;
        }
        acc.push(b.timestamp_us, re, rn, wrap_pi(z), sigma, b.confidence);
        stats.used += 1;
    }
    if close_last || acc.start.is_none() {
        acc.flush(&mut out, &mut stats);
        return (out, stats, bearings.len());
    }
    (out, stats, open_from)
}

#[derive(Default)]
struct Pool {
    start: Option<(i64, f64, f64)>,
    t: Vec<i64>,
    e: Vec<f64>,
    n: Vec<f64>,
    z: Vec<f64>,
    s: Vec<f64>,
    c: Vec<f64>,
}

impl Pool {
    fn push(&mut self, t: i64, e: f64, n: f64, z: f64, s: f64, c: f64) {
        self.t.push(t);
        self.e.push(e);
        self.n.push(n);
        self.z.push(z);
        self.s.push(s);
        self.c.push(c);
    }

    fn flush(&mut self, out: &mut Vec<Window>, stats: &mut WindowStats) {
        if !self.t.is_empty() {
            match pooled(&self.t, &self.e, &self.n, &self.z, &self.s, &self.c) {
                Some(w) => out.push(w),
                None => stats.uniform_windows += 1,
            }
        }
        self.start = None;
        self.t.clear();
        self.e.clear();
        self.n.clear();
        self.z.clear();
        self.s.clear();
        self.c.clear();
    }
}

/// The bearings pooled in the array's own frame over bins of about `bin_s` seconds of
/// their own clock, each bin a bearing of its own (its weighted centre time, its robust
/// mean relative bearing, its pooled σ and mean confidence), in time order (the bearings
/// must be). For what moves the bearings in time against the track (a clock offset being
/// searched): windows pooled after the pose is looked up would change their boundaries
/// with every shift. A bin whose bearings are uniform gives none; the caller chooses
/// which bearings to give (by confidence, say).
///
/// The bins are 0.75–1.25 `bin_s` long, in a golden-ratio sequence, not all alike:
/// the pose between two fixes is interpolated, and its noise is smaller between fixes
/// than at one, so bins as regular as the fixes (0.2 s against 10 Hz fixes) would sit
/// all at once at fixes or between them as the shift is tried, and the cost would swing
/// with the fixes' period (by more than the offset's own curvature over half a second,
/// on a figure-8 at 10 Hz). Irregular bins meet the fixes at every phase.
pub fn pool_in_array_frame(bearings: &[BearingRecord], bin_s: f64, min_sigma_deg: f64) -> Vec<BearingRecord> {
    let bin_us = ((bin_s * 1e6) as i64).max(1);
    let width = |k: u64| {
        let phi = (k as f64 * 0.618_033_988_749_894_9).fract();
        ((0.75 + 0.5 * phi) * bin_us as f64).round().max(1.0) as i64
    };
    let (mut acc, mut pooled, mut stats) = (Pool::default(), Vec::new(), WindowStats::default());
    let (mut k, mut end) = (0u64, i64::MIN);
    for b in bearings {
        if b.timestamp_us >= end {
            acc.flush(&mut pooled, &mut stats);
            // The next bin: where this one ends, or from this bearing after a gap.
            let start = if end != i64::MIN && b.timestamp_us - end < bin_us { end } else { b.timestamp_us };
            k += 1;
            end = start + width(k);
            while b.timestamp_us >= end {
                k += 1;
                end += width(k);
            }
        }
        let sigma_deg = b.sigma_deg.unwrap_or_else(|| sigma_from_confidence(b.confidence)).max(min_sigma_deg);
        acc.start.get_or_insert((b.timestamp_us, 0.0, 0.0));
        let sigma = sigma_deg.to_radians().min(std::f64::consts::PI);
        acc.push(b.timestamp_us, 0.0, 0.0, wrap_pi(b.bearing_deg.to_radians()), sigma, b.confidence);
    }
    acc.flush(&mut pooled, &mut stats);
    pooled
        .into_iter()
        .map(|w| BearingRecord {
            timestamp_us: w.t_us,
            bearing_deg: w.z_rad.to_degrees().rem_euclid(360.0),
            confidence: w.confidence,
            sigma_deg: Some(w.sigma_rad.to_degrees()),
            tag_hz: None,
            snr_db: None,
        })
        .collect()
}

#[cfg(test)]
impl Window {
    /// A test window at (`east_m`, `north_m`) seeing the world azimuth `z_rad` with σ
    /// `sigma_rad`: at time 0, one bearing, full confidence, platform 0.
    pub(crate) fn at(east_m: f64, north_m: f64, z_rad: f64, sigma_rad: f64) -> Window {
        Window { t_us: 0, east_m, north_m, z_rad, sigma_rad, n: 1, confidence: 1.0, platform: 0 }
    }
}

/// Robust weighted circular mean of one window; `None` when the bearings are uniform.
fn pooled(t: &[i64], e: &[f64], n: &[f64], z: &[f64], s: &[f64], c: &[f64]) -> Option<Window> {
    let k = z.len();
    let w: Vec<f64> = s.iter().map(|s| 1.0 / (s * s)).collect();
    let mean_dir = |v: &dyn Fn(usize) -> f64| {
        let (mut ss, mut cc) = (0.0, 0.0);
        for i in 0..k {
            ss += v(i) * z[i].sin();
            cc += v(i) * z[i].cos();
        }
        (ss.atan2(cc), ss.hypot(cc))
    };
    if k >= 10 {
        // Rayleigh test on the information-weighted directions, with the weights' effective
        // count: n_eff·R̄_w² > 3 keeps p < 0.05. (Unweighted, a window holding one pulse of
        // a pulsed tag among a hundred noise rows reads as uniform and is lost.)
        let (_, r) = mean_dir(&|i| w[i]);
        let (sw, sw2) = w.iter().fold((0.0, 0.0), |(a, b), &x| (a + x, b + x * x));
        let (rbar, n_eff) = (r / sw, sw * sw / sw2);
        if n_eff * rbar * rbar <= 3.0 {
            return None;
        }
    }
    let (mut m, _) = mean_dir(&|i| w[i]);
    // Each row is the tag's (a von Mises-like error of its own σ, times a common scale)
    // or noise (uniform on the circle): EM on that two-part mixture gives each row its
    // probability of being the tag's, `h`. Rows far out in the tails get none, where a
    // Huber weight would still give them 2/u; so the noise rows between a pulsed tag's
    // pulses, even at confidence 0.1–0.3, stop pulling the window's mean.
    let mut h = vec![1.0; k];
    if k >= 3 {
        let mut share = 0.5f64;
        for _ in 0..4 {
            // The scale from the rows' information-weighted median of u² (the tag's rows
            // carry nearly all the information, so noise rows cannot inflate it).
            let mut u2: Vec<(f64, f64)> = (0..k).map(|i| ((wrap_pi(z[i] - m) / s[i]).powi(2), w[i] * h[i])).collect();
            u2.sort_by(|a, b| a.0.total_cmp(&b.0));
            let half = u2.iter().map(|x| x.1).sum::<f64>() / 2.0;
            let (mut acc, mut med) = (0.0, u2[k / 2].0);
            for &(u, wt) in &u2 {
                acc += wt;
                if acc >= half {
                    med = u;
                    break;
                }
            }
            let scale = (med / 0.455).sqrt().max(1.0);
            let noise = (1.0 - share).max(1e-6) / std::f64::consts::TAU;
            for i in 0..k {
                let sd = s[i] * scale;
                let u = wrap_pi(z[i] - m) / sd;
                let tag = share * (-0.5 * u * u).exp() / (sd * (std::f64::consts::TAU).sqrt());
                h[i] = tag / (tag + noise);
            }
            share = (h.iter().sum::<f64>() / k as f64).clamp(0.01, 0.999);
            m = mean_dir(&|i| w[i] * h[i]).0;
        }
    }
    let (mut sv, mut svr2, mut tw, mut ew, mut nw) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..k {
        let v = w[i] * h[i];
        let r = wrap_pi(z[i] - m);
        sv += v;
        svr2 += v * v * r * r;
        tw += v * (t[i] - t[0]) as f64;
        ew += v * e[i];
        nw += v * n[i];
    }
    let model_var = 1.0 / w.iter().sum::<f64>();
    let var = if k >= 5 { (svr2 / (sv * sv) * k as f64 / (k - 1) as f64).max(model_var) } else { model_var };
    Some(Window {
        t_us: t[0] + (tw / sv).round() as i64,
        east_m: ew / sv,
        north_m: nw / sv,
        z_rad: m,
        sigma_rad: var.sqrt(),
        n: k as u32,
        confidence: c.iter().sum::<f64>() / k as f64,
        platform: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gps::{Fix, Track, TrackOptions};
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Distribution, Normal};

    fn still_track() -> PoseTrack {
        let mut t = Track::default();
        for i in 0..=20 {
            t.fixes.push(Fix {
                timestamp_us: i * 1_000_000,
                lat_deg: 52.0 + 1e-5 * i as f64,
                lon_deg: 5.0,
                alt_m: None,
            });
        }
        PoseTrack::new(&t, &TrackOptions::default(), "t").unwrap()
    }

    /// Pooled in the array's frame over 0.2 s bins of their own clock: one bearing per
    /// bin, near the truth with σ/√n, across 0°/360°.
    #[test]
    fn pooling_in_the_array_frame_keeps_every_bearing_and_its_time() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(9);
        let noise = Normal::new(0.0, 5.0).unwrap();
        let bs: Vec<BearingRecord> = (0..1000)
            .map(|i| BearingRecord {
                timestamp_us: 1_000_000_000 + 10_000 * i as i64,
                bearing_deg: (358.0f64 + noise.sample(&mut rng)).rem_euclid(360.0),
                confidence: if i % 10 == 3 { 0.1 } else { 0.9 },
                sigma_deg: Some(5.0),
                tag_hz: None,
                snr_db: None,
            })
            .collect();
        let confident: Vec<BearingRecord> = bs.into_iter().filter(|b| b.confidence >= 0.5).collect();
        let p = pool_in_array_frame(&confident, 0.2, 0.5);
        // Bins of 0.15–0.25 s over 10 s: 40 to 67 of them, 46 to 54 with their mean 0.2 s.
        assert!((46..=54).contains(&p.len()), "{} bins", p.len());
        let gaps: Vec<i64> = p.windows(2).map(|w| w[1].timestamp_us - w[0].timestamp_us).collect();
        assert!(gaps.iter().all(|&g| (100_000..=300_000).contains(&g)), "{gaps:?}");
        // Not all alike: irregular against the fixes.
        assert!(gaps.iter().max().unwrap() - gaps.iter().min().unwrap() >= 50_000, "{gaps:?}");
        for r in &p {
            // 13 to 23 of each bin's 15 to 25 rows (the caller left the low-confidence
            // ones out).
            let s = r.sigma_deg.unwrap();
            assert!((5.0 / 23f64.sqrt() * 0.8..5.0 / 13f64.sqrt() * 1.6).contains(&s), "{r:?}");
            assert!(crate::angle::diff_deg(r.bearing_deg, 358.0).abs() < 4.0 * s, "{r:?}");
        }
    }

    #[test]
    fn pooled_mean_has_sigma_over_root_n_and_shrugs_off_outliers() {
        let pt = still_track();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(5);
        let noise = Normal::new(0.0, 5.0).unwrap();
        let mut bs = Vec::new();
        for i in 0..3300 {
            let t = 3000 * i as i64 + 1;
            // 1.1 m/s north: heading 0°, so the world azimuth is the bearing; 5 % outliers.
            let b =
                if rng.random::<f64>() < 0.05 { rng.random_range(0.0..360.0) } else { 30.0 + noise.sample(&mut rng) };
            bs.push(BearingRecord {
                timestamp_us: t,
                bearing_deg: b,
                confidence: 0.9,
                sigma_deg: Some(5.0),
                tag_hz: None,
                snr_db: None,
            });
        }
        let (w, st) = build_windows(&bs, &pt, &WindowOptions::default());
        assert_eq!(st.used, 3300);
        // 1.1 m/s and 1 m windows: about 0.9 s, ~300 bearings each.
        assert!((9..=13).contains(&w.len()), "{}", w.len());
        for win in &w {
            let err = wrap_pi(win.z_rad - 30f64.to_radians()).to_degrees();
            let sd = win.sigma_rad.to_degrees();
            assert!((0.2..0.5).contains(&sd), "σ {sd}");
            assert!(err.abs() < 4.0 * sd, "err {err} σ {sd}");
        }
    }

    #[test]
    fn noise_only_windows_are_dropped_and_gaps_counted() {
        let pt = still_track();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(6);
        let bs: Vec<_> = (0..2000)
            .map(|i| BearingRecord {
                timestamp_us: 15_000 * i as i64,
                bearing_deg: rng.random_range(0.0..360.0),
                confidence: 0.6,
                sigma_deg: None,
                tag_hz: None,
                snr_db: None,
            })
            .collect();
        let (w, st) = build_windows(&bs, &pt, &WindowOptions::default());
        assert!(w.len() <= 2, "{} windows from noise", w.len());
        assert!(st.uniform_windows >= 15);
        assert!(st.no_pose > 0, "bearings past the track's end have no pose");
    }
}
