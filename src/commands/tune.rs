//! `rled tune`: search the free gains of each (controller, γ) with the verifier in the
//! loop until `rled verify` no longer falsifies the design at the deployment sampling
//! period, or the budget runs out. Writes `tune.json`, one `tuned-<c>-<γ>.toml` per design
//! (`rled verify --config` on it reproduces the final verdict byte for byte) and that
//! verdict's report `verify-<c>-<γ>.json`; for a single design, `tuned.toml` and
//! `verify.json`.

use crate::output::{json_bytes, write_all_atomic};
use crate::progress::{Bar, Prefixed};
use crate::scenario::Scenario;
use crate::tuning::{DesignTuning, design_scenario, status_of, tune_design};
use clap::Args;
use rled_synth::ControllerKind;
use rled_verify::report::Status;
use rled_verify::tune::Ending;
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// `rled tune` arguments.
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// Scenario file (TOML); default: the built-in paper scenario.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Controllers to tune, comma-separated: rbl, ral (default: those of verify.controllers).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub controllers: Option<Vec<crate::cli::ControllerArg>>,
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

/// `tune.json`.
#[derive(Debug, Serialize)]
pub struct TuneReport {
    /// Bumped whenever a field changes meaning.
    pub schema_version: u32,
    /// `rled <version>`.
    pub tool: String,
    /// `"tune"`.
    pub kind: &'static str,
    /// The scenario as given (with the command-line overrides).
    pub scenario: serde_json::Value,
    /// What the words mean.
    pub evidence: String,
    /// One entry per (sampling period, controller, γ) tuned.
    pub designs: Vec<DesignEntry>,
    /// The γ frontier (`--frontier`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub frontier: Vec<FrontierRow>,
    /// Wall times, s (the only part of the file that depends on the machine).
    pub timings: Timings,
}

/// One tuned design.
#[derive(Debug, Serialize)]
pub struct DesignEntry {
    /// Sampling period, s.
    pub ts: f64,
    /// The tuning.
    #[serde(flatten)]
    pub tuning: DesignTuning,
}

/// The smallest γ not falsified at one sampling period.
#[derive(Debug, Serialize)]
pub struct FrontierRow {
    /// Sampling period, s.
    pub ts: f64,
    /// Controller.
    pub controller: ControllerKind,
    /// With the scenario's gains (`None`: every γ tried was falsified).
    pub start_gamma: Option<f64>,
    /// With tuned gains.
    pub tuned_gamma: Option<f64>,
    /// The γ values tuned for, smallest first: the scan stops at the first one met.
    pub tried: Vec<f64>,
    /// The γ values the scenario's gains were verified at (those tuned for, then larger
    /// ones by verify alone until one is met).
    pub start_tried: Vec<f64>,
}

/// Wall times.
#[derive(Debug, Serialize)]
pub struct Timings {
    /// The whole command, s.
    pub total_s: f64,
    /// Per design tuned.
    pub designs: Vec<DesignTiming>,
}

/// One design's wall times, s, by phase.
#[derive(Debug, Serialize)]
pub struct DesignTiming {
    /// Sampling period, s.
    pub ts: f64,
    /// Controller.
    pub controller: ControllerKind,
    /// `γ`.
    pub gamma: f64,
    /// The whole design (tuning, both verifications, the scenario's runs), s.
    pub total_s: f64,
    /// By phase.
    #[serde(flatten)]
    pub phases: crate::tuning::DesignTimes,
}

/// `rled tune`.
pub fn run(args: &TuneArgs) -> anyhow::Result<ExitCode> {
    // RAYON_NUM_THREADS and --threads against the cores; the work is estimated once the
    // scenario is read (`crate::budget::tuning`).
    let mut budget = crate::budget::Budget::new("tune", args.force_large);
    budget.threads(args.threads)?;
    super::with_threads(args.threads, || run_on_pool(args, budget))
}

