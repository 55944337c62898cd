//! ArduPilot DataFlash logs (`.bin`) as tracks: position, the whole attitude, UTC.
//!
//! The messages are decoded by the `ardupilot-binlog` crate (self-describing: every
//! message's layout comes from the log's own `FMT` messages). What is read
//! (docs/reference.md, "Flight logs"):
//! - **position** from `POS` (the estimator's `Lat`, `Lng`, `Alt`), else `GPS` (the
//!   receiver's, instance 0, with a 3D fix);
//! - **attitude** from `ATT` (`Roll`, `Pitch`, `Yaw`, degrees), else the estimator's
//!   quaternion `XKQ` / `NKQ` (`Q1..Q4`, core 0), every message;
//! - **home** altitude from `ORGN` (type 1, else the EKF origin);
//! - **UTC** from `GPS`: its week `GWk` and milliseconds of the week `GMS`.
//!
//! **Time.** Every message carries `TimeUS`, µs since the autopilot booted. Each `GPS`
//! message with a fix pairs it with GPS time (weeks and ms since 1980-01-06), which is
//! UTC plus the leap seconds (18 since 2017, the last); the boot clock is put on UTC by
//! the median of those offsets.
//!
//! **Damage.** The crate skips what it cannot read and stops silently at the end, so the
//! records' framing (`A3 95`, a type, a length from `FMT`) is first walked here: a log
//! cut inside a message reads up to it with a warning naming the byte; bytes that are no
//! message are skipped, with a warning naming where; an `FMT` that defines an impossible
//! length, or a file that is not a DataFlash log, is an error naming the byte.

use super::attitude::{AttitudeSample, Quat};
use super::{Fix, Track};
use crate::error::{Error, Result};
use std::path::Path;

/// A message's first two bytes.
const MAGIC: [u8; 2] = [0xA3, 0x95];
/// The `FMT` message's type and length.
const FMT: (u8, usize) = (0x80, 89);
/// GPS time's lead on UTC, s: the leap seconds since 1980 (18 since 2017-01-01, and none
/// announced since).
pub const GPS_LEAP_S: i64 = 18;
/// 1980-01-06T00:00:00Z, the GPS epoch, as UNIX µs.
const GPS_EPOCH_US: i64 = 315_964_800_000_000;

/// Whether `head` starts like a DataFlash log: an `FMT` message first.
pub fn starts_like_dataflash(head: &[u8]) -> bool {
    head.len() >= 4 && head[..2] == MAGIC && head[2] == FMT.0 && head[3] == FMT.0
}

/// The framing walked: where the log is cut, and the runs of bytes that are no message.
#[derive(Debug, Default)]
struct Framing {
    cut_at: Option<usize>,
    junk: Vec<(usize, usize)>,
}

/// Walks the messages' framing (see the module docs).
fn walk(path: &Path, b: &[u8]) -> Result<Framing> {
    let mut len = [0usize; 256];
    len[FMT.0 as usize] = FMT.1;
    let mut f = Framing::default();
    let mut at = 0usize;
    while at < b.len() {
        if b.len() - at < 3 {
            f.cut_at = Some(at);
            break;
        }
        let n = len[b[at + 2] as usize];
        if b[at..at + 2] != MAGIC || n == 0 {
            // No message here: skip to the next magic, as the reader does.
            let from = at;
            at += 1;
            while at + 1 < b.len() && b[at..at + 2] != MAGIC {
                at += 1;
            }
            if at + 1 >= b.len() {
                at = b.len();
            }
            f.junk.push((from, at - from));
            continue;
        }
        if b.len() - at < n {
            f.cut_at = Some(at);
            break;
        }
        if b[at + 2] == FMT.0 {
            let (ty, l) = (b[at + 3] as usize, b[at + 4] as usize);
            if l < 3 {
                return Err(Error::format(path, format!("byte {at}: an FMT message gives type {ty} a length of {l}")));
            }
            len[ty] = l;
        }
        at += n;
    }
    Ok(f)
}

/// Reads a DataFlash log as a track (see the module docs).
pub fn load(path: &Path) -> Result<Track> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    read(path, &bytes)
}

