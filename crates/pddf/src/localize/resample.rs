//! Weights and resampling, as plain functions (after Chopin's `particles`).
//!
//! Log-weights are normalised by subtracting their maximum before exponentiating, so a
//! run of sharp likelihoods never underflows; the effective sample size of normalised
//! weights `w` is `1/Σw²`. The resampling schemes return, for each output slot, the index
//! of the particle copied there; all are unbiased (each particle is copied `N·wᵢ` times
//! in expectation). Systematic uses one uniform for all slots, stratified one per slot,
//! multinomial (the textbook's, the noisiest) independent draws.

use crate::simd::vectorised;
use rand::{Rng, RngExt};

/// Normalises log-weights in place to weights that sum to 1 (into `w`) and returns
/// `(ln mean weight, ESS)`. Non-finite log-weights count as zero weight; if every weight
/// is zero, all are made equal.
pub fn normalize(logw: &[f64], w: &mut Vec<f64>) -> (f64, f64) {
    normalize_from_max(logw, finite_max(logw), w)
}

/// [`normalize`] when the largest finite log-weight `max` is already known.
pub fn normalize_from_max(logw: &[f64], max: f64, w: &mut Vec<f64>) -> (f64, f64) {
    if !max.is_finite() {
        let n = logw.len().max(1);
        w.clear();
        w.resize(logw.len(), 1.0 / n as f64);
        return (f64::NEG_INFINITY, logw.len() as f64);
    }
    // Every weight is written below: no clearing pass.
    w.resize(logw.len(), 0.0);
    let (sum, s2) = exp_shifted(logw, max, w);
    (max + (sum / logw.len() as f64).ln(), 1.0 / s2)
}

vectorised! {
    /// The largest finite value (−∞ when there is none), vectorised.
    fn finite_max(x: &[f64]) -> f64 {
        const L: usize = 8;
        let mut m = [f64::NEG_INFINITY; L];
        let c = x.chunks_exact(L);
        let r = c.remainder();
        for c in c {
            for j in 0..L {
                let v = if c[j] < f64::INFINITY { c[j] } else { f64::NEG_INFINITY };
                m[j] = if v > m[j] { v } else { m[j] };
            }
        }
        for &v in r {
            if v.is_finite() && v > m[0] {
                m[0] = v;
            }
        }
        m.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }
}

vectorised! {
    /// `w = exp(logw − max) / Σ`, returning `(Σ, Σw²)` of the normalised weights (−∞ and NaN
    /// log-weights give 0); vectorised.
    fn exp_shifted(logw: &[f64], max: f64, w: &mut [f64]) -> (f64, f64) {
        const L: usize = 8;
        let n = logw.len().min(w.len());
        let (logw, w) = (&logw[..n], &mut w[..n]);
        // Eight partial sums over exact chunks, so that the loop and its reduction vectorise.
        const F: bool = super::fastmath::has_fma!();
        #[inline(always)]
        fn one(l: f64, max: f64) -> f64 {
            // NaN and −∞ fail `l >= max − 745` and become 0 (a select, not a branch).
            let keep = if l >= max - 745.0 { 1.0 } else { 0.0 };
            super::fastmath::exp_fast_with::<F>((l - max).max(-745.0)) * keep
        }
        let mut acc = [0.0f64; L];
        let (lc, wc) = (logw.chunks_exact(L), w.chunks_exact_mut(L));
        let (lr, split) = (lc.remainder(), n - n % L);
        for (lc, wc) in lc.zip(wc) {
            for j in 0..L {
                let v = one(lc[j], max);
                wc[j] = v;
                acc[j] += v;
            }
        }
        for (j, &l) in lr.iter().enumerate() {
            let v = one(l, max);
            w[split + j] = v;
            acc[j] += v;
        }
        let sum: f64 = acc.iter().sum();
        let inv = 1.0 / sum;
        let mut acc2 = [0.0f64; L];
        let mut wc = w.chunks_exact_mut(L);
        for c in wc.by_ref() {
            for j in 0..L {
                c[j] *= inv;
                acc2[j] += c[j] * c[j];
            }
        }
        for (j, v) in wc.into_remainder().iter_mut().enumerate() {
            *v *= inv;
            acc2[j] += *v * *v;
        }
        (sum, acc2.iter().sum())
    }
}

