//! Per-dwell integration of the tag's channel.
//!
//! Input: IQ chunks at `Fs`. Output: one [`DwellSum`] per complete dwell (rate
//! `Fs/N`). For dwell `d` starting at sample `n_d = d·N − offset`, with guard `g` and the
//! used samples split at the middle into halves `H1`, `H2`:
//! `h_i = Σ_{n∈H_i} (x[n] − c)·e^{−j2πf n}`, with `f = (f_tag − f_c)/Fs` and `c` the
//! running DC estimate. Because the tag's carrier is constant over a dwell, `h1 + h2` is
//! the matched-filter output for that antenna and `h1 − h2` holds only noise — the
//! noise-floor estimate that multipath and pulsing cannot fool.
//! The mixer is `e^{−j2πf n_d} · T[n − n_d]` with a fixed table `T`, so the inner loop is
//! one vector dot product ([`crate::dsp::kernels`]).

use crate::array::ArrayConfig;
use crate::dsp::kernels::{Dot, Sample, split_table};
use crate::dsp::nco::PhasorStepper;
use crate::iq::{IqChunk, IqData};
use crate::{Error, Result};
use num_complex::Complex64;
use std::f64::consts::TAU;

/// The integrated channel of one dwell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DwellSum {
    /// Dwell index `d = floor((n + offset)/N)`.
    pub dwell: u64,
    /// Antenna connected.
    pub antenna: usize,
    /// Stream position (samples) of the centre of the used samples.
    pub center: f64,
    /// Sum over the first half of the used samples, full scale, mixed to 0 Hz.
    pub h1: Complex64,
    /// Sum over the second half.
    pub h2: Complex64,
    /// Samples in the first half.
    pub n1: u32,
    /// Samples in the second half.
    pub n2: u32,
    /// True when the dwell overlaps NaN/infinite input that was zeroed.
    pub flagged: bool,
}

impl DwellSum {
    /// The whole dwell's sum `h1 + h2`.
    pub fn z(&self) -> Complex64 {
        self.h1 + self.h2
    }
}

/// Integrates each dwell of the tag's channel (see the module docs).
#[derive(Debug, Clone)]
pub struct DwellIntegrator {
    array: ArrayConfig,
    guard: u64,
    half1: u64,
    tre: Vec<f32>,
    tim: Vec<f32>,
    /// `Σ T` over each half (for the DC correction).
    table_sum: [Complex64; 2],
    dc_enabled: bool,
    dc_len: u64,
    /// The mixer's phasor at each dwell (a memo of a pure function of the sample index,
    /// so not state a stream teaches).
    phasor: PhasorStepper,
    /// What the stream has taught it so far: forgotten by [`DwellIntegrator::reset`].
    st: DwellState,
}

/// A [`DwellIntegrator`]'s state: the DC estimate and the dwell in progress.
#[derive(Debug, Clone, Default)]
struct DwellState {
    dc: Complex64,
    dc_count: u64,
    /// The dwell in progress, its two halves' sums, and whether a flagged sample fell in it.
    cur: u64,
    acc: [Dot; 2],
    acc_flag: bool,
    started: bool,
}

impl DwellIntegrator {
    /// A channelizer for `array` at sample rate `fs`, moving `offset_hz` (tag − centre) to
    /// 0 Hz and skipping `guard` samples at the start of every dwell.
    pub fn new(array: &ArrayConfig, fs: f64, offset_hz: f64, guard: u64) -> Result<Self> {
        array.validate()?;
        let n = array.dwell_samples;
        if guard.saturating_add(2) > n {
            return Err(Error::config(format!("guard of {guard} samples leaves nothing of a {n}-sample dwell")));
        }
        let freq = offset_hz / fs;
        if !freq.is_finite() || freq.abs() >= 0.5 {
            return Err(Error::config(format!("tag offset {offset_hz} Hz is outside the band ±{} Hz", fs / 2.0)));
        }
        let table: Vec<Complex64> = (0..n).map(|m| Complex64::from_polar(1.0, -TAU * freq * m as f64)).collect();
        let (tre, tim) = split_table(&table);
        let used = n - guard;
        let half1 = used / 2;
        let s1: Complex64 = table[guard as usize..(guard + half1) as usize].iter().sum();
        let s2: Complex64 = table[(guard + half1) as usize..].iter().sum();
        let dwell_rate = fs / n as f64;
        // Separating the DC offset from the tag needs the tag well away from 0 Hz.
        let dc_enabled = offset_hz.abs() > 2.0 * dwell_rate;
        let dc_len = ((0.05 * dwell_rate) as u64).max(64);
        Ok(DwellIntegrator {
            array: array.clone(),
            guard,
            half1,
            tre,
            tim,
            table_sum: [s1, s2],
            dc_enabled,
            dc_len,
            phasor: PhasorStepper::new(freq, n as i64),
            st: DwellState::default(),
        })
    }

