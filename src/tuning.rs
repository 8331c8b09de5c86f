//! `[tune]` and the tuning of a scenario's designs (`rled tune`): which gains are free and
//! their boxes, how the scenario's gains are built from a point of that space, the
//! spec that stays fixed, and the result written to `tune.json`. The search itself is
//! [`rled_verify::tune`].

use crate::app;
use crate::scenario::Scenario;
use rled_synth::error::SynthError;
use rled_synth::{ControllerKind, Gains};
use rled_verify::report::{DesignReport, Report, Status};
use rled_verify::tune::{
    Certification, DesignFactory, Ending, FreeGain, FullVerify, Problem, Score, Selection,
};
use rled_verify::{Progress, RunOptions, TestSystem};
use serde::Serialize;

pub use crate::tune_settings::{DEFAULT_FREE, GAIN_NAMES, TuneSettings, apply, gain_value};

/// The spec of a design: what a tuner must never change. Two scenarios with equal specs
/// pose the same verification problem.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spec {
    /// Controller.
    pub controller: ControllerKind,
    /// `γ`.
    pub gamma: f64,
    /// `ε0` in force (given, or the proof's `√(2ε/β)` of the scenario's gains).
    pub eps0: f64,
    /// The weights of `z`.
    pub q: [f64; 2],
    /// The scenario's own disturbance, as JSON.
    pub disturbance: serde_json::Value,
    /// The Monte-Carlo distribution, as JSON.
    pub distribution: serde_json::Value,
    /// The plant: arm (payload range included), motors, the real plant's differences
    /// (`[plant]`), trajectory, as JSON.
    pub plant: serde_json::Value,
    /// Sampling period, substeps, horizon, measurement and divergence settings, as JSON
    /// (the voltage limit is part of the measurement).
    pub simulation: serde_json::Value,
    /// The controller's nominal payload.
    pub nominal_payload: f64,
}

impl Spec {
    /// The spec of `s`'s design `(kind, γ)` (with `γ` as the scenario's `gains.gamma`).
    pub fn of(s: &Scenario) -> Self {
        let mut sim = s.simulation.clone();
        sim.eps0 = None;
        Spec {
            controller: s.controller.kind,
            gamma: s.gains.gamma,
            eps0: s.simulation.eps0.unwrap_or_else(|| s.gains.eps0()),
            q: [s.gains.q1, s.gains.q2],
            disturbance: js(&s.disturbance),
            distribution: js(&s.verify.distribution),
            plant: serde_json::json!({
                "arm": js(&s.arm),
                "motors": js(&s.motors),
                "real": js(&s.plant),
                "trajectory": js(&s.trajectory),
            }),
            simulation: js(&sim),
            nominal_payload: s.controller.nominal_payload,
        }
    }
}

fn js<T: Serialize>(v: &T) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

/// The scenario of one design, ready to tune: `s` with `verify.controllers = [kind]`,
/// `verify.gammas = [γ]`, `gains.gamma = γ`, `controller.kind = kind`, every Monte-Carlo
/// row kept, and `ε0` pinned to the value in force, so that moving ε or β cannot loosen
/// the spec.
pub fn design_scenario(s: &Scenario, kind: ControllerKind, gamma: f64) -> Scenario {
    let mut d = s.clone();
    d.controller.kind = kind;
    d.gains.gamma = gamma;
    d.simulation.eps0 = Some(s.simulation.eps0.unwrap_or_else(|| d.gains.eps0()));
    d.verify.controllers = vec![kind];
    d.verify.gammas = vec![gamma];
    // Every row, so that the report can draw the whole γ_eff distribution of both designs.
    d.verify.rows = rled_verify::RowsKept::All;
    d
}

/// The scenario with the free gains at `x`, as `rled verify --config` will read it back
/// (written to TOML and parsed again, so that the tuned file replays exactly).
pub fn tuned_scenario(
    base: &Scenario,
    free: &[FreeGain],
    x: &[f64],
) -> crate::Result<(Scenario, String)> {
    let mut s = base.clone();
    s.gains = apply(&base.gains, free, x);
    let text = toml::to_string(&s)?;
    let back = Scenario::from_toml_resolved(&text)?;
    Ok((back, text))
}

/// `s` with its samples drawn from `seed`.
fn with_seed(s: &Scenario, seed: u64) -> Scenario {
    let mut s = s.clone();
    s.verify.seed = seed;
    s
}

