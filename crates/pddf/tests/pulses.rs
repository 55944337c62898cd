//! Pulsed tags at the IQ level: the gating the confidence gives, the pulse detector, and a
//! pulse's bearing against the Cramér–Rao bound of its 20 ms.

use pddf::angle::diff_deg;
use pddf::bearing::{PulseDetector, PulseOptions, PulseRecord};
use pddf::doa::{BearingEstimate, CoherentConfig, CoherentEstimator};
use pddf::sim::eval::{crlb_deg, run_on_scenario};
use pddf::sim::{BearingSchedule, Impairments, Pulse, RecordingScenario};

fn pulsed(snr: f64, seed: u64, deg: f64, secs: f64) -> RecordingScenario {
    RecordingScenario {
        duration_s: secs,
        snr_db_1khz: snr,
        seed,
        bearing: BearingSchedule::Fixed { deg },
        impairments: Impairments::hackrf(),
        pulse: Some(Pulse { width_s: 0.020, period_s: 1.1, first_s: 0.137 + 0.05 * seed as f64 }),
        ..Default::default()
    }
}

fn rows(sc: &RecordingScenario) -> Vec<(BearingEstimate, f64)> {
    let mut est = CoherentEstimator::new(&sc.recording("mem".into()), &CoherentConfig::default()).unwrap();
    run_on_scenario(sc, &mut est, 65536).unwrap()
}

fn pulses(rows: &[(BearingEstimate, f64)]) -> Vec<PulseRecord> {
    let mut d = PulseDetector::new(PulseOptions::default());
    let mut out = Vec::new();
    for (b, _) in rows {
        d.process(b, &mut out);
    }
    d.finish(&mut out);
    out
}

#[test]
fn pulses_at_18_db_are_gated_and_found() {
    let sc = pulsed(18.0, 1, 123.0, 20.0);
    let r = rows(&sc);
    let p = sc.pulse.clone().unwrap();
    let t = |b: &BearingEstimate| (b.timestamp_us - sc.start_us) as f64 * 1e-6;
    // A row is "inside" when its 3 ms of samples lie within the pulse.
    let inside = |b: &BearingEstimate| p.on(t(b) - 0.0015) && p.on(t(b) + 0.0015);
    let between = |b: &BearingEstimate| !p.on(t(b) - 0.0016) && !p.on(t(b) + 0.0016);
    let n_pulses = ((sc.duration_s - p.first_s) / p.period_s).ceil() as usize;
    let good: Vec<_> = r.iter().filter(|(b, _)| inside(b) && b.confidence >= 0.5).collect();
    assert!(good.len() >= 3 * n_pulses, "{} confident rows in {n_pulses} pulses", good.len());
    let within = good.iter().filter(|(b, truth)| diff_deg(b.bearing_deg, *truth).abs() <= 10.0).count();
    assert!(within as f64 >= 0.9 * good.len() as f64, "{within} of {} within 10°", good.len());
    let off: Vec<_> = r.iter().filter(|(b, _)| between(b)).collect();
    let low = off.iter().filter(|(b, _)| b.confidence < 0.5).count();
    assert!(low as f64 >= 0.95 * off.len() as f64, "{low} of {} rows between pulses below 0.5", off.len());
    let found = pulses(&r);
    assert_eq!(found.len(), n_pulses, "{found:?}");
    let end_us = sc.start_us + (sc.duration_s * 1e6) as i64;
    for f in found.iter().filter(|f| f.end_us < end_us - 5_000) {
        assert!((f.width_s() - 0.02).abs() < 0.0061, "{f:?}");
        assert!(diff_deg(f.bearing_deg, 123.0).abs() < 4.0 * f.sigma_deg.max(1.0), "{f:?}");
    }
    let period = found.last().unwrap().period_s.unwrap();
    assert!((period - 1.1).abs() < 0.006, "period {period}");
}

#[test]
fn a_pulse_bearing_at_13_db_is_near_the_bound() {
    // σ of one pulse's bearing over many pulses, against the bound for 20 ms of samples.
    let (mut se2, mut n) = (0.0, 0usize);
    let mut bound = 0.0;
    for seed in 0..4u64 {
        let deg = 40.0 + 77.0 * seed as f64;
        let sc = pulsed(13.0, 10 + seed, deg, 35.0);
        bound = crlb_deg(&sc, 0.020 * sc.sample_rate_hz);
        for f in pulses(&rows(&sc)) {
            se2 += diff_deg(f.bearing_deg, deg).powi(2);
            n += 1;
        }
    }
    assert!(n >= 4 * 30, "only {n} pulses found");
    let rms = (se2 / n as f64).sqrt();
    eprintln!("pulse bearing RMS {rms:.2}° vs bound {bound:.2}° (20 ms, 13 dB) over {n} pulses");
    assert!(rms <= 1.2 * bound, "pulse bearing RMS {rms:.2}° vs bound {bound:.2}° over {n} pulses");
}

#[test]
fn noise_alone_makes_few_pulses() {
    // No tag at all for a minute: how many pulses does the detector invent?
    let sc = RecordingScenario {
        duration_s: 60.0,
        snr_db_1khz: -60.0,
        seed: 5,
        impairments: Impairments::hackrf(),
        ..Default::default()
    };
    let found = pulses(&rows(&sc));
    eprintln!("{} false pulses in 60 s of noise", found.len());
    assert!(found.len() <= 1, "{} false pulses in a minute: {found:?}", found.len());
}
