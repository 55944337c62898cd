//! Several platforms in one estimate: moving platforms (each its own bearings and track)
//! and fixed stations, whose bearings all see the same tag.
//!
//! Every platform has its own heading offset `b_p`: an array mounted a few degrees off on
//! each vehicle, a compass error on each tower. The particle filter carries one offset as
//! a state. So before it runs, the platforms are *aligned* to the first one (the
//! reference): a robust joint fit of θ = (E, N, b₀ … b_{P−1}) over every window, each
//! offset with its own Gaussian prior (or held at 0), gives the offsets relative to the
//! reference, `b_p − b₀`, and each platform's windows are turned by it ([`apply`]). The
//! filter then estimates the reference's offset, and with it the common part of all. What
//! the relative offsets are not known to cannot show in windows that have been turned: it
//! is the joint fit's position covariance less the one with the relative offsets held
//! ([`Alignment::extra_cov_en`]), which the caller adds to every estimate.
//!
//! The platforms' noise differs too (a hand-held Yagi read to 5°, a pseudo-Doppler array
//! to 1°, towers with no σ at all): windows fall into *noise groups* (each moving platform
//! its own; all stations one, as one network), and each group's noise model, its floor σ
//! and its tempering λ, is learned from its own residual series at the joint fit
//! ([`super::batch::learn_noise`] on the group's windows in time order) and folded into its
//! windows' σ; the run's own noise model is then held at floor 0, λ = 1 (learned again over
//! windows of several platforms interleaved in time, the tempering would count the
//! correlation twice).
//!
//! Assumed: each platform's offset is constant over the run (as for one platform), the
//! platforms' errors are independent of each other, and the tag does not move (a walking
//! tag is not aligned: [`super::several`]).

use super::NoiseModel;
use super::batch::{Loss, learn_noise, residual};
use super::linalg::invert;
use super::observe::Window;
use crate::angle::wrap_pi;

/// What is known of one platform before the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlatformPrior {
    /// 1-σ of its heading offset's Gaussian prior, radians; `None`: held at 0.
    pub offset_sd_rad: Option<f64>,
    /// Its noise group (windows that share one floor σ).
    pub noise_group: u16,
}

/// The platforms aligned to the first.
#[derive(Debug, Clone, PartialEq)]
pub struct Alignment {
    /// Each platform's heading offset, radians (the joint fit's).
    pub offsets_rad: Vec<f64>,
    /// Each one's offset minus the first's, radians: what its windows are turned by.
    pub relative_rad: Vec<f64>,
    /// Its 1-σ, radians (0 for the first).
    pub relative_sd_rad: Vec<f64>,
    /// Each noise group's noise model: its floor σ and its tempering λ (its windows'
    /// errors correlated in time, from the group's own residual series).
    pub groups: Vec<NoiseModel>,
    /// The joint fit's position (east, north), m.
    pub position_en: (f64, f64),
    /// What the relative offsets' uncertainty adds to the position's covariance (east,
    /// north), m²: the joint fit's covariance less the one with the relative offsets held,
    /// which is all a filter given aligned windows can see.
    pub extra_cov_en: [[f64; 2]; 2],
}

/// Aligns the platforms of `windows` (their `platform` indexes `priors`), starting from
/// a position `start_en` (the one-offset batch fit of all windows); `None` when the joint
/// information is singular.
pub fn align(windows: &[Window], priors: &[PlatformPrior], start_en: (f64, f64), loss: Loss) -> Option<Alignment> {
    let p = priors.len();
    let groups = priors.iter().map(|q| q.noise_group as usize + 1).max().unwrap_or(1);
    let mut th = vec![0.0; 2 + p];
    (th[0], th[1]) = start_en;
    let mut noise = vec![NoiseModel { outlier: 0.0, ..NoiseModel::default() }; groups];
    for _ in 0..3 {
        th = gauss_newton(windows, priors, &noise, loss, th);
        noise = learn_groups(windows, priors, &th, groups, loss);
    }
    th = gauss_newton(windows, priors, &noise, loss, th);
    let info = information(windows, priors, &noise, &th);
    let mut cov = invert(&info)?;
    let held = invert(&held_information(&info, priors))?;
    let extra_cov_en =
        [[cov[0][0] - held[0][0], cov[0][1] - held[0][1]], [cov[1][0] - held[1][0], cov[1][1] - held[1][1]]];
    for (k, q) in priors.iter().enumerate() {
        if q.offset_sd_rad.is_none() {
            // Held, so known exactly: its unit row was only there to keep H invertible.
            (0..cov.len()).for_each(|j| (cov[2 + k][j], cov[j][2 + k]) = (0.0, 0.0));
        }
    }
    let sd = |a: usize, b: usize| (cov[a][a] + cov[b][b] - 2.0 * cov[a][b]).max(0.0).sqrt();
    let offsets_rad: Vec<f64> = th[2..].to_vec();
    Some(Alignment {
        relative_rad: offsets_rad.iter().map(|b| wrap_pi(b - offsets_rad[0])).collect(),
        relative_sd_rad: (0..p).map(|k| if k == 0 { 0.0 } else { sd(2, 2 + k) }).collect(),
        offsets_rad,
        groups: noise,
        position_en: (th[0], th[1]),
        extra_cov_en: psd_part(extra_cov_en),
    })
}

