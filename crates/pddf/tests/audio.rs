//! Classic Doppler DF audio: the real capture in `tests/data` (a Yaesu FT-70D heard by a
//! Doppler unit: transmissions with receiver hiss between them), and audio made here by
//! a generator of its own (not pddf's simulator) with known bearings, other rotation
//! rates, sample rates and north pulse shapes.

use pddf::audio::{AudioChannel, ToneConfig, WavSource, run_audio};
use pddf::bearing::Calibration;
use pddf::doa::BearingEstimate;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

fn bearings(path: &Path, channel: AudioChannel, cfg: &ToneConfig) -> (Vec<BearingEstimate>, f64) {
    let mut src = WavSource::open(path, channel).unwrap();
    let fs = src.sample_rate_hz;
    let mut rows = Vec::new();
    run_audio(
        &mut src,
        cfg,
        0,
        &Calibration::default(),
        &mut |b, _| {
            rows.push(*b);
            Ok(())
        },
        &mut |_, _| Ok(()),
    )
    .unwrap();
    (rows, fs)
}

fn ang(a: f64, b: f64) -> f64 {
    (a - b + 540.0).rem_euclid(360.0) - 180.0
}

/// The real capture. Carrier or hiss is told apart independently of the bearings, by the
/// FM receiver's quieting: with a carrier the audio is an order of magnitude quieter
/// than the open squelch's hiss (RMS under 0.12 against about 0.2 here; windows between
/// the two are left out). On the carrier, ≥ 90 % of rows are confident, and once an over
/// has settled ≥ 90 % lie within 5° of its median; on hiss, ≥ 95 % read below 0.5.
#[test]
fn the_real_capture_reads_steady_on_carrier_and_low_on_hiss() {
    let path = data("doppler-test-2023-04-10-ft-70d.wav");
    let (rows, fs) = bearings(&path, AudioChannel::Left, &ToneConfig::default());
    let mut r = hound::WavReader::open(&path).unwrap();
    let left: Vec<f64> = r.samples::<i32>().step_by(2).map(|v| v.unwrap() as f64 / 32768.0).collect();
    let rms = |b: &BearingEstimate| {
        let (c, h) = (b.center_sample as usize, (0.02 * fs) as usize);
        let w = &left[c.saturating_sub(h)..(c + h).min(left.len())];
        (w.iter().map(|v| v * v).sum::<f64>() / w.len() as f64).sqrt()
    };
    let carrier: Vec<&BearingEstimate> = rows.iter().filter(|b| rms(b) < 0.12).collect();
    let hiss: Vec<&BearingEstimate> = rows.iter().filter(|b| rms(b) > 0.15).collect();
    assert!(carrier.len() > 50 && hiss.len() > 150, "{} carrier rows, {} hiss rows", carrier.len(), hiss.len());
    let confident = carrier.iter().filter(|b| b.confidence >= 0.5).count();
    let low = hiss.iter().filter(|b| b.confidence < 0.5).count();
    // Steady: each over (a run of carrier rows) after its first 0.8 s, where both overs
    // of this capture swing by 30–40° as the handheld keys up, against the over's median.
    let good: Vec<&BearingEstimate> = carrier.iter().copied().filter(|b| b.confidence >= 0.5).collect();
    let mut overs: Vec<Vec<&BearingEstimate>> = Vec::new();
    for b in &carrier {
        match overs.last_mut() {
            Some(o) if b.center_sample - o.last().unwrap().center_sample < 0.1 * fs => o.push(b),
            _ => overs.push(vec![b]),
        }
    }
    let (mut settled_rows, mut steady) = (0, 0);
    for o in overs.iter().filter(|o| o.len() > 20) {
        let t0 = o[0].center_sample;
        let v: Vec<f64> = o
            .iter()
            .filter(|b| b.confidence >= 0.5 && b.center_sample - t0 > 0.8 * fs)
            .map(|b| b.bearing_deg)
            .collect();
        let mut d: Vec<f64> = v.iter().map(|b| ang(*b, v[0])).collect();
        d.sort_by(f64::total_cmp);
        let med = v[0] + d[d.len() / 2];
        settled_rows += v.len();
        steady += v.iter().filter(|b| ang(**b, med).abs() <= 5.0).count();
        eprintln!("over at {:.2} s: {} settled rows, median {:.1}°", t0 / fs, v.len(), med.rem_euclid(360.0));
    }
    eprintln!(
        "carrier: {confident} of {} confident; settled: {steady} of {settled_rows} within 5° of their over's median; \
         hiss: {low} of {} below 0.5",
        carrier.len(),
        hiss.len()
    );
    assert!(confident * 10 >= carrier.len() * 9, "{confident} of {} carrier rows confident", carrier.len());
    assert!(settled_rows > 30 && steady * 10 >= settled_rows * 9, "{steady} of {settled_rows} steady");
    assert!(low * 20 >= hiss.len() * 19, "{low} of {} hiss rows low", hiss.len());
    // The two overs point the same way (the handheld did not move far): ~285°.
    let settled: Vec<f64> =
        good.iter().filter(|b| (4.0..5.0).contains(&(b.center_sample / fs))).map(|b| b.bearing_deg).collect();
    let later: Vec<f64> =
        good.iter().filter(|b| (8.4..9.3).contains(&(b.center_sample / fs))).map(|b| b.bearing_deg).collect();
    let m = |v: &[f64]| v.iter().map(|b| ang(*b, v[0])).sum::<f64>() / v.len() as f64 + v[0];
    assert!(ang(m(&settled), m(&later)).abs() < 8.0, "{} vs {}", m(&settled), m(&later));
}

