//! Helpers shared by the CLI's integration tests.
#![allow(dead_code)] // each test file uses some of these

/// RMC + HDT sentences (with checksums) for a track CSV's rows.
pub fn nmea_from_track_csv(csv: &str) -> Vec<String> {
    let ck = |body: &str| format!("${body}*{:02X}\r\n", body.bytes().fold(0u8, |a, b| a ^ b));
    let mut out = Vec::new();
    for l in csv.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let t_us: i64 = f[0].parse().unwrap();
        let (lat, lon): (f64, f64) = (f[1].parse().unwrap(), f[2].parse().unwrap());
        let secs = t_us.div_euclid(1_000_000);
        let (day, sod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
        // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
        let z = day + 719_468;
        let era = z.div_euclid(146_097);
        let doe = z - era * 146_097;
        let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
        let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
        let mp = (5 * doy + 2) / 153;
        let d = doy - (153 * mp + 2) / 5 + 1;
        let m = if mp < 10 { mp + 3 } else { mp - 9 };
        let y = yoe + era * 400 + (m <= 2) as i64;
        let frac = (t_us.rem_euclid(1_000_000)) as f64 / 1e6;
        let hms = format!("{:02}{:02}{:05.2}", sod / 3600, sod / 60 % 60, (sod % 60) as f64 + frac);
        let dm = |v: f64, w: usize| format!("{:0w$}{:08.5}", v.abs().trunc() as i64, v.abs().fract() * 60.0, w = w);
        out.push(ck(&format!(
            "GPRMC,{hms},A,{},{},{},{},0.0,0.0,{:02}{:02}{:02},,,A",
            dm(lat, 2),
            if lat >= 0.0 { "N" } else { "S" },
            dm(lon, 3),
            if lon >= 0.0 { "E" } else { "W" },
            d,
            m,
            y % 100
        )));
        if let Some(h) = f.get(4).filter(|h| !h.is_empty()) {
            out.push(ck(&format!("GPHDT,{h},T")));
        }
    }
    out
}

/// The run summary `pddf locate --summary` wrote (docs/reference.md, "Run summary").
pub fn read_summary(p: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The summary's error against the truth, m.
pub fn summary_error_m(s: &serde_json::Value) -> f64 {
    s["truth"]["error_m"].as_f64().unwrap_or_else(|| panic!("no truth error in {s}"))
}

/// Distance, m, from the last estimate of an estimates file (CSV or JSON lines) to the
/// last tag position of a truth CSV: computed here, on a local flat-earth approximation
/// (mm-exact at these distances), not by pddf.
pub fn final_error_m(estimates: &std::path::Path, truth: &std::path::Path) -> f64 {
    let est = std::fs::read_to_string(estimates).unwrap();
    let last = est.lines().rfind(|l| !l.trim().is_empty()).unwrap();
    let (lat, lon): (f64, f64) = if last.starts_with('{') {
        let v: serde_json::Value = serde_json::from_str(last).unwrap();
        (v["lat_deg"].as_f64().unwrap(), v["lon_deg"].as_f64().unwrap())
    } else {
        let f: Vec<&str> = last.split(',').collect();
        (f[1].parse().unwrap(), f[2].parse().unwrap())
    };
    let truth = std::fs::read_to_string(truth).unwrap();
    let t: Vec<&str> = truth.lines().rfind(|l| !l.trim().is_empty()).unwrap().split(',').collect();
    let (tlat, tlon): (f64, f64) = (t[1].parse().unwrap(), t[2].parse().unwrap());
    let r = 6_371_008.8;
    let dn = (lat - tlat).to_radians() * r;
    let de = (lon - tlon).to_radians() * r * tlat.to_radians().cos();
    de.hypot(dn)
}
