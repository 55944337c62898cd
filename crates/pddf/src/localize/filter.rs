//! The particle filter: one step per observation window, read like the textbook —
//! move, reweight, summarise, resample when the effective sample size falls.
//!
//! Weights are kept as logs. A window's log-likelihood is multiplied by the noise
//! model's `temper` λ ≤ 1: bearing errors that are correlated over many windows (array
//! flex, vibration, slow multipath) carry less information than independent ones, and
//! λ = 1/(1 + 2Σρₖ) is the effective-sample-size correction for that correlation, so the
//! cloud stays as wide as the data warrant.
//!
//! A stationary tag is a static parameter, and resampling alone would leave ever fewer
//! distinct particles. After each resampling the cloud is therefore *moved* by
//! Metropolis–Hastings steps (resample–move, Gilks & Berzuini 2001) whose target is the
//! whole posterior so far: the prior, every past window (kept as a [`History`] of
//! groups pooled over a few metres of platform motion, at most `history_groups` of them)
//! and the part of the current window already applied. Blind jitter (Liu–West,
//! "roughening") would forget the past windows a little at every resampling and let the
//! cloud drift after the latest bearing; an MH move keeps the posterior exact.
//! A window sharp enough to leave fewer than `resample_below·N` effective particles is
//! applied in fractions (adaptive tempering) with a resample–move between them, so an
//! early, narrow bearing never throws away the particles a later one needs. A tag on a
//! random walk is moved the same way, towards the posterior of its *current* position:
//! each past group then counts with its σ² grown by the walk's spread since, `q²τ/d²`
//! (its own motion noise, a tenth of a metre a step, could never refine a starting
//! lattice of metres-wide cells). The paper's model is diversified by its own large
//! motion noise alone.

use super::fastmath::{has_fma, ln_add_exp_with, mad};
use super::likelihood::{VonMisesMixture, gaussian_ln};
use super::motion::{FilterRng, MotionModel, Particles};
use super::normals::Normals;
use super::observe::Window;
use super::resample::{Scheme, normalize, normalize_from_max, resample};
use super::{Estimate, NoiseModel};
use crate::angle::wrap_pi;
use multiversion::multiversion;
use rand::{RngExt, SeedableRng};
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

/// Settings of one filter run.
#[derive(Debug, Clone)]
pub struct FilterConfig {
    /// Number of particles.
    pub particles: usize,
    /// Seed of the filter's generator.
    pub seed: u64,
    /// Resample when ESS < this fraction of the particles.
    pub resample_below: f64,
    /// Resampling scheme.
    pub scheme: Scheme,
    /// Move the cloud by MH after resampling (stationary tags) and temper sharp windows.
    pub rejuvenate: bool,
    /// MH sweeps per move.
    pub mh_sweeps: usize,
    /// Most history groups kept for the MH target.
    pub history_groups: usize,
    /// Estimate the array heading offset as a state.
    pub heading_offset: bool,
    /// Prior 1-σ of the heading offset, radians.
    pub heading_offset_sd_rad: f64,
    /// The likelihood.
    pub likelihood: Likelihood,
    /// The starting cloud.
    pub prior: Prior,
}

impl Default for FilterConfig {
    fn default() -> Self {
        FilterConfig {
            particles: 100_000,
            seed: 1,
            resample_below: 0.5,
            scheme: Scheme::Systematic,
            rejuvenate: true,
            mh_sweeps: 2,
            history_groups: 96,
            heading_offset: true,
            heading_offset_sd_rad: 10f64.to_radians(),
            likelihood: Likelihood::VonMises,
            prior: Prior::Grid { east_m: 0.0, north_m: 0.0, size_m: 2000.0 },
        }
    }
}

/// A particle filter over tag position (and heading offset).
pub struct ParticleFilter {
    cfg: FilterConfig,
    noise: NoiseModel,
    motion: Box<dyn MotionModel>,
    p: Particles,
    logw: Vec<f64>,
    w: Vec<f64>,
    /// The current window's log-likelihood per particle.
    ll: Vec<f64>,
    idx: Vec<usize>,
    scratch: Vec<f64>,
    rng: FilterRng,
    /// The motion models' Gaussian draws.
    normals: Normals,
    last_t_us: Option<i64>,
    resamples: u64,
    updates: u64,
    history: History,
    /// The history aged for a random walk (empty otherwise).
    aged: Vec<Group>,
    /// Scale of the MH proposal, adapted towards ~30 % acceptance.
    mh_scale: f64,
    accepted: u64,
    proposed: u64,
    bounds: Option<(f64, f64, f64, f64)>,
}

