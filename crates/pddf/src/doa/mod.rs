//! Bearing estimators: from the IQ stream to bearings with a confidence.
//!
//! Two real alternatives behind one trait, [`BearingEstimator`]:
//! - [`coherent::CoherentEstimator`] (the default): per-dwell matched filter, carrier
//!   tracked across rotations, maximum-likelihood fit of the array's phase pattern;
//!   reaches the Cramér–Rao bound and works far below the FM threshold.
//! - [`doppler::DopplerEstimator`]: the paper's GNU Radio chain (FIR decimator, FM
//!   demodulator, band-pass at `f_r`, DFT at `f_r` against an index-derived reference).
//!
//! Both report the predicted error of every bearing and map it to a confidence
//! ([`confidence`]).

pub mod coherent;
pub mod confidence;
pub mod doppler;

pub use coherent::{CoherentConfig, CoherentEstimator};
pub use doppler::{DopplerConfig, DopplerEstimator};

use crate::iq::IqChunk;

/// One bearing as an estimator makes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BearingEstimate {
    /// UNIX time of the centre of the samples used, µs.
    pub timestamp_us: i64,
    /// Stream position (samples) of that centre.
    pub center_sample: f64,
    /// Bearing, degrees in `[0, 360)`, clockwise from the array's forward axis.
    pub bearing_deg: f64,
    /// Confidence in `[0, 1]` (see [`confidence`]).
    pub confidence: f64,
    /// Predicted 1-σ error, degrees (capped at 180).
    pub sigma_deg: f64,
    /// Estimated SNR of the tag in a 1 kHz band, dB (−99 when nothing is seen).
    pub snr_db_1khz: f64,
}

/// A streaming bearing estimator.
pub trait BearingEstimator {
    /// Consumes a chunk (chunks must be contiguous), appending every bearing completed.
    fn process(&mut self, chunk: &IqChunk, out: &mut Vec<BearingEstimate>);
    /// At the end of the stream: appends the bearings still waiting for look-ahead.
    fn finish(&mut self, out: &mut Vec<BearingEstimate>);
    /// Bearings per second this estimator produces.
    fn rate_hz(&self) -> f64;
    /// Notes about the configuration worth telling the user (e.g. DC removal off).
    fn notes(&self) -> Vec<String>;
}

/// The estimators by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// [`CoherentEstimator`] (the default).
    Coherent,
    /// [`DopplerEstimator`], the paper's chain.
    Doppler,
}

/// What either estimator is asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorOptions {
    /// Bearings per second.
    pub rate_hz: f64,
    /// Integration per bearing, s (default: one bearing's interval).
    pub integration_s: Option<f64>,
    /// Samples left out after each switch (coherent only; default from the sample rate).
    pub guard_samples: Option<u64>,
}

/// The estimator `method` for recording `rec`.
pub fn estimator(
    rec: &crate::iq::Recording,
    method: Method,
    o: &EstimatorOptions,
) -> crate::Result<Box<dyn BearingEstimator>> {
    Ok(match method {
        Method::Coherent => {
            let cfg = CoherentConfig {
                rate_hz: o.rate_hz,
                integration_s: o.integration_s,
                guard_samples: o.guard_samples,
                ..Default::default()
            };
            Box::new(CoherentEstimator::new(rec, &cfg)?)
        }
        Method::Doppler => {
            let cfg = DopplerConfig { rate_hz: o.rate_hz, integration_s: o.integration_s, ..Default::default() };
            Box::new(DopplerEstimator::new(rec, &cfg)?)
        }
    })
}
