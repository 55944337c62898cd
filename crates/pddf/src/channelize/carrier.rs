//! The tag's carrier found and followed: a stage between the source and the estimators
//! for tags whose crystal is off its nominal frequency or drifts with temperature.
//!
//! The estimators mix the tag to 0 Hz at its nominal frequency and integrate each dwell;
//! a carrier a few hundred hertz off turns within a dwell and the dwell sums cancel (the
//! coherent estimator loses a tag 300 Hz off at 20 dB in 1 kHz). This stage measures
//! where the carrier is and mixes the stream so that it sits at the nominal frequency
//! again:
//!
//! - the stream mixed to the nominal frequency, averaged over `D` samples (a boxcar
//!   low-pass) to a narrow band of ±`search_hz` and more;
//! - every `update_s`, a Hann-windowed FFT of the last `fft_n` of those samples; the
//!   strongest line within ±`search_hz` (the switched carrier's own line: the antenna
//!   steps put their power at multiples of the rotation rate around it), refined by a
//!   parabola through the log magnitudes, is the carrier — when it stands `min_snr_db`
//!   above the median of the band; otherwise the estimate stays as it was;
//! - the output is the input times `e^{−j2π·Δf·n/Fs}`, its phase carried across chunks,
//!   as `cf32`.
//!
//! The estimate comes from the samples before a chunk (the stage does not wait for the
//! future): it is carried forward to each chunk at the drift rate the estimates show, so
//! a steady drift leaves no lag behind. Before the first estimate (one FFT window, 0.2 s
//! at 2 MS/s) the offset is 0.

use super::super::iq::{IqChunk, IqData, IqSource, StreamClock};
use crate::error::Result;
use num_complex::{Complex32, Complex64};
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Settings of the carrier tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct CarrierConfig {
    /// How far from nominal the carrier is looked for, Hz.
    pub search_hz: f64,
    /// Seconds between estimates.
    pub update_s: f64,
    /// FFT length (decimated samples).
    pub fft_n: usize,
    /// A line must stand this far above the band's median to count, dB.
    pub min_snr_db: f64,
}

impl Default for CarrierConfig {
    fn default() -> Self {
        CarrierConfig { search_hz: 5000.0, update_s: 0.1, fft_n: 4096, min_snr_db: 12.0 }
    }
}

/// The stage: an [`IqSource`] over another.
pub struct CarrierTracker {
    inner: Box<dyn IqSource>,
    cfg: CarrierConfig,
    fs: f64,
    /// Nominal tag offset from the centre, Hz.
    nominal_hz: f64,
    decim: usize,
    /// Running boxcar sum and its count.
    acc: Complex64,
    acc_n: usize,
    /// Decimated samples, a ring of `fft_n`.
    ring: Vec<Complex32>,
    ring_pos: usize,
    ring_filled: bool,
    since_update: u64,
    fft: Arc<dyn Fft<f32>>,
    buf: Vec<rustfft::num_complex::Complex<f32>>,
    window: Vec<f32>,
    /// The carrier's offset from nominal in force, Hz.
    offset_hz: f64,
    /// The last estimate: the stream sample at the middle of its window, its offset, and
    /// the drift rate from the estimates before it (Hz/s).
    last: Option<(f64, f64)>,
    rate_hz_s: f64,
    /// Stream sample just after the last observed one.
    seen: u64,
    /// The output mixer's phase, cycles.
    out_phase: f64,
    /// Estimates made, and how many found a line.
    pub estimates: (u64, u64),
}

impl CarrierTracker {
    /// The stage over `inner` at `sample_rate_hz`, for a tag `nominal_offset_hz` from the
    /// centre frequency.
    pub fn new(inner: Box<dyn IqSource>, sample_rate_hz: f64, nominal_offset_hz: f64, cfg: CarrierConfig) -> Self {
        // Decimated rate: four times the search band (room for the boxcar's droop).
        let decim = ((sample_rate_hz / (8.0 * cfg.search_hz)).floor() as usize).max(1);
        let n = cfg.fft_n.max(64);
        let fft = FftPlanner::new().plan_fft_forward(n);
        let window = (0..n).map(|i| (0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos()) as f32).collect();
        CarrierTracker {
            inner,
            cfg: CarrierConfig { fft_n: n, ..cfg },
            fs: sample_rate_hz,
            nominal_hz: nominal_offset_hz,
            decim,
            acc: Complex64::new(0.0, 0.0),
            acc_n: 0,
            ring: vec![Complex32::new(0.0, 0.0); n],
            ring_pos: 0,
            ring_filled: false,
            since_update: 0,
            fft,
            buf: vec![rustfft::num_complex::Complex::new(0.0, 0.0); n],
            window,
            offset_hz: 0.0,
            last: None,
            rate_hz_s: 0.0,
            seen: 0,
            out_phase: 0.0,
            estimates: (0, 0),
        }
    }

    /// The carrier's offset from nominal now in force, Hz.
    pub fn offset_hz(&self) -> f64 {
        self.offset_hz
    }

