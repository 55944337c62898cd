//! The sandwich (batch-means) estimate of how much wider the batch fit's sampling
//! covariance is than its model's own: what [`super::batch::learn_noise`] turns into the
//! tempering λ.

#![allow(clippy::needless_range_loop)] // index loops read like the maths here

use super::batch::Loss;
use super::linalg::inv3;
use super::observe::Window;

/// How much wider the position's sampling covariance is than the model's own `H⁻¹`, from
/// a sandwich (batch-means) estimate of the M-estimator the fit is: scores
/// `sᵢ = gᵢ·ψ(uᵢ)/σᵢ` (`uᵢ` the scaled residual, ψ the loss's influence) are summed over
/// time blocks of 0 (each window alone), 1, 2, 4 … s, `M = Σ_blocks (Σ s)(Σ s)ᵀ`
/// (averaged over four block phases, times `b/(b−3)` for the three fitted parameters),
/// `V = Hψ⁻¹ M Hψ⁻¹` with `Hψ = Σ ψ′(uᵢ) gᵢgᵢᵀ/σᵢ²` (windows the loss clips count for
/// nothing in the curvature), and the inflation is `tr V_EN / tr H⁻¹_EN`
/// for the longest power-of-two block that leaves at least ten blocks, computed on the
/// residuals prewhitened by their AR(1) fit and scaled back by `1/(1−ρ)²` (Andrews &
/// Monahan 1992). Returns the inflation (clamped to `[1, n/3]`) and the blocks' degrees
/// of freedom. Slow errors (array flex, GPS wander, heading lag) that a window's own
/// scatter cannot see show up in the block sums; an oscillating ripple, which averages
/// out, does not.
pub fn sandwich_inflation(windows: &[Window], r: &[f64], floor: f64, th: [f64; 3], loss: Loss) -> (f64, f64) {
    inflation(windows, r, floor, th, loss, Blocking::Weights)
}

/// The same sandwich with ten blocks over the span (each a tenth of it) and the lugsail
/// correction from blocks a third as long (`2·V(b) − V(b/3)`, r = 3, c = ½: mcmcse's
/// default): what the reported 95 % ellipse is sized from. Blocks twice as long as
/// [`sandwich_inflation`]'s see more of an error correlated over tens of seconds, at the
/// price of a noisier estimate (seven degrees of freedom), which the weights of the
/// windows, learned alongside the fit, should not carry but a region must.
pub fn region_inflation(windows: &[Window], r: &[f64], floor: f64, th: [f64; 3], loss: Loss) -> (f64, f64) {
    inflation(windows, r, floor, th, loss, Blocking::Region)
}

/// How the sandwich blocks its scores: for the windows' weights (the longest power of
/// two that leaves at least ten blocks, lugsail from half blocks) or for the region
/// (a tenth of the span, lugsail from a third).
#[derive(Clone, Copy, PartialEq)]
enum Blocking {
    Weights,
    Region,
}

fn inflation(windows: &[Window], r: &[f64], floor: f64, th: [f64; 3], loss: Loss, blocking: Blocking) -> (f64, f64) {
    let n = windows.len();
    let Some(sc) = Scores::at(windows, r, floor, th, loss) else { return (1.0, n as f64) };
    // Prewhitening (Andrews & Monahan 1992): an AR(1) fit to the residual series takes
    // out the slow part, the batch means see what is left, and 1/(1−ρ)² puts it back.
    let u = &sc.u;
    let mean = u.iter().sum::<f64>() / n as f64;
    let var = u.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
    let rho = if var > 0.0 {
        ((1..n).map(|i| (u[i] - mean) * (u[i - 1] - mean)).sum::<f64>() / (n as f64 * var)).clamp(0.0, 0.95)
    } else {
        0.0
    };
    let white: Vec<f64> = (0..n).map(|i| if i == 0 { u[0] } else { u[i] - rho * u[i - 1] }).collect();
    let span_s = (windows[n - 1].t_us - windows[0].t_us) as f64 * 1e-6;
    // Blocks as long as leave at least ten (each window alone when even 1 s does not).
    let (block_s, lugsail_r) = match blocking {
        Blocking::Weights => {
            let mut block_s = 0.0f64;
            while (block_s * 2.0).max(1.0) * 10.0 <= span_s {
                block_s = (block_s * 2.0).max(1.0);
            }
            (block_s, 2.0)
        }
        Blocking::Region => (if span_s >= 10.0 { span_s / 10.0 * (1.0 + 1e-9) } else { 0.0 }, 3.0),
    };
    let scale = |(v, nb): (f64, f64)| (v / sc.base / (1.0 - rho).powi(2), nb);
    let (f, nb) = scale(batch_means(windows, &sc, &white, block_s));
    // Batch means fall short of the long-run variance by about τ/b for a part correlated
    // over τ (array flex: a few seconds, against blocks of ten or so in a short run);
    // halving the block doubles the shortfall, so `2·V(b) − V(b/2)` (the lugsail form,
    // Vats & Flegal 2022) removes it; `2·V(b) − V(b/3)` leans upwards, as a lugsail for
    // a region is meant to. Only ever a correction upwards: where there is no slow part
    // the two agree, and the noisier extrapolation is not taken.
    let f = if block_s >= 2.0 {
        f.max(2.0 * f - scale(batch_means(windows, &sc, &white, block_s / lugsail_r)).0)
    } else {
        f
    };
    // Consecutive blocks that share a slow error are fewer independent terms than their
    // count: `ν·(1−ρ)/(1+ρ)` for a lag-1 correlation ρ of their sums, the dof the
    // Hotelling widening is taken for.
    let mut nb = (nb - 3.0).max(1.0);
    if block_s > 0.0 {
        let rho_b = block_correlation(windows, &sc, &white, block_s);
        if rho_b > 0.0 {
            nb = (nb * (1.0 - rho_b) / (1.0 + rho_b)).max(1.0);
        }
    }
    let f = f.max(arma_factor(u, mean, var));
    (f.clamp(1.0, (n as f64 / 3.0).max(1.0)), nb)
}

