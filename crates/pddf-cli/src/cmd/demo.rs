//! `pddf demo`: the paper's experiments (section IV), simulated end to end at the IQ level.
//!
//! 1. The anechoic chamber: a 2.4 GHz source, a 4-antenna array of 3 cm radius with
//!    antenna 2 facing the source, rotated 180° halfway. The recording is written as SigMF
//!    and read back through `pddf bearings`' pipeline with both estimators.
//! 2. Data set 1: a cart pulled at walking speed along a straight path, a 150 MHz tag about
//!    90 m from the path, the transmitter off for the middle third, cart vibration and array flex.
//! 3. Data set 2: the cart circling the tag.
//!
//! For the two data sets the survey simulator gives the platform's path, the GPS track and
//! the bearing the wave arrives from at every instant; the IQ of the switched array is
//! generated from that and streamed through the same bearing pipeline as a file (with
//! `--save-iq` it is written as SigMF too). The bearings CSV and the track CSV are then
//! located by `pddf locate`'s own run ([`execute`]) on library jobs, our default and the
//! paper's preset, on a 200 m and a 2 km grid, as in Table I; `commands.txt` holds the
//! command lines that do the same. The scenarios are the simulator's ([`paper`]).

use super::bearings::{BearingsArgs, Method, PipelineArgs, run_source};
use super::locate::{FormatArg, Located, Outputs, execute};
use super::survey::{write_track, write_truth};
use crate::outfile::write_with;
use crate::plot;
use anyhow::{Context, Result};
use clap::Args;
use pddf::angle::{diff_deg, wrap_360};
use pddf::bearing::{BearingRecord, Calibration, read_bearings};
use pddf::gps::TrackOptions;
use pddf::gps::pose::HeadingMode;
use pddf::iq::{FileSource, IqSource, Recording, RecordingParams};
use pddf::localize::job::{LocateJob, Search};
use pddf::localize::locate::{LocateConfig, Preset};
use pddf::sim::RecordingGenerator;
use pddf::sim::paper::{self, FieldSet, TableRow};
use pddf::sim::survey::{Survey, simulate_survey};
use std::path::{Path, PathBuf};

/// Options of `pddf demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder (reused; nothing of yours in it is deleted).
    #[arg(long, default_value = "pddf-demo")]
    pub out: PathBuf,
    /// Shorter runs and fewer particles (for tests).
    #[arg(long)]
    pub quick: bool,
    /// Also write the data sets' IQ as SigMF recordings (about 560 MB each).
    #[arg(long)]
    pub save_iq: bool,
    /// Particles for our filter (the paper preset uses the same number).
    #[arg(long)]
    pub particles: Option<usize>,
    /// Added to every seed of the simulation and the filters (0: the documented run).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Runs `pddf bearings`' own pipeline (`run_source`) on a source into `csv`, then reads
/// the rows back for the demo's statistics and plots.
fn bearings_to_csv(rec: &Recording, src: &mut dyn IqSource, method: Method, csv: &Path) -> Result<Vec<BearingRecord>> {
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
        audio_channel: super::bearings::AudioChannelArg::Left,
        rec: Default::default(),
    };
    run_source(&args, &Calibration::default(), rec, src)?;
    let f = std::fs::File::open(csv).with_context(|| format!("reading back {}", csv.display()))?;
    Ok(read_bearings(csv, std::io::BufReader::new(f))?.0)
}

/// A result of one localizer run.
struct Outcome {
    data_set: &'static str,
    grid: &'static str,
    filter: &'static str,
    dx: f64,
    dy: f64,
    paper_total_m: f64,
    inside: bool,
    secs: f64,
}

