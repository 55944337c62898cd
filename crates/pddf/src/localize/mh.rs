//! The move of resample–move (Gilks & Berzuini 2001): random-walk Metropolis–Hastings
//! sweeps over the whole cloud towards a [`Target`], the posterior so far.
//!
//! Proposals are Gaussian with the cloud's covariance (or the target's Laplace covariance
//! where the cloud has collapsed, chosen by the caller), scaled by `2.38/√d` and by a
//! factor adapted towards 15–45 % acceptance (Roberts, Gelman & Gilks 1997). An MH move
//! leaves the posterior exact where blind jitter would forget past windows a little at
//! every resampling. A guided sweep (an independence sampler about the target's mode,
//! with a defensive uniform share) can come first, for a cloud that has not yet found
//! the posterior at all.

use super::fastmath::ln_add_exp;
use super::linalg::cholesky3;
use super::model::Target;
use super::motion::{FilterRng, Particles};
use rand::RngExt;
use rand_distr::{ChiSquared, Distribution, StandardNormal};

/// The MH kernel's state: its adapted scale and its counts.
#[derive(Debug, Clone)]
pub struct MhKernel {
    /// Scale of the proposal relative to `2.38/√d` times the covariance's factor.
    pub scale: f64,
    /// Proposals accepted so far.
    pub accepted: u64,
    /// Proposals made so far.
    pub proposed: u64,
    /// Guided (independence) proposals accepted so far.
    pub guided_accepted: u64,
    /// Guided proposals made so far.
    pub guided_proposed: u64,
}

impl Default for MhKernel {
    fn default() -> Self {
        MhKernel { scale: 1.0, accepted: 0, proposed: 0, guided_accepted: 0, guided_proposed: 0 }
    }
}

impl MhKernel {
    /// Acceptance rate so far (0 before any proposal).
    pub fn acceptance(&self) -> f64 {
        if self.proposed == 0 { 0.0 } else { self.accepted as f64 / self.proposed as f64 }
    }

    /// `sweeps` sweeps over every particle of `p` towards `target`, proposing with the
    /// covariance `cov` over the first `d` coordinates (2: position; 3: with the heading
    /// offset). Each sweep adapts the scale by the sweep's acceptance. With `guide`, one
    /// independence sweep towards the target's mode comes first ([`Self::guided_sweep`]).
    #[allow(clippy::too_many_arguments)]
    pub fn sweep(
        &mut self,
        p: &mut Particles,
        target: &Target,
        cov: &[[f64; 3]; 3],
        d: usize,
        sweeps: usize,
        guide: bool,
        rng: &mut FilterRng,
    ) {
        let n = p.len();
        let l = cholesky3(cov, d);
        let base = 2.38 / (d as f64).sqrt();
        let mut lt: Vec<f64> = (0..n).map(|i| target.ln(p.e[i], p.n[i], p.b[i])).collect();
        if guide {
            self.guided_sweep(p, target, &mut lt, cov, d, rng);
        }
        for _ in 0..sweeps {
            let s = base * self.scale;
            let mut acc = 0u64;
            for i in 0..n {
                let g: [f64; 3] = [
                    StandardNormal.sample(rng),
                    StandardNormal.sample(rng),
                    if d == 3 { StandardNormal.sample(rng) } else { 0.0 },
                ];
                let mut y = [p.e[i], p.n[i], p.b[i]];
                for r in 0..d {
                    let mut k = 0.0;
                    for (c, gv) in g.iter().enumerate().take(r + 1) {
                        k += l[r][c] * gv;
                    }
                    y[r] += s * k;
                }
                let lt_new = target.ln(y[0], y[1], y[2]);
                if lt_new - lt[i] >= rng.random::<f64>().max(1e-300).ln() {
                    p.set(i, y);
                    lt[i] = lt_new;
                    acc += 1;
                }
            }
            self.accepted += acc;
            self.proposed += n as u64;
            let rate = acc as f64 / n as f64;
            if rate < 0.15 {
                self.scale = (self.scale * 0.6).max(0.05);
            } else if rate > 0.45 {
                self.scale = (self.scale * 1.5).min(2.0);
            }
        }
    }

