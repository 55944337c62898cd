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
    /// Monte-Carlo evaluation of the localizer: error, ratio to the Cramér–Rao bound, coverage.
    Evaluate(cmd::evaluate::EvaluateArgs),
    /// The main job with no input: the paper's experiments, simulated end to end.
    Demo(cmd::demo::DemoArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(c) => cmd::simulate::run(c),
        Command::Bearings(a) => cmd::bearings::run(a),
        Command::Calibrate(a) => cmd::calibrate::run(a),
        Command::Locate(a) => cmd::locate::run(*a),
        Command::Demo(a) => cmd::demo::run(a),
        Command::Evaluate(a) => cmd::evaluate::run(a),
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
