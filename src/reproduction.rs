//! `reproduce` as a library operation: the paper's §5 regenerated end to end from a
//! scenario (the built-in one, or any arm's): the bounds; the closed-loop runs of §5 (w = 0
//! baseline, RB, RBL and RAL at γ = 1.0, 0.3, 0.15) at the paper's 1 ms and at 0.1 ms; a γ
//! sweep; a verify pass; then the claims, figures, CSV traces, `report.json` and
//! `index.html`, returned as files. The CLI's `rled reproduce` and Python's
//! `rled.reproduce` write them.

use crate::output::json_bytes;
use crate::pages::{
    VerifySection, figure_files, links, render_all, scenario_block, verify_section,
};
use crate::scenario::Scenario;
use rayon::prelude::*;
use rled_reports::html::{Block, document};
use rled_reports::page::{
    Rendered, bounds_table, bounds_warnings, claims_markdown, claims_table, claims_text,
};
use rled_reports::paper::{
    Claim, Run, Section5, Setting, claims, fmt_g, section_figures, sweep_figures, ts_id, ts_label,
};
use rled_synth::{ControllerKind, paper};
use rled_verify::{DisturbanceSpec, Progress, RowsKept, RunOptions, RunSummary};
use std::time::Instant;

/// The sampling periods of the reproduction: the paper's, and one near the continuous-time
/// limit the proof speaks of.
pub const PERIODS: [f64; 2] = [1e-3, 1e-4];

/// Extra γ values of the sweep (the paper's three are run anyway).
const SWEEP: [f64; 9] = [3.0, 2.0, 1.5, 0.7, 0.5, 0.2, 0.1, 0.07, 0.05];
const SWEEP_QUICK: [f64; 1] = [0.5];

/// One closed-loop job.
#[derive(Debug, Clone)]
struct Job {
    id: String,
    name: String,
    paper_figures: String,
    kind: ControllerKind,
    gamma: Option<f64>,
    disturbance: bool,
    ts: f64,
}

fn controller_name(kind: ControllerKind, gamma: Option<f64>) -> String {
    match gamma {
        Some(g) if kind.has_gamma() => {
            format!(
                "{} controller (γ = {})",
                kind.name().to_uppercase(),
                fmt_g(g)
            )
        }
        _ => format!("{} controller (γ = ∞)", kind.name().to_uppercase()),
    }
}

fn run_id(kind: ControllerKind, gamma: Option<f64>) -> String {
    match gamma {
        Some(g) if kind.has_gamma() => format!("{}-{}", kind.name(), fmt_g(g)),
        _ => kind.name().to_string(),
    }
}

/// The runs of §5 at one sampling period, with the paper's figure numbers.
fn section_jobs(ts: f64, gammas: &[f64]) -> Vec<Job> {
    let lo = *gammas.last().expect("γ list");
    let mut jobs = vec![
        Job {
            id: format!("w0-{}", run_id(ControllerKind::Rbl, Some(lo))),
            name: format!("{}, w = 0", controller_name(ControllerKind::Rbl, Some(lo))),
            paper_figures: "Figures 2 and 3".into(),
            kind: ControllerKind::Rbl,
            gamma: Some(lo),
            disturbance: false,
            ts,
        },
        Job {
            id: "rb".into(),
            name: controller_name(ControllerKind::Rb, None),
            paper_figures: "Figures 4 and 5".into(),
            kind: ControllerKind::Rb,
            gamma: None,
            disturbance: true,
            ts,
        },
    ];
    // The paper's numbering for γ = 1.0, 0.3, 0.15.
    let rbl_figs = ["Figure 9", "Figure 8", "Figures 6 and 7"];
    let ral_figs = ["Figure 14", "Figure 13", "Figures 10, 11 and 12"];
    for (kind, figs) in [
        (ControllerKind::Rbl, rbl_figs),
        (ControllerKind::Ral, ral_figs),
    ] {
        for (i, &g) in gammas.iter().enumerate() {
            jobs.push(Job {
                id: run_id(kind, Some(g)),
                name: controller_name(kind, Some(g)),
                paper_figures: figs.get(i).copied().unwrap_or("no figure").into(),
                kind,
                gamma: Some(g),
                disturbance: true,
                ts,
            });
        }
    }
    jobs
}