/// The information about (E, N, b₀) when every other offset is `b₀` plus its relative
/// offset, held: each platform's column folded into the first's.
fn held_information(info: &[Vec<f64>], priors: &[PlatformPrior]) -> Vec<Vec<f64>> {
    let n = info.len();
    let free = |i: usize| i < 2 || priors[i - 2].offset_sd_rad.is_some();
    // Parameter i of θ maps to 0, 1 or 2 (b₀) of the held state.
    let to = |i: usize| if i < 2 { i } else { 2 };
    let mut h = vec![vec![0.0; 3]; 3];
    for i in (0..n).filter(|&i| free(i)) {
        for j in (0..n).filter(|&j| free(j)) {
            h[to(i)][to(j)] += info[i][j];
        }
    }
    if priors[0].offset_sd_rad.is_none() {
        // The reference held: with the relative offsets held too, no offset is free.
        h[2] = vec![0.0, 0.0, 1.0];
        (h[0][2], h[1][2]) = (0.0, 0.0);
    }
    h
}

/// The positive semi-definite part of a symmetric 2×2 matrix (negative eigenvalues, from
/// rounding or a prior that binds, set to 0).
fn psd_part(m: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let (a, b, c) = (m[0][0], 0.5 * (m[0][1] + m[1][0]), m[1][1]);
    let (tr, disc) = (a + c, ((a - c) * (a - c) / 4.0 + b * b).sqrt());
    let (l1, l2) = ((tr / 2.0 + disc).max(0.0), (tr / 2.0 - disc).max(0.0));
    // Eigenvector of l1: (b, l1 − a), or an axis when b is 0.
    let (ux, uy) = if b.abs() > 1e-300 {
        (b, tr / 2.0 + disc - a)
    } else if a >= c {
        (1.0, 0.0)
    } else {
        (0.0, 1.0)
    };
    let norm = ux.hypot(uy);
    let (ux, uy) = (ux / norm, uy / norm);
    let (vx, vy) = (-uy, ux);
    [
        [l1 * ux * ux + l2 * vx * vx, l1 * ux * uy + l2 * vx * vy],
        [l1 * ux * uy + l2 * vx * vy, l1 * uy * uy + l2 * vy * vy],
    ]
}

/// Turns each window by its platform's relative offset and folds its group's noise model
/// into its σ (`√(σ² + floor²)/√λ`); the relative offsets' own uncertainty is not in the windows
/// but in [`Alignment::extra_cov_en`].
pub fn apply(windows: &mut [Window], priors: &[PlatformPrior], a: &Alignment) {
    for w in windows {
        let k = w.platform as usize;
        w.sigma_rad = sigma(w, priors, &a.groups);
        w.z_rad = wrap_pi(w.z_rad + a.relative_rad[k]);
    }
}

/// A window's σ in its group's noise model: `√(σ² + floor²)/√λ` (tempering a Gaussian
/// log-likelihood by λ is widening its σ by 1/√λ), radians.
fn sigma(w: &Window, priors: &[PlatformPrior], noise: &[NoiseModel]) -> f64 {
    let m = &noise[priors[w.platform as usize].noise_group as usize];
    w.sigma_rad.hypot(m.floor_rad) / m.temper.max(1e-6).sqrt()
}

fn res(w: &Window, th: &[f64]) -> f64 {
    residual(w, th[0], th[1], th[2 + w.platform as usize])
}

/// The robust cost of θ: the loss of each scaled residual, plus the offsets' priors.
fn cost(windows: &[Window], priors: &[PlatformPrior], noise: &[NoiseModel], loss: Loss, th: &[f64]) -> f64 {
    let c: f64 = windows.iter().map(|w| loss.rho(res(w, th) / sigma(w, priors, noise))).sum();
    c + priors.iter().zip(&th[2..]).map(|(q, b)| q.offset_sd_rad.map_or(0.0, |sd| 0.5 * (b / sd).powi(2))).sum::<f64>()
}

