//! Pulsed tags: the pulses found in the bearing stream, each with one bearing.
//!
//! A VHF collar sends a 10–30 ms pulse about once a second. The estimators already give
//! the rows between pulses a confidence near 0 (no tag SNR), so a pulse is a run of at
//! least `min_bearings` consecutive rows with confidence ≥ `threshold` and no gap longer
//! than `max_gap_s` between them. Its bearing is the inverse-variance-weighted circular
//! mean of its rows (the rows of the coherent estimator use disjoint samples, so their
//! information adds: `σ = 1/√Σσᵢ⁻²`); its SNR is the mean linear SNR of its rows; its
//! start and end are the first and last row's centre ∓ half the row spacing. The period
//! is the median of the last eight start-to-start intervals.
//!
//! False alarms: a noise row reaches 0.5 with probability well under 5 % (the confidence
//! contract), and two in a row are needed; `tests/pulses.rs` measures the rate on a
//! recording with no tag.

use crate::doa::BearingEstimate;

/// The pulses CSV header (`pddf bearings --pulses FILE`).
pub const PULSES_HEADER: &str = "start_us,end_us,width_ms,snr_db_1khz,bearing_deg,sigma_deg,bearings,period_ms";

/// One detected pulse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseRecord {
    /// Start, UNIX µs.
    pub start_us: i64,
    /// End, UNIX µs.
    pub end_us: i64,
    /// Mean SNR of the pulse's rows in a 1 kHz band, dB.
    pub snr_db_1khz: f64,
    /// The pulse's bearing, degrees in `[0, 360)`.
    pub bearing_deg: f64,
    /// Its predicted 1-σ error, degrees.
    pub sigma_deg: f64,
    /// Rows in the pulse.
    pub bearings: u32,
    /// The tag's period so far (median of recent intervals), s.
    pub period_s: Option<f64>,
}

impl PulseRecord {
    /// Width, s.
    pub fn width_s(&self) -> f64 {
        (self.end_us - self.start_us) as f64 * 1e-6
    }

    /// The CSV row (without newline).
    pub fn csv_row(&self) -> String {
        format!(
            "{},{},{:.2},{:.2},{:.3},{:.3},{},{}",
            self.start_us,
            self.end_us,
            self.width_s() * 1e3,
            self.snr_db_1khz,
            self.bearing_deg,
            self.sigma_deg,
            self.bearings,
            self.period_s.map(|p| format!("{:.1}", p * 1e3)).unwrap_or_default()
        )
    }
}

/// Settings of the detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseOptions {
    /// Confidence a row needs to belong to a pulse.
    pub threshold: f64,
    /// Rows a pulse needs.
    pub min_bearings: u32,
    /// Longest gap between rows of one pulse, s.
    pub max_gap_s: f64,
}

impl Default for PulseOptions {
    fn default() -> Self {
        PulseOptions { threshold: 0.5, min_bearings: 2, max_gap_s: 0.008 }
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    first_us: i64,
    last_us: i64,
    sw: f64,
    ss: f64,
    sc: f64,
    snr_lin: f64,
    n: u32,
}

/// Streaming pulse detector: feed it every bearing row in time order.
#[derive(Debug, Clone, Default)]
pub struct PulseDetector {
    opts: PulseOptions,
    cur: Option<Acc>,
    spacing_us: f64,
    last_row_us: Option<i64>,
    starts: Vec<i64>,
}

impl PulseDetector {
    /// A detector with `opts`.
    pub fn new(opts: PulseOptions) -> Self {
        PulseDetector { opts, ..Default::default() }
    }

    /// Forgets the pulses seen (their spacing, the pulse open), keeping the options.
    pub fn reset(&mut self) {
        *self = PulseDetector::new(self.opts);
    }

