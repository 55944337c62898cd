//! Branch-free `exp` and `ln(1+u)` for the filter's per-particle loops, so that the
//! compiler can vectorise them (a libm call per particle cannot be). Relative error below
//! 1e-9 over the ranges the filter uses; log-likelihoods need far less.

const LOG2_E: f64 = std::f64::consts::LOG2_E;
const LN2_HI: f64 = 6.931_471_803_691_238e-1;
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
/// 1.5·2⁵²: adding it rounds to an integer held in the low mantissa bits.
const MAGIC: f64 = 6_755_399_441_055_744.0;

/// `eˣ` for `x` in `[−700, 700]` (clamped outside), relative error < 1e-9.
#[inline(always)]
pub fn exp_fast(x: f64) -> f64 {
    let x = x.clamp(-700.0, 700.0);
    let t = x * LOG2_E + MAGIC;
    let k = t - MAGIC;
    let r = x - k * LN2_HI - k * LN2_LO;
    // e^r on |r| ≤ ln2/2 by its Taylor series to r¹⁰ (truncation < 4e-12).
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0
                            + r * (1.0 / 720.0
                                + r * (1.0 / 5040.0
                                    + r * (1.0 / 40320.0 + r * (1.0 / 362_880.0 + r * (1.0 / 3_628_800.0))))))))));
    // 2^k from the integer in t's low bits.
    let ki = t.to_bits().wrapping_sub(MAGIC.to_bits());
    let scale = f64::from_bits(ki.wrapping_add(1023) << 52);
    p * scale
}

/// `ln(1 + u)` for `u` in `[0, 1]`, by `2·atanh(s)`, `s = u/(2+u) ≤ 1/3`; error < 1e-10.
#[inline(always)]
pub fn ln1p_unit(u: f64) -> f64 {
    let s = u / (2.0 + u);
    let s2 = s * s;
    let q = 1.0
        + s2 * (1.0 / 3.0
            + s2 * (1.0 / 5.0
                + s2 * (1.0 / 7.0
                    + s2 * (1.0 / 9.0
                        + s2 * (1.0 / 11.0
                            + s2 * (1.0 / 13.0 + s2 * (1.0 / 15.0 + s2 * (1.0 / 17.0 + s2 * (1.0 / 19.0)))))))));
    2.0 * s * q
}

/// `ln(eᵃ + eᵇ)` without overflow, branch-free.
#[inline(always)]
pub fn ln_add_exp(a: f64, b: f64) -> f64 {
    let m = a.max(b);
    let d = -(a - b).abs();
    m + ln1p_unit(exp_fast(d))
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
