//! `pddf calibrate`: switch offset and mounting offset from a known bearing.

use super::RecordingArgs;
use anyhow::{Context, Result};
use clap::Args;
use pddf::bearing::calibration::calibrate;
use pddf::doa::CoherentConfig;
use pddf::iq::Recording;
use std::path::PathBuf;

/// Options of `pddf calibrate`.
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// The recording, made with the transmitter at a known bearing.
    pub recording: PathBuf,
    /// The known bearing of the transmitter, degrees clockwise from the forward axis.
    #[arg(long)]
    pub bearing: f64,
    /// Where to write the calibration TOML.
    #[arg(long, short, default_value = "pddf-calibration.toml")]
    pub output: PathBuf,
    /// Seconds of the recording to use.
    #[arg(long, default_value_t = 1.0)]
    pub seconds: f64,
    #[command(flatten)]
    pub rec: RecordingArgs,
}

/// Runs the command.
pub fn run(a: CalibrateArgs) -> Result<()> {
    let rec = Recording::open(&a.recording, &a.rec.params()?)?;
    let max = (a.seconds.max(0.01) * rec.sample_rate_hz) as usize;
    let rep = calibrate(&rec, a.bearing, &CoherentConfig::default(), max)?;
    rep.calibration.save(&a.output).with_context(|| format!("writing {}", a.output.display()))?;
    eprintln!(
        "pddf: switch offset {} samples, bearing offset {:+.2}° ({} bearings, spread {:.2}°, misalignment {:.3}); written to {}",
        rep.calibration.switch_offset_samples.unwrap_or(0),
        rep.calibration.bearing_offset_deg,
        rep.bearings_used,
        rep.spread_deg,
        rep.misalignment,
        a.output.display()
    );
    Ok(())
}
