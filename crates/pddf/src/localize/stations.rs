//! Fixes from fixed stations (towers): the stations CSV, bearings that name their
//! station, bearings grouped into fixes, and one fix per group by Lenth's estimators
//! ([`super::lenth`]), each with its reason where there is none (DESIGN.md, "Fixed
//! stations").
//!
//! A station with a `heading_deg` has an array whose forward axis points there: its
//! bearings are relative and become world azimuths by that heading; without one they are
//! world azimuths already. Stations are placed in a local east-north frame centred on the
//! first; the fixes are returned in it and as latitude/longitude.

use super::lenth::{LenthFix, LenthLoss, NoFix, lenth_fix};
use crate::error::{Error, Result};
use crate::geo::{LatLon, LocalFrame};
use std::path::Path;

/// A fixed station.
#[derive(Debug, Clone, PartialEq)]
pub struct Station {
    /// Its name, as the bearings' `station` column gives it.
    pub name: String,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// The array's forward axis, degrees clockwise from true north (`None`: its bearings
    /// are world azimuths).
    pub heading_deg: Option<f64>,
}

/// One bearing from a station.
#[derive(Debug, Clone, PartialEq)]
pub struct StationBearing {
    /// UNIX time, µs.
    pub timestamp_us: i64,
    /// The station's name.
    pub station: String,
    /// Bearing, degrees (relative to the station's heading where it has one).
    pub bearing_deg: f64,
    /// The fix it belongs to, where the file says.
    pub fix: Option<String>,
}

/// One fix of a series.
#[derive(Debug, Clone, PartialEq)]
pub struct FixRow {
    /// The fix's name (the `fix` column, or its number in time order).
    pub fix: String,
    /// Time of its bearings' middle, UNIX µs.
    pub t_us: i64,
    /// Bearings used.
    pub n_bearings: usize,
    /// The estimate in the local frame (east, north, m) and its covariance, or why there
    /// is none.
    pub result: std::result::Result<LenthFix, &'static str>,
}

/// A UTM zone: its number and hemisphere.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UtmZone {
    /// 1–60.
    pub number: u8,
    /// Northern hemisphere.
    pub north: bool,
}

impl UtmZone {
    /// Parses `13N` / `33S` (the number and the hemisphere; a latitude band letter other
    /// than N or S is refused, as its meaning differs from the hemisphere's).
    pub fn parse(s: &str) -> Result<UtmZone> {
        let t = s.trim().to_ascii_uppercase();
        let (num, hemi) = t.split_at(t.len().saturating_sub(1));
        let number = num.parse::<u8>().ok().filter(|n| (1..=60).contains(n));
        match (number, hemi) {
            (Some(number), "N") => Ok(UtmZone { number, north: true }),
            (Some(number), "S") => Ok(UtmZone { number, north: false }),
            _ => Err(Error::config(format!(
                "UTM zone '{s}': give the zone number 1–60 and the hemisphere, N or S (e.g. 13N, 33S)"
            ))),
        }
    }

    /// Latitude and longitude of `(easting, northing)` in this zone (WGS84), checked to lie
    /// in it (within a degree of its edges).
    pub fn to_lat_lon(&self, easting: f64, northing: f64) -> std::result::Result<(f64, f64), String> {
        // The crate reads the hemisphere from a latitude band: N and above are north.
        let band = if self.north { 'N' } else { 'M' };
        let (lat, lon) = utm::wsg84_utm_to_lat_lon(easting, northing, self.number, band)
            .map_err(|e| format!("easting {easting}, northing {northing} is not a UTM position ({e:?})"))?;
        let centre = -183.0 + 6.0 * self.number as f64;
        if (lon - centre).abs() > 4.0 {
            return Err(format!(
                "easting {easting}, northing {northing} lies at longitude {lon:.2}°, outside zone {}{}",
                self.number,
                if self.north { 'N' } else { 'S' }
            ));
        }
        Ok((lat, lon))
    }
}

