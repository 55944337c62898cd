//! One run over several platforms and fixed stations (docs/reference.md: `--bearings B --track T`
//! pairs repeated, in order, and `--stations` beside them): each platform's inputs read
//! and checked as one run's are ([`LocateJob::prepare`]: its own clock offset, its own
//! heading source), all in the frame of the first track; every platform's bearings
//! pooled into windows along its own track, the stations' bearings each a window at its
//! station; the platforms aligned ([`super::platforms`]) and the windows fused, in time
//! order, by the one filter (or the batch fit).
//!
//! Stations alone (no track) go through the same path: with a walking tag that is the
//! animal's path through the filter, written as a series of fixes ([`filter_fixes`]).
//! A walking tag has no one position to align at: its platforms keep their own offsets
//! and learn their noise alone, the stations from the series fit (`walking_noise`).

use super::batch;
use super::checks::SEARCH_REACH_M;
use super::job::{LocateJob, Prepared, Said};
use super::lenth::LenthFix;
use super::locate::{LocateConfig, LocateResult, Motion, Preset, batch_config, check_grid, fuse, too_few_windows};
use super::observe::{Window, WindowStats, build_windows};
use super::platforms::{Alignment, PlatformPrior, align, apply};
use super::series::{SeriesConfig, series_fit};
use super::stations::{
    FixRow, FixWindow, Station, StationBearing, UtmZone, apply_declination, fix_groups, parse_station_bearings,
    parse_stations,
};
use super::{Estimate, NoiseModel};
use crate::error::{Error, Result};
use crate::geo::{LatLon, LocalFrame};
use std::path::PathBuf;

/// Fixed stations and their bearings.
#[derive(Debug, Clone)]
pub struct StationInputs {
    /// The stations CSV.
    pub stations: PathBuf,
    /// Their bearings (with a `station` column).
    pub bearings: PathBuf,
    /// The UTM zone of projected station coordinates.
    pub utm: Option<UtmZone>,
    /// Without a `fix` column: how bearings group into fixes (for a walking animal's
    /// series fit).
    pub fix_window: FixWindow,
    /// Magnetic declination added to the stations' world azimuths, degrees east
    /// ([`apply_declination`]; 0 for true bearings).
    pub declination_deg: f64,
}

/// Several platforms, stations, or both, in one run.
#[derive(Debug, Clone)]
pub struct SeveralJob {
    /// One job per moving platform, in order; the first's configuration and search are
    /// the run's.
    pub platforms: Vec<LocateJob>,
    /// Fixed stations.
    pub stations: Option<StationInputs>,
    /// The run's configuration when there is no platform (stations alone).
    pub config: LocateConfig,
}

/// Inputs of a run of several, read and checked, in one frame.
#[derive(Debug)]
pub struct PreparedSeveral {
    /// Each platform's, as one run's.
    pub platforms: Vec<Prepared>,
    /// The stations.
    pub stations: Vec<Station>,
    /// Their bearings, in time order.
    pub station_bearings: Vec<StationBearing>,
    /// The common frame: the first track's (or the first station's).
    pub frame: LocalFrame,
    /// The run's configuration, its search square covering every platform and station.
    pub config: LocateConfig,
    /// How the stations' bearings group into fixes without a `fix` column.
    pub fix_window: FixWindow,
}

/// What a run of several gives.
#[derive(Debug, Clone)]
pub struct SeveralResult {
    /// The fused result (its windows aligned).
    pub result: LocateResult,
    /// The alignment (none for a single platform).
    pub alignment: Option<Alignment>,
    /// Each platform's name: its bearings file, or the station.
    pub names: Vec<String>,
    /// Each platform's noise group (an index of [`Alignment::groups`]).
    pub noise_groups: Vec<u16>,
}

