//! `pddf locate`: bearings + track → the tag's position with its 95 % ellipse.

use super::{finite_in, pair};
use crate::outfile::{AtomicFile, check_outputs, check_writable, write_atomic};
use crate::plot;
use anyhow::{Context, Result, bail};
use clap::builder::TypedValueParser as _;
use clap::{Args, ValueEnum};
use pddf::bearing::{read_bearings, select_tag};
use pddf::gps::pose::HeadingMode;
use pddf::gps::{PoseTrack, TrackOptions, load_track};
use pddf::localize::batch::{self, BatchConfig, Loss};
use pddf::localize::locate::{LocateConfig, LocateResult, Method, Motion, Preset, locate_until};
use pddf::output::{ESTIMATES_HEADER, MapData, ellipse_ring, write_estimate, write_estimate_json};
use std::io::Write;
use std::path::{Path, PathBuf};

/// `--time-offset`: seconds, or estimated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeOffset {
    /// This many seconds.
    Seconds(f64),
    /// Estimated from the data.
    Auto,
}

fn time_offset_arg(s: &str) -> Result<TimeOffset, String> {
    if s.trim().eq_ignore_ascii_case("auto") {
        return Ok(TimeOffset::Auto);
    }
    finite_in(-1e10, 1e10)(s).map(TimeOffset::Seconds).map_err(|e| format!("{e} (or auto)"))
}

/// Estimators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// The particle filter.
    Filter,
    /// Robust batch maximum likelihood.
    Batch,
}

/// Filter presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PresetArg {
    /// Ours: every bearing, confidence-weighted, heading offset estimated, resample–move.
    Default,
    /// The paper's filter: 1 Hz, Gaussian, velocity Brownian motion, course as heading.
    Paper,
}

/// Estimates output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// The estimates CSV.
    Csv,
    /// One JSON object per line.
    Jsonl,
}

/// Tag motion models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MotionArg {
    /// The tag does not move.
    Stationary,
    /// Brownian motion with `--speed-scale` m/√s.
    RandomWalk,
}

/// What the bearings are measured from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FrameArg {
    /// Clockwise from the array's forward axis (pddf's own bearings).
    Relative,
    /// World azimuths, clockwise from true north (towers, hand-held Yagis, most DF tools).
    World,
}

/// Heading sources.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum HeadingArg {
    /// The track's heading if any, else the course over ground.
    Auto,
    /// The track's heading only.
    File,
    /// The course over ground.
    Cog,
    /// A heading CSV (`timestamp_us,heading_deg`: a compass, IMU or autopilot), which
    /// overrides the track's heading where both exist.
    Csv(PathBuf),
}

fn heading_arg(s: &str) -> Result<HeadingArg, String> {
    Ok(match s {
        "auto" => HeadingArg::Auto,
        "file" => HeadingArg::File,
        "cog" => HeadingArg::Cog,
        path => HeadingArg::Csv(PathBuf::from(path)),
    })
}

impl LocateArgs {
    /// The track's path (clap requires it unless --stations is given, which returns
    /// before any track is read).
    pub fn track(&self) -> &Path {
        self.track.as_deref().unwrap_or(Path::new(""))
    }
}

