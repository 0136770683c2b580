//! `spectral simulate` (issue 3).

use anyhow::Result;
use clap::Args;

/// Options of `spectral simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {}

/// Run `spectral simulate`.
pub fn run(_args: SimulateArgs) -> Result<()> {
    anyhow::bail!("simulate is not implemented yet")
}
