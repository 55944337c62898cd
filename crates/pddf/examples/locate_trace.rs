//! One Monte-Carlo run of a `pddf evaluate` case, printing the filter's estimates over time
//! (error, predicted spread, heading offset, ESS) beside the batch fit:
//! `cargo run --release -p pddf --example locate_trace -- CASE SEED PARTICLES`.
use pddf::gps::{PoseTrack, TrackOptions};
use pddf::localize::locate::{LocateConfig, locate};
use pddf::sim::montecarlo::standard_cases;
use pddf::sim::survey::{SurveyScenario, simulate_survey};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("cart", |s| s.as_str());
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1006);
    let particles: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let case = standard_cases().into_iter().find(|c| c.name == name).unwrap();
    let s = SurveyScenario { seed, ..case.survey.clone() };
    let sv = simulate_survey(&s);
    let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), name).unwrap();
    let t = sv.truth.last().unwrap();
    let (lat, lon) = sv.frame.latlon(t.tag_east_m, t.tag_north_m);
    let (te, tn) = poses.frame.en(lat, lon);
    let cfg = LocateConfig { seed, particles, ..LocateConfig::default() };
    let r = locate(&sv.bearings, &poses, &cfg, &mut |_, _, _| {}).unwrap();
    for (i, e) in r.estimates.iter().enumerate() {
        if i % 15 == 0 || i + 1 == r.estimates.len() {
            println!(
                "{i:4} err {:7.3} m  sd {:7.3} m  b {:6.2}° ± {:5.2}  ess {:8.0}",
                (e.east_m - te).hypot(e.north_m - tn),
                (e.cov[0][0] + e.cov[1][1]).sqrt(),
                e.heading_offset_rad.to_degrees(),
                e.heading_offset_sd_rad.to_degrees(),
                e.ess
            );
        }
    }
    if let Some(b) = &r.batch {
        println!(
            "batch err {:.3} m b {:.2}°",
            (b.east_m - te).hypot(b.north_m - tn),
            b.heading_offset_rad.to_degrees()
        );
    }
}
