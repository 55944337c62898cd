//! The kernels written with AVX-512 intrinsics (see [`super`]): the decimators' i8 and
//! f32 batch dot products, and the motion noise's Box–Muller transform. Each safe entry
//! point takes an [`Avx512`] token, which only [`super::Level::detect`] makes on a
//! processor that has AVX-512 F, BW and VL, and computes what its portable loop computes
//! to single-precision rounding (tested beside that loop).

use super::Avx512;
use crate::dsp::kernels::Dot;
use crate::localize::normals::{ATANH_SERIES, COS_SERIES, LANES, SINC_SERIES};
use std::arch::x86_64::*;

// ---- The decimators' batch dot products ([`crate::dsp::kernels`]) ----

/// Fills `out` as the portable `cdot_many` would (within float rounding) and returns
/// true, or returns false (leaving `out`) when the windows do not fit in `x`.
pub fn cdot_many_i8(_: Avx512, x: &[i8], tre: &[f32], tim: &[f32], step: usize, out: &mut [Dot]) -> bool {
    let w = tre.len().min(tim.len());
    let fits = out.is_empty() || (out.len() - 1) * step + w <= x.len();
    if !fits {
        return false;
    }
    // SAFETY: the token proves AVX-512 F, BW and VL; every load below stays within
    // `x[k·step .. k·step + w]` and `tre/tim[..w]` (checked above), the last partial
    // step by masked loads, which do not touch masked-out lanes.
    unsafe { kernel(x, tre, tim, w, step, out) };
    true
}

/// As [`cdot_many_i8`] for the real-tap kernel on `f32` samples (`out[k] = (re, im)`).
pub fn rdot_many_f32(_: Avx512, x: &[f32], h2: &[f32], step: usize, out: &mut [(f32, f32)]) -> bool {
    let w = h2.len();
    let fits = out.is_empty() || (out.len() - 1) * step + w <= x.len();
    if !fits {
        return false;
    }
    // SAFETY: as in `cdot_many_i8`.
    unsafe { real_kernel(x, h2, step, out) };
    true
}

/// # Safety
///
/// AVX-512F must be available, and every window `k·step .. k·step + h2.len()` of
/// `out` must lie within `x` ([`rdot_many_f32`] checks both).
#[target_feature(enable = "avx512f")]
unsafe fn real_kernel(x: &[f32], h2: &[f32], step: usize, out: &mut [(f32, f32)]) {
    let w = h2.len();
    let (quads, full, rem) = (w / 64, w / 16, w % 16);
    let mask: __mmask16 = ((1u32 << rem) - 1) as u16;
    let h = h2.as_ptr();
    for (k, o) in out.iter_mut().enumerate() {
        // SAFETY: the caller checked the features and that window `k` lies within `x`
        // (see `cdot_many_i8`); the tail is read by masked loads.
        unsafe {
            let base = x.as_ptr().add(k * step);
            // Four accumulators over the long windows, so the adds do not wait on each other.
            let mut a = [_mm512_setzero_ps(); 4];
            for q in 0..quads {
                for (j, aj) in a.iter_mut().enumerate() {
                    let c = 64 * q + 16 * j;
                    *aj = _mm512_fmadd_ps(_mm512_loadu_ps(base.add(c)), _mm512_loadu_ps(h.add(c)), *aj);
                }
            }
            for c in 4 * quads..full {
                a[0] = _mm512_fmadd_ps(_mm512_loadu_ps(base.add(16 * c)), _mm512_loadu_ps(h.add(16 * c)), a[0]);
            }
            if rem > 0 {
                let v = _mm512_maskz_loadu_ps(mask, base.add(16 * full));
                a[1] = _mm512_fmadd_ps(v, _mm512_maskz_loadu_ps(mask, h.add(16 * full)), a[1]);
            }
            let acc = _mm512_add_ps(_mm512_add_ps(a[0], a[1]), _mm512_add_ps(a[2], a[3]));
            *o = (_mm512_mask_reduce_add_ps(0x5555, acc), _mm512_mask_reduce_add_ps(0xAAAA, acc));
        }
    }
}

