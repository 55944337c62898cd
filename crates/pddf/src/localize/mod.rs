//! The localizer: bearings plus the platform's track → the tag's position, with an
//! honest uncertainty.
//!
//! ```text
//! bearings CSV ─┐
//!               ├─ observe: pose at each bearing, world azimuth, pooled windows
//! track ────────┘      │      (where each row is weighed: signal or noise)
//!                      ├─ batch: robust ML fit (Huber/Andrews), learned noise model, CRLB
//!                      └─ filter: the SMC loop, one step per window → one Estimate each
//!                            ├─ model: prior, likelihood, the posterior so far (Target)
//!                            ├─ motion: how the tag moves (where the cloud moves in time)
//!                            ├─ weights: each particle's likelihood into its log-weight
//!                            ├─ resample: normalising, ESS, the resampling schemes
//!                            ├─ history: past windows pooled for the MH target
//!                            └─ mh: resample–move's MH sweeps (where the cloud moves
//!                                   towards the posterior)
//! ```
//!
//! [`locate`] runs one of these end to end (and holds the one place a run's options
//! become the filter's configuration, [`locate::filter_setup`]); [`online`] runs the
//! same filter on inputs that are still growing; [`checks`] gives the default search
//! square and the checks an estimate must pass; [`clock`] finds a clock offset between
//! bearings and track; [`ambiguity`] turns bearings known only up to 360°/M back; [`lenth`] is Lenth's classic triangulation (MLE, Huber, Andrews)
//! for fixes from fixed towers; [`linalg`] is the small linear algebra the batch fit and the MH
//! kernel share. The noise model — a floor σ added to every window's own σ, a tempering
//! λ for correlated errors, an outlier share — is learned from the residuals of the
//! batch fit ([`batch::learn_noise`]) unless given.

#![allow(clippy::needless_range_loop)] // index loops read like the maths here

pub mod ambiguity;
pub mod batch;
pub mod checks;
pub mod clock;
pub mod fastmath;
pub mod filter;
pub mod gps_error;
pub mod history;
pub mod job;
pub mod lenth;
pub mod likelihood;
pub mod linalg;
pub mod locate;
pub mod mh;
pub mod model;
pub mod motion;
pub mod normals;
pub mod observe;
pub mod online;
pub mod platforms;
pub mod range;
pub mod resample;
pub mod sandwich;
pub mod series;
pub mod several;
pub mod stations;
pub mod weights;
pub mod widen;

pub use filter::{FilterConfig, ParticleFilter};
pub use model::{Likelihood, Moves, Prior};
pub use observe::{Window, WindowOptions, WindowStats, build_windows};

/// What the noise of pooled bearings looks like beyond each window's own σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseModel {
    /// σ added (in quadrature) to every window's σ: slow errors the window's scatter
    /// cannot see (array flex, vibration, multipath), radians.
    pub floor_rad: f64,
    /// λ ≤ 1 multiplying each window's log-likelihood: 1/(1 + 2Σρₖ) for residuals
    /// correlated across windows.
    pub temper: f64,
    /// Share of windows that are wild (uniform).
    pub outlier: f64,
}

impl Default for NoiseModel {
    fn default() -> Self {
        NoiseModel { floor_rad: 0.5f64.to_radians(), temper: 1.0, outlier: 0.02 }
    }
}

/// One filter step's summary: the posterior mean and covariance of the tag's position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Time of the window, UNIX µs.
    pub t_us: i64,
    /// Mean east, m.
    pub east_m: f64,
    /// Mean north, m.
    pub north_m: f64,
    /// Covariance of (east, north), m².
    pub cov: [[f64; 2]; 2],
    /// Effective sample size before any resampling.
    pub ess: f64,
    /// Mean heading offset, radians.
    pub heading_offset_rad: f64,
    /// Its 1-σ, radians.
    pub heading_offset_sd_rad: f64,
}

/// A 95 % error ellipse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipse {
    /// Semi-major axis, m.
    pub major_m: f64,
    /// Semi-minor axis, m.
    pub minor_m: f64,
    /// Azimuth of the major axis, degrees clockwise from north, `[0, 180)`.
    pub orientation_deg: f64,
}