fn scenario_for(base: &Scenario, j: &Job) -> Scenario {
    let mut s = base.clone();
    s.controller.kind = j.kind;
    if let Some(g) = j.gamma {
        s.gains.gamma = g;
    }
    if !j.disturbance {
        s.disturbance = DisturbanceSpec::Zero;
    }
    s.simulation.set_ts(j.ts);
    // A trace row at every sample instant: the figures draw its per-pixel envelope, so
    // chattering at the sampling rate shows; the CSV files keep one row per 10 ms.
    s.simulation.trace_every = 1;
    s
}

/// Rows of a CSV trace: one every 10 ms at any ts.
fn csv_step(ts: f64) -> usize {
    ((0.01 / ts).round() as usize).max(1)
}

fn run_jobs(
    base: &Scenario,
    jobs: &[Job],
    stage: &str,
    progress: &dyn Progress,
    trace: bool,
) -> crate::Result<Vec<Run>> {
    progress.phase(stage, jobs.len() as u64);
    jobs.par_iter()
        .map(|j| {
            let s = scenario_for(base, j);
            let (summary, trace) = crate::app::run_scenario(
                &s,
                RunOptions {
                    trace,
                    dissipation: false,
                },
            )?;
            progress.inc(1);
            Ok(Run {
                id: j.id.clone(),
                name: j.name.clone(),
                paper_figures: j.paper_figures.clone(),
                summary,
                trace: trace.unwrap_or_else(|| rled_verify::Trace {
                    columns: vec![],
                    rows: vec![],
                }),
            })
        })
        .collect()
}

/// The plant's parameters `a(payload)` and the arm's parameter names.
fn true_params(s: &Scenario) -> crate::Result<(Vec<f64>, Vec<String>)> {
    fn of<A: rled_synth::Arm<N, P>, const N: usize, const P: usize>(
        s: &Scenario,
        arm: A,
    ) -> crate::Result<(Vec<f64>, Vec<String>)> {
        Ok((
            s.params_at::<P>(s.arm.payload).iter().copied().collect(),
            arm.param_names().iter().map(|n| n.to_string()).collect(),
        ))
    }
    crate::with_arm!(s, of, [s], [])
}

fn section(s: &Scenario, ts: f64, gammas: &[f64], runs: Vec<Run>, a_true: &[f64]) -> Section5 {
    let mut it = runs.into_iter();
    let baseline = it.next().expect("baseline");
    let rb = it.next().expect("rb");
    let rest: Vec<Run> = it.collect();
    let (rbl, ral) = rest.split_at(gammas.len());
    Section5 {
        ts,
        baseline,
        rb,
        rbl: rbl.to_vec(),
        ral: ral.to_vec(),
        gammas: gammas.to_vec(),
        a_true: a_true.to_vec(),
        a_min: s.gains.param_min.clone(),
        a_max: s.gains.param_max.clone(),
        setting: setting(s),
    }
}

/// What the page says every run shares: the built-in scenario gives the paper's words
/// (10 s, t ≥ 5 s, 250 g, the paper's w); a `--config` file its own.
pub fn setting(s: &Scenario) -> Setting {
    Setting {
        horizon: s.simulation.horizon,
        steady_from: s.simulation.steady_from(),
        payload: s.arm.payload,
        w: if s.disturbance == DisturbanceSpec::paper() {
            "paper's w".into()
        } else {
            "the scenario's w".into()
        },
    }
}

