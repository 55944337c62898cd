//! One module per subcommand.

pub mod audio;
pub mod bearings;
pub mod calibrate;
pub mod demo;
pub mod evaluate;
pub mod follow;
pub mod live;
pub mod locate;
pub mod plan;
pub mod rows;
pub mod serve;
pub mod simulate;
pub mod stations;
pub mod survey;

use clap::Args;
use clap::builder::TypedValueParser as _;
use pddf::iq::sigmf::RADIO_HZ;
use pddf::iq::{Datatype, RecordingParams, parse_start_time};

/// Recording parameters given as options; they override the SigMF metadata.
#[derive(Args, Debug, Clone, Default)]
pub struct RecordingArgs {
    /// Sample datatype: ci8 (cs8), ci16_le (cs16), cf32_le (cf32).
    #[arg(long)]
    pub datatype: Option<String>,
    /// Sample rate: Hz, or with a unit (2M, 2e6, 20MHz).
    #[arg(long, value_parser = sample_rate)]
    pub sample_rate: Option<f64>,
    /// Centre (tuned) frequency: Hz, or with a unit (149.95M, 149.95MHz, 2.4G).
    #[arg(long, value_parser = radio_freq)]
    pub center_freq: Option<f64>,
    /// Tag frequency: Hz, or with a unit (150.1M); `pddf bearings` takes several,
    /// comma-separated (F1,F2,…), and adds a `tag_hz` column.
    #[arg(long, value_delimiter = ',', value_parser = radio_freq)]
    pub tag_freq: Vec<f64>,
    /// Number of antennas (3–16).
    #[arg(long, value_parser = clap::value_parser!(u64).range(3..=16).map(|v| v as usize))]
    pub antennas: Option<usize>,
    /// Samples per antenna dwell: how long the switch stays on each antenna.
    #[arg(long, value_parser = clap::value_parser!(u64).range(4..=pddf::array::MAX_DWELL_SAMPLES))]
    pub dwell: Option<u64>,
    /// Array radius, metres (centre to each antenna).
    #[arg(long, value_parser = finite_in(1e-4, 100.0))]
    pub radius: Option<f64>,
    /// Switch offset, samples: where in its cycle the antenna switch was at the first
    /// sample (antenna floor((n + offset)/dwell) mod M is on at sample n); `pddf
    /// calibrate` finds it.
    #[arg(long)]
    pub switch_offset: Option<u64>,
    /// Start time of the first sample: ISO 8601 UTC or UNIX seconds.
    #[arg(long)]
    pub start: Option<String>,
}

impl RecordingArgs {
    /// The overrides as library parameters.
    pub fn params(&self) -> anyhow::Result<RecordingParams> {
        use anyhow::Context;
        Ok(RecordingParams {
            datatype: self.datatype.as_deref().map(Datatype::parse).transpose()?,
            sample_rate_hz: self.sample_rate,
            center_freq_hz: self.center_freq,
            tag_freq_hz: self.tag_freq.first().copied(),
            start_us: self.start.as_deref().map(parse_start_time).transpose().context("--start")?,
            antennas: self.antennas,
            dwell_samples: self.dwell,
            radius_m: self.radius,
            switch_offset_samples: self.switch_offset,
        })
    }
}

/// How a flight log's attitude is used (docs/reference.md, "Attitude"): where the array
/// sits on the body, and how high the tag is.
#[derive(Args, Debug, Clone, Default)]
pub struct AttitudeArgs {
    /// With a track that has the whole attitude (a flight log, an attitude CSV): the
    /// array's mounting rotation on the body, roll,pitch,yaw in degrees (array frame to
    /// body frame; default 0,0,0: the array's forward axis is the body's x).
    #[arg(long, value_name = "ROLL,PITCH,YAW", value_parser = mount_arg, allow_hyphen_values = true)]
    pub mount: Option<[f64; 3]>,
    /// The tag's altitude, m above mean sea level, for a tilted array (default: the log's
    /// home position, else the track's first fix: the ground the aircraft took off from).
    #[arg(long, value_name = "METRES", value_parser = finite_in(-1000.0, 20_000.0), allow_hyphen_values = true)]
    pub tag_alt: Option<f64>,
    /// Use only the attitude's yaw, as if the array were level (for comparison with
    /// trackers that ignore roll and pitch).
    #[arg(long)]
    pub yaw_only: bool,
}

impl AttitudeArgs {
    /// These options in `t`.
    pub fn apply(&self, t: pddf::gps::TrackOptions) -> pddf::gps::TrackOptions {
        pddf::gps::TrackOptions {
            mount_deg: self.mount.unwrap_or([0.0; 3]),
            tag_alt_m: self.tag_alt,
            yaw_only: self.yaw_only,
            ..t
        }
    }
}

fn mount_arg(s: &str) -> Result<[f64; 3], String> {
    let v = floats(s, "--mount", 3..=3).map_err(|e| e.to_string())?;
    if v.iter().any(|x| x.abs() > 360.0) {
        return Err(format!("--mount: angles within ±360°, got '{s}'"));
    }
    Ok([v[0], v[1], v[2]])
}

/// Tag `index`'s estimate `e` as the MAVLink link sends it back to a ground station.
pub fn tag_report(
    index: usize,
    e: &pddf::localize::Estimate,
    poses: &pddf::gps::PoseTrack,
    tag_hz: Option<f64>,
    tag_alt_m: Option<f64>,
) -> pddf::gps::mavlink::TagReport {
    let (lat_deg, lon_deg) = poses.frame.latlon(e.east_m, e.north_m);
    let el = pddf::localize::Ellipse::from_cov(&e.cov, 0.95);
    pddf::gps::mavlink::TagReport {
        index,
        lat_deg,
        lon_deg,
        alt_m: tag_alt_m,
        ellipse_m: (el.major_m, el.minor_m, el.orientation_deg),
        tag_hz,
    }
}

