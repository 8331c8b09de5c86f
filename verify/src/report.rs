//! The report of `rled verify`: plain data, serialised as one JSON document. Floats that
//! can be non-finite are `Option`s (`null`), so a report always parses back exactly.

use crate::disturbance::DisturbanceSpec;
use crate::families::{Deviation, Family};
use crate::sim::{Dissipation, Outcome};
use crate::system::EvalInput;
use serde::{Deserialize, Serialize};

/// Bumped whenever a field changes meaning or is removed.
pub const SCHEMA_VERSION: u32 = 1;

/// A whole report (or, with `shard` set, one shard's rows).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Report {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// `rled <version>`.
    pub tool: String,
    /// `K/N` for a shard report; `None` for a full report.
    pub shard: Option<String>,
    /// The full scenario, with the `[verify]` settings the run used.
    pub scenario: serde_json::Value,
    /// The seed.
    pub seed: u64,
    /// How sample `i` is seeded.
    pub seeding: String,
    /// N: Monte-Carlo samples per design (of the whole run, not the shard).
    pub samples: u64,
    /// One entry per controller and `γ`.
    pub designs: Vec<DesignReport>,
}

/// Everything about one design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignReport {
    /// `rb`, `rbl`, `ral`.
    pub controller: String,
    /// `γ`; `None` for RB.
    pub gamma: Option<f64>,
    /// `ε0` of the spec.
    pub eps0: f64,
    /// Sampling period, s.
    pub ts: f64,
    /// RK4 substeps per period.
    pub substeps: usize,
    /// Per-sample rows (all, or the worst ones).
    pub rows: Vec<Row>,
    /// Monte-Carlo statistics (absent in a shard report).
    pub monte_carlo: Option<McSummary>,
    /// The proof's evidence: the dissipation inequality (30) and its premises.
    pub dissipation: Option<DissipationSummary>,
    /// Worst-case search.
    pub search: Option<SearchReport>,
    /// Candidate counter-examples and their validation with twice the substeps.
    pub candidates: Vec<Candidate>,
    /// The best lower bound on the gain found.
    pub gain_lower_bound: Option<GainBound>,
    /// Sampling-rate sensitivity.
    pub sensitivity: Option<SensitivityReport>,
    /// The deployed loop's margins (`verify.margins`).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub margins: Option<MarginsReport>,
    /// The verdict.
    pub verdict: Option<Verdict>,
}

/// The dissipation check of one run, made JSON-safe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RowDissipation {
    /// Fraction of sample periods over which (30) fails.
    pub violating_period_fraction: f64,
    /// Largest one-period excess.
    pub worst_period_excess: Option<f64>,
    /// Largest excess of (30) integrated from 0.
    pub worst_cumulative_excess: Option<f64>,
    /// Where, s.
    pub worst_cumulative_t: f64,
    /// Fraction of the grid where premise (3) fails.
    pub df_violated_fraction: f64,
    /// Fraction of the grid where premise (21) fails.
    pub id_violated_fraction: f64,
}

impl From<&Dissipation> for RowDissipation {
    fn from(d: &Dissipation) -> Self {
        let f = |x: f64| x.is_finite().then_some(x);
        Self {
            violating_period_fraction: if d.periods > 0 {
                d.violating_periods as f64 / d.periods as f64
            } else {
                0.0
            },
            worst_period_excess: f(d.worst_period_excess),
            worst_cumulative_excess: f(d.worst_cumulative_excess),
            worst_cumulative_t: d.worst_cumulative_t,
            df_violated_fraction: d.df_violated_fraction,
            id_violated_fraction: d.id_violated_fraction,
        }
    }
}

/// One Monte-Carlo sample's results for one design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Row {
    /// Sample index i (seeded by (seed, i)).
    pub index: u64,
    /// Payload, kg.
    pub payload: f64,
    /// The plant's deviation (absent: none).
    #[serde(default, skip_serializing_if = "Deviation::is_zero")]
    pub deviation: Deviation,
    /// Target energy of w, N²·m²·s.
    pub energy: f64,
    /// Family per joint.
    pub families: Vec<Family>,
    /// `completed` or `diverged`.
    pub outcome: Outcome,
    /// `‖z‖_T/‖w‖_T` at the horizon.
    pub ratio: Option<f64>,
    /// `max_T (‖z‖_T − γ‖w‖_T)⁺`.
    pub eps0_required: Option<f64>,
    /// `max_T (‖z‖_T − ε0)⁺/‖w‖_T`.
    pub gamma_eff: f64,
    /// Time of the worst prefix, s.
    pub worst_t: f64,
    /// Peak voltage per motor, V.
    pub peak_voltage: Vec<f64>,
    /// Whether the spec fails on this sample (`None` for RB).
    pub violation: Option<bool>,
    /// Dissipation check.
    pub dissipation: Option<RowDissipation>,
}

