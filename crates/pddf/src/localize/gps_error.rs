//! The platform's own position error in the tag's covariance.
//!
//! A GPS fix is off by metres, and the error drifts over minutes: every bearing of a
//! stretch is taken from a place that is off by about the same amount, and the tag
//! estimate inherits it. The bearings' scatter cannot show it (a shifted platform gives
//! bearings that fit a shifted tag just as well), so it is added to the covariance from
//! the receiver's error model, propagated through the estimator.
//!
//! Model: per axis, east and north independent, a Gauss–Markov error of 1-σ
//! `correlated_sd_m` and time constant `correlated_s` (covariance `σ²·e^(−|Δt|/τ)`), plus
//! the fixes' white noise `white_sd_m`. Only the slow part is added: the white part
//! moves each bearing on its own, and the bearings' learned noise model holds it already.
//! Each platform's error is its own.
//!
//! What is added: the slow error's mean over the survey, weighted by the windows'
//! information ([`gps_steps`], [`apply_gps`]). A shift common to every window moves the tag by
//! exactly itself, whatever the geometry, and leaves every residual as it was; what the
//! error does beyond its mean shows in the residuals, which the noise model learns from.

use super::NoiseModel;
use super::linalg::{add_bearing_info, close_heading, inv3};
use super::observe::Window;
use crate::gps::PoseTrack;

/// The 1-σ per axis of a consumer receiver's error where the track states none, m: HDOP
/// 1 at [`crate::gps::CONSUMER_UERE_M`] (u-blox's 2.5 m CEP).
pub const DEFAULT_SD_M: f64 = 2.12;
/// Its time constant, s: the slow part of a code receiver's error (multipath, the
/// ionosphere, the satellites' geometry) decorrelates over minutes.
pub const DEFAULT_CORRELATION_S: f64 = 120.0;

/// How the platform's position error is modelled (the `--gps-sd`, `--gps-correlation`
/// options).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsConfig {
    /// The receiver's 1-σ per axis, m: `None` for the track's own statement (NMEA GST or
    /// HDOP, GPX hdop) or else [`DEFAULT_SD_M`]; 0 leaves the platform's error out.
    pub sd_m: Option<f64>,
    /// The time constant of its slow part, s.
    pub correlation_s: f64,
}

impl Default for GpsConfig {
    fn default() -> Self {
        GpsConfig { sd_m: None, correlation_s: DEFAULT_CORRELATION_S }
    }
}

/// The error model of one run's platform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsErrorModel {
    /// The slow part's 1-σ per axis, m.
    pub correlated_sd_m: f64,
    /// Its time constant, s.
    pub correlated_s: f64,
    /// The fixes' white noise per axis, m.
    pub white_sd_m: f64,
    /// The fix interval it is correlated over, s.
    pub white_s: f64,
}

impl GpsErrorModel {
    /// The model for a receiver of total 1-σ `total_sd_m` per axis whose fixes show
    /// `white_sd_m` of white noise (`fix_noise_m`) `fix_interval_s` apart: the white part
    /// as measured (never more than the total), the rest slow, with time constant `tau_s`.
    pub fn split(total_sd_m: f64, white_sd_m: f64, fix_interval_s: f64, tau_s: f64) -> Self {
        let white = white_sd_m.clamp(0.0, total_sd_m.max(0.0));
        GpsErrorModel {
            correlated_sd_m: (total_sd_m * total_sd_m - white * white).max(0.0).sqrt(),
            correlated_s: tau_s.max(1e-3),
            white_sd_m: white,
            white_s: fix_interval_s.max(1e-3),
        }
    }

    /// No error at all.
    pub fn none() -> Self {
        GpsErrorModel { correlated_sd_m: 0.0, correlated_s: 1.0, white_sd_m: 0.0, white_s: 1.0 }
    }

    /// Whether it adds anything (only the slow part is added).
    pub fn is_none(&self) -> bool {
        self.correlated_sd_m <= 0.0
    }
}

