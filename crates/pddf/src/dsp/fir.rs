//! FIR filter design and the frequency-translating FIR decimator.
//!
//! The decimator implements GNU Radio's `freq_xlating_fir_filter`: for output `m` with
//! window start `s = s0 + m·D`,
//! `y[m] = Σ_{j<L} h[j]·x[s+j]·e^{−j2πf(s+j)} = e^{−j2πfs} · Σ_j (h[j]e^{−j2πfj})·x[s+j]`,
//! so the mixer folds into one fixed complex table and the per-output phasor comes from
//! the sample index ([`super::nco`]). Output `m` stands for the window's centre,
//! `s + (L−1)/2`: the filter's delay is accounted for by that time, not by a shift.

use super::kernels::{Dot, Sample, split_table};
use super::nco::PhasorStepper;
use crate::iq::{IqChunk, IqData};
use crate::simd::Level;
use crate::{Error, Result};
use num_complex::{Complex32, Complex64};
use std::f64::consts::{PI, TAU};

/// Tables are zero-padded to a multiple of this many floats (one AVX-512 register).
const PAD: usize = 16;

/// Windowed-sinc (Blackman) low-pass taps, unit gain at DC.
///
/// `cutoff` is the −6 dB frequency in cycles per sample (0 < cutoff < 0.5).
pub fn design_lowpass(num_taps: usize, cutoff: f64) -> Vec<f32> {
    let n = num_taps.max(1);
    let mid = (n - 1) as f64 / 2.0;
    let mut h: Vec<f64> = (0..n)
        .map(|i| {
            let x = i as f64 - mid;
            let sinc = if x.abs() < 1e-12 { 2.0 * cutoff } else { (TAU * cutoff * x).sin() / (PI * x) };
            let w = if n == 1 {
                1.0
            } else {
                let r = i as f64 / (n - 1) as f64;
                0.42 - 0.5 * (TAU * r).cos() + 0.08 * (2.0 * TAU * r).cos()
            };
            sinc * w
        })
        .collect();
    let g: f64 = h.iter().sum();
    h.iter_mut().for_each(|v| *v /= g);
    h.into_iter().map(|v| v as f32).collect()
}

/// Triangular taps of length `2D−1` (a boxcar of `D` convolved with itself), unit DC
/// gain: nulls at every multiple of `1/D` cycles/sample, so a decimator by `D` using them
/// sends nothing from those frequencies onto DC.
pub fn triangular_taps(d: usize) -> Vec<f32> {
    let d = d.max(1);
    let len = 2 * d - 1;
    let mut h: Vec<f64> = (0..len).map(|i| (d - (i as i64 - (d as i64 - 1)).unsigned_abs() as usize) as f64).collect();
    let g: f64 = h.iter().sum();
    h.iter_mut().for_each(|v| *v /= g);
    h.into_iter().map(|v| v as f32).collect()
}

/// Complex frequency response `Σ h[j] e^{−j2πfj}` of real taps at `f` cycles/sample,
/// with the linear-phase delay `(L−1)/2` removed (so it is real for symmetric taps).
pub fn response(h: &[f32], f: f64) -> Complex64 {
    let mid = (h.len() as f64 - 1.0) / 2.0;
    h.iter().enumerate().map(|(j, &v)| Complex64::from_polar(v as f64, -TAU * f * (j as f64 - mid))).sum()
}

/// Frequency-translating FIR decimator: moves `freq` (cycles/sample) to 0 Hz, low-pass
/// filters with real taps `h`, keeps every `D`-th output (see the module docs).
#[derive(Debug, Clone)]
pub struct FreqXlatingFirDecimator {
    taps_len: usize,
    decim: usize,
    /// The split complex table, zero-padded to [`PAD`] floats so windows with room after
    /// them run without a scalar tail.
    tre: Vec<f32>,
    tim: Vec<f32>,
    /// With `freq == 0` the taps alone, duplicated (`[h0, h0, h1, h1, …]`, padded): half
    /// the work of the complex table.
    h2: Option<Vec<f32>>,
    /// Padded table length, floats.
    padded: usize,
    /// Working buffers, reused between calls (no content carries over).
    scratch: Vec<f32>,
    /// Kernel outputs of the batched windows (reused).
    dots: Vec<Dot>,
    rdots: Vec<(f32, f32)>,
    phasors: Vec<Complex64>,
    /// `Σ_j h[j]e^{−j2πfj}`: what a DC offset contributes to every output.
    table_sum: Complex64,
    /// Outputs averaged into the DC estimate (0 = no DC removal).
    dc_len: u64,
    /// The mixer's phasor at each output (a memo of a pure function of the index).
    phasor: PhasorStepper,
    /// What the stream has taught it so far: forgotten by [`FreqXlatingFirDecimator::reset`].
    st: FirState,
    /// The batch kernels, chosen when the decimator is built.
    simd: Level,
}

