//! One localization run: bearings + poses → windows → batch fit and noise model →
//! particle filter (or the batch fit alone), with the paper's filter as a preset.
//!
//! Default: bearings pooled into windows ([`super::observe`]); a batch fit learns the
//! noise model (floor, tempering) from its residuals; the particle filter runs with a
//! stationary tag, the heading offset as a state, the von Mises + outlier likelihood and
//! resample–move. `Preset::Paper` is the paper's filter (section III-C): one bearing per
//! second (its 1 Hz down-sampling), a Gaussian likelihood of fixed σ, the velocity
//! Brownian motion, the course over ground trusted as the array heading (the caller
//! sets the track options), no heading offset, no confidence, multinomial resampling at
//! 50 % ESS.

use super::batch::{self, BatchConfig, BatchFit, Loss};
use super::filter::{FilterConfig, Likelihood, ParticleFilter, Prior};
use super::motion::{MotionModel, PaperBrownian, RandomWalk, Stationary};
use super::observe::{Window, WindowOptions, WindowStats, build_windows};
use super::resample::Scheme;
use super::{Estimate, NoiseModel};
use crate::bearing::BearingRecord;
use crate::error::{Error, Result};
use crate::gps::PoseTrack;

/// Which filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Preset {
    /// Ours.
    #[default]
    Default,
    /// The paper's.
    Paper,
}

/// Which estimator gives the answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// The particle filter.
    #[default]
    Filter,
    /// The robust batch fit.
    Batch,
}

/// The tag's motion model.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Motion {
    /// Stationary.
    #[default]
    Stationary,
    /// Random walk, speed scale m/√s.
    RandomWalk(f64),
}

/// Settings of a run.
#[derive(Debug, Clone)]
pub struct LocateConfig {
    /// Filter or batch.
    pub method: Method,
    /// Ours or the paper's.
    pub preset: Preset,
    /// Particles.
    pub particles: usize,
    /// Seed.
    pub seed: u64,
    /// Tag motion.
    pub motion: Motion,
    /// Side of the starting square, m.
    pub grid_size_m: f64,
    /// Centre of the starting square (east, north); default: the first fix.
    pub grid_center_en: Option<(f64, f64)>,
    /// Start from a wedge along the first confident window instead of the square.
    pub wedge: bool,
    /// Estimate the heading offset.
    pub heading_offset: bool,
    /// Its prior 1-σ, degrees.
    pub heading_offset_sd_deg: f64,
    /// Outlier share of the likelihood.
    pub outlier: f64,
    /// A noise model to use instead of learning one.
    pub noise: Option<NoiseModel>,
    /// Pooling.
    pub windows: WindowOptions,
    /// Batch loss.
    pub loss: Loss,
    /// The paper preset's Gaussian σ, degrees.
    pub paper_sigma_deg: f64,
}

impl Default for LocateConfig {
    fn default() -> Self {
        LocateConfig {
            method: Method::Filter,
            preset: Preset::Default,
            particles: 100_000,
            seed: 1,
            motion: Motion::Stationary,
            grid_size_m: 2000.0,
            grid_center_en: None,
            wedge: false,
            heading_offset: true,
            heading_offset_sd_deg: 10.0,
            outlier: 0.02,
            noise: None,
            windows: WindowOptions::default(),
            loss: Loss::Huber,
            paper_sigma_deg: 10.0,
        }
    }
}