impl ParticleFilter {
    /// Draws the starting cloud.
    pub fn new(cfg: FilterConfig, noise: NoiseModel, motion: Box<dyn MotionModel>) -> Self {
        let n = cfg.particles.max(1);
        let mut rng = FilterRng::seed_from_u64(cfg.seed);
        let bounds = match cfg.prior {
            Prior::Grid { east_m, north_m, size_m } => {
                Some((east_m - size_m / 2.0, east_m + size_m / 2.0, north_m - size_m / 2.0, north_m + size_m / 2.0))
            }
            Prior::Wedge { .. } => None,
        };
        let mut p = Particles::default();
        match cfg.prior {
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
                    let g: f64 = StandardNormal.sample(&mut rng);
                    let a = z_rad + sigma_rad * g;
                    p.e.push(east_m + r * a.sin());
                    p.n.push(north_m + r * a.cos());
                }
            }
        }
        for _ in 0..n {
            let g: f64 = StandardNormal.sample(&mut rng);
            p.b.push(if cfg.heading_offset { cfg.heading_offset_sd_rad * g } else { 0.0 });
        }
        p.refresh_trig();
        let normals = Normals::from_rng(&mut rng);
        ParticleFilter {
            cfg,
            noise,
            motion,
            p,
            logw: vec![0.0; n],
            w: vec![1.0 / n as f64; n],
            ll: Vec::with_capacity(n),
            idx: Vec::with_capacity(n),
            scratch: Vec::with_capacity(n),
            rng,
            normals,
            last_t_us: None,
            resamples: 0,
            updates: 0,
            history: History::default(),
            aged: Vec::new(),
            mh_scale: 1.0,
            accepted: 0,
            proposed: 0,
            bounds,
        }
    }

    /// The particles and their current normalised weights.
    pub fn cloud(&self) -> (&Particles, &[f64]) {
        (&self.p, &self.w)
    }

    /// Resamplings so far.
    pub fn resamples(&self) -> u64 {
        self.resamples
    }

    /// Particle updates (particles × windows) so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The motion model's name.
    pub fn motion_name(&self) -> String {
        self.motion.name()
    }

    /// Weighted mean and covariance of position and heading offset.
    fn estimate(&self, t_us: i64, ess: f64) -> Estimate {
        let (m, c) = moments(&self.p, &self.w);
        Estimate {
            t_us,
            east_m: m[0],
            north_m: m[1],
            cov: [[c[0][0], c[0][1]], [c[1][0], c[1][1]]],
            ess,
            heading_offset_rad: m[2],
            heading_offset_sd_rad: c[2][2].max(0.0).sqrt(),
        }
    }

    /// MH acceptance rate so far.
    pub fn acceptance(&self) -> f64 {
        if self.proposed == 0 { 0.0 } else { self.accepted as f64 / self.proposed as f64 }
    }

    /// Whether the cloud is moved by MH after resampling (a stationary tag, or one on a
    /// random walk of known speed scale, whose past windows are aged, see [`History`]).
    fn static_target(&self) -> bool {
        self.cfg.rejuvenate && self.motion.walk_speed_mps().is_some()
    }

    /// The history groups the MH target uses at time `t_us`: as kept for a stationary
    /// tag; for a random walk of speed scale q each group's σ² grows by `q²τ/d²` (τ since
    /// the group, d its range from the cloud's mean `m`), the walk's spread seen from
    /// where the group's bearings were taken.
    fn refresh_aged(&mut self, t_us: i64, m: [f64; 3]) {
        self.aged.clear();
        let q = self.motion.walk_speed_mps().unwrap_or(0.0);
        if q <= 0.0 {
            return;
        }
        for g in &self.history.groups {
            let tau = ((t_us as f64 - g.t_us) * 1e-6).max(0.0);
            let d2 = ((m[0] - g.e).powi(2) + (m[1] - g.n).powi(2)).max(1.0);
            let var = 1.0 / g.info + q * q * tau / d2;
            let mut a = *g;
            a.info = 1.0 / var;
            a.lik = VonMisesMixture::new(var.sqrt(), g.lik.outlier);
            self.aged.push(a);
        }
    }

    /// The groups of the MH target (aged for a random walk; see [`Self::refresh_aged`]).
    fn target_groups(&self) -> &[Group] {
        if self.aged.is_empty() { &self.history.groups } else { &self.aged }
    }

    /// The last estimate again after a final resample–move of `sweeps` MH sweeps (for
    /// the tags whose cloud is moved, see [`Self::static_target`]; `None` otherwise or
    /// before any step). The cloud's particles descend from few ancestors after the last
    /// resamplings; the extra sweeps let them spread over the posterior again, so the
    /// mean carries less Monte-Carlo noise (two runs from different starting squares or
    /// seeds then agree more closely). The sweeps target the history's pooled groups, not
    /// the windows: where the pooling had to be coarse, that target is off, and a mean
    /// moved by more than `max_shift` of the cloud's spread (Mahalanobis) declines the
    /// polish: the cloud is put back as it was and `None` returned.
    pub fn polish(&mut self, sweeps: usize, max_shift: f64) -> Option<Estimate> {
        let t_us = self.last_t_us?;
        if !self.static_target() || !matches!(self.cfg.likelihood, Likelihood::VonMises) {
            return None;
        }
        let before = (self.p.clone(), self.w.clone(), self.logw.clone(), self.mh_scale);
        let was = self.estimate(t_us, 0.0);
        let keep = self.cfg.mh_sweeps;
        self.cfg.mh_sweeps = sweeps;
        self.resample_and_move(None);
        self.cfg.mh_sweeps = keep;
        let est = self.estimate(t_us, self.p.len() as f64);
        let m2 = super::mahalanobis2(&was.cov, est.east_m - was.east_m, est.north_m - was.north_m);
        if m2 < max_shift * max_shift {
            return Some(est);
        }
        (self.p, self.w, self.logw, self.mh_scale) = before;
        None
    }

    /// One filter step on window `win`: move, reweight, summarise, resample if needed.
    pub fn step(&mut self, win: &Window) -> Estimate {
        if let Some(t0) = self.last_t_us {
            let dt = (win.t_us - t0) as f64 * 1e-6;
            if dt > 0.0 {
                self.motion.propagate(&mut self.p, dt, &mut self.normals);
            }
        }
        self.last_t_us = Some(win.t_us);
        let n = self.p.len() as f64;
        let target = self.cfg.resample_below * n;
        let lik = self.window_lik(win);
        let mut remaining = 1.0f64;
        let mut applied = 0.0f64;
        let mut stages = 0;
        // A moving target is never tempered: the window's log-likelihood goes straight
        // into the log-weights in one pass (which also finds their maximum).
        let fused = !self.static_target() && matches!(self.cfg.likelihood, Likelihood::VonMises);
        if fused {
            let (sz, cz) = win.z_rad.sin_cos();
            self.updates += self.p.len() as u64;
            let lam = self.noise.temper;
            let max = loglik_vm_add(&mut self.logw, &self.p, &lik.0, [sz, cz, win.east_m, win.north_m], lam);
            let (_, ess) = normalize_from_max(&self.logw, max, &mut self.w);
            return self.finish_step(win, &lik, ess, target);
        }
        loop {
            self.loglik(win, &lik);
            let mut phi = remaining;
            if self.static_target() && stages < 30 && self.ess_with(phi) < target {
                // Bisect for the fraction that leaves the ESS at the target.
                let (mut lo, mut hi) = (0.0, remaining);
                for _ in 0..12 {
                    let mid = 0.5 * (lo + hi);
                    if self.ess_with(mid) >= target { lo = mid } else { hi = mid }
                }
                phi = lo.max(remaining * 0.02);
            }
            for (l, &d) in self.logw.iter_mut().zip(&self.ll) {
                *l += phi * d;
            }
            remaining -= phi;
            applied += phi;
            stages += 1;
            if remaining <= 1e-12 {
                break;
            }
            normalize(&self.logw, &mut self.w);
            self.resample_and_move(Some((win, &lik, applied)));
        }
        let (_, ess) = normalize(&self.logw, &mut self.w);
        self.finish_step(win, &lik, ess, target)
    }

    /// The end of a step once the window is in the weights: the estimate, the history,
    /// resampling when the ESS is below `target` (or the cloud has collapsed).
    fn finish_step(&mut self, win: &Window, lik: &(VonMisesMixture, f64), ess: f64, target: f64) -> Estimate {
        let est = self.estimate(win.t_us, ess);
        if self.static_target() {
            self.history.push(win, lik.1, self.noise.outlier, self.cfg.history_groups);
        }
        if ess < target {
            self.resample_and_move(None);
        } else if self.static_target() && self.history.groups.len() >= 3 {
            // Equal particles keep equal weights, so a collapsed cloud would never be
            // resampled (nor moved) again: check it against the target every step (a
            // twentieth of the target's variance: a prior's edge can trim the cloud to a
            // fraction of the untruncated Laplace spread without anything being wrong).
            let (m, c) = moments(&self.p, &self.w);
            self.refresh_aged(win.t_us, m);
            if self.collapsed(None, m, &c, 0.05).is_some() {
                self.resample_and_move(None);
            }
        }
        est
    }

    /// The window's likelihood and its total σ.
    fn window_lik(&self, win: &Window) -> (VonMisesMixture, f64) {
        let sigma = win.sigma_rad.hypot(self.noise.floor_rad);
        (VonMisesMixture::new(sigma, self.noise.outlier), sigma)
    }

    /// ESS of the current weights after adding `phi` times the window's log-likelihood.
    fn ess_with(&mut self, phi: f64) -> f64 {
        self.scratch.clear();
        self.scratch.extend(self.logw.iter().zip(&self.ll).map(|(l, d)| l + phi * d));
        let (_, ess) = normalize(&self.scratch, &mut self.w);
        ess
    }

    /// Each particle's tempered log-likelihood of `win`, into `self.ll`.
    fn loglik(&mut self, win: &Window, lik: &(VonMisesMixture, f64)) {
        let p = &self.p;
        self.updates += p.len() as u64;
        let lam = self.noise.temper;
        match self.cfg.likelihood {
            Likelihood::VonMises => {
                let (sz, cz) = win.z_rad.sin_cos();
                let (pe, pn) = (win.east_m, win.north_m);
                // Every value is overwritten: no clearing pass.
                self.ll.resize(p.len(), 0.0);
                loglik_vm(&mut self.ll, p, &lik.0, [sz, cz, pe, pn], lam);
            }
            Likelihood::Gaussian { sigma_rad } => {
                self.ll.clear();
                self.ll.extend((0..p.len()).map(|i| {
                    let az = (p.e[i] - win.east_m).atan2(p.n[i] - win.north_m);
                    let r = wrap_pi(win.z_rad + p.b[i] - az);
                    lam * gaussian_ln(r, sigma_rad)
                }));
            }
        }
    }

    /// Log of the MH target at one state: prior + history + `applied` of the current window.
    fn log_target(&self, cur: Option<(&Window, &(VonMisesMixture, f64), f64)>, e: f64, n: f64, b: f64) -> f64 {
        if let Some((e0, e1, n0, n1)) = self.bounds
            && !(e >= e0 && e <= e1 && n >= n0 && n <= n1)
        {
            return f64::NEG_INFINITY;
        }
        let mut lt = 0.0;
        if self.cfg.heading_offset {
            lt -= 0.5 * (b / self.cfg.heading_offset_sd_rad).powi(2);
        }
        let (sb, cb) = b.sin_cos();
        let lam = self.noise.temper;
        for g in self.target_groups() {
            lt += lam * vm_ln(&g.lik, g.sz, g.cz, g.e, g.n, e, n, cb, sb);
        }
        if let Some((win, lik, applied)) = cur {
            let (sz, cz) = win.z_rad.sin_cos();
            lt += applied * lam * vm_ln(&lik.0, sz, cz, win.east_m, win.north_m, e, n, cb, sb);
        }
        lt
    }

    /// Laplace covariance of the MH target at `m`: the inverse of its Fisher information
    /// (history groups, the applied part of the current window, the offset prior).
    fn laplace_cov(&self, cur: Option<(&Window, &(VonMisesMixture, f64), f64)>, m: [f64; 3]) -> Option<[[f64; 3]; 3]> {
        let mut h = [[0.0; 3]; 3];
        let lam = self.noise.temper;
        let mut add = |pe: f64, pn: f64, info: f64| {
            let (de, dn) = (m[0] - pe, m[1] - pn);
            let d2 = (de * de + dn * dn).max(1e-6);
            let g = [-dn / d2, de / d2, 1.0];
            for a in 0..3 {
                for b in 0..3 {
                    h[a][b] += lam * info * g[a] * g[b];
                }
            }
        };
        for g in self.target_groups() {
            add(g.e, g.n, g.info);
        }
        if let Some((win, lik, applied)) = cur {
            add(win.east_m, win.north_m, applied / (lik.1 * lik.1));
        }
        if self.cfg.heading_offset {
            h[2][2] += 1.0 / self.cfg.heading_offset_sd_rad.powi(2);
        } else {
            h[2] = [0.0, 0.0, 1.0];
            h[0][2] = 0.0;
            h[1][2] = 0.0;
        }
        super::batch::inv3(&h)
    }

    /// The target's Laplace covariance when the target is localised (under 100 m RMS) and
    /// the cloud's position spread `cov` is below `ratio` of it: the cloud has collapsed.
    fn collapsed(
        &self,
        cur: Option<(&Window, &(VonMisesMixture, f64), f64)>,
        mean: [f64; 3],
        cov: &[[f64; 3]; 3],
        ratio: f64,
    ) -> Option<[[f64; 3]; 3]> {
        let lap = self.laplace_cov(cur, mean)?;
        let t = lap[0][0] + lap[1][1];
        (t < 1e4 && lap[0][0] > 0.0 && lap[1][1] > 0.0 && cov[0][0] + cov[1][1] < ratio * t).then_some(lap)
    }

    fn resample_and_move(&mut self, cur: Option<(&Window, &(VonMisesMixture, f64), f64)>) {
        let moves = self.static_target() && matches!(self.cfg.likelihood, Likelihood::VonMises);
        // The MH proposal's covariance, from the weighted cloud before resampling (only
        // when there will be a move).
        let mut cov = [[0.0; 3]; 3];
        if moves {
            let mean;
            (mean, cov) = moments(&self.p, &self.w);
            if let Some(t_us) = self.last_t_us {
                self.refresh_aged(t_us, mean);
            }
            // A cloud that has collapsed narrower than the target would propose steps too
            // short to ever widen again: once the target is localised (its Laplace spread
            // under 100 m RMS), propose with whichever of the two is wider.
            if let Some(lap) = self.collapsed(cur, mean, &cov, 0.5) {
                cov = lap;
                self.mh_scale = 1.0;
            }
        }
        resample(self.cfg.scheme, &self.w, &mut self.rng, &mut self.idx);
        self.p.gather(&self.idx, &mut self.scratch);
        self.resamples += 1;
        let n = self.p.len();
        self.logw.iter_mut().for_each(|l| *l = 0.0);
        self.w.iter_mut().for_each(|w| *w = 1.0 / n as f64);
        if !moves {
            return;
        }
        let d = if self.cfg.heading_offset { 3 } else { 2 };
        let l = cholesky3(&cov, d);
        // Random-walk MH with the cloud's covariance, scale adapted towards ~30 % acceptance.
        let base = 2.38 / (d as f64).sqrt();
        let mut lt: Vec<f64> = (0..n).map(|i| self.log_target(cur, self.p.e[i], self.p.n[i], self.p.b[i])).collect();
        for _ in 0..self.cfg.mh_sweeps {
            let s = base * self.mh_scale;
            let mut acc = 0u64;
            for i in 0..n {
                let g: [f64; 3] = [
                    StandardNormal.sample(&mut self.rng),
                    StandardNormal.sample(&mut self.rng),
                    if d == 3 { StandardNormal.sample(&mut self.rng) } else { 0.0 },
                ];
                let mut y = [self.p.e[i], self.p.n[i], self.p.b[i]];
                for r in 0..d {
                    let mut k = 0.0;
                    for (c, gv) in g.iter().enumerate().take(r + 1) {
                        k += l[r][c] * gv;
                    }
                    y[r] += s * k;
                }
                let lt_new = self.log_target(cur, y[0], y[1], y[2]);
                if lt_new - lt[i] >= self.rng.random::<f64>().max(1e-300).ln() {
                    self.p.e[i] = y[0];
                    self.p.n[i] = y[1];
                    self.p.b[i] = y[2];
                    let (sb, cb) = y[2].sin_cos();
                    self.p.cb[i] = cb;
                    self.p.sb[i] = sb;
                    lt[i] = lt_new;
                    acc += 1;
                }
            }
            self.updates += 2 * n as u64 * (self.history.groups.len() as u64 + 1);
            self.accepted += acc;
            self.proposed += n as u64;
            let rate = acc as f64 / n as f64;
            if rate < 0.15 {
                self.mh_scale = (self.mh_scale * 0.6).max(0.05);
            } else if rate > 0.45 {
                self.mh_scale = (self.mh_scale * 1.5).min(2.0);
            }
        }
    }
}