/// Builds the arm's closed loop from a point of the gain space.
#[derive(Debug)]
pub struct Factory<'a> {
    /// The design scenario.
    pub base: &'a Scenario,
    /// The free gains.
    pub free: &'a [FreeGain],
}

impl DesignFactory for Factory<'_> {
    fn build(&self, x: &[f64]) -> Result<Box<dyn TestSystem>, SynthError> {
        let mut s = self.base.clone();
        s.gains = apply(&self.base.gains, self.free, x);
        app::systems(&s)
            .map_err(|e| SynthError::new("gains", "<tuned>", format!("{e:#}")))?
            .pop()
            .ok_or_else(|| SynthError::new("verify.controllers", "[]", "no design"))
    }
}

/// The full verification: `rled verify` of the tuned scenario with `verify.seed` set to the
/// seed asked for (the scenario's for selection, a fresh one for certification).
#[derive(Debug)]
pub struct Full<'a> {
    /// The design scenario.
    pub base: &'a Scenario,
    /// The free gains.
    pub free: &'a [FreeGain],
}

impl FullVerify for Full<'_> {
    fn verify(
        &self,
        x: &[f64],
        seed: u64,
        progress: &dyn Progress,
    ) -> Result<DesignReport, SynthError> {
        let err = |e: crate::Error| SynthError::new("tune", "<final verify>", format!("{e:#}"));
        let (s, _) = tuned_scenario(&with_seed(self.base, seed), self.free, x).map_err(err)?;
        let r = app::verify(&s, progress).map_err(err)?;
        r.designs
            .into_iter()
            .next()
            .ok_or_else(|| SynthError::new("verify.controllers", "[]", "no design"))
    }
}

/// What `tune.json` holds for one design.
#[derive(Debug, Clone, Serialize)]
pub struct DesignTuning {
    /// Controller.
    pub controller: ControllerKind,
    /// `γ`.
    pub gamma: f64,
    /// `ε0` of the spec (pinned).
    pub eps0: f64,
    /// The free gains and their boxes.
    pub free: Vec<FreeGain>,
    /// The gains as given (the paper's, for the built-in scenario).
    pub gains_start: Gains,
    /// The tuned gains.
    pub gains_tuned: Gains,
    /// The free gains' tuned values, in the order of `free`.
    pub best: Vec<f64>,
    /// Not falsified on fresh samples, or the budget ran out.
    pub ending: Ending,
    /// The search's own full verifies, on the scenario's seed (they select).
    pub selection: Selection,
    /// The certifications on fresh seeds, in order (the last one is `final_verify`).
    pub certifications: Vec<Certification>,
    /// The starting design's score on the initial pool.
    pub start_score: Score,
    /// The tuned design's score on the final pool.
    pub best_score: Score,
    /// Per round.
    pub rounds: Vec<rled_verify::tune::Round>,
    /// Simulations of the search and its attacks.
    pub runs: u64,
    /// The verify report of the starting gains.
    pub start_verify: Report,
    /// The tuned gains' last certification, the design's verdict (`rled verify --config
    /// <tuned_file>` gives it: the file carries the certification's seed).
    pub final_verify: Report,
    /// The scenario's own run with the starting and the tuned gains.
    pub nominal_run: NominalRuns,
    /// The tuned scenario file, relative to the output directory.
    pub tuned_file: String,
    /// The final verify report file, relative to the output directory.
    pub verify_file: String,
    /// Where the wall time went (machine-dependent: `tune.json` keeps it under `timings`).
    #[serde(skip)]
    pub times: DesignTimes,
}

/// Wall times of one design's tuning, s.
#[derive(Debug, Clone, Default, Serialize)]
pub struct DesignTimes {
    /// The search, its attacks and verifications.
    #[serde(flatten)]
    pub tune: rled_verify::tune::TuneTimes,
    /// The full verification of the starting gains, s.
    pub start_verify_s: f64,
}

/// The scenario's own run (its `w`, payload and horizon) with both designs.
#[derive(Debug, Clone, Serialize)]
pub struct NominalRuns {
    /// With the starting gains.
    pub start: rled_verify::RunSummary,
    /// With the tuned gains.
    pub tuned: rled_verify::RunSummary,
}