/// A [`FreqXlatingFirDecimator`]'s state: where the stream is, the samples kept for the
/// next windows, the DC estimate.
#[derive(Debug, Clone, Default)]
struct FirState {
    /// Stream index of the next output's window start.
    next_start: u64,
    /// f32 copy of samples `[hist_first, …)` not yet fully used.
    hist: Vec<f32>,
    hist_first: u64,
    /// Outputs produced, and the stream index of the first output's window start.
    produced: u64,
    start0: u64,
    dc: Complex64,
    dc_count: u64,
}

impl FirState {
    /// A stream whose first output's window starts at `start`.
    fn at(start: u64) -> FirState {
        FirState { next_start: start, hist_first: start, start0: start, ..Default::default() }
    }
}

impl FreqXlatingFirDecimator {
    /// A decimator by `decim` with taps `h`, shifting `freq` cycles/sample to 0.
    pub fn new(h: &[f32], decim: usize, freq: f64) -> Result<Self> {
        if h.is_empty() || decim == 0 {
            return Err(Error::config("FIR decimator needs at least one tap and a decimation ≥ 1"));
        }
        if !freq.is_finite() || freq.abs() >= 0.5 {
            return Err(Error::config(format!("frequency {freq} cycles/sample is outside (−0.5, 0.5)")));
        }
        let table: Vec<Complex64> =
            h.iter().enumerate().map(|(j, &v)| Complex64::from_polar(v as f64, -TAU * freq * j as f64)).collect();
        let table_sum: Complex64 = table.iter().sum();
        let (mut tre, mut tim) = split_table(&table);
        let padded = (2 * h.len()).div_ceil(PAD) * PAD;
        tre.resize(padded, 0.0);
        tim.resize(padded, 0.0);
        let h2 = (freq == 0.0).then(|| {
            let mut v: Vec<f32> = h.iter().flat_map(|&t| [t, t]).collect();
            v.resize(padded, 0.0);
            v
        });
        Ok(FreqXlatingFirDecimator {
            taps_len: h.len(),
            decim,
            tre,
            tim,
            h2,
            padded,
            scratch: Vec::new(),
            dots: Vec::new(),
            rdots: Vec::new(),
            phasors: Vec::new(),
            table_sum,
            dc_len: 0,
            st: FirState::at(0),
            phasor: PhasorStepper::new(freq, decim as i64),
            simd: Level::detect(),
        })
    }

    /// Removes the input's DC offset (the HackRF's spike), estimated as the running mean
    /// of the input over the last `outputs` output windows. Use it only when the shifted
    /// frequency is well away from 0 Hz.
    pub fn with_dc_removal(mut self, outputs: u64) -> Self {
        self.dc_len = outputs;
        self
    }

    /// Decimation factor.
    pub fn decimation(&self) -> usize {
        self.decim
    }

    /// Number of taps.
    pub fn taps_len(&self) -> usize {
        self.taps_len
    }

    /// Stream position (input samples, fractional) that output `m` stands for.
    pub fn center_of(&self, m: u64) -> f64 {
        self.st.start0 as f64 + (m * self.decim as u64) as f64 + (self.taps_len as f64 - 1.0) / 2.0
    }

    /// Outputs produced so far.
    pub fn produced(&self) -> u64 {
        self.st.produced
    }

    /// Forgets everything the stream taught it — the history and the DC estimate — so
    /// that it runs on as a new decimator would; the next output's window starts at
    /// `start`.
    pub fn reset(&mut self, start: u64) {
        // The history's storage is kept (its content is not).
        let mut hist = std::mem::take(&mut self.st.hist);
        hist.clear();
        self.st = FirState { hist, ..FirState::at(start) };
    }

