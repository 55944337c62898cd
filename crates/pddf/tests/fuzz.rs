//! Property tests over every parser (SigMF metadata, bearings, track and heading CSV,
//! GPX, NMEA, calibration TOML): arbitrary bytes, and mutations of valid files (bytes
//! flipped, cut, inserted; hostile tokens such as `NaN`, `1e308`, `-1`, a 0xFF byte, a
//! 20-digit integer dropped in). Each must return, never panic; an error names the file;
//! whatever is accepted is finite and within its physical range.
//!
//! CI runs proptest's default 256 cases per property. A longer run is one command:
//!
//!     PROPTEST_CASES=20000 cargo test --release -p pddf --test fuzz

use pddf::bearing::{Calibration, read_bearings};
use pddf::doa::{BearingEstimator, CoherentConfig, CoherentEstimator, DopplerConfig, DopplerEstimator};
use pddf::gps::{PoseTrack, TrackOptions};
use pddf::iq::{FileSource, IqSource, Recording, RecordingParams};
use proptest::prelude::*;
use std::path::Path;

/// Tokens that break naive parsers.
const NASTY: &[&[u8]] = &[
    b"NaN",
    b"nan",
    b"inf",
    b"-inf",
    b"1e308",
    b"-1",
    b"0",
    b"99999999999999999999",
    b"9223372036854775808",
    b"1e9",
    b"-0",
    b"\xFF",
    b"\xC3",
    b",",
    b"\n",
    b"\r\n",
    b"\"",
    b"<",
    b">",
    b"$",
    b"*",
    b"{",
    b"}",
    b"[",
    b"]",
    b"&amp;",
    b"&lt;",
    b"=",
    b"",
];

#[derive(Debug, Clone)]
enum Edit {
    Flip(usize, u8),
    Cut(usize, usize),
    Insert(usize, Vec<u8>),
    Token(usize, usize),
    Truncate(usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Flip(i, b)),
        (any::<usize>(), 0usize..40).prop_map(|(i, n)| Edit::Cut(i, n)),
        (any::<usize>(), proptest::collection::vec(any::<u8>(), 0..12)).prop_map(|(i, v)| Edit::Insert(i, v)),
        (any::<usize>(), 0..NASTY.len()).prop_map(|(i, k)| Edit::Token(i, k)),
        (any::<usize>(), 0..NASTY.len()).prop_map(|(i, k)| Edit::Token(i, k)),
        any::<usize>().prop_map(Edit::Truncate),
    ]
}

fn apply(base: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut v = base.to_vec();
    for e in edits {
        let n = v.len().max(1);
        match e {
            Edit::Flip(i, b) => {
                if !v.is_empty() {
                    let k = i % v.len();
                    v[k] = *b;
                }
            }
            Edit::Cut(i, len) => {
                let a = i % n;
                let b = (a + len).min(v.len());
                if a < b {
                    v.drain(a..b);
                }
            }
            Edit::Insert(i, bytes) => {
                let a = (i % n).min(v.len());
                v.splice(a..a, bytes.iter().copied());
            }
            Edit::Token(i, k) => {
                // Replace the field around position i (up to the next separator) by the token.
                let a = (i % n).min(v.len());
                let end = v[a..].iter().position(|b| b",\n\"<>* ".contains(b)).map_or(v.len(), |p| a + p);
                v.splice(a..end, NASTY[*k].iter().copied());
            }
            Edit::Truncate(i) => v.truncate(i % n),
        }
    }
    v
}

fn mutated(base: &'static [u8]) -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(edit(), 1..6).prop_map(move |e| apply(base, &e))
}

/// Valid inputs that the mutations start from.
/// Two KrakenSDR DoA rows (its "Kraken App" CSV, spectrum cut short).
const KRAKEN: &[u8] = b"1765000000123, 30.5, 11.52, -41.3, 150100000, UCA, 220, k1, 52.0001, 5.0002, 271.0, 271.0, GPS, R, R, R, R, -30.00, -29.00, 0.00\n\
1765000001123, 31.5, 2.10, -44.0, 150100000, UCA, 220, k1, 52.0002, 5.0003, 272.0, 272.0, GPS, R, R, R, R, -30.00, -29.00, 0.00\n";

