//! Outputs people open elsewhere: the estimates CSV (docs/reference.md), GeoJSON (QGIS) and KML
//! (Google Earth), all in WGS84 degrees.

use crate::geo::LocalFrame;
use crate::localize::range::LineOfPosition;
use crate::localize::{Ellipse, Estimate};
use serde_json::json;
use std::io::Write;

pub mod feeds;
pub mod fixes;
pub mod live;
pub mod summary;

/// The nine columns of an estimate (DESIGN.md's estimates CSV), which the fixes CSV of
/// `--stations` starts with too.
pub const ESTIMATE_COLUMNS: &str = "timestamp_us,lat_deg,lon_deg,east_m,north_m,sd_east_m,sd_north_m,cov_en_m2,ess";

/// The estimates CSV header: [`ESTIMATE_COLUMNS`], then the line of position's four.
pub const ESTIMATES_HEADER: &str = "timestamp_us,lat_deg,lon_deg,east_m,north_m,sd_east_m,sd_north_m,cov_en_m2,ess,\
                                    range_observed,line_bearing_deg,range_min_m,range_max_m";

/// True when an estimate has a finite position and covariance (a row worth writing).
pub fn is_finite_estimate(e: &Estimate) -> bool {
    [e.east_m, e.north_m, e.cov[0][0], e.cov[0][1], e.cov[1][1]].iter().all(|v| v.is_finite())
}

/// Writes one estimates row. No output holds a NaN: a step without a finite position or
/// covariance (a filter that has not yet seen a usable bearing) writes no row, and an
/// unknown `ess` (the batch fit has none) is an empty field. `lop` is the estimate's line
/// of position from the platform ([`crate::localize::range`]): `range_observed` is 1 or
/// 0 (every field of the file is a number), and the line's bearing and range interval
/// are written where the range is not observed (empty otherwise, and without `lop`).
pub fn write_estimate(
    w: &mut dyn Write,
    frame: &LocalFrame,
    e: &Estimate,
    lop: Option<&LineOfPosition>,
) -> std::io::Result<()> {
    if !is_finite_estimate(e) {
        return Ok(());
    }
    let (lat, lon) = frame.latlon(e.east_m, e.north_m);
    let ess = if e.ess.is_finite() { format!("{:.1}", e.ess) } else { String::new() };
    let range = match lop {
        Some(l) if !l.range_observed && l.range_max_m.is_finite() => {
            format!("0,{:.2},{:.1},{:.1}", l.line_bearing_deg, l.range_min_m, l.range_max_m)
        }
        Some(_) => "1,,,".to_string(),
        None => ",,,".to_string(),
    };
    writeln!(
        w,
        "{},{:.8},{:.8},{:.3},{:.3},{:.3},{:.3},{:.4},{},{range}",
        e.t_us,
        lat,
        lon,
        e.east_m,
        e.north_m,
        e.cov[0][0].max(0.0).sqrt(),
        e.cov[1][1].max(0.0).sqrt(),
        e.cov[0][1],
        ess
    )
}

/// Writes one estimate as a JSON line (the estimates CSV's fields by the same names, plus
/// the 95 % ellipse and the heading offset), for ground stations that draw it live.
pub fn write_estimate_json(
    w: &mut dyn Write,
    frame: &LocalFrame,
    e: &Estimate,
    lop: Option<&LineOfPosition>,
) -> std::io::Result<()> {
    if !is_finite_estimate(e) {
        return Ok(());
    }
    let (lat, lon) = frame.latlon(e.east_m, e.north_m);
    let el = e.ellipse95();
    let finite = |v: f64| if v.is_finite() { serde_json::json!(v) } else { serde_json::Value::Null };
    let unobserved = lop.filter(|l| !l.range_observed && l.range_max_m.is_finite());
    let v = serde_json::json!({
        "range_observed": lop.map(|l| l.range_observed),
        "line_bearing_deg": unobserved.map(|l| l.line_bearing_deg),
        "range_min_m": unobserved.map(|l| l.range_min_m),
        "range_max_m": unobserved.map(|l| l.range_max_m),
        "timestamp_us": e.t_us,
        "lat_deg": lat,
        "lon_deg": lon,
        "east_m": e.east_m,
        "north_m": e.north_m,
        "sd_east_m": e.cov[0][0].max(0.0).sqrt(),
        "sd_north_m": e.cov[1][1].max(0.0).sqrt(),
        "cov_en_m2": e.cov[0][1],
        "ess": finite(e.ess),
        "ellipse95": { "major_m": el.major_m, "minor_m": el.minor_m, "orientation_deg": el.orientation_deg },
        "heading_offset_deg": e.heading_offset_rad.to_degrees(),
    });
    writeln!(w, "{v}")
}

