//! SigMF metadata and the parameters of a recording.
//!
//! A recording is `NAME.sigmf-meta` (JSON) + `NAME.sigmf-data` (samples), or a raw file
//! (`hackrf_transfer -r`, a GNU Radio file sink) whose parameters come from options. The
//! array and switching live in the global object under the `pddf:` namespace
//! (docs/reference.md, "File formats"). Options override the metadata.

use super::{Datatype, format_time_us, parse_start_time};
use crate::array::{ArrayConfig, radius_from_side, wavelength_m};
use crate::error::show;
use crate::{Error, Result};
use serde_json::{Map, Value, json};
use std::path::{Path, PathBuf};

/// Recording parameters, each possibly unknown; merged from metadata and options.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordingParams {
    /// Sample datatype.
    pub datatype: Option<Datatype>,
    /// Sample rate, Hz.
    pub sample_rate_hz: Option<f64>,
    /// Centre (tuned) frequency, Hz.
    pub center_freq_hz: Option<f64>,
    /// Tag (transmitter) frequency, Hz.
    pub tag_freq_hz: Option<f64>,
    /// UNIX time of the first sample, microseconds.
    pub start_us: Option<i64>,
    /// Number of antennas.
    pub antennas: Option<usize>,
    /// Samples per dwell.
    pub dwell_samples: Option<u64>,
    /// Array radius, metres.
    pub radius_m: Option<f64>,
    /// Switch offset, samples.
    pub switch_offset_samples: Option<u64>,
}

impl RecordingParams {
    /// `self` with every parameter that `over` knows replaced by `over`'s.
    pub fn merged(&self, over: &RecordingParams) -> RecordingParams {
        RecordingParams {
            datatype: over.datatype.or(self.datatype),
            sample_rate_hz: over.sample_rate_hz.or(self.sample_rate_hz),
            center_freq_hz: over.center_freq_hz.or(self.center_freq_hz),
            tag_freq_hz: over.tag_freq_hz.or(self.tag_freq_hz),
            start_us: over.start_us.or(self.start_us),
            antennas: over.antennas.or(self.antennas),
            dwell_samples: over.dwell_samples.or(self.dwell_samples),
            radius_m: over.radius_m.or(self.radius_m),
            switch_offset_samples: over.switch_offset_samples.or(self.switch_offset_samples),
        }
    }

    /// Reads the parameters from a SigMF metadata file.
    pub fn from_sigmf_meta(meta_path: &Path) -> Result<RecordingParams> {
        let bytes = std::fs::read(meta_path).map_err(|e| Error::io(meta_path, e))?;
        Self::from_sigmf_json(meta_path, &bytes)
    }

