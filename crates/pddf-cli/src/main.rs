//! `pddf`: the command line. A thin layer: parse options, call the library, map results
//! to exit codes. Messages and progress go to standard error, data to files or stdout.

mod cmd;
mod outfile;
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
    ///
    /// A bearing is degrees in [0, 360), clockwise from the array's forward axis (antenna
    /// 0, the direction the vehicle faces) to the transmitter: 90 is to the right. Its
    /// time is the centre of the samples it came from (UNIX µs, UTC). Add the heading
    /// (true north) for a world azimuth; `pddf locate` does. Each row's confidence is the
    /// predicted probability of being within 10° of the truth. docs/reference.md,
    /// "Conventions", has the rest.
    Bearings(cmd::bearings::BearingsArgs),
    /// The tag's position from bearings and the platform's track.
    Locate(Box<cmd::locate::LocateArgs>),
    /// Find the switch offset and mounting offset from a recording with a known bearing.
    Calibrate(cmd::calibrate::CalibrateArgs),
    /// Bearings from a HackRF One + Opera Cake as it records (needs `--features hackrf`).
    Live(Box<cmd::live::LiveArgs>),
    /// The next leg for the vehicle, from the bearings and track so far, to find the tag sooner.
    Plan(Box<cmd::plan::PlanArgs>),
    /// The live field station in a browser: compass, strip chart, map; KrakenSDR, GeoJSON and CoT feeds.
    Serve(Box<cmd::serve::ServeArgs>),
    /// Monte-Carlo evaluation of the localizer: error, ratio to the Cramér–Rao bound, coverage.
    Evaluate(cmd::evaluate::EvaluateArgs),
    /// The main job with no input: the paper's experiments, simulated end to end.
    Demo(cmd::demo::DemoArgs),
}

/// The signal that asked the run to stop (0: none yet).
static SIGNAL: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(0);

/// Seconds a run has, after a signal, to write what it has before it is made to exit.
const GRACE_S: u64 = 3;

/// True once SIGINT (Ctrl-C), SIGTERM or SIGHUP has been received: long runs stop at their
/// next chunk or step, write what they have and exit with [`signal_exit_code`].
pub fn interrupted() -> bool {
    SIGNAL.load(std::sync::atomic::Ordering::Relaxed) != 0
}

/// The exit code after a signal: 128 + its number (SIGINT 130, SIGTERM 143, SIGHUP 129).
pub fn signal_exit_code() -> Option<i32> {
    match SIGNAL.load(std::sync::atomic::Ordering::Relaxed) {
        0 => None,
        s => Some(128 + s),
    }
}

/// The one signal policy of every command: the first SIGINT, SIGTERM or SIGHUP is noted
/// and the run finishes writing (every output flushed, whole files renamed into place),
/// then exits with 128 + the signal. A run that cannot notice (blocked on a stalled
/// stream, whose rows are already flushed) is made to exit after a grace of
/// [`GRACE_S`] seconds, or at once on a second signal.
fn install_signal_policy() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
        return;
    };
    std::thread::spawn(move || {
        for sig in signals.forever() {
            if SIGNAL.swap(sig, std::sync::atomic::Ordering::Relaxed) != 0 {
                std::process::exit(128 + sig);
            }
            std::thread::spawn(move || {
                std::thread::sleep(std::time::Duration::from_secs(GRACE_S));
                eprintln!("pddf: stopped by signal {sig} while waiting for input; every row computed is written");
                std::process::exit(128 + sig);
            });
        }
    });
}

/// The command line with negative numbers taken as values everywhere (`--sample-rate -1`
/// is a bad value, said as such, not an unknown option `-1`): clap's setting is per
/// command, so it is set on every subcommand.
fn command() -> clap::Command {
    fn negatives(c: clap::Command) -> clap::Command {
        c.allow_negative_numbers(true).mut_subcommands(negatives)
    }
    negatives(<Cli as clap::CommandFactory>::command())
}

fn main() {
    let cli = match <Cli as clap::FromArgMatches>::from_arg_matches(&command().get_matches()) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    install_signal_policy();
    let result = match cli.command {
        Command::Simulate(c) => cmd::simulate::run(c),
        Command::Bearings(a) => cmd::bearings::run(a),
        Command::Calibrate(a) => cmd::calibrate::run(a),
        Command::Locate(a) => cmd::locate::run(*a),
        Command::Demo(a) => cmd::demo::run(a),
        Command::Evaluate(a) => cmd::evaluate::run(a),
        Command::Live(a) => cmd::live::run(*a),
        Command::Serve(a) => cmd::serve::run(*a),
        Command::Plan(a) => cmd::plan::run(*a),
    };
    // Exit codes: 0 done; 1 an error (one line naming the file and place, or the option);
    // 2 a usage error (from clap); 128 + N after signal N, once everything made is written.
    if let Err(e) = &result
        && !is_broken_pipe(e)
        && signal_exit_code().is_none()
    {
        eprintln!("pddf: error: {e:#}");
        std::process::exit(1);
    }
    if let Some(code) = signal_exit_code() {
        eprintln!("pddf: stopped by signal {}; every row computed is written", code - 128);
        std::process::exit(code);
    }
}

/// A closed pipe downstream (`pddf bearings … | head`) is not an error: an
/// `io::Error` of that kind anywhere in the chain, bare or inside the library's
/// [`pddf::Error::Io`] (by its kind, not its message's text).
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        let io = c.downcast_ref::<std::io::Error>().or_else(|| match c.downcast_ref::<pddf::Error>() {
            Some(pddf::Error::Io { error, .. }) => Some(error),
            _ => None,
        });
        io.is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
