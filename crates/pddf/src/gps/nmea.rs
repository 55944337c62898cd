//! NMEA 0183 logs: positions from RMC/GGA (dated by RMC or ZDA), heading from HDT, or
//! from HDG made true with its magnetic variation (or RMC's when HDG has none), and the
//! receiver's course and speed over ground from RMC (else VTG, stamped with the timed
//! sentence of its epoch).
//!
//! Framing, checksums and the standard sentences are the `nmea` crate's; HDG, which the
//! crate does not know, is read here from the crate's framed fields. Everything else a
//! chartplotter mixes in (depth, wind, route, satellites, AIS, `#` comments, logger
//! prefixes before the `$`) is skipped. A sentence with a bad checksum or fields that do
//! not parse is skipped with a warning naming the line.
//!
//! Heading sentences carry no time. A heading is stamped by spreading the headings seen
//! between two timed sentences (RMC, GGA, ZDA) evenly over that interval, which is right
//! for a 10 Hz compass between 1 Hz fixes to within one compass period.

use super::{Accuracy, CourseSample, Fix, HeadingSample, Track};
use crate::error::Result;
use chrono::{NaiveDate, NaiveTime, Timelike};
use nmea::sentences::FixType;
use nmea::{ParseResult, SentenceType};
use std::path::Path;

const DAY_US: i64 = 86_400_000_000;

/// Parses an NMEA log held in memory.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Track> {
    let mut st = State::default();
    let text = String::from_utf8_lossy(bytes);
    for (i, raw) in text.lines().enumerate() {
        st.line(path, i + 1, raw);
    }
    st.finish(path)
}

#[derive(Default)]
struct State {
    track: Track,
    date: Option<NaiveDate>,
    /// Fixes whose date is not yet known: time of day in µs.
    undated: Vec<(i64, Fix)>,
    last_time_us: Option<i64>,
    /// Headings (true, degrees) waiting for the next timed sentence.
    pending_hdt: Vec<f64>,
    pending_hdg: Vec<f64>,
    hdt: Vec<HeadingSample>,
    hdg: Vec<HeadingSample>,
    variation_deg: Option<f64>,
    /// The receiver's course from RMC, and from VTG (used where RMC gives none).
    rmc_courses: Vec<CourseSample>,
    vtg_courses: Vec<CourseSample>,
    hdg_without_variation: usize,
    void_fixes: usize,
    /// The receiver's stated errors (time, rank, 1-σ per axis m): GST rank 0, GGA's HDOP 1.
    stated: Vec<(i64, u8, f64)>,
}

/// A latitude within ±90° and a longitude within ±180°, both finite.
fn in_range(lat: f64, lon: f64) -> bool {
    lat.is_finite() && lon.is_finite() && lat.abs() <= 90.0 && lon.abs() <= 180.0
}

fn tod_us(t: NaiveTime) -> i64 {
    t.num_seconds_from_midnight() as i64 * 1_000_000 + (t.nanosecond() as i64 / 1000).min(999_999)
}

fn date_us(d: NaiveDate) -> i64 {
    d.and_hms_opt(0, 0, 0).map_or(0, |dt| dt.and_utc().timestamp_micros())
}

