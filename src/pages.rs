//! The pieces of an HTML report page shared by `rled report`, `rled reproduce` and any other
//! front end: a verify report read back and checked, its scenario, the worst cases replayed
//! with full traces, the verify section (verdicts, histograms, witnesses, sensitivity), the
//! rendered figures as files, and the page's small blocks. Nothing here prints or exits.

use crate::scenario::Scenario;
use anyhow::Context;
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

/// Read and check a verify report.
pub fn load_report(path: &Path) -> anyhow::Result<Report> {
    let text = crate::budget::read_input(path)
        .with_context(|| format!("cannot read report {}", path.display()))?;
    parse_report(path, &text)
}

/// Check a verify report given as JSON text; `path` names it in errors.
pub fn parse_report(path: &Path, text: &str) -> anyhow::Result<Report> {
    let value: serde_json::Value = serde_json::from_str(text)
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
            "{}: shard = {}: a shard report has no statistics; combine the shards with `rled merge` first",
            path.display(),
            report.shard.as_deref().unwrap_or("")
        );
    }
    check_designs(path, &report)?;
    Ok(report)
}

/// The per-design values a report replays with, checked and named as the report names
/// them (`designs[0].gamma`), not as the scenario they are copied into.
fn check_designs(path: &Path, r: &Report) -> anyhow::Result<()> {
    use rled_synth::error::{non_negative, positive};
    let bad = |e: rled_synth::SynthError| anyhow::anyhow!("{}: {e}", path.display());
    for (i, d) in r.designs.iter().enumerate() {
        let f = |name: &str| format!("designs[{i}].{name}");
        if !matches!(d.controller.as_str(), "rb" | "rbl" | "ral") {
            anyhow::bail!(
                "{}: designs[{i}].controller = {}: not rb, rbl or ral",
                path.display(),
                d.controller
            );
        }
        if let Some(g) = d.gamma {
            positive(&f("gamma"), g).map_err(bad)?;
        }
        non_negative(&f("eps0"), d.eps0).map_err(bad)?;
        positive(&f("ts"), d.ts).map_err(bad)?;
        if d.substeps == 0 {
            anyhow::bail!(
                "{}: designs[{i}].substeps = 0: must be >= 1",
                path.display()
            );
        }
        let w = d.verdict.as_ref().and_then(|v| v.witness.as_ref());
        for (k, c) in d.candidates.iter().chain(w).enumerate() {
            let f = |name: &str| {
                if k < d.candidates.len() {
                    format!("designs[{i}].candidates[{k}].{name}")
                } else {
                    format!("designs[{i}].verdict.witness.{name}")
                }
            };
            positive(&f("ts"), c.ts).map_err(bad)?;
            positive(&f("horizon"), c.horizon).map_err(bad)?;
            non_negative(&f("payload"), c.payload).map_err(bad)?;
            if c.substeps == 0 {
                anyhow::bail!("{}: {} = 0: must be >= 1", path.display(), f("substeps"));
            }
        }
    }
    Ok(())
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
            let (summary, trace) = crate::app::run_scenario(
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
                diverged_at: summary.diverged_at,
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

/// Write `(name, bytes)` files into `dir` together (see `output::write_set`).
pub fn write_files(dir: &Path, files: &[(String, Vec<u8>)]) -> anyhow::Result<()> {
    let refs: Vec<(&str, Vec<u8>)> = files.iter().map(|(n, b)| (n.as_str(), b.clone())).collect();
    crate::output::write_all_atomic(dir, &refs)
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
        verdict_table(r, &witnesses),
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

/// The scenario as TOML, collapsed (`<details>`), for the end of a page.
pub fn scenario_block(s: &Scenario) -> anyhow::Result<Block> {
    Ok(Block::Details {
        summary: "Scenario (TOML; rled verify --config reads it)".into(),
        body: vec![Block::Pre(toml::to_string(s)?)],
    })
}

/// A page size for the summary line: bytes, and the figures it links.
pub fn page_size(bytes: usize) -> String {
    format!("{:.0} kB, figures linked", bytes as f64 / 1e3)
}

/// Links to files beside the page.
pub fn links(files: &[String]) -> Block {
    Block::Links(files.iter().map(|f| (f.clone(), f.clone())).collect())
}

/// Refuse a report whose witness replays exceed the limits (`label` names the report).
pub fn check_replays(label: &str, s: &Scenario, report: &Report) -> anyhow::Result<()> {
    let mut budget = crate::budget::Budget::new("report", false);
    let runs: Vec<(f64, f64, usize)> = witness_choices(report)
        .iter()
        .map(|c| {
            (
                c.horizon
                    .unwrap_or_else(|| s.verify.distribution.run_horizon()),
                c.ts,
                c.substeps,
            )
        })
        .collect();
    crate::budget::replays(&mut budget, s, &runs).map_err(|e| anyhow::anyhow!("{label}: {e}"))?;
    budget.finish("report")
}

/// A verify report's page, ready to write: `index.html`, `report.json`, `figures/`,
/// `traces/`, as paths relative to the output directory.
#[derive(Debug)]
pub struct VerifyPage {
    /// `(relative path, bytes)`, written together.
    pub files: Vec<(PathBuf, Vec<u8>)>,
    /// Bytes of `index.html`.
    pub html_len: usize,
    /// Figures drawn (each as PNG and SVG).
    pub figures: usize,
    /// Witness traces written.
    pub traces: usize,
}

/// The page of a verify report (`rled report`): verdicts first, the files, the scenario
/// collapsed at the end. `label` is the report's name in the title.
pub fn verify_page(label: &str, s: &Scenario, report: &Report) -> anyhow::Result<VerifyPage> {
    let sec = verify_section(s, report)?;
    let mut listed: Vec<String> = vec!["report.json".into()];
    listed.extend(sec.traces.iter().map(|(n, _)| format!("traces/{n}")));
    for f in &sec.figures {
        listed.push(format!("figures/{}.png", f.stem));
        listed.push(format!("figures/{}.svg", f.stem));
    }
    let mut blocks = vec![Block::Heading("Verdicts".into())];
    blocks.extend(sec.blocks);
    blocks.push(Block::Heading("Files".into()));
    blocks.push(links(&listed));
    blocks.push(scenario_block(s)?);
    let html = document(&format!("rled verify report ({label})"), &blocks);
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    let figures = Path::new("figures");
    files.extend(
        figure_files(&sec.figures)
            .into_iter()
            .map(|(n, b)| (figures.join(n), b)),
    );
    let traces = Path::new("traces");
    files.extend(sec.traces.iter().map(|(n, b)| (traces.join(n), b.clone())));
    files.push(("report.json".into(), crate::output::json_bytes(report)?));
    let html_len = html.len();
    files.push(("index.html".into(), html.into_bytes()));
    Ok(VerifyPage {
        files,
        html_len,
        figures: sec.figures.len(),
        traces: sec.traces.len(),
    })
}
