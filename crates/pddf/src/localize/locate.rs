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

use super::ambiguity::{resolve_rotation, rotate};
use super::batch::{self, BatchConfig, BatchFit, Loss};
use super::checks::{check_estimate, disagreement};
use super::filter::{FilterConfig, ParticleFilter};
use super::gps_error::{GpsConfig, GpsErrorModel, gps_steps, model_for};
use super::model::{Likelihood, Moves, Prior};
use super::motion::{MotionModel, PaperBrownian, RandomWalk, Stationary, walk_spread_m2};
use super::observe::{Window, WindowOptions, WindowStats, build_windows};
use super::range::{LineOfPosition, line_of_position};
use super::resample::Scheme;
use super::widen::Widening;
use super::{Ellipse, Estimate, NoiseModel};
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
    /// Estimate the heading offset even where the bearings do not call for one (by
    /// default it is estimated only where its Bayes factor says so: [`learn`]).
    pub heading_offset_always: bool,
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
    /// The platform's position error ([`super::gps_error`]).
    pub gps: GpsConfig,
    /// The bearings are known only up to a rotation by a multiple of 360°/`M` (a blind
    /// switch lock cannot tell which dwell is antenna 0): with `M` > 1 the rotation that
    /// the data fit best is found first. 1: no ambiguity.
    pub heading_ambiguity: u32,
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
            heading_offset_always: false,
            outlier: 0.02,
            noise: None,
            windows: WindowOptions::default(),
            loss: Loss::Huber,
            paper_sigma_deg: 10.0,
            heading_ambiguity: 1,
            gps: GpsConfig::default(),
        }
    }
}

/// The paper's filter has no noise model beyond its fixed Gaussian: no floor, no
/// tempering, no outliers.
pub const PAPER_NOISE: NoiseModel = NoiseModel { floor_rad: 0.0, temper: 1.0, outlier: 0.0 };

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
    /// The factor every reported covariance took beyond the noise model's own
    /// ([`batch::region_widening`]; 1 when the noise model was given).
    pub region_widening: f64,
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
    /// The platform's position error model used.
    pub gps: GpsErrorModel,
    /// The final estimate's line of position from the platform at its time
    /// ([`super::range`]): where the range is not observed, that line is the answer.
    pub line: Option<LineOfPosition>,
    /// The variance per axis its slow part gives the final estimate, m² (each reported
    /// covariance holds at least that beyond the windows' own: [`super::gps_error::apply_gps`]).
    pub gps_var_m2: f64,
}

impl LocateResult {
    /// The final estimate.
    pub fn last(&self) -> Option<&Estimate> {
        self.estimates.last()
    }

    /// Sets the final estimate's line of position, seen from where `poses` had the
    /// platform at its time, and says so in the notes where the range is not observed.
    pub fn set_line(&mut self, poses: &PoseTrack) {
        self.line = self.last().and_then(|e| poses.position_near(e.t_us).map(|from| line_of_position(e, from)));
        if let Some(s) = self.line.and_then(|l| l.sentence()) {
            self.notes.push(s);
        }
    }
}

