//! One test for the streaming stages' contract ([`pddf::stage::Stage`]): a stage fed its
//! input in any chunking gives the same output as when fed it whole, and a stage reset
//! midway through a stream runs on as a new one (the same rows, at the same samples and
//! times; values equal to rounding, since a dot product split at a chunk's edge adds in
//! another order). Each stage is run on the same input cut
//! at random points (seeded), in pieces from one sample to many thousands, and compared
//! with the whole. The online localizer goes through the same check on a whole track;
//! its own test, with the track also arriving in pieces and rows out of order, is in
//! `localize::online`.

use pddf::audio::{NorthDetector, ToneConfig, ToneEstimator};
use pddf::bearing::{PulseDetector, PulseOptions};
use pddf::channelize::DwellIntegrator;
use pddf::doa::{
    BearingEstimate, BearingEstimator, CoherentConfig, CoherentEstimator, DopplerConfig, DopplerEstimator,
};
use pddf::dsp::FreqXlatingFirDecimator;
use pddf::iq::{IqChunk, IqData, IqSource, StreamClock};
use pddf::sim::{BearingSchedule, Pulse, RecordingGenerator, RecordingScenario};
use pddf::stage::Stage;
use rand::{RngExt, SeedableRng};

/// Cut points of `len` items: the whole, pieces of one, and random pieces (seeded).
fn chunkings(len: usize, seed: u64) -> Vec<Vec<usize>> {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut out = vec![vec![len]];
    for max in [7usize, 1000, 70_000] {
        let mut v = Vec::new();
        let mut left = len;
        while left > 0 {
            let k = rng.random_range(1..=max).min(left);
            v.push(k);
            left -= k;
        }
        out.push(v);
    }
    out
}

/// Equal to rounding.
trait Close {
    fn close(&self, o: &Self) -> bool;
}

fn near(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * (1.0 + a.abs().max(b.abs())) || (a.is_nan() && b.is_nan())
}

impl Close for BearingEstimate {
    fn close(&self, o: &Self) -> bool {
        // A bearing with little information (σ ~100°) amplifies the rounding: to a
        // thousandth of a degree and of confidence, as `tests/bearings.rs` holds them.
        self.timestamp_us == o.timestamp_us
            && self.center_sample == o.center_sample
            && pddf::angle::diff_deg(self.bearing_deg, o.bearing_deg).abs() < 1e-3
            && (self.confidence - o.confidence).abs() < 1e-3
            && (self.sigma_deg - o.sigma_deg).abs() < 1e-3 * (1.0 + self.sigma_deg)
            && (self.snr_db_1khz - o.snr_db_1khz).abs() < 1e-3
    }
}

impl Close for pddf::channelize::DwellSum {
    fn close(&self, o: &Self) -> bool {
        self.dwell == o.dwell
            && self.antenna == o.antenna
            && self.n1 == o.n1
            && self.n2 == o.n2
            && near(self.center, o.center)
            && (self.h1 - o.h1).norm() <= 1e-5 * (1.0 + self.h1.norm())
            && (self.h2 - o.h2).norm() <= 1e-5 * (1.0 + self.h2.norm())
    }
}

impl Close for num_complex::Complex32 {
    fn close(&self, o: &Self) -> bool {
        (self - o).norm() <= 1e-5 * (1.0 + self.norm())
    }
}

impl Close for f64 {
    fn close(&self, o: &Self) -> bool {
        near(*self, *o)
    }
}

impl Close for pddf::bearing::PulseRecord {
    fn close(&self, o: &Self) -> bool {
        self.start_us == o.start_us
            && self.end_us == o.end_us
            && self.bearings == o.bearings
            && near(self.bearing_deg, o.bearing_deg)
            && near(self.sigma_deg, o.sigma_deg)
    }
}

impl Close for pddf::localize::Estimate {
    fn close(&self, o: &Self) -> bool {
        // The filter is seeded and its windows do not depend on the chunking: exact.
        self == o
    }
}

/// The online localizer as a [`Stage`] over bearing rows, on a track already whole.
struct OnlineOnTrack<'a> {
    online: pddf::localize::online::Online,
    poses: &'a pddf::gps::PoseTrack,
}

