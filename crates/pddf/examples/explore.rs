//! Scratch: coherent RMS against the bound over a few scenarios.
use pddf::doa::{CoherentConfig, CoherentEstimator};
use pddf::sim::eval::{crlb_deg, error_stats, run_on_scenario};
use pddf::sim::{BearingSchedule, RecordingScenario};

fn main() {
    for (snr, m, n, fs) in [
        (13.0, 4, 1515, 2e6),
        (8.0, 4, 1515, 2e6),
        (30.0, 4, 1515, 2e6),
        (13.0, 8, 2500, 2e6),
        (13.0, 4, 150, 20e6),
        (20.0, 8, 300, 10e6),
    ] {
        let sc = RecordingScenario {
            snr_db_1khz: snr,
            antennas: m,
            dwell_samples: n,
            sample_rate_hz: fs,
            duration_s: std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(1.0),
            bearing: BearingSchedule::Sweep { start_deg: 10.0, rate_deg_s: 37.0 },
            switch_offset_samples: 77,
            ..Default::default()
        };
        let rec = sc.recording("mem".into());
        let mut est = CoherentEstimator::new(&rec, &CoherentConfig::default()).unwrap();
        let w = est.window_dwells();
        let pairs = run_on_scenario(&sc, &mut est, 65536).unwrap();
        let st = error_stats(&pairs);
        let used = (n - pddf::doa::coherent::default_guard(fs, n)) as f64 * w as f64;
        let conf: f64 = pairs.iter().map(|p| p.0.confidence).sum::<f64>() / pairs.len() as f64;
        let sig: f64 = pairs.iter().map(|p| p.0.sigma_deg.powi(2)).sum::<f64>() / pairs.len() as f64;
        let snr_est: f64 = pairs.iter().map(|p| p.0.snr_db_1khz).sum::<f64>() / pairs.len() as f64;
        println!(
            "snr {snr} M {m} N {n} fs {fs}: n {} rms {:.2} crlb(used) {:.2} crlb(all W) {:.2} ratio {:.3} within10 {:.3} mean {:.2} conf {:.2} sigma_pred {:.2} snr_est {:.1}",
            st.n,
            st.rms_deg,
            crlb_deg(&sc, used),
            crlb_deg(&sc, (n * w) as f64),
            st.rms_deg / crlb_deg(&sc, (n * w) as f64),
            st.within_10,
            st.mean_deg,
            conf,
            sig.sqrt(),
            snr_est
        );
    }
}