/// Reads a stations CSV: `station,lat_deg,lon_deg`, or `station,easting_m,northing_m`
/// with `utm` (its zone), each with optional `alt_m`, `heading_deg`.
pub fn parse_stations(path: &Path, text: &str, utm: Option<UtmZone>) -> Result<Vec<Station>> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let Some((_, header)) = lines.next() else { return Err(Error::format(path, "empty stations file")) };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |n: &str| cols.iter().position(|c| *c == n);
    let projected = find("lat_deg").is_none() && find("easting_m").is_some() && find("northing_m").is_some();
    let (ia, ib) = if projected { ("easting_m", "northing_m") } else { ("lat_deg", "lon_deg") };
    let (Some(is), Some(ila), Some(ilo)) = (find("station"), find(ia), find(ib)) else {
        return Err(Error::format(
            path,
            format!(
                "line 1: header must name station and lat_deg, lon_deg (or easting_m, northing_m with --utm-zone); \
                 found '{header}'"
            ),
        ));
    };
    if projected && utm.is_none() {
        return Err(Error::format(
            path,
            "easting_m/northing_m are UTM coordinates: give their zone with --utm-zone (e.g. 13N)",
        ));
    }
    let ih = find("heading_deg");
    let mut out: Vec<Station> = Vec::new();
    for (i, l) in lines {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        let get = |k: usize| f.get(k).copied().unwrap_or("");
        let num = |k: usize| get(k).parse::<f64>().ok().filter(|v| v.is_finite());
        let (Some(a), Some(b)) = (num(ila), num(ilo)) else {
            return Err(Error::format(path, format!("line {}: cannot read the station's coordinates", i + 1)));
        };
        let (lat, lon) = match utm.filter(|_| projected) {
            Some(z) => z.to_lat_lon(a, b).map_err(|e| Error::format(path, format!("line {}: {e}", i + 1)))?,
            None => (a, b),
        };
        if lat.abs() > 90.0 || lon.abs() > 180.0 {
            return Err(Error::format(path, format!("line {}: latitude {lat} or longitude {lon} out of range", i + 1)));
        }
        let name = get(is).to_string();
        if name.is_empty() || out.iter().any(|s| s.name == name) {
            return Err(Error::format(path, format!("line {}: a station needs a name of its own ('{name}')", i + 1)));
        }
        let heading_deg =
            match ih.map(get) {
                None | Some("") => None,
                Some(h) => Some(h.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                    Error::format(path, format!("line {}: heading_deg '{h}' is not a number", i + 1))
                })?),
            };
        out.push(Station { name, lat_deg: lat, lon_deg: lon, heading_deg });
    }
    if out.is_empty() {
        return Err(Error::format(path, "no stations"));
    }
    Ok(out)
}

/// Reads bearings that name their station (`timestamp_us,station,bearing_deg`, optional
/// `fix`; other columns ignored). Rows that cannot be read are skipped with a warning.
pub fn parse_station_bearings(path: &Path, text: &str) -> Result<(Vec<StationBearing>, Vec<String>)> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let Some((_, header)) = lines.next() else { return Err(Error::format(path, "empty bearings file")) };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |n: &str| cols.iter().position(|c| *c == n);
    let (Some(it), Some(is), Some(ib)) = (find("timestamp_us"), find("station"), find("bearing_deg")) else {
        return Err(Error::format(
            path,
            format!(
                "line 1: bearings from stations need timestamp_us, station and bearing_deg columns; found '{header}'"
            ),
        ));
    };
    let ifx = find("fix");
    let (mut out, mut warnings) = (Vec::new(), Vec::new());
    for (i, l) in lines {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        let get = |k: usize| f.get(k).copied().unwrap_or("");
        let t = get(it)
            .parse::<i64>()
            .ok()
            .filter(|t| (crate::iq::TIME_RANGE_US.0..=crate::iq::TIME_RANGE_US.1).contains(t));
        let b = get(ib).parse::<f64>().ok().filter(|v| v.is_finite());
        match (t, b, get(is)) {
            (Some(t), Some(b), s) if !s.is_empty() => out.push(StationBearing {
                timestamp_us: t,
                station: s.to_string(),
                bearing_deg: b,
                fix: ifx.map(get).filter(|v| !v.is_empty()).map(String::from),
            }),
            _ => warnings.push(format!(
                "{}:{}: cannot read timestamp, station or bearing; row skipped",
                path.display(),
                i + 1
            )),
        }
    }
    out.sort_by_key(|b| b.timestamp_us);
    Ok((out, warnings))
}

/// One group of bearings: the bearings of one fix.
#[derive(Debug, Clone, PartialEq)]
pub struct FixGroup {
    /// The fix's name (the `fix` column, or its number in time order).
    pub fix: String,
    /// Time of its bearings' middle, UNIX µs.
    pub t_us: i64,
    /// `(station index, east m, north m, world azimuth °)` of each bearing.
    pub obs: Vec<(usize, f64, f64, f64)>,
    /// Distinct stations among them.
    pub n_stations: usize,
    /// Time of its last bearing, UNIX µs.
    pub last_us: i64,
}

