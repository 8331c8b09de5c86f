//! `rled report` (not implemented yet).

use clap::Args;
use std::process::ExitCode;

/// `rled report` arguments.
#[derive(Debug, Args)]
pub struct ReportArgs {}

/// `rled report`.
pub fn run(_args: &ReportArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`rled report` is not implemented yet")
}
