//! `rled reproduce [--config FILE] [--out DIR] [--quick]`: the paper's §5 regenerated end to
//! end from the built-in scenario (or any arm's scenario file): `bounds`; the closed-loop runs of §5 (w = 0 baseline, RB, RBL and
//! RAL at γ = 1.0, 0.3, 0.15) at the paper's 1 ms and at 0.1 ms; a γ sweep; a `verify`
//! pass; then the figures, `report.json`, the CSV traces and `index.html`, and the claims
//! table on standard output. Exit 0 whenever it ran, whatever the claims' outcome. The work
//! is `crate::reproduction`'s; this module parses, shows progress, writes and prints.

use crate::pages::page_size;
use crate::progress::Bar;
use crate::reproduction::ReproducePlan;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// `rled reproduce` arguments.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// A scenario file (any arm); default: the built-in paper scenario. Its controllers are
    /// run at the paper's γ values and sampling periods.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Directory for index.html, report.json, figures/ and traces/ (created if missing).
    #[arg(long, value_name = "DIR", default_value = "reproduce")]
    pub out: PathBuf,
    /// A reduced budget (a few Monte-Carlo samples, a short search, a coarse sweep) for
    /// tests and a first look; the closed-loop runs of §5 are the same.
    #[arg(long)]
    pub quick: bool,
    /// The bench profile of the bench section (a scenario file: the loop as deployed);
    /// default: examples/bench.toml (built in) for the built-in scenario, none with --config.
    #[arg(long, value_name = "FILE", conflicts_with = "no_bench")]
    pub bench: Option<PathBuf>,
    /// Tuned designs for the bench section: the `tuned*.toml` files `rled tune --out DIR`
    /// wrote, run and verified on the bench profile beside the paper's gains.
    #[arg(long, value_name = "DIR", conflicts_with = "no_bench")]
    pub tuned: Option<PathBuf>,
    /// No bench section.
    #[arg(long)]
    pub no_bench: bool,
    /// Worker threads (default: all cores, or RAYON_NUM_THREADS); the result does not
    /// depend on it.
    #[arg(long, value_name = "N", value_parser = super::parse_threads, allow_hyphen_values = true)]
    pub threads: Option<usize>,
    /// Run even if the resource estimate exceeds the documented limits (README, "Limits").
    #[arg(long)]
    pub force_large: bool,
}

/// `rled reproduce`.
pub fn run(args: &ReproduceArgs) -> crate::Result<ExitCode> {
    let mut budget = crate::budget::Budget::new("reproduce", args.force_large);
    budget.threads(args.threads)?;
    super::with_threads(args.threads, || run_on_pool(args, budget))
}

fn run_on_pool(args: &ReproduceArgs, mut budget: crate::budget::Budget) -> crate::Result<ExitCode> {
    let t0 = Instant::now();
    crate::output::check_dir("--out", &args.out)?;
    let s = super::load_scenario(args.config.as_deref())?;
    let source = args.config.as_ref().map(|p| p.display().to_string());
    let mut plan = ReproducePlan::new(s, args.quick, source)?;
    if args.no_bench {
        plan.without_bench();
    } else if args.bench.is_some() || args.tuned.is_some() {
        let (label, profile) = match &args.bench {
            Some(p) => (p.display().to_string(), super::load_scenario(Some(p))?),
            None => (
                "examples/bench.toml (built in)".to_string(),
                crate::bench::profile()?,
            ),
        };
        let tuned = match &args.tuned {
            Some(dir) => crate::bench::tuned_in(dir)?,
            None => Vec::new(),
        };
        plan.set_bench(label, profile, &tuned)?;
    }
    // The whole reproduction's estimate, checked against the limits before any work.
    plan.estimate(&mut budget)?;
    budget.finish("reproduce")?;
    let bar = Bar::new(false);
    let r = crate::reproduction::run(&plan, &bar)?;
    bar.finish();
    // All files of the reproduction are written together, or none.
    let files: Vec<(PathBuf, Vec<u8>)> = r
        .files
        .iter()
        .map(|(n, b)| (args.out.join(n), b.clone()))
        .collect();
    crate::output::write_set(&files)?;
    print!("{}", r.text());
    let times: Vec<String> = r
        .stage_seconds
        .iter()
        .map(|(n, t)| format!("{n} {t:.1} s"))
        .collect();
    println!(
        "wrote {} files to {} (open {}/index.html, {}) in {:.1} s: {}",
        r.files.len(),
        args.out.display(),
        args.out.display(),
        page_size(r.html_len),
        t0.elapsed().as_secs_f64(),
        times.join(", ")
    );
    Ok(ExitCode::SUCCESS)
}
