//! The rotation tone's phase against the north pulse: a bearing per window of whole
//! rotations, with its σ and confidence.
//!
//! The north pulses are numbered by rotation (a missed pulse skips a number: the gap is
//! rounded to whole periods), and over a window of `R` rotations a straight line fitted
//! to their times gives the rotation's phase at every audio sample, `φ(n) = 2π(n − a)/b`
//! (a, b the fit: the jitter of single pulses averages out). With the audio
//! `x(n) = A·cos(φ(n) − θ) + w(n)`,
//!
//! - `X = Σ x(n)·e^{−jφ(n)} ≈ (A·L/2)·e^{−jθ}`: the bearing is `θ = −arg X` (the tone
//!   peaks `θ/2π` of a rotation after the north pulse; the unit's own north offset is the
//!   calibration's `bearing_offset_deg`);
//! - the noise at the tone, from eight neighbouring frequencies `f_r·(1 + m/R)`,
//!   `m = ±2…±5`, orthogonal to the tone over whole rotations: `N = mean |X_m|²` (what is
//!   in the band besides the tone: hiss, voice, interference);
//! - the phase variance `σ² = N / (2(|X|² − N))` (radians², the noise's component across
//!   the tone's phasor), so `σ` and the confidence `erf(10°/(√2σ))` mean what the IQ
//!   estimators' do. On hiss there is no tone: `|X|²` is as large as its neighbours' and
//!   the rows read low.

use crate::angle::wrap_360;
use crate::doa::BearingEstimate;
use crate::doa::confidence::confidence_from_sigma;
use crate::iq::StreamClock;
use num_complex::Complex64;

/// Settings of the tone estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct ToneConfig {
    /// Seconds of audio behind each bearing (rounded to whole rotations).
    pub integration_s: f64,
    /// Bearings per second (at most one per window: windows do not overlap more than
    /// this asks).
    pub rate_hz: f64,
}

impl Default for ToneConfig {
    fn default() -> Self {
        ToneConfig { integration_s: 0.04, rate_hz: 25.0 }
    }
}

/// One window's result: the bearing, and the tone's amplitude (full scale 1), the level
/// a classic unit's display shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToneRow {
    /// The bearing.
    pub bearing: BearingEstimate,
    /// The tone's amplitude above the noise, full scale 1.
    pub tone_level: f64,
}

/// Neighbouring frequencies measured for the noise, in rotations per window.
const NOISE_BINS: [f64; 8] = [-5.0, -4.0, -3.0, -2.0, 2.0, 3.0, 4.0, 5.0];

/// The streaming tone estimator: audio samples and north pulse times in, bearings out.
#[derive(Debug, Clone)]
pub struct ToneEstimator {
    cfg: ToneConfig,
    clock: StreamClock,
    /// Audio from stream index `buf_start` on.
    buf: Vec<f32>,
    buf_start: u64,
    /// North pulses not yet behind a finished window: (rotation number, time in samples).
    ticks: Vec<(i64, f64)>,
    /// Rotation number of the next window's first pulse.
    next_k: Option<i64>,
    period: Option<f64>,
}

impl ToneEstimator {
    /// An estimator for audio on `clock`.
    pub fn new(cfg: ToneConfig, clock: StreamClock) -> ToneEstimator {
        ToneEstimator { cfg, clock, buf: Vec::new(), buf_start: 0, ticks: Vec::new(), next_k: None, period: None }
    }

    /// Consumes the next block of audio and the north pulses found in it (stream positions
    /// in samples, in order), appending every bearing whose window is complete.
    pub fn process(&mut self, audio: &[f32], pulses: &[f64], out: &mut Vec<ToneRow>) {
        self.buf.extend_from_slice(audio);
        for &t in pulses {
            self.number(t);
        }
        while let Some(b) = self.next_window() {
            out.push(b);
        }
    }

    /// Numbers a pulse by rotation: the gap since the last, in whole periods.
    fn number(&mut self, t: f64) {
        let Some(&(k, last)) = self.ticks.last() else {
            self.ticks.push((0, t));
            return;
        };
        let dt = t - last;
        let p = *self.period.get_or_insert(dt);
        let whole = (dt / p).round().max(1.0);
        if whole == 1.0 {
            self.period = Some(0.95 * p + 0.05 * dt);
        }
        self.ticks.push((k + whole as i64, t));
    }

