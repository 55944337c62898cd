//! Hot vector kernels over interleaved I/Q.
//!
//! The one operation behind both channelizers: the complex dot product of a stretch of
//! interleaved samples `x = [i0, q0, i1, q1, …]` with a complex table `t` stored as two
//! real tables `tre = [Re t0, −Im t0, …]`, `tim = [Im t0, Re t0, …]`, so that
//! `Σ x_k·t_k = Σ x·tre + j·Σ x·tim` reduces to two real dot products that vectorise.
//! The plain sums of I and Q are returned too (the DC estimate). Written with 16
//! independent lanes so the compiler emits SIMD; compiled for AVX-512, AVX2+FMA and the
//! baseline, picked at run time. The batch forms (many windows of a decimating filter in
//! one call) of the two kernels the decimators spend most in, i8 complex and f32 real,
//! also have AVX-512 intrinsics versions, used when the processor has them.

use crate::simd::Level;
use crate::simd::vectorised;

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

/// Result of `cdot`: `Σ x·t` and the plain sums of I and Q.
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

/// The body of the complex dot product (see [`Sample::cdot`]), expanded for each lane
/// type inside each compiled version. Written with 16 independent lanes so the compiler
/// emits SIMD.
macro_rules! cdot_body {
    ($x:expr, $tre:expr, $tim:expr) => {{
        let (x, tre, tim) = ($x, $tre, $tim);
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
    }};
}

/// The body of the real-tap dot product (see [`Sample::rdot`]).
macro_rules! rdot_body {
    ($x:expr, $h2:expr) => {{
        let (x, h2) = ($x, $h2);
        const L: usize = 16;
        let n = x.len().min(h2.len());
        let (x, h2) = (&x[..n], &h2[..n]);
        // Four independent accumulators, so the adds do not wait on each other.
        let mut acc = [[0f32; L]; 4];
        let xc = x.chunks_exact(4 * L);
        let hc = h2.chunks_exact(4 * L);
        let (x1, h1) = (xc.remainder(), hc.remainder());
        for (xa, ha) in xc.zip(hc) {
            for ((xs, hs), a) in xa.chunks_exact(L).zip(ha.chunks_exact(L)).zip(acc.iter_mut()) {
                for j in 0..L {
                    a[j] += xs[j] as f32 * hs[j];
                }
            }
        }
        let xc = x1.chunks_exact(L);
        let xr = xc.remainder();
        let hc = h1.chunks_exact(L);
        let hr = hc.remainder();
        for (xa, ha) in xc.zip(hc) {
            for j in 0..L {
                acc[0][j] += xa[j] as f32 * ha[j];
            }
        }
        let acc: [f32; L] = std::array::from_fn(|j| (acc[0][j] + acc[1][j]) + (acc[2][j] + acc[3][j]));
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
    }};
}

macro_rules! kernels_impl {
    ($t:ty, $cdot:ident, $cdot_many:ident, $rdot:ident, $rdot_many:ident) => {
        vectorised! {
            fn $cdot(x: &[$t], tre: &[f32], tim: &[f32]) -> Dot {
                cdot_body!(x, tre, tim)
            }
        }

        vectorised! {
            /// `out[k]` = the dot product of the window starting at `x[k·step]`: many outputs of
            /// a decimating filter in one call, with no dispatch between them.
            fn $cdot_many(x: &[$t], tre: &[f32], tim: &[f32], step: usize, out: &mut [Dot]) {
                let w = tre.len().min(tim.len());
                for (k, o) in out.iter_mut().enumerate() {
                    let a = (k * step).min(x.len());
                    *o = cdot_body!(&x[a..(a + w).min(x.len())], tre, tim);
                }
            }
        }

        vectorised! {
            fn $rdot(x: &[$t], h2: &[f32]) -> (f32, f32) {
                rdot_body!(x, h2)
            }
        }

        vectorised! {
            /// As the complex one, for real taps (`out[k] = (re, im)`).
            fn $rdot_many(x: &[$t], h2: &[f32], step: usize, out: &mut [(f32, f32)]) {
                let w = h2.len();
                for (k, o) in out.iter_mut().enumerate() {
                    let a = (k * step).min(x.len());
                    *o = rdot_body!(&x[a..(a + w).min(x.len())], h2);
                }
            }
        }
    };
}

kernels_impl!(i8, cdot_i8, cdot_many_i8, rdot_i8, rdot_many_i8);
kernels_impl!(i16, cdot_i16, cdot_many_i16, rdot_i16, rdot_many_i16);
kernels_impl!(f32, cdot_f32, cdot_many_f32, rdot_f32, rdot_many_f32);

