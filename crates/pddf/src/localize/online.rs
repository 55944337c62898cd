//! The localizer for inputs that are still growing (`pddf locate --follow`).

use super::gps_error::GpsStep;
use super::locate::{Learned, LocateConfig, Preset, batch_config, batch_estimate, filter_setup, learn, paper_windows};
use super::model::Prior;
use super::observe::{Window, pool_windows};
use super::widen::Widening;
use super::{Estimate, NoiseModel, ParticleFilter};
use crate::bearing::BearingRecord;
use crate::gps::PoseTrack;

/// The localizer for inputs that are still growing (`pddf locate --follow`): bearings
/// are pooled into windows once the track's poses for them are final
/// ([`PoseTrack::settled_until_us`]) and no later bearing can join their window, and each
/// window steps the filter at once. The windows, and so the estimates, are those of the
/// whole input however its rows arrive; [`Online::finish`] closes the last window when
/// the input ends.
///
/// It starts from what the first bearings say, as [`locate`](super::locate::locate) does:
/// the filter waits for [`Online::START_S`] of windows, then the batch fit of those learns
/// the noise model and the region's widening, and the filter runs from the search square
/// over them and on ([`filter_setup`]), every covariance widened as `locate` widens it.
/// Before that there is no estimate: a cautious guess from a few bearings is a confident
/// wrong instruction on a field station's page. Should the first seconds not fix a
/// position (the fit fails, or lands outside the square), it waits on, and after
/// [`Online::START_MAX_S`] starts anyway with a cautious fixed model ([`Online::NOISE`]:
/// a 2° floor, tempering 0.3, 2 % outliers). The paper's preset starts at once, with its
/// own fixed model.
///
/// Ten seconds teach the noise model less than a minute does, so it is learned again
/// from every window so far at [`Online::RELEARN_FACTOR`] times the span each time (15,
/// 22.5, 34, … up to
/// [`Online::RELEARN_MAX_S`]), and the filter run again over them: at those times the
/// estimate is the one `locate` would give on the same rows (before its final polish).
/// Only the newest estimate of such a run is handed on (the earlier ones were).
pub struct Online {
    cfg: LocateConfig,
    pf: Option<ParticleFilter>,
    /// Bearings not yet in a closed window, in time order.
    pending: Vec<BearingRecord>,
    /// The windows closed before the filter started.
    early: Vec<Window>,
    /// The noise model the filter runs with, once it has started, and whether it was
    /// learned from the bearings (not a fixed model).
    noise: Option<(NoiseModel, bool)>,
    /// What every covariance is widened by (the batch fit's region widening, the
    /// heading-offset model not chosen).
    widening: Widening,
    /// The newest filter step as the filter made it, before [`Widening::apply`].
    last_raw: Option<Estimate>,
    /// Every window since the start, while the noise model is still to be learned again.
    kept: Vec<Window>,
    /// The data span (s) at which it is learned next.
    next_learn_s: f64,
    /// The newest windows stepped (time, µs, and 1-σ, radians), over
    /// [`Online::INFO_SPAN_S`], for [`Online::information_rate`].
    recent: std::collections::VecDeque<(i64, f64)>,
}

impl Online {
    /// The noise model of a run that cannot learn its own.
    pub const NOISE: NoiseModel =
        NoiseModel { floor_rad: 2.0 * std::f64::consts::PI / 180.0, temper: 0.3, outlier: 0.02 };
    /// The span of recent windows [`Online::information_rate`] measures, s.
    pub const INFO_SPAN_S: f64 = 30.0;
    /// Data seconds of windows the filter waits for before its start is tried.
    pub const START_S: f64 = 10.0;
    /// After this many data seconds it starts whatever the fit says.
    pub const START_MAX_S: f64 = 60.0;
    /// Each learning after the first comes at this many times the span of the last.
    pub const RELEARN_FACTOR: f64 = 1.5;
    /// The noise model is learned again up to this data span, s (the windows are kept
    /// till then: a few thousand).
    pub const RELEARN_MAX_S: f64 = 320.0;

    /// An online localizer with `cfg`'s particles, seed, grid, preset, motion and
    /// heading-offset prior.
    pub fn new(cfg: &LocateConfig) -> Self {
        Online {
            cfg: cfg.clone(),
            pf: None,
            pending: Vec::new(),
            early: Vec::new(),
            noise: None,
            widening: Widening::default(),
            last_raw: None,
            kept: Vec::new(),
            next_learn_s: Self::RELEARN_FACTOR * Self::START_S,
            recent: std::collections::VecDeque::new(),
        }
    }