    /// The next window's bearing, when its pulses and audio are all in.
    fn next_window(&mut self) -> Option<ToneRow> {
        let p = self.period?;
        let fr = self.clock.sample_rate_hz / p;
        let r = (self.cfg.integration_s * fr).round().max(4.0) as i64;
        let hop = ((fr / self.cfg.rate_hz).round() as i64).max(r);
        let k0 = *self.next_k.get_or_insert(self.ticks.first()?.0);
        let end = self.ticks.iter().position(|&(k, _)| k >= k0 + r)?;
        let start = self.ticks.iter().position(|&(k, _)| k >= k0)?;
        let (k1, t1) = self.ticks[end];
        if t1.ceil() as u64 + 1 > self.buf_start + self.buf.len() as u64 {
            return None;
        }
        let win = &self.ticks[start..=end];
        let est = self.window(win, k0, k1);
        // Keep what the next window needs.
        self.next_k = Some(k0 + hop);
        self.ticks.retain(|&(k, _)| k >= k0 + hop);
        if let Some(&(_, t)) = self.ticks.first() {
            let keep = (t.floor() as u64).saturating_sub(2).max(self.buf_start);
            let drop = (keep - self.buf_start) as usize;
            self.buf.drain(..drop.min(self.buf.len()));
            self.buf_start += drop as u64;
        }
        Some(est)
    }