    /// Feeds a chunk to the estimate (mixed to nominal, boxcar-decimated).
    fn observe(&mut self, c: &IqChunk) {
        let w = -std::f64::consts::TAU * self.nominal_hz / self.fs;
        let step = Complex64::from_polar(1.0, w);
        let mut lo = Complex64::from_polar(1.0, (w * c.first_sample as f64).rem_euclid(std::f64::consts::TAU));
        let update = (self.cfg.update_s * self.fs) as u64;
        for i in 0..c.len() {
            if i.is_multiple_of(4096) {
                lo = Complex64::from_polar(
                    1.0,
                    (w * (c.first_sample + i as u64) as f64).rem_euclid(std::f64::consts::TAU),
                );
            }
            let (re, im) = c.data.get(i);
            self.acc += Complex64::new(re as f64, im as f64) * lo;
            lo *= step;
            self.acc_n += 1;
            if self.acc_n == self.decim {
                let v = self.acc / self.decim as f64;
                self.ring[self.ring_pos] = Complex32::new(v.re as f32, v.im as f32);
                self.ring_pos += 1;
                if self.ring_pos == self.ring.len() {
                    self.ring_pos = 0;
                    self.ring_filled = true;
                }
                self.acc = Complex64::new(0.0, 0.0);
                self.acc_n = 0;
            }
        }
        self.since_update += c.len() as u64;
        self.seen = c.first_sample + c.len() as u64;
        if self.ring_filled && self.since_update >= update {
            self.since_update = 0;
            self.estimate();
        }
    }

    /// One estimate from the ring.
    fn estimate(&mut self) {
        let n = self.ring.len();
        for k in 0..n {
            let v = self.ring[(self.ring_pos + k) % n];
            self.buf[k] = rustfft::num_complex::Complex::new(v.re * self.window[k], v.im * self.window[k]);
        }
        self.fft.process(&mut self.buf);
        let fd = self.fs / self.decim as f64;
        let bin_hz = fd / n as f64;
        let reach = ((self.cfg.search_hz / bin_hz) as isize).min(n as isize / 2 - 2);
        let mag = |b: isize| self.buf[b.rem_euclid(n as isize) as usize].norm_sqr() as f64;
        let mut band: Vec<f64> = (-reach..=reach).map(mag).collect();
        let (mut best, mut peak) = (0isize, f64::NEG_INFINITY);
        for b in -reach..=reach {
            let m = mag(b);
            if m > peak {
                (best, peak) = (b, m);
            }
        }
        band.sort_by(f64::total_cmp);
        let median = band[band.len() / 2].max(1e-30);
        self.estimates.0 += 1;
        if 10.0 * (peak / median).log10() < self.cfg.min_snr_db {
            return;
        }
        self.estimates.1 += 1;
        // Parabolic vertex through the log magnitudes of the peak and its neighbours.
        let (l, c, r) = (mag(best - 1).max(1e-30).ln(), peak.max(1e-30).ln(), mag(best + 1).max(1e-30).ln());
        let den = l - 2.0 * c + r;
        let frac = if den < 0.0 { (0.5 * (l - r) / den).clamp(-0.5, 0.5) } else { 0.0 };
        let f = (best as f64 + frac) * bin_hz;
        // The window's middle, and the drift since the last estimate (a jump of more than
        // the search band is a new carrier, not a drift).
        let mid = self.seen as f64 - 0.5 * (n * self.decim) as f64;
        if let Some((m0, f0)) = self.last
            && mid > m0
            && (f - f0).abs() < self.cfg.search_hz
        {
            let r = (f - f0) / ((mid - m0) / self.fs);
            self.rate_hz_s = 0.7 * self.rate_hz_s + 0.3 * r;
        }
        self.last = Some((mid, f));
    }

    /// The offset at stream sample `at`: the last estimate carried on at its drift rate.
    fn offset_at(&self, at: f64) -> f64 {
        match self.last {
            Some((m, f)) => f + self.rate_hz_s * (at - m) / self.fs,
            None => 0.0,
        }
    }

    /// The chunk mixed by the offset in force at its middle, as `cf32`.
    fn shift(&mut self, c: &IqChunk) -> IqChunk {
        self.offset_hz = self.offset_at(c.first_sample as f64 + 0.5 * c.len() as f64);
        let w = -self.offset_hz / self.fs;
        let mut out = Vec::with_capacity(2 * c.len());
        let mut ph = Complex64::from_polar(1.0, std::f64::consts::TAU * self.out_phase);
        let step = Complex64::from_polar(1.0, std::f64::consts::TAU * w);
        for i in 0..c.len() {
            if i.is_multiple_of(4096) {
                ph = Complex64::from_polar(1.0, std::f64::consts::TAU * (self.out_phase + w * i as f64));
            }
            let (re, im) = c.data.get(i);
            let y = Complex64::new(re as f64, im as f64) * ph;
            out.push(y.re as f32);
            out.push(y.im as f32);
            ph *= step;
        }
        self.out_phase = (self.out_phase + w * c.len() as f64).rem_euclid(1.0);
        IqChunk { first_sample: c.first_sample, clock: c.clock, data: IqData::Cf32(out), flagged: c.flagged.clone() }
    }
}

impl IqSource for CarrierTracker {
    fn clock(&self) -> StreamClock {
        self.inner.clock()
    }

    fn read_chunk(&mut self, chunk: &mut IqChunk) -> Result<bool> {
        if !self.inner.read_chunk(chunk)? {
            return Ok(false);
        }
        // The offset from the samples before this chunk, then this chunk's own part.
        let shifted = self.shift(chunk);
        let raw = std::mem::replace(chunk, shifted);
        self.observe(&raw);
        Ok(true)
    }

    fn take_warnings(&mut self) -> Vec<String> {
        self.inner.take_warnings()
    }

    fn take_notes(&mut self) -> Vec<String> {
        self.inner.take_notes()
    }

    fn progress(&self) -> (u64, Option<u64>) {
        self.inner.progress()
    }
}
