//! Track CSV: `timestamp_us,lat_deg,lon_deg,alt_m,heading_deg` (docs/reference.md).
//!
//! Columns are found by name, in any order; `alt_m` and `heading_deg` may be missing or
//! empty. A row that cannot be read (garbage, a NaN, a latitude beyond ±90°) is skipped
//! with a warning naming the line.

use super::attitude::{AttitudeSample, Quat};
use super::{Accuracy, Fix, HeadingSample, Track};
use crate::error::{Error, Result};
use std::path::Path;

/// The track CSV header.
pub const TRACK_HEADER: &str = "timestamp_us,lat_deg,lon_deg,alt_m,heading_deg";

/// The heading CSV header (docs/reference.md).
pub const HEADING_HEADER: &str = "timestamp_us,heading_deg";

/// Writes `track` as a track CSV ([`TRACK_HEADER`]): each fix with the heading sample at
/// the same instant, if any (else an empty heading).
pub fn write_track(w: &mut dyn std::io::Write, track: &Track) -> std::io::Result<()> {
    writeln!(w, "{TRACK_HEADER}")?;
    for f in &track.fixes {
        let h = track.headings.iter().find(|h| h.timestamp_us == f.timestamp_us);
        let h = h.map(|h| format!("{:.2}", h.heading_deg)).unwrap_or_default();
        writeln!(w, "{},{:.8},{:.8},{:.1},{h}", f.timestamp_us, f.lat_deg, f.lon_deg, f.alt_m.unwrap_or(0.0))?;
    }
    Ok(())
}

/// What a heading CSV held: its heading samples, and the whole attitude where it has
/// `roll_deg` and `pitch_deg` columns too (an IMU or an autopilot's attitude at its own
/// rate; `heading_deg` is then the yaw).
#[derive(Debug, Clone, Default)]
pub struct Headings {
    /// The heading samples, in time order.
    pub headings: Vec<HeadingSample>,
    /// The attitude samples (empty without roll and pitch columns), in time order.
    pub attitudes: Vec<AttitudeSample>,
    /// Rows skipped.
    pub warnings: crate::error::Warnings,
}

/// The attitude CSV header: a heading CSV with the roll and pitch (docs/reference.md).
pub const ATTITUDE_HEADER: &str = "timestamp_us,heading_deg,roll_deg,pitch_deg";

/// Writes attitude samples as an attitude CSV ([`ATTITUDE_HEADER`]; the heading is the
/// yaw, degrees `[0, 360)`), read back by [`load_headings`].
pub fn write_attitudes(w: &mut dyn std::io::Write, att: &[AttitudeSample]) -> std::io::Result<()> {
    writeln!(w, "{ATTITUDE_HEADER}")?;
    for a in att {
        let (r, p, y) = a.q.to_euler();
        let y = y.to_degrees().rem_euclid(360.0);
        writeln!(w, "{},{y:.4},{:.4},{:.4}", a.timestamp_us, r.to_degrees(), p.to_degrees())?;
    }
    Ok(())
}

/// Reads a heading CSV (`timestamp_us,heading_deg`, degrees clockwise from true north:
/// a compass, an IMU, an autopilot log; optional `roll_deg,pitch_deg`, docs/reference.md),
/// sorted by time; bad rows are skipped with their line, and a file with none usable is
/// an error.
pub fn load_headings(path: &Path) -> Result<Headings> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_headings(path, &bytes)
}

/// The attitude of a row's heading, roll and pitch (degrees), or `None` when a roll or
/// pitch is unreadable or beyond ±90°.
fn attitude_of(t: i64, heading_deg: f64, roll: Option<f64>, pitch: Option<f64>) -> Option<AttitudeSample> {
    let (r, p) = (roll?, pitch?);
    (r.abs() <= 180.0 && p.abs() <= 90.0).then(|| AttitudeSample {
        timestamp_us: t,
        q: Quat::from_euler(r.to_radians(), p.to_radians(), heading_deg.to_radians()),
    })
}

