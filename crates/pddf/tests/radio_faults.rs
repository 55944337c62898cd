//! What the radio and the band do to bearings and their confidence: gain steps (an AGC),
//! int8 clipping, a signal in the next channel 30 dB stronger, a second tag 10 kHz away,
//! a tag drifting over ±3 kHz. Each against the same recording without the fault; the
//! figures printed are the README's. The rule for every fault: a bearing may lose its
//! confidence, but a confident one stays near the truth.

use pddf::angle::diff_deg;
use pddf::channelize::{CarrierConfig, CarrierTracker};
use pddf::doa::{BearingEstimator, CoherentConfig, CoherentEstimator};
use pddf::iq::{IqChunk, IqSource};
use pddf::sim::eval::run_on_scenario;
use pddf::sim::recording::SecondTag;
use pddf::sim::{BearingSchedule, Impairments, RecordingGenerator, RecordingScenario};

struct Figures {
    rows: usize,
    confident: f64,
    rms_deg: f64,
    wrong: usize,
}

/// The coherent estimator's rows on `sc` and the truth at each; through the carrier
/// tracker when `track`.
fn rows(sc: &RecordingScenario, track: bool) -> Vec<(pddf::doa::BearingEstimate, f64)> {
    let mut est = CoherentEstimator::new(&sc.recording("mem".into()), &CoherentConfig::default()).unwrap();
    if !track {
        return run_on_scenario(sc, &mut est, 1 << 16).unwrap();
    }
    let g = RecordingGenerator::new(sc).unwrap();
    let mut src = CarrierTracker::new(
        Box::new(g),
        sc.sample_rate_hz,
        sc.tag_freq_hz - sc.center_freq_hz,
        CarrierConfig::default(),
    );
    let mut c = IqChunk::new(pddf::iq::Datatype::Cf32Le, src.clock());
    let mut out = Vec::new();
    while src.read_chunk(&mut c).unwrap() {
        est.process(&c, &mut out);
    }
    est.finish(&mut out);
    out.into_iter().map(|b| (b, sc.bearing.bearing_at(b.center_sample / sc.sample_rate_hz))).collect()
}

fn measure(sc: &RecordingScenario, track: bool) -> Figures {
    let pairs = rows(sc, track);
    let good: Vec<f64> =
        pairs.iter().filter(|(b, _)| b.confidence >= 0.5).map(|(b, t)| diff_deg(b.bearing_deg, *t)).collect();
    Figures {
        rows: pairs.len(),
        confident: good.len() as f64 / pairs.len().max(1) as f64,
        rms_deg: (good.iter().map(|e| e * e).sum::<f64>() / good.len().max(1) as f64).sqrt(),
        wrong: good.iter().filter(|e| e.abs() > 10.0).count(),
    }
}

#[test]
fn radio_faults_cost_confidence_not_correctness() {
    let base = RecordingScenario {
        duration_s: 2.0,
        snr_db_1khz: 20.0,
        bearing: BearingSchedule::Sweep { start_deg: 70.0, rate_deg_s: 20.0 },
        impairments: Impairments::hackrf(),
        seed: 3,
        ..Default::default()
    };
    let with = |f: &dyn Fn(&mut RecordingScenario)| {
        let mut s = base.clone();
        f(&mut s);
        s
    };
    let cases: Vec<(&str, RecordingScenario)> = vec![
        ("none", base.clone()),
        (
            "gain steps +12 dB at 0.6 s, −20 dB at 1.3 s",
            with(&|s| s.impairments.gain_steps = vec![[0.6, 12.0], [1.3, -20.0]]),
        ),
        ("int8 clipping (fill 0.7 of full scale)", with(&|s| s.impairments.fill_rms = 0.7)),
        (
            "a signal 25 kHz away, 30 dB stronger",
            with(&|s| {
                s.second_tag = Some(SecondTag { freq_hz: s.tag_freq_hz + 25e3, bearing_deg: 250.0, snr_db_1khz: 50.0 })
            }),
        ),
        (
            "a second tag 10 kHz away, as strong",
            with(&|s| {
                s.second_tag = Some(SecondTag { freq_hz: s.tag_freq_hz - 10e3, bearing_deg: 300.0, snr_db_1khz: 20.0 })
            }),
        ),
        ("the tag 300 Hz off", with(&|s| s.impairments.carrier_offset_hz = 300.0)),
        ("the tag 1 kHz off", with(&|s| s.impairments.carrier_offset_hz = 1000.0)),
        (
            "the tag drifting from −3 to +3 kHz in 10 s",
            with(&|s| {
                s.duration_s = 10.0;
                s.impairments.carrier_offset_hz = -3000.0;
                s.impairments.drift_hz_per_s = 600.0;
            }),
        ),
    ];
    let clean = measure(&cases[0].1, false);
    println!("| fault | carrier tracked | rows | confident | RMS error of confident rows | confident rows > 10° off |");
    println!("| --- | --- | --- | --- | --- | --- |");
    for ((name, sc), track) in cases.iter().flat_map(|c| [(c, false), (c, true)]) {
        let f = measure(sc, track);
        let rms = if f.confident > 0.0 { format!("{:.2}°", f.rms_deg) } else { "—".to_string() };
        let t = if track { "yes" } else { "no" };
        println!("| {name} | {t} | {} | {:.0} % | {rms} | {} |", f.rows, 100.0 * f.confident, f.wrong);
        // Confident rows stay right: at most 2 % of them beyond 10° (0.15 % without a
        // fault, at this SNR's σ of 3.5°).
        assert!(f.wrong * 50 <= f.rows, "{name}: {} confident rows more than 10° off", f.wrong);
        assert!(f.rows + 2 >= clean.rows, "{name}: {} rows", f.rows);
    }
}