/// # Safety
///
/// AVX-512F, BW and VL must be available, and every window `k·step .. k·step + w` of
/// `out` must lie within `x`, with `w ≤` the taps' length ([`cdot_many_i8`] checks).
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
unsafe fn kernel(x: &[i8], tre: &[f32], tim: &[f32], w: usize, step: usize, out: &mut [Dot]) {
    let (full, rem) = (w / 16, w % 16);
    let mask: __mmask16 = ((1u32 << rem) - 1) as u16;
    let (tr, ti) = (tre.as_ptr(), tim.as_ptr());
    for (k, o) in out.iter_mut().enumerate() {
        // SAFETY: the caller checked the features and that window `k` lies within `x`
        // (see `cdot_many_i8`); the tail is read by masked loads.
        unsafe {
            let base = x.as_ptr().add(k * step);
            let (mut ar, mut ai, mut s) = (_mm512_setzero_ps(), _mm512_setzero_ps(), _mm512_setzero_ps());
            for c in 0..full {
                let b = _mm_loadu_si128(base.add(16 * c) as *const __m128i);
                let v = _mm512_cvtepi32_ps(_mm512_cvtepi8_epi32(b));
                ar = _mm512_fmadd_ps(v, _mm512_loadu_ps(tr.add(16 * c)), ar);
                ai = _mm512_fmadd_ps(v, _mm512_loadu_ps(ti.add(16 * c)), ai);
                s = _mm512_add_ps(v, s);
            }
            if rem > 0 {
                let b = _mm_maskz_loadu_epi8(mask, base.add(16 * full));
                let v = _mm512_cvtepi32_ps(_mm512_cvtepi8_epi32(b));
                ar = _mm512_fmadd_ps(v, _mm512_maskz_loadu_ps(mask, tr.add(16 * full)), ar);
                ai = _mm512_fmadd_ps(v, _mm512_maskz_loadu_ps(mask, ti.add(16 * full)), ai);
                s = _mm512_add_ps(v, s);
            }
            *o = Dot {
                re: _mm512_reduce_add_ps(ar),
                im: _mm512_reduce_add_ps(ai),
                sum_i: _mm512_mask_reduce_add_ps(0x5555, s),
                sum_q: _mm512_mask_reduce_add_ps(0xAAAA, s),
            };
        }
    }
}

// ---- The motion noise ([`crate::localize::normals`]) ----

/// Horner in f32 with fused multiply–adds.
#[inline]
#[target_feature(enable = "avx512f")]
fn poly(x: __m512, c: &[f32]) -> __m512 {
    let mut acc = _mm512_set1_ps(c[c.len() - 1]);
    for &ci in c[..c.len() - 1].iter().rev() {
        acc = _mm512_fmadd_ps(acc, x, _mm512_set1_ps(ci));
    }
    acc
}

/// The motion noise ([`crate::localize::normals::Normals::add_pairs`]) sixteen pairs a step, as
/// its portable loop computes them (to single-precision rounding).
pub fn add_pairs(_: Avx512, s: &mut [[u64; LANES]; 4], a: &mut [f64], b: &mut [f64], sa: f64, sb: f64) {
    // SAFETY: the token proves AVX-512F; loads and stores stay within `a[..n]`,
    // `b[..n]` (whole steps below `n - n % 16`, the rest through stack arrays) and
    // the state's 4 × 16 words.
    unsafe { normals_kernel(s, a, b, sa, sb) };
}

#[inline]
#[target_feature(enable = "avx512f")]
fn rotl(x: __m512i, k: u32) -> __m512i {
    // `vprolq` needs an immediate: the two rotations used.
    match k {
        23 => _mm512_rol_epi64::<23>(x),
        _ => _mm512_rol_epi64::<45>(x),
    }
}

/// One xoshiro256++ step of eight generators held in four registers.
#[inline]
#[target_feature(enable = "avx512f")]
fn step(st: &mut [__m512i; 4]) -> __m512i {
    let [s0, s1, s2, s3] = *st;
    let out = _mm512_add_epi64(rotl(_mm512_add_epi64(s0, s3), 23), s0);
    let t = _mm512_slli_epi64::<17>(s1);
    let s2 = _mm512_xor_si512(s2, s0);
    let s3 = _mm512_xor_si512(s3, s1);
    let s1 = _mm512_xor_si512(s1, s2);
    let s0 = _mm512_xor_si512(s0, s3);
    let s2 = _mm512_xor_si512(s2, t);
    let s3 = rotl(s3, 45);
    *st = [s0, s1, s2, s3];
    out
}

