//! `rled reproduce`'s bench section: designs run and verified on a bench profile (the
//! built-in one is `examples/bench.toml`: the paper's arm at 1 ms computed one period late,
//! 4096-count encoders, a 200 Hz filtered backward difference, 10 mA current sensors, ±48 V
//! amplifiers, the motors' constants known to ±20 % / ±5 %). Each design (the paper's gains
//! at the paper's γ values, and tuned designs given as `rled tune` output) runs the
//! scenario's `w` on the ideal loop and on the bench, and is verified on the bench with
//! the margins of its deployed loop. Nothing is tuned here and nothing is written.

use crate::pages::render_all;
use crate::scenario::Scenario;
use rled_reports::html::Block;
use rled_reports::page::Rendered;
use rled_reports::paper::{Run, fmt_g, run_figures};
use rled_reports::verification::{design_id, margin_figures};
use rled_synth::{ControllerKind, paper};
use rled_verify::report::{Report, Status};
use rled_verify::{Progress, RunOptions, RunSummary};
use std::path::Path;

/// The built-in bench profile, `examples/bench.toml`.
pub const PROFILE: &str = include_str!("../examples/bench.toml");

/// The built-in bench profile as a scenario.
pub fn profile() -> crate::Result<Scenario> {
    Scenario::from_toml_resolved(PROFILE)
}

/// One design of the section: its gains and where they come from.
#[derive(Debug, Clone)]
pub struct BenchDesign {
    /// `rbl-0.3`, `tuned-ral-0.15`, ….
    pub id: String,
    /// "RBL, γ = 0.3, the paper's gains".
    pub name: String,
    /// The bench profile with the design's controller, gains and spec ε0.
    pub scenario: Scenario,
}

/// The designs: the paper's gains for RBL and RAL at the paper's γ values on `bench`, then
/// each tuned scenario's (its controller, gains and `simulation.eps0`, the spec's ε0 that
/// `rled tune` pins), named by its file.
pub fn designs(bench: &Scenario, tuned: &[(String, Scenario)]) -> crate::Result<Vec<BenchDesign>> {
    let mut out = Vec::new();
    for kind in [ControllerKind::Rbl, ControllerKind::Ral] {
        for &g in &paper::GAMMAS {
            let mut s = bench.clone();
            s.controller.kind = kind;
            s.gains.gamma = g;
            out.push(design(
                format!("{}-{}", kind.name(), fmt_g(g)),
                format!(
                    "{}, γ = {}, the paper's gains",
                    kind.name().to_uppercase(),
                    fmt_g(g)
                ),
                s,
            ));
        }
    }
    for (file, t) in tuned {
        let same = |a: serde_json::Value, b: serde_json::Value| a == b;
        if !same(
            serde_json::to_value(&t.arm)?,
            serde_json::to_value(&bench.arm)?,
        ) || !same(
            serde_json::to_value(&t.motors)?,
            serde_json::to_value(&bench.motors)?,
        ) || t.simulation.ts != bench.simulation.ts
        {
            return Err(crate::Error::argument(
                "--tuned",
                file,
                "its arm, motors or ts differ from the bench profile's: a tuned design is compared on the arm it was tuned for",
            ));
        }
        let mut s = bench.clone();
        s.controller = t.controller.clone();
        s.gains = t.gains.clone();
        s.simulation.eps0 = t.simulation.eps0;
        let stem = Path::new(file)
            .file_stem()
            .map_or(file.clone(), |f| f.to_string_lossy().into_owned());
        out.push(design(
            stem.clone(),
            format!(
                "{}, γ = {}, tuned ({file})",
                t.controller.kind.name().to_uppercase(),
                fmt_g(t.gains.gamma)
            ),
            s,
        ));
    }
    for d in &out {
        d.scenario.validate()?;
        crate::app::validate(&d.scenario)?;
    }
    Ok(out)
}

/// The tuned scenarios `rled tune --out DIR` wrote: `DIR/tuned.toml` or
/// `DIR/tuned-<controller>-<γ>.toml` (every sampling period's), in name order.
pub fn tuned_in(dir: &Path) -> crate::Result<Vec<(String, Scenario)>> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| crate::Error::io("cannot read --tuned", dir, e))?;
    let mut names: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("tuned") && n.ends_with(".toml"))
        .collect();
    names.sort();
    if names.is_empty() {
        return Err(crate::Error::argument(
            "--tuned",
            dir.display(),
            "holds no tuned*.toml (the directory `rled tune --out DIR` writes)",
        ));
    }
    names
        .into_iter()
        .map(|n| Ok((n.clone(), Scenario::from_file(&dir.join(&n))?)))
        .collect()
}

