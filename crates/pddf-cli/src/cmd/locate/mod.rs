//! `pddf locate`: bearings + track → the tag's position with its 95 % ellipse.
//!
//! The options ([`args`]) become a library [`LocateJob`] and the files to write
//! ([`Outputs`]); [`execute`] prepares the job, runs the localizer and writes the
//! estimates as they come, then the map files ([`report`]).

mod args;
mod report;
mod several;

pub use args::{FormatArg, FrameArg, HeadingArg, LocateArgs, LossArg, MethodArg, MotionArg, PresetArg};
pub(super) use report::{check_locate_outputs, println_final};

use crate::outfile::AtomicFile;
use anyhow::{Context, Result, bail};
use pddf::gps::TrackOptions;
use pddf::gps::pose::HeadingMode;
use pddf::localize::batch::Loss;
use pddf::localize::job::{LocateJob, Said, Search};
use pddf::localize::locate::{LocateConfig, LocateResult, Method, Motion, Preset, locate_until};
use pddf::localize::range::line_of_position;
use pddf::output::{ESTIMATES_HEADER, write_estimate, write_estimate_json};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The files a run writes (besides messages), and the truth it is scored against.
#[derive(Debug, Clone)]
pub struct Outputs {
    /// Estimates CSV or JSON lines (standard output when `None`).
    pub estimates: Option<PathBuf>,
    /// Their format.
    pub format: FormatArg,
    /// GeoJSON of the track, rays, estimate and ellipse.
    pub geojson: Option<PathBuf>,
    /// The same as KML.
    pub kml: Option<PathBuf>,
    /// A PNG map (and `MAP-error.png` with a truth).
    pub map: Option<PathBuf>,
    /// A truth CSV (from `pddf simulate survey`).
    pub truth: Option<PathBuf>,
    /// The run summary, JSON (docs/reference.md, "Run summary").
    pub summary: Option<PathBuf>,
    /// The plots' title (default: "pddf locate: " and the bearings file's name).
    pub title: Option<String>,
}

/// What a run of the localizer produced, for callers that go on with it (the demo).
pub struct Located {
    /// The localizer's result.
    pub result: LocateResult,
    /// The run's local frame.
    pub frame: pddf::geo::LocalFrame,
    /// The first fix of the (first) track, east/north m.
    pub first_fix: Option<(f64, f64)>,
    /// The truth's last tag position in the local frame, with a truth.
    pub truth_en: Option<(f64, f64)>,
    /// Wall time of the estimation, s.
    pub elapsed_s: f64,
    /// What the inputs gave (for the run summary).
    pub inputs: pddf::output::summary::InputSummary,
    /// Each platform of a run over several (for the run summary).
    pub platforms: Vec<pddf::output::summary::PlatformSummary>,
}

/// The library configuration the options ask for (the search square is the job's).
pub(super) fn locate_config(a: &LocateArgs) -> Result<LocateConfig> {
    Ok(LocateConfig {
        method: if a.method == MethodArg::Batch { Method::Batch } else { Method::Filter },
        preset: if a.preset == PresetArg::Paper { Preset::Paper } else { Preset::Default },
        particles: a.particles,
        seed: a.seed,
        motion: match a.motion {
            MotionArg::Stationary => Motion::Stationary,
            MotionArg::RandomWalk => Motion::RandomWalk(a.speed_scale),
        },
        wedge: a.wedge,
        heading_offset: !a.no_heading_offset,
        heading_offset_sd_deg: a.heading_offset_sd,
        heading_offset_always: a.heading_offset_always,
        gps: pddf::localize::gps_error::GpsConfig { sd_m: a.gps_sd, correlation_s: a.gps_correlation },
        loss: match a.loss {
            LossArg::Andrews => Loss::Andrews,
            LossArg::Huber => Loss::Huber,
            LossArg::Mle | LossArg::Pddf => {
                bail!("--loss mle and --loss pddf are estimators for fixes from towers: give --stations")
            }
        },
        paper_sigma_deg: a.paper_sigma,
        heading_ambiguity: a.heading_ambiguity,
        windows: pddf::localize::WindowOptions { min_confidence: a.min_confidence, ..Default::default() },
        ..LocateConfig::default()
    })
}

/// The library job the options describe.
pub(super) fn job(a: &LocateArgs) -> Result<LocateJob> {
    let center_latlon = a.center.as_deref().map(|c| super::pair(c, "--center")).transpose()?;
    Ok(LocateJob {
        bearings: a.bearings().to_path_buf(),
        track: a.track().to_path_buf(),
        heading_file: match &a.heading {
            Some(HeadingArg::Csv(p)) => Some(p.clone()),
            _ => None,
        },
        track_options: track_options(a),
        tag_freq_hz: a.tag_freq,
        time_offset: a.time_offset,
        search: Search { grid_size_m: a.grid_size, center_latlon },
        config: locate_config(a)?,
    })
}

/// How the track becomes poses: the gap limit and where the heading comes from (none for
/// world azimuths; the course over ground for the paper preset, as the paper did).
pub(super) fn track_options(a: &LocateArgs) -> TrackOptions {
    let heading = match a.heading {
        _ if a.bearing_frame == FrameArg::World => HeadingMode::North,
        Some(HeadingArg::Auto) => HeadingMode::Auto,
        Some(HeadingArg::File | HeadingArg::Csv(_)) => HeadingMode::File,
        Some(HeadingArg::Cog) => HeadingMode::Cog,
        None if a.preset == PresetArg::Paper => HeadingMode::Cog,
        None => HeadingMode::Auto,
    };
    let declination_deg = if heading == HeadingMode::North { a.declination } else { 0.0 };
    a.attitude.apply(TrackOptions { max_gap_s: a.max_gap, heading, declination_deg, ..Default::default() })
}

