//! `rled verify`: Monte-Carlo and worst-case tests of `‖z‖_T ≤ γ‖w‖_T + ε0` per
//! controller and `γ`, a JSON report, JUnit XML, exit 1 if any design is falsified.

use crate::app::{complete, header, replay_scenario, validate, with_systems};
use crate::output::{json_bytes, write_set};
use crate::progress::Bar;
use crate::scenario::Scenario;
use anyhow::Context;
use clap::Args;
use rled_synth::error::SynthError;
use rled_verify::report::{Candidate, DesignReport, Report, Row, Status};
use rled_verify::{Progress, RowsKept, TestSystem};
use std::path::{Path, PathBuf};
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
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Controllers, comma-separated (overrides verify.controllers).
    #[arg(long, value_name = "LIST", value_delimiter = ',', value_parser = crate::cli::parse_controller)]
    pub controllers: Option<Vec<crate::cli::ControllerArg>>,
    /// γ values, comma-separated (overrides verify.gammas).
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        allow_hyphen_values = true,
        value_parser = crate::cli::parse_list_number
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
    /// Monte-Carlo samples simulated together in SIMD lanes: 1, 2, 4 or 8 (default 1); the
    /// report does not depend on it.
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
        _ => Err("must be 1, 2, 4 or 8 (samples per SIMD pass)".into()),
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
    if let Some(e) = a.energy_max {
        v.distribution.energy_max = e;
    }
    if a.all_rows {
        v.rows = RowsKept::All;
    }
    if let Some(ts) = a.ts {
        s.simulation.ts = ts;
    }
}

/// Parse `K/N` (1 ≤ K ≤ N).
pub fn parse_shard(text: &str) -> Result<(u64, u64), SynthError> {
    let bad = |why: &str| SynthError::new("--shard", text, why.to_string());
    let (k, n) = text
        .split_once('/')
        .ok_or_else(|| bad("must be K/N, e.g. 2/4"))?;
    let k: u64 = k
        .trim()
        .parse()
        .map_err(|_| bad("K must be a whole number"))?;
    let n: u64 = n
        .trim()
        .parse()
        .map_err(|_| bad("N must be a whole number"))?;
    if n == 0 || k == 0 || k > n {
        return Err(bad("K must lie between 1 and N"));
    }
    Ok((k, n))
}

/// `rled verify`.
pub fn run(args: &VerifyArgs) -> anyhow::Result<ExitCode> {
    let mut budget = crate::budget::Budget::new("verify", args.force_large);
    budget.threads(args.threads)?;
    super::with_threads(args.threads, || run_on_pool(args, budget))
}

fn run_on_pool(args: &VerifyArgs, mut budget: crate::budget::Budget) -> anyhow::Result<ExitCode> {
    let mut s = super::load_scenario(args.config.as_deref())?;
    apply_overrides(&mut s, args);
    validate(&s)?;
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    let n = s.verify.sample_count();
    let in_shard = match shard {
        Some((k, m)) => n / m + u64::from(n % m >= k),
        None => n,
    };
    crate::output::check_outputs(
        args.out.as_deref(),
        args.junit.as_deref(),
        args.witness_dir.as_deref(),
    )?;
    // A shard runs only the Monte-Carlo phase; the rest is `rled merge`'s.
    crate::budget::verification(&mut budget, &s, Some(in_shard), shard.is_none())?;
    budget.finish("verify")?;
    let indices: Vec<u64> = match shard {
        Some((k, m)) => (0..n).filter(|i| i % m == k - 1).collect(),
        None => (0..n).collect(),
    };
    let bar = Bar::new(args.json);
    bar.phase("monte carlo", indices.len() as u64);
    let rows = with_systems(&s, |sys| {
        let exec = rled_verify::Exec::detect().with_lanes(args.lanes);
        Ok(rled_verify::run_samples_with(
            sys, &s.verify, &indices, &bar, &exec,
        ))
    })?;
    let report = match shard {
        Some((k, m)) => {
            let designs = with_systems(&s, |sys| {
                Ok(sys
                    .iter()
                    .zip(rows)
                    .map(|(d, rows)| shard_design(*d, rows))
                    .collect())
            })?;
            header(&s, Some(format!("{k}/{m}")), designs)?
        }
        None => complete(&s, rows, &bar)?,
    };
    bar.finish();
    let code = emit(
        &s,
        &report,
        args.out.as_deref(),
        args.junit.as_deref(),
        args.witness_dir.as_deref(),
        args.json,
    )?;
    if !args.json && shard.is_none() {
        if let Some(t) = crate::app::lti_summary(&s, &report) {
            print!("{t}");
        }
    }
    Ok(code)
}