/// `λ·ln p(z | particle)` for every particle into `out`: the hot loop, vectorised.
/// `w = [sin z, cos z, platform east, platform north]`.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "aarch64+neon"))]
fn loglik_vm(out: &mut [f64], p: &Particles, lik: &VonMisesMixture, w: [f64; 4], lam: f64) {
    let n = out.len().min(p.e.len());
    let (e, nn, cb, sb) = (&p.e[..n], &p.n[..n], &p.cb[..n], &p.sb[..n]);
    let out = &mut out[..n];
    let (kappa, log_peak, ln_eps) = lik.parts();
    let k = (kappa, log_peak, ln_eps, ln_eps > f64::NEG_INFINITY);
    const F: bool = has_fma!();
    for i in 0..n {
        out[i] = lam * vm_term::<F>(e[i], nn[i], cb[i], sb[i], k, w);
    }
}

/// One particle's `ln p(z | particle)` for the vectorised loops: `k = (κ, ln peak,
/// ln ε-share, outliers on)`, `w = [sin z, cos z, platform east, platform north]`;
/// multiply–adds fused when `F`.
#[inline(always)]
fn vm_term<const F: bool>(e: f64, n: f64, cb: f64, sb: f64, k: (f64, f64, f64, bool), w: [f64; 4]) -> f64 {
    let (kappa, log_peak, ln_eps, outliers) = k;
    let [sz, cz, pe, pn] = w;
    let (de, dn) = (e - pe, n - pn);
    let d2 = mad::<F>(de, de, dn * dn).max(1e-12);
    let c = mad::<F>(cz, cb, -sz * sb);
    let s = mad::<F>(sz, cb, cz * sb);
    let x = mad::<F>(kappa, mad::<F>(c, dn, s * de) / d2.sqrt() - 1.0, log_peak);
    if outliers { ln_add_exp_with::<F>(x, ln_eps) } else { x }
}