impl SeveralJob {
    /// Reads and checks every input (see the module docs).
    pub fn prepare(&self, say: &mut dyn FnMut(Said)) -> Result<PreparedSeveral> {
        let mut platforms: Vec<Prepared> = Vec::new();
        let mut origin: Option<LatLon> = None;
        for job in &self.platforms {
            let mut job = job.clone();
            job.track_options.origin = origin.or(job.track_options.origin);
            let p = job.prepare(say)?;
            origin.get_or_insert(p.poses.frame.origin);
            platforms.push(p);
        }
        let (stations, station_bearings) = match &self.stations {
            Some(s) => {
                let read = |p: &PathBuf| std::fs::read_to_string(p).map_err(|e| Error::io(p, e));
                let mut st = parse_stations(&s.stations, &read(&s.stations)?, s.utm)?;
                let (mut b, warns) = parse_station_bearings(&s.bearings, &read(&s.bearings)?)?;
                apply_declination(&mut st, &mut b, s.declination_deg);
                warns.into_iter().for_each(|w| say(Said::Warning(w)));
                if let Some(b) = b.iter().find(|b| !st.iter().any(|s| s.name == b.station)) {
                    return Err(Error::format(
                        &s.bearings,
                        format!("station '{}' is not in {}", b.station, s.stations.display()),
                    ));
                }
                (st, b)
            }
            None => (Vec::new(), Vec::new()),
        };
        let frame = match (origin, stations.first()) {
            (Some(o), _) => LocalFrame::new(o),
            (None, Some(s)) => LocalFrame::new(LatLon { lat_deg: s.lat_deg, lon_deg: s.lon_deg, alt_m: 0.0 }),
            (None, None) => return Err(Error::config("nothing to locate from: no track and no stations")),
        };
        let mut config = platforms.first().map_or_else(|| self.config.clone(), |p| p.config.clone());
        let searched = self.platforms.first().is_some_and(|j| j.search != Default::default());
        if !searched && config.preset != Preset::Paper {
            let (c, size) = union_square(&platforms, &stations, &frame);
            (config.grid_center_en, config.grid_size_m) = (Some(c), size);
        }
        let fix_window = self.stations.as_ref().map_or(FixWindow::Auto, |s| s.fix_window);
        Ok(PreparedSeveral { platforms, stations, station_bearings, frame, config, fix_window })
    }
}

