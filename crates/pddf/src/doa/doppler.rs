//! The paper's pseudo-Doppler chain (section III-B), with every delay accounted for.
//!
//! IQ at `Fs` → frequency-translating FIR decimator (tag to 0 Hz; triangular taps to
//! `≈6(M+1.5)·f_r`, then a Blackman low-pass passing `(M+1.5)·f_r` and stopping its
//! aliases, to `≈2.5×` that) →
//! quadrature demodulator `s[m] = arg(y[m]·y*[m−1])`, summed back to phase → band-pass
//! at `f_r` (0 dB, 0° at `f_r`) → DFT of each block at exactly `f_r` against a reference
//! computed from the sample index. (Taking the DFT of the summed demodulator output
//! rather than of the demodulator output itself keeps the high-passed FM noise at the
//! block edges out of the estimate.)
//!
//! The identity: antenna `k(n)` gives the phase staircase `p(n) = κcos(α − β_{k(n)})`,
//! whose fundamental at `ν = 1/(MN)` cycles/sample is
//! `c₁ = (κ·S_N/2N)·e^{−j(α + 2πν·c₀)}`, `S_N = sin(πνN)/sin(πν)`,
//! `c₀ = (N−1)/2 − offset` (the centre of antenna 0's dwell). The summed demodulator
//! output at `t_m` (the input-sample time of output `m`, filter delays included) is
//! `p(t_m)` plus a constant, so with `X = Σ_m (b[m] − b̄)·e^{−j2πν t_m}` over whole
//! rotations: `α = −2πν·c₀ − arg X`. The band-pass has unit response at `f_r`, so it
//! adds no phase; its group delay only delays the envelope, which the timestamps remove.
//!
//! Confidence: the block's demodulated samples are fit with a tone at `f_r`; the
//! residual (a steady envelope and phase leave none — the paper's future-work idea made
//! quantitative) against the tone amplitude the geometry predicts gives the bearing's σ.

use super::confidence::confidence_from_sigma;
use super::{BearingEstimate, BearingEstimator};
use crate::angle::wrap_2pi;
use crate::dsp::fir::{response, triangular_taps};
use crate::dsp::{Biquad, FreqXlatingFirDecimator, design_lowpass};
use crate::iq::{IqChunk, Recording, StreamClock};
use crate::{Error, Result};
use num_complex::{Complex32, Complex64};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::f64::consts::{PI, TAU};
use std::sync::mpsc::{Receiver, SyncSender, channel, sync_channel};

/// Settings of the Doppler chain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DopplerConfig {
    /// Target bearing rate, Hz.
    pub rate_hz: f64,
    /// Block per bearing, seconds, rounded to whole rotations (default: the hop, ≥ 1 rotation).
    pub integration_s: Option<f64>,
    /// Band-pass −3 dB bandwidth, Hz (default: one DFT bin, `1/T_block`).
    pub bandpass_hz: Option<f64>,
    /// Run the chain after stage 1 on a second thread when there is a second core.
    pub threaded: bool,
}

impl Default for DopplerConfig {
    fn default() -> Self {
        DopplerConfig { rate_hz: 330.0, integration_s: None, bandpass_hz: None, threaded: true }
    }
}

/// Decimations `(D₁, D₂)` near the targets `t1`, `t_tot` with `D₁D₂` dividing the rotation
/// `MN` where a divisor comes close, so every rotation spans a whole number of outputs
/// and the DFT over whole rotations nulls the DC and every harmonic of `f_r`.
pub fn decimations(rotation: u64, t1: f64, t_tot: f64) -> (usize, usize) {
    let t_tot = t_tot.max(1.0);
    let divisors = |n: u64| -> Vec<u64> { (1..=n).filter(|d| n.is_multiple_of(*d)).collect() };
    let best = divisors(rotation).into_iter().filter(|&d| d as f64 <= t_tot).max().unwrap_or(1);
    if (best as f64) < 0.5 * t_tot {
        // No divisor near: plain decimations (the DFT then leaks a little).
        let d1 = (t1.floor() as usize).max(1);
        return (d1, ((t_tot / d1 as f64).floor() as usize).max(1));
    }
    let d1 = divisors(best).into_iter().filter(|&d| d as f64 <= t1.max(1.0)).max().unwrap_or(1);
    (d1 as usize, (best / d1) as usize)
}

/// The paper's chain (see the module docs). Stage 1 (the decimator that reads the raw
/// samples, most of the work at short dwells) runs on the caller's thread; the rest of
/// the chain on a second thread when the machine has one, a chunk behind (the same
/// bearings, in the same order, as on one thread).
pub struct DopplerEstimator {
    clock: StreamClock,
    stage1: FreqXlatingFirDecimator,
    buf1: Vec<Complex32>,
    back: BackEnd,
    d2: usize,
    d_tot: f64,
    block: usize,
    hop: usize,
}