fn shard_design(d: &dyn TestSystem, rows: Vec<Row>) -> DesignReport {
    let (ts, substeps) = d.sampling();
    DesignReport {
        controller: d.controller(),
        gamma: d.gamma(),
        eps0: d.eps0(),
        ts,
        substeps,
        rows,
        monte_carlo: None,
        dissipation: None,
        search: None,
        candidates: Vec::new(),
        gain_lower_bound: None,
        sensitivity: None,
        verdict: None,
    }
}

/// Write the report, JUnit and witnesses; print; the exit code from the verdicts.
pub fn emit(
    s: &Scenario,
    report: &Report,
    out: Option<&Path>,
    junit: Option<&Path>,
    witness_dir: Option<&Path>,
    json: bool,
) -> anyhow::Result<ExitCode> {
    // Everything is rendered first, then written together (or not at all).
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    if let Some(p) = out {
        files.push((p.to_path_buf(), json_bytes(report)?));
    }
    if let Some(p) = junit {
        files.push((p.to_path_buf(), junit_xml(report).into_bytes()));
    }
    let mut written = Vec::new();
    if let Some(dir) = witness_dir {
        for d in &report.designs {
            if let Some(w) = d.verdict.as_ref().and_then(|v| v.witness.as_ref()) {
                let path = dir.join(witness_name(d));
                files.push((path.clone(), witness_toml(s, w)?.into_bytes()));
                written.push(path);
            }
        }
    }
    write_set(&files)?;
    if let Some(d) = witness_dir {
        // An empty witness directory still says "no witness".
        std::fs::create_dir_all(d)
            .with_context(|| format!("cannot create directory {}", d.display()))?;
    }
    if json {
        print!("{}", String::from_utf8(json_bytes(report)?)?);
    } else {
        print!("{}", human(report));
        for (what, p) in [("report", out), ("JUnit XML", junit)] {
            if let Some(p) = p {
                println!("wrote {what} to {}", p.display());
            }
        }
        for p in &written {
            println!(
                "wrote witness {} (replay: rled simulate --config {})",
                p.display(),
                p.display()
            );
        }
    }
    let falsified = report.designs.iter().any(|d| {
        d.verdict
            .as_ref()
            .is_some_and(|v| v.status == Status::Falsified)
    });
    Ok(if falsified {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// `witness-<controller>-<γ>.toml`.
pub fn witness_name(d: &DesignReport) -> String {
    format!(
        "witness-{}-{}.toml",
        d.controller,
        d.gamma.map_or("inf".into(), |g| g.to_string())
    )
}

/// A scenario that `rled simulate --config` runs to reproduce the witness exactly.
pub fn witness_toml(s: &Scenario, w: &Candidate) -> anyhow::Result<String> {
    let r = replay_scenario(
        s,
        &w.controller,
        w.gamma,
        w.payload,
        &w.disturbance,
        w.ts,
        w.substeps,
        w.horizon,
    )?;
    Ok(format!(
        "# rled verify witness: {} with γ = {:?} violates ‖z‖_T ≤ γ‖w‖_T + ε0\n# ({}; eps0_required = {:?}, {:?} with {} substeps).\n# Replay: rled simulate --config THIS_FILE\n{}",
        w.controller,
        w.gamma,
        w.source,
        w.eps0_required,
        w.fine_eps0_required,
        2 * w.substeps,
        toml::to_string(&r)?
    ))
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn design_name(d: &DesignReport) -> String {
    match d.gamma {
        Some(g) => format!("{} gamma={g}", d.controller),
        None => format!("{} (gamma = inf, comparison)", d.controller),
    }
}

/// JUnit XML: one test case per design; a falsified design is a failure.
pub fn junit_xml(r: &Report) -> String {
    let fails = r
        .designs
        .iter()
        .filter(|d| {
            d.verdict
                .as_ref()
                .is_some_and(|v| v.status == Status::Falsified)
        })
        .count();
    let mut o = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuite name=\"rled verify\" tests=\"{}\" failures=\"{fails}\" errors=\"0\">\n",
        r.designs.len()
    );
    for d in &r.designs {
        o.push_str(&format!(
            "  <testcase classname=\"rled.verify\" name=\"{}\">\n",
            xml(&design_name(d))
        ));
        if let Some(v) = &d.verdict {
            let text = verdict_line(d);
            match v.status {
                Status::Falsified => o.push_str(&format!(
                    "    <failure message=\"falsified\">{}</failure>\n",
                    xml(&text)
                )),
                _ => o.push_str(&format!("    <system-out>{}</system-out>\n", xml(&text))),
            }
        }
        o.push_str("  </testcase>\n");
    }
    o.push_str("</testsuite>\n");
    o
}

fn opt(x: Option<f64>) -> String {
    x.map_or("n/a".into(), |v| format!("{v:.3e}"))
}

fn verdict_line(d: &DesignReport) -> String {
    let Some(v) = &d.verdict else {
        return "shard (no verdict)".into();
    };
    let mc = d.monte_carlo.as_ref();
    let sens = d.sensitivity.as_ref().map_or(String::new(), |s| {
        let per_ts: Vec<String> = s
            .rows
            .iter()
            .filter_map(|r| {
                let (n, k, u) = (r.mc_samples?, r.mc_violations?, r.mc_violation_upper?);
                Some(format!("ts {:.1e}: k = {k}/{n}, p ≤ {u:.3}", r.ts))
            })
            .collect();
        format!(
            "; sampling margin: largest ts not falsified {} (smallest falsified {}){}",
            opt(s.largest_not_falsified_ts),
            opt(s.smallest_falsified_ts),
            if per_ts.is_empty() {
                String::new()
            } else {
                format!("; Monte Carlo at {}", per_ts.join(", "))
            }
        )
    });
    match v.status {
        Status::ComparisonOnly => format!(
            "comparison only (no γ): N = {}, γ_eff max {:.3e}, lower bound on the gain {:.3e}",
            v.samples,
            mc.map_or(0.0, |m| m.gamma_eff.max),
            v.gain_lower_bound
        ),
        Status::Falsified => {
            let w = v.witness.as_ref();
            format!(
                "FALSIFIED by {} (payload {:.4} kg): eps0_required {} > ε0 = {:.4e}, {} with twice the substeps; N = {}, k = {}; lower bound on the gain {:.3e}{sens}",
                w.map_or("?", |w| w.source.as_str()),
                w.map_or(0.0, |w| w.payload),
                opt(w.and_then(|w| w.eps0_required)),
                d.eps0,
                opt(w.and_then(|w| w.fine_eps0_required)),
                v.samples,
                v.violations.unwrap_or(0),
                v.gain_lower_bound
            )
        }
        Status::NotFalsified => format!(
            "not falsified: N = {}, k = {}, violation rate ≤ {} at confidence 1 − {} (this distribution only); {} search runs; lower bound on the gain {:.3e}{sens}",
            v.samples,
            v.violations.unwrap_or(0),
            opt(v.violation_rate_upper),
            v.beta,
            v.search_evaluations,
            v.gain_lower_bound
        ),
    }
}

/// The short human summary.
pub fn human(r: &Report) -> String {
    let mut o = String::new();
    if let Some(k) = &r.shard {
        o.push_str(&format!(
            "shard {k} of N = {} samples: {} rows per design; combine with `rled merge`\n",
            r.samples,
            r.designs.first().map_or(0, |d| d.rows.len())
        ));
        return o;
    }
    o.push_str(&format!(
        "rled verify: N = {} samples per design, seed {}\n",
        r.samples, r.seed
    ));
    for d in &r.designs {
        o.push_str(&format!("{:<32} {}\n", design_name(d), verdict_line(d)));
        if let Some(ds) = &d.dissipation {
            o.push_str(&format!(
                "{:<32} (30) integrated fails on {} of {} runs; {}\n",
                "",
                ds.runs_integrated_violated,
                ds.runs,
                ds.diagnosis.first().map_or("", |s| s.as_str())
            ));
        }
    }
    o
}
