//! `pddf locate --stations S --bearings B`: a series of fixes from fixed towers, by
//! Lenth's estimators (the library's `localize::stations` and `localize::lenth`).

use super::locate::{LocateArgs, LossArg};
use crate::outfile::{AtomicFile, check_outputs, write_atomic};
use anyhow::{Context, Result};
use pddf::localize::lenth::LenthLoss;
use pddf::localize::series::{SeriesConfig, series_fit};
use pddf::localize::stations::{UtmZone, fix_series, parse_station_bearings, parse_stations};
use pddf::output::ESTIMATES_HEADER;
use pddf::output::fixes::FixMap;
use std::io::Write;
use std::path::Path;

/// Runs the command.
pub fn run(a: &LocateArgs, stations: &Path) -> Result<()> {
    if a.bearings.len() > 1 {
        anyhow::bail!("--stations without a track reads one --bearings file (the stations' bearings)");
    }
    let mut outs: Vec<(&Path, &str)> = Vec::new();
    for (p, what) in [(&a.output, "--output"), (&a.geojson, "--geojson"), (&a.kml, "--kml")] {
        if let Some(p) = p {
            outs.push((p, what));
        }
    }
    check_outputs(&[(stations, "stations"), (a.bearings(), "bearings")], &outs)?;
    if a.map.is_some() {
        anyhow::bail!("--map draws a track's run; with --stations give --geojson or --kml");
    }
    let read = |p: &Path| std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()));
    let utm = a.utm_zone.as_deref().map(UtmZone::parse).transpose()?;
    let st = parse_stations(stations, &read(stations)?, utm)?;
    let (bearings, warnings) = parse_station_bearings(a.bearings(), &read(a.bearings())?)?;
    for w in &warnings {
        eprintln!("pddf: warning: {w}");
    }
    let loss = match a.loss {
        LossArg::Mle => Some(LenthLoss::Mle),
        LossArg::Huber => Some(LenthLoss::Huber(1.5)),
        LossArg::Andrews => Some(LenthLoss::Andrews(1.5)),
        LossArg::Pddf => None,
    };
    let (frame, rows) = match loss {
        Some(l) => fix_series(&st, &bearings, a.fix_window, l)?,
        None => {
            let (frame, fit) = series_fit(&st, &bearings, a.fix_window, &SeriesConfig::default())?;
            for (s, b) in st.iter().zip(&fit.biases_deg) {
                eprintln!("pddf: station {}: compass bias {b:+.2}°", s.name);
            }
            eprintln!("pddf: bearing noise of the network: {:.2}° (1-σ)", fit.sigma_deg[0]);
            (frame, fit.rows)
        }
    };
    let ok = write_series(a, &frame, &st, &rows)?;
    eprintln!(
        "pddf: {} stations, {} bearings → {} fixes ({ok} located by {}), in the frame of station {}",
        st.len(),
        bearings.len(),
        rows.len(),
        match loss {
            Some(LenthLoss::Mle) => "Lenth's maximum likelihood",
            Some(LenthLoss::Huber(_)) => "Lenth's Huber (1.5)",
            Some(LenthLoss::Andrews(_)) => "Lenth's Andrews (1.5)",
            None => "pddf's series fit",
        },
        st[0].name
    );
    Ok(())
}

/// Writes a series of fixes: the estimates CSV (DESIGN.md: one row per fix, then
/// `fix,n_bearings,status`), and the `--geojson`/`--kml` maps of it; returns the fixes
/// located.
pub(super) fn write_series(
    a: &LocateArgs,
    frame: &pddf::geo::LocalFrame,
    st: &[pddf::localize::stations::Station],
    rows: &[pddf::localize::stations::FixRow],
) -> Result<usize> {
    let mut out = AtomicFile::create(a.output.as_deref().unwrap_or(Path::new("-")))?;
    writeln!(out, "{ESTIMATES_HEADER},fix,n_bearings,status")?;
    let mut ok = 0;
    for r in rows {
        match &r.result {
            Ok(f) => {
                ok += 1;
                let (lat, lon) = frame.latlon(f.x, f.y);
                writeln!(
                    out,
                    "{},{lat:.8},{lon:.8},{:.3},{:.3},{:.3},{:.3},{:.4},,{},{},ok",
                    r.t_us,
                    f.x,
                    f.y,
                    f.cov[0][0].sqrt(),
                    f.cov[1][1].sqrt(),
                    f.cov[0][1],
                    r.fix,
                    r.n_bearings
                )?;
            }
            Err(why) => writeln!(out, "{},,,,,,,,,{},{},{why}", r.t_us, r.fix, r.n_bearings)?,
        }
    }
    let map = FixMap { frame, stations: st, rows };
    if let Some(p) = &a.geojson {
        write_atomic(p, serde_json::to_string_pretty(&map.geojson())?.as_bytes())?;
    }
    if let Some(p) = &a.kml {
        write_atomic(p, map.kml().as_bytes())?;
    }
    out.commit()?;
    Ok(ok)
}
