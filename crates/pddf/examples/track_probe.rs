//! The bar on any real track: a virtual tag beside the middle of the track (a
//! track CSV, GPX or NMEA file, as `pddf locate --track` reads it), bearings along it by
//! `pddf::sim::along_track`, and pddf's error against a batch fit given the true heading.
//! Printed: per seed both errors and whether pddf is within max(2× the reference, the
//! reference + 2 m); then the geometric means.
//!
//!     cargo run --release -p pddf --example track_probe -- TRACK [minutes] [side_m] [seeds] [particles]
//!
//! Defaults: 10 minutes, 40 m to the right, seeds 1–2, 10,000 particles (the test's).
//!
//! `TP_CLOCK=1` instead puts the bearings' clock off by a random τ within ±10 s per seed
//! and prints how closely `--time-offset auto`'s estimate recovers it on the track.
//!
//! `TP_SPLIT=1` adds, per seed, pddf run twice more to tell apart where its error comes
//! from when it is short of the reference: without the heading offset to learn
//! (`--no-heading-offset`) on the same bearings, and on the world azimuths (given the
//! heading the array truly faced, the offset still learned). The first isolates the
//! offset's cost, the second the heading's (the course over ground where the file has no
//! heading).

use pddf::gps::pose::HeadingMode;
use pddf::gps::{PoseTrack, TrackOptions, load_track};
use pddf::localize::checks::search_region;
use pddf::localize::locate::{LocateConfig, locate};
use pddf::sim::along_track::{AlongTrack, against_reference, clock_recovered, survey_along};
use rand::{RngExt, SeedableRng};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(file) = args.first() else {
        eprintln!("usage: track_probe TRACK [minutes] [side_m] [seeds] [particles]");
        std::process::exit(2);
    };
    let num = |k: usize, d: f64| args.get(k).and_then(|a| a.parse::<f64>().ok()).unwrap_or(d);
    let (minutes, side, seeds, particles) = (num(1, 10.0), num(2, 40.0), num(3, 2.0) as u64, num(4, 10_000.0) as usize);
    let run = || -> pddf::Result<()> {
        let track = load_track(std::path::Path::new(file))?;
        if std::env::var("TP_CLOCK").is_ok_and(|v| v == "1") {
            return clock(&track, file, minutes, side, seeds);
        }
        let split = std::env::var("TP_SPLIT").is_ok_and(|v| v == "1");
        let (mut lo, mut lr, mut within, mut inside) = (0.0, 0.0, 0, 0u64);
        for seed in 1..=seeds {
            let survey = survey_along(&track, minutes, side, seed)?;
            let v = against_reference(&survey, file, particles, seed)?;
            let (ours, reference) = (v.ours_m, v.reference_m);
            inside += v.inside as u64;
            let ok = ours <= (2.0 * reference).max(reference + 2.0);
            within += ok as u64;
            (lo, lr) = (lo + ours.ln(), lr + reference.ln());
            println!(
                "seed {seed}: {} fixes, {} bearings; pddf {ours:.2} m{}{}, reference (true heading) {reference:.2} m{}",
                survey.track.fixes.len(),
                survey.relative.len(),
                if v.inside { "" } else { " (outside its 95 % ellipse)" },
                if v.range_unobserved { " (range unobserved)" } else { "" },
                if ok { "" } else { "  OUTSIDE the bar" }
            );
            if split {
                let (no_offset, true_heading) = split_errors(&survey, file, particles, seed)?;
                println!(
                    "        pddf without the offset {no_offset:.2} m, pddf given the true heading {true_heading:.2} m"
                );
            }
        }
        let k = seeds as f64;
        println!(
            "{within} of {seeds} within the bar, {inside} inside pddf's 95 % ellipse; geometric means pddf {:.2} m, \
             reference {:.2} m",
            (lo / k).exp(),
            (lr / k).exp()
        );
        Ok(())
    };
    if let Err(e) = run() {
        eprintln!("track_probe: {e}");
        std::process::exit(1);
    }
}

/// pddf's error on `survey` without the heading offset to learn, and on its world
/// azimuths (the true heading given, the offset learned), metres.
fn split_errors(survey: &AlongTrack, file: &str, particles: usize, seed: u64) -> pddf::Result<(f64, f64)> {
    let poses = PoseTrack::new(&survey.track, &TrackOptions::default(), file)?;
    let (center, size) = search_region(&poses);
    let cfg = LocateConfig { particles, seed, grid_center_en: Some(center), grid_size_m: size, ..Default::default() };
    let error = |bearings, poses: &PoseTrack, cfg: &LocateConfig| -> pddf::Result<f64> {
        let r = locate(bearings, poses, cfg, &mut |_, _, _| {})?;
        let e = r.last().ok_or_else(|| pddf::Error::config(format!("{file}: no estimate")))?;
        Ok((e.east_m - survey.tag_en.0).hypot(e.north_m - survey.tag_en.1))
    };
    let no_offset = error(&survey.relative, &poses, &LocateConfig { heading_offset: false, ..cfg.clone() })?;
    let north = TrackOptions { heading: HeadingMode::North, ..Default::default() };
    let true_heading = error(&survey.world, &PoseTrack::new(&survey.track, &north, file)?, &cfg)?;
    Ok((no_offset, true_heading))
}

/// The clock offset recovered on the track: per seed the error and the reported σ, then
/// the RMS and largest error and how many came within 0.1 s.
fn clock(track: &pddf::gps::Track, file: &str, minutes: f64, side: f64, seeds: u64) -> pddf::Result<()> {
    let mut errs = Vec::new();
    for seed in 1..=seeds {
        let survey = survey_along(track, minutes, side, seed)?;
        let tau = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed * 31 + 5).random_range(-10.0..10.0);
        let c = clock_recovered(&survey, file, tau)?;
        let e = c.offset_s - tau;
        println!("seed {seed}: τ {tau:+6.2} s, error {e:+.3} s, reported σ {:.3} s", c.sd_s);
        errs.push(e.abs());
    }
    let k = errs.len().max(1) as f64;
    println!(
        "largest error {:.3} s, RMS {:.3} s, {} of {} within 0.1 s",
        errs.iter().copied().fold(0.0, f64::max),
        (errs.iter().map(|e| e * e).sum::<f64>() / k).sqrt(),
        errs.iter().filter(|&&e| e <= 0.1).count(),
        errs.len()
    );
    Ok(())
}
