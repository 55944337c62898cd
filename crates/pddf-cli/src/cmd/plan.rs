//! `pddf plan`: the next leg for the vehicle, from the bearings and track so far
//! (docs/reference.md, "Plan JSON").

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use pddf::gps::TrackOptions;
use pddf::localize::job::{LocateJob, Said, Search};
use pddf::localize::locate::{LocateConfig, locate};
use pddf::plan::{Criterion, Limits, PlanInput, plan};
use std::path::PathBuf;

/// How legs are scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CriterionArg {
    /// The expected log-determinant of the Fisher information after the leg.
    Fisher,
    /// The expected entropy of the cloud after the leg, by simulation.
    Entropy,
    /// The expected time to a fix: the leg, then homing on the estimate.
    TimeToFix,
}

/// The planner's options, shared by `pddf plan`, `serve` and `live`.
#[derive(Args, Debug, Clone)]
pub struct PlannerArgs {
    /// The vehicle's smallest turn radius, m (0: turns on the spot, as a multirotor).
    #[arg(long, default_value_t = 20.0, value_parser = super::finite_in(0.0, 10_000.0))]
    pub turn_radius: f64,
    /// A geofence: a CSV of its vertices, `lat_deg,lon_deg` (a header line is allowed).
    #[arg(long)]
    pub geofence: Option<PathBuf>,
    /// The fix wanted: the 95 % ellipse's semi-major axis under this, m.
    #[arg(long, default_value_t = 20.0, value_parser = super::finite_in(0.1, 100_000.0))]
    pub target_m: f64,
    /// A leg's length, s.
    #[arg(long, default_value_t = 15.0, value_parser = super::finite_in(1.0, 3600.0))]
    pub leg_s: f64,
    /// How legs are scored.
    #[arg(long, value_enum, default_value_t = CriterionArg::TimeToFix)]
    pub criterion: CriterionArg,
    /// A circle the vehicle must not enter: its centre and radius, `LAT,LON,METRES`
    /// (repeatable: a nest, a mast, a road).
    #[arg(long, value_name = "LAT,LON,METRES", value_parser = keep_out_arg, allow_hyphen_values = true)]
    pub keep_out: Vec<[f64; 3]>,
}

fn keep_out_arg(s: &str) -> Result<[f64; 3], String> {
    let v = super::floats(s, "--keep-out", 3..=3).map_err(|e| e.to_string())?;
    if v[0].abs() > 90.0 || v[1].abs() > 180.0 || !(v[2] > 0.0 && v[2] < 100_000.0) {
        return Err(format!("--keep-out: LAT,LON within range and a radius above 0 m, got '{s}'"));
    }
    Ok([v[0], v[1], v[2]])
}

impl PlannerArgs {
    /// The geofence's vertices (lat, lon), read from `--geofence`.
    pub fn fence(&self) -> Result<Option<Vec<(f64, f64)>>> {
        self.geofence.as_deref().map(read_geofence).transpose()
    }

    fn criterion(&self) -> Criterion {
        match self.criterion {
            CriterionArg::Fisher => Criterion::Fisher,
            CriterionArg::Entropy => Criterion::Entropy,
            CriterionArg::TimeToFix => Criterion::TimeToFix,
        }
    }
}

/// Options of `pddf plan`.
#[derive(Args, Debug)]
pub struct PlanArgs {
    /// Bearings CSV so far.
    #[arg(long)]
    pub bearings: PathBuf,
    /// The platform's track so far (a track CSV, GPX, NMEA or a flight log).
    #[arg(long)]
    pub track: PathBuf,
    /// A heading or attitude CSV (docs/reference.md, "Heading CSV").
    #[arg(long)]
    pub heading: Option<PathBuf>,
    #[command(flatten)]
    pub attitude: super::AttitudeArgs,
    /// The vehicle's speed, m/s (default: its speed over the track's last 10 s).
    #[arg(long, value_parser = super::finite_in(0.1, 200.0))]
    pub speed: Option<f64>,
    #[command(flatten)]
    pub planner: PlannerArgs,
    /// Particles of the localizer run first.
    #[arg(long, default_value_t = 5000)]
    pub particles: usize,
    /// The plan, JSON (default: standard output).
    #[arg(long, short)]
    pub output: Option<PathBuf>,
}

