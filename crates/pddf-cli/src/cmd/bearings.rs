//! `pddf bearings`: recording or stream → bearings CSV.

use super::RecordingArgs;
use super::rows::RowSinks;
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use pddf::bearing::{Calibration, run_bearings_multi};
use pddf::channelize::band::BandSurvey;
use pddf::channelize::{FrontEnd, front_end};
use pddf::doa::BearingEstimator;
use pddf::iq::{FileSource, IqSource, ReadAhead, Recording};
use std::path::PathBuf;

/// Which estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// Maximum-likelihood fit of the array's phase pattern (the default, near the bound).
    Coherent,
    /// The paper's GNU Radio chain: FM demodulation, band-pass, DFT at the rotation rate.
    Doppler,
}

/// The channel of a Doppler DF WAV that holds the receiver's audio.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AudioChannelArg {
    /// Left.
    Left,
    /// Right.
    Right,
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
    /// Target bearings per second [default: 330; 25 for Doppler audio].
    #[arg(long, value_parser = super::finite_in(1e-3, 1e6))]
    pub rate: Option<f64>,
    /// Seconds of signal behind each bearing (longer: more accurate, slower to follow a
    /// change) [default: the time between bearings, in whole turns of the switch; 0.04 s
    /// for Doppler audio].
    #[arg(long, value_parser = super::finite_in(1e-6, 3600.0))]
    pub integration: Option<f64>,
    /// Samples skipped after each antenna switch, while the signal settles [default:
    /// 0.6 µs worth].
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=1_000_000))]
    pub guard: Option<u64>,
    /// Also write one row per detected tag pulse here (pulsed tags: start, width, SNR, the
    /// pulse's bearing and its σ, the period so far).
    #[arg(long)]
    pub pulses: Option<PathBuf>,
    /// Also write each bearing as a KN5R-RDF "C" sentence here (a file, a FIFO or a
    /// serial port): bearing, quality and time for the displays of classic Doppler units.
    #[arg(long)]
    pub kn5r: Option<PathBuf>,
    /// Find the tag's carrier within ±5 kHz of --tag-freq and follow it (a cheap tag's
    /// crystal is off, or drifts with temperature): without it a tag 300 Hz off is lost.
    /// Costs throughput (the stream is mixed again); one tag only.
    #[arg(long)]
    pub track_carrier: bool,
}

/// Options of `pddf bearings`.
#[derive(Args, Debug)]
pub struct BearingsArgs {
    /// The recording: NAME.sigmf-meta, NAME.sigmf-data, NAME, a raw file, - for stdin, or
    /// a classic Doppler DF unit's stereo audio, FILE.wav.
    pub recording: PathBuf,
    /// Doppler audio (FILE.wav): the channel with the receiver's audio; the other holds
    /// the switcher's north pulses.
    #[arg(long, value_enum, default_value_t = AudioChannelArg::Left)]
    pub audio_channel: AudioChannelArg,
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
    let method = match method {
        Method::Coherent => pddf::doa::Method::Coherent,
        Method::Doppler => pddf::doa::Method::Doppler,
    };
    let opts = pddf::doa::EstimatorOptions { rate_hz: rate, integration_s: integration, guard_samples: guard };
    Ok(pddf::doa::estimator(rec, method, &opts)?)
}

