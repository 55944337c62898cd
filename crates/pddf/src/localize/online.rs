//! The localizer for inputs that are still growing (`pddf locate --follow`).

use super::locate::{LocateConfig, filter_setup};
use super::model::Prior;
use super::observe::build_windows;
use super::{Estimate, NoiseModel, ParticleFilter};
use crate::bearing::BearingRecord;
use crate::gps::PoseTrack;

/// The localizer for inputs that are still growing (`pddf locate --follow`): bearings
/// are pooled into windows as soon as the track covers them and each window steps the
/// filter at once. There is no batch fit to learn the noise from, so a cautious fixed
/// model stands in ([`Online::NOISE`]: a 2° floor, tempering 0.3, 2 % outliers); the
/// rest is the filter [`locate`](super::locate::locate) would run ([`filter_setup`]).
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
                let prior = Prior::Grid { east_m: ce, north_m: cn, size_m: self.cfg.grid_size_m };
                let (fcfg, motion) = filter_setup(&self.cfg, prior);
                ParticleFilter::new(fcfg, Self::NOISE, motion)
            });
            out.push(pf.step(w));
        }
        out
    }
}