/// Variance per axis, m², of a random walk of speed scale `q` (m/√s) between the
/// information-weighted mean of its path over `windows` and its last position:
/// `q²·Σᵢⱼ w̃ᵢw̃ⱼ·min(τᵢ, τⱼ)`, `τ` the time to the last window, `w̃` each window's share of
/// the position information (`1/(σ²d²)`, `d` the range from `at`). Windows are in time
/// order, so `min(τᵢ, τⱼ)` is the later one's and the double sum takes one pass.
pub fn walk_spread_m2(windows: &[Window], noise: &NoiseModel, at: [f64; 2], q: f64) -> f64 {
    let Some(last) = windows.last() else { return 0.0 };
    let info: Vec<f64> = windows
        .iter()
        .map(|w| {
            let d2 = (at[0] - w.east_m).powi(2) + (at[1] - w.north_m).powi(2);
            1.0 / (w.sigma_rad.hypot(noise.floor_rad).powi(2) * d2.max(1e-6))
        })
        .collect();
    let total: f64 = info.iter().sum();
    if total <= 0.0 || !total.is_finite() {
        return 0.0;
    }
    let (mut before, mut sum) = (0.0, 0.0);
    for (w, i) in windows.iter().zip(&info) {
        let (wt, tau) = (i / total, (last.t_us - w.t_us) as f64 * 1e-6);
        sum += wt * tau * (wt + 2.0 * before);
        before += wt;
    }
    q * q * sum
}

/// MH sweeps of the final resample–move.
pub const FINAL_SWEEPS: usize = 10;

/// What a run produced.
#[derive(Debug, Clone)]
pub struct LocateResult {
    /// One estimate per filter step (for the batch method: the final one only).
    pub estimates: Vec<Estimate>,
    /// The batch fit (also run before the filter, to learn the noise).
    pub batch: Option<BatchFit>,
    /// The noise model used.
    pub noise: NoiseModel,
    /// The windows fused.
    pub windows: Vec<Window>,
    /// Pooling statistics.
    pub stats: WindowStats,
    /// A thinned sample of the final particle cloud (east, north).
    pub cloud: Vec<(f64, f64)>,
    /// Particle updates done.
    pub updates: u64,
    /// Things worth telling the user.
    pub notes: Vec<String>,
}

impl LocateResult {
    /// The final estimate.
    pub fn last(&self) -> Option<&Estimate> {
        self.estimates.last()
    }
}

/// The paper's 1 Hz down-sampling: the first bearing of every whole second, as it is.
pub fn paper_windows(bearings: &[BearingRecord], poses: &PoseTrack, sigma_rad: f64) -> Vec<Window> {
    let mut out = Vec::new();
    let mut last_sec = i64::MIN;
    for b in bearings {
        let sec = b.timestamp_us.div_euclid(1_000_000);
        if sec == last_sec {
            continue;
        }
        let Some(p) = poses.pose_at(b.timestamp_us) else { continue };
        last_sec = sec;
        out.push(Window {
            t_us: b.timestamp_us,
            east_m: p.east_m,
            north_m: p.north_m,
            z_rad: crate::angle::wrap_pi(p.heading_rad + b.bearing_deg.to_radians()),
            sigma_rad,
            n: 1,
            confidence: b.confidence,
        });
    }
    out
}

/// Runs the localizer; `on_step` sees every estimate as it is made (progress, live output).
pub fn locate(
    bearings: &[BearingRecord],
    poses: &PoseTrack,
    cfg: &LocateConfig,
    on_step: &mut dyn FnMut(&Estimate, usize, usize),
) -> Result<LocateResult> {
    locate_until(bearings, poses, cfg, on_step, &|| false)
}

/// The reach of a survey's bearings beyond its track, m: the default search square
/// extends this far past the track's extent on every side.
pub const SEARCH_REACH_M: f64 = 1500.0;