const BEARINGS: &[u8] = b"timestamp_us,bearing_deg,confidence,sigma_deg,snr_db_1khz\n\
1765702800000000,10.5,0.97,1.2,25.0\n\
1765702800003030,11.0,0.95,1.4,24.1\n\
1765702800006060,350.2,0.12,40.0,3.0\n\
1765702800009090,12.5,0.99,0.9,28.0\n";

const TRACK: &[u8] = b"timestamp_us,lat_deg,lon_deg,alt_m,heading_deg\n\
1765702800000000,52.00000000,5.00000000,1.0,90.0\n\
1765702801000000,52.00000000,5.00001900,1.0,90.5\n\
1765702802000000,52.00000100,5.00003800,,\n\
1765702803000000,52.00000200,5.00005700,1.2,91.0\n";

const HEADINGS: &[u8] =
    b"timestamp_us,heading_deg\n1765702800000000,90.5\n1765702800100000,91.0\n1765702800200000,359.5\n";

const ATTITUDES: &[u8] = b"timestamp_us,heading_deg,roll_deg,pitch_deg\n1765702800000000,90.5,-30.0,5.0\n\
    1765702800020000,91.0,-29.5,5.1\n1765702800040000,359.5,12.0,-8.0\n";

const GPX: &[u8] = br#"<?xml version="1.0" encoding="UTF-8"?>
<gpx version="1.1" creator="test" xmlns="http://www.topografix.com/GPX/1/1">
<trk><name>walk</name><trkseg>
<trkpt lat="37.50000" lon="-122.00000"><ele>10.0</ele><time>2017-07-29T14:46:35Z</time></trkpt>
<trkpt lat="37.50002" lon="-122.00001"><ele>10.2</ele><time>2017-07-29T14:46:40Z</time></trkpt>
<trkpt lat="37.50004" lon="-122.00002"><time>2017-07-29T14:46:45.500Z</time></trkpt>
<trkpt lat="37.50006" lon="-122.00003"><ele>9.8</ele><time>2017-07-29T14:46:50Z</time></trkpt>
</trkseg></trk></gpx>
"#;

const NMEA: &[u8] = b"$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A\n\
$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\n\
$HEHDT,84.5,T*2E\n\
$GPRMC,123520,A,4807.040,N,01131.010,E,022.4,084.4,230394,003.1,W*6F\n\
$IIHDG,85.0,,,3.1,W*0C\n\
$GPZDA,123521.00,23,03,1994,00,00*6A\n\
$GPRMC,123521,A,4807.042,N,01131.020,E,022.4,084.4,230394,003.1,W*6C\n";

const META: &[u8] = br#"{
  "global": {
    "core:datatype": "ci8",
    "core:sample_rate": 2000000.0,
    "core:version": "1.0.0",
    "pddf:antennas": 4,
    "pddf:dwell_samples": 500,
    "pddf:array_radius_m": 0.3111,
    "pddf:tag_frequency_hz": 150000000.0,
    "pddf:switch_offset_samples": 0
  },
  "captures": [{ "core:sample_start": 0, "core:frequency": 149900000.0, "core:datetime": "2026-12-14T09:00:00Z" }],
  "annotations": []
}"#;

const CALIBRATION: &[u8] = b"switch_offset_samples = 17\nbearing_offset_deg = -0.5\nnote = \"known bearing 90\"\n";