impl Stage for OnlineOnTrack<'_> {
    type Input = [pddf::bearing::BearingRecord];
    type Output = pddf::localize::Estimate;
    fn process(&mut self, input: &Self::Input, out: &mut Vec<Self::Output>) {
        out.extend(self.online.push(input, self.poses));
    }
    fn finish(&mut self, out: &mut Vec<Self::Output>) {
        out.extend(self.online.finish(self.poses));
    }
    fn reset(&mut self) {
        self.online.reset();
    }
}

impl Close for pddf::audio::ToneRow {
    fn close(&self, o: &Self) -> bool {
        self.bearing.close(&o.bearing) && near(self.tone_level, o.tone_level)
    }
}

/// Runs `stage` on every chunking of `len` items and checks the outputs agree.
fn same_under_any_chunking<T: Close + std::fmt::Debug>(name: &str, len: usize, stage: impl Fn(&[usize]) -> Vec<T>) {
    let all = chunkings(len, len as u64);
    let whole = stage(&all[0]);
    assert!(!whole.is_empty(), "{name}: no output");
    for cuts in &all[1..] {
        let got = stage(cuts);
        assert_eq!(got.len(), whole.len(), "{name}: {} outputs against {}", got.len(), whole.len());
        for (i, (a, b)) in got.iter().zip(&whole).enumerate() {
            assert!(a.close(b), "{name}: output {i} differs: {a:?} against {b:?}");
        }
    }
}

/// The stage contract on one [`Stage`]: the same output under any chunking (`cut` gives
/// the input in pieces of the sizes asked), and after a `reset` midway through a stream,
/// the output of a new stage.
fn check_stage<S, O>(name: &str, len: usize, fresh: impl Fn() -> S, cut: impl Fn(&[usize]) -> Vec<O>)
where
    S: Stage,
    O: std::borrow::Borrow<S::Input>,
    S::Output: Close + std::fmt::Debug,
{
    let run = |s: &mut S, cuts: &[usize]| {
        let mut out = Vec::new();
        for p in &cut(cuts) {
            s.process(p.borrow(), &mut out);
        }
        s.finish(&mut out);
        out
    };
    same_under_any_chunking(name, len, |cuts| run(&mut fresh(), cuts));
    let whole = run(&mut fresh(), &[len]);
    let mut s = fresh();
    let mut scratch = Vec::new();
    s.process(cut(&[len / 2 + len / 7, len - len / 2 - len / 7])[0].borrow(), &mut scratch);
    s.reset();
    let again = run(&mut s, &[len]);
    assert_eq!(again.len(), whole.len(), "{name}: after reset, {} outputs against {}", again.len(), whole.len());
    for (i, (a, b)) in again.iter().zip(&whole).enumerate() {
        assert!(a.close(b), "{name}: after reset, output {i} differs: {a:?} against {b:?}");
    }
}

/// `v` cut into pieces of `cuts` items.
fn slices<'a, T>(v: &'a [T], cuts: &[usize]) -> Vec<&'a [T]> {
    let mut i = 0;
    cuts.iter()
        .map(|&k| {
            i += k;
            &v[i - k..i]
        })
        .collect()
}

/// A recording's samples in memory.
fn samples(sc: &RecordingScenario) -> IqChunk {
    let mut g = RecordingGenerator::new(sc).unwrap();
    let mut data = IqData::new(sc.datatype);
    g.fill(&mut data, sc.total_samples() as usize);
    IqChunk { first_sample: 0, clock: g.clock(), data, flagged: vec![] }
}

/// `whole` cut into pieces of `cuts` samples.
fn pieces(whole: &IqChunk, cuts: &[usize]) -> Vec<IqChunk> {
    let mut rest = whole.clone();
    cuts.iter()
        .map(|&k| {
            let (a, b) = rest.split(k);
            rest = b;
            a
        })
        .collect()
}

