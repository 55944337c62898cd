//! Bearing estimators against simulator truth and the Cramér–Rao bound.

use pddf::angle::diff_deg;
use pddf::doa::{
    BearingEstimate, BearingEstimator, CoherentConfig, CoherentEstimator, DopplerConfig, DopplerEstimator,
};
use pddf::iq::Datatype;
use pddf::sim::eval::{confidence_bands, crlb_deg, error_stats, run_on_scenario};
use pddf::sim::{BearingSchedule, Impairments, Multipath, Pulse, RecordingScenario};

fn coherent(sc: &RecordingScenario) -> CoherentEstimator {
    CoherentEstimator::new(&sc.recording("mem".into()), &CoherentConfig::default()).unwrap()
}

fn doppler(sc: &RecordingScenario) -> DopplerEstimator {
    DopplerEstimator::new(&sc.recording("mem".into()), &DopplerConfig::default()).unwrap()
}

/// Samples behind each coherent bearing (the window, guard included).
fn window_samples(sc: &RecordingScenario) -> f64 {
    (coherent(sc).window_dwells() * sc.dwell_samples) as f64
}

#[allow(clippy::too_many_arguments)]
fn scenario(
    m: usize,
    fs: f64,
    n: u64,
    offset_hz: f64,
    switch: u64,
    dt: Datatype,
    snr: f64,
    seed: u64,
) -> RecordingScenario {
    RecordingScenario {
        antennas: m,
        sample_rate_hz: fs,
        dwell_samples: n,
        tag_freq_hz: 150e6 + offset_hz,
        switch_offset_samples: switch,
        datatype: dt,
        snr_db_1khz: snr,
        seed,
        duration_s: 0.6,
        bearing: BearingSchedule::Sweep { start_deg: seed as f64 * 47.0, rate_deg_s: 40.0 },
        ..Default::default()
    }
}

#[test]
fn coherent_reaches_the_bound_across_arrays_rates_and_datatypes() {
    let cases = [
        (4, 2e6, 1515, 100e3, 0, Datatype::Ci8, 22.0),
        (4, 2e6, 1515, -250e3, 999, Datatype::Cf32Le, 18.0),
        (8, 2e6, 2500, 300e3, 17, Datatype::Ci8, 16.0),
        (8, 10e6, 300, -1.2e6, 1234, Datatype::Ci8, 20.0),
        (4, 20e6, 150, 2e6, 77, Datatype::Cf32Le, 24.0),
        (4, 8e6, 1000, -40e3, 3, Datatype::Ci16Le, 20.0),
    ];
    for (i, &(m, fs, n, off, sw, dt, snr)) in cases.iter().enumerate() {
        let sc = scenario(m, fs, n, off, sw, dt, snr, i as u64 + 1);
        let mut est = coherent(&sc);
        assert!(est.rate_hz() >= 300.0, "case {i}: rate {}", est.rate_hz());
        let pairs = run_on_scenario(&sc, &mut est, 65536).unwrap();
        let st = error_stats(&pairs);
        let bound = crlb_deg(&sc, window_samples(&sc));
        assert!(bound < 5.0, "case {i}: bound {bound}");
        assert!(st.n > 150, "case {i}: only {} bearings", st.n);
        assert!(st.rms_deg < 1.15 * bound, "case {i}: rms {:.3}° vs bound {:.3}°", st.rms_deg, bound);
        assert!(pairs.iter().all(|(b, _)| b.bearing_deg.is_finite() && (0.0..=1.0).contains(&b.confidence)));
    }
}