/// KML `<coordinates>` text of local points (east, north) in `frame`.
pub fn kml_coords(frame: &LocalFrame, pts: &mut dyn Iterator<Item = (f64, f64)>) -> String {
    pts.map(|(e, n)| {
        let (lat, lon) = frame.latlon(e, n);
        format!("{lon:.8},{lat:.8},0")
    })
    .collect::<Vec<_>>()
    .join(" ")
}

/// The start of a KML document named `name` (close it with `</Document></kml>`).
pub fn kml_header(name: &str) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<kml xmlns=\"http://www.opengis.net/kml/2.2\"><Document><name>{name}</name>\n"
    )
}

/// Points of an ellipse polygon (east, north) around an estimate, closed.
pub fn ellipse_ring(e: &Estimate, el: &Ellipse, points: usize) -> Vec<(f64, f64)> {
    ellipse_ring_at((e.east_m, e.north_m), el, points)
}

/// Points of an ellipse polygon (east, north) around `center`, closed.
pub fn ellipse_ring_at(center: (f64, f64), el: &Ellipse, points: usize) -> Vec<(f64, f64)> {
    let th = el.orientation_deg.to_radians();
    let (ue, un) = (th.sin(), th.cos());
    let (ve, vn) = (th.cos(), -th.sin());
    (0..=points)
        .map(|k| {
            let a = k as f64 / points as f64 * std::f64::consts::TAU;
            let (x, y) = (el.major_m * a.cos(), el.minor_m * a.sin());
            (center.0 + x * ue + y * ve, center.1 + x * un + y * vn)
        })
        .collect()
}

/// What a map shows.
pub struct MapData<'a> {
    /// The frame.
    pub frame: &'a LocalFrame,
    /// Each platform's path (east, north).
    pub paths: &'a [Vec<(f64, f64)>],
    /// Bearing rays: platform (east, north) and world azimuth (radians).
    pub rays: &'a [(f64, f64, f64)],
    /// Ray length, m.
    pub ray_m: f64,
    /// The final estimate.
    pub estimate: &'a Estimate,
    /// Truth, if known.
    pub truth: Option<(f64, f64)>,
}

