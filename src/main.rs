//! `rled`: the command line. Parses arguments, runs one subcommand, prints, exits with
//! 0 (success), 1 (a verdict failed) or 2 (bad input or usage).

use clap::Parser;
use rled::cli::{Cli, Command};
use rled::commands;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // --help and --version are not errors.
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let result = match &cli.command {
        Command::Init(a) => commands::init::run(a),
        Command::Simulate(a) => commands::simulate::run(a),
        Command::Bounds(a) => commands::bounds::run(a),
        Command::Verify(a) => commands::verify::run(a),
        Command::Merge(a) => commands::merge::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