/// One Table I row as a library job: the files it reads and writes, and the filter (our
/// default or the paper's preset) with the row's grid; the `pddf locate` command line
/// that does the same goes to `commands.txt`.
fn row_job(dir: &Path, row: &TableRow, paper: bool, particles: usize, center: (f64, f64), seed: u64) -> RowJob {
    let filter = if paper { "paper" } else { "pddf" };
    let grid = if row.grid_m < 1000.0 { "200m" } else { "2km" };
    let tuned = if row.tuned { "-tuned" } else { "" };
    let stem = format!("{}-{grid}{tuned}-{filter}", row.key);
    let p = |s: String| dir.join(s);
    // What one tunes knowing the set-up: a rigid mount whose offset is known to a few
    // degrees, twice the particles; for the paper's filter, its σ matched to the
    // bearings' own scatter (about 6° here).
    let particles = if row.tuned { particles * 2 } else { particles };
    let base = LocateConfig::default();
    let config = LocateConfig {
        preset: if paper { Preset::Paper } else { Preset::Default },
        particles,
        seed: 1 + seed,
        paper_sigma_deg: if row.tuned && paper { 6.0 } else { base.paper_sigma_deg },
        heading_offset_sd_deg: if row.tuned && !paper { 3.0 } else { base.heading_offset_sd_deg },
        ..base
    };
    let heading = if paper { HeadingMode::Cog } else { HeadingMode::Auto };
    let job = LocateJob {
        bearings: p(format!("{}-bearings.csv", row.key)),
        track: p(format!("{}.track.csv", row.key)),
        heading_file: None,
        track_options: TrackOptions { heading, ..Default::default() },
        tag_freq_hz: None,
        time_offset: None,
        search: Search { grid_size_m: Some(row.grid_m), center_latlon: Some(center) },
        config,
    };
    let outs = Outputs {
        estimates: Some(p(format!("{stem}-estimates.csv"))),
        format: FormatArg::Csv,
        geojson: None,
        kml: None,
        map: Some(p(format!("{stem}-map.png"))),
        truth: Some(p(format!("{}.truth.csv", row.key))),
    };
    let show = |p: &Option<PathBuf>| p.as_ref().map(|p| p.display().to_string()).unwrap_or_default();
    let mut cmd = format!(
        "pddf locate --bearings {} --track {} --truth {} --grid-size {} --output {} --map {} --particles {particles} \
         --center {:.7},{:.7} --seed {}",
        job.bearings.display(),
        job.track.display(),
        show(&outs.truth),
        row.grid_m,
        show(&outs.estimates),
        show(&outs.map),
        center.0,
        center.1,
        1 + seed
    );
    if paper {
        cmd.push_str(" --preset paper");
    }
    if row.tuned {
        cmd.push_str(if paper { " --paper-sigma 6" } else { " --heading-offset-sd 3" });
    }
    RowJob { stem, job, outs, cmd }
}

/// A Table I row, ready to run.
struct RowJob {
    stem: String,
    job: LocateJob,
    outs: Outputs,
    cmd: String,
}