/// Runs the command.
pub fn run(a: BearingsArgs) -> Result<()> {
    let cal = match &a.pipe.calibration {
        Some(p) => Calibration::load(p)?,
        None => Calibration::default(),
    };
    if a.recording.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("wav")) {
        return super::audio::run(&a, &cal);
    }
    let mut rec = open_recording(&a.recording, &a.rec, &cal)?;
    let meta = pddf::iq::sigmf::sigmf_pair(&a.recording).map(|(m, _)| m);
    let mut inputs: Vec<(&std::path::Path, &str)> = vec![(&a.recording, "recording"), (&rec.data_path, "recording")];
    if let Some(m) = &meta {
        inputs.push((m, "recording's metadata"));
    }
    if let Some(c) = &a.pipe.calibration {
        inputs.push((c, "calibration"));
    }
    super::rows::check_pipeline_outputs(&a.pipe, &inputs)?;
    let stdin = a.recording == std::path::Path::new("-");
    let stored = meta.as_deref().map(pddf::iq::RecordingParams::from_sigmf_meta).transpose()?;
    if a.rec.start.is_none() && !stdin && stored.as_ref().is_none_or(|p| p.start_us.is_none()) {
        anyhow::bail!(
            "{}: the recording's start time cannot be known ({}): give --start (ISO 8601 UTC such as \
             2026-12-14T09:00:00Z, or UNIX seconds), or the bearings will never line up with a GPS track",
            a.recording.display(),
            if meta.is_some() { "no captures[0].core:datetime" } else { "a raw file holds none" }
        );
    }
    let file = if stdin && a.rec.start.is_none() {
        // A live pipe: the host's UTC clock when the first samples arrive, less what was
        // already waiting in the pipe.
        let (reader, rec2) = pddf::iq::reader::stamp_on_arrival(std::io::stdin(), &rec)?;
        eprintln!(
            "pddf: standard input: no --start, so bearings are stamped from this host's UTC clock; first sample at {}",
            pddf::iq::format_time_us(rec2.start_us)
        );
        let clock = pddf::iq::StreamClock { start_us: rec2.start_us, sample_rate_hz: rec2.sample_rate_hz };
        let src = FileSource::from_reader(reader, rec2.data_path.clone(), rec2.datatype, clock, None);
        rec = rec2;
        src
    } else {
        FileSource::open(&rec)?
    };
    // Read on a thread of its own, a few chunks ahead of the estimators.
    let src = ReadAhead::new(Box::new(file.with_chunk_samples(a.chunk)), 4);
    let known = a.rec.switch_offset.is_some()
        || cal.switch_offset_samples.is_some()
        || stored.as_ref().is_some_and(|p| p.switch_offset_samples.is_some());
    run_locked(&a, &cal, &rec, Box::new(src), !known, None, None)
}

/// [`run_source`], with the switch phase found blind and kept ([`SwitchLock`]) when
/// `blind` (no offset is known: a raw stream, metadata without one, a radio without a
/// calibration); `transfer_samples` is the source's transfer size where drops are whole
/// transfers.
pub fn run_locked(
    a: &BearingsArgs,
    cal: &Calibration,
    rec: &Recording,
    src: Box<dyn IqSource>,
    blind: bool,
    transfer_samples: Option<u64>,
    tap: Option<super::rows::Tap>,
) -> Result<()> {
    if a.pipe.track_carrier && a.rec.tag_freq.len() > 1 {
        anyhow::bail!("--track-carrier follows one tag's carrier; give one --tag-freq");
    }
    let fe = FrontEnd { track_carrier: a.pipe.track_carrier, blind, transfer_samples };
    let (mut src, rec) = front_end(src, rec, &fe, &mut |m| eprintln!("pddf: {m}"))?;
    run_source(a, cal, &rec, &mut *src, tap)
}

