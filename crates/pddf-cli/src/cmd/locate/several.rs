//! `pddf locate` over several platforms, stations beside a track, or stations through
//! the filter (the library's `localize::several`): `--bearings B --track T` repeated, in
//! order, and `--stations S` with the file of the stations' bearings among the
//! `--bearings`.

use super::report::{self, check_run_outputs, path_of};
use super::{EstimateWriter, HeadingArg, LocateArgs, Located, job, locate_config, outputs};
use anyhow::{Context, Result, bail};
use pddf::localize::job::{LocateJob, Said};
use pddf::localize::several::{SeveralJob, StationInputs, filter_fixes, locate_several};
use pddf::localize::stations::UtmZone;
use pddf::output::summary::{InputSummary, PlatformSummary};
use std::io::BufRead;
use std::path::{Path, PathBuf};

/// Whether `path` holds bearings from stations: a header with a `station` column.
fn names_stations(path: &Path) -> Result<bool> {
    let f = std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    for line in std::io::BufReader::new(f).lines() {
        let line = line.with_context(|| format!("cannot read {}", path.display()))?;
        if line.trim().is_empty() || line.starts_with('#') {
            continue;
        }
        return Ok(line.split(',').any(|c| c.trim() == "station"));
    }
    Ok(false)
}

/// The platforms' bearings files (in order) and the stations' one, if any.
fn split_bearings(a: &LocateArgs) -> Result<(Vec<PathBuf>, Option<PathBuf>)> {
    let (mut moving, mut station) = (Vec::new(), None);
    for b in &a.bearings {
        if !names_stations(b)? {
            moving.push(b.clone());
        } else if a.stations.is_none() {
            bail!("{}: bearings from stations (a station column) need --stations", b.display());
        } else if station.replace(b.clone()).is_some() {
            bail!("{}: one bearings file from stations per run (with a station column each)", b.display());
        }
    }
    if a.stations.is_some() && station.is_none() {
        bail!("--stations: none of the --bearings files has a station column");
    }
    if moving.len() != a.track.len() {
        bail!(
            "--bearings and --track come in pairs, one per platform: {} platform bearings files and {} --track",
            moving.len(),
            a.track.len()
        );
    }
    Ok((moving, station))
}

/// Runs the command.
pub fn run(a: &LocateArgs) -> Result<()> {
    if a.follow {
        bail!("--follow reads one platform: give one --bearings and one --track");
    }
    if matches!(a.loss, super::LossArg::Mle | super::LossArg::Pddf) {
        bail!(
            "--loss mle and --loss pddf fit fixes from stations alone; one run over every bearing takes huber or andrews"
        );
    }
    let (moving, station) = split_bearings(a)?;
    if moving.len() > 1 && matches!(a.heading, Some(HeadingArg::Csv(_))) {
        bail!("--heading FILE is one platform's heading: with several platforms give each track its own heading");
    }
    let base = job(a)?;
    let platforms: Vec<LocateJob> = moving
        .iter()
        .zip(&a.track)
        .map(|(b, t)| LocateJob { bearings: b.clone(), track: t.clone(), ..base.clone() })
        .collect();
    let utm = a.utm_zone.as_deref().map(UtmZone::parse).transpose()?;
    let stations = match (&a.stations, station) {
        (Some(s), Some(b)) => Some(StationInputs {
            stations: s.clone(),
            bearings: b,
            utm,
            fix_window: a.fix_window,
            declination_deg: a.declination,
        }),
        _ => None,
    };
    let sj = SeveralJob { platforms, stations, config: locate_config(a)? };
    let outs = outputs(a);
    let mut inputs: Vec<(&Path, &str)> = a.bearings.iter().map(|b| (b.as_path(), "bearings")).collect();
    inputs.extend(a.track.iter().map(|t| (t.as_path(), "track")));
    if let Some(s) = &a.stations {
        inputs.push((s, "stations"));
    }
    if let Some(HeadingArg::Csv(h)) = &a.heading {
        inputs.push((h, "heading file"));
    }
    check_run_outputs(inputs, &outs)?;
    let truth_ll = outs.truth.as_deref().map(pddf::sim::files::read_truth_position).transpose()?;
    let p = sj.prepare(&mut |s| match s {
        Said::Warning(w) => eprintln!("pddf: warning: {w}"),
        Said::Note(n) => eprintln!("pddf: {n}"),
    })?;
    if p.platforms.is_empty() {
        return walking_series(a, &p, &outs, truth_ll);
    }
    // Each row's line of position is seen from the first platform.
    let mut w = EstimateWriter::create(&outs, p.platforms[0].poses.clone())?;
    let t0 = std::time::Instant::now();
    let r = locate_several(&p, &mut |e, i, n| w.step(e, i, n), &crate::interrupted)?;
    let out = w.finish()?;
    let elapsed_s = t0.elapsed().as_secs_f64();
    let truth_en = truth_ll.map(|(la, lo)| p.frame.en(la, lo));
    let paths: Vec<Vec<(f64, f64)>> = p.platforms.iter().map(|pl| path_of(&pl.poses)).collect();
    let name = format!("{} platforms", r.names.len());
    report::write_maps(&name, &outs, &r.result, &p.frame, &paths, truth_en)?;
    out.commit()?;
    let inputs = InputSummary::of(&p.platforms[0]);
    let first_fix = p.platforms.first().and_then(|pl| pl.poses.fixes_en().next()).map(|(_, e, n)| (e, n));
    let platforms = PlatformSummary::all(&r, &p);
    let l = Located { result: r.result, frame: p.frame, first_fix, truth_en, elapsed_s, inputs, platforms };
    report::report(&p.config, a.crlb, &l, outs.summary.as_deref())
}

/// Stations alone, the animal walking: the filter over every bearing, written as a series
/// of fixes (one row per group, its estimate after the group's last bearing), as the
/// series fit's are.
fn walking_series(
    a: &LocateArgs,
    p: &pddf::localize::several::PreparedSeveral,
    outs: &super::Outputs,
    truth_ll: Option<(f64, f64)>,
) -> Result<()> {
    if a.map.is_some() {
        bail!("--map draws a track's run; with --stations give --geojson or --kml");
    }
    let t0 = std::time::Instant::now();
    let r = locate_several(p, &mut |_, _, _| {}, &crate::interrupted)?;
    let elapsed_s = t0.elapsed().as_secs_f64();
    let (frame, rows) = filter_fixes(p, &r)?;
    let ok = crate::cmd::stations::write_series(
        a,
        &frame,
        &p.stations,
        &rows,
        a.utm_zone.as_deref().map(UtmZone::parse).transpose()?,
    )?;
    eprintln!(
        "pddf: {} stations, {} bearings → {} fixes ({ok} located by the particle filter, the animal walking)",
        p.stations.len(),
        p.station_bearings.len(),
        rows.len()
    );
    let inputs = InputSummary {
        track_fixes: 0,
        heading_source: "world",
        moving_fixes: None,
        time_offset_s: None,
        time_offset_sd_s: None,
    };
    let truth_en = truth_ll.map(|(la, lo)| p.frame.en(la, lo));
    let l = Located {
        result: r.result,
        frame: p.frame,
        first_fix: None,
        truth_en,
        elapsed_s,
        inputs,
        platforms: Vec::new(),
    };
    report::report(&p.config, a.crlb, &l, outs.summary.as_deref())
}
