//! Simulated recordings of an `M`-antenna switched array receiving a CW or pulsed tag.
//!
//! Per sample `n` (time `t = n/Fs`), with antenna `k(n)` connected:
//! `x[n] = s·( A·p(t)·g_k(t)·e^{jθ(n)} + w[n] )`, then IQ imbalance, DC offset and
//! quantisation, where
//! - `A = √γ`, `γ = 10^{(SNR_1kHz − 10·log10(Fs/1 kHz))/10}` the per-sample SNR, `w` unit
//!   complex white Gaussian noise (docs/reference.md, "Signal-to-noise");
//! - `g_k = e^{jκcos(α(t)−β_k)} + b·e^{jψ}·e^{jκcos(α(t)+Δ−β_k)}` the array response
//!   (direct wave plus an optional multipath wave), blended from the previous antenna's
//!   over a switching transient `e^{−(m+1)/τ}` (`m` = 0 the dwell's first sample);
//! - `θ(n) = 2π(f_tag − f_c + δf)t + π·ḟ·t² + φ_pn(t) + φ0`: carrier offset `δf`, drift
//!   `ḟ`, Wiener phase noise;
//! - `p(t)` 1 for a CW tag, a pulse train for a pulsed tag;
//! - `s` scales the total rms to the ADC fill.

use crate::angle::wrap_360;
use crate::array::{ArrayConfig, radius_from_side, wavelength_m};
use crate::iq::{Datatype, Recording};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};

pub use super::generator::RecordingGenerator;

/// How the true bearing (degrees, array frame) moves over the recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum BearingSchedule {
    /// One bearing throughout.
    Fixed {
        /// Bearing, degrees.
        deg: f64,
    },
    /// Steps of `step_deg` every `interval_s`.
    Steps {
        /// First bearing, degrees.
        start_deg: f64,
        /// Step, degrees.
        step_deg: f64,
        /// Time between steps, s.
        interval_s: f64,
    },
    /// A constant-rate sweep.
    Sweep {
        /// Bearing at t = 0, degrees.
        start_deg: f64,
        /// Rate, degrees per second (either sign).
        rate_deg_s: f64,
    },
    /// The paper's anechoic-chamber test: the array rotated by `by_deg` at `at_s`.
    Flip {
        /// Bearing before the rotation, degrees.
        start_deg: f64,
        /// Rotation, degrees (180 in the paper).
        by_deg: f64,
        /// Time of the rotation, s.
        at_s: f64,
    },
    /// A tabulated bearing every `step_s` from `start_s` (a moving platform, from
    /// [`crate::sim::survey`]), interpolated along the shorter arc; held outside the table.
    Table {
        /// Time of the first entry, s.
        start_s: f64,
        /// Time between entries, s.
        step_s: f64,
        /// Bearings, degrees.
        deg: Vec<f64>,
    },
}

impl BearingSchedule {
    /// The true bearing at `t_s` seconds from the start, degrees in `[0, 360)`.
    pub fn bearing_at(&self, t_s: f64) -> f64 {
        wrap_360(match *self {
            BearingSchedule::Fixed { deg } => deg,
            BearingSchedule::Steps { start_deg, step_deg, interval_s } => {
                start_deg + step_deg * (t_s / interval_s.max(1e-9)).floor()
            }
            BearingSchedule::Sweep { start_deg, rate_deg_s } => start_deg + rate_deg_s * t_s,
            BearingSchedule::Flip { start_deg, by_deg, at_s } => start_deg + if t_s >= at_s { by_deg } else { 0.0 },
            BearingSchedule::Table { start_s, step_s, ref deg } => {
                let Some(&last) = deg.last() else { return 0.0 };
                let u = (t_s - start_s) / step_s.max(1e-12);
                if u.is_nan() || u <= 0.0 {
                    deg[0]
                } else if u >= (deg.len() - 1) as f64 {
                    last
                } else {
                    let i = u.floor() as usize;
                    let f = u - i as f64;
                    deg[i] + f * crate::angle::diff_deg(deg[i + 1], deg[i])
                }
            }
        })
    }
}

