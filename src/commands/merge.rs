//! `rled merge`: combine the shard reports of `rled verify --shard K/N` into the report a
//! single run makes (byte-identical): the rows are concatenated, then the same finishing
//! phase runs (search, validation, sensitivity, verdicts), which depends only on the rows.

use crate::progress::Bar;
use crate::verification::MergePlan;
use crate::verify_output::emit;
use clap::Args;
use rled_verify::report::Report;
use std::path::PathBuf;
use std::process::ExitCode;

/// `rled merge` arguments.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Shard reports (`rled verify --shard K/N --out FILE`), all N of them.
    #[arg(value_name = "FILE", required = true)]
    pub files: Vec<PathBuf>,
    /// Write the merged report here.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Write JUnit XML here.
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
    /// Write validated witnesses as scenario files into this directory.
    #[arg(long, value_name = "DIR")]
    pub witness_dir: Option<PathBuf>,
    /// Print the merged report as JSON on standard output.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: all cores, or RAYON_NUM_THREADS); the result does not
    /// depend on it.
    #[arg(long, value_name = "N", value_parser = super::parse_threads, allow_hyphen_values = true)]
    pub threads: Option<usize>,
    /// Run even if the resource estimate exceeds the documented limits (README, "Limits").
    #[arg(long)]
    pub force_large: bool,
}

/// `rled merge`.
pub fn run(args: &MergeArgs) -> crate::Result<ExitCode> {
    let mut budget = crate::budget::Budget::new("merge", args.force_large);
    budget.threads(args.threads)?;
    super::with_threads(args.threads, || run_on_pool(args, budget))
}

fn run_on_pool(args: &MergeArgs, mut budget: crate::budget::Budget) -> crate::Result<ExitCode> {
    crate::output::check_outputs(
        Some(&args.out),
        args.junit.as_deref(),
        args.witness_dir.as_deref(),
    )?;
    let mut shards: Vec<(String, Report)> = Vec::new();
    for f in &args.files {
        let text =
            crate::output::read_input(f).map_err(|e| crate::Error::io("cannot read", f, e))?;
        let r: Report = serde_json::from_str(&text)
            .map_err(|e| crate::Error::invalid(f, format!("not an rled verify report: {e}")))?;
        shards.push((f.display().to_string(), r));
    }
    let plan = MergePlan::new(shards)?;
    crate::budget::verification(&mut budget, &plan.scenario, None, true)?;
    budget.finish("merge")?;
    let s = plan.scenario.clone();
    let bar = Bar::new(args.json);
    let report = plan.run(&bar)?;
    bar.finish();
    emit(
        &s,
        &report,
        Some(&args.out),
        args.junit.as_deref(),
        args.witness_dir.as_deref(),
        args.json,
    )
}
