//! Hot vector kernels over interleaved I/Q.
//!
//! The one operation behind both channelizers: the complex dot product of a stretch of
//! interleaved samples `x = [i0, q0, i1, q1, …]` with a complex table `t` stored as two
//! real tables `tre = [Re t0, −Im t0, …]`, `tim = [Im t0, Re t0, …]`, so that
//! `Σ x_k·t_k = Σ x·tre + j·Σ x·tim` reduces to two real dot products that vectorise.
//! The plain sums of I and Q are returned too (the DC estimate). Written with 16
//! independent lanes so the compiler emits SIMD; compiled for AVX-512, AVX2+FMA and the
//! baseline, picked at run time.

use multiversion::multiversion;

/// Builds the `(tre, tim)` pair of real tables for a complex table `t` (see module docs).
pub fn split_table(t: &[num_complex::Complex<f64>]) -> (Vec<f32>, Vec<f32>) {
    let mut tre = Vec::with_capacity(2 * t.len());
    let mut tim = Vec::with_capacity(2 * t.len());
    for c in t {
        tre.push(c.re as f32);
        tre.push(-c.im as f32);
        tim.push(c.im as f32);
        tim.push(c.re as f32);
    }
    (tre, tim)
}

/// Result of [`cdot`]: `Σ x·t` and the plain sums of I and Q.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Dot {
    /// Real part of `Σ x_k t_k`.
    pub re: f32,
    /// Imaginary part of `Σ x_k t_k`.
    pub im: f32,
    /// `Σ I_k`.
    pub sum_i: f32,
    /// `Σ Q_k`.
    pub sum_q: f32,
}

macro_rules! cdot_impl {
    ($name:ident, $t:ty) => {
        #[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2+fma", "aarch64+neon"))]
        fn $name(x: &[$t], tre: &[f32], tim: &[f32]) -> Dot {
            const L: usize = 16;
            let n = x.len().min(tre.len()).min(tim.len());
            let (x, tre, tim) = (&x[..n], &tre[..n], &tim[..n]);
            let mut ar = [0f32; L];
            let mut ai = [0f32; L];
            let mut s = [0f32; L];
            let xc = x.chunks_exact(L);
            let xr = xc.remainder();
            let rc = tre.chunks_exact(L);
            let rr = rc.remainder();
            let ic = tim.chunks_exact(L);
            let ir = ic.remainder();
            for ((xa, ra), ia) in xc.zip(rc).zip(ic) {
                for j in 0..L {
                    let v = xa[j] as f32;
                    ar[j] += v * ra[j];
                    ai[j] += v * ia[j];
                    s[j] += v;
                }
            }
            let mut d = Dot::default();
            for j in 0..L {
                d.re += ar[j];
                d.im += ai[j];
                if j % 2 == 0 {
                    d.sum_i += s[j];
                } else {
                    d.sum_q += s[j];
                }
            }
            for (j, ((&v, &r), &i)) in xr.iter().zip(rr).zip(ir).enumerate() {
                let v = v as f32;
                d.re += v * r;
                d.im += v * i;
                if j % 2 == 0 {
                    d.sum_i += v;
                } else {
                    d.sum_q += v;
                }
            }
            d
        }
    };
}

macro_rules! rdot_impl {
    ($name:ident, $t:ty) => {
        /// `Σ x_k·h_k` for interleaved complex `x` and real taps given duplicated,
        /// `h2 = [h0, h0, h1, h1, …]`: one real dot product whose even lanes sum the I
        /// part and odd lanes the Q part (half the work of a complex table).
        #[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2+fma", "aarch64+neon"))]
        fn $name(x: &[$t], h2: &[f32]) -> (f32, f32) {
            const L: usize = 16;
            let n = x.len().min(h2.len());
            let (x, h2) = (&x[..n], &h2[..n]);
            let mut acc = [0f32; L];
            let xc = x.chunks_exact(L);
            let xr = xc.remainder();
            let hc = h2.chunks_exact(L);
            let hr = hc.remainder();
            for (xa, ha) in xc.zip(hc) {
                for j in 0..L {
                    acc[j] += xa[j] as f32 * ha[j];
                }
            }
            let (mut re, mut im) = (0f32, 0f32);
            for (j, a) in acc.iter().enumerate() {
                if j % 2 == 0 {
                    re += a;
                } else {
                    im += a;
                }
            }
            for (j, (&v, &h)) in xr.iter().zip(hr).enumerate() {
                if j % 2 == 0 {
                    re += v as f32 * h;
                } else {
                    im += v as f32 * h;
                }
            }
            (re, im)
        }
    };
}

rdot_impl!(rdot_i8, i8);
rdot_impl!(rdot_i16, i16);
rdot_impl!(rdot_f32, f32);

