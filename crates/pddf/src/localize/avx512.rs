//! The filter's two hot loops with AVX-512 intrinsics (x86-64, detected at run time):
//! the likelihood pass and the motion noise's Box–Muller transform
//! ([`super::normals`] describes the latter).
//!
//! A window's von Mises-plus-outlier log-likelihood is `ln(e^x + ε) = ln ε + max(δ, 0) +
//! ln(1 + e^(−|δ|))`, `δ = x − ln ε`, `x = ln peak + κ(cos r − 1)`. The geometry and `δ`
//! stay in double precision; the soft-plus term, which lies in `[0, ln 2]` and needs an
//! exponential and a logarithm, is taken in single precision sixteen lanes at a time
//! (absolute error < 1e-7 nats, against log-weights that move by whole nats per window):
//! `e^u` by `scalef` and a degree-6 series, `ln(1+y) = 2·atanh(y/(2+y))` by a series in
//! its square. The portable loop in `filter.rs` does the same sums in double precision;
//! the two agree to 1e-6 (tested there).

use super::normals::LANES;
use std::arch::x86_64::*;

/// `logw[i] += λ·ln p(z | particle i)` for the leading multiple of 16 particles, with
/// `k = (κ, ln peak, ln ε)` (ε > 0) and `w = [sin z, cos z, platform east, platform
/// north]`. Returns how many it did and the largest finite log-weight among them, or
/// `None` (touching nothing) without AVX-512F.
#[allow(clippy::too_many_arguments)]
pub fn loglik_vm_add(
    logw: &mut [f64],
    e: &[f64],
    n: &[f64],
    cb: &[f64],
    sb: &[f64],
    k: (f64, f64, f64),
    w: [f64; 4],
    lam: f64,
) -> Option<(usize, f64)> {
    if !is_x86_feature_detected!("avx512f") || !k.2.is_finite() {
        return None;
    }
    let len = logw.len().min(e.len()).min(n.len()).min(cb.len()).min(sb.len());
    let done = len - len % 16;
    // SAFETY: AVX-512F was just detected; every load and store is of eight doubles at
    // `i` or `i + 8` with `i + 16 ≤ done ≤` each slice's length.
    let max =
        unsafe { likelihood_kernel(&mut logw[..done], &e[..done], &n[..done], &cb[..done], &sb[..done], k, w, lam) };
    Some((done, max))
}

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

/// `ln(1 + e^u)` for `u ≤ 0`, sixteen lanes.
#[inline]
#[target_feature(enable = "avx512f")]
fn softplus_neg(u: __m512) -> __m512 {
    let u = _mm512_max_ps(u, _mm512_set1_ps(-87.0));
    let kf = _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(_mm512_mul_ps(
        u,
        _mm512_set1_ps(std::f32::consts::LOG2_E),
    ));
    let r = _mm512_fnmadd_ps(kf, _mm512_set1_ps(0.693_145_75), u);
    let r = _mm512_fnmadd_ps(kf, _mm512_set1_ps(1.428_606_8e-6), r);
    let p = poly(r, &[1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 720.0]);
    let y = _mm512_scalef_ps(p, kf);
    let s = _mm512_div_ps(y, _mm512_add_ps(y, _mm512_set1_ps(2.0)));
    let q = poly(_mm512_mul_ps(s, s), &[2.0, 2.0 / 3.0, 2.0 / 5.0, 2.0 / 7.0, 2.0 / 9.0, 2.0 / 11.0, 2.0 / 13.0]);
    _mm512_mul_ps(s, q)
}

/// `δ = x − ln ε` for eight particles at `i`.
///
/// # Safety
///
/// AVX-512F must be available, and each pointer in `p` must have eight doubles readable
/// from `i` on.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn delta(i: usize, p: [*const f64; 4], c: &[__m512d; 7]) -> __m512d {
    let [sz, cz, pe, pn, kappa, peak_m_eps, one] = *c;
    // SAFETY: the caller keeps `i + 8` within the slices behind `p`.
    let (e, n, cb, sb) = unsafe {
        (
            _mm512_loadu_pd(p[0].add(i)),
            _mm512_loadu_pd(p[1].add(i)),
            _mm512_loadu_pd(p[2].add(i)),
            _mm512_loadu_pd(p[3].add(i)),
        )
    };
    let (de, dn) = (_mm512_sub_pd(e, pe), _mm512_sub_pd(n, pn));
    let d2 = _mm512_max_pd(_mm512_fmadd_pd(de, de, _mm512_mul_pd(dn, dn)), _mm512_set1_pd(1e-12));
    let cc = _mm512_fmsub_pd(cz, cb, _mm512_mul_pd(sz, sb));
    let ss = _mm512_fmadd_pd(sz, cb, _mm512_mul_pd(cz, sb));
    // 1/d by the 14-bit estimate and two Newton steps (56 bits), not a root and a divide.
    let half = _mm512_mul_pd(_mm512_set1_pd(0.5), d2);
    let mut y = _mm512_rsqrt14_pd(d2);
    for _ in 0..2 {
        y = _mm512_mul_pd(y, _mm512_fnmadd_pd(half, _mm512_mul_pd(y, y), _mm512_set1_pd(1.5)));
    }
    let cos_r = _mm512_mul_pd(_mm512_fmadd_pd(cc, dn, _mm512_mul_pd(ss, de)), y);
    _mm512_fmadd_pd(kappa, _mm512_sub_pd(cos_r, one), peak_m_eps)
}

