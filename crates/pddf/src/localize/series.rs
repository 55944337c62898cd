//! pddf's own estimator for a series of fixes from fixed stations: what a tower network
//! knows that one fix alone does not.
//!
//! Lenth's estimators fit each fix alone, its noise level `κ` from its own few bearings
//! (one degree of freedom from three towers), and take every tower's compass as true.
//! Over a series, each tower's compass error is one constant (`b_s`), and the noise level
//! is one for the whole network (`σ`); both are learned from all the fixes together:
//!
//! - each fix is the robust (Huber, `c` = 1.5) maximum of the likelihood of its bearings
//!   corrected by their towers' biases, the residuals `rᵢ = θᵢ − b_s − az(X, Y)` scaled
//!   by the network's `σ` (Gauss–Newton on the angles, from Lenth's Huber crossing);
//! - each bias is the Huber-weighted mean of its tower's residuals over the series,
//!   shrunk towards 0 by a prior of 1-σ `bias_prior_deg` (a common rotation of every
//!   tower is weakly seen by the geometry);
//! - `σ` is the median absolute residual (×1.4826) over the series, each residual
//!   standardised by its leverage (`r/√(1 − h)`: the share of a bearing its fix's
//!   position absorbs; a fix of two bearings says nothing of the noise);
//! - alternated until the biases settle (20 rounds at most).
//!
//! A fix's covariance is `σ²(Σ wᵢ gᵢgᵢᵀ)⁻¹`, `gᵢ` the gradient of the azimuth. A gross
//! error, which Lenth's per-fix `κ` absorbs, stands out against the network's `σ`, and is
//! weighed down.

use super::lenth::{LenthLoss, NoFix, lenth_fix};
use super::linalg::invert;
use super::stations::{FixGroup, FixRow, FixWindow, Station, StationBearing, fix_groups, in_front};
use crate::angle::wrap_pi;
use crate::error::Result;
use crate::geo::LocalFrame;

/// Settings of [`series_fit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeriesConfig {
    /// Huber's tuning constant on `r/σ`.
    pub huber_c: f64,
    /// 1-σ of the prior on each tower's bias, degrees.
    pub bias_prior_deg: f64,
    /// Rounds of the alternation at most.
    pub rounds: usize,
}

impl Default for SeriesConfig {
    fn default() -> Self {
        SeriesConfig { huber_c: 1.5, bias_prior_deg: 3.0, rounds: 60 }
    }
}

/// What the series taught, and its fixes.
#[derive(Debug, Clone)]
pub struct SeriesFit {
    /// Each station's compass bias, degrees (in the stations' order).
    pub biases_deg: Vec<f64>,
    /// Each bias's 1-σ after the fit, degrees: the prior's (`bias_prior_deg`) where the
    /// fixes could not teach it (a single fix, a resting animal).
    pub bias_sd_deg: Vec<f64>,
    /// Each station's bearing noise (1-σ), degrees.
    pub sigma_deg: Vec<f64>,
    /// One row per fix, as [`super::stations::fix_series`] gives them.
    pub rows: Vec<FixRow>,
}

/// Fits the series (see the module docs); groups as [`fix_groups`]. Stations without a
/// bearing take no part (their bias is the prior's, 0 ± `bias_prior_deg`; their noise
/// the mean of the others'): the joint system is as large as the stations heard, not as
/// the file (1,000 listed, 20 heard, was minutes; now the 20's time). The first station
/// stays in, unheard or not: the frame's origin is its.
pub fn series_fit(
    stations: &[Station],
    bearings: &[StationBearing],
    window: FixWindow,
    cfg: &SeriesConfig,
) -> Result<(LocalFrame, SeriesFit)> {
    let heard: std::collections::HashSet<&str> = bearings.iter().map(|b| b.station.as_str()).collect();
    let keep: Vec<usize> =
        (0..stations.len()).filter(|&k| k == 0 || heard.contains(stations[k].name.as_str())).collect();
    if keep.len() == stations.len() {
        return series_fit_all(stations, bearings, window, cfg);
    }
    let some: Vec<Station> = keep.iter().map(|&k| stations[k].clone()).collect();
    let (frame, fit) = series_fit_all(&some, bearings, window, cfg)?;
    let mean_sigma = fit.sigma_deg.iter().sum::<f64>() / fit.sigma_deg.len().max(1) as f64;
    let mut out = SeriesFit {
        biases_deg: vec![0.0; stations.len()],
        bias_sd_deg: vec![cfg.bias_prior_deg; stations.len()],
        sigma_deg: vec![mean_sigma; stations.len()],
        rows: fit.rows,
    };
    for (i, &k) in keep.iter().enumerate() {
        out.biases_deg[k] = fit.biases_deg[i];
        out.bias_sd_deg[k] = fit.bias_sd_deg[i];
        out.sigma_deg[k] = fit.sigma_deg[i];
    }
    Ok((frame, out))
}

