//! `rled report REPORT.json --out DIR`: the figures and the single-file HTML page of a
//! verify report — histograms of `gamma_eff` with γ marked, the worst-case witness `w(t)`
//! with the response it causes (replayed here, since a report stores the signal, not the
//! trace), the gain against the sampling period, and the verdicts with their statistics.

use crate::output::{json_bytes, write_all_atomic};
use crate::scenario::Scenario;
use anyhow::Context;
use clap::Args;
use rayon::prelude::*;
use rled_reports::NamedFigure;
use rled_reports::html::{Block, document};
use rled_reports::page::{Rendered, render};
use rled_reports::verification::{
    WitnessRun, design_name, dissipation_notes, report_figures, verdict_table, witness_choices,
    witness_figures,
};
use rled_verify::RunOptions;
use rled_verify::report::Report;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `rled report` arguments.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A report written by `rled verify --out` (or `rled merge`, or `verify.json` of
    /// `rled reproduce`).
    #[arg(value_name = "REPORT.json")]
    pub report: PathBuf,
    /// Directory for index.html, figures/ and traces/ (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Worker threads (default: all cores, or RAYON_NUM_THREADS); the result does not
    /// depend on it.
    #[arg(long, value_name = "N", value_parser = super::parse_threads, allow_hyphen_values = true)]
    pub threads: Option<usize>,
}

/// Read and check a verify report.
pub fn load_report(path: &Path) -> anyhow::Result<Report> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read report {}", path.display()))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a JSON document", path.display()))?;
    if value.get("periods").is_some() && value.get("verify").is_some() {
        anyhow::bail!(
            "{}: this is the summary of `rled reproduce`; draw its verify report instead (verify.json beside it)",
            path.display()
        );
    }
    let report: Report = serde_json::from_value(value)
        .with_context(|| format!("{}: not a verify report", path.display()))?;
    if report.schema_version != rled_verify::SCHEMA_VERSION {
        anyhow::bail!(
            "{}: schema_version = {}: this rled reads version {}",
            path.display(),
            report.schema_version,
            rled_verify::SCHEMA_VERSION
        );
    }
    if report.shard.is_some() {
        anyhow::bail!(
            "{}: shard = {:?}: a shard report has no statistics; combine the shards with `rled merge` first",
            path.display(),
            report.shard
        );
    }
    Ok(report)
}

/// The scenario stored in a report.
pub fn report_scenario(path: &Path, r: &Report) -> anyhow::Result<Scenario> {
    let s = Scenario::from_json(r.scenario.clone())
        .with_context(|| format!("{}: scenario", path.display()))?;
    s.validate()
        .with_context(|| format!("{}: scenario", path.display()))?;
    Ok(s)
}

/// Replay each design's worst case (validated counter-example, else the search's best)
/// with a trace row at every sample instant.
pub fn replay_witnesses(s: &Scenario, r: &Report) -> anyhow::Result<Vec<WitnessRun>> {
    let choices = witness_choices(r);
    choices
        .into_par_iter()
        .map(|c| {
            let d = r
                .designs
                .iter()
                .find(|d| rled_reports::verification::design_id(d) == c.design)
                .context("witness without a design")?;
            let horizon = c
                .horizon
                .unwrap_or_else(|| s.verify.distribution.run_horizon());
            let mut w = crate::app::replay_scenario(
                s,
                &d.controller,
                d.gamma,
                c.payload,
                &c.disturbance,
                c.ts,
                c.substeps,
                horizon,
            )?;
            w.simulation.trace_every = 1;
            let (_, trace) = crate::app::run_scenario(
                &w,
                RunOptions {
                    trace: true,
                    dissipation: false,
                },
            )?;
            Ok(WitnessRun {
                name: design_name(d),
                gamma: d.gamma.unwrap_or(f64::NAN),
                eps0: d.eps0,
                q: (w.gains.q1, w.gains.q2),
                trace: trace.context("no trace")?,
                choice: c,
            })
        })
        .collect()
}

/// Render figures in parallel (order kept).
pub fn render_all(figs: &[NamedFigure]) -> anyhow::Result<Vec<Rendered>> {
    figs.par_iter()
        .map(|f| render(f).map_err(anyhow::Error::from))
        .collect()
}

/// The files of a set of rendered figures, for `write_all_atomic` into `figures/`.
pub fn figure_files(r: &[Rendered]) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::with_capacity(2 * r.len());
    for f in r {
        out.push((format!("{}.svg", f.stem), f.svg.clone().into_bytes()));
        out.push((format!("{}.png", f.stem), f.png.clone()));
    }
    out
}

/// Write `(name, bytes)` files into `dir` atomically.
pub fn write_files(dir: &Path, files: &[(String, Vec<u8>)]) -> anyhow::Result<()> {
    let refs: Vec<(&str, Vec<u8>)> = files.iter().map(|(n, b)| (n.as_str(), b.clone())).collect();
    write_all_atomic(dir, &refs)
}

