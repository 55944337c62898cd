//! Branch-free `exp` and `ln(1+u)` for the filter's per-particle loops, so that the
//! compiler can vectorise them (a libm call per particle cannot be). Relative error below
//! 1e-9 over the ranges the filter uses; log-likelihoods need far less.
//!
//! Each comes in a form generic over `F`, whether the target fuses multiply–adds: the
//! vectorised loops are multiversioned and pass `F = true` in their FMA versions
//! (`has_fma!()`), everything else uses the plain functions (an `f64::mul_add` on a
//! target without FMA would be a slow library call). Polynomials are evaluated in
//! Estrin's form, whose dependent chain is a third as long as Horner's.

const LOG2_E: f64 = std::f64::consts::LOG2_E;
const LN2_HI: f64 = 6.931_471_803_691_238e-1;
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
/// 1.5·2⁵²: adding it rounds to an integer held in the low mantissa bits.
const MAGIC: f64 = 6_755_399_441_055_744.0;

/// In a `#[multiversion]` function: whether this version of it has fused multiply–adds.
macro_rules! has_fma {
    () => {
        multiversion::target::target_cfg_f!(any(target_feature = "fma", target_arch = "aarch64"))
    };
}
pub(crate) use has_fma;

/// `a·b + c`: fused when `F`, else a multiply and an add (the same to rounding).
#[inline(always)]
pub fn mad<const F: bool>(a: f64, b: f64, c: f64) -> f64 {
    if F { a.mul_add(b, c) } else { a * b + c }
}

/// `eˣ` for `x` in `[−700, 700]` (clamped outside), relative error < 1e-9.
#[inline(always)]
pub fn exp_fast(x: f64) -> f64 {
    exp_fast_with::<false>(x)
}

/// [`exp_fast`], fusing multiply–adds when `F`.
#[inline(always)]
pub fn exp_fast_with<const F: bool>(x: f64) -> f64 {
    let x = x.clamp(-700.0, 700.0);
    let t = x * LOG2_E + MAGIC;
    let k = t - MAGIC;
    let r = mad::<F>(-k, LN2_LO, mad::<F>(-k, LN2_HI, x));
    // e^r on |r| ≤ ln2/2 by its Taylor series to r⁹ (truncation < 1e-11), evaluated in
    // Estrin's form: independent pairs instead of one chain of ten dependent steps.
    let p = estrin10::<F>(
        r,
        [1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 720.0, 1.0 / 5040.0, 1.0 / 40320.0, 1.0 / 362_880.0],
    );
    // 2^k from the integer in t's low bits.
    let ki = t.to_bits().wrapping_sub(MAGIC.to_bits());
    let scale = f64::from_bits(ki.wrapping_add(1023) << 52);
    p * scale
}

/// `ln(1 + u)` for `u` in `[0, 1]`, by `2·atanh(s)`, `s = u/(2+u) ≤ 1/3`, to `s¹⁹`; error < 1e-10.
#[inline(always)]
pub fn ln1p_unit(u: f64) -> f64 {
    ln1p_unit_with::<false>(u)
}

/// [`ln1p_unit`], fusing multiply–adds when `F`.
#[inline(always)]
pub fn ln1p_unit_with<const F: bool>(u: f64) -> f64 {
    let s = u / (2.0 + u);
    let s2 = s * s;
    let q = estrin10::<F>(
        s2,
        [1.0, 1.0 / 3.0, 1.0 / 5.0, 1.0 / 7.0, 1.0 / 9.0, 1.0 / 11.0, 1.0 / 13.0, 1.0 / 15.0, 1.0 / 17.0, 1.0 / 19.0],
    );
    2.0 * s * q
}

/// `Σ c[i]·xⁱ` by Estrin's scheme: the pairs `c[2i] + c[2i+1]·x` are independent, then
/// combined with `x²`, `x⁴`, `x⁸`, so the dependent chain is four steps deep, not ten
/// (the vectorised loops that call this are bound by that chain's latency).
#[inline(always)]
fn estrin10<const F: bool>(x: f64, c: [f64; 10]) -> f64 {
    let x2 = x * x;
    let x4 = x2 * x2;
    let x8 = x4 * x4;
    let a0 = mad::<F>(c[1], x, c[0]);
    let a1 = mad::<F>(c[3], x, c[2]);
    let a2 = mad::<F>(c[5], x, c[4]);
    let a3 = mad::<F>(c[7], x, c[6]);
    let a4 = mad::<F>(c[9], x, c[8]);
    let b0 = mad::<F>(a1, x2, a0);
    let b1 = mad::<F>(a3, x2, a2);
    mad::<F>(a4, x8, mad::<F>(b1, x4, b0))
}

/// `ln(eᵃ + eᵇ)` without overflow, branch-free.
#[inline(always)]
pub fn ln_add_exp(a: f64, b: f64) -> f64 {
    ln_add_exp_with::<false>(a, b)
}

/// [`ln_add_exp`], fusing multiply–adds when `F`.
#[inline(always)]
pub fn ln_add_exp_with<const F: bool>(a: f64, b: f64) -> f64 {
    let m = a.max(b);
    let d = -(a - b).abs();
    m + ln1p_unit_with::<F>(exp_fast_with::<F>(d))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_matches_std() {
        let mut worst = 0.0f64;
        let mut x = -700.0;
        while x <= 700.0 {
            let rel = (exp_fast(x) - x.exp()).abs() / x.exp();
            worst = worst.max(rel);
            x += 0.0137;
        }
        assert!(worst < 1e-9, "{worst}");
        // The fused form agrees with the plain one to rounding.
        for k in -1000..1000 {
            let x = k as f64 * 0.7;
            assert!((exp_fast_with::<true>(x) / exp_fast(x) - 1.0).abs() < 1e-14, "{x}");
            let u = (k + 1000) as f64 / 2000.0;
            assert!((ln1p_unit_with::<true>(u) - ln1p_unit(u)).abs() < 1e-15, "{u}");
        }
        assert_eq!(exp_fast(0.0), 1.0);
        assert!(exp_fast(-1e6) >= 0.0 && exp_fast(-1e6) < 1e-300);
    }

    #[test]
    fn ln1p_and_ln_add_exp_match_std() {
        for k in 0..=1000 {
            let u = k as f64 / 1000.0;
            assert!((ln1p_unit(u) - u.ln_1p()).abs() < 1e-10, "{u}");
        }
        for (a, b) in [(0.0f64, 0.0f64), (-3.9, 4.3), (-800.0, -3.9), (10.0, -50.0), (-1e6, 2.0)] {
            let want = if a > b { a + (b - a).exp().ln_1p() } else { b + (a - b).exp().ln_1p() };
            assert!((ln_add_exp(a, b) - want).abs() < 1e-9, "{a} {b}");
        }
    }
}
