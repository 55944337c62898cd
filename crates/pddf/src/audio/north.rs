//! The switcher's north pulse: its arrival times, below the sample grid.
//!
//! The pulse is short (tens of µs, under a sample at 48 kHz) and reaches the recorder
//! AC-coupled, a sharp bipolar transient on a slowly varying baseline. A first
//! difference takes the baseline out and leaves the transient's rising edge as the
//! largest positive step of each rotation. A pulse is a local maximum of that step above
//! 0.35 of the running peak step (the sampled step's height varies with where the pulse
//! falls between samples) and three times the mean absolute step (so a baseline with no
//! pulses yields none) (a peak hold that decays over about 50 ms, so the detector
//! follows the recorder's level), at least 0.4 of the current period after the previous
//! pulse. Its time is the parabolic vertex through the maximum and its two neighbours
//! (a fraction of a sample: one sample is 360°·f_r/Fs of bearing, 12° at 1.6 kHz and
//! 48 kHz). A constant offset of this time from the true switch instant is the unit's
//! north offset; the jitter is smoothed by the tone estimator's fit of a constant rate
//! over many pulses.

/// A streaming north-pulse detector.
#[derive(Debug, Clone)]
pub struct NorthDetector {
    /// The previous two input samples and first differences (for a maximum spanning blocks).
    prev_x: f32,
    d1: f32,
    d2: f32,
    /// Decaying peak hold of the first difference.
    peak: f32,
    /// Decaying mean of |difference|: a pulse stands well above it, a baseline does not.
    level: f32,
    decay: f32,
    /// Stream index of the next input sample.
    next: u64,
    last_tick: Option<f64>,
    /// Running period estimate, samples.
    period: Option<f64>,
    started: bool,
    settle: u64,
}

impl NorthDetector {
    /// A detector for a stream at `sample_rate_hz`.
    pub fn new(sample_rate_hz: f64) -> NorthDetector {
        let tau = 0.05 * sample_rate_hz;
        NorthDetector {
            prev_x: 0.0,
            d1: 0.0,
            d2: 0.0,
            peak: 0.0,
            level: 0.0,
            decay: (-1.0 / tau).exp() as f32,
            next: 0,
            last_tick: None,
            period: None,
            started: false,
            settle: (0.02 * sample_rate_hz) as u64,
        }
    }

    /// Forgets the stream (its levels, the pulses and period seen), keeping the rate's
    /// constants; the next sample is the stream's sample 0.
    pub fn reset(&mut self) {
        *self = NorthDetector { decay: self.decay, settle: self.settle, ..NorthDetector::new(1.0) };
    }

    /// The current period estimate, samples (`None` before two pulses).
    pub fn period_samples(&self) -> Option<f64> {
        self.period
    }

    /// Consumes the next block of the north channel (contiguous with the last), appending
    /// the stream positions (fractional samples) of the pulses found to `ticks`.
    pub fn process(&mut self, x: &[f32], ticks: &mut Vec<f64>) {
        for &v in x {
            let d = if self.started { v - self.prev_x } else { 0.0 };
            self.started = true;
            self.prev_x = v;
            self.peak = (self.peak * self.decay).max(d);
            self.level = self.level * self.decay + (1.0 - self.decay) * d.abs();
            // `d1` (at index next − 1) is a local maximum once `d` is known.
            let (dm, d0, dp) = (self.d2, self.d1, d);
            let at = self.next as f64 - 1.0;
            // The first 20 ms (two rotations of the slowest unit) only fill the peak hold: a
            // baseline step before the first pulse would pass as one.
            if self.next >= self.settle && d0 > 0.35 * self.peak && d0 > 3.0 * self.level && d0 >= dm && d0 > dp {
                let spacing_ok = match (self.last_tick, self.period) {
                    (Some(t), Some(p)) => at - t > 0.4 * p,
                    (Some(t), None) => at - t > 4.0,
                    _ => true,
                };
                if spacing_ok {
                    let den = dm - 2.0 * d0 + dp;
                    let frac = if den < 0.0 { (0.5 * (dm - dp) / den).clamp(-0.5, 0.5) } else { 0.0 };
                    let t = at + frac as f64;
                    if let Some(last) = self.last_tick {
                        let dt = t - last;
                        self.period = Some(match self.period {
                            // A missed pulse doubles the gap: only gaps near the period update it.
                            Some(p) if (dt - p).abs() < 0.2 * p => 0.9 * p + 0.1 * dt,
                            Some(p) => p,
                            None => dt,
                        });
                    }
                    self.last_tick = Some(t);
                    ticks.push(t);
                }
            }
            self.d2 = self.d1;
            self.d1 = d;
            self.next += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pulses 29.96 samples apart on a sagging baseline, one of them missing, in blocks
    /// of odd sizes: every pulse is found, to a fraction of a sample.
    #[test]
    fn finds_pulses_to_a_fraction_of_a_sample() {
        let period = 29.96;
        let n = 30_000usize;
        let mut x = vec![0f32; n];
        let mut truth = Vec::new();
        for k in 0..(n as f64 / period) as usize - 1 {
            let t = 1245.3 + k as f64 * period;
            if t + 8.0 >= n as f64 {
                break;
            }
            if k == 300 {
                continue;
            }
            truth.push(t);
            // A short pulse as a recorder's anti-alias filter leaves it (σ 0.7 samples).
            for (i, v) in x.iter_mut().enumerate().skip(t as usize).take(6) {
                let u = i as f64 - t - 2.0;
                *v += (0.6 * (-(u * u) / 0.98).exp()) as f32;
            }
        }
        for (i, v) in x.iter_mut().enumerate() {
            *v += -0.3 + 0.001 * ((i % 30) as f32);
        }
        let mut det = NorthDetector::new(48_000.0);
        let mut ticks = Vec::new();
        for block in x.chunks(777) {
            det.process(block, &mut ticks);
        }
        let extra: Vec<&f64> = ticks.iter().filter(|t| !truth.iter().any(|u| (*t - u).abs() < 3.0)).collect();
        assert_eq!(ticks.len(), truth.len(), "extra {extra:?}");
        // A constant offset is the unit's north offset: the jitter is what counts.
        let off: Vec<f64> = ticks.iter().zip(&truth).map(|(a, b)| a - b).collect();
        let m = off.iter().sum::<f64>() / off.len() as f64;
        let worst = off.iter().map(|o| (o - m).abs()).fold(0.0, f64::max);
        // Each pulse to a quarter sample; its bias with where it falls between samples
        // averages out over the 64 pulses of a bearing window (the rate is not a whole
        // number of samples).
        assert!(worst < 0.25, "offset {m}, worst {worst}");
        let means: Vec<f64> = off.chunks(64).filter(|c| c.len() == 64).map(|c| c.iter().sum::<f64>() / 64.0).collect();
        assert!(means.iter().all(|v| (v - m).abs() < 0.03), "{means:?}");
        assert!((det.period_samples().unwrap() - period).abs() < 0.05);
    }
}