/// The model of a run: the receiver's 1-σ from `cfg`, else the track's own statement over
/// the bearings' span `span_us`, else [`DEFAULT_SD_M`]; its
/// white part the fixes' own noise there, the rest slow with `cfg`'s time constant. The
/// second value says where the 1-σ came from.
pub fn model_for(poses: &PoseTrack, cfg: &GpsConfig, span_us: (i64, i64)) -> (GpsErrorModel, &'static str) {
    // Only the fixes within the span: a growing track gives the same model once it
    // covers the span, whatever lies beyond.
    let near = span_us;
    let (total, from) = match (cfg.sd_m, poses.stated_sd_m(near)) {
        (Some(sd), _) => (sd.max(0.0), "--gps-sd"),
        (None, Some(sd)) => (sd, "the track's own accuracy"),
        (None, None) => (DEFAULT_SD_M, "a consumer receiver's (the track states none)"),
    };
    if total <= 0.0 {
        return (GpsErrorModel::none(), from);
    }
    let (white, interval) = poses.fix_noise_within(near);
    (GpsErrorModel::split(total, white, interval, cfg.correlation_s), from)
}

/// After each window of a run (time order), what [`apply_gps`] needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsStep {
    /// The window's time, UNIX µs.
    pub t_us: i64,
    /// The variance per axis the slow error's weighted mean gives the tag, m².
    pub var_m2: f64,
    /// The (E, N) covariance of the windows so far from their own σ and the noise floor
    /// alone (untempered), m²: the part of a reported covariance that no slow error
    /// is in.
    pub white_en: [[f64; 2]; 2],
}

/// What the platforms' slow position error gives the estimate, after each window of
/// `windows` (time order): [`GpsStep`]. Each window weighs as the fit weighs it: its
/// information `λ·|gᵢ|²/s²` about the tag (`gᵢ` the bearing's gradient in the tag's
/// position at `at` = (E, N, b), `s` its σ with the noise floor, `λ` the tempering);
/// `offset_sd_rad` is the heading offset's prior where it is estimated.
///
/// The variance: a shift common to every window moves the tag by exactly itself and
/// leaves every residual as it was, so the slow error's mean over the survey, weighted by
/// the windows' information, is what the tag inherits (`σ²·ΣᵢΣⱼ wᵢwⱼe^(−|tᵢ−tⱼ|/τ) /
/// (Σw)²` per axis, in one pass: `Fᵢ = e^(−Δt/τ)Fᵢ₋₁ + wᵢ`). Independent platforms
/// combine by their shares of the information.
pub fn gps_steps(
    windows: &[Window],
    noise: &NoiseModel,
    at: [f64; 3],
    offset_sd_rad: Option<f64>,
    model: &GpsErrorModel,
) -> Vec<GpsStep> {
    let (sd, tau) = (model.correlated_sd_m, model.correlated_s);
    // Per platform: Σw, ΣΣ wᵢwⱼρᵢⱼ, the running F and the last window's time.
    let mut state: Vec<(f64, f64, f64, i64)> = Vec::new();
    let mut h = [[0.0; 3]; 3];
    close_heading(&mut h, offset_sd_rad);
    let mut out = Vec::with_capacity(windows.len());
    for w in windows {
        let (de, dn) = (at[0] - w.east_m, at[1] - w.north_m);
        let d2 = (de * de + dn * dn).max(1e-6);
        let s2 = w.sigma_rad.hypot(noise.floor_rad).powi(2);
        add_bearing_info(&mut h, [at[0], at[1]], w.east_m, w.north_m, 1.0 / s2);
        if offset_sd_rad.is_none() {
            close_heading(&mut h, None);
        }
        let wt = noise.temper / (s2 * d2);
        let p = w.platform as usize;
        if state.len() <= p {
            state.resize(p + 1, (0.0, 0.0, 0.0, i64::MIN));
        }
        let (sw, ss, f, last) = &mut state[p];
        let decay = if *last == i64::MIN { 0.0 } else { (-((w.t_us - *last).abs() as f64) * 1e-6 / tau).exp() };
        *f = decay * *f + wt;
        *ss += 2.0 * wt * *f - wt * wt;
        *sw += wt;
        *last = w.t_us;
        let total: f64 = state.iter().map(|s| s.0).sum();
        let var_m2 = if total > 0.0 { state.iter().map(|s| s.1).sum::<f64>() / (total * total) * sd * sd } else { 0.0 };
        let white_en =
            inv3(&h).map_or([[f64::INFINITY, 0.0], [0.0, f64::INFINITY]], |c| [[c[0][0], c[0][1]], [c[1][0], c[1][1]]]);
        out.push(GpsStep { t_us: w.t_us, var_m2, white_en });
    }
    out
}

