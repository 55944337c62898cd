//! The switched array: geometry and switching schedule (docs/reference.md, "Conventions").
//!
//! `M` antennas on a circle of radius `R` metres, numbered clockwise seen from above,
//! antenna 0 on the forward axis, so antenna `k` sits at position angle
//! `β_k = 2πk/M` clockwise. Antenna `k = floor((n + switch_offset) / N) mod M` is
//! connected for sample `n`. For a plane wave from bearing `α` the carrier phase at
//! antenna `k` leads by `κ·cos(α − β_k)` with `κ = 2πR/λ`.

use crate::{Error, Result};
use std::f64::consts::TAU;

/// Speed of light, m/s.
pub const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;

/// The longest dwell accepted, samples: half a second per antenna at 2 MS/s. The
/// estimators' filters and buffers grow with the dwell, so this bounds their memory
/// whatever a file's metadata says.
pub const MAX_DWELL_SAMPLES: u64 = 1_000_000;

/// The array and its switching, everything an estimator needs to know about the hardware.
#[derive(Debug, Clone, PartialEq)]
pub struct ArrayConfig {
    /// Number of antennas `M` (3 ≤ M ≤ 16).
    pub antennas: usize,
    /// Radius of the antenna circle, metres.
    pub radius_m: f64,
    /// Samples per antenna dwell `N`.
    pub dwell_samples: u64,
    /// Switch offset in samples (see the module docs).
    pub switch_offset_samples: u64,
}

impl ArrayConfig {
    /// Checks the configuration.
    ///
    /// Ranges: 3–16 antennas, a radius in (0, 100] m, a dwell of 4 to
    /// [`MAX_DWELL_SAMPLES`] samples.
    pub fn validate(&self) -> Result<()> {
        if !(3..=16).contains(&self.antennas) {
            return Err(Error::config(format!("antennas must be between 3 and 16, got {}", self.antennas)));
        }
        if !(self.radius_m.is_finite() && self.radius_m > 0.0) {
            return Err(Error::config(format!(
                "array radius must be a positive number of metres, got {}",
                self.radius_m
            )));
        }
        if !(4..=MAX_DWELL_SAMPLES).contains(&self.dwell_samples) {
            return Err(Error::config(format!(
                "dwell must be 4 to {MAX_DWELL_SAMPLES} samples, got {}",
                self.dwell_samples
            )));
        }
        if self.radius_m > 100.0 {
            return Err(Error::config(format!(
                "array radius must be at most 100 m, got {}",
                crate::error::show(self.radius_m)
            )));
        }
        Ok(())
    }

    /// Samples per full rotation, `M·N`.
    pub fn rotation_samples(&self) -> u64 {
        self.antennas as u64 * self.dwell_samples
    }

    /// Rotation frequency `f_r = Fs / (M·N)`, Hz.
    pub fn rotation_hz(&self, sample_rate_hz: f64) -> f64 {
        sample_rate_hz / self.rotation_samples() as f64
    }

    /// Position angle `β_k` of antenna `k`, radians clockwise from the forward axis.
    pub fn antenna_angle(&self, k: usize) -> f64 {
        TAU * k as f64 / self.antennas as f64
    }

    /// The phase-pattern amplitude `κ = 2πR/λ` (radians) at `freq_hz`.
    pub fn kappa(&self, freq_hz: f64) -> f64 {
        TAU * self.radius_m * freq_hz / SPEED_OF_LIGHT_M_S
    }

    /// Index of the dwell that holds sample `n`: `floor((n + offset)/N)`.
    pub fn dwell_of(&self, n: u64) -> u64 {
        (n + self.switch_offset_samples) / self.dwell_samples
    }

    /// First sample of dwell `d` (may be negative for the partial first dwell).
    pub fn dwell_start(&self, d: u64) -> i64 {
        (d * self.dwell_samples) as i64 - self.switch_offset_samples as i64
    }

    /// Antenna connected during dwell `d`.
    pub fn antenna_of_dwell(&self, d: u64) -> usize {
        (d % self.antennas as u64) as usize
    }
}

/// Radius of a regular `M`-gon array whose neighbouring antennas are `side_m` apart.
pub fn radius_from_side(antennas: usize, side_m: f64) -> f64 {
    side_m / (2.0 * (std::f64::consts::PI / antennas as f64).sin())
}

/// Wavelength, metres, at `freq_hz`.
pub fn wavelength_m(freq_hz: f64) -> f64 {
    SPEED_OF_LIGHT_M_S / freq_hz
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_side_to_radius() {
        // docs/reference.md: R = side/√2 for the square.
        let r = radius_from_side(4, 0.44);
        assert!((r - 0.44 / 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn switching_schedule() {
        let a = ArrayConfig { antennas: 4, radius_m: 0.3, dwell_samples: 10, switch_offset_samples: 3 };
        assert_eq!(a.dwell_of(0), 0);
        assert_eq!(a.dwell_of(6), 0);
        assert_eq!(a.dwell_of(7), 1);
        assert_eq!(a.dwell_start(1), 7);
        assert_eq!(a.antenna_of_dwell(5), 1);
        assert!(a.validate().is_ok());
        assert!(ArrayConfig { antennas: 2, ..a.clone() }.validate().is_err());
        assert!(ArrayConfig { radius_m: f64::NAN, ..a }.validate().is_err());
    }
}
