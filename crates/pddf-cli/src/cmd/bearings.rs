//! `pddf bearings`: recording or stream → bearings CSV.

use super::RecordingArgs;
use crate::outfile::LineFile;
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use pddf::bearing::{BearingWriter, Calibration, PULSES_HEADER, PulseDetector, PulseOptions, run_bearings_multi};
use pddf::doa::{BearingEstimator, CoherentConfig, CoherentEstimator, DopplerConfig, DopplerEstimator};
use pddf::iq::{FileSource, IqSource, ReadAhead, Recording};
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

/// What the bearing pipeline makes and writes: shared by `pddf bearings` and `pddf live`.
#[derive(Args, Debug, Clone)]
pub struct PipelineArgs {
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
    /// Also write one row per detected tag pulse here (pulsed tags: start, width, SNR, the
    /// pulse's bearing and its σ, the period so far).
    #[arg(long)]
    pub pulses: Option<PathBuf>,
}

/// Options of `pddf bearings`.
#[derive(Args, Debug)]
pub struct BearingsArgs {
    /// The recording: NAME.sigmf-meta, NAME.sigmf-data, NAME, a raw file, or - for stdin.
    pub recording: PathBuf,
    #[command(flatten)]
    pub pipe: PipelineArgs,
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
    let cal = match &a.pipe.calibration {
        Some(p) => Calibration::load(p)?,
        None => Calibration::default(),
    };
    let rec = open_recording(&a.recording, &a.rec, &cal)?;
    let meta = pddf::iq::sigmf::sigmf_pair(&a.recording).map(|(m, _)| m);
    let mut inputs: Vec<(&std::path::Path, &str)> = vec![(&a.recording, "recording"), (&rec.data_path, "recording")];
    if let Some(m) = &meta {
        inputs.push((m, "recording's metadata"));
    }
    if let Some(c) = &a.pipe.calibration {
        inputs.push((c, "calibration"));
    }
    check_pipeline_outputs(&a.pipe, &inputs)?;
    // Read on a thread of its own, a few chunks ahead of the estimators.
    let mut src = ReadAhead::new(Box::new(FileSource::open(&rec)?.with_chunk_samples(a.chunk)), 4);
    run_source(&a, &cal, &rec, &mut src)
}

/// Refuses a bearings or pulses file that would overwrite an input or each other.
pub fn check_pipeline_outputs(pipe: &PipelineArgs, inputs: &[(&std::path::Path, &str)]) -> Result<()> {
    let mut outs: Vec<(&std::path::Path, &str)> = Vec::new();
    if let Some(o) = &pipe.output {
        outs.push((o, "--output"));
    }
    if let Some(p) = &pipe.pulses {
        outs.push((p, "--pulses"));
    }
    crate::outfile::check_outputs(inputs, &outs)
}

/// The bearing pipeline on any source (a file, standard input, a live radio): one
/// estimator per tag, the CSV row by row, the pulses file, progress, Ctrl-C.
pub fn run_source(a: &BearingsArgs, cal: &Calibration, rec: &Recording, src: &mut dyn IqSource) -> Result<()> {
    // Several tags in one capture: one estimator per tag frequency on the same stream.
    let tags: Vec<f64> = if a.rec.tag_freq.len() > 1 { a.rec.tag_freq.clone() } else { vec![rec.tag_freq_hz] };
    let mut ests = Vec::new();
    for &f in &tags {
        if !f.is_finite() || (f - rec.center_freq_hz).abs() >= rec.sample_rate_hz / 2.0 {
            anyhow::bail!(
                "tag frequency {f} Hz lies outside the captured band ({:.0} Hz ± {:.0} Hz)",
                rec.center_freq_hz,
                rec.sample_rate_hz / 2.0
            );
        }
        let r = Recording { tag_freq_hz: f, ..rec.clone() };
        ests.push(
            estimator(&r, a.pipe.method, a.pipe.rate, a.pipe.integration, a.pipe.guard)
                .with_context(|| format!("tag {f} Hz"))?,
        );
    }
    for n in ests[0].notes() {
        eprintln!("pddf: {n}");
    }
    // Outputs are opened only now, once every input and option has been read and checked,
    // so a run refused above leaves an earlier file as it was. They are streams, written in
    // place (a live run is read while it grows), whole lines only, flushed every chunk.
    let out = LineFile::create(a.pipe.output.as_deref())?;
    let tagged = tags.len() > 1;
    let mut w = if tagged { BearingWriter::with_tag_column(out) } else { BearingWriter::new(out) }
        .context("writing the CSV header")?;
    let mut pulse_out = match &a.pipe.pulses {
        Some(p) => {
            let mut f = LineFile::create(Some(p))?;
            writeln!(f, "{PULSES_HEADER}")?;
            Some(f)
        }
        None => None,
    };
    let mut detectors = vec![PulseDetector::new(PulseOptions::default()); tags.len()];
    let mut found = Vec::new();
    let mut n_pulses = 0usize;
    let (_, total) = src.progress();
    let pb = crate::progress::bytes_bar(total, "bearings");
    let w = std::cell::RefCell::new(&mut w);
    let pulse_out = std::cell::RefCell::new(&mut pulse_out);
    let mut write_pulses = |found: &mut Vec<pddf::bearing::PulseRecord>| -> std::io::Result<()> {
        if let Some(f) = pulse_out.borrow_mut().as_mut() {
            for p in found.iter() {
                writeln!(f, "{}", p.csv_row())?;
            }
        }
        n_pulses += found.len();
        found.clear();
        Ok(())
    };
    let mut refs: Vec<&mut dyn pddf::doa::BearingEstimator> =
        ests.iter_mut().map(|e| &mut **e as &mut dyn pddf::doa::BearingEstimator).collect();
    let summary = run_bearings_multi(
        src,
        &mut refs,
        cal,
        &mut |b, k| {
            detectors[k].process(b, &mut found);
            write_pulses(&mut found)?;
            w.borrow_mut().write_tag(b, tags[k])
        },
        &mut |s: &mut dyn IqSource, _| {
            if crate::interrupted() {
                return Err(std::io::Error::new(std::io::ErrorKind::Interrupted, "interrupted"));
            }
            for msg in s.take_warnings() {
                pb.suspend(|| eprintln!("pddf: warning: {msg}"));
            }
            pb.set_position(s.progress().0);
            if let Some(f) = pulse_out.borrow_mut().as_mut() {
                f.flush()?;
            }
            w.borrow_mut().flush()
        },
    );
    pb.finish_and_clear();
    // Whatever happened, keep the pulse still open and everything already written.
    for d in detectors.iter_mut() {
        d.finish(&mut found);
    }
    write_pulses(&mut found)?;
    if let Some(f) = pulse_out.borrow_mut().as_mut() {
        f.flush()?;
    }
    w.borrow_mut().flush()?;
    let summary = match summary {
        Err(_) if crate::interrupted() => return Ok(()),
        s => s?,
    };
    if let Some(p) = &a.pipe.pulses {
        eprintln!("pddf: {n_pulses} tag pulses written to {}", p.display());
    }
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