/// [`series_fit`] with every station in the joint system.
fn series_fit_all(
    stations: &[Station],
    bearings: &[StationBearing],
    window: FixWindow,
    cfg: &SeriesConfig,
) -> Result<(LocalFrame, SeriesFit)> {
    let (frame, groups) = fix_groups(stations, bearings, window)?;
    let s = stations.len();
    let mut bias = vec![0.0f64; s];
    let mut sigma = vec![5f64.to_radians(); s];
    // Starting points: Lenth's Huber crossing of each group.
    let mut at: Vec<Option<(f64, f64)>> = groups.iter().map(start).collect();
    let mut joint = None;
    let mut rounds = 0u32;
    for _ in 0..cfg.rounds {
        rounds += 1;
        let Some(j) = Joint::at(&groups, &at, &bias, &sigma, cfg) else { break };
        // One Gauss–Newton step of every position and bias together (the positions
        // eliminated: an S × S system for the biases, then each fix's 2 × 2).
        let db = j.bias_step(&bias);
        let mut moved = db.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        for (k, b) in bias.iter_mut().enumerate() {
            *b += db[k];
        }
        for (f, a) in at.iter_mut().enumerate() {
            if let (Some(p), Some(blk)) = (a.as_mut(), &j.blocks[f]) {
                let d = blk.position_step(&db);
                p.0 += d[0];
                p.1 += d[1];
                moved = moved.max(d[0].hypot(d[1]) / (1.0 + p.0.hypot(p.1)));
            }
        }
        sigma = j.sigma.clone();
        joint = Some(j);
        if moved < 1e-7 {
            break;
        }
    }
    // The covariances at the end: each fix's own, and what the biases' uncertainty adds.
    let final_joint = Joint::at(&groups, &at, &bias, &sigma, cfg).or(joint);
    let m_inv = final_joint.as_ref().and_then(|j| invert(&j.reduced()));
    let mean_sigma = sigma.iter().sum::<f64>() / s.max(1) as f64;
    // Each bias's remaining variance (radians²), for the fit test.
    let bias_var: Vec<f64> = match &m_inv {
        Some(mi) => (0..s).map(|k| mi[k][k]).collect(),
        None => vec![cfg.bias_prior_deg.to_radians().powi(2); s],
    };
    let rows = groups
        .iter()
        .enumerate()
        .map(|(f, g)| {
            let blk = final_joint.as_ref().and_then(|j| j.blocks[f].as_ref());
            let result = match (g.n_stations < 2, at[f], blk) {
                (true, _, _) => Err("one_station"),
                (false, None, _) => Err(start_reason(g)),
                (false, Some(_), None) => Err("parallel"),
                // Behind: the bearings the fit believes (within 3σ) point away from it; a
                // gross error pointing anywhere does not discard the fix.
                (false, Some(p), Some(_)) if !in_front(&believed(g, p, &bias, &sigma), p.0, p.1) => Err("behind"),
                (false, Some(p), Some(b)) => {
                    let fit = fit_of(g, p, &bias);
                    let cov = fit.covariance(b.a_inv, b.covariance(m_inv.as_ref()), &sigma, &bias_var);
                    Ok(super::lenth::LenthFix {
                        x: p.0,
                        y: p.1,
                        kappa: 1.0 / (mean_sigma * mean_sigma),
                        cov,
                        iterations: rounds,
                        rms_residual_deg: fit.rms_deg,
                    })
                }
            };
            FixRow { fix: g.fix.clone(), t_us: g.t_us, n_bearings: g.obs.len(), result }
        })
        .collect();
    let biases_deg = bias.iter().map(|b| b.to_degrees()).collect();
    let sigma_deg = sigma.iter().map(|v| v.to_degrees()).collect();
    let bias_sd_deg = bias_var.iter().map(|v| v.max(0.0).sqrt().to_degrees()).collect();
    Ok((frame, SeriesFit { biases_deg, bias_sd_deg, sigma_deg, rows }))
}

