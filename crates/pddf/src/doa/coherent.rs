//! The coherent estimator: maximum-likelihood bearing from per-dwell sums.
//!
//! Input: [`DwellSum`]s (one per antenna dwell, from [`DwellIntegrator`]). Output: one
//! bearing per hop of `H` dwells from a window of `W` dwells (whole rotations).
//!
//! Model: after the channelizer, dwell `d` (antenna `k_d`, centre time `t_d`) holds
//! `z_d = c·e^{j2πδf·t_d}·e^{jκcos(α−β_{k_d})} + n_d`, with an unknown complex amplitude
//! `c`, a residual carrier `δf` and white noise of variance `N_n` per sum.
//! 1. `δf` is tracked over a window of ±`tracking_s` centred on each bearing window:
//!    coarse from the dwell-to-dwell phase steps (their pattern terms cancel around a
//!    rotation: `Σ_k [cos(α−β_{k+1}) − cos(α−β_k)] = 0`), fine from the
//!    rotation-to-rotation advance of each antenna (`2πδf·T_rot`), unwrapped by the
//!    coarse value. Centring removes the lag a linear drift would cause.
//! 2. With `z'_d = z_d·e^{−j2πδf(t_d−t_c)}` and `Z_k = Σ_{d:k_d=k} z'_d`, least squares
//!    over `c` leaves `F(α) = |Σ_k Z_k e^{−jκcos(α−β_k)}|²` to maximise: a grid search,
//!    then Newton steps on the analytic derivatives.
//! 3. The noise per sample comes from the two halves of each dwell (`h1 − h2` holds no
//!    signal); the Fisher information
//!    `I = (2|c|²/N_n)·κ²·[Σ_d sin²(α−β_d) − (Σ_d sin(α−β_d))²/W]` gives the Cramér–Rao
//!    σ, which for whole rotations is docs/reference.md's `1/(S·γ·κ²)`. The fit residual above
//!    the noise measures what one plane wave cannot explain (multipath, interference,
//!    pulse edges); it adds `σ_mp = ε/κ`, `ε²` the unexplained fraction of the signal.

use super::confidence::confidence_from_sigma;
use super::{BearingEstimate, BearingEstimator};
use crate::angle::wrap_2pi;
use crate::array::ArrayConfig;
use crate::channelize::{DwellIntegrator, DwellSum};
use crate::iq::{IqChunk, Recording, StreamClock};
use crate::{Error, Result};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::f64::consts::{PI, TAU};

/// Settings of the coherent estimator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CoherentConfig {
    /// Target bearing rate, Hz (the hop is the largest whole number of dwells that keeps
    /// at least this rate).
    pub rate_hz: f64,
    /// Integration per bearing, seconds; rounded up to whole rotations. Default: one hop
    /// rounded up to whole rotations.
    pub integration_s: Option<f64>,
    /// Samples skipped at the start of each dwell (switching transient). Default: 0.6 µs
    /// of samples (three time constants of a 0.2 µs switch-and-filter transient), at
    /// least 1 and at most N/32.
    pub guard_samples: Option<u64>,
    /// Half-width of the carrier and noise tracking window, seconds.
    pub tracking_s: f64,
    /// Grid points of the bearing search.
    pub grid: usize,
}

impl Default for CoherentConfig {
    fn default() -> Self {
        CoherentConfig { rate_hz: 330.0, integration_s: None, guard_samples: None, tracking_s: 0.05, grid: 180 }
    }
}

/// Most carrier-tracking lags.
const MAX_LAGS: usize = 8;

#[derive(Debug, Clone, Copy, Default)]
struct Contrib {
    /// The dwell itself is usable (noise terms).
    valid: bool,
    /// The dwell-to-dwell product is usable.
    pair_ok: bool,
    pair_k: usize,
    pair: Complex64,
    /// Lag products `z_d·conj(z_{d−ℓ})` and their magnitudes (0 when unusable).
    lag: [Complex64; MAX_LAGS],
    lag_norm: [f64; MAX_LAGS],
    hsq: f64,
    hx: Complex64,
    n: f64,
}

#[derive(Debug, Clone, Default)]
struct Sums {
    count: f64,
    pair_count: f64,
    pair: Vec<Complex64>,
    lag: [Complex64; MAX_LAGS],
    lag_norm: [f64; MAX_LAGS],
    lag_count: [f64; MAX_LAGS],
    hsq: f64,
    hx: Complex64,
    n: f64,
}

