//! Weighing the cloud: each particle's log-likelihood of a window, added to its
//! log-weight (the filter's hot loop, vectorised), and the weighted moments that
//! summarise the cloud.
//!
//! A particle is (E, N, b): the tag's position and the array's heading offset. A window
//! is a world azimuth `z` taken from the platform at `(pe, pn)`; the residual is
//! `z + b − az(particle)`, and its cosine is computed by dot products,
//! `cos(z + b − az) = (cos(z+b)·ΔN + sin(z+b)·ΔE)/d`, with no arctangent. These are
//! portable loops compiled for each SIMD target ([`crate::simd`]).

use super::fastmath::{has_fma, ln_add_exp_with, mad};
use super::likelihood::{VonMisesMixture, gaussian_ln};
use super::motion::Particles;
use crate::angle::wrap_pi;
use crate::simd::vectorised;

vectorised! {
    /// `λ·ln p(z | particle)` for every particle into `out`: the hot loop, vectorised.
    /// `w = [sin z, cos z, platform east, platform north]`.
    pub fn loglik_vm(out: &mut [f64], p: &Particles, lik: &VonMisesMixture, w: [f64; 4], lam: f64) {
        let n = out.len().min(p.e.len());
        let (e, nn, cb, sb) = (&p.e[..n], &p.n[..n], &p.cb[..n], &p.sb[..n]);
        let out = &mut out[..n];
        let (kappa, log_peak, ln_eps) = lik.parts();
        let k = (kappa, log_peak, ln_eps, ln_eps > f64::NEG_INFINITY);
        const F: bool = has_fma!();
        for i in 0..n {
            out[i] = lam * vm_term::<F>(e[i], nn[i], cb[i], sb[i], k, w);
        }
    }
}

/// One particle's `ln p(z | particle)` for the vectorised loops: `k = (κ, ln peak,
/// ln ε-share, outliers on)`, `w = [sin z, cos z, platform east, platform north]`;
/// multiply–adds fused when `F`.
#[inline(always)]
fn vm_term<const F: bool>(e: f64, n: f64, cb: f64, sb: f64, k: (f64, f64, f64, bool), w: [f64; 4]) -> f64 {
    let (kappa, log_peak, ln_eps, outliers) = k;
    let [sz, cz, pe, pn] = w;
    let (de, dn) = (e - pe, n - pn);
    let d2 = mad::<F>(de, de, dn * dn).max(1e-12);
    let c = mad::<F>(cz, cb, -sz * sb);
    let s = mad::<F>(sz, cb, cz * sb);
    let x = mad::<F>(kappa, mad::<F>(c, dn, s * de) / d2.sqrt() - 1.0, log_peak);
    if outliers { ln_add_exp_with::<F>(x, ln_eps) } else { x }
}

/// `logw[i] += λ·ln p(z | particle i)` (as [`loglik_vm`]) in the same pass, returning the
/// largest finite log-weight (−∞ when none is).
pub fn loglik_vm_add(logw: &mut [f64], p: &Particles, lik: &VonMisesMixture, w: [f64; 4], lam: f64) -> f64 {
    let n = logw.len().min(p.e.len()).min(p.n.len()).min(p.cb.len()).min(p.sb.len());
    loglik_vm_add_columns(&mut logw[..n], &p.e[..n], &p.n[..n], &p.cb[..n], &p.sb[..n], lik, w, lam)
}

vectorised! {
    /// [`loglik_vm_add`] on the columns.
    #[allow(clippy::too_many_arguments)]
    pub fn loglik_vm_add_columns(
        logw: &mut [f64],
        e: &[f64],
        nn: &[f64],
        cb: &[f64],
        sb: &[f64],
        lik: &VonMisesMixture,
        w: [f64; 4],
        lam: f64,
    ) -> f64 {
        const L: usize = 8;
        let n = logw.len().min(e.len()).min(nn.len()).min(cb.len()).min(sb.len());
        let (e, nn, cb, sb) = (&e[..n], &nn[..n], &cb[..n], &sb[..n]);
        let logw = &mut logw[..n];
        let (kappa, log_peak, ln_eps) = lik.parts();
        let outliers = ln_eps > f64::NEG_INFINITY;
        let k = (kappa, log_peak, ln_eps, outliers);
        const F: bool = has_fma!();
        // Finite maxima only (NaN fails both comparisons), over L lanes so the loop vectorises.
        let mut m = [f64::NEG_INFINITY; L];
        let split = n - n % L;
        let (lw, lr) = logw.split_at_mut(split);
        let chunks = lw
            .chunks_exact_mut(L)
            .zip(e.chunks_exact(L))
            .zip(nn.chunks_exact(L))
            .zip(cb.chunks_exact(L))
            .zip(sb.chunks_exact(L));
        for ((((c, e), nn), cb), sb) in chunks {
            for j in 0..L {
                let v = mad::<F>(lam, vm_term::<F>(e[j], nn[j], cb[j], sb[j], k, w), c[j]);
                c[j] = v;
                m[j] = if v < f64::INFINITY && v > m[j] { v } else { m[j] };
            }
        }
        for (j, l) in lr.iter_mut().enumerate() {
            let i = split + j;
            let v = mad::<F>(lam, vm_term::<F>(e[i], nn[i], cb[i], sb[i], k, w), *l);
            *l = v;
            m[0] = if v < f64::INFINITY && v > m[0] { v } else { m[0] };
        }
        m.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b))
    }
}