/// `logw[i] += λ·ln p(z | particle i)` (as [`loglik_vm`]) in the same pass, returning the
/// largest finite log-weight (−∞ when none is): with AVX-512 intrinsics where the
/// processor has them ([`super::avx512`]), the rest by the portable loop.
fn loglik_vm_add(logw: &mut [f64], p: &Particles, lik: &VonMisesMixture, w: [f64; 4], lam: f64) -> f64 {
    let n = logw.len().min(p.e.len()).min(p.n.len()).min(p.cb.len()).min(p.sb.len());
    let (e, nn, cb, sb) = (&p.e[..n], &p.n[..n], &p.cb[..n], &p.sb[..n]);
    #[cfg(target_arch = "x86_64")]
    if let Some((done, max)) = super::avx512::loglik_vm_add(logw, e, nn, cb, sb, lik.parts(), w, lam) {
        let rest =
            loglik_vm_add_portable(&mut logw[done..n], &e[done..], &nn[done..], &cb[done..], &sb[done..], lik, w, lam);
        return max.max(rest);
    }
    loglik_vm_add_portable(&mut logw[..n], e, nn, cb, sb, lik, w, lam)
}

/// The portable (vectorised) form of [`loglik_vm_add`] on the columns.
#[allow(clippy::too_many_arguments)]
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "aarch64+neon"))]
fn loglik_vm_add_portable(
    logw: &mut [f64],
    e: &[f64],
    nn: &[f64],
    cb: &[f64],
    sb: &[f64],
    lik: &VonMisesMixture,
    w: [f64; 4],
    lam: f64,
) -> f64 {
    const L: usize = 8;
    let n = logw.len().min(e.len()).min(nn.len()).min(cb.len()).min(sb.len());
    let (e, nn, cb, sb) = (&e[..n], &nn[..n], &cb[..n], &sb[..n]);
    let logw = &mut logw[..n];
    let (kappa, log_peak, ln_eps) = lik.parts();
    let outliers = ln_eps > f64::NEG_INFINITY;
    let k = (kappa, log_peak, ln_eps, outliers);
    const F: bool = has_fma!();
    // Finite maxima only (NaN fails both comparisons), over L lanes so the loop vectorises.
    let mut m = [f64::NEG_INFINITY; L];
    let split = n - n % L;
    let (lw, lr) = logw.split_at_mut(split);
    let chunks = lw
        .chunks_exact_mut(L)
        .zip(e.chunks_exact(L))
        .zip(nn.chunks_exact(L))
        .zip(cb.chunks_exact(L))
        .zip(sb.chunks_exact(L));
    for ((((c, e), nn), cb), sb) in chunks {
        for j in 0..L {
            let v = mad::<F>(lam, vm_term::<F>(e[j], nn[j], cb[j], sb[j], k, w), c[j]);
            c[j] = v;
            m[j] = if v < f64::INFINITY && v > m[j] { v } else { m[j] };
        }
    }
    for (j, l) in lr.iter_mut().enumerate() {
        let i = split + j;
        let v = mad::<F>(lam, vm_term::<F>(e[i], nn[i], cb[i], sb[i], k, w), *l);
        *l = v;
        m[0] = if v < f64::INFINITY && v > m[0] { v } else { m[0] };
    }
    m.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b))
}

