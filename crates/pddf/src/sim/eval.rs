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
    ErrorStats::of_errors(pairs.into_iter().map(|(b, t)| diff_deg(b.bearing_deg, *t)).collect())
}

impl ErrorStats {
    /// The statistics of signed errors `e`, degrees (wrapped already).
    pub fn of_errors(mut e: Vec<f64>) -> ErrorStats {
        let n = e.len();
        if n == 0 {
            return ErrorStats {
                n,
                rms_deg: f64::NAN,
                median_abs_deg: f64::NAN,
                mean_deg: f64::NAN,
                within_10: f64::NAN,
            };
        }
        let rms = (e.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
        let mean = e.iter().sum::<f64>() / n as f64;
        let within = e.iter().filter(|x| x.abs() <= 10.0).count() as f64 / n as f64;
        e.iter_mut().for_each(|x| *x = x.abs());
        e.sort_by(f64::total_cmp);
        ErrorStats { n, rms_deg: rms, median_abs_deg: e[n / 2], mean_deg: mean, within_10: within }
    }
}

/// Measured error of the bearings whose confidence falls in one band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfidenceBand {
    /// Band `[lo, hi)` of confidence (the last band includes 1).
    pub lo: f64,
    /// Upper edge.
    pub hi: f64,
    /// Bearings in the band.
    pub n: usize,
    /// Their mean confidence: the predicted fraction within 10°.
    pub mean_confidence: f64,
    /// The measured fraction within 10°.
    pub within_10: f64,
    /// RMS error, degrees.
    pub rms_deg: f64,
    /// Median absolute error, degrees.
    pub median_abs_deg: f64,
}

/// `(estimate, truth)` pairs binned by confidence into `bands` equal bands of `[0, 1]`,
/// with the error measured in each: a confidence is honest when `within_10` matches
/// `mean_confidence` band by band.
pub fn confidence_bands<'a>(
    pairs: impl IntoIterator<Item = &'a (BearingEstimate, f64)>,
    bands: usize,
) -> Vec<ConfidenceBand> {
    let bands = bands.max(1);
    let mut bins: Vec<Vec<(f64, f64)>> = vec![Vec::new(); bands];
    for (b, t) in pairs {
        let k = ((b.confidence * bands as f64) as usize).min(bands - 1);
        bins[k].push((b.confidence, diff_deg(b.bearing_deg, *t)));
    }
    bins.into_iter()
        .enumerate()
        .map(|(k, v)| {
            let n = v.len();
            let nf = n.max(1) as f64;
            let mut abs: Vec<f64> = v.iter().map(|x| x.1.abs()).collect();
            abs.sort_by(f64::total_cmp);
            ConfidenceBand {
                lo: k as f64 / bands as f64,
                hi: (k + 1) as f64 / bands as f64,
                n,
                mean_confidence: v.iter().map(|x| x.0).sum::<f64>() / nf,
                within_10: abs.iter().filter(|e| **e <= 10.0).count() as f64 / nf,
                rms_deg: (v.iter().map(|x| x.1 * x.1).sum::<f64>() / nf).sqrt(),
                median_abs_deg: abs.get(n / 2).copied().unwrap_or(f64::NAN),
            }
        })
        .collect()
}

/// The Cramér–Rao bound (docs/reference.md) in degrees for `samples` samples of the scenario's
/// per-sample SNR: `σ = 1/√(S·γ·κ²)`.
pub fn crlb_deg(sc: &RecordingScenario, samples: f64) -> f64 {
    let kappa = sc.array().kappa(sc.tag_freq_hz);
    (1.0 / (samples * sc.snr_per_sample() * kappa * kappa)).sqrt().to_degrees()
}
