//! `pddf calibrate`: switch offset and mounting offset from a known bearing.

use super::RecordingArgs;
use anyhow::Result;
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
    #[arg(long, value_parser = super::finite_in(-360.0, 720.0), allow_hyphen_values = true)]
    pub bearing: f64,
    /// Where to write the calibration TOML (its folder is made if need be).
    #[arg(long, short, default_value = "pddf-out/calibration.toml")]
    pub output: PathBuf,
    /// Seconds of the recording to use.
    #[arg(long, default_value_t = 1.0, value_parser = super::finite_in(0.01, 600.0))]
    pub seconds: f64,
    #[command(flatten)]
    pub rec: RecordingArgs,
}

/// Runs the command.
pub fn run(a: CalibrateArgs) -> Result<()> {
    let rec = Recording::open(&a.recording, &a.rec.params()?)?;
    let meta = pddf::iq::sigmf::sigmf_pair(&a.recording).map(|(m, _)| m);
    let mut inputs: Vec<(&std::path::Path, &str)> = vec![(&a.recording, "recording"), (&rec.data_path, "recording")];
    if let Some(m) = &meta {
        inputs.push((m, "recording's metadata"));
    }
    crate::outfile::check_outputs(&inputs, &[(&a.output, "--output")])?;
    if let Some(dir) = a.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("cannot create the folder {}: {e}", dir.display()))?;
    }
    crate::outfile::check_writable(&a.output, "--output")?;
    let max = (a.seconds.max(0.01) * rec.sample_rate_hz) as usize;
    let rep = calibrate(&rec, a.bearing, &CoherentConfig::default(), max)?;
    crate::outfile::write_atomic(&a.output, rep.calibration.to_toml().as_bytes())?;
    eprintln!(
        "pddf: switch offset {} samples, bearing offset {:+.2}° (added to every bearing; {} bearings, spread {:.2}°, misalignment {:.3}); written to {}",
        rep.calibration.switch_offset_samples.unwrap_or(0),
        rep.calibration.bearing_offset_deg,
        rep.bearings_used,
        rep.spread_deg,
        rep.misalignment,
        a.output.display()
    );
    Ok(())
}
