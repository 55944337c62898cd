//! What `pddf locate` prints and the map files it writes, and the check of its outputs.

use super::{Located, Outputs};
use crate::outfile::{check_outputs, check_writable, write_atomic};
use crate::plot;
use anyhow::{Context, Result};
use pddf::geo::LocalFrame;
use pddf::gps::PoseTrack;
use pddf::localize::batch::{self, BatchConfig};
use pddf::localize::job::LocateJob;
use pddf::localize::locate::{LocateConfig, LocateResult, Method};
use pddf::output::summary::{CrlbSummary, RunSummary, TruthError};
use pddf::output::{MapData, ellipse_ring};
use std::path::{Path, PathBuf};

/// Every output of `pddf locate`: none may be an input or another output, and each must
/// be writable, all checked before any work is done.
pub fn check_locate_outputs(job: &LocateJob, a: &Outputs) -> Result<()> {
    let mut inputs: Vec<(&Path, &str)> = vec![(&job.bearings, "bearings"), (&job.track, "track")];
    if let Some(h) = &job.heading_file {
        inputs.push((h, "heading file"));
    }
    check_run_outputs(inputs, a)
}

/// [`check_locate_outputs`] for a run with these `inputs` (the truth is added).
pub fn check_run_outputs<'a>(mut inputs: Vec<(&'a Path, &'a str)>, a: &'a Outputs) -> Result<()> {
    if let Some(t) = &a.truth {
        inputs.push((t, "truth"));
    }
    let error_png = a.map.as_ref().map(|p| map_error_path(p));
    let mut outs: Vec<(&Path, &str)> = Vec::new();
    for (p, what) in [
        (&a.estimates, "--output"),
        (&a.geojson, "--geojson"),
        (&a.kml, "--kml"),
        (&a.map, "--map"),
        (&a.summary, "--summary"),
    ] {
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

/// Prints what a run found: the notes, the windows, the noise model, the estimate, the
/// speed, the error against a truth, and with `crlb` the Cramér–Rao bound; writes the
/// same as JSON to `summary` (docs/reference.md, "Run summary") when given.
pub fn report(cfg: &LocateConfig, crlb: bool, l: &Located, summary: Option<&Path>) -> Result<()> {
    let (r, truth, elapsed) = (&l.result, l.truth_en, l.elapsed_s);
    let mut s =
        RunSummary::of(l.inputs.clone(), r, &l.frame, cfg.method == Method::Batch, elapsed).context("no estimate")?;
    s.platforms = l.platforms.clone();
    let e = r.last().context("no estimate")?;
    s.truth = truth.map(|t| TruthError::of(e, t));
    if crlb {
        let bcfg = BatchConfig {
            heading_offset: cfg.heading_offset,
            heading_offset_sd_rad: cfg.heading_offset_sd_deg.to_radians(),
            ..Default::default()
        };
        let at = truth.map(|(x, y)| [x, y, 0.0]).unwrap_or([e.east_m, e.north_m, e.heading_offset_rad]);
        // The bound of the bearings, plus what the platform's slow position error adds
        // (which no estimator of the tag from these bearings can take out).
        let g = r.gps_var_m2;
        s.crlb = Some(batch::crlb(&r.windows, &r.noise, &bcfg, at).map(|mut c| {
            c[0][0] += g;
            c[1][1] += g;
            CrlbSummary::of(&c, truth.is_some())
        }));
    }
    for n in &s.notes {
        eprintln!("pddf: note: {n}");
    }
    let b = &s.bearings;
    eprintln!(
        "pddf: {} bearings → {} windows ({} used, {} below confidence, {} without a pose, {} noise-only windows)",
        b.read, b.windows, b.used, b.low_confidence, b.no_pose, b.noise_only_windows
    );
    eprintln!(
        "pddf: noise model: floor {:.2}°, tempering λ = {:.3}, outliers {:.0} %; ellipse widened ×{:.2}",
        s.noise.floor_deg,
        s.noise.temper,
        s.noise.outlier_share * 100.0,
        s.noise.ellipse_widening
    );
    let el = e.ellipse95();
    println_final(s.estimate.lat_deg, s.estimate.lon_deg, e, &el);
    if cfg.method == Method::Filter {
        eprintln!(
            "pddf: {} particle updates in {elapsed:.2} s ({:.1} M/s)",
            r.updates,
            r.updates as f64 / elapsed.max(1e-9) / 1e6
        );
    }
    let d_start = l.first_fix.map_or(0.0, |(x, y)| (e.east_m - x).hypot(e.north_m - y));
    if el.major_m > 0.25 * d_start.max(1.0) && el.major_m > 5.0 * el.minor_m {
        eprintln!(
            "pddf: note: the range to the tag is poorly observed from this path (ellipse {:.0} m long)",
            el.major_m
        );
    }
    if let Some(t) = &s.truth {
        eprintln!(
            "pddf: error against truth: {:.2} m (east {:+.2}, north {:+.2}); truth {} the 95 % ellipse",
            t.error_m,
            t.error_east_m,
            t.error_north_m,
            if t.inside_ellipse95 { "inside" } else { "outside" }
        );
    }
    match s.crlb {
        Some(Some(c)) => eprintln!(
            "pddf: Cramér–Rao bound at the {}: RMS position {:.2} m (σ east {:.2} m, north {:.2} m), heading offset {:.2}°",
            if c.at_truth { "truth" } else { "estimate" },
            c.rms_position_m,
            c.sd_east_m,
            c.sd_north_m,
            c.sd_heading_offset_deg
        ),
        Some(None) => {
            eprintln!("pddf: Cramér–Rao bound: the geometry does not fix the position (singular information)")
        }
        None => {}
    }
    if let Some(p) = summary {
        write_atomic(p, format!("{}\n", serde_json::to_string_pretty(&s)?).as_bytes())?;
    }
    Ok(())
}

/// The final estimate, as one line.
pub fn println_final(lat: f64, lon: f64, e: &pddf::localize::Estimate, el: &pddf::localize::Ellipse) {
    eprintln!(
        "pddf: tag at {lat:.7}, {lon:.7}; 95 % ellipse {:.2} m × {:.2} m (semi-axes), major axis {:.0}° from north; heading offset {:.2}° ± {:.2}°",
        el.major_m,
        el.minor_m,
        el.orientation_deg,
        e.heading_offset_rad.to_degrees(),
        e.heading_offset_sd_rad.to_degrees()
    );
}

/// A platform's path for the maps: its fixes (east, north).
pub fn path_of(poses: &PoseTrack) -> Vec<(f64, f64)> {
    poses.fixes_en().map(|(_, x, y)| (x, y)).collect()
}

/// The GeoJSON, KML and PNG map files of a run (and the error plot with a truth): the
/// platforms' `paths`, the rays of its windows, the estimate; `name` titles the map.
pub fn write_maps(
    name: &str,
    a: &Outputs,
    r: &LocateResult,
    frame: &LocalFrame,
    paths: &[Vec<(f64, f64)>],
    truth: Option<(f64, f64)>,
) -> Result<()> {
    let e = r.last().context("no estimate")?;
    let stride = (r.windows.len() / 60).max(1);
    let rays: Vec<(f64, f64, f64)> =
        r.windows.iter().step_by(stride).map(|w| (w.east_m, w.north_m, w.z_rad + e.heading_offset_rad)).collect();
    let starts = paths.iter().flatten().copied().chain(rays.iter().map(|r| (r.0, r.1)));
    let ray_m = starts.map(|p| (p.0 - e.east_m).hypot(p.1 - e.north_m)).fold(10.0, f64::max) * 1.2;
    let md = MapData { frame, paths, rays: &rays, ray_m, estimate: e, truth };
    if let Some(p) = &a.geojson {
        write_atomic(p, serde_json::to_string_pretty(&md.geojson())?.as_bytes())?;
    }
    if let Some(p) = &a.kml {
        write_atomic(p, md.kml().as_bytes())?;
    }
    if let Some(p) = &a.map {
        let ring = ellipse_ring(e, &e.ellipse95(), 72);
        let title = a.title.clone().unwrap_or_else(|| format!("pddf locate: {name}"));
        // With a truth, the final error in the title: which run a plot is, and how it did.
        let final_err = truth.map(|(te, tn)| (e.east_m - te).hypot(e.north_m - tn));
        let with_err = |t: &str| match final_err {
            Some(d) => format!("{t}: final error {d:.2} m"),
            None => t.to_string(),
        };
        let map = plot::Map {
            title: with_err(&title),
            paths,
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
            // A log axis: the first estimates are kilometres off, the last centimetres to
            // metres, and both must show.
            plot::draw_lines(
                &ep,
                &with_err(&format!("{title}, error against truth")),
                "time, s",
                "m (log)",
                &[("error", err), ("predicted RMS", sd)],
                plot::Style { points: false, log_y: true },
            )?;
        }
    }
    Ok(())
}
