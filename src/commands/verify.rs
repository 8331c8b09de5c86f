//! `rled verify` (not implemented yet).

use clap::Args;
use std::process::ExitCode;

/// `rled verify` arguments.
#[derive(Debug, Args)]
pub struct VerifyArgs {}

/// `rled verify`.
pub fn run(_args: &VerifyArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`rled verify` is not implemented yet")
}
