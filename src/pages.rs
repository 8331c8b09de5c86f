//! The pieces of an HTML report page shared by `rled report`, `rled reproduce` and any other
//! front end: a verify report read back and checked, its scenario, the worst cases replayed
//! with full traces, the verify section (verdicts, histograms, witnesses, sensitivity), the
//! rendered figures as files, and the page's small blocks. Nothing here prints or exits.

use crate::error::{Context, Error};
use crate::scenario::Scenario;
use rayon::prelude::*;
use rled_reports::NamedFigure;
use rled_reports::html::{Block, document};
use rled_reports::page::{Rendered, render};
use rled_reports::verification::{
    WitnessRun, design_name, dissipation_notes, margin_figures, margin_notes, report_figures,
    verdict_table, witness_choices, witness_figures,
};
use rled_verify::RunOptions;
use rled_verify::report::Report;
use std::path::{Path, PathBuf};

/// Read and check a verify report.
pub fn load_report(path: &Path) -> crate::Result<Report> {
    let text =
        crate::output::read_input(path).map_err(|e| Error::io("cannot read report", path, e))?;
    parse_report(path, &text)
}

/// Check a verify report given as JSON text; `path` names it in errors.
pub fn parse_report(path: &Path, text: &str) -> crate::Result<Report> {
    let value: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| Error::invalid(path, format!("not a JSON document: {e}")))?;
    if value.get("periods").is_some() && value.get("verify").is_some() {
        return Err(Error::invalid(
            path,
            "this is the summary of `rled reproduce`; draw its verify report instead (verify.json beside it)",
        ));
    }
    let report: Report = serde_json::from_value(value)
        .map_err(|e| Error::invalid(path, format!("not a verify report: {e}")))?;
    if report.schema_version != rled_verify::SCHEMA_VERSION {
        return Err(Error::input(
            "schema_version",
            report.schema_version,
            format!("this rled reads version {}", rled_verify::SCHEMA_VERSION),
        )
        .context(path.display().to_string()));
    }
    if let Some(shard) = &report.shard {
        return Err(Error::input(
            "shard",
            shard,
            "a shard report has no statistics; combine the shards with `rled merge` first",
        )
        .context(path.display().to_string()));
    }
    check_designs(path, &report)?;
    Ok(report)
}

/// The per-design values a report replays with, checked and named as the report names
/// them (`designs[0].gamma`), not as the scenario they are copied into.
fn check_designs(path: &Path, r: &Report) -> crate::Result<()> {
    use rled_synth::error::{non_negative, positive};
    let bad = |e: rled_synth::SynthError| Error::from(e).context(path.display().to_string());
    for (i, d) in r.designs.iter().enumerate() {
        let f = |name: &str| format!("designs[{i}].{name}");
        if !matches!(d.controller.as_str(), "rb" | "rbl" | "ral") {
            return Err(bad(rled_synth::SynthError::new(
                f("controller"),
                &d.controller,
                "not rb, rbl or ral",
            )));
        }
        if let Some(g) = d.gamma {
            positive(&f("gamma"), g).map_err(bad)?;
        }
        non_negative(&f("eps0"), d.eps0).map_err(bad)?;
        positive(&f("ts"), d.ts).map_err(bad)?;
        if d.substeps == 0 {
            return Err(bad(rled_synth::SynthError::new(
                f("substeps"),
                0,
                "must be >= 1",
            )));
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
                return Err(bad(rled_synth::SynthError::new(
                    f("substeps"),
                    0,
                    "must be >= 1",
                )));
            }
        }
    }
    Ok(())
}

/// The scenario stored in a report.
pub fn report_scenario(path: &Path, r: &Report) -> crate::Result<Scenario> {
    let s = Scenario::from_json(r.scenario.clone())
        .with_context(|| format!("{}: scenario", path.display()))?;
    s.validate()
        .with_context(|| format!("{}: scenario", path.display()))?;
    Ok(s)
}

