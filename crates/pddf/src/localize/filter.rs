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
//! Metropolis–Hastings steps ([`super::mh`]; resample–move, Gilks & Berzuini 2001) whose target is the
//! whole posterior so far ([`super::model::Target`]): the prior, every past window (kept as a [`History`] of
//! groups pooled over a few metres of platform motion, at most `history_groups` of them)
//! and the part of the current window already applied. Blind jitter (Liu–West,
//! "roughening") would forget the past windows a little at every resampling and let the
//! cloud drift after the latest bearing; an MH move keeps the posterior exact. For a
//! stationary tag each move starts with a guided sweep, an independence sampler about
//! the target's mode ([`super::mh::MhKernel::guided_sweep`]): random-walk steps sized
//! from a cloud still as wide as the search square never propose the few square metres a
//! flat tempered likelihood's posterior occupies.
//! A window sharp enough to leave fewer than `resample_below·N` effective particles is
//! applied in fractions (adaptive tempering) with a resample–move between them, so an
//! early, narrow bearing never throws away the particles a later one needs. A tag on a
//! random walk is moved the same way, towards the posterior of its *current* position:
//! each past group then counts with its σ² grown by the walk's spread since, `q²τ/d²`
//! (its own motion noise, a tenth of a metre a step, could never refine a starting
//! lattice of metres-wide cells). The paper's model is diversified by its own large
//! motion noise alone.

use super::history::{Group, History};
use super::mh::{GUIDE_WIDER, IS_DRAWS, MhKernel, importance_covariance};
use super::model::{Likelihood, Moves, Prior, Target, WindowLik, window_lik};
use super::motion::{FilterRng, MotionModel, Particles};
use super::normals::Normals;
use super::observe::Window;
use super::resample::{Scheme, normalize, normalize_from_max, resample};
use super::weights::{loglik_gaussian, loglik_vm, loglik_vm_add, moments};
use super::{Estimate, NoiseModel};
use rand::SeedableRng;

/// Settings of one filter run: the algorithm's choices and the model's prior and
/// likelihood (its motion and noise are given to [`ParticleFilter::new`]).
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
    /// How the cloud is kept diverse: resampling alone, or resample–move with tempering.
    pub moves: Moves,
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
            moves: Moves::ResampleMove { walk_speed_mps: 0.0 },
            mh_sweeps: 2,
            history_groups: 96,
            heading_offset: true,
            heading_offset_sd_rad: 10f64.to_radians(),
            likelihood: Likelihood::VonMises,
            prior: Prior::Grid { east_m: 0.0, north_m: 0.0, size_m: 2000.0 },
        }
    }
}

impl FilterConfig {
    /// The heading offset's prior 1-σ, radians, where the offset is estimated.
    fn heading_sd(&self) -> Option<f64> {
        self.heading_offset.then_some(self.heading_offset_sd_rad)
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
    mh: MhKernel,
}

impl ParticleFilter {
    /// Draws the starting cloud.
    pub fn new(cfg: FilterConfig, noise: NoiseModel, motion: Box<dyn MotionModel>) -> Self {
        let n = cfg.particles.max(1);
        let mut rng = FilterRng::seed_from_u64(cfg.seed);
        let p = cfg.prior.draw(n, cfg.heading_sd(), &mut rng);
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
            mh: MhKernel::default(),
        }
    }

    /// The particles and their current normalised weights.
    pub fn cloud(&self) -> (&Particles, &[f64]) {
        (&self.p, &self.w)
    }

