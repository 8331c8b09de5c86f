//! `rled`: the command line. Parses arguments, runs one subcommand, prints, exits with
//! 0 (success), 1 (a verdict failed) or 2 (bad input or usage).

use clap::Parser;
use rled::cli::{Cli, Command};
use rled::commands;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if !e.use_stderr() => {
            // --help and --version.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // Usage errors: clap's first line (it names the argument, the value and the
            // reason), on one line like every other error.
            let text = e.render().to_string();
            let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
            let mut first = lines.next().unwrap_or("error: invalid usage").to_string();
            // "the following required arguments were not provided:" names them on the next line.
            if first.ends_with(':') {
                if let Some(next) = lines.next() {
                    first = format!("{first} {next}");
                }
            }
            let hint = text
                .lines()
                .find_map(|l| l.trim().strip_prefix("[possible values: "))
                .map(|v| format!(" (possible values: {}", v.trim_end_matches(']')))
                .map_or(String::new(), |v| format!("{v})"));
            eprintln!("{first}{hint}; see `rled --help`");
            return ExitCode::from(2);
        }
    };
    let result = match &cli.command {
        Command::Init(a) => commands::init::run(a),
        Command::Simulate(a) => commands::simulate::run(a),
        Command::Bounds(a) => commands::bounds::run(a),
        Command::Verify(a) => commands::verify::run(a),
        Command::Tune(a) => commands::tune::run(a),
        Command::Merge(a) => commands::merge::run(a),
        Command::Report(a) => commands::report::run(a),
        Command::Reproduce(a) => commands::reproduce::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