/// Replay each design's worst case (validated counter-example, else the search's best)
/// with a trace row at every sample instant.
pub fn replay_witnesses(s: &Scenario, r: &Report) -> crate::Result<Vec<WitnessRun>> {
    let choices = witness_choices(r);
    choices
        .into_par_iter()
        .map(|c| {
            let d = r
                .designs
                .iter()
                .find(|d| rled_reports::verification::design_id(d) == c.design)
                .ok_or_else(|| Error::Internal("witness without a design".into()))?;
            let horizon = c
                .horizon
                .unwrap_or_else(|| s.verify.distribution.run_horizon());
            let mut w = crate::app::replay_scenario(
                s,
                &d.controller,
                d.gamma,
                c.payload,
                &c.deviation,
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
                trace: trace.ok_or_else(|| Error::Internal("no trace".into()))?,
                diverged_at: summary.diverged_at,
                choice: c,
            })
        })
        .collect()
}

/// Render figures in parallel (order kept).
pub fn render_all(figs: &[NamedFigure]) -> crate::Result<Vec<Rendered>> {
    figs.par_iter()
        .map(|f| render(f).map_err(Error::from))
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
pub fn verify_section(s: &Scenario, r: &Report) -> crate::Result<VerifySection> {
    let witnesses = replay_witnesses(s, r)?;
    let mut figs = report_figures(r);
    figs.extend(margin_figures(r));
    for w in &witnesses {
        figs.extend(witness_figures(w));
    }
    let figures = render_all(&figs)?;
    let mut blocks = vec![
        Block::Paragraph(format!(
            "N = {} Monte-Carlo samples per design (seed {}; {}), {}; the spec tested is ‖z‖_T ≤ γ‖w‖_T + ε0 for every prefix T. The class the verdicts cover: {}. Sampled evidence never says \"verified\": \"not falsified\" is a statement about this distribution and this search.",
            r.samples,
            r.seed,
            r.seeding,
            r.tool,
            s.verify.distribution.describe(s.simulation.ts)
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
    let margins = margin_notes(r);
    if !margins.is_empty() {
        blocks.push(Block::Heading("Margins of the deployed loop".into()));
        blocks.extend(margins);
        blocks.extend(find(&figures, "margin-").map(Rendered::block));
    }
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
pub fn scenario_block(s: &Scenario) -> crate::Result<Block> {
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

/// Refuse a report whose witness replays exceed the limits (`label` names the report);
/// the estimate of a long replay is the returned line.
pub fn check_replays(label: &str, s: &Scenario, report: &Report) -> crate::Result<Option<String>> {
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
    crate::budget::replays(&mut budget, s, &runs).context(label)?;
    budget.check("report")
}

/// What a page shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PageKind {
    /// A verify report's page.
    Verify,
    /// A `tune.json`'s page.
    Tune,
}

/// A report's page, ready to write: `index.html`, the report (`report.json` or
/// `tune.json`), `figures/`, `traces/`, as paths relative to the output directory.
#[derive(Debug)]
pub struct Page {
    /// What the page shows.
    pub kind: PageKind,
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
pub fn verify_page(label: &str, s: &Scenario, report: &Report) -> crate::Result<Page> {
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
    Ok(Page {
        kind: PageKind::Verify,
        files,
        html_len,
        figures: sec.figures.len(),
        traces: sec.traces.len(),
    })
}

/// The page of a report given as JSON text, a verify report (`rled verify`, `rled merge`,
/// `verify.json` of `rled reproduce`) or a `tune.json` (`rled tune`); `label` names it in
/// errors and the title. The verify report's worst cases are replayed first and must
/// reproduce what it states; `note` gets the estimate of a long replay before it runs.
pub fn report_page(label: &str, text: &str, note: &dyn Fn(&str)) -> crate::Result<Page> {
    let path = Path::new(label);
    let value: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| Error::invalid(path, format!("not a JSON document: {e}")))?;
    if value.get("kind").and_then(|k| k.as_str()) == Some("tune") {
        return tune_page(label, &value, text);
    }
    let report = parse_report(path, text)?;
    let s = report_scenario(path, &report)?;
    if let Some(line) = check_replays(label, &s, &report)? {
        note(&line);
    }
    verify_page(label, &s, &report)
}

fn field<'a>(
    v: &'a serde_json::Value,
    path: &str,
    what: &str,
) -> crate::Result<&'a serde_json::Value> {
    v.pointer(path)
        .ok_or_else(|| Error::invalid("tune.json", format!("{what}: missing {path}")))
}

fn gamma_effs(v: &serde_json::Value) -> Vec<f64> {
    v.pointer("/designs/0/rows")
        .and_then(|r| r.as_array())
        .map(|rows| {
            rows.iter()
                .filter_map(|r| r.get("gamma_eff").and_then(|g| g.as_f64()))
                .collect()
        })
        .unwrap_or_default()
}

fn verdict_cell(v: &serde_json::Value) -> (String, String) {
    let d = v.pointer("/designs/0/verdict");
    let get = |k: &str| d.and_then(|d| d.get(k));
    let status = get("status").and_then(|s| s.as_str()).unwrap_or("?");
    let text = format!(
        "{status}: N = {}, k = {}, rate ≤ {}, search {} runs, gain ≥ {}",
        get("samples").map_or("?".into(), |x| x.to_string()),
        get("violations").map_or("?".into(), |x| x.to_string()),
        get("violation_rate_upper")
            .and_then(|x| x.as_f64())
            .map_or("n/a".into(), |x| format!("{x:.3}")),
        get("search_evaluations").map_or("?".into(), |x| x.to_string()),
        get("gain_lower_bound")
            .and_then(|x| x.as_f64())
            .map_or("?".into(), |x| format!("{x:.3}")),
    );
    let class = if status == "not-falsified" {
        "pass"
    } else {
        "fail"
    };
    (text, class.into())
}

/// The page of a `tune.json` (`rled report tune.json --out DIR`): the objective per round,
/// the γ_eff distributions of the given and tuned gains, the scenario's own run with both
/// (replayed here), the frontier, and a table. `text` is the document as given: the page's
/// `tune.json` is that text, unchanged.
pub fn tune_page(label: &str, v: &serde_json::Value, text: &str) -> crate::Result<Page> {
    use rled_reports::tuning::{FrontierPoint, TunedDesign, design_figures, frontier_figure};
    let s = Scenario::from_json(field(v, "/scenario", "scenario")?.clone())
        .with_context(|| format!("{label}: scenario"))?;
    let designs = field(v, "/designs", "designs")?
        .as_array()
        .ok_or_else(|| Error::invalid("tune.json", "designs is not a list"))?;
    let mut figs = Vec::new();
    let mut rows = Vec::new();
    let mut listed = vec!["tune.json".to_string()];
    for (i, d) in designs.iter().enumerate() {
        let what = format!("designs[{i}]");
        let num = |p: &str| -> crate::Result<f64> {
            field(d, p, &what)?
                .as_f64()
                .ok_or_else(|| Error::invalid("tune.json", format!("{what}{p}: not a number")))
        };
        let ts = num("/ts")?;
        let gamma = num("/gamma")?;
        let controller: rled_synth::ControllerKind =
            serde_json::from_value(field(d, "/controller", &what)?.clone())?;
        let gains = |p: &str| -> crate::Result<rled_synth::Gains> {
            Ok(serde_json::from_value(field(d, p, &what)?.clone())?)
        };
        let mut base = crate::tuning::design_scenario(&s, controller, gamma);
        base.simulation.set_ts(ts);
        base.simulation.trace_every = 1;
        let run = |g: rled_synth::Gains| -> crate::Result<rled_verify::Trace> {
            let mut sc = base.clone();
            sc.gains = g;
            crate::app::run_scenario(
                &sc,
                RunOptions {
                    trace: true,
                    dissipation: false,
                },
            )?
            .1
            .ok_or_else(|| Error::Internal("no trace".into()))
        };
        let (run_start, run_tuned) = (run(gains("/gains_start")?)?, run(gains("/gains_tuned")?)?);
        let objective: Vec<(usize, f64)> = field(d, "/rounds", &what)?
            .as_array()
            .map(|r| {
                r.iter()
                    .filter_map(|r| {
                        Some((
                            r.get("round")?.as_u64()? as usize,
                            r.pointer("/score/objective")?.as_f64()?,
                        ))
                    })
                    .collect()
            })
            .unwrap_or_default();
        let (start_v, final_v) = (
            field(d, "/start_verify", &what)?,
            field(d, "/final_verify", &what)?,
        );
        let id = field(d, "/tuned_file", &what)?
            .as_str()
            .unwrap_or("tuned")
            .trim_start_matches("tuned-")
            .trim_end_matches(".toml")
            .to_string();
        let name = format!(
            "{}, γ = {gamma}, ts = {}",
            controller.name().to_uppercase(),
            rled_reports::paper::ts_label(ts)
        );
        figs.extend(design_figures(&TunedDesign {
            id: id.clone(),
            name: name.clone(),
            gamma,
            objective,
            gamma_eff_start: gamma_effs(start_v),
            gamma_eff_tuned: gamma_effs(final_v),
            run_start: &run_start,
            run_tuned: &run_tuned,
        }));
        let peaks = |p: &str| {
            d.pointer(p)
                .and_then(|x| x.as_array())
                .map(|a| {
                    a.iter()
                        .filter_map(|x| x.as_f64())
                        .map(|x| format!("{x:.1}"))
                        .collect::<Vec<_>>()
                        .join(" / ")
                })
                .unwrap_or_default()
        };
        let (sv, sc) = verdict_cell(start_v);
        let (tv, tc) = verdict_cell(final_v);
        rows.push(vec![
            (name, String::new()),
            (
                field(d, "/ending", &what)?
                    .as_str()
                    .unwrap_or("?")
                    .to_string(),
                String::new(),
            ),
            (sv, sc),
            (tv, tc),
            (
                format!(
                    "{} → {}",
                    peaks("/nominal_run/start/peak_voltage"),
                    peaks("/nominal_run/tuned/peak_voltage")
                ),
                String::new(),
            ),
        ]);
        for key in ["/tuned_file", "/verify_file"] {
            if let Some(f) = d.pointer(key).and_then(|x| x.as_str()) {
                listed.push(f.to_string());
            }
        }
    }
    let frontier: Vec<FrontierPoint> = v
        .get("frontier")
        .and_then(|f| f.as_array())
        .map(|rows| {
            rows.iter()
                .filter_map(|r| {
                    Some(FrontierPoint {
                        ts: r.get("ts")?.as_f64()?,
                        controller: r.get("controller")?.as_str()?.to_string(),
                        start_gamma: r.get("start_gamma").and_then(|g| g.as_f64()),
                        tuned_gamma: r.get("tuned_gamma").and_then(|g| g.as_f64()),
                    })
                })
                .collect()
        })
        .unwrap_or_default();
    figs.extend(frontier_figure(&frontier));
    let figures = render_all(&figs)?;
    for f in &figures {
        listed.push(format!("figures/{}.png", f.stem));
        listed.push(format!("figures/{}.svg", f.stem));
    }
    let mut blocks = vec![
        Block::Paragraph(
            v.get("evidence")
                .and_then(|e| e.as_str())
                .unwrap_or("")
                .to_string(),
        ),
        Block::Cells {
            id: "tuned".into(),
            header: vec![
                "design".into(),
                "ending".into(),
                "given gains".into(),
                "tuned gains: the certification on fresh samples".into(),
                "peak |v| on the scenario's w, V (given → tuned)".into(),
            ],
            rows,
        },
    ];
    if !frontier.is_empty() {
        let g = |x: Option<f64>| x.map_or("none".to_string(), |g| g.to_string());
        blocks.push(Block::Heading("γ frontier".into()));
        blocks.push(Block::Table {
            id: "frontier".into(),
            header: vec![
                "ts".into(),
                "controller".into(),
                "smallest γ not falsified, given gains".into(),
                "tuned gains".into(),
            ],
            rows: frontier
                .iter()
                .map(|f| {
                    (
                        vec![
                            rled_reports::paper::ts_label(f.ts),
                            f.controller.clone(),
                            g(f.start_gamma),
                            g(f.tuned_gamma),
                        ],
                        String::new(),
                    )
                })
                .collect(),
        });
    }
    blocks.push(Block::Heading("Figures".into()));
    blocks.extend(figures.iter().map(Rendered::block));
    blocks.push(Block::Heading("Files".into()));
    blocks.push(links(&listed));
    let html = document(&format!("rled tune report ({label})"), &blocks);
    let mut files: Vec<(PathBuf, Vec<u8>)> = figure_files(&figures)
        .into_iter()
        .map(|(n, b)| (Path::new("figures").join(n), b))
        .collect();
    files.push(("tune.json".into(), text.as_bytes().to_vec()));
    let html_len = html.len();
    files.push(("index.html".into(), html.into_bytes()));
    Ok(Page {
        kind: PageKind::Tune,
        files,
        html_len,
        figures: figures.len(),
        traces: 0,
    })
}
