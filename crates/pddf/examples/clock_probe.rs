//! How well `--time-offset auto` recovers a clock offset on paths that turn: per seed a
//! survey (a figure-8, a lawnmower, a walk through random waypoints, back and forth along
//! a line) whose bearings' clock is off by a random τ within ±10 s, estimated over
//! `pddf locate`'s ±30 s range from the search square the track gives. Printed: per run the error and the reported
//! 1-σ, then per path the largest and RMS error and the share within 0.1 s.
//!
//!     cargo run --release -p pddf --example clock_probe -- [seeds] [first_seed]
//!
//! `CP_GPS_HZ=10` writes the track (fixes and heading) at 10 Hz instead of 1 Hz: with
//! the heading sampled once a second, an instant turn is placed only within its second,
//! which sets the walk's limit; `CP_PATHS=walk,line` runs those paths alone.

use pddf::gps::{PoseTrack, TrackOptions};
use pddf::localize::batch::BatchConfig;
use pddf::localize::checks::search_region;
use pddf::localize::clock::estimate_clock_offset;
use pddf::localize::job::{AUTO_RANGE_S, shift_bearings};
use pddf::localize::observe::WindowOptions;
use pddf::sim::survey::{PathKind, SurveyScenario, simulate_survey};
use rand::{RngExt, SeedableRng};

fn main() {
    let args: Vec<u64> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let (n, first) = (args.first().copied().unwrap_or(8), args.get(1).copied().unwrap_or(1));
    let gps_hz: f64 = std::env::var("CP_GPS_HZ").ok().and_then(|v| v.parse().ok()).unwrap_or(1.0);
    let only = std::env::var("CP_PATHS").unwrap_or_default();
    for (name, path) in [
        ("figure8", PathKind::Figure8),
        ("lawnmower", PathKind::Lawnmower),
        ("walk", PathKind::Waypoints),
        ("line", PathKind::Line),
    ] {
        if !only.is_empty() && !only.split(',').any(|p| p == name) {
            continue;
        }
        let mut errs = Vec::new();
        for seed in first..first + n {
            let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed * 31 + 5);
            let tau = rng.random_range(-10.0..10.0);
            let waypoints: Vec<(f64, f64)> =
                (0..6).map(|_| (rng.random_range(-80.0..80.0), rng.random_range(-80.0..80.0))).collect();
            let s = SurveyScenario {
                duration_s: 300.0,
                seed,
                path,
                path_size_m: match path {
                    PathKind::Lawnmower => 120.0,
                    PathKind::Line => 60.0,
                    _ => 40.0,
                },
                waypoints,
                gps_rate_hz: gps_hz,
                ..Default::default()
            };
            let sv = simulate_survey(&s);
            let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
            // The bearings' clock runs τ behind: their stamps are τ early.
            let mut late = sv.bearings.clone();
            shift_bearings(&mut late, -tau);
            let (center, size) = search_region(&poses);
            let bcfg = BatchConfig { center_en: center, size_m: size, ..Default::default() };
            match estimate_clock_offset(&late, &poses, &WindowOptions::default(), &bcfg, AUTO_RANGE_S) {
                Ok(c) => {
                    let e = c.offset_s - tau;
                    println!("{name:9} seed {seed:3}: τ {tau:+6.2} s, error {e:+.3} s, reported σ {:.3} s", c.sd_s);
                    errs.push(e.abs());
                }
                Err(x) => println!("{name:9} seed {seed:3}: {x}"),
            }
        }
        let k = errs.len().max(1) as f64;
        println!(
            "{name}: largest error {:.3} s, RMS {:.3} s, {} of {} within 0.1 s",
            errs.iter().copied().fold(0.0, f64::max),
            (errs.iter().map(|e| e * e).sum::<f64>() / k).sqrt(),
            errs.iter().filter(|&&e| e <= 0.1).count(),
            errs.len()
        );
    }
}
