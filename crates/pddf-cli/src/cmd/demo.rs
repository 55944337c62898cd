//! `pddf demo` (placeholder until the chamber run lands).
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Options of `pddf demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "pddf-demo")]
    pub out: PathBuf,
    /// Shorter runs (for tests).
    #[arg(long)]
    pub quick: bool,
}

/// Runs the demo.
pub fn run(_a: DemoArgs) -> Result<()> {
    Ok(())
}
