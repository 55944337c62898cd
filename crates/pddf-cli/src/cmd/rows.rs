//! Where the bearing pipelines' rows go (`pddf bearings` on IQ and on Doppler audio,
//! `pddf live`): the bearings CSV, the pulses CSV (one pulse detector per tag) and KN5R
//! sentences. Streams written in place, whole lines, flushed every chunk; opened only
//! once every input and option has been checked, so a refused run leaves earlier files.

use super::bearings::PipelineArgs;
use crate::outfile::LineFile;
use anyhow::{Context, Result};
use pddf::bearing::{BearingWriter, PULSES_HEADER, PulseDetector, PulseOptions, PulseRecord};
use pddf::doa::BearingEstimate;
use std::io::Write;

/// The open outputs of one run.
pub struct RowSinks {
    bearings: BearingWriter<LineFile>,
    tags: Vec<f64>,
    pulses: Option<LineFile>,
    kn5r: Option<LineFile>,
    detectors: Vec<PulseDetector>,
    found: Vec<PulseRecord>,
    /// Pulses written so far.
    pub n_pulses: usize,
    /// Where each row also goes in memory (`pddf live --serve`: the localizer in the same
    /// process), as the bearings CSV gives it back.
    tap: Option<Tap>,
}

/// The rows of a run as they are made, for a consumer in the same process.
pub type Tap = std::sync::mpsc::Sender<pddf::bearing::BearingRecord>;

impl RowSinks {
    /// Opens the outputs `pipe` names for the tags at `tags` Hz (a `tag_hz` column when
    /// there are several; KN5R sentences carry one tag only).
    pub fn open(pipe: &PipelineArgs, tags: &[f64]) -> Result<RowSinks> {
        if tags.len() > 1 && pipe.kn5r.is_some() {
            anyhow::bail!("--kn5r carries one tag's bearings; give one --tag-freq");
        }
        let out = LineFile::create(pipe.output.as_deref())?;
        let bearings = if tags.len() > 1 { BearingWriter::with_tag_column(out) } else { BearingWriter::new(out) }
            .context("writing the CSV header")?;
        let pulses = match &pipe.pulses {
            Some(p) => {
                let mut f = LineFile::create(Some(p))?;
                writeln!(f, "{PULSES_HEADER}")?;
                Some(f)
            }
            None => None,
        };
        let kn5r = pipe.kn5r.as_deref().map(|p| LineFile::create(Some(p))).transpose()?;
        Ok(RowSinks {
            bearings,
            tags: tags.to_vec(),
            pulses,
            kn5r,
            detectors: vec![PulseDetector::new(PulseOptions::default()); tags.len().max(1)],
            found: Vec::new(),
            n_pulses: 0,
            tap: None,
        })
    }

    /// Sends every row also to `tap` ([`pddf::bearing::BearingRecord::from_estimate`]). A
    /// consumer that has gone (the field station failed) ends the run with an error, the
    /// rows made so far written.
    pub fn with_tap(mut self, tap: Option<Tap>) -> Self {
        self.tap = tap;
        self
    }

    /// One bearing of tag `k` (its tone level for KN5R's quality, from audio).
    pub fn row(&mut self, b: &BearingEstimate, k: usize, level: Option<f64>) -> std::io::Result<()> {
        self.detectors[k].process(b, &mut self.found);
        self.write_pulses()?;
        if let (Some(f), Some(line)) = (self.kn5r.as_mut(), pddf::bearing::kn5r::c_sentence(b, level)) {
            writeln!(f, "{line}")?;
        }
        let tag_hz = self.tags.get(k).copied().filter(|_| self.tags.len() > 1);
        self.bearings.write_tag(b, tag_hz.unwrap_or(f64::NAN))?;
        if let Some(tx) = &self.tap
            && let Some(r) = pddf::bearing::BearingRecord::from_estimate(b, tag_hz)
            && tx.send(r).is_err()
        {
            self.tap = None;
            return Err(std::io::Error::other("the field station has stopped"));
        }
        Ok(())
    }

    /// Flushes every output (whole lines).
    pub fn flush(&mut self) -> std::io::Result<()> {
        for f in [self.pulses.as_mut(), self.kn5r.as_mut()].into_iter().flatten() {
            f.flush()?;
        }
        self.bearings.flush()
    }

    /// Closes the pulses still open and flushes everything (also after a failed run, so
    /// what was made is kept).
    pub fn finish(&mut self) -> std::io::Result<()> {
        for d in self.detectors.iter_mut() {
            d.finish(&mut self.found);
        }
        self.write_pulses()?;
        self.flush()
    }

    fn write_pulses(&mut self) -> std::io::Result<()> {
        if let Some(f) = self.pulses.as_mut() {
            for p in &self.found {
                writeln!(f, "{}", p.csv_row())?;
            }
        }
        self.n_pulses += self.found.len();
        self.found.clear();
        Ok(())
    }
}

/// Refuses a bearings or pulses file that would overwrite an input or each other.
pub fn check_pipeline_outputs(pipe: &super::bearings::PipelineArgs, inputs: &[(&std::path::Path, &str)]) -> Result<()> {
    let mut outs: Vec<(&std::path::Path, &str)> = Vec::new();
    if let Some(o) = &pipe.output {
        outs.push((o, "--output"));
    }
    if let Some(p) = &pipe.pulses {
        outs.push((p, "--pulses"));
    }
    if let Some(p) = &pipe.kn5r {
        outs.push((p, "--kn5r"));
    }
    crate::outfile::check_outputs(inputs, &outs)
}