/// The paper's 1 Hz down-sampling: the first bearing of every whole second, as it is.
pub fn paper_windows(bearings: &[BearingRecord], poses: &PoseTrack, sigma_rad: f64) -> Vec<Window> {
    crate::bearing::first_each_second(bearings, |b| poses.pose_at(b.timestamp_us).is_some())
        .filter_map(|b| {
            let (east_m, north_m, z, scale) = poses.pose_at(b.timestamp_us)?.ray(b.bearing_deg.to_radians());
            Some(Window {
                t_us: b.timestamp_us,
                east_m,
                north_m,
                z_rad: crate::angle::wrap_pi(z),
                sigma_rad: sigma_rad * scale,
                n: 1,
                confidence: b.confidence,
                platform: 0,
            })
        })
        .collect()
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

/// [`locate`] that stops early, without the final polish, once `stop` says so (a signal):
/// the estimates so far are the result.
pub fn locate_until(
    bearings: &[BearingRecord],
    poses: &PoseTrack,
    cfg: &LocateConfig,
    on_step: &mut dyn FnMut(&Estimate, usize, usize),
    stop: &dyn Fn() -> bool,
) -> Result<LocateResult> {
    check_grid(cfg)?;
    let (windows, stats) = observe(bearings, poses, cfg)?;
    let first_fix = poses.fixes_en().next().map(|(_, e, n)| (e, n)).unwrap_or((0.0, 0.0));
    let span = (windows[0].t_us, windows[windows.len() - 1].t_us);
    let (gps, from) = model_for(poses, &cfg.gps, span);
    let notes = if gps.is_none() || cfg.preset == Preset::Paper { Vec::new() } else { vec![gps_note(&gps, from)] };
    let mut r = fuse(windows, stats, first_fix, cfg, &gps, notes, on_step, stop)?;
    r.set_line(poses);
    Ok(r)
}

/// What the run says about the platform's error model.
pub(crate) fn gps_note(m: &GpsErrorModel, from: &str) -> String {
    format!(
        "platform position error in the ellipse: {:.1} m per axis (from {from}), {:.1} m of it slow \
         (time constant {:.0} s), {:.1} m the fixes' own white noise (--gps-sd, --gps-correlation)",
        m.correlated_sd_m.hypot(m.white_sd_m),
        m.correlated_sd_m,
        m.correlated_s,
        m.white_sd_m
    )
}

/// The batch fit's configuration for a run: its loss, its heading offset (none for the
/// paper's preset), and its search square centred on `center`.
pub(crate) fn batch_config(cfg: &LocateConfig, center: (f64, f64)) -> BatchConfig {
    BatchConfig {
        loss: cfg.loss,
        heading_offset: cfg.heading_offset && cfg.preset != Preset::Paper,
        heading_offset_sd_rad: cfg.heading_offset_sd_deg.to_radians(),
        center_en: center,
        size_m: cfg.grid_size_m,
    }
}

/// A search square of a positive, finite size, or an error.
pub(crate) fn check_grid(cfg: &LocateConfig) -> Result<()> {
    if !(cfg.grid_size_m.is_finite() && cfg.grid_size_m > 0.0) {
        return Err(Error::config(format!("grid size must be a positive number of metres, got {}", cfg.grid_size_m)));
    }
    Ok(())
}

/// The windows of a run (in time order) fused: the batch fit and the noise model it
/// learns, then the filter (or the batch fit alone); `first_fix` is the default centre of
/// the search square, and `notes` what the caller already has to say.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fuse(
    mut windows: Vec<Window>,
    stats: WindowStats,
    first_fix: (f64, f64),
    cfg: &LocateConfig,
    gps: &GpsErrorModel,
    mut notes: Vec<String>,
    on_step: &mut dyn FnMut(&Estimate, usize, usize),
    stop: &dyn Fn() -> bool,
) -> Result<LocateResult> {
    let paper = cfg.preset == Preset::Paper;
    if stats.no_pose > 0 {
        notes.push(format!("{} bearings outside the track's span or in GPS gaps were not fused", stats.no_pose));
    }
    let center = cfg.grid_center_en.unwrap_or(first_fix);
    let bcfg = batch_config(cfg, center);
    if cfg.heading_ambiguity > 1 && !paper {
        let (k, note) = resolve_rotation(&windows, cfg, &bcfg);
        rotate(&mut windows, k, cfg.heading_ambiguity);
        notes.push(note);
    }
    let learned = learn(&windows, cfg, &bcfg);
    let (noise, fit, region) = (learned.noise, learned.fit, learned.region);
    // The platform's error, propagated at the batch fit (the paper's preset has none).
    let gps_series = match (&fit, cfg.preset) {
        (Some(f), Preset::Default) if !gps.is_none() => {
            let off = learned.heading_offset.then_some(cfg.heading_offset_sd_deg.to_radians());
            gps_steps(&windows, &noise, [f.east_m, f.north_m, f.heading_offset_rad], off, gps)
        }
        _ => Vec::new(),
    };
    let gps_var = gps_series.last().map_or(0.0, |x| x.var_m2);
    let widening = Widening { gps: gps_series, ..learned.widening() };
    notes.extend(learned.offset_note());
    // The run's configuration and the batch fit's, with the heading offset as chosen.
    let cfg = &learned.config(cfg);
    let bcfg = batch_config(cfg, center);
    // Every reported covariance is widened (the region's factor: the windows' weights are
    // the noise model's, the ellipse is sized for what the inflation is not known to; and
    // the heading-offset model not chosen, as likely as it is).
    let widen = |e: &Estimate| widening.apply(e);
    if cfg.method == Method::Batch {
        let f = fit.ok_or_else(|| {
            Error::config("the batch fit failed: the bearings do not fix a position (degenerate geometry)")
        })?;
        let est = widen(&batch_estimate(&f, &windows, &noise, cfg.motion));
        check_estimate(&est, center, cfg.grid_size_m, "the batch fit")?;
        on_step(&est, windows.len(), windows.len());
        let r = LocateResult {
            estimates: vec![est],
            batch: Some(f),
            noise,
            region_widening: region,
            windows,
            stats,
            cloud: vec![],
            updates: 0,
            notes,
            gps: *gps,
            gps_var_m2: gps_var,
            line: None,
        };
        return Ok(r);
    }
    let prior = start_prior(&windows, cfg, &noise, center);
    let (fcfg, motion) = filter_setup(cfg, prior);
    let mut pf = ParticleFilter::new(fcfg, noise, motion);
    let (mut estimates, stopped) = run_filter(
        &mut pf,
        &windows,
        fit.as_ref().map(|f| (f, region)),
        &mut |e, i, n| on_step(&widen(e), i, n),
        stop,
        &mut notes,
    );
    estimates.iter_mut().for_each(|e| *e = widen(e));
    let cloud = pf.thinned_cloud(3000);
    let Some(last) = estimates.last() else {
        return Err(Error::config("stopped before the first window: no estimate"));
    };
    if !stopped {
        check_estimate(last, center, cfg.grid_size_m, "the particle filter")?;
        if let Some(f) = &fit
            // A batch fit of a walking tag is its path's mean, not an estimate to compare.
            && cfg.motion == Motion::Stationary
            && let Some(note) = disagreement(last, f, region, &windows, &noise, &bcfg)
        {
            notes.push(note);
        }
    }
    notes.extend(edge_note(last, &prior));
    Ok(LocateResult {
        estimates,
        batch: fit,
        noise,
        region_widening: region,
        windows,
        stats,
        cloud,
        updates: pf.updates(),
        notes,
        gps: *gps,
        gps_var_m2: gps_var,
        line: None,
    })
}