/// The bearing pipeline on any source (a file, standard input, a live radio): one
/// estimator per tag, the CSV row by row, the pulses file, progress, Ctrl-C; each row
/// also into `tap` where given.
pub fn run_source(
    a: &BearingsArgs,
    cal: &Calibration,
    rec: &Recording,
    src: &mut dyn IqSource,
    tap: Option<super::rows::Tap>,
) -> Result<()> {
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
            estimator(&r, a.pipe.method, a.pipe.rate.unwrap_or(330.0), a.pipe.integration, a.pipe.guard)
                .with_context(|| format!("tag {f} Hz"))?,
        );
    }
    for n in ests[0].notes() {
        eprintln!("pddf: {n}");
    }
    let sinks = std::cell::RefCell::new(RowSinks::open(&a.pipe, &tags)?.with_tap(tap));
    let (_, total) = src.progress();
    let pb = crate::progress::bytes_bar(total, "bearings");
    let mut refs: Vec<&mut dyn pddf::doa::BearingEstimator> =
        ests.iter_mut().map(|e| &mut **e as &mut dyn pddf::doa::BearingEstimator).collect();
    // The whole band looked at beside the estimators, for the hint below.
    let mut src = Tapped { inner: src, survey: BandSurvey::new(rec.sample_rate_hz) };
    let summary = run_bearings_multi(
        &mut src,
        &mut refs,
        cal,
        &mut |b, k| sinks.borrow_mut().row(b, k, None),
        &mut |s: &mut dyn IqSource, _| {
            if crate::interrupted() {
                return Err(std::io::Error::new(std::io::ErrorKind::Interrupted, "interrupted"));
            }
            for msg in s.take_warnings() {
                pb.suspend(|| eprintln!("pddf: warning: {msg}"));
            }
            for msg in s.take_notes() {
                pb.suspend(|| eprintln!("pddf: {msg}"));
            }
            pb.set_position(s.progress().0);
            sinks.borrow_mut().flush()
        },
    );
    pb.finish_and_clear();
    // Whatever happened, keep the pulse still open and everything already written.
    let mut sinks = sinks.into_inner();
    sinks.finish()?;
    let summary = match summary {
        Err(_) if crate::interrupted() => return Ok(()),
        s => s?,
    };
    if let Some(p) = &a.pipe.pulses {
        eprintln!("pddf: {} tag pulses written to {}", sinks.n_pulses, p.display());
    }
    let secs = summary.samples as f64 / rec.sample_rate_hz;
    eprintln!(
        "pddf: {} bearings from {:.2} s of signal ({} with confidence ≥ 0.5)",
        summary.bearings, secs, summary.confident
    );
    if summary.samples == 0 {
        anyhow::bail!("{}: no samples", rec.data_path.display());
    }
    if summary.confident * 100 < summary.bearings.max(1) {
        eprintln!("pddf: warning: {}", no_tag_hint(&src.survey, rec, &tags));
    }
    Ok(())
}

/// What to say when (almost) no bearing is confident: the strongest carrier in the band
/// and how far it is from the tag frequencies asked for, or that nothing stands out.
fn no_tag_hint(survey: &BandSurvey, rec: &Recording, tags: &[f64]) -> String {
    let mhz = |f: f64| format!("{:.4} MHz", f / 1e6);
    match survey.strongest() {
        Some(c) => {
            let f = rec.center_freq_hz + c.offset_hz;
            let near = tags.iter().copied().min_by(|a, b| (a - f).abs().total_cmp(&(b - f).abs())).unwrap_or(f);
            format!(
                "almost no bearing is confident. The strongest carrier in the band is at {} ({:.0} dB above the \
                 noise floor), {:+.1} kHz from --tag-freq {}: if that is the tag, give --tag-freq {:.4}M (a crystal \
                 a few hundred Hz off: --track-carrier)",
                mhz(f),
                c.above_median_db,
                (f - near) / 1e3,
                mhz(near),
                f / 1e6
            )
        }
        None => format!(
            "almost no bearing is confident, and no carrier stands out of the noise anywhere in the band ({} ± {:.0} \
             kHz): is the tag on and in range, the antenna connected, the gain high enough?",
            mhz(rec.center_freq_hz),
            rec.sample_rate_hz / 2e3
        ),
    }
}

/// A source whose chunks the band survey sees on their way to the estimators.
struct Tapped<'a> {
    inner: &'a mut dyn IqSource,
    survey: BandSurvey,
}

impl IqSource for Tapped<'_> {
    fn clock(&self) -> pddf::iq::StreamClock {
        self.inner.clock()
    }

    fn read_chunk(&mut self, chunk: &mut pddf::iq::IqChunk) -> pddf::error::Result<bool> {
        let more = self.inner.read_chunk(chunk)?;
        if more {
            self.survey.process(chunk);
        }
        Ok(more)
    }

    fn take_warnings(&mut self) -> Vec<String> {
        self.inner.take_warnings()
    }

    fn take_notes(&mut self) -> Vec<String> {
        self.inner.take_notes()
    }

    fn progress(&self) -> (u64, Option<u64>) {
        self.inner.progress()
    }
}