    /// The noise model the filter runs with (`None` before it has started), and whether it
    /// was learned from the data (not the fixed fallback).
    pub fn noise(&self) -> Option<(NoiseModel, bool)> {
        self.noise
    }

    /// The information one second of the newest windows carries about the bearing, as the
    /// reported covariances count it: `Σ λ / (σ² + floor²)` over the windows of the last
    /// [`Online::INFO_SPAN_S`] data seconds, over their span and the region's widening,
    /// rad⁻² s⁻¹ (what [`crate::plan`] plans with). `None` before the filter has started
    /// or over less than a second of windows.
    pub fn information_rate(&self) -> Option<f64> {
        let (noise, _) = self.noise?;
        let (a, b) = (self.recent.front()?, self.recent.back()?);
        let span_s = (b.0 - a.0) as f64 * 1e-6;
        if span_s < 1.0 {
            return None;
        }
        let sum: f64 = self.recent.iter().map(|&(_, s)| noise.temper / (s * s + noise.floor_rad.powi(2))).sum();
        Some(sum / span_s / self.widening.region.max(1.0))
    }

    /// Bearings taken but not yet in a closed window (waiting for their poses, or for
    /// their window to end).
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Windows waiting for the filter's start, and their data span, s.
    pub fn waiting(&self) -> (usize, f64) {
        let span = match (self.early.first(), self.early.last()) {
            (Some(a), Some(b)) => (b.t_us - a.t_us) as f64 * 1e-6,
            _ => 0.0,
        };
        (self.early.len(), span)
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
        self.early.clear();
        self.noise = None;
        self.widening = Widening::default();
        self.kept.clear();
        self.next_learn_s = Self::RELEARN_FACTOR * Self::START_S;
        self.recent.clear();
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
        for w in windows {
            if self.pf.is_some() {
                out.extend(self.step_kept(w, poses));
                continue;
            }
            self.early.push(w);
            if self.try_start(poses, false) {
                for w in std::mem::take(&mut self.early) {
                    out.push(self.step(&w));
                    self.keep(w);
                }
            }
        }
        // The input has ended before the start: start now, on what there is.
        if close && self.pf.is_none() && !self.early.is_empty() && self.try_start(poses, true) {
            for w in std::mem::take(&mut self.early) {
                out.push(self.step(&w));
            }
        }
        out
    }

    /// Keeps window `w` for the next learning, while there is one to come.
    fn keep(&mut self, w: Window) {
        if self.next_learn_s <= Self::RELEARN_MAX_S && self.cfg.preset != Preset::Paper {
            self.kept.push(w);
        }
    }

    /// Steps the filter on `w`; when the windows kept span the next learning's time, the
    /// noise model is learned again from all of them and the filter run again over them.
    /// The estimate for `w`.
    fn step_kept(&mut self, w: Window, poses: &PoseTrack) -> Option<Estimate> {
        if self.next_learn_s > Self::RELEARN_MAX_S || self.cfg.preset == Preset::Paper {
            return Some(self.step(&w));
        }
        self.kept.push(w);
        let span = (self.kept[self.kept.len() - 1].t_us - self.kept[0].t_us) as f64 * 1e-6;
        if span < self.next_learn_s {
            return Some(self.step(&w));
        }
        self.next_learn_s *= Self::RELEARN_FACTOR;
        let kept = std::mem::take(&mut self.kept);
        let last =
            if self.start(&kept, poses, true) { kept.iter().map(|w| self.step(w)).last() } else { Some(self.step(&w)) };
        if self.next_learn_s <= Self::RELEARN_MAX_S {
            self.kept = kept;
        }
        last
    }

    /// The estimate to show now, from the newest of `made` (this localizer's, widened): at
    /// the posterior's mode where the filter's history has one inside the cloud's 95 %
    /// ellipse, as `locate`'s final estimate is ([`ParticleFilter::at_mode`]); a tempered
    /// cloud bent along the range has its mean off to one side. The estimate as it is
    /// otherwise.
    pub fn shown(&self, newest: &Estimate) -> Estimate {
        let Some(pf) = &self.pf else { return *newest };
        let raw = match self.last_raw {
            Some(r) if r.t_us == newest.t_us && r.east_m == newest.east_m && r.north_m == newest.north_m => r,
            _ => self.widening.remove(newest),
        };
        match pf.at_mode_of_history(&raw) {
            Some(m) => self.widening.apply(&m),
            None => *newest,
        }
    }