/// Options of `pddf locate`.
#[derive(Args, Debug)]
pub struct LocateArgs {
    /// Bearings CSV.
    #[arg(long)]
    pub bearings: PathBuf,
    /// Track: CSV, GPX, NMEA or a KrakenSDR CSV (not needed with --stations).
    #[arg(long, required_unless_present = "stations")]
    pub track: Option<PathBuf>,
    /// Fixed stations (towers): `station,lat_deg,lon_deg[,alt_m][,heading_deg]`. The
    /// bearings then carry a `station` column (and may carry `fix`); one fix per group,
    /// by Lenth's estimators (--loss), instead of the particle filter over a track.
    #[arg(long)]
    pub stations: Option<PathBuf>,
    /// With --stations given as `easting_m,northing_m`: their UTM zone and hemisphere,
    /// e.g. 13N.
    #[arg(long)]
    pub utm_zone: Option<String>,
    /// With --stations and no `fix` column: bearings within this many seconds of a
    /// group's first one form one fix.
    #[arg(long, default_value_t = 60.0, value_parser = super::finite_in(1e-3, 1e7))]
    pub fix_window: f64,
    /// Estimates CSV (default: standard output).
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// Estimates as CSV (DESIGN.md) or JSON lines, one per filter step as it is made.
    #[arg(long, value_enum, default_value_t = FormatArg::Csv)]
    pub format: FormatArg,
    /// Follow growing bearings and track files (a live run): fuse new rows as they arrive,
    /// emit each estimate at once, stop at Ctrl-C or after --follow-timeout s with nothing new.
    #[arg(long)]
    pub follow: bool,
    /// With --follow: seconds without new rows before the run ends.
    #[arg(long, default_value_t = 10.0, value_parser = finite_in(0.0, 1e7))]
    pub follow_timeout: f64,
    /// Particles.
    #[arg(long, default_value_t = 100_000, value_parser = clap::value_parser!(u64).range(100..=20_000_000).map(|v| v as usize))]
    pub particles: usize,
    /// Estimator.
    #[arg(long, value_enum, default_value_t = MethodArg::Filter)]
    pub method: MethodArg,
    /// Filter preset.
    #[arg(long, value_enum, default_value_t = PresetArg::Default)]
    pub preset: PresetArg,
    /// Tag motion model.
    #[arg(long, value_enum, default_value_t = MotionArg::Stationary)]
    pub motion: MotionArg,
    /// Speed scale of the random walk, m/√s (how far the tag wanders: about this many
    /// metres in the first second, ten times as far in a hundred seconds).
    #[arg(long, default_value_t = 0.1, value_parser = finite_in(0.0, 100.0))]
    pub speed_scale: f64,
    /// Side of the starting square, m, inside which the tag is looked for (the paper used
    /// 200 and 2000). Default: the track's extent with 1.5 km of reach on every side
    /// (with --center or --preset paper: 2000 m).
    #[arg(long, value_parser = finite_in(1.0, 1e6))]
    pub grid_size: Option<f64>,
    /// Centre of the starting square "lat,lon" (default: the middle of the track's
    /// extent; with --grid-size or --preset paper: the first fix).
    #[arg(long)]
    pub center: Option<String>,
    /// Start from a wedge along the first confident bearings instead of the square.
    #[arg(long)]
    pub wedge: bool,
    /// Do not estimate the heading offset (a constant error of the heading: an array
    /// mounted a few degrees off, a compass error); take the heading as exact.
    #[arg(long)]
    pub no_heading_offset: bool,
    /// How far off the heading may plausibly be (1-σ of the heading offset), degrees.
    #[arg(long, default_value_t = 10.0, value_parser = finite_in(0.0, 180.0))]
    pub heading_offset_sd: f64,
    /// Where the heading comes from: auto (the track's, else the course over ground), file
    /// (the track's only), cog (the course over ground; the paper preset's), or a heading
    /// CSV FILE (`timestamp_us,heading_deg` from a compass, IMU or autopilot), which
    /// overrides the track's heading where both exist.
    #[arg(long, value_parser = heading_arg)]
    pub heading: Option<HeadingArg>,
    /// What the bearings are measured from: the array's forward axis, or true north
    /// (then no heading is needed, and a platform that stands still keeps its bearings).
    #[arg(long, value_enum, default_value_t = FrameArg::Relative)]
    pub bearing_frame: FrameArg,
    /// Seconds added to every bearing's timestamp, when the bearings' clock differs from
    /// the track's (DESIGN.md, "Time"), or `auto` to estimate it (within ±30 s) from how
    /// well the bearings meet; needs a path whose turn rate changes (not a straight line or
    /// a plain circle).
    #[arg(long, value_parser = time_offset_arg, allow_hyphen_values = true)]
    pub time_offset: Option<TimeOffset>,
    /// Longest GPS gap bridged, s.
    #[arg(long, default_value_t = 15.0, value_parser = finite_in(0.0, 1e6))]
    pub max_gap: f64,
    /// The tag to locate, in a bearings file of several (a `tag_hz` column, or a
    /// KrakenSDR file's channels): its frequency, e.g. 150.1M.
    #[arg(long, value_parser = super::radio_freq)]
    pub tag_freq: Option<f64>,
    /// Bearings below this confidence are not used.
    #[arg(long, default_value_t = 0.2, value_parser = finite_in(0.0, 1.0))]
    pub min_confidence: f64,
    /// The bearings are known only up to a rotation by a multiple of 360°/M (bearings from
    /// a blind switch lock, which cannot tell which dwell is antenna 0): give M (the
    /// antennas) and the rotation the data fit best is found and applied first.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=16))]
    pub heading_ambiguity: u32,
    /// The paper preset's Gaussian bearing σ, degrees (its "variance can be adjusted").
    #[arg(long, default_value_t = 10.0, value_parser = finite_in(0.01, 180.0))]
    pub paper_sigma: f64,
    /// Batch loss.
    #[arg(long, value_enum, default_value_t = LossArg::Huber)]
    pub loss: LossArg,
    /// Print the Cramér–Rao bound: the smallest position error any unbiased estimator
    /// could reach from these bearings and this geometry (at the truth with --truth, else
    /// at the estimate).
    #[arg(long)]
    pub crlb: bool,
    /// Truth CSV (from `pddf simulate survey`): prints the error, adds an error plot.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// GeoJSON output.
    #[arg(long)]
    pub geojson: Option<PathBuf>,
    /// KML output.
    #[arg(long)]
    pub kml: Option<PathBuf>,
    /// PNG map (with --truth also FILE-error.png).
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Losses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LossArg {
    /// Lenth's maximum likelihood (with --stations only).
    Mle,
    /// Huber.
    Huber,
    /// Andrews' sine.
    Andrews,
}

/// The last tag position of a truth CSV, as latitude/longitude.
pub fn read_truth(path: &Path) -> Result<(f64, f64)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let (Some(ilat), Some(ilon)) =
        (header.iter().position(|c| *c == "tag_lat_deg"), header.iter().position(|c| *c == "tag_lon_deg"))
    else {
        bail!("{}: line 1: truth CSV needs tag_lat_deg and tag_lon_deg columns", path.display());
    };
    let last = lines.rfind(|l| !l.trim().is_empty()).with_context(|| format!("{}: no truth rows", path.display()))?;
    let f: Vec<&str> = last.split(',').collect();
    let get = |k: usize| f.get(k).and_then(|s| s.parse::<f64>().ok()).filter(|v| v.is_finite());
    match (get(ilat), get(ilon)) {
        (Some(a), Some(b)) => Ok((a, b)),
        _ => bail!("{}: last row: unreadable tag position", path.display()),
    }
}