/// The verify budget: the default of `rled reproduce` fits its two-minute target on two
/// cores; `--quick` is for tests.
pub fn verify_budget(s: &mut Scenario, quick: bool) {
    let v = &mut s.verify;
    v.rows = RowsKept::All;
    v.violation_rate = None;
    if quick {
        v.samples = 6;
        v.validate = 2;
        v.search.energy_levels = vec![1.0];
        v.search.segments = vec![4, 8];
        v.search.evaluations_per_stage = 10;
        v.search.population = 5;
        v.search.starts = 1;
        v.search.sine_scan = 8;
        v.search.sine_evaluations = 10;
        v.sensitivity.ts = vec![1e-3];
        v.sensitivity.ts_min = 5e-4;
        v.sensitivity.ts_max = 2e-3;
        v.sensitivity.bisection_steps = 1;
        v.sensitivity.probes = 1;
        v.sensitivity.samples = 0;
        if v.margins.enabled {
            v.margins.bisection_steps = 2;
        }
    } else {
        v.samples = 200;
        v.search.energy_levels = vec![1.0, 0.1];
        v.search.segments = vec![4, 8, 16];
        v.search.evaluations_per_stage = 20;
        v.sensitivity.ts = vec![2e-3, 1e-3, 5e-4, 2e-4, 1e-4];
        v.sensitivity.bisection_steps = 3;
        v.sensitivity.probes = 2;
        // Five ts down to 0.1 ms: 20 re-run samples each keeps the whole run under 2 min.
        v.sensitivity.samples = 20;
    }
}

/// Single-core seconds (estimated by `crate::budget`) the verify pass may take before its
/// budget is scaled down for the arm. The built-in scenario's passes are estimated at
/// about 8 s (`--quick`) and 190 s (default), so they always run as [`verify_budget`]
/// sets them; a serial chain's run costs 10–30× the paper's arm's per RK4 stage, and its
/// scenario may sample ten times faster.
const VERIFY_SECONDS_QUICK: f64 = 120.0;
const VERIFY_SECONDS_DEFAULT: f64 = 1200.0;

/// The verify pass's estimated single-core seconds.
pub fn verify_seconds(s: &Scenario) -> crate::Result<f64> {
    // Forced: only the estimate is wanted here; the limits are checked on the whole
    // reproduction afterwards.
    let mut b = crate::budget::Budget::new("reproduce", true);
    crate::budget::verification(&mut b, s, Some(s.verify.sample_count()), true)?;
    Ok(b.seconds())
}

/// The settings of `v` at reduction step `k` (each step about halves the work): fewer
/// samples, validations, search starts, energy levels, segment counts and runs per stage,
/// fewer sensitivity periods, probes, bisection steps and re-run samples; never below one
/// sample, one CMA-ES generation of 4 on the coarsest segments, one sensitivity period.
fn reduced(v: &rled_verify::VerifySettings, k: u32) -> rled_verify::VerifySettings {
    let half = |n: usize, min: usize| (n >> k).max(min).min(n.max(min));
    let mut r = v.clone();
    r.samples = (v.samples >> k).max(2).min(v.samples);
    r.validate = half(v.validate, 1);
    let s = &mut r.search;
    s.starts = half(v.search.starts, 1);
    s.energy_levels
        .truncate(half(v.search.energy_levels.len(), 1));
    s.segments.truncate(half(v.search.segments.len(), 1));
    s.population = v.search.population.clamp(2, 4);
    s.evaluations_per_stage = half(v.search.evaluations_per_stage, s.population);
    s.sine_scan = half(v.search.sine_scan, 2);
    s.sine_evaluations = half(v.search.sine_evaluations, s.population);
    let t = &mut r.sensitivity;
    t.ts.truncate(half(v.sensitivity.ts.len(), 1));
    t.probes = half(v.sensitivity.probes, 1);
    t.bisection_steps = v.sensitivity.bisection_steps.saturating_sub(k as usize);
    t.samples = v.sensitivity.samples >> k;
    r
}

/// How the verify budget was scaled for the arm: the estimates before and after, and
/// each setting that changed, `field: before → after`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Scaled {
    #[serde(skip)]
    quick: bool,
    /// The estimate before scaling, s of one core.
    pub estimated_seconds_before: f64,
    /// The estimate after, s of one core.
    pub estimated_seconds: f64,
    /// Each setting changed, `field before → after`.
    pub changed: Vec<String>,
}

