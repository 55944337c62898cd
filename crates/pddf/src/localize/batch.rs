//! The batch estimator: robust maximum likelihood over all windows, the noise model it
//! learns from its residuals, and the Cramér–Rao bound of the track's geometry.
//!
//! Parameters θ = (E, N, b): tag east and north (m) and the array heading offset (rad,
//! with a Gaussian prior of 1-σ `heading_offset_sd_rad`, which keeps it finite where the
//! geometry cannot tell it from a position shift). Each window's residual
//! `r = wrap(z + b − atan2(E − e, N − n))`, scaled by its total σ `s = √(σ² + floor²)`,
//! enters a Huber (`k = 1.5`) or Andrews (`k = 1.339`, redescending) loss — the
//! M-estimators of Lenth (1981) for telemetry fixes. The fit starts from the best cells
//! of a coarse grid over the search square and refines by damped Gauss–Newton with
//! iteratively reweighted least squares.
//!
//! Fisher information of the geometry, per window: `g gᵀ/s²` with
//! `g = ∂r/∂θ = (−(N−n)/d², (E−e)/d², 1)`; summed, multiplied by the tempering λ, plus
//! the prior on b. Its inverse is the Cramér–Rao bound on (E, N, b) for the noise model;
//! the batch covariance is the same matrix at the estimate.

use super::linalg::{add_bearing_info, close_heading, inv3};
use super::observe::Window;
use super::{CHI2_2DOF_95, NoiseModel};
use crate::angle::wrap_pi;

/// The robust loss.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Loss {
    /// Huber, k = 1.5: quadratic core, linear tails.
    #[default]
    Huber,
    /// Andrews' sine, k = 1.339: redescending, wild bearings get zero weight.
    Andrews,
}

/// Huber's tuning constant, in units of the scaled residual.
const HUBER_K: f64 = 1.5;
/// Andrews' sine tuning constant, likewise.
const ANDREWS_K: f64 = 1.339;

impl Loss {
    /// ρ(u).
    pub fn rho(self, u: f64) -> f64 {
        match self {
            Loss::Huber => {
                let k = HUBER_K;
                if u.abs() <= k { 0.5 * u * u } else { k * u.abs() - 0.5 * k * k }
            }
            Loss::Andrews => {
                let k = ANDREWS_K;
                if u.abs() <= std::f64::consts::PI * k { k * k * (1.0 - (u / k).cos()) } else { 2.0 * k * k }
            }
        }
    }

    /// ψ(u) = ρ′(u), the influence of a scaled residual.
    pub fn psi(self, u: f64) -> f64 {
        u * self.weight(u)
    }

    /// ψ′(u): how much a residual's window counts towards the estimator's curvature.
    pub fn dpsi(self, u: f64) -> f64 {
        match self {
            Loss::Huber => {
                if u.abs() <= HUBER_K {
                    1.0
                } else {
                    0.0
                }
            }
            Loss::Andrews => {
                let x = u / ANDREWS_K;
                if x.abs() <= std::f64::consts::PI { x.cos() } else { 0.0 }
            }
        }
    }

    /// IRLS weight ψ(u)/u.
    pub fn weight(self, u: f64) -> f64 {
        match self {
            Loss::Huber => {
                let k = HUBER_K;
                if u.abs() <= k { 1.0 } else { k / u.abs() }
            }
            Loss::Andrews => {
                let k = ANDREWS_K;
                let x = u / k;
                if x.abs() < 1e-8 {
                    1.0
                } else if x.abs() <= std::f64::consts::PI {
                    x.sin() / x
                } else {
                    0.0
                }
            }
        }
    }
}

/// Settings of the batch fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchConfig {
    /// The loss.
    pub loss: Loss,
    /// Fit the heading offset.
    pub heading_offset: bool,
    /// Prior 1-σ of the heading offset, radians.
    pub heading_offset_sd_rad: f64,
    /// Centre of the search square (east, north), m.
    pub center_en: (f64, f64),
    /// Side of the search square, m.
    pub size_m: f64,
}

impl Default for BatchConfig {
    fn default() -> Self {
        BatchConfig {
            loss: Loss::Huber,
            heading_offset: true,
            heading_offset_sd_rad: 10f64.to_radians(),
            center_en: (0.0, 0.0),
            size_m: 2000.0,
        }
    }
}