    /// Takes one row; appends a pulse to `out` when one has just ended.
    pub fn process(&mut self, b: &BearingEstimate, out: &mut Vec<PulseRecord>) {
        if let Some(prev) = self.last_row_us {
            let d = (b.timestamp_us - prev) as f64;
            if d > 0.0 {
                // The row spacing, tracked slowly (it is fixed by the estimator's hop).
                self.spacing_us = if self.spacing_us == 0.0 { d } else { 0.9 * self.spacing_us + 0.1 * d.min(1e6) };
            }
        }
        self.last_row_us = Some(b.timestamp_us);
        let gap_us = (self.opts.max_gap_s * 1e6) as i64;
        if let Some(c) = &self.cur
            && b.timestamp_us - c.last_us > gap_us
        {
            self.close(out);
        }
        let good = b.confidence >= self.opts.threshold && b.sigma_deg.is_finite() && b.sigma_deg > 0.0;
        if !good {
            self.close(out);
            return;
        }
        let w = 1.0 / b.sigma_deg.to_radians().powi(2);
        let (s, c) = b.bearing_deg.to_radians().sin_cos();
        let acc = self.cur.get_or_insert(Acc { first_us: b.timestamp_us, ..Default::default() });
        acc.last_us = b.timestamp_us;
        acc.sw += w;
        acc.ss += w * s;
        acc.sc += w * c;
        acc.snr_lin += 10f64.powf(b.snr_db_1khz / 10.0);
        acc.n += 1;
    }

    /// At the end of the stream: the pulse still open, if any.
    pub fn finish(&mut self, out: &mut Vec<PulseRecord>) {
        self.close(out);
    }

    fn close(&mut self, out: &mut Vec<PulseRecord>) {
        let Some(a) = self.cur.take() else { return };
        if a.n < self.opts.min_bearings {
            return;
        }
        let half = (self.spacing_us / 2.0).round() as i64;
        let start_us = a.first_us - half;
        self.starts.push(start_us);
        if self.starts.len() > 9 {
            self.starts.remove(0);
        }
        let mut iv: Vec<f64> = self.starts.windows(2).map(|w| (w[1] - w[0]) as f64 * 1e-6).collect();
        iv.sort_by(f64::total_cmp);
        out.push(PulseRecord {
            start_us,
            end_us: a.last_us + half,
            snr_db_1khz: 10.0 * (a.snr_lin / a.n as f64).log10(),
            bearing_deg: crate::angle::wrap_360(a.ss.atan2(a.sc).to_degrees()),
            sigma_deg: (1.0 / a.sw.sqrt()).to_degrees(),
            bearings: a.n,
            period_s: iv.get(iv.len() / 2).copied(),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t_ms: i64, deg: f64, conf: f64) -> BearingEstimate {
        BearingEstimate {
            timestamp_us: t_ms * 1000,
            center_sample: 0.0,
            bearing_deg: deg,
            confidence: conf,
            sigma_deg: if conf >= 0.5 { 5.0 } else { 90.0 },
            snr_db_1khz: if conf >= 0.5 { 15.0 } else { -99.0 },
        }
    }

    #[test]
    fn runs_of_confident_rows_become_pulses() {
        let mut d = PulseDetector::new(PulseOptions::default());
        let mut out = Vec::new();
        for k in 0..3000i64 {
            let t = k * 3; // a row every 3 ms
            let in_pulse = (t % 1100) < 20;
            // Bearings straddling 0°: 358, 2, 358, … must average to 0, not 180.
            let deg = if k % 2 == 0 { 358.0 } else { 2.0 };
            d.process(&row(t, deg, if in_pulse { 0.9 } else { 0.05 }), &mut out);
        }
        d.finish(&mut out);
        assert_eq!(out.len(), 9, "{out:?}");
        for p in &out {
            assert!(p.bearings >= 6 && p.bearings <= 7, "{p:?}");
            assert!(crate::angle::diff_deg(p.bearing_deg, 0.0).abs() < 0.5, "{p:?}");
            assert!((p.sigma_deg - 5.0 / (p.bearings as f64).sqrt()).abs() < 1e-9);
            assert!((p.width_s() - 0.003 * p.bearings as f64).abs() < 1e-3, "{p:?}");
        }
        assert!((out[8].period_s.unwrap() - 1.1).abs() < 0.004, "{:?}", out[8].period_s);
        // A lone confident row is no pulse.
        let mut lone = Vec::new();
        let mut d = PulseDetector::new(PulseOptions::default());
        d.process(&row(0, 10.0, 0.05), &mut lone);
        d.process(&row(3, 10.0, 0.9), &mut lone);
        d.process(&row(6, 10.0, 0.05), &mut lone);
        d.finish(&mut lone);
        assert!(lone.is_empty());
    }
}