    /// About `max` particles of the cloud (east, north), every k-th with a weight.
    pub fn thinned_cloud(&self, max: usize) -> Vec<(f64, f64)> {
        let (p, wts) = self.cloud();
        let stride = (p.len() / max.max(1)).max(1);
        (0..p.len()).step_by(stride).filter(|&i| wts[i] > 0.0).map(|i| (p.e[i], p.n[i])).collect()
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

    /// MH acceptance rate so far.
    pub fn acceptance(&self) -> f64 {
        self.mh.acceptance()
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

    /// Whether the cloud is moved by MH after resampling and sharp windows are tempered
    /// ([`Moves::ResampleMove`] with the von Mises likelihood).
    fn moves(&self) -> bool {
        matches!(self.cfg.moves, Moves::ResampleMove { .. })
    }

    /// Ages the history for a random walk at `t_us`, seen from the cloud's mean `m`
    /// (nothing for a stationary tag).
    fn refresh_aged(&mut self, t_us: i64, m: [f64; 3]) {
        let q = match self.cfg.moves {
            Moves::ResampleMove { walk_speed_mps } => walk_speed_mps.max(0.0),
            Moves::None => 0.0,
        };
        self.history.aged_into(t_us, m, q, &mut self.aged);
    }

    /// The MH target: the prior, the history (aged for a random walk), and `current`.
    fn target<'a>(&'a self, current: Option<(&'a Window, &'a WindowLik, f64)>) -> Target<'a> {
        Target {
            bounds: self.cfg.prior.bounds(),
            heading_sd_rad: self.cfg.heading_sd(),
            temper: self.noise.temper,
            groups: if self.aged.is_empty() { &self.history.groups } else { &self.aged },
            current,
        }
    }

    /// The last estimate again after a final resample–move of `sweeps` MH sweeps (for
    /// the tags whose cloud is moved, see [`Moves`]; `None` otherwise or before any
    /// step). The cloud's particles descend from few ancestors after the last
    /// resamplings; the extra sweeps let them spread over the posterior again, so the
    /// mean carries less Monte-Carlo noise (two runs from different starting squares or
    /// seeds then agree more closely). The sweeps target the history's pooled groups, not
    /// the windows: where the pooling had to be coarse, that target is off, and a mean
    /// moved by more than `max_shift` of the cloud's spread (Mahalanobis) declines the
    /// polish, and so does a cloud made more than [`GUIDE_WIDER`] times wider (trace):
    /// the pooled target is then wider than the posterior the weights had (a 600 s
    /// circle at 5,000 particles: 0.3 m² before, 13 m² after). The cloud is put back as
    /// it was and `None` returned.
    pub fn polish(&mut self, sweeps: usize, max_shift: f64) -> Option<Estimate> {
        let t_us = self.last_t_us?;
        if !self.moves() || !matches!(self.cfg.likelihood, Likelihood::VonMises) {
            return None;
        }
        let before = (self.p.clone(), self.w.clone(), self.logw.clone(), self.mh.scale);
        let was = self.estimate(t_us, 0.0);
        self.resample_and_move(None, sweeps);
        let est = self.estimate(t_us, self.p.len() as f64);
        let m2 = super::mahalanobis2(&was.cov, est.east_m - was.east_m, est.north_m - was.north_m);
        let trace = |e: &Estimate| e.cov[0][0] + e.cov[1][1];
        if m2 < max_shift * max_shift && trace(&est) <= GUIDE_WIDER * trace(&was) {
            return Some(est);
        }
        (self.p, self.w, self.logw, self.mh.scale) = before;
        None
    }

    /// The final estimate of a stationary tag at the mode of the posterior over every
    /// window in `windows` (groups pooled within 2 m of platform motion only, not into the
    /// history's `history_groups`), climbed from `est` ([`Target::mode`]); its covariance
    /// that target's own about the mode, importance-sampled with the cloud's second
    /// moment about it as the scale ([`importance_covariance`]; the cloud's where too few
    /// draws count): the cloud is the posterior only as far as its sweeps mixed, and a
    /// small cloud over a long run had kept 22 times the variance (a 600 s circle at
    /// 5,000 particles: 6.7 m² against 0.3 m²). A tempered posterior is wide, and
    /// where bearing geometry bends it (a banana along the range) its mean sits off its
    /// mode by a share of that width: on a 120 s line without a heading (a 12° floor from
    /// the course over ground) the mean was 1.4 m off on average (geometric mean over ten
    /// seeds), the mode 1.05 m, as the batch fit. `None` for a walking tag, without
    /// moves, or where the climb fails or ends outside the cloud's 95 % ellipse about
    /// `est` (another mode than the cloud's).
    pub fn at_mode(&self, windows: &[Window], est: &Estimate) -> Option<Estimate> {
        if !self.climbs() {
            return None;
        }
        let mut all = History::default();
        for w in windows {
            all.push(w, window_lik(w, &self.noise).sigma_rad, self.noise.outlier, usize::MAX);
        }
        self.mode_of(&Target { groups: &all.groups, ..self.target(None) }, est)
    }

