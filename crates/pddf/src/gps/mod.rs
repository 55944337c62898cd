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

pub mod attitude;
pub mod course;
pub mod csv;
pub mod dataflash;
pub mod gpx;
pub mod live;
pub mod mavlink;
pub mod nmea;
pub mod pose;
pub mod ulog;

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
    /// The file's line of each fix, by its time (where the reader knows it), for the
    /// warnings about fixes left out.
    pub fix_lines: Vec<(i64, usize)>,
    /// The receiver's own statement of its horizontal error, by fix time, where the file
    /// has one: 1-σ per axis, m ([`Accuracy`]). Sorted by time by [`Track::finish`].
    pub fix_sd_m: Vec<(i64, f64)>,
    /// The platform's whole attitude at its own rate (a flight log, an attitude CSV), in
    /// time order; empty when the file has none. Where present, the heading and the
    /// array's tilt come from it ([`pose`]).
    pub attitudes: Vec<attitude::AttitudeSample>,
    /// Where the attitude came from, for messages ("ULog vehicle_attitude, 200 Hz").
    pub attitude_source: Option<String>,
    /// The altitude of the log's home position, m above mean sea level, where it has one:
    /// the ground the aircraft took off from.
    pub home_alt_m: Option<f64>,
}

/// The 1-σ range error (UERE) of a consumer code receiver, m: with it a dilution of
/// precision becomes a position error (`HDOP × UERE` horizontal RMS, `/√2` per axis).
/// u-blox and Garmin state 2.5 m CEP (50 % of fixes within) in open sky, which is 2.1 m
/// per axis at HDOP 1; 3 m gives that.
pub const CONSUMER_UERE_M: f64 = 3.0;

/// A receiver's statement of its error for one fix, turned into a 1-σ per axis, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Accuracy {
    /// NMEA GST: the standard deviations of the latitude and longitude errors, m.
    Gst {
        /// Latitude error 1-σ, m.
        lat_sd_m: f64,
        /// Longitude error 1-σ, m.
        lon_sd_m: f64,
    },
    /// A horizontal dilution of precision (NMEA GGA, GPX `<hdop>`).
    Hdop(f64),
    /// A position dilution of precision (GPX `<pdop>` without `<hdop>`): it holds the
    /// vertical too, so it overstates the horizontal error, about 1.5–2×.
    Pdop(f64),
    /// A horizontal accuracy in metres, as phones and flight logs give it (`eph`, the
    /// track CSV's `h_accuracy_m`): taken as the horizontal RMS.
    Metres(f64),
}

impl Accuracy {
    /// The 1-σ per axis, m; `None` when not a positive finite number.
    pub fn sd_m(self) -> Option<f64> {
        let s = match self {
            Accuracy::Gst { lat_sd_m, lon_sd_m } => ((lat_sd_m * lat_sd_m + lon_sd_m * lon_sd_m) / 2.0).sqrt(),
            Accuracy::Hdop(d) | Accuracy::Pdop(d) => d * CONSUMER_UERE_M / std::f64::consts::SQRT_2,
            Accuracy::Metres(m) => m / std::f64::consts::SQRT_2,
        };
        (s.is_finite() && s > 0.0).then_some(s)
    }
}

/// The fastest a platform is taken to move between two fixes, m/s (540 km/h: faster than
/// any drone, car or boat that carries an array). A fix that only a faster one could have
/// reached is a stray.
pub const MAX_SPEED_MPS: f64 = 150.0;
/// A jump smaller than this (m) is never a stray, whatever the speed: fixes at 10 Hz with
/// metres of noise have high apparent speeds.
pub const MIN_STRAY_M: f64 = 200.0;

/// The distance between two fixes, m (haversine on the mean earth radius).
fn fix_distance_m(a: &Fix, b: &Fix) -> f64 {
    let k = std::f64::consts::PI / 180.0;
    let (p1, p2) = (a.lat_deg * k, b.lat_deg * k);
    let (dp, dl) = (p2 - p1, (b.lon_deg - a.lon_deg) * k);
    let h = (dp / 2.0).sin().powi(2) + p1.cos() * p2.cos() * (dl / 2.0).sin().powi(2);
    2.0 * 6_371_008.8 * h.sqrt().min(1.0).asin()
}

