//! A HackRF without the hardware: any IQ source (a recording, the simulator) delivered
//! the way the driver delivers a live stream, so `pddf live` can be run and tested end to
//! end except for the USB calls.
//!
//! - **Transfers.** Samples come in whole USB transfers (the driver's 1 << 17 bytes:
//!   65536 ci8 samples).
//! - **A switch phase nobody knows.** The stream starts a random number of samples into
//!   the recording (less than a rotation), as a radio starts its capture at an arbitrary
//!   point of the Opera Cake's cycle.
//! - **Drops.** Each transfer is lost with probability `drop_rate` (a busy USB bus); the
//!   receiver's sample count does not see it, only the switching pattern does.
//! - **Timing.** With `realtime`, transfers are paced at the sample rate with a jitter of
//!   up to half a transfer; otherwise as fast as they can be made (accelerated time).
//!
//! Deterministic for a seed.

use super::{IqChunk, IqSource, StreamClock};
use crate::error::Result;
use rand::{RngExt, SeedableRng};

/// How the fake HackRF delivers.
#[derive(Debug, Clone, PartialEq)]
pub struct FakeHackRfConfig {
    /// Samples per USB transfer.
    pub transfer_samples: usize,
    /// Probability that a transfer is lost.
    pub drop_rate: f64,
    /// Seed of the drops and the starting point.
    pub seed: u64,
    /// The most samples skipped at the start (one rotation: a random switch phase).
    pub max_skip: u64,
    /// Pace the transfers at the sample rate (with jitter) instead of accelerated time.
    pub realtime: bool,
}

impl Default for FakeHackRfConfig {
    fn default() -> Self {
        FakeHackRfConfig { transfer_samples: 1 << 16, drop_rate: 0.0, seed: 1, max_skip: 0, realtime: false }
    }
}

/// The fake device: an [`IqSource`] over another (which should deliver chunks of
/// `transfer_samples`).
pub struct FakeHackRf {
    inner: Box<dyn IqSource>,
    cfg: FakeHackRfConfig,
    rng: rand_xoshiro::Xoshiro256PlusPlus,
    skip: u64,
    skipped: bool,
    /// Samples delivered (the receiver's count).
    next: u64,
    /// Transfers lost so far, and their samples.
    pub dropped: (u64, u64),
    started: Option<std::time::Instant>,
}

impl FakeHackRf {
    /// The fake over `inner`.
    pub fn new(inner: Box<dyn IqSource>, cfg: FakeHackRfConfig) -> FakeHackRf {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(cfg.seed);
        let skip = if cfg.max_skip > 0 { rng.random_range(0..cfg.max_skip) } else { 0 };
        FakeHackRf { inner, cfg, rng, skip, skipped: false, next: 0, dropped: (0, 0), started: None }
    }

    /// Samples skipped at the start (the hidden switch phase).
    pub fn skip_samples(&self) -> u64 {
        self.skip
    }
}

impl IqSource for FakeHackRf {
    /// The clock of the first delivered sample: the inner clock moved on by the skip.
    fn clock(&self) -> StreamClock {
        let c = self.inner.clock();
        StreamClock { start_us: c.time_us(self.skip as f64), sample_rate_hz: c.sample_rate_hz }
    }

    fn read_chunk(&mut self, chunk: &mut IqChunk) -> Result<bool> {
        loop {
            if !self.inner.read_chunk(chunk)? {
                return Ok(false);
            }
            if !self.skipped {
                self.skipped = true;
                let (_, rest) = chunk.split(self.skip as usize);
                *chunk = rest;
                if chunk.is_empty() {
                    continue;
                }
            }
            if self.cfg.drop_rate > 0.0 && self.rng.random::<f64>() < self.cfg.drop_rate {
                self.dropped.0 += 1;
                self.dropped.1 += chunk.len() as u64;
                continue;
            }
            let len = chunk.len() as u64;
            let lost_from = chunk.first_sample;
            chunk.first_sample = self.next;
            for r in chunk.flagged.iter_mut() {
                // A range may start before this chunk (a split keeps the ranges it overlaps).
                *r = (r.0.max(lost_from) - lost_from + self.next, r.1.max(lost_from) - lost_from + self.next);
            }
            chunk.clock = self.clock();
            self.next += len;
            if self.cfg.realtime {
                let t0 = *self.started.get_or_insert_with(std::time::Instant::now);
                let fs = chunk.clock.sample_rate_hz;
                let jitter = self.rng.random_range(0.0..0.5) * self.cfg.transfer_samples as f64 / fs;
                let due = (self.next + self.dropped.1) as f64 / fs + jitter;
                let now = t0.elapsed().as_secs_f64();
                if due > now {
                    std::thread::sleep(std::time::Duration::from_secs_f64(due - now));
                }
            }
            return Ok(true);
        }
    }

    fn take_warnings(&mut self) -> Vec<String> {
        self.inner.take_warnings()
    }

    fn take_notes(&mut self) -> Vec<String> {
        self.inner.take_notes()
    }

    fn progress(&self) -> (u64, Option<u64>) {
        self.inner.progress()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iq::{Datatype, IqData};

    /// One chunk of 100 samples, the first 50 flagged (NaN replaced upstream).
    struct One(bool);

    impl IqSource for One {
        fn clock(&self) -> StreamClock {
            StreamClock { start_us: 0, sample_rate_hz: 1e6 }
        }
        fn read_chunk(&mut self, c: &mut IqChunk) -> Result<bool> {
            if std::mem::replace(&mut self.0, true) {
                return Ok(false);
            }
            *c = IqChunk {
                first_sample: 0,
                clock: self.clock(),
                data: IqData::Ci8(vec![1; 200]),
                flagged: vec![(0, 50)],
            };
            Ok(true)
        }
        fn take_warnings(&mut self) -> Vec<String> {
            Vec::new()
        }
        fn progress(&self) -> (u64, Option<u64>) {
            (0, None)
        }
    }

    /// The skipped start cuts a flagged range: what is left of it is renumbered from the
    /// first delivered sample, and the clock starts at the skip.
    #[test]
    fn a_flagged_range_cut_by_the_skip_is_kept_in_range() {
        let mut f =
            FakeHackRf::new(Box::new(One(false)), FakeHackRfConfig { max_skip: 40, seed: 9, ..Default::default() });
        let skip = f.skip_samples();
        assert!(skip > 0 && skip < 40);
        let mut c = IqChunk::new(Datatype::Ci8, f.clock());
        assert!(f.read_chunk(&mut c).unwrap());
        assert_eq!((c.first_sample, c.len() as u64), (0, 100 - skip));
        assert_eq!(c.flagged, vec![(0, 50 - skip)]);
        assert_eq!(f.clock().start_us, skip as i64);
        assert!(!f.read_chunk(&mut c).unwrap());
    }
}
