//! Monte-Carlo evaluation of the localizer: scenarios × seeds → median and 90th-percentile
//! error, the ratio of the RMS error to the Cramér–Rao bound, and how often the 95 %
//! ellipse holds the truth.
//!
//! Each run simulates a survey ([`super::survey`]), reads its track the way `pddf locate`
//! does (poses interpolated at each bearing, origin at the first fix), runs
//! [`crate::localize::locate::locate`] and scores the final estimate against the true tag.
//! The bound is evaluated at the truth with the noise model the run learned.

use super::survey::{PathKind, SurveyScenario, simulate_survey};
use crate::Result;
use crate::gps::{PoseTrack, TrackOptions};
use crate::localize::batch::{self, BatchConfig};
use crate::localize::locate::{LocateConfig, Method, Motion, locate};
use crate::localize::{Ellipse, Estimate};

/// A named scenario.
#[derive(Debug, Clone)]
pub struct Case {
    /// Short name (`circle`, `line`, …).
    pub name: &'static str,
    /// What it is.
    pub description: &'static str,
    /// The survey (its seed is replaced run by run).
    pub survey: SurveyScenario,
    /// Whether the geometry fixes the position (else only the ellipse's honesty counts).
    pub observable: bool,
    /// Lay the starting square on the path's centre rather than the first fix (a UAS
    /// survey starts at a corner of its area).
    pub grid_on_path_center: bool,
}

/// The standard cases: what the issue names and what the field has.
pub fn standard_cases() -> Vec<Case> {
    let base = SurveyScenario { duration_s: 120.0, ..Default::default() };
    vec![
        Case {
            name: "circle",
            description: "cart circling at 60 m radius, tag inside, 5° white + 1.5° slow error, 1 % outliers",
            survey: base.clone(),
            observable: true,
            grid_on_path_center: false,
        },
        Case {
            name: "line",
            description: "cart along a 200 m line, tag 100 m off, transmitter off for the middle third",
            survey: SurveyScenario {
                path: PathKind::Line,
                path_size_m: 200.0,
                tag_east_m: 20.0,
                tag_north_m: 100.0,
                duration_s: 140.0,
                off_intervals_s: vec![(47.0, 93.0)],
                ..base.clone()
            },
            observable: true,
            grid_on_path_center: false,
        },
        Case {
            name: "figure8",
            description: "figure-8 of 80 m, a 3° mounting bias, multipath episodes",
            survey: SurveyScenario {
                path: PathKind::Figure8,
                path_size_m: 40.0,
                tag_east_m: 60.0,
                tag_north_m: -30.0,
                bias_deg: 3.0,
                multipath_rate_hz: 0.02,
                ..base.clone()
            },
            observable: true,
            grid_on_path_center: false,
        },
        Case {
            name: "cart",
            description: "the demo's data set 2: circle of 30 m, ripple 2° at 0.8 Hz, 1.5° bias, GPS 1 m",
            // The IQ's noise at the demo's SNR (about 6° per bearing) as white error.
            survey: SurveyScenario { white_deg: 6.0, ..super::paper::data_set_2(150.0, 1) },
            observable: true,
            grid_on_path_center: false,
        },
        Case {
            name: "uas",
            description: "UAS lawnmower over a 2 km square at 15 m/s, tag 400 m from the centre",
            survey: SurveyScenario {
                path: PathKind::Lawnmower,
                path_size_m: 2000.0,
                speed_mps: 15.0,
                tag_east_m: 400.0,
                tag_north_m: -250.0,
                duration_s: 300.0,
                gps_noise_m: 2.0,
                ..base.clone()
            },
            observable: true,
            grid_on_path_center: true,
        },
        Case {
            name: "pulsed",
            description: "the circle with a pulsed tag: 20 ms every 1.1 s, noise between pulses",
            survey: SurveyScenario { pulse: Some((1.1, 0.02)), ..base.clone() },
            observable: true,
            grid_on_path_center: false,
        },
        Case {
            name: "moving",
            description: "circle of 60 m, the tag wandering at 0.1 m/√s",
            survey: SurveyScenario { tag_speed_mps: 0.1, ..base.clone() },
            observable: true,
            grid_on_path_center: false,
        },
        Case {
            name: "far",
            description: "a 200 m walk, tag 800 m away: range unobservable, the ellipse must say so",
            survey: SurveyScenario {
                path: PathKind::Line,
                path_size_m: 200.0,
                tag_east_m: 0.0,
                tag_north_m: 800.0,
                duration_s: 140.0,
                ..base
            },
            observable: false,
            grid_on_path_center: false,
        },
    ]
}

/// One run's outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Run {
    /// Seed.
    pub seed: u64,
    /// Final error, m.
    pub error_m: f64,
    /// Cramér–Rao bound (RMS position) at the truth for the learned noise model, m.
    pub crlb_m: f64,
    /// The truth lies inside the 95 % ellipse.
    pub inside: bool,
    /// Semi-major axis of the 95 % ellipse, m.
    pub major_m: f64,
    /// Whether the run found the range observed ([`crate::localize::range`]), and where
    /// not, whether the truth lies on its line's stretch (within the 95 % ellipse across
    /// the line, between its nearest and furthest range).
    pub range_observed: bool,
    pub on_line: bool,
}