impl Scaled {
    fn sentence(&self) -> String {
        format!(
            "The verify budget is scaled for this arm: its runs cost more than the built-in arm's, and the pass as `rled reproduce{}` sets it was estimated at {} of one core, so it ran with {} ({} estimated). The verdicts, counts and figures below are of what ran.",
            if self.quick { " --quick" } else { "" },
            crate::budget::human_seconds(self.estimated_seconds_before),
            self.changed.join(", "),
            crate::budget::human_seconds(self.estimated_seconds)
        )
    }
}

/// Scale `s.verify` down, step by step, until its estimate fits the target of the mode.
pub fn scale_verify(s: &mut Scenario, quick: bool) -> crate::Result<Option<Scaled>> {
    let target = if quick {
        VERIFY_SECONDS_QUICK
    } else {
        VERIFY_SECONDS_DEFAULT
    };
    let before = s.verify.clone();
    let t0 = verify_seconds(s)?;
    if t0 <= target {
        return Ok(None);
    }
    let mut t = t0;
    for k in 1..=12 {
        let next = reduced(&before, k);
        if next == s.verify {
            break;
        }
        s.verify = next;
        t = verify_seconds(s)?;
        if t <= target {
            break;
        }
    }
    let changed = crate::verification::differences(
        "verify",
        &serde_json::to_value(&before)?,
        &serde_json::to_value(&s.verify)?,
    )
    .into_iter()
    .map(|(field, x, y)| format!("{field} {x} → {y}"))
    .collect();
    Ok(Some(Scaled {
        quick,
        estimated_seconds_before: t0,
        estimated_seconds: t,
        changed,
    }))
}

#[derive(serde::Serialize)]
struct RunRecord<'a> {
    id: &'a str,
    name: &'a str,
    paper_figures: &'a str,
    trace: String,
    summary: &'a RunSummary,
}

#[derive(serde::Serialize)]
struct PeriodRecord<'a> {
    ts: f64,
    runs: Vec<RunRecord<'a>>,
    claims: &'a [Claim],
    sweep: Vec<&'a RunSummary>,
}

#[derive(serde::Serialize)]
struct Summary<'a> {
    schema_version: u32,
    tool: String,
    what: String,
    budget: &'static str,
    /// How the verify budget was scaled for the arm (absent: as `--quick`/default set it).
    #[serde(skip_serializing_if = "Option::is_none")]
    verify_scaled: Option<&'a Scaled>,
    scenario: &'a Scenario,
    steady_state_error: String,
    periods: Vec<PeriodRecord<'a>>,
    bounds: &'static str,
    verify: &'static str,
    stage_seconds: Vec<(String, f64)>,
    /// The bench section (absent: none ran).
    #[serde(skip_serializing_if = "Option::is_none")]
    bench: Option<&'a crate::bench::BenchRecord>,
    files: &'a [String],
}

/// A checked reproduction: the scenario with the verify budget of the mode (scaled down
/// for an arm whose runs cost more than the built-in one's), ready to estimate and run.
#[derive(Debug, Clone)]
pub struct ReproducePlan {
    /// The scenario, with the verify budget of the mode, validated.
    pub scenario: Scenario,
    /// `--quick`: a reduced budget.
    pub quick: bool,
    /// The scenario file, as the page names it (`None`: the built-in scenario).
    pub source: Option<String>,
    /// How the verify budget was scaled for the arm, if it was.
    pub scaled: Option<Scaled>,
    /// The bench section's designs and where its profile comes from (`None`: no section).
    pub bench: Option<(String, Vec<crate::bench::BenchDesign>)>,
}

impl ReproducePlan {
    /// Set the verify budget of the mode on `s`, check it, and scale it for the arm.
    pub fn new(mut s: Scenario, quick: bool, source: Option<String>) -> crate::Result<Self> {
        verify_budget(&mut s, quick);
        s.validate()?;
        crate::app::validate(&s)?;
        let scaled = scale_verify(&mut s, quick)?;
        let mut plan = Self {
            scenario: s,
            quick,
            source,
            scaled,
            bench: None,
        };
        if plan.source.is_none() {
            plan.set_bench(
                "examples/bench.toml (built in)".into(),
                crate::bench::profile()?,
                &[],
            )?;
        }
        Ok(plan)
    }

