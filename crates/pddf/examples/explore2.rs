//! Scratch: doppler bias vs bearing.
use pddf::doa::{BearingEstimator, CoherentConfig, CoherentEstimator, DopplerConfig, DopplerEstimator};
use pddf::sim::eval::{error_stats, run_on_scenario};
use pddf::sim::{BearingSchedule, RecordingScenario};

fn main() {
    for b in [0.0, 20.0, 45.0, 70.0, 100.0, 200.0, 300.0] {
        let sc = RecordingScenario {
            snr_db_1khz: std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(45.0),
            datatype: pddf::iq::Datatype::Cf32Le,
            duration_s: 0.3,
            bearing: BearingSchedule::Fixed { deg: b },
            ..Default::default()
        };
        let rec = sc.recording("mem".into());
        let mut d = DopplerEstimator::new(&rec, &DopplerConfig::default()).unwrap();
        let mut c = CoherentEstimator::new(&rec, &CoherentConfig::default()).unwrap();
        let pd = run_on_scenario(&sc, &mut d, 65536).unwrap();
        let pc = run_on_scenario(&sc, &mut c, 65536).unwrap();
        let (sd, scn) = (error_stats(&pd), error_stats(&pc));
        if b == 0.0 {
            for p in pd.iter().take(40).skip(10) {
                print!("{:.2} ", p.0.bearing_deg);
            }
            println!();
        }
        println!(
            "bearing {b}: doppler mean {:.3} rms {:.3} | coherent mean {:.3} rms {:.3}",
            sd.mean_deg, sd.rms_deg, scn.mean_deg, scn.rms_deg
        );
        let _ = d.rate_hz();
    }
}

#[allow(dead_code)]
fn dump() {}
