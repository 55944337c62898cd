//! Monte Carlo of runs over several platforms ([`crate::localize::several`]): two vehicles
//! whose paths alone fix the tag poorly, each with its own mounting bias and noise, and a
//! cart beside a tower network. Each run locates the tag from every platform alone and
//! from all together, and scores the final estimate and its 95 % ellipse.

use super::survey::{PathKind, SurveyScenario, simulate_survey};
use super::towers::{TowerScenario, simulate_towers};
use crate::Result;
use crate::geo::{LatLon, LocalFrame};
use crate::gps::{PoseTrack, TrackOptions};
use crate::localize::job::Prepared;
use crate::localize::locate::{LocateConfig, locate};
use crate::localize::several::{PreparedSeveral, locate_several};
use crate::localize::{Ellipse, Estimate};

/// A scenario of several platforms and one stationary tag.
#[derive(Debug, Clone)]
pub struct PlatformCase {
    /// Short name.
    pub name: &'static str,
    /// What it is.
    pub description: &'static str,
    /// The vehicles (same origin, start and tag; their seeds are replaced run by run).
    pub vehicles: Vec<SurveyScenario>,
    /// A tower network around the tag, if any (its seed likewise).
    pub towers: Option<TowerScenario>,
}

/// The cases `pddf evaluate --platforms` runs.
pub fn standard_platform_cases() -> Vec<PlatformCase> {
    let base = SurveyScenario { duration_s: 120.0, tag_east_m: 0.0, tag_north_m: 0.0, ..Default::default() };
    let south = SurveyScenario {
        path: PathKind::Line,
        path_size_m: 200.0,
        path_center_en: (0.0, -250.0),
        bias_deg: 3.0,
        white_deg: 5.0,
        ..base.clone()
    };
    let east = SurveyScenario {
        path: PathKind::Waypoints,
        waypoints: vec![(250.0, -100.0), (250.0, 100.0)],
        bias_deg: -4.0,
        white_deg: 8.0,
        corr_deg: 2.5,
        ..base.clone()
    };
    let towers = TowerScenario {
        origin_lat_deg: base.origin_lat_deg,
        origin_lon_deg: base.origin_lon_deg,
        start_us: base.start_us,
        fixes: 8,
        interval_s: 15.0,
        spread_s: 10.0,
        step_m: 0.0,
        ..Default::default()
    };
    vec![
        PlatformCase {
            name: "2 vehicles",
            description: "a 200 m line 250 m south of the tag (bias 3°, 5° white) and one 250 m east (bias −4°, 8°)",
            vehicles: vec![south.clone(), east],
            towers: None,
        },
        PlatformCase {
            name: "cart+towers",
            description: "the south line beside 3 towers 800 m out (8 fixes, 3–4.5° noise, 2° biases)",
            vehicles: vec![south],
            towers: Some(towers),
        },
    ]
}

/// One run: the error of all platforms together, and of each alone.
#[derive(Debug, Clone, PartialEq)]
pub struct PlatformRun {
    /// Seed.
    pub seed: u64,
    /// Final error of the joint run, m.
    pub error_m: f64,
    /// The truth lies in its 95 % ellipse.
    pub inside: bool,
    /// Semi-major axis of that ellipse, m.
    pub major_m: f64,
    /// Each vehicle alone, then the towers alone, m (NaN where the run gave no estimate).
    pub alone_m: Vec<f64>,
}

