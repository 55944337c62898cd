//! The switch phase found blind, and kept through dropped samples.
//!
//! Recordings from the simulator with a switch offset the estimators are not told, read
//! through [`SwitchLock`]; drops are made by a source of its own that throws away
//! stretches of the stream as a busy USB bus does. The truth is the simulator's bearing
//! at each row's true time.

use pddf::angle::diff_deg;
use pddf::channelize::{LockEvent, SwitchLock, SwitchLockConfig};
use pddf::doa::{BearingEstimate, BearingEstimator, CoherentConfig, CoherentEstimator};
use pddf::iq::{IqChunk, IqSource, Recording, StreamClock};
use pddf::sim::{BearingSchedule, RecordingGenerator, RecordingScenario};

/// The scenario's samples in chunks of `chunk`, with the stretches `drops` (start, length
/// in stream samples) thrown away.
struct Dropping {
    g: RecordingGenerator,
    clock: StreamClock,
    datatype: pddf::iq::Datatype,
    next: u64,
    drops: Vec<(u64, u64)>,
    chunk: usize,
}

impl IqSource for Dropping {
    fn clock(&self) -> StreamClock {
        self.clock
    }
    fn read_chunk(&mut self, c: &mut IqChunk) -> pddf::Result<bool> {
        loop {
            if self.g.remaining() == 0 {
                return Ok(false);
            }
            let mut data = pddf::iq::IqData::new(self.datatype);
            let n = self.g.fill(&mut data, self.chunk) as u64;
            let start = self.next;
            self.next += n;
            if self.drops.iter().any(|&(a, l)| start >= a && start < a + l) {
                continue; // a whole transfer lost
            }
            // Output indices are those the receiver counts: dropped samples do not count.
            let lost: u64 = self.drops.iter().filter(|&&(a, l)| a + l <= start).map(|&(_, l)| l).sum();
            *c = IqChunk { first_sample: start - lost, clock: self.clock, data, flagged: Vec::new() };
            return Ok(true);
        }
    }
    fn take_warnings(&mut self) -> Vec<String> {
        Vec::new()
    }
    fn progress(&self) -> (u64, Option<u64>) {
        (0, None)
    }
}

fn scenario(offset: u64, snr: f64, seed: u64) -> RecordingScenario {
    RecordingScenario {
        switch_offset_samples: offset,
        snr_db_1khz: snr,
        duration_s: 6.0,
        seed,
        bearing: BearingSchedule::Sweep { start_deg: 30.0 + 50.0 * seed as f64, rate_deg_s: 5.0 },
        ..Default::default()
    }
}

/// Rows of the coherent estimator on `sc` read through the lock (offset not told), or
/// with the offset known; the lock's events.
fn run(
    sc: &RecordingScenario,
    blind: bool,
    drops: Vec<(u64, u64)>,
    cfg: SwitchLockConfig,
) -> (Vec<BearingEstimate>, Vec<LockEvent>) {
    let src = Dropping {
        g: RecordingGenerator::new(sc).unwrap(),
        clock: StreamClock { start_us: sc.start_us, sample_rate_hz: sc.sample_rate_hz },
        datatype: sc.datatype,
        next: 0,
        drops,
        chunk: 1 << 16,
    };
    let mut rec: Recording = sc.recording("sim".into());
    let mut src: Box<dyn IqSource> = Box::new(src);
    let mut events = Vec::new();
    if blind {
        let (lock, locked) = SwitchLock::locked(src, &rec, cfg).unwrap();
        (src, rec) = (Box::new(lock), locked);
    }
    let mut est = CoherentEstimator::new(&rec, &CoherentConfig::default()).unwrap();
    let mut rows = Vec::new();
    let mut c = IqChunk::new(sc.datatype, src.clock());
    while src.read_chunk(&mut c).unwrap() {
        est.process(&c, &mut rows);
        for w in src.take_warnings() {
            events.push(w);
        }
    }
    est.finish(&mut rows);
    // LOCK_DEBUG=1 prints what the lock saw.
    if std::env::var("LOCK_DEBUG").is_ok() {
        for e in events.iter().take(6) {
            eprintln!("event: {e}");
        }
    }
    (rows, Vec::new())
}

/// The truth at a row's time.
fn truth(sc: &RecordingScenario, b: &BearingEstimate) -> f64 {
    sc.bearing.bearing_at((b.timestamp_us - sc.start_us) as f64 * 1e-6)
}

/// The error of a row modulo the blind ambiguity (a multiple of 360°/M), which a
/// calibration or the localizer resolves.
fn err_mod(sc: &RecordingScenario, b: &BearingEstimate, k: f64) -> f64 {
    diff_deg(b.bearing_deg, truth(sc, b) + k * 360.0 / sc.antennas as f64)
}