#[test]
fn sign_conventions_hold_in_every_quadrant() {
    for (m, n) in [(4usize, 1515u64), (8, 800)] {
        let sc = RecordingScenario {
            antennas: m,
            dwell_samples: n,
            snr_db_1khz: 30.0,
            duration_s: 2.4,
            switch_offset_samples: 555,
            bearing: BearingSchedule::Steps { start_deg: 10.0, step_deg: 47.0, interval_s: 0.3 },
            ..Default::default()
        };
        for est in [&mut coherent(&sc) as &mut dyn BearingEstimator, &mut doppler(&sc)] {
            let pairs = run_on_scenario(&sc, est, 65536).unwrap();
            for step in 0..8 {
                // The middle of each step, away from the transitions.
                let (a, b) = (step as f64 * 0.3 + 0.05, step as f64 * 0.3 + 0.25);
                let e: Vec<f64> = pairs
                    .iter()
                    .filter(|(x, _)| (a..b).contains(&(x.center_sample / sc.sample_rate_hz)))
                    .map(|(x, t)| diff_deg(x.bearing_deg, *t).abs())
                    .collect();
                assert!(e.len() > 10, "M {m} step {step}");
                let mut e = e;
                e.sort_by(f64::total_cmp);
                assert!(e[e.len() / 2] < 2.0, "M {m} step {step}: median error {}", e[e.len() / 2]);
            }
        }
    }
}

#[test]
fn timestamps_track_a_fast_sweep() {
    for rate in [90.0, -90.0] {
        let sc = RecordingScenario {
            snr_db_1khz: 45.0,
            duration_s: 1.0,
            switch_offset_samples: 321,
            bearing: BearingSchedule::Sweep { start_deg: 200.0, rate_deg_s: rate },
            ..Default::default()
        };
        let st = error_stats(&run_on_scenario(&sc, &mut coherent(&sc), 65536).unwrap());
        assert!(st.median_abs_deg < 0.3, "rate {rate}: median {}", st.median_abs_deg);
    }
}

#[test]
fn low_snr_fractions_within_ten_degrees() {
    for (snr, want) in [(13.0, 0.78), (8.0, 0.48)] {
        let mut within = 0.0;
        let mut n = 0.0;
        for seed in 0..3 {
            let sc = RecordingScenario {
                snr_db_1khz: snr,
                duration_s: 1.0,
                seed: 100 + seed,
                bearing: BearingSchedule::Sweep { start_deg: 100.0 * seed as f64, rate_deg_s: 30.0 },
                impairments: Impairments { carrier_offset_hz: 20.0 * seed as f64 - 20.0, ..Default::default() },
                ..Default::default()
            };
            let mut est = coherent(&sc);
            assert!(est.rate_hz() >= 300.0);
            let st = error_stats(&run_on_scenario(&sc, &mut est, 65536).unwrap());
            within += st.within_10 * st.n as f64;
            n += st.n as f64;
        }
        let frac = within / n;
        assert!(frac >= want, "{snr} dB: {frac:.3} within 10°, want ≥ {want}");
    }
}

fn confidences(sc: &RecordingScenario, est: &mut dyn BearingEstimator) -> Vec<(BearingEstimate, f64)> {
    run_on_scenario(sc, est, 65536).unwrap()
}

#[test]
fn no_signal_reads_low_confidence() {
    for (m, n, fs) in [(4usize, 1515u64, 2e6), (8, 300, 10e6)] {
        let sc = RecordingScenario {
            antennas: m,
            dwell_samples: n,
            sample_rate_hz: fs,
            snr_db_1khz: -60.0,
            duration_s: 1.0,
            ..Default::default()
        };
        for est in [&mut coherent(&sc) as &mut dyn BearingEstimator, &mut doppler(&sc)] {
            let p = confidences(&sc, est);
            let low = p.iter().filter(|(b, _)| b.confidence < 0.5).count() as f64 / p.len() as f64;
            assert!(low >= 0.95, "M {m}: only {low:.3} below 0.5");
        }
    }
}