/// One fix's part of the joint normal equations: `A = Σ w g gᵀ`, `C = Σ w g e_sᵀ`,
/// `u = Σ w g r`.
struct Block {
    a_inv: [[f64; 2]; 2],
    c: Vec<[f64; 2]>,
    u: [f64; 2],
    /// Whether the fix takes part in learning the biases.
    informs: bool,
}

impl Block {
    /// `A⁻¹(u − C δb)`.
    fn position_step(&self, db: &[f64]) -> [f64; 2] {
        let mut r = self.u;
        for (k, c) in self.c.iter().enumerate() {
            r[0] -= c[0] * db[k];
            r[1] -= c[1] * db[k];
        }
        mul2(&self.a_inv, r)
    }

    /// `A⁻¹ + A⁻¹ C M⁻¹ Cᵀ A⁻¹`: the fix's marginal covariance, the biases' uncertainty
    /// included (`M⁻¹` the reduced system's inverse; the weights hold each 1/σ²).
    fn covariance(&self, m_inv: Option<&Vec<Vec<f64>>>) -> [[f64; 2]; 2] {
        let mut cov = self.a_inv;
        if let Some(mi) = m_inv {
            // K = A⁻¹ C (2 × S).
            let k: Vec<[f64; 2]> = self.c.iter().map(|c| mul2(&self.a_inv, *c)).collect();
            for a in 0..2 {
                for b in 0..2 {
                    let mut v = 0.0;
                    for (i, ki) in k.iter().enumerate() {
                        for (j, kj) in k.iter().enumerate() {
                            v += ki[a] * mi[i][j] * kj[b];
                        }
                    }
                    cov[a][b] += v;
                }
            }
        }
        cov
    }
}

/// The joint normal equations at the current positions and biases, with the Huber
/// weights and the network's σ re-estimated there.
struct Joint {
    blocks: Vec<Option<Block>>,
    /// `Σ w e_s e_sᵀ` (diagonal) and `Σ w e_s r`, per station.
    b_diag: Vec<f64>,
    v: Vec<f64>,
    sigma: Vec<f64>,
    /// The prior's precision on each bias, radians⁻².
    lam: f64,
}