/// Gradient `∂r/∂θ` of one window's residual, written into `g` (zeroed first).
fn gradient(w: &Window, th: &[f64], g: &mut [f64]) {
    g.iter_mut().for_each(|v| *v = 0.0);
    let (de, dn) = (th[0] - w.east_m, th[1] - w.north_m);
    let d2 = (de * de + dn * dn).max(1e-6);
    g[0] = -dn / d2;
    g[1] = de / d2;
    g[2 + w.platform as usize] = 1.0;
}

/// The offsets' priors on the diagonal; an offset held at 0 gets a unit row.
fn close(h: &mut [Vec<f64>], priors: &[PlatformPrior]) {
    for (k, q) in priors.iter().enumerate() {
        let i = 2 + k;
        match q.offset_sd_rad {
            Some(sd) => h[i][i] += 1.0 / (sd * sd),
            None => {
                h[i].iter_mut().for_each(|v| *v = 0.0);
                (0..h.len()).for_each(|j| h[j][i] = 0.0);
                h[i][i] = 1.0;
            }
        }
    }
}

/// The Fisher information of θ for the model (each window `g gᵀ/s²`, plus the priors).
fn information(windows: &[Window], priors: &[PlatformPrior], noise: &[NoiseModel], th: &[f64]) -> Vec<Vec<f64>> {
    normal_equations(windows, priors, noise, th, &|_| 1.0).0
}

/// `Σ wt gᵢgᵢᵀ/sᵢ²` and `Σ wt gᵢ rᵢ/sᵢ²` (IRLS weights `wt(u)` of the scaled residual), closed
/// by the priors (their gradient added at θ).
fn normal_equations(
    windows: &[Window],
    priors: &[PlatformPrior],
    noise: &[NoiseModel],
    th: &[f64],
    wt: &dyn Fn(f64) -> f64,
) -> (Vec<Vec<f64>>, Vec<f64>) {
    let n = th.len();
    let (mut h, mut grad, mut g) = (vec![vec![0.0; n]; n], vec![0.0; n], vec![0.0; n]);
    for w in windows {
        let s = sigma(w, priors, noise);
        let r = res(w, th);
        let v = wt(r / s) / (s * s);
        gradient(w, th, &mut g);
        let nz = [0, 1, 2 + w.platform as usize];
        for &a in &nz {
            grad[a] += v * g[a] * r;
            for &b in &nz {
                h[a][b] += v * g[a] * g[b];
            }
        }
    }
    for (k, q) in priors.iter().enumerate() {
        match q.offset_sd_rad {
            Some(sd) => grad[2 + k] += th[2 + k] / (sd * sd),
            None => grad[2 + k] = 0.0,
        }
    }
    close(&mut h, priors);
    (h, grad)
}

/// Damped Gauss–Newton with IRLS weights from `th`.
fn gauss_newton(
    windows: &[Window],
    priors: &[PlatformPrior],
    noise: &[NoiseModel],
    loss: Loss,
    mut th: Vec<f64>,
) -> Vec<f64> {
    let mut c = cost(windows, priors, noise, loss, &th);
    let mut mu = 1e-3;
    for _ in 0..100 {
        let (h, g) = normal_equations(windows, priors, noise, &th, &|u| loss.weight(u));
        let mut improved = false;
        for _ in 0..20 {
            let mut hd = h.clone();
            for (a, row) in hd.iter_mut().enumerate() {
                row[a] *= 1.0 + mu;
            }
            let Some(inv) = invert(&hd) else { break };
            let step: Vec<f64> = (0..th.len()).map(|a| -(0..th.len()).map(|b| inv[a][b] * g[b]).sum::<f64>()).collect();
            let mut cand: Vec<f64> = th.iter().zip(&step).map(|(t, s)| t + s).collect();
            for (k, q) in priors.iter().enumerate() {
                cand[2 + k] = if q.offset_sd_rad.is_some() { wrap_pi(cand[2 + k]) } else { 0.0 };
            }
            let cc = cost(windows, priors, noise, loss, &cand);
            if cc <= c {
                let small = step[0].hypot(step[1]) < 1e-4 && step[2..].iter().all(|s| s.abs() < 1e-7);
                let dc = c - cc;
                (th, c) = (cand, cc);
                mu = (mu * 0.3).max(1e-9);
                improved = true;
                if small || dc < 1e-10 * (1.0 + c) {
                    return th;
                }
                break;
            }
            mu *= 10.0;
        }
        if !improved {
            break;
        }
    }
    th
}