impl Sums {
    fn add(&mut self, c: &Contrib, sign: f64) {
        if c.pair_ok {
            self.pair_count += sign;
            self.pair[c.pair_k] += c.pair * sign;
        }
        for i in 0..MAX_LAGS {
            if c.lag_norm[i] > 0.0 {
                self.lag[i] += c.lag[i] * sign;
                self.lag_norm[i] += c.lag_norm[i] * sign;
                self.lag_count[i] += sign;
            }
        }
        if c.valid {
            self.count += sign;
            self.hsq += c.hsq * sign;
            self.hx += c.hx * sign;
            self.n += c.n * sign;
        }
    }
}

/// The default guard: 0.6 µs of samples, at least 1, at most `N/32`.
pub fn default_guard(fs: f64, dwell: u64) -> u64 {
    ((0.6e-6 * fs).ceil() as u64).clamp(1, (dwell / 32).max(1))
}

/// The coherent maximum-likelihood estimator (see the module docs).
pub struct CoherentEstimator {
    integ: DwellIntegrator,
    array: ArrayConfig,
    clock: StreamClock,
    kappa: f64,
    hop: u64,
    window: u64,
    look: usize,
    /// Carrier-tracking lags in dwells: one rotation, then ×4 up to about the window.
    lags: Vec<usize>,
    t_dwell: f64,
    grid: Vec<f64>,
    /// `e^{−jκcos(α_g − β_k)}` for grid point g, antenna k (row-major).
    steer: Vec<Complex64>,
    dwells: VecDeque<DwellSum>,
    contrib: VecDeque<Contrib>,
    sums: Sums,
    next_start: Option<u64>,
    df_hold: f64,
    scratch: Vec<DwellSum>,
    fresh: Vec<DwellSum>,
    zk: Vec<Complex64>,
    /// Dwells per antenna in the window being fitted.
    counts: Vec<f64>,
}

impl CoherentEstimator {
    /// An estimator for a recording.
    pub fn new(rec: &Recording, cfg: &CoherentConfig) -> Result<Self> {
        let a = &rec.array;
        a.validate()?;
        let fs = rec.sample_rate_hz;
        let n = a.dwell_samples;
        let m = a.antennas as u64;
        let guard = cfg.guard_samples.unwrap_or_else(|| default_guard(fs, n));
        let integ = DwellIntegrator::new(a, fs, rec.tag_offset_hz(), guard)?;
        if !(cfg.rate_hz.is_finite() && cfg.rate_hz > 0.0) {
            return Err(Error::config(format!("bearing rate must be positive, got {}", cfg.rate_hz)));
        }
        let dwell_rate = fs / n as f64;
        let hop = ((dwell_rate / cfg.rate_hz).floor() as u64).max(1);
        let window = match cfg.integration_s {
            Some(t) if t.is_finite() && t > 0.0 => ((t * dwell_rate / m as f64).ceil() as u64).max(1) * m,
            Some(t) => return Err(Error::config(format!("integration must be a positive time, got {t} s"))),
            None => hop.div_ceil(m) * m,
        };
        let look = ((cfg.tracking_s * dwell_rate).round() as usize).max(4 * m as usize);
        let mut lags = vec![m as usize];
        let lag_max = (window as usize).max(16 * m as usize).min(look);
        while lags.len() < MAX_LAGS && lags[lags.len() - 1] * 4 <= lag_max {
            lags.push(lags[lags.len() - 1] * 4);
        }
        let kappa = a.kappa(rec.tag_freq_hz);
        let g = cfg.grid.max(16);
        let grid: Vec<f64> = (0..g).map(|i| TAU * i as f64 / g as f64).collect();
        let mut steer = Vec::with_capacity(g * a.antennas);
        for &al in &grid {
            for k in 0..a.antennas {
                steer.push(Complex64::from_polar(1.0, -kappa * (al - a.antenna_angle(k)).cos()));
            }
        }
        Ok(CoherentEstimator {
            integ,
            array: a.clone(),
            clock: StreamClock { start_us: rec.start_us, sample_rate_hz: fs },
            kappa,
            hop,
            window,
            look,
            lags,
            t_dwell: n as f64 / fs,
            grid,
            steer,
            dwells: VecDeque::new(),
            contrib: VecDeque::new(),
            sums: Sums { pair: vec![Complex64::new(0.0, 0.0); a.antennas], ..Default::default() },
            next_start: None,
            df_hold: 0.0,
            scratch: Vec::new(),
            fresh: Vec::new(),
            zk: vec![Complex64::new(0.0, 0.0); a.antennas],
            counts: vec![0.0; a.antennas],
        })
    }

