//! `pddf`: the command line. A thin layer: parse options, call the library, map results
//! to exit codes. Messages and progress go to standard error, data to files or stdout.

mod cmd;
mod plot;
mod progress;

use clap::{Parser, Subcommand};

/// Pseudo-Doppler direction finding for radio-tagged animals.
#[derive(Parser)]
#[command(name = "pddf", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate inputs: a SigMF recording (+ truth), or a survey.
    #[command(subcommand)]
    Simulate(cmd::simulate::SimulateCommand),
    /// Bearings CSV from a recording or a stream.
    Bearings(cmd::bearings::BearingsArgs),
    /// The tag's position from bearings and the platform's track.
    Locate(Box<cmd::locate::LocateArgs>),
    /// Find the switch offset and mounting offset from a recording with a known bearing.
    Calibrate(cmd::calibrate::CalibrateArgs),
    /// Bearings from a HackRF One + Opera Cake as it records (needs `--features hackrf`).
    Live(Box<cmd::live::LiveArgs>),
    /// Monte-Carlo evaluation of the localizer: error, ratio to the Cramér–Rao bound, coverage.
    Evaluate(cmd::evaluate::EvaluateArgs),
    /// The main job with no input: the paper's experiments, simulated end to end.
    Demo(cmd::demo::DemoArgs),
}

static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// True once Ctrl-C (SIGINT/SIGTERM) has been received: long runs stop at the next chunk,
/// write what they have and exit cleanly.
pub fn interrupted() -> bool {
    INTERRUPTED.load(std::sync::atomic::Ordering::Relaxed)
}

fn main() {
    let cli = Cli::parse();
    // Ctrl-C: long runs notice at their next chunk, write what they have and exit 0. A run
    // blocked on a stalled stream cannot notice; it has flushed every row after its last
    // chunk, so after a grace of two seconds (or at a second Ctrl-C) it exits with 130.
    let _ = ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, std::sync::atomic::Ordering::Relaxed) {
            std::process::exit(130);
        }
        std::thread::sleep(std::time::Duration::from_secs(2));
        eprintln!("pddf: interrupted while waiting for input; every row computed is written");
        std::process::exit(130);
    });
    let result = match cli.command {
        Command::Simulate(c) => cmd::simulate::run(c),
        Command::Bearings(a) => cmd::bearings::run(a),
        Command::Calibrate(a) => cmd::calibrate::run(a),
        Command::Locate(a) => cmd::locate::run(*a),
        Command::Demo(a) => cmd::demo::run(a),
        Command::Evaluate(a) => cmd::evaluate::run(a),
        Command::Live(a) => cmd::live::run(*a),
    };
    if let Err(e) = result {
        if is_broken_pipe(&e) {
            std::process::exit(0);
        }
        eprintln!("pddf: error: {e:#}");
        std::process::exit(1);
    }
}

/// A closed pipe downstream (`pddf bearings … | head`) is not an error.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            || c.to_string().contains("Broken pipe")
    })
}