/// [`load`] of bytes held in memory.
pub fn read(path: &Path, bytes: &[u8]) -> Result<Track> {
    let name = path.display();
    if !starts_like_dataflash(bytes) {
        return Err(Error::format(path, "byte 0: not an ArduPilot DataFlash log (no FMT message first)"));
    }
    let framing = walk(path, bytes)?;
    let end = framing.cut_at.unwrap_or(bytes.len());
    let (mut pos, mut gps, mut att, mut quat) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut offsets, mut home, mut origin) = (Vec::new(), None, None);
    for e in ardupilot_binlog::Reader::new(&bytes[..end]) {
        let Ok(e) = e else { continue };
        let Some(t) = e.get_u64("TimeUS").or(e.timestamp_usec) else { continue };
        let f = |k: &str| e.get_f64(k).filter(|v| v.is_finite());
        match e.name.as_str() {
            "POS" => pos.push((t, f("Lat"), f("Lng"), f("Alt"))),
            "GPS" if f("I").is_none_or(|i| i == 0.0) && f("Status").is_some_and(|s| s >= 3.0) => {
                if let (Some(wk), Some(ms)) = (f("GWk"), f("GMS")) {
                    let utc = GPS_EPOCH_US + (wk as i64 * 604_800_000 + ms as i64) * 1000 - GPS_LEAP_S * 1_000_000;
                    offsets.push(utc - t as i64);
                }
                gps.push((t, f("Lat"), f("Lng"), f("Alt")));
            }
            "ATT" => {
                if let (Some(r), Some(p), Some(y)) = (f("Roll"), f("Pitch"), f("Yaw")) {
                    att.push((t, Quat::from_euler(r.to_radians(), p.to_radians(), y.to_radians())));
                }
            }
            "XKQ" | "NKQ" | "XKQ1" | "NKQ1" if f("C").is_none_or(|c| c == 0.0) => {
                let q = [f("Q1"), f("Q2"), f("Q3"), f("Q4")];
                if let [Some(a), Some(b), Some(c), Some(d)] = q
                    && let Some(q) = Quat([a, b, c, d]).normalized()
                {
                    quat.push((t, q));
                }
            }
            "ORGN" => match f("Type") {
                Some(1.0) => home = f("Alt"),
                _ => origin = origin.or(f("Alt")),
            },
            _ => {}
        }
    }
    offsets.sort_unstable();
    let Some(&offset) = offsets.get(offsets.len() / 2) else {
        return Err(Error::format(path, "no GPS message with a fix and GPS time: the boot clock cannot be put on UTC"));
    };
    let mut track = Track::default();
    let (fixes, from) = if pos.is_empty() { (&gps, "GPS") } else { (&pos, "POS") };
    for &(t, lat, lon, alt) in fixes {
        // 'L' fields are 1e-7 degrees; the crate gives them raw.
        let (Some(lat), Some(lon)) = (lat.map(|v| v * 1e-7), lon.map(|v| v * 1e-7)) else { continue };
        if (lat == 0.0 && lon == 0.0) || lat.abs() > 90.0 || lon.abs() > 180.0 {
            continue;
        }
        track.fixes.push(Fix { timestamp_us: t as i64 + offset, lat_deg: lat, lon_deg: lon, alt_m: alt });
    }
    let (a, what) = if att.is_empty() { (&quat, "the EKF quaternion") } else { (&att, "ATT") };
    track.attitudes = a.iter().map(|&(t, q)| AttitudeSample { timestamp_us: t as i64 + offset, q }).collect();
    if !track.attitudes.is_empty() {
        track.attitude_source = Some(format!(
            "the DataFlash log's {what} ({} messages; positions from {from}; boot clock + {:.6} s = UTC by GPS time)",
            track.attitudes.len(),
            offset as f64 * 1e-6
        ));
    }
    track.home_alt_m = home.or(origin);
    if let Some(c) = framing.cut_at {
        track.warnings.push(format!(
            "{name}: the log is cut short at byte {} (the message from byte {c} is incomplete); read up to byte {c}",
            bytes.len()
        ));
    }
    for (at, n) in framing.junk.iter().take(5) {
        track.warnings.push(format!("{name}: byte {at}: {n} bytes that are no message; skipped"));
    }
    if framing.junk.len() > 5 {
        track
            .warnings
            .push(format!("{name}: {} more runs of bytes that are no message; skipped", framing.junk.len() - 5));
    }
    Ok(track)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fmt(ty: u8, len: u8, name: &str, format: &str, labels: &str) -> Vec<u8> {
        let mut m = vec![0xA3, 0x95, 0x80, ty, len];
        let pad = |s: &str, n: usize| {
            let mut v = s.as_bytes().to_vec();
            v.resize(n, 0);
            v
        };
        m.extend(pad(name, 4));
        m.extend(pad(format, 16));
        m.extend(pad(labels, 64));
        m
    }

    /// Three seconds of GPS at 5 Hz and ATT at 25 Hz, ArduPilot's layouts.
    fn log() -> Vec<u8> {
        let mut b = fmt(0x80, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns");
        b.extend(fmt(130, 3 + 8 + 1 + 1 + 4 + 2 + 4 + 4, "GPS", "QBBIHLL", "TimeUS,I,Status,GMS,GWk,Lat,Lng"));
        b.extend(fmt(131, 3 + 8 + 2 + 2 + 2, "ATT", "QccC", "TimeUS,Roll,Pitch,Yaw"));
        let (wk, gms0) = (2400u16, 100_000u32);
        for k in 0..75u64 {
            let t = 50_000_000 + k * 40_000;
            let mut m = vec![0xA3, 0x95, 131];
            m.extend(t.to_le_bytes());
            m.extend(1500i16.to_le_bytes());
            m.extend((-250i16).to_le_bytes());
            m.extend(9000u16.to_le_bytes());
            b.extend(m);
            if k % 5 == 0 {
                let mut m = vec![0xA3, 0x95, 130];
                m.extend(t.to_le_bytes());
                m.extend([0u8, 3u8]);
                m.extend((gms0 + (k * 40) as u32).to_le_bytes());
                m.extend(wk.to_le_bytes());
                m.extend(520_000_000i32.to_le_bytes());
                m.extend(50_000_000i32.to_le_bytes());
                b.extend(m);
            }
        }
        b
    }

    #[test]
    fn a_dataflash_log_reads_with_gps_time_less_the_leap_seconds() {
        let b = log();
        assert!(starts_like_dataflash(&b));
        let t = read(Path::new("f.bin"), &b).unwrap();
        assert_eq!((t.fixes.len(), t.attitudes.len()), (15, 75));
        let want = GPS_EPOCH_US + (2400 * 604_800_000 + 100_000) * 1000 - 18_000_000;
        assert_eq!(t.fixes[0].timestamp_us, want);
        assert_eq!(t.attitudes[1].timestamp_us, want + 40_000);
        let (r, p, y) = t.attitudes[0].q.to_euler();
        assert!((r.to_degrees() - 15.0).abs() < 1e-9 && (p.to_degrees() + 2.5).abs() < 1e-9);
        assert!((y.to_degrees() - 90.0).abs() < 1e-9);
        assert!(t.warnings.is_empty(), "{:?}", t.warnings.lines());
    }

    /// Cut anywhere: read up to the cut, said with the byte; junk inside: skipped, said
    /// with its byte; an FMT of an impossible length, or no FMT first: an error.
    #[test]
    fn a_cut_or_damaged_dataflash_log_says_where() {
        let b = log();
        for cut in [b.len() - 1, b.len() - 7, b.len() * 2 / 3] {
            let t = read(Path::new("f.bin"), &b[..cut]).unwrap();
            let w = t.warnings.lines().join("\n");
            assert!(w.contains(&format!("cut short at byte {cut}")), "{w}");
        }
        let mut junk = b.clone();
        let at = 89 * 3 + 17 * 4 + 3;
        junk[at..at + 30].fill(0x55);
        let t = read(Path::new("f.bin"), &junk).unwrap();
        assert!(t.warnings.lines().join(" ").contains("that are no message"), "{:?}", t.warnings.lines());
        let mut bad = b.clone();
        bad[89 + 4] = 2; // the GPS FMT's length
        let e = read(Path::new("f.bin"), &bad).unwrap_err().to_string();
        assert!(e.contains("f.bin") && e.contains("byte 89"), "{e}");
        assert!(read(Path::new("f.bin"), b"timestamp_us,lat_deg").is_err());
    }
}
