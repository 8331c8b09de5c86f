//! Monte-Carlo and worst-case verification of `‖z‖_T ≤ γ‖w‖_T + ε0` (`[verify]` settings,
//! the sample phase, and the deterministic finishing phase that `rled verify` and
//! `rled merge` share).
//!
//! A run is split in two so that it can be sharded:
//! 1. [`run_samples`]: the Monte-Carlo rows of a set of sample indices (any slice of
//!    `0..N`, in parallel); a shard report holds only these.
//! 2. [`finish`]: from all rows, the statistics, the worst-case search (started from the
//!    worst samples), the validation of counter-examples, the sampling-rate sensitivity
//!    and the verdicts. It depends only on the rows, the settings and the seed, never on
//!    the thread count, so a merged report is byte-identical to a single run's.

use crate::disturbance::DisturbanceSpec;
use crate::families::{Distribution, Family, draw};
use crate::lanes::Exec;
use crate::report::*;
use crate::stats::{clopper_pearson_upper, quantile, samples_for_rate};
use crate::system::{Eval, EvalInput, TestSystem};
use rayon::prelude::*;
use rled_synth::ControllerKind;
use rled_synth::error::{SynthError, positive};
use serde::{Deserialize, Serialize};

/// Which per-sample rows a final report keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RowsKept {
    /// Every sample.
    All,
    /// The `worst_rows` samples with the largest `gamma_eff`, plus summary statistics.
    #[default]
    Worst,
}

/// `[verify.search]`: the worst-case search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SearchSettings {
    /// Run the search at all (`search = false` in `[verify]`, or `enabled = false` here,
    /// turns it off explicitly; its lists must then be left as they are or empty).
    #[serde(skip_serializing_if = "is_true")]
    pub enabled: bool,
    /// Energy levels as fractions of `distribution.energy_max`.
    pub energy_levels: Vec<f64>,
    /// Segments per joint of the piecewise-constant basis, coarse to fine.
    pub segments: Vec<usize>,
    /// Runs per refinement stage and energy level (CMA-ES generations × population).
    pub evaluations_per_stage: usize,
    /// CMA-ES population.
    pub population: usize,
    /// The search starts from this many of the worst Monte-Carlo samples (and the
    /// scenario's own disturbance).
    pub starts: usize,
    /// Search over the payload too (within the distribution's range).
    pub payload: bool,
}

fn is_true(b: &bool) -> bool {
    *b
}

/// `[verify.search]` as a table, or `search = true/false` in `[verify]`.
fn search_table_or_flag<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<SearchSettings, D::Error> {
    struct V;
    impl<'de> serde::de::Visitor<'de> for V {
        type Value = SearchSettings;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a [verify.search] table, or true / false")
        }
        fn visit_bool<E: serde::de::Error>(self, on: bool) -> Result<SearchSettings, E> {
            Ok(SearchSettings {
                enabled: on,
                ..SearchSettings::default()
            })
        }
        fn visit_map<M: serde::de::MapAccess<'de>>(self, m: M) -> Result<SearchSettings, M::Error> {
            SearchSettings::deserialize(serde::de::value::MapAccessDeserializer::new(m))
        }
    }
    d.deserialize_any(V)
}

impl Default for SearchSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            energy_levels: vec![1.0, 0.1, 0.01],
            segments: vec![4, 8, 16, 32, 64],
            evaluations_per_stage: 40,
            population: 8,
            starts: 3,
            payload: true,
        }
    }
}

/// `[verify.sensitivity]`: the sampling-rate sensitivity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensitivitySettings {
    /// Sampling periods tested, s.
    pub ts: Vec<f64>,
    /// Bisection range for the largest not-falsified `ts`, s.
    pub ts_min: f64,
    /// Upper end of the range, s.
    pub ts_max: f64,
    /// Bisection steps (in log `ts`).
    pub bisection_steps: usize,
    /// Worst Monte-Carlo samples in the probe set (besides the scenario's disturbance and
    /// the search's best per energy level).
    pub probes: usize,
    /// Monte-Carlo samples (indices `0 … samples − 1` of the distribution) run again at
    /// each listed `ts`, for a violation count and its Clopper–Pearson bound there.
    pub samples: u64,
}