/// A second wave: a reflection of relative amplitude `rel_amp` arriving `offset_deg` away.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Multipath {
    /// Amplitude relative to the direct wave.
    pub rel_amp: f64,
    /// Arrival bearing relative to the direct wave, degrees.
    pub offset_deg: f64,
    /// Phase relative to the direct wave, degrees.
    pub phase_deg: f64,
}

/// A pulsed tag: `width_s` on every `period_s`, first pulse at `first_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pulse {
    /// Pulse width, s.
    pub width_s: f64,
    /// Pulse period, s.
    pub period_s: f64,
    /// Start of the first pulse, s.
    pub first_s: f64,
}

impl Pulse {
    /// True while the tag transmits.
    pub fn on(&self, t_s: f64) -> bool {
        let u = (t_s - self.first_s).rem_euclid(self.period_s);
        t_s >= self.first_s && u < self.width_s
    }
}

/// What a real HackRF adds. The default is a clean receiver; [`Impairments::hackrf`]
/// gives realistic values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Impairments {
    /// ADC fill: total rms in full-scale units (0.15 ≈ 19 LSB of int8).
    pub fill_rms: f64,
    /// DC offset relative to the total rms (complex: re, im).
    pub dc_offset: [f64; 2],
    /// IQ gain imbalance, dB.
    pub iq_gain_db: f64,
    /// IQ phase imbalance, degrees.
    pub iq_phase_deg: f64,
    /// Switching transient time constant, samples (0 = ideal switch).
    pub transient_samples: f64,
    /// Carrier offset of the tag relative to its nominal frequency, Hz.
    pub carrier_offset_hz: f64,
    /// Carrier drift, Hz/s.
    pub drift_hz_per_s: f64,
    /// Wiener phase noise, degrees rms after one second.
    pub phase_noise_deg_per_sqrt_s: f64,
    /// An optional multipath wave.
    pub multipath: Option<Multipath>,
    /// Receiver gain steps (an AGC or a hand on the gain knob): `[time s, step dB]`, each
    /// from its time on, applied to signal and noise alike before the ADC.
    pub gain_steps: Vec<[f64; 2]>,
}

impl Default for Impairments {
    fn default() -> Self {
        Impairments {
            fill_rms: 0.15,
            dc_offset: [0.0, 0.0],
            iq_gain_db: 0.0,
            iq_phase_deg: 0.0,
            transient_samples: 0.0,
            carrier_offset_hz: 0.0,
            drift_hz_per_s: 0.0,
            phase_noise_deg_per_sqrt_s: 0.0,
            multipath: None,
            gain_steps: Vec::new(),
        }
    }
}

impl Impairments {
    /// Checks every number: finite, a fill in (0, 1], a transient ≥ 0, at most 10 000
    /// gain steps of ±60 dB, a multipath of relative amplitude 0–10.
    pub fn validate(&self) -> Result<()> {
        let im = self;
        let nums = [
            im.fill_rms,
            im.dc_offset[0],
            im.dc_offset[1],
            im.iq_gain_db,
            im.iq_phase_deg,
            im.transient_samples,
            im.carrier_offset_hz,
            im.drift_hz_per_s,
            im.phase_noise_deg_per_sqrt_s,
        ];
        if nums.iter().any(|v| !v.is_finite())
            || !(im.fill_rms > 0.0 && im.fill_rms <= 1.0)
            || im.transient_samples < 0.0
        {
            return Err(Error::config("impairments must be finite, with a fill in (0, 1] and a transient ≥ 0"));
        }
        if im.gain_steps.len() > 10_000
            || im.gain_steps.iter().any(|g| !(g[0].is_finite() && g[1].is_finite() && g[1].abs() <= 60.0))
        {
            return Err(Error::config(
                "gain steps must be at most 10,000 finite [time s, step dB] pairs, each within ±60 dB",
            ));
        }
        if let Some(m) = &im.multipath
            && !(m.rel_amp.is_finite()
                && (0.0..=10.0).contains(&m.rel_amp)
                && m.offset_deg.is_finite()
                && m.phase_deg.is_finite())
        {
            return Err(Error::config("multipath: REL_AMP must be 0 to 10 and the angles finite degrees"));
        }
        Ok(())
    }