impl MapData<'_> {
    fn ll(&self, e: f64, n: f64) -> [f64; 2] {
        let (lat, lon) = self.frame.latlon(e, n);
        [lon, lat]
    }

    /// A GeoJSON FeatureCollection: track, rays, estimate (with properties) and its 95 % ellipse.
    pub fn geojson(&self) -> serde_json::Value {
        let el = self.estimate.ellipse95();
        let mut feats: Vec<serde_json::Value> = self.paths.iter().map(|path| json!({
            "type": "Feature",
            "properties": {"name": "track"},
            "geometry": {"type": "LineString", "coordinates": path.iter().map(|&(e, n)| self.ll(e, n)).collect::<Vec<_>>()}
        })).collect();
        for &(e, n, z) in self.rays {
            feats.push(json!({
                "type": "Feature",
                "properties": {"name": "bearing"},
                "geometry": {"type": "LineString", "coordinates": [self.ll(e, n), self.ll(e + self.ray_m * z.sin(), n + self.ray_m * z.cos())]}
            }));
        }
        let (lat, lon) = self.frame.latlon(self.estimate.east_m, self.estimate.north_m);
        feats.push(json!({
            "type": "Feature",
            "properties": {
                "name": "estimate", "lat_deg": lat, "lon_deg": lon,
                "ellipse95_major_m": el.major_m, "ellipse95_minor_m": el.minor_m, "ellipse95_orientation_deg": el.orientation_deg,
                "heading_offset_deg": self.estimate.heading_offset_rad.to_degrees(),
            },
            "geometry": {"type": "Point", "coordinates": [lon, lat]}
        }));
        feats.push(json!({
            "type": "Feature",
            "properties": {"name": "ellipse95"},
            "geometry": {"type": "Polygon", "coordinates": [ellipse_ring(self.estimate, &el, 72).iter().map(|&(e, n)| self.ll(e, n)).collect::<Vec<_>>()]}
        }));
        if let Some((e, n)) = self.truth {
            feats.push(json!({"type": "Feature", "properties": {"name": "truth"}, "geometry": {"type": "Point", "coordinates": self.ll(e, n)}}));
        }
        json!({"type": "FeatureCollection", "features": feats})
    }

    /// A KML document with the same content.
    pub fn kml(&self) -> String {
        let coords = |pts: &mut dyn Iterator<Item = (f64, f64)>| kml_coords(self.frame, pts);
        let el = self.estimate.ellipse95();
        let mut s = kml_header("pddf");
        for path in self.paths {
            s += &format!(
                "<Placemark><name>track</name><LineString><coordinates>{}</coordinates></LineString></Placemark>\n",
                coords(&mut path.iter().copied())
            );
        }
        for &(e, n, z) in self.rays {
            s += &format!(
                "<Placemark><name>bearing</name><LineString><coordinates>{}</coordinates></LineString></Placemark>\n",
                coords(&mut [(e, n), (e + self.ray_m * z.sin(), n + self.ray_m * z.cos())].into_iter())
            );
        }
        s += &format!(
            "<Placemark><name>estimate</name><description>95 % ellipse {:.1} m × {:.1} m, major axis {:.0}°</description><Point><coordinates>{}</coordinates></Point></Placemark>\n",
            el.major_m,
            el.minor_m,
            el.orientation_deg,
            coords(&mut std::iter::once((self.estimate.east_m, self.estimate.north_m)))
        );
        s += &format!(
            "<Placemark><name>95 % ellipse</name><Polygon><outerBoundaryIs><LinearRing><coordinates>{}</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>\n",
            coords(&mut ellipse_ring(self.estimate, &el, 72).into_iter())
        );
        if let Some((e, n)) = self.truth {
            s += &format!(
                "<Placemark><name>truth</name><Point><coordinates>{}</coordinates></Point></Placemark>\n",
                coords(&mut std::iter::once((e, n)))
            );
        }
        s += "</Document></kml>\n";
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::LatLon;

    #[test]
    fn the_estimates_header_keeps_designs_nine_columns_first() {
        assert!(ESTIMATES_HEADER.starts_with(&format!("{ESTIMATE_COLUMNS},")));
        assert_eq!(ESTIMATES_HEADER.split(',').count(), 13);
    }

    #[test]
    fn geojson_and_kml_hold_the_estimate() {
        let frame = LocalFrame::new(LatLon { lat_deg: 52.0, lon_deg: 5.0, alt_m: 0.0 });
        let est = Estimate {
            t_us: 1,
            east_m: 10.0,
            north_m: 20.0,
            cov: [[4.0, 0.0], [0.0, 1.0]],
            ess: 100.0,
            heading_offset_rad: 0.0,
            heading_offset_sd_rad: 0.0,
        };
        let m = MapData {
            frame: &frame,
            paths: &[vec![(0.0, 0.0), (5.0, 5.0)]],
            rays: &[(0.0, 0.0, 0.5)],
            ray_m: 50.0,
            estimate: &est,
            truth: Some((9.0, 21.0)),
        };
        let g = m.geojson();
        assert_eq!(g["features"].as_array().unwrap().len(), 5);
        let ring = &g["features"][3]["geometry"]["coordinates"][0];
        assert_eq!(ring[0], ring[72]);
        assert!(m.kml().contains("<name>estimate</name>"));
        let mut out = Vec::new();
        write_estimate(&mut out, &frame, &est, None).unwrap();
        let row = String::from_utf8(out).unwrap();
        assert!(row.starts_with("1,52.0001") && row.contains(",10.000,20.000,2.000,1.000,"), "{row}");
    }
}