/// `λ`-free log-likelihood of one window (or history group) for a particle, by dot
/// products: `cos(z + b − az) = (cos(z+b)·ΔN + sin(z+b)·ΔE)/d`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn vm_ln(lik: &VonMisesMixture, sz: f64, cz: f64, pe: f64, pn: f64, e: f64, n: f64, cb: f64, sb: f64) -> f64 {
    let de = e - pe;
    let dn = n - pn;
    let d2 = de * de + dn * dn;
    let c = cz * cb - sz * sb;
    let s = sz * cb + cz * sb;
    // A particle on the platform itself (d → 0) has no direction: cos r = 0 there.
    let cos_r = (c * dn + s * de) / d2.max(1e-12).sqrt();
    lik.ln_density_cos(cos_r)
}

/// `λ·ln p(z | particle)` for every particle into `out` under the paper's Gaussian of
/// σ `sigma_rad` on the wrapped residual; `(pe, pn)` the platform, `z_rad` the window's
/// world azimuth.
pub fn loglik_gaussian(out: &mut Vec<f64>, p: &Particles, z_rad: f64, pe: f64, pn: f64, sigma_rad: f64, lam: f64) {
    out.clear();
    out.extend((0..p.len()).map(|i| {
        let az = (p.e[i] - pe).atan2(p.n[i] - pn);
        let r = wrap_pi(z_rad + p.b[i] - az);
        lam * gaussian_ln(r, sigma_rad)
    }));
}

/// Weighted mean and covariance of (E, N, b).
pub fn moments(p: &Particles, w: &[f64]) -> ([f64; 3], [[f64; 3]; 3]) {
    let n = p.len().min(w.len());
    if n == 0 {
        return ([f64::NAN; 3], [[f64::NAN; 3]; 3]);
    }
    // One pass about a reference particle: the cloud's offsets from it are small enough
    // (metres on a frame of kilometres) that E[d²] − E[d]² loses nothing that matters.
    let r = [p.e[0], p.n[0], p.b[0]];
    let a = weighted_moments(&p.e[..n], &p.n[..n], &p.b[..n], &w[..n], r);
    let sw = a[0];
    let md = [a[1] / sw, a[2] / sw, a[3] / sw];
    let m = [r[0] + md[0], r[1] + md[1], r[2] + md[2]];
    let c = |k: usize, x: usize, y: usize| a[k] / sw - md[x] * md[y];
    let (ee, en, eb, nn, nb, bb) = (c(4, 0, 0), c(5, 0, 1), c(6, 0, 2), c(7, 1, 1), c(8, 1, 2), c(9, 2, 2));
    (m, [[ee, en, eb], [en, nn, nb], [eb, nb, bb]])
}

