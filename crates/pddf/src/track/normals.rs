//! Gaussian draws for the motion models, eight at a time.
//!
//! Moving 100,000 particles a step needs 200,000 normal deviates; one scalar ziggurat
//! draw after another spent as long on them as the likelihood took. Here eight
//! xoshiro256++ generators run side by side (their state is four 8-lane columns, so one
//! step of all eight is a handful of vector instructions), and each 64-bit output gives a
//! *pair* of independent standard normals by the Box–Muller transform:
//! `r = √(−2 ln u₁)`, `(g₁, g₂) = r·(cos θ, sin θ)`, θ uniform on the circle.
//!
//! - `u₁ = (h + ½)/2³²` from the high 32 bits `h`, so `u₁ ∈ (0, 1)` and `r ≤ 6.66`: the
//!   tails beyond 6.66 σ (probability 3·10⁻¹¹) are cut, which no filter can notice.
//! - θ from the low 32 bits: two bits pick the quarter turn, thirty the angle within it,
//!   so sine and cosine are short series on `[−π/4, π/4)` and need no range reduction.
//! - `ln` from the exponent bits and `2·atanh((m−1)/(m+1))` on the mantissa `m`, all
//!   branch-free, so the compiler vectorises the whole loop.
//!
//! The draws are reproducible for a seed on every platform.

use super::fastmath::{has_fma, mad};
use super::motion::FilterRng;
use multiversion::multiversion;
use rand::Rng;

const LANES: usize = 8;

/// Eight xoshiro256++ generators in columns, and the Box–Muller transform on their output.
#[derive(Debug, Clone)]
pub struct Normals {
    s: [[u64; LANES]; 4],
}

impl Normals {
    /// Eight generators seeded from `rng` (256 bits each).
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
        Normals { s }
    }

    /// `a[i] += sa·g₁ᵢ` and `b[i] += sb·g₂ᵢ` for independent standard normals `g` (over
    /// the shorter of the two slices).
    pub fn add_pairs(&mut self, a: &mut [f64], b: &mut [f64], sa: f64, sb: f64) {
        add_pairs(&mut self.s, a, b, sa, sb);
    }

    /// Fills `a` and `b` with independent standard normals.
    pub fn fill_pairs(&mut self, a: &mut [f64], b: &mut [f64]) {
        a.iter_mut().for_each(|v| *v = 0.0);
        b.iter_mut().for_each(|v| *v = 0.0);
        self.add_pairs(a, b, 1.0, 1.0);
    }
}

#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma", "aarch64+neon"))]
fn add_pairs(s: &mut [[u64; LANES]; 4], a: &mut [f64], b: &mut [f64], sa: f64, sb: f64) {
    const F: bool = has_fma!();
    let n = a.len().min(b.len());
    let (a, b) = (&mut a[..n], &mut b[..n]);
    let mut st = *s;
    let split = n - n % LANES;
    let (ah, at) = a.split_at_mut(split);
    let (bh, bt) = b.split_at_mut(split);
    for (ac, bc) in ah.chunks_exact_mut(LANES).zip(bh.chunks_exact_mut(LANES)) {
        let x = next8(&mut st);
        for j in 0..LANES {
            let (g1, g2) = box_muller::<F>(x[j]);
            ac[j] += sa * g1;
            bc[j] += sb * g2;
        }
    }
    if !at.is_empty() {
        let x = next8(&mut st);
        for j in 0..at.len() {
            let (g1, g2) = box_muller::<F>(x[j]);
            at[j] += sa * g1;
            bt[j] += sb * g2;
        }
    }
    *s = st;
}

