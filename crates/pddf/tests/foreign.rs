//! Bearings shaped as other DF tools write them: a pulsed tag logged at the full rate,
//! whose rows between pulses are noise at confidence 0.1–0.3 with no σ (where pddf's
//! own estimator would give them near 0). The localizer must separate signal from noise
//! itself and locate as well as the pulse rows alone would.

use pddf::bearing::BearingRecord;
use pddf::gps::{PoseTrack, TrackOptions};
use pddf::localize::locate::{LocateConfig, Method, locate};
use pddf::sim::survey::{SurveyScenario, simulate_survey};
use rand::{RngExt, SeedableRng};

fn error(bearings: &[BearingRecord], poses: &PoseTrack, truth: (f64, f64), method: Method, seed: u64) -> f64 {
    let cfg = LocateConfig { method, particles: 20_000, seed, ..Default::default() };
    let r = locate(bearings, poses, &cfg, &mut |_, _, _| {}).unwrap();
    let e = r.last().unwrap();
    (e.east_m - truth.0).hypot(e.north_m - truth.1)
}

#[test]
fn noise_rows_between_pulses_do_not_hurt() {
    let (mut with, mut alone) = (Vec::new(), Vec::new());
    for seed in 1..=4u64 {
        let s = SurveyScenario { duration_s: 150.0, pulse: Some((1.0, 0.02)), seed, ..Default::default() };
        let sv = simulate_survey(&s);
        let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
        // The tag in the poses' frame (whose origin is the first fix, not the survey's).
        let (lat, lon) = sv.frame.latlon(s.tag_east_m, s.tag_north_m);
        let truth = poses.frame.en(lat, lon);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        // The pulse rows as they are; the rest noise at 0.1–0.3, no σ (as another tool).
        let other: Vec<BearingRecord> = sv
            .bearings
            .iter()
            .map(|b| {
                if b.confidence < 0.2 {
                    BearingRecord { confidence: rng.random_range(0.1..0.3), sigma_deg: None, ..*b }
                } else {
                    BearingRecord { sigma_deg: None, ..*b }
                }
            })
            .collect();
        let pulses: Vec<BearingRecord> = other.iter().filter(|b| b.confidence > 0.5).copied().collect();
        assert!(pulses.len() * 30 < other.len(), "{} pulse rows of {}", pulses.len(), other.len());
        for m in [Method::Batch, Method::Filter] {
            with.push(error(&other, &poses, truth, m, seed));
            alone.push(error(&pulses, &poses, truth, m, seed));
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    // As well as the pulse rows alone: on average within 20 %, and never far worse. (With
    // Huber-pooled windows and an unweighted Rayleigh test: 1.7 m against 0.6 m.)
    assert!(mean(&with) <= 1.2 * mean(&alone) + 0.05, "with noise rows {with:?}, pulses alone {alone:?}");
    for (w, a) in with.iter().zip(&alone) {
        assert!(*w <= 2.0 * a + 0.3, "with noise rows {with:?}, pulses alone {alone:?}");
    }
}