impl Default for SensitivitySettings {
    fn default() -> Self {
        Self {
            ts: vec![1e-3, 5e-4, 1e-4],
            ts_min: 1e-4,
            ts_max: 4e-3,
            bisection_steps: 5,
            probes: 4,
            // 100 runs at 0.1 ms cost as much as 1 000 at 1 ms: enough for a rate at each
            // ts within the 5-minute default budget.
            samples: 100,
        }
    }
}

/// `[verify]` settings of a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VerifySettings {
    /// Controllers tested (RB is reported for comparison only).
    pub controllers: Vec<ControllerKind>,
    /// `γ` values tested for RBL and RAL (the paper's 1.0, 0.3, 0.15).
    pub gammas: Vec<f64>,
    /// Monte-Carlo samples N per design.
    pub samples: u64,
    /// If set, N is chosen so that k = 0 violations bound the rate below this.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub violation_rate: Option<f64>,
    /// Seed; sample i is drawn from ChaCha8(seed) stream i.
    pub seed: u64,
    /// `1 − β` is the confidence of the Clopper–Pearson bound.
    pub beta: f64,
    /// Rows kept in the report.
    pub rows: RowsKept,
    /// Rows kept with `rows = "worst"`.
    pub worst_rows: usize,
    /// Monte-Carlo violations re-simulated with twice the substeps.
    pub validate: usize,
    /// Evaluate the storage function V2 and the dissipation inequality (30) on every sample.
    pub dissipation: bool,
    /// The scenario distribution.
    pub distribution: Distribution,
    /// The worst-case search (`search = false`: none).
    #[serde(deserialize_with = "search_table_or_flag")]
    pub search: SearchSettings,
    /// The sampling-rate sensitivity.
    pub sensitivity: SensitivitySettings,
}

impl Default for VerifySettings {
    fn default() -> Self {
        Self {
            controllers: ControllerKind::ALL.to_vec(),
            gammas: rled_synth::paper::GAMMAS.to_vec(),
            samples: 1000,
            violation_rate: None,
            seed: 1,
            beta: 1e-3,
            rows: RowsKept::Worst,
            worst_rows: 10,
            validate: 5,
            dissipation: true,
            distribution: Distribution::default(),
            search: SearchSettings::default(),
            sensitivity: SensitivitySettings::default(),
        }
    }
}

