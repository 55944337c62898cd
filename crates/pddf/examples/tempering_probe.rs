//! How the particle filter copes with a flatter tempered likelihood: one `pddf evaluate`
//! case and seed, the batch fit with the noise model it learns, then the filter with that
//! model's λ times 1, 0.75 and 0.5, at 30,000 and 200,000 particles. Printed: each
//! run's error, its reported RMS size and ESS.
//!
//!     cargo run --release -p pddf --example tempering_probe -- cart 9
//!
//! Session 12 found the cart's seed 9 at 30,000 particles 1.14 m off at λ (0.28 m at
//! 200,000) and 51 m off at λ/2, its cloud still the whole search square (RMS 750 m),
//! where 200,000 particles give 0.19 m: the filter, not the data. With the guided sweeps
//! and the history's groups as the product of their windows (session 13) every run is
//! 0.23–0.24 m off, its size 0.75, 0.86 and 1.07 m (as 1/√λ) at either count.

use pddf::gps::{PoseTrack, TrackOptions};
use pddf::localize::NoiseModel;
use pddf::localize::locate::{LocateConfig, Method, locate};
use pddf::sim::montecarlo::standard_cases;
use pddf::sim::survey::{SurveyScenario, simulate_survey};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map_or("cart", String::as_str);
    let seed: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(9);
    let Some(case) = standard_cases().into_iter().find(|c| c.name == name) else {
        eprintln!("no case {name}: circle, line, figure8, cart, uas, pulsed, moving, far");
        std::process::exit(2);
    };
    let sv = simulate_survey(&SurveyScenario { seed, ..case.survey.clone() });
    let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), name).unwrap();
    let t = sv.truth.last().unwrap();
    let (lat, lon) = sv.frame.latlon(t.tag_east_m, t.tag_north_m);
    let (te, tn) = poses.frame.en(lat, lon);
    let base = LocateConfig { seed, ..Default::default() };
    let size = |c: &[[f64; 2]; 2]| (c[0][0] + c[1][1]).sqrt();
    let batch = LocateConfig { method: Method::Batch, ..base.clone() };
    let r = locate(&sv.bearings, &poses, &batch, &mut |_, _, _| {}).unwrap();
    let (learned, b) = (r.noise, *r.last().unwrap());
    println!(
        "{name} seed {seed}: batch fit {:.2} m off, RMS size {:.2} m; λ {:.4}",
        (b.east_m - te).hypot(b.north_m - tn),
        size(&b.cov),
        learned.temper
    );
    for k in [1.0, 0.75, 0.5] {
        for particles in [30_000usize, 200_000] {
            let noise = NoiseModel { temper: learned.temper * k, ..learned };
            let cfg = LocateConfig { particles, noise: Some(noise), ..base.clone() };
            let r = locate(&sv.bearings, &poses, &cfg, &mut |_, _, _| {}).unwrap();
            let e = r.last().unwrap();
            println!(
                "λ × {k:4}, {particles:6} particles: {:7.2} m off, RMS size {:7.2} m, ESS {:.0}",
                (e.east_m - te).hypot(e.north_m - tn),
                size(&e.cov),
                e.ess
            );
        }
    }
}