vectorised! {
    /// `Σw`, `Σw·d` and `Σw·d·dᵀ` (six entries) of the offsets `d` from `r`, with eight
    /// partial sums each (vectorised).
    fn weighted_moments(e: &[f64], n: &[f64], b: &[f64], w: &[f64], r: [f64; 3]) -> [f64; 10] {
        const L: usize = 8;
        let mut a = [[0.0f64; L]; 10];
        let mut add = |ej: f64, nj: f64, bj: f64, wj: f64, j: usize| {
            let (de, dn, db) = (ej - r[0], nj - r[1], bj - r[2]);
            let (we, wn, wb) = (wj * de, wj * dn, wj * db);
            a[0][j] += wj;
            a[1][j] += we;
            a[2][j] += wn;
            a[3][j] += wb;
            a[4][j] += we * de;
            a[5][j] += we * dn;
            a[6][j] += we * db;
            a[7][j] += wn * dn;
            a[8][j] += wn * db;
            a[9][j] += wb * db;
        };
        let len = e.len().min(n.len()).min(b.len()).min(w.len());
        let full = len - len % L;
        for k in (0..full).step_by(L) {
            let (ec, nc, bc, wc) = (&e[k..k + L], &n[k..k + L], &b[k..k + L], &w[k..k + L]);
            for j in 0..L {
                add(ec[j], nc[j], bc[j], wc[j], j);
            }
        }
        for k in full..len {
            add(e[k], n[k], b[k], w[k], 0);
        }
        let mut out = [0.0; 10];
        for (o, v) in out.iter_mut().zip(&a) {
            *o = v.iter().sum();
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::localize::motion::FilterRng;
    use rand::{RngExt, SeedableRng};

    /// The fused pass (log-weights updated and their maximum found in one sweep) against
    /// the plain pass and the scalar formula, over particles near and far, on and off the
    /// bearing, and a NaN.
    #[test]
    fn fused_likelihood_pass_matches_the_plain_pass() {
        let mut rng = FilterRng::seed_from_u64(3);
        let n = 16 * 50 + 5;
        let mut p = Particles::default();
        for i in 0..n {
            let r = 10f64.powf(rng.random::<f64>() * 4.0 - 1.0);
            let a = rng.random::<f64>() * std::f64::consts::TAU;
            p.e.push(r * a.sin());
            p.n.push(r * a.cos());
            p.b.push(if i % 7 == 0 { 0.3 } else { 0.01 * (i % 5) as f64 });
        }
        p.e[17] = f64::NAN;
        p.refresh_trig();
        for (sigma_deg, eps) in [(0.2, 0.02), (3.0, 0.001), (20.0, 0.3)] {
            let lik = VonMisesMixture::new(f64::to_radians(sigma_deg), eps);
            let z: f64 = 0.7;
            let w = [z.sin(), z.cos(), 3.0, -2.0];
            let start: Vec<f64> = (0..n).map(|i| -(i as f64) * 0.01).collect();
            let (mut a, mut b) = (start.clone(), start.clone());
            let ma = loglik_vm_add(&mut a, &p, &lik, w, 0.7);
            let mut ll = vec![0.0; n];
            loglik_vm(&mut ll, &p, &lik, w, 0.7);
            b.iter_mut().zip(&ll).for_each(|(x, l)| *x += l);
            let mb = b.iter().copied().filter(|v| v.is_finite()).fold(f64::NEG_INFINITY, f64::max);
            for i in (0..n).step_by(37).filter(|&i| i != 17) {
                let want = start[i] + 0.7 * vm_ln(&lik, w[0], w[1], w[2], w[3], p.e[i], p.n[i], p.cb[i], p.sb[i]);
                assert!((a[i] - want).abs() < 1e-6 * (1.0 + want.abs()), "σ {sigma_deg}°, {i}: {} {want}", a[i]);
            }
            assert!(a[17].is_nan() && b[17].is_nan());
            for i in (0..n).filter(|&i| i != 17) {
                assert!((a[i] - b[i]).abs() < 1e-6 * (1.0 + b[i].abs()), "σ {sigma_deg}°, {i}: {} {}", a[i], b[i]);
            }
            assert!((ma - mb).abs() < 1e-6 * (1.0 + mb.abs()) && ma.is_finite(), "{ma} {mb}");
        }
    }

    /// The Gaussian pass against its formula, and the moments of a known cloud.
    #[test]
    fn gaussian_pass_and_moments() {
        let mut p = Particles {
            e: vec![10.0, 0.0, -3.0],
            n: vec![0.0, 10.0, 4.0],
            b: vec![0.0, 0.1, -0.2],
            ..Default::default()
        };
        p.refresh_trig();
        let mut out = Vec::new();
        loglik_gaussian(&mut out, &p, 0.0, 0.0, 0.0, 0.2, 0.5);
        for i in 0..3 {
            let r = wrap_pi(p.b[i] - p.e[i].atan2(p.n[i]));
            assert!((out[i] - 0.5 * gaussian_ln(r, 0.2)).abs() < 1e-12);
        }
        let (m, c) = moments(&p, &[0.5, 0.25, 0.25]);
        assert!((m[0] - 4.25).abs() < 1e-12 && (m[1] - 3.5).abs() < 1e-12 && (m[2] + 0.025).abs() < 1e-12);
        let vee = 0.5 * 10.0f64.powi(2) + 0.25 * 9.0 - 4.25f64.powi(2);
        assert!((c[0][0] - vee).abs() < 1e-9, "{c:?}");
    }
}