/// The bearings in groups, one per fix, in time order: by their `fix` column, or else by
/// time (a group holds the bearings within `window_s` of its first), in the frame of the
/// first station. Bearings from unknown stations are an error naming the station.
pub fn fix_groups(
    stations: &[Station],
    bearings: &[StationBearing],
    window_s: f64,
) -> Result<(LocalFrame, Vec<FixGroup>)> {
    let s0 = &stations[0];
    let frame = LocalFrame::new(LatLon { lat_deg: s0.lat_deg, lon_deg: s0.lon_deg, alt_m: 0.0 });
    let index = |name: &str| stations.iter().position(|s| s.name == name);
    if let Some(b) = bearings.iter().find(|b| index(&b.station).is_none()) {
        return Err(Error::config(format!(
            "bearings name station '{}', which the stations file does not have",
            b.station
        )));
    }
    let mut groups: Vec<(String, Vec<&StationBearing>)> = Vec::new();
    if bearings.iter().any(|b| b.fix.is_some()) {
        for b in bearings {
            let name = b.fix.clone().unwrap_or_else(|| "(none)".into());
            match groups.iter_mut().find(|g| g.0 == name) {
                Some(g) => g.1.push(b),
                None => groups.push((name, vec![b])),
            }
        }
    } else {
        let w = (window_s * 1e6) as i64;
        for b in bearings {
            match groups.last_mut() {
                Some(g) if b.timestamp_us - g.1[0].timestamp_us <= w => g.1.push(b),
                _ => groups.push(((groups.len() + 1).to_string(), vec![b])),
            }
        }
    }
    let out = groups
        .into_iter()
        .map(|(fix, g)| {
            let obs: Vec<(usize, f64, f64, f64)> = g
                .iter()
                .filter_map(|b| {
                    let k = index(&b.station)?;
                    let s = &stations[k];
                    let (e, n) = frame.en(s.lat_deg, s.lon_deg);
                    Some((k, e, n, (b.bearing_deg + s.heading_deg.unwrap_or(0.0)).rem_euclid(360.0)))
                })
                .collect();
            let mut ks: Vec<usize> = obs.iter().map(|o| o.0).collect();
            ks.sort_unstable();
            ks.dedup();
            let t_us = (g[0].timestamp_us + g[g.len() - 1].timestamp_us) / 2;
            FixGroup { fix, t_us, obs, n_stations: ks.len(), last_us: g[g.len() - 1].timestamp_us }
        })
        .collect();
    Ok((frame, out))
}

/// Whether every bearing points towards `(x, y)` (not away from it).
pub fn in_front(obs: &[(usize, f64, f64, f64)], x: f64, y: f64) -> bool {
    obs.iter().all(|&(_, sx, sy, b)| {
        let a = b.to_radians();
        (x - sx) * a.sin() + (y - sy) * a.cos() > 0.0
    })
}

