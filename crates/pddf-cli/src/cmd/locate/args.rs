//! The options of `pddf locate`.

use crate::cmd::{finite_in, length_in};
use clap::builder::TypedValueParser as _;
use clap::{Args, ValueEnum};
use pddf::localize::job::TimeOffset;
use pddf::localize::stations::FixWindow;
use std::path::{Path, PathBuf};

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
    /// The (first) track's path (clap requires one unless --stations is given, which
    /// returns before any track is read).
    pub fn track(&self) -> &Path {
        self.track.first().map_or(Path::new(""), PathBuf::as_path)
    }

    /// The (first) bearings file's path.
    pub fn bearings(&self) -> &Path {
        self.bearings.first().map_or(Path::new(""), PathBuf::as_path)
    }

    /// Whether the run has several platforms, or stations beside a track, for
    /// `localize::several`.
    pub fn several(&self) -> bool {
        self.bearings.len() > 1 || self.track.len() > 1
    }
}

/// Options of `pddf locate`.
#[derive(Args, Debug)]
pub struct LocateArgs {
    /// Bearings CSV. Several platforms in one run: repeat `--bearings B --track T` pairs,
    /// in order; with --stations, the stations' bearings (the file with a `station`
    /// column) may stand beside them.
    #[arg(long, required = true)]
    pub bearings: Vec<PathBuf>,
    /// Track: CSV, GPX, NMEA or a KrakenSDR CSV (not needed with --stations); one per
    /// platform's --bearings.
    #[arg(long, required_unless_present = "stations")]
    pub track: Vec<PathBuf>,
    /// Fixed stations (towers): `station,lat_deg,lon_deg[,alt_m][,heading_deg]`. The
    /// bearings then carry a `station` column (and may carry `fix`); one fix per group,
    /// by Lenth's estimators or pddf's series fit (--loss), instead of the particle
    /// filter over a track.
    #[arg(long)]
    pub stations: Option<PathBuf>,
    /// With --stations given as `easting_m,northing_m`: their UTM zone and hemisphere,
    /// e.g. 13N.
    #[arg(long)]
    pub utm_zone: Option<String>,
    /// With --stations and no `fix` column, how bearings group into fixes: `auto` (a new
    /// fix after a gap far longer than the gaps within bursts of readings; one fix when
    /// there are no bursts), `all` (one fix from every bearing: a resting animal), or a
    /// duration (the bearings within it of a group's first: 60, 90s, 10min).
    #[arg(long, default_value = "auto", value_parser = FixWindow::parse)]
    pub fix_window: FixWindow,
    /// Estimates CSV (default: standard output).
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// Estimates as CSV (docs/reference.md) or JSON lines, one per filter step as it is made.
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
    /// Side of the starting square (200, 200m, 2km), inside which the tag is looked for (the paper used
    /// 200 and 2000). Default: the track's extent with 1.5 km of reach on every side
    /// (with --center or --preset paper: 2000 m).
    #[arg(long, value_parser = length_in(1.0, 1e6))]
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
    /// Estimate the heading offset even where the bearings do not call for one (by
    /// default a batch fit without it is compared, and the offset kept only where its
    /// Bayes factor is above 1).
    #[arg(long, conflicts_with = "no_heading_offset")]
    pub heading_offset_always: bool,
    /// The GPS receiver's error, 1-σ per axis in metres, put into every ellipse (default:
    /// the track's own, from NMEA GST or GGA HDOP, GPX hdop/pdop or a CSV h_accuracy_m or
    /// hdop column; else 2.12 m, a consumer receiver's 2.5 m CEP). 0 leaves it out.
    #[arg(long, value_parser = finite_in(0.0, 1000.0))]
    pub gps_sd: Option<f64>,
    /// The time constant of the GPS error's slow part, seconds (the fixes' own white noise
    /// is measured from them; the rest of --gps-sd drifts this slowly).
    #[arg(long, default_value_t = 120.0, value_parser = finite_in(0.001, 1e7))]
    pub gps_correlation: f64,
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
    /// the track's (docs/reference.md, "Time"), or `auto` to estimate it (within ±30 s) from how
    /// well the bearings meet; needs a path whose turn rate changes (not a straight line or
    /// a plain circle).
    #[arg(long, value_parser = time_offset_arg, allow_hyphen_values = true)]
    pub time_offset: Option<TimeOffset>,
    /// Longest GPS gap bridged, s.
    #[arg(long, default_value_t = 15.0, value_parser = finite_in(0.0, 1e6))]
    pub max_gap: f64,
    #[command(flatten)]
    pub attitude: crate::cmd::AttitudeArgs,
    /// The tag to locate, in a bearings file of several (a `tag_hz` column, or a
    /// KrakenSDR file's channels): its frequency, e.g. 150.1M.
    #[arg(long, value_parser = crate::cmd::radio_freq)]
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
    /// Batch loss; with --stations, the fix estimator: Lenth's mle, huber or andrews, or
    /// pddf (the whole series at once: a compass bias per tower, one noise level).
    #[arg(long, value_enum, default_value_t = LossArg::Huber)]
    pub loss: LossArg,
    /// Print the Cramér–Rao bound: the smallest position error any unbiased estimator
    /// could reach from these bearings and this geometry (at the truth with --truth, else
    /// at the estimate).
    #[arg(long)]
    pub crlb: bool,
    /// Truth CSV (from `pddf simulate survey`): prints the error, adds an error plot.
    /// With --stations, each fix against its truth row (by the `fix` column, else the
    /// nearest `timestamp_us`, else the last row): the errors and how often the 95 %
    /// ellipse holds the truth.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// With --stations --loss pddf: the 1-σ of each tower's compass error, degrees, as
    /// assumed before the data (the prior of its bias). A series of fixes learns each
    /// bias; one fix (a resting animal) cannot, and its ellipse is as wide as this says:
    /// give what is known of the compasses (a tower aligned on a landmark: 1; a hand-held
    /// compass: 3–5).
    #[arg(long, default_value_t = 3.0, value_parser = finite_in(0.01, 45.0))]
    pub compass_sd: f64,
    /// Magnetic declination, degrees east of true north (negative west), added to
    /// every bearing that is a world azimuth (--bearing-frame world, and the stations'
    /// bearings and headings): give it when those bearings were read off a magnetic
    /// compass. Relative bearings and a track's heading are taken as true.
    #[arg(long, default_value_t = 0.0, value_parser = finite_in(-180.0, 180.0), allow_hyphen_values = true)]
    pub declination: f64,
    /// GeoJSON output: the track, rays, estimate and ellipse; with --stations, the
    /// stations, every fix with its ellipse (and those without one, with the reason), and
    /// the animal's path through the fixes.
    #[arg(long)]
    pub geojson: Option<PathBuf>,
    /// Run summary, JSON (docs/reference.md, "Run summary"): the final estimate and ellipse, how
    /// the bearings were used, the noise model, the notes, the error against --truth and
    /// the --crlb bound; for scripts.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// KML output (as --geojson).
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
    /// With --stations: pddf's own fit of the whole series (a compass bias per tower and
    /// one noise level for the network, learned from every fix; Huber on each fix).
    Pddf,
}
