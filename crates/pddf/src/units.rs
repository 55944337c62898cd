//! Durations and lengths as people write them on a command line: a bare number in the
//! base unit (seconds, metres), or with a unit (`90s`, `5min`, `2h`; `500m`, `2km`).
//!
//! For a duration `m` is minutes (`10m`: ten minutes, as `sleep` and `timeout` read it);
//! for a length `m` is metres. Frequencies keep their own SI reading in the CLI.

/// Seconds from `90`, `90s`, `1.5min`, `10m`, `2h`, `1d` (no sign, finite).
pub fn parse_duration_s(s: &str) -> Result<f64, String> {
    let t = s.trim().to_ascii_lowercase();
    let units: [(&str, f64); 11] = [
        ("seconds", 1.0),
        ("second", 1.0),
        ("secs", 1.0),
        ("sec", 1.0),
        ("minutes", 60.0),
        ("min", 60.0),
        ("ms", 1e-3),
        ("s", 1.0),
        ("m", 60.0),
        ("h", 3600.0),
        ("d", 86_400.0),
    ];
    number_with_unit(&t, &units).ok_or_else(|| format!("'{}' is not a duration (write 90, 90s, 5min or 2h)", s.trim()))
}

/// Metres from `500`, `500m`, `2km`, `2.5 km`, `30cm` (no sign, finite).
pub fn parse_length_m(s: &str) -> Result<f64, String> {
    let t = s.trim().to_ascii_lowercase();
    let units: [(&str, f64); 4] = [("km", 1e3), ("cm", 1e-2), ("mm", 1e-3), ("m", 1.0)];
    number_with_unit(&t, &units).ok_or_else(|| format!("'{}' is not a length (write 200, 200m or 2km)", s.trim()))
}

/// The number before the first unit of `units` that `t` ends with (longest names first),
/// times its factor; a bare number as it is.
fn number_with_unit(t: &str, units: &[(&str, f64)]) -> Option<f64> {
    let (num, k) = units
        .iter()
        .find_map(|&(u, k)| t.strip_suffix(u).map(|n| (n, k)))
        .filter(|(n, _)| !n.trim().is_empty())
        .unwrap_or((t, 1.0));
    let v: f64 = num.trim().parse().ok()?;
    (v.is_finite() && v >= 0.0).then_some(v * k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_and_lengths_with_and_without_units() {
        for (s, want) in [("90", 90.0), ("90s", 90.0), ("1.5min", 90.0), ("10m", 600.0), ("2h", 7200.0), (" 3 s ", 3.0)]
        {
            assert_eq!(parse_duration_s(s), Ok(want), "{s}");
        }
        assert_eq!(parse_duration_s("250ms"), Ok(0.25));
        for (s, want) in [("200", 200.0), ("200m", 200.0), ("2km", 2000.0), ("2.5 km", 2500.0), ("30cm", 0.3)] {
            assert_eq!(parse_length_m(s), Ok(want), "{s}");
        }
        for bad in ["", "m", "km", "-3", "nan", "inf", "2 parsecs", "1e400"] {
            assert!(parse_duration_s(bad).is_err() && parse_length_m(bad).is_err(), "{bad}");
        }
    }
}