    /// A HackRF One as found in the field: DC spike, 0.3 dB / 1.5° IQ imbalance, a short
    /// switching transient, 35 Hz carrier offset drifting 2 Hz/s, some phase noise.
    pub fn hackrf() -> Impairments {
        Impairments {
            fill_rms: 0.12,
            dc_offset: [0.6, -0.4],
            iq_gain_db: 0.3,
            iq_phase_deg: 1.5,
            transient_samples: 3.0,
            carrier_offset_hz: 35.0,
            drift_hz_per_s: 2.0,
            phase_noise_deg_per_sqrt_s: 2.0,
            multipath: None,
            gain_steps: Vec::new(),
        }
    }
}

/// A complete description of a simulated recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RecordingScenario {
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Centre frequency, Hz.
    pub center_freq_hz: f64,
    /// Tag's nominal frequency, Hz.
    pub tag_freq_hz: f64,
    /// Antennas `M`.
    pub antennas: usize,
    /// Samples per dwell `N`.
    pub dwell_samples: u64,
    /// Radius in metres; when absent, from `radius_wavelengths` or `spacing_wavelengths`.
    pub radius_m: Option<f64>,
    /// Radius in wavelengths.
    pub radius_wavelengths: Option<f64>,
    /// Neighbour spacing in wavelengths (default 0.22, the paper's square).
    pub spacing_wavelengths: f64,
    /// Switch offset, samples.
    pub switch_offset_samples: u64,
    /// Length, seconds.
    pub duration_s: f64,
    /// SNR in a 1 kHz band, dB.
    pub snr_db_1khz: f64,
    /// Datatype written.
    pub datatype: Datatype,
    /// UNIX time of the first sample, µs.
    pub start_us: i64,
    /// RNG seed.
    pub seed: u64,
    /// True bearing over time.
    pub bearing: BearingSchedule,
    /// Receiver impairments.
    pub impairments: Impairments,
    /// A pulsed tag (absent: continuous).
    pub pulse: Option<Pulse>,
    /// Transmitter off between these times (s), e.g. the paper's switched-off third.
    pub off_intervals_s: Vec<[f64; 2]>,
    /// A second tag in the same capture (always on, at a fixed bearing).
    pub second_tag: Option<SecondTag>,
}

/// A second transmitter in a recording: several tagged animals in one band.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SecondTag {
    /// Its frequency, Hz (within the captured band).
    pub freq_hz: f64,
    /// Its bearing, degrees clockwise from the forward axis.
    pub bearing_deg: f64,
    /// Its SNR in a 1 kHz band, dB.
    pub snr_db_1khz: f64,
}

impl Default for RecordingScenario {
    fn default() -> Self {
        RecordingScenario {
            sample_rate_hz: 2e6,
            center_freq_hz: 150.0e6,
            tag_freq_hz: 150.1e6,
            antennas: 4,
            dwell_samples: 1515,
            radius_m: None,
            radius_wavelengths: None,
            spacing_wavelengths: 0.22,
            switch_offset_samples: 0,
            duration_s: 2.0,
            snr_db_1khz: 30.0,
            datatype: Datatype::Ci8,
            start_us: 1_765_702_800_000_000,
            seed: 1,
            bearing: BearingSchedule::Fixed { deg: 40.0 },
            impairments: Impairments::default(),
            pulse: None,
            off_intervals_s: Vec::new(),
            second_tag: None,
        }
    }
}

