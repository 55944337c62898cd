//! The model the particle filter runs on, apart from the algorithm that runs it (as a
//! Feynman–Kac model is apart from the SMC loop in Chopin's `particles`):
//!
//! - the state: the tag's position (E, N, m) and the array's heading offset b (radians);
//! - the **prior** ([`Prior`]): where the tag may be before any bearing, and b ~ N(0, σ_b²);
//! - the **motion** ([`super::motion`]): how the tag moves between windows;
//! - the **likelihood** ([`Likelihood`], [`window_lik`]): how a window's world azimuth
//!   relates to a state, with the learned [`NoiseModel`] (floor, tempering, outliers);
//! - the **posterior so far** ([`Target`]): the prior, the pooled history of past windows
//!   and the part of the current window already applied — the target of the MH kernel.
//!
//! Which algorithm runs on it is explicit configuration: [`Moves`].

use super::NoiseModel;
use super::history::Group;
use super::likelihood::VonMisesMixture;
use super::linalg::{add_bearing_info, close_heading, inv3};
use super::motion::{FilterRng, Particles};
use super::observe::Window;
use super::weights::vm_ln;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

/// The bearing likelihood.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Likelihood {
    /// Von Mises of each window's σ (with the noise floor) plus a uniform outlier share.
    VonMises,
    /// The paper's Gaussian of a fixed σ, radians, on the wrapped residual.
    Gaussian {
        /// 1-σ, radians.
        sigma_rad: f64,
    },
}

/// How the filter keeps its cloud diverse once resampling has thinned it out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Moves {
    /// Resampling alone: the bootstrap filter, diversified only by the motion model's own
    /// noise (the paper's filter; a bench's plain SIR).
    None,
    /// Resample–move: after each resampling, MH sweeps towards the posterior of the tag's
    /// *current* position, and windows sharp enough to leave too few effective particles
    /// applied in fractions (adaptive tempering). For a tag on a random walk of speed
    /// scale `walk_speed_mps` (m/√s; 0 for a stationary tag) each past window counts with
    /// its σ² grown by the walk since ([`super::history::History::aged_into`]). Runs only
    /// with the von Mises likelihood; the motion model should be the matching stationary
    /// or random-walk one.
    ResampleMove {
        /// Speed scale q of the tag's random walk, m/√s (0: stationary).
        walk_speed_mps: f64,
    },
}

/// The starting cloud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Prior {
    /// Uniform over a square `size_m` on a side centred at `(east, north)`, laid out as a
    /// jittered lattice.
    Grid {
        /// Centre east, m.
        east_m: f64,
        /// Centre north, m.
        north_m: f64,
        /// Side, m.
        size_m: f64,
    },
    /// Along the ray from `(east, north)` at azimuth `z_rad ± sigma_rad`, out to `range_m`.
    Wedge {
        /// Apex east, m.
        east_m: f64,
        /// Apex north, m.
        north_m: f64,
        /// Azimuth, radians.
        z_rad: f64,
        /// Half-width (1-σ), radians.
        sigma_rad: f64,
        /// Farthest range, m.
        range_m: f64,
    },
}

impl Prior {
    /// The square the tag must lie in, `(east min, east max, north min, north max)`, m
    /// (`None`: unbounded).
    pub fn bounds(&self) -> Option<(f64, f64, f64, f64)> {
        match *self {
            Prior::Grid { east_m, north_m, size_m } => {
                Some((east_m - size_m / 2.0, east_m + size_m / 2.0, north_m - size_m / 2.0, north_m + size_m / 2.0))
            }
            Prior::Wedge { .. } => None,
        }
    }

