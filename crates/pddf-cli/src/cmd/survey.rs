//! `pddf simulate survey`: a moving platform and a tag — track, bearings and truth CSVs.

use super::pair;
use crate::outfile::write_with;
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use pddf::sim::files;
use pddf::sim::survey::{PathKind, Survey, SurveyScenario, simulate_survey};
use pddf::sim::towers::{TowerScenario, simulate_towers};
use std::path::{Path, PathBuf};

/// Platform paths.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PathArg {
    /// Back and forth along a line.
    Line,
    /// A circle around the path centre.
    Circle,
    /// A figure-8.
    Figure8,
    /// A UAS lawnmower over a square.
    Lawnmower,
    /// Through `--waypoints`.
    Waypoints,
}

/// Options of `pddf simulate survey`.
#[derive(Args, Debug)]
pub struct SurveyArgs {
    /// Output prefix: writes PREFIX.track.csv, PREFIX.bearings.csv, PREFIX.truth.csv.
    #[arg(long, default_value = "pddf-out/survey")]
    pub out: PathBuf,
    /// A TOML scenario (fields of the survey scenario); options below override it.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Follow a real track instead of a drawn path: a GPX, NMEA or track CSV file (a walk,
    /// a boat's log, a drone's flight). The survey takes the track's times, positions and
    /// direction of travel; place the tag with --tag (metres east,north of its first fix)
    /// or --tag-at.
    #[arg(long)]
    pub track: Option<PathBuf>,
    /// The tag's position "lat,lon" in degrees (instead of --tag).
    #[arg(long)]
    pub tag_at: Option<String>,
    /// Path shape [default: circle].
    #[arg(long, value_enum)]
    pub path: Option<PathArg>,
    /// Path size, m (line length, circle radius, figure-8 half-width, lawnmower side;
    /// 60, 60m, 1.2km) [default: 60 m].
    #[arg(long, value_parser = crate::cmd::length_in(0.0, 1e7))]
    pub path_size: Option<f64>,
    /// Waypoints "e1,n1;e2,n2;…" in metres from the origin.
    #[arg(long)]
    pub waypoints: Option<String>,
    /// Platform speed, m/s [default: 1.4].
    #[arg(long)]
    pub speed: Option<f64>,
    /// Duration: seconds, or with a unit (300, 300s, 5min, 1h) [default: 300 s].
    #[arg(long, value_parser = crate::cmd::duration_in(1e-3, 1e8))]
    pub duration: Option<f64>,
    /// Bearings per second [default: 330, the demo array's rotation rate; other DF tools
    /// log 1 Hz].
    #[arg(long)]
    pub rate: Option<f64>,
    /// Tag position "east,north" in metres from the origin [default: 10,20].
    #[arg(long)]
    pub tag: Option<String>,
    /// Tag random-walk speed scale, m/√s [default: 0, a tag at rest].
    #[arg(long)]
    pub tag_speed: Option<f64>,
    /// White bearing error, degrees (1-σ) [default: 5].
    #[arg(long)]
    pub white: Option<f64>,
    /// Correlated bearing error, degrees (1-σ, over 3 s) [default: 1.5].
    #[arg(long)]
    pub corr: Option<f64>,
    /// Mounting bias, degrees [default: 0].
    #[arg(long)]
    pub bias: Option<f64>,
    /// Share of wild bearings [default: 0.01].
    #[arg(long)]
    pub outliers: Option<f64>,
    /// Signal off between these seconds "a,b".
    #[arg(long)]
    pub off: Option<String>,
    /// A pulsed tag: WIDTH_S,PERIOD_S (as `simulate recording` takes it), e.g. 0.02,1.1.
    #[arg(long)]
    pub pulse: Option<String>,
    /// Leave the heading column empty (course over ground).
    #[arg(long)]
    pub no_heading: bool,
    /// Fly: the platform is an aircraft this many metres above the tag (at altitude 0),
    /// banking into its turns (up to --max-bank) and pitched by --pitch; its array tilts
    /// with it. Also writes PREFIX.attitude.csv (the attitude at 50 Hz), for `pddf locate
    /// --heading PREFIX.attitude.csv --tag-alt 0`.
    #[arg(long, value_name = "METRES", value_parser = crate::cmd::finite_in(0.0, 5000.0))]
    pub fly: Option<f64>,
    /// With --fly: the steepest bank, degrees (a coordinated turn's atan(v·ω/g) up to it).
    #[arg(long, default_value_t = 30.0, value_parser = crate::cmd::finite_in(0.0, 60.0))]
    pub max_bank: f64,
    /// With --fly: the pitch along the path, degrees (negative: nose down).
    #[arg(long, default_value_t = 0.0, value_parser = crate::cmd::finite_in(-45.0, 45.0), allow_hyphen_values = true)]
    pub pitch: f64,
    /// Seed [default: 1].
    #[arg(long)]
    pub seed: Option<u64>,
    /// A tower network instead of a moving platform: N towers on a circle of 800 m
    /// around the animal's range, a fix every 15 min (--fixes of them), the animal
    /// wandering 60 m between fixes; --white is each bearing's noise (the towers get
    /// 1–1.5× of it), --bias the spread of the towers' compass biases, --outliers the share
    /// of gross errors. Writes PREFIX.stations.csv, PREFIX.bearings.csv (with a `fix`
    /// column) and PREFIX.truth.csv, for `pddf locate --stations`.
    #[arg(long, value_parser = clap::value_parser!(u64).range(2..=64))]
    pub towers: Option<u64>,
    /// With --towers: the fixes.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub fixes: u64,
}