    /// The bench section: the paper's gains and the `tuned` scenarios (file name, scenario)
    /// on `profile`, verified with the mode's verify budget.
    pub fn set_bench(
        &mut self,
        source: String,
        mut profile: Scenario,
        tuned: &[(String, Scenario)],
    ) -> crate::Result<()> {
        profile.verify.margins.enabled = true;
        verify_budget(&mut profile, self.quick);
        self.bench = Some((source, crate::bench::designs(&profile, tuned)?));
        Ok(())
    }

    /// No bench section.
    pub fn without_bench(&mut self) {
        self.bench = None;
    }

    fn sweep(&self) -> &'static [f64] {
        if self.quick { &SWEEP_QUICK } else { &SWEEP }
    }

    /// Add the whole reproduction's work to `budget` (checked against the limits there).
    pub fn estimate(&self, budget: &mut crate::budget::Budget) -> crate::Result<()> {
        let mut batches = Vec::new();
        for &ts in &PERIODS {
            batches.push(crate::budget::Batch {
                ts,
                count: section_jobs(ts, &paper::GAMMAS).len(),
                traced: true,
            });
            batches.push(crate::budget::Batch {
                ts,
                count: 2 * self.sweep().len(),
                traced: false,
            });
        }
        crate::budget::reproduction(budget, &self.scenario, &batches)?;
        // The bench section: a verify pass per design (its two runs of the scenario's w
        // are a few of that pass's runs).
        for d in self.bench.iter().flat_map(|(_, d)| d) {
            let s = &d.scenario;
            crate::budget::verification(budget, s, Some(s.verify.sample_count()), true)?;
        }
        Ok(())
    }
}

/// What a reproduction made: the files of its directory and what its summary says.
#[derive(Debug, Clone)]
pub struct Reproduction {
    /// `(path relative to the output directory, bytes)`: `index.html`, `report.json`,
    /// `bounds.json`, `verify.json`, `claims.md`, `figures/…`, `traces/…`.
    pub files: Vec<(String, Vec<u8>)>,
    /// The claims, per sampling period of [`PERIODS`].
    pub claims: Vec<Vec<Claim>>,
    /// The verify pass's report (`verify.json`).
    pub verify: rled_verify::report::Report,
    /// The bounds (`bounds.json`).
    pub bounds: rled_bounds::BoundsReport,
    /// Seconds per stage.
    pub stage_seconds: Vec<(String, f64)>,
    /// Size of `index.html`, bytes.
    pub html_len: usize,
    text: String,
}

impl Reproduction {
    /// The summary `rled reproduce` prints: the claims per period, the steady-state error's
    /// definition, the verify verdicts (and how its budget was scaled).
    pub fn text(&self) -> &str {
        &self.text
    }
}

