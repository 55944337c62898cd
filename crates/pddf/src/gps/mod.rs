//! The platform's track: GPS fixes and headings from track CSV, GPX or NMEA files.
//!
//! A [`Track`] is what a file said, in WGS84 and UNIX microseconds: position fixes (with
//! height when known) and, separately, heading samples (degrees clockwise from true
//! north), because a chartplotter sends heading at 10 Hz and position at 1 Hz. Files are
//! read whole (a day of 1 Hz fixes is a few megabytes). [`pose`] turns a track into the
//! local frame and interpolates position and heading at any bearing's timestamp.
//!
//! Bad rows never stop a read: they are skipped with a warning naming the file and line
//! (see [`Track::warnings`]); a file with no usable fix, or a CSV without the required
//! columns, is an error. Fixes out of time order are sorted, with a warning.

pub mod csv;
pub mod gpx;
pub mod live;
pub mod nmea;
pub mod pose;

pub use pose::{Pose, PoseTrack, TrackOptions};

use crate::error::{Error, Result, Warnings};
use std::path::Path;

/// One position fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    /// UNIX time, µs.
    pub timestamp_us: i64,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Height, m, when the file gives it.
    pub alt_m: Option<f64>,
}

/// One heading sample: the platform's heading, degrees clockwise from true north.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingSample {
    /// UNIX time, µs.
    pub timestamp_us: i64,
    /// Heading, degrees true.
    pub heading_deg: f64,
}

/// The receiver's own course over ground at one instant (NMEA RMC or VTG, GPX): which way
/// the platform was going and how fast. A receiver measures it from the satellites'
/// Doppler shifts, so it is far steadier than a course from differenced fixes (a
/// tenth of a metre per second against a metre of position noise per fix).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CourseSample {
    /// UNIX time, µs.
    pub timestamp_us: i64,
    /// Course over ground, degrees clockwise from true north; `None` where the receiver
    /// wrote a speed without a course (most do when standing still).
    pub course_deg: Option<f64>,
    /// Speed over ground, m/s.
    pub speed_mps: f64,
}

/// What a track file held.
#[derive(Debug, Clone, Default)]
pub struct Track {
    /// Position fixes, in time order, no two at the same time.
    pub fixes: Vec<Fix>,
    /// Heading samples from the file (track CSV column, NMEA HDT, or HDG corrected to
    /// true with its variation), in time order; empty when the file has none.
    pub headings: Vec<HeadingSample>,
    /// Where the headings came from, for messages ("HDT", "HDG + variation", "file").
    pub heading_source: Option<String>,
    /// The receiver's course over ground (NMEA RMC, else VTG; GPX `<course>` and
    /// `<speed>`), in time order; empty when
    /// the file has none. Where the file has no heading, the pose's course over ground
    /// comes from these rather than from the fixes ([`pose`]).
    pub courses: Vec<CourseSample>,
    /// Rows skipped or repaired while reading.
    pub warnings: Warnings,
}

impl Track {
    /// Sorts fixes, headings and courses by time (warning when fixes were not), drops duplicate
    /// times, and checks that a fix is left.
    pub fn finish(mut self, path: &Path) -> Result<Track> {
        let name = path.display();
        if self.fixes.windows(2).any(|w| w[1].timestamp_us < w[0].timestamp_us) {
            self.warnings.push(format!("{name}: fixes are out of time order; sorted them"));
            self.fixes.sort_by_key(|f| f.timestamp_us);
        }
        let before = self.fixes.len();
        self.fixes.dedup_by_key(|f| f.timestamp_us);
        if self.fixes.len() < before {
            self.warnings.push(format!("{name}: {} fixes repeat a time; kept the first", before - self.fixes.len()));
        }
        if self.headings.windows(2).any(|w| w[1].timestamp_us < w[0].timestamp_us) {
            self.headings.sort_by_key(|h| h.timestamp_us);
        }
        self.headings.dedup_by_key(|h| h.timestamp_us);
        if self.courses.windows(2).any(|w| w[1].timestamp_us < w[0].timestamp_us) {
            self.courses.sort_by_key(|c| c.timestamp_us);
        }
        self.courses.dedup_by_key(|c| c.timestamp_us);
        if self.fixes.is_empty() {
            return Err(Error::format(path, "no usable position fix in the file"));
        }
        Ok(self)
    }