impl RecordingScenario {
    /// The array radius in metres.
    pub fn radius(&self) -> f64 {
        let lambda = wavelength_m(self.tag_freq_hz);
        self.radius_m
            .or(self.radius_wavelengths.map(|r| r * lambda))
            .unwrap_or_else(|| radius_from_side(self.antennas, self.spacing_wavelengths * lambda))
    }

    /// The recording this scenario describes, with its data at `data_path`.
    pub fn recording(&self, data_path: std::path::PathBuf) -> Recording {
        Recording {
            data_path,
            datatype: self.datatype,
            sample_rate_hz: self.sample_rate_hz,
            center_freq_hz: self.center_freq_hz,
            tag_freq_hz: self.tag_freq_hz,
            start_us: self.start_us,
            array: self.array(),
        }
    }

    /// The array.
    pub fn array(&self) -> ArrayConfig {
        ArrayConfig {
            antennas: self.antennas,
            radius_m: self.radius(),
            dwell_samples: self.dwell_samples,
            // Only its place within a rotation matters (and a huge one would overflow).
            switch_offset_samples: self.switch_offset_samples
                % (self.antennas as u64).max(1).saturating_mul(self.dwell_samples.max(1)),
        }
    }

    /// Per-sample SNR `γ` (linear).
    pub fn snr_per_sample(&self) -> f64 {
        10f64.powf((self.snr_db_1khz - 10.0 * (self.sample_rate_hz / 1e3).log10()) / 10.0)
    }

    /// Total samples.
    pub fn total_samples(&self) -> u64 {
        (self.duration_s * self.sample_rate_hz).round().max(0.0) as u64
    }

    /// True when the tag transmits at `t_s`.
    pub fn tag_on(&self, t_s: f64) -> bool {
        !self.off_intervals_s.iter().any(|iv| t_s >= iv[0] && t_s < iv[1])
            && self.pulse.as_ref().is_none_or(|p| p.on(t_s))
    }

