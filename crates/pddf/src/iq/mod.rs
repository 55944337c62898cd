//! IQ sources: recordings and streams as chunks of interleaved complex samples.
//!
//! A source yields [`IqChunk`]s of a bounded size; each carries the index of its first
//! sample and the stream's [`StreamClock`] (start time, sample rate), so any later stage
//! can stamp events from it. Samples stay in their native type (`ci8`, `ci16_le`,
//! `cf32_le`) so kernels can read the HackRF's int8 directly; [`IqData::scale`] gives the
//! factor to full scale 1.0.

pub mod fake;
#[cfg(feature = "hackrf")]
pub mod hackrf;
pub mod readahead;
pub mod reader;
pub mod sigmf;

pub use readahead::ReadAhead;
pub use reader::FileSource;
pub use sigmf::{Recording, RecordingParams};

use crate::{Error, Result};

/// Sample datatypes, named as SigMF names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Datatype {
    /// Interleaved signed 8-bit I/Q (the HackRF's native format, `hackrf_transfer -r`).
    #[serde(rename = "ci8")]
    Ci8,
    /// Interleaved signed 16-bit little-endian I/Q.
    #[serde(rename = "ci16_le")]
    Ci16Le,
    /// Interleaved 32-bit float little-endian I/Q (GNU Radio's file sink).
    #[serde(rename = "cf32_le")]
    Cf32Le,
}

impl Datatype {
    /// Parses a SigMF datatype name; `cs8`, `cs16`, `cf32` (the `hackrf_transfer` / `sox`
    /// names), `i8`, `ci8_le` and `cf32` are accepted too.
    pub fn parse(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "ci8" | "ci8_le" | "cs8" | "i8" | "int8" => Ok(Datatype::Ci8),
            "ci16_le" | "ci16" | "cs16" | "cs16_le" | "i16" | "int16" => Ok(Datatype::Ci16Le),
            "cf32_le" | "cf32" | "fc32" | "complex64" | "gr_complex" => Ok(Datatype::Cf32Le),
            other => Err(Error::config(format!(
                "unknown datatype '{other}': expected ci8 (cs8), ci16_le (cs16) or cf32_le (cf32)"
            ))),
        }
    }

    /// The SigMF name.
    pub fn sigmf_name(self) -> &'static str {
        match self {
            Datatype::Ci8 => "ci8",
            Datatype::Ci16Le => "ci16_le",
            Datatype::Cf32Le => "cf32_le",
        }
    }

    /// Bytes per complex sample.
    pub fn bytes_per_sample(self) -> usize {
        match self {
            Datatype::Ci8 => 2,
            Datatype::Ci16Le => 4,
            Datatype::Cf32Le => 8,
        }
    }
}

/// The time base of a stream: sample `n` is at `start_us + n / sample_rate_hz` seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamClock {
    /// UNIX time of sample 0, integer microseconds.
    pub start_us: i64,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
}

impl StreamClock {
    /// UNIX time in microseconds of a (fractional) sample position.
    pub fn time_us(&self, sample: f64) -> i64 {
        self.start_us + (sample * 1e6 / self.sample_rate_hz).round() as i64
    }
}

/// Interleaved I/Q in the recording's own type.
#[derive(Debug, Clone)]
pub enum IqData {
    /// `ci8`.
    Ci8(Vec<i8>),
    /// `ci16_le`.
    Ci16(Vec<i16>),
    /// `cf32_le`.
    Cf32(Vec<f32>),
}

impl IqData {
    /// An empty buffer of a datatype.
    pub fn new(datatype: Datatype) -> Self {
        match datatype {
            Datatype::Ci8 => IqData::Ci8(Vec::new()),
            Datatype::Ci16Le => IqData::Ci16(Vec::new()),
            Datatype::Cf32Le => IqData::Cf32(Vec::new()),
        }
    }

    /// Number of complex samples held.
    pub fn len_samples(&self) -> usize {
        match self {
            IqData::Ci8(v) => v.len() / 2,
            IqData::Ci16(v) => v.len() / 2,
            IqData::Cf32(v) => v.len() / 2,
        }
    }

    /// True when no sample is held.
    pub fn is_empty(&self) -> bool {
        self.len_samples() == 0
    }

