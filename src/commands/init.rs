//! `rled init [--out FILE] [--force]`.

use crate::init::default_scenario_toml;
use crate::output::write_atomic;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// `rled init`.
#[derive(Debug, Args)]
pub struct InitArgs {
    /// Write to this file instead of standard output.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Overwrite FILE if it exists.
    #[arg(long)]
    pub force: bool,
}

/// Print or write the default scenario.
pub fn run(args: &InitArgs) -> crate::Result<ExitCode> {
    let text = default_scenario_toml()?;
    match &args.out {
        None => print!("{text}"),
        Some(path) => {
            crate::output::check_file("--out", path)?;
            if path.exists() && !args.force {
                return Err(crate::Error::output(
                    "--out",
                    path,
                    "file exists; pass --force to overwrite it",
                ));
            }
            write_atomic(path, text.as_bytes())?;
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