/// Quantiles of `gamma_eff` over the samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Quantiles {
    /// Mean.
    pub mean: f64,
    /// Median.
    pub p50: f64,
    /// 90 %.
    pub p90: f64,
    /// 99 %.
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

/// Monte-Carlo statistics of one design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct McSummary {
    /// N.
    pub samples: u64,
    /// k (`None` for RB).
    pub violations: Option<u64>,
    /// Diverged runs.
    pub diverged: u64,
    /// β.
    pub beta: f64,
    /// One-sided Clopper–Pearson upper bound on the violation probability at confidence
    /// 1 − β, for this distribution only.
    pub violation_rate_upper: Option<f64>,
    /// `gamma_eff` statistics.
    pub gamma_eff: Quantiles,
    /// Largest `‖z‖/‖w‖` at the horizon.
    pub ratio_max: f64,
    /// Largest peak voltage per motor, V.
    pub peak_voltage_max: Vec<f64>,
}

/// The dissipation evidence over all samples of one design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DissipationSummary {
    /// Runs checked.
    pub runs: u64,
    /// Runs on which (30) integrated from 0 fails somewhere.
    pub runs_integrated_violated: u64,
    /// Of the spec violations, how many also break (30) integrated.
    pub runs_integrated_violated_among_spec_violations: u64,
    /// Spec violations.
    pub spec_violations: u64,
    /// Mean fraction of sample periods over which (30) fails.
    pub mean_violating_period_fraction: f64,
    /// The largest integrated excess.
    pub worst_cumulative_excess: Option<f64>,
    /// Where, s.
    pub worst_cumulative_t: f64,
    /// On which sample.
    pub worst_sample: u64,
    /// Runs on which premise (3) fails somewhere.
    pub runs_premise3_violated: u64,
    /// Runs on which premise (21) fails somewhere.
    pub runs_premise21_violated: u64,
    /// Mean grid fraction where (3) fails.
    pub mean_premise3_violated_fraction: f64,
    /// Mean grid fraction where (21) fails.
    pub mean_premise21_violated_fraction: f64,
    /// What breaks, in words.
    pub diagnosis: Vec<String>,
}

/// A candidate counter-example and its validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Candidate {
    /// Where it comes from.
    pub source: String,
    /// Controller.
    pub controller: String,
    /// `γ`.
    pub gamma: Option<f64>,
    /// Payload, kg.
    pub payload: f64,
    /// The plant's deviation (absent: none).
    #[serde(default, skip_serializing_if = "Deviation::is_zero")]
    pub deviation: Deviation,
    /// Sampling period, s.
    pub ts: f64,
    /// Substeps of the first simulation.
    pub substeps: usize,
    /// Simulated time, s.
    pub horizon: f64,
    /// The disturbance (the witness signal): replay with `rled simulate`.
    pub disturbance: DisturbanceSpec,
    /// `eps0_required` of the first simulation.
    pub eps0_required: Option<f64>,
    /// `gamma_eff` of the first simulation.
    pub gamma_eff: f64,
    /// Outcome of the first simulation.
    pub outcome: Outcome,
    /// `eps0_required − ε0` (positive: violates; `None`: diverged).
    pub margin: Option<f64>,
    /// `eps0_required` with twice the substeps (only for violations).
    pub fine_eps0_required: Option<f64>,
    /// Outcome with twice the substeps.
    pub fine_outcome: Option<Outcome>,
    /// Margin with twice the substeps.
    pub fine_margin: Option<f64>,
    /// `|margin − fine_margin|`.
    pub difference: Option<f64>,
    /// Still violates with twice the substeps, by more than the difference.
    pub counter_example: bool,
}

/// A lower bound on the gain: `gamma_eff` of one run, no `γ` below it meets the spec.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainBound {
    /// The bound (the smaller of the run and its re-run with twice the substeps).
    pub gamma_eff: f64,
    /// Which run.
    pub source: String,
    /// Its payload, kg.
    pub payload: f64,
}