#[test]
fn confidence_falls_under_multipath_and_follows_the_error() {
    let clean = RecordingScenario { snr_db_1khz: 35.0, duration_s: 1.0, ..Default::default() };
    let mp = RecordingScenario {
        impairments: Impairments {
            multipath: Some(Multipath { rel_amp: 0.6, offset_deg: 100.0, phase_deg: 30.0 }),
            ..Default::default()
        },
        ..clean.clone()
    };
    let c = confidences(&clean, &mut coherent(&clean));
    let m = confidences(&mp, &mut coherent(&mp));
    let mean = |v: &[(BearingEstimate, f64)]| v.iter().map(|p| p.0.confidence).sum::<f64>() / v.len() as f64;
    let sig = |v: &[(BearingEstimate, f64)]| v.iter().map(|p| p.0.sigma_deg).sum::<f64>() / v.len() as f64;
    let (ec, em) = (error_stats(&c), error_stats(&m));
    // The SNR is the same; the multipath bearing is worse, and it says so.
    assert!(em.rms_deg > 3.0 * ec.rms_deg, "multipath did not hurt: {} vs {}", em.rms_deg, ec.rms_deg);
    assert!(mean(&m) < mean(&c) - 0.1, "confidence {} vs {}", mean(&m), mean(&c));
    assert!(sig(&m) > 0.3 * em.rms_deg, "predicted σ {} for an error of {}", sig(&m), em.rms_deg);
}

#[test]
fn predicted_sigma_matches_the_error() {
    for snr in [10.0, 20.0, 30.0] {
        let sc = RecordingScenario { snr_db_1khz: snr, duration_s: 1.0, seed: 9, ..Default::default() };
        let p = confidences(&sc, &mut coherent(&sc));
        let pred = (p.iter().map(|x| x.0.sigma_deg.powi(2)).sum::<f64>() / p.len() as f64).sqrt();
        let st = error_stats(&p);
        assert!((pred / st.rms_deg - 1.0).abs() < 0.25, "{snr} dB: predicted {pred:.2} vs actual {:.2}", st.rms_deg);
    }
}

/// A confidence is the predicted probability of being within 10°: band by band over a
/// mix of SNRs and arrays (no multipath), the measured fraction must match it.
#[test]
fn confidence_is_the_measured_fraction_within_10_degrees() {
    for method in ["coherent", "doppler"] {
        let mut pairs = Vec::new();
        for (k, snr) in [4.0, 8.0, 11.0, 14.0, 18.0, 24.0].into_iter().enumerate() {
            for (m, n) in [(4usize, 1515u64), (8, 760)] {
                let sc = RecordingScenario {
                    snr_db_1khz: snr,
                    antennas: m,
                    dwell_samples: n,
                    duration_s: 0.7,
                    seed: 300 + k as u64,
                    bearing: BearingSchedule::Sweep { start_deg: 20.0 + 55.0 * k as f64, rate_deg_s: 31.0 },
                    impairments: if k % 2 == 0 { Impairments::hackrf() } else { Impairments::default() },
                    ..Default::default()
                };
                let got = if method == "coherent" {
                    run_on_scenario(&sc, &mut coherent(&sc), 65536)
                } else {
                    run_on_scenario(&sc, &mut doppler(&sc), 65536)
                };
                pairs.extend(got.unwrap());
            }
        }
        let mut checked = 0;
        for b in confidence_bands(&pairs, 10) {
            if b.n >= 100 && b.mean_confidence >= 0.5 {
                checked += 1;
                assert!(
                    (b.within_10 - b.mean_confidence).abs() < 0.12,
                    "{method}, band {:.1}–{:.1}: {} bearings, confidence {:.2}, measured {:.2}",
                    b.lo,
                    b.hi,
                    b.n,
                    b.mean_confidence,
                    b.within_10
                );
            }
        }
        assert!(checked >= 3, "{method}: only {checked} bands to check");
    }
}

