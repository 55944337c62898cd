//! Throughput of the bearing pipeline on a 20 MS/s ci8 recording held in memory.
//!
//! `cargo bench -p pddf --bench kernels` prints samples per second for the default
//! (coherent) and the doppler method on one core (and doppler's default on two threads,
//! `doppler-2t`), for the paper's 4 antennas with
//! N = 150 (f_r ≈ 33 kHz), 500, 1515, 2500 and 15150 (f_r = 330 Hz). Arguments filter:
//! `-- doppler 150` runs only that method and dwell.

use pddf::doa::{BearingEstimator, CoherentConfig, CoherentEstimator, DopplerConfig, DopplerEstimator};
use pddf::iq::{Datatype, IqChunk, StreamClock};
use pddf::sim::{RecordingGenerator, RecordingScenario};
use std::time::Instant;

mod common;

fn main() {
    common::with_portable_rerun(run);
}

fn run() {
    // Optional filters: `cargo bench -p pddf --bench kernels -- doppler 150`.
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let dwells: Vec<u64> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let methods: Vec<&str> = args.iter().map(String::as_str).filter(|a| a.parse::<u64>().is_err()).collect();
    let fs = 20e6;
    for dwell in [150u64, 500, 1515, 2500, 15150] {
        if !dwells.is_empty() && !dwells.contains(&dwell) {
            continue;
        }
        let sc = RecordingScenario {
            sample_rate_hz: fs,
            dwell_samples: dwell,
            tag_freq_hz: 150.2e6,
            duration_s: 0.5,
            snr_db_1khz: 20.0,
            datatype: Datatype::Ci8,
            ..Default::default()
        };
        let mut g = RecordingGenerator::new(&sc).unwrap();
        let mut chunks = Vec::new();
        let clock = StreamClock { start_us: 0, sample_rate_hz: fs };
        let mut first = 0;
        while g.remaining() > 0 {
            let mut c = IqChunk::new(Datatype::Ci8, clock);
            let n = g.fill(&mut c.data, 1 << 16);
            c.first_sample = first;
            first += n as u64;
            chunks.push(c);
        }
        let total: usize = chunks.iter().map(|c| c.len()).sum();
        let rec = sc.recording("mem".into());
        for name in ["coherent", "doppler", "doppler-2t"] {
            if !methods.is_empty() && !methods.contains(&name) {
                continue;
            }
            let mut best = f64::INFINITY;
            let mut rows = 0;
            let reps: usize = std::env::var("PDDF_BENCH_REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(9);
            for _ in 0..reps {
                let mut est: Box<dyn BearingEstimator> = match name {
                    "coherent" => Box::new(CoherentEstimator::new(&rec, &CoherentConfig::default()).unwrap()),
                    // One core, or (the default where there are two) stage 1 here and the
                    // rest of the chain on a second thread.
                    _ => {
                        let cfg = DopplerConfig { threaded: name == "doppler-2t", ..Default::default() };
                        Box::new(DopplerEstimator::new(&rec, &cfg).unwrap())
                    }
                };
                let mut out = Vec::new();
                let t = Instant::now();
                for c in &chunks {
                    est.process(c, &mut out);
                }
                est.finish(&mut out);
                best = best.min(t.elapsed().as_secs_f64());
                rows = out.len();
            }
            println!(
                "{name:10} ci8 20 MS/s, M=4, N={dwell:5}: {:7.0} MS/s on {} ({:.1}× real time, {rows} bearings)",
                total as f64 / best / 1e6,
                if name == "doppler-2t" { "two threads" } else { "one core" },
                total as f64 / best / fs
            );
        }
    }
}
