//! `pddf locate --stations S --bearings B`: a series of fixes from fixed towers, by
//! Lenth's estimators (the library's `localize::stations` and `localize::lenth`).

use super::locate::{LocateArgs, LossArg};
use crate::outfile::{AtomicFile, check_outputs, write_atomic};
use anyhow::{Context, Result};
use pddf::localize::lenth::LenthLoss;
use pddf::localize::series::{SeriesConfig, series_fit};
use pddf::localize::stations::{
    FixRow, FixWindow, StationBearing, UtmZone, apply_declination, burst_gap_s, fix_series, parse_station_bearings,
    parse_stations,
};
use pddf::output::ESTIMATE_COLUMNS;
use pddf::output::fixes::FixMap;
use std::io::Write;
use std::path::Path;

/// Runs the command.
pub fn run(a: &LocateArgs, stations: &Path) -> Result<()> {
    if a.bearings.len() > 1 {
        anyhow::bail!("--stations without a track reads one --bearings file (the stations' bearings)");
    }
    let mut outs: Vec<(&Path, &str)> = Vec::new();
    for (p, what) in [(&a.output, "--output"), (&a.geojson, "--geojson"), (&a.kml, "--kml"), (&a.summary, "--summary")]
    {
        if let Some(p) = p {
            outs.push((p, what));
        }
    }
    let mut inputs = vec![(stations, "stations"), (a.bearings(), "bearings")];
    if let Some(t) = &a.truth {
        inputs.push((t.as_path(), "truth"));
    }
    check_outputs(&inputs, &outs)?;
    if a.map.is_some() {
        anyhow::bail!("--map draws a track's run; with --stations give --geojson or --kml");
    }
    let read = |p: &Path| std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()));
    let utm = a.utm_zone.as_deref().map(UtmZone::parse).transpose()?;
    let mut st = parse_stations(stations, &read(stations)?, utm)?;
    // The truth first: a bad truth file is said before the fixes are made.
    let truth = a.truth.as_deref().map(|t| pddf::sim::files::read_truth_rows(t, utm)).transpose()?;
    let (mut bearings, warnings) = parse_station_bearings(a.bearings(), &read(a.bearings())?)?;
    for w in warnings.iter().take(5) {
        eprintln!("pddf: warning: {w}");
    }
    if warnings.len() > 5 {
        eprintln!("pddf: warning: … and {} more rows skipped", warnings.len() - 5);
    }
    if bearings.is_empty() {
        anyhow::bail!(
            "{}: no usable bearing ({} rows could not be read{}); each row needs timestamp_us (UNIX µs or ISO 8601 \
             such as 2026-06-01T10:03:00Z), station and bearing_deg",
            a.bearings().display(),
            warnings.len(),
            warnings.first().map(|w| format!("; the first: {w}")).unwrap_or_default()
        );
    }
    if a.declination != 0.0 {
        apply_declination(&mut st, &mut bearings, a.declination);
        eprintln!(
            "pddf: magnetic bearings: {:+.2}° of declination added to every station's bearing (true north out)",
            a.declination
        );
    }
    say_grouping(&bearings, a.fix_window);
    let loss = match a.loss {
        LossArg::Mle => Some(LenthLoss::Mle),
        LossArg::Huber => Some(LenthLoss::Huber(1.5)),
        LossArg::Andrews => Some(LenthLoss::Andrews(1.5)),
        LossArg::Pddf => None,
    };
    let started = std::time::Instant::now();
    let mut biases = Vec::new();
    let mut noise_deg = None;
    let (frame, rows) = match loss {
        Some(l) => fix_series(&st, &bearings, a.fix_window, l)?,
        None => {
            let (frame, fit) = series_fit(
                &st,
                &bearings,
                a.fix_window,
                &SeriesConfig { bias_prior_deg: a.compass_sd, ..Default::default() },
            )?;
            for ((s, b), sd) in st.iter().zip(&fit.biases_deg).zip(&fit.bias_sd_deg) {
                // A bias the fixes could not teach keeps the prior's spread: say so.
                let unlearned = *sd >= 0.95 * a.compass_sd;
                eprintln!(
                    "pddf: station {}: compass bias {b:+.2}° ± {sd:.2}°{}",
                    s.name,
                    if unlearned { " (not learned from these fixes: the --compass-sd prior)" } else { "" }
                );
                biases.push(serde_json::json!({"station": s.name, "bias_deg": b, "sd_deg": sd, "learned": !unlearned}));
            }
            eprintln!("pddf: bearing noise of the network: {:.2}° (1-σ)", fit.sigma_deg[0]);
            noise_deg = Some(fit.sigma_deg[0]);
            (frame, fit.rows)
        }
    };
    let ok = write_series(a, &frame, &st, &rows, utm)?;
    let estimator = match loss {
        Some(LenthLoss::Mle) => "Lenth's maximum likelihood",
        Some(LenthLoss::Huber(_)) => "Lenth's Huber (1.5)",
        Some(LenthLoss::Andrews(_)) => "Lenth's Andrews (1.5)",
        None => "pddf's series fit",
    };
    let against_truth = truth.as_ref().map(|t| truth_stats(&frame, &rows, t));
    if let Some(p) = &a.summary {
        let j = serde_json::json!({
            "kind": "stations",
            "estimator": estimator,
            "stations": st.len(),
            "bearings": {"read": bearings.len(), "skipped": warnings.len()},
            "fixes": rows.len(),
            "located": ok,
            "failed": rows.iter().filter_map(|r| r.result.as_ref().err().map(|why| serde_json::json!({"fix": r.fix, "why": why}))).collect::<Vec<_>>(),
            "compass_biases": biases,
            "noise_sd_deg": noise_deg,
            "declination_deg": a.declination,
            "utm_zone": utm.map(|z| format!("{}{}", z.number, if z.north { 'N' } else { 'S' })),
            "truth": against_truth.as_ref().map(|(errs, held)| serde_json::json!({
                "fixes": errs.len(),
                "error_median_m": median(errs),
                "error_max_m": errs.last(),
                "inside_ellipse95": held,
            })),
            "elapsed_s": started.elapsed().as_secs_f64(),
        });
        write_atomic(p, serde_json::to_string_pretty(&j)?.as_bytes())?;
    }
    eprintln!(
        "pddf: {} stations, {} bearings → {} ({ok} located by {estimator}), {}",
        st.len(),
        bearings.len(),
        plural(rows.len(), "fix", "fixes"),
        match utm {
            Some(z) => format!(
                "as lat/lon, UTM {}{} (utm_easting_m, utm_northing_m) and metres east/north of station {}",
                z.number,
                if z.north { 'N' } else { 'S' },
                st[0].name
            ),
            None => format!("as lat/lon and metres east/north of station {}", st[0].name),
        }
    );
    if let Some(t) = &truth {
        say_truth(&frame, &rows, t);
    }
    Ok(())
}

