//! Monte-Carlo verification of `‖z‖_T ≤ γ‖w‖_T + ε0`: the `[verify]` settings, the sample
//! phase and the validation of candidates. The deterministic finishing phase that
//! `rled verify` and `rled merge` share is [`crate::verdict`].
//!
//! A run is split in two so that it can be sharded:
//! 1. [`run_samples`]: the Monte-Carlo rows of a set of sample indices (any slice of
//!    `0..N`, in parallel); a shard report holds only these.
//! 2. [`crate::verdict::finish`]: from all rows, the statistics, the worst-case search (started from the
//!    worst samples), the validation of counter-examples, the sampling-rate sensitivity
//!    and the verdicts. It depends only on the rows, the settings and the seed, never on
//!    the thread count, so a merged report is byte-identical to a single run's.

use crate::families::{Distribution, Family, draw};
use crate::lanes::Exec;
use crate::report::*;
use crate::settings::LoopOverride;
use crate::stats::samples_for_rate;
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
    /// Sinusoids of the frequency stage, which follows the piecewise-constant stages at
    /// each energy level and reaches the class's whole band: a scan of `sine_scan` single
    /// sinusoids log-spaced over it, three zooms of 8 about the best, then CMA-ES over
    /// this many sinusoids (each a frequency with an amplitude and a phase per joint).
    /// 0: no frequency stage.
    pub sines: usize,
    /// Frequencies of the frequency stage's scan (at least 2 where `sines` > 0).
    pub sine_scan: usize,
    /// CMA-ES runs of the frequency stage per energy level (whole generations of
    /// `population`).
    pub sine_evaluations: usize,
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
            sines: 2,
            sine_scan: 24,
            sine_evaluations: 40,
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

/// `[verify.margins]`: how far the deployed loop may move (computation delay, encoder
/// resolution, the motors' constants) before the falsifier's probes find a violation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MarginSettings {
    /// Compute the margins of every design with a `γ` (`rled verify --margins`).
    pub enabled: bool,
    /// Bisection steps on the motors' deviation in `[0, deviation_max]` (its resolution
    /// is `deviation_max / 2^steps`); the delay and the encoder bisect to their own grid.
    pub bisection_steps: usize,
    /// Largest relative deviation of R, L, K_e and K_N tested (every corner of `±s`).
    pub deviation_max: f64,
    /// The coarsest encoder tested, counts per revolution (a power of two).
    pub encoder_counts_min: i64,
    /// The finest, counts per revolution (a power of two).
    pub encoder_counts_max: i64,
}

impl Default for MarginSettings {
    fn default() -> Self {
        Self {
            enabled: false,
            bisection_steps: 5,
            deviation_max: 0.5,
            encoder_counts_min: 64,
            encoder_counts_max: 1 << 20,
        }
    }
}

impl MarginSettings {
    fn is_default(&self) -> bool {
        *self == Self::default()
    }

    fn validate(&self) -> Result<(), SynthError> {
        let f = "verify.margins";
        if !(self.deviation_max > 0.0 && self.deviation_max < 1.0) {
            return Err(SynthError::new(
                format!("{f}.deviation_max"),
                self.deviation_max,
                "must lie in (0, 1) (a relative deviation of the motors' constants)",
            ));
        }
        if self.bisection_steps > 20 {
            return Err(SynthError::new(
                format!("{f}.bisection_steps"),
                self.bisection_steps,
                "must be <= 20",
            ));
        }
        for (key, c) in [
            ("encoder_counts_min", self.encoder_counts_min),
            ("encoder_counts_max", self.encoder_counts_max),
        ] {
            if !(4..=1 << 40).contains(&c) || c & (c - 1) != 0 {
                return Err(SynthError::new(
                    format!("{f}.{key}"),
                    c,
                    "must be a power of two in [4, 2^40] (counts per revolution)",
                ));
            }
        }
        if self.encoder_counts_max <= self.encoder_counts_min {
            return Err(SynthError::new(
                format!("{f}.encoder_counts_max"),
                self.encoder_counts_max,
                format!("must be > encoder_counts_min = {}", self.encoder_counts_min),
            ));
        }
        Ok(())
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
    /// The deployed loop's margins (off by default).
    #[serde(skip_serializing_if = "MarginSettings::is_default")]
    pub margins: MarginSettings,
    /// Stop each design at its first validated violation (`rled verify --stop-at-first`,
    /// and tune's verify of the given gains): the scenario's `w`, then the samples in
    /// index order, then the search ([`crate::first`]). Not a scenario key: how much of a
    /// run to spend, not what it tests.
    #[serde(skip)]
    pub stop_at_first: bool,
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
            margins: MarginSettings::default(),
            stop_at_first: false,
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
        if s.sines > 0 && s.sine_scan < 2 {
            return Err(SynthError::new(
                "verify.search.sine_scan",
                s.sine_scan,
                "must be >= 2 (the scan's ends are the band's) where sines > 0",
            ));
        }
        if s.sines > 16 {
            return Err(SynthError::new(
                "verify.search.sines",
                s.sines,
                "must be <= 16 (each sinusoid adds 1 + 2 × joints search coordinates)",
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
        self.margins.validate()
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
        deviation: s.deviation,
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
                .map(|&i| {
                    draw(
                        d,
                        vs.seed,
                        i,
                        designs[0].channels(),
                        designs[0].sampling().0,
                    )
                })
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
                            deviation: s.deviation,
                            ts,
                            substeps,
                            horizon,
                            dissipation: vs.dissipation,
                            overrides: Default::default(),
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

/// Evaluate a candidate at `ts` and, if it violates, re-simulate with twice the
/// substeps: a counter-example only if it still violates by more than the difference.
pub fn validate_candidate(sys: &dyn TestSystem, p: &Probe, ts: f64, substeps: usize) -> Candidate {
    let e1 = sys.evaluate(&p.input(ts, substeps));
    let fine = (e1.margin(sys.eps0()).is_some_and(|m| m > 0.0))
        .then(|| sys.evaluate(&p.input(ts, 2 * substeps)));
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
    validate_candidates_with(sys, probes, ts, substeps, LoopOverride::default(), exec)
}

/// [`validate_candidates`] of the loop changed by `overrides` (both runs of each probe).
pub fn validate_candidates_with(
    sys: &dyn TestSystem,
    probes: &[Probe],
    ts: f64,
    substeps: usize,
    overrides: LoopOverride,
    exec: &Exec,
) -> Vec<Candidate> {
    let batch = |sub: usize, ps: &[&Probe]| -> Vec<Eval> {
        let inputs: Vec<EvalInput<'_>> = ps
            .iter()
            .map(|p| EvalInput {
                overrides,
                ..p.input(ts, sub)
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
        deviation: p.deviation,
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

pub(crate) fn sample_probe(vs: &VerifySettings, sys: &dyn TestSystem, index: u64) -> Probe {
    let s = draw(
        &vs.distribution,
        vs.seed,
        index,
        sys.channels(),
        sys.sampling().0,
    );
    Probe {
        source: format!("monte-carlo sample {index}"),
        disturbance: s.disturbance,
        payload: s.payload,
        deviation: s.deviation,
        horizon: vs.distribution.run_horizon(),
    }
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