/// Where the chain after stage 1 runs.
enum BackEnd {
    Here(Box<Back>),
    Thread {
        jobs: SyncSender<Option<(Vec<Complex32>, bool)>>,
        results: Receiver<Vec<BearingEstimate>>,
        spare: Receiver<Vec<Complex32>>,
    },
}

/// Stage 2, the demodulator, the band-pass and the DFT.
struct Back {
    clock: StreamClock,
    d1: usize,
    taps1: usize,
    stage2: FreqXlatingFirDecimator,
    bpf: Biquad,
    nu: f64,
    c0: f64,
    block: usize,
    hop: usize,
    bpf_delay: f64,
    tone_amp: f64,
    per_rot: f64,
    prev: Option<Complex32>,
    /// Sum of the demodulated samples in `d_ring` (whole rotations: its mean, the
    /// residual carrier, has no component at `f_r`) and the phase.
    d_sum: f64,
    d_ring: VecDeque<f64>,
    phase: f64,
    produced: u64,
    /// (time in input samples, band-passed, raw demodulated, reference `e^{−j2πν·t}`) of
    /// recent outputs.
    ring: VecDeque<(f64, f64, f64, Complex64)>,
    /// The reference phasor stepped from output to output (outputs are `D₁D₂` input
    /// samples apart): the output it was last advanced to, and its value there.
    ref_step: Complex64,
    ref_last: Option<(u64, Complex64)>,
    since: usize,
    warm: usize,
    buf2: Vec<Complex32>,
    /// Stage-1 outputs received so far.
    produced1: u64,
}

impl DopplerEstimator {
    /// The chain for a recording.
    pub fn new(rec: &Recording, cfg: &DopplerConfig) -> Result<Self> {
        let a = &rec.array;
        a.validate()?;
        let fs = rec.sample_rate_hz;
        let mn = a.rotation_samples() as f64;
        let f_r = fs / mn;
        if !(cfg.rate_hz.is_finite() && cfg.rate_hz > 0.0) {
            return Err(Error::config(format!("bearing rate must be positive, got {}", cfg.rate_hz)));
        }
        // The low-pass passes the staircase's first harmonics (kM ± 1)·f_r up to
        // (M + 1.5)·f_r, so the demodulated phase keeps its shape; the rates follow.
        let m = a.antennas as f64;
        let edge = (m + 1.5) * f_r;
        let (d1, d2) = decimations(a.rotation_samples(), fs / (6.0 * edge), fs / (2.5 * edge));
        let taps1 = triangular_taps(d1);
        let fs1 = fs / d1 as f64;
        let cutoff = ((edge + 0.75 * f_r) / fs1).min(0.45);
        let n2 = ((4.0 * fs1 / f_r).ceil() as usize) | 1;
        let taps2 = design_lowpass(n2, cutoff);
        let stage1 = FreqXlatingFirDecimator::new(&taps1, d1, rec.tag_offset_hz() / fs)?;
        let dwell_rate = fs / a.dwell_samples as f64;
        let stage1 = if rec.tag_offset_hz().abs() > 2.0 * dwell_rate {
            stage1.with_dc_removal(((0.05 * fs1) as u64).max(64))
        } else {
            stage1
        };
        let stage2 = FreqXlatingFirDecimator::new(&taps2, d2, 0.0)?;
        let d_tot = (d1 * d2) as f64;
        let fs_out = fs / d_tot;
        let per_rot = fs_out / f_r;
        let hop = ((fs_out / cfg.rate_hz).floor() as usize).max(1);
        let rots = match cfg.integration_s {
            Some(t) if t.is_finite() && t > 0.0 => (t * f_r).round().max(1.0),
            Some(t) => return Err(Error::config(format!("integration must be a positive time, got {t} s"))),
            None => (hop as f64 / per_rot).round().max(1.0),
        };
        let block = ((rots * per_rot).round() as usize).max(3);
        let bw = cfg.bandpass_hz.unwrap_or(fs_out / block as f64);
        if !(bw.is_finite() && bw > 0.0) {
            return Err(Error::config(format!("band-pass width must be positive, got {bw} Hz")));
        }
        let nu_out = f_r / fs_out;
        let bpf = Biquad::bandpass(nu_out, (bw / fs_out).min(0.4));
        let bpf_delay = bpf.group_delay(nu_out) * d_tot;
        let nu = 1.0 / mn;
        let n = a.dwell_samples as f64;
        let c0 = (n - 1.0) / 2.0 - a.switch_offset_samples as f64;
        // The fundamental's amplitude after the chain, for a clean signal.
        let s_n = (PI * nu * n).sin() / (PI * nu).sin();
        let g1 = response(&taps1, f_r / fs).norm();
        let g2 = response(&taps2, f_r / fs1).norm();
        let tone_amp = a.kappa(rec.tag_freq_hz) * s_n / n * g1 * g2;
        let warm = (5.0 * bpf.group_delay(nu_out)).ceil() as usize + 3 * block;
        let clock = StreamClock { start_us: rec.start_us, sample_rate_hz: fs };
        let back = Back {
            clock,
            d1,
            taps1: stage1.taps_len(),
            stage2,
            bpf,
            nu,
            c0,
            block,
            hop,
            bpf_delay,
            tone_amp,
            per_rot,
            prev: None,
            d_sum: 0.0,
            d_ring: VecDeque::with_capacity(block + 1),
            phase: 0.0,
            produced: 0,
            ring: VecDeque::with_capacity(block + 1),
            ref_step: Complex64::from_polar(1.0, -TAU * nu * d_tot),
            ref_last: None,
            since: 0,
            warm,
            buf2: Vec::new(),
            produced1: 0,
        };
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let back = if cfg.threaded && threads > 1 { BackEnd::spawn(back) } else { BackEnd::Here(Box::new(back)) };
        Ok(DopplerEstimator { clock, stage1, buf1: Vec::new(), back, d2, d_tot, block, hop })
    }
}