    /// Reads the parameters from SigMF metadata held in memory; `meta_path` names it.
    pub fn from_sigmf_json(meta_path: &Path, bytes: &[u8]) -> Result<RecordingParams> {
        let text = std::str::from_utf8(bytes).map_err(|e| {
            Error::format(meta_path, format!("not UTF-8 text (byte {}); SigMF metadata is JSON", e.valid_up_to()))
        })?;
        let v: Value = serde_json::from_str(text).map_err(|e| {
            Error::format(meta_path, format!("not valid JSON (line {}, column {}): {e}", e.line(), e.column()))
        })?;
        let global = v
            .get("global")
            .and_then(Value::as_object)
            .ok_or_else(|| Error::format(meta_path, "no \"global\" object"))?;
        let fmt = |m: String| Error::format(meta_path, m);
        let num = |obj: &Map<String, Value>, key: &str| -> Result<Option<f64>> {
            match obj.get(key) {
                None | Some(Value::Null) => Ok(None),
                Some(x) => x
                    .as_f64()
                    .filter(|f| f.is_finite())
                    .map(Some)
                    .ok_or_else(|| fmt(format!("\"{key}\" must be a number, found {x}"))),
            }
        };
        let uint = |obj: &Map<String, Value>, key: &str| -> Result<Option<u64>> {
            match num(obj, key)? {
                None => Ok(None),
                Some(f) if f >= 0.0 && f.fract() == 0.0 && f < 9.0e15 => Ok(Some(f as u64)),
                Some(f) => Err(fmt(format!("\"{key}\" must be a whole number from 0 to 9e15, found {}", show(f)))),
            }
        };
        let datatype = match global.get("core:datatype") {
            None => None,
            Some(Value::String(s)) => Some(Datatype::parse(s).map_err(|e| fmt(format!("core:datatype: {e}")))?),
            Some(x) => return Err(fmt(format!("\"core:datatype\" must be a string, found {x}"))),
        };
        let capture = v.get("captures").and_then(Value::as_array).and_then(|a| a.first()).and_then(Value::as_object);
        let (center_freq_hz, start_us) = match capture {
            Some(c) => {
                let f = num(c, "core:frequency")?;
                let t = match c.get("core:datetime") {
                    Some(Value::String(s)) => {
                        Some(parse_start_time(s).map_err(|e| fmt(format!("captures[0].core:datetime: {e}")))?)
                    }
                    None | Some(Value::Null) => None,
                    Some(x) => {
                        return Err(fmt(format!(
                            "captures[0].core:datetime must be an ISO 8601 string (2026-12-14T09:00:00Z), found {x}"
                        )));
                    }
                };
                (f, t)
            }
            None => (None, None),
        };
        Ok(RecordingParams {
            datatype,
            sample_rate_hz: num(global, "core:sample_rate")?,
            center_freq_hz,
            tag_freq_hz: num(global, "pddf:tag_frequency_hz")?,
            start_us,
            antennas: uint(global, "pddf:antennas")?.map(|a| a as usize),
            dwell_samples: uint(global, "pddf:dwell_samples")?,
            radius_m: num(global, "pddf:array_radius_m")?,
            switch_offset_samples: uint(global, "pddf:switch_offset_samples")?,
        })
    }

    /// Resolves to a complete [`Recording`]; `origin` names where the parameters came from
    /// for error messages. Defaults: 4 antennas, a square of side 0.22 λ, offset 0,
    /// start at the UNIX epoch.
    pub fn resolve(&self, data_path: PathBuf, origin: &str) -> Result<Recording> {
        let missing = |what: &str, key: &str, opt: &str| {
            Error::config(format!("{origin}: {what} is not known: no {key} in the metadata and no {opt} given"))
        };
        let datatype = self.datatype.ok_or_else(|| missing("the datatype", "core:datatype", "--datatype"))?;
        let fs = self.sample_rate_hz.ok_or_else(|| missing("the sample rate", "core:sample_rate", "--sample-rate"))?;
        if !(fs.is_finite() && (1e3..=1e9).contains(&fs)) {
            return Err(Error::config(format!("{origin}: sample rate must be 1 kS/s to 1 GS/s, got {}", show(fs))));
        }
        let fc = self
            .center_freq_hz
            .ok_or_else(|| missing("the centre frequency", "captures[0].core:frequency", "--center-freq"))?;
        let ft = self.tag_freq_hz.ok_or_else(|| missing("the tag frequency", "pddf:tag_frequency_hz", "--tag-freq"))?;
        for (what, f) in [("centre frequency", fc), ("tag frequency", ft)] {
            if !(f.is_finite() && (RADIO_HZ.0..=RADIO_HZ.1).contains(&f)) {
                return Err(Error::config(format!(
                    "{origin}: {what} {} Hz is outside the radio range 9 kHz–300 GHz{}",
                    show(f),
                    if f > 0.0 && f < 1e5 { " (in MHz? give Hz: 150.1e6)" } else { "" }
                )));
            }
        }
        if (ft - fc).abs() >= fs / 2.0 {
            return Err(Error::config(format!(
                "{origin}: tag frequency {:.0} Hz lies outside the captured band {:.0} ± {:.0} Hz",
                ft,
                fc,
                fs / 2.0
            )));
        }
        let dwell = self.dwell_samples.ok_or_else(|| missing("the dwell", "pddf:dwell_samples", "--dwell"))?;
        let antennas = self.antennas.unwrap_or(4);
        let radius_m = self.radius_m.unwrap_or_else(|| radius_from_side(4, 0.22 * wavelength_m(ft)));
        // The switch offset only matters modulo a rotation (and a huge one would overflow).
        let rotation = (antennas as u64).max(1).saturating_mul(dwell.max(1));
        let array = ArrayConfig {
            antennas,
            radius_m,
            dwell_samples: dwell,
            switch_offset_samples: self.switch_offset_samples.unwrap_or(0) % rotation,
        };
        array.validate().map_err(|e| Error::config(format!("{origin}: {e}")))?;
        Ok(Recording {
            data_path,
            datatype,
            sample_rate_hz: fs,
            center_freq_hz: fc,
            tag_freq_hz: ft,
            start_us: self.start_us.unwrap_or(0),
            array,
        })
    }
}