/// A batch fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchFit {
    /// Tag east, m.
    pub east_m: f64,
    /// Tag north, m.
    pub north_m: f64,
    /// Heading offset, radians.
    pub heading_offset_rad: f64,
    /// Covariance of (E, N, b) from the Fisher information at the fit.
    pub cov: [[f64; 3]; 3],
    /// Final robust cost.
    pub cost: f64,
    /// Gauss–Newton iterations of the winning start.
    pub iterations: u32,
}

impl BatchFit {
    /// The (E, N) block of the covariance.
    pub fn cov_en(&self) -> [[f64; 2]; 2] {
        [[self.cov[0][0], self.cov[0][1]], [self.cov[1][0], self.cov[1][1]]]
    }
}

fn total_sigma(w: &Window, noise: &NoiseModel) -> f64 {
    w.sigma_rad.hypot(noise.floor_rad)
}

pub(crate) fn residual(w: &Window, e: f64, n: f64, b: f64) -> f64 {
    wrap_pi(w.z_rad + b - (e - w.east_m).atan2(n - w.north_m))
}

/// Robust cost of θ (without the λ tempering, which scales it uniformly).
pub fn cost(windows: &[Window], noise: &NoiseModel, cfg: &BatchConfig, th: [f64; 3]) -> f64 {
    let mut c = 0.0;
    for w in windows {
        c += cfg.loss.rho(residual(w, th[0], th[1], th[2]) / total_sigma(w, noise));
    }
    c * noise.temper + prior_cost(cfg, th[2])
}

fn prior_cost(cfg: &BatchConfig, b: f64) -> f64 {
    if cfg.heading_offset { 0.5 * (b / cfg.heading_offset_sd_rad).powi(2) } else { 0.0 }
}

/// Fisher information of (E, N, b) at θ for the noise model (tempered, with the prior).
pub fn fisher(windows: &[Window], noise: &NoiseModel, cfg: &BatchConfig, th: [f64; 3]) -> [[f64; 3]; 3] {
    let mut j = [[0.0; 3]; 3];
    for w in windows {
        add_bearing_info(&mut j, [th[0], th[1]], w.east_m, w.north_m, noise.temper / total_sigma(w, noise).powi(2));
    }
    close_heading(&mut j, cfg.heading_offset.then_some(cfg.heading_offset_sd_rad));
    j
}

/// The Cramér–Rao bound on (E, N, b) at θ: the inverse Fisher information.
pub fn crlb(windows: &[Window], noise: &NoiseModel, cfg: &BatchConfig, th: [f64; 3]) -> Option<[[f64; 3]; 3]> {
    inv3(&fisher(windows, noise, cfg, th))
}

/// Robust ML fit over all windows; `None` with fewer than two windows.
pub fn fit(windows: &[Window], noise: &NoiseModel, cfg: &BatchConfig) -> Option<BatchFit> {
    if windows.len() < 2 {
        return None;
    }
    // Coarse grid over the search square, on a thinned set of windows for speed.
    let stride = windows.len().div_ceil(1500);
    let thin: Vec<Window> = windows.iter().step_by(stride).copied().collect();
    let k = 48usize;
    let cell = cfg.size_m / k as f64;
    let mut cells: Vec<(f64, [f64; 3])> = Vec::with_capacity(k * k);
    for i in 0..k {
        for j in 0..k {
            let th = [
                cfg.center_en.0 - cfg.size_m / 2.0 + cell * (i as f64 + 0.5),
                cfg.center_en.1 - cfg.size_m / 2.0 + cell * (j as f64 + 0.5),
                0.0,
            ];
            cells.push((cost(&thin, noise, cfg, th), th));
        }
    }
    cells.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best: Option<(f64, [f64; 3], u32)> = None;
    for &(_, start) in cells.iter().take(6) {
        let (th, c, it) = gauss_newton(windows, noise, cfg, start);
        if best.is_none_or(|b| c < b.0) {
            best = Some((c, th, it));
        }
    }
    let (c, th, it) = best?;
    let cov = inv3(&fisher(windows, noise, cfg, th))?;
    Some(BatchFit { east_m: th[0], north_m: th[1], heading_offset_rad: th[2], cov, cost: c, iterations: it })
}

