//! Fixes from fixed stations (towers): the stations CSV, bearings that name their
//! station, bearings grouped into fixes, and one fix per group by Lenth's estimators
//! ([`super::lenth`]), each with its reason where there is none (docs/reference.md, "Fixed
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

impl UtmZone {
    /// `(easting, northing)` in this zone (WGS84) of a latitude and longitude; the false
    /// northing is this zone's hemisphere's, whatever side of the equator the point is.
    pub fn from_lat_lon(&self, lat_deg: f64, lon_deg: f64) -> (f64, f64) {
        let (mut northing, easting, _) = utm::to_utm_wgs84(lat_deg, lon_deg, self.number);
        // The crate chooses the false northing by the point's own hemisphere.
        if self.north && lat_deg <= 0.0 {
            northing -= 10_000_000.0;
        } else if !self.north && lat_deg > 0.0 {
            northing += 10_000_000.0;
        }
        (easting, northing)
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
        let t = crate::iq::parse_timestamp_us(get(it));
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

/// How bearings without a `fix` column are grouped into fixes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FixWindow {
    /// Found from the data: a new fix after a gap between bursts of bearings
    /// ([`burst_gap_s`]); one fix when the gaps show no bursts.
    Auto,
    /// One fix from every bearing (a resting animal).
    All,
    /// The bearings within this many seconds of a group's first.
    Seconds(f64),
}

impl FixWindow {
    /// Parses `auto`, `all`, or a duration: seconds (`90`), or with a unit (`90s`,
    /// `5min`, `2h`; [`crate::units::parse_duration_s`]).
    pub fn parse(s: &str) -> std::result::Result<FixWindow, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "auto" => Ok(FixWindow::Auto),
            "all" => Ok(FixWindow::All),
            t => match crate::units::parse_duration_s(t) {
                Ok(v) if v > 0.0 && v <= 1e9 => Ok(FixWindow::Seconds(v)),
                _ => Err(format!("'{s}': give auto, all, or a duration in seconds (90, 90s, 5min, 2h)")),
            },
        }
    }
}

/// Ratio between the shortest gap that separates bursts of bearings and the longest gap
/// within one, at the least, for [`FixWindow::Auto`] to split there.
pub const BURST_RATIO: f64 = 4.0;

/// The gap (s) after which a new fix begins, found from the data ([`FixWindow::Auto`]),
/// or `None` when the bearings show no bursts (one fix). The gaps between consecutive
/// bearings (each at least 1 s: a clock's resolution), sorted, are split at their widest
/// jump in ratio, at least [`BURST_RATIO`]; the threshold is the geometric mean of the two
/// gaps either side. A split that leaves more than a quarter of its groups with bearings
/// from one station only is no split into fixes (a round of readings walked from tower to
/// tower): the next widest jump is tried, then none.
pub fn burst_gap_s(bearings: &[StationBearing]) -> Option<f64> {
    let mut gaps: Vec<f64> =
        bearings.windows(2).map(|w| ((w[1].timestamp_us - w[0].timestamp_us) as f64 * 1e-6).max(1.0)).collect();
    gaps.sort_by(f64::total_cmp);
    let mut jumps: Vec<(f64, f64)> =
        gaps.windows(2).filter(|g| g[1] >= BURST_RATIO * g[0]).map(|g| (g[1] / g[0], (g[0] * g[1]).sqrt())).collect();
    jumps.sort_by(|a, b| b.0.total_cmp(&a.0));
    jumps.into_iter().map(|(_, gap)| gap).find(|&gap| {
        let groups = split_at_gaps(bearings, gap);
        let single = groups.iter().filter(|g| distinct_stations(g) < 2).count();
        4 * single <= groups.len()
    })
}

/// The bearings (in time order) split wherever two consecutive ones lie more than
/// `gap_s` apart.
fn split_at_gaps(bearings: &[StationBearing], gap_s: f64) -> Vec<&[StationBearing]> {
    let gap_us = (gap_s * 1e6) as i64;
    let mut out = Vec::new();
    let mut start = 0;
    for k in 1..=bearings.len() {
        if k == bearings.len() || bearings[k].timestamp_us - bearings[k - 1].timestamp_us > gap_us {
            out.push(&bearings[start..k]);
            start = k;
        }
    }
    out
}

fn distinct_stations(g: &[StationBearing]) -> usize {
    let mut names: Vec<&str> = g.iter().map(|b| b.station.as_str()).collect();
    names.sort_unstable();
    names.dedup();
    names.len()
}

