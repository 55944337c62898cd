//! `pddf simulate`: make inputs with known truth.

mod recording;

pub use recording::{RecordingArgs, scenario};

use crate::outfile::{AtomicFile, write_atomic};
use anyhow::{Context, Result};
use clap::Subcommand;
use pddf::sim::files;
use pddf::sim::{RecordingGenerator, RecordingScenario};
use std::path::{Path, PathBuf};

/// What to simulate.
#[derive(Subcommand, Debug)]
pub enum SimulateCommand {
    /// A SigMF recording of a switched array receiving a tag, plus a truth CSV.
    Recording(Box<RecordingArgs>),
    /// A moving platform and a tag: track CSV, bearings CSV and truth CSV.
    Survey(Box<SurveyArgs>),
}

pub use super::survey::SurveyArgs;

/// Writes the recording of `sc` to `base` (.sigmf-meta, .sigmf-data, .truth.csv).
pub fn write_recording(sc: &RecordingScenario, base: &Path, show_progress: bool) -> Result<PathBuf> {
    if let Some(dir) = base.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create folder {}", dir.display()))?;
    }
    let b = base.to_string_lossy();
    let (meta, data, truth) = (
        PathBuf::from(format!("{b}.sigmf-meta")),
        PathBuf::from(format!("{b}.sigmf-data")),
        PathBuf::from(format!("{b}.truth.csv")),
    );
    let mut g = RecordingGenerator::new(sc)?;
    let pb = crate::progress::count_bar(g.total(), "simulating");
    if !show_progress {
        pb.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    // Written under temporary names beside them, renamed when complete: a failed run
    // (a full disk, a signal) leaves no part of a recording, and any earlier one as it was.
    let mut w = AtomicFile::create(&data)?;
    // (Write errors name the file.)
    let whole = files::write_recording_data(&mut g, &mut w, &mut |n| {
        pb.set_position(n);
        !crate::interrupted()
    })?;
    pb.finish_and_clear();
    if !whole {
        anyhow::bail!("stopped by a signal: no recording written");
    }
    let mut t = AtomicFile::create(&truth)?;
    files::write_recording_truth(sc, &mut t)?;
    let meta_json = files::recording_metadata(sc, &data)?;
    // The data first, the metadata that points at it last.
    w.commit()?;
    t.commit()?;
    write_atomic(&meta, meta_json.as_bytes())?;
    Ok(meta)
}

/// Runs the command.
pub fn run(c: SimulateCommand) -> Result<()> {
    match c {
        SimulateCommand::Recording(a) => {
            let sc = scenario(&a)?;
            let meta = write_recording(&sc, &a.out, true)?;
            eprintln!(
                "pddf: wrote {} ({} samples, {} antennas, {:.1} Hz rotation, SNR {:.1} dB in 1 kHz)",
                meta.display(),
                sc.total_samples(),
                sc.antennas,
                sc.array().rotation_hz(sc.sample_rate_hz),
                sc.snr_db_1khz
            );
            Ok(())
        }
        SimulateCommand::Survey(a) => super::survey::run(*a),
    }
}
