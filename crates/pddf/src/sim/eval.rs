//! Running estimators on simulated recordings and scoring them against truth.

use super::recording::{RecordingGenerator, RecordingScenario};
use crate::Result;
use crate::angle::diff_deg;
use crate::doa::{BearingEstimate, BearingEstimator};
use crate::iq::{IqChunk, StreamClock};

/// Every bearing of `est` on the scenario's samples, generated in memory in chunks of
/// `chunk` samples, with the true bearing at its timestamp.
pub fn run_on_scenario(
    sc: &RecordingScenario,
    est: &mut dyn BearingEstimator,
    chunk: usize,
) -> Result<Vec<(BearingEstimate, f64)>> {
    let mut g = RecordingGenerator::new(sc)?;
    let clock = StreamClock { start_us: sc.start_us, sample_rate_hz: sc.sample_rate_hz };
    let mut c = IqChunk::new(sc.datatype, clock);
    let mut out = Vec::new();
    let mut first = 0u64;
    while g.remaining() > 0 {
        let n = g.fill(&mut c.data, chunk.max(1));
        c.first_sample = first;
        first += n as u64;
        est.process(&c, &mut out);
    }
    est.finish(&mut out);
    Ok(out
        .into_iter()
        .map(|b| {
            let t = b.center_sample / sc.sample_rate_hz;
            (b, sc.bearing.bearing_at(t))
        })
        .collect())
}

/// Summary statistics of bearing errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorStats {
    /// Number of bearings.
    pub n: usize,
    /// RMS error, degrees.
    pub rms_deg: f64,
    /// Median absolute error, degrees.
    pub median_abs_deg: f64,
    /// Mean signed error (circular-difference mean), degrees.
    pub mean_deg: f64,
    /// Fraction within 10°.
    pub within_10: f64,
}

/// Error statistics of `(estimate, truth)` pairs.
pub fn error_stats<'a>(pairs: impl IntoIterator<Item = &'a (BearingEstimate, f64)>) -> ErrorStats {
    let mut e: Vec<f64> = pairs.into_iter().map(|(b, t)| diff_deg(b.bearing_deg, *t)).collect();
    let n = e.len();
    if n == 0 {
        return ErrorStats { n, rms_deg: f64::NAN, median_abs_deg: f64::NAN, mean_deg: f64::NAN, within_10: f64::NAN };
    }
    let rms = (e.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
    let mean = e.iter().sum::<f64>() / n as f64;
    let within = e.iter().filter(|x| x.abs() <= 10.0).count() as f64 / n as f64;
    e.iter_mut().for_each(|x| *x = x.abs());
    e.sort_by(f64::total_cmp);
    ErrorStats { n, rms_deg: rms, median_abs_deg: e[n / 2], mean_deg: mean, within_10: within }
}

/// The Cramér–Rao bound (DESIGN.md) in degrees for `samples` samples of the scenario's
/// per-sample SNR: `σ = 1/√(S·γ·κ²)`.
pub fn crlb_deg(sc: &RecordingScenario, samples: f64) -> f64 {
    let kappa = sc.array().kappa(sc.tag_freq_hz);
    (1.0 / (samples * sc.snr_per_sample() * kappa * kappa)).sqrt().to_degrees()
}