    /// One independence-sampler sweep: every particle proposes a state drawn from a
    /// Student-t of [`GUIDE_DOF`] degrees of freedom about the target's mode, with its
    /// Laplace covariance ([`Target::mode`], climbed from the cloud's best particle), or,
    /// with probability [`DEFENSIVE`], a position uniform over the prior's square; and
    /// takes it with the MH ratio `π(y)q(x) / π(x)q(y)`, so the target stays exact.
    ///
    /// Random-walk steps cannot find a narrow posterior from a cloud spread over the
    /// whole search square: where every particle lies on the outlier floor of most
    /// bearings, the walk's acceptance is high, its steps grow, and the few square metres
    /// that hold the posterior are never proposed (a flat tempered likelihood, λ of a few
    /// hundredths, left 30,000 particles as wide as the square after every window). The
    /// defensive share keeps the proposal's tails no lighter than the target's floor
    /// (Hesterberg 1995): without it a particle out on the floor, where the t is
    /// vanishingly small, would almost never be let go. The proposal does not depend on
    /// the particle it moves. A sweep does nothing where the mode cannot be climbed to (a
    /// target still a single ray), or where the cloud (`cloud`, its covariance) is
    /// already no wider than [`GUIDE_WIDER`] times the target's. Its acceptance is
    /// counted apart from the random walk's and does not adapt the walk's scale.
    pub fn guided_sweep(
        &mut self,
        p: &mut Particles,
        target: &Target,
        lt: &mut [f64],
        cloud: &[[f64; 3]; 3],
        d: usize,
        rng: &mut FilterRng,
    ) {
        let n = p.len();
        let Some(best) = (0..n).filter(|&i| lt[i].is_finite()).max_by(|&a, &b| lt[a].total_cmp(&lt[b])) else {
            return;
        };
        let Some((mode, cov)) = target.mode([p.e[best], p.n[best], p.b[best]]) else {
            return;
        };
        if (0..d).any(|r| !(cov[r][r] > 0.0 && cov[r][r].is_finite())) {
            return;
        }
        // A cloud no wider than the target has found it: the walk's sweeps suffice.
        if cloud[0][0] + cloud[1][1] < GUIDE_WIDER * (cov[0][0] + cov[1][1]) {
            return;
        }
        let l = cholesky3(&cov, d);
        let ln_t = t_ln_density(d);
        let ln_det = (0..d).map(|r| l[r][r].ln()).sum::<f64>();
        // The heading offset's marginal under the t (a t of one dimension), which the
        // defensive share keeps.
        let ln_t1 = t_ln_density(1);
        let square = target.bounds.filter(|&(e0, e1, n0, n1)| e1 > e0 && n1 > n0);
        let ln_area = square.map_or(0.0, |(e0, e1, n0, n1)| ((e1 - e0) * (n1 - n0)).ln());
        let ln_q = |x: [f64; 3]| {
            // The Mahalanobis distance from the mode by forward substitution through `l`.
            let mut z = [0.0; 3];
            let mut m2 = 0.0;
            for r in 0..d {
                let mut v = x[r] - mode[r];
                for c in 0..r {
                    v -= l[r][c] * z[c];
                }
                z[r] = v / l[r][r];
                m2 += z[r] * z[r];
            }
            let t = ln_t(m2) - ln_det;
            if square.is_none() {
                return t;
            }
            let heading = if d == 3 {
                let sd = cov[2][2].sqrt();
                ln_t1(((x[2] - mode[2]) / sd).powi(2)) - sd.ln()
            } else {
                0.0
            };
            ln_add_exp((1.0 - DEFENSIVE).ln() + t, DEFENSIVE.ln() - ln_area + heading)
        };
        let chi2 = ChiSquared::new(GUIDE_DOF).expect("ν > 0");
        let mut acc = 0u64;
        for i in 0..n {
            let g: [f64; 3] = std::array::from_fn(|r| if r < d { StandardNormal.sample(rng) } else { 0.0 });
            let w = (chi2.sample(rng) / GUIDE_DOF).max(1e-12).sqrt();
            let mut y = [mode[0], mode[1], if d == 3 { mode[2] } else { p.b[i] }];
            for r in 0..d {
                y[r] += (0..=r).map(|c| l[r][c] * g[c]).sum::<f64>() / w;
            }
            if let Some((e0, e1, n0, n1)) = square
                && rng.random::<f64>() < DEFENSIVE
            {
                y[0] = e0 + (e1 - e0) * rng.random::<f64>();
                y[1] = n0 + (n1 - n0) * rng.random::<f64>();
            }
            let x = [p.e[i], p.n[i], p.b[i]];
            let lt_new = target.ln(y[0], y[1], y[2]);
            let ratio = (lt_new - ln_q(y)) - (lt[i] - ln_q(x));
            if lt_new.is_finite() && ratio >= rng.random::<f64>().max(1e-300).ln() {
                p.set(i, y);
                lt[i] = lt_new;
                acc += 1;
            }
        }
        self.guided_accepted += acc;
        self.guided_proposed += n as u64;
    }
}