impl VerifySettings {
    /// Check the settings; `arm_payload_max` bounds the payload range.
    pub fn validate(&self, arm_payload_max: f64) -> Result<(), SynthError> {
        if self.controllers.is_empty() {
            return Err(SynthError::new(
                "verify.controllers",
                "[]",
                "list at least one controller",
            ));
        }
        if self.controllers.iter().any(|c| c.has_gamma()) && self.gammas.is_empty() {
            return Err(SynthError::new(
                "verify.gammas",
                "[]",
                "list at least one γ for RBL/RAL",
            ));
        }
        for (i, g) in self.gammas.iter().enumerate() {
            positive(&format!("verify.gammas[{i}]"), *g)?;
            if let Some(j) = self.gammas[..i].iter().position(|h| h == g) {
                return Err(SynthError::new(
                    format!("verify.gammas[{i}]"),
                    g,
                    format!("is listed twice (also verify.gammas[{j}]): each design runs once"),
                ));
            }
        }
        for (i, c) in self.controllers.iter().enumerate() {
            if let Some(j) = self.controllers[..i].iter().position(|d| d == c) {
                return Err(SynthError::new(
                    format!("verify.controllers[{i}]"),
                    c,
                    format!(
                        "is listed twice (also verify.controllers[{j}]): each design runs once"
                    ),
                ));
            }
        }
        if !(self.beta > 0.0 && self.beta < 1.0) {
            return Err(SynthError::new(
                "verify.beta",
                self.beta,
                "must lie in (0, 1)",
            ));
        }
        if let Some(e) = self.violation_rate {
            if !(e > 0.0 && e < 1.0) {
                return Err(SynthError::new(
                    "verify.violation_rate",
                    e,
                    "must lie in (0, 1)",
                ));
            }
        } else if self.samples == 0 {
            return Err(SynthError::new("verify.samples", 0, "must be >= 1"));
        }
        self.distribution.validate(arm_payload_max)?;
        let s = &self.search;
        if s.enabled {
            for (field, empty) in [
                ("verify.search.energy_levels", s.energy_levels.is_empty()),
                ("verify.search.segments", s.segments.is_empty()),
            ] {
                if empty {
                    return Err(SynthError::new(
                        field,
                        "[]",
                        "an empty list would skip the worst-case search silently: list at least one entry, or set `search = false` in [verify]",
                    ));
                }
            }
        }
        for (i, l) in s.energy_levels.iter().enumerate() {
            positive(&format!("verify.search.energy_levels[{i}]"), *l)?;
            if *l > 1.0 {
                return Err(SynthError::new(
                    format!("verify.search.energy_levels[{i}]"),
                    l,
                    "is a fraction of distribution.energy_max: must be <= 1",
                ));
            }
        }
        // Positive first: the refinement check divides by the previous entry.
        for (i, &n) in s.segments.iter().enumerate() {
            if n == 0 {
                return Err(SynthError::new(
                    format!("verify.search.segments[{i}]"),
                    0,
                    "must be >= 1",
                ));
            }
        }
        for (i, w) in s.segments.windows(2).enumerate() {
            if w[1] < w[0] || w[1] % w[0] != 0 {
                return Err(SynthError::new(
                    format!("verify.search.segments[{}]", i + 1),
                    w[1],
                    "each refinement must be a multiple of the previous one",
                ));
            }
        }
        if s.population < 2 {
            return Err(SynthError::new(
                "verify.search.population",
                s.population,
                "must be >= 2",
            ));
        }
        let t = &self.sensitivity;
        for (i, ts) in t.ts.iter().enumerate() {
            positive(&format!("verify.sensitivity.ts[{i}]"), *ts)?;
        }
        positive("verify.sensitivity.ts_min", t.ts_min)?;
        positive("verify.sensitivity.ts_max", t.ts_max)?;
        if t.ts_max <= t.ts_min {
            return Err(SynthError::new(
                "verify.sensitivity.ts_max",
                t.ts_max,
                format!("must be > ts_min = {}", t.ts_min),
            ));
        }
        Ok(())
    }

    /// N: `samples`, or the k = 0 sample size for `violation_rate`.
    pub fn sample_count(&self) -> u64 {
        match self.violation_rate {
            Some(e) => samples_for_rate(e, self.beta),
            None => self.samples,
        }
    }
}

/// Progress reporting (a bar on a terminal; nothing in tests).
pub trait Progress: Sync {
    /// A new phase with `total` units of work.
    fn phase(&self, name: &str, total: u64);
    /// `n` units done.
    fn inc(&self, n: u64);
    /// A point between units of work where a front end may stop the run: the Python
    /// module unwinds from here on Ctrl-C, so the tasks rayon has not started yet end at
    /// once instead of running to their first `inc`. Called at the start of each parallel
    /// task; the default does nothing.
    fn checkpoint(&self) {}
}

/// No progress output.
#[derive(Debug, Clone, Copy)]
pub struct Silent;

impl Progress for Silent {
    fn phase(&self, _: &str, _: u64) {}
    fn inc(&self, _: u64) {}
}