/// Which of `fixes` (in time order) are strays, with why: `0,0` (a receiver before its
/// first fix), or a fix that the platform cannot have reached from its neighbours
/// (faster than [`MAX_SPEED_MPS`] over more than [`MIN_STRAY_M`]: a jump, a sign flip, a
/// hemisphere's `W` for `E`). The walk starts at the fix nearest the fixes' median (so a
/// stray at the start cannot anchor it) and goes both ways, each fix checked against the
/// last one kept.
pub fn stray_fixes(fixes: &[Fix]) -> Vec<(usize, String)> {
    let mut out: Vec<(usize, String)> = Vec::new();
    let zero = |f: &Fix| f.lat_deg.abs() < 1e-7 && f.lon_deg.abs() < 1e-7;
    let ok: Vec<usize> = (0..fixes.len()).filter(|&i| !zero(&fixes[i])).collect();
    for i in (0..fixes.len()).filter(|&i| zero(&fixes[i])) {
        out.push((i, "at 0,0 (a receiver before its first fix)".into()));
    }
    if ok.is_empty() {
        return Vec::new();
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mlat = median(&mut ok.iter().map(|&i| fixes[i].lat_deg).collect());
    let mlon = median(&mut ok.iter().map(|&i| fixes[i].lon_deg).collect());
    let mid = Fix { timestamp_us: 0, lat_deg: mlat, lon_deg: mlon, alt_m: None };
    let start = (0..ok.len())
        .min_by(|&a, &b| fix_distance_m(&fixes[ok[a]], &mid).total_cmp(&fix_distance_m(&fixes[ok[b]], &mid)));
    let Some(start) = start else { return out };
    let mut walk = |order: &mut dyn Iterator<Item = usize>| {
        let mut last = ok[start];
        for k in order {
            let i = ok[k];
            let (a, b) = (&fixes[last], &fixes[i]);
            let d = fix_distance_m(a, b);
            let dt = ((b.timestamp_us - a.timestamp_us).abs() as f64 * 1e-6).max(1e-3);
            if d > MIN_STRAY_M && d / dt > MAX_SPEED_MPS {
                out.push((
                    i,
                    format!(
                        "{:.0} km from its neighbours in {dt:.0} s ({:.0} m/s): a jump no platform makes",
                        d / 1e3,
                        d / dt
                    ),
                ));
            } else {
                last = i;
            }
        }
    };
    walk(&mut (start + 1..ok.len()));
    walk(&mut (0..start).rev());
    out.sort_by_key(|x| x.0);
    out
}

impl Track {
    /// Leaves out the stray fixes ([`stray_fixes`]), each said with the file's line
    /// where the reader knows it (the first five, then a count).
    fn drop_strays(&mut self, path: &Path) {
        let strays = stray_fixes(&self.fixes);
        if strays.is_empty() {
            return;
        }
        self.fix_lines.sort_by_key(|l| l.0);
        let line_of = |t: i64| {
            let k = self.fix_lines.partition_point(|l| l.0 < t);
            self.fix_lines.get(k).filter(|l| l.0 == t).map(|l| l.1)
        };
        for (i, why) in strays.iter().take(5) {
            let f = &self.fixes[*i];
            let at = match line_of(f.timestamp_us) {
                Some(l) => format!("{}:{l}", path.display()),
                None => format!("{} (fix at {} µs)", path.display(), f.timestamp_us),
            };
            self.warnings.push(format!("{at}: fix {:.6}, {:.6} left out: {why}", f.lat_deg, f.lon_deg));
        }
        if strays.len() > 5 {
            self.warnings.push(format!("{}: … and {} more stray fixes left out", path.display(), strays.len() - 5));
        }
        let drop: std::collections::HashSet<usize> = strays.iter().map(|s| s.0).collect();
        let mut k = 0;
        self.fixes.retain(|_| {
            k += 1;
            !drop.contains(&(k - 1))
        });
    }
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
        if self.attitudes.windows(2).any(|w| w[1].timestamp_us < w[0].timestamp_us) {
            self.attitudes.sort_by_key(|a| a.timestamp_us);
        }
        self.attitudes.dedup_by_key(|a| a.timestamp_us);
        self.drop_strays(path);
        self.fix_sd_m.sort_by_key(|a| a.0);
        self.fix_sd_m.dedup_by_key(|a| a.0);
        if self.fixes.is_empty() {
            return Err(Error::format(path, "no usable position fix in the file"));
        }
        Ok(self)
    }

    /// Replaces the track's headings within the span of `headings` by them (a separate
    /// heading source overrides the track's where both exist); `source` names it.
    pub fn override_headings(&mut self, headings: Vec<HeadingSample>, source: &str) {
        if override_span(&mut self.headings, headings, |h| h.timestamp_us) {
            self.heading_source = Some(source.to_string());
        }
    }

    /// Replaces the track's attitude within the span of `attitudes` by them, as
    /// [`Track::override_headings`] does the headings; nothing when `attitudes` is empty.
    pub fn override_attitudes(&mut self, attitudes: Vec<attitude::AttitudeSample>, source: &str) {
        if override_span(&mut self.attitudes, attitudes, |a| a.timestamp_us) {
            self.attitude_source = Some(source.to_string());
        }
    }

    /// The median of the receiver's stated errors over the fixes between `span_us`
    /// (all of them for `None`), 1-σ per axis, m; `None` where the file states none.
    pub fn stated_sd_m(&self, span_us: Option<(i64, i64)>) -> Option<f64> {
        let (a, b) = span_us.unwrap_or((i64::MIN, i64::MAX));
        let mut v: Vec<f64> = self.fix_sd_m.iter().filter(|x| (a..=b).contains(&x.0)).map(|x| x.1).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        Some(v[v.len() / 2])
    }

    /// Time span of the fixes, µs.
    pub fn span_us(&self) -> (i64, i64) {
        (self.fixes.first().map_or(0, |f| f.timestamp_us), self.fixes.last().map_or(0, |f| f.timestamp_us))
    }
}