/// The chain after stage 1 on its own thread gives exactly the bearings of one thread,
/// a flagged (NaN) chunk's restart included.
#[test]
fn doppler_on_two_threads_gives_the_same_bearings() {
    use pddf::iq::{IqChunk, IqData, StreamClock};
    use pddf::sim::RecordingGenerator;
    let sc = RecordingScenario {
        snr_db_1khz: 20.0,
        duration_s: 1.5,
        datatype: Datatype::Cf32Le,
        impairments: Impairments::hackrf(),
        bearing: BearingSchedule::Sweep { start_deg: 200.0, rate_deg_s: 45.0 },
        ..Default::default()
    };
    let mut g = RecordingGenerator::new(&sc).unwrap();
    let clock = StreamClock { start_us: sc.start_us, sample_rate_hz: sc.sample_rate_hz };
    let mut chunks = Vec::new();
    let mut first = 0u64;
    while g.remaining() > 0 {
        let mut c = IqChunk::new(sc.datatype, clock);
        let n = g.fill(&mut c.data, 40_000);
        c.first_sample = first;
        if chunks.len() == 30 {
            // A stretch of NaNs, zeroed and flagged as the reader does.
            if let IqData::Cf32(v) = &mut c.data {
                v[..2000].fill(0.0);
            }
            c.flagged.push((first, first + 1000));
        }
        first += n as u64;
        chunks.push(c);
    }
    let rec = sc.recording("mem".into());
    let run = |threaded: bool| {
        let cfg = DopplerConfig { threaded, ..Default::default() };
        let mut est = DopplerEstimator::new(&rec, &cfg).unwrap();
        let mut out = Vec::new();
        for c in &chunks {
            est.process(c, &mut out);
        }
        est.finish(&mut out);
        out
    };
    let (one, two) = (run(false), run(true));
    assert!(one.len() > 400, "{} bearings", one.len());
    assert_eq!(one, two);
}

/// Several estimators on one stream at different lags (doppler's back ends each a chunk
/// behind on their own threads, coherent's look-ahead): the rows still come out in time
/// order, every one of them.
#[test]
fn several_estimators_come_out_in_time_order() {
    use pddf::bearing::{Calibration, run_bearings_multi};
    use pddf::sim::RecordingGenerator;
    let sc = RecordingScenario { snr_db_1khz: 25.0, duration_s: 1.2, ..Default::default() };
    let tags = [sc.tag_freq_hz, sc.tag_freq_hz + 250e3, sc.tag_freq_hz - 400e3];
    let mk = |f: f64| {
        let rec = RecordingScenario { tag_freq_hz: f, ..sc.clone() }.recording("mem".into());
        let rec = pddf::iq::Recording { tag_freq_hz: f, ..rec };
        DopplerEstimator::new(&rec, &DopplerConfig::default()).unwrap()
    };
    let mut ests: Vec<DopplerEstimator> = tags.iter().map(|&f| mk(f)).collect();
    // And the coherent estimator on the first tag: a different look-ahead, a different lag.
    let mut coh = coherent(&sc);
    let mut refs: Vec<&mut dyn BearingEstimator> = ests.iter_mut().map(|e| e as &mut dyn BearingEstimator).collect();
    refs.push(&mut coh);
    let mut rows: Vec<(i64, usize)> = Vec::new();
    let mut src = RecordingGenerator::new(&sc).unwrap();
    run_bearings_multi(
        &mut src,
        &mut refs,
        &Calibration::default(),
        &mut |b, k| {
            rows.push((b.timestamp_us, k));
            Ok(())
        },
        &mut |_, _| Ok(()),
    )
    .unwrap();
    assert!(rows.windows(2).all(|w| w[0].0 <= w[1].0), "rows out of time order");
    for k in 0..=tags.len() {
        let n = rows.iter().filter(|r| r.1 == k).count();
        assert!((370..=420).contains(&n), "estimator {k}: {n} rows");
    }
}

