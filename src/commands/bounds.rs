//! `rled bounds` (not implemented yet).

use clap::Args;
use std::process::ExitCode;

/// `rled bounds` arguments.
#[derive(Debug, Args)]
pub struct BoundsArgs {}

/// `rled bounds`.
pub fn run(_args: &BoundsArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`rled bounds` is not implemented yet")
}
