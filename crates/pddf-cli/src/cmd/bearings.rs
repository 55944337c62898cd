//! `pddf bearings`: recording or stream → bearings CSV.

use super::RecordingArgs;
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use pddf::bearing::{BearingWriter, Calibration, run_bearings};
use pddf::doa::{BearingEstimator, CoherentConfig, CoherentEstimator, DopplerConfig, DopplerEstimator};
use pddf::iq::{FileSource, IqSource, Recording};
use std::io::Write;
use std::path::PathBuf;

/// Which estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// Maximum-likelihood fit of the array's phase pattern (the default, near the bound).
    Coherent,
    /// The paper's GNU Radio chain: FM demodulation, band-pass, DFT at the rotation rate.
    Doppler,
}

/// Options of `pddf bearings`.
#[derive(Args, Debug)]
pub struct BearingsArgs {
    /// The recording: NAME.sigmf-meta, NAME.sigmf-data, NAME, a raw file, or - for stdin.
    pub recording: PathBuf,
    /// Write the CSV here instead of standard output.
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// Estimator.
    #[arg(long, value_enum, default_value_t = Method::Coherent)]
    pub method: Method,
    /// Calibration file written by `pddf calibrate`.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Target bearings per second.
    #[arg(long, default_value_t = 330.0)]
    pub rate: f64,
    /// Integration per bearing, seconds (default: one hop, in whole rotations).
    #[arg(long)]
    pub integration: Option<f64>,
    /// Samples skipped after each antenna switch (default 0.6 µs worth).
    #[arg(long)]
    pub guard: Option<u64>,
    /// Chunk size in samples.
    #[arg(long, default_value_t = 65536, hide = true)]
    pub chunk: usize,
    #[command(flatten)]
    pub rec: RecordingArgs,
}

/// Opens the recording with overrides and calibration applied.
pub fn open_recording(path: &std::path::Path, rec: &RecordingArgs, cal: &Calibration) -> Result<Recording> {
    let mut over = rec.params()?;
    if over.switch_offset_samples.is_none() {
        over.switch_offset_samples = cal.switch_offset_samples;
    }
    Ok(Recording::open(path, &over)?)
}

/// Builds the chosen estimator.
pub fn estimator(
    rec: &Recording,
    method: Method,
    rate: f64,
    integration: Option<f64>,
    guard: Option<u64>,
) -> Result<Box<dyn BearingEstimator>> {
    Ok(match method {
        Method::Coherent => {
            let cfg = CoherentConfig {
                rate_hz: rate,
                integration_s: integration,
                guard_samples: guard,
                ..Default::default()
            };
            Box::new(CoherentEstimator::new(rec, &cfg)?)
        }
        Method::Doppler => {
            let cfg = DopplerConfig { rate_hz: rate, integration_s: integration, ..Default::default() };
            Box::new(DopplerEstimator::new(rec, &cfg)?)
        }
    })
}

/// Runs the command.
pub fn run(a: BearingsArgs) -> Result<()> {
    let cal = match &a.calibration {
        Some(p) => Calibration::load(p)?,
        None => Calibration::default(),
    };
    let rec = open_recording(&a.recording, &a.rec, &cal)?;
    let mut est = estimator(&rec, a.method, a.rate, a.integration, a.guard)?;
    let mut src = FileSource::open(&rec)?.with_chunk_samples(a.chunk);
    for n in est.notes() {
        eprintln!("pddf: {n}");
    }
    let out: Box<dyn Write> = match &a.output {
        Some(p) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("cannot create output file {}", p.display()))?,
        )),
        None => Box::new(std::io::BufWriter::new(std::io::stdout().lock())),
    };
    let mut w = BearingWriter::new(out).context("writing the CSV header")?;
    let (_, total) = src.progress();
    let pb = crate::progress::bytes_bar(total, "bearings");
    let w = std::cell::RefCell::new(&mut w);
    let summary =
        run_bearings(&mut src, est.as_mut(), &cal, &mut |b| w.borrow_mut().write(b), &mut |s: &mut dyn IqSource, _| {
            for msg in s.take_warnings() {
                pb.suspend(|| eprintln!("pddf: warning: {msg}"));
            }
            pb.set_position(s.progress().0);
            w.borrow_mut().flush()
        });
    pb.finish_and_clear();
    let summary = summary?;
    w.borrow_mut().flush()?;
    let secs = summary.samples as f64 / rec.sample_rate_hz;
    eprintln!(
        "pddf: {} bearings from {:.2} s of signal ({} with confidence ≥ 0.5)",
        summary.bearings, secs, summary.confident
    );
    if summary.samples == 0 {
        anyhow::bail!("{}: no samples", rec.data_path.display());
    }
    Ok(())
}