/// Tune one design of `s` (already the [`design_scenario`]).
pub fn tune_design(
    s: &Scenario,
    settings: &TuneSettings,
    progress: &dyn Progress,
) -> crate::Result<(DesignTuning, String)> {
    let kind = s.controller.kind;
    let free = settings.free_gains(kind, &s.gains)?;
    let factory = Factory {
        base: s,
        free: &free,
    };
    let full = Full {
        base: s,
        free: &free,
    };
    let problem = Problem {
        factory: &factory,
        full: &full,
        free: &free,
        verify: &s.verify,
        nominal: app::nominal(s),
        voltage_limit: s.simulation.measurement.voltage_limit.clone(),
    };
    let out = rled_verify::tune::tune(&problem, &settings.budget(s.verify.seed), progress)?;
    // The tuned file draws from the last certification's seed, so that it replays the
    // design's verdict.
    let certified = out.certifications.last().map_or(s.verify.seed, |c| c.seed);
    let (tuned, text) = tuned_scenario(&with_seed(s, certified), &free, &out.best)?;
    let t = std::time::Instant::now();
    // The given gains' verdict only: up to their first validated violation.
    let mut given = s.clone();
    given.verify.stop_at_first = true;
    let start_verify = app::verify(&given, progress)?;
    let times = DesignTimes {
        tune: out.times.clone(),
        start_verify_s: t.elapsed().as_secs_f64(),
    };
    let final_verify = app::header(&tuned, None, vec![out.final_verify.clone()])?;
    let run = |sc: &Scenario| -> crate::Result<rled_verify::RunSummary> {
        Ok(app::run_scenario(sc, RunOptions::default())?.0)
    };
    let name = design_stem(kind, s.gains.gamma);
    let d = DesignTuning {
        controller: kind,
        gamma: s.gains.gamma,
        eps0: s.simulation.eps0.unwrap_or_else(|| s.gains.eps0()),
        free: free.clone(),
        gains_start: s.gains.clone(),
        gains_tuned: tuned.gains.clone(),
        best: out.best.clone(),
        ending: out.ending,
        selection: out.selection,
        certifications: out.certifications,
        start_score: out.start_score,
        best_score: out.best_score,
        rounds: out.rounds,
        runs: out.runs,
        nominal_run: NominalRuns {
            start: run(s)?,
            tuned: run(&tuned)?,
        },
        start_verify,
        final_verify,
        tuned_file: format!("tuned-{name}.toml"),
        verify_file: format!("verify-{name}.json"),
        times,
    };
    Ok((d, text))
}

/// `rbl-0.3`.
pub fn design_stem(kind: ControllerKind, gamma: f64) -> String {
    format!("{}-{gamma}", kind.name())
}

/// The status of a verify report's only design.
pub fn status_of(r: &Report) -> Option<Status> {
    r.designs.first()?.verdict.as_ref().map(|v| v.status)
}

// ---------------------------------------------------------------------------------------
// The whole of `rled tune`'s work: every design of a plan, the frontier, the report and
// its files. The command (and the Python front end) only parse options and show output.

/// What one `rled tune` runs: the scenario (with the caller's overrides), the controllers,
/// the γ values (smallest first for a frontier) and the sampling periods.
#[derive(Debug, Clone)]
pub struct TunePlan {
    /// The scenario, validated.
    pub scenario: Scenario,
    /// Controllers with a γ (RBL, RAL).
    pub controllers: Vec<ControllerKind>,
    /// The γ values, distinct and positive.
    pub gammas: Vec<f64>,
    /// The γ frontier: per sampling period, the smallest γ met.
    pub frontier: bool,
    /// Sampling periods, s (the scenario's alone unless a frontier).
    pub ts_list: Vec<f64>,
}

