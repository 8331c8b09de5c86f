//! `rled reproduce` (not implemented yet).

use clap::Args;
use std::process::ExitCode;

/// `rled reproduce` arguments.
#[derive(Debug, Args)]
pub struct ReproduceArgs {}

/// `rled reproduce`.
pub fn run(_args: &ReproduceArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`rled reproduce` is not implemented yet")
}