impl Joint {
    fn at(
        groups: &[FixGroup],
        at: &[Option<(f64, f64)>],
        bias: &[f64],
        sigma: &[f64],
        cfg: &SeriesConfig,
    ) -> Option<Joint> {
        let s = bias.len();
        let (mut b_diag, mut v) = (vec![0.0; s], vec![0.0; s]);
        let mut blocks = Vec::with_capacity(groups.len());
        let mut abs_r: Vec<Vec<f64>> = vec![Vec::new(); s];
        let mut located = 0usize;
        for (g, p) in groups.iter().zip(at) {
            let Some(p) = p.filter(|_| g.n_stations >= 2) else {
                blocks.push(None);
                continue;
            };
            let (mut a, mut c, mut u) = ([[0.0f64; 2]; 2], vec![[0.0f64; 2]; s], [0.0f64; 2]);
            let mut rows = Vec::with_capacity(g.obs.len());
            for o in &g.obs {
                let (de, dn) = (p.0 - o.1, p.1 - o.2);
                let d2 = (de * de + dn * dn).max(1e-6);
                let gr = [dn / d2, -de / d2];
                let r = wrap_pi(o.3.to_radians() - bias[o.0] - de.atan2(dn));
                // Huber's weight; with a bearing to spare (three or more) a bearing far
                // beyond the network's σ (6σ) is dropped: against a known noise level a
                // gross error stands out, where Lenth's per-fix κ would absorb it. (From
                // three rather than four: with three towers and 10 % gross errors the
                // median over every fix located went from 81.5 to 75.8 m, its 90th
                // percentile from 280 to 192 m.)
                let hw = huber_or_drop((r / sigma[o.0]).abs(), cfg.huber_c, g.obs.len() >= 3);
                let w = hw / (sigma[o.0] * sigma[o.0]);
                rows.push((o.0, r, w, gr));
                for i in 0..2 {
                    u[i] += w * gr[i] * r;
                    c[o.0][i] += w * gr[i];
                    for j in 0..2 {
                        a[i][j] += w * gr[i] * gr[j];
                    }
                }
            }
            match inv2(&a) {
                Some(a_inv) => {
                    located += 1;
                    // A fix with a bearing beyond 3σ (a gross error, likely) still moves
                    // with the biases but does not teach them: its wrong bearing would
                    // spread into every tower's residuals.
                    let informs = rows.iter().all(|&(k, r, _, _)| (r / sigma[k]).abs() <= 3.0);
                    for &(k, r, w, gr) in &rows {
                        if informs {
                            b_diag[k] += w;
                            v[k] += w * r;
                        }
                        // Standardised by the bearing's leverage `h = w gᵀA⁻¹g` (the share
                        // of it the fix's position absorbs); a bearing the position follows
                        // entirely (a fix of two) says nothing of the noise.
                        let ag = mul2(&a_inv, gr);
                        let h = w * (gr[0] * ag[0] + gr[1] * ag[1]);
                        if h < 0.95 {
                            abs_r[k].push(r.abs() / (1.0 - h).sqrt());
                        }
                    }
                    blocks.push(Some(Block { a_inv, c, u, informs }));
                }
                None => blocks.push(None),
            }
        }
        let mut all: Vec<f64> = abs_r.iter().flatten().copied().collect();
        if all.is_empty() || located == 0 {
            return None;
        }
        all.sort_by(f64::total_cmp);
        let pooled = (1.4826 * all[all.len() / 2]).max(1e-4);
        // One σ for the network: a σ per tower, learned from three or four bearings a
        // fix, runs away (the fixes follow the tower taken as quiet, which then looks
        // quieter still).
        let sigma = vec![pooled; s];
        let lam = 1.0 / cfg.bias_prior_deg.to_radians().powi(2);
        Some(Joint { blocks, b_diag, v, sigma, lam })
    }

    /// The reduced system for the biases: `M = B + Λ − Σ Cᵀ A⁻¹ C`.
    fn reduced(&self) -> Vec<Vec<f64>> {
        let s = self.b_diag.len();
        let mut m = vec![vec![0.0; s]; s];
        for k in 0..s {
            m[k][k] = self.b_diag[k] + self.lam;
        }
        for blk in self.blocks.iter().flatten().filter(|b| b.informs) {
            let k: Vec<[f64; 2]> = blk.c.iter().map(|c| mul2(&blk.a_inv, *c)).collect();
            for i in 0..s {
                for j in 0..s {
                    m[i][j] -= blk.c[i][0] * k[j][0] + blk.c[i][1] * k[j][1];
                }
            }
        }
        m
    }

    /// `δb = M⁻¹(v − Λb − Σ Cᵀ A⁻¹ u)` (zeros when `M` is singular).
    fn bias_step(&self, bias: &[f64]) -> Vec<f64> {
        let s = bias.len();
        let mut rhs: Vec<f64> = (0..s).map(|k| self.v[k] - self.lam * bias[k]).collect();
        for blk in self.blocks.iter().flatten().filter(|b| b.informs) {
            let au = mul2(&blk.a_inv, blk.u);
            for (k, c) in blk.c.iter().enumerate() {
                rhs[k] -= c[0] * au[0] + c[1] * au[1];
            }
        }
        match invert(&self.reduced()) {
            Some(mi) => (0..s).map(|i| (0..s).map(|j| mi[i][j] * rhs[j]).sum()).collect(),
            None => vec![0.0; s],
        }
    }
}

fn mul2(a: &[[f64; 2]; 2], x: [f64; 2]) -> [f64; 2] {
    [a[0][0] * x[0] + a[0][1] * x[1], a[1][0] * x[0] + a[1][1] * x[1]]
}

