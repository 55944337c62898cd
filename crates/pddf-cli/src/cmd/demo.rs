//! `pddf demo`: the paper's experiments, simulated end to end at the IQ level.
//!
//! For now the anechoic-chamber test (section IV-A): a 2.4 GHz source, a 4-antenna array
//! of 3 cm radius with antenna 2 facing the source, rotated 180° halfway. The recording
//! is written as SigMF, then read back through `pddf bearings`' own pipeline with both
//! estimators; the histogram peaks and the error against truth are printed.

use super::bearings::{Method, estimator};
use anyhow::{Context, Result};
use clap::Args;
use pddf::angle::{diff_deg, wrap_360};
use pddf::bearing::{BearingWriter, Calibration, run_bearings};
use pddf::doa::BearingEstimate;
use pddf::iq::{FileSource, Recording, RecordingParams};
use pddf::sim::{BearingSchedule, Impairments, RecordingScenario};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Options of `pddf demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder (reused; nothing of yours in it is deleted).
    #[arg(long, default_value = "pddf-demo")]
    pub out: PathBuf,
    /// Shorter runs (for tests).
    #[arg(long)]
    pub quick: bool,
}

/// The chamber scenario.
pub fn chamber_scenario(quick: bool) -> RecordingScenario {
    let duration = if quick { 1.0 } else { 4.0 };
    RecordingScenario {
        sample_rate_hz: 2e6,
        center_freq_hz: 2.4e9 - 150e3,
        tag_freq_hz: 2.4e9,
        antennas: 4,
        dwell_samples: 1515,
        radius_m: Some(0.03),
        duration_s: duration,
        snr_db_1khz: 30.0,
        seed: 2020,
        // Antenna 2 (at 180°) roughly facing the source, then the array turned ~180°.
        bearing: BearingSchedule::Flip { start_deg: 175.0, by_deg: 180.0, at_s: duration / 2.0 },
        impairments: Impairments::hackrf(),
        ..Default::default()
    }
}

/// The two highest peaks of a 5° histogram at least 90° apart, degrees (bin centres).
pub fn two_peaks(bearings: &[f64]) -> (f64, f64) {
    let mut h = [0usize; 72];
    for &b in bearings {
        h[(wrap_360(b) / 5.0) as usize % 72] += 1;
    }
    let first = (0..72).max_by_key(|&i| h[i]).unwrap_or(0);
    let second = (0..72)
        .filter(|&i| diff_deg(i as f64 * 5.0, first as f64 * 5.0).abs() >= 90.0)
        .max_by_key(|&i| h[i])
        .unwrap_or(0);
    (first as f64 * 5.0 + 2.5, second as f64 * 5.0 + 2.5)
}

fn run_method(rec: &Recording, method: Method, csv: &Path) -> Result<Vec<BearingEstimate>> {
    let mut est = estimator(rec, method, 330.0, None, None)?;
    let mut src = FileSource::open(rec)?;
    let f = std::fs::File::create(csv).with_context(|| format!("cannot create {}", csv.display()))?;
    let mut w = BearingWriter::new(std::io::BufWriter::new(f))?;
    let mut all = Vec::new();
    run_bearings(
        &mut src,
        est.as_mut(),
        &Calibration::default(),
        &mut |b| {
            all.push(*b);
            w.write(b)
        },
        &mut |_, _| Ok(()),
    )?;
    w.flush()?;
    Ok(all)
}

/// Runs the demo.
pub fn run(a: DemoArgs) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create the output folder {}", a.out.display()))?;
    let sc = chamber_scenario(a.quick);
    eprintln!("pddf demo: anechoic chamber — 2.4 GHz source, 4 antennas on a 3 cm circle, array turned 180° halfway");
    let base = a.out.join("chamber");
    let meta = super::simulate::write_recording(&sc, &base, true)?;
    let rec = Recording::open(&meta, &RecordingParams::default())?;
    let mut summary = std::fs::File::create(a.out.join("chamber-summary.csv"))?;
    writeln!(summary, "method,bearings,peak1_deg,peak2_deg,peak_separation_deg,rms_error_deg,median_abs_error_deg")?;
    println!(
        "Anechoic chamber (paper: peaks near 50° and 220°, in its own uncalibrated frame; here the truth is 175° then 355°)"
    );
    println!(
        "{:<9} {:>8} {:>8} {:>8} {:>10} {:>10} {:>10}",
        "method", "bearings", "peak 1", "peak 2", "apart", "rms err", "median err"
    );
    for (method, name) in [(Method::Coherent, "coherent"), (Method::Doppler, "doppler")] {
        let csv = a.out.join(format!("chamber-{name}.csv"));
        let all = run_method(&rec, method, &csv)?;
        // Leave out the turn itself (±50 ms).
        let flip = sc.duration_s / 2.0;
        let errs: Vec<f64> = all
            .iter()
            .filter(|b| (b.center_sample / sc.sample_rate_hz - flip).abs() > 0.05)
            .map(|b| diff_deg(b.bearing_deg, sc.bearing.bearing_at(b.center_sample / sc.sample_rate_hz)))
            .collect();
        let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len().max(1) as f64).sqrt();
        let mut abs: Vec<f64> = errs.iter().map(|e| e.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let med = abs.get(abs.len() / 2).copied().unwrap_or(f64::NAN);
        let (p1, p2) = two_peaks(&all.iter().map(|b| b.bearing_deg).collect::<Vec<_>>());
        let sep = diff_deg(p1, p2).abs();
        println!("{name:<9} {:>8} {p1:>7.1}° {p2:>7.1}° {sep:>9.1}° {rms:>9.2}° {med:>9.2}°", all.len());
        writeln!(summary, "{name},{},{p1:.1},{p2:.1},{sep:.1},{rms:.3},{med:.3}", all.len())?;
        eprintln!("pddf demo: wrote {}", csv.display());
    }
    eprintln!("pddf demo: results in {} (the localizer experiments come with the localizer)", a.out.display());
    Ok(())
}
