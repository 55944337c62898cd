//! The move of resample–move (Gilks & Berzuini 2001): random-walk Metropolis–Hastings
//! sweeps over the whole cloud towards a [`Target`], the posterior so far.
//!
//! Proposals are Gaussian with the cloud's covariance (or the target's Laplace covariance
//! where the cloud has collapsed, chosen by the caller), scaled by `2.38/√d` and by a
//! factor adapted towards 15–45 % acceptance (Roberts, Gelman & Gilks 1997). An MH move
//! leaves the posterior exact where blind jitter would forget past windows a little at
//! every resampling.

use super::linalg::cholesky3;
use super::model::Target;
use super::motion::{FilterRng, Particles};
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

/// The MH kernel's state: its adapted scale and its counts.
#[derive(Debug, Clone)]
pub struct MhKernel {
    /// Scale of the proposal relative to `2.38/√d` times the covariance's factor.
    pub scale: f64,
    /// Proposals accepted so far.
    pub accepted: u64,
    /// Proposals made so far.
    pub proposed: u64,
}

impl Default for MhKernel {
    fn default() -> Self {
        MhKernel { scale: 1.0, accepted: 0, proposed: 0 }
    }
}

impl MhKernel {
    /// Acceptance rate so far (0 before any proposal).
    pub fn acceptance(&self) -> f64 {
        if self.proposed == 0 { 0.0 } else { self.accepted as f64 / self.proposed as f64 }
    }

    /// `sweeps` sweeps over every particle of `p` towards `target`, proposing with the
    /// covariance `cov` over the first `d` coordinates (2: position; 3: with the heading
    /// offset). Each sweep adapts the scale by the sweep's acceptance.
    pub fn sweep(
        &mut self,
        p: &mut Particles,
        target: &Target,
        cov: &[[f64; 3]; 3],
        d: usize,
        sweeps: usize,
        rng: &mut FilterRng,
    ) {
        let n = p.len();
        let l = cholesky3(cov, d);
        let base = 2.38 / (d as f64).sqrt();
        let mut lt: Vec<f64> = (0..n).map(|i| target.ln(p.e[i], p.n[i], p.b[i])).collect();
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
                    p.e[i] = y[0];
                    p.n[i] = y[1];
                    p.b[i] = y[2];
                    let (sb, cb) = y[2].sin_cos();
                    p.cb[i] = cb;
                    p.sb[i] = sb;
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::localize::history::History;
    use crate::localize::observe::Window;
    use rand::SeedableRng;

    /// Started all at one point, MH sweeps towards two crossing bearings spread the cloud
    /// to the target's Laplace covariance (σ 1 m east, 2 m north), with its mean on the
    /// crossing.
    #[test]
    fn sweeps_spread_a_point_cloud_to_the_target() {
        let mut h = History::default();
        let south = Window::at(0.0, 0.0, 0.0, 0.01);
        let west = Window { east_m: -100.0, north_m: 100.0, z_rad: std::f64::consts::FRAC_PI_2, ..south };
        h.push(&south, 0.01, 0.0, 8);
        h.push(&west, 0.02, 0.0, 8);
        let t = Target { bounds: None, heading_sd_rad: None, temper: 1.0, groups: &h.groups, current: None };
        let n = 4000;
        let mut p = Particles { e: vec![0.0; n], n: vec![100.0; n], b: vec![0.0; n], ..Default::default() };
        p.refresh_trig();
        let lap = t.laplace_cov([0.0, 100.0, 0.0]).unwrap();
        let mut k = MhKernel::default();
        k.sweep(&mut p, &t, &lap, 2, 60, &mut FilterRng::seed_from_u64(5));
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        let var = |x: &[f64]| {
            let m = mean(x);
            x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64
        };
        assert!(mean(&p.e).abs() < 0.1 && (mean(&p.n) - 100.0).abs() < 0.2, "{} {}", mean(&p.e), mean(&p.n));
        assert!((var(&p.e) / 1.0 - 1.0).abs() < 0.15, "{}", var(&p.e));
        assert!((var(&p.n) / 4.0 - 1.0).abs() < 0.15, "{}", var(&p.n));
        assert!(k.acceptance() > 0.1 && k.acceptance() < 0.7, "{}", k.acceptance());
        assert!(p.b.iter().all(|&b| b == 0.0));
    }
}