/// The observation windows of a run: the paper's 1 Hz down-sampling for its preset,
/// pooled windows otherwise; an error when fewer than two are usable.
pub(crate) fn observe(
    bearings: &[BearingRecord],
    poses: &PoseTrack,
    cfg: &LocateConfig,
) -> Result<(Vec<Window>, WindowStats)> {
    let (windows, stats) = if cfg.preset == Preset::Paper {
        let w = paper_windows(bearings, poses, cfg.paper_sigma_deg.to_radians());
        let st = WindowStats { bearings: bearings.len(), used: w.len(), ..Default::default() };
        (w, st)
    } else {
        build_windows(bearings, poses, &cfg.windows)
    };
    if windows.len() < 2 {
        return Err(too_few_windows(windows.len(), &stats, cfg));
    }
    Ok((windows, stats))
}

/// The error of a run left with fewer than two usable windows, with what became of its
/// bearings.
pub(crate) fn too_few_windows(windows: usize, stats: &WindowStats, cfg: &LocateConfig) -> Error {
    Error::config(format!(
        "only {windows} usable observation windows from {} bearings ({} without a pose, {} below confidence {}): \
         nothing to locate from",
        stats.bearings, stats.no_pose, stats.low_confidence, cfg.windows.min_confidence
    ))
}

/// The heading offset counts as unfixed by the bearings where its posterior 1-σ is more
/// than its prior's over this ([`learn`]).
pub const UNFIXED_SHARE: f64 = 3.0;

/// What [`learn`] found: the noise model, the batch fit, the factor the reported
/// covariances take ([`batch::region_widening`]; 1 when the configuration gives the
/// noise model), and whether the heading offset is estimated.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Learned {
    /// The noise model.
    pub noise: NoiseModel,
    /// The batch fit (of the model chosen).
    pub fit: Option<BatchFit>,
    /// The region's widening.
    pub region: f64,
    /// Whether the heading offset is estimated: the configuration allows it and, unless
    /// it says always, the data call for it ([`batch::offset_log_bayes`] above 0) or fix
    /// it ([`UNFIXED_SHARE`]).
    pub heading_offset: bool,
    /// The log Bayes factor of the offset, where both models were fitted.
    pub offset_log_bayes: Option<f64>,
    /// The model not chosen: its fit and posterior probability (equal prior odds).
    pub other: Option<(BatchFit, f64)>,
}