/// The default search square from the data: the middle of the track's extent (its fixes'
/// bounding box), and a side of that extent's longer side plus [`SEARCH_REACH_M`] each
/// way, so that a tag beside the middle of a 5 km transect, or 1 km from a short track,
/// lies well inside it. Returns (centre east/north, side), m.
pub fn search_region(poses: &PoseTrack) -> ((f64, f64), f64) {
    let (mut e0, mut e1, mut n0, mut n1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (_, e, n) in poses.fixes_en() {
        (e0, e1, n0, n1) = (e0.min(e), e1.max(e), n0.min(n), n1.max(n));
    }
    if !(e0.is_finite() && n0.is_finite()) {
        return ((0.0, 0.0), 2.0 * SEARCH_REACH_M);
    }
    (((e0 + e1) / 2.0, (n0 + n1) / 2.0), (e1 - e0).max(n1 - n0) + 2.0 * SEARCH_REACH_M)
}

/// Checks that a final estimate can be right before it is given as a result: a finite
/// position no farther from the search square's centre than its side (half a side
/// beyond its edge), and a finite, positive-definite covariance whose axes are neither
/// below 0.1 mm (a degenerate fit) nor beyond 10,000 km. `what` names the estimator.
pub fn check_estimate(e: &Estimate, center_en: (f64, f64), size_m: f64, what: &str) -> Result<()> {
    let finite = [e.east_m, e.north_m, e.cov[0][0], e.cov[0][1], e.cov[1][1]].iter().all(|v| v.is_finite());
    if !finite {
        return Err(Error::config(format!(
            "{what}: no finite estimate (the bearings do not fix a position: all parallel, or too few directions)"
        )));
    }
    let (a, b, c) = (e.cov[0][0], e.cov[0][1], e.cov[1][1]);
    let det = a * c - b * b;
    let el = e.ellipse95();
    let sound = det > 0.0 && a > 0.0 && c > 0.0 && el.minor_m >= 1e-4 && el.major_m.is_finite() && el.major_m <= 1e7;
    if !sound {
        return Err(Error::config(format!(
            "{what}: degenerate uncertainty (95 % ellipse {} m × {} m): the bearings do not fix a position \
             (parallel or constant bearings, or a constant heading that hides their directions)",
            crate::error::show(el.major_m),
            crate::error::show(el.minor_m)
        )));
    }
    let off = (e.east_m - center_en.0).abs().max((e.north_m - center_en.1).abs());
    if off > size_m {
        return Err(Error::config(format!(
            "{what}: the estimate lies {off:.0} m from the centre of the {size_m:.0} m search square, far outside it: \
             the bearings do not meet inside it (move the square with --center, enlarge it with --grid-size, or \
             check the bearings' frame and the track's heading)"
        )));
    }
    Ok(())
}

/// When the filter's final estimate lies outside its own batch fit's 95 % ellipse, a note
/// that says so, by how much, and which of the two the data support (the lower robust
/// cost of the windows, the batch fit's own objective, at each).
pub fn disagreement(
    e: &Estimate,
    f: &BatchFit,
    windows: &[Window],
    noise: &NoiseModel,
    cfg: &BatchConfig,
) -> Option<String> {
    let (de, dn) = (e.east_m - f.east_m, e.north_m - f.north_m);
    if super::Ellipse::contains(&f.cov_en(), 0.95, de, dn) {
        return None;
    }
    let cf = batch::cost(windows, noise, cfg, [e.east_m, e.north_m, e.heading_offset_rad]);
    let cb = batch::cost(windows, noise, cfg, [f.east_m, f.north_m, f.heading_offset_rad]);
    Some(format!(
        "the filter's estimate lies {:.1} m from its batch fit, outside the batch fit's 95 % ellipse; the data \
         favour the {} (robust cost {:.1} against {:.1}){}",
        de.hypot(dn),
        if cf <= cb { "filter's" } else { "batch fit's" },
        cf.min(cb),
        cf.max(cb),
        if cf <= cb { "" } else { ": try --method batch, or more --particles" }
    ))
}

/// [`locate`] that stops early, without the final polish, once `stop` says so (a signal):
/// the estimates so far are the result.
pub fn locate_until(
    bearings: &[BearingRecord],
    poses: &PoseTrack,
    cfg: &LocateConfig,
    on_step: &mut dyn FnMut(&Estimate, usize, usize),
    stop: &dyn Fn() -> bool,
) -> Result<LocateResult> {
    if !(cfg.grid_size_m.is_finite() && cfg.grid_size_m > 0.0) {
        return Err(Error::config(format!("grid size must be a positive number of metres, got {}", cfg.grid_size_m)));
    }
    let mut notes = Vec::new();
    let paper = cfg.preset == Preset::Paper;
    let (windows, stats) = if paper {
        let w = paper_windows(bearings, poses, cfg.paper_sigma_deg.to_radians());
        let st = WindowStats { bearings: bearings.len(), used: w.len(), ..Default::default() };
        (w, st)
    } else {
        build_windows(bearings, poses, &cfg.windows)
    };
    if windows.len() < 2 {
        return Err(Error::config(format!(
            "only {} usable observation windows from {} bearings ({} without a pose, {} below confidence {}): \
             nothing to locate from",
            windows.len(),
            stats.bearings,
            stats.no_pose,
            stats.low_confidence,
            cfg.windows.min_confidence
        )));
    }
    if stats.no_pose > 0 {
        notes.push(format!("{} bearings outside the track's span or in GPS gaps were not fused", stats.no_pose));
    }
    let (fe, fn_) = poses.fixes_en().next().map(|(_, e, n)| (e, n)).unwrap_or((0.0, 0.0));
    let center = cfg.grid_center_en.unwrap_or((fe, fn_));
    let bcfg = BatchConfig {
        loss: cfg.loss,
        heading_offset: cfg.heading_offset && !paper,
        heading_offset_sd_rad: cfg.heading_offset_sd_deg.to_radians(),
        center_en: center,
        size_m: cfg.grid_size_m,
    };
    // Batch fit, learning the noise model from its residuals (twice: the floor changes
    // the weights, the weights change the fit).
    let base = NoiseModel { outlier: cfg.outlier, ..NoiseModel::default() };
    let mut noise = cfg.noise.unwrap_or(base);
    let mut fit = None;
    if !paper {
        for _ in 0..2 {
            fit = batch::fit(&windows, &noise, &bcfg);
            if cfg.noise.is_some() {
                break;
            }
            if let Some(f) = &fit {
                noise = batch::learn_noise(&windows, [f.east_m, f.north_m, f.heading_offset_rad], &base, bcfg.loss);
            }
        }
        if cfg.noise.is_none() {
            fit = batch::fit(&windows, &noise, &bcfg);
        }
    } else {
        noise = NoiseModel { floor_rad: 0.0, temper: 1.0, outlier: 0.0 };
    }
    if cfg.method == Method::Batch {
        let f = fit.ok_or_else(|| {
            Error::config("the batch fit failed: the bearings do not fix a position (degenerate geometry)")
        })?;
        let mut cov = f.cov_en();
        if let Motion::RandomWalk(q) = cfg.motion {
            // One position fitted to a walking tag is the information-weighted mean of
            // its path; where it is at the end has wandered from that by the walk since.
            let spread = walk_spread_m2(&windows, &noise, [f.east_m, f.north_m], q);
            cov[0][0] += spread;
            cov[1][1] += spread;
        }
        let est = Estimate {
            t_us: windows.last().map_or(0, |w| w.t_us),
            east_m: f.east_m,
            north_m: f.north_m,
            cov,
            ess: f64::NAN,
            heading_offset_rad: f.heading_offset_rad,
            heading_offset_sd_rad: f.cov[2][2].max(0.0).sqrt(),
        };
        check_estimate(&est, center, cfg.grid_size_m, "the batch fit")?;
        on_step(&est, windows.len(), windows.len());
        return Ok(LocateResult {
            estimates: vec![est],
            batch: Some(f),
            noise,
            windows,
            stats,
            cloud: Vec::new(),
            updates: 0,
            notes,
        });
    }
    let prior = if cfg.wedge && !paper {
        let first = windows.iter().find(|w| w.confidence >= 0.5).unwrap_or(&windows[0]);
        Prior::Wedge {
            east_m: first.east_m,
            north_m: first.north_m,
            z_rad: first.z_rad,
            sigma_rad: first.sigma_rad.hypot(noise.floor_rad).hypot(cfg.heading_offset_sd_deg.to_radians()),
            range_m: cfg.grid_size_m * std::f64::consts::FRAC_1_SQRT_2,
        }
    } else {
        Prior::Grid { east_m: center.0, north_m: center.1, size_m: cfg.grid_size_m }
    };
    let fcfg = FilterConfig {
        particles: cfg.particles,
        seed: cfg.seed,
        resample_below: 0.5,
        scheme: if paper { Scheme::Multinomial } else { Scheme::Systematic },
        rejuvenate: !paper,
        heading_offset: cfg.heading_offset && !paper,
        heading_offset_sd_rad: cfg.heading_offset_sd_deg.to_radians(),
        likelihood: if paper {
            Likelihood::Gaussian { sigma_rad: cfg.paper_sigma_deg.to_radians() }
        } else {
            Likelihood::VonMises
        },
        prior,
        ..FilterConfig::default()
    };
    let motion: Box<dyn MotionModel> = match (paper, cfg.motion) {
        (true, _) => Box::new(PaperBrownian::default()),
        (false, Motion::Stationary) => Box::new(Stationary),
        (false, Motion::RandomWalk(q)) => Box::new(RandomWalk { speed_mps: q }),
    };
    let mut pf = ParticleFilter::new(fcfg, noise, motion);
    let mut estimates = Vec::with_capacity(windows.len());
    let total = windows.len();
    let mut stopped = false;
    for (i, w) in windows.iter().enumerate() {
        if stop() {
            stopped = true;
            notes.push(format!("stopped after {i} of {total} windows; the last estimate is that step's"));
            break;
        }
        let e = pf.step(w);
        if i + 1 < total {
            on_step(&e, i + 1, total);
        }
        estimates.push(e);
    }
    // The final estimate after a last resample–move of ten sweeps (see
    // `ParticleFilter::polish`): without it, the 200 m and 2 km starting squares of data
    // set 1 ended 1.25 and 1.12 m off, with it 1.20 and 1.19 m. Shifts of the mean it
    // made, in the cloud's spread: 0.01–0.09 on walks and carts; 0.36–0.81 on the
    // 15-minute UAS survey, whose history is pooled into groups of ~150 m of path: there
    // it is declined at 0.2 and the filter's own last step stands.
    if !stopped && let (Some(last), Some(p)) = (estimates.last_mut(), pf.polish(FINAL_SWEEPS, 0.2)) {
        *last = p;
    }
    // (Stopped early, the last estimate has been handed on already.)
    if !stopped && let Some(last) = estimates.last() {
        on_step(last, total, total);
    }
    let (p, wts) = pf.cloud();
    let stride = (p.len() / 3000).max(1);
    let cloud = (0..p.len()).step_by(stride).filter(|&i| wts[i] > 0.0).map(|i| (p.e[i], p.n[i])).collect();
    match estimates.last() {
        Some(last) if !stopped => check_estimate(last, center, cfg.grid_size_m, "the particle filter")?,
        Some(_) => {}
        None => return Err(Error::config("stopped before the first window: no estimate")),
    }
    if let (Some(last), Some(f), false) = (estimates.last(), &fit, stopped)
        && let Some(note) = disagreement(last, f, &windows, &noise, &bcfg)
    {
        notes.push(note);
    }
    if let (Some(last), Prior::Grid { east_m, north_m, size_m }) = (estimates.last(), prior) {
        // The filter cannot leave its starting square: an estimate pressed against an edge
        // means the tag is probably outside it.
        let margin = (size_m / 2.0 - (last.east_m - east_m).abs()).min(size_m / 2.0 - (last.north_m - north_m).abs());
        if margin < 0.02 * size_m {
            notes.push(format!(
                "the estimate lies {margin:.0} m from the edge of the {size_m:.0} m starting square: the tag may be \
                 outside it; move its centre (--center) or enlarge it (--grid-size)"
            ));
        }
    }
    Ok(LocateResult { estimates, batch: fit, noise, windows, stats, cloud, updates: pf.updates(), notes })
}

/// The localizer for inputs that are still growing (`pddf locate --follow`): bearings
/// are pooled into windows as soon as the track covers them and each window steps the
/// filter at once. There is no batch fit to learn the noise from, so a cautious fixed
/// model stands in ([`Online::NOISE`]: a 2° floor, tempering 0.3, 2 % outliers); the
/// rest is the default filter (stationary tag, heading offset, resample–move).
pub struct Online {
    cfg: LocateConfig,
    pf: Option<ParticleFilter>,
    pending: Vec<BearingRecord>,
}

impl Online {
    /// The noise model of a run that cannot learn its own.
    pub const NOISE: NoiseModel =
        NoiseModel { floor_rad: 2.0 * std::f64::consts::PI / 180.0, temper: 0.3, outlier: 0.02 };

    /// An online localizer with `cfg`'s particles, seed, grid and heading-offset prior.
    pub fn new(cfg: &LocateConfig) -> Self {
        Online { cfg: cfg.clone(), pf: None, pending: Vec::new() }
    }

    /// Takes newly arrived bearings (any order), and steps the filter on every window the
    /// current track covers; returns the estimates made, in time order.
    pub fn push(&mut self, bearings: &[BearingRecord], poses: &PoseTrack) -> Vec<Estimate> {
        self.pending.extend_from_slice(bearings);
        self.pending.sort_by_key(|b| b.timestamp_us);
        let (_, end_us) = poses.span_us();
        let ready = self.pending.partition_point(|b| b.timestamp_us <= end_us);
        if ready == 0 {
            return Vec::new();
        }
        let now: Vec<BearingRecord> = self.pending.drain(..ready).collect();
        let (windows, _) = build_windows(&now, poses, &self.cfg.windows);
        let mut out = Vec::with_capacity(windows.len());
        for w in &windows {
            let pf = self.pf.get_or_insert_with(|| {
                let (fe, fn_) = poses.fixes_en().next().map(|(_, e, n)| (e, n)).unwrap_or((0.0, 0.0));
                let (ce, cn) = self.cfg.grid_center_en.unwrap_or((fe, fn_));
                let fcfg = FilterConfig {
                    particles: self.cfg.particles,
                    seed: self.cfg.seed,
                    heading_offset: self.cfg.heading_offset,
                    heading_offset_sd_rad: self.cfg.heading_offset_sd_deg.to_radians(),
                    prior: Prior::Grid { east_m: ce, north_m: cn, size_m: self.cfg.grid_size_m },
                    ..FilterConfig::default()
                };
                ParticleFilter::new(fcfg, Self::NOISE, Box::new(Stationary))
            });
            out.push(pf.step(w));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gps::TrackOptions;
    use crate::sim::survey::{SurveyScenario, simulate_survey};

    /// Equal information over `[0, T]`: the mean of a walk's path is `q²T/3` from its end.
    #[test]
    fn walk_spread_of_an_even_track() {
        let ws: Vec<Window> = (0..=1000)
            .map(|k| {
                let a = k as f64 / 1000.0 * std::f64::consts::TAU;
                Window {
                    t_us: k * 100_000,
                    east_m: 50.0 * a.sin(),
                    north_m: 50.0 * a.cos(),
                    z_rad: 0.0,
                    sigma_rad: 0.01,
                    n: 1,
                    confidence: 1.0,
                }
            })
            .collect();
        let v = walk_spread_m2(&ws, &NoiseModel::default(), [0.0, 0.0], 0.2);
        let want = 0.04 * 100.0 / 3.0;
        assert!((v / want - 1.0).abs() < 0.01, "{v} vs {want}");
        assert_eq!(walk_spread_m2(&ws[..1], &NoiseModel::default(), [0.0, 0.0], 0.2), 0.0);
        assert_eq!(walk_spread_m2(&[], &NoiseModel::default(), [0.0, 0.0], 0.2), 0.0);
    }

    /// The 200 m and 2 km starting squares end at the same estimate, to a hundredth of the
    /// estimate's own spread (the final resample–move takes the Monte-Carlo noise of the
    /// cloud's few ancestors out).
    #[test]
    fn starting_squares_agree() {
        let mut rel = Vec::new();
        for seed in [3, 4, 5, 6, 7, 8] {
            let s = SurveyScenario { duration_s: 120.0, seed, ..Default::default() };
            let sv = simulate_survey(&s);
            let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
            let (lat, lon) = sv.frame.latlon(s.path_center_en.0, s.path_center_en.1);
            let est = |size: f64| {
                let cfg = LocateConfig {
                    particles: 30_000,
                    seed,
                    grid_size_m: size,
                    grid_center_en: Some(poses.frame.en(lat, lon)),
                    ..Default::default()
                };
                *locate(&sv.bearings, &poses, &cfg, &mut |_, _, _| {}).unwrap().last().unwrap()
            };
            let (a, b) = (est(200.0), est(2000.0));
            let sd = (a.cov[0][0] + a.cov[1][1]).sqrt();
            let gap = (a.east_m - b.east_m).hypot(a.north_m - b.north_m);
            // Without the final resample–move: 1.5 % and 0.8 % of the spread (seeds 3, 4).
            assert!(gap < 0.02 * sd, "seed {seed}: {gap:.3} m apart, sd {sd:.2} m");
            rel.push(gap / sd);
        }
        // The mean of 30,000 particles carries a Monte-Carlo error of about sd/√ESS, near
        // 1 % of the spread: on average over six seeds the squares agree well within it
        // (0.4 % with Huber-pooled windows, 0.6 % with the mixture-pooled ones).
        let mean = rel.iter().sum::<f64>() / rel.len() as f64;
        assert!(mean < 0.01, "{rel:?}");
    }

    #[test]
    fn a_filter_far_from_its_batch_fit_is_said() {
        let s = SurveyScenario { duration_s: 60.0, ..Default::default() };
        let sv = simulate_survey(&s);
        let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
        let cfg = LocateConfig { method: Method::Batch, ..Default::default() };
        let r = locate(&sv.bearings, &poses, &cfg, &mut |_, _, _| {}).unwrap();
        let f = r.batch.unwrap();
        let bcfg = BatchConfig::default();
        let at = |de: f64| Estimate {
            t_us: 0,
            east_m: f.east_m + de,
            north_m: f.north_m,
            cov: [[1.0, 0.0], [0.0, 1.0]],
            ess: 1.0,
            heading_offset_rad: f.heading_offset_rad,
            heading_offset_sd_rad: 0.0,
        };
        let sd = f.cov[0][0].sqrt();
        assert!(disagreement(&at(0.5 * sd), &f, &r.windows, &r.noise, &bcfg).is_none());
        let n = disagreement(&at(20.0 * sd), &f, &r.windows, &r.noise, &bcfg).unwrap();
        assert!(n.contains("outside the batch fit's 95 % ellipse") && n.contains("batch fit's (robust"), "{n}");
    }

    #[test]
    fn default_beats_paper_on_a_circle() {
        let s = SurveyScenario { duration_s: 120.0, ..Default::default() };
        let sv = simulate_survey(&s);
        let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
        let cfg = LocateConfig { particles: 20_000, ..Default::default() };
        let r = locate(&sv.bearings, &poses, &cfg, &mut |_, _, _| {}).unwrap();
        let (te, tn) = poses
            .frame
            .en(sv.frame.latlon(s.tag_east_m, s.tag_north_m).0, sv.frame.latlon(s.tag_east_m, s.tag_north_m).1);
        let e = r.last().unwrap();
        let err = (e.east_m - te).hypot(e.north_m - tn);
        assert!(err < 3.0, "ours: {err} m");
        let paper = LocateConfig { preset: Preset::Paper, ..cfg };
        let cog = PoseTrack::new(
            &sv.track,
            &TrackOptions { heading: crate::gps::pose::HeadingMode::Cog, ..Default::default() },
            "sim",
        )
        .unwrap();
        let rp = locate(&sv.bearings, &cog, &paper, &mut |_, _, _| {}).unwrap();
        let ep = rp.last().unwrap();
        let errp = (ep.east_m - te).hypot(ep.north_m - tn);
        assert!(err < errp, "ours {err} m, paper {errp} m");
    }
}