fn inv2(a: &[[f64; 2]; 2]) -> Option<[[f64; 2]; 2]> {
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let scale = (a[0][0] * a[1][1]).abs().max(1e-300);
    (det.is_finite() && det > 1e-12 * scale).then(|| [[a[1][1] / det, -a[0][1] / det], [-a[1][0] / det, a[0][0] / det]])
}

/// The residuals of a fix at `p` (its biases applied), tower by tower: what its
/// covariance is checked against ([`FixFit::covariance`]).
struct FixFit {
    /// Per station: bearings, their residuals' sum and sum of squares (radians).
    per: Vec<(usize, f64, f64)>,
    /// RMS residual, degrees.
    rms_deg: f64,
}

fn fit_of(g: &FixGroup, p: (f64, f64), bias: &[f64]) -> FixFit {
    let mut per = vec![(0usize, 0.0f64, 0.0f64); bias.len()];
    let mut r2 = 0.0;
    for o in &g.obs {
        let r = wrap_pi(o.3.to_radians() - bias[o.0] - (p.0 - o.1).atan2(p.1 - o.2));
        per[o.0].0 += 1;
        per[o.0].1 += r;
        per[o.0].2 += r * r;
        r2 += r * r;
    }
    FixFit { per, rms_deg: (r2 / g.obs.len().max(1) as f64).sqrt().to_degrees() }
}

impl FixFit {
    /// The fix's covariance `cov` (its noise part `a_inv`, the rest its towers' biases'
    /// uncertainty) widened where its bearings disagree more than it says, in two parts:
    ///
    /// - **within towers**: where a tower gave several bearings (a resting animal read
    ///   again and again), their scatter about their own mean against the network's σ
    ///   (`W = Σ(r − r̄)²/σ²`, `n − towers` degrees of freedom) widens the noise part by
    ///   `W/ν` when `W` exceeds χ²'s 95 % point: a noisy tower's mean is less sure, but the
    ///   bias part, which one fix cannot learn, is not made larger by it;
    /// - **between towers**: each tower's mean residual against its own variance,
    ///   `σ²/nₛ` (widened as above) plus its bias's remaining variance `τₛ²`
    ///   (`B = Σ r̄ₛ²/(σ²/nₛ + τₛ²)`, `towers − 2` degrees of freedom), widens the whole by
    ///   [`poor_fit_inflation`]: a gross error three towers cannot single out.
    ///
    /// With one bearing a tower, as in a network's usual fix, `W` is 0 and `B` is
    /// `Σ (rᵢ/σ)²` less what the biases' uncertainty explains. One sum over every bearing,
    /// as before, widened a resting animal's whole ellipse (15 bearings from three towers,
    /// one tower scattering more than the network's σ) 7.6×: 88 × 140 m reported where
    /// the covariance was 31 × 49 m, for a fix 63 m off.
    fn covariance(&self, a_inv: [[f64; 2]; 2], cov: [[f64; 2]; 2], sigma: &[f64], bias_var: &[f64]) -> [[f64; 2]; 2] {
        let (mut within, mut nu_w, mut towers) = (0.0, 0usize, 0usize);
        for &(n, sum, sum2) in self.per.iter().filter(|x| x.0 > 0) {
            towers += 1;
            nu_w += n - 1;
            within += (sum2 - sum * sum / n as f64).max(0.0);
        }
        // One σ for the network (Joint::at), so the sum's scale is any tower's.
        let v = sigma.first().map_or(1.0, |s| s * s);
        let w = within / v;
        let k_w = if nu_w > 0 { chi2_excess(w, nu_w) } else { 1.0 };
        let between: f64 = self
            .per
            .iter()
            .enumerate()
            .filter(|(_, x)| x.0 > 0)
            .map(|(k, &(n, sum, _))| {
                let mean = sum / n as f64;
                mean * mean / (k_w * v / n as f64 + bias_var[k].max(0.0))
            })
            .sum();
        let k_b = poor_fit_inflation(between, towers);
        let mut out = cov;
        for i in 0..2 {
            for j in 0..2 {
                out[i][j] = k_b * (cov[i][j] + (k_w - 1.0) * a_inv[i][j]);
            }
        }
        out
    }
}