impl Learned {
    /// `cfg` with the heading offset as chosen.
    pub fn config(&self, cfg: &LocateConfig) -> LocateConfig {
        LocateConfig { heading_offset: self.heading_offset, ..cfg.clone() }
    }

    /// What every reported covariance takes beyond the estimator's own (but the
    /// platform's position error).
    pub fn widening(&self) -> Widening {
        Widening { region: self.region, other: self.other, gps: Vec::new() }
    }

    /// What to tell the user when the offset was left out.
    pub fn offset_note(&self) -> Option<String> {
        let lb = self.offset_log_bayes?;
        (!self.heading_offset).then(|| {
            format!(
                "no heading offset estimated: the bearings do not call for one (log Bayes factor {lb:.1} against it; \
                 --heading-offset-always estimates it anyway)"
            )
        })
    }
}

/// The noise model and the batch fit: the fit learns the noise model from its residuals
/// (twice: the floor changes the weights, the weights change the fit), unless `cfg`
/// gives one. The paper's preset has neither (no floor, no tempering, no outliers).
///
/// Then the heading offset's model selection: where `cfg` lets the offset be estimated
/// (and does not ask for it always), the fit is made again with none, and the offset is
/// left out where its Bayes factor is below 1 ([`batch::offset_log_bayes`]) and the
/// bearings do not fix it either (its posterior 1-σ above a third of its prior's). Learned
/// where the data do not call for it, the offset trades against the position along a far
/// tag's line: on a walk and a boat's straight leg with the tag 500 m off, it cost 5–30 m
/// where the geometry without it gave 1–7 m.
pub(crate) fn learn(windows: &[Window], cfg: &LocateConfig, bcfg: &BatchConfig) -> Learned {
    if cfg.preset == Preset::Paper {
        return Learned {
            noise: PAPER_NOISE,
            fit: None,
            region: 1.0,
            heading_offset: false,
            offset_log_bayes: None,
            other: None,
        };
    }
    let base = NoiseModel { outlier: cfg.outlier, ..NoiseModel::default() };
    let mut noise = cfg.noise.unwrap_or(base);
    let mut fit = None;
    for _ in 0..2 {
        fit = batch::fit(windows, &noise, bcfg);
        if cfg.noise.is_some() {
            break;
        }
        if let Some(f) = &fit {
            noise = batch::learn_noise(windows, [f.east_m, f.north_m, f.heading_offset_rad], &base, bcfg.loss);
        }
    }
    let mut region = 1.0;
    if cfg.noise.is_none() {
        fit = batch::fit(windows, &noise, bcfg);
        if let Some(f) = &fit {
            region = batch::region_widening(windows, [f.east_m, f.north_m, f.heading_offset_rad], &noise, bcfg.loss);
        }
    }
    let mut out =
        Learned { noise, fit, region, heading_offset: bcfg.heading_offset, offset_log_bayes: None, other: None };
    if bcfg.heading_offset
        && !cfg.heading_offset_always
        && let Some(f1) = &fit
    {
        let none = BatchConfig { heading_offset: false, ..*bcfg };
        if let Some(f0) = batch::fit(windows, &noise, &none) {
            let lb = batch::offset_log_bayes(windows, &noise, bcfg, f1, &f0, region.max(1.0));
            out.offset_log_bayes = Some(lb);
            // The probability of the model not chosen, at even prior odds. (Odds of 1:3
            // against an offset, the heading taken as right unless the bearings show
            // otherwise, dropped the figure-8's real 3° offset more often: its coverage
            // fell from 0.82 to 0.70.)
            let w = 1.0 / (1.0 + lb.abs().min(700.0).exp());
            // A fit whose covariance is not positive (information too near singular to
            // invert), or wider than the search square, or outside it, is no credible
            // alternative (bearings that meet nowhere gave one 10⁸ km long).
            let credible = |f: &BatchFit| {
                let c = f.cov_en();
                let inside = (f.east_m - bcfg.center_en.0).abs() <= bcfg.size_m
                    && (f.north_m - bcfg.center_en.1).abs() <= bcfg.size_m;
                c[0][0] > 0.0
                    && c[1][1] > 0.0
                    && c[0][0] * c[1][1] > c[0][1] * c[0][1]
                    && (c[0][0] + c[1][1]).sqrt() < bcfg.size_m
                    && inside
            };
            // Dropped only where the bearings leave it unfixed as well as uncalled for:
            // its posterior no narrower than a third of its prior. Where they fix it (a
            // circle about the tag: ±1–2.6° against the prior's 10°), estimating it costs
            // little and a real offset left out costs its whole bias (a 90 s circle with
            // a 3° mount: 4.4 m off, where with it the test asks under 3 m; the figure-8
            // case's median 2.6 m against 1.4 m), whatever the Bayes factor's Occam
            // penalty says.
            let unfixed = f1.cov[2][2].max(0.0).sqrt() > bcfg.heading_offset_sd_rad / UNFIXED_SHARE;
            if lb < 0.0 && unfixed {
                out.heading_offset = false;
                out.fit = Some(f0);
                out.other = credible(f1).then_some((*f1, w));
            } else {
                out.other = credible(&f0).then_some((f0, w));
            }
        }
    }
    out
}