/// The fixes of a series ([`fix_groups`]), each located by Lenth's `loss`. A group gets
/// no fix, with the reason, when it has bearings from fewer than two stations, its lines
/// are parallel, the iteration does not settle, or the crossing lies behind a station (a
/// bearing pointing away from it).
pub fn fix_series(
    stations: &[Station],
    bearings: &[StationBearing],
    window_s: f64,
    loss: LenthLoss,
) -> Result<(LocalFrame, Vec<FixRow>)> {
    let (frame, groups) = fix_groups(stations, bearings, window_s)?;
    let rows = groups
        .into_iter()
        .map(|g| {
            let obs: Vec<(f64, f64, f64)> = g.obs.iter().map(|&(_, x, y, b)| (x, y, b)).collect();
            let result = if g.n_stations < 2 {
                Err("one_station")
            } else {
                match lenth_fix(&obs, loss) {
                    Err(NoFix::TooFew) => Err("one_station"),
                    Err(NoFix::Parallel) => Err("parallel"),
                    Err(NoFix::NoConvergence) => Err("no_convergence"),
                    Ok(f) if !in_front(&g.obs, f.x, f.y) => Err("behind"),
                    Ok(f) => Ok(f),
                }
            };
            FixRow { fix: g.fix, t_us: g.t_us, n_bearings: g.obs.len(), result }
        })
        .collect();
    Ok((frame, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn towers() -> Vec<Station> {
        parse_stations(
            Path::new("s.csv"),
            "station,lat_deg,lon_deg,heading_deg\nA,52.0,5.0,\nB,52.01,5.0,90\nC,52.0,5.02,\n",
            None,
        )
        .unwrap()
    }

    /// Three towers, one with its array turned 90°: bearings to a point found exactly; a
    /// fix from one tower, a fix behind the towers, and an unknown station said.
    #[test]
    fn a_series_of_fixes_with_their_reasons() {
        let st = towers();
        let frame = LocalFrame::new(LatLon { lat_deg: 52.0, lon_deg: 5.0, alt_m: 0.0 });
        let target = (600.0, 400.0);
        let brg = |s: &Station| {
            let (e, n) = frame.en(s.lat_deg, s.lon_deg);
            let world = (target.0 - e).atan2(target.1 - n).to_degrees();
            (world - s.heading_deg.unwrap_or(0.0)).rem_euclid(360.0)
        };
        let mk = |t: i64, s: &Station, b: f64, fix: Option<&str>| StationBearing {
            timestamp_us: t,
            station: s.name.clone(),
            bearing_deg: b,
            fix: fix.map(String::from),
        };
        let mut bs: Vec<StationBearing> =
            st.iter().enumerate().map(|(i, s)| mk(1000 + i as i64, s, brg(s), None)).collect();
        // A second group 100 s later from one tower only.
        bs.push(mk(100_000_000, &st[0], brg(&st[0]), None));
        let (_, rows) = fix_series(&st, &bs, 60.0, LenthLoss::Mle).unwrap();
        assert_eq!(rows.len(), 2);
        let f = rows[0].result.unwrap();
        assert!((f.x - target.0).abs() < 1e-6 && (f.y - target.1).abs() < 1e-6, "{f:?}");
        assert_eq!(rows[0].n_bearings, 3);
        assert_eq!(rows[1].result, Err("one_station"));
        // Bearings turned round point away: the crossing is behind the towers.
        let away: Vec<StationBearing> = st.iter().map(|s| mk(1, s, (brg(s) + 180.0) % 360.0, Some("x"))).collect();
        let (_, rows) = fix_series(&st, &away, 60.0, LenthLoss::Mle).unwrap();
        assert_eq!(rows[0].result, Err("behind"));
        let bad = vec![mk(1, &Station { name: "Z".into(), ..st[0].clone() }, 10.0, None)];
        assert!(fix_series(&st, &bad, 60.0, LenthLoss::Mle).unwrap_err().to_string().contains("'Z'"));
        let e = parse_stations(Path::new("s.csv"), "station,lat_deg\nA,1\n", None).unwrap_err();
        assert!(e.to_string().contains("s.csv"));
    }

    /// UTM stations: a known point (zone 31N: 500000 E, 5761038.2 N is 52° N, 3° E: the
    /// central meridian, where northing is 0.9996 of the meridian arc, integrated apart), the
    /// southern hemisphere, a zone that does not fit, and the zone missing.
    #[test]
    fn utm_stations_and_their_zones() {
        let z = UtmZone::parse("31n").unwrap();
        let st =
            parse_stations(Path::new("u.csv"), "station,easting_m,northing_m\nA,500000,5761038.2\n", Some(z)).unwrap();
        assert!((st[0].lat_deg - 52.0).abs() < 1e-6 && (st[0].lon_deg - 3.0).abs() < 1e-6, "{:?}", st[0]);
        let south = UtmZone::parse("33S").unwrap();
        let (lat, _) = south.to_lat_lon(500000.0, 6243186.0).unwrap();
        assert!(lat < 0.0);
        assert!(UtmZone::parse("13X").is_err() && UtmZone::parse("61N").is_err());
        let e =
            parse_stations(Path::new("u.csv"), "station,easting_m,northing_m\nA,500000,5762155\n", None).unwrap_err();
        assert!(e.to_string().contains("--utm-zone"), "{e}");
        // Easting beyond any zone's range is refused, naming the file and line.
        let e = parse_stations(Path::new("u.csv"), "station,easting_m,northing_m\nA,1999000,5762155\n", Some(z))
            .unwrap_err()
            .to_string();
        assert!(e.contains("u.csv") && e.contains("line 2"), "{e}");
    }
}
