//! The streaming generator of a [`RecordingScenario`]'s samples (the signal model is in
//! [`super::recording`]'s docs): block by block, in bounded memory, and itself an
//! [`crate::iq::IqSource`].

use super::recording::RecordingScenario;
use crate::Result;
use crate::array::ArrayConfig;
use crate::iq::{Datatype, IqData};
use num_complex::Complex64;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::f64::consts::TAU;

const BLOCK: u64 = 256;

/// Streams the samples of a scenario, block by block, in bounded memory.
pub struct RecordingGenerator {
    sc: RecordingScenario,
    array: ArrayConfig,
    kappa: f64,
    rng: Xoshiro256PlusPlus,
    next: u64,
    total: u64,
    amp: f64,
    scale: f64,
    noise_scale: f64,
    phi0: f64,
    pn_rng: Xoshiro256PlusPlus,
    pn_block: u64,
    pn_start: f64,
    pn_inc: f64,
    pn_step: f64,
    mu: Complex64,
    nu: Complex64,
    dc: Complex64,
    cur_dwell: u64,
    g_now: Complex64,
    g_prev: Complex64,
    trans_decay: f64,
    trans: Complex64,
    /// The second tag: amplitude, its array response this dwell, carrier offset (Hz).
    second: Option<(f64, Complex64, f64)>,
}

impl RecordingGenerator {
    /// A generator for `sc` (validated).
    pub fn new(sc: &RecordingScenario) -> Result<Self> {
        sc.validate()?;
        let array = sc.array();
        let kappa = array.kappa(sc.tag_freq_hz);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(sc.seed);
        let gamma = sc.snr_per_sample();
        let imp = &sc.impairments;
        let duty = sc.pulse.as_ref().map_or(1.0, |p| p.width_s / p.period_s);
        let second_amp = sc
            .second_tag
            .map(|t| (10f64.powf((t.snr_db_1khz - 10.0 * (sc.sample_rate_hz / 1e3).log10()) / 10.0)).sqrt());
        let rms = (1.0 + gamma * duty + second_amp.map_or(0.0, |a| a * a)).sqrt();
        let scale = imp.fill_rms / rms;
        let g = 10f64.powf(imp.iq_gain_db / 20.0);
        let ph = imp.iq_phase_deg.to_radians();
        let mu = (Complex64::new(1.0, 0.0) + Complex64::from_polar(g, -ph)) / 2.0;
        let nu = (Complex64::new(1.0, 0.0) - Complex64::from_polar(g, ph)) / 2.0;
        let pn_step = imp.phase_noise_deg_per_sqrt_s.to_radians() * (BLOCK as f64 / sc.sample_rate_hz).sqrt();
        let phi0 = rng.random_range(0.0..TAU);
        Ok(RecordingGenerator {
            sc: sc.clone(),
            array,
            kappa,
            rng,
            next: 0,
            total: sc.total_samples(),
            amp: gamma.sqrt(),
            scale,
            noise_scale: std::f64::consts::FRAC_1_SQRT_2,
            phi0,
            pn_rng: Xoshiro256PlusPlus::seed_from_u64(sc.seed ^ 0x9e37_79b9_7f4a_7c15),
            pn_block: u64::MAX,
            pn_start: 0.0,
            pn_inc: 0.0,
            pn_step,
            mu,
            nu,
            dc: Complex64::new(imp.dc_offset[0], imp.dc_offset[1]) * imp.fill_rms,
            cur_dwell: u64::MAX,
            g_now: Complex64::new(0.0, 0.0),
            g_prev: Complex64::new(0.0, 0.0),
            trans_decay: if imp.transient_samples > 0.0 { (-1.0 / imp.transient_samples).exp() } else { 0.0 },
            trans: Complex64::new(0.0, 0.0),
            second: sc
                .second_tag
                .map(|t| (second_amp.unwrap_or(0.0), Complex64::new(1.0, 0.0), t.freq_hz - sc.center_freq_hz)),
        })
    }