/// How much better the bearings must fit as world azimuths than as bearings relative to
/// the course over ground for [`world_frame_hint`] to say so: their learned noise floors'
/// ratio.
pub const WORLD_FRAME_RATIO: f64 = 2.0;

/// A hint for bearings that look like world azimuths given as relative ones: where the
/// heading is the course over ground (the track has none) and the platform turns, relative
/// bearings to a tag turn the other way as it does, world azimuths do not. Both readings
/// are fitted (the batch fit's learned noise floor, the bearings' scatter about the best
/// position); when the world reading's floor is [`WORLD_FRAME_RATIO`] times smaller and the
/// relative one's above 5°, the note names `--bearing-frame world`. `None` otherwise, or
/// when either fit fails (too few windows).
pub fn world_frame_hint(
    bearings: &[BearingRecord],
    relative: &PoseTrack,
    north: &PoseTrack,
    cfg: &LocateConfig,
) -> Option<String> {
    if cfg.preset == Preset::Paper
        || !matches!(relative.heading_use, crate::gps::pose::HeadingUse::CourseOverGround { .. })
    {
        return None;
    }
    let cfg = LocateConfig { heading_offset: true, ..cfg.clone() };
    let floor = |poses: &PoseTrack| -> Option<f64> {
        let (w, _) = observe(bearings, poses, &cfg).ok()?;
        let center = cfg.grid_center_en.unwrap_or((0.0, 0.0));
        let l = learn(&w, &cfg, &batch_config(&cfg, center));
        l.fit.map(|_| l.noise.floor_rad.to_degrees())
    };
    let (rel, world) = (floor(relative)?, floor(north)?);
    (rel > 5.0 && world * WORLD_FRAME_RATIO < rel).then(|| {
        format!(
            "the bearings fit far better as world azimuths (scatter {world:.1}° about the best position) than as \
             bearings relative to the course over ground ({rel:.1}°): they do not turn with the platform. If they \
             are azimuths from north (a hand-held unit's compass, a tower, most DF tools), give --bearing-frame world"
        )
    })
}

/// The batch fit as the final estimate. For a walking tag its covariance grows by the
/// walk since: one position fitted to a walking tag is the information-weighted mean of
/// its path, and where it is at the end has wandered from that.
pub(crate) fn batch_estimate(f: &BatchFit, windows: &[Window], noise: &NoiseModel, motion: Motion) -> Estimate {
    let mut cov = f.cov_en();
    if let Motion::RandomWalk(q) = motion {
        let spread = walk_spread_m2(windows, noise, [f.east_m, f.north_m], q);
        cov[0][0] += spread;
        cov[1][1] += spread;
    }
    Estimate {
        t_us: windows.last().map_or(0, |w| w.t_us),
        east_m: f.east_m,
        north_m: f.north_m,
        cov,
        ess: f64::NAN,
        heading_offset_rad: f.heading_offset_rad,
        heading_offset_sd_rad: f.cov[2][2].max(0.0).sqrt(),
    }
}

/// The starting cloud: the search square, or (with `cfg.wedge`) a wedge along the first
/// confident window.
fn start_prior(windows: &[Window], cfg: &LocateConfig, noise: &NoiseModel, center: (f64, f64)) -> Prior {
    if cfg.wedge && cfg.preset != Preset::Paper {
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
    }
}