fn design(id: String, name: String, mut scenario: Scenario) -> BenchDesign {
    let kind = scenario.controller.kind;
    scenario.verify.controllers = vec![kind];
    scenario.verify.gammas = vec![scenario.gains.gamma];
    scenario.verify.margins.enabled = true;
    BenchDesign { id, name, scenario }
}

/// The design's scenario with the ideal loop: exact sensing, no delay or limit, the plant
/// as the controller assumes it, no tolerances.
fn ideal(s: &Scenario) -> Scenario {
    let mut i = s.clone();
    i.simulation.measurement = Default::default();
    i.plant = Default::default();
    i.verify.distribution.motors = Default::default();
    i.verify.distribution.coulomb_max = None;
    i
}

/// The bench section as it goes into `rled reproduce`'s output.
#[derive(Debug)]
pub struct BenchSection {
    /// Heading, paragraphs, the table and the figures.
    pub blocks: Vec<Block>,
    /// The figures, rendered (stems `bench-…`).
    pub figures: Vec<Rendered>,
    /// `bench/verify-<id>.json` and `traces/bench-<id>.csv`.
    pub files: Vec<(String, Vec<u8>)>,
    /// For `report.json`.
    pub record: BenchRecord,
    /// Lines for the summary on standard output.
    pub text: String,
}

/// `report.json`'s `bench`.
#[derive(Debug, serde::Serialize)]
pub struct BenchRecord {
    /// Where the profile comes from.
    pub profile: String,
    /// Per design.
    pub designs: Vec<BenchRow>,
}

/// One design on the ideal loop and on the bench.
#[derive(Debug, serde::Serialize)]
pub struct BenchRow {
    /// Identifier (file stems use it).
    pub id: String,
    /// Name.
    pub name: String,
    /// The scenario's `w` on the ideal loop.
    pub ideal: RunSummary,
    /// The scenario's `w` on the bench.
    pub bench: RunSummary,
    /// `falsified` or `not-falsified` on the bench.
    pub verdict: Status,
    /// The verify report on the bench.
    pub verify: String,
    /// The margins in words.
    pub margins: Vec<String>,
}

