//! The demo's outdoor data sets: survey, IQ through the bearing pipeline, track and
//! truth CSVs, the bearing plots.

use super::DemoArgs;
use super::chamber::bearings_to_csv;
use crate::cmd::bearings::Method;
use crate::cmd::survey::{write_track, write_truth};
use crate::plot;
use anyhow::Result;
use pddf::angle::{diff_deg, wrap_360};
use pddf::bearing::BearingRecord;
use pddf::iq::{FileSource, Recording, RecordingParams};
use pddf::sim::RecordingGenerator;
use pddf::sim::paper::FieldSet;
use pddf::sim::survey::{Survey, simulate_survey};
use std::path::PathBuf;

/// A data set: survey, IQ through the bearing pipeline, track and truth CSVs, plots.
/// Returns the centre of the path (latitude, longitude), where the starting grids are laid.
pub(super) fn field_bearings(a: &DemoArgs, set: &FieldSet) -> Result<(f64, f64)> {
    eprintln!("pddf demo: {}", set.title);
    let sv: Survey = simulate_survey(&set.survey);
    write_track(&sv, &a.out.join(format!("{}.track.csv", set.key)))?;
    write_truth(&sv, &a.out.join(format!("{}.truth.csv", set.key)))?;
    let sc = sv.recording_scenario(&set.survey, &set.radio);
    let csv = a.out.join(format!("{}-bearings.csv", set.key));
    let all = if a.save_iq {
        // (Its own base name: the recording's bearing truth must not replace the survey's.)
        let meta = crate::cmd::simulate::write_recording(&sc, &a.out.join(format!("{}-iq", set.key)), true)?;
        let rec = Recording::open(&meta, &RecordingParams::default())?;
        let mut src = FileSource::open(&rec)?;
        bearings_to_csv(&rec, &mut src, Method::Coherent, &csv)?
    } else {
        let rec = sc.recording(PathBuf::from("(simulated stream)"));
        let mut src = RecordingGenerator::new(&sc)?;
        bearings_to_csv(&rec, &mut src, Method::Coherent, &csv)?
    };
    // How good the bearings are while the transmitter is on (against the arrival bearing,
    // so the cart's flex and ripple, which the localizer must absorb, are not counted).
    let t0 = sc.start_us;
    let on: Vec<f64> = all
        .iter()
        .filter(|b| sc.tag_on((b.timestamp_us - t0) as f64 * 1e-6) && b.confidence >= 0.5)
        .map(|b| diff_deg(b.bearing_deg, sc.bearing.bearing_at((b.timestamp_us - t0) as f64 * 1e-6)))
        .collect();
    let off_low = all
        .iter()
        .filter(|b| !sc.tag_on((b.timestamp_us - t0) as f64 * 1e-6))
        .map(|b| (b.confidence < 0.5) as usize as f64)
        .collect::<Vec<_>>();
    let rms = (on.iter().map(|e| e * e).sum::<f64>() / on.len().max(1) as f64).sqrt();
    eprintln!(
        "pddf demo: data set {}: {} bearings ({:.0}/s); signal on: {} confident, RMS {:.1}°{}",
        set.name,
        all.len(),
        all.len() as f64 / set.survey.duration_s,
        on.len(),
        rms,
        if off_low.is_empty() {
            String::new()
        } else {
            format!(
                "; transmitter off: {:.0} % of rows below confidence 0.5",
                100.0 * off_low.iter().sum::<f64>() / off_low.len() as f64
            )
        }
    );
    // The paper's figures 6–9: bearing against time at the full rate and at 1 Hz.
    let secs = |b: &BearingRecord| (b.timestamp_us - t0) as f64 * 1e-6;
    let conf: Vec<(f64, f64)> = all.iter().filter(|b| b.confidence >= 0.5).map(|b| (secs(b), b.bearing_deg)).collect();
    let low: Vec<(f64, f64)> = all.iter().filter(|b| b.confidence < 0.5).map(|b| (secs(b), b.bearing_deg)).collect();
    let truth: Vec<(f64, f64)> =
        sv.truth.iter().map(|t| ((t.timestamp_us - t0) as f64 * 1e-6, wrap_360(t.bearing_deg))).collect();
    plot::draw_lines(
        &a.out.join(format!("{}-bearings-full.png", set.key)),
        &format!("data set {}: bearing at the full rate ({:.0} per second)", set.name, 330.0),
        "time, s",
        "bearing, degrees",
        &[("confidence ≥ 0.5", conf), ("confidence < 0.5", low), ("truth", truth.clone())],
        plot::Style { points: true, log_y: false },
    )?;
    let one_hz: Vec<(f64, f64)> =
        pddf::bearing::first_each_second(&all, |_| true).map(|b| (secs(b), b.bearing_deg)).collect();
    plot::draw_lines(
        &a.out.join(format!("{}-bearings-1hz.png", set.key)),
        &format!("data set {}: bearing down-sampled to 1 Hz, as the paper fused it", set.name),
        "time, s",
        "bearing, degrees",
        &[("1 Hz", one_hz), ("truth", truth)],
        plot::Style { points: true, log_y: false },
    )?;
    let f = &sv.track.fixes;
    let mid = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
        (lo + hi) / 2.0
    };
    // To the 7 decimals `commands.txt` shows, so its command lines give the same runs.
    let round7 = |v: f64| format!("{v:.7}").parse::<f64>().unwrap_or(v);
    Ok((round7(mid(&mut f.iter().map(|x| x.lat_deg))), round7(mid(&mut f.iter().map(|x| x.lon_deg)))))
}
