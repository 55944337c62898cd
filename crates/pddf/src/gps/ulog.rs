//! PX4 ULog flight logs (`.ulg`) as tracks: position, the whole attitude, UTC.
//!
//! The messages are decoded by the `px4-ulog` crate's streaming parser, fed one whole
//! record at a time so that every error names its byte (the records' framing, a `u16`
//! size and a type byte, is read here). What is read (docs/reference.md, "Flight logs"):
//! - **position** from `vehicle_global_position` (the estimator's, 50–100 Hz), else
//!   `vehicle_gps_position` (the receiver's, 5–10 Hz; `lat`/`lon` in 1e-7 degrees and
//!   `alt` in mm, or the newer `latitude_deg`/`longitude_deg`/`altitude_msl_m`), with
//!   its `eph` as the fix's stated accuracy;
//! - **attitude** from `vehicle_attitude` (`q`, body to NED), every sample, instance 0;
//! - **home** altitude from `home_position` (the ground the aircraft took off from);
//! - **UTC** from the receiver's `time_utc_usec`.
//!
//! **Time.** A ULog stamps every sample with the autopilot's boot clock (µs since
//! power-on; `timestamp_sample`, the instant the sample describes, where the message has
//! it, else `timestamp`). Each GPS sample with a fix pairs its boot time with its
//! `time_utc_usec`; the boot clock is mapped to UTC by the median of those offsets (robust
//! to a receiver's odd late message), and the receiver's fixes keep their own UTC. Where
//! the boot time is the message's publication rather than its sample time (older PX4),
//! the mapping is late by the receiver's latency, tens of milliseconds. A log with no GPS
//! time is an error: nothing else says when it was.
//!
//! **Damage.** A log cut by a power loss (the file ends inside a record) reads up to the
//! cut, with a warning naming the byte. A record that cannot be read, or a file that is
//! not a ULog, is an error naming the file and the byte.

use super::attitude::{AttitudeSample, Quat};
use super::{Accuracy, Fix, Track};
use crate::error::{Error, Result};
use px4_ulog::stream_parser::LogParser;
use px4_ulog::stream_parser::model::{DataMessage, FlattenedFieldType};
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

/// The first bytes of every ULog file: `ULog` and `0x01 0x12 0x35`.
pub const MAGIC: [u8; 7] = [b'U', b'L', b'o', b'g', 0x01, 0x12, 0x35];

/// Whether `head` starts like a ULog file.
pub fn starts_like_ulog(head: &[u8]) -> bool {
    head.starts_with(&MAGIC)
}

/// A field's value as f64, by name, whatever its integer or float type; `None` when the
/// message has no such field.
fn field(m: &DataMessage, name: &str) -> Option<f64> {
    let f = m.flattened_format.field_iter().find(|f| f.flattened_field_name == name)?;
    let at = f.offset as usize;
    let b = |n: usize| m.data.get(at..at + n);
    Some(match f.field_type {
        FlattenedFieldType::Int8 => b(1)?[0] as i8 as f64,
        FlattenedFieldType::UInt8 | FlattenedFieldType::Bool | FlattenedFieldType::Char => b(1)?[0] as f64,
        FlattenedFieldType::Int16 => i16::from_le_bytes(b(2)?.try_into().ok()?) as f64,
        FlattenedFieldType::UInt16 => u16::from_le_bytes(b(2)?.try_into().ok()?) as f64,
        FlattenedFieldType::Int32 => i32::from_le_bytes(b(4)?.try_into().ok()?) as f64,
        FlattenedFieldType::UInt32 => u32::from_le_bytes(b(4)?.try_into().ok()?) as f64,
        FlattenedFieldType::Int64 => i64::from_le_bytes(b(8)?.try_into().ok()?) as f64,
        FlattenedFieldType::UInt64 => u64::from_le_bytes(b(8)?.try_into().ok()?) as f64,
        FlattenedFieldType::Float => f32::from_le_bytes(b(4)?.try_into().ok()?) as f64,
        FlattenedFieldType::Double => f64::from_le_bytes(b(8)?.try_into().ok()?),
    })
}

/// A `u64` field exactly (times in µs lose nothing through f64 only below 2^53).
fn field_u64(m: &DataMessage, name: &str) -> Option<u64> {
    let f = m.flattened_format.field_iter().find(|f| f.flattened_field_name == name)?;
    let at = f.offset as usize;
    (f.field_type == FlattenedFieldType::UInt64)
        .then(|| m.data.get(at..at + 8).and_then(|b| b.try_into().ok()).map(u64::from_le_bytes))
        .flatten()
}