/// The likelihood pass over whole steps of sixteen particles.
///
/// # Safety
///
/// AVX-512F must be available, and every slice must be at least as long as `logw`
/// ([`loglik_vm_add`] passes them cut to one length).
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx512f")]
unsafe fn likelihood_kernel(
    logw: &mut [f64],
    e: &[f64],
    n: &[f64],
    cb: &[f64],
    sb: &[f64],
    k: (f64, f64, f64),
    w: [f64; 4],
    lam: f64,
) -> f64 {
    let (kappa, log_peak, ln_eps) = k;
    let c = [
        _mm512_set1_pd(w[0]),
        _mm512_set1_pd(w[1]),
        _mm512_set1_pd(w[2]),
        _mm512_set1_pd(w[3]),
        _mm512_set1_pd(kappa),
        _mm512_set1_pd(log_peak - ln_eps),
        _mm512_set1_pd(1.0),
    ];
    let p = [e.as_ptr(), n.as_ptr(), cb.as_ptr(), sb.as_ptr()];
    let (lamv, epsv, zero, inf) =
        (_mm512_set1_pd(lam), _mm512_set1_pd(ln_eps), _mm512_setzero_pd(), _mm512_set1_pd(f64::INFINITY));
    let mut m = _mm512_set1_pd(f64::NEG_INFINITY);
    let lw = logw.as_mut_ptr();
    let mut i = 0;
    while i + 16 <= logw.len() {
        // SAFETY: `i + 16 ≤ logw.len()`, which is every slice's length (see
        // `loglik_vm_add`), so `delta`'s loads and the stores at `i`, `i + 8` stay inside.
        unsafe {
            let (d0, d1) = (delta(i, p, &c), delta(i + 8, p, &c));
            let neg = |d: __m512d| _mm512_cvtpd_ps(_mm512_sub_pd(zero, _mm512_abs_pd(d)));
            let u = _mm512_castpd_ps(_mm512_insertf64x4::<1>(
                _mm512_castpd256_pd512(_mm256_castps_pd(neg(d0))),
                _mm256_castps_pd(neg(d1)),
            ));
            let sp = softplus_neg(u);
            let sp0 = _mm512_cvtps_pd(_mm512_castps512_ps256(sp));
            let sp1 = _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(_mm512_castps_pd(sp))));
            for (off, d, s) in [(0, d0, sp0), (8, d1, sp1)] {
                // `max(0, δ)` in this order keeps a NaN δ (a NaN particle gets a NaN weight, i.e. none).
                let ll = _mm512_add_pd(_mm512_add_pd(epsv, _mm512_max_pd(zero, d)), s);
                let v = _mm512_fmadd_pd(lamv, ll, _mm512_loadu_pd(lw.add(i + off)));
                _mm512_storeu_pd(lw.add(i + off), v);
                // Finite maxima only: NaN fails both ordered comparisons.
                let keep = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(v, inf) & _mm512_cmp_pd_mask::<_CMP_GT_OQ>(v, m);
                m = _mm512_mask_mov_pd(m, keep, v);
            }
        }
        i += 16;
    }
    _mm512_reduce_max_pd(m)
}

/// The motion noise ([`super::normals::Normals::add_pairs`]) sixteen pairs a step, as
/// its portable loop computes them (to single-precision rounding); false (touching
/// nothing) without AVX-512F.
pub fn add_pairs(s: &mut [[u64; LANES]; 4], a: &mut [f64], b: &mut [f64], sa: f64, sb: f64) -> bool {
    if !is_x86_feature_detected!("avx512f") {
        return false;
    }
    // SAFETY: AVX-512F was just detected; loads and stores stay within `a[..n]`,
    // `b[..n]` (whole steps below `n - n % 16`, the rest through stack arrays) and
    // the state's 4 × 16 words.
    unsafe { normals_kernel(s, a, b, sa, sb) };
    true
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
    let q = poly(_mm512_mul_ps(t, t), &[2.0, 2.0 / 3.0, 2.0 / 5.0, 2.0 / 7.0, 2.0 / 9.0]);
    let ln = _mm512_fmadd_ps(k, _mm512_set1_ps(std::f32::consts::LN_2), _mm512_mul_ps(t, q));
    let r = _mm512_sqrt_ps(_mm512_mul_ps(_mm512_set1_ps(-2.0), ln));
    let f = _mm512_mul_ps(
        _mm512_cvtepi32_ps(_mm512_srli_epi32::<6>(_mm512_and_si512(l, _mm512_set1_epi32(0x3fff_ffff)))),
        _mm512_set1_ps(1.0 / 16_777_216.0),
    );
    let p = _mm512_mul_ps(_mm512_sub_ps(f, _mm512_set1_ps(0.5)), _mm512_set1_ps(std::f32::consts::FRAC_PI_2));
    let p2 = _mm512_mul_ps(p, p);
    let c = poly(p2, &[1.0, -0.5, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40_320.0]);
    let s = _mm512_mul_ps(p, poly(p2, &[1.0, -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362_880.0]));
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
/// AVX-512F must be available ([`add_pairs`] checks it).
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