/// A geofence file: `lat_deg,lon_deg` lines (a header or `#` lines skipped).
fn read_geofence(p: &std::path::Path) -> Result<Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?;
    let mut v = Vec::new();
    for (i, l) in text.lines().enumerate() {
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') || l.starts_with("lat") {
            continue;
        }
        let f: Vec<f64> = l
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| anyhow::anyhow!("{}:{}: expected lat_deg,lon_deg, got '{l}'", p.display(), i + 1))?;
        match f[..] {
            [lat, lon] if lat.abs() <= 90.0 && lon.abs() <= 180.0 => v.push((lat, lon)),
            _ => bail!("{}:{}: expected lat_deg,lon_deg within range, got '{l}'", p.display(), i + 1),
        }
    }
    if v.len() < 3 {
        bail!("{}: a geofence needs at least three vertices, found {}", p.display(), v.len());
    }
    Ok(v)
}

/// What a plan starts from: the localizer's newest estimate, its cloud and the
/// information a second of its windows carries, and the track.
pub struct PlanFrom<'a> {
    /// The estimate shown.
    pub estimate: &'a pddf::localize::Estimate,
    /// The localizer's cloud (east, north), m; empty: the estimate alone.
    pub cloud: &'a [(f64, f64)],
    /// Information per second about the bearing, rad⁻² s⁻¹.
    pub info_per_s: f64,
    /// Whether the localizer estimates the array's heading offset.
    pub heading_offset: bool,
    /// The track.
    pub poses: &'a pddf::gps::PoseTrack,
    /// Now: the newest bearing's time, UNIX µs.
    pub now_us: i64,
    /// The vehicle's speed, m/s (`None`: from the track's last 10 s).
    pub speed: Option<f64>,
}

/// The plan from `from` under `opts` (`fence`: the geofence's vertices, lat and lon), as
/// the Plan JSON (docs/reference.md) and a one-line summary.
pub fn plan_json(
    from: &PlanFrom,
    opts: &PlannerArgs,
    fence: Option<&[(f64, f64)]>,
) -> Result<(serde_json::Value, String)> {
    let (e, poses) = (from.estimate, from.poses);
    let fixes: Vec<(i64, f64, f64)> = poses.fixes_en().collect();
    let Some(&(_, le, ln)) = fixes.iter().rev().find(|f| f.0 <= from.now_us).or(fixes.last()) else {
        bail!("the track has no fix to plan from")
    };
    let pose = poses.pose_at(from.now_us);
    let (ve, vn) = pose.map_or((le, ln), |q| (q.east_m, q.north_m));
    // The vehicle's direction and speed from the last 10 s of fixes.
    let recent: Vec<_> = fixes.iter().filter(|f| f.0 >= from.now_us - 10_000_000 && f.0 <= from.now_us).collect();
    let (course, speed) = match (recent.first(), recent.last()) {
        (Some(f), Some(l)) if l.0 > f.0 => {
            let d = (l.1 - f.1).hypot(l.2 - f.2);
            ((l.1 - f.1).atan2(l.2 - f.2), d / ((l.0 - f.0) as f64 * 1e-6))
        }
        _ => (pose.map_or(0.0, |q| q.heading_rad), 0.0),
    };
    let speed = from.speed.unwrap_or(if speed > 0.3 { speed } else { 5.0 });
    let geofence = fence.iter().copied().flatten().map(|&(la, lo)| poses.frame.en(la, lo)).collect();
    let samples: Vec<(f64, f64)> =
        if from.cloud.is_empty() { vec![(e.east_m, e.north_m)] } else { from.cloud.to_vec() };
    let input = PlanInput {
        samples: &samples,
        cov: e.cov,
        at: (ve, vn, course),
        info_per_s: from.info_per_s,
        offset_sd_rad: from.heading_offset.then_some(e.heading_offset_sd_rad),
        limits: Limits {
            speed_mps: speed,
            turn_radius_m: opts.turn_radius,
            geofence,
            keep_out: opts
                .keep_out
                .iter()
                .map(|&[la, lo, r]| {
                    let (e, n) = poses.frame.en(la, lo);
                    (e, n, r)
                })
                .collect(),
        },
        leg_s: opts.leg_s,
        target_m: opts.target_m,
    };
    let criterion = opts.criterion();
    let plan = plan(&input, criterion)?;
    let frame = &poses.frame;
    let el = pddf::localize::Ellipse::from_cov(&plan.cov_after, 0.95);
    let now = pddf::localize::Ellipse::from_cov(&e.cov, 0.95);
    let (elat, elon) = frame.latlon(e.east_m, e.north_m);
    let (vlat, vlon) = frame.latlon(ve, vn);
    let r2 = |x: f64| (x * 100.0).round() / 100.0;
    let r7 = |x: f64| (x * 1e7).round() / 1e7;
    let json = serde_json::json!({
        "criterion": match criterion {
            Criterion::Fisher => "fisher",
            Criterion::Entropy => "entropy",
            Criterion::TimeToFix => "time-to-fix",
        },
        "criterion_value": r2(plan.value * 100.0) / 100.0,
        "heading_deg": r2(plan.heading_rad.to_degrees().rem_euclid(360.0)),
        "speed_mps": r2(speed),
        "from": {"lat_deg": r7(vlat), "lon_deg": r7(vlon)},
        "waypoints": plan.waypoints.iter().map(|&(t, e, n)| {
            let (lat, lon) = frame.latlon(e, n);
            serde_json::json!({"lat_deg": r7(lat), "lon_deg": r7(lon), "t_offset_s": r2(t)})
        }).collect::<Vec<_>>(),
        "ellipse95_after": {"major_m": r2(el.major_m), "minor_m": r2(el.minor_m), "orientation_deg": r2(el.orientation_deg)},
        "time_to_fix_s": plan.time_to_fix_s.map(r2),
        "time_to_fix_holding_s": plan.time_to_fix_holding_s.map(r2),
        "target_m": opts.target_m,
        "estimate": {"lat_deg": r7(elat), "lon_deg": r7(elon),
            "ellipse95": {"major_m": r2(now.major_m), "minor_m": r2(now.minor_m), "orientation_deg": r2(now.orientation_deg)}},
        "legs_refused": plan.refused,
    });
    let fix = |t: Option<f64>| t.map_or("over an hour".to_string(), |t| format!("{t:.0} s"));
    let summary = format!(
        "next leg: heading {:.0}° for {:.0} s at {speed:.1} m/s; 95 % ellipse {:.1} × {:.1} m after it; \
         a fix under {} m in {} (holding the course: {})",
        plan.heading_rad.to_degrees().rem_euclid(360.0),
        opts.leg_s,
        el.major_m,
        el.minor_m,
        opts.target_m,
        fix(plan.time_to_fix_s),
        fix(plan.time_to_fix_holding_s)
    );
    Ok((json, summary))
}