/// Each noise group's noise model from its own windows' residuals at θ, in their time
/// order ([`super::batch::learn_noise`] on the group's windows turned by their
/// platforms' offsets): its floor, and its tempering for errors correlated in time.
fn learn_groups(
    windows: &[Window],
    priors: &[PlatformPrior],
    th: &[f64],
    groups: usize,
    loss: Loss,
) -> Vec<NoiseModel> {
    let base = NoiseModel { outlier: 0.0, ..NoiseModel::default() };
    (0..groups)
        .map(|g| {
            let ws: Vec<Window> = windows
                .iter()
                .filter(|w| priors[w.platform as usize].noise_group as usize == g)
                .map(|w| Window { z_rad: wrap_pi(w.z_rad + th[2 + w.platform as usize]), ..*w })
                .collect();
            learn_noise(&ws, [th[0], th[1], 0.0], &base, loss)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// Two platforms on lines either side of a tag at (0, 0), their offsets +4° and −3°,
    /// their noise 1° and 4° while each claims 0.5°.
    fn two_lines(seed: u64) -> Vec<Window> {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut out = Vec::new();
        for k in 0..400 {
            for (p, (n0, bias, sd)) in [(-150.0, 4.0f64, 1.0f64), (180.0, -3.0, 4.0)].into_iter().enumerate() {
                let e = -200.0 + k as f64;
                let az = (0.0 - e).atan2(0.0 - n0);
                let noise = Normal::new(0.0, sd.to_radians()).unwrap().sample(&mut rng);
                out.push(Window {
                    t_us: k * 1_000_000,
                    east_m: e,
                    north_m: n0,
                    z_rad: wrap_pi(az - bias.to_radians() + noise),
                    sigma_rad: 0.5f64.to_radians(),
                    n: 10,
                    confidence: 0.9,
                    platform: p as u16,
                });
            }
        }
        out
    }

    #[test]
    fn finds_each_platforms_offset_and_noise() {
        let priors = [
            PlatformPrior { offset_sd_rad: Some(10f64.to_radians()), noise_group: 0 },
            PlatformPrior { offset_sd_rad: Some(10f64.to_radians()), noise_group: 1 },
        ];
        let mut rel = Vec::new();
        for seed in 0..10 {
            let ws = two_lines(seed);
            let a = align(&ws, &priors, (20.0, -10.0), Loss::Huber).unwrap();
            let d = a.relative_rad[1].to_degrees() - (-7.0);
            rel.push(d / a.relative_sd_rad[1].to_degrees());
            assert!(d.abs() < 1.5, "seed {seed}: {a:?}");
            let (f0, f1) = (a.groups[0].floor_rad.to_degrees(), a.groups[1].floor_rad.to_degrees());
            assert!((0.7..1.3).contains(&f0) && (3.3..4.7).contains(&f1), "seed {seed}: floors {f0} {f1}");
        }
        // Its 1-σ is honest: the errors in its units have an RMS near 1 (0.5–1.6 over ten).
        let rms = (rel.iter().map(|x| x * x).sum::<f64>() / rel.len() as f64).sqrt();
        assert!((0.5..1.6).contains(&rms), "{rel:?}");
    }

    #[test]
    fn an_offset_held_at_zero_stays_there_and_the_rest_is_relative_to_it() {
        let priors = [
            PlatformPrior { offset_sd_rad: None, noise_group: 0 },
            PlatformPrior { offset_sd_rad: Some(10f64.to_radians()), noise_group: 1 },
        ];
        let mut ws = two_lines(3);
        let a = align(&ws, &priors, (0.0, 0.0), Loss::Huber).unwrap();
        assert_eq!(a.offsets_rad[0], 0.0);
        // Platform 0 is in truth 4° off and held at 0: its bearings pull the position
        // aside (about 150 m · tan 4° ≈ 10 m east), and platform 1's offset fits that
        // position, not its own truth; the second's 1-σ is its own alone.
        assert!((a.position_en.0 + 10.5).abs() < 4.0, "{a:?}");
        assert!(a.relative_sd_rad[1].to_degrees() < 1.0, "{a:?}");
        apply(&mut ws, &priors, &a);
        let r1: Vec<f64> = ws.iter().filter(|w| w.platform == 1).map(|w| w.sigma_rad.to_degrees()).collect();
        assert!(r1.iter().all(|s| *s > 3.0), "the noisy platform's windows are widened");
    }
}