impl TunePlan {
    /// Check a plan. `controllers` and `gammas` default to `verify.controllers` (those with
    /// a γ) and `verify.gammas`. `flag` is how the caller spells its options in errors:
    /// `"--"` on the command line (`--ts-list[0] = …`), `""` from Python (`ts_list[0]`).
    pub fn new(
        s: Scenario,
        controllers: Option<Vec<ControllerKind>>,
        gammas: Option<Vec<f64>>,
        frontier: bool,
        ts_list: Option<Vec<f64>>,
        flag: &str,
    ) -> crate::Result<Self> {
        let name = |n: &str| option_name(flag, n);
        let controllers: Vec<ControllerKind> = match controllers {
            Some(c) => c,
            None => s
                .verify
                .controllers
                .iter()
                .copied()
                .filter(|c| c.has_gamma())
                .collect(),
        };
        if let Some(c) = controllers.iter().find(|c| !c.has_gamma()) {
            return Err(crate::Error::setting(
                name("controllers"),
                format!(
                    "{c}: has no γ to tune for (tune rbl or ral; rb is reported by rled verify for comparison)"
                ),
            ));
        }
        if controllers.is_empty() {
            return Err(crate::Error::setting(
                name("controllers"),
                "no controller with a γ (rbl, ral) to tune",
            ));
        }
        let mut gammas = gammas.unwrap_or_else(|| s.verify.gammas.clone());
        for (i, g) in gammas.iter().enumerate() {
            rled_synth::error::positive(&format!("{}[{i}]", name("gammas")), *g)?;
            if gammas[..i].contains(g) {
                let field = format!("{}[{i}]", name("gammas"));
                return Err(crate::Error::input(field, g, "listed twice"));
            }
        }
        if frontier {
            // Smallest first: the scan stops at the first γ met (see `run`).
            gammas.sort_by(f64::total_cmp);
        }
        if let Some(list) = &ts_list {
            for (i, ts) in list.iter().enumerate() {
                rled_synth::error::positive(&format!("{}[{i}]", name("ts_list")), *ts)?;
            }
        }
        app::validate(&s)?;
        for &c in &controllers {
            s.tune.validate(c, &s.gains, s.verify.seed)?;
        }
        let ts_list = match (ts_list, frontier) {
            (Some(l), true) => l,
            _ => vec![s.simulation.ts],
        };
        Ok(Self {
            scenario: s,
            controllers,
            gammas,
            frontier,
            ts_list,
        })
    }

    /// Every design the plan may tune, as its scenario (for the budget estimate).
    pub fn designs(&self) -> Vec<Scenario> {
        let mut all = Vec::new();
        for &ts in &self.ts_list {
            let mut at_ts = self.scenario.clone();
            at_ts.simulation.set_ts(ts);
            for &c in &self.controllers {
                for &g in &self.gammas {
                    all.push(design_scenario(&at_ts, c, g));
                }
            }
        }
        all
    }
}

/// An option's name as the caller spells it: `--ts-list` on the command line (`flag` =
/// `"--"`), `ts_list` as a Python keyword (`flag` = `""`).
fn option_name(flag: &str, name: &str) -> String {
    if flag.is_empty() {
        name.to_string()
    } else {
        format!("{flag}{}", name.replace('_', "-"))
    }
}

/// Small budgets for the search and the verifications (`rled tune --quick`: tests, CI):
/// fewer rounds, a smaller pool, 100 Monte-Carlo samples, a shorter search, no
/// sensitivity samples, a coarser deviation margin.
pub fn quick(s: &mut Scenario) {
    s.tune.quick();
    let v = &mut s.verify;
    v.samples = v.samples.min(100);
    v.violation_rate = None;
    v.search.evaluations_per_stage = v.search.evaluations_per_stage.min(20);
    v.search.segments.truncate(3);
    v.search.energy_levels.truncate(2);
    v.search.sine_scan = v.search.sine_scan.min(12);
    v.search.sine_evaluations = v.search.sine_evaluations.min(16);
    v.sensitivity.samples = 0;
    v.sensitivity.ts.clear();
    v.sensitivity.bisection_steps = v.sensitivity.bisection_steps.min(2);
    v.margins.bisection_steps = v.margins.bisection_steps.min(2);
    v.dissipation = false;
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
    pub phases: DesignTimes,
}

/// A finished `rled tune`: the report and the files `--out` holds (`tune.json` last).
#[derive(Debug)]
pub struct TuneRun {
    /// `tune.json`.
    pub report: TuneReport,
    /// `(name, bytes)`: the tuned scenarios, their verify reports, `tune.json`.
    pub files: Vec<(String, Vec<u8>)>,
}

impl TuneRun {
    /// Whether every design tuned ended not falsified.
    pub fn all_found(&self) -> bool {
        self.report
            .designs
            .iter()
            .all(|d| d.tuning.ending == Ending::NotFalsified)
    }

    /// Whether the frontier has a γ at every sampling period (met by the given or the
    /// tuned gains); an empty frontier list (no `--frontier`) has nothing missing.
    pub fn frontier_complete(&self) -> bool {
        self.report
            .frontier
            .iter()
            .all(|f| f.start_gamma.is_some() || f.tuned_gamma.is_some())
    }
}