/// Replaces the samples of `old` within the span of `new` (in time order) by `new`, and
/// sorts by time; false (nothing done) when `new` is empty.
fn override_span<T>(old: &mut Vec<T>, new: Vec<T>, t: impl Fn(&T) -> i64) -> bool {
    let (Some(a), Some(b)) = (new.first().map(&t), new.last().map(&t)) else { return false };
    old.retain(|x| t(x) < a || t(x) > b);
    old.extend(new);
    old.sort_by_key(&t);
    true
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
    /// A PX4 ULog flight log (recognised by its header, whatever its name).
    Ulog,
    /// A MAVLink telemetry log (`.tlog`: each message after its 8-byte UNIX time stamp).
    Tlog,
    /// An ArduPilot DataFlash log (`.bin`: an FMT message first).
    Dataflash,
}

impl TrackFormat {
    /// Guesses the format from the extension, then from the first non-blank bytes.
    pub fn detect(path: &Path, head: &[u8]) -> TrackFormat {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        let text = String::from_utf8_lossy(head);
        let first = text.lines().map(str::trim).find(|l| !l.is_empty() && !l.starts_with('#')).unwrap_or("");
        let kraken = crate::bearing::kraken::starts_like_kraken(first);
        if ulog::starts_like_ulog(head) {
            return TrackFormat::Ulog;
        }
        if mavlink::starts_like_tlog(head) {
            return TrackFormat::Tlog;
        }
        if dataflash::starts_like_dataflash(head) {
            return TrackFormat::Dataflash;
        }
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
    let mut head = [0u8; 16];
    let n = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .map_err(|e| Error::io(path, e))?;
    if ulog::starts_like_ulog(&head[..n]) {
        // Binary and large: read as a stream.
        return ulog::load(path)?.finish(path);
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let head = &bytes[..bytes.len().min(4096)];
    let track = match TrackFormat::detect(path, head) {
        TrackFormat::Csv => csv::parse(path, &bytes)?,
        TrackFormat::Gpx => gpx::parse(path, &bytes)?,
        TrackFormat::Nmea => nmea::parse(path, &bytes)?,
        TrackFormat::Kraken => crate::bearing::kraken::track(path, &String::from_utf8_lossy(&bytes))?,
        TrackFormat::Ulog => ulog::read(path, &bytes[..])?,
        TrackFormat::Tlog => mavlink::read_tlog(path, &bytes)?,
        TrackFormat::Dataflash => dataflash::read(path, &bytes)?,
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

    /// Strays: a wrong first fix cannot anchor the walk, a run of sign-flipped fixes is
    /// left out whole, and a genuine fast drive (40 m/s), a long gap and 10 Hz fixes
    /// with metres of noise are kept.
    #[test]
    fn stray_fixes_are_found_and_real_motion_is_kept() {
        let at = |t: i64, north_m: f64| Fix {
            timestamp_us: t * 1_000_000,
            lat_deg: 52.0 + north_m / 111_195.0,
            lon_deg: 5.0,
            alt_m: None,
        };
        // A drive north at 40 m/s, one fix a second, a 10-minute gap, on again.
        let mut v: Vec<Fix> = (0..60).map(|t| at(t, 40.0 * t as f64)).collect();
        v.extend((660..700).map(|t| at(t, 40.0 * t as f64)));
        assert!(stray_fixes(&v).is_empty());
        // 10 Hz with ±3 m of noise, standing still.
        let noisy: Vec<Fix> = (0..100)
            .map(|k| Fix {
                timestamp_us: k * 100_000,
                lat_deg: 52.0 + ((k * 7919) % 7) as f64 * 5e-6,
                lon_deg: 5.0,
                alt_m: None,
            })
            .collect();
        assert!(stray_fixes(&noisy).is_empty());
        // The first fix 5° off; fixes 20–24 with the longitude's sign flipped; a 0,0.
        let mut bad = v.clone();
        bad[0].lat_deg += 5.0;
        for f in &mut bad[20..25] {
            f.lon_deg = -f.lon_deg;
        }
        bad[40].lat_deg = 0.0;
        bad[40].lon_deg = 0.0;
        let found: Vec<usize> = stray_fixes(&bad).into_iter().map(|x| x.0).collect();
        assert_eq!(found, [0, 20, 21, 22, 23, 24, 40]);
    }
}