/// `n` and the noun in the number it needs.
fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// Says how the bearings were grouped into fixes, where no `fix` column names them.
fn say_grouping(bearings: &[StationBearing], window: FixWindow) {
    if bearings.iter().any(|b| b.fix.is_some()) {
        return;
    }
    match window {
        FixWindow::Auto => match burst_gap_s(bearings) {
            Some(g) => eprintln!(
                "pddf: fixes found from the bearings' times: a new fix after more than {g:.0} s without a bearing \
                 (--fix-window all for one fix, or a duration)"
            ),
            None => eprintln!(
                "pddf: the bearings' times show no separate bursts: one fix from all {} (--fix-window DURATION to \
                 split them)",
                bearings.len()
            ),
        },
        FixWindow::All => eprintln!("pddf: one fix from all {} bearings (--fix-window all)", bearings.len()),
        FixWindow::Seconds(w) => eprintln!("pddf: a fix holds the bearings within {w} s of its first (--fix-window)"),
    }
}

/// Each located fix's error against the truth (sorted, m), and how many of their 95 %
/// ellipses hold it.
fn truth_stats(
    frame: &pddf::geo::LocalFrame,
    rows: &[FixRow],
    truth: &[pddf::sim::files::TruthRow],
) -> (Vec<f64>, usize) {
    let mut errs = Vec::new();
    let mut held = 0;
    for r in rows {
        let (Ok(f), Some(t)) = (&r.result, pddf::sim::files::truth_for(truth, &r.fix, r.t_us)) else { continue };
        let (te, tn) = frame.en(t.lat_deg, t.lon_deg);
        let (de, dn) = (te - f.x, tn - f.y);
        errs.push(de.hypot(dn));
        held += usize::from(pddf::localize::Ellipse::contains(&f.cov, 0.95, de, dn));
    }
    errs.sort_by(f64::total_cmp);
    (errs, held)
}