/// Draws for [`importance_covariance`].
pub const IS_DRAWS: usize = 4000;

/// The effective sample size below which [`importance_covariance`] gives up.
pub const IS_MIN_ESS: f64 = 100.0;

/// The target's covariance over (E, N, b) (m² and rad) about `mode` by self-normalised
/// importance sampling: `draws` from a Student-t of [`GUIDE_DOF`] degrees of freedom
/// about `mode` with the scale matrix `scale` over the first `d` coordinates, each
/// weighted by `π(y)/q(y)`. Consistent for any scale no narrower than the target's bulk,
/// and the t's tails cover a target wider or more skewed than it; so, given the cloud's
/// own second moment as `scale`, it measures the target's spread where the cloud may be
/// over-dispersed (a run whose history was pooled coarsely, or a few particles that
/// mixed slowly), and keeps a banana's length where the cloud has it. Also the effective
/// sample size; `None` when the scale is degenerate or fewer than [`IS_MIN_ESS`]
/// draws count.
pub fn importance_covariance(
    target: &Target,
    mode: [f64; 3],
    scale: &[[f64; 3]; 3],
    d: usize,
    draws: usize,
    rng: &mut FilterRng,
) -> Option<([[f64; 3]; 3], f64)> {
    if (0..d).any(|r| !(scale[r][r] > 0.0 && scale[r][r].is_finite())) {
        return None;
    }
    let l = cholesky3(scale, d);
    if (0..d).any(|r| !(l[r][r] > 0.0 && l[r][r].is_finite())) {
        return None;
    }
    let ln_t = t_ln_density(d);
    let chi2 = ChiSquared::new(GUIDE_DOF).expect("ν > 0");
    let mut lw = Vec::with_capacity(draws);
    let mut at = Vec::with_capacity(draws);
    for _ in 0..draws {
        let g: [f64; 3] = std::array::from_fn(|r| if r < d { StandardNormal.sample(rng) } else { 0.0 });
        let w = (chi2.sample(rng) / GUIDE_DOF).max(1e-12).sqrt();
        let mut y = mode;
        for r in 0..d {
            y[r] += (0..=r).map(|c| l[r][c] * g[c]).sum::<f64>() / w;
        }
        // The Mahalanobis distance of y from the mode is |g|/w by construction.
        let m2 = g.iter().map(|v| v * v).sum::<f64>() / (w * w);
        let lt = target.ln(y[0], y[1], y[2]);
        if lt.is_finite() {
            lw.push(lt - ln_t(m2));
            at.push([y[0] - mode[0], y[1] - mode[1], y[2] - mode[2]]);
        }
    }
    let max = lw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return None;
    }
    let (mut sw, mut sw2, mut c) = (0.0, 0.0, [[0.0f64; 3]; 3]);
    for (&l, x) in lw.iter().zip(&at) {
        let w = (l - max).exp();
        sw += w;
        sw2 += w * w;
        for r in 0..3 {
            for k in 0..3 {
                c[r][k] += w * x[r] * x[k];
            }
        }
    }
    let ess = sw * sw / sw2;
    (ess >= IS_MIN_ESS).then(|| (c.map(|row| row.map(|v| v / sw)), ess))
}

/// Degrees of freedom of the guided sweep's Student-t proposal: tails heavier than the
/// Laplace approximation's, so a posterior wider or more skewed than it is still covered.
pub const GUIDE_DOF: f64 = 4.0;

/// The guided sweep runs while the cloud's position variance (trace) is more than this
/// many times the target's Laplace one at its mode: until the cloud has found the
/// posterior, or while a floor over the square keeps it wide.
pub const GUIDE_WIDER: f64 = 4.0;

/// The guided sweep's defensive share: proposals uniform over the prior's square.
pub const DEFENSIVE: f64 = 0.1;

/// The log-density of a standard Student-t of [`GUIDE_DOF`] degrees of freedom in `d`
/// dimensions, as a function of the squared Mahalanobis distance `m²` (unit scale: less
/// the log-determinant of the scale's Cholesky factor for any other).
fn t_ln_density(d: usize) -> impl Fn(f64) -> f64 {
    let (nu, d) = (GUIDE_DOF, d as f64);
    let c = ln_gamma_halves(nu + d) - ln_gamma_halves(nu) - 0.5 * d * (nu * std::f64::consts::PI).ln();
    move |m2: f64| c - 0.5 * (nu + d) * (m2 / nu).ln_1p()
}

