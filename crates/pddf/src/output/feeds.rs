//! Live feeds for the tools people already run, from one station's latest bearing and
//! the localizer's estimate (`pddf serve`, docs/reference.md "Live feeds"):
//!
//! - [`doa_xml`] and [`doa_json`]: a KrakenSDR-compatible station feed, as df-aggregator
//!   and the tools built on it poll it. Its angle convention is Kraken's, not ours: `DOA`
//!   is measured **counter-clockwise** from the array's forward axis (df-aggregator's
//!   default "inverted" receivers turn it into `HEADING + 360 − DOA`), `HEADING` is the
//!   vehicle's heading clockwise from true north, `CONF` an integer (100 × pddf's
//!   confidence), `TIME` UNIX milliseconds, `FREQUENCY` MHz.
//! - [`cot_bearing`] and [`cot_estimate`]: Cursor-on-Target events (TAK) for a bearing
//!   line and the estimate with its 95 % ellipse. Their `time` and `start` are when they
//!   are sent (a TAK client drops an event already stale by its own clock, which a replay's
//!   data time always is); the data's time is in the remarks.
//!
//! Every name from the input is escaped.

use super::fixes::xml_escape;
use crate::angle::wrap_360;
use serde_json::json;

/// What one station reports: where it is, which way it faces, its latest bearing.
#[derive(Debug, Clone, PartialEq)]
pub struct StationReport {
    /// The station's name (`STATION_ID`).
    pub station: String,
    /// Time of the bearing, UNIX µs.
    pub t_us: i64,
    /// Tag frequency, Hz.
    pub freq_hz: f64,
    /// The station's position, WGS84 degrees.
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Heading of the array's forward axis, degrees clockwise from true north (0 for a
    /// station whose bearings are world azimuths).
    pub heading_deg: f64,
    /// The bearing relative to the forward axis, degrees clockwise (pddf's convention).
    pub bearing_deg: f64,
    /// pddf's confidence, 0–1.
    pub confidence: f64,
    /// SNR in 1 kHz, dB (Kraken's `PWR`); NaN when the bearings carry none, and then the
    /// feed says [`NEUTRAL_PWR`].
    pub snr_db: f64,
}

/// `PWR` when the bearings carry no SNR: a value above any default threshold of the
/// tools that poll the feed (df-aggregator drops lines below `-p`, 10 by default), so
/// that "no SNR" does not read as "no signal". Documented in docs/reference.md.
pub const NEUTRAL_PWR: f64 = 50.0;

/// How long a CoT bearing line stays valid after it is sent, s.
pub const COT_BEARING_STALE_S: f64 = 10.0;
/// How long a CoT estimate stays valid after it is sent, s.
pub const COT_ESTIMATE_STALE_S: f64 = 60.0;

impl StationReport {
    /// The bearing in Kraken's convention: degrees counter-clockwise from the forward
    /// axis, `[0, 360)`.
    pub fn kraken_doa_deg(&self) -> f64 {
        wrap_360(-self.bearing_deg)
    }

    /// Kraken's integer confidence: 100 × pddf's, rounded, 0–100.
    pub fn kraken_conf(&self) -> i64 {
        (self.confidence.clamp(0.0, 1.0) * 100.0).round() as i64
    }

    /// Kraken's `PWR`: the SNR, or [`NEUTRAL_PWR`] when there is none.
    pub fn pwr(&self) -> f64 {
        if self.snr_db.is_finite() { self.snr_db } else { NEUTRAL_PWR }
    }

    /// The world azimuth of the bearing, degrees clockwise from true north.
    pub fn world_deg(&self) -> f64 {
        wrap_360(self.heading_deg + self.bearing_deg)
    }
}

/// A finite number as text (`0` for anything else: the feed's readers parse numbers).
fn num(v: f64, decimals: usize) -> String {
    if v.is_finite() { format!("{v:.decimals$}") } else { "0".into() }
}

/// The KrakenSDR `DOA.xml` of one report.
pub fn doa_xml(r: &StationReport) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<DATA>\n  <STATION_ID>{}</STATION_ID>\n  <TIME>{}</TIME>\n  \
         <FREQUENCY>{}</FREQUENCY>\n  <LOCATION>\n    <LATITUDE>{}</LATITUDE>\n    <LONGITUDE>{}</LONGITUDE>\n    \
         <HEADING>{}</HEADING>\n  </LOCATION>\n  <DOA>{}</DOA>\n  <CONF>{}</CONF>\n  <PWR>{}</PWR>\n</DATA>\n",
        xml_escape(&r.station),
        r.t_us.div_euclid(1000),
        num(r.freq_hz / 1e6, 6),
        num(r.lat_deg, 7),
        num(r.lon_deg, 7),
        num(wrap_360(r.heading_deg), 2),
        num(r.kraken_doa_deg(), 2),
        r.kraken_conf(),
        num(r.pwr(), 1)
    )
}

