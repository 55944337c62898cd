//! Second-order IIR sections (Direct Form I, `f64`).
//!
//! [`Biquad::bandpass`] is the resonator of the paper's flowgraph: the RBJ band-pass with
//! 0 dB peak, `H(z) = α(1 − z⁻²) / ((1+α) − 2cos ω0 z⁻¹ + (1−α) z⁻²)`,
//! `α = tan(π·B)` for a −3 dB bandwidth `B`, whose response at `ω0` is exactly 1 (gain 1, phase 0), so the
//! phase of the tone it isolates is untouched; only its envelope is delayed, by the group
//! delay [`Biquad::group_delay`].

use num_complex::Complex64;
use std::f64::consts::TAU;

/// A biquad section with its state.
#[derive(Debug, Clone, PartialEq)]
pub struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    x1: f64,
    x2: f64,
    y1: f64,
    y2: f64,
}

impl Biquad {
    /// Band-pass centred on `f0` with −3 dB bandwidth `bw` (both cycles/sample).
    pub fn bandpass(f0: f64, bw: f64) -> Biquad {
        let w0 = TAU * f0;
        // α = tan(πB) makes B the exact −3 dB bandwidth of this section.
        let alpha = (std::f64::consts::PI * bw.clamp(1e-9, 0.45)).tan();
        let a0 = 1.0 + alpha;
        Biquad {
            b: [alpha / a0, 0.0, -alpha / a0],
            a: [-2.0 * w0.cos() / a0, (1.0 - alpha) / a0],
            x1: 0.0,
            x2: 0.0,
            y1: 0.0,
            y2: 0.0,
        }
    }

    /// Filters one sample.
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.b[1] * self.x1 + self.b[2] * self.x2 - self.a[0] * self.y1 - self.a[1] * self.y2;
        self.x2 = self.x1;
        self.x1 = x;
        self.y2 = self.y1;
        self.y1 = y;
        y
    }

    /// Forgets the state.
    pub fn reset(&mut self) {
        self.x1 = 0.0;
        self.x2 = 0.0;
        self.y1 = 0.0;
        self.y2 = 0.0;
    }

    /// Complex response at `f` cycles/sample.
    pub fn response(&self, f: f64) -> Complex64 {
        let z1 = Complex64::from_polar(1.0, -TAU * f);
        let z2 = z1 * z1;
        (self.b[0] + self.b[1] * z1 + self.b[2] * z2) / (1.0 + self.a[0] * z1 + self.a[1] * z2)
    }

    /// Group delay at `f` cycles/sample, in samples (numerical derivative of the phase).
    pub fn group_delay(&self, f: f64) -> f64 {
        let e = 1e-6;
        let p1 = self.response(f - e).arg();
        let p2 = self.response(f + e).arg();
        let dp = crate::angle::wrap_pi(p2 - p1);
        -dp / (TAU * 2.0 * e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bandpass_is_unit_at_centre() {
        let b = Biquad::bandpass(0.125, 0.01);
        let r = b.response(0.125);
        assert!((r.re - 1.0).abs() < 1e-9 && r.im.abs() < 1e-9);
        assert!(b.response(0.0).norm() < 1e-9);
        assert!(b.response(0.25).norm() < 0.1);
        // Group delay of a resonator ≈ 1/(π·B).
        let gd = b.group_delay(0.125);
        assert!((gd - 1.0 / (std::f64::consts::PI * 0.01)).abs() / gd < 0.05, "{gd}");
    }

    #[test]
    fn filtering_a_tone_matches_response() {
        let mut b = Biquad::bandpass(0.1, 0.02);
        let f = 0.11;
        let mut last = 0.0;
        for n in 0..5000 {
            last = b.process((TAU * f * n as f64).cos());
        }
        let r = b.response(f);
        let want = r.norm() * (TAU * f * 4999.0 + r.arg()).cos();
        assert!((last - want).abs() < 1e-6);
    }
}