/// `q/ν` when `q` exceeds χ²'s 95 % point for `ν` degrees of freedom, else 1.
fn chi2_excess(q: f64, nu: usize) -> f64 {
    let nu = nu as f64;
    // Wilson–Hilferty: χ²_ν at 95 % ≈ ν (1 − 2/(9ν) + 1.645 √(2/(9ν)))³ (3.81 for ν = 1,
    // exact 3.84).
    let a = 2.0 / (9.0 * nu);
    let q95 = nu * (1.0 - a + 1.645 * a.sqrt()).powi(3);
    if q > q95 { q / nu } else { 1.0 }
}

/// How much wider a fix's covariance is made when its bearings disagree more than the
/// network's noise explains: `q/ν` when `q = Σ (rᵢ/σ)²` exceeds χ²'s 95 % point for its
/// `ν = n − 2` degrees of freedom (a gross error the fix could not tell apart: with three
/// towers, any bearing can be the wrong one), else 1. One good fix in twenty is widened,
/// and it is one the ellipse was likely to miss. With 10 % gross errors on the simulated
/// networks this took the 95 % ellipses from holding the animal 83.5 % of the time to
/// 91.5 % (three towers) and from 89.2 % to 95.6 % (four); at the 99 % point, 91.1 % and
/// 95.1 %.
pub fn poor_fit_inflation(q: f64, n: usize) -> f64 {
    if n < 3 { 1.0 } else { chi2_excess(q, n - 2) }
}

/// The bearings of `g` within 3σ of the fix at `p` (its biases applied).
fn believed(g: &FixGroup, p: (f64, f64), bias: &[f64], sigma: &[f64]) -> Vec<(usize, f64, f64, f64)> {
    g.obs
        .iter()
        .copied()
        .filter(|o| {
            let r = wrap_pi(o.3.to_radians() - bias[o.0] - (p.0 - o.1).atan2(p.1 - o.2));
            (r / sigma[o.0]).abs() <= 3.0
        })
        .collect()
}

/// Lenth's Huber crossing of a group (or his MLE's, where Huber's does not settle).
fn start(g: &FixGroup) -> Option<(f64, f64)> {
    if g.n_stations < 2 {
        return None;
    }
    let obs: Vec<(f64, f64, f64)> = g.obs.iter().map(|&(_, x, y, b)| (x, y, b)).collect();
    // Huber's κ iteration may not settle with a gross error among few bearings: then the
    // plain crossing.
    lenth_fix(&obs, LenthLoss::Huber(1.5))
        .or_else(|_| lenth_fix(&obs, LenthLoss::Mle))
        .ok()
        .map(|f| (f.x, f.y))
        .or_else(|| crossing(&obs))
}

/// The least-squares crossing of the bearing lines (`sin φ·X − cos φ·Y = sin φ·x − cos φ·y`,
/// `φ = 90° − θ`), unweighted: where Lenth's iterations do not settle.
fn crossing(obs: &[(f64, f64, f64)]) -> Option<(f64, f64)> {
    let (mut a, mut v) = ([[0.0f64; 2]; 2], [0.0f64; 2]);
    for &(x, y, b) in obs {
        let (s, c) = (90.0 - b).to_radians().sin_cos();
        let z = s * x - c * y;
        let row = [s, -c];
        for i in 0..2 {
            v[i] += row[i] * z;
            for j in 0..2 {
                a[i][j] += row[i] * row[j];
            }
        }
    }
    let p = mul2(&inv2(&a)?, v);
    (p[0].is_finite() && p[1].is_finite()).then_some((p[0], p[1]))
}

/// Why a group has no starting point.
fn start_reason(g: &FixGroup) -> &'static str {
    let obs: Vec<(f64, f64, f64)> = g.obs.iter().map(|&(_, x, y, b)| (x, y, b)).collect();
    match lenth_fix(&obs, LenthLoss::Mle) {
        Err(NoFix::TooFew) => "one_station",
        Err(NoFix::Parallel) => "parallel",
        _ => "no_convergence",
    }
}

