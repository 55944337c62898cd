//! GPX tracks (and routes or waypoints with times), read with the `xml-rs` pull parser.
//!
//! Every `<trkpt>`, `<rtept>` or `<wpt>` with a position and a time becomes a fix. The
//! reader keeps going where a whole-document GPX parser (the `gpx` crate, used before)
//! stops: a point with a bad position, a typo in its `<time>`, or no time is skipped and
//! named (`file:line: point N`), and a document cut short or broken keeps the points
//! before the break. Only a file with no usable point is refused. GPX carries no
//! heading, so the heading comes from the course over ground: the receiver's own where
//! the points carry a `<speed>` (m/s) and `<course>` (degrees true), as GPX 1.0 and
//! Garmin's TrackPointExtension v2 write them, else the fixes'. The parser expands no
//! entities beyond XML's five, so an "XML bomb" stays small.

use super::{Accuracy, CourseSample, Fix, Track};
use crate::error::{Error, Result};
use crate::iq::{TIME_RANGE_US, parse_start_time};
use std::path::Path;
use xml::common::Position;
use xml::reader::{EventReader, ParserConfig, XmlEvent};

/// A point being read: its number, line, attributes, and the text of its children.
#[derive(Default)]
struct Pending {
    index: usize,
    line: u64,
    lat: Option<String>,
    lon: Option<String>,
    ele: Option<String>,
    time: Option<String>,
    course: Option<String>,
    speed: Option<String>,
    hdop: Option<String>,
    pdop: Option<String>,
}

/// Parses a GPX document held in memory.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Track> {
    let name = path.display();
    let cfg = ParserConfig::new().trim_whitespace(true).ignore_comments(true);
    let mut rd = EventReader::new_with_config(bytes, cfg);
    let mut track = Track::default();
    let (mut points, mut untimed) = (0usize, 0usize);
    let mut pt: Option<Pending> = None;
    let mut child: Option<String> = None;
    let mut saw_gpx = false;
    loop {
        let ev = match rd.next() {
            Ok(ev) => ev,
            Err(e) => {
                let at = e.position().row + 1;
                if !saw_gpx || (track.fixes.is_empty() && points == 0) {
                    return Err(Error::format(path, format!("line {at}: not a readable GPX file: {}", e.msg())));
                }
                track.warnings.push(format!(
                    "{name}:{at}: the XML breaks off here ({}); the {} points before it are kept",
                    e.msg(),
                    points
                ));
                break;
            }
        };
        // (The position of the event just read.)
        let line = rd.position().row + 1;
        match ev {
            XmlEvent::StartElement { name: n, attributes, .. } => match n.local_name.as_str() {
                "gpx" => saw_gpx = true,
                "trkpt" | "rtept" | "wpt" => {
                    points += 1;
                    let attr = |k: &str| attributes.iter().find(|a| a.name.local_name == k).map(|a| a.value.clone());
                    pt =
                        Some(Pending { index: points, line, lat: attr("lat"), lon: attr("lon"), ..Default::default() });
                }
                other if pt.is_some() => child = Some(other.to_string()),
                _ => {}
            },
            XmlEvent::Characters(t) | XmlEvent::CData(t) => {
                if let (Some(p), Some(c)) = (pt.as_mut(), child.as_deref()) {
                    match c {
                        "ele" => p.ele = Some(t),
                        "time" => p.time = Some(t),
                        "course" => p.course = Some(t),
                        "speed" => p.speed = Some(t),
                        "hdop" => p.hdop = Some(t),
                        "pdop" => p.pdop = Some(t),
                        _ => {}
                    }
                }
            }
            XmlEvent::EndElement { name: n } => match n.local_name.as_str() {
                "trkpt" | "rtept" | "wpt" => {
                    if let Some(p) = pt.take() {
                        point(&name.to_string(), p, &mut track, &mut untimed);
                    }
                    child = None;
                }
                _ => child = None,
            },
            XmlEvent::EndDocument => break,
            _ => {}
        }
    }
    if !saw_gpx {
        return Err(Error::format(path, "not a GPX file (no <gpx> element)"));
    }
    if untimed > 0 {
        track.warnings.push(format!(
            "{name}: {untimed} of {points} points have no <time> and were skipped (a bearing cannot be placed \
             against a point without a time)"
        ));
    }
    if track.fixes.is_empty() {
        return Err(Error::format(
            path,
            format!(
                "no usable point: {points} points, {untimed} without a <time>{} (a track needs a time at \
                 each point to place bearings against)",
                if points == 0 { " (no <trkpt>, <rtept> or <wpt>)" } else { "" }
            ),
        ));
    }
    Ok(track)
}