/// `λ`-free log-likelihood of one window (or history group) for a particle, by dot
/// products: `cos(z + b − az) = (cos(z+b)·ΔN + sin(z+b)·ΔE)/d`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn vm_ln(lik: &VonMisesMixture, sz: f64, cz: f64, pe: f64, pn: f64, e: f64, n: f64, cb: f64, sb: f64) -> f64 {
    let de = e - pe;
    let dn = n - pn;
    let d2 = de * de + dn * dn;
    let c = cz * cb - sz * sb;
    let s = sz * cb + cz * sb;
    // A particle on the platform itself (d → 0) has no direction: cos r = 0 there.
    let cos_r = (c * dn + s * de) / d2.max(1e-12).sqrt();
    lik.ln_density_cos(cos_r)
}

/// Past windows for the MH target, pooled into groups over short stretches of the path.
///
/// Windows whose platform positions lie within `merge_m` of a group's first window join
/// it (information-weighted mean direction, information summed); when the groups exceed
/// the limit, `merge_m` doubles and neighbours are merged, so a long run keeps a bounded
/// history whose groups are short against the range to the tag.
#[derive(Debug, Clone, Default)]
pub struct History {
    /// The groups.
    pub groups: Vec<Group>,
    merge_m: f64,
}

/// One group of past windows.
#[derive(Debug, Clone, Copy)]
pub struct Group {
    /// Platform east (information-weighted), m.
    pub e: f64,
    /// Platform north, m.
    pub n: f64,
    sz: f64,
    cz: f64,
    s_sum: f64,
    c_sum: f64,
    info: f64,
    e_sum: f64,
    n_sum: f64,
    e0: f64,
    n0: f64,
    outlier: f64,
    windows: i32,
    lik: VonMisesMixture,
    /// Information-weighted time, UNIX µs.
    t_us: f64,
    t_sum: f64,
}