/// Huber's weight of a standardised residual `t` (tuning `c`), or 0 for a gross error
/// (beyond 6σ) when the fix has bearings to spare (`spare`).
fn huber_or_drop(t: f64, c: f64, spare: bool) -> f64 {
    if t <= c {
        1.0
    } else if spare && t > 6.0 {
        0.0
    } else {
        c / t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::towers::{TowerScenario, simulate_towers};

    /// Stations listed but never heard change nothing: the same fixes and the heard
    /// stations' biases as without them, theirs the prior's (0 ± its sd). (With 1,000 of
    /// them the fit took minutes; now it is the heard stations' size.)
    #[test]
    fn unheard_stations_take_no_part() {
        let sc = TowerScenario { towers: 4, fixes: 40, bias_sd_deg: 3.0, ..Default::default() };
        let sv = simulate_towers(&sc);
        let cfg = SeriesConfig::default();
        let (_, base) = series_fit(&sv.stations, &sv.bearings, FixWindow::Auto, &cfg).unwrap();
        let mut more = sv.stations.clone();
        for k in 0..1000 {
            let mut s = sv.stations[1].clone();
            s.name = format!("silent-{k}");
            s.lat_deg += 1e-4 * k as f64;
            more.insert(1 + k % 3, s);
        }
        let (_, fit) = series_fit(&more, &sv.bearings, FixWindow::Auto, &cfg).unwrap();
        assert_eq!(fit.rows, base.rows);
        for (k, s) in more.iter().enumerate() {
            match sv.stations.iter().position(|t| t.name == s.name) {
                Some(i) => assert_eq!(fit.biases_deg[k], base.biases_deg[i], "{}", s.name),
                None => assert!(fit.biases_deg[k] == 0.0 && fit.bias_sd_deg[k] == cfg.bias_prior_deg, "{}", s.name),
            }
        }
    }

    /// A simulated network of four towers: the spread of the biases and the noise are
    /// learned, and the fixes are closer to the truth than Lenth's MLE puts them.
    #[test]
    fn learns_the_towers_biases_and_the_noise() {
        let sc = TowerScenario { towers: 4, fixes: 150, bias_sd_deg: 3.0, ..Default::default() };
        let sv = simulate_towers(&sc);
        let (frame, fit) = series_fit(&sv.stations, &sv.bearings, FixWindow::Auto, &SeriesConfig::default()).unwrap();
        let mean_true = sv.biases_deg.iter().sum::<f64>() / 4.0;
        let mean_fit = fit.biases_deg.iter().sum::<f64>() / 4.0;
        // Biases are seen up to what the fixes' positions absorb: their spread, not each.
        let spread = |v: &[f64], m: f64| (v.iter().map(|b| (b - m).powi(2)).sum::<f64>() / 4.0).sqrt();
        let (sf, st) = (spread(&fit.biases_deg, mean_fit), spread(&sv.biases_deg, mean_true));
        assert!((sf - st).abs() < 0.5 * st, "{:?} against {:?}", fit.biases_deg, sv.biases_deg);
        // Towers' noise is 3°…4.5°: one σ for all of them lies within.
        // Towers' noise is 3°…4.5°: one σ for all of them lies within.
        assert!(fit.sigma_deg.iter().all(|s| *s > 2.7 && *s < 4.8), "{:?}", fit.sigma_deg);
        let (o0e, o0n) = frame.en(sc.origin_lat_deg, sc.origin_lon_deg);
        let mut errs: Vec<f64> = fit
            .rows
            .iter()
            .zip(&sv.truth)
            .filter_map(|(r, t)| r.result.ok().map(|f| (f.x - o0e - t.east_m).hypot(f.y - o0n - t.north_m)))
            .collect();
        errs.sort_by(f64::total_cmp);
        let (_, lenth) =
            crate::localize::stations::fix_series(&sv.stations, &sv.bearings, FixWindow::Auto, LenthLoss::Mle).unwrap();
        let mut le: Vec<f64> = lenth
            .iter()
            .zip(&sv.truth)
            .filter_map(|(r, t)| r.result.ok().map(|f| (f.x - o0e - t.east_m).hypot(f.y - o0n - t.north_m)))
            .collect();
        le.sort_by(f64::total_cmp);
        let (m, ml) = (errs[errs.len() / 2], le[le.len() / 2]);
        assert!(errs.len() > 140 && m < ml, "{} fixes, median {m} m against Lenth's {ml} m", errs.len());
    }
}