/// The same as JSON (Kraken's field names, lower case), plus pddf's own world azimuth
/// and confidence for readers who want them.
pub fn doa_json(r: &StationReport) -> serde_json::Value {
    let f = |v: f64| if v.is_finite() { json!(v) } else { json!(null) };
    json!({
        "station_id": r.station,
        "time": r.t_us.div_euclid(1000),
        "frequency": f(r.freq_hz / 1e6),
        "latitude": f(r.lat_deg),
        "longitude": f(r.lon_deg),
        "heading": f(wrap_360(r.heading_deg)),
        "doa": f(r.kraken_doa_deg()),
        "conf": r.kraken_conf(),
        "pwr": f(r.pwr()),
        "pddf_bearing_deg": f(r.bearing_deg),
        "pddf_world_deg": f(r.world_deg()),
        "pddf_confidence": f(r.confidence),
    })
}

/// A CoT time: RFC 3339 UTC with milliseconds.
fn cot_time(us: i64) -> String {
    chrono::DateTime::from_timestamp_micros(us)
        .map(|d| d.to_rfc3339_opts(chrono::SecondsFormat::Millis, true))
        .unwrap_or_else(|| "1970-01-01T00:00:00.000Z".into())
}

/// A CoT uid from names: only letters, digits, `.`, `_` and `-` (others become `-`), so
/// that TAK clients that split or index on it take it whole.
pub fn cot_uid(parts: &[&str]) -> String {
    let mut u: String = parts
        .iter()
        .flat_map(|p| p.chars().chain(std::iter::once('-')))
        .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') { c } else { '-' })
        .collect();
    u.pop();
    u
}

/// A Cursor-on-Target event with `uid`, `kind`, a point `(lat, lon, circular error m)`
/// and `detail`, sent at `sent_us` (its `time` and `start`) and stale `stale_s` later.
fn cot_event(
    uid: &str,
    kind: &str,
    sent_us: i64,
    stale_s: f64,
    (lat, lon, ce_m): (f64, f64, f64),
    detail: &str,
) -> String {
    let (t, stale) = (cot_time(sent_us), cot_time(sent_us + (stale_s * 1e6) as i64));
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<event version=\"2.0\" uid=\"{}\" type=\"{kind}\" how=\"m-g\" \
         time=\"{t}\" start=\"{t}\" stale=\"{stale}\"><point lat=\"{}\" lon=\"{}\" hae=\"0\" ce=\"{}\" le=\"9999999\"/>\
         <detail>{detail}</detail></event>\n",
        xml_escape(uid),
        num(lat, 7),
        num(lon, 7),
        num(ce_m, 1),
    )
}

/// A bearing line from the station as a CoT event, sent at `sent_us`: a `u-rb-a`
/// range-and-bearing line of `length_m`, its bearing the world azimuth in degrees from
/// true north (`northRef` 0 true, `bearingUnits` 0 degrees, `rangeUnits` 0 metric; the
/// range is in metres), stale [`COT_BEARING_STALE_S`] after sending.
pub fn cot_bearing(r: &StationReport, tag: &str, length_m: f64, sent_us: i64) -> String {
    let detail = format!(
        "<range value=\"{}\"/><bearing value=\"{}\"/><inclination value=\"0\"/><rangeUnits value=\"0\"/>\
         <bearingUnits value=\"0\"/><northRef value=\"0\"/><contact callsign=\"{}\"/>\
         <remarks>{} bearing, confidence {}, data time {}</remarks>",
        num(length_m, 0),
        num(r.world_deg(), 2),
        xml_escape(&format!("{} → {tag}", r.station)),
        xml_escape(tag),
        num(r.confidence, 2),
        cot_time(r.t_us)
    );
    let uid = cot_uid(&["pddf", &r.station, tag, "bearing"]);
    cot_event(&uid, "u-rb-a", sent_us, COT_BEARING_STALE_S, (r.lat_deg, r.lon_deg, 10.0), &detail)
}

