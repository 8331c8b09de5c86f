//! `rled tune`: search the free gains of each (controller, γ) with the verifier in the
//! loop until `rled verify` no longer falsifies the design at the deployment sampling
//! period, or the budget runs out. Writes `tune.json`, one `tuned-<c>-<γ>.toml` per design
//! (`rled verify --config` on it reproduces the final verdict byte for byte) and that
//! verdict's report `verify-<c>-<γ>.json`; for a single design, `tuned.toml` and
//! `verify.json`.

use crate::output::{json_bytes, write_all_atomic};
use crate::progress::Bar;
use crate::tuning::{TunePlan, TuneReport};
use clap::Args;
use rled_verify::report::Status;
use rled_verify::tune::Ending;
use std::path::PathBuf;
use std::process::ExitCode;

/// `rled tune` arguments.
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// Scenario file (TOML); default: the built-in paper scenario.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Controllers to tune, comma-separated: rbl, ral (default: those of verify.controllers).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub controllers: Option<Vec<super::ControllerArg>>,
    /// γ values, comma-separated (default: verify.gammas).
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub gammas: Option<Vec<f64>>,
    /// Deployment sampling period, s (overrides simulation.ts).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub ts: Option<f64>,
    /// Voltage limit per motor, V, comma-separated (overrides
    /// simulation.measurement.voltage_limit); the loop saturates there.
    #[arg(
        long,
        value_name = "V1,V2,…",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub voltage_limit: Option<Vec<f64>>,
    /// CMA-ES rounds at most (overrides tune.rounds).
    #[arg(long, value_name = "N")]
    pub budget: Option<usize>,
    /// Seed of the search (overrides tune.seed).
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Small budgets for the search and the verifications (tests, CI): fewer rounds, a
    /// smaller pool, 100 Monte-Carlo samples, a shorter search, no sensitivity samples.
    #[arg(long)]
    pub quick: bool,
    /// The γ frontier: per sampling period of --ts-list, the smallest γ of --gammas whose
    /// design (the scenario's gains, or tuned ones) is not falsified.
    #[arg(long)]
    pub frontier: bool,
    /// Sampling periods of the frontier, s, comma-separated.
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        allow_hyphen_values = true,
        requires = "frontier"
    )]
    pub ts_list: Option<Vec<f64>>,
    /// Write tune.json, the tuned scenarios and their verify reports into this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the summary as JSON on standard output.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: all cores, or RAYON_NUM_THREADS); the result does not
    /// depend on it.
    #[arg(long, value_name = "N", value_parser = super::parse_threads, allow_hyphen_values = true)]
    pub threads: Option<usize>,
    /// Lift the resource limits (see `Limits` in the README) for a job that exceeds them.
    #[arg(long)]
    pub force_large: bool,
}

/// `rled tune`.
pub fn run(args: &TuneArgs) -> crate::Result<ExitCode> {
    // RAYON_NUM_THREADS and --threads against the cores; the work is estimated once the
    // scenario is read (`crate::budget::tuning`).
    let mut budget = crate::budget::Budget::new("tune", args.force_large);
    budget.threads(args.threads)?;
    super::with_threads(args.threads, || run_on_pool(args, budget))
}

fn prepare(args: &TuneArgs) -> crate::Result<TunePlan> {
    let mut s = super::load_scenario(args.config.as_deref())?;
    if let Some(ts) = args.ts {
        s.simulation.set_ts(ts);
    }
    if let Some(v) = &args.voltage_limit {
        s.simulation.measurement.voltage_limit = Some(v.clone());
    }
    if let Some(n) = args.budget {
        s.tune.rounds = n;
    }
    if let Some(x) = args.seed {
        s.tune.seed = x;
    }
    if args.quick {
        crate::tuning::quick(&mut s);
    }
    let plan = TunePlan::new(
        s,
        args.controllers
            .as_ref()
            .map(|c| c.iter().map(|&c| c.into()).collect()),
        args.gammas.clone(),
        args.frontier,
        args.ts_list.clone(),
        "--",
    )?;
    if let Some(dir) = &args.out {
        crate::output::check_dir("--out", dir)?;
    }
    Ok(plan)
}