fn gauss_newton(windows: &[Window], noise: &NoiseModel, cfg: &BatchConfig, start: [f64; 3]) -> ([f64; 3], f64, u32) {
    let mut th = start;
    let mut c = cost(windows, noise, cfg, th);
    let mut mu = 1e-3;
    let mut iters = 0;
    for it in 0..100 {
        iters = it + 1;
        let mut h = [[0.0; 3]; 3];
        let mut g = [0.0; 3];
        for w in windows {
            let (de, dn) = (th[0] - w.east_m, th[1] - w.north_m);
            let d2 = (de * de + dn * dn).max(1e-6);
            let s = total_sigma(w, noise);
            let r = residual(w, th[0], th[1], th[2]);
            let wt = cfg.loss.weight(r / s) / (s * s);
            let jr = [-dn / d2, de / d2, 1.0];
            for a in 0..3 {
                g[a] += wt * jr[a] * r;
                for b in 0..3 {
                    h[a][b] += wt * jr[a] * jr[b];
                }
            }
        }
        for a in 0..3 {
            g[a] *= noise.temper;
            for b in 0..3 {
                h[a][b] *= noise.temper;
            }
        }
        if cfg.heading_offset {
            g[2] += th[2] / cfg.heading_offset_sd_rad.powi(2);
            h[2][2] += 1.0 / cfg.heading_offset_sd_rad.powi(2);
        } else {
            h[2] = [0.0, 0.0, 1.0];
            h[0][2] = 0.0;
            h[1][2] = 0.0;
            g[2] = 0.0;
        }
        let mut improved = false;
        for _ in 0..20 {
            let mut hd = h;
            for (a, row) in hd.iter_mut().enumerate() {
                row[a] *= 1.0 + mu;
            }
            let Some(inv) = inv3(&hd) else { break };
            let step: Vec<f64> = (0..3).map(|a| -(0..3).map(|b| inv[a][b] * g[b]).sum::<f64>()).collect();
            let cand =
                [th[0] + step[0], th[1] + step[1], if cfg.heading_offset { wrap_pi(th[2] + step[2]) } else { 0.0 }];
            let cc = cost(windows, noise, cfg, cand);
            if cc <= c {
                let small = step[0].hypot(step[1]) < 1e-4 && step[2].abs() < 1e-7;
                th = cand;
                let dc = c - cc;
                c = cc;
                mu = (mu * 0.3).max(1e-9);
                improved = true;
                if small || dc < 1e-10 * (1.0 + c) {
                    return (th, c, iters);
                }
                break;
            }
            mu *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (th, c, iters)
}

/// The log Bayes factor of "the array has a heading offset" over "it has none", from
/// the two fits' Laplace evidences: `with` fitted by `cfg` (offset estimated, Gaussian
/// prior of 1-σ `cfg.heading_offset_sd_rad`), `without` by the same configuration with
/// the offset held at 0. With the tempered likelihood `λ·Σρ` scaled by the region's
/// widening `region` (the covariance the region reports is `region` times the model's, so
/// its likelihood is `1/region` as sharp):
///
/// `ln B = (L₁ − L₀)/region − ½ (b̂/σ_b)² + ½ ln(region · |F₀| / |F₁|) − ln σ_b`
///
/// where `L` is the fit's log likelihood (minus the tempered robust cost), `F₀` the 2×2
/// information about the position alone and `F₁` the 3×3 one with the prior. The last
/// two terms are the Occam factor: the prior's width over the posterior's. Where the
/// geometry cannot tell an offset from a position shift (a far tag, a straight pass), the
/// offset's posterior is barely narrower than its prior and the factor is near 1, so
/// the likelihood decides; where it is well determined, an offset near 0 costs more than
/// it buys. Positive: the offset earns its place.
pub fn offset_log_bayes(
    windows: &[Window],
    noise: &NoiseModel,
    cfg: &BatchConfig,
    with: &BatchFit,
    without: &BatchFit,
    region: f64,
) -> f64 {
    let none = BatchConfig { heading_offset: false, ..*cfg };
    let th1 = [with.east_m, with.north_m, with.heading_offset_rad];
    let th0 = [without.east_m, without.north_m, 0.0];
    let (c1, c0) = (cost(windows, noise, &none, th1), cost(windows, noise, &none, th0));
    let sd = cfg.heading_offset_sd_rad;
    let f1 = fisher(windows, noise, cfg, th1);
    let f0 = fisher(windows, noise, &none, th0);
    let det3 = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let (d1, d0) = (det3(&f1), f0[0][0] * f0[1][1] - f0[0][1] * f0[1][0]);
    if !(d1 > 0.0 && d0 > 0.0 && region > 0.0) {
        return f64::INFINITY;
    }
    (c0 - c1) / region - 0.5 * (with.heading_offset_rad / sd).powi(2) + 0.5 * (region * d0 / d1).ln() - sd.ln()
}

/// Learns the noise model from the residuals of a fit: the floor σ that makes the median
/// squared standardised residual that of a χ²₁ (0.455), and the tempering λ from the
/// sandwich inflation of the residuals across windows (`weights_inflation`), but never
/// below `ν/n` for the `ν` degrees of freedom of its blocks and the `n` windows. The
/// outlier share is kept from `base`.
///
/// The bound: blocks that the sandwich counts as `ν` independent terms hold, between
/// them, at least `ν` windows' worth of independent bearings. Tempering weighs every
/// window's contrast against the outlier floor as well as its curvature, so a λ below it
/// (a short run with a slow error: 90 s, eleven blocks, `ν` 3.6, `λn` 1.7) leaves the
/// tempered posterior most of its mass on that floor, over the whole search square,
/// where the bearings plainly cross at one point. The region is not narrowed by it
/// ([`region_widening`]).
pub fn learn_noise(windows: &[Window], th: [f64; 3], base: &NoiseModel, loss: Loss) -> NoiseModel {
    let n = windows.len();
    if n < 8 {
        return *base;
    }
    let r: Vec<f64> = windows.iter().map(|w| residual(w, th[0], th[1], th[2])).collect();
    let sr: Vec<(f64, f64)> = windows.iter().zip(&r).map(|(w, &r)| (w.sigma_rad, r)).collect();
    let floor = median_floor(&sr).max(base.floor_rad.min(0.25f64.to_radians()));
    let (f, nu) = weights_inflation(windows, &r, floor, th, loss);
    let temper = (1.0 / f).max(nu / n as f64).min(1.0);
    NoiseModel { floor_rad: floor, temper, outlier: base.outlier }
}

/// The sandwich inflation the windows' weights are learned from
/// ([`super::sandwich::sandwich_inflation`]), widened by the ratio of Hotelling's T²
/// 95 % point for its blocks' degrees of freedom to χ²₂'s (as a t interval widens a z
/// one: the inflation is itself estimated from them), and those degrees of freedom.
fn weights_inflation(windows: &[Window], r: &[f64], floor: f64, th: [f64; 3], loss: Loss) -> (f64, f64) {
    let (f, nu) = super::sandwich::sandwich_inflation(windows, r, floor, th, loss);
    (f * hotelling_widening(nu), nu)
}

/// How much wider than the tempered model's own covariance (`H⁻¹/λ`) the reported 95 %
/// region is to be: the larger of two inflations, over `1/λ`; never below 1, and 1 for
/// fewer than eight windows. The two:
/// - the weights' own inflation (`weights_inflation`), where λ was raised to its
///   bound ([`learn_noise`]);
/// - the [`super::sandwich::region_inflation`] `f` (ten blocks), its excess over 1
///   widened by Hotelling's ratio for its degrees of freedom. The model's own `H⁻¹` (the
///   windows' σ and the floor, from every window) is known far better than the excess
///   the blocks measure, so white windows (`f` about 1) are not widened.
pub fn region_widening(windows: &[Window], th: [f64; 3], noise: &NoiseModel, loss: Loss) -> f64 {
    if windows.len() < 8 || noise.temper <= 0.0 {
        return 1.0;
    }
    let r: Vec<f64> = windows.iter().map(|w| residual(w, th[0], th[1], th[2])).collect();
    // The weights' inflation counts only where the bound raised λ above `1/fw` (elsewhere
    // it is `1/λ` itself, up to the refit's small move, and widens nothing).
    let (fw, nu_w) = weights_inflation(windows, &r, noise.floor_rad, th, loss);
    let fw = if 1.0 / fw < nu_w / windows.len() as f64 { fw } else { 1.0 };
    let (f, nu) = super::sandwich::region_inflation(windows, &r, noise.floor_rad, th, loss);
    (fw.max(1.0 + (f - 1.0) * hotelling_widening(nu)) * noise.temper).max(1.0)
}

/// The floor σ (radians, 0–0.5) that, added in quadrature to each window's own σ, makes
/// the median squared standardised residual that of a χ²₁ (0.455); 0 when the windows'
/// own σ already explain it. `sr` holds each window's (σ, residual), radians; not empty.
pub fn median_floor(sr: &[(f64, f64)]) -> f64 {
    let n = sr.len();
    let mut u2 = vec![0.0; n];
    let mut med_u2 = |floor: f64| {
        for (u, (s, r)) in u2.iter_mut().zip(sr) {
            *u = r * r / (s * s + floor * floor);
        }
        u2.sort_by(f64::total_cmp);
        u2[n / 2]
    };
    if med_u2(0.0) <= 0.455 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0f64, 0.5f64);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if med_u2(mid) > 0.455 { lo = mid } else { hi = mid }
    }
    hi
}