/// Builds the scenario from the file and options.
pub fn scenario(a: &SurveyArgs) -> Result<SurveyScenario> {
    let mut s = match &a.scenario {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            toml::from_str(&text).with_context(|| format!("{}: not a survey scenario", p.display()))?
        }
        None => SurveyScenario::default(),
    };
    if let Some(p) = a.path {
        s.path = match p {
            PathArg::Line => PathKind::Line,
            PathArg::Circle => PathKind::Circle,
            PathArg::Figure8 => PathKind::Figure8,
            PathArg::Lawnmower => PathKind::Lawnmower,
            PathArg::Waypoints => PathKind::Waypoints,
        };
    }
    if let Some(w) = &a.waypoints {
        s.waypoints = w.split(';').map(|p| pair(p, "--waypoints")).collect::<Result<_>>()?;
        s.path = PathKind::Waypoints;
    }
    if s.path == PathKind::Waypoints && s.waypoints.len() < 2 {
        anyhow::bail!("a waypoint path needs at least two waypoints (--waypoints 'e1,n1;e2,n2')");
    }
    macro_rules! set {
        ($f:ident, $v:expr) => {
            if let Some(v) = $v {
                s.$f = v;
            }
        };
    }
    set!(path_size_m, a.path_size);
    set!(speed_mps, a.speed);
    set!(duration_s, a.duration);
    set!(bearing_rate_hz, a.rate);
    set!(tag_speed_mps, a.tag_speed);
    set!(white_deg, a.white);
    set!(corr_deg, a.corr);
    set!(bias_deg, a.bias);
    set!(outlier_rate, a.outliers);
    set!(seed, a.seed);
    if let Some(p) = &a.track {
        follow_real_track(&mut s, p, a.duration)?;
    }
    if let Some(t) = &a.tag {
        (s.tag_east_m, s.tag_north_m) = pair(t, "--tag")?;
    }
    if let Some(t) = &a.tag_at {
        let (lat, lon) = pair(t, "--tag-at")?;
        s.place_tag_at(lat, lon).context("--tag-at")?;
    }
    if let Some(o) = &a.off {
        s.off_intervals_s = vec![pair(o, "--off")?];
    }
    if let Some(p) = &a.pulse {
        let (width, period, _) = super::pulse_arg(p)?;
        s.pulse = Some((period, width));
    }
    if a.no_heading {
        s.write_heading = false;
    }
    if let Some(h) = a.fly {
        s.flight = Some(pddf::sim::survey::Flight {
            altitude_m: h,
            max_bank_deg: a.max_bank,
            pitch_deg: a.pitch,
            ..Default::default()
        });
    }
    s.validate()?;
    Ok(s)
}

/// Makes the survey follow a real track file (`sim::path::follow_track`), its warnings
/// said.
fn follow_real_track(s: &mut SurveyScenario, path: &Path, duration_s: Option<f64>) -> Result<()> {
    let track = pddf::gps::load_track(path)?;
    for w in track.warnings.lines() {
        eprintln!("pddf: warning: {w}");
    }
    pddf::sim::path::follow_track(s, &track, &path.display().to_string(), duration_s)?;
    if let Some(d) = duration_s.filter(|&d| d > s.duration_s + 1e-6) {
        eprintln!(
            "pddf: warning: --duration {d} s is longer than {}, which spans {:.1} s: the survey lasts {:.1} s",
            path.display(),
            s.duration_s,
            s.duration_s
        );
    }
    Ok(())
}

