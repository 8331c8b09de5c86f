//! The `rled` command line as a library: the scenario file and one module per subcommand.
//! `main.rs` only parses arguments, prints and exits.

pub mod app;
pub mod bench;
pub mod budget;
pub mod cli;
pub mod commands;
pub mod constants;
pub mod error;
pub mod init;
pub mod output;
pub mod pages;
pub mod progress;
pub mod reproduction;
pub mod scenario;
pub mod tune_settings;
pub mod tuning;
pub mod verification;
pub mod verify_output;

pub use error::{Error, Result};
pub use scenario::Scenario;