/// Comma-separated finite numbers, between `n.start()` and `n.end()` of them; `what`
/// names the option in the error.
pub fn floats(s: &str, what: &str, n: std::ops::RangeInclusive<usize>) -> anyhow::Result<Vec<f64>> {
    use anyhow::Context;
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().with_context(|| format!("{what}: '{x}' is not a number")))
        .collect::<anyhow::Result<_>>()?;
    if !n.contains(&v.len()) || v.iter().any(|x| !x.is_finite()) {
        anyhow::bail!("{what}: expected {}–{} finite numbers separated by commas, got '{s}'", n.start(), n.end());
    }
    Ok(v)
}

/// A value parser for a finite number in `[lo, hi]` (clap names the option in its error).
pub fn finite_in(lo: f64, hi: f64) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    move |s: &str| {
        let v: f64 = s.trim().parse().map_err(|_| format!("'{s}' is not a number"))?;
        if !v.is_finite() {
            return Err(format!("'{s}' is not a finite number"));
        }
        if v < lo || v > hi {
            return Err(format!("{s} is outside the range {lo}–{hi}"));
        }
        Ok(v)
    }
}

/// A value parser for a duration in `[lo, hi]` seconds: a bare number of seconds, or with
/// a unit (`90s`, `5min`, `10m`, `2h`; [`pddf::units::parse_duration_s`]).
pub fn duration_in(lo: f64, hi: f64) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    in_range(pddf::units::parse_duration_s, lo, hi, "s")
}

/// A value parser for a length in `[lo, hi]` metres: a bare number of metres, or with a
/// unit (`200m`, `2km`; [`pddf::units::parse_length_m`]).
pub fn length_in(lo: f64, hi: f64) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    in_range(pddf::units::parse_length_m, lo, hi, "m")
}

/// `parse`, then the value checked to lie in `[lo, hi]` (`unit` for the message).
fn in_range(
    parse: fn(&str) -> Result<f64, String>,
    lo: f64,
    hi: f64,
    unit: &'static str,
) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    move |s: &str| {
        let v = parse(s)?;
        if v < lo || v > hi {
            return Err(format!("{s} is outside the range {lo}–{hi} {unit}"));
        }
        Ok(v)
    }
}

/// A number with an optional SI multiplier and unit: `150.1M`, `150.1 MHz`, `2.4G`,
/// `500k`, `1.5e8`, `2e6Hz`, `2MS/s`. Returns the value in base units (Hz).
pub fn parse_si(s: &str) -> Result<f64, String> {
    let t = s.trim();
    let lower = t.to_ascii_lowercase();
    let body = lower.trim_end_matches("s/s").trim_end_matches("sps").trim_end_matches("hz").trim_end();
    let (num, mult) = match body.chars().last() {
        Some('k') => (&body[..body.len() - 1], 1e3),
        Some('m') => (&body[..body.len() - 1], 1e6),
        Some('g') => (&body[..body.len() - 1], 1e9),
        _ => (body, 1.0),
    };
    let v: f64 =
        num.trim().parse().map_err(|_| format!("'{t}' is not a frequency (write 150.1M, 150.1MHz or 150.1e6)"))?;
    if !v.is_finite() {
        return Err(format!("'{t}' is not a finite number"));
    }
    Ok(v * mult)
}

/// A radio frequency (centre or tag). A bare number below 9 kHz is refused with a hint,
/// because it was almost surely meant in MHz (`--tag-freq 150.1`).
pub fn radio_freq(s: &str) -> Result<f64, String> {
    let v = parse_si(s)?;
    let bare = s.trim().parse::<f64>().is_ok();
    if bare && v > 0.0 && v < RADIO_HZ.0 {
        return Err(format!(
            "{s} Hz is below any radio receiver's range; did you mean {s} MHz? Write {s}M (or {}e6)",
            s.trim()
        ));
    }
    if !(RADIO_HZ.0..=RADIO_HZ.1).contains(&v) {
        return Err(format!("{s} is outside the radio range 9 kHz–300 GHz"));
    }
    Ok(v)
}

/// A sample rate: 1 kS/s to 1 GS/s (units as for frequencies: 2M, 20e6).
pub fn sample_rate(s: &str) -> Result<f64, String> {
    let v = parse_si(s)?;
    if !(1e3..=1e9).contains(&v) {
        return Err(format!("{s} is outside 1 kS/s–1 GS/s (write 2M or 2e6 for 2 MS/s)"));
    }
    Ok(v)
}

/// A pulsed tag `WIDTH,PERIOD[,FIRST]` in seconds, as both simulators take it: the pulse
/// must be shorter than the period (a swapped pair is refused, not run).
pub fn pulse_arg(s: &str) -> anyhow::Result<(f64, f64, Option<f64>)> {
    let v = floats(s, "--pulse", 2..=3)?;
    let (w, p) = (v[0], v[1]);
    if !(w > 0.0 && p > 0.0) {
        anyhow::bail!("--pulse {s}: WIDTH,PERIOD must both be positive seconds");
    }
    if w >= p {
        anyhow::bail!(
            "--pulse {s}: the pulse ({w} s) is not shorter than the period ({p} s); the order is WIDTH,PERIOD \
             (e.g. 0.02,1.1 for 20 ms every 1.1 s): did you swap them?"
        );
    }
    Ok((w, p, v.get(2).copied()))
}

/// Two comma-separated finite numbers "a,b".
pub fn pair(s: &str, what: &str) -> anyhow::Result<(f64, f64)> {
    let v = floats(s, what, 2..=2)?;
    Ok((v[0], v[1]))
}
