//! The strongest carrier in the captured band, looked at beside the estimators: what a
//! run says when no bearing is confident (a tag on another frequency than `--tag-freq`,
//! a crystal kilohertz off).
//!
//! Every `1/8` s a block of [`BLOCK`] samples is Hann-windowed and transformed (rustfft);
//! each bin keeps its largest power over the run (a pulsed tag is seen in its pulses) and
//! its mean (the noise floor). The strongest line is the bin of largest held power,
//! outside the few bins about 0 Hz where the receiver's DC spike sits, refined by a
//! parabola through the log powers of it and its neighbours; it counts when it stands
//! [`MIN_ABOVE_DB`] above the largest that noise alone would hold: a bin's power is
//! exponential, so the largest of `N·B` held noise powers is about `ln(N·B)` times their
//! mean, `ln(N·B)/ln 2` times the median of the mean powers (12.4 dB for 8192 bins over
//! 20 blocks). An eighth of the samples are
//! transformed, in blocks copied out of the chunks: nothing is allocated after the first.

use crate::iq::{IqChunk, IqData};
use num_complex::Complex32;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Samples per transform.
pub const BLOCK: usize = 8192;

/// A line must stand this far above what noise alone holds at its largest, dB.
pub const MIN_ABOVE_DB: f64 = 6.0;

/// Bins on either side of 0 Hz left out (a HackRF's DC spike and its skirts).
const DC_BINS: usize = 3;

/// A carrier found in the band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Carrier {
    /// Offset from the centre frequency, Hz.
    pub offset_hz: f64,
    /// Its held power above the band's median, dB.
    pub above_median_db: f64,
}

/// The stage: feed it every chunk with [`BandSurvey::process`].
pub struct BandSurvey {
    fft: Arc<dyn Fft<f32>>,
    fs: f64,
    /// Samples between the starts of two blocks.
    every: u64,
    /// Stream index of the next block's first sample.
    next_at: u64,
    buf: Vec<Complex32>,
    filled: usize,
    scratch: Vec<Complex32>,
    window: Vec<f32>,
    hold: Vec<f32>,
    mean: Vec<f64>,
    blocks: u64,
}

impl BandSurvey {
    /// A survey of a stream sampled at `sample_rate_hz`.
    pub fn new(sample_rate_hz: f64) -> Self {
        let fft = FftPlanner::new().plan_fft_forward(BLOCK);
        let scratch = vec![Complex32::default(); fft.get_inplace_scratch_len()];
        let window =
            (0..BLOCK).map(|i| (0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / BLOCK as f64).cos()) as f32).collect();
        BandSurvey {
            fft,
            fs: sample_rate_hz,
            every: ((sample_rate_hz / 8.0) as u64).max(BLOCK as u64),
            next_at: 0,
            buf: vec![Complex32::default(); BLOCK],
            filled: 0,
            scratch,
            window,
            hold: vec![0.0; BLOCK],
            mean: vec![0.0; BLOCK],
            blocks: 0,
        }
    }

    /// Takes the samples of `chunk` that fall in the next blocks.
    pub fn process(&mut self, chunk: &IqChunk) {
        let (start, len) = (chunk.first_sample, chunk.len() as u64);
        let end = start + len;
        loop {
            let want = self.next_at + self.filled as u64;
            if want >= end {
                return;
            }
            if want < start {
                // A block cut by a gap in the stream (dropped samples): start afresh.
                self.filled = 0;
                self.next_at = self.next_at.max(start);
                continue;
            }
            let from = (want - start) as usize;
            let take = (BLOCK - self.filled).min((end - want) as usize);
            copy_samples(&chunk.data, from, &mut self.buf[self.filled..self.filled + take]);
            self.filled += take;
            if self.filled == BLOCK {
                self.transform();
                self.filled = 0;
                self.next_at += self.every;
            }
        }
    }

    fn transform(&mut self) {
        for (x, w) in self.buf.iter_mut().zip(&self.window) {
            *x *= *w;
        }
        self.fft.process_with_scratch(&mut self.buf, &mut self.scratch);
        for (k, x) in self.buf.iter().enumerate() {
            let p = x.norm_sqr();
            self.hold[k] = self.hold[k].max(p);
            self.mean[k] += p as f64;
        }
        self.blocks += 1;
    }

    /// Blocks transformed so far.
    pub fn blocks(&self) -> u64 {
        self.blocks
    }

    /// The strongest line in the band (see the module docs), or `None` when no block has
    /// been seen or nothing stands out.
    pub fn strongest(&self) -> Option<Carrier> {
        if self.blocks == 0 {
            return None;
        }
        let mut floor: Vec<f64> = self.mean.clone();
        floor.sort_by(f64::total_cmp);
        let median = floor[BLOCK / 2] / self.blocks as f64;
        // Bins as offsets: 0 … N/2 − 1 positive, N/2 … N − 1 negative.
        let signed = |k: usize| if k < BLOCK / 2 { k as i64 } else { k as i64 - BLOCK as i64 };
        let (k, p) = self
            .hold
            .iter()
            .enumerate()
            .filter(|(k, _)| signed(*k).unsigned_abs() as usize > DC_BINS)
            .max_by(|a, b| a.1.total_cmp(b.1))?;
        let db = |x: f32| 10.0 * (x.max(1e-30) as f64).log10();
        let above = db(*p) - 10.0 * median.max(1e-30).log10();
        let noise_max_db = 10.0 * ((BLOCK as f64 * self.blocks as f64).ln() / std::f64::consts::LN_2).log10();
        if above.is_nan() || above < noise_max_db + MIN_ABOVE_DB {
            return None;
        }
        let (l, r) = (self.hold[(k + BLOCK - 1) % BLOCK], self.hold[(k + 1) % BLOCK]);
        let (a, b, c) = (db(l), db(*p), db(r));
        let den = a - 2.0 * b + c;
        let frac = if den < 0.0 { (0.5 * (a - c) / den).clamp(-0.5, 0.5) } else { 0.0 };
        Some(Carrier { offset_hz: (signed(k) as f64 + frac) * self.fs / BLOCK as f64, above_median_db: above })
    }
}

