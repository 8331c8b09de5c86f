//! `rled report REPORT.json --out DIR`: the figures and the single-file HTML page of a
//! verify report — histograms of `gamma_eff` with γ marked, the worst-case witness `w(t)`
//! with the response it causes (replayed here, since a report stores the signal, not the
//! trace), the gain against the sampling period, and the verdicts with their statistics.

use crate::output::json_bytes;
use crate::pages::{
    check_replays, figure_files, links, load_report, page_size, render_all, report_scenario,
    verify_page, write_files,
};
use crate::scenario::Scenario;
use anyhow::Context;
use clap::Args;
use rled_reports::html::{Block, document};
use rled_reports::page::Rendered;
use rled_verify::RunOptions;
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

/// `rled report`.
pub fn run(args: &ReportArgs) -> anyhow::Result<ExitCode> {
    crate::budget::Budget::new("report", false).threads(args.threads)?;
    super::with_threads(args.threads, || run_on_pool(args))
}

fn run_on_pool(args: &ReportArgs) -> anyhow::Result<ExitCode> {
    crate::output::check_dir("--out", &args.out)?;
    if let Some(v) = tune_result(&args.report)? {
        return tune_page(args, &v);
    }
    let report = load_report(&args.report)?;
    let s = report_scenario(&args.report, &report)?;
    check_replays(&args.report.display().to_string(), &s, &report)?;
    let page = verify_page(&args.report.display().to_string(), &s, &report)?;
    // All files are written together, or none.
    let files: Vec<(PathBuf, Vec<u8>)> = page
        .files
        .into_iter()
        .map(|(n, b)| (args.out.join(n), b))
        .collect();
    crate::output::write_set(&files)?;
    println!(
        "wrote {}/index.html ({}), {} figures (PNG and SVG) in {}/figures, {} witness traces",
        args.out.display(),
        page_size(page.html_len),
        page.figures,
        args.out.display(),
        page.traces
    );
    Ok(ExitCode::SUCCESS)
}

/// The document if `path` is a `tune.json` of `rled tune`.
fn tune_result(path: &Path) -> anyhow::Result<Option<serde_json::Value>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read report {}", path.display()))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a JSON document", path.display()))?;
    Ok((value.get("kind").and_then(|k| k.as_str()) == Some("tune")).then_some(value))
}

fn field<'a>(
    v: &'a serde_json::Value,
    path: &str,
    what: &str,
) -> anyhow::Result<&'a serde_json::Value> {
    v.pointer(path)
        .with_context(|| format!("tune.json: {what}: missing {path}"))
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

/// `rled report tune.json --out DIR`: the objective per round, the γ_eff distributions of
/// the given and tuned gains, the scenario's own run with both (replayed here), the
/// frontier, and a table.
fn tune_page(args: &ReportArgs, v: &serde_json::Value) -> anyhow::Result<ExitCode> {
    use rled_reports::tuning::{FrontierPoint, TunedDesign, design_figures, frontier_figure};
    let s = Scenario::from_json(field(v, "/scenario", "scenario")?.clone())
        .with_context(|| format!("{}: scenario", args.report.display()))?;
    let designs = field(v, "/designs", "designs")?
        .as_array()
        .context("tune.json: designs is not a list")?;
    let mut figs = Vec::new();
    let mut rows = Vec::new();
    let mut listed = vec!["tune.json".to_string()];
    for (i, d) in designs.iter().enumerate() {
        let what = format!("designs[{i}]");
        let num = |p: &str| -> anyhow::Result<f64> {
            field(d, p, &what)?
                .as_f64()
                .with_context(|| format!("tune.json: {what}{p}: not a number"))
        };
        let ts = num("/ts")?;
        let gamma = num("/gamma")?;
        let controller: rled_synth::ControllerKind =
            serde_json::from_value(field(d, "/controller", &what)?.clone())?;
        let gains = |p: &str| -> anyhow::Result<rled_synth::Gains> {
            Ok(serde_json::from_value(field(d, p, &what)?.clone())?)
        };
        let mut base = crate::tuning::design_scenario(&s, controller, gamma);
        base.simulation.ts = ts;
        base.simulation.trace_every = 1;
        let run = |g: rled_synth::Gains| -> anyhow::Result<rled_verify::Trace> {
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
            .context("no trace")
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
                "tuned gains".into(),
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
    let html = document(
        &format!("rled tune report ({})", args.report.display()),
        &blocks,
    );
    write_files(&args.out.join("figures"), &figure_files(&figures))?;
    write_files(
        &args.out,
        &[
            ("tune.json".into(), json_bytes(v)?),
            ("index.html".into(), html.into_bytes()),
        ],
    )?;
    println!(
        "wrote {}/index.html and {} figures (PNG and SVG) in {}/figures",
        args.out.display(),
        figures.len(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