/// The files the options name.
pub(super) fn outputs(a: &LocateArgs) -> Outputs {
    Outputs {
        estimates: a.output.clone(),
        format: a.format,
        geojson: a.geojson.clone(),
        kml: a.kml.clone(),
        map: a.map.clone(),
        truth: a.truth.clone(),
        summary: a.summary.clone(),
        title: None,
    }
}

/// Runs `pddf locate`.
pub fn run(a: LocateArgs) -> Result<()> {
    if let Some(st) = &a.stations {
        // Stations alone give a series of fixes; beside a track, or with a walking tag
        // (the animal's path through the filter), one run of the localizer.
        if a.track.is_empty() && a.motion == MotionArg::Stationary {
            return super::stations::run(&a, st);
        }
        return several::run(&a);
    }
    if a.several() {
        return several::run(&a);
    }
    if a.follow {
        return super::follow::follow(&a);
    }
    if a.declination != 0.0 && a.bearing_frame != FrameArg::World {
        bail!(
            "--declination turns world azimuths read off a magnetic compass (--bearing-frame world, or --stations); \
             relative bearings and a track's heading are taken as true"
        );
    }
    let track = a.track().to_string_lossy();
    if track.starts_with("tcp://") || track.starts_with("mavlink:") {
        bail!("a live track ({}) needs --follow", a.track().display());
    }
    let (job, outs) = (job(&a)?, outputs(&a));
    let l = execute(&job, &outs, false)?;
    report::report(&job.config, a.crlb, &l, outs.summary.as_deref())
}

/// Reads the inputs, runs the localizer, writes the estimates and the map files; `quiet`
/// leaves out the notes on the inputs (the progress bar stays).
pub fn execute(job: &LocateJob, outs: &Outputs, quiet: bool) -> Result<Located> {
    check_locate_outputs(job, outs)?;
    // The truth first: a bad truth file is said before the whole filter has run.
    let truth_ll = outs.truth.as_deref().map(pddf::sim::files::read_truth_position).transpose()?;
    let p = job.prepare(&mut |s| match s {
        Said::Warning(w) => eprintln!("pddf: warning: {w}"),
        Said::Note(n) if !quiet => eprintln!("pddf: {n}"),
        Said::Note(_) => {}
    })?;
    let mut w = EstimateWriter::create(outs, p.poses.clone())?;
    let t0 = std::time::Instant::now();
    let r = locate_until(&p.bearings, &p.poses, &p.config, &mut |e, i, n| w.step(e, i, n), &crate::interrupted)?;
    let out = w.finish()?;
    let elapsed_s = t0.elapsed().as_secs_f64();
    let truth_en = truth_ll.map(|(la, lo)| p.poses.frame.en(la, lo));
    let name = job.bearings.file_name().and_then(|s| s.to_str()).unwrap_or("");
    report::write_maps(name, outs, &r, &p.poses.frame, &[report::path_of(&p.poses)], truth_en)?;
    out.commit()?;
    let inputs = pddf::output::summary::InputSummary::of(&p);
    let first_fix = p.poses.fixes_en().next().map(|(_, e, n)| (e, n));
    Ok(Located { result: r, frame: p.poses.frame, first_fix, truth_en, elapsed_s, inputs, platforms: Vec::new() })
}

/// The estimates written as they are made, with the progress bar: into a file beside the
/// destination, renamed over it only when the run succeeds (or is stopped by a signal,
/// with every estimate made so far), so a failed run leaves an earlier estimates file as
/// it was.
pub(super) struct EstimateWriter {
    out: AtomicFile,
    json: bool,
    /// The platform's poses: each row's line of position is seen from where it was.
    poses: pddf::gps::PoseTrack,
    werr: Option<std::io::Error>,
    pb: indicatif::ProgressBar,
}

impl EstimateWriter {
    /// Opens the estimates output of `outs` (standard output without one), header written.
    pub(super) fn create(outs: &Outputs, poses: pddf::gps::PoseTrack) -> Result<EstimateWriter> {
        let pb = crate::progress::count_bar(0, "locating");
        let mut out = AtomicFile::create(outs.estimates.as_deref().unwrap_or(Path::new("-")))?;
        let json = outs.format == FormatArg::Jsonl;
        if !json {
            writeln!(out, "{ESTIMATES_HEADER}")?;
        }
        Ok(EstimateWriter { out, json, poses, werr: None, pb })
    }

    /// Writes estimate `i` of `n`; the first write error is kept for [`Self::finish`].
    pub(super) fn step(&mut self, e: &pddf::localize::Estimate, i: usize, n: usize) {
        let lop = self.poses.position_near(e.t_us).map(|from| line_of_position(e, from));
        let frame = &self.poses.frame;
        if self.werr.is_none()
            && let Err(x) = if self.json {
                write_estimate_json(&mut self.out, frame, e, lop.as_ref()).and_then(|_| self.out.flush())
            } else {
                write_estimate(&mut self.out, frame, e, lop.as_ref())
            }
        {
            self.werr = Some(x);
        }
        if i == 1 {
            self.pb.set_length(n as u64);
        }
        self.pb.set_position(i as u64);
    }

    /// The file, to commit once the map files are written; an error if a write failed.
    pub(super) fn finish(self) -> Result<AtomicFile> {
        self.pb.finish_and_clear();
        match self.werr {
            Some(e) => Err(e).context("writing estimates"),
            None => Ok(self.out),
        }
    }
}