fn fin(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

pub(crate) fn row_of(s: &crate::families::Sample, e: &Eval, eps0: f64, gamma: Option<f64>) -> Row {
    Row {
        index: s.index,
        payload: s.payload,
        energy: s.energy,
        families: s.families.clone(),
        outcome: e.outcome,
        ratio: e.ratio.and_then(fin),
        eps0_required: e.eps0_required.and_then(fin),
        gamma_eff: e.gamma_eff,
        worst_t: e.worst_t,
        peak_voltage: e.peak_voltage.clone(),
        violation: gamma.map(|_| e.margin(eps0).is_some_and(|m| m > 0.0)),
        dissipation: e.dissipation.as_ref().map(RowDissipation::from),
    }
}

/// The Monte-Carlo rows of `indices` for every design: `rows[d]` in index order.
/// Batched as [`Exec::detect`] says; the rows do not depend on it.
pub fn run_samples(
    designs: &[&dyn TestSystem],
    vs: &VerifySettings,
    indices: &[u64],
    progress: &dyn Progress,
) -> Vec<Vec<Row>> {
    run_samples_with(designs, vs, indices, progress, &Exec::detect())
}

/// Samples per parallel task of [`run_samples_with`]: a multiple of every lane width.
const SAMPLES_PER_TASK: usize = 32;

/// [`run_samples`] with the lanes and dispatch level given: tasks of
/// [`SAMPLES_PER_TASK`] consecutive samples in parallel, each design evaluating a task's
/// samples as one batch ([`TestSystem::evaluate_batch`]).
pub fn run_samples_with(
    designs: &[&dyn TestSystem],
    vs: &VerifySettings,
    indices: &[u64],
    progress: &dyn Progress,
    exec: &Exec,
) -> Vec<Vec<Row>> {
    let d = &vs.distribution;
    let horizon = d.run_horizon();
    let per_task: Vec<Vec<Vec<Row>>> = indices
        .par_chunks(SAMPLES_PER_TASK)
        .map(|chunk| {
            progress.checkpoint();
            let samples: Vec<_> = chunk
                .iter()
                .map(|&i| draw(d, vs.seed, i, designs[0].channels()))
                .collect();
            let rows = designs
                .iter()
                .map(|sys| {
                    let (ts, substeps) = sys.sampling();
                    let inputs: Vec<EvalInput<'_>> = samples
                        .iter()
                        .map(|s| EvalInput {
                            w: &s.disturbance,
                            payload: s.payload,
                            ts,
                            substeps,
                            horizon,
                            dissipation: vs.dissipation,
                        })
                        .collect();
                    let evals = sys.evaluate_batch(&inputs, exec);
                    samples
                        .iter()
                        .zip(&evals)
                        .map(|(s, e)| row_of(s, e, sys.eps0(), sys.gamma()))
                        .collect()
                })
                .collect();
            progress.inc(chunk.len() as u64);
            rows
        })
        .collect();
    (0..designs.len())
        .map(|k| per_task.iter().flat_map(|t| t[k].iter().cloned()).collect())
        .collect()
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
    /// Simulated time, s.
    pub horizon: f64,
}

/// Evaluate a candidate at `ts` and, if it violates, re-simulate with twice the
/// substeps: a counter-example only if it still violates by more than the difference.
pub fn validate_candidate(sys: &dyn TestSystem, p: &Probe, ts: f64, substeps: usize) -> Candidate {
    let e1 = sys.evaluate(&p.disturbance, p.payload, ts, substeps, p.horizon, false);
    let fine = (e1.margin(sys.eps0()).is_some_and(|m| m > 0.0)).then(|| {
        sys.evaluate(
            &p.disturbance,
            p.payload,
            ts,
            2 * substeps,
            p.horizon,
            false,
        )
    });
    candidate_of(sys, p, ts, substeps, e1, fine)
}

/// [`validate_candidate`] of each probe, in order, the runs batched as `exec` says
/// ([`TestSystem::evaluate_batch`]): the same candidates bit for bit.
pub fn validate_candidates(
    sys: &dyn TestSystem,
    probes: &[Probe],
    ts: f64,
    substeps: usize,
    exec: &Exec,
) -> Vec<Candidate> {
    let batch = |sub: usize, ps: &[&Probe]| -> Vec<Eval> {
        let inputs: Vec<EvalInput<'_>> = ps
            .iter()
            .map(|p| EvalInput {
                w: &p.disturbance,
                payload: p.payload,
                ts,
                substeps: sub,
                horizon: p.horizon,
                dissipation: false,
            })
            .collect();
        inputs
            .par_chunks(exec.lanes.max(1))
            .map(|c| sys.evaluate_batch(c, exec))
            .collect::<Vec<_>>()
            .into_iter()
            .flatten()
            .collect()
    };
    let all: Vec<&Probe> = probes.iter().collect();
    let coarse = batch(substeps, &all);
    let violating: Vec<&Probe> = probes
        .iter()
        .zip(&coarse)
        .filter(|(_, e)| e.margin(sys.eps0()).is_some_and(|m| m > 0.0))
        .map(|(p, _)| p)
        .collect();
    let mut fine = batch(2 * substeps, &violating).into_iter();
    probes
        .iter()
        .zip(coarse)
        .map(|(p, e1)| {
            let f = if e1.margin(sys.eps0()).is_some_and(|m| m > 0.0) {
                fine.next()
            } else {
                None
            };
            candidate_of(sys, p, ts, substeps, e1, f)
        })
        .collect()
}

/// The candidate from its run at `substeps` and, if that violates, at twice as many.
fn candidate_of(
    sys: &dyn TestSystem,
    p: &Probe,
    ts: f64,
    substeps: usize,
    e1: Eval,
    fine: Option<Eval>,
) -> Candidate {
    let eps0 = sys.eps0();
    let m1 = e1.margin(eps0);
    let m2 = fine.as_ref().and_then(|e| e.margin(eps0));
    let difference = match (m1, m2) {
        (Some(a), Some(b)) if a.is_finite() && b.is_finite() => Some((a - b).abs()),
        (Some(a), Some(b)) if a.is_infinite() && b.is_infinite() => Some(0.0),
        _ => None,
    };
    let validated = match (m2, difference) {
        (Some(b), Some(d)) => b > 0.0 && b > d,
        _ => false,
    };
    Candidate {
        source: p.source.clone(),
        controller: sys.controller(),
        gamma: sys.gamma(),
        payload: p.payload,
        ts,
        substeps,
        horizon: p.horizon,
        disturbance: p.disturbance.clone(),
        eps0_required: e1.eps0_required.and_then(fin),
        gamma_eff: e1.gamma_eff,
        outcome: e1.outcome,
        margin: m1.and_then(fin),
        fine_eps0_required: fine.as_ref().and_then(|e| e.eps0_required.and_then(fin)),
        fine_outcome: fine.as_ref().map(|e| e.outcome),
        fine_margin: m2.and_then(fin),
        difference,
        counter_example: validated,
    }
}

fn sample_probe(vs: &VerifySettings, channels: usize, index: u64) -> Probe {
    let s = draw(&vs.distribution, vs.seed, index, channels);
    Probe {
        source: format!("monte-carlo sample {index}"),
        disturbance: s.disturbance,
        payload: s.payload,
        horizon: vs.distribution.run_horizon(),
    }
}

/// Indices of the `k` rows with the largest key (ties: lower index first).
fn worst_by(rows: &[Row], k: usize, key: impl Fn(&Row) -> f64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..rows.len()).collect();
    idx.sort_by(|&a, &b| {
        key(&rows[b])
            .total_cmp(&key(&rows[a]))
            .then(rows[a].index.cmp(&rows[b].index))
    });
    idx.truncate(k);
    idx
}

