//! `pddf evaluate`: Monte-Carlo evaluation of the localizer over scenarios and seeds.

use crate::outfile::write_with;
use anyhow::{Result, bail};
use clap::Args;
use pddf::localize::locate::{LocateConfig, Method, Preset};
use pddf::sim::montecarlo::{Summary, run_case, standard_cases};
use std::path::PathBuf;

/// The estimators `pddf evaluate` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum EvalMethod {
    /// The particle filter.
    Filter,
    /// The robust batch fit.
    Batch,
    /// Both, side by side.
    Both,
}

/// Options of `pddf evaluate`.
#[derive(Args, Debug)]
pub struct EvaluateArgs {
    /// Cases, comma-separated (default: all): circle, line, figure8, cart, uas, pulsed, moving, far.
    #[arg(long)]
    pub cases: Option<String>,
    /// Seeds per case.
    #[arg(long, default_value_t = 20)]
    pub runs: u64,
    /// First seed.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Estimator: filter, batch, or both side by side.
    #[arg(long, value_enum, default_value_t = EvalMethod::Both)]
    pub method: EvalMethod,
    /// Particles of the filter.
    #[arg(long, default_value_t = 30_000, value_parser = clap::builder::TypedValueParser::map(clap::value_parser!(u64).range(100..=20_000_000), |v| v as usize))]
    pub particles: usize,
    /// Also run the paper preset.
    #[arg(long)]
    pub paper: bool,
    /// Write every run to this CSV.
    #[arg(long)]
    pub output: Option<PathBuf>,
    /// Evaluate the tower estimators instead, on simulated networks (--runs networks of
    /// 100 fixes from --first-seed): Lenth's MLE and Andrews, and pddf's series fit.
    #[arg(long)]
    pub towers: bool,
    /// Evaluate runs over several platforms instead (--runs seeds from --first-seed): two
    /// vehicles, and a cart beside three towers, each platform alone and all together.
    #[arg(long, conflicts_with = "towers")]
    pub platforms: bool,
    /// The planner in a closed loop (docs/reference.md, "Plan JSON"): a simulated vehicle
    /// flies the planned legs, or a line, circle or lawnmower, until a fix under 20 m;
    /// tags at 100 m, 500 m and 1.5 km, --runs seeds each.
    #[arg(long, conflicts_with_all = ["towers", "platforms"])]
    pub planner: bool,
    /// With --planner: the tags' distances from the start, m.
    #[arg(long, value_delimiter = ',', default_values_t = [100.0, 500.0, 1500.0], requires = "planner",
          value_parser = super::finite_in(10.0, 20_000.0))]
    pub ranges: Vec<f64>,
    /// With --planner: only these patterns (by the table's names; default: all).
    #[arg(long, value_delimiter = ',', requires = "planner")]
    pub patterns: Vec<String>,
}

