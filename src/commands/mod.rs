//! One module per subcommand. Each returns the process exit code or an error (exit 2).

pub mod bounds;
pub mod init;
pub mod merge;
pub mod report;
pub mod reproduce;
pub mod simulate;
pub mod tune;
pub mod verify;

use crate::scenario::Scenario;
use std::path::Path;

/// `--threads N`: a whole number ≥ 1.
pub fn parse_threads(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err("must be a whole number >= 1 (worker threads)".into()),
    }
}

pub use crate::app::with_threads;

/// The scenario from `--config`, or the built-in paper scenario.
pub fn load_scenario(config: Option<&Path>) -> anyhow::Result<Scenario> {
    match config {
        Some(p) => Scenario::from_file(p),
        None => Ok(Scenario::default()),
    }
}