fn row_severity(r: &Row) -> f64 {
    // Diverged runs first, then by gamma_eff: it exceeds γ exactly on the violations, and
    // unlike eps0_required (0 on every run below γ) it still orders the rest.
    if r.outcome == crate::sim::Outcome::Diverged {
        f64::MAX
    } else {
        r.gamma_eff
    }
}

fn summarise(rows: &[Row], vs: &VerifySettings, has_gamma: bool) -> McSummary {
    let n = rows.len() as u64;
    let k = rows.iter().filter(|r| r.violation == Some(true)).count() as u64;
    let ge: Vec<f64> = rows.iter().map(|r| r.gamma_eff).collect();
    let ratios: Vec<f64> = rows.iter().filter_map(|r| r.ratio).collect();
    let joints = rows.first().map_or(0, |r| r.peak_voltage.len());
    McSummary {
        samples: n,
        violations: has_gamma.then_some(k),
        diverged: rows
            .iter()
            .filter(|r| r.outcome == crate::sim::Outcome::Diverged)
            .count() as u64,
        beta: vs.beta,
        violation_rate_upper: has_gamma.then(|| clopper_pearson_upper(k, n, vs.beta)),
        gamma_eff: Quantiles {
            mean: if n > 0 {
                ge.iter().sum::<f64>() / n as f64
            } else {
                0.0
            },
            p50: quantile(&ge, 0.5).unwrap_or(0.0),
            p90: quantile(&ge, 0.9).unwrap_or(0.0),
            p99: quantile(&ge, 0.99).unwrap_or(0.0),
            max: ge.iter().cloned().fold(0.0, f64::max),
        },
        ratio_max: ratios.iter().cloned().fold(0.0, f64::max),
        peak_voltage_max: (0..joints)
            .map(|j| rows.iter().map(|r| r.peak_voltage[j]).fold(0.0, f64::max))
            .collect(),
    }
}