/// The square holding every platform's search square and every station with
/// [`SEARCH_REACH_M`] around it: (centre east/north, side), m.
fn union_square(platforms: &[Prepared], stations: &[Station], frame: &LocalFrame) -> ((f64, f64), f64) {
    let (mut e0, mut e1, mut n0, mut n1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    let mut take = |(ce, cn): (f64, f64), half: f64| {
        (e0, e1, n0, n1) = (e0.min(ce - half), e1.max(ce + half), n0.min(cn - half), n1.max(cn + half));
    };
    for p in platforms {
        take(p.config.grid_center_en.unwrap_or((0.0, 0.0)), p.config.grid_size_m / 2.0);
    }
    for s in stations {
        take(frame.en(s.lat_deg, s.lon_deg), SEARCH_REACH_M);
    }
    (((e0 + e1) / 2.0, (n0 + n1) / 2.0), (e1 - e0).max(n1 - n0))
}

/// Each station bearing as a window at its station: a world azimuth (turned by the
/// station's heading where it has one) of no σ of its own (the stations' noise group
/// learns it), platform `first + the station's index`.
pub fn station_windows(
    stations: &[Station],
    bearings: &[StationBearing],
    frame: &LocalFrame,
    first: u16,
    min_sigma_deg: f64,
) -> Vec<Window> {
    bearings
        .iter()
        .filter_map(|b| {
            let k = stations.iter().position(|s| s.name == b.station)?;
            let s = &stations[k];
            let (e, n) = frame.en(s.lat_deg, s.lon_deg);
            Some(Window {
                t_us: b.timestamp_us,
                east_m: e,
                north_m: n,
                z_rad: crate::angle::wrap_pi((b.bearing_deg + s.heading_deg.unwrap_or(0.0)).to_radians()),
                sigma_rad: min_sigma_deg.to_radians(),
                n: 1,
                confidence: 1.0,
                platform: first + k as u16,
            })
        })
        .collect()
}

/// Runs the localizer over every platform and station of `p`; `on_step` sees every
/// estimate as it is made.
pub fn locate_several(
    p: &PreparedSeveral,
    on_step: &mut dyn FnMut(&Estimate, usize, usize),
    stop: &dyn Fn() -> bool,
) -> Result<SeveralResult> {
    // Each platform's offset is aligned against the first's, and the first's kept: the
    // choice of one platform's model ([`super::locate::learn`]) is not made for several
    // (left to choose, two vehicles with 3° and −4° mounting biases dropped the common
    // offset, and their 95 % ellipses held the tag in half of the runs).
    let mut cfg = LocateConfig { heading_offset_always: true, ..p.config.clone() };
    check_grid(&cfg)?;
    if cfg.preset == Preset::Paper && p.platforms.len() + p.stations.len() > 1 {
        return Err(Error::config("the paper's preset has one platform: several platforms or stations need ours"));
    }
    if cfg.heading_ambiguity > 1 && p.platforms.len() + p.stations.len() > 1 {
        return Err(Error::config("--heading-ambiguity resolves one platform's rotation: give one platform"));
    }
    let Gathered { mut windows, stats, names, priors } = gather(p, &mut cfg);
    windows.sort_by_key(|w| w.t_us);
    if windows.len() < 2 {
        return Err(too_few_windows(windows.len(), &stats, &cfg));
    }
    let first_fix = match p.platforms.first() {
        Some(pl) => pl.poses.fixes_en().next().map(|(_, e, n)| (e, n)).unwrap_or((0.0, 0.0)),
        None => (windows[0].east_m, windows[0].north_m),
    };
    let mut notes = Vec::new();
    let mut alignment = None;
    let used: Vec<bool> = (0..priors.len()).map(|k| windows.iter().any(|w| w.platform as usize == k)).collect();
    for (name, _) in names.iter().zip(&used).filter(|(_, u)| !**u) {
        notes.push(format!("{name}: no usable bearing (none with a pose and the confidence asked): not fused"));
    }
    if let Motion::RandomWalk(_) = cfg.motion {
        // A walking tag has no one position to align the platforms at: each learns its
        // noise alone (a platform's own run is short against the walk), the stations
        // their biases and noise from the series of fixes (a position per fix).
        notes.extend(walking_noise(&mut windows, p, &cfg, first_fix)?);
        if cfg.noise.is_none() {
            cfg.noise = Some(NoiseModel { floor_rad: 0.0, temper: 1.0, outlier: cfg.outlier });
        }
    } else if used.iter().filter(|u| **u).count() > 1 {
        let a = align_platforms(&mut windows, &priors, &mut cfg, first_fix)?;
        notes.extend(alignment_notes(&a, &priors, &names, &used));
        alignment = Some(a);
    }
    let extra = alignment.as_ref().map_or([[0.0; 2]; 2], |a| a.extra_cov_en);
    let widen = |e: &Estimate| {
        let mut e = *e;
        (0..2).for_each(|i| (0..2).for_each(|j| e.cov[i][j] += extra[i][j]));
        e
    };
    // The first platform's receiver (towers stand still: their place is surveyed once).
    let gps = match p.platforms.first() {
        Some(pl) => {
            let span = (windows[0].t_us, windows[windows.len() - 1].t_us);
            super::gps_error::model_for(&pl.poses, &cfg.gps, span).0
        }
        None => super::gps_error::GpsErrorModel::none(),
    };
    let mut result = fuse(windows, stats, first_fix, &cfg, &gps, notes, &mut |e, i, n| on_step(&widen(e), i, n), stop)?;
    // What the relative offsets' uncertainty adds, which the aligned windows cannot show.
    result.estimates.iter_mut().for_each(|e| *e = widen(e));
    if let Some(pl) = p.platforms.first() {
        result.set_line(&pl.poses);
    }
    let noise_groups = priors.iter().map(|q| q.noise_group).collect();
    Ok(SeveralResult { result, alignment, names, noise_groups })
}

/// Every platform's and station's windows (in no particular order), their pooling
/// counts, names and priors.
struct Gathered {
    windows: Vec<Window>,
    stats: WindowStats,
    names: Vec<String>,
    priors: Vec<PlatformPrior>,
}

/// The windows of every platform (pooled along its own track) and station (one per
/// bearing); with stations alone, the filter's offset prior becomes a tower's.
fn gather(p: &PreparedSeveral, cfg: &mut LocateConfig) -> Gathered {
    let station_sd = SeriesConfig::default().bias_prior_deg.to_radians();
    let (mut windows, mut stats, mut names, mut priors) = (Vec::new(), WindowStats::default(), Vec::new(), Vec::new());
    let moving_sd = cfg.heading_offset.then_some(cfg.heading_offset_sd_deg.to_radians());
    for (k, pl) in p.platforms.iter().enumerate() {
        let (mut w, st) = build_windows(&pl.bearings, &pl.poses, &cfg.windows);
        w.iter_mut().for_each(|w| w.platform = k as u16);
        windows.extend(w);
        add_stats(&mut stats, &st);
        names.push(pl.name.clone());
        priors.push(PlatformPrior { offset_sd_rad: moving_sd, noise_group: k as u16 });
    }
    let first_station = p.platforms.len() as u16;
    windows.extend(station_windows(
        &p.stations,
        &p.station_bearings,
        &p.frame,
        first_station,
        cfg.windows.min_sigma_deg,
    ));
    stats.bearings += p.station_bearings.len();
    stats.used += p.station_bearings.len();
    for s in &p.stations {
        names.push(format!("station {}", s.name));
        priors.push(PlatformPrior {
            offset_sd_rad: cfg.heading_offset.then_some(station_sd),
            noise_group: first_station,
        });
    }
    if p.platforms.is_empty() {
        // The reference is a station: the filter's offset prior is a tower's.
        cfg.heading_offset_sd_deg = station_sd.to_degrees();
    }
    Gathered { windows, stats, names, priors }
}

/// The platforms aligned at one position ([`align`]) and their windows turned and widened
/// ([`apply`]); the run's noise model is then held (floor 0, λ = 1), each group's being in
/// its windows' σ: learned again over the whole, interleaved in time, the tempering would
/// be counted twice.
fn align_platforms(
    windows: &mut [Window],
    priors: &[PlatformPrior],
    cfg: &mut LocateConfig,
    first_fix: (f64, f64),
) -> Result<Alignment> {
    let bcfg = batch_config(cfg, cfg.grid_center_en.unwrap_or(first_fix));
    let start = batch::fit(windows, &NoiseModel::default(), &bcfg).map(|f| (f.east_m, f.north_m));
    let start = start.ok_or_else(|| Error::config("the bearings of the platforms do not fix a position"))?;
    let a = align(windows, priors, start, cfg.loss)
        .ok_or_else(|| Error::config("the platforms cannot be aligned: their bearings do not fix a position"))?;
    apply(windows, priors, &a);
    if cfg.noise.is_none() {
        cfg.noise = Some(NoiseModel { floor_rad: 0.0, temper: 1.0, outlier: cfg.outlier });
    }
    Ok(a)
}

/// For a walking tag: each moving platform's noise model learned from its own windows
/// (a batch fit of its run alone) and folded into their σ, and the stations' compass
/// biases and network σ from pddf's series fit ([`super::series`]), taken out of and
/// folded into theirs. Offsets between platforms are not measured (each keeps its own,
/// and the filter estimates one common offset). Returns the notes.
fn walking_noise(
    windows: &mut [Window],
    p: &PreparedSeveral,
    cfg: &LocateConfig,
    first_fix: (f64, f64),
) -> Result<Vec<String>> {
    let mut notes = Vec::new();
    let base = NoiseModel { outlier: cfg.outlier, ..NoiseModel::default() };
    for k in 0..p.platforms.len() {
        let own: Vec<Window> = windows.iter().filter(|w| w.platform as usize == k).copied().collect();
        let bcfg = batch_config(cfg, cfg.grid_center_en.unwrap_or(first_fix));
        let Some(f) = batch::fit(&own, &base, &bcfg) else { continue };
        let m = batch::learn_noise(&own, [f.east_m, f.north_m, f.heading_offset_rad], &base, cfg.loss);
        for w in windows.iter_mut().filter(|w| w.platform as usize == k) {
            w.sigma_rad = w.sigma_rad.hypot(m.floor_rad) / m.temper.max(1e-6).sqrt();
        }
        notes.push(format!(
            "{}: its bearings' floor σ {:.2}°, tempering λ = {:.3} (learned alone)",
            p.platforms[k].name,
            m.floor_rad.to_degrees(),
            m.temper
        ));
    }
    if p.stations.is_empty() {
        return Ok(notes);
    }
    let (_, fit) = series_fit(&p.stations, &p.station_bearings, p.fix_window, &SeriesConfig::default())?;
    let sigma = fit.sigma_deg.first().copied().unwrap_or(5.0).to_radians();
    let first = p.platforms.len();
    for w in windows.iter_mut().filter(|w| w.platform as usize >= first) {
        let b = fit.biases_deg[w.platform as usize - first].to_radians();
        w.z_rad = crate::angle::wrap_pi(w.z_rad - b);
        w.sigma_rad = w.sigma_rad.hypot(sigma);
    }
    let biases: Vec<String> =
        p.stations.iter().zip(&fit.biases_deg).map(|(s, b)| format!("{} {b:+.2}°", s.name)).collect();
    notes.push(format!(
        "stations (from the series of fixes): compass biases {}; bearing noise {:.2}°",
        biases.join(", "),
        sigma.to_degrees()
    ));
    Ok(notes)
}

fn add_stats(a: &mut WindowStats, b: &WindowStats) {
    a.bearings += b.bearings;
    a.used += b.used;
    a.no_pose += b.no_pose;
    a.low_confidence += b.low_confidence;
    a.uniform_windows += b.uniform_windows;
}

/// What the alignment found, a line per platform.
fn alignment_notes(a: &Alignment, priors: &[PlatformPrior], names: &[String], used: &[bool]) -> Vec<String> {
    let mut out = Vec::new();
    for (k, name) in names.iter().enumerate() {
        if !used[k] {
            continue;
        }
        let g = &a.groups[priors[k].noise_group as usize];
        let noise = format!("its bearings' floor σ {:.2}°, tempering λ = {:.3}", g.floor_rad.to_degrees(), g.temper);
        out.push(if k == 0 {
            format!("{name}: the reference; {noise}")
        } else {
            format!(
                "{name}: heading offset {:+.2}° ± {:.2}° against {}; {noise}",
                a.relative_rad[k].to_degrees(),
                a.relative_sd_rad[k].to_degrees(),
                names[0]
            )
        });
    }
    out
}

/// A walking animal's path through the filter as a series of fixes, for stations alone:
/// for each group of bearings ([`fix_groups`]), the filter's estimate after its last
/// bearing, with the group's count and its bearings' RMS residual there (before the
/// stations' biases). In the frame of the first station, as the series fit's.
pub fn filter_fixes(p: &PreparedSeveral, r: &SeveralResult) -> Result<(LocalFrame, Vec<FixRow>)> {
    let (frame, groups) = fix_groups(&p.stations, &p.station_bearings, p.fix_window)?;
    let rows = groups
        .into_iter()
        .map(|g| {
            let result = match r.result.estimates.iter().rfind(|e| e.t_us <= g.last_us) {
                None => Err("no_estimate"),
                Some(e) => {
                    // From the run's frame into the stations' (the same origin here: the
                    // first station's, with no track), through latitude and longitude.
                    let (lat, lon) = p.frame.latlon(e.east_m, e.north_m);
                    let (x, y) = frame.en(lat, lon);
                    let r2: f64 = g
                        .obs
                        .iter()
                        .map(|&(_, sx, sy, b)| crate::angle::wrap_pi(b.to_radians() - (x - sx).atan2(y - sy)).powi(2))
                        .sum();
                    Ok(LenthFix {
                        x,
                        y,
                        kappa: 0.0,
                        cov: e.cov,
                        iterations: 0,
                        rms_residual_deg: (r2 / g.obs.len().max(1) as f64).sqrt().to_degrees(),
                    })
                }
            };
            FixRow { fix: g.fix, t_us: g.t_us, n_bearings: g.obs.len(), result }
        })
        .collect();
    Ok((frame, rows))
}
