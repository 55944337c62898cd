//! The bearing likelihood: a von Mises error with a uniform outlier floor.
//!
//! For a window's world azimuth `z`, an array heading offset `b` and a tag at `(E, N)`
//! seen from the platform at `(e, n)`, the residual is `r = z + b − atan2(E−e, N−n)`.
//! Its density is `(1−ε)·exp(κ cos r)/(2π I₀(κ)) + ε/(2π)`: a wrapped, unimodal error of
//! concentration κ (κ ≈ 1/σ² for small σ; exactly matched to σ through the circular
//! variance, `A₁(κ) = exp(−σ²/2)`) plus a uniform share ε for wild bearings (multipath,
//! interference), which therefore cannot collapse the particle cloud. The filter needs
//! only `cos r`, which it forms from dot products without an `atan2`.

use std::f64::consts::PI;

/// Exponentially scaled modified Bessel function `e^{−x}·I₀(x)` for `x ≥ 0`
/// (Abramowitz & Stegun 9.8.1–9.8.2, relative error < 2·10⁻⁷).
pub fn bessel_i0e(x: f64) -> f64 {
    let x = x.abs();
    if x < 3.75 {
        let t = (x / 3.75).powi(2);
        let i0 = 1.0
            + t * (3.515_622_9
                + t * (3.089_942_4 + t * (1.206_749_2 + t * (0.265_973_2 + t * (0.036_076_8 + t * 0.004_581_3)))));
        i0 * (-x).exp()
    } else {
        let t = 3.75 / x;
        let p = 0.398_942_28
            + t * (0.013_285_92
                + t * (0.002_253_19
                    + t * (-0.001_575_65
                        + t * (0.009_162_81
                            + t * (-0.020_577_06 + t * (0.026_355_37 + t * (-0.016_476_33 + t * 0.003_923_77)))))));
        p / x.sqrt()
    }
}

/// The von Mises concentration κ whose circular variance matches a wrapped normal of
/// 1-σ `sigma_rad`: solves `A₁(κ) = exp(−σ²/2)` (Fisher 1993, eq. 4.40 approximation).
pub fn kappa_from_sigma(sigma_rad: f64) -> f64 {
    if !sigma_rad.is_finite() || sigma_rad >= 10.0 {
        return 0.0;
    }
    let r = (-0.5 * sigma_rad * sigma_rad).exp();
    if r < 0.53 {
        2.0 * r + r.powi(3) + 5.0 * r.powi(5) / 6.0
    } else if r < 0.85 {
        -0.4 + 1.39 * r + 0.43 / (1.0 - r)
    } else {
        1.0 / (r.powi(3) - 4.0 * r * r + 3.0 * r)
    }
}

/// A von Mises plus uniform density, ready to evaluate as a function of `cos r`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VonMisesMixture {
    /// Concentration κ.
    pub kappa: f64,
    /// `ln((1−ε)/I₀e(κ))`: the peak of the von Mises part over the uniform part's 1.
    log_peak: f64,
    /// Outlier share ε.
    pub outlier: f64,
    /// `ln ε` (−∞ without outliers).
    ln_outlier: f64,
}

impl VonMisesMixture {
    /// A density of 1-σ `sigma_rad` with outlier share `outlier` in `[0, 1)`.
    pub fn new(sigma_rad: f64, outlier: f64) -> Self {
        let kappa = kappa_from_sigma(sigma_rad);
        let outlier = outlier.clamp(0.0, 0.999);
        VonMisesMixture {
            kappa,
            log_peak: (1.0 - outlier).ln() - bessel_i0e(kappa).ln(),
            outlier,
            ln_outlier: if outlier > 0.0 { outlier.ln() } else { f64::NEG_INFINITY },
        }
    }

    /// The product of several windows' mixtures pooled into one direction (a history
    /// group, [`super::history`]): concentration `kappa` (the resultant of their κ-weighted
    /// directions), `ln peak` the log of the product of their von Mises parts at the
    /// pooled direction, `ln ε` the log of the product of their outlier shares. Not a
    /// normalised density: its value at the pooled direction against its floor is the
    /// product's, all windows taken as good against all as wild.
    pub fn pooled(kappa: f64, log_peak: f64, ln_outlier: f64) -> Self {
        VonMisesMixture { kappa, log_peak, outlier: ln_outlier.exp(), ln_outlier }
    }

    /// `ln(2π·density)` at a residual whose cosine is `cos_r`.
    #[inline(always)]
    pub fn ln_density_cos(&self, cos_r: f64) -> f64 {
        let x = self.log_peak + self.kappa * (cos_r - 1.0);
        if self.outlier > 0.0 { super::fastmath::ln_add_exp(x, self.ln_outlier) } else { x }
    }

    /// `(κ, ln peak, ln ε)` for loops that evaluate [`Self::ln_density_cos`] inline:
    /// `ln(2π·density) = ln_add_exp(ln peak + κ(cos r − 1), ln ε)` (`ln ε = −∞`: no outliers).
    pub fn parts(&self) -> (f64, f64, f64) {
        (self.kappa, self.log_peak, self.ln_outlier)
    }

    /// `ln(2π·density)` at residual `r` radians.
    pub fn ln_density(&self, r: f64) -> f64 {
        self.ln_density_cos(r.cos())
    }

    /// The density itself, per radian.
    pub fn density(&self, r: f64) -> f64 {
        self.ln_density(r).exp() / (2.0 * PI)
    }
}

/// Gaussian log-likelihood of the paper's filter, `−½ ln(2πσ²) − r²/(2σ²)`.
pub fn gaussian_ln(r: f64, sigma_rad: f64) -> f64 {
    -0.5 * (2.0 * PI * sigma_rad * sigma_rad).ln() - r * r / (2.0 * sigma_rad * sigma_rad)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn density_integrates_to_one() {
        for (s, e) in [(0.02, 0.0), (0.1, 0.05), (0.5, 0.1), (2.0, 0.0), (100.0, 0.0)] {
            let m = VonMisesMixture::new(s, e);
            let k = 200_000;
            let sum: f64 = (0..k).map(|i| m.density(-PI + 2.0 * PI * (i as f64 + 0.5) / k as f64)).sum();
            let integral = sum * 2.0 * PI / k as f64;
            assert!((integral - 1.0).abs() < 1e-4, "σ {s} ε {e}: {integral}");
        }
    }

    #[test]
    fn kappa_matches_small_sigma_and_circular_variance() {
        let k = kappa_from_sigma(0.05);
        assert!((k * 0.05 * 0.05 - 1.0).abs() < 0.02, "{k}");
        assert_eq!(kappa_from_sigma(f64::INFINITY), 0.0);
        // Circular variance of a von Mises: 1 − I₁/I₀; check A₁(κ) ≈ e^{−σ²/2} numerically.
        for s in [0.3, 0.8, 1.2] {
            let m = VonMisesMixture::new(s, 0.0);
            let k = 100_000;
            let a1: f64 = (0..k)
                .map(|i| {
                    let r = -PI + 2.0 * PI * (i as f64 + 0.5) / k as f64;
                    m.density(r) * r.cos()
                })
                .sum::<f64>()
                * 2.0
                * PI
                / k as f64;
            assert!((a1 - (-0.5 * s * s).exp()).abs() < 0.01, "σ {s}: {a1}");
        }
    }

    #[test]
    fn outliers_keep_a_floor() {
        let m = VonMisesMixture::new(0.01, 0.05);
        assert!((m.ln_density(PI) - 0.05f64.ln()).abs() < 1e-9);
        assert!(m.ln_density(0.0) > 3.0);
    }
}