/// The particle filter's configuration and motion model for `cfg`, starting from
/// `prior`: the one place a run's choices become the filter's, for [`locate`] and for the
/// online localizer alike. Ours: systematic resampling, resample–move (aged for a random
/// walk), the heading offset, the von Mises likelihood. The paper's: multinomial
/// resampling alone, no offset, its Gaussian, its velocity Brownian motion.
pub fn filter_setup(cfg: &LocateConfig, prior: Prior) -> (FilterConfig, Box<dyn MotionModel>) {
    let paper = cfg.preset == Preset::Paper;
    let fcfg = FilterConfig {
        particles: cfg.particles,
        seed: cfg.seed,
        resample_below: 0.5,
        scheme: if paper { Scheme::Multinomial } else { Scheme::Systematic },
        moves: match (paper, cfg.motion) {
            (true, _) => Moves::None,
            (false, Motion::Stationary) => Moves::ResampleMove { walk_speed_mps: 0.0 },
            (false, Motion::RandomWalk(q)) => Moves::ResampleMove { walk_speed_mps: q.max(0.0) },
        },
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
    (fcfg, motion)
}

/// Steps the filter over every window (until `stop`), then polishes the last estimate;
/// returns the estimates and whether it stopped early.
fn run_filter(
    pf: &mut ParticleFilter,
    windows: &[Window],
    fit: Option<(&BatchFit, f64)>,
    on_step: &mut dyn FnMut(&Estimate, usize, usize),
    stop: &dyn Fn() -> bool,
    notes: &mut Vec<String>,
) -> (Vec<Estimate>, bool) {
    let mut estimates = Vec::with_capacity(windows.len());
    let total = windows.len();
    for (i, w) in windows.iter().enumerate() {
        if stop() {
            notes.push(format!("stopped after {i} of {total} windows; the last estimate is that step's"));
            // (The last estimate has been handed on already.)
            return (estimates, true);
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
    if let (Some(last), Some(p)) = (estimates.last_mut(), pf.polish(FINAL_SWEEPS, 0.2)) {
        *last = p;
    }
    if let Some(last) = estimates.last_mut()
        && let Some(m) = pf.at_mode(windows, last)
    {
        *last = m;
        if let Some((f, region)) = fit {
            calibrate(last, f, region);
        }
    }
    if let Some(last) = estimates.last() {
        on_step(last, total, total);
    }
    (estimates, false)
}

/// The final estimate's covariance where the filter's mode is the batch fit's optimum
/// (inside its 95 % ellipse, widened by `region` as reported): the batch fit's own,
/// which the region's sandwich calibrates. The cloud's spread is the tempered
/// posterior's, and the tempered mixture's posterior is wider than its Gauss–Newton
/// curvature (each window's outlier floor flattens it away from the mode), which is what
/// the region's factor was measured against: widened by it, the cloud's ellipse came out
/// 1.3–1.6 times the error it should hold on circles and figure-8s (an independent
/// generator's, 2–3 m of drifting GPS error), the batch fit's 1.0–1.1. Where the two
/// disagree (another mode, a posterior the fit's curvature does not describe), the
/// cloud's stands.
fn calibrate(last: &mut Estimate, f: &BatchFit, region: f64) {
    let (de, dn) = (last.east_m - f.east_m, last.north_m - f.north_m);
    if Ellipse::contains(&f.cov_en().map(|row| row.map(|c| c * region)), 0.95, de, dn) {
        last.cov = f.cov_en();
        last.heading_offset_sd_rad = f.cov[2][2].max(0.0).sqrt();
    }
}

/// The filter cannot leave its starting square: a note when the estimate is pressed
/// against an edge, since the tag is then probably outside it.
fn edge_note(last: &Estimate, prior: &Prior) -> Option<String> {
    let Prior::Grid { east_m, north_m, size_m } = *prior else { return None };
    let margin = (size_m / 2.0 - (last.east_m - east_m).abs()).min(size_m / 2.0 - (last.north_m - north_m).abs());
    (margin < 0.02 * size_m).then(|| {
        format!(
            "the estimate lies {margin:.0} m from the edge of the {size_m:.0} m starting square: the tag may be \
             outside it; move its centre (--center) or enlarge it (--grid-size)"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gps::TrackOptions;
    use crate::sim::survey::{SurveyScenario, simulate_survey};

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
