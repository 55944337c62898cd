//! `pddf bearings FILE.wav`: a classic Doppler DF unit's stereo audio → bearings CSV.

use super::bearings::{AudioChannelArg, BearingsArgs};
use super::rows::RowSinks;
use super::rows::check_pipeline_outputs;
use anyhow::{Context, Result, bail};
use pddf::audio::{AudioChannel, ToneConfig, WavSource, run_audio};
use pddf::bearing::Calibration;

/// Runs the command on a WAV.
pub fn run(a: &BearingsArgs, cal: &Calibration) -> Result<()> {
    let mut inputs: Vec<(&std::path::Path, &str)> = vec![(&a.recording, "recording")];
    if let Some(c) = &a.pipe.calibration {
        inputs.push((c, "calibration"));
    }
    check_pipeline_outputs(&a.pipe, &inputs)?;
    if a.rec.tag_freq.len() > 1 {
        bail!(
            "{}: Doppler audio carries one receiver's tone: one tag, not {}",
            a.recording.display(),
            a.rec.tag_freq.len()
        );
    }
    let Some(start) = &a.rec.start else {
        bail!(
            "{}: a WAV holds no time of its own: give --start (ISO 8601 UTC such as 2026-12-14T09:00:00Z, or UNIX \
             seconds), or the bearings will never line up with a GPS track",
            a.recording.display()
        );
    };
    let start_us = pddf::iq::parse_start_time(start).context("--start")?;
    let channel = match a.audio_channel {
        AudioChannelArg::Left => AudioChannel::Left,
        AudioChannelArg::Right => AudioChannel::Right,
    };
    let mut src = WavSource::open(&a.recording, channel)?;
    if let Some(n) = &src.note {
        eprintln!("pddf: warning: {n}");
    }
    let dflt = ToneConfig::default();
    let cfg = ToneConfig {
        integration_s: a.pipe.integration.unwrap_or(dflt.integration_s),
        rate_hz: a.pipe.rate.unwrap_or(dflt.rate_hz),
    };
    eprintln!(
        "pddf: {}: Doppler audio, {:.0} Hz, {:.1} s; the tone against the north pulse, {:.3} s a bearing{}",
        a.recording.display(),
        src.sample_rate_hz,
        src.frames as f64 / src.sample_rate_hz,
        cfg.integration_s,
        if cal.bearing_offset_deg != 0.0 {
            format!(", north offset {:+.2}°", cal.bearing_offset_deg)
        } else {
            String::new()
        }
    );
    let sinks = std::cell::RefCell::new(RowSinks::open(&a.pipe, &[])?);
    let pb = crate::progress::count_bar(src.frames, "bearings");
    let summary = run_audio(
        &mut src,
        &cfg,
        start_us,
        cal,
        &mut |b, level| sinks.borrow_mut().row(b, 0, Some(level)),
        &mut |s, _| {
            if crate::interrupted() {
                return Err(std::io::Error::new(std::io::ErrorKind::Interrupted, "interrupted"));
            }
            pb.set_position(s.position());
            sinks.borrow_mut().flush()
        },
    );
    pb.finish_and_clear();
    sinks.into_inner().finish()?;
    let summary = match summary {
        Err(_) if crate::interrupted() => return Ok(()),
        s => s?,
    };
    eprintln!(
        "pddf: {} bearings from {:.2} s of audio ({} with confidence ≥ 0.5)",
        summary.bearings,
        summary.samples as f64 / src.sample_rate_hz,
        summary.confident
    );
    if summary.bearings == 0 {
        bail!(
            "{}: no bearings: no north pulses found on the {} channel",
            a.recording.display(),
            match channel {
                AudioChannel::Left => "right",
                AudioChannel::Right => "left",
            }
        );
    }
    Ok(())
}
