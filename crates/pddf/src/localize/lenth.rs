//! Lenth's (1981) estimators of a transmitter's position from bearings taken at fixed
//! points: maximum likelihood under von Mises errors, and the Huber and Andrews
//! M-estimators, each with its standard errors — the classic telemetry triangulation
//! (LOAS, sigloc, telemetr), for fixes from towers.
//!
//! In planar coordinates `(x, y)`, `y` north, a bearing `θᵢ` (degrees clockwise from
//! north) from `(xᵢ, yᵢ)` is the line at the angle `φᵢ = 90° − θᵢ` from the x axis:
//! `sin φᵢ·(X − xᵢ) − cos φᵢ·(Y − yᵢ) = 0`. Each estimator solves iteratively
//! reweighted least squares over these lines:
//!
//! - the first pass is the plain least-squares crossing (weights 1);
//! - then, at the current `(X, Y)`, with `dᵢ` the distance, `μᵢ` the angle to it and
//!   `rᵢ = φᵢ − μᵢ`, each line is weighted by `(Y − yᵢ)/dᵢ³`, `(X − xᵢ)/dᵢ³` (the
//!   linearised likelihood) and by the M-estimator's `w(tᵢ) = ψ(tᵢ)/tᵢ` of the scaled
//!   residual `tᵢ = √(2κ(1 − cos rᵢ))` (1 for the MLE; `min(t, c)/t` for Huber;
//!   `c·sin(t/c)/t` inside `|t| < cπ`, else 0, for Andrews);
//! - κ, the von Mises concentration, is re-estimated from the weighted mean cosine of
//!   the residuals `C̄` by Lenth's approximation `1/κ = 2(1 − C̄) + (1 − C̄)²(0.48794 −
//!   0.82905·C̄ − 1.3915·C̄²)/C̄`;
//! - until `(X, Y)` moves by less than `1e-8` of itself (100 passes at most).
//!
//! The covariance is `Q⁻¹/κ` with `Q` the weighted information of the lines at the
//! estimate. With the tuning constant 1.5 these reproduce Lenth's published worked
//! example (`tests/lenth.rs`).

/// Which estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LenthLoss {
    /// Maximum likelihood (von Mises errors).
    Mle,
    /// Huber's M-estimator with tuning constant `c` (Lenth: 1.5).
    Huber(f64),
    /// Andrews' M-estimator with tuning constant `c` (Lenth: 1.5).
    Andrews(f64),
}

impl LenthLoss {
    /// `ψ(t)/t`.
    fn weight(self, t: f64) -> f64 {
        if t.abs() < 1e-5 {
            return 1.0;
        }
        match self {
            LenthLoss::Mle => 1.0,
            LenthLoss::Huber(c) => t.abs().min(c) / t.abs(),
            LenthLoss::Andrews(c) if t.abs() < c * std::f64::consts::PI => c * (t / c).sin() / t,
            LenthLoss::Andrews(_) => 0.0,
        }
    }
}

/// One fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LenthFix {
    /// Estimate, in the observations' units.
    pub x: f64,
    /// See `x`.
    pub y: f64,
    /// The von Mises concentration estimated.
    pub kappa: f64,
    /// Covariance of (x, y).
    pub cov: [[f64; 2]; 2],
    /// Passes made.
    pub iterations: u32,
    /// Goodness of fit: the RMS of the bearings' residuals at the estimate, degrees (with
    /// pddf's series fit, after each tower's bias).
    pub rms_residual_deg: f64,
}

impl LenthFix {
    /// Standard errors of x and y, and their correlation.
    pub fn se_corr(&self) -> (f64, f64, f64) {
        let (sx, sy) = (self.cov[0][0].sqrt(), self.cov[1][1].sqrt());
        (sx, sy, self.cov[0][1] / (sx * sy))
    }
}

/// Why there is no fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoFix {
    /// Fewer than two bearings.
    TooFew,
    /// The lines do not cross (parallel bearings, or a singular system).
    Parallel,
    /// The iteration did not settle in 100 passes.
    NoConvergence,
}

/// Lenth's `1/κ` from the mean cosine of the residuals.
fn kappa_from_mean_cos(c: f64) -> Option<f64> {
    let inv = 2.0 * (1.0 - c) + (1.0 - c).powi(2) * (0.48794 - 0.82905 * c - 1.3915 * c * c) / c;
    (inv > 0.0 && inv.is_finite()).then(|| 1.0 / inv)
}

