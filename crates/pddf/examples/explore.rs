//! RMS error of both estimators against the Cramér–Rao bound over a few scenarios.
//! `cargo run --release -p pddf --example explore [seconds]`.
use pddf::doa::{BearingEstimator, CoherentConfig, CoherentEstimator, DopplerConfig, DopplerEstimator};
use pddf::sim::eval::{crlb_deg, error_stats, run_on_scenario};
use pddf::sim::{BearingSchedule, RecordingScenario};

fn main() {
    let dur: f64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(1.0);
    for (snr, m, n, fs, off) in [
        (13.0, 4, 1515, 2e6, 1e5),
        (30.0, 4, 1515, 2e6, -2e5),
        (25.0, 8, 2500, 2e6, 3e5),
        (25.0, 4, 150, 20e6, -1e6),
        (40.0, 8, 300, 10e6, 5e5),
        (20.0, 4, 1515, 2e6, 1e5),
    ] {
        let sc = RecordingScenario {
            snr_db_1khz: snr,
            antennas: m,
            dwell_samples: n,
            sample_rate_hz: fs,
            tag_freq_hz: 150e6 + off,
            duration_s: dur,
            bearing: BearingSchedule::Sweep { start_deg: 10.0, rate_deg_s: 37.0 },
            switch_offset_samples: 77,
            ..Default::default()
        };
        let rec = sc.recording("mem".into());
        let ests: Vec<(&str, Box<dyn BearingEstimator>)> = vec![
            ("coherent", Box::new(CoherentEstimator::new(&rec, &CoherentConfig::default()).unwrap())),
            ("doppler", Box::new(DopplerEstimator::new(&rec, &DopplerConfig::default()).unwrap())),
        ];
        for (name, mut est) in ests {
            let rate = est.rate_hz();
            let pairs = run_on_scenario(&sc, est.as_mut(), 65536).unwrap();
            let st = error_stats(&pairs);
            let conf: f64 = pairs.iter().map(|p| p.0.confidence).sum::<f64>() / pairs.len() as f64;
            let sig: f64 = pairs.iter().map(|p| p.0.sigma_deg.powi(2)).sum::<f64>() / pairs.len() as f64;
            println!(
                "{name:9} snr {snr} M {m} N {n} fs {fs}: n {} rate {rate:.0} rms {:.2} crlb(1/rate) {:.2} within10 {:.3} mean {:.2} med {:.2} conf {:.2} sigma_pred {:.2}",
                st.n,
                st.rms_deg,
                crlb_deg(&sc, fs / rate),
                st.within_10,
                st.mean_deg,
                st.median_abs_deg,
                conf,
                sig.sqrt()
            );
        }
    }
}