impl Group {
    fn new(win: &Window, sigma: f64, outlier: f64) -> Group {
        let info = 1.0 / (sigma * sigma);
        let (s, c) = win.z_rad.sin_cos();
        let mut g = Group {
            e: win.east_m,
            n: win.north_m,
            sz: s,
            cz: c,
            s_sum: info * s,
            c_sum: info * c,
            info,
            e_sum: info * win.east_m,
            n_sum: info * win.north_m,
            e0: win.east_m,
            n0: win.north_m,
            outlier,
            windows: 1,
            lik: VonMisesMixture::new(sigma, outlier),
            t_us: win.t_us as f64,
            t_sum: info * win.t_us as f64,
        };
        g.refresh();
        g
    }

    fn absorb(&mut self, o: &Group) {
        self.s_sum += o.s_sum;
        self.c_sum += o.c_sum;
        self.info += o.info;
        self.e_sum += o.e_sum;
        self.n_sum += o.n_sum;
        self.t_sum += o.t_sum;
        self.windows += o.windows;
        self.refresh();
    }

    fn refresh(&mut self) {
        let z = self.s_sum.atan2(self.c_sum);
        (self.sz, self.cz) = z.sin_cos();
        self.e = self.e_sum / self.info;
        self.n = self.n_sum / self.info;
        self.t_us = self.t_sum / self.info;
        // k windows are all wild together with probability εᵏ, not ε: a group of many
        // cannot shrug off a particle far from all of them as one outlier.
        self.lik = VonMisesMixture::new(1.0 / self.info.sqrt(), self.outlier.powi(self.windows));
    }
}