    /// Draws `n` particles: positions from the prior, then heading offsets from
    /// N(0, `heading_sd_rad`²) (all 0 for `None`).
    pub fn draw(&self, n: usize, heading_sd_rad: Option<f64>, rng: &mut FilterRng) -> Particles {
        let mut p = Particles::default();
        match *self {
            Prior::Grid { east_m, north_m, size_m } => {
                let side = (n as f64).sqrt().ceil() as usize;
                let cell = size_m / side as f64;
                // A jittered lattice, cells visited in a random order so any prefix is uniform.
                for k in 0..n {
                    let c = k % (side * side);
                    let (i, j) = (c % side, c / side);
                    p.e.push(east_m - size_m / 2.0 + cell * (i as f64 + rng.random::<f64>()));
                    p.n.push(north_m - size_m / 2.0 + cell * (j as f64 + rng.random::<f64>()));
                }
            }
            Prior::Wedge { east_m, north_m, z_rad, sigma_rad, range_m } => {
                for _ in 0..n {
                    let r = range_m * rng.random::<f64>().sqrt().max(1e-3);
                    let g: f64 = StandardNormal.sample(rng);
                    let a = z_rad + sigma_rad * g;
                    p.e.push(east_m + r * a.sin());
                    p.n.push(north_m + r * a.cos());
                }
            }
        }
        for _ in 0..n {
            let g: f64 = StandardNormal.sample(rng);
            p.b.push(heading_sd_rad.map_or(0.0, |sd| sd * g));
        }
        p.refresh_trig();
        p
    }
}

/// One window's likelihood: the von Mises mixture of its total σ, and that σ (radians).
#[derive(Debug, Clone, Copy)]
pub struct WindowLik {
    /// The mixture.
    pub mix: VonMisesMixture,
    /// The window's σ with the noise floor added in quadrature, radians.
    pub sigma_rad: f64,
}

/// The likelihood of `win` under `noise`: its own σ with the floor added in quadrature,
/// and the outlier share.
pub fn window_lik(win: &Window, noise: &NoiseModel) -> WindowLik {
    let sigma = win.sigma_rad.hypot(noise.floor_rad);
    WindowLik { mix: VonMisesMixture::new(sigma, noise.outlier), sigma_rad: sigma }
}

/// The posterior so far, up to a constant: the MH kernel's target.
#[derive(Clone, Copy)]
pub struct Target<'a> {
    /// The square the tag must lie in (see [`Prior::bounds`]).
    pub bounds: Option<(f64, f64, f64, f64)>,
    /// The heading offset's prior 1-σ, radians (`None`: not estimated).
    pub heading_sd_rad: Option<f64>,
    /// λ, the tempering of every window.
    pub temper: f64,
    /// The past windows (aged for a random walk).
    pub groups: &'a [Group],
    /// The current window, its likelihood and the fraction of it applied so far.
    pub current: Option<(&'a Window, &'a WindowLik, f64)>,
}