/// Writes a survey's track CSV.
pub fn write_track(sv: &Survey, path: &Path) -> Result<()> {
    write_with(path, &|w| pddf::gps::csv::write_track(w, &sv.track))
}

/// Writes a survey's truth CSV (the tag and platform at every GPS fix).
pub fn write_truth(sv: &Survey, path: &Path) -> Result<()> {
    write_with(path, &|w| files::write_survey_truth(sv, w))
}

/// The three CSVs of a survey at `prefix`: `PREFIX.track.csv`, `.bearings.csv`,
/// `.truth.csv`.
pub fn survey_paths(prefix: &Path) -> [PathBuf; 3] {
    let name = |ext: &str| PathBuf::from(format!("{}.{ext}", prefix.display()));
    [name("track.csv"), name("bearings.csv"), name("truth.csv")]
}

/// Writes the three CSVs of a survey ([`survey_paths`]).
pub fn write_survey(sv: &Survey, prefix: &Path) -> Result<[PathBuf; 3]> {
    let paths = survey_paths(prefix);
    write_track(sv, &paths[0])?;
    write_with(&paths[1], &|w| files::write_survey_bearings(sv, w))?;
    write_truth(sv, &paths[2])?;
    Ok(paths)
}

/// Runs `pddf simulate survey`.
pub fn run(a: SurveyArgs) -> Result<()> {
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create the folder {}", dir.display()))?;
    }
    if let Some(n) = a.towers {
        return towers(&a, n as usize);
    }
    // A real track followed is an input: no output may be it (`--track X.track.csv --out
    // X` would write over it).
    let outs = survey_paths(&a.out);
    let inputs: Vec<(&Path, &str)> = a.track.iter().map(|t| (t.as_path(), "--track")).collect();
    crate::outfile::check_outputs(&inputs, &[(&outs[0], "--out"), (&outs[1], "--out"), (&outs[2], "--out")])?;
    let attitude = PathBuf::from(format!("{}.attitude.csv", a.out.display()));
    crate::outfile::check_outputs(&inputs, &[(&attitude, "--out")])?;
    let s = scenario(&a)?;
    let sv = simulate_survey(&s);
    let paths = write_survey(&sv, &a.out)?;
    eprintln!(
        "wrote {}, {} ({} bearings) and {}",
        paths[0].display(),
        paths[1].display(),
        sv.bearings.len(),
        paths[2].display()
    );
    if s.flight.is_some() {
        write_with(&attitude, &|w| pddf::gps::csv::write_attitudes(w, &sv.track.attitudes))?;
        eprintln!(
            "wrote {} ({} attitude samples): locate with --heading {} --tag-alt 0",
            attitude.display(),
            sv.track.attitudes.len(),
            attitude.display()
        );
    }
    Ok(())
}

/// `pddf simulate survey --towers N`: a tower network's three files.
fn towers(a: &SurveyArgs, n: usize) -> Result<()> {
    let d = TowerScenario::default();
    let check = |v: Option<f64>, what: &str, hi: f64| -> Result<Option<f64>> {
        match v {
            Some(x) if !(0.0..=hi).contains(&x) => anyhow::bail!("{what} {x}: must be within 0–{hi}"),
            v => Ok(v),
        }
    };
    let sc = TowerScenario {
        towers: n,
        fixes: a.fixes as usize,
        seed: a.seed.unwrap_or(d.seed),
        noise_deg: check(a.white, "--white", 90.0)?.unwrap_or(d.noise_deg),
        bias_sd_deg: check(a.bias, "--bias", 90.0)?.unwrap_or(d.bias_sd_deg),
        gross_rate: check(a.outliers, "--outliers", 1.0)?.unwrap_or(d.gross_rate),
        ..d
    };
    let sv = simulate_towers(&sc);
    let name = |ext: &str| PathBuf::from(format!("{}.{ext}", a.out.display()));
    let paths = [name("stations.csv"), name("bearings.csv"), name("truth.csv")];
    write_with(&paths[0], &|w| pddf::sim::towers::write_stations(&sv, w))?;
    write_with(&paths[1], &|w| pddf::sim::towers::write_bearings(&sv, w))?;
    write_with(&paths[2], &|w| pddf::sim::towers::write_truth(&sv, w))?;
    eprintln!(
        "wrote {}, {} ({} bearings in {} fixes) and {}",
        paths[0].display(),
        paths[1].display(),
        sv.bearings.len(),
        sc.fixes,
        paths[2].display()
    );
    Ok(())
}