fn prepare(args: &TuneArgs) -> anyhow::Result<(Scenario, Vec<ControllerKind>, Vec<f64>)> {
    let mut s = super::load_scenario(args.config.as_deref())?;
    if let Some(ts) = args.ts {
        s.simulation.ts = ts;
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
        s.tune.quick();
        let v = &mut s.verify;
        v.samples = v.samples.min(100);
        v.violation_rate = None;
        v.search.evaluations_per_stage = v.search.evaluations_per_stage.min(20);
        v.search.segments.truncate(3);
        v.search.energy_levels.truncate(2);
        v.sensitivity.samples = 0;
        v.sensitivity.ts.clear();
        v.sensitivity.bisection_steps = v.sensitivity.bisection_steps.min(2);
        v.dissipation = false;
    }
    let controllers: Vec<ControllerKind> = match &args.controllers {
        Some(c) => c.iter().map(|&c| c.into()).collect(),
        None => s
            .verify
            .controllers
            .iter()
            .copied()
            .filter(|c| c.has_gamma())
            .collect(),
    };
    if let Some(c) = controllers.iter().find(|c| !c.has_gamma()) {
        anyhow::bail!(
            "--controllers: {c}: has no γ to tune for (tune rbl or ral; rb is reported by rled verify for comparison)"
        );
    }
    if controllers.is_empty() {
        anyhow::bail!("--controllers: no controller with a γ (rbl, ral) to tune");
    }
    let mut gammas = args
        .gammas
        .clone()
        .unwrap_or_else(|| s.verify.gammas.clone());
    for (i, g) in gammas.iter().enumerate() {
        rled_synth::error::positive(&format!("--gammas[{i}]"), *g)?;
        if gammas[..i].contains(g) {
            anyhow::bail!("--gammas[{i}] = {g}: listed twice");
        }
    }
    if args.frontier {
        // Smallest first: the scan stops at the first γ met (see `run_on_pool`).
        gammas.sort_by(f64::total_cmp);
    }
    if let Some(list) = &args.ts_list {
        for (i, ts) in list.iter().enumerate() {
            rled_synth::error::positive(&format!("--ts-list[{i}]"), *ts)?;
        }
    }
    crate::app::validate(&s)?;
    for &c in &controllers {
        s.tune.validate(c, &s.gains)?;
    }
    if let Some(dir) = &args.out {
        crate::output::check_dir("--out", dir)?;
    }
    Ok((s, controllers, gammas))
}