/// An interleaved I/Q element type a kernel can read.
pub trait Sample: Copy + Default + Send + Sync + 'static {
    /// Complex dot product of interleaved `x` with the split table `(tre, tim)`; `x` must
    /// start on an I value. Lengths are truncated to the shortest.
    fn cdot(x: &[Self], tre: &[f32], tim: &[f32]) -> Dot;
    /// `Σ x_k·h_k` (real part, imaginary part) for real taps given duplicated,
    /// `h2 = [h0, h0, h1, h1, …]`; lengths are truncated to the shortest.
    fn rdot(x: &[Self], h2: &[f32]) -> (f32, f32);
    /// `out[k] = cdot(x[k·step ..], …)`: the windows of a decimating filter, `step`
    /// values (not samples) apart, by the kernels of `simd` (the stage's, chosen when it
    /// was built).
    fn cdot_many(simd: Level, x: &[Self], tre: &[f32], tim: &[f32], step: usize, out: &mut [Dot]);
    /// As [`Sample::cdot_many`] for [`Sample::rdot`].
    fn rdot_many(simd: Level, x: &[Self], h2: &[f32], step: usize, out: &mut [(f32, f32)]);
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
    fn cdot_many(simd: Level, x: &[Self], tre: &[f32], tim: &[f32], step: usize, out: &mut [Dot]) {
        #[cfg(target_arch = "x86_64")]
        if let Level::Avx512(t) = simd
            && crate::simd::avx512::cdot_many_i8(t, x, tre, tim, step, out)
        {
            return;
        }
        let _ = simd;
        cdot_many_i8(x, tre, tim, step, out)
    }
    fn rdot_many(_: Level, x: &[Self], h2: &[f32], step: usize, out: &mut [(f32, f32)]) {
        rdot_many_i8(x, h2, step, out)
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
    fn cdot_many(_: Level, x: &[Self], tre: &[f32], tim: &[f32], step: usize, out: &mut [Dot]) {
        cdot_many_i16(x, tre, tim, step, out)
    }
    fn rdot_many(_: Level, x: &[Self], h2: &[f32], step: usize, out: &mut [(f32, f32)]) {
        rdot_many_i16(x, h2, step, out)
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
    fn cdot_many(_: Level, x: &[Self], tre: &[f32], tim: &[f32], step: usize, out: &mut [Dot]) {
        cdot_many_f32(x, tre, tim, step, out)
    }
    fn rdot_many(simd: Level, x: &[Self], h2: &[f32], step: usize, out: &mut [(f32, f32)]) {
        #[cfg(target_arch = "x86_64")]
        if let Level::Avx512(t) = simd
            && crate::simd::avx512::rdot_many_f32(t, x, h2, step, out)
        {
            return;
        }
        let _ = simd;
        rdot_many_f32(x, h2, step, out)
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
    fn batch_kernels_match_one_window_at_a_time() {
        // On an AVX-512 machine `i8::cdot_many` takes the intrinsics path; elsewhere this
        // checks the portable one.
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(11);
        for (taps, step) in [(19usize, 20usize), (24, 16), (8, 6), (3, 2), (1, 2), (61, 40)] {
            let t: Vec<Complex64> =
                (0..taps).map(|_| Complex64::from_polar(1.0, rng.random_range(0.0..std::f64::consts::TAU))).collect();
            let (tre, tim) = split_table(&t);
            let x: Vec<i8> = (0..4000).map(|_| rng.random_range(-128..=127) as i8).collect();
            let count = (x.len() - tre.len()) / step + 1;
            let mut many = vec![Dot::default(); count];
            i8::cdot_many(Level::detect(), &x, &tre, &tim, step, &mut many);
            for (k, m) in many.iter().enumerate() {
                let one = i8::cdot(&x[k * step..k * step + tre.len()], &tre, &tim);
                let tol = 1e-3 * taps as f32;
                assert!((m.re - one.re).abs() < tol && (m.im - one.im).abs() < tol, "{taps} taps, window {k}");
                assert!((m.sum_i - one.sum_i).abs() < 1e-3 && (m.sum_q - one.sum_q).abs() < 1e-3, "{taps}, {k}");
            }
        }
    }

    #[test]
    fn real_batch_kernel_matches_one_window_at_a_time() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(12);
        for (taps, step) in [(241usize, 8usize), (19, 20), (32, 4), (5, 2), (121, 6)] {
            let h: Vec<f32> = (0..taps).map(|_| rng.random_range(-1.0..1.0)).collect();
            let h2: Vec<f32> = h.iter().flat_map(|&v| [v, v]).collect();
            let x: Vec<f32> = (0..6000).map(|_| rng.random_range(-1.0..1.0)).collect();
            let count = (x.len() - h2.len()) / step + 1;
            let mut many = vec![(0.0, 0.0); count];
            f32::rdot_many(Level::detect(), &x, &h2, step, &mut many);
            for (k, m) in many.iter().enumerate() {
                let one = f32::rdot(&x[k * step..k * step + h2.len()], &h2);
                assert!((m.0 - one.0).abs() < 1e-4 && (m.1 - one.1).abs() < 1e-4, "{taps} taps, window {k}");
            }
        }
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