impl BackEnd {
    /// The back end on a thread of its own, fed stage 1's output (and whether the chunk
    /// was flagged) a few chunks ahead; `None` ends it.
    fn spawn(back: Back) -> BackEnd {
        let (jobs, job_rx) = sync_channel::<Option<(Vec<Complex32>, bool)>>(4);
        let (res_tx, results) = channel::<Vec<BearingEstimate>>();
        let (spare_tx, spare) = channel::<Vec<Complex32>>();
        // The back end goes over once the thread exists, so a failed spawn keeps it here.
        let (back_tx, back_rx) = channel::<Back>();
        let spawned = std::thread::Builder::new().name("pddf-doppler".into()).spawn(move || {
            let Ok(mut back) = back_rx.recv() else { return };
            while let Ok(Some((buf, flagged))) = job_rx.recv() {
                let mut out = Vec::new();
                back.process(&buf, flagged, &mut out);
                if res_tx.send(out).is_err() {
                    return;
                }
                let _ = spare_tx.send(buf);
            }
        });
        match spawned {
            Ok(_) => match back_tx.send(back) {
                Ok(()) => BackEnd::Thread { jobs, results, spare },
                Err(e) => BackEnd::Here(Box::new(e.0)),
            },
            Err(_) => BackEnd::Here(Box::new(back)),
        }
    }
}

impl Back {
    /// Input-sample time of stage-2 output `m`.
    fn time_of(&self, m: u64) -> f64 {
        let c2 = self.stage2.center_of(m);
        c2 * self.d1 as f64 + (self.taps1 as f64 - 1.0) / 2.0
    }

    /// The reference `e^{−j2πν·t_m}` at output `m` (time `tm`): exact every 256 outputs
    /// and after any gap, by complex recursion between.
    fn reference_at(&mut self, m: u64, tm: f64) -> Complex64 {
        let ph = match self.ref_last {
            Some((last, p)) if last + 1 == m && !m.is_multiple_of(256) => p * self.ref_step,
            _ => Complex64::from_polar(1.0, -TAU * self.nu * tm),
        };
        self.ref_last = Some((m, ph));
        ph
    }

    fn estimate(&self) -> Option<BearingEstimate> {
        let k = self.ring.len() as f64;
        let mean = self.ring.iter().map(|r| r.1).sum::<f64>() / k;
        let mut x = Complex64::new(0.0, 0.0);
        for &(_, b, _, ph) in &self.ring {
            x += ph * (b - mean);
        }
        let tone = x * (2.0 / k);
        let mut res = 0.0;
        for &(_, b, _, ph) in &self.ring {
            let fit = mean + (tone * ph.conj()).re;
            res += (b - fit).powi(2);
        }
        let var_r = res / (k - 3.0).max(1.0);
        // Per-sample phase noise from the spread of the demodulated samples (pure noise
        // gives π²/3), credited with at most one rotation of independent samples.
        let dm = self.ring.iter().map(|r| r.2).sum::<f64>() / k;
        let var_d = self.ring.iter().map(|r| (r.2 - dm).powi(2)).sum::<f64>() / (k - 1.0).max(1.0);
        let k_eff = k.min(self.per_rot.max(3.0));
        let alpha = -TAU * self.nu * self.c0 - x.arg();
        // σ² = 2σ_r²/(K·A²) for the phase of a tone of the predicted amplitude A; an
        // amplitude far from A (noise, a pulse edge) counts as error too.
        let amp = self.tone_amp.max(1e-12);
        let var = (2.0 * var_r / (k * amp * amp)).max(var_d / (k_eff * amp * amp));
        let ratio = tone.norm() / amp;
        let var_amp = if ratio > 0.0 { ratio.ln().powi(2) } else { f64::INFINITY };
        let sigma_deg = (var + var_amp).sqrt().min(PI).to_degrees();
        let tc = self.ring.iter().map(|r| r.0).sum::<f64>() / k - self.bpf_delay;
        let snr = if var_r > 0.0 { 10.0 * (amp * amp / 2.0 / var_r).log10() } else { 99.0 };
        if !alpha.is_finite() {
            return None;
        }
        Some(BearingEstimate {
            timestamp_us: self.clock.time_us(tc),
            center_sample: tc,
            bearing_deg: crate::angle::wrap_360(wrap_2pi(alpha).to_degrees()),
            confidence: confidence_from_sigma(sigma_deg),
            sigma_deg,
            snr_db_1khz: snr,
        })
    }
}

