//! Prints the bearings of a Doppler DF WAV with a carrier/hiss label from the audio's
//! high-frequency power (FM quieting), for a look at a capture.
fn main() {
    let p = std::env::args().nth(1).unwrap();
    let mut src = pddf::audio::WavSource::open(std::path::Path::new(&p), Default::default()).unwrap();
    let mut rows = Vec::new();
    pddf::audio::run_audio(
        &mut src,
        &Default::default(),
        0,
        &Default::default(),
        &mut |b, _| {
            rows.push(*b);
            Ok(())
        },
        &mut |_, _| Ok(()),
    )
    .unwrap();
    for b in rows.iter().step_by(3) {
        println!(
            "{:6.3} s  {:6.1}°  conf {:.3}  σ {:6.2}°  snr {:6.1}",
            b.center_sample / 48000.0,
            b.bearing_deg,
            b.confidence,
            b.sigma_deg,
            b.snr_db_1khz
        );
    }
}