/// Runs `pddf plan`.
pub fn run(a: PlanArgs) -> Result<()> {
    if let Some(o) = &a.output {
        let mut inputs = vec![(a.bearings.as_path(), "--bearings"), (a.track.as_path(), "--track")];
        if let Some(h) = &a.heading {
            inputs.push((h.as_path(), "--heading"));
        }
        if let Some(g) = &a.planner.geofence {
            inputs.push((g.as_path(), "--geofence"));
        }
        crate::outfile::check_outputs(&inputs, &[(o.as_path(), "--output")])?;
    }
    let fence = a.planner.fence()?;
    let job = LocateJob {
        bearings: a.bearings.clone(),
        track: a.track.clone(),
        heading_file: a.heading.clone(),
        track_options: a.attitude.apply(TrackOptions::default()),
        tag_freq_hz: None,
        time_offset: None,
        search: Search::default(),
        config: LocateConfig { particles: a.particles, ..LocateConfig::default() },
    };
    let p = job.prepare(&mut |s| match s {
        Said::Warning(w) => eprintln!("pddf: warning: {w}"),
        Said::Note(n) => eprintln!("pddf: {n}"),
    })?;
    let r = locate(&p.bearings, &p.poses, &p.config, &mut |_, _, _| {})?;
    let Some(e) = r.last().copied() else { bail!("{}: no estimate to plan from", a.bearings.display()) };
    // The information one second of bearings carried: the windows' tempered information
    // over their span, over the region's widening.
    let (w0, w1) = (r.windows.first(), r.windows.last());
    let span_s = w0.zip(w1).map_or(0.0, |(a, b)| (b.t_us - a.t_us) as f64 * 1e-6).max(1.0);
    let info: f64 =
        r.windows.iter().map(|w| r.noise.temper / (w.sigma_rad.hypot(r.noise.floor_rad)).powi(2)).sum::<f64>()
            / span_s
            / r.region_widening.max(1.0);
    let from = PlanFrom {
        estimate: &e,
        cloud: &r.cloud,
        info_per_s: info,
        heading_offset: p.config.heading_offset,
        poses: &p.poses,
        now_us: p.bearings.last().map(|b| b.timestamp_us).unwrap_or(0),
        speed: a.speed,
    };
    let (json, summary) =
        plan_json(&from, &a.planner, fence.as_deref()).with_context(|| format!("{}", a.bearings.display()))?;
    let text = serde_json::to_string_pretty(&json)? + "\n";
    match &a.output {
        Some(o) => crate::outfile::write_atomic(o, text.as_bytes())?,
        None => print!("{text}"),
    }
    eprintln!("pddf: {summary}");
    Ok(())
}