/// Each window's score direction `gᵢ/σᵢ` and influence `ψ(uᵢ)` at the fit, with the
/// inverses of the model's curvature `H` and the loss's `Hψ` (a weak prior on the offset
/// keeps both invertible where the geometry cannot tell it); `None` when either is
/// singular or `tr H⁻¹_EN` is not positive.
struct Scores {
    gs: Vec<[f64; 3]>,
    u: Vec<f64>,
    hpi: [[f64; 3]; 3],
    base: f64,
}

impl Scores {
    fn at(windows: &[Window], r: &[f64], floor: f64, th: [f64; 3], loss: Loss) -> Option<Scores> {
        let n = windows.len();
        let mut h = [[0.0; 3]; 3];
        let mut hp = [[0.0; 3]; 3];
        let mut gs = Vec::with_capacity(n);
        let mut u = Vec::with_capacity(n);
        for (w, &ri) in windows.iter().zip(r) {
            let (de, dn) = (th[0] - w.east_m, th[1] - w.north_m);
            let d2 = (de * de + dn * dn).max(1e-6);
            let s = w.sigma_rad.hypot(floor).max(1e-9);
            let g = [-dn / d2 / s, de / d2 / s, 1.0 / s];
            let dpsi = loss.dpsi(ri / s);
            for a in 0..3 {
                for b in 0..3 {
                    h[a][b] += g[a] * g[b];
                    hp[a][b] += dpsi * g[a] * g[b];
                }
            }
            gs.push(g);
            u.push(loss.psi(ri / s));
        }
        h[2][2] += 1.0 / 10f64.to_radians().powi(2);
        hp[2][2] += 1.0 / 10f64.to_radians().powi(2);
        let hi = inv3(&h)?;
        let hpi = inv3(&hp)?;
        let base = hi[0][0] + hi[1][1];
        if base.is_nan() || base <= 0.0 {
            return None;
        }
        Some(Scores { gs, u, hpi, base })
    }
}

/// `tr V_EN` (before dividing by `tr H⁻¹_EN` and the prewhitening's factor) from batch
/// means of the whitened scores over blocks of `block_s` (four phases; each window alone
/// when 0), and the blocks' count.
fn batch_means(windows: &[Window], sc: &Scores, white: &[f64], block_s: f64) -> (f64, f64) {
    let phases = if block_s > 0.0 { 4 } else { 1 };
    let mut m = [[0.0; 3]; 3];
    let mut blocks = 0usize;
    for ph in 0..phases {
        let sums = block_sums(windows, sc, white, block_s, block_s * ph as f64 / phases as f64);
        for s in &sums {
            for a in 0..3 {
                for b in 0..3 {
                    m[a][b] += s[a] * s[b];
                }
            }
        }
        blocks += sums.len();
    }
    let nb = blocks as f64 / phases as f64;
    // At the fit the scores sum to zero: three parameters use up three blocks.
    let dof = nb / (nb - 3.0).max(1.0);
    let hpi = &sc.hpi;
    let mut tr = 0.0;
    for a in 0..2 {
        tr += (0..3).map(|k| (0..3).map(|l| hpi[a][k] * m[k][l] * hpi[l][a]).sum::<f64>()).sum::<f64>();
    }
    (dof * tr / phases as f64, nb)
}

/// The whitened scores summed over consecutive blocks of `block_s` seconds, their
/// boundaries `shift_s` later than at the first window (each window alone when
/// `block_s` is 0), in time order.
fn block_sums(windows: &[Window], sc: &Scores, white: &[f64], block_s: f64, shift_s: f64) -> Vec<[f64; 3]> {
    let t0 = windows[0].t_us;
    let mut sums = Vec::new();
    let mut cur = [0.0; 3];
    let mut cur_id = i64::MIN;
    for (i, w) in windows.iter().enumerate() {
        let id =
            if block_s > 0.0 { (((w.t_us - t0) as f64 * 1e-6 + shift_s) / block_s).floor() as i64 } else { i as i64 };
        if id != cur_id && cur_id != i64::MIN {
            sums.push(cur);
            cur = [0.0; 3];
        }
        cur_id = id;
        for a in 0..3 {
            cur[a] += sc.gs[i][a] * white[i];
        }
    }
    sums.push(cur);
    sums
}