/// Run a plan: tune each design in turn (for a frontier, per sampling period and
/// controller, γ upwards until one is met, then the scenario's gains alone by verify).
/// `note` receives one line as each design ends.
pub fn run(
    plan: &TunePlan,
    progress: &dyn Progress,
    note: &dyn Fn(&str),
) -> crate::Result<TuneRun> {
    let t0 = std::time::Instant::now();
    let s = &plan.scenario;
    let total = plan.designs().len();
    let single = total == 1;
    let mut done = 0;
    let mut designs = Vec::new();
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut times = Vec::new();
    let mut frontier = Vec::new();
    for &ts in &plan.ts_list {
        let mut at_ts = s.clone();
        at_ts.simulation.set_ts(ts);
        for &c in &plan.controllers {
            let mut row = FrontierRow {
                ts,
                controller: c,
                start_gamma: None,
                tuned_gamma: None,
                tried: Vec::new(),
                start_tried: Vec::new(),
            };
            for &g in &plan.gammas {
                let ds = design_scenario(&at_ts, c, g);
                if plan.frontier && row.tuned_gamma.is_some() {
                    // The frontier scans γ upwards: tuned gains met a smaller γ already,
                    // so only the scenario's gains are still checked, by verify alone.
                    if row.start_gamma.is_some() {
                        break;
                    }
                    row.start_tried.push(g);
                    if passed(&app::verify(&ds, progress)?) {
                        row.start_gamma = Some(g);
                    }
                    continue;
                }
                let t = std::time::Instant::now();
                done += 1;
                let label = if plan.frontier {
                    format!("{c} γ = {g}, ts = {ts} s (design {done})")
                } else {
                    format!("{c} γ = {g}, ts = {ts} s ({done}/{total})")
                };
                let prefixed = crate::progress::Prefixed {
                    inner: progress,
                    prefix: label.clone(),
                };
                let (mut tuning, text) = tune_design(&ds, &s.tune, &prefixed)?;
                note(&format!(
                    "rled tune: {label}: {} in {:.0} s",
                    match tuning.ending {
                        Ending::NotFalsified => "design found, not falsified on fresh samples",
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
                } else if plan.frontier {
                    tuning.tuned_file = format!("ts{ts}-{}", tuning.tuned_file);
                    tuning.verify_file = format!("ts{ts}-{}", tuning.verify_file);
                }
                files.push((
                    tuning.tuned_file.clone(),
                    tuned_toml(&tuning, &text).into_bytes(),
                ));
                files.push((
                    tuning.verify_file.clone(),
                    crate::output::json_bytes(&tuning.final_verify)?,
                ));
                designs.push(DesignEntry { ts, tuning });
            }
            if plan.frontier {
                frontier.push(row);
            }
        }
    }
    let report = TuneReport {
        schema_version: 2,
        tool: format!("rled {}", env!("CARGO_PKG_VERSION")),
        kind: "tune",
        scenario: serde_json::to_value(s)?,
        evidence: "not falsified = no validated counter-example in N Monte-Carlo samples of verify.distribution (violation rate bounded by Clopper-Pearson at confidence 1 - beta) and the worst-case search's budget; a design's verdict is its certification, drawn from a seed the tuner never scored, attacked or selected with; sampled evidence, never a proof".into(),
        designs,
        frontier,
        timings: Timings {
            total_s: t0.elapsed().as_secs_f64(),
            designs: times,
        },
    };
    files.push(("tune.json".into(), crate::output::json_bytes(&report)?));
    Ok(TuneRun { report, files })
}

/// Whether a verify report's only design was not falsified.
fn passed(r: &rled_verify::report::Report) -> bool {
    status_of(r) == Some(Status::NotFalsified)
}

fn tuned_toml(t: &DesignTuning, text: &str) -> String {
    format!(
        "# rled tune: {} with γ = {} ({}); the spec is the input scenario's.\n# Replay the certification: rled verify --config THIS_FILE (verify.seed = {}, a seed the tuner never drew from)\n{text}",
        t.controller,
        t.gamma,
        match t.ending {
            Ending::NotFalsified => "not falsified by its certification on fresh samples",
            Ending::BudgetSpent => "budget spent: the best design found, still falsified",
        },
        t.certifications.last().map_or(0, |c| c.seed),
    )
}