/// The search at one energy level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LevelReport {
    /// `∫‖w‖²` of every candidate, N²·m²·s.
    pub energy: f64,
    /// Runs spent.
    pub evaluations: u64,
    /// Best `eps0_required` after each refinement stage (segments, value).
    pub stages: Vec<(usize, f64)>,
    /// The best `eps0_required`.
    pub best_eps0_required: f64,
    /// Its `gamma_eff`.
    pub best_gamma_eff: f64,
    /// The best candidate's payload, kg.
    pub best_payload: f64,
    /// Its plant deviation.
    #[serde(default, skip_serializing_if = "Deviation::is_zero")]
    pub best_deviation: Deviation,
    /// The best candidate (piecewise constant per joint).
    pub best_disturbance: DisturbanceSpec,
    /// Where it started.
    pub started_from: String,
    /// The frequency stage (`search.sines` > 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequency_stage: Option<FrequencyStage>,
}

/// What the search's frequency stage found at one energy level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrequencyStage {
    /// Its runs (scan, zooms, CMA-ES).
    pub evaluations: u64,
    /// The band it searched, Hz.
    pub band_hz: (f64, f64),
    /// The scan frequency with the largest objective, Hz.
    pub scan_best_hz: f64,
    /// The frequencies of its best point, Hz.
    pub best_hz: Vec<f64>,
    /// That point's `gamma_eff`.
    pub best_gamma_eff: f64,
    /// Whether that point is the level's best (it then is `best_disturbance`).
    pub level_best: bool,
}

impl LevelReport {
    /// The best candidate as a probe.
    pub fn best_probe(&self, horizon: f64) -> Probe {
        Probe {
            source: format!("search, energy {:.4e}", self.energy),
            disturbance: self.best_disturbance.clone(),
            payload: self.best_payload,
            deviation: self.best_deviation,
            horizon,
        }
    }
}

/// The worst-case search of one design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchReport {
    /// Method and basis.
    pub method: String,
    /// Runs spent in total.
    pub evaluations: u64,
    /// Per energy level.
    pub levels: Vec<LevelReport>,
}

/// One sampling period of the sensitivity table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensitivityRow {
    /// Sampling period, s.
    pub ts: f64,
    /// RK4 substeps per period of the runs at this `ts`
    /// ([`crate::system::TestSystem::substeps_at`]: no coarser a step than the design's).
    #[serde(default)]
    pub substeps: usize,
    /// A probe violates and survives the twice-the-substeps check.
    pub falsified: bool,
    /// Largest `gamma_eff` over the probes.
    pub gamma_eff_max: f64,
    /// Largest `eps0_required − ε0` over the probes (`None`: a probe diverged).
    pub margin_max: Option<f64>,
    /// Part of the bisection (not of the requested list).
    pub bisection: bool,
    /// Monte-Carlo samples run at this `ts` (listed `ts` only; `None` in the bisection).
    #[serde(default)]
    pub mc_samples: Option<u64>,
    /// How many of them violate the spec at this `ts`.
    #[serde(default)]
    pub mc_violations: Option<u64>,
    /// One-sided Clopper–Pearson upper bound on the violation probability at this `ts`.
    #[serde(default)]
    pub mc_violation_upper: Option<f64>,
}

/// The sampling-rate sensitivity of one design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensitivityReport {
    /// The probe set (sources).
    pub probes: Vec<String>,
    /// One row per period tested, increasing `ts`.
    pub rows: Vec<SensitivityRow>,
    /// The largest `ts` in `[ts_min, ts_max]` found not falsified (`None`: falsified at ts_min).
    pub largest_not_falsified_ts: Option<f64>,
    /// The smallest `ts` found falsified above it (`None`: not falsified at ts_max).
    pub smallest_falsified_ts: Option<f64>,
}

/// One value a margin tested.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarginRow {
    /// The value (the axis's unit).
    pub value: f64,
    /// A probe violates and survives the twice-the-substeps check.
    pub falsified: bool,
    /// Largest `gamma_eff` over the probes.
    pub gamma_eff_max: f64,
    /// Largest `eps0_required − ε0` over the probes (`None`: a probe diverged).
    pub margin_max: Option<f64>,
}

/// How far one quantity of the deployed loop may move, everything else as the scenario
/// has it, before the probes find a violation (bisection on a grid, assuming that a more
/// demanding value never passes where a milder one fails).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarginAxis {
    /// `delay`, `encoder_counts` or `motor_deviation`.
    pub quantity: String,
    /// `s`, `counts/rev` or `relative`.
    pub unit: String,
    /// What is tested at each value, in words.
    pub meaning: String,
    /// The mildest and the most demanding value of the grid.
    pub range: [f64; 2],
    /// The grid's step near the answer (the margin's resolution), in the axis's unit.
    pub resolution: f64,
    /// The most demanding value not falsified (`None`: falsified at the mildest).
    pub tolerated: Option<f64>,
    /// The mildest value falsified (`None`: not falsified at the most demanding).
    pub falsified_at: Option<f64>,
    /// Every value tested, in the order tested.
    pub tested: Vec<MarginRow>,
}