/// The fix from bearings `obs` = `(x, y, bearing°)` (compass, clockwise from north),
/// with the estimator `loss`.
pub fn lenth_fix(obs: &[(f64, f64, f64)], loss: LenthLoss) -> Result<LenthFix, NoFix> {
    if obs.len() < 2 {
        return Err(NoFix::TooFew);
    }
    let lines: Vec<(f64, f64, f64, f64, f64)> = obs
        .iter()
        .map(|&(x, y, b)| {
            let phi = (90.0 - b).to_radians();
            let (s, c) = phi.sin_cos();
            (x, y, phi, s, c)
        })
        .collect();
    // At the estimate `at`: each line's residual angle and its weight.
    let residual = |at: (f64, f64), l: &(f64, f64, f64, f64, f64)| (l.2 - (at.1 - l.1).atan2(at.0 - l.0)).cos();
    let kappa_at = |at: (f64, f64), kappa: Option<f64>| {
        let (mut sw, mut swc) = (0.0, 0.0);
        for l in &lines {
            let cos_r = residual(at, l);
            let w = kappa.map_or(1.0, |k| loss.weight((2.0 * k * (1.0 - cos_r)).max(0.0).sqrt()));
            sw += w;
            swc += w * cos_r;
        }
        kappa_from_mean_cos(if sw > 0.0 { swc / sw } else { 0.5 })
    };
    let mut at: Option<(f64, f64)> = None;
    let mut kappa: Option<f64> = None;
    for pass in 1..=100u32 {
        let (mut a, mut b) = ([[0.0f64; 2]; 2], [0.0f64; 2]);
        for l in &lines {
            let &(x, y, _, s, c) = l;
            let z = s * x - c * y;
            let (ss, cs, w) = match at {
                None => (s, c, 1.0),
                Some(p) => {
                    let d = (p.0 - x).hypot(p.1 - y).max(1e-12);
                    let w = kappa.map_or(1.0, |k| loss.weight((2.0 * k * (1.0 - residual(p, l))).max(0.0).sqrt()));
                    ((p.1 - y) / d.powi(3), (p.0 - x) / d.powi(3), w)
                }
            };
            a[0][0] += w * s * ss;
            a[1][1] += w * c * cs;
            a[0][1] -= w * c * ss;
            a[1][0] -= w * s * cs;
            b[0] += w * ss * z;
            b[1] -= w * cs * z;
        }
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let scale = a[0][0].abs().max(a[1][1].abs()).max(1e-300);
        if !det.is_finite() || det.abs() <= 1e-12 * scale * scale {
            return Err(NoFix::Parallel);
        }
        let next = ((b[0] * a[1][1] - a[0][1] * b[1]) / det, (a[0][0] * b[1] - a[1][0] * b[0]) / det);
        // The M-estimators re-estimate κ every pass (the MLE's position needs none).
        if loss != LenthLoss::Mle {
            kappa = kappa_at(next, if at.is_none() { None } else { kappa });
        }
        let settled = at.is_some_and(|p| {
            (next.0 - p.0).abs() <= 1e-8 * next.0.abs().max(1e-300)
                && (next.1 - p.1).abs() <= 1e-8 * next.1.abs().max(1e-300)
        });
        at = Some(next);
        if settled {
            return finish(&lines, next, loss, kappa, pass, &kappa_at);
        }
    }
    Err(NoFix::NoConvergence)
}

/// κ (for the MLE, now), and the covariance `Q⁻¹/κ` at the estimate.
fn finish(
    lines: &[(f64, f64, f64, f64, f64)],
    at: (f64, f64),
    loss: LenthLoss,
    kappa: Option<f64>,
    iterations: u32,
    kappa_at: &dyn Fn((f64, f64), Option<f64>) -> Option<f64>,
) -> Result<LenthFix, NoFix> {
    let kappa = match loss {
        LenthLoss::Mle => kappa_at(at, None),
        _ => kappa,
    }
    .unwrap_or(500.0);
    let mut q = [[0.0f64; 2]; 2];
    for &(x, y, phi, s, c) in lines {
        let d = (at.0 - x).hypot(at.1 - y).max(1e-12);
        let (ss, cs) = ((at.1 - y) / d.powi(3), (at.0 - x) / d.powi(3));
        let cos_r = (phi - (at.1 - y).atan2(at.0 - x)).cos();
        let w = loss.weight((2.0 * kappa * (1.0 - cos_r)).max(0.0).sqrt());
        q[0][0] += w * s * ss;
        q[1][1] += w * c * cs;
        q[0][1] -= 0.5 * w * (ss * c + cs * s);
    }
    q[1][0] = q[0][1];
    let det = q[0][0] * q[1][1] - q[0][1] * q[1][0];
    if !(det.is_finite() && det > 0.0) {
        return Err(NoFix::Parallel);
    }
    let cov = [[q[1][1] / det / kappa, -q[0][1] / det / kappa], [-q[1][0] / det / kappa, q[0][0] / det / kappa]];
    let r2: f64 =
        lines.iter().map(|&(x, y, phi, _, _)| crate::angle::wrap_pi(phi - (at.1 - y).atan2(at.0 - x)).powi(2)).sum();
    let rms_residual_deg = (r2 / lines.len() as f64).sqrt().to_degrees();
    Ok(LenthFix { x: at.0, y: at.1, kappa, cov, iterations, rms_residual_deg })
}