    /// One filter step, its covariance widened ([`Widening`]).
    fn step(&mut self, w: &Window) -> Estimate {
        // A run again over the kept windows (after a learning) starts the span over.
        if self.recent.back().is_some_and(|&(t, _)| t >= w.t_us) {
            self.recent.clear();
        }
        self.recent.push_back((w.t_us, w.sigma_rad));
        let cut = w.t_us - (Self::INFO_SPAN_S * 1e6) as i64;
        while self.recent.front().is_some_and(|&(t, _)| t < cut) {
            self.recent.pop_front();
        }
        let e = self.pf.as_mut().expect("started").step(w);
        self.last_raw = Some(e);
        self.widening.apply(&e)
    }

    /// The platform's position error over `windows` ([`super::gps_error`]), as `locate`
    /// adds it; afterwards the last value stands until the next learning.
    fn gps_series(&self, windows: &[Window], poses: &PoseTrack, l: &Learned) -> Vec<GpsStep> {
        let (Some(f), Some(a), Some(b)) = (l.fit, windows.first(), windows.last()) else { return Vec::new() };
        let (m, _) = super::gps_error::model_for(poses, &self.cfg.gps, (a.t_us, b.t_us));
        if m.is_none() {
            return Vec::new();
        }
        let off = l.heading_offset.then_some(self.cfg.heading_offset_sd_deg.to_radians());
        super::gps_error::gps_steps(windows, &l.noise, [f.east_m, f.north_m, f.heading_offset_rad], off, &m)
    }

    /// Starts the filter when the windows so far allow (see [`Online`]), or at once when
    /// `now` (the input has ended); whether it did.
    fn try_start(&mut self, poses: &PoseTrack, now: bool) -> bool {
        let (_, span) = self.waiting();
        if self.cfg.preset != Preset::Paper && !now && (span < Self::START_S || self.early.len() < 2) {
            return false;
        }
        let early = std::mem::take(&mut self.early);
        let started = self.start(&early, poses, now || span >= Self::START_MAX_S);
        self.early = early;
        started
    }