    /// The bearing of the audio between rotations `k0` and `k1`, from the pulses `win`.
    fn window(&self, win: &[(i64, f64)], k0: i64, k1: i64) -> ToneRow {
        // Least-squares line t = a + b·k through the pulses (k relative to k0).
        let n = win.len() as f64;
        let mk = win.iter().map(|&(k, _)| (k - k0) as f64).sum::<f64>() / n;
        let mt = win.iter().map(|&(_, t)| t).sum::<f64>() / n;
        let skk = win.iter().map(|&(k, _)| ((k - k0) as f64 - mk).powi(2)).sum::<f64>();
        let skt = win.iter().map(|&(k, t)| ((k - k0) as f64 - mk) * (t - mt)).sum::<f64>();
        let b = if skk > 0.0 { skt / skk } else { self.period.unwrap_or(1.0) };
        let a = mt - b * mk;
        let rot = (k1 - k0) as f64;
        let (s0, s1) = (a, a + b * rot);
        // Within the samples held: with irregular pulses (a damaged recording) the fitted
        // line can end past the last one.
        let held_end = (self.buf_start + self.buf.len() as u64).saturating_sub(1);
        let (i0, i1) = (s0.ceil().max(self.buf_start as f64) as u64, (s1.floor().max(0.0) as u64).min(held_end));
        let center = 0.5 * (s0 + s1);
        let mut x = [Complex64::new(0.0, 0.0); 1 + NOISE_BINS.len()];
        let mut len = 0usize;
        if i1 > i0 {
            // e^{−jφ(n)·(1 + m/R)} by rotation recurrences, reset exactly every 256 samples.
            let w = std::f64::consts::TAU / b;
            let ratios: Vec<f64> = std::iter::once(1.0).chain(NOISE_BINS.iter().map(|m| 1.0 + m / rot)).collect();
            let mut ph = vec![Complex64::new(1.0, 0.0); ratios.len()];
            let step: Vec<Complex64> = ratios.iter().map(|q| Complex64::from_polar(1.0, -w * q)).collect();
            for n in i0..i1 {
                let j = (n - i0) as usize;
                if j.is_multiple_of(256) {
                    for (p, q) in ph.iter_mut().zip(&ratios) {
                        *p = Complex64::from_polar(1.0, -w * q * (n as f64 - a));
                    }
                }
                let v = self.buf[(n - self.buf_start) as usize] as f64;
                for (acc, (p, s)) in x.iter_mut().zip(ph.iter_mut().zip(&step)) {
                    *acc += *p * v;
                    *p *= *s;
                }
                len += 1;
            }
        }
        let s = x[0].norm_sqr();
        let noise = x[1..].iter().map(|v| v.norm_sqr()).sum::<f64>() / NOISE_BINS.len() as f64;
        let sig = s - noise;
        let sigma_rad = if sig > 0.0 && noise > 0.0 { (noise / (2.0 * sig)).sqrt() } else { f64::INFINITY };
        let sigma_deg = sigma_rad.to_degrees().min(180.0);
        let fs = self.clock.sample_rate_hz;
        let snr = if sig > 0.0 && noise > 0.0 && len > 0 {
            10.0 * (sig * fs / (len as f64 * noise * 1000.0)).log10()
        } else {
            -99.0
        };
        let bearing = BearingEstimate {
            timestamp_us: self.clock.time_us(center),
            center_sample: center,
            bearing_deg: if s > 0.0 { wrap_360((-x[0].arg()).to_degrees()) } else { 0.0 },
            confidence: if sigma_deg < 180.0 { confidence_from_sigma(sigma_deg) } else { 0.0 },
            sigma_deg,
            snr_db_1khz: snr.max(-99.0),
        };
        // |X| ≈ A·L/2: the tone's amplitude, in full-scale units.
        let tone_level = if len > 0 && sig > 0.0 { 2.0 * sig.sqrt() / len as f64 } else { 0.0 };
        ToneRow { bearing, tone_level }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tone θ after the north pulse, in white noise, windows across blocks: the bearing
    /// is θ, and its scatter over many windows is the σ the rows predict.
    #[test]
    fn reads_the_tone_phase_and_predicts_its_scatter() {
        let (fs, fr) = (48_000.0, 1602.0);
        let p = fs / fr;
        let clock = StreamClock { start_us: 0, sample_rate_hz: fs };
        for theta in [20.0f64, 135.0, 250.0, 340.0] {
            let mut est = ToneEstimator::new(ToneConfig::default(), clock);
            let mut rng = 0x9E37_79B9_7F4A_7C15u64;
            let mut gauss = || {
                // A sum of uniforms: near-Gaussian noise of variance 1.
                let mut s = 0.0;
                for _ in 0..12 {
                    rng ^= rng << 13;
                    rng ^= rng >> 7;
                    rng ^= rng << 17;
                    s += (rng >> 11) as f64 / (1u64 << 53) as f64;
                }
                s - 6.0
            };
            let n = 48_000 * 8;
            let audio: Vec<f32> = (0..n)
                .map(|i| {
                    let ph = std::f64::consts::TAU * (i as f64 - 3.2) / p;
                    (0.1 * (ph - theta.to_radians()).cos() + 0.3 * gauss()) as f32
                })
                .collect();
            let ticks: Vec<f64> = (0..).map(|k| 3.2 + k as f64 * p).take_while(|&t| t < n as f64).collect();
            let mut out = Vec::new();
            for (j, block) in audio.chunks(4096).enumerate() {
                let lo = (j * 4096) as f64;
                let hi = lo + block.len() as f64;
                let t: Vec<f64> = ticks.iter().copied().filter(|&t| t >= lo && t < hi).collect();
                est.process(block, &t, &mut out);
            }
            let out: Vec<BearingEstimate> = out.iter().map(|r| r.bearing).collect();
            assert!(out.len() > 180, "{}", out.len());
            let err: Vec<f64> = out.iter().map(|b| (b.bearing_deg - theta + 540.0).rem_euclid(360.0) - 180.0).collect();
            let mean = err.iter().sum::<f64>() / err.len() as f64;
            let rms = (err.iter().map(|e| e * e).sum::<f64>() / err.len() as f64).sqrt();
            let pred = (out.iter().map(|b| b.sigma_deg.powi(2)).sum::<f64>() / out.len() as f64).sqrt();
            assert!(mean.abs() < 0.3 * pred, "θ {theta}: mean error {mean:.2}°, σ {pred:.2}°");
            assert!((rms / pred - 1.0).abs() < 0.2, "θ {theta}: scatter {rms:.2}° against predicted {pred:.2}°");
            assert!(pred > 1.0 && pred < 10.0, "{pred}");
        }
    }

    /// Noise alone (no tone) reads low: under 5 % of rows at confidence 0.5 or more.
    #[test]
    fn noise_alone_reads_low() {
        let fs = 48_000.0;
        let p = fs / 1602.0;
        let clock = StreamClock { start_us: 0, sample_rate_hz: fs };
        let mut est = ToneEstimator::new(ToneConfig::default(), clock);
        let mut rng = 12345u64;
        let audio: Vec<f32> = (0..48_000 * 10)
            .map(|_| {
                rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5) as f32
            })
            .collect();
        let ticks: Vec<f64> = (0..).map(|k| 1.0 + k as f64 * p).take_while(|&t| t < audio.len() as f64).collect();
        let mut out = Vec::new();
        est.process(&audio, &ticks, &mut out);
        let high = out.iter().filter(|r| r.bearing.confidence >= 0.5).count();
        assert!(out.len() > 200 && high * 20 < out.len(), "{high} of {}", out.len());
    }
}