fn run_on_pool(args: &TuneArgs, mut budget: crate::budget::Budget) -> crate::Result<ExitCode> {
    let plan = prepare(args)?;
    crate::budget::tuning(&mut budget, &plan.designs(), &plan.scenario.tune)?;
    budget.finish("tune.rounds")?;
    let bar = Bar::new(args.json);
    let run = crate::tuning::run(&plan, &bar, &|line| bar.note(line))?;
    bar.finish();
    if let Some(dir) = &args.out {
        let refs: Vec<(&str, Vec<u8>)> = run
            .files
            .iter()
            .map(|(n, b)| (n.as_str(), b.clone()))
            .collect();
        write_all_atomic(dir, &refs)?;
    }
    let report = &run.report;
    if args.json {
        print!("{}", String::from_utf8(json_bytes(&summary(report))?)?);
    } else {
        print!("{}", human(report));
        if let Some(dir) = &args.out {
            println!("wrote {}/tune.json and the tuned scenarios", dir.display());
        }
    }
    // A frontier scans γ upwards, so the designs below its γ are expected to fail: it
    // fails only where no γ of the list is met at some sampling period.
    let met = if plan.frontier {
        run.frontier_complete()
    } else {
        run.all_found()
    };
    Ok(if met {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The `--json` summary: per design the verdicts and the tuned gains, without the pool
/// history and the embedded reports.
fn summary(r: &TuneReport) -> serde_json::Value {
    let designs: Vec<serde_json::Value> = r
        .designs
        .iter()
        .map(|d| {
            let t = &d.tuning;
            serde_json::json!({
                "ts": d.ts,
                "controller": t.controller,
                "gamma": t.gamma,
                "eps0": t.eps0,
                "ending": t.ending,
                "start": verdict_json(&t.start_verify),
                "tuned": verdict_json(&t.final_verify),
                "certifications": t.certifications,
                "selection": t.selection,
                "free": t.free.iter().map(|f| &f.name).collect::<Vec<_>>(),
                "start_values": t.free.iter().map(|f| f.start).collect::<Vec<_>>(),
                "tuned_values": t.best,
                "peak_voltage": {"start": t.nominal_run.start.peak_voltage, "tuned": t.nominal_run.tuned.peak_voltage},
                "steady_state": {"start": t.nominal_run.start.steady_state, "tuned": t.nominal_run.tuned.steady_state},
                "runs": t.runs,
                "tuned_file": t.tuned_file,
            })
        })
        .collect();
    serde_json::json!({
        "schema_version": r.schema_version,
        "tool": r.tool,
        "evidence": r.evidence,
        "designs": designs,
        "frontier": r.frontier,
    })
}

fn verdict_json(r: &rled_verify::report::Report) -> serde_json::Value {
    let Some(d) = r.designs.first() else {
        return serde_json::Value::Null;
    };
    let v = d.verdict.as_ref();
    serde_json::json!({
        "status": v.map(|v| v.status),
        "samples": v.map(|v| v.samples),
        "violations": v.and_then(|v| v.violations),
        "violation_rate_upper": v.and_then(|v| v.violation_rate_upper),
        "beta": v.map(|v| v.beta),
        "search_evaluations": v.map(|v| v.search_evaluations),
        "gain_lower_bound": v.map(|v| v.gain_lower_bound),
    })
}

fn words(r: &rled_verify::report::Report) -> String {
    let Some(v) = r.designs.first().and_then(|d| d.verdict.as_ref()) else {
        return "no verdict".into();
    };
    let rate = v
        .violation_rate_upper
        .map_or("n/a".into(), |u| format!("{u:.3}"));
    match v.status {
        Status::NotFalsified => format!(
            "not falsified with N = {} samples (k = {}, rate ≤ {rate} at confidence 1 − {}) and {} search runs; gain ≥ {:.3}",
            v.samples,
            v.violations.unwrap_or(0),
            v.beta,
            v.search_evaluations,
            v.gain_lower_bound
        ),
        Status::Falsified => format!(
            "FALSIFIED (N = {}, k = {}; gain ≥ {:.3})",
            v.samples,
            v.violations.unwrap_or(0),
            v.gain_lower_bound
        ),
        Status::ComparisonOnly => "comparison only".into(),
    }
}

/// Where a design's verdict comes from: the certifications spent (their seeds) and the
/// selection verifies on the scenario's seed.
fn evidence_trail(t: &crate::tuning::DesignTuning) -> String {
    let seeds: Vec<String> = t
        .certifications
        .iter()
        .map(|c| {
            format!(
                "{}{}",
                c.seed,
                if c.status == Status::Falsified {
                    " (falsified)"
                } else {
                    ""
                }
            )
        })
        .collect();
    let rejected = if t.selection.rejected_rounds.is_empty() {
        String::new()
    } else {
        let r: Vec<String> = t
            .selection
            .rejected_rounds
            .iter()
            .map(|r| r.to_string())
            .collect();
        format!(", rejecting the incumbents of rounds {}", r.join(", "))
    };
    format!(
        "{} certification{} on seed{} {}; selection: {} verif{} on verify.seed{rejected}",
        seeds.len(),
        if seeds.len() == 1 { "" } else { "s" },
        if seeds.len() == 1 { "" } else { "s" },
        seeds.join(", "),
        t.selection.verifies,
        if t.selection.verifies == 1 {
            "y"
        } else {
            "ies"
        },
    )
}

/// A list, or `none (diverged)` for a run without steady-state figures.
fn opt_list(xs: &Option<Vec<f64>>) -> String {
    xs.as_deref().map_or("none (diverged)".into(), list)
}

fn list(xs: &[f64]) -> String {
    let v: Vec<String> = xs.iter().map(|x| format!("{x:.3}")).collect();
    format!("[{}]", v.join(", "))
}

/// The human summary.
fn human(r: &TuneReport) -> String {
    let mut o = String::from("rled tune (sampled evidence, never a proof)\n");
    for d in &r.designs {
        let t = &d.tuning;
        o.push_str(&format!(
            "{} γ = {} at ts = {} s (ε0 = {:.4e} pinned): {}\n",
            t.controller,
            t.gamma,
            d.ts,
            t.eps0,
            match t.ending {
                Ending::NotFalsified => "design found",
                Ending::BudgetSpent => "budget spent, no design found",
            }
        ));
        o.push_str(&format!("  given gains: {}\n", words(&t.start_verify)));
        o.push_str(&format!(
            "  tuned gains, certification on fresh samples: {}\n",
            words(&t.final_verify)
        ));
        o.push_str(&format!("    {}\n", evidence_trail(t)));
        if t.ending == Ending::BudgetSpent && t.best_score.violations > 0 {
            o.push_str(&format!(
                "    and it violates the spec on {} of the pool's {} disturbances (witnesses of earlier attacks; {} diverged): no design\n",
                t.best_score.violations,
                t.rounds.last().map_or(0, |r| r.pool),
                t.best_score.diverged
            ));
        }
        for (f, v) in t.free.iter().zip(&t.best) {
            let edge = if *v <= f.lower * (1.0 + 1e-9) || *v >= f.upper * (1.0 - 1e-9) {
                "  (at the box's edge)"
            } else {
                ""
            };
            o.push_str(&format!(
                "    {:<12} {:>11.4e} -> {:>11.4e}   box [{:.3e}, {:.3e}]{edge}\n",
                f.name, f.start, v, f.lower, f.upper
            ));
        }
        o.push_str(&format!(
            "  scenario's w: peak |v| {} V -> {} V; steady-state max|e| {} -> {} rad\n",
            list(&t.nominal_run.start.peak_voltage),
            list(&t.nominal_run.tuned.peak_voltage),
            opt_list(&t.nominal_run.start.steady_state.max_abs_e),
            opt_list(&t.nominal_run.tuned.steady_state.max_abs_e)
        ));
        o.push_str(&format!(
            "  {} rounds, {} simulations; replay: rled verify --config {}\n",
            t.rounds.len(),
            t.runs,
            t.tuned_file
        ));
    }
    if !r.frontier.is_empty() {
        o.push_str("γ frontier (smallest γ not falsified):\n");
        for f in &r.frontier {
            let g = |x: Option<f64>| x.map_or("none".into(), |g| g.to_string());
            o.push_str(&format!(
                "  ts = {} s  {}: given gains {}, tuned {}\n",
                f.ts,
                f.controller,
                g(f.start_gamma),
                g(f.tuned_gamma)
            ));
        }
    }
    o
}
