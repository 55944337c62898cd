//! Bearing records: the CSV contract, calibration, and the recording → bearings run.
//!
//! The bearings CSV (docs/reference.md) has the header `timestamp_us,bearing_deg,confidence`
//! followed by `sigma_deg` (predicted 1-σ error) and `snr_db_1khz` (estimated SNR in a
//! 1 kHz band). Rows are written as they are computed and flushed after every chunk, so
//! an interrupted run keeps every row already made.

pub mod calibration;
pub mod kn5r;
pub mod kraken;
pub mod pulses;
pub mod reader;
pub mod tail;

pub use calibration::Calibration;
pub use pulses::{PULSES_HEADER, PulseDetector, PulseOptions, PulseRecord};
pub use reader::{BearingRecord, read_bearings, read_bearings_at, select_tag};

use crate::Result;
use crate::doa::{BearingEstimate, BearingEstimator};
use crate::iq::{IqChunk, IqSource};
use std::io::Write;

/// The bearings CSV header.
pub const BEARINGS_HEADER: &str = "timestamp_us,bearing_deg,confidence,sigma_deg,snr_db_1khz";

/// Writes bearing rows to any writer.
pub struct BearingWriter<W: Write> {
    w: W,
    rows: u64,
    tagged: bool,
}

impl<W: Write> BearingWriter<W> {
    /// Writes the header.
    pub fn new(mut w: W) -> std::io::Result<Self> {
        writeln!(w, "{BEARINGS_HEADER}")?;
        Ok(BearingWriter { w, rows: 0, tagged: false })
    }

    /// Writes the header with a last `tag_hz` column, for several tags in one capture.
    pub fn with_tag_column(mut w: W) -> std::io::Result<Self> {
        writeln!(w, "{BEARINGS_HEADER},tag_hz")?;
        Ok(BearingWriter { w, rows: 0, tagged: true })
    }

    /// Writes one row (never a NaN: non-finite rows are skipped).
    pub fn write(&mut self, b: &BearingEstimate) -> std::io::Result<()> {
        self.write_tag(b, f64::NAN)
    }

    /// Writes one row of tag `tag_hz` (the column is written only by a writer made
    /// [`with_tag_column`](Self::with_tag_column)).
    pub fn write_tag(&mut self, b: &BearingEstimate, tag_hz: f64) -> std::io::Result<()> {
        if !(b.bearing_deg.is_finite() && b.confidence.is_finite()) {
            return Ok(());
        }
        write!(
            self.w,
            "{},{:.3},{:.4},{:.3},{:.2}",
            b.timestamp_us, b.bearing_deg, b.confidence, b.sigma_deg, b.snr_db_1khz
        )?;
        if self.tagged {
            write!(self.w, ",{tag_hz:.0}")?;
        }
        writeln!(self.w)?;
        self.rows += 1;
        Ok(())
    }

    /// Writes one row read from a bearings file (its σ and SNR empty where unknown; a
    /// non-finite row is skipped).
    pub fn write_record(&mut self, b: &BearingRecord) -> std::io::Result<()> {
        if !(b.bearing_deg.is_finite() && b.confidence.is_finite()) {
            return Ok(());
        }
        let sigma = b.sigma_deg.filter(|s| s.is_finite()).map(|s| format!("{s:.3}")).unwrap_or_default();
        write!(self.w, "{},{:.3},{:.4},{sigma},", b.timestamp_us, b.bearing_deg, b.confidence)?;
        if self.tagged {
            write!(self.w, ",{}", b.tag_hz.map(|f| format!("{f:.0}")).unwrap_or_default())?;
        }
        writeln!(self.w)?;
        self.rows += 1;
        Ok(())
    }

    /// Flushes what was written.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.w.flush()
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The inner writer.
    pub fn into_inner(self) -> W {
        self.w
    }
}

/// What a run saw.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunSummary {
    /// Samples read.
    pub samples: u64,
    /// Bearings written.
    pub bearings: u64,
    /// Bearings with confidence ≥ 0.5.
    pub confident: u64,
}

/// Runs `est` over every chunk of `src`, applying `cal`, handing each bearing to `sink`
/// and calling `tick` after every chunk (progress, flushing, warnings). Stops early,
/// keeping everything done, when `sink` or `tick` returns an error.
pub fn run_bearings(
    src: &mut dyn IqSource,
    est: &mut dyn BearingEstimator,
    cal: &Calibration,
    sink: &mut dyn FnMut(&BearingEstimate) -> std::io::Result<()>,
    tick: &mut dyn FnMut(&mut dyn IqSource, &RunSummary) -> std::io::Result<()>,
) -> Result<RunSummary> {
    run_bearings_multi(src, &mut [est], cal, &mut |b, _| sink(b), tick)
}