/// `pddf locate` options from a command line (without the program and subcommand names):
/// the demo runs the localizer through exactly what a user would type.
pub fn parse_args<I: IntoIterator<Item = String>>(argv: I) -> Result<LocateArgs> {
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        a: LocateArgs,
    }
    use clap::Parser;
    let it = std::iter::once("pddf locate".to_string()).chain(argv);
    Ok(Cli::try_parse_from(it)?.a)
}

/// What a run of the localizer produced, for callers that go on with it (the demo).
pub struct Located {
    /// The localizer's result.
    pub result: LocateResult,
    /// The track's poses (and its local frame).
    pub poses: PoseTrack,
    /// The truth's last tag position in the local frame, with `--truth`.
    pub truth_en: Option<(f64, f64)>,
    /// Wall time of the estimation, s.
    pub elapsed_s: f64,
}

/// The library configuration the options ask for (the grid centre in `poses`' frame).
pub(super) fn locate_config(a: &LocateArgs, poses: &PoseTrack) -> Result<LocateConfig> {
    let paper = a.preset == PresetArg::Paper;
    let center = match &a.center {
        Some(c) => {
            let (lat, lon) = pair(c, "--center")?;
            if lat.abs() > 90.0 || lon.abs() > 180.0 {
                bail!("--center {c}: latitude must be within ±90° and longitude within ±180°");
            }
            Some(poses.frame.en(lat, lon))
        }
        None => None,
    };
    // Where to search: given, the paper's first-fix square, or the track's extent.
    let (grid_size_m, center) = match (a.grid_size, center) {
        (None, None) if !paper => {
            let (c, size) = pddf::localize::checks::search_region(poses);
            (size, Some(c))
        }
        (g, c) => (g.unwrap_or(2000.0), c),
    };
    Ok(LocateConfig {
        method: if a.method == MethodArg::Batch { Method::Batch } else { Method::Filter },
        preset: if paper { Preset::Paper } else { Preset::Default },
        particles: a.particles,
        seed: a.seed,
        motion: match a.motion {
            MotionArg::Stationary => Motion::Stationary,
            MotionArg::RandomWalk => Motion::RandomWalk(a.speed_scale),
        },
        grid_size_m,
        grid_center_en: center,
        wedge: a.wedge,
        heading_offset: !a.no_heading_offset,
        heading_offset_sd_deg: a.heading_offset_sd,
        loss: match a.loss {
            LossArg::Andrews => Loss::Andrews,
            LossArg::Huber => Loss::Huber,
            LossArg::Mle => bail!("--loss mle is Lenth's estimator for fixes from towers: give --stations"),
        },
        paper_sigma_deg: a.paper_sigma,
        heading_ambiguity: a.heading_ambiguity,
        windows: pddf::localize::WindowOptions { min_confidence: a.min_confidence, ..Default::default() },
        ..LocateConfig::default()
    })
}