/// Runs the demo.
pub fn run(a: DemoArgs) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create the output folder {}", a.out.display()))?;
    let t_start = std::time::Instant::now();
    chamber(&a)?;
    let particles = a.particles.unwrap_or(if a.quick { 20_000 } else { 100_000 });
    let mut commands =
        String::from("# pddf demo: the localizer runs behind results.csv, as `pddf locate` command lines\n");
    let mut centers = std::collections::HashMap::new();
    for set in paper::field_sets(a.quick, a.seed) {
        centers.insert(set.key, field_bearings(&a, &set)?);
    }
    let mut outcomes = Vec::new();
    for paper in [false, true] {
        for row in &paper::TABLE_I {
            let rj = row_job(&a.out, row, paper, particles, centers[row.key], a.seed);
            commands.push_str(&rj.cmd);
            commands.push('\n');
            eprintln!("pddf demo: locating {}", rj.stem);
            let l: Located = execute(&rj.job, &rj.outs, true)?;
            let e = l.result.last().context("the localizer gave no estimate")?;
            let (te, tn) = l.truth_en.context("no truth")?;
            let (dx, dy) = (e.east_m - te, e.north_m - tn);
            outcomes.push(Outcome {
                data_set: row.data_set,
                grid: row.grid,
                filter: if paper { "paper-preset" } else { "pddf" },
                dx,
                dy,
                paper_total_m: row.paper_total_m,
                inside: pddf::localize::Ellipse::contains(&e.cov, 0.95, dx, dy),
                secs: l.elapsed_s,
            });
        }
    }
    write_with(&a.out.join("commands.txt"), &|w| w.write_all(commands.as_bytes()))?;
    let results = a.out.join("results.csv");
    write_with(&results, &|w| {
        writeln!(w, "data_set,grid,filter,x_error_m,y_error_m,total_error_m,paper_total_error_m")?;
        for o in &outcomes {
            writeln!(
                w,
                "{},{},{},{:.3},{:.3},{:.3},{:.2}",
                o.data_set,
                o.grid,
                o.filter,
                o.dx.abs(),
                o.dy.abs(),
                o.dx.hypot(o.dy),
                o.paper_total_m
            )?;
        }
        Ok(())
    })?;
    println!();
    println!("Table I, simulated (x = east, y = north; errors of the final estimate against the true tag)");
    println!(
        "{:<8} {:<6} {:<13} {:>9} {:>9} {:>9} {:>9} {:>8} {:>7}",
        "data set", "grid", "filter", "x error", "y error", "total", "paper", "ellipse", "time"
    );
    for o in &outcomes {
        println!(
            "{:<8} {:<6} {:<13} {:>7.2} m {:>7.2} m {:>7.2} m {:>7.2} m {:>8} {:>5.1} s",
            o.data_set,
            o.grid,
            o.filter,
            o.dx.abs(),
            o.dy.abs(),
            o.dx.hypot(o.dy),
            o.paper_total_m,
            if o.inside { "holds" } else { "misses" },
            o.secs
        );
    }
    println!("(\"ellipse\": whether the truth lies inside the run's 95 % ellipse)");
    let held = outcomes.iter().filter(|o| o.inside && o.filter == "pddf").count();
    let ours = outcomes.iter().filter(|o| o.filter == "pddf").count();
    println!("pddf's 95 % ellipse holds the truth in {held} of its {ours} runs");
    if held * 10 < ours * 7 {
        eprintln!(
            "pddf demo: warning: only {held} of {ours} of pddf's ellipses hold the truth{}",
            if a.quick {
                ": --quick surveys last 60 s (data set 2 is less than one lap of its circle, data set 1 a short \
                 baseline), too short for the learned noise model to be trusted; the full demo's ellipses hold \
                 (see README), and `pddf evaluate` measures coverage over many seeds"
            } else {
                "; see `pddf evaluate` for the coverage over many seeds"
            }
        );
    }
    eprintln!(
        "pddf demo: done in {:.0} s; results in {} (results.csv, commands.txt, *.png)",
        t_start.elapsed().as_secs_f64(),
        a.out.display()
    );
    Ok(())
}

/// The anechoic-chamber test: SigMF written, read back with both estimators, histogram.
fn chamber(a: &DemoArgs) -> Result<()> {
    let sc = paper::chamber_scenario(a.quick);
    eprintln!("pddf demo: anechoic chamber — 2.4 GHz source, 4 antennas on a 3 cm circle, array turned 180° halfway");
    let base = a.out.join("chamber");
    let meta = super::simulate::write_recording(&sc, &base, true)?;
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

/// A data set: survey, IQ through the bearing pipeline, track and truth CSVs, plots.
/// Returns the centre of the path (latitude, longitude), where the starting grids are laid.
fn field_bearings(a: &DemoArgs, set: &FieldSet) -> Result<(f64, f64)> {
    eprintln!("pddf demo: {}", set.title);
    let sv: Survey = simulate_survey(&set.survey);
    write_track(&sv, &a.out.join(format!("{}.track.csv", set.key)))?;
    write_truth(&sv, &a.out.join(format!("{}.truth.csv", set.key)))?;
    let sc = sv.recording_scenario(&set.survey, &set.radio);
    let csv = a.out.join(format!("{}-bearings.csv", set.key));
    let all = if a.save_iq {
        // (Its own base name: the recording's bearing truth must not replace the survey's.)
        let meta = super::simulate::write_recording(&sc, &a.out.join(format!("{}-iq", set.key)), true)?;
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
        true,
    )?;
    let one_hz: Vec<(f64, f64)> =
        pddf::bearing::first_each_second(&all, |_| true).map(|b| (secs(b), b.bearing_deg)).collect();
    plot::draw_lines(
        &a.out.join(format!("{}-bearings-1hz.png", set.key)),
        &format!("data set {}: bearing down-sampled to 1 Hz, as the paper fused it", set.name),
        "time, s",
        "bearing, degrees",
        &[("1 Hz", one_hz), ("truth", truth)],
        true,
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
