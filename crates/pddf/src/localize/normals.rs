//! Gaussian draws for the motion models, sixteen at a time.
//!
//! Moving 100,000 particles a step needs 200,000 normal deviates; one scalar ziggurat
//! draw after another spent as long on them as the likelihood took. Here sixteen
//! xoshiro256++ generators run side by side (their state is four 16-lane columns, so one
//! step of all of them is a handful of vector instructions), and each 64-bit output gives
//! a *pair* of independent standard normals by the Box–Muller transform:
//! `r = √(−2 ln u₁)`, `(g₁, g₂) = r·(cos θ, sin θ)`, θ uniform on the circle.
//!
//! - The transform runs in single precision (relative error ~1e-7, far below anything a
//!   motion model's noise scale means), sixteen lanes to a vector.
//! - `u₁ = (h + ½)/2²⁴` from the high 24 bits `h`, so `u₁ ∈ (0, 1)` and `r ≤ 5.9`: the
//!   radius beyond 5.9 (probability 3·10⁻⁸ per pair) is cut, which no filter can notice.
//! - θ from the low 32 bits: two bits pick the quarter turn, 24 the angle within it, so
//!   sine and cosine are short series on `[−π/4, π/4)` and need no range reduction.
//! - `ln u₁` from the exponent and `2·atanh((m−1)/(m+1))` on the mantissa `m`.
//!
//! On x86-64 processors with AVX-512 the transform is written with intrinsics
//! ([`crate::simd::avx512`]; the mantissa and exponent come from `getmant`/`getexp`); elsewhere a portable loop does
//! the same sums. The two agree to single-precision rounding (tested), so a seed gives
//! the same run on the same kind of processor, and runs within rounding of it elsewhere.

use super::motion::FilterRng;
use crate::simd::Level;
use crate::simd::vectorised;
use rand::Rng;

/// Generators side by side.
pub(crate) const LANES: usize = 16;

/// `2·atanh(t)/(2t)` = Σ t²ᵏ/(2k+1) to t⁸, in powers of t² (`|t| ≤ 0.2`: truncation < 1e-8).
pub(crate) const ATANH_SERIES: [f32; 5] = [1.0, 1.0 / 3.0, 1.0 / 5.0, 1.0 / 7.0, 1.0 / 9.0];
/// `cos φ` to φ⁸, in powers of φ² (on `[−π/4, π/4]`: error < 3e-8).
pub(crate) const COS_SERIES: [f32; 5] = [1.0, -0.5, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40_320.0];
/// `sin φ / φ` to φ⁸, in powers of φ².
pub(crate) const SINC_SERIES: [f32; 5] = [1.0, -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362_880.0];

/// Sixteen xoshiro256++ generators in columns, and the Box–Muller transform on their output.
#[derive(Debug, Clone)]
pub struct Normals {
    s: [[u64; LANES]; 4],
    /// The transform's kernels, chosen when the generators are made.
    simd: Level,
}

impl Normals {
    /// Sixteen generators seeded from `rng` (256 bits each).
    pub fn from_rng(rng: &mut FilterRng) -> Self {
        let mut s = [[0u64; LANES]; 4];
        for j in 0..LANES {
            for row in s.iter_mut() {
                row[j] = rng.next_u64();
            }
            // xoshiro's one bad state (all zero) has probability 2⁻²⁵⁶; rule it out anyway.
            if (0..4).all(|k| s[k][j] == 0) {
                s[0][j] = 0x9e37_79b9_7f4a_7c15;
            }
        }
        Normals { s, simd: Level::detect() }
    }

    /// `a[i] += sa·g₁ᵢ` and `b[i] += sb·g₂ᵢ` for independent standard normals `g` (over
    /// the shorter of the two slices).
    pub fn add_pairs(&mut self, a: &mut [f64], b: &mut [f64], sa: f64, sb: f64) {
        let n = a.len().min(b.len());
        let (a, b) = (&mut a[..n], &mut b[..n]);
        match self.simd {
            #[cfg(target_arch = "x86_64")]
            Level::Avx512(t) => crate::simd::avx512::add_pairs(t, &mut self.s, a, b, sa, sb),
            _ => portable_add_pairs(&mut self.s, a, b, sa, sb),
        }
    }

    /// Fills `a` and `b` with independent standard normals.
    pub fn fill_pairs(&mut self, a: &mut [f64], b: &mut [f64]) {
        a.iter_mut().for_each(|v| *v = 0.0);
        b.iter_mut().for_each(|v| *v = 0.0);
        self.add_pairs(a, b, 1.0, 1.0);
    }
}