/// [`run_bearings`] for several estimators on the same stream (several tags in one
/// capture): every chunk goes to each; the bearings they complete are handed to `sink`
/// with the estimator's index, in time order. Estimators run at different lags (doppler's
/// back end a chunk behind on its own thread), so a row waits until every estimator has
/// passed its time; the rest are handed on at the end, or on an early stop.
pub fn run_bearings_multi(
    src: &mut dyn IqSource,
    ests: &mut [&mut dyn BearingEstimator],
    cal: &Calibration,
    sink: &mut dyn FnMut(&BearingEstimate, usize) -> std::io::Result<()>,
    tick: &mut dyn FnMut(&mut dyn IqSource, &RunSummary) -> std::io::Result<()>,
) -> Result<RunSummary> {
    let clock = src.clock();
    let mut chunk = IqChunk::new(crate::iq::Datatype::Ci8, clock);
    let mut outs: Vec<Vec<BearingEstimate>> = vec![Vec::new(); ests.len()];
    let mut pending: Vec<(BearingEstimate, usize)> = Vec::new();
    let mut latest: Vec<i64> = vec![i64::MIN; ests.len()];
    let single = ests.len() == 1;
    let mut sum = RunSummary::default();
    let io = |e: std::io::Error| crate::Error::io("output", e);
    let mut emit = |outs: &mut [Vec<BearingEstimate>], sum: &mut RunSummary, all: bool| -> Result<()> {
        for (k, out) in outs.iter_mut().enumerate() {
            if let Some(b) = out.last() {
                latest[k] = latest[k].max(b.timestamp_us);
            }
            pending.extend(out.drain(..).map(|b| (b, k)));
        }
        pending.sort_by_key(|(b, _)| b.timestamp_us);
        let mark = if all || single { i64::MAX } else { latest.iter().copied().min().unwrap_or(i64::MAX) };
        let ready = pending.partition_point(|(b, _)| b.timestamp_us <= mark);
        for (b, k) in pending.drain(..ready) {
            let b = cal.apply(&b);
            sink(&b, k).map_err(io)?;
            sum.bearings += 1;
            if b.confidence >= 0.5 {
                sum.confident += 1;
            }
        }
        Ok(())
    };
    while src.read_chunk(&mut chunk)? {
        sum.samples += chunk.len() as u64;
        for (est, out) in ests.iter_mut().zip(outs.iter_mut()) {
            est.process(&chunk, out);
        }
        emit(&mut outs, &mut sum, false)?;
        if let Err(e) = tick(src, &sum) {
            // An early stop keeps every row made so far.
            emit(&mut outs, &mut sum, true)?;
            return Err(io(e));
        }
    }
    for (est, out) in ests.iter_mut().zip(outs.iter_mut()) {
        est.finish(out);
    }
    emit(&mut outs, &mut sum, true)?;
    tick(src, &sum).map_err(io)?;
    Ok(sum)
}

/// The first bearing of each UTC second that `keep` accepts: the paper's 1 Hz
/// down-sampling (a second with no accepted bearing gives none).
pub fn first_each_second<'a>(
    bearings: &'a [BearingRecord],
    mut keep: impl FnMut(&BearingRecord) -> bool + 'a,
) -> impl Iterator<Item = &'a BearingRecord> + 'a {
    let mut last = i64::MIN;
    bearings.iter().filter(move |b| {
        let s = b.timestamp_us.div_euclid(1_000_000);
        if s == last || !keep(b) {
            return false;
        }
        last = s;
        true
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_rows_without_nan() {
        let mut w = BearingWriter::new(Vec::new()).unwrap();
        let b = BearingEstimate {
            timestamp_us: 12,
            center_sample: 0.0,
            bearing_deg: 10.5,
            confidence: 0.9,
            sigma_deg: 1.0,
            snr_db_1khz: 20.0,
        };
        w.write(&b).unwrap();
        w.write(&BearingEstimate { bearing_deg: f64::NAN, ..b }).unwrap();
        let s = String::from_utf8(w.into_inner()).unwrap();
        assert_eq!(s, format!("{BEARINGS_HEADER}\n12,10.500,0.9000,1.000,20.00\n"));
    }
}
