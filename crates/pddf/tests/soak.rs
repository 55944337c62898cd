//! A short soak of the live pipeline (its own test binary, so the process's peak memory
//! is this run's): 90 s of 2 MS/s from the simulator, delivered by the fake HackRF
//! (65536-sample transfers, a hidden switch phase, 1 % of transfers lost), through the
//! blind switch lock and the coherent estimator. Memory stays bounded, every drop is
//! made up, and no confident row is more than 10° off. The hour-long run is
//! `cargo run --release -p pddf --example soak`.

use pddf::angle::diff_deg;
use pddf::channelize::{SwitchLock, SwitchLockConfig};
use pddf::doa::{BearingEstimator, CoherentConfig, CoherentEstimator};
use pddf::iq::fake::{FakeHackRf, FakeHackRfConfig};
use pddf::iq::{IqChunk, IqSource};
use pddf::sim::{BearingSchedule, RecordingGenerator, RecordingScenario};

fn peak_kb() -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines().find(|l| l.starts_with("VmHWM")).and_then(|l| l.split_whitespace().nth(1)?.parse().ok()).unwrap_or(0)
}

#[test]
fn ninety_seconds_of_live_stream_in_bounded_memory() {
    let sc = RecordingScenario {
        duration_s: 90.0,
        snr_db_1khz: 25.0,
        switch_offset_samples: 4321,
        bearing: BearingSchedule::Sweep { start_deg: 200.0, rate_deg_s: 2.0 },
        seed: 11,
        ..Default::default()
    };
    let fake = FakeHackRf::new(
        Box::new(RecordingGenerator::new(&sc).unwrap()),
        FakeHackRfConfig { drop_rate: 0.01, max_skip: 6060, seed: 5, ..Default::default() },
    );
    let cfg = SwitchLockConfig { transfer_samples: Some(1 << 16), ..Default::default() };
    let (mut lock, rec) = SwitchLock::locked(Box::new(fake), &sc.recording("soak".into()), cfg).unwrap();
    let mut est = CoherentEstimator::new(&rec, &CoherentConfig::default()).unwrap();
    let mut chunk = IqChunk::new(pddf::iq::Datatype::Ci8, lock.clock());
    let (mut out, mut rows) = (Vec::new(), Vec::new());
    let (mut drops, mut mid_kb) = (0usize, 0u64);
    let mut samples = 0u64;
    while lock.read_chunk(&mut chunk).unwrap() {
        samples += chunk.len() as u64;
        est.process(&chunk, &mut out);
        rows.extend(out.drain(..).filter(|b| b.confidence >= 0.5).map(|b| (b.timestamp_us, b.bearing_deg)));
        for w in lock.take_warnings() {
            if std::env::var("SOAK_DEBUG").is_ok() {
                eprintln!("{:.2} s: {w}", samples as f64 / sc.sample_rate_hz);
            }
            drops += w.contains("dropped") as usize;
        }
        if mid_kb == 0 && samples as f64 > 30.0 * sc.sample_rate_hz {
            mid_kb = peak_kb();
        }
    }
    let end_kb = peak_kb();
    // The blind ambiguity once for the run; then every confident row near the truth.
    let err =
        |(t, b): &(i64, f64), k: f64| diff_deg(*b, sc.bearing.bearing_at((t - sc.start_us) as f64 * 1e-6) + 90.0 * k);
    let k = (0..4).min_by_key(|&k| -(rows.iter().filter(|r| err(r, k as f64).abs() < 10.0).count() as i64)).unwrap();
    let bad = rows.iter().filter(|r| err(r, k as f64).abs() > 10.0).count();
    eprintln!(
        "{} confident rows, {drops} drops made up, {bad} more than 10° off; peak memory {mid_kb} kB at 30 s, {end_kb} kB at 90 s",
        rows.len()
    );
    if std::env::var("SOAK_DEBUG").is_ok() {
        let mut last = -10.0;
        for r in rows.iter().filter(|r| err(r, k as f64).abs() > 10.0) {
            let t = (r.0 - sc.start_us) as f64 * 1e-6;
            if t - last > 1.0 {
                eprintln!("bad from {t:.2} s: {:.1}°", err(r, k as f64));
            }
            last = t;
        }
    }
    assert!(drops >= 10, "{drops} drops seen (about 27 expected)");
    assert_eq!(bad, 0);
    assert!(rows.len() > 15_000, "{} rows", rows.len());
    // Memory: what it holds at 30 s is what it holds at 90 s (a window of chunks, the
    // estimator's buffers), within 8 MB.
    assert!(end_kb < mid_kb + 8 * 1024, "peak memory grew from {mid_kb} kB to {end_kb} kB");
}