/// One point, checked: a fix, or a warning with its place.
fn point(name: &str, p: Pending, track: &mut Track, untimed: &mut usize) {
    let at = format!("{name}:{}: point {}", p.line, p.index);
    let num = |s: &Option<String>| s.as_deref().and_then(|v| v.trim().parse::<f64>().ok()).filter(|v| v.is_finite());
    let (Some(lat), Some(lon)) = (num(&p.lat), num(&p.lon)) else {
        track.warnings.push(format!("{at}: lat/lon missing or not numbers; skipped"));
        return;
    };
    if lat.abs() > 90.0 || lon.abs() > 180.0 {
        track.warnings.push(format!("{at}: lat {lat}, lon {lon} out of range (±90°, ±180°); skipped"));
        return;
    }
    let Some(ts) = p.time.as_deref() else {
        *untimed += 1;
        return;
    };
    let t = match parse_start_time(ts) {
        Ok(t) if (TIME_RANGE_US.0..=TIME_RANGE_US.1).contains(&t) => t,
        _ => {
            track.warnings.push(format!("{at}: <time> '{}' is not an ISO 8601 time; skipped", ts.trim()));
            return;
        }
    };
    let alt = num(&p.ele);
    track.fixes.push(Fix { timestamp_us: t, lat_deg: lat, lon_deg: lon, alt_m: alt });
    track.fix_lines.push((t, p.line as usize));
    let stated = num(&p.hdop).map(Accuracy::Hdop).or(num(&p.pdop).map(Accuracy::Pdop));
    if let Some(sd) = stated.and_then(Accuracy::sd_m) {
        track.fix_sd_m.push((t, sd));
    }
    if let Some(speed) = num(&p.speed).filter(|v| *v >= 0.0) {
        let course_deg = num(&p.course).map(crate::angle::wrap_360);
        track.courses.push(CourseSample { timestamp_us: t, course_deg, speed_mps: speed });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_points_with_times() {
        let doc = r#"<?xml version="1.0" encoding="UTF-8"?>
<gpx version="1.1" creator="test" xmlns="http://www.topografix.com/GPX/1/1">
 <trk><trkseg>
  <trkpt lat="37.5" lon="-122.0"><ele>10</ele><time>2017-07-29T14:46:35Z</time></trkpt>
  <trkpt lat="37.5001" lon="-122.0"><time>2017-07-29T14:46:36.500Z</time></trkpt>
  <trkpt lat="37.5002" lon="-122.0"></trkpt>
 </trkseg></trk></gpx>"#;
        let t = parse(Path::new("w.gpx"), doc.as_bytes()).unwrap();
        assert_eq!(t.fixes.len(), 2);
        assert_eq!(t.fixes[1].timestamp_us - t.fixes[0].timestamp_us, 1_500_000);
        assert_eq!(t.fixes[0].alt_m, Some(10.0));
        assert_eq!(t.warnings.len(), 1);
    }

    /// GPX 1.0's `<course>` and `<speed>`, and Garmin's TrackPointExtension v2 speed and
    /// course, are the receiver's course; a point with a course and no speed gives none.
    #[test]
    fn the_receivers_course_and_speed_are_read() {
        let doc = r#"<gpx version="1.0" xmlns:gpxtpx="http://www.garmin.com/xmlschemas/TrackPointExtension/v2">
<trk><trkseg>
<trkpt lat="37.5" lon="-122.0"><time>2017-07-29T14:46:35Z</time><course>361.5</course><speed>1.25</speed></trkpt>
<trkpt lat="37.5" lon="-122.0"><time>2017-07-29T14:46:36Z</time><extensions><gpxtpx:TrackPointExtension>
<gpxtpx:speed>0.1</gpxtpx:speed></gpxtpx:TrackPointExtension></extensions></trkpt>
<trkpt lat="37.5" lon="-122.0"><time>2017-07-29T14:46:37Z</time><course>90</course></trkpt>
</trkseg></trk></gpx>"#;
        let t = parse(Path::new("w.gpx"), doc.as_bytes()).unwrap();
        assert_eq!(t.fixes.len(), 3);
        assert_eq!(t.courses.len(), 2, "{:?}", t.courses);
        assert_eq!(t.courses[0].timestamp_us, t.fixes[0].timestamp_us);
        assert!((t.courses[0].course_deg.unwrap() - 1.5).abs() < 1e-9 && t.courses[0].speed_mps == 1.25);
        assert_eq!((t.courses[1].course_deg, t.courses[1].speed_mps), (None, 0.1));
    }

    /// `<hdop>`, else `<pdop>`, as the receiver's accuracy; neither, none.
    #[test]
    fn hdop_and_pdop_are_the_receivers_accuracy() {
        let doc = r#"<gpx version="1.1"><trk><trkseg>
<trkpt lat="37.5" lon="-122.0"><time>2017-07-29T14:46:35Z</time><hdop>0.9</hdop><pdop>1.8</pdop></trkpt>
<trkpt lat="37.5" lon="-122.0"><time>2017-07-29T14:46:36Z</time><pdop>2.0</pdop></trkpt>
<trkpt lat="37.5" lon="-122.0"><time>2017-07-29T14:46:37Z</time></trkpt>
<trkpt lat="37.5" lon="-122.0"><time>2017-07-29T14:46:38Z</time><hdop>nan</hdop></trkpt>
</trkseg></trk></gpx>"#;
        let t = parse(Path::new("w.gpx"), doc.as_bytes()).unwrap();
        let k = crate::gps::CONSUMER_UERE_M / std::f64::consts::SQRT_2;
        assert_eq!(t.fix_sd_m.len(), 2, "{:?}", t.fix_sd_m);
        assert!((t.fix_sd_m[0].1 - 0.9 * k).abs() < 1e-9 && (t.fix_sd_m[1].1 - 2.0 * k).abs() < 1e-9);
    }

    #[test]
    fn bad_points_are_skipped_with_their_place() {
        let doc = r#"<gpx version="1.1">
<trk><trkseg>
<trkpt lat="37.5" lon="180"><time>2017-07-29T14:46:35Z</time></trkpt>
<trkpt lat="37.5" lon="-122.0"><time>2017-07-29T14:4X:36Z</time></trkpt>
<trkpt lat="99.9" lon="-122.0"><time>2017-07-29T14:46:37Z</time></trkpt>
<trkpt lat="37.5" lon="-122.0"><time>2017-07-29T14:46:38Z</time></trkpt>
<trkpt lat="37.5" lon="-122.0"><time>2017-07-29T14:46:39Z</ti"#;
        let t = parse(Path::new("w.gpx"), doc.as_bytes()).unwrap();
        // lon 180 is a real meridian; the typo, the latitude and the cut are named.
        assert_eq!(t.fixes.len(), 2, "{:?}", t.warnings);
        let w = t.warnings.lines().join("\n");
        assert!(w.contains("w.gpx:4: point 2") && w.contains("14:4X"), "{w}");
        assert!(w.contains("w.gpx:5: point 3") && w.contains("out of range"), "{w}");
        assert!(w.contains("breaks off"), "{w}");
    }

    #[test]
    fn garbage_is_an_error() {
        for doc in [&b"<gpx><trk>"[..], b"not xml at all", b"<kml></kml>", b"<gpx version=\"1.1\"></gpx>"] {
            let e = parse(Path::new("w.gpx"), doc).unwrap_err().to_string();
            assert!(e.contains("w.gpx"), "{e}");
        }
    }
}
