//! Numerically controlled oscillator phase from the sample index.
//!
//! Mixing phases are computed from the absolute sample index, never accumulated, so a
//! 100 GB recording has the same phase accuracy at its end as at its start.

use num_complex::Complex64;
use std::f64::consts::TAU;

/// Fractional part of `f·n` cycles, for a frequency `f` in cycles per sample and a
/// sample index `n` (which may be large or negative), in `[0, 1)`.
pub fn cycles_frac(f: f64, n: i64) -> f64 {
    const SPLIT: i64 = 1 << 24;
    let hi = n.div_euclid(SPLIT);
    let lo = n.rem_euclid(SPLIT);
    let f_hi = (f * SPLIT as f64).rem_euclid(1.0);
    ((f_hi * hi as f64).rem_euclid(1.0) + (f * lo as f64).rem_euclid(1.0)).rem_euclid(1.0)
}

/// `exp(−j·2π·f·n)`: the mixer phasor that moves frequency `f` (cycles/sample) to 0.
pub fn mixer_phasor(f: f64, n: i64) -> Complex64 {
    let (s, c) = (TAU * cycles_frac(f, n)).sin_cos();
    Complex64::new(c, -s)
}

/// Mixer phasors at `n0, n0 + step, n0 + 2·step, …` by complex recursion, re-synced to
/// the exact index phase every 256 steps (so no `sin_cos` per output, and no drift).
#[derive(Debug, Clone)]
pub struct PhasorStepper {
    f: f64,
    step: i64,
    rot: Complex64,
    next_n: i64,
    cur: Complex64,
    count: u32,
}

impl PhasorStepper {
    /// A stepper for frequency `f` (cycles/sample) and index step `step`.
    pub fn new(f: f64, step: i64) -> Self {
        PhasorStepper { f, step, rot: mixer_phasor(f, step), next_n: i64::MIN, cur: Complex64::new(1.0, 0.0), count: 0 }
    }

    /// `exp(−j2πfn)`; exact at a re-sync, recursive when `n` is the previous `n + step`.
    pub fn at(&mut self, n: i64) -> Complex64 {
        if n != self.next_n || self.count >= 256 {
            self.cur = mixer_phasor(self.f, n);
            self.count = 0;
        } else {
            self.count += 1;
        }
        self.next_n = n + self.step;
        let p = self.cur;
        self.cur *= self.rot;
        p
    }
}

impl PhasorStepper {
    /// `out[k] = exp(−j2πf·(n0 + k·step))` for a whole run: four interleaved recursions by
    /// `rot⁴` (so no output waits on the one before), each re-synced exactly every 256.
    pub fn fill(&self, n0: i64, out: &mut [Complex64]) {
        let rot4 = self.rot * self.rot * self.rot * self.rot;
        for (c, block) in out.chunks_mut(256).enumerate() {
            let base = n0 + (c * 256) as i64 * self.step;
            let mut p = [Complex64::new(0.0, 0.0); 4];
            for (k, pk) in p.iter_mut().enumerate() {
                *pk = mixer_phasor(self.f, base + k as i64 * self.step);
            }
            for quad in block.chunks_mut(4) {
                for (o, pk) in quad.iter_mut().zip(p.iter_mut()) {
                    *o = *pk;
                    *pk *= rot4;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_phase_is_exact_far_out() {
        // f = p/q exactly representable enough; the truth from integer arithmetic.
        let (p, q) = (123_457i128, 1_048_576i128); // q a power of two: f is exact in f64
        let f = p as f64 / q as f64;
        for n in [0i64, 1, 12345, -7, 1 << 40, (1 << 45) + 3, -(1 << 41)] {
            let want = ((p * n as i128).rem_euclid(q)) as f64 / q as f64;
            let got = cycles_frac(f, n);
            let d = (got - want).abs();
            assert!(d.min(1.0 - d) < 1e-9, "n {n}: {got} vs {want}");
        }
        assert!((mixer_phasor(0.25, 1) - Complex64::new(0.0, -1.0)).norm() < 1e-12);
    }

    #[test]
    fn stepper_matches_exact_phasors() {
        let mut st = PhasorStepper::new(0.0123456, 150);
        for i in 0..5000i64 {
            let n = 7 + 150 * i;
            assert!((st.at(n) - mixer_phasor(0.0123456, n)).norm() < 1e-9);
        }
        assert!((st.at(3) - mixer_phasor(0.0123456, 3)).norm() < 1e-15);
        let mut v = vec![Complex64::new(0.0, 0.0); 1001];
        st.fill(-77, &mut v);
        for (k, p) in v.iter().enumerate() {
            assert!((p - mixer_phasor(0.0123456, -77 + 150 * k as i64)).norm() < 1e-9, "{k}");
        }
    }
}