impl MarginAxis {
    /// The margin in words: "delay ≤ 0.6 ms (falsified at 0.7 ms)".
    pub fn describe(&self) -> String {
        // Four decimals at most, trailing zeros dropped: "0.6 ms", "0 ms", "±18.75 %".
        let short = |x: f64| {
            let t = format!("{x:.4}");
            let t = t.trim_end_matches('0').trim_end_matches('.');
            if t == "-0" {
                "0".to_string()
            } else {
                t.to_string()
            }
        };
        let show = |v: f64| match self.quantity.as_str() {
            "delay" => format!("{} ms", short(v * 1e3)),
            "encoder_counts" => format!("{v:.0} counts/rev"),
            "motor_deviation" => format!("±{} %", short(v * 100.0)),
            _ => format!("{} {}", short(v), self.unit),
        };
        let (name, bound) = match self.quantity.as_str() {
            "delay" => ("delay", "≤"),
            "encoder_counts" => ("encoders", "≥"),
            "motor_deviation" => ("motor constants", "within"),
            q => (q, "≤"),
        };
        match (self.tolerated, self.falsified_at) {
            (Some(t), Some(f)) => format!("{name} {bound} {} (falsified at {})", show(t), show(f)),
            (Some(t), None) => format!("{name} {bound} {} (the whole range)", show(t)),
            (None, Some(f)) => format!("{name}: falsified even at {}", show(f)),
            (None, None) => format!("{name}: not tested"),
        }
    }
}

/// The deployed loop's margins of one design (`verify.margins`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarginsReport {
    /// The probe set (sources), as the sensitivity's.
    pub probes: Vec<String>,
    /// Computation delay, encoder resolution, motors' constants.
    pub axes: Vec<MarginAxis>,
}

/// Verdict status. Sampled evidence never says "verified".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// A validated counter-example exists.
    Falsified,
    /// No validated counter-example was found (a statement about the search and the
    /// distribution only).
    NotFalsified,
    /// RB: no γ to test; gains reported for comparison.
    ComparisonOnly,
}

/// The verdict of one design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Verdict {
    /// `falsified`, `not-falsified` or `comparison-only`.
    pub status: Status,
    /// N.
    pub samples: u64,
    /// k.
    pub violations: Option<u64>,
    /// Clopper–Pearson upper bound at 1 − β.
    pub violation_rate_upper: Option<f64>,
    /// β.
    pub beta: f64,
    /// Worst-case search runs.
    pub search_evaluations: u64,
    /// The best lower bound on the gain.
    pub gain_lower_bound: f64,
    /// The validated counter-example.
    pub witness: Option<Candidate>,
    /// The disturbance class the verdict covers ([`crate::Distribution::describe`]).
    #[serde(default)]
    pub class: String,
    /// The run stopped at this design's first validated violation
    /// (`verify --stop-at-first`): `samples` and `violations` count the samples run, and
    /// there is no Clopper–Pearson bound (the sample size depended on the outcome).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub stopped_early: bool,
}

/// A fixed disturbance to test besides the samples: the scenario's own.
#[derive(Debug, Clone)]
pub struct Probe {
    /// Where it comes from.
    pub source: String,
    /// The disturbance.
    pub disturbance: DisturbanceSpec,
    /// The payload, kg.
    pub payload: f64,
    /// The plant's deviation.
    pub deviation: Deviation,
    /// Simulated time, s.
    pub horizon: f64,
}

impl Candidate {
    /// Its first run.
    pub fn input(&self) -> EvalInput<'_> {
        EvalInput {
            w: &self.disturbance,
            payload: self.payload,
            deviation: self.deviation,
            ts: self.ts,
            substeps: self.substeps,
            horizon: self.horizon,
            dissipation: false,
            overrides: Default::default(),
        }
    }
}

impl Probe {
    /// Its run at `ts` with `substeps` RK4 steps per period.
    pub fn input(&self, ts: f64, substeps: usize) -> EvalInput<'_> {
        EvalInput {
            w: &self.disturbance,
            payload: self.payload,
            deviation: self.deviation,
            ts,
            substeps,
            horizon: self.horizon,
            dissipation: false,
            overrides: Default::default(),
        }
    }
}
