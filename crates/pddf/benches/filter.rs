//! Particle-filter throughput: particle updates per second on a simulated 300 s cart run
//! (99,000 bearings at 330 Hz) with 100,000 particles, and the real-time factor.
//! Run with `cargo bench -p pddf --bench filter`.

use pddf::gps::{PoseTrack, TrackOptions};
use pddf::sim::survey::{PathKind, SurveyScenario, simulate_survey};
use pddf::track::locate::{LocateConfig, locate};
use std::time::Instant;

fn main() {
    for (name, s) in [
        ("cart circle 300 s", SurveyScenario { duration_s: 300.0, ..Default::default() }),
        (
            "cart line 300 s, tag 100 m",
            SurveyScenario {
                duration_s: 300.0,
                path: PathKind::Line,
                path_size_m: 200.0,
                tag_east_m: 0.0,
                tag_north_m: 100.0,
                ..Default::default()
            },
        ),
    ] {
        let sv = simulate_survey(&s);
        let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "bench").unwrap();
        let cfg = LocateConfig { particles: 100_000, ..Default::default() };
        let t0 = Instant::now();
        let r = locate(&sv.bearings, &poses, &cfg, &mut |_, _, _| {}).unwrap();
        let dt = t0.elapsed().as_secs_f64();
        println!(
            "{name}: {} bearings, {} windows, {:.2} s, {:.1} M particle-updates/s, {:.0}× real time",
            sv.bearings.len(),
            r.windows.len(),
            dt,
            r.updates as f64 / dt / 1e6,
            s.duration_s / dt
        );
    }
}