fn summarise_dissipation(rows: &[Row]) -> Option<DissipationSummary> {
    let with: Vec<(&Row, &RowDissipation)> = rows
        .iter()
        .filter_map(|r| r.dissipation.as_ref().map(|d| (r, d)))
        .collect();
    if with.is_empty() {
        return None;
    }
    let n = with.len() as f64;
    let cum_fail = |d: &RowDissipation| d.worst_cumulative_excess.is_none_or(|x| x > 0.0);
    let runs_integrated_fail = with.iter().filter(|(_, d)| cum_fail(d)).count() as u64;
    let worst = with
        .iter()
        .max_by(|a, b| {
            let ka = a.1.worst_cumulative_excess.unwrap_or(f64::MAX);
            let kb = b.1.worst_cumulative_excess.unwrap_or(f64::MAX);
            ka.total_cmp(&kb).then(b.0.index.cmp(&a.0.index))
        })
        .unwrap();
    let viol: Vec<&(&Row, &RowDissipation)> = with
        .iter()
        .filter(|(r, _)| r.violation == Some(true))
        .collect();
    let df_any = with
        .iter()
        .filter(|(_, d)| d.df_violated_fraction > 0.0)
        .count() as u64;
    let id_any = with
        .iter()
        .filter(|(_, d)| d.id_violated_fraction > 0.0)
        .count() as u64;
    let mean_df = with
        .iter()
        .map(|(_, d)| d.df_violated_fraction)
        .sum::<f64>()
        / n;
    let mean_id = with
        .iter()
        .map(|(_, d)| d.id_violated_fraction)
        .sum::<f64>()
        / n;
    let mean_periods = with
        .iter()
        .map(|(_, d)| d.violating_period_fraction)
        .sum::<f64>()
        / n;
    let mut diagnosis = Vec::new();
    if id_any > 0 {
        diagnosis.push(format!(
            "premise (21) ‖İ_d‖ ≤ ρId fails in {id_any} of {} runs (on {:.1}% of the grid on average): the bounding function does not bound İ_d, so (30) is not implied by the proof",
            with.len(),
            100.0 * mean_id
        ));
    }
    if df_any > 0 {
        diagnosis.push(format!(
            "premise (3) ‖Δf‖ ≤ ρΔf fails in {df_any} of {} runs (on {:.1}% of the grid on average)",
            with.len(),
            100.0 * mean_df
        ));
    }
    if id_any == 0 && df_any == 0 && runs_integrated_fail > 0 {
        diagnosis.push("the premises hold but (30) fails: the sampling (zero-order hold) breaks the continuous-time argument".into());
    }
    if runs_integrated_fail == 0 {
        diagnosis.push("the integrated dissipation inequality (30) holds on every run".into());
    }
    Some(DissipationSummary {
        runs: with.len() as u64,
        runs_integrated_violated: runs_integrated_fail,
        runs_integrated_violated_among_spec_violations: viol
            .iter()
            .filter(|(_, d)| cum_fail(d))
            .count() as u64,
        spec_violations: viol.len() as u64,
        mean_violating_period_fraction: mean_periods,
        worst_cumulative_excess: worst.1.worst_cumulative_excess,
        worst_cumulative_t: worst.1.worst_cumulative_t,
        worst_sample: worst.0.index,
        runs_premise3_violated: df_any,
        runs_premise21_violated: id_any,
        mean_premise3_violated_fraction: mean_df,
        mean_premise21_violated_fraction: mean_id,
        diagnosis,
    })
}