    /// Factor that maps the stored integers to full scale 1.0.
    pub fn scale(&self) -> f32 {
        match self {
            IqData::Ci8(_) => 1.0 / 128.0,
            IqData::Ci16(_) => 1.0 / 32768.0,
            IqData::Cf32(_) => 1.0,
        }
    }

    /// Sample `i` as a (re, im) pair at full scale 1.0 (slow path, for tests and tools).
    pub fn get(&self, i: usize) -> (f32, f32) {
        let s = self.scale();
        match self {
            IqData::Ci8(v) => (v[2 * i] as f32 * s, v[2 * i + 1] as f32 * s),
            IqData::Ci16(v) => (v[2 * i] as f32 * s, v[2 * i + 1] as f32 * s),
            IqData::Cf32(v) => (v[2 * i], v[2 * i + 1]),
        }
    }

    /// A copy of samples `range` (in complex samples).
    pub fn slice(&self, start: usize, end: usize) -> IqData {
        match self {
            IqData::Ci8(v) => IqData::Ci8(v[2 * start..2 * end].to_vec()),
            IqData::Ci16(v) => IqData::Ci16(v[2 * start..2 * end].to_vec()),
            IqData::Cf32(v) => IqData::Cf32(v[2 * start..2 * end].to_vec()),
        }
    }
}

/// A piece of a stream.
#[derive(Debug, Clone)]
pub struct IqChunk {
    /// Index of the first sample in the stream.
    pub first_sample: u64,
    /// The stream's clock.
    pub clock: StreamClock,
    /// The samples.
    pub data: IqData,
    /// Sample ranges `[start, end)` (stream indices) that held NaN or infinite values and
    /// were replaced by zeros; estimators drop any bearing that overlaps one.
    pub flagged: Vec<(u64, u64)>,
}

impl IqChunk {
    /// An empty chunk for a stream.
    pub fn new(datatype: Datatype, clock: StreamClock) -> Self {
        IqChunk { first_sample: 0, clock, data: IqData::new(datatype), flagged: Vec::new() }
    }

    /// Number of samples in the chunk.
    pub fn len(&self) -> usize {
        self.data.len_samples()
    }

    /// True when the chunk holds no sample.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Splits into the first `n` samples and the rest (for chunking tests).
    pub fn split(&self, n: usize) -> (IqChunk, IqChunk) {
        let n = n.min(self.len());
        let cut = self.first_sample + n as u64;
        let mk = |start: usize, end: usize, first: u64| IqChunk {
            first_sample: first,
            clock: self.clock,
            data: self.data.slice(start, end),
            flagged: self
                .flagged
                .iter()
                .filter(|(a, b)| *b > first && *a < first + (end - start) as u64)
                .copied()
                .collect(),
        };
        (mk(0, n, self.first_sample), mk(n, self.len(), cut))
    }
}

/// A source of IQ chunks: a file, standard input, or (with the `hackrf` feature) a device.
pub trait IqSource {
    /// The stream's clock.
    fn clock(&self) -> StreamClock;
    /// Fills `chunk` with the next samples; `Ok(false)` at the end of the stream.
    fn read_chunk(&mut self, chunk: &mut IqChunk) -> Result<bool>;
    /// Warnings gathered since the last call (truncation, non-finite samples).
    fn take_warnings(&mut self) -> Vec<String>;
    /// What a stage found that is worth telling but is no fault (a switch phase found),
    /// since the last call.
    fn take_notes(&mut self) -> Vec<String> {
        Vec::new()
    }
    /// Bytes read so far and the total, when known.
    fn progress(&self) -> (u64, Option<u64>);
}

/// Earliest and latest times accepted anywhere, UNIX µs: 1970-01-01 to 2200-01-01.
pub const TIME_RANGE_US: (i64, i64) = (0, 7_258_118_400_000_000);