/// A short stereo WAV (a tone and north pulses), as bytes.
fn small_wav() -> Vec<u8> {
    let spec = hound::WavSpec {
        channels: 2,
        sample_rate: 48_000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut c = std::io::Cursor::new(Vec::new());
    let mut w = hound::WavWriter::new(&mut c, spec).unwrap();
    for n in 0..2400 {
        w.write_sample(((n as f64 * 0.21).sin() * 8000.0) as i16).unwrap();
        w.write_sample(if n % 30 == 0 { 20000i16 } else { -3000 }).unwrap();
    }
    w.finalize().unwrap();
    c.into_inner()
}

fn wav_mutated() -> impl Strategy<Value = Vec<u8>> {
    let base: &'static [u8] = Box::leak(small_wav().into_boxed_slice());
    mutated(base)
}

/// A damaged WAV opens with an error naming the file, or reads to its end (bearings or
/// an error naming it): never a panic, never a NaN bearing.
fn check_wav(bytes: &[u8]) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("fz.wav");
    std::fs::write(&p, bytes).unwrap();
    match pddf::audio::WavSource::open(&p, pddf::audio::AudioChannel::Left) {
        Ok(mut src) => {
            let r = pddf::audio::run_audio(
                &mut src,
                &Default::default(),
                0,
                &Calibration::default(),
                &mut |b, _| {
                    assert!(b.bearing_deg.is_finite() && (0.0..=1.0).contains(&b.confidence), "{b:?}");
                    Ok(())
                },
                &mut |_, _| Ok(()),
            );
            if let Err(e) = r {
                assert!(e.to_string().contains("fz.wav"), "{e}");
            }
        }
        Err(e) => assert!(e.to_string().contains("fz.wav"), "{e}"),
    }
}

fn in_time_range(t: i64) -> bool {
    (pddf::iq::TIME_RANGE_US.0..=pddf::iq::TIME_RANGE_US.1).contains(&t)
}

fn check_bearings(bytes: &[u8]) {
    let p = Path::new("fz-bearings.csv");
    match read_bearings(p, bytes) {
        Ok((rows, w)) => {
            for r in rows {
                assert!(in_time_range(r.timestamp_us) && r.bearing_deg.is_finite(), "{r:?}");
                assert!((0.0..=1.0).contains(&r.confidence), "{r:?}");
                assert!(r.sigma_deg.is_none_or(|s| s.is_finite() && s > 0.0), "{r:?}");
            }
            for l in w.lines() {
                assert!(l.contains("fz-bearings.csv") || l.starts_with("…"), "{l}");
            }
        }
        Err(e) => assert!(e.to_string().contains("fz-bearings.csv"), "{e}"),
    }
}

fn check_track(name: &str, bytes: &[u8], parse: fn(&Path, &[u8]) -> pddf::Result<pddf::gps::Track>) {
    let p = Path::new(name);
    match parse(p, bytes).and_then(|t| t.finish(p)) {
        Ok(t) => {
            for f in &t.fixes {
                assert!(f.lat_deg.abs() <= 90.0 && f.lon_deg.abs() <= 180.0, "{f:?}");
                assert!(in_time_range(f.timestamp_us), "{f:?}");
                assert!(f.alt_m.is_none_or(f64::is_finite), "{f:?}");
            }
            assert!(t.headings.iter().all(|h| h.heading_deg.is_finite()));
            for l in t.warnings.lines() {
                assert!(l.contains(name) || l.starts_with("…"), "{l}");
            }
            // Poses from whatever was accepted: an error is fine, a panic or NaN is not.
            if let Ok(poses) = PoseTrack::new(&t, &TrackOptions::default(), name) {
                let (t0, t1) = t.span_us();
                for k in 0..=8 {
                    if let Some(pose) = poses.pose_at(t0 + (t1 - t0) / 8 * k) {
                        assert!(pose.east_m.is_finite() && pose.north_m.is_finite() && pose.heading_rad.is_finite());
                    }
                }
            }
        }
        Err(e) => assert!(e.to_string().contains(name), "{e}"),
    }
}

fn check_meta(bytes: &[u8]) {
    let p = Path::new("fz.sigmf-meta");
    match RecordingParams::from_sigmf_json(p, bytes) {
        Ok(params) => {
            if let Ok(rec) = params.resolve("fz.sigmf-data".into(), "fz.sigmf-meta") {
                assert!(rec.sample_rate_hz.is_finite() && rec.sample_rate_hz > 0.0);
                assert!(rec.array.validate().is_ok());
                assert!(rec.array.switch_offset_samples < rec.array.rotation_samples());
            }
        }
        Err(e) => assert!(e.to_string().contains("fz.sigmf-meta"), "{e}"),
    }
}