/// Magnetic bearings made true: the declination `d` (degrees east of true north,
/// negative west) added to each bearing's world azimuth. A station with a heading has its
/// heading turned (its array was set up by the compass), its relative bearings kept; one
/// without has its bearings, world azimuths, turned.
pub fn apply_declination(stations: &mut [Station], bearings: &mut [StationBearing], d: f64) {
    for s in stations.iter_mut() {
        if let Some(h) = s.heading_deg.as_mut() {
            *h = (*h + d).rem_euclid(360.0);
        }
    }
    for b in bearings.iter_mut() {
        if stations.iter().any(|s| s.name == b.station && s.heading_deg.is_none()) {
            b.bearing_deg = (b.bearing_deg + d).rem_euclid(360.0);
        }
    }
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
/// time as `window` says, in the frame of the first station. Bearings (in time order)
/// from unknown stations are an error naming the station.
pub fn fix_groups(
    stations: &[Station],
    bearings: &[StationBearing],
    window: FixWindow,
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
    } else if let FixWindow::Seconds(window_s) = window {
        let w = (window_s * 1e6) as i64;
        for b in bearings {
            match groups.last_mut() {
                Some(g) if b.timestamp_us - g.1[0].timestamp_us <= w => g.1.push(b),
                _ => groups.push(((groups.len() + 1).to_string(), vec![b])),
            }
        }
    } else {
        let gap = if window == FixWindow::Auto { burst_gap_s(bearings) } else { None };
        let parts = match gap {
            Some(gap) => split_at_gaps(bearings, gap),
            None if bearings.is_empty() => Vec::new(),
            None => vec![bearings],
        };
        for (k, part) in parts.into_iter().enumerate() {
            groups.push(((k + 1).to_string(), part.iter().collect()));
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
    window: FixWindow,
    loss: LenthLoss,
) -> Result<(LocalFrame, Vec<FixRow>)> {
    let (frame, groups) = fix_groups(stations, bearings, window)?;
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
        let (_, rows) = fix_series(&st, &bs, FixWindow::Seconds(60.0), LenthLoss::Mle).unwrap();
        assert_eq!(rows.len(), 2);
        let f = rows[0].result.unwrap();
        assert!((f.x - target.0).abs() < 1e-6 && (f.y - target.1).abs() < 1e-6, "{f:?}");
        assert_eq!(rows[0].n_bearings, 3);
        assert_eq!(rows[1].result, Err("one_station"));
        // Bearings turned round point away: the crossing is behind the towers.
        let away: Vec<StationBearing> = st.iter().map(|s| mk(1, s, (brg(s) + 180.0) % 360.0, Some("x"))).collect();
        let (_, rows) = fix_series(&st, &away, FixWindow::Auto, LenthLoss::Mle).unwrap();
        assert_eq!(rows[0].result, Err("behind"));
        let bad = vec![mk(1, &Station { name: "Z".into(), ..st[0].clone() }, 10.0, None)];
        assert!(fix_series(&st, &bad, FixWindow::Auto, LenthLoss::Mle).unwrap_err().to_string().contains("'Z'"));
        let e = parse_stations(Path::new("s.csv"), "station,lat_deg\nA,1\n", None).unwrap_err();
        assert!(e.to_string().contains("s.csv"));
    }

    /// Fixes found from the bearings' times: bursts of readings an hour apart split
    /// between the bursts; readings a few minutes apart throughout, or a split that would
    /// leave fixes of one tower (a round walked from tower to tower), give none.
    #[test]
    fn bursts_and_rounds() {
        let b = |t_s: f64, s: &str| StationBearing {
            timestamp_us: (t_s * 1e6) as i64,
            station: s.into(),
            bearing_deg: 0.0,
            fix: None,
        };
        let mut bursts = Vec::new();
        for k in 0..5 {
            let t0 = 3600.0 * k as f64;
            bursts.extend([b(t0, "A"), b(t0 + 20.0, "B"), b(t0 + 45.0, "C")]);
        }
        let gap = burst_gap_s(&bursts).unwrap();
        assert!((45.0..3600.0).contains(&gap), "{gap}");
        assert_eq!(fix_groups(&towers_abc(), &bursts, FixWindow::Auto).unwrap().1.len(), 5);
        assert_eq!(fix_groups(&towers_abc(), &bursts, FixWindow::All).unwrap().1.len(), 1);
        // Minutes apart throughout, tower after tower, the walk between them longer.
        let mut round = Vec::new();
        for (k, s) in ["A", "B", "C"].iter().enumerate() {
            for j in 0..5 {
                round.push(b(1500.0 * k as f64 + 120.0 * j as f64, s));
            }
        }
        assert_eq!(burst_gap_s(&round), None);
        assert_eq!(fix_groups(&towers_abc(), &round, FixWindow::Auto).unwrap().1.len(), 1);
        assert!(fix_groups(&towers_abc(), &round, FixWindow::Seconds(60.0)).unwrap().1.len() > 10);
        assert_eq!(burst_gap_s(&round[..1]), None);
        assert_eq!(FixWindow::parse("10min"), Ok(FixWindow::Seconds(600.0)));
        assert_eq!(FixWindow::parse("ALL"), Ok(FixWindow::All));
        assert!(FixWindow::parse("0").is_err() && FixWindow::parse("soon").is_err());
    }

    fn towers_abc() -> Vec<Station> {
        parse_stations(Path::new("s.csv"), "station,lat_deg,lon_deg\nA,52.0,5.0\nB,52.01,5.0\nC,52.0,5.02\n", None)
            .unwrap()
    }

    /// Times as µs or ISO 8601, with a zone, without one (UTC), with a space.
    #[test]
    fn csv_times_in_microseconds_or_iso_8601() {
        use crate::iq::parse_timestamp_us;
        let us = Some(1_780_300_800_000_000);
        for t in [
            "1780300800000000",
            "2026-06-01T08:00:00Z",
            "2026-06-01T10:00:00+02:00",
            "2026-06-01T08:00:00",
            "2026-06-01 08:00:00",
        ] {
            assert_eq!(parse_timestamp_us(t), us, "{t}");
        }
        assert_eq!(parse_timestamp_us("2026-06-01T08:00:00.25Z"), us.map(|u| u + 250_000));
        for bad in ["", "noon", "2026-13-01T08:00:00Z", "1e6", "-5", "2300-01-01T00:00:00Z"] {
            assert_eq!(parse_timestamp_us(bad), None, "{bad}");
        }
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
        let (e, n) = z.from_lat_lon(52.0, 3.0);
        assert!((e - 500000.0).abs() < 0.01 && (n - 5761038.2).abs() < 0.1, "{e} {n}");
        let south = UtmZone::parse("33S").unwrap();
        let (lat, lon) = south.to_lat_lon(512345.0, 6243186.0).unwrap();
        let (e, n) = south.from_lat_lon(lat, lon);
        assert!((e - 512345.0).abs() < 0.01 && (n - 6243186.0).abs() < 0.01, "{e} {n}");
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