cdot_impl!(cdot_i8, i8);
cdot_impl!(cdot_i16, i16);
cdot_impl!(cdot_f32, f32);

/// An interleaved I/Q element type a kernel can read.
pub trait Sample: Copy + Default + Send + Sync + 'static {
    /// Complex dot product of interleaved `x` with the split table `(tre, tim)`; `x` must
    /// start on an I value. Lengths are truncated to the shortest.
    fn cdot(x: &[Self], tre: &[f32], tim: &[f32]) -> Dot;
    /// `Σ x_k·h_k` (real part, imaginary part) for real taps given duplicated,
    /// `h2 = [h0, h0, h1, h1, …]`; lengths are truncated to the shortest.
    fn rdot(x: &[Self], h2: &[f32]) -> (f32, f32);
    /// The value as `f32` (unscaled).
    fn to_f32(self) -> f32;
}

impl Sample for i8 {
    fn cdot(x: &[Self], tre: &[f32], tim: &[f32]) -> Dot {
        cdot_i8(x, tre, tim)
    }
    fn rdot(x: &[Self], h2: &[f32]) -> (f32, f32) {
        rdot_i8(x, h2)
    }
    fn to_f32(self) -> f32 {
        self as f32
    }
}
impl Sample for i16 {
    fn cdot(x: &[Self], tre: &[f32], tim: &[f32]) -> Dot {
        cdot_i16(x, tre, tim)
    }
    fn rdot(x: &[Self], h2: &[f32]) -> (f32, f32) {
        rdot_i16(x, h2)
    }
    fn to_f32(self) -> f32 {
        self as f32
    }
}
impl Sample for f32 {
    fn cdot(x: &[Self], tre: &[f32], tim: &[f32]) -> Dot {
        cdot_f32(x, tre, tim)
    }
    fn rdot(x: &[Self], h2: &[f32]) -> (f32, f32) {
        rdot_f32(x, h2)
    }
    fn to_f32(self) -> f32 {
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_complex::Complex64;
    use rand::{RngExt, SeedableRng};

    /// Naive reference: complex multiply-accumulate sample by sample.
    fn naive(x: &[f32], t: &[Complex64]) -> (f64, f64, f64, f64) {
        let mut acc = Complex64::new(0.0, 0.0);
        let (mut si, mut sq) = (0.0, 0.0);
        for (k, c) in t.iter().enumerate().take(x.len() / 2) {
            let v = Complex64::new(x[2 * k] as f64, x[2 * k + 1] as f64);
            acc += v * c;
            si += v.re;
            sq += v.im;
        }
        (acc.re, acc.im, si, sq)
    }

    #[test]
    fn cdot_matches_naive_for_all_types_and_lengths() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        for len in [0usize, 1, 3, 8, 17, 100, 1023] {
            let t: Vec<Complex64> =
                (0..len).map(|_| Complex64::from_polar(1.0, rng.random_range(0.0..std::f64::consts::TAU))).collect();
            let (tre, tim) = split_table(&t);
            let xi8: Vec<i8> = (0..2 * len).map(|_| rng.random_range(-128..=127) as i8).collect();
            let xf: Vec<f32> = xi8.iter().map(|&v| v as f32).collect();
            let xi16: Vec<i16> = xi8.iter().map(|&v| v as i16 * 3).collect();
            let want = naive(&xf, &t);
            for got in [i8::cdot(&xi8, &tre, &tim), f32::cdot(&xf, &tre, &tim)] {
                let tol = 1e-4 * (len as f64 * 128.0).max(1.0);
                assert!((got.re as f64 - want.0).abs() < tol, "len {len}");
                assert!((got.im as f64 - want.1).abs() < tol);
                assert!((got.sum_i as f64 - want.2).abs() < tol);
                assert!((got.sum_q as f64 - want.3).abs() < tol);
            }
            let h: Vec<f32> = (0..len).map(|_| rng.random_range(-1.0..1.0)).collect();
            let h2: Vec<f32> = h.iter().flat_map(|&v| [v, v]).collect();
            let real: Vec<Complex64> = h.iter().map(|&v| Complex64::new(v as f64, 0.0)).collect();
            let want_r = naive(&xf, &real);
            let (re, im) = f32::rdot(&xf, &h2);
            let (r8, i8_) = i8::rdot(&xi8, &h2);
            let tol = 1e-4 * (len as f64 * 128.0).max(1.0);
            assert!((r8 - re).abs() < tol as f32 && (i8_ - im).abs() < tol as f32, "len {len}");
            assert!((re as f64 - want_r.0).abs() < tol && (im as f64 - want_r.1).abs() < tol, "len {len}");
            let g16 = i16::cdot(&xi16, &tre, &tim);
            assert!((g16.re as f64 - 3.0 * want.0).abs() < 3e-4 * (len as f64 * 128.0).max(1.0));
        }
    }
}