    /// Finishes the output whose window starts at `next_start`, from its dot product
    /// `acc` and its window's plain sum `mean` (both at full scale): DC removal, the
    /// mixer phasor, and the step to the next window.
    #[inline]
    fn emit(&mut self, mut acc: Complex64, mean: Complex64, out: &mut Vec<Complex32>) {
        let s = self.st.next_start;
        if self.dc_len > 0 {
            self.st.dc_count += 1;
            let w = 1.0 / self.st.dc_count.min(self.dc_len) as f64;
            self.st.dc += (mean / self.taps_len as f64 - self.st.dc) * w;
            acc -= self.st.dc * self.table_sum;
        }
        let p = self.phasor.at(s as i64);
        let y = acc * p;
        out.push(Complex32::new(y.re as f32, y.im as f32));
        self.st.produced += 1;
        self.st.next_start += self.decim as u64;
    }

    /// One window's dot product and plain sum (unscaled): the real-tap kernel when nothing
    /// is mixed and no DC is removed (the sum is then not needed), else the complex table.
    fn dot<T: Sample>(&self, w: &[T]) -> (Complex64, Complex64) {
        if let (Some(h2), 0) = (&self.h2, self.dc_len) {
            let (re, im) = T::rdot(w, h2);
            (Complex64::new(re as f64, im as f64), Complex64::new(0.0, 0.0))
        } else {
            let d = T::cdot(w, &self.tre, &self.tim);
            (Complex64::new(d.re as f64, d.im as f64), Complex64::new(d.sum_i as f64, d.sum_q as f64))
        }
    }

    /// The output whose window starts at `next_start`, alone (`x` holds the samples from
    /// stream index `first`; the window may begin in the history).
    fn single<T: Sample>(&mut self, first: u64, x: &[T], scale: f32, out: &mut Vec<Complex32>) {
        let l = self.taps_len as u64;
        let s = self.st.next_start;
        // The dot product at full scale.
        let (acc, mean) = if s >= first {
            let a = 2 * (s - first) as usize;
            // The padded table where the chunk has room after the window.
            // (Not with DC removal: the window's plain sums must not see the padding.)
            let w = if a + self.padded <= x.len() && self.dc_len == 0 {
                &x[a..a + self.padded]
            } else {
                &x[a..a + 2 * l as usize]
            };
            let (acc, mean) = self.dot(w);
            (acc * scale as f64, mean * scale as f64)
        } else {
            // The window straddles the chunk boundary: assemble it in f32.
            self.scratch.clear();
            let h0 = 2 * (s - self.st.hist_first) as usize;
            self.scratch.extend_from_slice(&self.st.hist[h0.min(self.st.hist.len())..]);
            let need = 2 * (s + l - first) as usize;
            self.scratch.extend(x[..need].iter().map(|v| v.to_f32() * scale));
            self.dot(&self.scratch)
        };
        self.emit(acc, mean, out);
    }

    /// [`Self::emit`] for a run of consecutive outputs without DC removal, with the
    /// stream position and counters kept in locals for the whole run.
    fn emit_all(&mut self, dots: impl ExactSizeIterator<Item = (f32, f32)>, scale: f32, out: &mut Vec<Complex32>) {
        let count = dots.len();
        let mut ph = std::mem::take(&mut self.phasors);
        ph.resize(count, Complex64::new(0.0, 0.0));
        self.phasor.fill(self.st.next_start as i64, &mut ph);
        let scale = scale as f64;
        out.extend(dots.zip(&ph).map(|((re, im), p)| {
            let y = Complex64::new(re as f64, im as f64) * (p * scale);
            Complex32::new(y.re as f32, y.im as f32)
        }));
        self.phasors = ph;
        self.st.next_start += (count * self.decim) as u64;
        self.st.produced += count as u64;
    }

    /// Processes a chunk of the stream, appending outputs to `out`.
    pub fn process(&mut self, chunk: &IqChunk, out: &mut Vec<Complex32>) {
        let s = chunk.data.scale();
        match &chunk.data {
            IqData::Ci8(v) => self.process_native(chunk.first_sample, v, s, out),
            IqData::Ci16(v) => self.process_native(chunk.first_sample, v, s, out),
            IqData::Cf32(v) => self.process_native(chunk.first_sample, v, s, out),
        }
    }

