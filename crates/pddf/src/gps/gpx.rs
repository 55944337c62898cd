//! GPX tracks (and routes or waypoints with times), read with the `gpx` crate.
//!
//! Every track point with a time becomes a fix; points without a time are skipped with a
//! warning (a localizer cannot place a bearing against them). GPX carries no heading, so
//! the heading comes from the course over ground.

use super::{Fix, Track};
use crate::error::{Error, Result};
use crate::iq::parse_start_time;
use std::path::Path;

/// Parses a GPX document held in memory.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Track> {
    let doc = ::gpx::read(bytes).map_err(|e| Error::format(path, format!("not a readable GPX file: {e}")))?;
    let mut track = Track::default();
    let mut untimed = 0usize;
    let points = doc
        .tracks
        .iter()
        .flat_map(|t| t.segments.iter().flat_map(|s| s.points.iter()))
        .chain(doc.routes.iter().flat_map(|r| r.points.iter()))
        .chain(doc.waypoints.iter());
    for p in points {
        let Some(t) = p.time.as_ref().and_then(|t| t.format().ok()).and_then(|s| parse_start_time(&s).ok()) else {
            untimed += 1;
            continue;
        };
        let pt = p.point();
        let (lon, lat) = (pt.x(), pt.y());
        if !(lat.is_finite() && lon.is_finite()) {
            untimed += 1;
            continue;
        }
        track.fixes.push(Fix { timestamp_us: t, lat_deg: lat, lon_deg: lon, alt_m: p.elevation });
    }
    if untimed > 0 {
        track.warnings.push(format!("{}: {untimed} points without a time or position skipped", path.display()));
    }
    Ok(track)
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

    #[test]
    fn garbage_is_an_error() {
        let e = parse(Path::new("w.gpx"), b"<gpx><trk>").unwrap_err().to_string();
        assert!(e.contains("w.gpx"), "{e}");
    }
}