/// `T²₀.₉₅(ν) / χ²₂,₀.₉₅` for a 2-D covariance estimated from `ν` independent terms:
/// `T² = ν·(0.05^(−2/(ν−1)) − 1)` (the F(2, ν−1) quantile in closed form), 1 for large ν.
pub fn hotelling_widening(nu: f64) -> f64 {
    if nu.is_nan() || nu <= 3.0 {
        return 2.0;
    }
    let t2 = nu * ((-2.0 * 0.05f64.ln() / (nu - 1.0)).exp() - 1.0);
    (t2 / CHI2_2DOF_95).clamp(1.0, 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    fn line_windows(sigma_deg: f64, seed: u64, bias_deg: f64) -> Vec<Window> {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        let g = Normal::new(0.0, sigma_deg.to_radians()).unwrap();
        // An L-shaped path past a tag at (50, 120).
        (0..300)
            .map(|k| {
                let (e, n) = if k < 150 { (k as f64, 0.0) } else { (150.0, (k - 150) as f64) };
                let az = (50.0 - e).atan2(120.0 - n);
                Window {
                    t_us: k * 1_000_000,
                    east_m: e,
                    north_m: n,
                    z_rad: wrap_pi(az - bias_deg.to_radians() + g.sample(&mut rng)),
                    sigma_rad: sigma_deg.to_radians(),
                    n: 300,
                    confidence: 0.9,
                    platform: 0,
                }
            })
            .collect()
    }

    #[test]
    fn batch_errors_match_the_bound_over_seeds() {
        let noise = NoiseModel { floor_rad: 0.0, temper: 1.0, outlier: 0.0 };
        let cfg = BatchConfig { size_m: 400.0, ..Default::default() };
        let (mut se2, mut bound2) = (0.0, 0.0);
        let runs = 40;
        for seed in 0..runs {
            let ws = line_windows(2.0, seed, 3.0);
            let f = fit(&ws, &noise, &cfg).unwrap();
            se2 += (f.east_m - 50.0).powi(2) + (f.north_m - 120.0).powi(2);
            let b = crlb(&ws, &noise, &cfg, [50.0, 120.0, 3f64.to_radians()]).unwrap();
            bound2 += b[0][0] + b[1][1];
        }
        let ratio = (se2 / bound2).sqrt();
        assert!((0.8..1.2).contains(&ratio), "RMS / CRLB = {ratio}");
    }

    #[test]
    fn learns_a_floor_and_correlation() {
        // Windows that claim 0.2° but scatter by 2°, in runs of 5 equal errors.
        let mut ws = line_windows(2.0, 7, 0.0);
        for k in 0..ws.len() {
            ws[k].sigma_rad = 0.2f64.to_radians();
            if k % 5 != 0 {
                ws[k].z_rad = ws[k - k % 5].z_rad - (ws[k - k % 5].east_m - ws[k].east_m) * 0.0;
            }
        }
        let noise = learn_noise(&ws, [50.0, 120.0, 0.0], &NoiseModel::default(), Loss::Huber);
        assert!(noise.floor_rad.to_degrees() > 1.0, "{noise:?}");
        assert!(noise.temper < 0.6, "{noise:?}");
        let white = learn_noise(&line_windows(2.0, 8, 0.0), [50.0, 120.0, 0.0], &NoiseModel::default(), Loss::Huber);
        // White windows keep their weight, less the widening for a spread estimated from
        // 18 blocks of 16 s (Hotelling: ×1.34 on the variance).
        assert!(white.temper > 0.65, "{white:?}");
    }

    /// Errors with heavy tails (a tenth of the windows scatter six times wider than they
    /// claim): Huber clips those, and the sandwich of that M-estimator (ψ in the scores,
    /// ψ′ in the curvature) still gives ellipses that hold the truth about 95 % of the time.
    #[test]
    fn sandwich_holds_with_heavy_tails() {
        let cfg = BatchConfig { size_m: 400.0, ..Default::default() };
        let (mut inside, mut pred, mut mse) = (0, 0.0, 0.0);
        let runs = 80;
        for seed in 0..runs {
            let mut ws = line_windows(1.0, 100 + seed, 0.0);
            let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
            for w in ws.iter_mut() {
                if rand::RngExt::random::<f64>(&mut rng) < 0.1 {
                    let g: f64 = Normal::new(0.0, 6f64.to_radians()).unwrap().sample(&mut rng);
                    w.z_rad = wrap_pi(w.z_rad + g);
                }
            }
            let base = NoiseModel { floor_rad: 0.0, temper: 1.0, outlier: 0.0 };
            let f0 = fit(&ws, &base, &cfg).unwrap();
            let noise = learn_noise(&ws, [f0.east_m, f0.north_m, f0.heading_offset_rad], &base, Loss::Huber);
            let f = fit(&ws, &noise, &cfg).unwrap();
            let (dx, dy) = (f.east_m - 50.0, f.north_m - 120.0);
            let c = f.cov_en();
            let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
            let d2 = (c[1][1] * dx * dx - 2.0 * c[0][1] * dx * dy + c[0][0] * dy * dy) / det;
            inside += (d2 < 5.991) as usize;
            pred += c[0][0] + c[1][1];
            mse += dx * dx + dy * dy;
        }
        let cover = inside as f64 / runs as f64;
        assert!((0.88..=1.0).contains(&cover), "coverage {cover}");
        // The ellipses are honest, not merely wide: predicted variance within 0.8–2× the
        // measured (the Hotelling widening for the blocks' count is part of it).
        let ratio = pred / mse;
        assert!((0.8..2.0).contains(&ratio), "predicted / measured {ratio}");
    }

    /// An error of 2° correlated over 60 s on the L-shaped path (300 windows, 1 s apart):
    /// the ellipse from λ alone holds the truth in 87 % of runs, the region's widening
    /// brings it to 93 %, and white windows are widened by 1.05 on average.
    #[test]
    fn the_region_widens_for_a_slow_error_and_not_for_white_windows() {
        let cfg = BatchConfig { size_m: 400.0, ..Default::default() };
        let base = NoiseModel { floor_rad: 0.0, temper: 1.0, outlier: 0.0 };
        let (mut held, mut held_wide, mut white_region) = (0, 0, 0.0);
        let runs = 60;
        let inside = |f: &BatchFit, k: f64| {
            let c = f.cov_en().map(|row| row.map(|x| x * k));
            super::super::mahalanobis2(&c, f.east_m - 50.0, f.north_m - 120.0) <= CHI2_2DOF_95
        };
        for seed in 0..runs {
            let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(500 + seed);
            let g = Normal::new(0.0, 1f64.to_radians()).unwrap();
            let rho = (-1.0f64 / 60.0).exp();
            let mut ar = 0.0;
            let mut ws = line_windows(1.0, 200 + seed, 0.0);
            for w in ws.iter_mut() {
                ar = rho * ar + (1.0 - rho * rho).sqrt() * 2.0 * g.sample(&mut rng);
                w.z_rad = wrap_pi(w.z_rad + ar);
            }
            for (ws, white) in [(ws, false), (line_windows(1.0, 300 + seed, 0.0), true)] {
                let f0 = fit(&ws, &base, &cfg).unwrap();
                let noise = learn_noise(&ws, [f0.east_m, f0.north_m, f0.heading_offset_rad], &base, Loss::Huber);
                let f = fit(&ws, &noise, &cfg).unwrap();
                let region = region_widening(&ws, [f.east_m, f.north_m, f.heading_offset_rad], &noise, Loss::Huber);
                assert!(region >= 1.0, "{region}");
                if white {
                    white_region += region / runs as f64;
                } else {
                    held += inside(&f, 1.0) as usize;
                    held_wide += inside(&f, region) as usize;
                }
            }
        }
        let (cover, cover_wide) = (held as f64 / runs as f64, held_wide as f64 / runs as f64);
        assert!(cover_wide >= cover + 0.05 && cover_wide >= 0.9, "coverage {cover:.2} → {cover_wide:.2}");
        assert!(white_region < 1.15, "white windows widened by {white_region:.2} on average");
    }

    #[test]
    fn andrews_ignores_wild_windows() {
        let mut ws = line_windows(1.0, 3, 0.0);
        for w in ws.iter_mut().step_by(7) {
            w.z_rad = wrap_pi(w.z_rad + 1.5);
        }
        let noise = NoiseModel { floor_rad: 0.0, temper: 1.0, outlier: 0.0 };
        let cfg = BatchConfig { loss: Loss::Andrews, size_m: 400.0, ..Default::default() };
        let f = fit(&ws, &noise, &cfg).unwrap();
        assert!((f.east_m - 50.0).hypot(f.north_m - 120.0) < 2.0, "{f:?}");
    }
}