    /// Window length, dwells.
    pub fn window_dwells(&self) -> u64 {
        self.window
    }

    /// Hop between bearings, dwells.
    pub fn hop_dwells(&self) -> u64 {
        self.hop
    }

    /// The residual carrier currently tracked, Hz.
    pub fn carrier_offset_hz(&self) -> f64 {
        self.df_hold
    }

    fn push_dwell(&mut self, d: DwellSum) {
        let len = self.dwells.len();
        let mut c = Contrib { valid: !d.flagged, ..Default::default() };
        let z = d.z();
        // The dwell `lag` back, when present, consecutive and usable.
        let back = |lag: usize| -> Option<&DwellSum> {
            let b = self.dwells.get(len.checked_sub(lag)?)?;
            (b.dwell + lag as u64 == d.dwell && !b.flagged && !d.flagged).then_some(b)
        };
        if let Some(p) = back(1) {
            c.pair_ok = true;
            c.pair_k = p.antenna;
            c.pair = z * p.z().conj();
        }
        // `|z|` by a square root rather than `hypot` (libm's is the hottest call at short
        // dwells); dwell sums are far from overflow.
        let zn = z.norm_sqr().sqrt();
        for (i, &lag) in self.lags.iter().enumerate() {
            if let Some(b) = back(lag) {
                let bz = b.z();
                c.lag[i] = z * bz.conj();
                c.lag_norm[i] = zn * bz.norm_sqr().sqrt();
            }
        }
        c.hsq = d.h1.norm_sqr() + d.h2.norm_sqr();
        c.hx = d.h1.conj() * d.h2;
        c.n = (d.n1 + d.n2) as f64;
        self.sums.add(&c, 1.0);
        self.contrib.push_back(c);
        if self.contrib.len() > 2 * self.look + 1 {
            let old = self.contrib.pop_front().expect("non-empty");
            self.sums.add(&old, -1.0);
        }
        if self.next_start.is_none() && d.antenna == 0 {
            self.next_start = Some(d.dwell);
        }
        self.dwells.push_back(d);
    }

    /// The residual carrier from the tracking sums, Hz (held when they see no signal).
    ///
    /// Coarse from the dwell-to-dwell steps, then refined lag by lag: each lag `ℓ` gives
    /// `δf` modulo `1/(ℓ·T_d)` with an error ∝ 1/ℓ, unwrapped by the previous estimate.
    fn track_carrier(&mut self) -> f64 {
        let s = &self.sums;
        let m = self.array.antennas as f64;
        if s.pair_count < 2.0 * m || s.lag_count[0] < m || s.lag_norm[0] <= 0.0 {
            return self.df_hold;
        }
        let coherence = s.lag[0].norm() / s.lag_norm[0];
        if coherence < 4.0 / s.lag_count[0].sqrt() {
            return self.df_hold;
        }
        let mut df: f64 = s.pair.iter().map(|p| p.arg()).sum::<f64>() / (TAU * m * self.t_dwell);
        for (i, &lag) in self.lags.iter().enumerate() {
            if s.lag_count[i] < m || s.lag_norm[i] <= 0.0 {
                break;
            }
            if s.lag[i].norm() / s.lag_norm[i] < 4.0 / s.lag_count[i].sqrt() {
                break;
            }
            let t = lag as f64 * self.t_dwell;
            let fine = s.lag[i].arg() / (TAU * t);
            let k = ((df - fine) * t).round();
            df = fine + k / t;
        }
        self.df_hold = df;
        df
    }

    /// Noise variance per sample from the half-dwell differences (full scale²).
    fn noise_per_sample(&self, df: f64) -> f64 {
        let s = &self.sums;
        if s.count < 1.0 || s.n <= 0.0 {
            return f64::NAN;
        }
        // Phase advance between the two half centres: half a used dwell.
        let half = 0.5 * s.n / s.count / self.clock.sample_rate_hz;
        let r = Complex64::from_polar(1.0, TAU * df * half);
        ((s.hsq - 2.0 * (s.hx * r).re) / s.n).max(1e-30)
    }