fn run_on_pool(args: &TuneArgs, mut budget: crate::budget::Budget) -> anyhow::Result<ExitCode> {
    let t0 = Instant::now();
    let (s, controllers, gammas) = prepare(args)?;
    let ts_list = match (&args.ts_list, args.frontier) {
        (Some(l), true) => l.clone(),
        _ => vec![s.simulation.ts],
    };
    let mut all = Vec::new();
    for &ts in &ts_list {
        let mut at_ts = s.clone();
        at_ts.simulation.ts = ts;
        for &c in &controllers {
            for &g in &gammas {
                all.push(design_scenario(&at_ts, c, g));
            }
        }
    }
    crate::budget::tuning(&mut budget, &all, &s.tune)?;
    budget.finish("tune.rounds")?;
    let single = all.len() == 1;
    let mut done = 0;
    let bar = Bar::new(args.json);
    let mut designs = Vec::new();
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut times = Vec::new();
    let mut frontier = Vec::new();
    for &ts in &ts_list {
        let mut at_ts = s.clone();
        at_ts.simulation.ts = ts;
        for &c in &controllers {
            let mut row = FrontierRow {
                ts,
                controller: c,
                start_gamma: None,
                tuned_gamma: None,
                tried: Vec::new(),
                start_tried: Vec::new(),
            };
            for &g in &gammas {
                let ds = design_scenario(&at_ts, c, g);
                if args.frontier && row.tuned_gamma.is_some() {
                    // The frontier scans γ upwards: tuned gains met a smaller γ already,
                    // so only the scenario's gains are still checked, by verify alone.
                    if row.start_gamma.is_some() {
                        break;
                    }
                    row.start_tried.push(g);
                    if passed(&crate::app::verify(&ds, &bar)?) {
                        row.start_gamma = Some(g);
                    }
                    continue;
                }
                let t = Instant::now();
                done += 1;
                let label = if args.frontier {
                    format!("{c} γ = {g}, ts = {ts} s (design {done})")
                } else {
                    format!("{c} γ = {g}, ts = {ts} s ({done}/{})", all.len())
                };
                let progress = Prefixed {
                    inner: &bar,
                    prefix: label.clone(),
                };
                let (mut tuning, text) = tune_design(&ds, &s.tune, &progress)?;
                bar.note(&format!(
                    "rled tune: {label}: {} in {:.0} s",
                    match tuning.ending {
                        Ending::NotFalsified => "design found, not falsified",
                        Ending::BudgetSpent => "budget spent, still falsified",
                    },
                    t.elapsed().as_secs_f64()
                ));
                times.push(DesignTiming {
                    ts,
                    controller: c,
                    gamma: g,
                    total_s: t.elapsed().as_secs_f64(),
                    phases: tuning.times.clone(),
                });
                row.tried.push(g);
                row.start_tried.push(g);
                if passed(&tuning.start_verify) && row.start_gamma.is_none() {
                    row.start_gamma = Some(g);
                }
                // Found means the tuning ended on a design nothing falsified: a budget-spent
                // design still violates on a pool disturbance (an earlier attack's witness)
                // even where the final verify's own samples miss it.
                if tuning.ending == Ending::NotFalsified {
                    row.tuned_gamma = Some(g);
                }
                if single {
                    // One design: the names the README and `rled verify --config` use.
                    tuning.tuned_file = "tuned.toml".into();
                    tuning.verify_file = "verify.json".into();
                } else if args.frontier {
                    tuning.tuned_file = format!("ts{ts}-{}", tuning.tuned_file);
                    tuning.verify_file = format!("ts{ts}-{}", tuning.verify_file);
                }
                files.push((
                    tuning.tuned_file.clone(),
                    tuned_toml(&tuning, &text).into_bytes(),
                ));
                files.push((
                    tuning.verify_file.clone(),
                    json_bytes(&tuning.final_verify)?,
                ));
                designs.push(DesignEntry { ts, tuning });
            }
            if args.frontier {
                frontier.push(row);
            }
        }
    }
    bar.finish();
    let report = TuneReport {
        schema_version: 1,
        tool: format!("rled {}", env!("CARGO_PKG_VERSION")),
        kind: "tune",
        scenario: serde_json::to_value(&s)?,
        evidence: "not falsified = no validated counter-example in N Monte-Carlo samples of verify.distribution (violation rate bounded by Clopper-Pearson at confidence 1 - beta) and the worst-case search's budget; sampled evidence, never a proof".into(),
        designs,
        frontier,
        timings: Timings {
            total_s: t0.elapsed().as_secs_f64(),
            designs: times,
        },
    };
    if let Some(dir) = &args.out {
        files.push(("tune.json".into(), json_bytes(&report)?));
        let refs: Vec<(&str, Vec<u8>)> =
            files.iter().map(|(n, b)| (n.as_str(), b.clone())).collect();
        write_all_atomic(dir, &refs)?;
    }
    if args.json {
        print!("{}", String::from_utf8(json_bytes(&summary(&report))?)?);
    } else {
        print!("{}", human(&report));
        if let Some(dir) = &args.out {
            println!("wrote {}/tune.json and the tuned scenarios", dir.display());
        }
    }
    let all_found = report
        .designs
        .iter()
        .all(|d| d.tuning.ending == Ending::NotFalsified);
    Ok(if all_found || args.frontier {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// Whether a verify report's only design was not falsified.
fn passed(r: &rled_verify::report::Report) -> bool {
    status_of(r) == Some(Status::NotFalsified)
}

fn tuned_toml(t: &DesignTuning, text: &str) -> String {
    format!(
        "# rled tune: {} with γ = {} ({}); the spec is the input scenario's.\n# Replay the final verdict: rled verify --config THIS_FILE\n{text}",
        t.controller,
        t.gamma,
        match t.ending {
            Ending::NotFalsified => "not falsified by the final verify",
            Ending::BudgetSpent => "budget spent: the best design found, still falsified",
        }
    )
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
        o.push_str(&format!("  tuned gains: {}\n", words(&t.final_verify)));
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
