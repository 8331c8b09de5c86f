//! `rled merge` (not implemented yet).

use clap::Args;
use std::process::ExitCode;

/// `rled merge` arguments.
#[derive(Debug, Args)]
pub struct MergeArgs {}

/// `rled merge`.
pub fn run(_args: &MergeArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`rled merge` is not implemented yet")
}