/// Sixteen pairs from sixteen 64-bit words (`lo` and `hi`: lanes 0–7 and 8–15).
#[inline]
#[target_feature(enable = "avx512f")]
fn transform(lo8: __m512i, hi8: __m512i) -> (__m512, __m512) {
    // High 24 bits and low 32 bits of each word, as sixteen 32-bit lanes.
    let h = _mm512_inserti64x4::<1>(
        _mm512_castsi256_si512(_mm512_cvtepi64_epi32(_mm512_srli_epi64::<40>(lo8))),
        _mm512_cvtepi64_epi32(_mm512_srli_epi64::<40>(hi8)),
    );
    let l = _mm512_inserti64x4::<1>(_mm512_castsi256_si512(_mm512_cvtepi64_epi32(lo8)), _mm512_cvtepi64_epi32(hi8));
    let u1 =
        _mm512_mul_ps(_mm512_add_ps(_mm512_cvtepi32_ps(h), _mm512_set1_ps(0.5)), _mm512_set1_ps(1.0 / 16_777_216.0));
    let m = _mm512_getmant_ps::<_MM_MANT_NORM_P75_1P5, _MM_MANT_SIGN_SRC>(u1);
    let one = _mm512_set1_ps(1.0);
    // A mantissa of 1.5 or more comes back halved: one more in the exponent.
    let k0 = _mm512_getexp_ps(u1);
    let k = _mm512_mask_add_ps(k0, _mm512_cmp_ps_mask::<_CMP_LT_OQ>(m, one), k0, one);
    let t = _mm512_div_ps(_mm512_sub_ps(m, one), _mm512_add_ps(m, one));
    // `2·poly(t², ATANH_SERIES)`: doubling every coefficient is exact, so this is the
    // series the portable loop sums, to its rounding.
    let q = _mm512_mul_ps(_mm512_set1_ps(2.0), poly(_mm512_mul_ps(t, t), &ATANH_SERIES));
    let ln = _mm512_fmadd_ps(k, _mm512_set1_ps(std::f32::consts::LN_2), _mm512_mul_ps(t, q));
    let r = _mm512_sqrt_ps(_mm512_mul_ps(_mm512_set1_ps(-2.0), ln));
    let f = _mm512_mul_ps(
        _mm512_cvtepi32_ps(_mm512_srli_epi32::<6>(_mm512_and_si512(l, _mm512_set1_epi32(0x3fff_ffff)))),
        _mm512_set1_ps(1.0 / 16_777_216.0),
    );
    let p = _mm512_mul_ps(_mm512_sub_ps(f, _mm512_set1_ps(0.5)), _mm512_set1_ps(std::f32::consts::FRAC_PI_2));
    let p2 = _mm512_mul_ps(p, p);
    let c = poly(p2, &COS_SERIES);
    let s = _mm512_mul_ps(p, poly(p2, &SINC_SERIES));
    let swap = _mm512_test_epi32_mask(l, _mm512_set1_epi32(1 << 30));
    let neg = _mm512_test_epi32_mask(l, _mm512_set1_epi32(1 << 31));
    let (c, s) = (_mm512_mask_blend_ps(swap, c, s), _mm512_mask_blend_ps(swap, s, c));
    let r = _mm512_mask_sub_ps(r, neg, _mm512_setzero_ps(), r);
    (_mm512_mul_ps(r, c), _mm512_mul_ps(r, s))
}

/// `dst[0..8] += k·(lanes 0–7 of g)`, `dst[8..16] += k·(lanes 8–15)`.
///
/// # Safety
///
/// AVX-512F must be available, and `dst` must point at sixteen writable doubles.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn add16(dst: *mut f64, g: __m512, k: __m512d) {
    // SAFETY: the caller gives sixteen doubles at `dst`.
    unsafe {
        let lo = _mm512_cvtps_pd(_mm512_castps512_ps256(g));
        let hi = _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(_mm512_castps_pd(g))));
        _mm512_storeu_pd(dst, _mm512_fmadd_pd(lo, k, _mm512_loadu_pd(dst)));
        _mm512_storeu_pd(dst.add(8), _mm512_fmadd_pd(hi, k, _mm512_loadu_pd(dst.add(8))));
    }
}

/// The motion noise sixteen pairs a step.
///
/// # Safety
///
/// AVX-512F must be available ([`add_pairs`]' token proves it).
#[target_feature(enable = "avx512f")]
unsafe fn normals_kernel(s: &mut [[u64; LANES]; 4], a: &mut [f64], b: &mut [f64], sa: f64, sb: f64) {
    let n = a.len().min(b.len());
    // SAFETY: AVX-512F is available (the caller's contract); the state is 4 × 16 words,
    // and the stores stay within `a[..n]`, `b[..n]` (whole steps below `n - n % 16`, the
    // rest through stack arrays).
    unsafe {
        let mut lo: [__m512i; 4] = std::array::from_fn(|k| _mm512_loadu_si512(s[k].as_ptr() as *const _));
        let mut hi: [__m512i; 4] = std::array::from_fn(|k| _mm512_loadu_si512(s[k].as_ptr().add(8) as *const _));
        let (ka, kb) = (_mm512_set1_pd(sa), _mm512_set1_pd(sb));
        let full = n - n % LANES;
        let (pa, pb) = (a.as_mut_ptr(), b.as_mut_ptr());
        let mut i = 0;
        while i < full {
            let (g1, g2) = transform(step(&mut lo), step(&mut hi));
            add16(pa.add(i), g1, ka);
            add16(pb.add(i), g2, kb);
            i += LANES;
        }
        if full < n {
            let (g1, g2) = transform(step(&mut lo), step(&mut hi));
            let (mut ta, mut tb) = ([0.0f64; LANES], [0.0f64; LANES]);
            add16(ta.as_mut_ptr(), g1, ka);
            add16(tb.as_mut_ptr(), g2, kb);
            for j in 0..n - full {
                a[full + j] += ta[j];
                b[full + j] += tb[j];
            }
        }
        for k in 0..4 {
            _mm512_storeu_si512(s[k].as_mut_ptr() as *mut _, lo[k]);
            _mm512_storeu_si512(s[k].as_mut_ptr().add(8) as *mut _, hi[k]);
        }
    }
}
