//! What every reported covariance takes beyond the estimator's own: the region's
//! widening (the noise model's covariance is `region` times too sharp where the errors
//! are slow: [`super::batch::region_widening`]), and the heading-offset model the data did
//! not choose ([`super::locate::learn`]), in proportion to its posterior probability.
//!
//! The second is Bayesian model averaging's mean square error about the reported point:
//! with the chosen model's covariance `C` and the other's fit at `μ₀` with covariance
//! `Σ₀` and posterior weight `w`, the reported covariance is
//! `(1 − w)·C + w·(Σ₀ + d dᵀ)`, `d = μ₀ − x̂`. Where the data decide (a circle around
//! the tag: `w` below 1 %) it changes nothing; where they cannot tell an offset from a
//! shift of the position (a far tag, a short pass), the ellipse reaches over both
//! answers as far as the other is likely.
//!
//! Third, the platform's own position error ([`super::gps_error`]): the covariance it
//! gives the estimate over the windows up to the estimate's time, added.

use super::Estimate;
use super::batch::BatchFit;
use super::gps_error::{GpsStep, apply_gps};

/// The widening of a run's estimates.
#[derive(Debug, Clone, PartialEq)]
pub struct Widening {
    /// The region's factor on the estimator's covariance, ≥ 1.
    pub region: f64,
    /// The model not chosen, its batch fit (covariance not yet widened by `region`), and
    /// its posterior probability.
    pub other: Option<(BatchFit, f64)>,
    /// The platform's slow position error after each window
    /// ([`super::gps_error::gps_steps`]); empty for none.
    pub gps: Vec<GpsStep>,
}

impl Default for Widening {
    fn default() -> Self {
        Widening { region: 1.0, other: None, gps: Vec::new() }
    }
}

impl Widening {
    /// The reported estimate: `e`'s covariance (the estimator's own) widened.
    pub fn apply(&self, e: &Estimate) -> Estimate {
        let own = e.cov.map(|row| row.map(|c| c * self.region));
        let cov = match self.other {
            Some((f, w)) if w > 0.0 => {
                let (d, s) = (self.shift(e, &f), f.cov_en());
                let mut c = [[0.0; 2]; 2];
                for a in 0..2 {
                    for b in 0..2 {
                        c[a][b] = (1.0 - w) * own[a][b] + w * (s[a][b] * self.region + d[a] * d[b]);
                    }
                }
                c
            }
            _ => own,
        };
        let cov = match self.gps_at(e.t_us) {
            Some(g) => apply_gps(cov, g),
            None => cov,
        };
        Estimate { cov, ..*e }
    }

    /// The platform's error as of `t_us`: after the last window at or before it.
    pub fn gps_at(&self, t_us: i64) -> Option<&GpsStep> {
        let k = self.gps.partition_point(|x| x.t_us <= t_us);
        k.checked_sub(1).map(|k| &self.gps[k])
    }

    /// The estimator's own estimate back from a reported one, without the platform's
    /// error ([`Widening::apply`]'s inverse where that error raised nothing, at the same
    /// position). It is for moving an estimate (to the posterior's mode) before
    /// [`Widening::apply`] is applied again, so the platform's error is left in place:
    /// that step takes the larger of it and what it finds, and so does not count it twice.
    pub fn remove(&self, e: &Estimate) -> Estimate {
        let mut c = e.cov;
        if let Some((f, w)) = self.other
            && w > 0.0
        {
            let (d, s) = (self.shift(e, &f), f.cov_en());
            for a in 0..2 {
                for b in 0..2 {
                    c[a][b] = (c[a][b] - w * (s[a][b] * self.region + d[a] * d[b])) / (1.0 - w);
                }
            }
        }
        Estimate { cov: c.map(|row| row.map(|x| x / self.region)), ..*e }
    }

    fn shift(&self, e: &Estimate, f: &BatchFit) -> [f64; 2] {
        [f.east_m - e.east_m, f.north_m - e.north_m]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::localize::test_estimate as est;

    /// The mixture's second moment about the reported point, checked against the
    /// moments of samples drawn from it; and `remove` undoes `apply`.
    #[test]
    fn the_widened_covariance_is_the_mixtures_second_moment() {
        use rand::{RngExt, SeedableRng};
        use rand_distr::{Distribution, Normal};
        let other = BatchFit {
            east_m: 30.0,
            north_m: -10.0,
            heading_offset_rad: 0.05,
            cov: [[16.0, 2.0, 0.0], [2.0, 9.0, 0.0], [0.0, 0.0, 1e-4]],
            cost: 0.0,
            iterations: 1,
        };
        let w = Widening { region: 1.5, other: Some((other, 0.3)), gps: Vec::new() };
        let e = est(0.0, 0.0, [[4.0, 0.0], [0.0, 1.0]]);
        let out = w.apply(&e);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(5);
        let g = Normal::new(0.0, 1.0).unwrap();
        let (mut m, n) = ([[0.0; 2]; 2], 200_000);
        for _ in 0..n {
            let (mu, c) = if rng.random::<f64>() < 0.3 {
                ([30.0, -10.0], [[16.0 * 1.5, 2.0 * 1.5], [2.0 * 1.5, 9.0 * 1.5]])
            } else {
                ([0.0, 0.0], [[6.0, 0.0], [0.0, 1.5]])
            };
            // Cholesky of the 2×2.
            let l00 = f64::sqrt(c[0][0]);
            let l10 = c[1][0] / l00;
            let l11 = (c[1][1] - l10 * l10).sqrt();
            let (z0, z1) = (g.sample(&mut rng), g.sample(&mut rng));
            let x = [mu[0] + l00 * z0, mu[1] + l10 * z0 + l11 * z1];
            for a in 0..2 {
                for b in 0..2 {
                    m[a][b] += x[a] * x[b] / n as f64;
                }
            }
        }
        for a in 0..2 {
            for b in 0..2 {
                assert!(
                    (m[a][b] - out.cov[a][b]).abs() < 0.03 * out.cov[a][a].max(out.cov[b][b]),
                    "{m:?} {:?}",
                    out.cov
                );
            }
        }
        let back = w.remove(&out);
        for a in 0..2 {
            for b in 0..2 {
                assert!((back.cov[a][b] - e.cov[a][b]).abs() < 1e-9);
            }
        }
        // No other model: the region alone.
        let r = Widening { region: 2.0, ..Default::default() }.apply(&e);
        assert_eq!(r.cov, [[8.0, 0.0], [0.0, 2.0]]);
    }
}