/// `ln Γ(k/2)` for a positive integer `k` (Γ(1) = 1, Γ(½) = √π, Γ(x + 1) = x Γ(x)).
fn ln_gamma_halves(k: f64) -> f64 {
    let mut x = if k.round() as i64 % 2 == 0 { 1.0 } else { 0.5 };
    let mut v = if x == 1.0 { 0.0 } else { 0.5 * std::f64::consts::PI.ln() };
    while x < 0.5 * k - 1e-9 {
        v += x.ln();
        x += 1.0;
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::localize::history::History;
    use crate::localize::observe::Window;
    use rand::SeedableRng;

    /// Two crossing bearings on (0, 100): from due south (σ 0.01) and due west (σ 0.02),
    /// 100 m away, so the target's σ is 1 m east and 2 m north.
    fn crossing() -> History {
        let mut h = History::default();
        let south = Window::at(0.0, 0.0, 0.0, 0.01);
        let west = Window { east_m: -100.0, north_m: 100.0, z_rad: std::f64::consts::FRAC_PI_2, ..south };
        h.push(&south, 0.01, 0.0, 8);
        h.push(&west, 0.02, 0.0, 8);
        h
    }

    fn mean(x: &[f64]) -> f64 {
        x.iter().sum::<f64>() / x.len() as f64
    }

    fn var(x: &[f64]) -> f64 {
        let m = mean(x);
        x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64
    }

    /// Two crossing bearings with a 1 % outlier floor, tempered by ½, in a 20 m square:
    /// the importance-sampled covariance against the target's own moments summed over a
    /// 2 cm grid, from a scale ten times too wide and from the Laplace covariance itself.
    #[test]
    fn importance_sampling_measures_the_target_from_a_wrong_scale() {
        let mut h = History::default();
        let south = Window::at(0.0, 0.0, 0.0, 0.01);
        let west = Window { east_m: -100.0, north_m: 100.0, z_rad: std::f64::consts::FRAC_PI_2, ..south };
        h.push(&south, 0.01, 0.01, 8);
        h.push(&west, 0.02, 0.01, 8);
        let bounds = Some((-10.0, 10.0, 90.0, 110.0));
        let t = Target { bounds, heading_sd_rad: None, temper: 0.5, groups: &h.groups, current: None };
        let (mode, lap) = t.mode([0.5, 99.0, 0.0]).unwrap();
        assert!(mode[0].abs() < 1e-3 && (mode[1] - 100.0).abs() < 1e-3, "{mode:?}");
        // The moments by summation over the square.
        let (mut s0, mut s) = (0.0, [0.0; 3]);
        let step = 0.02;
        for i in 0..1000 {
            for j in 0..1000 {
                let (e, n) = (-10.0 + (i as f64 + 0.5) * step, 90.0 + (j as f64 + 0.5) * step);
                let p = t.ln(e, n, 0.0).exp();
                let (de, dn) = (e - mode[0], n - mode[1]);
                s0 += p;
                s[0] += p * de * de;
                s[1] += p * de * dn;
                s[2] += p * dn * dn;
            }
        }
        let truth = [s[0] / s0, s[1] / s0, s[2] / s0];
        assert!(truth[0] > 1.5 * lap[0][0], "the floor should widen the target: {truth:?} against {lap:?}");
        let wide = lap.map(|row| row.map(|v| 100.0 * v));
        for (scale, seed) in [(wide, 1), (lap, 2), (wide, 3)] {
            let (c, ess) =
                importance_covariance(&t, mode, &scale, 2, 20_000, &mut FilterRng::seed_from_u64(seed)).unwrap();
            assert!(ess > IS_MIN_ESS, "{ess}");
            for (got, want) in [(c[0][0], truth[0]), (c[1][1], truth[2])] {
                assert!((got / want - 1.0).abs() < 0.15, "seed {seed}: {c:?} against {truth:?} (ESS {ess:.0})");
            }
        }
        // A degenerate scale, and one whose every draw lies outside the square.
        let flat = [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(importance_covariance(&t, mode, &flat, 2, 2000, &mut FilterRng::seed_from_u64(4)).is_none());
        let tiny = [[1e-6, 0.0, 0.0], [0.0, 1e-6, 0.0], [0.0, 0.0, 1.0]];
        let outside = [mode[0] + 30.0, mode[1], 0.0];
        assert!(importance_covariance(&t, outside, &tiny, 2, 2000, &mut FilterRng::seed_from_u64(5)).is_none());
    }

    /// Started all at one point, MH sweeps towards two crossing bearings spread the cloud
    /// to the target's Laplace covariance (σ 1 m east, 2 m north), with its mean on the
    /// crossing.
    #[test]
    fn sweeps_spread_a_point_cloud_to_the_target() {
        let h = crossing();
        let t = Target { bounds: None, heading_sd_rad: None, temper: 1.0, groups: &h.groups, current: None };
        let n = 4000;
        let mut p = Particles { e: vec![0.0; n], n: vec![100.0; n], b: vec![0.0; n], ..Default::default() };
        p.refresh_trig();
        let lap = t.laplace_cov([0.0, 100.0, 0.0]).unwrap();
        let mut k = MhKernel::default();
        k.sweep(&mut p, &t, &lap, 2, 60, false, &mut FilterRng::seed_from_u64(5));
        assert!(mean(&p.e).abs() < 0.1 && (mean(&p.n) - 100.0).abs() < 0.2, "{} {}", mean(&p.e), mean(&p.n));
        assert!((var(&p.e) / 1.0 - 1.0).abs() < 0.15, "{}", var(&p.e));
        assert!((var(&p.n) / 4.0 - 1.0).abs() < 0.15, "{}", var(&p.n));
        assert!(k.acceptance() > 0.1 && k.acceptance() < 0.7, "{}", k.acceptance());
        assert!(p.b.iter().all(|&b| b == 0.0));
    }

    #[test]
    fn the_t_density_is_normalised() {
        assert!((ln_gamma_halves(7.0) - (15.0 * std::f64::consts::PI.sqrt() / 8.0).ln()).abs() < 1e-12);
        assert!((ln_gamma_halves(8.0) - 6f64.ln()).abs() < 1e-12);
        // ∫ t over the plane by rings out to 10⁶ σ (the tail beyond is ~10⁻¹²).
        let f = t_ln_density(2);
        let (mut total, mut r) = (0.0, 0.0);
        while r < 1e6 {
            let dr = 1e-3 * (1.0 + r);
            total += f((r + 0.5 * dr) * (r + 0.5 * dr)).exp() * std::f64::consts::TAU * (r + 0.5 * dr) * dr;
            r += dr;
        }
        assert!((total - 1.0).abs() < 1e-4, "{total}");
    }

    /// A cloud spread over a 400 m square, two crossing bearings 1 m and 2 m wide: random
    /// walk steps sized from the cloud find nothing in a few sweeps, guided sweeps bring
    /// the cloud to the target (its mean on the crossing, its spread the target's).
    #[test]
    fn guided_sweeps_find_a_narrow_target_from_a_wide_cloud() {
        let h = crossing();
        let t = Target { bounds: None, heading_sd_rad: None, temper: 1.0, groups: &h.groups, current: None };
        let n = 4000;
        let wide = |seed: u64| {
            let mut rng = FilterRng::seed_from_u64(seed);
            let mut p = Particles::default();
            for _ in 0..n {
                p.e.push(400.0 * (rng.random::<f64>() - 0.5));
                p.n.push(100.0 + 400.0 * (rng.random::<f64>() - 0.5));
                p.b.push(0.0);
            }
            p.refresh_trig();
            p
        };
        let spread = [[400f64.powi(2) / 12.0, 0.0, 0.0], [0.0, 400f64.powi(2) / 12.0, 0.0], [0.0, 0.0, 1e-4]];
        for seed in 1..=3 {
            let mut rng = FilterRng::seed_from_u64(seed);
            let mut p = wide(seed);
            MhKernel::default().sweep(&mut p, &t, &spread, 2, 4, false, &mut rng);
            assert!(var(&p.e) > 100.0, "seed {seed}: the walk alone should stay wide: {}", var(&p.e));
            let mut p = wide(seed);
            let mut k = MhKernel::default();
            for _ in 0..8 {
                k.sweep(&mut p, &t, &spread, 2, 0, true, &mut rng);
            }
            assert!(mean(&p.e).abs() < 0.15 && (mean(&p.n) - 100.0).abs() < 0.3, "{} {}", mean(&p.e), mean(&p.n));
            assert!((var(&p.e) - 1.0).abs() < 0.2, "seed {seed}: {}", var(&p.e));
            assert!((var(&p.n) / 4.0 - 1.0).abs() < 0.2, "seed {seed}: {}", var(&p.n));
            let rate = k.guided_accepted as f64 / k.guided_proposed as f64;
            assert!(rate > 0.3, "seed {seed}: guided acceptance {rate}");
        }
    }
}