    /// [`ParticleFilter::at_mode`] over the filter's own history (its pooled groups), for
    /// an estimate while the input still grows: no window need be kept.
    pub fn at_mode_of_history(&self, est: &Estimate) -> Option<Estimate> {
        if !self.climbs() {
            return None;
        }
        self.mode_of(&self.target(None), est)
    }

    /// Whether the posterior's mode is an estimate: a stationary tag, moves, von Mises.
    fn climbs(&self) -> bool {
        let walking = matches!(self.cfg.moves, Moves::ResampleMove { walk_speed_mps } if walk_speed_mps > 0.0);
        self.moves() && !walking && matches!(self.cfg.likelihood, Likelihood::VonMises)
    }

    /// The mode of `t` climbed from `est`, with `est`'s covariance about it; `None` where
    /// the climb fails or ends outside `est`'s 95 % ellipse.
    fn mode_of(&self, t: &Target, est: &Estimate) -> Option<Estimate> {
        let (m, lap) = t.mode([est.east_m, est.north_m, est.heading_offset_rad])?;
        let (de, dn) = (m[0] - est.east_m, m[1] - est.north_m);
        if !m.iter().all(|x| x.is_finite()) || !super::Ellipse::contains(&est.cov, 0.95, de, dn) {
            return None;
        }
        // The cloud's second moment about the mode, and the target's own measured with
        // it (and the Laplace covariance) as the proposal's scale: the cloud's spread is
        // the posterior's only as far as its sweeps mixed.
        let (mean, c3) = moments(&self.p, &self.w);
        let d: [f64; 3] = std::array::from_fn(|r| mean[r] - m[r]);
        let scale: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| c3[r][c] + d[r] * d[c] + lap[r][c]));
        let dims = if self.cfg.heading_offset { 3 } else { 2 };
        let mut rng = FilterRng::seed_from_u64(self.cfg.seed ^ 0x5eed_15c0);
        let c = est.cov;
        let about = [[c[0][0] + de * de, c[0][1] + de * dn], [c[1][0] + de * dn, c[1][1] + dn * dn]];
        // Where the cloud is so much wider than the target that too few draws count,
        // the target's own Laplace covariance, doubled, sets the scale instead.
        let doubled = lap.map(|row| row.map(|v| 2.0 * v));
        let measured = importance_covariance(t, m, &scale, dims, IS_DRAWS, &mut rng)
            .or_else(|| importance_covariance(t, m, &doubled, dims, IS_DRAWS, &mut rng));
        let (cov, heading_offset_sd_rad) = match measured {
            Some((c, _)) => ([[c[0][0], c[0][1]], [c[1][0], c[1][1]]], if dims == 3 { c[2][2].sqrt() } else { 0.0 }),
            None => (about, est.heading_offset_sd_rad),
        };
        Some(Estimate { east_m: m[0], north_m: m[1], heading_offset_rad: m[2], cov, heading_offset_sd_rad, ..*est })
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
        let lik = window_lik(win, &self.noise);
        // Without moves (a bootstrap filter) the window is never tempered: its
        // log-likelihood goes straight into the log-weights in one pass (which also finds
        // their maximum).
        if !self.moves() && matches!(self.cfg.likelihood, Likelihood::VonMises) {
            let (sz, cz) = win.z_rad.sin_cos();
            self.updates += self.p.len() as u64;
            let lam = self.noise.temper;
            let max = loglik_vm_add(&mut self.logw, &self.p, &lik.mix, [sz, cz, win.east_m, win.north_m], lam);
            let (_, ess) = normalize_from_max(&self.logw, max, &mut self.w);
            return self.finish_step(win, &lik, ess, target);
        }
        let (mut remaining, mut applied, mut stages) = (1.0f64, 0.0f64, 0);
        loop {
            self.loglik(win, &lik);
            let mut phi = remaining;
            if self.moves() && stages < 30 && self.ess_with(phi) < target {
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
            self.resample_and_move(Some((win, &lik, applied)), self.cfg.mh_sweeps);
        }
        let (_, ess) = normalize(&self.logw, &mut self.w);
        self.finish_step(win, &lik, ess, target)
    }

    /// The end of a step once the window is in the weights: the estimate, the history,
    /// resampling when the ESS is below `target` (or the cloud has collapsed).
    fn finish_step(&mut self, win: &Window, lik: &WindowLik, ess: f64, target: f64) -> Estimate {
        let est = self.estimate(win.t_us, ess);
        if self.moves() {
            self.history.push(win, lik.sigma_rad, self.noise.outlier, self.cfg.history_groups);
        }
        if ess < target {
            self.resample_and_move(None, self.cfg.mh_sweeps);
        } else if self.moves() && self.history.groups.len() >= 3 {
            // Equal particles keep equal weights, so a collapsed cloud would never be
            // resampled (nor moved) again: check it against the target every step (a
            // twentieth of the target's variance: a prior's edge can trim the cloud to a
            // fraction of the untruncated Laplace spread without anything being wrong).
            let (m, c) = moments(&self.p, &self.w);
            self.refresh_aged(win.t_us, m);
            if self.target(None).collapsed(m, &c, 0.05).is_some() {
                self.resample_and_move(None, self.cfg.mh_sweeps);
            }
        }
        est
    }

    /// ESS of the current weights after adding `phi` times the window's log-likelihood.
    fn ess_with(&mut self, phi: f64) -> f64 {
        self.scratch.clear();
        self.scratch.extend(self.logw.iter().zip(&self.ll).map(|(l, d)| l + phi * d));
        let (_, ess) = normalize(&self.scratch, &mut self.w);
        ess
    }

    /// Each particle's tempered log-likelihood of `win`, into `self.ll`.
    fn loglik(&mut self, win: &Window, lik: &WindowLik) {
        let p = &self.p;
        self.updates += p.len() as u64;
        let lam = self.noise.temper;
        match self.cfg.likelihood {
            Likelihood::VonMises => {
                let (sz, cz) = win.z_rad.sin_cos();
                // Every value is overwritten: no clearing pass.
                self.ll.resize(p.len(), 0.0);
                loglik_vm(&mut self.ll, p, &lik.mix, [sz, cz, win.east_m, win.north_m], lam);
            }
            Likelihood::Gaussian { sigma_rad } => {
                loglik_gaussian(&mut self.ll, p, win.z_rad, win.east_m, win.north_m, sigma_rad, lam)
            }
        }
    }

    /// Resamples, then (with moves and the von Mises likelihood) moves the cloud by
    /// `sweeps` MH sweeps towards the posterior so far, `cur` being the current window
    /// and the fraction of it applied.
    fn resample_and_move(&mut self, cur: Option<(&Window, &WindowLik, f64)>, sweeps: usize) {
        let moves = self.moves() && matches!(self.cfg.likelihood, Likelihood::VonMises);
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
            if let Some(lap) = self.target(cur).collapsed(mean, &cov, 0.5) {
                cov = lap;
                self.mh.scale = 1.0;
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
        // The kernel moves the particles while the target borrows the history: take the
        // cloud out for the sweep.
        let mut p = std::mem::take(&mut self.p);
        let mut rng = self.rng.clone();
        let mut mh = self.mh.clone();
        // Guided sweeps only where the target is the posterior (up to the history's
        // pooling): a stationary tag. For a walking tag the aged history is an
        // approximation that local steps nudge the cloud towards while its weights keep
        // the filter's own account; jumping the whole cloud onto it lost the walk's
        // track (the towers' walking animal: 63 → 92 m median).
        let guide = !matches!(self.cfg.moves, Moves::ResampleMove { walk_speed_mps } if walk_speed_mps > 0.0);
        let guided_before = mh.guided_proposed;
        mh.sweep(&mut p, &self.target(cur), &cov, d, sweeps, guide, &mut rng);
        // A guided sweep evaluates the target once per particle, as a walk's sweep does.
        let swept = sweeps as u64 + (mh.guided_proposed - guided_before) / n.max(1) as u64;
        (self.p, self.rng, self.mh) = (p, rng, mh);
        self.updates += (2 * n as u64 * (self.history.groups.len() as u64 + 1)) * swept;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::angle::wrap_pi;
    use crate::localize::motion::Stationary;
    use rand_distr::{Distribution, StandardNormal};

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
                    platform: 0,
                }
            })
            .collect()
    }

    /// Exact bearings from a 60 m line to a tag 150 m off it, at λ = 0.05: the tempered
    /// posterior is a banana along the range, its mode at the tag (every residual 0) and
    /// its mean pulled off (1.5–3.3 m over these seeds); the final estimate is the mode
    /// (2 mm off), with the posterior's spread about it. A walking tag keeps its mean.
    #[test]
    fn the_final_estimate_is_the_mode_not_the_bent_mean() {
        let noise = NoiseModel { floor_rad: 0.0, temper: 0.05, outlier: 0.02 };
        let ws: Vec<Window> = (0..240)
            .map(|k| {
                let e = -30.0 + 60.0 * k as f64 / 239.0;
                Window {
                    t_us: k * 500_000,
                    east_m: e,
                    north_m: 0.0,
                    z_rad: (0.0 - e).atan2(150.0),
                    sigma_rad: 2f64.to_radians(),
                    n: 100,
                    confidence: 0.9,
                    platform: 0,
                }
            })
            .collect();
        for seed in 1..=3 {
            let cfg = FilterConfig { particles: 20_000, seed, ..Default::default() };
            let mut f = ParticleFilter::new(cfg.clone(), noise, Box::new(Stationary));
            let stepped = ws.iter().map(|w| f.step(w)).last().unwrap();
            let mean = f.polish(crate::localize::locate::FINAL_SWEEPS, 0.2).unwrap_or(stepped);
            let mode = f.at_mode(&ws, &mean).unwrap();
            let off = |e: &Estimate| e.east_m.hypot(e.north_m - 150.0);
            assert!(
                off(&mode) < 0.05 && off(&mean) > 1.0,
                "seed {seed}: mean {:.2} m off, mode {:.2} m off",
                off(&mean),
                off(&mode)
            );
            // The target's spread about the mode, importance-sampled, against the cloud's
            // second moment about it (the cloud has had its sweeps: the two measure the
            // same posterior, each to a few per cent).
            let (de, dn) = (mean.east_m - mode.east_m, mean.north_m - mode.north_m);
            for (got, cloud) in [(mode.cov[0][0], mean.cov[0][0] + de * de), (mode.cov[1][1], mean.cov[1][1] + dn * dn)]
            {
                assert!(
                    (got / cloud - 1.0).abs() < 0.15,
                    "seed {seed}: {:?} against the cloud's {:?}",
                    mode.cov,
                    mean.cov
                );
            }
            let walking = FilterConfig { moves: Moves::ResampleMove { walk_speed_mps: 0.1 }, ..cfg };
            assert!(ParticleFilter::new(walking, noise, Box::new(Stationary)).at_mode(&ws, &mean).is_none());
        }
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

    /// A flat tempered likelihood (λ = 0.01, as a learned λ is for strongly correlated
    /// errors) over the default 2 km square: the posterior's bulk is about a metre wide,
    /// and a cloud moved by random-walk steps alone stayed 400 m wide (RMS) to the end,
    /// nearly all its weight far from the tag. The guided sweeps bring it in. The
    /// tempered mixture keeps about 10⁻³ of its mass on the outlier floor over the whole
    /// square (every window wild, εᴺᐧλ), which is what the covariance then reports; the
    /// test holds the bulk and the mean.
    #[test]
    fn a_flat_tempered_likelihood_still_localises() {
        let noise = NoiseModel { floor_rad: 0.0, temper: 0.01, outlier: 0.05 };
        for seed in 1..=3 {
            let cfg = FilterConfig { particles: 20_000, seed, ..Default::default() };
            let mut f = ParticleFilter::new(cfg, noise, Box::new(Stationary));
            let stepped = circle_windows(0.0).iter().map(|w| f.step(w)).last().unwrap();
            let e = f.polish(crate::localize::locate::FINAL_SWEEPS, 0.2).unwrap_or(stepped);
            let err = (e.east_m - 10.0).hypot(e.north_m - 20.0);
            let (p, w) = f.cloud();
            let near: f64 = (0..p.len()).filter(|&i| (p.e[i] - 10.0).hypot(p.n[i] - 20.0) < 5.0).map(|i| w[i]).sum();
            assert!(err < 2.0 && near > 0.98, "seed {seed}: error {err} m, weight within 5 m {near}");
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
