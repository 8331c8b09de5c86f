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
use clap::ValueEnum;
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
pub fn load_scenario(config: Option<&Path>) -> crate::Result<Scenario> {
    match config {
        Some(p) => Scenario::from_file(p),
        None => Ok(Scenario::default()),
    }
}

/// Controller names on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ControllerArg {
    /// Dawson et al.'s robust law (RBL with γ = ∞).
    Rb,
    /// Robust law with L2-gain performance (Theorem 1).
    Rbl,
    /// Robust adaptive law with L2-gain performance (Theorem 2).
    Ral,
}

impl From<ControllerArg> for rled_synth::ControllerKind {
    fn from(c: ControllerArg) -> Self {
        match c {
            ControllerArg::Rb => rled_synth::ControllerKind::Rb,
            ControllerArg::Rbl => rled_synth::ControllerKind::Rbl,
            ControllerArg::Ral => rled_synth::ControllerKind::Ral,
        }
    }
}

/// One entry of `--controllers LIST`: `rb`, `rbl` or `ral`; an empty entry (`rbl,,ral`)
/// is named as such.
pub fn parse_controller(text: &str) -> Result<ControllerArg, String> {
    let t = text.trim();
    if t.is_empty() {
        return Err(
            "empty entry in the comma-separated list (possible values: rb, rbl, ral)".into(),
        );
    }
    ControllerArg::from_str(t, true)
        .map_err(|_| format!("unknown controller {t:?} (possible values: rb, rbl, ral)"))
}

/// One entry of a comma-separated list of numbers (`--gammas`); an empty entry is named.
pub fn parse_list_number(text: &str) -> Result<f64, String> {
    let t = text.trim();
    if t.is_empty() {
        return Err("empty entry in the comma-separated list".into());
    }
    t.parse::<f64>()
        .map_err(|_| format!("{t:?} is not a number"))
}