/// Runs `pddf locate`.
pub fn run(a: LocateArgs) -> Result<()> {
    if let Some(st) = &a.stations {
        return super::stations::run(&a, st);
    }
    if a.follow {
        return super::follow::follow(&a);
    }
    if a.track().to_string_lossy().starts_with("tcp://") {
        bail!("a live NMEA track ({}) needs --follow", a.track().display());
    }
    let l = execute(&a, false)?;
    report(&a, &l.result, &l.poses, l.truth_en, l.elapsed_s)
}

/// Reads the inputs, runs the localizer, writes the estimates CSV and the map files;
/// `quiet` leaves out the notes on the inputs (the progress bar stays).
pub fn execute(a: &LocateArgs, quiet: bool) -> Result<Located> {
    check_locate_outputs(a)?;
    // The truth first: a bad truth file is said before the whole filter has run.
    let truth_ll = a.truth.as_deref().map(read_truth).transpose()?;
    let mut track = load_track(a.track())?;
    for w in track.warnings.lines() {
        eprintln!("pddf: warning: {w}");
    }
    if let Some(HeadingArg::Csv(p)) = &a.heading {
        let (h, warns) = pddf::gps::csv::load_headings(p)?;
        for w in warns.lines() {
            eprintln!("pddf: warning: {w}");
        }
        track.override_headings(h, &format!("heading file {}", p.display()));
    }
    let topts = track_options(a);
    let poses = PoseTrack::new(&track, &topts, &a.track().display().to_string())?;
    if !quiet {
        eprintln!("pddf: {}: {} fixes; {}", a.track().display(), track.fixes.len(), poses.heading_note);
    }
    let file = std::fs::File::open(&a.bearings).with_context(|| format!("cannot open {}", a.bearings.display()))?;
    let (bearings, warns) = read_bearings(&a.bearings, std::io::BufReader::new(file))?;
    for w in warns.lines() {
        eprintln!("pddf: warning: {w}");
    }
    let mut bearings = select_tag(bearings, a.tag_freq, &a.bearings)?;
    match a.time_offset {
        Some(TimeOffset::Seconds(dt)) => shift_bearings(&mut bearings, dt),
        Some(TimeOffset::Auto) => {
            let cfg = locate_config(a, &poses)?;
            let bcfg = BatchConfig {
                center_en: cfg.grid_center_en.unwrap_or((0.0, 0.0)),
                size_m: cfg.grid_size_m,
                ..Default::default()
            };
            let c = pddf::localize::clock::estimate_clock_offset(&bearings, &poses, &cfg.windows, &bcfg, 30.0)?;
            eprintln!(
                "pddf: time offset (estimated): {:+.2} s ± {:.2} s added to the bearings' times",
                c.offset_s, c.sd_s
            );
            shift_bearings(&mut bearings, c.offset_s);
        }
        None => {}
    }
    check_overlap(a, &bearings, &track)?;
    let cfg = locate_config(a, &poses)?;
    let pb = crate::progress::count_bar(0, "locating");
    // Written beside the destination and renamed over it only when the run succeeds (or
    // is stopped by a signal, with every estimate made so far): a failed run leaves an
    // earlier estimates file as it was.
    let mut out = AtomicFile::create(a.output.as_deref().unwrap_or(Path::new("-")))?;
    let json = a.format == FormatArg::Jsonl;
    if !json {
        writeln!(out, "{ESTIMATES_HEADER}")?;
    }
    let mut werr: Option<std::io::Error> = None;
    let t0 = std::time::Instant::now();
    let r = locate_until(
        &bearings,
        &poses,
        &cfg,
        &mut |e, i, n| {
            if werr.is_none()
                && let Err(x) = if json {
                    write_estimate_json(&mut out, &poses.frame, e).and_then(|_| out.flush())
                } else {
                    write_estimate(&mut out, &poses.frame, e)
                }
            {
                werr = Some(x);
            }
            if i == 1 {
                pb.set_length(n as u64);
            }
            pb.set_position(i as u64);
        },
        &crate::interrupted,
    )?;
    pb.finish_and_clear();
    if let Some(e) = werr {
        return Err(e).context("writing estimates");
    }
    let elapsed_s = t0.elapsed().as_secs_f64();
    outputs(a, &r, &poses, truth_ll)?;
    out.commit()?;
    let truth_en = truth_ll.map(|(la, lo)| poses.frame.en(la, lo));
    Ok(Located { result: r, poses, truth_en, elapsed_s })
}