/// [`load_headings`] of bytes held in memory.
pub fn parse_headings(path: &Path, bytes: &[u8]) -> Result<Headings> {
    let name = path.display();
    let text = String::from_utf8_lossy(bytes);
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((_, header)) = lines.next() else {
        return Err(Error::format(path, format!("empty file: expected the header {HEADING_HEADER}")));
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |n: &str| cols.iter().position(|c| *c == n);
    let (Some(it), Some(ih)) = (find("timestamp_us"), find("heading_deg")) else {
        return Err(Error::format(
            path,
            format!("line 1: header must name timestamp_us and heading_deg (found '{header}')"),
        ));
    };
    let tilt = find("roll_deg").zip(find("pitch_deg"));
    let mut w = crate::error::Warnings::default();
    let mut out = Vec::new();
    let mut att = Vec::new();
    for (i, line) in lines {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |k: usize| f.get(k).and_then(|s| s.parse::<f64>().ok()).filter(|v| v.is_finite());
        let t = f.get(it).and_then(|s| crate::iq::parse_timestamp_us(s));
        let h = num(ih).filter(|h| (-360.0..=720.0).contains(h));
        let (Some(t), Some(h)) = (t, h) else {
            w.push(format!("{name}:{}: cannot read time or heading; row skipped", i + 1));
            continue;
        };
        if let Some((ir, ip)) = tilt {
            let Some(a) = attitude_of(t, h, num(ir), num(ip)) else {
                w.push(format!("{name}:{}: cannot read roll or pitch (or beyond ±90° of pitch); row skipped", i + 1));
                continue;
            };
            att.push(a);
        }
        out.push(HeadingSample { timestamp_us: t, heading_deg: h });
    }
    if out.is_empty() {
        return Err(Error::format(path, "no usable heading row"));
    }
    out.sort_by_key(|h| h.timestamp_us);
    out.dedup_by_key(|h| h.timestamp_us);
    att.sort_by_key(|a| a.timestamp_us);
    att.dedup_by_key(|a| a.timestamp_us);
    Ok(Headings { headings: out, attitudes: att, warnings: w })
}

/// Parses a track CSV held in memory.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Track> {
    let name = path.display();
    let text = String::from_utf8_lossy(bytes);
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((_, header)) = lines.next() else {
        return Err(Error::format(path, "empty file: expected a header line"));
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |n: &str| cols.iter().position(|c| *c == n);
    let (Some(it), Some(ilat), Some(ilon)) = (find("timestamp_us"), find("lat_deg"), find("lon_deg")) else {
        return Err(Error::format(
            path,
            format!("line 1: header must name timestamp_us, lat_deg and lon_deg (found '{header}')"),
        ));
    };
    let (ialt, ihdg) = (find("alt_m"), find("heading_deg"));
    // Optional: the receiver's own horizontal accuracy (m, RMS) or its HDOP.
    let (iacc, ihdop) = (find("h_accuracy_m"), find("hdop"));
    // Optional: the attitude at each fix (heading_deg is then the yaw).
    let tilt = find("roll_deg").zip(find("pitch_deg")).zip(ihdg);
    let mut track = Track::default();
    for (i, line) in lines {
        let lineno = i + 1;
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let get = |k: usize| f.get(k).copied().unwrap_or("");
        let num = |k: usize| get(k).parse::<f64>().ok().filter(|v| v.is_finite());
        let t = crate::iq::parse_timestamp_us(get(it))
            .or_else(|| num(it).filter(|v| v.abs() < 9e18).map(|v| v.round() as i64))
            .filter(|t| (crate::iq::TIME_RANGE_US.0..=crate::iq::TIME_RANGE_US.1).contains(t));
        let (Some(t), Some(lat), Some(lon)) = (t, num(ilat), num(ilon)) else {
            track.warnings.push(format!("{name}:{lineno}: cannot read time, latitude or longitude; row skipped"));
            continue;
        };
        if lat.abs() > 90.0 || lon.abs() > 180.0 {
            track.warnings.push(format!("{name}:{lineno}: latitude/longitude out of range; row skipped"));
            continue;
        }
        let alt = ialt.and_then(num);
        track.fixes.push(Fix { timestamp_us: t, lat_deg: lat, lon_deg: lon, alt_m: alt });
        track.fix_lines.push((t, lineno));
        let stated = iacc.and_then(num).map(Accuracy::Metres).or(ihdop.and_then(num).map(Accuracy::Hdop));
        if let Some(sd) = stated.and_then(Accuracy::sd_m) {
            track.fix_sd_m.push((t, sd));
        }
        if let Some(k) = ihdg {
            match (get(k), num(k)) {
                ("", _) => {}
                (_, Some(h)) if (-360.0..=720.0).contains(&h) => {
                    track.headings.push(HeadingSample { timestamp_us: t, heading_deg: h });
                    if let Some(((ir, ip), _)) = tilt {
                        match attitude_of(t, h, num(ir), num(ip)) {
                            Some(a) => track.attitudes.push(a),
                            None => track
                                .warnings
                                .push(format!("{name}:{lineno}: roll or pitch unreadable or out of range; ignored")),
                        }
                    }
                }
                (s, _) => {
                    track.warnings.push(format!("{name}:{lineno}: heading '{s}' unreadable or out of range; ignored"))
                }
            }
        }
    }
    if !track.headings.is_empty() {
        track.heading_source = Some("heading_deg column".into());
    }
    if !track.attitudes.is_empty() {
        track.attitude_source = Some("the roll_deg, pitch_deg and heading_deg columns".into());
    }
    Ok(track)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_rows_and_skips_garbage() {
        let csv = "timestamp_us,lat_deg,lon_deg,alt_m,heading_deg\n\
                   1000000,52.1,5.2,3.0,90\n\
                   2000000,52.1001,5.2,,\n\
                   garbage line\n\
                   3000000,NaN,5.2,,\n\
                   4000000,52.1002,5.2,1,abc\n";
        let t = parse(Path::new("t.csv"), csv.as_bytes()).unwrap();
        assert_eq!(t.fixes.len(), 3);
        assert_eq!(t.headings.len(), 1);
        assert_eq!(t.fixes[1].alt_m, None);
        let w = t.warnings.lines().join("\n");
        assert!(w.contains("t.csv:4") && w.contains("t.csv:5") && w.contains("t.csv:6"), "{w}");
    }

    /// The optional accuracy columns: `h_accuracy_m` (the horizontal RMS) before `hdop`;
    /// an empty, garbage or negative value states nothing.
    #[test]
    fn the_accuracy_columns_are_read() {
        let csv = "timestamp_us,lat_deg,lon_deg,alt_m,heading_deg,h_accuracy_m,hdop\n\
                   1000000,52.1,5.2,,,4.0,0.9\n\
                   2000000,52.1,5.2,,,,1.2\n\
                   3000000,52.1,5.2,,,x,\n\
                   4000000,52.1,5.2,,,-1,\n";
        let t = parse(Path::new("t.csv"), csv.as_bytes()).unwrap();
        assert_eq!(t.fixes.len(), 4);
        assert_eq!(t.fix_sd_m.len(), 2, "{:?}", t.fix_sd_m);
        assert!((t.fix_sd_m[0].1 - 4.0 / std::f64::consts::SQRT_2).abs() < 1e-9);
        assert!((t.fix_sd_m[1].1 - 1.2 * crate::gps::CONSUMER_UERE_M / std::f64::consts::SQRT_2).abs() < 1e-9);
    }

    #[test]
    fn missing_column_is_an_error() {
        let e = parse(Path::new("t.csv"), b"timestamp_us,lat_deg\n1,2\n").unwrap_err().to_string();
        assert!(e.contains("t.csv") && e.contains("lon_deg"), "{e}");
        assert!(parse(Path::new("t.csv"), b"").is_err());
    }
}