/// Runs one seed of a case with `cfg` (particles, method).
pub fn run_platform_case(case: &PlatformCase, seed: u64, cfg: &LocateConfig) -> Result<PlatformRun> {
    let origin =
        LatLon { lat_deg: case.vehicles[0].origin_lat_deg, lon_deg: case.vehicles[0].origin_lon_deg, alt_m: 0.0 };
    let frame = LocalFrame::new(origin);
    let opts = TrackOptions { origin: Some(origin), ..Default::default() };
    let cfg = LocateConfig { seed, grid_center_en: Some((0.0, 0.0)), grid_size_m: 2000.0, ..cfg.clone() };
    let truth = (case.vehicles[0].tag_east_m, case.vehicles[0].tag_north_m);
    let err = |e: &Estimate| (e.east_m - truth.0).hypot(e.north_m - truth.1);
    let mut platforms = Vec::new();
    let mut alone_m = Vec::new();
    for (k, v) in case.vehicles.iter().enumerate() {
        let sv = simulate_survey(&SurveyScenario { seed: seed * 16 + k as u64, ..v.clone() });
        let poses = PoseTrack::new(&sv.track, &opts, case.name)?;
        // Alone as together: its heading offset estimated (a run over several keeps every
        // platform's). Alone and left to choose by the Bayes factor only, these vehicles
        // dropped it and erred less than with it, 23 m against 39 m over seeds 100–105,
        // where together gave 18 m: a comparison of models, not of fusion.
        let as_together = LocateConfig { heading_offset_always: true, ..cfg.clone() };
        let one = locate(&sv.bearings, &poses, &as_together, &mut |_, _, _| {});
        alone_m.push(one.ok().and_then(|r| r.last().map(err)).unwrap_or(f64::NAN));
        platforms.push(Prepared {
            bearings: sv.bearings,
            track: sv.track,
            poses,
            config: cfg.clone(),
            time_offset: None,
            name: format!("vehicle {}", k + 1),
        });
    }
    let (stations, station_bearings) = match &case.towers {
        Some(t) => {
            let tv = simulate_towers(&TowerScenario { seed: seed * 16 + 15, ..t.clone() });
            let only = PreparedSeveral {
                platforms: Vec::new(),
                stations: tv.stations.clone(),
                station_bearings: tv.bearings.clone(),
                frame,
                config: cfg.clone(),
                fix_window: crate::localize::stations::FixWindow::Auto,
            };
            let r = locate_several(&only, &mut |_, _, _| {}, &|| false);
            alone_m.push(r.ok().and_then(|r| r.result.last().map(err)).unwrap_or(f64::NAN));
            (tv.stations, tv.bearings)
        }
        None => (Vec::new(), Vec::new()),
    };
    let all = PreparedSeveral {
        platforms,
        stations,
        station_bearings,
        frame,
        config: cfg,
        fix_window: crate::localize::stations::FixWindow::Auto,
    };
    let r = locate_several(&all, &mut |_, _, _| {}, &|| false)?;
    let e = *r.result.last().ok_or_else(|| crate::Error::config("no estimate"))?;
    let (dx, dy) = (e.east_m - truth.0, e.north_m - truth.1);
    Ok(PlatformRun {
        seed,
        error_m: dx.hypot(dy),
        inside: Ellipse::contains(&e.cov, 0.95, dx, dy),
        major_m: e.ellipse95().major_m,
        alone_m,
    })
}

/// The median of `v` (NaN-free), or NaN when empty.
fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// The table of every standard case over `seeds` with `cfg`: the joint run's median and
/// 90th-percentile error, its coverage and median ellipse, and each platform alone.
pub fn platform_table(seeds: std::ops::Range<u64>, cfg: &LocateConfig) -> Result<String> {
    let mut out = format!(
        "{:<12} {:>5} {:>9} {:>9} {:>9} {:>10}  alone (median): each vehicle, then the towers\n",
        "case", "runs", "median", "p90", "coverage", "ellipse a"
    );
    for case in standard_platform_cases() {
        let runs: Vec<PlatformRun> = seeds.clone().map(|s| run_platform_case(&case, s, cfg)).collect::<Result<_>>()?;
        let mut e: Vec<f64> = runs.iter().map(|r| r.error_m).collect();
        e.sort_by(f64::total_cmp);
        let p90 = e[((e.len() as f64 - 1.0) * 0.9).round() as usize];
        let cover = runs.iter().filter(|r| r.inside).count() as f64 / runs.len() as f64;
        let alone: Vec<String> = (0..runs[0].alone_m.len())
            .map(|k| format!("{:.1} m", median(runs.iter().map(|r| r.alone_m[k]).collect())))
            .collect();
        out.push_str(&format!(
            "{:<12} {:>5} {:>7.2} m {:>7.2} m {:>8.0} % {:>8.1} m  {}\n",
            case.name,
            runs.len(),
            median(e.clone()),
            p90,
            100.0 * cover,
            median(runs.iter().map(|r| r.major_m).collect()),
            alone.join(", ")
        ));
    }
    Ok(out)
}
