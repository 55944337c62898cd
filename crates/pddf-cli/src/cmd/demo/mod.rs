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

mod chamber;
mod field;

use super::locate::{FormatArg, Located, Outputs, execute};
use crate::outfile::write_with;
use anyhow::{Context, Result};
use chamber::chamber;
use clap::Args;
use field::field_bearings;
use pddf::gps::TrackOptions;
use pddf::gps::pose::HeadingMode;
use pddf::localize::job::{LocateJob, Search};
use pddf::localize::locate::{LocateConfig, Preset};
use pddf::sim::paper::{self, TableRow};
use std::path::{Path, PathBuf};

/// Options of `pddf demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder (reused; nothing of yours in it is deleted).
    #[arg(long, default_value = "pddf-demo")]
    pub out: PathBuf,
    /// Shorter runs and fewer particles: a check for tests (60 s surveys), not Table I;
    /// its ellipses are not expected to hold.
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

impl Outcome {
    /// x, y and total error and the paper's total for the row, m.
    fn errors_m(&self) -> [f64; 4] {
        [self.dx.abs(), self.dy.abs(), self.dx.hypot(self.dy), self.paper_total_m]
    }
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
        summary: None,
        // Which Table I row a plot is: the maps of one data set differ only in this.
        title: Some(format!(
            "Table I: data set {}, {} grid, {}",
            row.data_set,
            row.grid,
            if paper { "the paper's preset" } else { "pddf" }
        )),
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
    // results.csv (three decimals) and README Table I (table-i.md), the latter rounded as
    // the table below is printed, not again from results.csv's three decimals (which
    // rounded 0.6254 to 0.625 and then to 0.62).
    let mut csv = String::from("data_set,grid,filter,x_error_m,y_error_m,total_error_m,paper_total_error_m\n");
    let mut md = String::from(
        "| data set | grid | filter | x error | y error | total | paper |\n| --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for o in &outcomes {
        use std::fmt::Write as _;
        let ([x, y, t, p], (d, g, f)) = (o.errors_m(), (o.data_set, o.grid, o.filter));
        let _ = writeln!(csv, "{d},{g},{f},{x:.3},{y:.3},{t:.3},{p:.2}");
        let _ = writeln!(md, "| {d} | {g} | {f} | {x:.2} m | {y:.2} m | {t:.2} m | {p:.2} m |");
    }
    write_with(&a.out.join("results.csv"), &|w| w.write_all(csv.as_bytes()))?;
    write_with(&a.out.join("table-i.md"), &|w| w.write_all(md.as_bytes()))?;
    print_table(&outcomes, a.quick);
    eprintln!(
        "pddf demo: done in {:.0} s; results in {} (results.csv, table-i.md, commands.txt, *.png)",
        t_start.elapsed().as_secs_f64(),
        a.out.display()
    );
    Ok(())
}

/// Table I as the demo measured it, and how often pddf's ellipse held the truth.
fn print_table(outcomes: &[Outcome], quick: bool) {
    println!();
    if quick {
        println!(
            "A --quick check, for tests (60 s surveys, fewer particles): not Table I, and its ellipses are not \
             expected to hold; run `pddf demo` for the table"
        );
    } else {
        println!("Table I, simulated (x = east, y = north; errors of the final estimate against the true tag)");
    }
    println!(
        "{:<8} {:<6} {:<13} {:>9} {:>9} {:>9} {:>9} {:>8} {:>7}",
        "data set", "grid", "filter", "x error", "y error", "total", "paper", "ellipse", "time"
    );
    for o in outcomes {
        let [x, y, t, p] = o.errors_m();
        println!(
            "{:<8} {:<6} {:<13} {x:>7.2} m {y:>7.2} m {t:>7.2} m {p:>7.2} m {:>8} {:>5.1} s",
            o.data_set,
            o.grid,
            o.filter,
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
            if quick {
                ": --quick surveys last 60 s (data set 2 is less than one lap of its circle, data set 1 a short \
                 baseline), too short for the learned noise model to be trusted; the full demo's ellipses hold \
                 (see README), and `pddf evaluate` measures coverage over many seeds"
            } else {
                "; see `pddf evaluate` for the coverage over many seeds"
            }
        );
    }
}