/// A white floor plus one slow AR(1) part, `ρ(k) = a·φᵏ` for k ≥ 1 (an ARMA(1,1)), has a
/// lag-1 correlation well below its persistence, which the prewhitening then
/// under-corrects; its own long-run factor `1 + 2aφ/(1−φ)` is a second opinion.
fn arma_factor(u: &[f64], mean: f64, var: f64) -> f64 {
    let n = u.len();
    let acf = |k: usize| {
        if var > 0.0 && n > k + 2 {
            (k..n).map(|i| (u[i] - mean) * (u[i - k] - mean)).sum::<f64>() / (n as f64 * var)
        } else {
            0.0
        }
    };
    let (r1, r2) = (acf(1), acf(2));
    if r1 > 0.05 && r2 > 0.0 {
        let phi = (r2 / r1).clamp(0.0, 0.98);
        let a = if phi > 0.0 { (r1 / phi).clamp(0.0, 1.0) } else { 0.0 };
        1.0 + 2.0 * a * phi / (1.0 - phi)
    } else {
        1.0
    }
}

/// The lag-1 correlation of consecutive blocks' whitened score sums, in the position's
/// metric (`tr (Hψ⁻¹ sₖ sₖ₊₁ᵀ Hψ⁻¹)_EN` over `tr (Hψ⁻¹ sₖ sₖᵀ Hψ⁻¹)_EN`): near 0 (about
/// −1/blocks) when the blocks are as long as the errors' correlation, positive when a
/// slow part outlasts them, so that the blocks are fewer independent terms than counted.
fn block_correlation(windows: &[Window], sc: &Scores, white: &[f64], block_s: f64) -> f64 {
    let h = &sc.hpi;
    let sums: Vec<[f64; 2]> = block_sums(windows, sc, white, block_s, 0.0)
        .iter()
        .map(|c| [(0..3).map(|k| h[0][k] * c[k]).sum::<f64>(), (0..3).map(|k| h[1][k] * c[k]).sum::<f64>()])
        .collect();
    let c0: f64 = sums.iter().map(|s| s[0] * s[0] + s[1] * s[1]).sum();
    let c1: f64 = sums.windows(2).map(|p| p[0][0] * p[1][0] + p[0][1] * p[1][1]).sum();
    if c0 > 0.0 { c1 / c0 } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// Windows 1 s apart along a 300 m line 120 m from a tag at (150, 120), with
    /// residuals `r` (radians) of σ 1°.
    fn windows(r: &[f64]) -> Vec<Window> {
        (0..r.len())
            .map(|k| Window {
                t_us: k as i64 * 1_000_000,
                east_m: k as f64,
                north_m: 0.0,
                z_rad: (150.0 - k as f64).atan2(120.0),
                sigma_rad: 1f64.to_radians(),
                n: 10,
                confidence: 0.9,
                platform: 0,
            })
            .collect()
    }

    /// Consecutive 16 s blocks of white residuals are uncorrelated (about −1/blocks on
    /// average); with a part correlated over 40 s they share it, and the degrees of freedom
    /// the widening is taken for fall with it.
    #[test]
    fn blocks_that_share_a_slow_error_count_for_less() {
        let (mut white_rho, mut slow_rho, mut nu_white, mut nu_slow) = (0.0, 0.0, 0.0, 0.0);
        let runs = 40;
        for seed in 0..runs {
            let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
            let g = Normal::new(0.0, 1f64.to_radians()).unwrap();
            let white: Vec<f64> = (0..300).map(|_| g.sample(&mut rng)).collect();
            let rho = (-1.0f64 / 40.0).exp();
            let mut ar = 0.0;
            let slow: Vec<f64> = white
                .iter()
                .map(|w| {
                    ar = rho * ar + (1.0 - rho * rho).sqrt() * 2.0 * g.sample(&mut rng);
                    w + ar
                })
                .collect();
            for (r, rho_sum, nu_sum) in [(&white, &mut white_rho, &mut nu_white), (&slow, &mut slow_rho, &mut nu_slow)]
            {
                let ws = windows(r);
                let th = [150.0, 120.0, 0.0];
                let sc = Scores::at(&ws, r, 0.0, th, Loss::Huber).unwrap();
                let u = &sc.u;
                *rho_sum += block_correlation(&ws, &sc, u, 16.0) / runs as f64;
                *nu_sum += sandwich_inflation(&ws, r, 0.0, th, Loss::Huber).1 / runs as f64;
            }
        }
        assert!(white_rho.abs() < 0.12, "white: mean block correlation {white_rho:.2}");
        assert!(slow_rho > 0.3, "40 s correlation: mean block correlation {slow_rho:.2}");
        assert!(nu_slow < 0.6 * nu_white, "degrees of freedom {nu_slow:.1} against {nu_white:.1} for white");
    }
}
