//! Bearings known only up to a rotation by a multiple of 360°/M: those from a blind
//! switch lock, which cannot tell which dwell is antenna 0 (`--heading-ambiguity M`).
//! The rotation the data fit best is found from the batch fit's robust cost under each,
//! and applied before the filter runs.

use super::NoiseModel;
use super::batch::{self, BatchConfig};
use super::locate::LocateConfig;
use super::observe::Window;

/// Which rotation by `k·360°/M` (M = `cfg.heading_ambiguity`) of every bearing the data
/// fit best: the batch fit's robust cost under each (the noise model learned for each, as
/// the run would), the lowest taken. Returns `k` and a note saying what was found and by
/// how much it stood out.
pub(super) fn resolve_rotation(windows: &[Window], cfg: &LocateConfig, bcfg: &BatchConfig) -> (u32, String) {
    let m = cfg.heading_ambiguity;
    let costs: Vec<f64> = (0..m)
        .map(|k| {
            let mut w = windows.to_vec();
            rotate(&mut w, k, m);
            let base = NoiseModel { outlier: cfg.outlier, ..NoiseModel::default() };
            let first = batch::fit(&w, &base, bcfg);
            let noise = first.map_or(base, |f| {
                batch::learn_noise(&w, [f.east_m, f.north_m, f.heading_offset_rad], &base, bcfg.loss)
            });
            // The cost without the tempering (which the learned noise scales), per window.
            batch::fit(&w, &noise, bcfg).map_or(f64::INFINITY, |f| f.cost / noise.temper.max(1e-9))
        })
        .collect();
    let k = (0..m as usize).min_by(|&a, &b| costs[a].total_cmp(&costs[b])).unwrap_or(0);
    let mut sorted = costs.clone();
    sorted.sort_by(f64::total_cmp);
    let note = format!(
        "bearings ambiguous by multiples of {:.0}°: {:+.0}° fits best (robust cost {:.1}, next {:.1}); applied",
        360.0 / m as f64,
        k as f64 * 360.0 / m as f64,
        sorted[0],
        sorted.get(1).copied().unwrap_or(f64::NAN)
    );
    (k as u32, note)
}

/// Rotates every window's azimuth by `k·360°/m`.
pub(super) fn rotate(windows: &mut [Window], k: u32, m: u32) {
    let d = std::f64::consts::TAU * k as f64 / m.max(1) as f64;
    for w in windows.iter_mut() {
        w.z_rad = crate::angle::wrap_pi(w.z_rad + d);
    }
}

#[cfg(test)]
mod tests {
    use crate::bearing::BearingRecord;
    use crate::gps::{PoseTrack, TrackOptions};
    use crate::localize::locate::{LocateConfig, locate};
    use crate::sim::survey::{SurveyScenario, simulate_survey};

    /// Bearings turned by 90° (a blind lock that took the wrong dwell for antenna 0) are
    /// turned back when the localizer is told they are ambiguous by 90°, and locate as
    /// the true ones do.
    #[test]
    fn an_ambiguous_rotation_is_resolved_from_the_data() {
        for (seed, k) in [(3u64, 1.0), (4, 2.0), (5, 3.0)] {
            let s = SurveyScenario { duration_s: 120.0, seed, ..Default::default() };
            let sv = simulate_survey(&s);
            let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
            let (lat, lon) = sv.frame.latlon(s.tag_east_m, s.tag_north_m);
            let (te, tn) = poses.frame.en(lat, lon);
            let turned: Vec<BearingRecord> = sv
                .bearings
                .iter()
                .map(|b| BearingRecord { bearing_deg: (b.bearing_deg + 90.0 * k).rem_euclid(360.0), ..*b })
                .collect();
            let cfg = LocateConfig { particles: 20_000, seed, heading_ambiguity: 4, ..Default::default() };
            let r = locate(&turned, &poses, &cfg, &mut |_, _, _| {}).unwrap();
            let e = r.last().unwrap();
            let err = (e.east_m - te).hypot(e.north_m - tn);
            let want = format!("{:+.0}° fits best", (360.0 - 90.0 * k) % 360.0);
            assert!(r.notes.iter().any(|n| n.contains(&want)), "seed {seed}: {:?}", r.notes);
            assert!(err < 3.0, "seed {seed}: {err:.2} m");
        }
    }
}