/// A reported covariance `cov` (the estimator's, widened by the region's sandwich and the
/// model not chosen) with the slow GPS error of `step` in it.
///
/// The sandwich already measures slow errors from the residuals, the GPS's among them,
/// as far as the survey shows them: what `cov` holds beyond the windows' own
/// `step.white_en` is that measured excess. The slow error's variance stands in where
/// the survey cannot show it (a shift common to every window, a drift slower than the
/// survey). So the excess is raised to at least `var_m2` in every direction (its
/// eigenvalues, each the larger of the two), not added to it: added, the GPS error was
/// counted twice, and the ellipses of 300–600 s surveys with 2–3 m of GPS error were 1.25–
/// 1.4 times too large (coverage 96–100 %); left out, 0.8–0.93 times and 72–86 %.
pub fn apply_gps(cov: [[f64; 2]; 2], step: &GpsStep) -> [[f64; 2]; 2] {
    let v = step.var_m2;
    if v.is_nan() || v <= 0.0 {
        return cov;
    }
    // The excess over the windows' own; where that is not finite, or larger than the
    // reported covariance (a cloud the prior holds in, bearings that fix nothing), none.
    let w = step.white_en;
    let x = if w.iter().flatten().all(|c| c.is_finite()) {
        [[cov[0][0] - w[0][0], cov[0][1] - w[0][1]], [cov[1][0] - w[1][0], cov[1][1] - w[1][1]]]
    } else {
        [[0.0; 2]; 2]
    };
    // Eigen-decomposition of the symmetric 2×2 excess; each direction raised to `v`.
    let (a, b, c) = (x[0][0], 0.5 * (x[0][1] + x[1][0]), x[1][1]);
    let mid = 0.5 * (a + c);
    let r = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (l1, l2) = (mid + r, mid - r);
    let th = 0.5 * (2.0 * b).atan2(a - c);
    let (u, q) = ([th.cos(), th.sin()], [-th.sin(), th.cos()]);
    let (m1, m2) = ((v - l1.max(0.0)).max(0.0), (v - l2.max(0.0)).max(0.0));
    let mut out = cov;
    for i in 0..2 {
        for j in 0..2 {
            out[i][j] += m1 * u[i] * u[j] + m2 * q[i] * q[j];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(n: usize, tag: (f64, f64)) -> Vec<Window> {
        (0..n)
            .map(|k| {
                let a = k as f64 / n as f64 * std::f64::consts::TAU * 2.0;
                let (e, nn) = (60.0 * a.sin(), 60.0 * a.cos());
                Window {
                    t_us: k as i64 * 1_000_000,
                    east_m: e,
                    north_m: nn,
                    z_rad: (tag.0 - e).atan2(tag.1 - nn),
                    sigma_rad: 2f64.to_radians(),
                    n: 100,
                    confidence: 0.9,
                    platform: 0,
                }
            })
            .collect()
    }

    /// A constant error (τ far beyond the survey) moves the tag by itself: σ² per axis.
    /// A drifting one: its weighted mean's variance, against the double sum done by hand
    /// over the same weights, after every window.
    #[test]
    fn the_added_variance_is_the_weighted_mean_of_the_slow_error() {
        let ws = circle(300, (10.0, 20.0));
        let noise = NoiseModel { floor_rad: 0.0, temper: 0.3, outlier: 0.0 };
        let still = GpsErrorModel { correlated_sd_m: 2.0, correlated_s: 1e9, white_sd_m: 0.0, white_s: 1.0 };
        let c = gps_steps(&ws, &noise, [10.0, 20.0, 0.0], None, &still).last().unwrap().var_m2;
        assert!((c - 4.0).abs() < 1e-3, "{c}");
        let m = GpsErrorModel { correlated_sd_m: 2.0, correlated_s: 40.0, white_sd_m: 0.0, white_s: 1.0 };
        let got = gps_steps(&ws, &noise, [10.0, 20.0, 0.0], Some(0.1), &m);
        let w: Vec<f64> = ws
            .iter()
            .map(|x| {
                let d2 = (10.0 - x.east_m).powi(2) + (20.0 - x.north_m).powi(2);
                0.3 / (x.sigma_rad.powi(2) * d2)
            })
            .collect();
        for k in [0, 1, 17, 150, 299] {
            let (mut num, mut den) = (0.0, 0.0);
            for i in 0..=k {
                den += w[i];
                for j in 0..=k {
                    num += w[i] * w[j] * (-((i as f64 - j as f64).abs()) / 40.0).exp();
                }
            }
            let want = 4.0 * num / (den * den);
            assert!((got[k].var_m2 - want).abs() < 1e-9 * want.max(1.0), "window {k}: {} vs {want}", got[k].var_m2);
        }
        // Over 300 s at τ = 40 s the mean keeps about 2τ/T of the variance.
        let last = got.last().unwrap().var_m2;
        assert!((0.8..1.6).contains(&last) && last < 4.0, "{last}");
    }

    /// The excess over the windows' own covariance is raised to the slow error's variance
    /// in every direction, never lowered: a round excess below it becomes it, one above it
    /// stays, a long thin one keeps its length and gains width.
    #[test]
    fn the_excess_is_raised_to_the_slow_errors_variance() {
        let white_en = [[1.0, 0.0], [0.0, 1.0]];
        let step = GpsStep { t_us: 0, var_m2: 4.0, white_en };
        let close =
            |a: [[f64; 2]; 2], b: [[f64; 2]; 2]| (0..2).all(|i| (0..2).all(|j| (a[i][j] - b[i][j]).abs() < 1e-9));
        assert!(close(apply_gps([[2.0, 0.0], [0.0, 2.0]], &step), [[5.0, 0.0], [0.0, 5.0]]));
        assert!(close(apply_gps([[10.0, 0.0], [0.0, 10.0]], &step), [[10.0, 0.0], [0.0, 10.0]]));
        // Long along 45°: excess eigenvalues 20 and 0.
        let long = [[11.0, 10.0], [10.0, 11.0]];
        let got = apply_gps(long, &step);
        assert!(close(got, [[13.0, 8.0], [8.0, 13.0]]), "{got:?}");
        // No slow error: as it was.
        assert_eq!(apply_gps(long, &GpsStep { var_m2: 0.0, ..step }), long);
        // Windows that fix nothing (their own covariance beyond the reported one, or not
        // finite): the whole variance added.
        for w in [[[1e30, 0.0], [0.0, 1e30]], [[f64::INFINITY, 0.0], [0.0, 1.0]]] {
            let got = apply_gps([[2.0, 0.5], [0.5, 3.0]], &GpsStep { white_en: w, ..step });
            assert!(close(got, [[6.0, 0.5], [0.5, 7.0]]), "{got:?}");
        }
    }

    /// The model from a receiver's total and its fixes' white noise.
    #[test]
    fn the_slow_part_is_what_the_white_noise_leaves() {
        let m = GpsErrorModel::split(2.5, 1.5, 1.0, 120.0);
        assert!((m.correlated_sd_m - 2.0).abs() < 1e-12 && m.white_sd_m == 1.5);
        assert!(GpsErrorModel::split(1.0, 3.0, 1.0, 120.0).is_none());
        assert!(GpsErrorModel::none().is_none());
    }
}