impl State {
    fn line(&mut self, path: &Path, lineno: usize, raw: &str) {
        let name = path.display();
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            return;
        }
        let Some(start) = line.find('$') else {
            if !line.contains('!') {
                self.track.warnings.push(format!("{name}:{lineno}: not an NMEA sentence; skipped"));
            }
            return;
        };
        let s = &line[start..];
        let framed = match nmea::parse_nmea_sentence(s) {
            Ok(f) => f,
            Err(_) => {
                self.track.warnings.push(format!("{name}:{lineno}: malformed NMEA sentence; skipped"));
                return;
            }
        };
        if framed.checksum != framed.calc_checksum() {
            self.track.warnings.push(format!("{name}:{lineno}: NMEA checksum mismatch; sentence skipped"));
            return;
        }
        if framed.message_id == SentenceType::HDG {
            self.hdg_sentence(framed.data);
            return;
        }
        let wanted = matches!(
            framed.message_id,
            SentenceType::RMC
                | SentenceType::GGA
                | SentenceType::ZDA
                | SentenceType::HDT
                | SentenceType::VTG
                | SentenceType::GST
        );
        if !wanted {
            return;
        }
        match nmea::parse_str(s) {
            Ok(ParseResult::RMC(r)) => {
                if let Some(v) = r.magnetic_variation {
                    self.variation_deg = Some(v as f64);
                }
                let Some(t) = r.fix_time.map(tod_us) else { return };
                if let Some(d) = r.fix_date {
                    self.set_date(d, t);
                }
                let valid = r.status_of_fix != nmea::sentences::rmc::RmcStatusOfFix::Invalid;
                self.position(path, lineno, t, valid.then_some((r.lat, r.lon)), None);
                if valid
                    && let Some(sample) = course(r.true_course, r.speed_over_ground)
                    && let Some(t) = self.absolute(t)
                {
                    self.rmc_courses.push(CourseSample { timestamp_us: t, ..sample });
                }
            }
            Ok(ParseResult::VTG(v)) => {
                // VTG carries no time: it follows the timed sentences of its epoch.
                if let (Some(_), Some(t)) = (self.date, self.last_time_us)
                    && let Some(sample) = course(v.true_course, v.speed_over_ground)
                {
                    self.vtg_courses.push(CourseSample { timestamp_us: t, ..sample });
                }
            }
            Ok(ParseResult::GGA(g)) => {
                let Some(t) = g.fix_time.map(tod_us) else { return };
                let valid = !matches!(g.fix_type, None | Some(FixType::Invalid));
                let alt = g.altitude.map(|a| a as f64 + g.geoid_separation.unwrap_or(0.0) as f64);
                self.position(path, lineno, t, valid.then_some((g.latitude, g.longitude)), alt);
                if valid {
                    self.accuracy(t, Accuracy::Hdop(g.hdop.unwrap_or(f32::NAN) as f64), 1);
                }
            }
            Ok(ParseResult::GST(g)) => {
                if let (Some(t), Some(a), Some(b)) = (g.time.map(tod_us), g.lat_sd, g.long_sd) {
                    self.accuracy(t, Accuracy::Gst { lat_sd_m: a as f64, lon_sd_m: b as f64 }, 0);
                }
            }
            Ok(ParseResult::ZDA(z)) => {
                if let Some(t) = z.utc_time.map(tod_us) {
                    if let Some(d) = z.utc_date() {
                        self.set_date(d, t);
                    }
                    self.timed(t);
                }
            }
            Ok(ParseResult::HDT(h)) => {
                if let Some(v) = h.heading.map(|v| v as f64).filter(|v| v.is_finite()) {
                    self.pending_hdt.push(v);
                }
            }
            Ok(_) => {}
            Err(_) => self
                .track
                .warnings
                .push(format!("{name}:{lineno}: fields of {:?} unreadable; skipped", framed.message_id)),
        }
    }

    /// A position sentence at time of day `t` µs: a fix where it is valid (`Some`) and has
    /// both coordinates in range; else a void fix that still tells the time.
    fn position(
        &mut self,
        path: &Path,
        lineno: usize,
        t: i64,
        latlon: Option<(Option<f64>, Option<f64>)>,
        alt: Option<f64>,
    ) {
        match latlon {
            Some((Some(lat), Some(lon))) if !in_range(lat, lon) => self.out_of_range(path, lineno, lat, lon),
            Some((Some(lat), Some(lon))) => self.fix(t, lat, lon, alt, lineno),
            _ => {
                self.void_fixes += 1;
                self.timed(t);
            }
        }
    }

    /// A receiver's statement of its error at time of day `t` µs (dated ones only); `rank`
    /// 0 beats 1 where one fix has both (GST over GGA's HDOP).
    fn accuracy(&mut self, t: i64, a: Accuracy, rank: u8) {
        if let Some(sd) = a.sd_m()
            && let Some(t) = self.absolute(t)
        {
            self.stated.push((t, rank, sd));
        }
    }

    fn out_of_range(&mut self, path: &Path, lineno: usize, lat: f64, lon: f64) {
        self.track.warnings.push(format!(
            "{}:{lineno}: position {lat:.5}, {lon:.5} out of range (±90°, ±180°); sentence skipped",
            path.display()
        ));
    }

    /// HDG: magnetic heading, deviation, E/W, variation, E/W.
    fn hdg_sentence(&mut self, data: &str) {
        let f: Vec<&str> = data.split(',').collect();
        let num = |k: usize| f.get(k).and_then(|s| s.trim().parse::<f64>().ok()).filter(|v| v.is_finite());
        let signed = |k: usize| num(k).map(|v| if f.get(k + 1).map(|s| s.trim()) == Some("W") { -v } else { v });
        let Some(mag) = num(0) else { return };
        let dev = signed(1).unwrap_or(0.0);
        let var = match signed(3).or(self.variation_deg) {
            Some(v) => v,
            None => {
                self.hdg_without_variation += 1;
                0.0
            }
        };
        self.pending_hdg.push(mag + dev + var);
    }

    /// A date arrives with a sentence at time of day `now_tod`: date what came before it.
    fn set_date(&mut self, d: NaiveDate, now_tod: i64) {
        if self.date.is_none() {
            let base = date_us(d);
            // A time logged before midnight, dated by a sentence after it.
            let abs = |tod: i64| base + tod - if tod > now_tod + DAY_US / 2 { DAY_US } else { 0 };
            for (tod, mut fix) in std::mem::take(&mut self.undated) {
                fix.timestamp_us = abs(tod);
                self.track.fixes.push(fix);
            }
            self.last_time_us = self.last_time_us.map(abs);
        }
        self.date = Some(d);
    }

    /// Absolute time for a time of day: the current date, rolled over past midnight.
    fn absolute(&mut self, tod: i64) -> Option<i64> {
        let d = self.date?;
        let mut t = date_us(d) + tod;
        if let Some(last) = self.last_time_us
            && t < last - DAY_US / 2
        {
            t += DAY_US;
            self.date = d.succ_opt();
        }
        Some(t)
    }

    fn timed(&mut self, tod: i64) {
        let Some(t) = self.absolute(tod) else {
            // Undated: headings so far will be spread once a date is known.
            if self.last_time_us.is_none() {
                self.pending_hdt.clear();
                self.pending_hdg.clear();
            }
            self.last_time_us = Some(tod);
            return;
        };
        match self.last_time_us {
            Some(t0) if t > t0 => {
                spread(&mut self.pending_hdt, &mut self.hdt, t0, t);
                spread(&mut self.pending_hdg, &mut self.hdg, t0, t);
                self.last_time_us = Some(t);
            }
            Some(_) => {}
            None => {
                // Headings before the first timed sentence cannot be placed.
                self.pending_hdt.clear();
                self.pending_hdg.clear();
                self.last_time_us = Some(t);
            }
        }
    }

    fn fix(&mut self, tod: i64, lat: f64, lon: f64, alt: Option<f64>, lineno: usize) {
        let fix = Fix { timestamp_us: 0, lat_deg: lat, lon_deg: lon, alt_m: alt };
        match self.absolute(tod) {
            Some(t) => {
                self.track.fixes.push(Fix { timestamp_us: t, ..fix });
                self.track.fix_lines.push((t, lineno));
            }
            None => self.undated.push((tod, fix)),
        }
        self.timed(tod);
    }

    fn finish(mut self, path: &Path) -> Result<Track> {
        let name = path.display();
        if !self.undated.is_empty() {
            self.track.warnings.push(format!(
                "{name}: no RMC or ZDA date anywhere; {} fixes dated 1970-01-01 (times of day kept)",
                self.undated.len()
            ));
            for (tod, f) in self.undated.drain(..) {
                self.track.fixes.push(Fix { timestamp_us: tod, ..f });
            }
        }
        // RMC and GGA of the same second describe one fix: merge them (height from GGA).
        self.track.fixes.sort_by_key(|f| f.timestamp_us);
        let mut merged: Vec<Fix> = Vec::with_capacity(self.track.fixes.len());
        for f in self.track.fixes.drain(..) {
            match merged.last_mut() {
                Some(m) if m.timestamp_us == f.timestamp_us => m.alt_m = m.alt_m.or(f.alt_m),
                _ => merged.push(f),
            }
        }
        self.track.fixes = merged;
        if self.void_fixes > 0 {
            self.track.warnings.push(format!("{name}: {} sentences without a valid fix skipped", self.void_fixes));
        }
        self.stated.sort_by_key(|a| (a.0, a.1));
        self.stated.dedup_by_key(|a| a.0);
        self.track.fix_sd_m = self.stated.iter().map(|&(t, _, sd)| (t, sd)).collect();
        self.track.courses = if self.rmc_courses.is_empty() { self.vtg_courses } else { self.rmc_courses };
        if !self.hdt.is_empty() {
            self.track.headings = self.hdt;
            self.track.heading_source = Some("NMEA HDT (true heading)".into());
        } else if !self.hdg.is_empty() {
            self.track.headings = self.hdg;
            self.track.heading_source = Some("NMEA HDG (magnetic) + variation".into());
            if self.hdg_without_variation > 0 {
                self.track.warnings.push(format!(
                    "{name}: {} HDG sentences without a magnetic variation (none from RMC either): taken as true",
                    self.hdg_without_variation
                ));
            }
        }
        Ok(self.track)
    }
}

