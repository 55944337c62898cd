//! A series of fixes from fixed stations ([`crate::localize::stations::fix_series`]) as
//! GeoJSON and KML: the stations, each fix with its 95 % ellipse, the fixes that have
//! none (with the reason, and no position), and the animal's path through the fixes in
//! time order. Names from the input are escaped (KML) or quoted (JSON), never markup.

use super::{ellipse_ring_at, kml_coords, kml_header};
use crate::geo::LocalFrame;
use crate::localize::Ellipse;
use crate::localize::stations::{FixRow, Station};
use serde_json::{Value, json};

/// What the series' maps show.
pub struct FixMap<'a> {
    /// The frame the fixes are in.
    pub frame: &'a LocalFrame,
    /// The stations.
    pub stations: &'a [Station],
    /// The fixes, in time order.
    pub rows: &'a [FixRow],
}

impl FixMap<'_> {
    fn lonlat(&self, e: f64, n: f64) -> [f64; 2] {
        let (lat, lon) = self.frame.latlon(e, n);
        [lon, lat]
    }

    /// The fixes that have one, with their 95 % ellipses.
    fn located(&self) -> impl Iterator<Item = (&FixRow, (f64, f64), Ellipse)> {
        self.rows
            .iter()
            .filter_map(|r| r.result.as_ref().ok().map(|f| (r, (f.x, f.y), Ellipse::from_cov(&f.cov, 0.95))))
    }

    /// A GeoJSON FeatureCollection: stations (points), fixes (points with their time,
    /// bearings, standard errors and ellipse), their ellipses (polygons), fixes without
    /// one (no geometry; `status` says why) and the path through the fixes (a line).
    pub fn geojson(&self) -> Value {
        let mut feats: Vec<Value> = self
            .stations
            .iter()
            .map(|s| {
                json!({"type": "Feature", "properties": {"name": "station", "station": s.name},
                       "geometry": {"type": "Point", "coordinates": [s.lon_deg, s.lat_deg]}})
            })
            .collect();
        for r in self.rows {
            let time = crate::iq::format_time_us(r.t_us);
            match &r.result {
                Ok(f) => {
                    let el = Ellipse::from_cov(&f.cov, 0.95);
                    feats.push(json!({"type": "Feature",
                        "properties": {"name": "fix", "fix": r.fix, "time": time, "timestamp_us": r.t_us,
                            "n_bearings": r.n_bearings, "status": "ok",
                            "sd_east_m": f.cov[0][0].sqrt(), "sd_north_m": f.cov[1][1].sqrt(),
                            "ellipse95_major_m": el.major_m, "ellipse95_minor_m": el.minor_m,
                            "ellipse95_orientation_deg": el.orientation_deg,
                            "rms_residual_deg": f.rms_residual_deg},
                        "geometry": {"type": "Point", "coordinates": self.lonlat(f.x, f.y)}}));
                    let ring: Vec<[f64; 2]> =
                        ellipse_ring_at((f.x, f.y), &el, 72).iter().map(|&(e, n)| self.lonlat(e, n)).collect();
                    feats.push(json!({"type": "Feature", "properties": {"name": "ellipse95", "fix": r.fix},
                        "geometry": {"type": "Polygon", "coordinates": [ring]}}));
                }
                Err(why) => feats.push(json!({"type": "Feature",
                    "properties": {"name": "fix", "fix": r.fix, "time": time, "timestamp_us": r.t_us,
                        "n_bearings": r.n_bearings, "status": why},
                    "geometry": null})),
            }
        }
        let path: Vec<[f64; 2]> = self.located().map(|(_, (x, y), _)| self.lonlat(x, y)).collect();
        if path.len() >= 2 {
            feats.push(json!({"type": "Feature", "properties": {"name": "path"},
                "geometry": {"type": "LineString", "coordinates": path}}));
        }
        json!({"type": "FeatureCollection", "features": feats})
    }

    /// The same as KML: stations, fixes (a fix without one is a placemark with no
    /// geometry, its reason in the description), ellipses and the path.
    pub fn kml(&self) -> String {
        let coords = |pts: &mut dyn Iterator<Item = (f64, f64)>| kml_coords(self.frame, pts);
        let mut s = kml_header("pddf fixes");
        for st in self.stations {
            s += &format!(
                "<Placemark><name>{}</name><Point><coordinates>{:.8},{:.8},0</coordinates></Point></Placemark>\n",
                xml_escape(&st.name),
                st.lon_deg,
                st.lat_deg
            );
        }
        for r in self.rows {
            let name = xml_escape(&format!("fix {}", r.fix));
            let when = crate::iq::format_time_us(r.t_us);
            match &r.result {
                Ok(f) => {
                    let el = Ellipse::from_cov(&f.cov, 0.95);
                    s += &format!(
                        "<Placemark><name>{name}</name><description>{when}; {} bearings; 95 % ellipse {:.1} m × {:.1} m, major axis {:.0}°; RMS residual {:.2}°</description><Point><coordinates>{}</coordinates></Point></Placemark>\n",
                        r.n_bearings,
                        el.major_m,
                        el.minor_m,
                        el.orientation_deg,
                        f.rms_residual_deg,
                        coords(&mut std::iter::once((f.x, f.y)))
                    );
                    s += &format!(
                        "<Placemark><name>{name}: 95 % ellipse</name><Polygon><outerBoundaryIs><LinearRing><coordinates>{}</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>\n",
                        coords(&mut ellipse_ring_at((f.x, f.y), &el, 72).into_iter())
                    );
                }
                Err(why) => {
                    s += &format!(
                        "<Placemark><name>{name}</name><description>{when}; {} bearings; no fix: {why}</description></Placemark>\n",
                        r.n_bearings
                    );
                }
            }
        }
        let path: Vec<(f64, f64)> = self.located().map(|(_, p, _)| p).collect();
        if path.len() >= 2 {
            s += &format!(
                "<Placemark><name>path</name><LineString><coordinates>{}</coordinates></LineString></Placemark>\n",
                coords(&mut path.into_iter())
            );
        }
        s += "</Document></kml>\n";
        s
    }
}