/// Adds `dt_s` seconds to every bearing's time.
pub(super) fn shift_bearings(bearings: &mut [pddf::bearing::BearingRecord], dt_s: f64) {
    let us = (dt_s * 1e6).round() as i64;
    bearings.iter_mut().for_each(|b| b.timestamp_us += us);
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
    TrackOptions { max_gap_s: a.max_gap, heading, ..Default::default() }
}

/// Bearings and a track that do not overlap in time are refused, with both spans (the
/// usual cause: a raw stream stamped without --start, or clocks in different zones); a
/// small overlap is warned about.
fn check_overlap(a: &LocateArgs, bearings: &[pddf::bearing::BearingRecord], track: &pddf::gps::Track) -> Result<()> {
    let (Some(b0), Some(b1)) = (bearings.first(), bearings.last()) else { return Ok(()) };
    let (b0, b1) = (b0.timestamp_us, b1.timestamp_us);
    let (t0, t1) = track.span_us();
    let show = |x: i64| pddf::iq::format_time_us(x);
    let spans = format!(
        "bearings {} span {} to {}; track {} spans {} to {}",
        a.bearings.display(),
        show(b0),
        show(b1),
        a.track().display(),
        show(t0),
        show(t1)
    );
    let inside = bearings.iter().filter(|b| (t0..=t1).contains(&b.timestamp_us)).count();
    if inside == 0 {
        bail!(
            "the bearings and the track do not overlap in time ({spans}); if one clock is off, shift the bearings \
             with --time-offset SECONDS (or auto), or give the recording's true --start to `pddf bearings`"
        );
    }
    if inside * 2 < bearings.len() {
        eprintln!(
            "pddf: warning: only {:.0} % of the bearings lie within the track's span ({spans})",
            100.0 * inside as f64 / bearings.len() as f64
        );
    }
    Ok(())
}

