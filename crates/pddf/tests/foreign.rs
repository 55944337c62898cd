//! Bearings shaped as other DF tools write them: a pulsed tag logged at the full rate,
//! whose rows between pulses are noise at confidence 0.1–0.3 with no σ (where pddf's
//! own estimator would give them near 0). The localizer must separate signal from noise
//! itself and locate as well as the pulse rows alone would. Tracks as other receivers
//! write them: a KrakenSDR's rows, an NMEA receiver's own course in place of a heading.

use pddf::bearing::BearingRecord;
use pddf::gps::{PoseTrack, TrackOptions};
use pddf::localize::locate::{LocateConfig, Method, locate};
use pddf::sim::survey::{SurveyScenario, simulate_survey};
use rand::{RngExt, SeedableRng};

fn error(bearings: &[BearingRecord], poses: &PoseTrack, truth: (f64, f64), method: Method, seed: u64) -> f64 {
    let cfg = LocateConfig { method, particles: 20_000, seed, ..Default::default() };
    let r = locate(bearings, poses, &cfg, &mut |_, _, _| {}).unwrap();
    let e = r.last().unwrap();
    (e.east_m - truth.0).hypot(e.north_m - truth.1)
}

#[test]
fn noise_rows_between_pulses_do_not_hurt() {
    let (mut with, mut alone) = (Vec::new(), Vec::new());
    for seed in 1..=4u64 {
        let s = SurveyScenario { duration_s: 150.0, pulse: Some((1.0, 0.02)), seed, ..Default::default() };
        let sv = simulate_survey(&s);
        let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
        // The tag in the poses' frame (whose origin is the first fix, not the survey's).
        let (lat, lon) = sv.frame.latlon(s.tag_east_m, s.tag_north_m);
        let truth = poses.frame.en(lat, lon);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        // The pulse rows as they are; the rest noise at 0.1–0.3, no σ (as another tool).
        let other: Vec<BearingRecord> = sv
            .bearings
            .iter()
            .map(|b| {
                if b.confidence < 0.2 {
                    BearingRecord { confidence: rng.random_range(0.1..0.3), sigma_deg: None, ..*b }
                } else {
                    BearingRecord { sigma_deg: None, ..*b }
                }
            })
            .collect();
        let pulses: Vec<BearingRecord> = other.iter().filter(|b| b.confidence > 0.5).copied().collect();
        assert!(pulses.len() * 30 < other.len(), "{} pulse rows of {}", pulses.len(), other.len());
        for m in [Method::Batch, Method::Filter] {
            with.push(error(&other, &poses, truth, m, seed));
            alone.push(error(&pulses, &poses, truth, m, seed));
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    // As well as the pulse rows alone: on average within 20 %, and never far worse. (With
    // Huber-pooled windows and an unweighted Rayleigh test: 1.7 m against 0.6 m.)
    assert!(mean(&with) <= 1.2 * mean(&alone) + 0.05, "with noise rows {with:?}, pulses alone {alone:?}");
    for (w, a) in with.iter().zip(&alone) {
        assert!(*w <= 2.0 * a + 0.3, "with noise rows {with:?}, pulses alone {alone:?}");
    }
}

/// A KrakenSDR station's own CSV, written as KrakenSDR writes it (its counter-clockwise
/// DoA stored as `360 − θ`, PAPR confidence in dB, the GPS position of the latest fix on
/// every row, the heading, the DoA spectrum), read as both the bearings and the track:
/// it locates as well as the same rows given natively, on several seeds.
#[test]
fn a_krakensdr_csv_is_read_as_bearings_and_track() {
    use std::fmt::Write as _;
    let dir = tempfile::tempdir().unwrap();
    for seed in 1..=3u64 {
        let s = SurveyScenario { duration_s: 150.0, gps_rate_hz: 1.0, seed, ..Default::default() };
        let sv = simulate_survey(&s);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        // Kraken updates a few times a second: every 60th row (5.5 a second).
        let rows: Vec<&BearingRecord> = sv.bearings.iter().step_by(60).collect();
        let mut text = String::new();
        let mut native = Vec::new();
        for b in &rows {
            let k = sv.track.fixes.partition_point(|f| f.timestamp_us <= b.timestamp_us);
            let Some(fix) = k.checked_sub(1).map(|k| &sv.track.fixes[k]) else { continue };
            let hd = sv.track.headings[k - 1].heading_deg;
            let theta_ccw = (360.0 - b.bearing_deg).rem_euclid(360.0);
            // Kraken's confidence: the DoA spectrum's peak-to-average ratio, dB.
            let papr: f64 = if b.confidence > 0.5 { rng.random_range(8.0..16.0) } else { rng.random_range(0.5..3.0) };
            write!(
                text,
                "{}, {}, {papr:.2}, -42.1, 150100000, UCA, 220, kraken-1, {:.8}, {:.8}, {hd:.1}, {hd:.1}, GPS, R, R, R, R",
                b.timestamp_us / 1000,
                360.0 - theta_ccw,
                fix.lat_deg,
                fix.lon_deg
            )
            .unwrap();
            for j in 0..360 {
                write!(text, ", {:.2}", -((j as f64 - theta_ccw).abs().min(30.0))).unwrap();
            }
            text.push_str(" \n");
            native.push(BearingRecord {
                timestamp_us: b.timestamp_us / 1000 * 1000,
                sigma_deg: None,
                tag_hz: None,
                ..**b
            });
        }
        let path = dir.path().join(format!("kraken-{seed}.csv"));
        std::fs::write(&path, &text).unwrap();
        let (kb, warns) = pddf::bearing::read_bearings(&path, text.as_bytes()).unwrap();
        assert!(warns.is_empty(), "{:?}", warns.lines());
        assert_eq!(kb.len(), native.len());
        let track = pddf::gps::load_track(&path).unwrap();
        let kposes = PoseTrack::new(&track, &TrackOptions::default(), "kraken").unwrap();
        assert!(kposes.heading_note.contains("KrakenSDR"), "{}", kposes.heading_note);
        let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
        let (lat, lon) = sv.frame.latlon(s.tag_east_m, s.tag_north_m);
        let (ek, en) = (
            error(&kb, &kposes, kposes.frame.en(lat, lon), Method::Filter, seed),
            error(&native, &poses, poses.frame.en(lat, lon), Method::Filter, seed),
        );
        eprintln!("seed {seed}: from the Kraken CSV {ek:.2} m, natively {en:.2} m");
        assert!(ek <= (2.0 * en).max(en + 2.0), "seed {seed}: from the Kraken CSV {ek:.2} m, natively {en:.2} m");
        assert!(ek < 8.0, "seed {seed}: {ek:.2} m");
    }
}

/// A GPS receiver's own course over ground (NMEA RMC or VTG, measured from the
/// satellites' Doppler shifts) where the track has no heading: on a phone-grade track (2 m
/// of white noise on 1 s fixes) a walk between waypoints, its course 2° off at random
/// each second, locates within twice the error with the exact heading given (geometric
/// means over ten seeds: 1.10 against 0.62 m), and clearly better than from the course
/// of the noisy fixes themselves (1.57 m).
#[test]
fn the_receivers_course_stands_in_for_a_missing_heading() {
    use pddf::gps::CourseSample;
    use pddf::sim::survey::PathKind;
    use rand_distr::{Distribution, Normal};
    let (mut given, mut receiver, mut fixes) = (0.0, 0.0, 0.0);
    let seeds = 10;
    for seed in 1..=seeds {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed * 7 + 1);
        let waypoints = (0..5).map(|_| (rng.random_range(-80.0..80.0), rng.random_range(-80.0..80.0))).collect();
        let s = SurveyScenario {
            duration_s: 150.0,
            seed,
            path: PathKind::Waypoints,
            waypoints,
            gps_noise_m: 2.0,
            bearing_rate_hz: 100.0,
            ..Default::default()
        };
        let sv = simulate_survey(&s);
        let (lat, lon) = sv.frame.latlon(s.tag_east_m, s.tag_north_m);
        let run = |t: &pddf::gps::Track| {
            let poses = PoseTrack::new(t, &TrackOptions::default(), "sim").unwrap();
            // The tag in the poses' frame (whose origin is the first fix).
            (error(&sv.bearings, &poses, poses.frame.en(lat, lon), Method::Filter, seed), poses.heading_note)
        };
        let (g, _) = run(&sv.track);
        // The receiver's course: the heading the cart faced (the file's, 1° of noise) with
        // 2° more, and its speed with 0.1 m/s of noise, as a receiver measures them.
        let mut t = sv.track.clone();
        let (course_noise, speed_noise) = (Normal::new(0.0, 2.0).unwrap(), Normal::new(0.0, 0.1).unwrap());
        t.courses = t
            .headings
            .iter()
            .map(|h| CourseSample {
                timestamp_us: h.timestamp_us,
                course_deg: Some((h.heading_deg + course_noise.sample(&mut rng)).rem_euclid(360.0)),
                speed_mps: s.speed_mps + speed_noise.sample(&mut rng),
            })
            .collect();
        t.headings.clear();
        let (r, note) = run(&t);
        assert!(note.contains("receiver's own course"), "{note}");
        t.courses.clear();
        let (f, _) = run(&t);
        eprintln!("seed {seed}: heading given {g:.2} m, the receiver's course {r:.2} m, the fixes' course {f:.2} m");
        (given, receiver, fixes) = (given + g.ln(), receiver + r.ln(), fixes + f.ln());
    }
    let k = seeds as f64;
    let (given, receiver, fixes) = ((given / k).exp(), (receiver / k).exp(), (fixes / k).exp());
    eprintln!(
        "geometric means: heading given {given:.2} m, the receiver's course {receiver:.2} m, the fixes' course {fixes:.2} m"
    );
    assert!(receiver < 0.8 * fixes, "{receiver:.2} m against {fixes:.2} m from the fixes");
    assert!(receiver <= 2.0 * given, "{receiver:.2} m against {given:.2} m with the heading");
}