/// Parses a start time: ISO 8601 / RFC 3339 UTC (`2026-12-14T09:00:00.5Z`) or UNIX
/// seconds (`1765702800.25`), between 1970 and 2200. Returns UNIX microseconds.
pub fn parse_start_time(s: &str) -> Result<i64> {
    let t = s.trim();
    let us = if let Ok(secs) = t.parse::<f64>() {
        if !secs.is_finite() || !(0.0..=TIME_RANGE_US.1 as f64 / 1e6).contains(&secs) {
            return Err(Error::config(format!(
                "start time {t} s is outside 1970–2200 (give UNIX seconds, e.g. 1765702800, or ISO 8601 UTC)"
            )));
        }
        (secs * 1e6).round() as i64
    } else if let Ok(dt) = chrono::DateTime::parse_from_rfc3339(t) {
        dt.timestamp_micros()
    } else if let Ok(dt) = chrono::NaiveDateTime::parse_from_str(t, "%Y-%m-%dT%H:%M:%S%.f") {
        dt.and_utc().timestamp_micros()
    } else {
        return Err(Error::config(format!(
            "cannot read start time '{t}': give ISO 8601 UTC (2026-12-14T09:00:00Z) or UNIX seconds"
        )));
    };
    if !(TIME_RANGE_US.0..=TIME_RANGE_US.1).contains(&us) {
        return Err(Error::config(format!("start time '{t}' is outside 1970–2200")));
    }
    Ok(us)
}

/// Reads a CSV's time field (`timestamp_us`, wherever it is read): integer UNIX
/// microseconds (`1765702800250000`), or an ISO 8601 time, RFC 3339 with its zone
/// (`2026-12-14T09:00:00.25Z`, `2026-12-14T10:00:00+01:00`) or without one, then UTC
/// (`2026-12-14T09:00:00`, `2026-12-14 09:00:00`). `None` outside 1970–2200 or when it is
/// neither. The integer is tried first: ISO parsing costs only rows that are not µs.
pub fn parse_timestamp_us(s: &str) -> Option<i64> {
    let t = s.trim();
    let us = match t.parse::<i64>() {
        Ok(us) => us,
        Err(_) if t.len() >= 19 && t.as_bytes()[4] == b'-' => {
            if let Ok(dt) = chrono::DateTime::parse_from_rfc3339(t) {
                dt.timestamp_micros()
            } else {
                let iso = t.replacen(' ', "T", 1);
                let iso = iso.trim_end_matches(['Z', 'z']);
                chrono::NaiveDateTime::parse_from_str(iso, "%Y-%m-%dT%H:%M:%S%.f").ok()?.and_utc().timestamp_micros()
            }
        }
        Err(_) => return None,
    };
    (TIME_RANGE_US.0..=TIME_RANGE_US.1).contains(&us).then_some(us)
}

/// Formats UNIX microseconds as an RFC 3339 UTC time (SigMF `core:datetime`).
pub fn format_time_us(us: i64) -> String {
    chrono::DateTime::from_timestamp_micros(us)
        .map(|d| d.to_rfc3339_opts(chrono::SecondsFormat::Micros, true))
        .unwrap_or_else(|| "1970-01-01T00:00:00Z".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn datatypes() {
        assert_eq!(Datatype::parse("cs8").unwrap(), Datatype::Ci8);
        assert_eq!(Datatype::parse("CF32_LE").unwrap(), Datatype::Cf32Le);
        assert!(Datatype::parse("cu8").is_err());
    }

    #[test]
    fn start_times() {
        assert_eq!(parse_start_time("1.5").unwrap(), 1_500_000);
        let us = parse_start_time("2026-12-14T09:00:00.25Z").unwrap();
        assert_eq!(format_time_us(us), "2026-12-14T09:00:00.250000Z");
        assert!(parse_start_time("yesterday").is_err());
        for bad in ["1e30", "-5", "NaN", "inf", "2300-01-01T00:00:00Z"] {
            assert!(parse_start_time(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn split_keeps_flags() {
        let clock = StreamClock { start_us: 0, sample_rate_hz: 1e6 };
        let c = IqChunk {
            first_sample: 100,
            clock,
            data: IqData::Cf32(vec![0.0; 20]),
            flagged: vec![(102, 104), (107, 108)],
        };
        let (a, b) = c.split(5);
        assert_eq!(a.len(), 5);
        assert_eq!(b.first_sample, 105);
        assert_eq!(a.flagged, vec![(102, 104)]);
        assert_eq!(b.flagged, vec![(107, 108)]);
    }
}
