//! KrakenSDR DoA's CSV rows (its "Kraken App" format, the file it records when data
//! recording is on), read as they are: pddf's bearings and the station's track from one
//! file.
//!
//! One row per channel (VFO) and update, no header, fields separated by `, `:
//!
//! ```text
//! 0 epoch ms, 1 DOA°, 2 confidence, 3 RSSI dB, 4 frequency Hz, 5 array (UCA/ULA),
//! 6 latency ms, 7 station id, 8 latitude°, 9 longitude°, 10 heading°, 11 heading°,
//! 12 "GPS" (the heading's source), 13–16 reserved, 17… the DoA spectrum (dB)
//! ```
//!
//! **Angles.** KrakenSDR's DoA θ is counter-clockwise from the array's reference
//! direction; this file holds `360 − θ`, which is clockwise from that direction, as
//! pddf's relative bearing is (docs/reference.md). So field 1 reads as the bearing as it is,
//! wrapped to `[0, 360)`. The heading (field 10) is the array's, degrees clockwise from
//! true north (its GPS course, or a fixed heading the user set).
//!
//! **Confidence.** Kraken's is the DoA spectrum's peak-to-average power ratio, in dB, not
//! a probability. pddf reads it as `1 − 10^(−c/10)`: the share of the spectrum's peak
//! that stands above its mean (0 dB, a flat spectrum: 0; 3 dB: 0.5; 10 dB: 0.9; 20 dB:
//! 0.99). It orders rows as Kraken does but is not calibrated; the rows carry no σ, and
//! the localizer's pooling and learned noise model give them their error.

use super::reader::BearingRecord;
use crate::error::{Error, Result, Warnings};
use crate::gps::{Fix, HeadingSample, Track};
use crate::iq::TIME_RANGE_US;
use std::path::Path;

/// Fields before the DoA spectrum.
const FIXED_FIELDS: usize = 17;

/// One row of a KrakenSDR CSV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KrakenRow {
    /// UNIX time, µs.
    pub timestamp_us: i64,
    /// Bearing, degrees clockwise from the array's reference direction, `[0, 360)`.
    pub bearing_deg: f64,
    /// Kraken's confidence (peak-to-average ratio of the DoA spectrum), dB.
    pub confidence_db: f64,
    /// The channel's frequency, Hz.
    pub freq_hz: f64,
    /// The station's latitude and longitude, degrees (`None` without a GPS position).
    pub lat_lon_deg: Option<(f64, f64)>,
    /// The array's heading, degrees clockwise from true north (`None` where the field is
    /// empty or not a number: never read as 0°, north).
    pub heading_deg: Option<f64>,
}

/// Whether `line` looks like a KrakenSDR CSV row (a millisecond epoch first, at least
/// the fixed fields): how the bearings and track readers tell the format from a header.
pub fn looks_like_kraken(line: &str) -> bool {
    let f: Vec<&str> = line.split(',').map(str::trim).collect();
    f.len() >= FIXED_FIELDS
        && f[0].len() >= 12
        && f[0].bytes().all(|b| b.is_ascii_digit())
        && f[1].parse::<f64>().is_ok()
        && f[4].parse::<f64>().is_ok()
}

/// Whether `line` begins a KrakenSDR file: a whole row ([`looks_like_kraken`]), or one
/// cut short (a millisecond epoch first and fewer fields than a row has: a recording
/// whose first line was cut, as a copy from the middle of a file or a log rotated mid-
/// line leaves it). No header of another format starts with a 12-digit number.
pub fn starts_like_kraken(line: &str) -> bool {
    let f: Vec<&str> = line.split(',').map(str::trim).collect();
    looks_like_kraken(line) || (f.len() < FIXED_FIELDS && f[0].len() >= 12 && f[0].bytes().all(|b| b.is_ascii_digit()))
}

