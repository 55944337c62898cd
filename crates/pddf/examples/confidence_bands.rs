//! Measured error per confidence band, for both estimators, over a mix of SNRs (0–30 dB in
//! 1 kHz), 4 and 8 antennas, HackRF impairments and a multipath wave: the table in the
//! README. `cargo run --release -p pddf --example confidence_bands [seconds per case]
//! [clean|mp]`: both kinds of case by default, `clean` without the multipath wave, `mp`
//! with it only.
use pddf::doa::{
    BearingEstimate, BearingEstimator, CoherentConfig, CoherentEstimator, DopplerConfig, DopplerEstimator,
};
use pddf::sim::eval::{confidence_bands, run_on_scenario};
use pddf::sim::recording::{Impairments, Multipath};
use pddf::sim::{BearingSchedule, RecordingScenario};

fn main() {
    let dur: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    for name in ["coherent", "doppler"] {
        let mut pairs: Vec<(BearingEstimate, f64)> = Vec::new();
        for (k, snr) in [0.0, 4.0, 8.0, 11.0, 14.0, 18.0, 24.0, 30.0].into_iter().enumerate() {
            for (m, n) in [(4usize, 1515u64), (8, 760)] {
                for mp in std::env::args().nth(2).map_or(vec![false, true], |a| vec![a == "mp"]) {
                    let mut imp = if k % 2 == 0 { Impairments::hackrf() } else { Impairments::default() };
                    if mp {
                        imp.multipath = Some(Multipath { rel_amp: 0.4, offset_deg: 70.0, phase_deg: 30.0 });
                    }
                    let sc = RecordingScenario {
                        snr_db_1khz: snr,
                        antennas: m,
                        dwell_samples: n,
                        duration_s: dur,
                        seed: 100 + k as u64,
                        bearing: BearingSchedule::Sweep { start_deg: 10.0 + 40.0 * k as f64, rate_deg_s: 23.0 },
                        impairments: imp,
                        ..Default::default()
                    };
                    let rec = sc.recording("mem".into());
                    let mut est: Box<dyn BearingEstimator> = if name == "coherent" {
                        Box::new(CoherentEstimator::new(&rec, &CoherentConfig::default()).unwrap())
                    } else {
                        Box::new(DopplerEstimator::new(&rec, &DopplerConfig::default()).unwrap())
                    };
                    pairs.extend(run_on_scenario(&sc, est.as_mut(), 65536).unwrap());
                }
            }
        }
        println!("\n{name}: {} bearings", pairs.len());
        println!("| confidence | bearings | mean confidence | measured within 10° | RMS error | median error |");
        println!("| --- | --- | --- | --- | --- | --- |");
        for b in confidence_bands(&pairs, 10) {
            if b.n > 0 {
                println!(
                    "| {:.1}–{:.1} | {} | {:.2} | {:.2} | {:.1}° | {:.1}° |",
                    b.lo, b.hi, b.n, b.mean_confidence, b.within_10, b.rms_deg, b.median_abs_deg
                );
            }
        }
    }
}