    /// Processes interleaved samples `x` whose first sample has stream index `first`.
    /// Chunks must be contiguous; outputs are scaled by `scale`.
    pub fn process_native<T: Sample>(&mut self, first: u64, x: &[T], scale: f32, out: &mut Vec<Complex32>) {
        let len = (x.len() / 2) as u64;
        let end = first + len;
        let l = self.taps_len as u64;
        if self.st.hist.is_empty() {
            self.st.hist_first = first;
        }
        // Windows that straddle the previous chunk, one by one; then every window inside
        // the chunk with room for the padded table after it, in one kernel call.
        while self.st.next_start < first && self.st.next_start + l <= end {
            self.single(first, x, scale, out);
        }
        if self.st.next_start >= first {
            let a0 = 2 * (self.st.next_start - first) as usize;
            if a0 + self.padded <= x.len() {
                let step = 2 * self.decim;
                let count = (x.len() - a0 - self.padded) / step + 1;
                if let (Some(h2), 0) = (&self.h2, self.dc_len) {
                    let mut dots = std::mem::take(&mut self.rdots);
                    dots.resize(count, (0.0, 0.0));
                    T::rdot_many(self.simd, &x[a0..], h2, step, &mut dots);
                    self.emit_all(dots.iter().copied(), scale, out);
                    self.rdots = dots;
                } else {
                    let mut dots = std::mem::take(&mut self.dots);
                    dots.resize(count, Dot::default());
                    // The window's plain sums (the DC estimate) must not see the padding.
                    let w = if self.dc_len > 0 { 2 * self.taps_len } else { self.padded };
                    T::cdot_many(self.simd, &x[a0..], &self.tre[..w], &self.tim[..w], step, &mut dots);
                    if self.dc_len > 0 {
                        for d in &dots {
                            let acc = Complex64::new(d.re as f64, d.im as f64) * scale as f64;
                            self.emit(acc, Complex64::new(d.sum_i as f64, d.sum_q as f64) * scale as f64, out);
                        }
                    } else {
                        self.emit_all(dots.iter().map(|d| (d.re, d.im)), scale, out);
                    }
                    self.dots = dots;
                }
            }
        }
        // The rest (the chunk's last windows) one by one.
        while self.st.next_start + l <= end {
            self.single(first, x, scale, out);
        }
        // Keep what the next window needs, as f32 at full scale.
        let keep_from = self.st.next_start.max(self.st.hist_first);
        let mut new_hist = std::mem::take(&mut self.scratch);
        new_hist.clear();
        if keep_from < end {
            if keep_from < first {
                let h0 = 2 * (keep_from - self.st.hist_first) as usize;
                new_hist.extend_from_slice(&self.st.hist[h0.min(self.st.hist.len())..]);
                new_hist.extend(x.iter().map(|v| v.to_f32() * scale));
            } else {
                let a = 2 * (keep_from - first) as usize;
                new_hist.extend(x[a..].iter().map(|v| v.to_f32() * scale));
            }
            self.st.hist_first = keep_from;
        } else {
            self.st.hist_first = end;
        }
        self.scratch = std::mem::replace(&mut self.st.hist, new_hist);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dsp::nco::mixer_phasor;
    use crate::iq::StreamClock;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn lowpass_has_unit_dc_and_rejects_stopband() {
        let h = design_lowpass(101, 0.1);
        assert!((response(&h, 0.0).re - 1.0).abs() < 1e-6);
        assert!(response(&h, 0.2).norm() < 1e-3);
        let t = triangular_taps(8);
        assert_eq!(t.len(), 15);
        assert!(response(&t, 1.0 / 8.0).norm() < 1e-6);
    }

    /// Naive reference: mix every sample, filter, decimate.
    fn naive(x: &[f32], h: &[f32], d: usize, f: f64) -> Vec<Complex64> {
        let n = x.len() / 2;
        let mixed: Vec<Complex64> =
            (0..n).map(|i| Complex64::new(x[2 * i] as f64, x[2 * i + 1] as f64) * mixer_phasor(f, i as i64)).collect();
        let mut out = vec![];
        let mut s = 0;
        while s + h.len() <= n {
            out.push((0..h.len()).map(|j| mixed[s + j] * h[j] as f64).sum());
            s += d;
        }
        out
    }

    #[test]
    fn matches_naive_and_any_chunking() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let x: Vec<f32> = (0..2 * 1000).map(|_| rng.random_range(-1.0..1.0)).collect();
        let x8: Vec<i8> = (0..2 * 1000).map(|_| rng.random_range(-128..=127) as i8).collect();
        let x8f: Vec<f32> = x8.iter().map(|&v| v as f32 / 128.0).collect();
        let clock = StreamClock { start_us: 0, sample_rate_hz: 1.0 };
        // Complex (mixing) and real (no mixing) tables, long and short filters, f32 and ci8.
        for (taps, decim, freq) in [(37, 5, 0.137), (37, 5, 0.0), (19, 10, -0.21), (241, 4, 0.0)] {
            let h = design_lowpass(taps, 0.05);
            for (data, xf) in [(IqData::Cf32(x.clone()), &x), (IqData::Ci8(x8.clone()), &x8f)] {
                let want = naive(xf, &h, decim, freq);
                for chunk in [1000usize, 7, 1, 64, 333] {
                    let mut dec = FreqXlatingFirDecimator::new(&h, decim, freq).unwrap();
                    let mut out = vec![];
                    let mut rest = IqChunk { first_sample: 0, clock, data: data.clone(), flagged: vec![] };
                    while !rest.is_empty() {
                        let (a, b) = rest.split(chunk);
                        dec.process(&a, &mut out);
                        rest = b;
                    }
                    let what = format!("{taps} taps, freq {freq}, chunk {chunk}");
                    assert_eq!(out.len(), want.len(), "{what}");
                    for (a, b) in out.iter().zip(&want) {
                        assert!((Complex64::new(a.re as f64, a.im as f64) - b).norm() < 1e-4, "{what}");
                    }
                }
            }
        }
    }

