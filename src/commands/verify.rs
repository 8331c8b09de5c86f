//! `rled verify`: Monte-Carlo and worst-case tests of `‖z‖_T ≤ γ‖w‖_T + ε0` per
//! controller and `γ`, a JSON report, JUnit XML, exit 1 if any design is falsified.

use crate::progress::Bar;
use crate::scenario::Scenario;
use crate::verification::VerifyPlan;
use crate::verify_output::emit;
use clap::Args;
use rled_verify::RowsKept;
use std::path::PathBuf;
use std::process::ExitCode;

/// `rled verify` arguments.
#[derive(Debug, Args)]
pub struct VerifyArgs {
    /// Scenario file (TOML); default: the built-in paper scenario.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Monte-Carlo samples N per design (overrides verify.samples).
    #[arg(long, value_name = "N", conflicts_with = "violation_rate")]
    pub samples: Option<u64>,
    /// Choose N so that k = 0 violations bound the violation rate below ε at 1 − β.
    #[arg(long, value_name = "EPS", allow_hyphen_values = true)]
    pub violation_rate: Option<f64>,
    /// β of the Clopper–Pearson bound (overrides verify.beta).
    #[arg(long, value_name = "B", allow_hyphen_values = true)]
    pub beta: Option<f64>,
    /// Seed (overrides verify.seed).
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Run only the K-th of N disjoint slices of the samples (1-based); merge with `rled merge`.
    #[arg(long, value_name = "K/N", conflicts_with = "stop_at_first")]
    pub shard: Option<String>,
    /// Stop each design at its first validated violation (the scenario's w, then the
    /// samples in order, then the search): the verdict only, in a fraction of the time for
    /// a falsified design; one that nothing falsifies gets the full report.
    #[arg(long)]
    pub stop_at_first: bool,
    /// Controllers, comma-separated (overrides verify.controllers).
    #[arg(long, value_name = "LIST", value_delimiter = ',', value_parser = super::parse_controller)]
    pub controllers: Option<Vec<super::ControllerArg>>,
    /// γ values, comma-separated (overrides verify.gammas).
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        allow_hyphen_values = true,
        value_parser = super::parse_list_number
    )]
    pub gammas: Option<Vec<f64>>,
    /// Sampling period, s (overrides simulation.ts).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub ts: Option<f64>,
    /// Runs per search stage and energy level (overrides verify.search.evaluations_per_stage).
    #[arg(long, value_name = "N")]
    pub search_evals: Option<usize>,
    /// Monte-Carlo samples re-run at each sensitivity ts, 0 for none (overrides
    /// verify.sensitivity.samples).
    #[arg(long, value_name = "N")]
    pub sensitivity_samples: Option<u64>,
    /// Compute the deployed loop's margins: the largest delay, the coarsest encoder and
    /// the largest deviation of the motors' constants not falsified (sets
    /// verify.margins.enabled).
    #[arg(long)]
    pub margins: bool,
    /// Largest disturbance energy, N²m²s (overrides verify.distribution.energy_max).
    #[arg(long, value_name = "E", allow_hyphen_values = true)]
    pub energy_max: Option<f64>,
    /// Keep every per-sample row in the report (default: the worst ones).
    #[arg(long)]
    pub all_rows: bool,
    /// Write the report here (atomically).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Write JUnit XML here, one test case per controller and γ.
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
    /// Write each validated witness as a scenario file `witness-<controller>-<γ>.toml`
    /// into this directory; `rled simulate --config FILE` replays it.
    #[arg(long, value_name = "DIR")]
    pub witness_dir: Option<PathBuf>,
    /// Print the report as JSON on standard output.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: all cores, or RAYON_NUM_THREADS); the result does not
    /// depend on it.
    #[arg(long, value_name = "N", value_parser = super::parse_threads, allow_hyphen_values = true)]
    pub threads: Option<usize>,
    /// Most runs simulated together in SIMD lanes: 1, 2, 4, 8, 16 or 32 (default: the
    /// fastest for the CPU: 32 with AVX-512, 16 with AVX2, else 4); the report does not
    /// depend on it.
    #[arg(long, value_name = "N", value_parser = parse_lanes, allow_hyphen_values = true)]
    pub lanes: Option<usize>,
    /// Run even if the resource estimate exceeds the documented limits (README, "Limits").
    #[arg(long)]
    pub force_large: bool,
}

/// `--lanes N`: one of the lane widths.
fn parse_lanes(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(n) if rled_verify::lanes::WIDTHS.contains(&n) => Ok(n),
        _ => Err("must be 1, 2, 4, 8, 16 or 32 (samples per SIMD pass)".into()),
    }
}

fn apply_overrides(s: &mut Scenario, a: &VerifyArgs) {
    let v = &mut s.verify;
    if let Some(n) = a.samples {
        v.samples = n;
        v.violation_rate = None;
    }
    if let Some(e) = a.violation_rate {
        v.violation_rate = Some(e);
    }
    if let Some(b) = a.beta {
        v.beta = b;
    }
    if let Some(x) = a.seed {
        v.seed = x;
    }
    if let Some(c) = &a.controllers {
        v.controllers = c.iter().map(|&c| c.into()).collect();
    }
    if let Some(g) = &a.gammas {
        v.gammas = g.clone();
    }
    if let Some(n) = a.search_evals {
        v.search.evaluations_per_stage = n;
    }
    if let Some(n) = a.sensitivity_samples {
        v.sensitivity.samples = n;
    }
    if a.margins {
        v.margins.enabled = true;
    }
    if let Some(e) = a.energy_max {
        v.distribution.energy_max = e;
    }
    if a.all_rows {
        v.rows = RowsKept::All;
    }
    v.stop_at_first = a.stop_at_first;
    if let Some(ts) = a.ts {
        s.simulation.set_ts(ts);
    }
}

/// `rled verify`.
pub fn run(args: &VerifyArgs) -> crate::Result<ExitCode> {
    let mut budget = crate::budget::Budget::new("verify", args.force_large);
    budget.threads(args.threads)?;
    super::with_threads(args.threads, || run_on_pool(args, budget))
}

fn run_on_pool(args: &VerifyArgs, mut budget: crate::budget::Budget) -> crate::Result<ExitCode> {
    let mut s = super::load_scenario(args.config.as_deref())?;
    apply_overrides(&mut s, args);
    let plan = VerifyPlan::new(s, args.shard.as_deref(), "--shard")?;
    crate::output::check_outputs(
        args.out.as_deref(),
        args.junit.as_deref(),
        args.witness_dir.as_deref(),
    )?;
    // A shard runs only the Monte-Carlo phase; the rest is `rled merge`'s.
    crate::budget::verification(
        &mut budget,
        &plan.scenario,
        Some(plan.samples()),
        plan.finishes(),
    )?;
    budget.finish("verify")?;
    let bar = Bar::new(args.json);
    let report = plan.run(args.lanes, &bar)?;
    bar.finish();
    let s = &plan.scenario;
    let code = emit(
        s,
        &report,
        args.out.as_deref(),
        args.junit.as_deref(),
        args.witness_dir.as_deref(),
        args.json,
    )?;
    if !args.json && plan.finishes() {
        if let Some(t) = crate::app::lti_summary(s, &report) {
            print!("{t}");
        }
    }
    Ok(code)
}