/// Runs `pddf evaluate`.
pub fn run(a: EvaluateArgs) -> Result<()> {
    if a.towers {
        if a.runs == 0 {
            bail!("--runs must be at least 1");
        }
        print!("{}", pddf::sim::tower_eval::tower_table(a.first_seed..a.first_seed + a.runs)?);
        println!(
            "coverage = fixes whose 95 % ellipse holds the animal; the last two over the fixes every method located"
        );
        return Ok(());
    }
    if a.planner {
        if a.runs == 0 {
            bail!("--runs must be at least 1");
        }
        let known: Vec<&str> = pddf::plan::closed_loop::PATTERNS.iter().map(|p| p.0).collect();
        if let Some(p) = a.patterns.iter().find(|p| !known.contains(&p.as_str())) {
            bail!("--patterns: no pattern '{p}' (there are: {})", known.join(", "));
        }
        let patterns: Vec<&str> = a.patterns.iter().map(String::as_str).collect();
        pddf::plan::closed_loop::table(a.first_seed..a.first_seed + a.runs, &a.ranges, &patterns, &mut |r| {
            use std::io::Write;
            print!("{r}");
            let _ = std::io::stdout().flush();
        });
        println!(
            "time and path until the live localizer's 95 % ellipse and its error are both under 20 m (checked each \
             15 s leg); covered = the truth inside the ellipse at the end"
        );
        return Ok(());
    }
    if a.platforms {
        if a.runs == 0 {
            bail!("--runs must be at least 1");
        }
        let cfg = LocateConfig { particles: a.particles, ..LocateConfig::default() };
        print!("{}", pddf::sim::platform_eval::platform_table(a.first_seed..a.first_seed + a.runs, &cfg)?);
        println!("coverage = runs whose 95 % ellipse holds the tag; alone = each platform by itself, same seeds");
        return Ok(());
    }
    let chosen = chosen_cases(a.cases.as_deref())?;
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let methods = methods(&a);
    let mut rows = String::from("case,method,seed,error_m,crlb_m,inside,major_m\n");
    let mut sums: Vec<(&str, Summary, bool)> = Vec::new();
    let total = chosen.len() as u64 * methods.len() as u64 * a.runs;
    let pb = crate::progress::count_bar(total, "evaluating");
    for case in &chosen {
        for (mname, cfg) in &methods {
            let (_, s) = run_case(case, a.first_seed..a.first_seed + a.runs, cfg, &mut |r| {
                rows.push_str(&format!(
                    "{},{mname},{},{:.4},{:.4},{},{:.3}\n",
                    case.name, r.seed, r.error_m, r.crlb_m, r.inside, r.major_m
                ));
                pb.inc(1);
            })?;
            sums.push((mname, s, case.observable));
        }
    }
    pb.finish_and_clear();
    if let Some(p) = &a.output {
        write_with(p, &|w| w.write_all(rows.as_bytes()))?;
    }
    print_table(&sums);
    Ok(())
}

/// The standard cases named in `list` (comma-separated), or all of them.
fn chosen_cases(list: Option<&str>) -> Result<Vec<pddf::sim::montecarlo::Case>> {
    let all = standard_cases();
    let Some(list) = list else { return Ok(all) };
    let mut v = Vec::new();
    for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        match all.iter().find(|c| c.name == name) {
            Some(c) => v.push(c.clone()),
            None => bail!(
                "unknown case {name:?}; the cases are {}",
                all.iter().map(|c| c.name).collect::<Vec<_>>().join(", ")
            ),
        }
    }
    Ok(v)
}

/// The estimators the options ask for, by name.
fn methods(a: &EvaluateArgs) -> Vec<(&'static str, LocateConfig)> {
    let base = LocateConfig { particles: a.particles, ..LocateConfig::default() };
    let mut methods: Vec<(&str, LocateConfig)> = Vec::new();
    if matches!(a.method, EvalMethod::Filter | EvalMethod::Both) {
        methods.push(("filter", base.clone()));
    }
    if matches!(a.method, EvalMethod::Batch | EvalMethod::Both) {
        methods.push(("batch", LocateConfig { method: Method::Batch, ..base.clone() }));
    }
    if a.paper {
        methods.push(("paper", LocateConfig { preset: Preset::Paper, ..base }));
    }
    methods
}

/// The summary table, one row per case and method.
fn print_table(sums: &[(&str, Summary, bool)]) {
    println!(
        "{:<8} {:<7} {:>5} {:>9} {:>9} {:>9} {:>9} {:>7} {:>9} {:>10}",
        "case", "method", "runs", "median", "p90", "rms", "CRLB", "ratio", "coverage", "ellipse a"
    );
    for (m, s, observable) in sums {
        println!(
            "{:<8} {:<7} {:>5} {:>7.2} m {:>7.2} m {:>7.2} m {:>7.2} m {:>7.2} {:>8.0} % {:>8.1} m{}",
            s.name,
            m,
            s.runs,
            s.median_m,
            s.p90_m,
            s.rms_m,
            s.crlb_m,
            s.ratio,
            100.0 * s.coverage,
            s.median_major_m,
            if *observable { "" } else { "  (range unobservable)" }
        );
    }
    println!(
        "ratio = RMS error / RMS Cramér–Rao bound at the truth; coverage = runs whose 95 % ellipse holds the truth"
    );
}
