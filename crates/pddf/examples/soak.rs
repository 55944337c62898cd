//! Soak: `pddf live`'s pipeline for a long run in accelerated time — the simulator's
//! stream delivered by the fake HackRF (65536-sample transfers, a hidden switch phase,
//! 0.5 % of transfers lost), the blind switch lock, the coherent estimator — printing
//! the throughput and the process's peak memory as it goes, so a slow leak shows.
//!
//!     cargo run --release -p pddf --example soak -- [seconds of signal, default 3600]

use pddf::channelize::{SwitchLock, SwitchLockConfig};
use pddf::doa::{BearingEstimator, CoherentConfig, CoherentEstimator};
use pddf::iq::fake::{FakeHackRf, FakeHackRfConfig};
use pddf::iq::{IqChunk, IqSource};
use pddf::sim::{BearingSchedule, RecordingGenerator, RecordingScenario};

/// The process's peak resident memory, kB (Linux).
fn peak_kb() -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines().find(|l| l.starts_with("VmHWM")).and_then(|l| l.split_whitespace().nth(1)?.parse().ok()).unwrap_or(0)
}

fn main() {
    let secs: f64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(3600.0);
    let sc = RecordingScenario {
        duration_s: secs,
        // 25 dB: a bearing's own error stays well under 10°, so a row that far off is
        // the pipeline's fault.
        snr_db_1khz: 25.0,
        switch_offset_samples: 2345,
        bearing: BearingSchedule::Sweep { start_deg: 10.0, rate_deg_s: 1.0 },
        seed: 7,
        ..Default::default()
    };
    let src = RecordingGenerator::new(&sc).unwrap();
    let fake = FakeHackRf::new(
        Box::new(src),
        FakeHackRfConfig { drop_rate: 0.005, max_skip: 6060, seed: 3, ..Default::default() },
    );
    let cfg = SwitchLockConfig { transfer_samples: Some(1 << 16), ..Default::default() };
    let (mut lock, rec) = SwitchLock::locked(Box::new(fake), &sc.recording("soak".into()), cfg).unwrap();
    let mut est = CoherentEstimator::new(&rec, &CoherentConfig::default()).unwrap();
    let mut chunk = IqChunk::new(pddf::iq::Datatype::Ci8, lock.clock());
    let mut out = Vec::new();
    let (mut rows, mut confident, mut samples, mut slips) = (0u64, 0u64, 0u64, 0usize);
    // Rows more than 10° from the truth, the blind ambiguity (a multiple of 90°) taken
    // from the first confident rows.
    let (mut k, mut first, mut off) = (None, Vec::new(), 0u64);
    let err = |b: &pddf::doa::BearingEstimate, k: f64| {
        pddf::angle::diff_deg(
            b.bearing_deg,
            sc.bearing.bearing_at((b.timestamp_us - sc.start_us) as f64 * 1e-6) + 90.0 * k,
        )
    };
    let t0 = std::time::Instant::now();
    let mut report = 300.0f64;
    let first_kb = peak_kb();
    while lock.read_chunk(&mut chunk).unwrap() {
        samples += chunk.len() as u64;
        est.process(&chunk, &mut out);
        rows += out.len() as u64;
        confident += out.iter().filter(|b| b.confidence >= 0.5).count() as u64;
        for b in out.iter().filter(|b| b.confidence >= 0.5) {
            match k {
                None if first.len() < 300 => first.push(*b),
                None => {
                    let best = (0..4)
                        .min_by_key(|&j| first.iter().filter(|r| err(r, j as f64).abs() > 10.0).count())
                        .unwrap_or(0) as f64;
                    k = Some(best);
                    off += first.iter().filter(|r| err(r, best).abs() > 10.0).count() as u64;
                }
                Some(kk) => off += (err(b, kk).abs() > 10.0) as u64,
            }
        }
        out.clear();
        slips += lock.take_warnings().iter().filter(|w| w.contains("dropped")).count();
        let t = samples as f64 / sc.sample_rate_hz;
        if t >= report {
            report += 300.0;
            let wall = t0.elapsed().as_secs_f64();
            println!(
                "{t:6.0} s of signal in {wall:6.1} s ({:.0}× real time, {:.0} MS/s): {rows} rows, {confident} confident \
                 ({off} more than 10° off), {slips} drops made up; peak memory {} kB",
                t / wall,
                samples as f64 / wall / 1e6,
                peak_kb()
            );
        }
    }
    est.finish(&mut out);
    let wall = t0.elapsed().as_secs_f64();
    println!(
        "done: {:.0} s of signal in {wall:.1} s ({:.0}× real time); {rows} rows, {confident} confident ({off} more \
         than 10° off), {slips} drops made up; peak memory {} kB (at the start {first_kb} kB)",
        samples as f64 / sc.sample_rate_hz,
        samples as f64 / sc.sample_rate_hz / wall,
        peak_kb()
    );
}