impl History {
    fn push(&mut self, win: &Window, sigma: f64, outlier: f64, max_groups: usize) {
        if self.merge_m == 0.0 {
            self.merge_m = 2.0;
        }
        let g = Group::new(win, sigma, outlier);
        match self.groups.last_mut() {
            Some(last) if (win.east_m - last.e0).hypot(win.north_m - last.n0) < self.merge_m => last.absorb(&g),
            _ => self.groups.push(g),
        }
        while self.groups.len() > max_groups.max(2) {
            self.merge_m *= 2.0;
            let old = std::mem::take(&mut self.groups);
            for g in old {
                match self.groups.last_mut() {
                    Some(last) if (g.e0 - last.e0).hypot(g.n0 - last.n0) < self.merge_m => last.absorb(&g),
                    _ => self.groups.push(g),
                }
            }
        }
    }
}

/// Weighted mean and covariance of (E, N, b).
pub fn moments(p: &Particles, w: &[f64]) -> ([f64; 3], [[f64; 3]; 3]) {
    let n = p.len().min(w.len());
    if n == 0 {
        return ([f64::NAN; 3], [[f64::NAN; 3]; 3]);
    }
    // One pass about a reference particle: the cloud's offsets from it are small enough
    // (metres on a frame of kilometres) that E[d²] − E[d]² loses nothing that matters.
    let r = [p.e[0], p.n[0], p.b[0]];
    let a = weighted_moments(&p.e[..n], &p.n[..n], &p.b[..n], &w[..n], r);
    let sw = a[0];
    let md = [a[1] / sw, a[2] / sw, a[3] / sw];
    let m = [r[0] + md[0], r[1] + md[1], r[2] + md[2]];
    let c = |k: usize, x: usize, y: usize| a[k] / sw - md[x] * md[y];
    let (ee, en, eb, nn, nb, bb) = (c(4, 0, 0), c(5, 0, 1), c(6, 0, 2), c(7, 1, 1), c(8, 1, 2), c(9, 2, 2));
    (m, [[ee, en, eb], [en, nn, nb], [eb, nb, bb]])
}

/// `Σw`, `Σw·d` and `Σw·d·dᵀ` (six entries) of the offsets `d` from `r`, with eight
/// partial sums each (vectorised).
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "aarch64+neon"))]
fn weighted_moments(e: &[f64], n: &[f64], b: &[f64], w: &[f64], r: [f64; 3]) -> [f64; 10] {
    const L: usize = 8;
    let mut a = [[0.0f64; L]; 10];
    let mut add = |ej: f64, nj: f64, bj: f64, wj: f64, j: usize| {
        let (de, dn, db) = (ej - r[0], nj - r[1], bj - r[2]);
        let (we, wn, wb) = (wj * de, wj * dn, wj * db);
        a[0][j] += wj;
        a[1][j] += we;
        a[2][j] += wn;
        a[3][j] += wb;
        a[4][j] += we * de;
        a[5][j] += we * dn;
        a[6][j] += we * db;
        a[7][j] += wn * dn;
        a[8][j] += wn * db;
        a[9][j] += wb * db;
    };
    let len = e.len().min(n.len()).min(b.len()).min(w.len());
    let full = len - len % L;
    for k in (0..full).step_by(L) {
        let (ec, nc, bc, wc) = (&e[k..k + L], &n[k..k + L], &b[k..k + L], &w[k..k + L]);
        for j in 0..L {
            add(ec[j], nc[j], bc[j], wc[j], j);
        }
    }
    for k in full..len {
        add(e[k], n[k], b[k], w[k], 0);
    }
    let mut out = [0.0; 10];
    for (o, v) in out.iter_mut().zip(&a) {
        *o = v.iter().sum();
    }
    out
}

