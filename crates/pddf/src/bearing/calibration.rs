//! Calibration of a real array: the switch phase and the mounting offset.
//!
//! Real hardware starts switching at an unknown sample (`switch_offset_samples`) and the
//! array is mounted at an unknown angle to the platform's forward axis. `pddf calibrate`
//! finds both from a recording with a known bearing:
//! 1. the switch offset within a dwell, blind and to the sample, from the phase steps
//!    between antennas ([`crate::channelize::find_switch_phase`]); the half-difference
//!    energy `Σ|h1 − h2|² / Σ|h1 + h2|²` at that offset is reported as a check;
//! 2. the whole-dwell slip (which reads as a multiple of 360°/M) and the remaining
//!    mounting offset, from the circular mean of `measured − known`.
//!
//! Applying it: the estimator uses the calibrated switch offset, and `bearing_offset_deg`
//! is added to every bearing (one sign everywhere: the file, its note and the message).
//! An array mounted θ clockwise of the forward axis reads bearings θ too small, so its
//! offset is `+θ`.

use crate::angle::wrap_360;
use crate::doa::BearingEstimate;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A calibration file (TOML).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Calibration {
    /// Switch offset to use instead of the metadata's, samples.
    pub switch_offset_samples: Option<u64>,
    /// Added to every bearing, degrees.
    pub bearing_offset_deg: f64,
    /// Where it came from (informational).
    pub note: String,
}

impl Calibration {
    /// Reads a calibration TOML file.
    pub fn load(path: &Path) -> Result<Calibration> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml(path, &bytes)
    }

    /// Reads a calibration held in memory; `path` names it in messages.
    pub fn from_toml(path: &Path, bytes: &[u8]) -> Result<Calibration> {
        let text = std::str::from_utf8(bytes)
            .map_err(|e| Error::format(path, format!("not UTF-8 text (byte {})", e.valid_up_to())))?;
        let c: Calibration = toml::from_str(text).map_err(|e| Error::format(path, e.to_string().trim_end()))?;
        if !(c.bearing_offset_deg.is_finite() && c.bearing_offset_deg.abs() <= 360.0) {
            return Err(Error::format(path, "bearing_offset_deg must be a number of degrees within ±360"));
        }
        if c.switch_offset_samples.is_some_and(|o| o > 1 << 40) {
            return Err(Error::format(path, "switch_offset_samples is beyond any rotation (at most 2^40)"));
        }
        Ok(c)
    }

    /// Writes it as TOML.
    pub fn save(&self, path: &Path) -> Result<()> {
        std::fs::write(path, self.to_toml()).map_err(|e| Error::io(path, e))
    }

    /// The TOML text of the file.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("TOML of plain values")
    }

    /// A bearing with the calibration applied.
    pub fn apply(&self, b: &BearingEstimate) -> BearingEstimate {
        BearingEstimate { bearing_deg: wrap_360(b.bearing_deg + self.bearing_offset_deg), ..*b }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_apply() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("cal.toml");
        let c = Calibration { switch_offset_samples: Some(42), bearing_offset_deg: -12.5, note: "x".into() };
        c.save(&p).unwrap();
        assert_eq!(Calibration::load(&p).unwrap(), c);
        let b = BearingEstimate {
            timestamp_us: 0,
            center_sample: 0.0,
            bearing_deg: 5.0,
            confidence: 1.0,
            sigma_deg: 1.0,
            snr_db_1khz: 0.0,
        };
        assert_eq!(c.apply(&b).bearing_deg, 352.5);
        std::fs::write(&p, "bearing_offset_deg = \"ten\"").unwrap();
        assert!(Calibration::load(&p).unwrap_err().to_string().contains("cal.toml"));
    }
}

/// Result of [`calibrate`], with what was measured.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationReport {
    /// The calibration found.
    pub calibration: Calibration,
    /// Half-difference energy ratio at the chosen offset (0 = perfectly aligned).
    pub misalignment: f64,
    /// Bearings used for the offset.
    pub bearings_used: usize,
    /// Circular spread (1-σ) of `measured − known` after calibration, degrees.
    pub spread_deg: f64,
}