/// Finish a run from all Monte-Carlo rows (`rows[d]` for design `d`, indices `0..N` in
/// order): statistics, search, validation, sensitivity and verdicts.
pub fn finish(
    designs: &[&dyn TestSystem],
    vs: &VerifySettings,
    nominal: &Probe,
    rows: Vec<Vec<Row>>,
    progress: &dyn Progress,
) -> Vec<DesignReport> {
    finish_with(designs, vs, nominal, rows, progress, &Exec::detect())
}

/// [`finish`] with the batches of the search, validation and sensitivity given (the
/// report does not depend on them).
pub fn finish_with(
    designs: &[&dyn TestSystem],
    vs: &VerifySettings,
    nominal: &Probe,
    rows: Vec<Vec<Row>>,
    progress: &dyn Progress,
    exec: &Exec,
) -> Vec<DesignReport> {
    // The search's exact run count: it starts from the scenario's w and the worst rows.
    let total: u64 = designs
        .iter()
        .zip(&rows)
        .filter(|(d, _)| vs.search.enabled && d.gamma().is_some())
        .map(|(d, r)| crate::worst::planned_runs(*d, vs, 1 + vs.search.starts.min(r.len())))
        .sum();
    progress.phase("worst-case search", total);
    designs
        .par_iter()
        .zip(rows.into_par_iter())
        .map(|(sys, rows)| finish_design(*sys, vs, nominal, rows, progress, exec))
        .collect()
}