/// Every output of `pddf locate`: none may be an input or another output, and each must
/// be writable, all checked before any work is done.
pub(super) fn check_locate_outputs(a: &LocateArgs) -> Result<()> {
    let mut inputs: Vec<(&Path, &str)> = vec![(&a.bearings, "bearings"), (a.track(), "track")];
    if let Some(t) = &a.truth {
        inputs.push((t, "truth"));
    }
    if let Some(HeadingArg::Csv(h)) = &a.heading {
        inputs.push((h, "heading file"));
    }
    let error_png = a.map.as_ref().map(|p| map_error_path(p));
    let mut outs: Vec<(&Path, &str)> = Vec::new();
    for (p, what) in [(&a.output, "--output"), (&a.geojson, "--geojson"), (&a.kml, "--kml"), (&a.map, "--map")] {
        if let Some(p) = p {
            outs.push((p, what));
        }
    }
    if let (Some(e), Some(_)) = (&error_png, &a.truth) {
        outs.push((e, "the error plot of --map"));
    }
    check_outputs(&inputs, &outs)?;
    for (p, what) in &outs {
        check_writable(p, what)?;
    }
    Ok(())
}

/// The error plot beside a map: `MAP-error.png`.
fn map_error_path(map: &Path) -> PathBuf {
    PathBuf::from(format!("{}-error.png", map.with_extension("").display()))
}

fn report(a: &LocateArgs, r: &LocateResult, poses: &PoseTrack, truth: Option<(f64, f64)>, elapsed: f64) -> Result<()> {
    for n in &r.notes {
        eprintln!("pddf: note: {n}");
    }
    let e = r.last().context("no estimate")?;
    let el = e.ellipse95();
    let (lat, lon) = poses.frame.latlon(e.east_m, e.north_m);
    eprintln!(
        "pddf: {} bearings → {} windows ({} used, {} below confidence, {} without a pose, {} noise-only windows)",
        r.stats.bearings,
        r.windows.len(),
        r.stats.used,
        r.stats.low_confidence,
        r.stats.no_pose,
        r.stats.uniform_windows
    );
    eprintln!(
        "pddf: noise model: floor {:.2}°, tempering λ = {:.3}, outliers {:.0} %",
        r.noise.floor_rad.to_degrees(),
        r.noise.temper,
        r.noise.outlier * 100.0
    );
    println_final(lat, lon, e, &el);
    if a.method == MethodArg::Filter {
        eprintln!(
            "pddf: {} particle updates in {elapsed:.2} s ({:.1} M/s)",
            r.updates,
            r.updates as f64 / elapsed.max(1e-9) / 1e6
        );
    }
    let (d_start, _) =
        poses.fixes_en().next().map(|(_, x, y)| ((e.east_m - x).hypot(e.north_m - y), 0)).unwrap_or((0.0, 0));
    if el.major_m > 0.25 * d_start.max(1.0) && el.major_m > 5.0 * el.minor_m {
        eprintln!(
            "pddf: note: the range to the tag is poorly observed from this path (ellipse {:.0} m long)",
            el.major_m
        );
    }
    if let Some((te, tn)) = truth {
        let (dx, dy) = (e.east_m - te, e.north_m - tn);
        let inside = pddf::localize::Ellipse::contains(&e.cov, 0.95, dx, dy);
        eprintln!(
            "pddf: error against truth: {:.2} m (east {dx:+.2}, north {dy:+.2}); truth {} the 95 % ellipse",
            dx.hypot(dy),
            if inside { "inside" } else { "outside" }
        );
    }
    if a.crlb {
        let bcfg = BatchConfig {
            heading_offset: !a.no_heading_offset,
            heading_offset_sd_rad: a.heading_offset_sd.to_radians(),
            ..Default::default()
        };
        let at = truth.map(|(x, y)| [x, y, 0.0]).unwrap_or([e.east_m, e.north_m, e.heading_offset_rad]);
        match batch::crlb(&r.windows, &r.noise, &bcfg, at) {
            Some(c) => eprintln!(
                "pddf: Cramér–Rao bound at the {}: RMS position {:.2} m (σ east {:.2} m, north {:.2} m), heading offset {:.2}°",
                if truth.is_some() { "truth" } else { "estimate" },
                (c[0][0] + c[1][1]).sqrt(),
                c[0][0].sqrt(),
                c[1][1].sqrt(),
                c[2][2].sqrt().to_degrees()
            ),
            None => eprintln!("pddf: Cramér–Rao bound: the geometry does not fix the position (singular information)"),
        }
    }
    Ok(())
}

