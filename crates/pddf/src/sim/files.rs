//! The simulator's outputs as files, in docs/reference.md's formats, and the truth read back.
//!
//! - A recording: its SigMF data (the generator's bytes, streamed), its metadata (with
//!   the scenario under `pddf:scenario`) and its truth CSV (`timestamp_us,bearing_deg`,
//!   every millisecond).
//! - A survey: its track CSV ([`crate::gps::csv::write_track`]), bearings CSV and truth
//!   CSV (the tag and platform at every GPS fix).
//!
//! The writers take any `Write`; the caller decides where it goes (the CLI writes whole
//! files beside their destination and renames them into place).

use super::survey::Survey;
use super::{BearingSchedule, RecordingGenerator, RecordingScenario};
use crate::error::{Error, Result};
use crate::iq::IqData;
use std::io::Write;
use std::path::Path;

/// The header of a survey's truth CSV.
pub const SURVEY_TRUTH_HEADER: &str =
    "timestamp_us,tag_lat_deg,tag_lon_deg,tag_east_m,tag_north_m,platform_east_m,platform_north_m,bearing_deg";

/// Streams the generator's samples into `w`, 65,536 at a time; `progress` sees the
/// samples written so far after each block and returns false to stop (then `Ok(false)`).
pub fn write_recording_data(
    g: &mut RecordingGenerator,
    w: &mut dyn Write,
    progress: &mut dyn FnMut(u64) -> bool,
) -> std::io::Result<bool> {
    let mut buf = IqData::new(g.scenario().datatype);
    let mut done = 0u64;
    while g.remaining() > 0 {
        done += g.fill(&mut buf, 1 << 16) as u64;
        let bytes: &[u8] = match &buf {
            IqData::Ci8(v) => bytemuck::cast_slice(v),
            IqData::Ci16(v) => bytemuck::cast_slice(v),
            IqData::Cf32(v) => bytemuck::cast_slice(v),
        };
        w.write_all(bytes)?;
        if !progress(done) {
            return Ok(false);
        }
    }
    Ok(true)
}

/// A recording's truth CSV: the bearing every millisecond, and at the end.
pub fn write_recording_truth(sc: &RecordingScenario, w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "timestamp_us,bearing_deg")?;
    let n_ms = (sc.duration_s * 1e3).floor() as u64;
    for i in 0..=n_ms {
        let ts = i as f64 * 1e-3;
        writeln!(w, "{},{:.4}", sc.start_us + i as i64 * 1000, sc.bearing.bearing_at(ts))?;
    }
    Ok(())
}

/// A recording's SigMF metadata, pointing at `data_path`, with the scenario under
/// `pddf:scenario` (a tabulated schedule left out: the truth CSV holds it).
pub fn recording_metadata(sc: &RecordingScenario, data_path: &Path) -> Result<String> {
    let rec = sc.recording(data_path.to_path_buf());
    let mut described = sc.clone();
    if let BearingSchedule::Table { deg, .. } = &mut described.bearing {
        deg.clear();
    }
    let mut extra = serde_json::Map::new();
    let v = serde_json::to_value(&described).map_err(|e| Error::config(format!("describing the scenario: {e}")))?;
    extra.insert("pddf:scenario".into(), v);
    Ok(rec.meta_json("pddf simulated recording", extra))
}

/// A survey's bearings CSV (docs/reference.md; an unknown σ is an empty field).
pub fn write_survey_bearings(sv: &Survey, w: &mut dyn Write) -> std::io::Result<()> {
    let mut bw = crate::bearing::BearingWriter::new(w)?;
    for b in &sv.bearings {
        bw.write_record(b)?;
    }
    Ok(())
}

/// A survey's truth CSV ([`SURVEY_TRUTH_HEADER`]): the tag and the platform at every fix.
pub fn write_survey_truth(sv: &Survey, w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "{SURVEY_TRUTH_HEADER}")?;
    for t in &sv.truth {
        let (lat, lon) = sv.frame.latlon(t.tag_east_m, t.tag_north_m);
        writeln!(
            w,
            "{},{lat:.8},{lon:.8},{:.3},{:.3},{:.3},{:.3},{:.3}",
            t.timestamp_us, t.tag_east_m, t.tag_north_m, t.platform_east_m, t.platform_north_m, t.bearing_deg
        )?;
    }
    Ok(())
}

/// The last tag position of a truth CSV (its `tag_lat_deg` and `tag_lon_deg` columns),
/// as latitude/longitude, degrees.
pub fn read_truth_position(path: &Path) -> Result<(f64, f64)> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| header.iter().position(|c| c.trim() == name);
    let (Some(ilat), Some(ilon)) = (col("tag_lat_deg"), col("tag_lon_deg")) else {
        return Err(Error::format(path, "line 1: a truth CSV needs tag_lat_deg and tag_lon_deg columns"));
    };
    let last = lines.rfind(|l| !l.trim().is_empty()).ok_or_else(|| Error::format(path, "no truth rows"))?;
    let f: Vec<&str> = last.split(',').collect();
    let get = |k: usize| f.get(k).and_then(|s| s.trim().parse::<f64>().ok()).filter(|v| v.is_finite());
    match (get(ilat), get(ilon)) {
        (Some(a), Some(b)) if a.abs() <= 90.0 && b.abs() <= 180.0 => Ok((a, b)),
        _ => Err(Error::format(path, "last row: unreadable tag position")),
    }
}