fn finish_design(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    nominal: &Probe,
    mut rows: Vec<Row>,
    progress: &dyn Progress,
    exec: &Exec,
) -> DesignReport {
    let gamma = sys.gamma();
    let (ts, substeps) = sys.sampling();
    let ch = sys.channels();
    let mc = summarise(&rows, vs, gamma.is_some());
    let dissipation = summarise_dissipation(&rows);
    let worst = worst_by(
        &rows,
        vs.search.starts.max(vs.sensitivity.probes),
        row_severity,
    );
    let worst_probes: Vec<Probe> = worst
        .iter()
        .map(|&i| sample_probe(vs, ch, rows[i].index))
        .collect();

    // The worst-case search (γ designs only).
    let search = gamma.filter(|_| vs.search.enabled).map(|_| {
        let starts: Vec<Probe> = std::iter::once(nominal.clone())
            .chain(worst_probes.iter().take(vs.search.starts).cloned())
            .collect();
        crate::worst::search_in(sys, vs, &starts, progress, exec)
    });

    // Candidates: the scenario's disturbance, the worst Monte-Carlo violations, the
    // search's best per level.
    let mut candidates = Vec::new();
    if gamma.is_some() {
        let mut probes = vec![nominal.clone()];
        let viol: Vec<usize> = worst_by(&rows, vs.validate, row_severity)
            .into_iter()
            .filter(|&i| rows[i].violation == Some(true))
            .collect();
        probes.extend(viol.iter().map(|&i| sample_probe(vs, ch, rows[i].index)));
        if let Some(s) = &search {
            probes.extend(
                s.levels
                    .iter()
                    .map(|l| l.best_probe(vs.distribution.run_horizon())),
            );
        }
        candidates = validate_candidates(sys, &probes, ts, substeps, exec);
    }
    let witness = candidates
        .iter()
        .filter(|c| c.counter_example)
        // Prefer a completed run with the largest validated margin (the clearest witness);
        // a diverged one only when no completed run violates.
        .max_by(|a, b| {
            let ka = a.fine_margin.unwrap_or(-1.0);
            let kb = b.fine_margin.unwrap_or(-1.0);
            ka.total_cmp(&kb)
        })
        .cloned();

    // The best lower bound on the gain: the largest γ_eff seen, re-simulated with twice
    // the substeps (the smaller of the two is reported).
    let mut best: (f64, Probe) = (nominal_gamma_eff(&candidates, nominal), nominal.clone());
    if let Some(&i) = worst_by(&rows, 1, |r| r.gamma_eff).first() {
        if rows[i].gamma_eff > best.0 {
            best = (rows[i].gamma_eff, sample_probe(vs, ch, rows[i].index));
        }
    }
    if let Some(s) = &search {
        for l in &s.levels {
            if l.best_gamma_eff > best.0 {
                best = (
                    l.best_gamma_eff,
                    l.best_probe(vs.distribution.run_horizon()),
                );
            }
        }
    }
    let fine = sys.evaluate(
        &best.1.disturbance,
        best.1.payload,
        ts,
        2 * substeps,
        best.1.horizon,
        false,
    );
    let lower_bound = GainBound {
        gamma_eff: best.0.min(fine.gamma_eff),
        source: best.1.source.clone(),
        payload: best.1.payload,
    };

    let sensitivity = gamma.map(|_| {
        let mut probes = vec![nominal.clone()];
        if let Some(s) = &search {
            probes.extend(
                s.levels
                    .iter()
                    .map(|l| l.best_probe(vs.distribution.run_horizon())),
            );
        }
        probes.extend(worst_probes.iter().take(vs.sensitivity.probes).cloned());
        crate::worst::sensitivity_in(sys, vs, &probes, exec)
    });

    let verdict = match gamma {
        None => Verdict {
            status: Status::ComparisonOnly,
            samples: mc.samples,
            violations: None,
            violation_rate_upper: None,
            beta: vs.beta,
            search_evaluations: 0,
            gain_lower_bound: lower_bound.gamma_eff,
            witness: None,
        },
        Some(_) => Verdict {
            status: if witness.is_some() {
                Status::Falsified
            } else {
                Status::NotFalsified
            },
            samples: mc.samples,
            violations: mc.violations,
            violation_rate_upper: mc.violation_rate_upper,
            beta: vs.beta,
            search_evaluations: search.as_ref().map_or(0, |s| s.evaluations),
            gain_lower_bound: lower_bound.gamma_eff,
            witness: witness.clone(),
        },
    };

    if vs.rows == RowsKept::Worst {
        let mut keep = worst_by(&rows, vs.worst_rows, |r| r.gamma_eff);
        keep.sort();
        rows = keep.into_iter().map(|i| rows[i].clone()).collect();
    }
    DesignReport {
        controller: sys.controller(),
        gamma,
        eps0: sys.eps0(),
        ts,
        substeps,
        rows,
        monte_carlo: Some(mc),
        dissipation,
        search,
        candidates,
        gain_lower_bound: Some(lower_bound),
        sensitivity,
        verdict: Some(verdict),
    }
}

fn nominal_gamma_eff(c: &[Candidate], nominal: &Probe) -> f64 {
    c.iter()
        .find(|c| c.source == nominal.source)
        .map_or(0.0, |c| c.gamma_eff)
}

/// Check that the families list would not make the distribution empty (used by the CLI
/// when families are overridden).
pub fn families_from_names(names: &[String]) -> Result<Vec<Family>, SynthError> {
    names
        .iter()
        .map(|n| {
            serde_json::from_value::<Family>(serde_json::Value::String(n.clone())).map_err(|_| {
                SynthError::new(
                    "verify.distribution.families",
                    n,
                    "unknown family (sinusoid, multi-sine, noise, pulses, chirp, piecewise-constant)",
                )
            })
        })
        .collect()
}