/// Half-difference energy ratio `Σ|h1−h2|² / Σ|h1+h2|²` of `chunk` for a switch offset.
fn misalignment(rec: &crate::iq::Recording, chunk: &crate::iq::IqChunk, offset: u64) -> Result<f64> {
    let mut a = rec.array.clone();
    a.switch_offset_samples = offset;
    let mut di = crate::channelize::DwellIntegrator::new(&a, rec.sample_rate_hz, rec.tag_offset_hz(), 0)?;
    let mut out = Vec::new();
    di.process(chunk, &mut out);
    let (mut d, mut s) = (0.0, 0.0);
    for x in &out {
        d += (x.h1 - x.h2).norm_sqr();
        s += x.z().norm_sqr();
    }
    Ok(if s > 0.0 { d / s } else { f64::INFINITY })
}

/// Finds the switch offset and mounting offset from a recording whose true bearing is
/// `known_deg` throughout (see the module docs). Reads at most `max_samples` samples.
pub fn calibrate(
    rec: &crate::iq::Recording,
    known_deg: f64,
    cfg: &crate::doa::CoherentConfig,
    max_samples: usize,
) -> Result<CalibrationReport> {
    use crate::doa::{BearingEstimator, CoherentEstimator};
    use crate::iq::{FileSource, IqChunk, IqSource};
    if !known_deg.is_finite() {
        return Err(Error::config("the known bearing must be a number of degrees"));
    }
    // One chunk of at most 2^26 samples (64 MiB of ci8): bounded whatever is asked.
    let want = max_samples.max(rec.array.rotation_samples() as usize * 8).min(1 << 26);
    let mut src = FileSource::open(rec)?.with_chunk_samples(want);
    let mut chunk = IqChunk::new(rec.datatype, src.clock());
    if !src.read_chunk(&mut chunk)? {
        return Err(Error::format(&rec.data_path, "no samples to calibrate from"));
    }
    let n = rec.array.dwell_samples;
    // The dwell starts, to the sample, from the phase steps between antennas.
    let sp = crate::channelize::find_switch_phase(&chunk, &rec.array, rec.sample_rate_hz, rec.tag_offset_hz())
        .ok_or_else(|| {
            Error::format(&rec.data_path, format!("fewer than two rotations of the switch ({} samples)", chunk.len()))
        })?;
    if sp.contrast < 1.5 {
        return Err(Error::format(
            &rec.data_path,
            format!(
                "the switching pattern is not visible (contrast {:.2}, needs 1.5): is the transmitter on, and at \
                 --tag-freq?",
                sp.contrast
            ),
        ));
    }
    let best = (misalignment(rec, &chunk, sp.offset_samples)?, sp.offset_samples % n);
    // Bearings with the aligned switching, then the slip and the mounting offset.
    let mut aligned = rec.clone();
    aligned.array.switch_offset_samples = best.1;
    let mut est = CoherentEstimator::new(&aligned, cfg)?;
    let mut out = Vec::new();
    est.process(&chunk, &mut out);
    est.finish(&mut out);
    let errs: Vec<f64> = out.iter().filter(|b| b.confidence >= 0.5).map(|b| b.bearing_deg - known_deg).collect();
    if errs.len() < 3 {
        return Err(Error::format(
            &rec.data_path,
            format!(
                "only {} confident bearings in the first {} samples: no usable signal to calibrate from",
                errs.len(),
                chunk.len()
            ),
        ));
    }
    let mean = crate::angle::circular_mean_deg(errs.iter().copied())
        .ok_or_else(|| Error::format(&rec.data_path, "bearing errors have no mean direction"))?;
    let m = rec.array.antennas as f64;
    let slip = (crate::angle::wrap_180(mean) / (360.0 / m)).round() as i64;
    let rot = rec.array.rotation_samples() as i64;
    let offset = (best.1 as i64 - slip * n as i64).rem_euclid(rot) as u64;
    let residual = crate::angle::wrap_180(mean - slip as f64 * 360.0 / m);
    let spread =
        (errs.iter().map(|e| crate::angle::wrap_180(e - mean).powi(2)).sum::<f64>() / errs.len() as f64).sqrt();
    Ok(CalibrationReport {
        calibration: Calibration {
            switch_offset_samples: Some(offset),
            bearing_offset_deg: -residual,
            note: format!(
                "from {} with known bearing {known_deg}°: {} bearings, slip {slip} dwell(s), bearing offset {:+.2}° \
                 (added to every bearing)",
                rec.data_path.display(),
                errs.len(),
                -residual
            ),
        },
        misalignment: best.0,
        bearings_used: errs.len(),
        spread_deg: spread,
    })
}