    /// Whether the DC offset is removed (off when the tag is within two dwell rates of
    /// the centre frequency, where the two cannot be told apart).
    pub fn dc_removal(&self) -> bool {
        self.dc_enabled
    }

    /// The array configuration.
    pub fn array(&self) -> &ArrayConfig {
        &self.array
    }

    /// Forgets all history.
    pub fn reset(&mut self) {
        self.st = DwellState::default();
    }

    /// Processes a chunk, appending every dwell it completes to `out`.
    pub fn process(&mut self, chunk: &IqChunk, out: &mut Vec<DwellSum>) {
        let s = chunk.data.scale();
        match &chunk.data {
            IqData::Ci8(v) => self.process_native(chunk.first_sample, v, s, &chunk.flagged, out),
            IqData::Ci16(v) => self.process_native(chunk.first_sample, v, s, &chunk.flagged, out),
            IqData::Cf32(v) => self.process_native(chunk.first_sample, v, s, &chunk.flagged, out),
        }
    }

    fn process_native<T: Sample>(
        &mut self,
        first: u64,
        x: &[T],
        scale: f32,
        flagged: &[(u64, u64)],
        out: &mut Vec<DwellSum>,
    ) {
        let n_dw = self.array.dwell_samples;
        let end = first + (x.len() / 2) as u64;
        if !self.st.started {
            // Begin at the first dwell that starts at or after this chunk's first sample.
            let d0 = self.array.dwell_of(first);
            self.st.cur = if self.array.dwell_start(d0) >= first as i64 { d0 } else { d0 + 1 };
            self.st.acc = [Dot::default(); 2];
            self.st.acc_flag = false;
            self.st.started = true;
        }
        loop {
            let nd = self.array.dwell_start(self.st.cur);
            let seg = [
                (nd + self.guard as i64, nd + (self.guard + self.half1) as i64),
                (nd + (self.guard + self.half1) as i64, nd + n_dw as i64),
            ];
            for (h, &(a, b)) in seg.iter().enumerate() {
                let lo = a.max(first as i64);
                let hi = b.min(end as i64);
                if lo < hi {
                    let xa = 2 * (lo - first as i64) as usize;
                    let xb = 2 * (hi - first as i64) as usize;
                    let ta = 2 * (lo - nd) as usize;
                    let tb = 2 * (hi - nd) as usize;
                    let d = T::cdot(&x[xa..xb], &self.tre[ta..tb], &self.tim[ta..tb]);
                    let acc = &mut self.st.acc[h];
                    acc.re += d.re;
                    acc.im += d.im;
                    acc.sum_i += d.sum_i;
                    acc.sum_q += d.sum_q;
                }
            }
            let (ua, ub) = (seg[0].0, seg[1].1);
            if flagged.iter().any(|&(fa, fb)| (fa as i64) < ub.min(end as i64) && (fb as i64) > ua.max(first as i64)) {
                self.st.acc_flag = true;
            }
            if ub as u64 > end {
                break; // the dwell goes on in the next chunk
            }
            out.push(self.finish(nd, scale));
            self.st.cur += 1;
        }
    }