/// The median of sorted `v` (`None` when empty).
fn median(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v[(v.len() - 1) / 2])
}

/// Prints each fix's error against the truth and how often its 95 % ellipse holds it.
fn say_truth(frame: &pddf::geo::LocalFrame, rows: &[FixRow], truth: &[pddf::sim::files::TruthRow]) {
    let (errs, held) = truth_stats(frame, rows, truth);
    if errs.is_empty() {
        eprintln!("pddf: against the truth: no fix has a truth row (by its fix name, or its time)");
        return;
    }
    let n = errs.len();
    let q = |p: f64| errs[((n - 1) as f64 * p).round() as usize];
    eprintln!(
        "pddf: against the truth: {}, error median {:.1} m, 90th percentile {:.1} m, largest {:.1} m; the 95 % \
         ellipse holds the truth in {held} of {n} ({:.0} %)",
        plural(n, "fix", "fixes"),
        q(0.5),
        q(0.9),
        errs[n - 1],
        100.0 * held as f64 / n as f64
    );
}

/// Writes a series of fixes: the estimates CSV (docs/reference.md: one row per fix, then
/// `fix,n_bearings,status`), and the `--geojson`/`--kml` maps of it; returns the fixes
/// located.
pub(super) fn write_series(
    a: &LocateArgs,
    frame: &pddf::geo::LocalFrame,
    st: &[pddf::localize::stations::Station],
    rows: &[FixRow],
    utm: Option<UtmZone>,
) -> Result<usize> {
    let mut out = AtomicFile::create(a.output.as_deref().unwrap_or(Path::new("-")))?;
    // Stations given in UTM: the fixes in the same zone too, as two more columns.
    let utm_cols = if utm.is_some() { ",utm_easting_m,utm_northing_m" } else { "" };
    writeln!(out, "{ESTIMATE_COLUMNS},fix,n_bearings,status{utm_cols}")?;
    let mut ok = 0;
    for r in rows {
        match &r.result {
            Ok(f) => {
                ok += 1;
                let (lat, lon) = frame.latlon(f.x, f.y);
                let en = utm.map(|z| z.from_lat_lon(lat, lon)).map(|(e, n)| format!(",{e:.2},{n:.2}"));
                writeln!(
                    out,
                    "{},{lat:.8},{lon:.8},{:.3},{:.3},{:.3},{:.3},{:.4},,{},{},ok{}",
                    r.t_us,
                    f.x,
                    f.y,
                    f.cov[0][0].sqrt(),
                    f.cov[1][1].sqrt(),
                    f.cov[0][1],
                    r.fix,
                    r.n_bearings,
                    en.unwrap_or_default()
                )?;
            }
            Err(why) => {
                let blank = if utm.is_some() { ",," } else { "" };
                writeln!(out, "{},,,,,,,,,{},{},{why}{blank}", r.t_us, r.fix, r.n_bearings)?
            }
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
