//! Command-line arguments (clap).

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Robust voltage-level tracking control of electrically-driven robot arms: synthesis,
/// bounds and verification of the RB, RBL and RAL laws of Ishii, Shen and Qu.
#[derive(Debug, Parser)]
#[command(name = "rled", version, about, propagate_version = true)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Write the default scenario (the paper's experiment) as commented TOML.
    Init(InitArgs),
    /// Run the sampled-data closed loop once and report its L2 figures.
    Simulate(SimulateArgs),
    /// Compute ζ, ξ and λmin/λmax of M from the model, with LP fits and SDP certificates.
    Bounds(crate::commands::bounds::BoundsArgs),
    /// Test ‖z‖_T ≤ γ‖w‖_T + ε0 by Monte Carlo and worst-case search; exit 1 if falsified.
    Verify(crate::commands::verify::VerifyArgs),
    /// Search the free gains until `rled verify` no longer falsifies the design at the
    /// deployment sampling period (the spec stays fixed).
    Tune(crate::commands::tune::TuneArgs),
    /// Combine shard reports of `rled verify --shard` into the report one run makes.
    Merge(crate::commands::merge::MergeArgs),
    /// Draw the figures and the HTML page of a verify report.
    Report(crate::commands::report::ReportArgs),
    /// Regenerate the paper's experimental section (§5) end to end.
    Reproduce(crate::commands::reproduce::ReproduceArgs),
}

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

/// `rled simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Scenario file (TOML); default: the built-in paper scenario.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Controller (overrides controller.kind).
    #[arg(long, value_enum)]
    pub controller: Option<ControllerArg>,
    /// Attenuation level γ (overrides gains.gamma; RB ignores it).
    #[arg(long, value_name = "G", allow_hyphen_values = true)]
    pub gamma: Option<f64>,
    /// Sampling period, s (overrides simulation.ts).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub ts: Option<f64>,
    /// RK4 steps per sampling period (overrides simulation.substeps).
    #[arg(long, value_name = "N")]
    pub substeps: Option<usize>,
    /// Simulated time, s (overrides simulation.horizon).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub horizon: Option<f64>,
    /// Payload carried by the plant, kg (overrides arm.payload).
    #[arg(long, value_name = "KG", allow_hyphen_values = true)]
    pub payload: Option<f64>,
    /// Run with w = 0 (overrides [disturbance]).
    #[arg(long)]
    pub no_disturbance: bool,
    /// Use ζ, ξ and λmax from a `rled bounds` output (overrides controller.bounds).
    #[arg(long, value_name = "FILE")]
    pub bounds: Option<PathBuf>,
    /// Also check the proof's dissipation inequality (30) along the run (RBL, RAL).
    #[arg(long)]
    pub dissipation: bool,
    /// Write trace.csv and summary.json into this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the summary as JSON on standard output.
    #[arg(long)]
    pub json: bool,
    /// Run even if the resource estimate exceeds the documented limits (README, "Limits").
    #[arg(long)]
    pub force_large: bool,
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