impl Back {
    /// Stage 1's next outputs `buf1` (contiguous with the last), through the rest of the
    /// chain; `flagged` restarts the filters after them.
    fn process(&mut self, buf1: &[Complex32], flagged: bool, out: &mut Vec<BearingEstimate>) {
        self.buf2.clear();
        let flat: &[f32] = bytemuck::cast_slice(buf1);
        let first = self.produced1;
        self.produced1 += buf1.len() as u64;
        self.stage2.process_native(first, flat, 1.0, &mut self.buf2);
        let first2 = self.stage2.produced() - self.buf2.len() as u64;
        for i in 0..self.buf2.len() {
            let y = self.buf2[i];
            let m = first2 + i as u64;
            let d = match self.prev {
                Some(p) => {
                    let z = y * p.conj();
                    crate::dsp::approx::atan2_f32(z.im, z.re) as f64
                }
                None => 0.0,
            };
            self.prev = Some(y);
            // Integrate the Doppler signal back to phase (its running mean, the residual
            // carrier, removed so the phase stays bounded), then band-pass it.
            self.d_ring.push_back(d);
            self.d_sum += d;
            if self.d_ring.len() > self.block {
                self.d_sum -= self.d_ring.pop_front().unwrap_or(0.0);
            }
            self.phase += d - self.d_sum / self.d_ring.len() as f64;
            let b = self.bpf.process(self.phase);
            let tm = self.time_of(m);
            let ph = self.reference_at(m, tm);
            self.ring.push_back((tm, b, d, ph));
            if self.ring.len() > self.block {
                self.ring.pop_front();
            }
            self.produced += 1;
            self.since += 1;
            if self.produced as usize >= self.warm && self.since >= self.hop && self.ring.len() == self.block {
                self.since = 0;
                if let Some(b) = self.estimate() {
                    out.push(b);
                }
            }
        }
        // Chunks are never flagged here except by zeros; a flagged chunk restarts the filter.
        if flagged {
            self.bpf.reset();
            self.ring.clear();
            self.d_ring.clear();
            self.d_sum = 0.0;
            self.produced = 0;
        }
    }
}

impl BearingEstimator for DopplerEstimator {
    fn process(&mut self, chunk: &IqChunk, out: &mut Vec<BearingEstimate>) {
        let flagged = !chunk.flagged.is_empty();
        match &mut self.back {
            BackEnd::Here(back) => {
                self.buf1.clear();
                self.stage1.process(chunk, &mut self.buf1);
                back.process(&self.buf1, flagged, out);
            }
            BackEnd::Thread { jobs, results, spare } => {
                let mut buf = spare.try_recv().unwrap_or_default();
                buf.clear();
                self.stage1.process(chunk, &mut buf);
                // The back end is gone only if its thread died: nothing more will come.
                let _ = jobs.send(Some((buf, flagged)));
                while let Ok(mut r) = results.try_recv() {
                    out.append(&mut r);
                }
            }
        }
    }

    fn finish(&mut self, out: &mut Vec<BearingEstimate>) {
        if let BackEnd::Thread { jobs, results, .. } = &mut self.back {
            let _ = jobs.send(None);
            // Every chunk sent gives one result; the channel closes when the thread ends.
            while let Ok(mut r) = results.recv() {
                out.append(&mut r);
            }
        }
    }

    fn rate_hz(&self) -> f64 {
        self.clock.sample_rate_hz / self.d_tot / self.hop as f64
    }

    fn notes(&self) -> Vec<String> {
        vec![format!(
            "doppler: decimation {}×{} to {:.0} Hz, {} samples per bearing, one every {} ({:.1} bearings/s)",
            self.stage1.decimation(),
            self.d2,
            self.clock.sample_rate_hz / self.d_tot,
            self.block,
            self.hop,
            self.rate_hz()
        )]
    }
}