/// The instant a sample describes, boot µs: `timestamp_sample` where the message has
/// one, else `timestamp`.
fn boot_us(m: &DataMessage) -> Option<u64> {
    field_u64(m, "timestamp_sample").filter(|&t| t > 0).or_else(|| field_u64(m, "timestamp"))
}

/// A position sample on the boot clock.
#[derive(Debug, Clone, Copy)]
struct BootFix {
    boot_us: u64,
    /// The receiver's own UTC, µs (GPS fixes only).
    utc_us: Option<i64>,
    lat_deg: f64,
    lon_deg: f64,
    alt_m: Option<f64>,
    eph_m: Option<f64>,
}

/// What one pass over the log collects.
#[derive(Default)]
struct Collected {
    global: Vec<BootFix>,
    gps: Vec<BootFix>,
    attitude: Vec<(u64, Quat)>,
    home_alt_m: Option<f64>,
    /// Samples refused (a zero quaternion, a fix out of range), by topic.
    refused: HashMap<&'static str, usize>,
}

impl Collected {
    fn take(&mut self, m: &DataMessage) {
        if m.multi_id.value() != 0 {
            return;
        }
        match m.flattened_format.message_name() {
            "vehicle_attitude" => {
                let q = [0, 1, 2, 3].map(|i| field(m, &format!("q[{i}]")).unwrap_or(f64::NAN));
                match (boot_us(m), Quat(q).normalized()) {
                    (Some(t), Some(q)) => self.attitude.push((t, q)),
                    _ => *self.refused.entry("vehicle_attitude").or_default() += 1,
                }
            }
            "vehicle_global_position" => {
                let f = BootFix {
                    boot_us: boot_us(m).unwrap_or(0),
                    utc_us: None,
                    lat_deg: field(m, "lat").unwrap_or(f64::NAN),
                    lon_deg: field(m, "lon").unwrap_or(f64::NAN),
                    alt_m: field(m, "alt"),
                    eph_m: field(m, "eph"),
                };
                self.push_fix(f, false);
            }
            "vehicle_gps_position" | "sensor_gps" => {
                if field(m, "fix_type").is_some_and(|t| t < 2.0) {
                    return;
                }
                let (lat, lon, alt) = match field(m, "latitude_deg") {
                    Some(lat) => (lat, field(m, "longitude_deg"), field(m, "altitude_msl_m")),
                    None => (
                        field(m, "lat").map_or(f64::NAN, |v| v * 1e-7),
                        field(m, "lon").map(|v| v * 1e-7),
                        field(m, "alt").map(|v| v * 1e-3),
                    ),
                };
                let utc = field_u64(m, "time_utc_usec").filter(|&u| u > 0).map(|u| u as i64);
                let f = BootFix {
                    boot_us: boot_us(m).unwrap_or(0),
                    utc_us: utc,
                    lat_deg: lat,
                    lon_deg: lon.unwrap_or(f64::NAN),
                    alt_m: alt,
                    eph_m: field(m, "eph"),
                };
                self.push_fix(f, true);
            }
            "home_position" => {
                if field(m, "valid_alt").is_none_or(|v| v != 0.0)
                    && let Some(a) = field(m, "alt").filter(|a| a.is_finite() && a.abs() < 20_000.0)
                {
                    self.home_alt_m = Some(a);
                }
            }
            _ => {}
        }
    }

    fn push_fix(&mut self, f: BootFix, gps: bool) {
        let ok = f.lat_deg.is_finite()
            && f.lon_deg.is_finite()
            && f.lat_deg.abs() <= 90.0
            && f.lon_deg.abs() <= 180.0
            && !(f.lat_deg == 0.0 && f.lon_deg == 0.0)
            && f.boot_us > 0;
        let topic = if gps { "vehicle_gps_position" } else { "vehicle_global_position" };
        if !ok {
            *self.refused.entry(topic).or_default() += 1;
        } else if gps {
            self.gps.push(f);
        } else {
            self.global.push(f);
        }
    }
}

/// Reads a ULog file as a track (see the module docs).
pub fn load(path: &Path) -> Result<Track> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    read(path, std::io::BufReader::with_capacity(1 << 16, file))
}