/// One row of a truth CSV read as a series: the tag's position at a fix or a time.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthRow {
    /// The `fix` column, where the file has one (a tower network's truth).
    pub fix: Option<String>,
    /// The `timestamp_us` column (µs or ISO 8601), where the file has one.
    pub t_us: Option<i64>,
    /// The tag's latitude and longitude, degrees.
    pub lat_deg: f64,
    /// See `lat_deg`.
    pub lon_deg: f64,
}

/// Every row of a truth CSV (`tag_lat_deg`, `tag_lon_deg`, or with `utm` its zone
/// `tag_easting_m`, `tag_northing_m`; optionally `fix` and `timestamp_us`): a tower
/// network's truth, a fix each, or a walking tag's. A row that cannot be read is an error
/// naming its line: a truth is not guessed at.
pub fn read_truth_rows(path: &Path, utm: Option<crate::localize::stations::UtmZone>) -> Result<Vec<TruthRow>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let header: Vec<&str> = lines.next().map_or(Vec::new(), |(_, h)| h.split(',').map(str::trim).collect());
    let col = |name: &str| header.iter().position(|c| *c == name);
    let projected = utm.filter(|_| col("tag_lat_deg").is_none());
    let (a, b) = if projected.is_some() { ("tag_easting_m", "tag_northing_m") } else { ("tag_lat_deg", "tag_lon_deg") };
    let (Some(ilat), Some(ilon)) = (col(a), col(b)) else {
        return Err(Error::format(
            path,
            "line 1: a truth CSV needs tag_lat_deg and tag_lon_deg columns (or tag_easting_m, tag_northing_m with \
             --utm-zone)",
        ));
    };
    let (ifix, it) = (col("fix"), col("timestamp_us"));
    let mut out = Vec::new();
    for (i, l) in lines {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        let get = |k: usize| f.get(k).copied().unwrap_or("");
        let num = |k: usize| get(k).parse::<f64>().ok().filter(|v| v.is_finite());
        let (Some(lat), Some(lon)) = (num(ilat), num(ilon)) else {
            return Err(Error::format(path, format!("line {}: cannot read the tag's position", i + 1)));
        };
        let (lat, lon) = match projected {
            Some(z) => z.to_lat_lon(lat, lon).map_err(|e| Error::format(path, format!("line {}: {e}", i + 1)))?,
            None => (lat, lon),
        };
        if lat.abs() > 90.0 || lon.abs() > 180.0 {
            return Err(Error::format(path, format!("line {}: latitude {lat} or longitude {lon} out of range", i + 1)));
        }
        let t_us = match it.map(get) {
            None | Some("") => None,
            Some(t) => Some(
                crate::iq::parse_timestamp_us(t)
                    .ok_or_else(|| Error::format(path, format!("line {}: cannot read the time '{t}'", i + 1)))?,
            ),
        };
        let fix = ifix.map(get).filter(|v| !v.is_empty()).map(String::from);
        out.push(TruthRow { fix, t_us, lat_deg: lat, lon_deg: lon });
    }
    if out.is_empty() {
        return Err(Error::format(path, "no truth rows"));
    }
    Ok(out)
}

/// The truth row for a fix: the one of its name, else the one nearest its time, else
/// (a truth without either) the last row.
pub fn truth_for<'a>(rows: &'a [TruthRow], fix: &str, t_us: i64) -> Option<&'a TruthRow> {
    if rows.iter().any(|r| r.fix.is_some()) {
        return rows.iter().find(|r| r.fix.as_deref() == Some(fix));
    }
    if rows.iter().any(|r| r.t_us.is_some()) {
        return rows.iter().filter(|r| r.t_us.is_some()).min_by_key(|r| r.t_us.map_or(i64::MAX, |t| (t - t_us).abs()));
    }
    rows.last()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::survey::{SurveyScenario, simulate_survey};

    /// A survey written and read back: the bearings through the reader (no NaN, σ kept),
    /// the truth's last position, and a truth file without its columns refused.
    #[test]
    fn survey_files_read_back() {
        let sv = simulate_survey(&SurveyScenario { duration_s: 5.0, ..Default::default() });
        let mut b = Vec::new();
        write_survey_bearings(&sv, &mut b).unwrap();
        let text = String::from_utf8(b.clone()).unwrap();
        assert!(!text.contains("NaN"));
        let (back, warns) = crate::bearing::read_bearings(Path::new("b.csv"), &b[..]).unwrap();
        assert_eq!(back.len(), sv.bearings.len());
        assert!(warns.is_empty());
        for (x, y) in back.iter().zip(&sv.bearings) {
            assert_eq!(x.timestamp_us, y.timestamp_us);
            assert!((x.bearing_deg - y.bearing_deg).abs() < 6e-4);
            assert_eq!(x.sigma_deg.is_some(), y.sigma_deg.is_some());
        }
        let dir = std::env::temp_dir().join(format!("pddf-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("truth.csv");
        let mut t = Vec::new();
        write_survey_truth(&sv, &mut t).unwrap();
        std::fs::write(&p, &t).unwrap();
        let (lat, lon) = read_truth_position(&p).unwrap();
        let last = sv.truth.last().unwrap();
        let (want_lat, want_lon) = sv.frame.latlon(last.tag_east_m, last.tag_north_m);
        assert!((lat - want_lat).abs() < 1e-7 && (lon - want_lon).abs() < 1e-7);
        std::fs::write(&p, "timestamp_us,lat\n1,2\n").unwrap();
        let e = read_truth_position(&p).unwrap_err().to_string();
        assert!(e.contains("truth.csv") && e.contains("tag_lat_deg"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
