//! One module per subcommand.

pub mod bearings;
pub mod calibrate;
pub mod demo;
pub mod evaluate;
pub mod live;
pub mod locate;
pub mod simulate;
pub mod survey;

use clap::Args;
use pddf::iq::{Datatype, RecordingParams, parse_start_time};

/// Recording parameters given as options; they override the SigMF metadata.
#[derive(Args, Debug, Clone, Default)]
pub struct RecordingArgs {
    /// Sample datatype: ci8 (cs8), ci16_le (cs16), cf32_le (cf32).
    #[arg(long)]
    pub datatype: Option<String>,
    /// Sample rate, Hz.
    #[arg(long)]
    pub sample_rate: Option<f64>,
    /// Centre frequency, Hz.
    #[arg(long)]
    pub center_freq: Option<f64>,
    /// Tag frequency, Hz; `pddf bearings` takes several, comma-separated (F1,F2,…), and
    /// adds a `tag_hz` column.
    #[arg(long, value_delimiter = ',')]
    pub tag_freq: Vec<f64>,
    /// Number of antennas.
    #[arg(long)]
    pub antennas: Option<usize>,
    /// Samples per antenna dwell.
    #[arg(long)]
    pub dwell: Option<u64>,
    /// Array radius, metres.
    #[arg(long)]
    pub radius: Option<f64>,
    /// Switch offset, samples.
    #[arg(long)]
    pub switch_offset: Option<u64>,
    /// Start time of the first sample: ISO 8601 UTC or UNIX seconds.
    #[arg(long)]
    pub start: Option<String>,
}

impl RecordingArgs {
    /// The overrides as library parameters.
    pub fn params(&self) -> anyhow::Result<RecordingParams> {
        Ok(RecordingParams {
            datatype: self.datatype.as_deref().map(Datatype::parse).transpose()?,
            sample_rate_hz: self.sample_rate,
            center_freq_hz: self.center_freq,
            tag_freq_hz: self.tag_freq.first().copied(),
            start_us: self.start.as_deref().map(parse_start_time).transpose()?,
            antennas: self.antennas,
            dwell_samples: self.dwell,
            radius_m: self.radius,
            switch_offset_samples: self.switch_offset,
        })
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

/// Two comma-separated finite numbers "a,b".
pub fn pair(s: &str, what: &str) -> anyhow::Result<(f64, f64)> {
    let v = floats(s, what, 2..=2)?;
    Ok((v[0], v[1]))
}
