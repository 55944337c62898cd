//! The options of `pddf simulate recording`, and the scenario they describe.

use crate::cmd::floats;
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use pddf::iq::{Datatype, parse_start_time};
use pddf::sim::{BearingSchedule, Impairments, Multipath, Pulse, RecordingScenario};
use std::path::PathBuf;

/// Bearing schedules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Schedule {
    /// One bearing (`--bearing`).
    Fixed,
    /// Steps of `--step-deg` every `--step-interval` seconds.
    Steps,
    /// A sweep at `--sweep-rate` degrees per second.
    Sweep,
    /// The array rotated by `--flip-by` degrees at `--flip-at` seconds (default: halfway).
    Flip,
}

/// Impairment presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ImpairmentPreset {
    /// A clean receiver (only int8 quantisation for ci8).
    None,
    /// A HackRF One: DC spike, IQ imbalance, switching transient, carrier offset and drift, phase noise.
    Hackrf,
}

/// Options of `pddf simulate recording`.
#[derive(Args, Debug)]
pub struct RecordingArgs {
    /// Output base name: writes NAME.sigmf-meta, NAME.sigmf-data and NAME.truth.csv.
    #[arg(long, short)]
    pub out: PathBuf,
    /// A TOML scenario file; the options below override it.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Sample rate, Hz or with a unit (2M) [default: 2M].
    #[arg(long, value_parser = crate::cmd::sample_rate)]
    pub sample_rate: Option<f64>,
    /// Centre frequency, Hz or with a unit (150M) [default: 150M].
    #[arg(long, value_parser = crate::cmd::radio_freq)]
    pub center_freq: Option<f64>,
    /// Tag frequency, Hz or with a unit (150.1M) [default: 100 kHz above the centre].
    #[arg(long, value_parser = crate::cmd::radio_freq)]
    pub tag_freq: Option<f64>,
    /// Antennas (3–16) [default: 4].
    #[arg(long)]
    pub antennas: Option<usize>,
    /// Samples per dwell: how long the switch stays on each antenna [default: 1515, which
    /// with 4 antennas at 2 MS/s turns the array 330 times a second].
    #[arg(long)]
    pub dwell: Option<u64>,
    /// Array radius, metres [default: a square of side 0.22 wavelengths].
    #[arg(long)]
    pub radius: Option<f64>,
    /// Array radius in wavelengths.
    #[arg(long)]
    pub radius_wavelengths: Option<f64>,
    /// Spacing of neighbouring antennas in wavelengths (default 0.22).
    #[arg(long)]
    pub spacing_wavelengths: Option<f64>,
    /// Switch offset, samples: the sample (within a rotation) at which antenna 0's dwell
    /// starts, counted back from sample 0 [default: 0].
    #[arg(long)]
    pub switch_offset: Option<u64>,
    /// Duration: seconds, or with a unit (2, 2s, 1.5min) [default: 2 s].
    #[arg(long, value_parser = crate::cmd::duration_in(1e-3, 1e7))]
    pub duration: Option<f64>,
    /// Signal-to-noise ratio in a 1 kHz band, dB [default: 30].
    #[arg(long)]
    pub snr: Option<f64>,
    /// Datatype: ci8, ci16_le, cf32_le [default: ci8, as a HackRF records].
    #[arg(long)]
    pub datatype: Option<String>,
    /// Random seed [default: 1].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Start time: ISO 8601 UTC or UNIX seconds [default: 2025-12-14T09:00:00Z].
    #[arg(long)]
    pub start: Option<String>,
    /// Bearing schedule [default: fixed].
    #[arg(long, value_enum)]
    pub schedule: Option<Schedule>,
    /// (First) bearing, degrees clockwise from the array's forward axis [default: 40].
    #[arg(long)]
    pub bearing: Option<f64>,
    /// Step size for `steps`, degrees.
    #[arg(long, default_value_t = 45.0)]
    pub step_deg: f64,
    /// Time between steps, seconds.
    #[arg(long, default_value_t = 0.5)]
    pub step_interval: f64,
    /// Sweep rate, degrees per second.
    #[arg(long, default_value_t = 90.0)]
    pub sweep_rate: f64,
    /// Rotation of the `flip` schedule, degrees.
    #[arg(long, default_value_t = 180.0)]
    pub flip_by: f64,
    /// Time of the flip, seconds (default: halfway).
    #[arg(long)]
    pub flip_at: Option<f64>,
    /// Impairment preset [default: none].
    #[arg(long, value_enum)]
    pub impairments: Option<ImpairmentPreset>,
    /// A multipath wave: REL_AMP,OFFSET_DEG,PHASE_DEG.
    #[arg(long)]
    pub multipath: Option<String>,
    /// A pulsed tag: WIDTH_S,PERIOD_S[,FIRST_S].
    #[arg(long)]
    pub pulse: Option<String>,
    /// A second tag in the capture: FREQ,BEARING_DEG[,SNR_DB] (FREQ in Hz or with a unit,
    /// 149.95M; SNR default that of the first).
    #[arg(long)]
    pub second_tag: Option<String>,
    /// Transmitter off between START_S,END_S (repeatable).
    #[arg(long)]
    pub off: Vec<String>,
}