    #[test]
    fn dc_removal_takes_out_a_constant_and_ignores_chunking() {
        // A DC offset plus a tone at the shifted frequency: the output keeps the tone only.
        let f = 0.1;
        let n = 4000;
        let x: Vec<f32> = (0..n)
            .flat_map(|i| {
                let p = mixer_phasor(-f, i as i64);
                [0.3 + 0.5 * p.re as f32, -0.2 + 0.5 * p.im as f32]
            })
            .collect();
        let h = triangular_taps(8);
        let clock = StreamClock { start_us: 0, sample_rate_hz: 1.0 };
        let mut outs = vec![];
        for chunk in [4000usize, 13, 256] {
            let mut dec = FreqXlatingFirDecimator::new(&h, 8, f).unwrap().with_dc_removal(64);
            let mut out = vec![];
            let mut rest = IqChunk { first_sample: 0, clock, data: IqData::Cf32(x.clone()), flagged: vec![] };
            while !rest.is_empty() {
                let (a, b) = rest.split(chunk);
                dec.process(&a, &mut out);
                rest = b;
            }
            // After the estimate settles, the output is the tone moved to 0 Hz: 0.5.
            for y in &out[200..] {
                assert!((y.re - 0.5).abs() < 0.02 && y.im.abs() < 0.02, "chunk {chunk}: {y}");
            }
            outs.push(out);
        }
        for o in &outs[1..] {
            for (a, b) in o.iter().zip(&outs[0]) {
                assert!((a - b).norm() < 1e-5);
            }
        }
    }

    /// After a reset the decimator gives what a new one started there gives, its DC
    /// estimate included (it used to keep the old stream's).
    #[test]
    fn reset_forgets_the_dc_estimate_too() {
        let h = triangular_taps(8);
        let clock = StreamClock { start_us: 0, sample_rate_hz: 1.0 };
        let mk = |off: f32, first: u64| {
            let x: Vec<f32> = (0..2000).flat_map(|i| [off + 0.01 * (i % 7) as f32, -off]).collect();
            IqChunk { first_sample: first, clock, data: IqData::Cf32(x), flagged: vec![] }
        };
        let mut used = FreqXlatingFirDecimator::new(&h, 8, 0.1).unwrap().with_dc_removal(64);
        let mut junk = vec![];
        used.process(&mk(0.9, 0), &mut junk);
        used.reset(10_000);
        let mut fresh = FreqXlatingFirDecimator::new(&h, 8, 0.1).unwrap().with_dc_removal(64);
        fresh.reset(10_000);
        let (mut a, mut b) = (vec![], vec![]);
        used.process(&mk(-0.3, 10_000), &mut a);
        fresh.process(&mk(-0.3, 10_000), &mut b);
        assert_eq!(a.len(), b.len());
        assert!(!a.is_empty());
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).norm() < 1e-6, "{x} {y}");
        }
    }
}