/// `s` with XML's five special characters escaped.
pub fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::LatLon;
    use crate::localize::lenth::LenthLoss;
    use crate::localize::stations::{StationBearing, fix_series, parse_stations};
    use std::path::Path;

    /// Three towers, two fixes of a moving animal and one from a single tower: the GeoJSON
    /// holds each fix at its place (read back through the frame) with its ellipse, the
    /// no-fix row without a position, and the path; the KML escapes a hostile name.
    #[test]
    fn a_series_as_geojson_and_kml() {
        let text = "station,lat_deg,lon_deg\nA,52.0,5.0\nB,52.01,5.0\nC <x&y>,52.0,5.02\n";
        let st = parse_stations(Path::new("s.csv"), text, None).unwrap();
        let frame = LocalFrame::new(LatLon { lat_deg: 52.0, lon_deg: 5.0, alt_m: 0.0 });
        let targets = [(600.0, 400.0), (650.0, 450.0)];
        let mut bs = Vec::new();
        for (k, t) in targets.iter().enumerate() {
            for (i, s) in st.iter().enumerate() {
                let (e, n) = frame.en(s.lat_deg, s.lon_deg);
                // A little scatter, so each fix has a covariance.
                let b = (t.0 - e).atan2(t.1 - n).to_degrees() + [0.5, -0.3, 0.2][i];
                bs.push(StationBearing {
                    timestamp_us: 1_000_000_000 * (k as i64 + 1) + i as i64,
                    station: s.name.clone(),
                    bearing_deg: b.rem_euclid(360.0),
                    fix: None,
                });
            }
        }
        bs.push(StationBearing { timestamp_us: 9_000_000_000, station: "A".into(), bearing_deg: 10.0, fix: None });
        let (fr, rows) =
            fix_series(&st, &bs, crate::localize::stations::FixWindow::Seconds(60.0), LenthLoss::Mle).unwrap();
        assert_eq!(rows.len(), 3);
        let m = FixMap { frame: &fr, stations: &st, rows: &rows };
        let g = m.geojson();
        let feats = g["features"].as_array().unwrap();
        let fixes: Vec<&Value> = feats.iter().filter(|f| f["properties"]["name"] == "fix").collect();
        assert_eq!(fixes.len(), 3);
        for (f, t) in fixes.iter().zip(targets) {
            let c = &f["geometry"]["coordinates"];
            let (e, n) = fr.en(c[1].as_f64().unwrap(), c[0].as_f64().unwrap());
            assert!((e - t.0).hypot(n - t.1) < 30.0, "{e} {n}");
            assert_eq!(f["properties"]["status"], "ok");
        }
        assert!(fixes[2]["geometry"].is_null() && fixes[2]["properties"]["status"] == "one_station");
        assert_eq!(feats.iter().filter(|f| f["properties"]["name"] == "ellipse95").count(), 2);
        let path = feats.iter().find(|f| f["properties"]["name"] == "path").unwrap();
        assert_eq!(path["geometry"]["coordinates"].as_array().unwrap().len(), 2);
        let k = m.kml();
        assert!(k.contains("C &lt;x&amp;y&gt;") && !k.contains("<x&y>"), "{k}");
        assert!(k.contains("no fix: one_station"));
        assert_eq!(k.matches("<Polygon>").count(), 2);
    }
}