impl Target<'_> {
    /// Log of the target at one state (−∞ outside the prior's square).
    pub fn ln(&self, e: f64, n: f64, b: f64) -> f64 {
        if let Some((e0, e1, n0, n1)) = self.bounds
            && !(e >= e0 && e <= e1 && n >= n0 && n <= n1)
        {
            return f64::NEG_INFINITY;
        }
        let mut lt = 0.0;
        if let Some(sd) = self.heading_sd_rad {
            lt -= 0.5 * (b / sd).powi(2);
        }
        let (sb, cb) = b.sin_cos();
        let lam = self.temper;
        for g in self.groups {
            lt += lam * vm_ln(&g.lik, g.sz, g.cz, g.e, g.n, e, n, cb, sb);
        }
        if let Some((win, lik, applied)) = self.current {
            let (sz, cz) = win.z_rad.sin_cos();
            lt += applied * lam * vm_ln(&lik.mix, sz, cz, win.east_m, win.north_m, e, n, cb, sb);
        }
        lt
    }

    /// Laplace covariance of the target at `m`: the inverse of its Fisher information
    /// (the history groups, the applied part of the current window, the offset prior).
    pub fn laplace_cov(&self, m: [f64; 3]) -> Option<[[f64; 3]; 3]> {
        let mut h = [[0.0; 3]; 3];
        let lam = self.temper;
        for g in self.groups {
            add_bearing_info(&mut h, [m[0], m[1]], g.e, g.n, lam * g.info);
        }
        if let Some((win, lik, applied)) = self.current {
            add_bearing_info(
                &mut h,
                [m[0], m[1]],
                win.east_m,
                win.north_m,
                lam * (applied / (lik.sigma_rad * lik.sigma_rad)),
            );
        }
        close_heading(&mut h, self.heading_sd_rad);
        inv3(&h)
    }

    /// The target's mode, climbed from `start` by Newton steps on its log, with a
    /// backtracking line search so every step goes up; and the inverse of the log's
    /// Gauss–Newton curvature there (its Laplace covariance over (E, N, b), each bearing
    /// counted by its membership of the von Mises part, as EM would count it).
    ///
    /// The climb is graduated (graduated non-convexity): far outside every bearing's σ
    /// the mixture is flat and gives no direction, so the climb starts on the mixture
    /// with every σ widened by a scale `s` that puts the start within about one σ of its
    /// typical bearing, then halves `s` stage by stage down to the target itself. A wild
    /// bearing drops out of the fit as its σ narrows, before the ones that agree do.
    /// `None` when a step's system is singular (the target not yet localised: a single
    /// ray) or the mode lies outside the prior's square.
    pub fn mode(&self, start: [f64; 3]) -> Option<([f64; 3], [[f64; 3]; 3])> {
        let mut th = start;
        let mut s = self.start_scale(th).clamp(1.0, 1e4);
        loop {
            let (mut lt, mut grad, mut h) = self.newton_terms(th, s);
            for _ in 0..30 {
                let cov = inv3(&h)?;
                let step: [f64; 3] = std::array::from_fn(|r| (0..3).map(|c| cov[r][c] * grad[c]).sum());
                let mut t = 1.0;
                let mut next = None;
                for _ in 0..30 {
                    let y: [f64; 3] = std::array::from_fn(|r| th[r] + t * step[r]);
                    let terms = self.newton_terms(y, s);
                    if terms.0 >= lt {
                        next = Some((y, terms));
                        break;
                    }
                    t *= 0.5;
                }
                let Some((y, terms)) = next else { break };
                (th, (lt, grad, h)) = (y, terms);
                if (t * step[0]).hypot(t * step[1]) < 1e-3 && (t * step[2]).abs() < 1e-6 {
                    break;
                }
            }
            if s <= 1.0 {
                break;
            }
            s = (s / 2.0).max(1.0);
        }
        if !self.ln(th[0], th[1], th[2]).is_finite() {
            return None;
        }
        let (_, _, h) = self.newton_terms(th, 1.0);
        Some((th, inv3(&h)?))
    }

    /// The median over the bearings of `|u|·√κ` at `th`, u the residual: how many σ
    /// the state lies from its typical bearing (the graduated climb's first scale).
    fn start_scale(&self, th: [f64; 3]) -> f64 {
        let (sb, cb) = th[2].sin_cos();
        let mut z: Vec<f64> = Vec::with_capacity(self.groups.len() + 1);
        let mut push = |lik: &VonMisesMixture, sz: f64, cz: f64, pe: f64, pn: f64| {
            let (de, dn) = (th[0] - pe, th[1] - pn);
            let (c, s) = (cz * cb - sz * sb, sz * cb + cz * sb);
            let u = (s * dn - c * de).atan2(c * dn + s * de);
            z.push(u.abs() * lik.kappa.sqrt());
        };
        for g in self.groups {
            push(&g.lik, g.sz, g.cz, g.e, g.n);
        }
        if let Some((win, lik, _)) = self.current {
            let (sz, cz) = win.z_rad.sin_cos();
            push(&lik.mix, sz, cz, win.east_m, win.north_m);
        }
        if z.is_empty() {
            return 1.0;
        }
        let mid = z.len() / 2;
        *z.select_nth_unstable_by(mid, f64::total_cmp).1
    }

    /// The log of the target with every bearing's σ widened by `s` (1: the target, as
    /// [`Self::ln`] without the prior's square) at `th`, its gradient, and its
    /// Gauss–Newton curvature (negated: positive definite once localised), each bearing
    /// weighted by its membership of the von Mises part.
    fn newton_terms(&self, th: [f64; 3], s: f64) -> (f64, [f64; 3], [[f64; 3]; 3]) {
        let (mut v, mut g, mut h) = (0.0, [0.0; 3], [[0.0; 3]; 3]);
        let (sb, cb) = th[2].sin_cos();
        let (widen, ln_s) = (1.0 / (s * s), s.ln());
        let mut add = |lik: &VonMisesMixture, sz: f64, cz: f64, pe: f64, pn: f64, wt: f64| {
            let (de, dn) = (th[0] - pe, th[1] - pn);
            let d2 = (de * de + dn * dn).max(1e-6);
            let d = d2.sqrt();
            // u = z + b − az: cos u and sin u by dot products, as in `vm_ln`.
            let (c, sn) = (cz * cb - sz * sb, sz * cb + cz * sb);
            let (cos_u, sin_u) = ((c * dn + sn * de) / d, (sn * dn - c * de) / d);
            let (kappa, log_peak, ln_eps) = lik.parts();
            // σ × s: κ / s², the peak lower by ln s (exact for large κ, and at s = 1).
            let (kappa, log_peak) = (kappa * widen, log_peak - ln_s);
            let x = log_peak + kappa * (cos_u - 1.0);
            let member = if ln_eps.is_finite() {
                v += wt * super::fastmath::ln_add_exp(x, ln_eps);
                1.0 / (1.0 + (ln_eps - x).exp())
            } else {
                v += wt * x;
                1.0
            };
            let k = wt * member * kappa;
            let du = [-dn / d2, de / d2, 1.0];
            for a in 0..3 {
                g[a] -= k * sin_u * du[a];
            }
            add_bearing_info(&mut h, [th[0], th[1]], pe, pn, k);
        };
        for gr in self.groups {
            add(&gr.lik, gr.sz, gr.cz, gr.e, gr.n, self.temper);
        }
        if let Some((win, lik, applied)) = self.current {
            let (sz, cz) = win.z_rad.sin_cos();
            add(&lik.mix, sz, cz, win.east_m, win.north_m, self.temper * applied);
        }
        match self.heading_sd_rad {
            Some(sd) => {
                v -= 0.5 * (th[2] / sd).powi(2);
                g[2] -= th[2] / (sd * sd);
            }
            None => g[2] = 0.0,
        }
        close_heading(&mut h, self.heading_sd_rad);
        (v, g, h)
    }

    /// The target's Laplace covariance when the target is localised (under 100 m RMS) and
    /// the cloud's position spread `cov` about `mean` is below `ratio` of it: the cloud
    /// has collapsed narrower than the posterior.
    pub fn collapsed(&self, mean: [f64; 3], cov: &[[f64; 3]; 3], ratio: f64) -> Option<[[f64; 3]; 3]> {
        let lap = self.laplace_cov(mean)?;
        let t = lap[0][0] + lap[1][1];
        (t < 1e4 && lap[0][0] > 0.0 && lap[1][1] > 0.0 && cov[0][0] + cov[1][1] < ratio * t).then_some(lap)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_grid_prior_fills_its_square_and_bounds_it() {
        let prior = Prior::Grid { east_m: 100.0, north_m: -50.0, size_m: 20.0 };
        let p = prior.draw(10_000, Some(0.1), &mut FilterRng::seed_from_u64(1));
        let (e0, e1, n0, n1) = prior.bounds().unwrap();
        assert!(p.e.iter().all(|&e| e >= e0 && e <= e1) && p.n.iter().all(|&n| n >= n0 && n <= n1));
        let me = p.e.iter().sum::<f64>() / p.len() as f64;
        assert!((me - 100.0).abs() < 0.1, "{me}");
        let sd = (p.b.iter().map(|b| b * b).sum::<f64>() / p.len() as f64).sqrt();
        assert!((sd - 0.1).abs() < 0.005, "{sd}");
        let t = Target { bounds: prior.bounds(), heading_sd_rad: None, temper: 1.0, groups: &[], current: None };
        assert_eq!(t.ln(100.0, -50.0, 0.0), 0.0);
        assert_eq!(t.ln(111.0, -50.0, 0.0), f64::NEG_INFINITY);
    }

    /// One window from the south and one (a history group) from the west of a state 100 m
    /// away, no heading offset: the Laplace variances are σ²d²/λ along each axis.
    #[test]
    fn laplace_covariance_of_two_crossing_bearings() {
        let noise = NoiseModel { floor_rad: 0.0, temper: 0.5, outlier: 0.0 };
        let south = Window::at(0.0, 0.0, 0.0, 0.01);
        let west = Window { east_m: -100.0, north_m: 100.0, z_rad: std::f64::consts::FRAC_PI_2, ..south };
        let mut h = super::super::history::History::default();
        h.push(&west, 0.02, 0.0, 8);
        let lik = window_lik(&south, &noise);
        let one =
            Target { bounds: None, heading_sd_rad: None, temper: 0.5, groups: &[], current: Some((&south, &lik, 1.0)) };
        // One bearing cannot fix range.
        assert!(one.laplace_cov([0.0, 100.0, 0.0]).is_none());
        let t = Target { groups: &h.groups, ..one };
        let c = t.laplace_cov([0.0, 100.0, 0.0]).unwrap();
        assert!((c[0][0] / (1e-4 * 1e4 / 0.5) - 1.0).abs() < 1e-9, "{c:?}");
        assert!((c[1][1] / (4e-4 * 1e4 / 0.5) - 1.0).abs() < 1e-9, "{c:?}");
        // The target peaks where both bearings point, and collapses only a narrower cloud.
        assert!(t.ln(0.0, 100.0, 0.0) > t.ln(1.0, 100.0, 0.0) && t.ln(0.0, 100.0, 0.0) > t.ln(0.0, 101.0, 0.0));
        let narrow = [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.0]];
        assert!(t.collapsed([0.0, 100.0, 0.0], &narrow, 0.5).is_some());
        let wide = [[10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 0.0]];
        assert!(t.collapsed([0.0, 100.0, 0.0], &wide, 0.5).is_none());
    }

    /// The mode is climbed to from 40 m away, the heading offset with it, and its
    /// covariance is the Laplace one; a wild bearing hardly moves it (its membership
    /// falls), and a single ray has no mode.
    #[test]
    fn the_mode_of_crossing_bearings_with_a_heading_offset() {
        let noise = NoiseModel { floor_rad: 0.0, temper: 0.5, outlier: 0.05 };
        let b = 0.03;
        // Bearings from three sides of (0, 100), each read b short of the truth.
        let from = [(0.0, 0.0), (-100.0, 100.0), (80.0, 160.0)];
        let mut h = super::super::history::History::default();
        for &(e, n) in &from {
            let az = (0.0f64 - e).atan2(100.0 - n);
            h.push(&Window { east_m: e, north_m: n, z_rad: az - b, ..Window::at(0.0, 0.0, 0.0, 0.01) }, 0.01, 0.05, 8);
        }
        let t = Target { bounds: None, heading_sd_rad: Some(0.2), temper: 0.5, groups: &h.groups, current: None };
        let (m, c) = t.mode([30.0, 75.0, 0.0]).unwrap();
        assert!(m[0].abs() < 0.05 && (m[1] - 100.0).abs() < 0.05, "{m:?}");
        assert!((m[2] - b).abs() < 2e-3, "{m:?}");
        let lap = t.laplace_cov(m).unwrap();
        for r in 0..3 {
            assert!((c[r][r] / lap[r][r] - 1.0).abs() < 0.02, "{c:?} {lap:?}");
        }
        // A fourth bearing 30° off barely moves it.
        let wild = Window { east_m: 100.0, north_m: 0.0, z_rad: -0.3, ..Window::at(0.0, 0.0, 0.0, 0.01) };
        let lik = window_lik(&wild, &noise);
        let with = Target { current: Some((&wild, &lik, 1.0)), ..t };
        let (m2, _) = with.mode([30.0, 75.0, 0.0]).unwrap();
        assert!((m2[0] - m[0]).hypot(m2[1] - m[1]) < 0.5, "{m2:?}");
        let one = Target { groups: &h.groups[..1], heading_sd_rad: None, ..t };
        assert!(one.mode([30.0, 75.0, 0.0]).is_none());
    }
}