/// Parses one row; `None` when it cannot be read (too few fields, a field that is not
/// a number where one must be, a time outside 1970–2200).
pub fn parse_row(line: &str) -> Option<KrakenRow> {
    let f: Vec<&str> = line.split(',').map(str::trim).collect();
    if f.len() < FIXED_FIELDS {
        return None;
    }
    let num = |k: usize| f[k].parse::<f64>().ok().filter(|v| v.is_finite());
    let t_ms = f[0].parse::<i64>().ok()?;
    let timestamp_us = t_ms.checked_mul(1000).filter(|t| (TIME_RANGE_US.0..=TIME_RANGE_US.1).contains(t))?;
    let (bearing, conf, freq) = (num(1)?, num(2)?, num(4)?);
    let (lat, lon, heading) = (num(8), num(9), num(10));
    // Kraken writes 0.0, 0.0 (or nothing) while it has no GPS fix.
    let lat_lon_deg = match (lat, lon) {
        (Some(la), Some(lo)) if (la, lo) != (0.0, 0.0) && la.abs() <= 90.0 && lo.abs() <= 180.0 => Some((la, lo)),
        _ => None,
    };
    Some(KrakenRow {
        timestamp_us,
        bearing_deg: bearing.rem_euclid(360.0),
        confidence_db: conf,
        freq_hz: freq,
        lat_lon_deg,
        heading_deg: heading.map(|h| h.rem_euclid(360.0)),
    })
}

/// pddf's confidence for Kraken's `confidence_db` (see the module): `1 − 10^(−c/10)`,
/// 0 for a ratio at or below 0 dB.
pub fn confidence_from_db(confidence_db: f64) -> f64 {
    (1.0 - 10f64.powf(-confidence_db / 10.0)).clamp(0.0, 1.0)
}

impl KrakenRow {
    /// The row as a pddf bearing (tagged with its channel's frequency).
    pub fn bearing(&self) -> BearingRecord {
        BearingRecord {
            timestamp_us: self.timestamp_us,
            bearing_deg: self.bearing_deg,
            confidence: confidence_from_db(self.confidence_db),
            sigma_deg: None,
            tag_hz: Some(self.freq_hz),
            snr_db: None,
        }
    }
}

/// Reads the rows of a KrakenSDR CSV from `text`, skipping (with a warning naming the
/// line) those that cannot be read; `path` names the file.
pub fn read_rows(path: &Path, text: &str) -> (Vec<KrakenRow>, Warnings) {
    let mut warnings = Warnings::default();
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() || line.starts_with('#') {
            continue;
        }
        match parse_row(line) {
            Some(r) => out.push(r),
            None => warnings.push(format!("{}:{}: not a KrakenSDR row; skipped", path.display(), i + 1)),
        }
    }
    (out, warnings)
}