vectorised! {
    /// The portable loop (vectorised by the compiler); a last partial chunk uses the first
    /// lanes of a whole step.
    fn portable_add_pairs(s: &mut [[u64; LANES]; 4], a: &mut [f64], b: &mut [f64], sa: f64, sb: f64) {
        let n = a.len().min(b.len());
        let mut st = *s;
        let split = n - n % LANES;
        let (ah, at) = a[..n].split_at_mut(split);
        let (bh, bt) = b[..n].split_at_mut(split);
        for (ac, bc) in ah.chunks_exact_mut(LANES).zip(bh.chunks_exact_mut(LANES)) {
            let x = next16(&mut st);
            for j in 0..LANES {
                let (g1, g2) = box_muller(x[j]);
                ac[j] += sa * g1 as f64;
                bc[j] += sb * g2 as f64;
            }
        }
        if !at.is_empty() {
            let x = next16(&mut st);
            for j in 0..at.len() {
                let (g1, g2) = box_muller(x[j]);
                at[j] += sa * g1 as f64;
                bt[j] += sb * g2 as f64;
            }
        }
        *s = st;
    }
}

/// One step of each of the sixteen xoshiro256++ generators (Blackman & Vigna 2019).
#[inline(always)]
fn next16(s: &mut [[u64; LANES]; 4]) -> [u64; LANES] {
    let mut out = [0u64; LANES];
    for j in 0..LANES {
        let (s0, s1, s2, s3) = (s[0][j], s[1][j], s[2][j], s[3][j]);
        out[j] = s0.wrapping_add(s3).rotate_left(23).wrapping_add(s0);
        let t = s1 << 17;
        let s2 = s2 ^ s0;
        let s3 = s3 ^ s1;
        s[1][j] = s1 ^ s2;
        s[0][j] = s0 ^ s3;
        s[2][j] = s2 ^ t;
        s[3][j] = s3.rotate_left(45);
    }
    out
}

/// `c₀ + x·(c₁ + x·(…))`, unfused (as the portable loop has always summed it).
#[inline(always)]
fn horner(x: f32, c: &[f32; 5]) -> f32 {
    c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * c[4])))
}

/// `2·atanh(t)/t` from `t²` ([`ATANH_SERIES`]).
#[inline(always)]
fn atanh_series(t2: f32) -> f32 {
    2.0 * horner(t2, &ATANH_SERIES)
}

/// `cos φ` and `sin φ / φ` on `[−π/4, π/4]` from `φ²` ([`COS_SERIES`], [`SINC_SERIES`]).
#[inline(always)]
fn cos_sinc(p2: f32) -> (f32, f32) {
    (horner(p2, &COS_SERIES), horner(p2, &SINC_SERIES))
}