    fn emit_ready(&mut self, out: &mut Vec<BearingEstimate>, finishing: bool) {
        loop {
            let Some(start) = self.next_start else { return };
            let Some(newest) = self.dwells.back().map(|d| d.dwell) else { return };
            let end = start + self.window; // exclusive
            let centre = start + self.window / 2;
            let ready =
                if finishing { end <= newest + 1 } else { newest >= centre + self.look as u64 && end <= newest + 1 };
            if !ready {
                break;
            }
            let df = self.track_carrier();
            let noise = self.noise_per_sample(df);
            let front = self.dwells.front().map(|d| d.dwell).unwrap_or(start);
            if start >= front {
                let i0 = (start - front) as usize;
                let i1 = (i0 + self.window as usize).min(self.dwells.len());
                self.scratch.clear();
                self.scratch.extend(self.dwells.range(i0..i1).copied());
                let win = std::mem::take(&mut self.scratch);
                if let Some(b) = self.fit(&win, df, noise) {
                    out.push(b);
                }
                self.scratch = win;
            }
            self.next_start = Some(start + self.hop);
            // Drop dwells no longer needed by any window or by the carrier products.
            let keep_from = (start + self.hop).min(newest.saturating_sub(self.array.antennas as u64));
            while self.dwells.front().is_some_and(|d| d.dwell < keep_from) {
                self.dwells.pop_front();
            }
        }
    }

    /// Fits one window; `None` when it overlaps flagged input or is incomplete.
    fn fit(&mut self, win: &[DwellSum], df: f64, noise: f64) -> Option<BearingEstimate> {
        if win.len() as u64 != self.window || win.iter().any(|d| d.flagged) {
            return None;
        }
        let m = self.array.antennas;
        let fs = self.clock.sample_rate_hz;
        let tc = 0.5 * (win[0].center + win[win.len() - 1].center);
        self.zk.iter_mut().for_each(|z| *z = Complex64::new(0.0, 0.0));
        let mut energy = 0.0;
        let mut nsum = 0.0;
        // Derotation by the residual carrier, `e^{−j2π·δf·(t_d − t_c)}`: exact every 64
        // dwells, by complex recursion between (the dwells of a window are consecutive,
        // so their centres are evenly spaced).
        let step =
            if win.len() > 1 { (win[win.len() - 1].center - win[0].center) / (win.len() - 1) as f64 } else { 0.0 };
        let rot = Complex64::from_polar(1.0, -TAU * df * step / fs);
        let mut ph = Complex64::new(1.0, 0.0);
        self.counts.iter_mut().for_each(|c| *c = 0.0);
        for (i, d) in win.iter().enumerate() {
            if i % 64 == 0 {
                ph = Complex64::from_polar(1.0, -TAU * df * (d.center - tc) / fs);
            }
            let zr = d.z() * ph;
            ph *= rot;
            self.zk[d.antenna] += zr;
            self.counts[d.antenna] += 1.0;
            energy += zr.norm_sqr();
            nsum += (d.n1 + d.n2) as f64;
        }
        let w = win.len() as f64;
        // Grid search of F(α) = |Σ_k Z_k e^{−jκcos(α−β_k)}|².
        let (mut best_g, mut best_f) = (0usize, -1.0);
        for g in 0..self.grid.len() {
            let row = &self.steer[g * m..(g + 1) * m];
            let u: Complex64 = self.zk.iter().zip(row).map(|(z, s)| z * s).sum();
            let f = u.norm_sqr();
            if f > best_f {
                best_f = f;
                best_g = g;
            }
        }
        let alpha = self.refine(best_g);
        let (u, _, _) = self.pattern_derivs(alpha);
        let fit_power = u.norm_sqr() / w;
        // Per-dwell noise and signal.
        let n_per_dwell = nsum / w;
        let nn = noise * n_per_dwell;
        let c2 = ((fit_power - nn) / w).max(0.0);
        let (mut ss, mut s1) = (0.0, 0.0);
        for (k, &n) in self.counts.iter().enumerate() {
            let s = (alpha - self.array.antenna_angle(k)).sin();
            ss += n * s * s;
            s1 += n * s;
        }
        let info = 2.0 * c2 / nn * self.kappa * self.kappa * (ss - s1 * s1 / w);
        let var_crlb = if info > 0.0 { 1.0 / info } else { f64::INFINITY };
        let residual = (energy - fit_power).max(0.0);
        // Only a residual beyond three standard deviations of the noise-only value counts.
        let excess = (residual - ((w - 1.0) + 3.0 * (w - 1.0).max(1.0).sqrt()) * nn).max(0.0);
        let eps2 = if c2 > 0.0 { excess / (w * c2) } else { 0.0 };
        let var_mp = eps2 / (self.kappa * self.kappa);
        let sigma_deg = (var_crlb + var_mp).sqrt().min(PI).to_degrees();
        let gamma = c2 / (n_per_dwell * n_per_dwell) / noise;
        let snr_db_1khz = if gamma > 0.0 { (10.0 * (gamma * fs / 1e3).log10()).max(-99.0) } else { -99.0 };
        let bearing_deg = wrap_2pi(alpha).to_degrees();
        if !(bearing_deg.is_finite() && sigma_deg.is_finite() || sigma_deg == f64::INFINITY) {
            return None;
        }
        let sigma_deg = if sigma_deg.is_nan() { 180.0 } else { sigma_deg };
        Some(BearingEstimate {
            timestamp_us: self.clock.time_us(tc),
            center_sample: tc,
            bearing_deg: crate::angle::wrap_360(bearing_deg),
            confidence: confidence_from_sigma(sigma_deg),
            sigma_deg,
            snr_db_1khz,
        })
    }