/// Walks the cumulative weights once, filling slot `i` with the first particle whose
/// cumulative weight reaches `target(i)` (targets must not decrease).
fn inverse_cdf(w: &[f64], out: &mut Vec<usize>, mut target: impl FnMut(usize) -> f64) {
    let n = w.len();
    out.clear();
    let mut cum = w.first().copied().unwrap_or(0.0);
    let mut j = 0;
    for i in 0..n {
        let t = target(i);
        while cum < t && j + 1 < n {
            j += 1;
            cum += w[j];
        }
        out.push(j);
    }
}

/// Systematic resampling: slot `i` takes the particle whose cumulative weight first
/// exceeds `(i + u)/N`, one `u ~ U[0,1)` for all.
pub fn systematic_resample(w: &[f64], u: f64, out: &mut Vec<usize>) {
    let n = w.len() as f64;
    inverse_cdf(w, out, |i| (i as f64 + u) / n);
}

/// Stratified resampling: one uniform per stratum `[i/N, (i+1)/N)`.
pub fn stratified_resample(w: &[f64], rng: &mut impl Rng, out: &mut Vec<usize>) {
    let n = w.len() as f64;
    inverse_cdf(w, out, |i| (i as f64 + rng.random::<f64>()) / n);
}

/// Multinomial resampling: N independent draws, by sorted uniforms (O(N)).
pub fn multinomial_resample(w: &[f64], rng: &mut impl Rng, out: &mut Vec<usize>) {
    let n = w.len();
    out.clear();
    // Sorted uniforms from normalised exponential spacings.
    let mut e: Vec<f64> = (0..=n).map(|_| -(1.0 - rng.random::<f64>()).ln()).collect();
    let total: f64 = e.iter().sum();
    let mut acc = 0.0;
    for v in e.iter_mut() {
        acc += *v;
        *v = acc / total;
    }
    inverse_cdf(w, out, |i| e[i]);
}

/// The resampling scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    /// One uniform for all slots.
    #[default]
    Systematic,
    /// One uniform per slot.
    Stratified,
    /// Independent draws.
    Multinomial,
}

/// Resamples by `scheme`.
pub fn resample(scheme: Scheme, w: &[f64], rng: &mut impl Rng, out: &mut Vec<usize>) {
    match scheme {
        Scheme::Systematic => systematic_resample(w, rng.random::<f64>(), out),
        Scheme::Stratified => stratified_resample(w, rng, out),
        Scheme::Multinomial => multinomial_resample(w, rng, out),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn normalize_is_stable_and_ess_right() {
        let mut w = Vec::new();
        let (_, ess) = normalize(&[-1000.0, -1000.0, -1000.0, -1000.0], &mut w);
        assert!((ess - 4.0).abs() < 1e-9 && (w[0] - 0.25).abs() < 1e-12);
        let (_, ess) = normalize(&[0.0, f64::NEG_INFINITY, f64::NAN, 0.0], &mut w);
        assert!((ess - 2.0).abs() < 1e-9 && w[1] == 0.0 && w[2] == 0.0);
        let (_, ess) = normalize(&[f64::NEG_INFINITY; 3], &mut w);
        assert_eq!(ess, 3.0);
    }

    #[test]
    fn schemes_are_unbiased() {
        let w = [0.1, 0.0, 0.6, 0.3];
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        for scheme in [Scheme::Systematic, Scheme::Stratified, Scheme::Multinomial] {
            let mut counts = [0usize; 4];
            let mut out = Vec::new();
            let reps = 20_000;
            for _ in 0..reps {
                resample(scheme, &w, &mut rng, &mut out);
                assert_eq!(out.len(), 4);
                for &i in &out {
                    counts[i] += 1;
                }
            }
            for k in 0..4 {
                let f = counts[k] as f64 / (4 * reps) as f64;
                assert!((f - w[k]).abs() < 0.01, "{scheme:?} {k}: {f}");
            }
            assert_eq!(counts[1], 0);
        }
    }
}