/// Fail early (exit 2, nothing written) if DIR exists and is not a directory.
pub fn check_out_dir(dir: &Path) -> anyhow::Result<()> {
    if dir.exists() && !dir.is_dir() {
        anyhow::bail!("--out {}: exists and is not a directory", dir.display());
    }
    Ok(())
}

/// The verify part of a page: verdict table, dissipation notes, histograms, witnesses,
/// sensitivity; and the rendered figures and witness traces to write.
#[derive(Debug)]
pub struct VerifySection {
    /// Page blocks.
    pub blocks: Vec<Block>,
    /// Rendered figures.
    pub figures: Vec<Rendered>,
    /// `traces/witness-<design>.csv`.
    pub traces: Vec<(String, Vec<u8>)>,
}

/// Build the verify section of a page.
pub fn verify_section(s: &Scenario, r: &Report) -> anyhow::Result<VerifySection> {
    let witnesses = replay_witnesses(s, r)?;
    let mut figs = report_figures(r);
    for w in &witnesses {
        figs.extend(witness_figures(w));
    }
    let figures = render_all(&figs)?;
    let mut blocks = vec![
        Block::Paragraph(format!(
            "N = {} Monte-Carlo samples per design (seed {}; {}), {}; the spec tested is ‖z‖_T ≤ γ‖w‖_T + ε0 for every prefix T. Sampled evidence never says \"verified\": \"not falsified\" is a statement about this distribution and this search.",
            r.samples, r.seed, r.seeding, r.tool
        )),
        verdict_table(r),
    ];
    blocks.extend(dissipation_notes(r));
    fn find<'a>(figures: &'a [Rendered], p: &'a str) -> impl Iterator<Item = &'a Rendered> {
        figures.iter().filter(move |f| f.stem.starts_with(p))
    }
    blocks.push(Block::Heading("Distribution of the achieved gain".into()));
    blocks.extend(find(&figures, "hist-").map(Rendered::block));
    blocks.push(Block::Heading("Worst cases".into()));
    for w in &witnesses {
        blocks.push(Block::Paragraph(format!(
            "{}: {}.",
            w.name, w.choice.source
        )));
    }
    blocks.extend(find(&figures, "witness-").map(Rendered::block));
    blocks.push(Block::Heading("Gain against the sampling period".into()));
    blocks.extend(find(&figures, "sensitivity-").map(Rendered::block));
    let traces = witnesses
        .iter()
        .map(|w| {
            (
                format!("witness-{}.csv", w.choice.design),
                // Every 5th sample instant keeps the file small; the figures use all.
                rled_verify::Trace {
                    columns: w.trace.columns.clone(),
                    rows: w.trace.rows.iter().step_by(5).cloned().collect(),
                }
                .to_csv()
                .into_bytes(),
            )
        })
        .collect();
    Ok(VerifySection {
        blocks,
        figures,
        traces,
    })
}

/// Links to files beside the page.
pub fn links(files: &[String]) -> Block {
    Block::Links(files.iter().map(|f| (f.clone(), f.clone())).collect())
}

/// `rled report`.
pub fn run(args: &ReportArgs) -> anyhow::Result<ExitCode> {
    super::with_threads(args.threads, || run_on_pool(args))
}

fn run_on_pool(args: &ReportArgs) -> anyhow::Result<ExitCode> {
    check_out_dir(&args.out)?;
    let report = load_report(&args.report)?;
    let s = report_scenario(&args.report, &report)?;
    let sec = verify_section(&s, &report)?;
    let mut listed: Vec<String> = vec!["report.json".into()];
    listed.extend(sec.traces.iter().map(|(n, _)| format!("traces/{n}")));
    for f in &sec.figures {
        listed.push(format!("figures/{}.png", f.stem));
        listed.push(format!("figures/{}.svg", f.stem));
    }
    let mut blocks = vec![Block::Heading("Scenario".into())];
    blocks.push(Block::Pre(toml::to_string(&s)?));
    blocks.push(Block::Heading("Verdicts".into()));
    blocks.extend(sec.blocks);
    blocks.push(Block::Heading("Files".into()));
    blocks.push(links(&listed));
    let html = document(
        &format!("rled verify report ({})", args.report.display()),
        &blocks,
    );
    write_files(&args.out.join("figures"), &figure_files(&sec.figures))?;
    write_files(&args.out.join("traces"), &sec.traces)?;
    write_files(
        &args.out,
        &[
            ("report.json".into(), json_bytes(&report)?),
            ("index.html".into(), html.into_bytes()),
        ],
    )?;
    println!(
        "wrote {}/index.html, {} figures (PNG and SVG) in {}/figures, {} witness traces",
        args.out.display(),
        sec.figures.len(),
        args.out.display(),
        sec.traces.len()
    );
    Ok(ExitCode::SUCCESS)
}