#[test]
fn every_streaming_stage_is_blind_to_chunking() {
    let sc = RecordingScenario {
        duration_s: 0.2,
        snr_db_1khz: 20.0,
        bearing: BearingSchedule::Sweep { start_deg: 30.0, rate_deg_s: 60.0 },
        pulse: Some(Pulse { width_s: 0.02, period_s: 0.1, first_s: 0.01 }),
        impairments: pddf::sim::Impairments::hackrf(),
        switch_offset_samples: 321,
        ..Default::default()
    };
    let x = samples(&sc);
    let rec = sc.recording("mem".into());
    let n = x.len();
    // The estimators.
    let estimate = |est: &mut dyn BearingEstimator, cuts: &[usize]| {
        let mut out = Vec::new();
        for c in pieces(&x, cuts) {
            est.process(&c, &mut out);
        }
        est.finish(&mut out);
        out
    };
    same_under_any_chunking("coherent", n, |cuts| {
        estimate(&mut CoherentEstimator::new(&rec, &CoherentConfig::default()).unwrap(), cuts)
    });
    same_under_any_chunking("doppler", n, |cuts| {
        let cfg = DopplerConfig { threaded: false, ..Default::default() };
        estimate(&mut DopplerEstimator::new(&rec, &cfg).unwrap(), cuts)
    });
    // The channelizers and the pulse detector, through the one stage contract.
    check_stage(
        "dwell integrator",
        n,
        || DwellIntegrator::new(&rec.array, rec.sample_rate_hz, rec.tag_offset_hz(), 2).unwrap(),
        |cuts| pieces(&x, cuts),
    );
    let h: Vec<f32> = (0..64).map(|j| 1.0 - (j as f32 - 31.5).abs() / 32.0).collect();
    check_stage(
        "FIR decimator",
        n,
        || FreqXlatingFirDecimator::new(&h, 16, rec.tag_offset_hz() / rec.sample_rate_hz).unwrap().with_dc_removal(256),
        |cuts| pieces(&x, cuts),
    );
    // The pulse detector, on the coherent rows in any grouping.
    let rows: Vec<BearingEstimate> =
        estimate(&mut CoherentEstimator::new(&rec, &CoherentConfig::default()).unwrap(), &[n]);
    check_stage(
        "pulse detector",
        rows.len(),
        || PulseDetector::new(PulseOptions::default()),
        |cuts| slices(&rows, cuts),
    );
}

#[test]
fn the_doppler_audio_stages_are_blind_to_chunking() {
    // A rotation tone and north pulses, as a unit records them.
    let fs = 48_000.0;
    let p = fs / 1602.0;
    let n = 48_000;
    let north: Vec<f32> = (0..n).map(|i| if (i as f64 % p) < 1.0 { 0.8 } else { -0.1 }).collect();
    let audio: Vec<f32> = (0..n).map(|i| (0.2 * (std::f64::consts::TAU * i as f64 / p - 1.0).cos()) as f32).collect();
    check_stage("north detector", n, || NorthDetector::new(fs), |cuts| slices(&north, cuts));
    same_under_any_chunking("tone estimator", n, |cuts| {
        let mut d = NorthDetector::new(fs);
        let mut t = ToneEstimator::new(ToneConfig::default(), StreamClock { start_us: 0, sample_rate_hz: fs });
        let (mut ticks, mut out, mut i) = (Vec::new(), Vec::new(), 0);
        for &k in cuts {
            ticks.clear();
            d.process(&north[i..i + k], &mut ticks);
            t.process(&audio[i..i + k], &ticks, &mut out);
            i += k;
        }
        out
    });
}

#[test]
fn the_online_localizer_is_blind_to_chunking() {
    use pddf::gps::{PoseTrack, TrackOptions};
    use pddf::localize::locate::LocateConfig;
    use pddf::localize::online::Online;
    let s = pddf::sim::survey::SurveyScenario { duration_s: 30.0, seed: 5, ..Default::default() };
    let sv = pddf::sim::survey::simulate_survey(&s);
    let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
    let cfg = LocateConfig { particles: 1000, seed: 5, ..Default::default() };
    check_stage(
        "online localizer",
        sv.bearings.len(),
        || OnlineOnTrack { online: Online::new(&cfg), poses: &poses },
        |cuts| slices(&sv.bearings, cuts),
    );
}