/// One step of each of the eight xoshiro256++ generators (Blackman & Vigna 2019).
#[inline(always)]
fn next8(s: &mut [[u64; LANES]; 4]) -> [u64; LANES] {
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

/// 2⁵²: `from_bits(EXP52 | v) − 2⁵²` is `v` exactly for `v < 2⁵²`.
const TWO52: f64 = 4_503_599_627_370_496.0;
const EXP52: u64 = 0x4330_0000_0000_0000;

/// A small unsigned integer as `f64`, by the bits (the same on every target, and vectorised).
#[inline(always)]
fn small_u64_f64(v: u64) -> f64 {
    f64::from_bits(EXP52 | v) - TWO52
}

/// `ln x` for `x` in `(0, 1]` (normal floats), branch-free; relative error < 1e-10.
#[inline(always)]
fn ln_unit<const F: bool>(x: f64) -> f64 {
    let bits = x.to_bits();
    let k = small_u64_f64(bits >> 52) - 1023.0;
    let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    // m in [1, 2) → [1/√2, √2), so |t| ≤ 0.172 below.
    let big = m > std::f64::consts::SQRT_2;
    let m = if big { 0.5 * m } else { m };
    let k = if big { k + 1.0 } else { k };
    let t = (m - 1.0) / (m + 1.0);
    let t2 = t * t;
    let t4 = t2 * t2;
    // 2·atanh t = 2t·(1 + t²/3 + … + t¹⁰/11); truncation < t¹²/13 < 6e-11.
    let q = mad::<F>(
        t4,
        mad::<F>(t4, mad::<F>(t2, 1.0 / 11.0, 1.0 / 9.0), mad::<F>(t2, 1.0 / 7.0, 1.0 / 5.0)),
        mad::<F>(t2, 1.0 / 3.0, 1.0),
    );
    mad::<F>(k, std::f64::consts::LN_2, 2.0 * t * q)
}

/// `(cos φ, sin φ)` for `φ` in `[−π/4, π/4]`, by their series to φ¹⁰ and φ¹¹ (error < 2e-10).
#[inline(always)]
fn cos_sin_octant<const F: bool>(p: f64) -> (f64, f64) {
    let p2 = p * p;
    let p4 = p2 * p2;
    let c = mad::<F>(
        p4,
        mad::<F>(p4, mad::<F>(p2, -1.0 / 3_628_800.0, 1.0 / 40_320.0), mad::<F>(p2, -1.0 / 720.0, 1.0 / 24.0)),
        mad::<F>(p2, -0.5, 1.0),
    );
    let s = mad::<F>(
        p4,
        mad::<F>(p4, mad::<F>(p2, -1.0 / 39_916_800.0, 1.0 / 362_880.0), mad::<F>(p2, -1.0 / 5040.0, 1.0 / 120.0)),
        mad::<F>(p2, -1.0 / 6.0, 1.0),
    );
    (c, p * s)
}

/// Two independent standard normals from 64 random bits (Box–Muller; see the module).
#[inline(always)]
pub fn box_muller<const F: bool>(x: u64) -> (f64, f64) {
    let u1 = (small_u64_f64(x >> 32) + 0.5) * (1.0 / 4_294_967_296.0);
    let r = (-2.0 * ln_unit::<F>(u1)).sqrt();
    let lo = x & 0xffff_ffff;
    // φ uniform on [−π/4, π/4); the quarter turn from the top two bits: bit 0 swaps
    // (φ → π/2 − φ), bit 1 negates both (a half turn), together the whole circle.
    let f = small_u64_f64(lo & 0x3fff_ffff) * (1.0 / 1_073_741_824.0);
    let (c, s) = cos_sin_octant::<F>((f - 0.5) * std::f64::consts::FRAC_PI_2);
    let swap = lo & (1 << 30) != 0;
    let (c, s) = if swap { (s, c) } else { (c, s) };
    let r = if lo & (1 << 31) != 0 { -r } else { r };
    (r * c, r * s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn ln_and_trig_match_std() {
        for k in 1..=100_000u64 {
            let x = k as f64 / 100_000.0;
            for l in [ln_unit::<false>(x), ln_unit::<true>(x)] {
                assert!((l - x.ln()).abs() <= 1e-10 * (1.0 + x.ln().abs()), "{x}");
            }
        }
        assert!((ln_unit::<false>(1e-300) - 1e-300f64.ln()).abs() < 1e-8);
        for k in -1000..=1000 {
            let p = k as f64 / 1000.0 * std::f64::consts::FRAC_PI_4;
            for (c, s) in [cos_sin_octant::<false>(p), cos_sin_octant::<true>(p)] {
                assert!((c - p.cos()).abs() < 2e-10 && (s - p.sin()).abs() < 2e-10, "{p}");
            }
        }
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