/// Writes a stereo 16-bit WAV of a Doppler unit's audio made here: a rotation tone whose
/// phase after each north pulse is the bearing (plus the receiver's fixed audio delay),
/// white noise at `snr_db` in 1 kHz, and a north pulse (a one-sample spike through a
/// two-pole smoothing, AC-coupled) on the other channel.
#[allow(clippy::too_many_arguments)]
fn write_unit(
    path: &Path,
    fs: u32,
    fr: f64,
    bearing: &dyn Fn(f64) -> f64,
    snr_db: f64,
    secs: f64,
    audio_right: bool,
    seed: u64,
) {
    let spec =
        hound::WavSpec { channels: 2, sample_rate: fs, bits_per_sample: 16, sample_format: hound::SampleFormat::Int };
    let mut w = hound::WavWriter::create(path, spec).unwrap();
    let fs = fs as f64;
    let amp = 0.1;
    // Tone power a²/2 against noise σ² spread over fs/2: SNR in 1 kHz = (a²/2)/(σ²·1000/(fs/2)).
    let sigma = ((amp * amp / 2.0) / (10f64.powf(snr_db / 10.0) * 2000.0 / fs)).sqrt();
    let mut rng = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut gauss = move || {
        let mut s = 0.0;
        for _ in 0..12 {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            s += (rng >> 11) as f64 / (1u64 << 53) as f64;
        }
        s - 6.0
    };
    let (mut y1, mut y2, mut hp, mut last_in) = (0.0, 0.0, 0.0, 0.0);
    let period = fs / fr;
    let mut next_pulse = 0.37 * period;
    for n in 0..(secs * fs) as usize {
        let t = n as f64 / fs;
        let phase = std::f64::consts::TAU * fr * t;
        let delay = 0.6; // the receiver's audio path, radians: a north offset
        let audio =
            amp * (phase - std::f64::consts::TAU * 0.37 - bearing(t).to_radians() - delay).cos() + sigma * gauss();
        let spike = if (n as f64) >= next_pulse {
            next_pulse += period;
            1.0
        } else {
            0.0
        };
        y1 = 0.5 * y1 + 0.5 * spike;
        y2 = 0.5 * y2 + 0.5 * y1;
        hp = 0.995 * (hp + y2 - last_in);
        last_in = y2;
        let north = 0.8 * hp - 0.05;
        let (l, r) = if audio_right { (north, audio) } else { (audio, north) };
        w.write_sample((l.clamp(-1.0, 1.0) * 32767.0) as i16).unwrap();
        w.write_sample((r.clamp(-1.0, 1.0) * 32767.0) as i16).unwrap();
    }
    w.finalize().unwrap();
}