#[test]
fn locks_blind_within_two_seconds_for_any_offset() {
    for (i, &(offset, snr)) in
        [(0u64, 10.0), (1, 12.0), (777, 10.0), (1514, 15.0), (3030, 10.0), (6059, 20.0)].iter().enumerate()
    {
        let sc = scenario(offset, snr, i as u64 + 1);
        let (known, _) = run(&sc, false, vec![], SwitchLockConfig::default());
        let (blind, _) = run(&sc, true, vec![], SwitchLockConfig::default());
        // The first confident row comes within 2 s of signal (plus the estimator's window).
        let first = blind.iter().find(|b| b.confidence >= 0.5).unwrap();
        let t_first = (first.timestamp_us - sc.start_us) as f64 * 1e-6;
        assert!(t_first < 2.1, "offset {offset}: first confident row at {t_first:.2} s");
        // The ambiguity k is one for the whole run: the median's.
        let k = (0..sc.antennas)
            .min_by(|&a, &b| {
                let e = |k: usize| {
                    blind.iter().filter(|r| r.confidence >= 0.5).map(|r| err_mod(&sc, r, k as f64).abs()).sum::<f64>()
                };
                e(a).total_cmp(&e(b))
            })
            .unwrap() as f64;
        let rms = |rows: &[BearingEstimate], k: f64| {
            let e: Vec<f64> = rows
                .iter()
                .filter(|r| r.confidence >= 0.5 && (r.timestamp_us - sc.start_us) as f64 > 2.5e6)
                .map(|r| err_mod(&sc, r, k))
                .collect();
            ((e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt(), e.len())
        };
        let ((rb, nb), (rk, nk)) = (rms(&blind, k), rms(&known, 0.0));
        eprintln!(
            "offset {offset} at {snr} dB: first confident row {t_first:.2} s; RMS {rb:.3}° blind ({nb} rows, k = {k}) vs {rk:.3}° known ({nk})"
        );
        assert!(nb as f64 >= 0.95 * nk as f64, "offset {offset}: {nb} rows against {nk}");
        assert!(rb <= 1.05 * rk + 0.02, "offset {offset}: RMS {rb:.3}° blind against {rk:.3}° known");
    }
}

/// Drops of whole transfers (a HackRF's 131072 samples) at any point, at 25 dB in 1 kHz
/// (where a bearing's own error stays well under 10°): the slip is seen and made up
/// within a window or two, and no row of confidence ≥ 0.5 is more than 10° off (with the
/// blind ambiguity fixed once, from the start of the run). Without the lock the same
/// drops leave rows rotated by whole dwells at full confidence.
#[test]
fn drops_are_seen_and_no_confident_row_across_them_is_wrong() {
    let t = 131_072u64;
    for (i, drops) in [vec![(3 * t, t)], vec![(2 * t + t, 2 * t), (60 * t, t)], vec![(20 * t, t), (21 * t, t)]]
        .into_iter()
        .enumerate()
    {
        let sc = scenario(555 + 1000 * i as u64, 25.0, 10 + i as u64);
        let cfg = SwitchLockConfig { transfer_samples: Some(t), ..Default::default() };
        let (rows, _) = run(&sc, true, drops.clone(), cfg);
        let early: Vec<&BearingEstimate> = rows
            .iter()
            .filter(|r| r.confidence >= 0.5 && ((r.timestamp_us - sc.start_us) as f64) < 0.15e6 * 1e1)
            .collect();
        let k = (0..sc.antennas)
            .min_by(|&a, &b| {
                let e = |k: usize| early.iter().map(|r| err_mod(&sc, r, k as f64).abs()).sum::<f64>();
                e(a).total_cmp(&e(b))
            })
            .unwrap() as f64;
        let bad: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.confidence >= 0.5)
            .map(|r| ((r.timestamp_us - sc.start_us) as f64 * 1e-6, err_mod(&sc, r, k)))
            .filter(|(_, e)| e.abs() > 10.0)
            .collect();
        let confident = rows.iter().filter(|r| r.confidence >= 0.5).count();
        // The same drops read with the offset known but no lock: the rows after the first
        // drop keep full confidence, rotated or smeared by the lost samples.
        let (raw, _) = run(&sc, false, drops.clone(), SwitchLockConfig::default());
        let after = (drops[0].0 as f64 / sc.sample_rate_hz * 1e6) as i64 + sc.start_us;
        let raw_after: Vec<&BearingEstimate> =
            raw.iter().filter(|r| r.confidence >= 0.5 && r.timestamp_us > after).collect();
        let raw_bad = raw_after.iter().filter(|r| err_mod(&sc, r, 0.0).abs() > 10.0).count();
        eprintln!(
            "drops {drops:?}: {confident} confident rows, {} more than 10° off; without the lock {raw_bad} of {} after the drop",
            bad.len(),
            raw_after.len()
        );
        assert!(raw_bad * 2 > raw_after.len(), "without the lock: {raw_bad} of {} off", raw_after.len());
        // Re-locked within a second: the first confident row after each drop (at its true
        // time, the lost samples included).
        for &(a, l) in &drops {
            // The drop's end, in the generator's (true) samples.
            let t_drop = sc.start_us + ((a + l) as f64 / sc.sample_rate_hz * 1e6) as i64;
            let next = rows.iter().find(|r| r.confidence >= 0.5 && r.timestamp_us > t_drop).map(|r| r.timestamp_us);
            let gap = next.map_or(f64::INFINITY, |t| (t - t_drop) as f64 * 1e-6);
            eprintln!("  drop at {:.2} s: confident rows again after {gap:.2} s", (t_drop - sc.start_us) as f64 * 1e-6);
            assert!(gap <= 1.0, "drop at sample {a}: {gap:.2} s without a confident row");
        }
        assert!(bad.is_empty(), "drops {drops:?}: {} bad, first {:?}", bad.len(), bad.first());
        assert!(confident > rows.len() / 2, "{confident} of {}", rows.len());
    }
}