/// χ² with 2 degrees of freedom at 95 %.
pub const CHI2_2DOF_95: f64 = 5.991_464_547_107_979;

impl Ellipse {
    /// The ellipse holding `p` of a Gaussian of covariance `cov` (east, north): `p = 0.95`
    /// gives the 95 % ellipse.
    pub fn from_cov(cov: &[[f64; 2]; 2], p: f64) -> Ellipse {
        let k = -2.0 * (1.0 - p).ln();
        let (a, b, c) = (cov[0][0], cov[0][1], cov[1][1]);
        let tr = a + c;
        let disc = ((a - c) * (a - c) / 4.0 + b * b).sqrt();
        let (l1, l2) = (tr / 2.0 + disc, (tr / 2.0 - disc).max(0.0));
        // Major axis direction (east, north) = eigenvector of l1.
        let (ve, vn) = if b.abs() > 1e-15 * tr.abs().max(1e-300) {
            (l1 - c, b)
        } else if a >= c {
            (1.0, 0.0)
        } else {
            (0.0, 1.0)
        };
        let orientation = crate::angle::wrap_360(ve.atan2(vn).to_degrees()) % 180.0;
        Ellipse { major_m: (k * l1).sqrt(), minor_m: (k * l2).sqrt(), orientation_deg: orientation }
    }

    /// Whether the point `(de, dn)` from the centre lies inside the ellipse of `cov` at
    /// probability `p` (Mahalanobis test).
    pub fn contains(cov: &[[f64; 2]; 2], p: f64, de: f64, dn: f64) -> bool {
        mahalanobis2(cov, de, dn) <= -2.0 * (1.0 - p).ln()
    }
}

/// Squared Mahalanobis distance of `(de, dn)` under `cov` (NaN when `cov` is not
/// positive definite).
pub fn mahalanobis2(cov: &[[f64; 2]; 2], de: f64, dn: f64) -> f64 {
    let (a, b, c) = (cov[0][0], cov[0][1], cov[1][1]);
    let det = a * c - b * b;
    if det <= 0.0 {
        return f64::NAN;
    }
    (c * de * de - 2.0 * b * de * dn + a * dn * dn) / det
}

/// An estimate at (`e`, `n`) m with covariance `cov`, at time 0 with no heading offset
/// (for the tests of what is made from estimates).
#[cfg(test)]
pub(crate) fn test_estimate(e: f64, n: f64, cov: [[f64; 2]; 2]) -> Estimate {
    Estimate { t_us: 0, east_m: e, north_m: n, cov, ess: 1.0, heading_offset_rad: 0.0, heading_offset_sd_rad: 0.0 }
}

impl Estimate {
    /// The 95 % ellipse of this estimate.
    pub fn ellipse95(&self) -> Ellipse {
        Ellipse::from_cov(&self.cov, 0.95)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ellipse_axes_and_orientation() {
        // σ 10 m along 30° (clockwise from north), 2 m across.
        let th = 30f64.to_radians();
        let (u, v) = ((th.sin(), th.cos()), (th.cos(), -th.sin()));
        let cov = [
            [100.0 * u.0 * u.0 + 4.0 * v.0 * v.0, 100.0 * u.0 * u.1 + 4.0 * v.0 * v.1],
            [100.0 * u.0 * u.1 + 4.0 * v.0 * v.1, 100.0 * u.1 * u.1 + 4.0 * v.1 * v.1],
        ];
        let e = Ellipse::from_cov(&cov, 0.95);
        assert!((e.major_m - 10.0 * CHI2_2DOF_95.sqrt()).abs() < 1e-9, "{e:?}");
        assert!((e.minor_m - 2.0 * CHI2_2DOF_95.sqrt()).abs() < 1e-9);
        assert!((e.orientation_deg - 30.0).abs() < 1e-9, "{e:?}");
        assert!(Ellipse::contains(&cov, 0.95, 20.0 * th.sin(), 20.0 * th.cos()));
        assert!(!Ellipse::contains(&cov, 0.95, 20.0 * th.cos(), -20.0 * th.sin()));
    }
}