/// The scenario the options describe.
pub fn scenario(a: &RecordingArgs) -> Result<RecordingScenario> {
    let mut sc = match &a.scenario {
        Some(p) => {
            let t = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            toml::from_str(&t).with_context(|| format!("{}: not a valid scenario", p.display()))?
        }
        None => RecordingScenario::default(),
    };
    macro_rules! set {
        ($f:ident, $v:expr) => {
            if let Some(v) = $v {
                sc.$f = v;
            }
        };
    }
    set!(sample_rate_hz, a.sample_rate);
    set!(center_freq_hz, a.center_freq);
    if let Some(f) = a.tag_freq {
        sc.tag_freq_hz = f;
    } else if a.center_freq.is_some() && a.scenario.is_none() {
        sc.tag_freq_hz = sc.center_freq_hz + 100e3;
    }
    set!(antennas, a.antennas);
    set!(dwell_samples, a.dwell);
    if a.radius.is_some() {
        sc.radius_m = a.radius;
    }
    if a.radius_wavelengths.is_some() {
        sc.radius_wavelengths = a.radius_wavelengths;
    }
    set!(spacing_wavelengths, a.spacing_wavelengths);
    set!(switch_offset_samples, a.switch_offset);
    set!(duration_s, a.duration);
    set!(snr_db_1khz, a.snr);
    set!(seed, a.seed);
    if let Some(d) = &a.datatype {
        sc.datatype = Datatype::parse(d)?;
    }
    if let Some(s) = &a.start {
        sc.start_us = parse_start_time(s).context("--start")?;
    }
    sc.bearing = bearing_schedule(a, &sc);
    signal_options(a, &mut sc)?;
    sc.validate()?;
    Ok(sc)
}

/// The bearing schedule the options ask for, from the scenario's own.
fn bearing_schedule(a: &RecordingArgs, sc: &RecordingScenario) -> BearingSchedule {
    let start = a.bearing.unwrap_or(match &sc.bearing {
        BearingSchedule::Fixed { deg } => *deg,
        BearingSchedule::Steps { start_deg, .. }
        | BearingSchedule::Sweep { start_deg, .. }
        | BearingSchedule::Flip { start_deg, .. } => *start_deg,
        BearingSchedule::Table { .. } => sc.bearing.bearing_at(0.0),
    });
    match (a.schedule, &sc.bearing) {
        (Some(Schedule::Fixed), _) => BearingSchedule::Fixed { deg: start },
        (Some(Schedule::Steps), _) => {
            BearingSchedule::Steps { start_deg: start, step_deg: a.step_deg, interval_s: a.step_interval }
        }
        (Some(Schedule::Sweep), _) => BearingSchedule::Sweep { start_deg: start, rate_deg_s: a.sweep_rate },
        (Some(Schedule::Flip), _) => BearingSchedule::Flip {
            start_deg: start,
            by_deg: a.flip_by,
            at_s: a.flip_at.unwrap_or(sc.duration_s / 2.0),
        },
        (None, BearingSchedule::Fixed { .. }) if a.bearing.is_some() => BearingSchedule::Fixed { deg: start },
        (None, b) => b.clone(),
    }
}

/// The impairments, multipath, a second tag, pulses and off intervals the options ask for.
fn signal_options(a: &RecordingArgs, sc: &mut RecordingScenario) -> Result<()> {
    match a.impairments {
        Some(ImpairmentPreset::Hackrf) => sc.impairments = Impairments::hackrf(),
        Some(ImpairmentPreset::None) => sc.impairments = Impairments::default(),
        None => {}
    }
    if let Some(m) = &a.multipath {
        let v = floats(m, "--multipath", 2..=3)?;
        sc.impairments.multipath =
            Some(Multipath { rel_amp: v[0], offset_deg: v[1], phase_deg: v.get(2).copied().unwrap_or(0.0) });
    }
    if let Some(t) = &a.second_tag {
        let parts: Vec<&str> = t.split(',').collect();
        if !(2..=3).contains(&parts.len()) {
            anyhow::bail!("--second-tag {t}: expected FREQ,BEARING_DEG[,SNR_DB]");
        }
        let f = crate::cmd::radio_freq(parts[0]).map_err(|e| anyhow::anyhow!("--second-tag: {e}"))?;
        let rest = floats(&parts[1..].join(","), "--second-tag", 1..=2)?;
        if (f - sc.center_freq_hz).abs() >= sc.sample_rate_hz / 2.0 {
            anyhow::bail!("--second-tag: {f} Hz lies outside the captured band");
        }
        sc.second_tag = Some(pddf::sim::recording::SecondTag {
            freq_hz: f,
            bearing_deg: rest[0],
            snr_db_1khz: rest.get(1).copied().unwrap_or(sc.snr_db_1khz),
        });
    }
    if let Some(p) = &a.pulse {
        let (width_s, period_s, first) = crate::cmd::pulse_arg(p)?;
        sc.pulse = Some(Pulse { width_s, period_s, first_s: first.unwrap_or(0.1) });
    }
    for o in &a.off {
        let v = floats(o, "--off", 2..=2)?;
        sc.off_intervals_s.push([v[0], v[1]]);
    }
    Ok(())
}