/// Run the section: each design's `w` on the ideal loop and on the bench (traced), then a
/// verify pass per design on the bench with margins.
pub fn run(
    profile_source: &str,
    designs: &[BenchDesign],
    progress: &dyn Progress,
) -> crate::Result<BenchSection> {
    progress.phase("bench: runs", 2 * designs.len() as u64);
    let mut runs = Vec::new();
    for d in designs {
        let (ideal_run, _) = crate::app::run_scenario(&ideal(&d.scenario), RunOptions::default())?;
        progress.inc(1);
        let mut traced = d.scenario.clone();
        traced.simulation.trace_every = 1;
        let (bench_run, trace) = crate::app::run_scenario(
            &traced,
            RunOptions {
                trace: true,
                dissipation: false,
            },
        )?;
        progress.inc(1);
        let trace = trace.unwrap_or_else(|| rled_verify::Trace {
            columns: vec![],
            rows: vec![],
        });
        runs.push((ideal_run, bench_run, trace));
    }
    let mut reports: Vec<Report> = Vec::new();
    for d in designs {
        reports.push(crate::app::verify(
            &d.scenario,
            &crate::progress::Prefixed {
                inner: progress,
                prefix: format!("bench: verify {}", d.id),
            },
        )?);
    }

    let mut figs = Vec::new();
    for (d, (_, bench_run, trace)) in designs.iter().zip(&runs) {
        let run = Run {
            id: d.id.clone(),
            name: format!("{} on the bench", d.name),
            paper_figures: "none".into(),
            summary: bench_run.clone(),
            trace: trace.clone(),
        };
        figs.extend(
            run_figures(&run, d.scenario.simulation.ts)
                .into_iter()
                .filter(|f| f.stem.ends_with("-voltage")),
        );
    }
    // Margin figures are named by the design's id here (a tuned design and the paper's
    // gains share a controller and γ).
    for (d, r) in designs.iter().zip(&reports) {
        let own = r.designs.first().map(design_id).unwrap_or_default();
        figs.extend(margin_figures(r).into_iter().map(|mut f| {
            let axis = f.stem.strip_suffix(&format!("-{own}")).unwrap_or(&f.stem);
            f.stem = format!("{axis}-{}", d.id);
            f
        }));
    }
    for f in &mut figs {
        f.stem = format!("bench-{}", f.stem);
    }
    progress.phase("bench: figures", figs.len() as u64);
    let figures = render_all(&figs)?;

    let mut files = Vec::new();
    let mut rows = Vec::new();
    for ((d, (ideal_run, bench_run, trace)), r) in designs.iter().zip(runs).zip(&reports) {
        let verify = format!("bench/verify-{}.json", d.id);
        files.push((verify.clone(), crate::output::json_bytes(r)?));
        let step = ((0.01 / d.scenario.simulation.ts).round() as usize).max(1);
        files.push((
            format!("traces/bench-{}.csv", d.id),
            rled_verify::Trace {
                columns: trace.columns.clone(),
                rows: trace.rows.iter().step_by(step).cloned().collect(),
            }
            .to_csv()
            .into_bytes(),
        ));
        let design = r.designs.first();
        rows.push(BenchRow {
            id: d.id.clone(),
            name: d.name.clone(),
            ideal: ideal_run,
            bench: bench_run,
            verdict: design
                .and_then(|x| x.verdict.as_ref())
                .map_or(Status::ComparisonOnly, |v| v.status),
            verify,
            margins: design
                .and_then(|x| x.margins.as_ref())
                .map_or_else(Vec::new, |m| m.axes.iter().map(|a| a.describe()).collect()),
        });
    }

    let mut blocks = vec![
        Block::Heading("On the bench".into()),
        Block::Paragraph(format!(
            "The designs on the bench profile {profile_source}: each runs the scenario's w on the ideal loop and on the bench, and `rled verify` tests it on the bench (the profile's disturbance class, motor tolerances and sensing; the reproduction's verify budget) with the margins of its deployed loop: the largest delay, the coarsest encoder and the largest deviation of the motors' constants at which the probes find no violation, each with the rest of the bench as it is. Nothing here is tuned; tuned designs join with `rled reproduce --tuned DIR` (the output of `rled tune`)."
        )),
        table(&rows, &reports),
    ];
    blocks.extend(figures.iter().map(Rendered::block));

    let mut text = format!("on the bench ({profile_source}):\n");
    for (row, r) in rows.iter().zip(&reports) {
        text += &format!(
            "  {:<44} {}; w on the bench: {}\n",
            row.name,
            verdict_words(r),
            run_words(&row.bench)
        );
    }
    Ok(BenchSection {
        blocks,
        figures,
        files,
        record: BenchRecord {
            profile: profile_source.to_string(),
            designs: rows,
        },
        text,
    })
}

fn verdict_words(r: &Report) -> String {
    let Some(v) = r.designs.first().and_then(|d| d.verdict.as_ref()) else {
        return "no verdict".into();
    };
    let status = match v.status {
        Status::Falsified => "FALSIFIED",
        Status::NotFalsified => "not falsified",
        Status::ComparisonOnly => "comparison only",
    };
    format!(
        "{status} (N = {}, k = {}, gain ≥ {:.3})",
        v.samples,
        v.violations.unwrap_or(0),
        v.gain_lower_bound
    )
}

fn run_words(r: &RunSummary) -> String {
    let peak: Vec<String> = r.peak_voltage.iter().map(|v| format!("{v:.1}")).collect();
    let req =
        r.l2.eps0_required
            .map_or("n/a".into(), |e| format!("{e:.3}"));
    match r.diverged_at {
        Some(t) => format!("diverged at t = {t:.3} s"),
        None => format!("eps0_required {req}, peak |v| [{}] V", peak.join(", ")),
    }
}

fn table(rows: &[BenchRow], reports: &[Report]) -> Block {
    let header = [
        "design",
        "w, ideal loop",
        "w, bench",
        "verdict on the bench",
        "margins",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let cells = rows
        .iter()
        .zip(reports)
        .map(|(r, rep)| {
            let class = match r.verdict {
                Status::Falsified => "fail",
                Status::NotFalsified => "pass",
                Status::ComparisonOnly => "",
            };
            vec![
                (r.name.clone(), String::new()),
                (run_words(&r.ideal), String::new()),
                (run_words(&r.bench), String::new()),
                (verdict_words(rep), class.to_string()),
                (r.margins.join("; "), String::new()),
            ]
        })
        .collect();
    Block::Cells {
        id: "bench".into(),
        header,
        rows: cells,
    }
}