/// Run a plan: the bounds, the §5 runs at each period, the γ sweep, the verify pass, then
/// the claims, figures and page. Nothing is written; `progress` gets one phase per stage.
pub fn run(plan: &ReproducePlan, progress: &dyn Progress) -> crate::Result<Reproduction> {
    let s = &plan.scenario;
    let gammas = paper::GAMMAS.to_vec();
    let extra = plan.sweep();
    let (a_true, param_names) = true_params(s)?;
    let mut stages: Vec<(String, f64)> = Vec::new();
    let mut clock = Instant::now();
    let mut lap = |stages: &mut Vec<(String, f64)>, name: &str| {
        stages.push((name.to_string(), clock.elapsed().as_secs_f64()));
        clock = Instant::now();
    };

    // 1. Bounds.
    progress.phase("bounds", 1);
    let bounds = crate::constants::compute(s)?;
    progress.inc(1);
    lap(&mut stages, "bounds");

    // 2. The runs of §5 at each period.
    let mut sections = Vec::new();
    for &ts in &PERIODS {
        let name = format!("§5 runs, ts = {}", ts_label(ts));
        let jobs = section_jobs(ts, &gammas);
        let runs = run_jobs(s, &jobs, &name, progress, true)?;
        sections.push(section(s, ts, &gammas, runs, &a_true));
        lap(&mut stages, &name);
    }

    // 3. The γ sweep (the paper's γ values are the §5 runs).
    let mut sweep_jobs = Vec::new();
    for &ts in &PERIODS {
        for kind in [ControllerKind::Rbl, ControllerKind::Ral] {
            for &g in extra {
                sweep_jobs.push(Job {
                    id: run_id(kind, Some(g)),
                    name: controller_name(kind, Some(g)),
                    paper_figures: "none".into(),
                    kind,
                    gamma: Some(g),
                    disturbance: true,
                    ts,
                });
            }
        }
    }
    let sweep_runs = run_jobs(s, &sweep_jobs, "γ sweep", progress, false)?;
    lap(&mut stages, "γ sweep");
    let sweep_of = |ts: f64, kind: ControllerKind, sec: &Section5| -> Vec<RunSummary> {
        let mut v: Vec<RunSummary> = sweep_jobs
            .iter()
            .zip(&sweep_runs)
            .filter(|(j, _)| j.ts == ts && j.kind == kind)
            .map(|(_, r)| r.summary.clone())
            .collect();
        let own = if kind == ControllerKind::Rbl {
            &sec.rbl
        } else {
            &sec.ral
        };
        v.extend(own.iter().map(|r| r.summary.clone()));
        v.sort_by(|a, b| a.gamma.unwrap_or(0.0).total_cmp(&b.gamma.unwrap_or(0.0)));
        v
    };
    let sweeps: Vec<(Vec<RunSummary>, Vec<RunSummary>)> = sections
        .iter()
        .map(|sec| {
            (
                sweep_of(sec.ts, ControllerKind::Rbl, sec),
                sweep_of(sec.ts, ControllerKind::Ral, sec),
            )
        })
        .collect();

    // 4. Verify, its phases named `verify: monte carlo`, `verify: search`, ….
    let verify_report = crate::app::verify(
        s,
        &crate::progress::Prefixed {
            inner: progress,
            prefix: "verify".into(),
        },
    )?;
    lap(&mut stages, "verify");

    // 5. The bench section.
    let bench = match &plan.bench {
        Some((source, designs)) => Some(crate::bench::run(source, designs, progress)?),
        None => None,
    };
    if bench.is_some() {
        lap(&mut stages, "bench");
    }

    // 6. Claims, figures, page.
    let claim_sets: Vec<Vec<Claim>> = sections.iter().map(claims).collect();
    let names: Vec<&str> = param_names.iter().map(String::as_str).collect();
    let mut figs = Vec::new();
    for (sec, (rbl, ral)) in sections.iter().zip(&sweeps) {
        figs.extend(section_figures(sec, &names));
        figs.extend(sweep_figures(rbl, ral, sec.ts, &sec.setting));
    }
    progress.phase("figures", figs.len() as u64);
    let rendered = render_all(&figs)?;
    let VerifySection {
        blocks: verify_blocks,
        figures: verify_figs,
        traces: witness_traces,
    } = verify_section(s, &verify_report)?;

    let mut traces: Vec<(String, Vec<u8>)> = Vec::new();
    for sec in &sections {
        for r in all_runs(sec) {
            traces.push((
                format!("{}-{}.csv", ts_id(sec.ts), r.id),
                rled_verify::Trace {
                    columns: r.trace.columns.clone(),
                    rows: r
                        .trace
                        .rows
                        .iter()
                        .step_by(csv_step(sec.ts))
                        .cloned()
                        .collect(),
                }
                .to_csv()
                .into_bytes(),
            ));
        }
    }
    traces.extend(witness_traces);
    let mut all_figs: Vec<Rendered> = rendered;
    all_figs.extend(verify_figs);
    let mut bench_files = Vec::new();
    let mut bench_blocks = Vec::new();
    let mut bench_record = None;
    let mut bench_text = String::new();
    if let Some(b) = bench {
        all_figs.extend(b.figures);
        bench_files = b.files;
        bench_blocks = b.blocks;
        bench_record = Some(b.record);
        bench_text = b.text;
    }

    let mut listed: Vec<String> = vec![
        "index.html".into(),
        "report.json".into(),
        "bounds.json".into(),
        "verify.json".into(),
        "claims.md".into(),
    ];
    listed.extend(traces.iter().map(|(n, _)| format!("traces/{n}")));
    listed.extend(bench_files.iter().map(|(n, _)| n.clone()));
    for f in &all_figs {
        listed.push(format!("figures/{}.png", f.stem));
        listed.push(format!("figures/{}.svg", f.stem));
    }
    let stage_seconds = {
        let mut v = stages.clone();
        v.push(("figures and page".into(), clock.elapsed().as_secs_f64()));
        v
    };
    let periods: Vec<PeriodRecord> = sections
        .iter()
        .zip(&claim_sets)
        .zip(&sweeps)
        .map(|((sec, c), (rbl, ral))| PeriodRecord {
            ts: sec.ts,
            runs: all_runs(sec)
                .map(|r| RunRecord {
                    id: &r.id,
                    name: &r.name,
                    paper_figures: &r.paper_figures,
                    trace: format!("traces/{}-{}.csv", ts_id(sec.ts), r.id),
                    summary: &r.summary,
                })
                .collect(),
            claims: c,
            sweep: rbl.iter().chain(ral).collect(),
        })
        .collect();
    let summary = Summary {
        schema_version: 1,
        tool: format!("rled {}", env!("CARGO_PKG_VERSION")),
        what: match &plan.source {
            None => "rled reproduce: the paper's §5 (Ishii, Shen and Qu) regenerated from the built-in scenario".into(),
            Some(p) => format!(
                "rled reproduce: the runs of the paper's §5 (Ishii, Shen and Qu) on the scenario {p}"
            ),
        },
        budget: if plan.quick { "quick" } else { "default" },
        verify_scaled: plan.scaled.as_ref(),
        scenario: s,
        steady_state_error: setting(s).steady_state_definition(),
        periods,
        bounds: "bounds.json",
        verify: "verify.json",
        stage_seconds: stage_seconds.clone(),
        bench: bench_record.as_ref(),
        files: &listed,
    };
    let md = claims_markdown(&PERIODS, &claim_sets);
    let html = page(
        s,
        &bounds,
        &sections,
        &claim_sets,
        &all_figs,
        verify_blocks,
        bench_blocks,
        &listed,
        plan.quick,
        plan.source.as_deref(),
        plan.scaled.as_ref(),
    )?;
    let html_len = html.len();

    let mut files: Vec<(String, Vec<u8>)> = figure_files(&all_figs)
        .into_iter()
        .map(|(n, b)| (format!("figures/{n}"), b))
        .collect();
    files.extend(traces.into_iter().map(|(n, b)| (format!("traces/{n}"), b)));
    files.extend(bench_files);
    for (n, b) in [
        ("bounds.json", json_bytes(&bounds)?),
        ("verify.json", json_bytes(&verify_report)?),
        ("report.json", json_bytes(&summary)?),
        ("claims.md", md.into_bytes()),
        ("index.html", html.into_bytes()),
    ] {
        files.push((n.to_string(), b));
    }

    let mut text = format!(
        "rled reproduce: the claims of §5 ({} budget)\n",
        if plan.quick { "quick" } else { "default" }
    );
    text += &claims_text(&PERIODS, &claim_sets);
    text += &format!("{}\n", setting(s).steady_state_definition());
    text += &format!("verify (ts = {} ms):\n", fmt_g(s.simulation.ts * 1e3));
    if let Some(sc) = &plan.scaled {
        text += &format!(
            "  verify budget scaled for this arm: {}\n",
            sc.changed.join(", ")
        );
    }
    text += &crate::verify_output::human(&verify_report);
    text += &bench_text;
    Ok(Reproduction {
        files,
        claims: claim_sets,
        verify: verify_report,
        bounds,
        stage_seconds,
        html_len,
        text,
    })
}