    /// Samples left to generate.
    pub fn remaining(&self) -> u64 {
        self.total - self.next
    }

    /// Total samples.
    pub fn total(&self) -> u64 {
        self.total
    }

    /// The scenario it generates.
    pub fn scenario(&self) -> &RecordingScenario {
        &self.sc
    }

    /// The array response `g_k` at `t_s` for antenna `k`.
    fn response(&self, k: usize, t_s: f64) -> Complex64 {
        let a = self.sc.bearing.bearing_at(t_s).to_radians();
        let b = self.array.antenna_angle(k);
        let mut g = Complex64::from_polar(1.0, self.kappa * (a - b).cos());
        if let Some(mp) = &self.sc.impairments.multipath {
            let a2 = a + mp.offset_deg.to_radians();
            g += Complex64::from_polar(mp.rel_amp, mp.phase_deg.to_radians() + self.kappa * (a2 - b).cos());
        }
        g
    }

    /// The phase noise at sample `b0` (a block's first) and its increment per sample:
    /// one Wiener increment per block, from its own RNG stream, spread linearly over the
    /// block (so any chunking gives the same samples).
    fn phase_noise_at(&mut self, b0: u64) -> (f64, f64) {
        let bi = b0 / BLOCK;
        if bi != self.pn_block {
            if self.pn_block != u64::MAX {
                self.pn_start += self.pn_inc;
            }
            self.pn_inc =
                if self.pn_step > 0.0 { self.pn_rng.sample::<f64, _>(StandardNormal) * self.pn_step } else { 0.0 };
            self.pn_block = bi;
        }
        let step_pn = self.pn_inc / BLOCK as f64;
        (self.pn_start + step_pn * (b0 - bi * BLOCK) as f64, step_pn)
    }

    /// The switch moves to dwell `d`: the new antenna's response (at the dwell's middle),
    /// the transient from the old one, the second tag's phase on the new antenna.
    fn switch_to(&mut self, d: u64) {
        let fs = self.sc.sample_rate_hz;
        let k = self.array.antenna_of_dwell(d);
        let tc = (self.array.dwell_start(d) as f64 + self.array.dwell_samples as f64 / 2.0) / fs;
        self.g_prev = self.g_now;
        self.g_now = self.response(k, tc.max(0.0));
        if self.cur_dwell == u64::MAX {
            self.g_prev = self.g_now;
        }
        // The transient from the switch's first sample on: the old antenna's response
        // decays as e^{−(m+1)/τ} (none at all for an ideal switch, whose first sample is
        // the new antenna's).
        self.trans = (self.g_prev - self.g_now) * self.trans_decay;
        self.cur_dwell = d;
        if let (Some(t), Some(sec)) = (self.sc.second_tag, self.second.as_mut()) {
            let kappa2 = self.array.kappa(t.freq_hz);
            let b = self.array.antenna_angle(k);
            sec.1 = Complex64::from_polar(1.0, kappa2 * (t.bearing_deg.to_radians() - b).cos());
        }
    }