    /// Checks the scenario.
    pub fn validate(&self) -> Result<()> {
        self.array().validate()?;
        let fs = self.sample_rate_hz;
        if !(fs.is_finite() && fs > 0.0) {
            return Err(Error::config("sample rate must be positive"));
        }
        if (self.tag_freq_hz - self.center_freq_hz).abs() >= fs / 2.0 {
            return Err(Error::config("the tag frequency lies outside the captured band"));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 1e6) {
            return Err(Error::config(format!(
                "duration must be positive and at most 1e6 s, got {}",
                crate::error::show(self.duration_s)
            )));
        }
        if self.total_samples() > 1 << 40 {
            return Err(Error::config("the recording would hold more than 2^40 samples: shorten --duration"));
        }
        if !(self.snr_db_1khz.is_finite() && (-200.0..=200.0).contains(&self.snr_db_1khz)) {
            return Err(Error::config(format!(
                "SNR must be a number of dB from −200 to 200, got {}",
                crate::error::show(self.snr_db_1khz)
            )));
        }
        let times_finite = match &self.bearing {
            BearingSchedule::Flip { by_deg, at_s, .. } => by_deg.is_finite() && at_s.is_finite(),
            BearingSchedule::Table { start_s, step_s, deg } => {
                start_s.is_finite() && step_s.is_finite() && *step_s > 0.0 && deg.iter().all(|d| d.is_finite())
            }
            _ => true,
        };
        for t in [0.0, 0.5 * self.duration_s, self.duration_s] {
            if !times_finite || !self.bearing.bearing_at(t).is_finite() {
                return Err(Error::config("the bearing schedule must be finite numbers (bearing, rates, times)"));
            }
        }
        self.impairments.validate()?;
        if let Some(t) = &self.second_tag
            && !(t.bearing_deg.is_finite()
                && (-200.0..=200.0).contains(&t.snr_db_1khz)
                && (t.freq_hz - self.center_freq_hz).abs() < fs / 2.0)
        {
            return Err(Error::config("second tag: a frequency within the band, a finite bearing, SNR −200 to 200 dB"));
        }
        if self.off_intervals_s.iter().flatten().any(|v| !v.is_finite()) {
            return Err(Error::config("off intervals must be finite seconds"));
        }
        if let Some(p) = &self.pulse
            && !(p.width_s > 0.0 && p.period_s > p.width_s && p.period_s.is_finite() && p.first_s.is_finite())
        {
            return Err(Error::config("pulse width must be positive and shorter than the period"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iq::IqData;

    #[test]
    fn schedules() {
        let s = BearingSchedule::Steps { start_deg: 350.0, step_deg: 20.0, interval_s: 1.0 };
        assert_eq!(s.bearing_at(0.5), 350.0);
        assert_eq!(s.bearing_at(1.5), 10.0);
        let f = BearingSchedule::Flip { start_deg: 50.0, by_deg: 180.0, at_s: 2.0 };
        assert_eq!(f.bearing_at(2.1), 230.0);
        let w = BearingSchedule::Sweep { start_deg: 10.0, rate_deg_s: -90.0 };
        assert_eq!(w.bearing_at(1.0), 280.0);
        let t = BearingSchedule::Table { start_s: 1.0, step_s: 0.5, deg: vec![350.0, 10.0, 20.0] };
        assert_eq!(t.bearing_at(0.0), 350.0);
        assert!((t.bearing_at(1.25) - 0.0).abs() < 1e-9 || (t.bearing_at(1.25) - 360.0).abs() < 1e-9);
        assert!((t.bearing_at(1.75) - 15.0).abs() < 1e-9);
        assert_eq!(t.bearing_at(9.0), 20.0);
    }

    #[test]
    fn reproducible_and_scaled() {
        let sc = RecordingScenario { duration_s: 0.01, ..Default::default() };
        let mut a = RecordingGenerator::new(&sc).unwrap();
        let mut b = RecordingGenerator::new(&sc).unwrap();
        let (mut x, mut y) = (IqData::new(Datatype::Ci8), IqData::new(Datatype::Ci8));
        a.fill(&mut x, 5000);
        b.fill(&mut y, 5000);
        let (IqData::Ci8(x), IqData::Ci8(y)) = (x, y) else { panic!() };
        assert_eq!(x, y);
        let rms = (x.iter().map(|&v| (v as f64 / 128.0).powi(2)).sum::<f64>() / 5000.0).sqrt();
        assert!((rms - 0.15).abs() < 0.01, "{rms}");
    }

    #[test]
    fn stream_matches_fill() {
        use crate::iq::IqSource;
        let sc = RecordingScenario { duration_s: 0.05, ..Default::default() };
        let mut a = RecordingGenerator::new(&sc).unwrap();
        let mut whole = IqData::new(Datatype::Ci8);
        a.fill(&mut whole, 1 << 20);
        let mut b = RecordingGenerator::new(&sc).unwrap();
        let mut chunk = crate::iq::IqChunk::new(Datatype::Ci8, b.clock());
        let mut got = Vec::new();
        while b.read_chunk(&mut chunk).unwrap() {
            assert_eq!(chunk.first_sample as usize, got.len() / 2);
            let IqData::Ci8(v) = &chunk.data else { panic!() };
            got.extend_from_slice(v);
        }
        let IqData::Ci8(w) = whole else { panic!() };
        assert_eq!(got, w);
        assert_eq!(b.progress(), (200_000, Some(200_000)));
    }

    #[test]
    fn pulses() {
        let p = Pulse { width_s: 0.02, period_s: 1.0, first_s: 0.3 };
        assert!(!p.on(0.1) && p.on(0.31) && !p.on(0.33) && p.on(1.305));
    }
}
