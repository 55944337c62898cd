//! The demo's anechoic chamber: SigMF written, read back with both estimators, histogram.

use super::DemoArgs;
use crate::cmd::bearings::{BearingsArgs, Method, PipelineArgs, run_source};
use crate::outfile::write_with;
use crate::plot;
use anyhow::{Context, Result};
use pddf::angle::diff_deg;
use pddf::bearing::{BearingRecord, Calibration, read_bearings};
use pddf::iq::{FileSource, IqSource, Recording, RecordingParams};
use pddf::sim::paper;
use std::path::Path;

/// Runs `pddf bearings`' own pipeline (`run_source`) on a source into `csv`, then reads
/// the rows back for the demo's statistics and plots.
pub(super) fn bearings_to_csv(
    rec: &Recording,
    src: &mut dyn IqSource,
    method: Method,
    csv: &Path,
) -> Result<Vec<BearingRecord>> {
    let args = BearingsArgs {
        recording: rec.data_path.clone(),
        pipe: PipelineArgs {
            output: Some(csv.to_path_buf()),
            method,
            calibration: None,
            rate: Some(330.0),
            integration: None,
            guard: None,
            pulses: None,
            kn5r: None,
            track_carrier: false,
        },
        chunk: 1 << 16,
        audio_channel: crate::cmd::bearings::AudioChannelArg::Left,
        rec: Default::default(),
    };
    run_source(&args, &Calibration::default(), rec, src, None)?;
    let f = std::fs::File::open(csv).with_context(|| format!("reading back {}", csv.display()))?;
    Ok(read_bearings(csv, std::io::BufReader::new(f))?.0)
}

/// The anechoic-chamber test: SigMF written, read back with both estimators, histogram.
pub(super) fn chamber(a: &DemoArgs) -> Result<()> {
    let sc = paper::chamber_scenario(a.quick);
    eprintln!("pddf demo: anechoic chamber — 2.4 GHz source, 4 antennas on a 3 cm circle, array turned 180° halfway");
    let base = a.out.join("chamber");
    let meta = crate::cmd::simulate::write_recording(&sc, &base, true)?;
    let rec = Recording::open(&meta, &RecordingParams::default())?;
    let mut rows = Vec::new();
    let mut hist = Vec::new();
    println!(
        "Anechoic chamber (paper: peaks near 50° and 220°, in its own uncalibrated frame; here the truth is 175° then 355°)"
    );
    println!(
        "{:<9} {:>8} {:>8} {:>8} {:>10} {:>10} {:>10}",
        "method", "bearings", "peak 1", "peak 2", "apart", "rms err", "median err"
    );
    for (method, name) in [(Method::Coherent, "coherent"), (Method::Doppler, "doppler")] {
        let csv = a.out.join(format!("chamber-{name}.csv"));
        let mut src = FileSource::open(&rec)?;
        let all = bearings_to_csv(&rec, &mut src, method, &csv)?;
        // Leave out the turn itself (±50 ms).
        let flip = sc.duration_s / 2.0;
        let errs: Vec<f64> = all
            .iter()
            .map(|b| ((b.timestamp_us - sc.start_us) as f64 * 1e-6, b.bearing_deg))
            .filter(|(t, _)| (t - flip).abs() > 0.05)
            .map(|(t, deg)| diff_deg(deg, sc.bearing.bearing_at(t)))
            .collect();
        let st = pddf::sim::eval::ErrorStats::of_errors(errs);
        let (rms, med) = (st.rms_deg, st.median_abs_deg);
        let b: Vec<f64> = all.iter().map(|b| b.bearing_deg).collect();
        let (p1, p2) = paper::two_peaks(&b);
        let sep = diff_deg(p1, p2).abs();
        println!("{name:<9} {:>8} {p1:>7.1}° {p2:>7.1}° {sep:>9.1}° {rms:>9.2}° {med:>9.2}°", all.len());
        rows.push(format!("{name},{},{p1:.1},{p2:.1},{sep:.1},{rms:.3},{med:.3}", all.len()));
        hist.push((name, b));
    }
    write_with(&a.out.join("chamber-summary.csv"), &|w| {
        writeln!(w, "method,bearings,peak1_deg,peak2_deg,peak_separation_deg,rms_error_deg,median_abs_error_deg")?;
        for r in &rows {
            writeln!(w, "{r}")?;
        }
        Ok(())
    })?;
    let series: Vec<(&str, Vec<(f64, f64)>)> = hist
        .iter()
        .map(|(name, b)| {
            let h = paper::histogram_5deg(b);
            (*name, (0..72).map(|i| (i as f64 * 5.0, h[i] as f64)).collect())
        })
        .collect();
    plot::draw_histogram(
        &a.out.join("chamber-histogram.png"),
        "anechoic chamber: bearings before and after the 180° turn",
        "bearing, degrees",
        5.0,
        &series,
    )?;
    Ok(())
}
