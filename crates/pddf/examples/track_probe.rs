//! The bar on any real track: a virtual tag beside the middle of the track (a
//! track CSV, GPX or NMEA file, as `pddf locate --track` reads it), bearings along it by
//! `pddf::sim::along_track`, and pddf's error against a batch fit given the true heading.
//! Printed: per seed both errors and whether pddf is within max(2× the reference, the
//! reference + 2 m); then the geometric means.
//!
//!     cargo run --release -p pddf --example track_probe -- TRACK [minutes] [side_m] [seeds] [particles]
//!
//! Defaults: 10 minutes, 40 m to the right, seeds 1–2, 10,000 particles (the test's).

use pddf::gps::load_track;
use pddf::sim::along_track::{against_reference, survey_along};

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
        let (mut lo, mut lr, mut within) = (0.0, 0.0, 0);
        for seed in 1..=seeds {
            let survey = survey_along(&track, minutes, side, seed)?;
            let (ours, reference) = against_reference(&survey, file, particles, seed)?;
            let ok = ours <= (2.0 * reference).max(reference + 2.0);
            within += ok as u64;
            (lo, lr) = (lo + ours.ln(), lr + reference.ln());
            println!(
                "seed {seed}: {} fixes, {} bearings; pddf {ours:.2} m, reference (true heading) {reference:.2} m{}",
                survey.track.fixes.len(),
                survey.relative.len(),
                if ok { "" } else { "  OUTSIDE the bar" }
            );
        }
        let k = seeds as f64;
        println!(
            "{within} of {seeds} within the bar; geometric means pddf {:.2} m, reference {:.2} m",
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
