//! Confidence: from a bearing's predicted error to a number in `[0, 1]`.
//!
//! Every estimator predicts the 1-σ error of each bearing from the measurements
//! themselves (estimated SNR through the Cramér–Rao bound, plus the part of the signal
//! the single-plane-wave model cannot explain — multipath, interference, a pulse edge).
//! The confidence is the predicted probability that the bearing lies within
//! [`CONFIDENCE_HALF_WIDTH_DEG`] of the truth, for a Gaussian error of that σ:
//! `c = erf(δ / (√2·σ))`. So `c = 0.5` at σ ≈ 14.8°, `c = 0.82` at σ = 7.5°
//! (13 dB SNR in 1 kHz at 330 bearings/s), and a noise-only window, whose apparent SNR
//! is a few dB at most, reads well under 0.5.

/// Half-width δ of the interval the confidence refers to, degrees.
pub const CONFIDENCE_HALF_WIDTH_DEG: f64 = 10.0;

/// The error function (Abramowitz & Stegun 7.1.26, |error| < 1.5·10⁻⁷).
pub fn erf(x: f64) -> f64 {
    let s = x.signum();
    let x = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let y = 1.0
        - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t + 0.254_829_592)
            * t
            * (-x * x).exp();
    s * y
}

/// Confidence for a predicted 1-σ error in degrees (NaN or infinite σ → 0).
pub fn confidence_from_sigma(sigma_deg: f64) -> f64 {
    if !sigma_deg.is_finite() || sigma_deg <= 0.0 {
        return if sigma_deg == 0.0 { 1.0 } else { 0.0 };
    }
    erf(CONFIDENCE_HALF_WIDTH_DEG / (std::f64::consts::SQRT_2 * sigma_deg)).clamp(0.0, 1.0)
}

/// The predicted 1-σ error, degrees, that a confidence stands for: the inverse of
/// [`confidence_from_sigma`] (∞ at 0, 0 at 1), for files that carry no `sigma_deg`.
pub fn sigma_from_confidence(c: f64) -> f64 {
    if c.is_nan() || c <= 0.0 {
        return f64::INFINITY;
    }
    if c >= 1.0 {
        return 0.0;
    }
    // erf(x) = c by bisection on x = δ/(√2σ), then σ = δ/(√2 x).
    let (mut lo, mut hi) = (0.0f64, 6.0f64);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if erf(mid) < c { lo = mid } else { hi = mid }
    }
    CONFIDENCE_HALF_WIDTH_DEG / (std::f64::consts::SQRT_2 * 0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigma_round_trip() {
        for s in [4.0, 7.5, 14.8, 40.0] {
            assert!((sigma_from_confidence(confidence_from_sigma(s)) - s).abs() < 1e-3 * s, "{s}");
        }
        assert!(sigma_from_confidence(0.0).is_infinite());
        assert_eq!(sigma_from_confidence(1.0), 0.0);
    }

    #[test]
    fn erf_values() {
        assert!(erf(0.0).abs() < 1e-7);
        assert!((erf(1.0) - 0.842_700_79).abs() < 2e-7);
        assert!((erf(-0.5) + 0.520_499_88).abs() < 2e-7);
    }

    #[test]
    fn confidence_scale() {
        assert!((confidence_from_sigma(14.8) - 0.5).abs() < 0.01);
        assert!(confidence_from_sigma(2.0) > 0.99);
        assert!(confidence_from_sigma(60.0) < 0.15);
        assert_eq!(confidence_from_sigma(f64::NAN), 0.0);
        assert_eq!(confidence_from_sigma(f64::INFINITY), 0.0);
    }
}
