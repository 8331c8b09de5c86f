//! The command line (clap): the subcommands, each with its arguments in its own module of
//! [`crate::commands`].

use clap::{Parser, Subcommand};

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
    Init(crate::commands::init::InitArgs),
    /// Run the sampled-data closed loop once and report its L2 figures.
    Simulate(crate::commands::simulate::SimulateArgs),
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
