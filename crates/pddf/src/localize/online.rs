//! The localizer for inputs that are still growing (`pddf locate --follow`).

use super::locate::{LocateConfig, Preset, filter_setup, paper_windows};
use super::model::Prior;
use super::observe::{Window, pool_windows};
use super::{Estimate, NoiseModel, ParticleFilter};
use crate::bearing::BearingRecord;
use crate::gps::PoseTrack;

/// The localizer for inputs that are still growing (`pddf locate --follow`): bearings
/// are pooled into windows once the track's poses for them are final
/// ([`PoseTrack::settled_until_us`]) and no later bearing can join their window, and each
/// window steps the filter at once. The windows, and so the estimates, are those of the
/// whole input however its rows arrive; [`Online::finish`] closes the last window when
/// the input ends. There is no batch fit to learn the noise from, so a cautious fixed
/// model stands in ([`Online::NOISE`]: a 2° floor, tempering 0.3, 2 % outliers); the
/// rest is the filter [`locate`](super::locate::locate) would run ([`filter_setup`]).
pub struct Online {
    cfg: LocateConfig,
    pf: Option<ParticleFilter>,
    /// Bearings not yet in a closed window, in time order.
    pending: Vec<BearingRecord>,
}

impl Online {
    /// The noise model of a run that cannot learn its own.
    pub const NOISE: NoiseModel =
        NoiseModel { floor_rad: 2.0 * std::f64::consts::PI / 180.0, temper: 0.3, outlier: 0.02 };

    /// An online localizer with `cfg`'s particles, seed, grid, preset, motion and
    /// heading-offset prior.
    pub fn new(cfg: &LocateConfig) -> Self {
        Online { cfg: cfg.clone(), pf: None, pending: Vec::new() }
    }

    /// About `max` particles of the cloud now (east, north, m), for a map; empty before
    /// the first window.
    pub fn cloud(&self, max: usize) -> Vec<(f64, f64)> {
        self.pf.as_ref().map(|pf| pf.thinned_cloud(max)).unwrap_or_default()
    }

    /// Forgets every bearing and the filter, keeping the configuration: runs on as a new
    /// online localizer would.
    pub fn reset(&mut self) {
        self.pf = None;
        self.pending.clear();
    }

    /// Takes newly arrived bearings (any order), and steps the filter on every window that
    /// is complete and whose poses are final; returns the estimates made, in time order.
    pub fn push(&mut self, bearings: &[BearingRecord], poses: &PoseTrack) -> Vec<Estimate> {
        self.pending.extend_from_slice(bearings);
        self.pending.sort_by_key(|b| b.timestamp_us);
        let settled = poses.settled_until_us();
        let ready = self.pending.partition_point(|b| b.timestamp_us <= settled);
        self.step_on(ready, poses, false)
    }

    /// The input has ended: steps the filter on the windows still open, as far as the
    /// track reaches; returns the estimates made.
    pub fn finish(&mut self, poses: &PoseTrack) -> Vec<Estimate> {
        let (_, end_us) = poses.span_us();
        let ready = self.pending.partition_point(|b| b.timestamp_us <= end_us);
        self.step_on(ready, poses, true)
    }

    /// Pools the first `ready` pending bearings (the last window left open unless
    /// `close`), drops those now in closed windows, and steps the filter on each window.
    fn step_on(&mut self, ready: usize, poses: &PoseTrack, close: bool) -> Vec<Estimate> {
        if ready == 0 {
            return Vec::new();
        }
        let now = &self.pending[..ready];
        let (windows, used): (Vec<Window>, usize) = if self.cfg.preset == Preset::Paper {
            // The paper's 1 Hz down-sampling: a second is complete once a later one has begun.
            let last_sec = now[ready - 1].timestamp_us.div_euclid(1_000_000);
            let cut =
                if close { ready } else { now.partition_point(|b| b.timestamp_us.div_euclid(1_000_000) < last_sec) };
            (paper_windows(&now[..cut], poses, self.cfg.paper_sigma_deg.to_radians()), cut)
        } else {
            let (w, _, used) = pool_windows(now, poses, &self.cfg.windows, close);
            (w, used)
        };
        self.pending.drain(..used);
        let mut out = Vec::with_capacity(windows.len());
        for w in &windows {
            let pf = self.pf.get_or_insert_with(|| {
                let (fe, fn_) = poses.fixes_en().next().map(|(_, e, n)| (e, n)).unwrap_or((0.0, 0.0));
                let (ce, cn) = self.cfg.grid_center_en.unwrap_or((fe, fn_));
                let prior = Prior::Grid { east_m: ce, north_m: cn, size_m: self.cfg.grid_size_m };
                let (fcfg, motion) = filter_setup(&self.cfg, prior);
                let noise = if self.cfg.preset == Preset::Paper { super::locate::PAPER_NOISE } else { Self::NOISE };
                ParticleFilter::new(fcfg, noise, motion)
            });
            out.push(pf.step(w));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gps::{Track, TrackOptions};
    use crate::sim::survey::{SurveyScenario, simulate_survey};
    use rand::{RngExt, SeedableRng};

    /// The track as a live feed would have it at `t_us`: the fixes (and headings) so far.
    fn track_until(track: &Track, t_us: i64) -> Track {
        let mut t = track.clone();
        t.fixes.retain(|f| f.timestamp_us <= t_us);
        t.headings.retain(|h| h.timestamp_us <= t_us);
        t.courses.retain(|c| c.timestamp_us <= t_us);
        t
    }

    /// Bearings and track arriving in random chunks — rows a poll at a time, out of order
    /// within a poll, the track a fix or a few behind — give exactly the estimates of the
    /// whole input at once, with the heading from the file and from the course over ground.
    #[test]
    fn estimates_do_not_depend_on_when_rows_arrive() {
        for (seed, heading) in [(1, true), (2, false), (3, false)] {
            let s = SurveyScenario { duration_s: 40.0, seed, ..Default::default() };
            let mut sv = simulate_survey(&s);
            if !heading {
                sv.track.headings.clear();
            }
            let topts = TrackOptions::default();
            let cfg = LocateConfig { particles: 2000, seed, ..Default::default() };
            let whole = PoseTrack::new(&sv.track, &topts, "sim").unwrap();
            let mut one = Online::new(&cfg);
            let mut want = one.push(&sv.bearings, &whole);
            want.extend(one.finish(&whole));
            assert!(want.len() > 20, "{}", want.len());

            let mut rng = crate::localize::motion::FilterRng::seed_from_u64(seed + 10);
            let mut on = Online::new(&cfg);
            let mut got = Vec::new();
            let (mut i, n) = (0, sv.bearings.len());
            let mut poses = whole.clone();
            while i < n {
                let k = (i + rng.random_range(1..400usize)).min(n);
                let mut chunk = sv.bearings[i..k].to_vec();
                chunk.reverse();
                // The track reaches a little past the newest row, or not quite to it.
                let t = sv.bearings[k - 1].timestamp_us + rng.random_range(-3_000_000..3_000_000i64);
                if let Ok(p) = PoseTrack::new(&track_until(&sv.track, t), &topts, "sim") {
                    poses = p;
                }
                got.extend(on.push(&chunk, &poses));
                i = k;
            }
            got.extend(on.finish(&whole));
            assert_eq!(got.len(), want.len(), "seed {seed}");
            for (a, b) in got.iter().zip(&want) {
                assert_eq!(a, b, "seed {seed}");
            }
        }
    }
}