/// A case's summary over its runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Case name.
    pub name: &'static str,
    /// Runs.
    pub runs: usize,
    /// Median error, m.
    pub median_m: f64,
    /// 90th-percentile error, m.
    pub p90_m: f64,
    /// RMS error, m.
    pub rms_m: f64,
    /// RMS of the per-run bounds, m.
    pub crlb_m: f64,
    /// `rms_m / crlb_m`.
    pub ratio: f64,
    /// Share of runs whose 95 % ellipse holds the truth.
    pub coverage: f64,
    /// Median semi-major axis of the 95 % ellipse, m.
    pub median_major_m: f64,
}

/// Runs one seed of a case.
pub fn run_once(case: &Case, seed: u64, cfg: &LocateConfig) -> Result<Run> {
    let s = SurveyScenario { seed, ..case.survey.clone() };
    let sv = simulate_survey(&s);
    let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), case.name)?;
    let mut cfg = LocateConfig { seed, ..cfg.clone() };
    // A moving tag: the localizer is told the walk's speed scale, as a user who knows
    // the animal would tell it (`--motion random-walk:Q`).
    if s.tag_speed_mps > 0.0 && cfg.motion == Motion::Stationary {
        cfg.motion = Motion::RandomWalk(s.tag_speed_mps);
    }
    if case.grid_on_path_center {
        let (lat, lon) = sv.frame.latlon(s.path_center_en.0, s.path_center_en.1);
        cfg.grid_center_en = Some(poses.frame.en(lat, lon));
    }
    let r = locate(&sv.bearings, &poses, &cfg, &mut |_, _, _| {})?;
    let e: &Estimate = r.last().ok_or_else(|| crate::Error::config("no estimate"))?;
    let t = sv.truth.last().ok_or_else(|| crate::Error::config("no truth"))?;
    let (lat, lon) = sv.frame.latlon(t.tag_east_m, t.tag_north_m);
    let (te, tn) = poses.frame.en(lat, lon);
    let (dx, dy) = (e.east_m - te, e.north_m - tn);
    let bcfg = BatchConfig {
        heading_offset: cfg.heading_offset,
        heading_offset_sd_rad: cfg.heading_offset_sd_deg.to_radians(),
        ..Default::default()
    };
    let crlb_m = batch::crlb(&r.windows, &r.noise, &bcfg, [te, tn, e.heading_offset_rad])
        .map_or(f64::INFINITY, |c| (c[0][0] + c[1][1]).max(0.0).sqrt());
    Ok(Run {
        seed,
        error_m: dx.hypot(dy),
        crlb_m,
        inside: Ellipse::contains(&e.cov, 0.95, dx, dy),
        major_m: e.ellipse95().major_m,
        range_observed: r.line.is_none_or(|l| l.range_observed),
        on_line: r.line.is_some_and(|l| {
            let (te_, tn_) = (te - l.from_en.0, tn - l.from_en.1);
            let range = te_.hypot(tn_);
            let off = crate::angle::diff_deg(te_.atan2(tn_).to_degrees(), l.line_bearing_deg).to_radians() * range;
            let across = {
                let th = l.line_bearing_deg.to_radians();
                let u = (th.cos(), -th.sin());
                (u.0 * u.0 * e.cov[0][0] + 2.0 * u.0 * u.1 * e.cov[0][1] + u.1 * u.1 * e.cov[1][1]).sqrt()
            };
            (l.range_min_m..=l.range_max_m).contains(&range) && off.abs() <= 2.45 * across
        }),
    })
}

/// Summarises runs.
pub fn summarize(name: &'static str, runs: &[Run]) -> Summary {
    let n = runs.len().max(1) as f64;
    let mut err: Vec<f64> = runs.iter().map(|r| r.error_m).collect();
    err.sort_by(f64::total_cmp);
    let q = |p: f64| err.get(((err.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN);
    let mut major: Vec<f64> = runs.iter().map(|r| r.major_m).collect();
    major.sort_by(f64::total_cmp);
    let rms_m = (runs.iter().map(|r| r.error_m.powi(2)).sum::<f64>() / n).sqrt();
    let crlb_m = (runs.iter().map(|r| r.crlb_m.powi(2)).sum::<f64>() / n).sqrt();
    Summary {
        name,
        runs: runs.len(),
        median_m: q(0.5),
        p90_m: q(0.9),
        rms_m,
        crlb_m,
        ratio: rms_m / crlb_m,
        coverage: runs.iter().filter(|r| r.inside).count() as f64 / n,
        median_major_m: major.get(major.len() / 2).copied().unwrap_or(f64::NAN),
    }
}

/// Runs `seeds` of a case; `on_run` sees each run as it ends.
pub fn run_case(
    case: &Case,
    seeds: std::ops::Range<u64>,
    cfg: &LocateConfig,
    on_run: &mut dyn FnMut(&Run),
) -> Result<(Vec<Run>, Summary)> {
    let mut runs = Vec::new();
    for seed in seeds {
        let r = run_once(case, seed, cfg)?;
        on_run(&r);
        runs.push(r);
    }
    let s = summarize(case.name, &runs);
    Ok((runs, s))
}

/// The batch estimator's configuration for the same runs.
pub fn batch_config(cfg: &LocateConfig) -> LocateConfig {
    LocateConfig { method: Method::Batch, ..cfg.clone() }
}