/// [`load`] from any reader; `path` names it in messages.
pub fn read(path: &Path, mut r: impl Read) -> Result<Track> {
    let name = path.display();
    let mut track = Track::default();
    let mut got = Collected::default();
    let mut header = [0u8; 16];
    let n = read_full(&mut r, &mut header).map_err(|e| Error::io(path, e))?;
    if n < 16 || !starts_like_ulog(&header) {
        return Err(Error::format(path, "byte 0: not a PX4 ULog file (no 'ULog' header)"));
    }
    let mut at = 16u64;
    let mut buf = vec![0u8; 3 + u16::MAX as usize];
    {
        let mut on_data = |m: &DataMessage| got.take(m);
        let mut parser = LogParser::default();
        parser.set_data_message_callback(&mut on_data);
        parser.consume_bytes(&header).map_err(|e| Error::format(path, format!("byte 0: {e}")))?;
        loop {
            let n = read_full(&mut r, &mut buf[..3]).map_err(|e| Error::io(path, e))?;
            if n == 0 {
                break;
            }
            let size = if n == 3 { u16::from_le_bytes([buf[0], buf[1]]) as usize } else { usize::MAX };
            let body =
                if n == 3 { read_full(&mut r, &mut buf[3..3 + size]).map_err(|e| Error::io(path, e))? } else { 0 };
            if n < 3 || body < size {
                track.warnings.push(format!(
                    "{name}: the log is cut short at byte {} (a record from byte {at} is incomplete, as after a \
                     power loss); read up to byte {at}",
                    at + (n + body) as u64
                ));
                break;
            }
            if let Err(e) = parser.consume_bytes(&buf[..3 + size]) {
                return Err(Error::format(
                    path,
                    format!("byte {at}: unreadable record (type '{}'): {e}", buf[2] as char),
                ));
            }
            at += 3 + size as u64;
        }
    }
    into_track(path, got, track)
}

/// Reads until `buf` is full or the reader ends; the bytes read.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// The boot clock's offset to UTC, µs: the median over the GPS fixes that state their
/// UTC; `None` without one.
fn boot_to_utc_us(gps: &[BootFix]) -> Option<i64> {
    let mut d: Vec<i64> = gps.iter().filter_map(|f| Some(f.utc_us? - f.boot_us as i64)).collect();
    d.sort_unstable();
    d.get(d.len() / 2).copied()
}

fn into_track(path: &Path, mut got: Collected, mut track: Track) -> Result<Track> {
    let name = path.display();
    let Some(offset) = boot_to_utc_us(&got.gps) else {
        return Err(Error::format(
            path,
            "no GPS time in the log (no vehicle_gps_position with time_utc_usec and a fix): its boot clock \
             cannot be put on UTC",
        ));
    };
    for (topic, n) in &got.refused {
        track.warnings.push(format!("{name}: {n} {topic} samples unreadable (no fix, NaN or out of range); skipped"));
    }
    let (fixes, from) = if got.global.is_empty() {
        (std::mem::take(&mut got.gps), "vehicle_gps_position")
    } else {
        (std::mem::take(&mut got.global), "vehicle_global_position")
    };
    for f in &fixes {
        let t = f.utc_us.unwrap_or(f.boot_us as i64 + offset);
        track.fixes.push(Fix { timestamp_us: t, lat_deg: f.lat_deg, lon_deg: f.lon_deg, alt_m: f.alt_m });
        if let Some(sd) = f.eph_m.map(Accuracy::Metres).and_then(Accuracy::sd_m) {
            track.fix_sd_m.push((t, sd));
        }
    }
    track.attitudes =
        got.attitude.iter().map(|&(b, q)| AttitudeSample { timestamp_us: b as i64 + offset, q }).collect();
    if let (Some(a), Some(b)) = (track.attitudes.first(), track.attitudes.last()) {
        let span = (b.timestamp_us - a.timestamp_us) as f64 * 1e-6;
        let rate = if span > 0.0 { (track.attitudes.len() - 1) as f64 / span } else { 0.0 };
        track.attitude_source = Some(format!(
            "the ULog's vehicle_attitude ({} samples, {rate:.0} Hz; positions from {from}; boot clock + {:.6} s = UTC)",
            track.attitudes.len(),
            offset as f64 * 1e-6
        ));
    }
    track.home_alt_m = got.home_alt_m;
    Ok(track)
}