#[test]
fn doppler_is_close_to_coherent_at_high_snr() {
    for (m, n, fs, snr) in
        [(4usize, 1515u64, 2e6, 25.0), (8, 2500, 2e6, 22.0), (8, 300, 10e6, 40.0), (4, 1500, 4e6, 30.0)]
    {
        let sc = RecordingScenario {
            antennas: m,
            dwell_samples: n,
            sample_rate_hz: fs,
            snr_db_1khz: snr,
            duration_s: 1.0,
            switch_offset_samples: 100,
            bearing: BearingSchedule::Sweep { start_deg: 30.0, rate_deg_s: 25.0 },
            ..Default::default()
        };
        let ec = error_stats(&run_on_scenario(&sc, &mut coherent(&sc), 65536).unwrap());
        let ed = error_stats(&run_on_scenario(&sc, &mut doppler(&sc), 65536).unwrap());
        // The scatter about the mean within 1.2× the coherent one; the mean itself within
        // 0.25°: doppler has a constant bias of about −0.16° (any M, N, rate), which a
        // simulator whose ideal switch was one sample late used to hide.
        let sd = |e: &pddf::sim::eval::ErrorStats| (e.rms_deg.powi(2) - e.mean_deg.powi(2)).max(0.0).sqrt();
        assert!(sd(&ed) < 1.2 * sd(&ec), "M {m} N {n}: doppler scatter {:.3} vs coherent {:.3}", sd(&ed), sd(&ec));
        assert!(ed.mean_deg.abs() < 0.25, "M {m} N {n}: doppler bias {:.3}°", ed.mean_deg);
    }
}

#[test]
fn chunking_does_not_change_the_bearings() {
    let sc = RecordingScenario {
        snr_db_1khz: 15.0,
        duration_s: 0.3,
        impairments: Impairments::hackrf(),
        ..Default::default()
    };
    for make in [
        |sc: &RecordingScenario| Box::new(coherent(sc)) as Box<dyn BearingEstimator>,
        |sc: &RecordingScenario| Box::new(doppler(sc)) as Box<dyn BearingEstimator>,
    ] {
        let a = run_on_scenario(&sc, make(&sc).as_mut(), 65536).unwrap();
        let b = run_on_scenario(&sc, make(&sc).as_mut(), 997).unwrap();
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.0.timestamp_us, y.0.timestamp_us);
            assert!(diff_deg(x.0.bearing_deg, y.0.bearing_deg).abs() < 1e-3, "{:?} vs {:?}", x.0, y.0);
            assert!((x.0.confidence - y.0.confidence).abs() < 1e-3);
        }
    }
}

#[test]
fn hackrf_impairments_keep_the_coherent_estimator_near_the_bound() {
    for seed in 1..=3 {
        let sc = RecordingScenario {
            snr_db_1khz: 20.0,
            duration_s: 1.0,
            seed,
            impairments: Impairments::hackrf(),
            bearing: BearingSchedule::Sweep { start_deg: 80.0 * seed as f64, rate_deg_s: -30.0 },
            ..Default::default()
        };
        let st = error_stats(&run_on_scenario(&sc, &mut coherent(&sc), 65536).unwrap());
        let bound = crlb_deg(&sc, window_samples(&sc));
        assert!(st.rms_deg < 1.25 * bound, "seed {seed}: {} vs {}", st.rms_deg, bound);
    }
}

#[test]
fn pulsed_tag_gates_confidence() {
    let sc = RecordingScenario {
        snr_db_1khz: 25.0,
        duration_s: 2.5,
        pulse: Some(Pulse { width_s: 0.02, period_s: 1.1, first_s: 0.3 }),
        ..Default::default()
    };
    let p = confidences(&sc, &mut coherent(&sc));
    let on: Vec<_> = p.iter().filter(|(b, _)| sc.tag_on(b.center_sample / sc.sample_rate_hz)).collect();
    let off: Vec<_> = p
        .iter()
        .filter(|(b, _)| {
            let t = b.center_sample / sc.sample_rate_hz;
            !sc.tag_on(t) && !sc.tag_on(t - 0.005) && !sc.tag_on(t + 0.005)
        })
        .collect();
    let good = on.iter().filter(|(b, t)| b.confidence >= 0.5 && diff_deg(b.bearing_deg, *t).abs() < 10.0).count();
    assert!(good >= 2 * 4, "only {good} confident bearings in two pulses");
    let low = off.iter().filter(|(b, _)| b.confidence < 0.5).count() as f64 / off.len() as f64;
    assert!(low >= 0.95, "between pulses only {low:.3} below 0.5");
}