/// Lowest and highest radio frequencies accepted, Hz: 9 kHz (the bottom of the allocated
/// radio spectrum) to 300 GHz. A frequency meant in MHz but given as a bare number
/// (`150.1`) falls below it.
pub const RADIO_HZ: (f64, f64) = (9e3, 300e9);

/// A fully described recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The samples: a file, or `-` for standard input.
    pub data_path: PathBuf,
    /// Sample datatype.
    pub datatype: Datatype,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Centre frequency, Hz.
    pub center_freq_hz: f64,
    /// Tag frequency, Hz.
    pub tag_freq_hz: f64,
    /// UNIX time of sample 0, µs.
    pub start_us: i64,
    /// The array and switching.
    pub array: ArrayConfig,
}

impl Recording {
    /// Tag offset from the centre frequency, Hz.
    pub fn tag_offset_hz(&self) -> f64 {
        self.tag_freq_hz - self.center_freq_hz
    }

    /// Opens a recording given by path: a `.sigmf-meta`/`.sigmf-data` file or its base
    /// name, a raw file, or `-` (standard input). `over` overrides the metadata.
    pub fn open(path: &Path, over: &RecordingParams) -> Result<Recording> {
        if path == Path::new("-") {
            return over.resolve(path.to_path_buf(), "standard input");
        }
        if let Some((meta, data)) = sigmf_pair(path) {
            let params = RecordingParams::from_sigmf_meta(&meta)?.merged(over);
            if !data.exists() {
                return Err(Error::format(&meta, format!("its data file {} does not exist", data.display())));
            }
            let rec = params.resolve(data, &meta.display().to_string())?;
            return rec.check_length(&meta.display().to_string());
        }
        if !path.exists() {
            return Err(Error::format(path, "no such file"));
        }
        over.resolve(path.to_path_buf(), &format!("{} (raw)", path.display()))?
            .check_length(&path.display().to_string())
    }

    /// Refuses a file shorter than one rotation of the switch (`M·N` samples): no bearing
    /// can come of it, and a dwell that large is a metadata error, not a recording.
    fn check_length(self, origin: &str) -> Result<Recording> {
        let Ok(m) = std::fs::metadata(&self.data_path) else { return Ok(self) };
        if !m.is_file() {
            return Ok(self);
        }
        let samples = m.len() / self.datatype.bytes_per_sample() as u64;
        let rotation = self.array.rotation_samples();
        if samples > 0 && samples < rotation {
            return Err(Error::config(format!(
                "{origin}: one rotation of the switch ({} antennas × {} samples) is longer than the whole file \
                 ({samples} samples); check the dwell (pddf:dwell_samples or --dwell)",
                self.array.antennas, self.array.dwell_samples
            )));
        }
        Ok(self)
    }

    /// Writes the SigMF metadata of this recording to `meta_path`, with `extra` keys added
    /// to the global object.
    pub fn write_meta(&self, meta_path: &Path, description: &str, extra: Map<String, Value>) -> Result<()> {
        std::fs::write(meta_path, self.meta_json(description, extra)).map_err(|e| Error::io(meta_path, e))
    }