pub(super) fn println_final(lat: f64, lon: f64, e: &pddf::localize::Estimate, el: &pddf::localize::Ellipse) {
    eprintln!(
        "pddf: tag at {lat:.7}, {lon:.7}; 95 % ellipse {:.2} m × {:.2} m (semi-axes), major axis {:.0}° from north; heading offset {:.2}° ± {:.2}°",
        el.major_m,
        el.minor_m,
        el.orientation_deg,
        e.heading_offset_rad.to_degrees(),
        e.heading_offset_sd_rad.to_degrees()
    );
}

fn outputs(a: &LocateArgs, r: &LocateResult, poses: &PoseTrack, truth_ll: Option<(f64, f64)>) -> Result<()> {
    let e = r.last().context("no estimate")?;
    let path: Vec<(f64, f64)> = poses.fixes_en().map(|(_, x, y)| (x, y)).collect();
    let stride = (r.windows.len() / 60).max(1);
    let rays: Vec<(f64, f64, f64)> =
        r.windows.iter().step_by(stride).map(|w| (w.east_m, w.north_m, w.z_rad + e.heading_offset_rad)).collect();
    let truth = truth_ll.map(|(la, lo)| poses.frame.en(la, lo));
    let ray_m = path.iter().map(|p| (p.0 - e.east_m).hypot(p.1 - e.north_m)).fold(10.0, f64::max) * 1.2;
    let md = MapData { frame: &poses.frame, path: &path, rays: &rays, ray_m, estimate: e, truth };
    if let Some(p) = &a.geojson {
        write_atomic(p, serde_json::to_string_pretty(&md.geojson())?.as_bytes())?;
    }
    if let Some(p) = &a.kml {
        write_atomic(p, md.kml().as_bytes())?;
    }
    if let Some(p) = &a.map {
        let ring = ellipse_ring(e, &e.ellipse95(), 72);
        let map = plot::Map {
            title: format!("pddf locate: {}", a.bearings.file_name().and_then(|s| s.to_str()).unwrap_or("")),
            path: &path,
            rays: &rays,
            cloud: &r.cloud,
            estimate: (e.east_m, e.north_m),
            ellipse: &ring,
            truth,
        };
        plot::draw_map(p, &map)?;
        if let Some((te, tn)) = truth {
            let t0 = r.estimates[0].t_us;
            let err: Vec<(f64, f64)> = r
                .estimates
                .iter()
                .map(|x| ((x.t_us - t0) as f64 * 1e-6, (x.east_m - te).hypot(x.north_m - tn)))
                .collect();
            let sd: Vec<(f64, f64)> = r
                .estimates
                .iter()
                .map(|x| ((x.t_us - t0) as f64 * 1e-6, (x.cov[0][0] + x.cov[1][1]).max(0.0).sqrt()))
                .collect();
            let ep = map_error_path(p);
            plot::draw_lines(
                &ep,
                "error against truth",
                "time, s",
                "m",
                &[("error", err), ("predicted RMS", sd)],
                false,
            )?;
        }
    }
    Ok(())
}