proptest! {
    #[test]
    fn bearings_csv_from_any_bytes(b in proptest::collection::vec(any::<u8>(), 0..400)) { check_bearings(&b) }
    #[test]
    fn bearings_csv_mutated(b in mutated(BEARINGS)) { check_bearings(&b) }

    #[test]
    fn doppler_wav_mutated(b in wav_mutated()) { check_wav(&b) }

    #[test]
    fn kraken_csv_mutated(b in mutated(KRAKEN)) {
        check_bearings(&b);
        check_track("fz-kraken.csv", &b, |p, bytes| pddf::bearing::kraken::track(p, &String::from_utf8_lossy(bytes)));
    }

    #[test]
    fn track_csv_from_any_bytes(b in proptest::collection::vec(any::<u8>(), 0..400)) {
        check_track("fz-track.csv", &b, pddf::gps::csv::parse)
    }
    #[test]
    fn track_csv_mutated(b in mutated(TRACK)) { check_track("fz-track.csv", &b, pddf::gps::csv::parse) }

    #[test]
    fn gpx_from_any_bytes(b in proptest::collection::vec(any::<u8>(), 0..400)) {
        check_track("fz.gpx", &b, pddf::gps::gpx::parse)
    }
    #[test]
    fn gpx_mutated(b in mutated(GPX)) { check_track("fz.gpx", &b, pddf::gps::gpx::parse) }

    #[test]
    fn nmea_from_any_bytes(b in proptest::collection::vec(any::<u8>(), 0..400)) {
        check_track("fz.nmea", &b, pddf::gps::nmea::parse)
    }
    #[test]
    fn nmea_mutated(b in mutated(NMEA)) { check_track("fz.nmea", &b, pddf::gps::nmea::parse) }

    #[test]
    fn heading_csv(b in prop_oneof![mutated(HEADINGS), mutated(ATTITUDES), proptest::collection::vec(any::<u8>(), 0..300)]) {
        let p = Path::new("fz-heading.csv");
        match pddf::gps::csv::parse_headings(p, &b) {
            Ok(pddf::gps::csv::Headings { headings: h, attitudes: a, warnings: w }) => {
                prop_assert!(a.iter().all(|x| x.q.0.iter().all(|v| v.is_finite())
                    && (x.q.0.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-9));
                prop_assert!(!h.is_empty());
                prop_assert!(h.iter().all(|x| x.heading_deg.is_finite() && in_time_range(x.timestamp_us)));
                prop_assert!(h.windows(2).all(|x| x[0].timestamp_us < x[1].timestamp_us));
                prop_assert!(w.lines().iter().all(|l| l.contains("fz-heading.csv") || l.starts_with('…')));
            }
            Err(e) => prop_assert!(e.to_string().contains("fz-heading.csv"), "{}", e),
        }
    }

    #[test]
    fn sigmf_meta_from_any_bytes(b in proptest::collection::vec(any::<u8>(), 0..400)) { check_meta(&b) }
    #[test]
    fn sigmf_meta_mutated(b in mutated(META)) { check_meta(&b) }

    #[test]
    fn calibration_toml(b in prop_oneof![mutated(CALIBRATION), proptest::collection::vec(any::<u8>(), 0..200)]) {
        let p = Path::new("fz-cal.toml");
        match Calibration::from_toml(p, &b) {
            Ok(c) => prop_assert!(c.bearing_offset_deg.is_finite()),
            Err(e) => prop_assert!(e.to_string().contains("fz-cal.toml"), "{}", e),
        }
    }
}

/// Hostile values for the metadata's numbers.
const VALUES: &[&str] = &[
    "1e308",
    "-1e308",
    "9.3e18",
    "9223372036854775808",
    "1e15",
    "1e9",
    "100000000",
    "1000000",
    "65536",
    "4096",
    "0",
    "-1",
    "1",
    "3",
    "4",
    "17",
    "1.5",
    "2e6",
    "20e6",
    "149.9",
    "150.1e6",
    "1e-300",
    "\"text\"",
    "null",
    "[]",
    "{}",
    "true",
];

/// SigMF metadata with some of its values replaced by hostile ones.
fn meta_values() -> impl Strategy<Value = Vec<u8>> {
    let keys = [
        "core:sample_rate",
        "pddf:antennas",
        "pddf:dwell_samples",
        "pddf:array_radius_m",
        "pddf:tag_frequency_hz",
        "pddf:switch_offset_samples",
        "core:frequency",
        "core:datetime",
        "core:datatype",
    ];
    proptest::collection::vec((0..keys.len(), 0..VALUES.len()), 1..4).prop_map(move |subs| {
        let mut v: serde_json::Value = serde_json::from_slice(META).unwrap();
        for (k, x) in subs {
            let val: serde_json::Value = serde_json::from_str(VALUES[x]).unwrap();
            let key = keys[k];
            if key.starts_with("core:frequency") || key == "core:datetime" {
                v["captures"][0][key] = val;
            } else {
                v["global"][key] = val;
            }
        }
        serde_json::to_vec(&v).unwrap()
    })
}

/// A recording whose metadata is mutated, then run through both estimators: whatever
/// metadata is accepted must give bearings in range, in bounded memory and time. Files
/// on disk, so fewer cases.
#[test]
fn mutated_recordings_run_or_fail_cleanly() {
    use proptest::test_runner::{Config, TestRunner};
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("fz.sigmf-data");
    // 40 ms of int8 noise with a tone.
    let n = 80_000usize;
    let bytes: Vec<u8> = (0..2 * n)
        .map(|i| {
            let ph = (i / 2) as f64 * 0.3;
            let v = if i % 2 == 0 { ph.cos() } else { ph.sin() } * 60.0 + ((i * 7919) % 13) as f64 - 6.0;
            (v as i8) as u8
        })
        .collect();
    std::fs::write(&data, &bytes).unwrap();
    let meta = dir.path().join("fz.sigmf-meta");
    let cases = std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(256u32) / 8;
    // A fixed seed: the share of readable recordings among the mutations is a property of
    // the draw, and this test must not depend on luck for it.
    let rng = proptest::test_runner::TestRng::deterministic_rng(proptest::test_runner::RngAlgorithm::ChaCha);
    let mut runner = TestRunner::new_with_rng(Config { cases: cases.max(8), ..Config::default() }, rng);
    let ran = std::cell::Cell::new(0usize);
    runner
        .run(&prop_oneof![1 => Just(META.to_vec()), 3 => meta_values(), 2 => mutated(META)], |m| {
            std::fs::write(&meta, &m).unwrap();
            let rec = match Recording::open(&meta, &RecordingParams::default()) {
                Ok(r) => r,
                Err(e) => {
                    if std::env::var("FUZZ_DEBUG").is_ok() {
                        eprintln!("{e}");
                    }
                    prop_assert!(e.to_string().contains("fz.sigmf-meta"), "{}", e);
                    return Ok(());
                }
            };
            let ests: Vec<Box<dyn BearingEstimator>> = [
                CoherentEstimator::new(&rec, &CoherentConfig::default())
                    .map(|e| Box::new(e) as Box<dyn BearingEstimator>),
                DopplerEstimator::new(&rec, &DopplerConfig::default())
                    .map(|e| Box::new(e) as Box<dyn BearingEstimator>),
            ]
            .into_iter()
            .filter_map(|e| e.ok())
            .collect();
            for mut est in ests {
                ran.set(ran.get() + 1);
                let mut src = FileSource::open(&rec).unwrap().with_chunk_samples(16384);
                let mut rows = Vec::new();
                let r = pddf::bearing::run_bearings(
                    &mut src,
                    &mut *est,
                    &Calibration::default(),
                    &mut |b| {
                        rows.push(*b);
                        Ok(())
                    },
                    &mut |s: &mut dyn IqSource, _| {
                        s.take_warnings();
                        Ok(())
                    },
                );
                prop_assert!(r.is_ok(), "{:?}", r);
                for b in rows {
                    prop_assert!(
                        (0.0..360.0).contains(&b.bearing_deg) && (0.0..=1.0).contains(&b.confidence),
                        "{:?}",
                        b
                    );
                }
            }
            Ok(())
        })
        .unwrap();
    // The mutations must leave many recordings readable, or the test tests nothing.
    assert!(ran.get() >= cases as usize / 16, "only {} estimator runs", ran.get());
}