    /// A new filter, its noise model learned from `windows` (the batch fit, as `locate`
    /// learns it), from the search square; `fallback`: with [`Online::NOISE`] where the fit
    /// does not fix a position inside the square, else no start. Whether it started.
    fn start(&mut self, windows: &[Window], poses: &PoseTrack, fallback: bool) -> bool {
        let (fe, fn_) = poses.fixes_en().next().map(|(_, e, n)| (e, n)).unwrap_or((0.0, 0.0));
        let center = self.cfg.grid_center_en.unwrap_or((fe, fn_));
        // The filter's configuration: the heading offset as the batch fit chose it.
        let (noise, widening, learned, run) = if self.cfg.preset == Preset::Paper {
            (super::locate::PAPER_NOISE, Widening::default(), false, self.cfg.clone())
        } else {
            let bcfg = batch_config(&self.cfg, center);
            let l = learn(windows, &self.cfg, &bcfg);
            let fits = l.fit.is_some_and(|f| {
                let e = batch_estimate(&f, windows, &l.noise, self.cfg.motion);
                super::checks::check_estimate(&e, center, self.cfg.grid_size_m, "").is_ok()
            });
            match (fits, fallback) {
                (true, _) => {
                    let w = l.widening();
                    let gps = self.gps_series(windows, poses, &l);
                    (l.noise, Widening { region: w.region.max(1.0), gps, ..w }, true, l.config(&self.cfg))
                }
                (false, true) => (Self::NOISE, Widening::default(), false, self.cfg.clone()),
                (false, false) => return false,
            }
        };
        let prior = Prior::Grid { east_m: center.0, north_m: center.1, size_m: self.cfg.grid_size_m };
        let (fcfg, motion) = filter_setup(&run, prior);
        self.pf = Some(ParticleFilter::new(fcfg, noise, motion));
        self.noise = Some((noise, learned));
        self.widening = widening;
        true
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

    /// The start from the first seconds: on circles, figure-8s and lines (five seeds
    /// each, the search square a field station would use), no estimate before the filter
    /// has [`Online::START_S`] of windows; from 15 s on, at every 5 s, the online estimate
    /// within 3× (+1 m) the error of `locate` on the same rows, and within 2× (+0.5 m, the
    /// Monte-Carlo noise of two filters' means) at 98 % of the sampled times (measured:
    /// all but two of 150, both on a line before 25 s, at 2.2×, where the range is barely
    /// observed yet); its 95 % ellipse holding the truth at 90–98 % of them (145 of 150).
    /// Both estimate the heading offset throughout: left to choose, each chooses from the
    /// windows it learned from, and the online localizer keeps its choice until it learns
    /// again (up to 1.5× the span later), while `locate` chooses from every row.
    #[test]
    fn the_online_estimate_keeps_up_with_locate_from_15_s() {
        use crate::localize::job::Search;
        use crate::localize::locate::locate;
        use crate::sim::survey::PathKind;
        let cases = [
            (PathKind::Circle, 40.0, (10.0, 20.0)),
            (PathKind::Figure8, 40.0, (30.0, -10.0)),
            (PathKind::Line, 100.0, (20.0, 40.0)),
        ];
        let times = [15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0];
        let (mut inside, mut n, mut worst) = (0, 0, 0.0f64);
        let (mut bad, mut over) = (Vec::new(), Vec::new());
        for (path, size, (te, tn)) in cases {
            for seed in 1..=5 {
                let s = SurveyScenario {
                    duration_s: 62.0,
                    seed,
                    path,
                    path_size_m: size,
                    tag_east_m: te,
                    tag_north_m: tn,
                    ..Default::default()
                };
                let sv = simulate_survey(&s);
                let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
                let cfg = Search::default()
                    .apply(
                        &LocateConfig { particles: 5000, seed, heading_offset_always: true, ..Default::default() },
                        &poses,
                    )
                    .unwrap();
                let (lat, lon) = sv.frame.latlon(te, tn);
                let truth = poses.frame.en(lat, lon);
                let t0 = sv.bearings[0].timestamp_us;
                let mut on = Online::new(&cfg);
                let cut = sv.bearings.partition_point(|b| b.timestamp_us < t0 + 9_000_000);
                let early = on.push(&sv.bearings[..cut], &poses);
                assert!(early.is_empty(), "{path:?} seed {seed}: {} estimates from the first 9 s", early.len());
                let mut from = cut;
                let mut newest = None;
                for t in times {
                    let at = t0 + (t * 1e6) as i64;
                    let to = sv.bearings.partition_point(|b| b.timestamp_us <= at);
                    newest = on.push(&sv.bearings[from..to], &poses).last().copied().or(newest);
                    from = to;
                    let e = &on.shown(newest.as_ref().unwrap());
                    let err = (e.east_m - truth.0).hypot(e.north_m - truth.1);
                    let rows: Vec<BearingRecord> =
                        sv.bearings.iter().filter(|b| b.timestamp_us <= at).cloned().collect();
                    let l = locate(&rows, &poses, &cfg, &mut |_, _, _| {}).unwrap();
                    let le = l.last().unwrap();
                    let lerr = (le.east_m - truth.0).hypot(le.north_m - truth.1);
                    worst = worst.max(err / (lerr + 0.25));
                    if err > 2.0 * lerr + 0.5 {
                        over.push(format!("{path:?} seed {seed} at {t} s: online {err:.2} m, locate {lerr:.2} m"));
                    }
                    if err > 3.0 * lerr + 1.0 {
                        bad.push(format!("{path:?} seed {seed} at {t} s: online {err:.2} m, locate {lerr:.2} m"));
                    }
                    let [[a, b], [_, c]] = e.cov;
                    let (dx, dy) = (e.east_m - truth.0, e.north_m - truth.1);
                    let det = a * c - b * b;
                    let d2 = (c * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / det;
                    inside += (d2 <= 5.991) as usize;
                    n += 1;
                }
            }
        }
        let cover = inside as f64 / n as f64;
        eprintln!("online: 95 % ellipse held the truth at {inside} of {n} sampled times; worst error ratio {worst:.2}");
        eprintln!("online: past 2x locate's error (+0.5 m) at {} of {n}: {over:#?}", over.len());
        assert!(bad.is_empty(), "{bad:#?}");
        assert!(over.len() * 50 <= n, "{over:#?}");
        assert!((0.90..=0.98).contains(&cover), "coverage {cover:.3} ({inside}/{n})");
    }
}