/// The station's track from a KrakenSDR CSV. Kraken stamps every row with the latest GPS
/// position it has, so a position repeats over the rows until the next fix: a fix is
/// taken where the position changes (at the first row that has it), and the last row
/// closes a final stretch without a new fix (a fixed station: its first and last rows).
/// The heading is the array's at each row's time, where the row has one: a row whose
/// heading is empty or `nan` gives none (the track's heading there comes from its
/// neighbours, or from the course over ground when no row has one), with a warning that
/// counts them and names the first. An error when no row has a position (Kraken had no
/// GPS).
pub fn track(path: &Path, text: &str) -> Result<Track> {
    let (rows, mut warnings) = read_rows(path, text);
    let no_heading: Vec<&KrakenRow> = rows.iter().filter(|r| r.heading_deg.is_none()).collect();
    if let Some(first) = no_heading.first() {
        let line = text.lines().position(|l| parse_row(l).as_ref() == Some(*first)).map_or(0, |i| i + 1);
        warnings.push(format!(
            "{}:{line}: {} of {} KrakenSDR rows have no heading (empty or not a number): not read as north; the \
             heading there is {}",
            path.display(),
            no_heading.len(),
            rows.len(),
            if no_heading.len() == rows.len() { "the course over ground" } else { "the neighbouring rows'" }
        ));
    }
    let mut t = Track { warnings, heading_source: Some("the KrakenSDR rows".into()), ..Default::default() };
    let mut rows: Vec<&KrakenRow> = rows.iter().filter(|r| r.lat_lon_deg.is_some()).collect();
    rows.sort_by_key(|r| r.timestamp_us);
    let fix = |r: &KrakenRow| {
        let (lat, lon) = r.lat_lon_deg.unwrap_or_default();
        Fix { timestamp_us: r.timestamp_us, lat_deg: lat, lon_deg: lon, alt_m: None }
    };
    for (k, r) in rows.iter().enumerate() {
        let moved = t.fixes.last().is_none_or(|f| (f.lat_deg, f.lon_deg) != r.lat_lon_deg.unwrap_or_default());
        let last_row = k + 1 == rows.len() && t.fixes.last().is_some_and(|f| f.timestamp_us < r.timestamp_us);
        if moved || last_row {
            t.fixes.push(fix(r));
        }
        // One row per channel at each update: one heading per time.
        if let Some(h) = r.heading_deg
            && t.headings.last().is_none_or(|p| p.timestamp_us < r.timestamp_us)
        {
            t.headings.push(HeadingSample { timestamp_us: r.timestamp_us, heading_deg: h });
        }
    }
    if t.fixes.is_empty() {
        return Err(Error::format(
            path,
            format!(
                "KrakenSDR rows ({} read) hold no position (latitude and longitude 0: it had no GPS); give the \
                 track as a file of its own",
                rows.len()
            ),
        ));
    }
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t_ms: i64, doa_ccw: f64, conf: f64, freq: f64, lat: f64, lon: f64, hd: f64) -> String {
        let mut s = format!(
            "{t_ms}, {}, {conf}, -40.5, {freq}, UCA, 250, pddf-test, {lat}, {lon}, {hd}, {hd}, GPS, R, R, R, R",
            360.0 - doa_ccw
        );
        for k in 0..360 {
            s.push_str(&format!(", {:.2}", (k % 17) as f64));
        }
        s
    }

    /// A transmitter 30° to the array's right reads as θ = 330° in Kraken's
    /// counter-clockwise convention, and as 30° clockwise in pddf's.
    #[test]
    fn angle_convention_and_fields() {
        let line = row(1_765_000_000_123, 330.0, 10.0, 150_100_000.0, 52.1, 5.2, 271.0);
        assert!(looks_like_kraken(&line));
        let r = parse_row(&line).unwrap();
        assert_eq!(r.timestamp_us, 1_765_000_000_123_000);
        assert!((r.bearing_deg - 30.0).abs() < 1e-12);
        assert!((r.bearing().confidence - 0.9).abs() < 1e-12);
        assert_eq!(r.bearing().tag_hz, Some(150_100_000.0));
        assert_eq!(r.lat_lon_deg, Some((52.1, 5.2)));
        assert_eq!(r.heading_deg, Some(271.0));
        // θ = 0 is written as 360: straight ahead.
        assert_eq!(parse_row(&row(1_765_000_000_000, 0.0, 3.0, 1.0, 0.0, 0.0, 0.0)).unwrap().bearing_deg, 0.0);
        assert!(!looks_like_kraken("timestamp_us,bearing_deg,confidence"));
        assert!(confidence_from_db(-2.0) == 0.0 && (confidence_from_db(3.0103) - 0.5).abs() < 1e-4);
    }

    #[test]
    fn bad_rows_are_named_and_a_track_needs_a_position() {
        let text = [
            row(1_765_000_000_000, 10.0, 5.0, 1e8, 0.0, 0.0, 0.0),
            "1765000000100, x, 1".to_string(),
            row(1_765_000_000_200, 10.0, 5.0, 1e8, 0.0, 0.0, 0.0),
        ]
        .join("\n");
        let (rows, w) = read_rows(Path::new("k.csv"), &text);
        assert_eq!(rows.len(), 2);
        assert!(w.lines()[0].contains("k.csv:2"), "{:?}", w.lines());
        let e = track(Path::new("k.csv"), &text).unwrap_err().to_string();
        assert!(e.contains("k.csv") && e.contains("no position"), "{e}");
        // Two channels per update: one fix per time.
        let two = [
            row(1_765_000_000_000, 10.0, 5.0, 1e8, 52.0, 5.0, 90.0),
            row(1_765_000_000_000, 20.0, 5.0, 2e8, 52.0, 5.0, 90.0),
            row(1_765_000_001_000, 10.0, 5.0, 1e8, 52.0001, 5.0, 90.0),
        ]
        .join("\n");
        let t = track(Path::new("k.csv"), &two).unwrap();
        assert_eq!(t.fixes.len(), 2);
        assert_eq!(t.headings.len(), 2);
        assert_eq!(t.headings[1].heading_deg, 90.0);
        // A fixed station: its first and last rows.
        let tower: Vec<String> =
            (0..5).map(|k| row(1_765_000_000_000 + 1000 * k, 10.0, 5.0, 1e8, 52.0, 5.0, 0.0)).collect();
        let t = track(Path::new("k.csv"), &tower.join("\n")).unwrap();
        assert_eq!(
            t.fixes.iter().map(|f| f.timestamp_us).collect::<Vec<_>>(),
            [1_765_000_000_000_000, 1_765_000_004_000_000]
        );
    }

    /// An empty or `nan` heading is no heading, never north: the track takes its heading
    /// from the rows that have one (or, with none, from the course over ground), and says
    /// so, naming the first such line.
    #[test]
    fn a_missing_heading_is_not_north() {
        let with = |t_ms: i64, lat: f64, hd: &str| {
            row(t_ms, 10.0, 5.0, 1e8, lat, 5.0, 45.0).replacen(", 45, 45, GPS", &format!(", {hd}, {hd}, GPS"), 1)
        };
        let text = [
            with(1_765_000_000_000, 52.0, "45"),
            with(1_765_000_001_000, 52.0001, ""),
            with(1_765_000_002_000, 52.0002, "nan"),
        ]
        .join("\n");
        let rows = read_rows(Path::new("k.csv"), &text).0;
        assert_eq!(rows.iter().map(|r| r.heading_deg).collect::<Vec<_>>(), [Some(45.0), None, None]);
        let t = track(Path::new("k.csv"), &text).unwrap();
        assert_eq!(t.headings.len(), 1);
        assert_eq!(t.fixes.len(), 3, "the rows still place the station");
        let w = t.warnings.lines().join("\n");
        assert!(w.contains("k.csv:2") && w.contains("2 of 3") && w.contains("not read as north"), "{w}");
        let none = [with(1_765_000_000_000, 52.0, ""), with(1_765_000_001_000, 52.0001, "nan")].join("\n");
        let t = track(Path::new("k.csv"), &none).unwrap();
        assert!(t.headings.is_empty());
        assert!(t.warnings.lines().join(" ").contains("course over ground"), "{:?}", t.warnings.lines());
    }

    /// A file whose first line is a row cut short (copied from the middle, or a log
    /// rotated mid-line) is still a KrakenSDR file: that line is skipped with a warning,
    /// the rest read, as bearings and as a track.
    #[test]
    fn a_first_line_cut_short_is_still_kraken() {
        let rows: Vec<String> = (0..6)
            .map(|k| row(1_765_000_000_000 + 100 * k, 10.0, 5.0, 1e8, 52.0 + 1e-5 * k as f64, 5.0, 90.0))
            .collect();
        let cut = &rows[0][..40];
        assert!(!looks_like_kraken(cut) && starts_like_kraken(cut));
        assert!(!starts_like_kraken("timestamp_us,bearing_deg") && !starts_like_kraken("1765000000,1,2"));
        let text = format!("{cut}\n{}\n", rows[1..].join("\n"));
        let (b, w) = crate::bearing::read_bearings(Path::new("k.csv"), std::io::Cursor::new(text.clone())).unwrap();
        assert_eq!(b.len(), 5);
        assert_eq!(w.lines().len(), 1, "{:?}", w.lines());
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("k.csv");
        std::fs::write(&p, &text).unwrap();
        let t = crate::gps::load_track(&p).unwrap();
        assert_eq!(t.fixes.len(), 5);
    }
}