/// Units pddf has never seen: 44.1 and 48 kHz, rotation at 500, 1000 and 1602 Hz, the
/// audio on either channel, the bearing stepping or turning, at 20 dB in 1 kHz. Once the
/// north offset is taken out (the median error, as a calibration would), ≥ 90 % of the
/// confident rows lie within 10° and ≥ 90 % of rows are confident.
#[test]
fn audio_made_elsewhere_reads_its_bearings() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(u32, f64, bool); 4] =
        [(48_000, 1602.0, false), (44_100, 1000.0, true), (48_000, 500.0, false), (44_100, 1602.0, false)];
    for (i, &(fs, fr, right)) in cases.iter().enumerate() {
        let turn =
            |t: f64| if i % 2 == 0 { 40.0 + 30.0 * t } else { [10.0, 120.0, 250.0, 300.0][(t / 2.0) as usize % 4] };
        let path = dir.path().join(format!("unit{i}.wav"));
        write_unit(&path, fs, fr, &turn, 20.0, 8.0, right, i as u64 + 1);
        let channel = if right { AudioChannel::Right } else { AudioChannel::Left };
        let (rows, fsr) = bearings(&path, channel, &ToneConfig::default());
        assert!(rows.len() > 150, "case {i}: {} rows", rows.len());
        // Away from the steps (a window across one averages the two bearings).
        let ok: Vec<&BearingEstimate> = rows
            .iter()
            .filter(|b| {
                let t = b.center_sample / fsr;
                i % 2 == 0 || (t % 2.0 > 0.05 && t % 2.0 < 1.95)
            })
            .collect();
        let conf: Vec<&&BearingEstimate> = ok.iter().filter(|b| b.confidence >= 0.5).collect();
        let mut err: Vec<f64> = conf.iter().map(|b| ang(b.bearing_deg, turn(b.center_sample / fsr))).collect();
        let mut sorted = err.clone();
        sorted.sort_by(f64::total_cmp);
        let offset = sorted[sorted.len() / 2];
        err.iter_mut().for_each(|e| *e = ang(*e, offset));
        let within = err.iter().filter(|e| e.abs() <= 10.0).count();
        eprintln!(
            "case {i} ({fs} Hz, f_r {fr} Hz): {} of {} confident, {within} within 10°, north offset {offset:.1}°",
            conf.len(),
            ok.len()
        );
        assert!(conf.len() * 10 >= ok.len() * 9, "case {i}: {} of {} confident", conf.len(), ok.len());
        assert!(within * 10 >= conf.len() * 9, "case {i}: {within} of {} within 10°", conf.len());
    }
}

/// A WAV whose header does not say its data's size (0, as a recorder stopped before it
/// wrote it leaves it; 0xFFFFFFFF, as one that streams to a pipe writes) is read to the
/// end of the file, with a note, and gives the bearings of the whole file.
#[test]
fn a_wav_header_without_its_size_is_read_to_the_end() {
    let real = data("doppler-test-2023-04-10-ft-70d.wav");
    let bytes = std::fs::read(&real).unwrap();
    let at = bytes.windows(4).position(|w| w == b"data").expect("a data chunk") + 4;
    let (want, _) = bearings(&real, AudioChannel::Left, &ToneConfig::default());
    let frames = WavSource::open(&real, AudioChannel::Left).unwrap().frames;
    assert!(WavSource::open(&real, AudioChannel::Left).unwrap().note.is_none());
    let dir = tempfile::tempdir().unwrap();
    for size in [0u32, u32::MAX] {
        let mut b = bytes.clone();
        b[at..at + 4].copy_from_slice(&size.to_le_bytes());
        let p = dir.path().join(format!("size-{size}.wav"));
        std::fs::write(&p, &b).unwrap();
        let src = WavSource::open(&p, AudioChannel::Left).unwrap();
        assert_eq!(src.frames, frames, "size {size}");
        assert!(src.note.as_deref().is_some_and(|n| n.contains("read to its end")), "{:?}", src.note);
        let (got, _) = bearings(&p, AudioChannel::Left, &ToneConfig::default());
        assert_eq!(got.len(), want.len(), "size {size}");
    }
}