    /// Replaces the track's headings within the span of `headings` by them (a separate
    /// heading source overrides the track's where both exist); `source` names it.
    pub fn override_headings(&mut self, headings: Vec<HeadingSample>, source: &str) {
        let (Some(a), Some(b)) = (headings.first(), headings.last()) else { return };
        let (a, b) = (a.timestamp_us, b.timestamp_us);
        self.headings.retain(|h| h.timestamp_us < a || h.timestamp_us > b);
        self.headings.extend(headings);
        self.headings.sort_by_key(|h| h.timestamp_us);
        self.heading_source = Some(source.to_string());
    }

    /// Time span of the fixes, µs.
    pub fn span_us(&self) -> (i64, i64) {
        (self.fixes.first().map_or(0, |f| f.timestamp_us), self.fixes.last().map_or(0, |f| f.timestamp_us))
    }
}

/// Which parser reads a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackFormat {
    /// Track CSV (docs/reference.md).
    Csv,
    /// GPX 1.0/1.1.
    Gpx,
    /// NMEA 0183 log.
    Nmea,
    /// A KrakenSDR DoA CSV: the station's position and heading on every row.
    Kraken,
}

impl TrackFormat {
    /// Guesses the format from the extension, then from the first non-blank bytes.
    pub fn detect(path: &Path, head: &[u8]) -> TrackFormat {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        let text = String::from_utf8_lossy(head);
        let first = text.lines().map(str::trim).find(|l| !l.is_empty() && !l.starts_with('#')).unwrap_or("");
        let kraken = crate::bearing::kraken::starts_like_kraken(first);
        match ext.as_str() {
            "gpx" => return TrackFormat::Gpx,
            "nmea" | "nma" | "log" => return TrackFormat::Nmea,
            "csv" if kraken => return TrackFormat::Kraken,
            "csv" => return TrackFormat::Csv,
            _ => {}
        }
        if kraken {
            TrackFormat::Kraken
        } else if first.starts_with("<?xml") || first.starts_with("<gpx") {
            TrackFormat::Gpx
        } else if first.starts_with('$') || first.starts_with('!') {
            TrackFormat::Nmea
        } else {
            TrackFormat::Csv
        }
    }
}

/// Reads a track file of any supported format.
pub fn load_track(path: &Path) -> Result<Track> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let head = &bytes[..bytes.len().min(4096)];
    let track = match TrackFormat::detect(path, head) {
        TrackFormat::Csv => csv::parse(path, &bytes)?,
        TrackFormat::Gpx => gpx::parse(path, &bytes)?,
        TrackFormat::Nmea => nmea::parse(path, &bytes)?,
        TrackFormat::Kraken => crate::bearing::kraken::track(path, &String::from_utf8_lossy(&bytes))?,
    };
    track.finish(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_formats() {
        let p = Path::new("x.dat");
        assert_eq!(TrackFormat::detect(p, b"<?xml version"), TrackFormat::Gpx);
        assert_eq!(TrackFormat::detect(p, b"# comment\n$GPRMC,1"), TrackFormat::Nmea);
        assert_eq!(TrackFormat::detect(p, b"timestamp_us,lat_deg"), TrackFormat::Csv);
        assert_eq!(TrackFormat::detect(Path::new("a.GPX"), b""), TrackFormat::Gpx);
    }

    #[test]
    fn finish_sorts_and_rejects_empty() {
        let f = |t| Fix { timestamp_us: t, lat_deg: 1.0, lon_deg: 2.0, alt_m: None };
        let t = Track { fixes: vec![f(3), f(1), f(1), f(2)], ..Default::default() };
        let t = t.finish(Path::new("t.csv")).unwrap();
        assert_eq!(t.fixes.iter().map(|f| f.timestamp_us).collect::<Vec<_>>(), vec![1, 2, 3]);
        assert_eq!(t.warnings.len(), 2);
        let e = Track::default().finish(Path::new("t.csv")).unwrap_err().to_string();
        assert!(e.contains("t.csv") && e.contains("no usable"), "{e}");
    }
}