fn all_runs(sec: &Section5) -> impl Iterator<Item = &Run> {
    std::iter::once(&sec.baseline)
        .chain([&sec.rb])
        .chain(&sec.rbl)
        .chain(&sec.ral)
}

#[allow(clippy::too_many_arguments)]
fn page(
    s: &Scenario,
    bounds: &rled_bounds::BoundsReport,
    sections: &[Section5],
    claim_sets: &[Vec<Claim>],
    figs: &[Rendered],
    verify_blocks: Vec<Block>,
    bench_blocks: Vec<Block>,
    listed: &[String],
    quick: bool,
    config: Option<&str>,
    scaled: Option<&Scaled>,
) -> crate::Result<String> {
    let budget = if quick {
        " --quick (reduced verify budget)"
    } else {
        ""
    };
    let mut b = vec![Block::Paragraph(match config {
        None => format!(
            "Ishii, Shen and Qu, §5, regenerated by `rled reproduce`{budget} from the built-in scenario: the plant carries the 250 g payload, RB and RBL use a(0 g), RAL starts there; θd = (π/4) sin(0.8πt)·[1, −1], w = [1.0, 0.1] sin(1.5πt) N·m; exact velocity measurement; every run at ts = 1 ms (the paper's) and at 0.1 ms (near the continuous-time limit the proof speaks of), 10 RK4 substeps per period, 10 s."
        ),
        Some(p) => format!(
            "The runs of the paper's §5 (Ishii, Shen and Qu) by `rled reproduce --config {p}`{budget}: the scenario of that file (its arm, payload, trajectory and disturbance; the scenario is at the end of the page), RB, RBL and RAL at the paper's γ values, every run at ts = 1 ms and at 0.1 ms. The claims are the paper's, tested on this arm."
        ),
    })];
    b.push(Block::Heading("Claims of §5".into()));
    b.push(Block::Paragraph(format!(
        "Each claim as a computed inequality, with the numbers that decide it and the run(s) that decide it, at both sampling periods. {}. Nothing is tuned to pass.",
        setting(s).steady_state_definition()
    )));
    b.push(claims_table(&PERIODS, claim_sets));
    b.push(Block::Heading("Bounds beside the paper's values".into()));
    b.push(Block::Paragraph(
        "ζ, ξ and λmax computed by `rled bounds` from the model (LP fits validated on fresh samples, λmax certified by an SDP), beside the constants the paper uses (ζ0 = ξ0 = 0 on purpose). The runs below use the paper's constants.".into(),
    ));
    b.push(bounds_table(
        bounds,
        &paper::gains().zeta,
        &paper::gains().xi,
        paper::LAMBDA_MAX,
    ));
    b.extend(bounds_warnings(bounds));
    for sec in sections {
        let id = ts_id(sec.ts);
        b.push(Block::Heading(format!(
            "Figures 2–14 at ts = {}",
            ts_label(sec.ts)
        )));
        b.extend(
            figs.iter()
                .filter(|f| f.stem.starts_with(&format!("{id}-")))
                .map(Rendered::block),
        );
        b.push(Block::Heading(format!(
            "The γ trade-off at ts = {}",
            ts_label(sec.ts)
        )));
        b.extend(
            figs.iter()
                .filter(|f| f.stem.starts_with(&format!("sweep-{id}-")))
                .map(Rendered::block),
        );
    }
    b.push(Block::Heading(format!(
        "Verification at ts = {} ms",
        fmt_g(s.simulation.ts * 1e3)
    )));
    if let Some(sc) = scaled {
        b.push(Block::Paragraph(sc.sentence()));
    }
    b.extend(verify_blocks);
    b.extend(bench_blocks);
    b.push(Block::Heading("Files".into()));
    b.push(links(listed));
    b.push(scenario_block(s)?);
    Ok(document(
        "rled reproduce: §5 of Ishii, Shen and Qu, regenerated",
        &b,
    ))
}
