//! The several-platform Monte Carlo (`pddf evaluate --platforms` prints the same table):
//! `cargo run --release -p pddf --example platform_probe -- RUNS FIRST_SEED`.
fn main() -> pddf::Result<()> {
    let a: Vec<u64> = std::env::args().skip(1).filter_map(|s| s.parse().ok()).collect();
    let (runs, first) = (a.first().copied().unwrap_or(10), a.get(1).copied().unwrap_or(1));
    let cfg = pddf::localize::locate::LocateConfig { particles: 30_000, ..Default::default() };
    print!("{}", pddf::sim::platform_eval::platform_table(first..first + runs, &cfg)?);
    Ok(())
}