    /// `u(α)`, `u'(α)`, `u''(α)` for the current `Z_k`.
    fn pattern_derivs(&self, alpha: f64) -> (Complex64, Complex64, Complex64) {
        let mut u = Complex64::new(0.0, 0.0);
        let mut u1 = Complex64::new(0.0, 0.0);
        let mut u2 = Complex64::new(0.0, 0.0);
        for (k, z) in self.zk.iter().enumerate() {
            let x = alpha - self.array.antenna_angle(k);
            let (s, c) = x.sin_cos();
            let e = z * Complex64::from_polar(1.0, -self.kappa * c);
            let js = Complex64::new(0.0, self.kappa * s);
            u += e;
            u1 += e * js;
            u2 += e * (js * js + Complex64::new(0.0, self.kappa * c));
        }
        (u, u1, u2)
    }

    /// Refines the grid maximum `g` with Newton steps on `F = |u|²`.
    fn refine(&self, g: usize) -> f64 {
        let step = TAU / self.grid.len() as f64;
        let a0 = self.grid[g];
        let mut a = a0;
        for _ in 0..6 {
            let (u, u1, u2) = self.pattern_derivs(a);
            let f1 = 2.0 * (u.conj() * u1).re;
            let f2 = 2.0 * (u1.norm_sqr() + (u.conj() * u2).re);
            if f2 >= 0.0 || !f1.is_finite() {
                break;
            }
            let da = -f1 / f2;
            let next = a + da.clamp(-step, step);
            if (next - a0).abs() > 1.5 * step {
                break;
            }
            a = next;
            if da.abs() < 1e-9 {
                break;
            }
        }
        a
    }
}

impl BearingEstimator for CoherentEstimator {
    fn process(&mut self, chunk: &IqChunk, out: &mut Vec<BearingEstimate>) {
        let mut fresh = std::mem::take(&mut self.fresh);
        fresh.clear();
        self.integ.process(chunk, &mut fresh);
        for d in fresh.drain(..) {
            self.push_dwell(d);
            self.emit_ready(out, false);
        }
        self.fresh = fresh;
    }

    fn finish(&mut self, out: &mut Vec<BearingEstimate>) {
        self.emit_ready(out, true);
    }

    fn rate_hz(&self) -> f64 {
        self.clock.sample_rate_hz / (self.array.dwell_samples * self.hop) as f64
    }

    fn notes(&self) -> Vec<String> {
        let mut v = vec![format!(
            "coherent: {} dwells ({:.2} ms) per bearing, one every {} dwells ({:.1} bearings/s)",
            self.window,
            self.window as f64 * self.t_dwell * 1e3,
            self.hop,
            self.rate_hz()
        )];
        if !self.integ.dc_removal() {
            v.push("the tag is within two dwell rates of the centre frequency: the DC offset is not removed".into());
        }
        v
    }
}