    /// The SigMF metadata of this recording as JSON text, with `extra` keys added to the
    /// global object.
    pub fn meta_json(&self, description: &str, extra: Map<String, Value>) -> String {
        let mut global = json!({
            "core:datatype": self.datatype.sigmf_name(),
            "core:sample_rate": self.sample_rate_hz,
            "core:version": "1.0.0",
            "core:description": description,
            "core:recorder": concat!("pddf ", env!("CARGO_PKG_VERSION")),
            "pddf:antennas": self.array.antennas,
            "pddf:dwell_samples": self.array.dwell_samples,
            "pddf:array_radius_m": self.array.radius_m,
            "pddf:tag_frequency_hz": self.tag_freq_hz,
            "pddf:switch_offset_samples": self.array.switch_offset_samples,
        });
        if let Value::Object(g) = &mut global {
            g.extend(extra);
        }
        let meta = json!({
            "global": global,
            "captures": [{
                "core:sample_start": 0,
                "core:frequency": self.center_freq_hz,
                "core:datetime": format_time_us(self.start_us),
            }],
            "annotations": [],
        });
        serde_json::to_string_pretty(&meta).expect("JSON of plain values") + "\n"
    }
}

/// `(meta, data)` paths when `path` names a SigMF recording (either file or the base).
pub fn sigmf_pair(path: &Path) -> Option<(PathBuf, PathBuf)> {
    let s = path.to_string_lossy();
    let base = s
        .strip_suffix(".sigmf-meta")
        .or_else(|| s.strip_suffix(".sigmf-data"))
        .or_else(|| s.strip_suffix(".sigmf"))
        .map(str::to_string)
        .or_else(|| {
            let m = format!("{s}.sigmf-meta");
            Path::new(&m).exists().then(|| s.to_string())
        })?;
    let meta = PathBuf::from(format!("{base}.sigmf-meta"));
    let data = PathBuf::from(format!("{base}.sigmf-data"));
    meta.exists().then_some((meta, data))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meta_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let rec = Recording {
            data_path: dir.path().join("a.sigmf-data"),
            datatype: Datatype::Ci8,
            sample_rate_hz: 2e6,
            center_freq_hz: 150.0e6,
            tag_freq_hz: 150.1e6,
            start_us: 1_765_702_800_000_000,
            array: ArrayConfig { antennas: 8, radius_m: 0.3, dwell_samples: 250, switch_offset_samples: 17 },
        };
        let meta = dir.path().join("a.sigmf-meta");
        rec.write_meta(&meta, "test", Map::new()).unwrap();
        std::fs::write(&rec.data_path, b"").unwrap();
        let back = Recording::open(&meta, &RecordingParams::default()).unwrap();
        assert_eq!(back, rec);
        // The base name works too, and options override.
        let over = RecordingParams { dwell_samples: Some(100), ..Default::default() };
        let b2 = Recording::open(&dir.path().join("a"), &over).unwrap();
        assert_eq!(b2.array.dwell_samples, 100);
    }

    #[test]
    fn bad_meta() {
        let dir = tempfile::tempdir().unwrap();
        let meta = dir.path().join("b.sigmf-meta");
        std::fs::write(dir.path().join("b.sigmf-data"), b"").unwrap();
        std::fs::write(&meta, "{ not json").unwrap();
        let e = Recording::open(&meta, &RecordingParams::default()).unwrap_err().to_string();
        assert!(e.contains("b.sigmf-meta") && e.contains("JSON"), "{e}");
        std::fs::write(&meta, r#"{"global":{"core:datatype":"cu8"}}"#).unwrap();
        let e = Recording::open(&meta, &RecordingParams::default()).unwrap_err().to_string();
        assert!(e.contains("cu8"), "{e}");
        std::fs::write(
            &meta,
            r#"{"global":{"core:datatype":"ci8","core:sample_rate":2e6,"pddf:tag_frequency_hz":1.5e8},
               "captures":[{"core:frequency":1.499e8}]}"#,
        )
        .unwrap();
        let e = Recording::open(&meta, &RecordingParams::default()).unwrap_err().to_string();
        assert!(e.contains("pddf:dwell_samples") && e.contains("--dwell"), "{e}");
    }
}