    fn finish(&mut self, nd: i64, scale: f32) -> DwellSum {
        let s = scale as f64;
        let n1 = self.half1;
        let n2 = self.array.dwell_samples - self.guard - self.half1;
        let raw = Complex64::new(
            (self.st.acc[0].sum_i + self.st.acc[1].sum_i) as f64 * s,
            (self.st.acc[0].sum_q + self.st.acc[1].sum_q) as f64 * s,
        ) / (n1 + n2) as f64;
        if self.dc_enabled && !self.st.acc_flag {
            // Running mean, then an exponential average over ~50 ms of dwells.
            self.st.dc_count += 1;
            let w = 1.0 / self.st.dc_count.min(self.dc_len) as f64;
            self.st.dc += (raw - self.st.dc) * w;
        }
        let p = self.phasor.at(nd);
        let mut h = [0usize, 1].map(|i| Complex64::new(self.st.acc[i].re as f64, self.st.acc[i].im as f64) * s);
        if self.dc_enabled {
            for (hi, ts) in h.iter_mut().zip(self.table_sum) {
                *hi -= self.st.dc * ts;
            }
        }
        let d = DwellSum {
            dwell: self.st.cur,
            antenna: self.array.antenna_of_dwell(self.st.cur),
            center: nd as f64 + (self.guard + self.array.dwell_samples - 1) as f64 / 2.0,
            h1: h[0] * p,
            h2: h[1] * p,
            n1: n1 as u32,
            n2: n2 as u32,
            flagged: self.st.acc_flag,
        };
        self.st.acc = [Dot::default(); 2];
        self.st.acc_flag = false;
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dsp::nco::mixer_phasor;
    use crate::iq::StreamClock;

    /// Naive reference: mix each sample and add up each half of each dwell.
    fn naive(x: &[f32], a: &ArrayConfig, f: f64, g: u64) -> Vec<(u64, Complex64, Complex64)> {
        let n = (x.len() / 2) as i64;
        let mut out = vec![];
        let mut d = a.dwell_of(0);
        if a.dwell_start(d) < 0 {
            d += 1;
        }
        let used = a.dwell_samples - g;
        loop {
            let nd = a.dwell_start(d);
            if nd + a.dwell_samples as i64 > n {
                break;
            }
            let mut h = [Complex64::new(0.0, 0.0); 2];
            for m in g..a.dwell_samples {
                let i = (nd + m as i64) as usize;
                let v = Complex64::new(x[2 * i] as f64, x[2 * i + 1] as f64) * mixer_phasor(f, i as i64);
                h[if m - g < used / 2 { 0 } else { 1 }] += v;
            }
            out.push((d, h[0], h[1]));
            d += 1;
        }
        out
    }

    #[test]
    fn matches_naive_for_any_chunking() {
        let a = ArrayConfig { antennas: 4, radius_m: 0.3, dwell_samples: 37, switch_offset_samples: 11 };
        let x: Vec<f32> = (0..2 * 2000).map(|i| ((i * 7919) % 211) as f32 / 100.0 - 1.0).collect();
        let want = naive(&x, &a, 0.0123, 3);
        let clock = StreamClock { start_us: 0, sample_rate_hz: 1e6 };
        for chunk in [2000usize, 1, 13, 37, 500] {
            // Offset 12.3 kHz at 1 MS/s is within 2 dwell rates: no DC removal, pure mixing.
            let mut di = DwellIntegrator::new(&a, 1e6, 12_300.0, 3).unwrap();
            assert!(!di.dc_removal());
            let mut out = vec![];
            let mut rest = IqChunk { first_sample: 0, clock, data: IqData::Cf32(x.clone()), flagged: vec![] };
            while !rest.is_empty() {
                let (c, r) = rest.split(chunk);
                di.process(&c, &mut out);
                rest = r;
            }
            assert_eq!(out.len(), want.len(), "chunk {chunk}");
            for (o, (d, h1, h2)) in out.iter().zip(&want) {
                assert_eq!(o.dwell, *d);
                assert_eq!(o.antenna, (*d % 4) as usize);
                assert!((o.h1 - h1).norm() < 1e-3 && (o.h2 - h2).norm() < 1e-3, "chunk {chunk} dwell {d}");
            }
        }
    }

    #[test]
    fn removes_dc_offset() {
        let a = ArrayConfig { antennas: 4, radius_m: 0.3, dwell_samples: 100, switch_offset_samples: 0 };
        // Pure DC, tag far away: the dwell sums should go to ~0 once the estimate settles.
        let x: Vec<f32> = (0..2 * 100_000).map(|i| if i % 2 == 0 { 0.3 } else { -0.2 }).collect();
        let clock = StreamClock { start_us: 0, sample_rate_hz: 1e6 };
        let mut di = DwellIntegrator::new(&a, 1e6, 123_456.0, 0).unwrap();
        assert!(di.dc_removal());
        let mut out = vec![];
        di.process(&IqChunk { first_sample: 0, clock, data: IqData::Cf32(x), flagged: vec![] }, &mut out);
        let last = out.last().unwrap();
        assert!(last.z().norm() < 1e-3, "{}", last.z());
        // Flagged input marks the dwells it touches.
        let mut di = DwellIntegrator::new(&a, 1e6, 123_456.0, 0).unwrap();
        let mut out = vec![];
        let c = IqChunk { first_sample: 0, clock, data: IqData::Cf32(vec![0.0; 2000]), flagged: vec![(250, 260)] };
        di.process(&c, &mut out);
        let f: Vec<u64> = out.iter().filter(|d| d.flagged).map(|d| d.dwell).collect();
        assert_eq!(f, vec![2]);
    }
}