/// Samples `from..` of `data` into `out`, at full scale 1.0.
fn copy_samples(data: &IqData, from: usize, out: &mut [Complex32]) {
    let s = data.scale();
    match data {
        IqData::Ci8(v) => {
            for (o, p) in out.iter_mut().zip(v[2 * from..].chunks_exact(2)) {
                *o = Complex32::new(p[0] as f32 * s, p[1] as f32 * s);
            }
        }
        IqData::Ci16(v) => {
            for (o, p) in out.iter_mut().zip(v[2 * from..].chunks_exact(2)) {
                *o = Complex32::new(p[0] as f32 * s, p[1] as f32 * s);
            }
        }
        IqData::Cf32(v) => {
            for (o, p) in out.iter_mut().zip(v[2 * from..].chunks_exact(2)) {
                *o = Complex32::new(p[0], p[1]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iq::{Datatype, StreamClock};

    /// A tone 37.3 kHz above the centre in noise, with a DC spike stronger than it,
    /// chunked unevenly: found to within a tenth of a bin; noise alone gives nothing.
    #[test]
    fn finds_the_strongest_line_not_the_dc_spike() {
        let fs = 2e6;
        let mut s = BandSurvey::new(fs);
        let mut quiet = BandSurvey::new(fs);
        let (mut seed, mut n0) = (12345u64, 0u64);
        let mut noise = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5
        };
        for (i, len) in [70_000usize, 123_457, 300_001, 99_999, 250_000].iter().enumerate() {
            let mut v = Vec::with_capacity(2 * len);
            let mut q = Vec::with_capacity(2 * len);
            for j in 0..*len {
                let t = (n0 + j as u64) as f64 / fs;
                let ph = std::f64::consts::TAU * 37_300.0 * t;
                let (a, b) = (noise() * 0.2, noise() * 0.2);
                v.extend([0.3 + 0.05 * ph.cos() as f32 + a, 0.05 * ph.sin() as f32 + b]);
                q.extend([0.3 + a, b]);
            }
            let mut c = IqChunk::new(Datatype::Cf32Le, StreamClock { start_us: 0, sample_rate_hz: fs });
            c.first_sample = n0;
            c.data = IqData::Cf32(v);
            s.process(&c);
            c.data = IqData::Cf32(q);
            quiet.process(&c);
            n0 += *len as u64 + if i == 2 { 5000 } else { 0 };
        }
        let got = s.strongest().expect("a line");
        assert!((got.offset_hz - 37_300.0).abs() < 0.1 * fs / BLOCK as f64, "{got:?}");
        assert!(s.blocks() >= 3, "{}", s.blocks());
        assert_eq!(quiet.strongest(), None);
        assert_eq!(BandSurvey::new(fs).strongest(), None);
    }
}