/// The estimate `e` of `tag` as a CoT event sent at `sent_us`: a point with its 95 %
/// ellipse in `<shape>` as TAK reads it (`major` and `minor` the semi-axes, m; `angle`
/// the major axis's azimuth, degrees from true north) and `ce` the semi-major axis;
/// stale [`COT_ESTIMATE_STALE_S`] after sending.
pub fn cot_estimate(tag: &str, e: &super::live::EstimateEvent, sent_us: i64) -> String {
    let detail = format!(
        "<contact callsign=\"{}\"/><shape><ellipse major=\"{}\" minor=\"{}\" angle=\"{}\"/></shape>\
         <remarks>pddf estimate, 95 % ellipse (semi-axes), data time {}</remarks>",
        xml_escape(tag),
        num(e.major_m, 1),
        num(e.minor_m, 1),
        num(e.orientation_deg, 1),
        cot_time(e.t_us)
    );
    let uid = cot_uid(&["pddf", tag, "estimate"]);
    cot_event(&uid, "a-u-G", sent_us, COT_ESTIMATE_STALE_S, (e.lat, e.lon, e.major_m), &detail)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report() -> StationReport {
        StationReport {
            station: "cart <1> & \"2\"".into(),
            t_us: 1_765_000_000_123_456,
            freq_hz: 150.1e6,
            lat_deg: 52.0,
            lon_deg: 5.0,
            heading_deg: 30.0,
            bearing_deg: 90.0,
            confidence: 0.876,
            snr_db: 21.3,
        }
    }

    /// A tag 90° to the right of a cart heading 30°: world azimuth 120°. Kraken's DOA is
    /// counter-clockwise, so 270°; df-aggregator's default reading, HEADING + 360 − DOA,
    /// gives back 120°.
    #[test]
    fn the_kraken_feed_keeps_its_own_convention() {
        let r = report();
        let x = doa_xml(&r);
        let field = |k: &str| x.split(&format!("<{k}>")).nth(1).unwrap().split(&format!("</{k}>")).next().unwrap();
        assert_eq!(field("DOA"), "270.00");
        assert_eq!(field("HEADING"), "30.00");
        assert_eq!(field("CONF"), "88");
        assert_eq!(field("TIME"), "1765000000123");
        assert_eq!(field("FREQUENCY"), "150.100000");
        let doa: f64 = field("DOA").parse().unwrap();
        let heading: f64 = field("HEADING").parse().unwrap();
        assert!((wrap_360(heading + 360.0 - doa) - r.world_deg()).abs() < 1e-9);
        assert!((r.world_deg() - 120.0).abs() < 1e-12);
        // The name is escaped, never markup.
        assert_eq!(field("STATION_ID"), "cart &lt;1&gt; &amp; &quot;2&quot;");
        let j = doa_json(&r);
        assert_eq!(j["conf"], 88);
        assert_eq!(j["doa"], 270.0);
        assert_eq!(j["station_id"], "cart <1> & \"2\"");
    }

    #[test]
    fn bad_numbers_never_reach_the_feeds_as_nan() {
        let r = StationReport { bearing_deg: f64::NAN, snr_db: f64::INFINITY, ..report() };
        let x = doa_xml(&r);
        assert!(!x.contains("NaN") && !x.contains("inf"), "{x}");
        assert!(doa_json(&r)["doa"].is_null());
    }

    /// No SNR is not "no signal": PWR is the neutral value, above df-aggregator's
    /// default threshold of 10.
    #[test]
    fn no_snr_gives_a_neutral_power() {
        let r = StationReport { snr_db: f64::NAN, ..report() };
        let x = doa_xml(&r);
        let pwr: f64 = x.split("<PWR>").nth(1).unwrap().split("</PWR>").next().unwrap().parse().unwrap();
        assert_eq!(pwr, NEUTRAL_PWR);
        assert!(pwr > 10.0);
        assert_eq!(doa_json(&r)["pwr"], NEUTRAL_PWR);
        assert_eq!(doa_json(&report())["pwr"], 21.3);
    }

    /// The bearing line and the estimate: sent-time stamps with their stale intervals, the
    /// data time in the remarks, true north, semi-axes, and uids without spaces.
    #[test]
    fn cot_events_carry_the_bearing_and_the_ellipse() {
        let r = report();
        let sent = r.t_us + 3_600_000_000;
        let b = cot_bearing(&r, "fox <1>", 2000.0, sent);
        assert!(b.contains("type=\"u-rb-a\"") && b.contains("<bearing value=\"120.00\"/>"), "{b}");
        assert!(b.contains("<northRef value=\"0\"/>") && b.contains("<range value=\"2000\"/>"), "{b}");
        assert!(b.contains("fox &lt;1&gt;") && !b.contains("fox <1>"), "{b}");
        assert!(
            b.contains("time=\"2025-12-06T06:46:40.123Z\"") && b.contains("stale=\"2025-12-06T06:46:50.123Z\""),
            "{b}"
        );
        assert!(b.contains("data time 2025-12-06T05:46:40.123Z"), "{b}");
        let uid = b.split("uid=\"").nth(1).unwrap().split('"').next().unwrap();
        assert_eq!(uid, "pddf-cart--1-----2--fox--1--bearing");
        let ev = crate::output::live::EstimateEvent {
            t_us: r.t_us,
            lat: 52.001,
            lon: 5.002,
            sd_east_m: 10.0,
            sd_north_m: 10.0,
            major_m: 30.0,
            minor_m: 10.0,
            orientation_deg: 45.0,
            line: None,
        };
        let e = cot_estimate("fox cub", &ev, sent);
        assert!(e.contains("lat=\"52.0010000\"") && e.contains("ce=\"30.0\""), "{e}");
        assert!(e.contains("<ellipse major=\"30.0\" minor=\"10.0\" angle=\"45.0\"/>"), "{e}");
        assert!(e.contains("uid=\"pddf-fox-cub-estimate\"") && e.contains("stale=\"2025-12-06T06:47:40.123Z\""), "{e}");
    }
}
