//! Geodesy: WGS84 latitude/longitude ↔ a local east-north-up frame in metres.
//!
//! Every file holds WGS84 degrees; the localizer works in a local tangent plane whose
//! origin is the first track fix unless given. The conversion goes through Earth-centred
//! Earth-fixed (ECEF) coordinates, so it is exact at any range (no flat-earth
//! approximation); the inverse uses Bowring's method with two refinements (error below
//! a micrometre on Earth's surface). Azimuths in the frame are clockwise from true north:
//! `az = atan2(east, north)`.

use std::f64::consts::PI;

/// WGS84 semi-major axis, m.
pub const WGS84_A: f64 = 6_378_137.0;
/// WGS84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
const E2: f64 = WGS84_F * (2.0 - WGS84_F);

/// A point in WGS84: latitude and longitude in degrees, height above the ellipsoid in m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatLon {
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
    /// Height, m.
    pub alt_m: f64,
}

/// WGS84 geodetic → ECEF, metres.
pub fn geodetic_to_ecef(p: LatLon) -> [f64; 3] {
    let (lat, lon) = (p.lat_deg.to_radians(), p.lon_deg.to_radians());
    let (sl, cl) = lat.sin_cos();
    let n = WGS84_A / (1.0 - E2 * sl * sl).sqrt();
    let (so, co) = lon.sin_cos();
    [(n + p.alt_m) * cl * co, (n + p.alt_m) * cl * so, (n * (1.0 - E2) + p.alt_m) * sl]
}

/// ECEF → WGS84 geodetic (Bowring's initial guess, refined twice).
pub fn ecef_to_geodetic(x: [f64; 3]) -> LatLon {
    let p = x[0].hypot(x[1]);
    let lon = x[1].atan2(x[0]);
    let b = WGS84_A * (1.0 - WGS84_F);
    let ep2 = (WGS84_A * WGS84_A - b * b) / (b * b);
    let th = (x[2] * WGS84_A).atan2(p * b);
    let (st, ct) = th.sin_cos();
    let mut lat = (x[2] + ep2 * b * st.powi(3)).atan2(p - E2 * WGS84_A * ct.powi(3));
    let mut alt = 0.0;
    for _ in 0..2 {
        let sl = lat.sin();
        let n = WGS84_A / (1.0 - E2 * sl * sl).sqrt();
        alt = if lat.cos().abs() > 1e-9 { p / lat.cos() - n } else { x[2].abs() - b };
        lat = x[2].atan2(p * (1.0 - E2 * n / (n + alt)));
    }
    LatLon { lat_deg: lat.to_degrees(), lon_deg: lon.to_degrees(), alt_m: alt }
}

/// A local east-north-up tangent frame at an origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame {
    /// The origin.
    pub origin: LatLon,
    ecef0: [f64; 3],
    /// Rows: east, north, up unit vectors in ECEF.
    rot: [[f64; 3]; 3],
}

impl LocalFrame {
    /// A frame with its origin at `origin`.
    pub fn new(origin: LatLon) -> Self {
        let (lat, lon) = (origin.lat_deg.to_radians(), origin.lon_deg.to_radians());
        let (sl, cl) = lat.sin_cos();
        let (so, co) = lon.sin_cos();
        let rot = [[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]];
        LocalFrame { origin, ecef0: geodetic_to_ecef(origin), rot }
    }

    /// WGS84 → (east, north, up) metres.
    pub fn to_enu(&self, p: LatLon) -> [f64; 3] {
        let x = geodetic_to_ecef(p);
        let d = [x[0] - self.ecef0[0], x[1] - self.ecef0[1], x[2] - self.ecef0[2]];
        let r = &self.rot;
        [
            r[0][0] * d[0] + r[0][1] * d[1] + r[0][2] * d[2],
            r[1][0] * d[0] + r[1][1] * d[1] + r[1][2] * d[2],
            r[2][0] * d[0] + r[2][1] * d[1] + r[2][2] * d[2],
        ]
    }

    /// (east, north, up) metres → WGS84.
    pub fn to_geodetic(&self, enu: [f64; 3]) -> LatLon {
        let r = &self.rot;
        let mut x = self.ecef0;
        for (k, xk) in x.iter_mut().enumerate() {
            *xk += r[0][k] * enu[0] + r[1][k] * enu[1] + r[2][k] * enu[2];
        }
        ecef_to_geodetic(x)
    }

    /// East/north of a latitude/longitude on the ellipsoid surface, ignoring height.
    pub fn en(&self, lat_deg: f64, lon_deg: f64) -> (f64, f64) {
        let e = self.to_enu(LatLon { lat_deg, lon_deg, alt_m: self.origin.alt_m });
        (e[0], e[1])
    }

    /// Latitude/longitude of a point `east`, `north` metres from the origin, at the origin's height.
    pub fn latlon(&self, east_m: f64, north_m: f64) -> (f64, f64) {
        // The tangent plane drops below the ellipsoid away from the origin; put the point
        // back on the origin's height so round trips through `en` are exact.
        let (mut ge, mut gn) = (east_m, north_m);
        let mut p = self.to_geodetic([ge, gn, 0.0]);
        for _ in 0..3 {
            let u = self.to_enu(LatLon { alt_m: self.origin.alt_m, ..p });
            ge += east_m - u[0];
            gn += north_m - u[1];
            p = self.to_geodetic([ge, gn, 0.0]);
        }
        (p.lat_deg, p.lon_deg)
    }
}

/// Azimuth of the vector (east, north), radians clockwise from north in `(-π, π]`.
pub fn azimuth_rad(east: f64, north: f64) -> f64 {
    let a = east.atan2(north);
    if a <= -PI { a + 2.0 * PI } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ecef_round_trip() {
        for &(lat, lon, h) in &[(52.85, 5.31, -4.0), (37.24, -121.97, 104.0), (-33.9, 151.2, 0.0), (89.9, 10.0, 50.0)] {
            let p = LatLon { lat_deg: lat, lon_deg: lon, alt_m: h };
            let q = ecef_to_geodetic(geodetic_to_ecef(p));
            assert!((q.lat_deg - lat).abs() < 1e-9, "{q:?}");
            assert!((q.lon_deg - lon).abs() < 1e-9);
            assert!((q.alt_m - h).abs() < 1e-4);
        }
    }

    #[test]
    fn enu_round_trip_and_scale() {
        let f = LocalFrame::new(LatLon { lat_deg: 52.85, lon_deg: 5.31, alt_m: 0.0 });
        // One arc-minute of latitude is about 1855 m at 52.85°N.
        let (e, n) = f.en(52.85 + 1.0 / 60.0, 5.31);
        assert!(e.abs() < 1e-6 && (n - 1855.0).abs() < 3.0, "{e} {n}");
        for &(e, n) in &[(0.0, 0.0), (100.0, -50.0), (-2000.0, 1500.0), (30_000.0, 40_000.0)] {
            let (lat, lon) = f.latlon(e, n);
            let (e2, n2) = f.en(lat, lon);
            assert!((e2 - e).abs() < 1e-3 && (n2 - n).abs() < 1e-3, "{e} {n} → {e2} {n2}");
        }
    }

    #[test]
    fn azimuths() {
        assert!((azimuth_rad(0.0, 1.0)).abs() < 1e-12);
        assert!((azimuth_rad(1.0, 0.0) - PI / 2.0).abs() < 1e-12);
        assert!((azimuth_rad(0.0, -1.0) - PI).abs() < 1e-12);
        assert!((azimuth_rad(-1.0, 0.0) + PI / 2.0).abs() < 1e-12);
    }
}