/// A course sample (its time still to set) from a sentence's true course, degrees, and
/// speed over ground, knots; `None` without a finite, non-negative speed.
fn course(course_deg: Option<f32>, speed_kn: Option<f32>) -> Option<CourseSample> {
    let speed = speed_kn.map(f64::from).filter(|v| v.is_finite() && *v >= 0.0)?;
    let course_deg = course_deg.map(f64::from).filter(|c| c.is_finite()).map(crate::angle::wrap_360);
    Some(CourseSample { timestamp_us: 0, course_deg, speed_mps: speed * KNOT_MPS })
}

/// One knot, m/s.
const KNOT_MPS: f64 = 1852.0 / 3600.0;

fn spread(pending: &mut Vec<f64>, out: &mut Vec<HeadingSample>, t0: i64, t1: i64) {
    let k = pending.len() as i64;
    for (i, h) in pending.drain(..).enumerate() {
        let t = t0 + (t1 - t0) * (i as i64 + 1) / (k + 1);
        out.push(HeadingSample { timestamp_us: t, heading_deg: crate::angle::wrap_360(h) });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_checksum(body: &str) -> String {
        let c = body.bytes().fold(0u8, |a, b| a ^ b);
        format!("${body}*{c:02X}")
    }

    /// The receiver's stated error: GST's latitude and longitude σ where it writes GST,
    /// else GGA's HDOP at a consumer receiver's range error; a GGA without HDOP states none.
    #[test]
    fn gst_and_hdop_give_the_receivers_accuracy() {
        let lines = [
            with_checksum("GPRMC,120000,A,5251.0094,N,00518.8172,E,5.6,230.5,210818,1.4,E,A"),
            with_checksum("GPGGA,120000,5251.0094,N,00518.8172,E,1,12,0.80,-4,M,46.8,M,,"),
            with_checksum("GPGST,120000,1.5,2.0,1.0,30.0,1.2,1.6,2.5"),
            with_checksum("GPRMC,120001,A,5251.0095,N,00518.8172,E,5.6,230.5,210818,1.4,E,A"),
            with_checksum("GPGGA,120001,5251.0095,N,00518.8172,E,1,12,1.50,-4,M,46.8,M,,"),
            with_checksum("GPRMC,120002,A,5251.0096,N,00518.8172,E,5.6,230.5,210818,1.4,E,A"),
            with_checksum("GPGGA,120002,5251.0096,N,00518.8172,E,1,12,,-4,M,46.8,M,,"),
        ]
        .join("\n");
        let t = parse(Path::new("acc.nmea"), lines.as_bytes()).unwrap();
        assert_eq!(t.fixes.len(), 3);
        assert_eq!(t.fix_sd_m.len(), 2, "{:?}", t.fix_sd_m);
        let gst = ((1.2f64 * 1.2 + 1.6 * 1.6) / 2.0).sqrt();
        assert!((t.fix_sd_m[0].1 - gst).abs() < 1e-6, "{:?}", t.fix_sd_m);
        let hdop = 1.5 * crate::gps::CONSUMER_UERE_M / std::f64::consts::SQRT_2;
        assert!((t.fix_sd_m[1].1 - hdop).abs() < 1e-6, "{:?}", t.fix_sd_m);
        assert_eq!(t.fix_sd_m[0].0, t.fixes[0].timestamp_us);
        assert_eq!(t.fix_sd_m[1].0, t.fixes[1].timestamp_us);
    }

    #[test]
    fn rmc_gga_hdg_with_variation() {
        let lines = [
            "# a comment".to_string(),
            with_checksum("SDHDG,100.0,,,1.5,E"),
            with_checksum("GPGGA,235959,5251.0094,N,00518.8172,E,1,12,0.60,-4,M,46.8,M,,"),
            with_checksum("SDHDG,100.0,,,1.5,E"),
            with_checksum("GPRMC,000000,A,5251.0093,N,00518.8170,E,5.6,230.5,210818,1.4,E,A"),
            with_checksum("SDHDG,101.0,,,,"),
            with_checksum("WIMWV,57.5,R,13.0,N,A"),
            "$GPRMC,000001,A,5251.0093,N,00518.8170,E,5.6,230.5,210818,1.4,E,A*00".to_string(),
            "random garbage".to_string(),
            with_checksum("GPRMC,000001,A,5251.0000,N,00518.8000,E,5.6,230.5,210818,1.4,E,A"),
        ];
        let t = parse(Path::new("b.nmea"), lines.join("\r\n").as_bytes()).unwrap().finish(Path::new("b.nmea")).unwrap();
        assert_eq!(t.fixes.len(), 3, "{:?}", t.fixes);
        // The GGA before midnight is dated the day before the RMC's date.
        assert_eq!(t.fixes[1].timestamp_us - t.fixes[0].timestamp_us, 1_000_000);
        assert!((t.fixes[0].alt_m.unwrap() - 42.8).abs() < 1e-4);
        assert_eq!(t.headings.len(), 2);
        assert!((t.headings[0].heading_deg - 101.5).abs() < 1e-9);
        // No variation in the HDG: RMC's 1.4° E is used.
        assert!((t.headings[1].heading_deg - 102.4).abs() < 1e-4);
        let w = t.warnings.lines().join("\n");
        assert!(w.contains("b.nmea:8") && w.contains("checksum"), "{w}");
        assert!(w.contains("b.nmea:9"), "{w}");
        // The receiver's course and speed from the two good RMC.
        assert_eq!(t.courses.len(), 2, "{:?}", t.courses);
        assert_eq!(t.courses[0].timestamp_us, t.fixes[1].timestamp_us);
        assert_eq!(t.courses[0].course_deg, Some(230.5));
        assert!((t.courses[0].speed_mps - 5.6 * 1852.0 / 3600.0).abs() < 1e-6);
    }

    /// GGA with VTG and no RMC (dated by ZDA): the course from VTG, stamped with its
    /// epoch's fix; a VTG without a course keeps its speed; one before any date is dropped.
    #[test]
    fn vtg_gives_the_course_where_rmc_does_not() {
        let lines = [
            with_checksum("GPVTG,10.0,T,,M,3.0,N,5.6,K,A"),
            with_checksum("GPZDA,120000.00,20,08,2018,00,00"),
            with_checksum("GPGGA,120001,5251.0094,N,00518.8172,E,1,12,0.60,-4,M,46.8,M,,"),
            with_checksum("GPVTG,90.0,T,,M,2.0,N,3.7,K,A"),
            with_checksum("GPGGA,120002,5251.0094,N,00518.8272,E,1,12,0.60,-4,M,46.8,M,,"),
            with_checksum("GPVTG,,T,,M,0.1,N,0.2,K,A"),
        ];
        let t = parse(Path::new("v.nmea"), lines.join("\n").as_bytes()).unwrap().finish(Path::new("v.nmea")).unwrap();
        assert_eq!(t.fixes.len(), 2);
        assert_eq!(t.courses.len(), 2, "{:?}", t.courses);
        assert_eq!(t.courses[0].timestamp_us, t.fixes[0].timestamp_us);
        assert_eq!(t.courses[0].course_deg, Some(90.0));
        assert!((t.courses[0].speed_mps - 2.0 * 1852.0 / 3600.0).abs() < 1e-6);
        assert_eq!(t.courses[1].course_deg, None);
        assert_eq!(t.courses[1].timestamp_us, t.fixes[1].timestamp_us);
    }
}