/// Lower Cholesky factor of the leading `d×d` block (jittered when not positive definite).
fn cholesky3(c: &[[f64; 3]; 3], d: usize) -> [[f64; 3]; 3] {
    let mut l = [[0.0; 3]; 3];
    for i in 0..d {
        for j in 0..=i {
            let mut s = c[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                l[i][i] = s.max(1e-12 * (1.0 + c[i][i].abs())).sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::localize::motion::Stationary;

    /// Windows from a circle of radius 60 m around a tag at (10, 20), σ = 1°.
    fn circle_windows(bias_rad: f64) -> Vec<Window> {
        let mut rng = FilterRng::seed_from_u64(9);
        (0..400)
            .map(|k| {
                let a = k as f64 / 400.0 * std::f64::consts::TAU;
                let (e, n) = (60.0 * a.sin(), 60.0 * a.cos());
                let az = (10.0 - e).atan2(20.0 - n);
                let g: f64 = StandardNormal.sample(&mut rng);
                Window {
                    t_us: k * 500_000,
                    east_m: e,
                    north_m: n,
                    z_rad: wrap_pi(az - bias_rad + 1f64.to_radians() * g),
                    sigma_rad: 1f64.to_radians(),
                    n: 100,
                    confidence: 0.9,
                }
            })
            .collect()
    }

    #[test]
    fn converges_on_a_circle_and_finds_the_heading_offset() {
        for seed in 1..=3 {
            let cfg = FilterConfig { particles: 20_000, seed, ..Default::default() };
            let mut f = ParticleFilter::new(cfg, NoiseModel::default(), Box::new(Stationary));
            let mut last = None;
            for w in circle_windows(4f64.to_radians()) {
                last = Some(f.step(&w));
            }
            let e = last.unwrap();
            let err = (e.east_m - 10.0).hypot(e.north_m - 20.0);
            let sd = (e.cov[0][0] + e.cov[1][1]).sqrt();
            assert!(err < 4.0 * sd.max(0.05), "seed {seed}: error {err} m, sd {sd} m");
            assert!(err < 1.0, "seed {seed}: error {err} m");
            assert!((e.heading_offset_rad.to_degrees() - 4.0).abs() < 0.5, "{}", e.heading_offset_rad.to_degrees());
        }
    }

    /// The likelihood pass (AVX-512 where the processor has it) against the portable
    /// loop, over particles near and far, on and off the bearing, and a NaN.
    #[test]
    fn likelihood_pass_matches_the_portable_loop() {
        let mut rng = FilterRng::seed_from_u64(3);
        let n = 16 * 50 + 5;
        let mut p = Particles::default();
        for i in 0..n {
            let r = 10f64.powf(rng.random::<f64>() * 4.0 - 1.0);
            let a = rng.random::<f64>() * std::f64::consts::TAU;
            p.e.push(r * a.sin());
            p.n.push(r * a.cos());
            p.b.push(if i % 7 == 0 { 0.3 } else { 0.01 * (i % 5) as f64 });
        }
        p.e[17] = f64::NAN;
        p.refresh_trig();
        for (sigma_deg, eps) in [(0.2, 0.02), (3.0, 0.001), (20.0, 0.3)] {
            let lik = VonMisesMixture::new(f64::to_radians(sigma_deg), eps);
            let z: f64 = 0.7;
            let w = [z.sin(), z.cos(), 3.0, -2.0];
            let start: Vec<f64> = (0..n).map(|i| -(i as f64) * 0.01).collect();
            let (mut a, mut b) = (start.clone(), start.clone());
            let ma = loglik_vm_add(&mut a, &p, &lik, w, 0.7);
            let mb = loglik_vm_add_portable(&mut b, &p.e, &p.n, &p.cb, &p.sb, &lik, w, 0.7);
            assert!(a[17].is_nan() && b[17].is_nan());
            for i in (0..n).filter(|&i| i != 17) {
                assert!((a[i] - b[i]).abs() < 1e-6 * (1.0 + b[i].abs()), "σ {sigma_deg}°, {i}: {} {}", a[i], b[i]);
            }
            assert!((ma - mb).abs() < 1e-6 * (1.0 + mb.abs()) && ma.is_finite(), "{ma} {mb}");
        }
    }

    #[test]
    fn wild_bearings_do_not_collapse_the_cloud() {
        let mut ws = circle_windows(0.0);
        for (k, w) in ws.iter_mut().enumerate() {
            if k % 10 == 3 {
                w.z_rad = wrap_pi(w.z_rad + 2.0);
            }
        }
        let cfg = FilterConfig { particles: 20_000, ..Default::default() };
        let mut f = ParticleFilter::new(cfg, NoiseModel::default(), Box::new(Stationary));
        let e = ws.iter().map(|w| f.step(w)).last().unwrap();
        assert!((e.east_m - 10.0).hypot(e.north_m - 20.0) < 1.5, "{e:?}");
    }
}