/// Two independent standard normals from 64 random bits (Box–Muller; see the module).
#[inline(always)]
pub fn box_muller(x: u64) -> (f32, f32) {
    let u1 = (((x >> 40) as u32) as f32 + 0.5) * (1.0 / 16_777_216.0);
    // ln u₁ = k·ln 2 + ln m, m in [0.75, 1.5) (as the AVX-512 `getmant` gives it).
    let bits = u1.to_bits();
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
    let k = ((bits >> 23) as i32 - 127) as f32;
    let big = m >= 1.5;
    let m = if big { 0.5 * m } else { m };
    let k = if big { k + 1.0 } else { k };
    let t = (m - 1.0) / (m + 1.0);
    let ln = k * std::f32::consts::LN_2 + t * atanh_series(t * t);
    let r = (-2.0 * ln).sqrt();
    let lo = x as u32;
    let f = ((lo & 0x3fff_ffff) >> 6) as f32 * (1.0 / 16_777_216.0);
    let p = (f - 0.5) * std::f32::consts::FRAC_PI_2;
    let (c, sc) = cos_sinc(p * p);
    let s = p * sc;
    // The quarter turn: bit 30 swaps (φ → π/2 − φ), bit 31 negates both (a half turn).
    let (c, s) = if lo & (1 << 30) != 0 { (s, c) } else { (c, s) };
    let r = if lo & (1 << 31) != 0 { -r } else { r };
    (r * c, r * s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn pieces_match_std() {
        for k in -1000..=1000 {
            let p = k as f32 / 1000.0 * std::f32::consts::FRAC_PI_4;
            let (c, s) = cos_sinc(p * p);
            assert!((c - p.cos()).abs() < 1e-7 && (p * s - p.sin()).abs() < 1e-7, "{p}");
            let t = k as f32 / 5000.0;
            assert!((t * atanh_series(t * t) - 2.0 * t.atanh()).abs() < 1e-7, "{t}");
        }
        // The radius from the smallest and largest u₁ the high bits can give.
        for x in [0u64, u64::MAX, 1 << 63, 0x0123_4567_89ab_cdef] {
            let (g1, g2) = box_muller(x);
            // u₁ as the transform rounds it (the top value rounds to 1: r = 0).
            let u1 = ((((x >> 40) as u32) as f32 + 0.5) * (1.0 / 16_777_216.0)) as f64;
            let r = (-2.0 * u1.ln()).sqrt();
            assert!(((g1 as f64).hypot(g2 as f64) - r).abs() < 1e-5 * r.max(1.0), "{x:x}");
        }
    }

    /// The vector kernel (where the processor has it) against the portable loop.
    #[test]
    fn kernel_matches_the_portable_loop() {
        let n = 16 * 40 + 7;
        let g = Normals::from_rng(&mut FilterRng::seed_from_u64(5));
        let (mut g1, mut g2) = (g.clone(), g);
        let (mut a1, mut b1) = (vec![0.5; n], vec![-0.5; n]);
        let (mut a2, mut b2) = (a1.clone(), b1.clone());
        for _ in 0..3 {
            g1.add_pairs(&mut a1, &mut b1, 2.0, 3.0);
            portable_add_pairs(&mut g2.s, &mut a2, &mut b2, 2.0, 3.0);
        }
        for i in 0..n {
            assert!((a1[i] - a2[i]).abs() < 1e-5 && (b1[i] - b2[i]).abs() < 1e-5, "{i}: {} {}", a1[i], a2[i]);
        }
        assert_eq!(g1.s, g2.s);
    }

    /// Moments, the tails, independence of the pair, and the angle's uniformity over
    /// a million pairs; an unused last chunk leaves the slices' tails alone.
    #[test]
    fn pairs_are_independent_standard_normals() {
        let mut rng = FilterRng::seed_from_u64(11);
        let mut g = Normals::from_rng(&mut rng);
        let n = 1_000_003;
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        g.fill_pairs(&mut a, &mut b);
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (ma, mb) = (mean(&a), mean(&b));
        let var = |v: &[f64], m: f64| v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64;
        let cov = a.iter().zip(&b).map(|(x, y)| (x - ma) * (y - mb)).sum::<f64>() / n as f64;
        // Standard errors over 1e6 draws: 0.001 for the mean, 0.0014 for the variance.
        assert!(ma.abs() < 0.005 && mb.abs() < 0.005, "{ma} {mb}");
        assert!((var(&a, ma) - 1.0).abs() < 0.007 && (var(&b, mb) - 1.0).abs() < 0.007);
        assert!(cov.abs() < 0.005, "{cov}");
        let kurt = a.iter().map(|x| x.powi(4)).sum::<f64>() / n as f64;
        assert!((kurt - 3.0).abs() < 0.04, "{kurt}");
        // P(|g| > 3) = 0.0027 and P(|g| > 4) = 6.3e-5.
        let tail = |t: f64| a.iter().chain(&b).filter(|x| x.abs() > t).count() as f64 / (2 * n) as f64;
        assert!((tail(3.0) / 0.0027 - 1.0).abs() < 0.05, "{}", tail(3.0));
        assert!((tail(4.0) / 6.334e-5 - 1.0).abs() < 0.2, "{}", tail(4.0));
        // The angle of each pair is uniform: counts per eighth of the circle.
        let mut bins = [0usize; 8];
        for (x, y) in a.iter().zip(&b) {
            let t = y.atan2(*x) + std::f64::consts::PI;
            bins[((t / std::f64::consts::TAU * 8.0) as usize).min(7)] += 1;
        }
        for c in bins {
            assert!((c as f64 / (n as f64 / 8.0) - 1.0).abs() < 0.01, "{bins:?}");
        }
        // Lag-one correlation along the stream (lanes interleave).
        let lag = a.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / n as f64;
        assert!(lag.abs() < 0.005, "{lag}");
        // Same seed, same draws; `add_pairs` adds scaled draws.
        let mut g2 = Normals::from_rng(&mut FilterRng::seed_from_u64(11));
        let (mut c, mut d) = (vec![1.0; 5], vec![-1.0; 5]);
        g2.add_pairs(&mut c, &mut d, 2.0, 0.5);
        for k in 0..5 {
            assert!((c[k] - (1.0 + 2.0 * a[k])).abs() < 1e-12 && (d[k] - (-1.0 + 0.5 * b[k])).abs() < 1e-12);
        }
    }
}