    /// Appends up to `n` samples to `out` (replacing its content); returns how many.
    pub fn fill(&mut self, out: &mut IqData, n: usize) -> usize {
        let n = (n as u64).min(self.remaining()) as usize;
        match out {
            IqData::Ci8(v) => v.clear(),
            IqData::Ci16(v) => v.clear(),
            IqData::Cf32(v) => v.clear(),
        }
        let fs = self.sc.sample_rate_hz;
        let f_off = self.sc.tag_freq_hz - self.sc.center_freq_hz + self.sc.impairments.carrier_offset_hz;
        let drift = self.sc.impairments.drift_hz_per_s;
        let end = self.next + n as u64;
        while self.next < end {
            let b0 = self.next;
            let b1 = ((b0 / BLOCK + 1) * BLOCK).min(end);
            // Exact phase at the block start, increments within (phase noise spread over it).
            let t0 = b0 as f64 / fs;
            let (pn, step_pn) = self.phase_noise_at(b0);
            let theta0 = TAU * (f_off * t0 + 0.5 * drift * t0 * t0).rem_euclid(1.0) + self.phi0 + pn;
            let w = TAU * (f_off + drift * t0) / fs + step_pn;
            let mut ph = Complex64::from_polar(1.0, theta0);
            let rot = Complex64::from_polar(1.0, w);
            // The receiver's gain over this block (steps land on block boundaries, 128 µs).
            let gain_db: f64 = self.sc.impairments.gain_steps.iter().filter(|g| g[0] <= t0).map(|g| g[1]).sum();
            let gain = self.scale * 10f64.powf(gain_db / 20.0);
            for s in b0..b1 {
                let d = self.array.dwell_of(s);
                if d != self.cur_dwell {
                    self.switch_to(d);
                }
                let t = s as f64 / fs;
                let on = self.sc.tag_on(t);
                let g = self.g_now + self.trans;
                self.trans *= self.trans_decay;
                let mut sig = if on { g * ph * self.amp } else { Complex64::new(0.0, 0.0) };
                if let Some((a2, g2, f2)) = self.second {
                    // Its carrier from the sample index (exact, whatever the chunking).
                    sig += g2 * Complex64::from_polar(a2, TAU * (f2 * t).rem_euclid(1.0) + 1.0);
                }
                let nr: f64 = self.rng.sample(StandardNormal);
                let ni: f64 = self.rng.sample(StandardNormal);
                let x = (sig + Complex64::new(nr, ni) * self.noise_scale) * gain;
                push_sample(out, self.mu * x + self.nu * x.conj() + self.dc);
                ph *= rot;
            }
            self.next = b1;
        }
        n
    }
}

/// Appends one sample to `out`, quantised (with clipping) for the integer datatypes.
fn push_sample(out: &mut IqData, y: Complex64) {
    match out {
        IqData::Ci8(v) => {
            v.push((y.re * 128.0).round().clamp(-128.0, 127.0) as i8);
            v.push((y.im * 128.0).round().clamp(-128.0, 127.0) as i8);
        }
        IqData::Ci16(v) => {
            v.push((y.re * 32768.0).round().clamp(-32768.0, 32767.0) as i16);
            v.push((y.im * 32768.0).round().clamp(-32768.0, 32767.0) as i16);
        }
        IqData::Cf32(v) => {
            v.push(y.re as f32);
            v.push(y.im as f32);
        }
    }
}

/// The generator read as a stream, so that a simulated scenario can run through the bearing
/// pipeline without being written to disk first (the samples are the ones
/// [`RecordingGenerator::fill`] writes, in chunks of 2¹⁶).
impl crate::iq::IqSource for RecordingGenerator {
    fn clock(&self) -> crate::iq::StreamClock {
        crate::iq::StreamClock { start_us: self.sc.start_us, sample_rate_hz: self.sc.sample_rate_hz }
    }

    fn read_chunk(&mut self, chunk: &mut crate::iq::IqChunk) -> Result<bool> {
        chunk.clock = self.clock();
        chunk.flagged.clear();
        chunk.first_sample = self.next;
        if self.remaining() == 0 {
            return Ok(false);
        }
        if !matches!(
            (&chunk.data, self.sc.datatype),
            (IqData::Ci8(_), Datatype::Ci8) | (IqData::Ci16(_), Datatype::Ci16Le) | (IqData::Cf32(_), Datatype::Cf32Le)
        ) {
            chunk.data = IqData::new(self.sc.datatype);
        }
        Ok(self.fill(&mut chunk.data, 1 << 16) > 0)
    }

    fn take_warnings(&mut self) -> Vec<String> {
        Vec::new()
    }

    fn progress(&self) -> (u64, Option<u64>) {
        let bps = self.sc.datatype.bytes_per_sample() as u64;
        (self.next * bps, Some(self.total * bps))
    }
}
