//! Counter-example-guided synthesis of a design's free gains (`rled tune`).
//!
//! The spec (`γ`, `ε0`, the disturbance class, the sampling period, the voltage limit) is
//! fixed by the caller's [`DesignFactory`]; only the free gains move. The outer search is
//! the project's CMA-ES over the gains in log space, normalised to the unit cube of their
//! boxes. A candidate is scored on a *pool* of disturbances:
//!
//! - the scenario's own `w` (the nominal probe), and the same `w` at the smallest and the
//!   largest payload of the distribution (the vertices of the parameter range),
//! - a fixed subset of Monte-Carlo samples (indices `0 … pool_samples − 1`),
//! - every witness the falsifier found against an earlier incumbent.
//!
//! The score ([`Score::objective`], minimised) is
//! `max_i (γ_eff,i − γ)/γ + 10 · (#diverged) + 0.01 · ratio_nominal/γ + 0.05 · (#motors at
//! the voltage limit on the nominal run)`: the spec term is negative exactly when every
//! pool run meets `‖z‖_T ≤ γ‖w‖_T + ε0` with room to spare (a signed margin that keeps
//! climbing below `γ`, unlike `eps0_required`, which is flat at 0 there); divergence is a
//! large constant per diverged run; the secondary term prefers a smaller `‖z‖/‖w‖` on the
//! scenario's own `w`; the voltage term prefers designs that leave the limit unused.
//!
//! Every `attack_every` rounds, if the incumbent meets the spec on the whole pool, the
//! falsifier (Monte Carlo on `attack_samples` samples and the worst-case search, the same
//! code as `rled verify`) attacks it; what violates joins the pool together with the
//! search's best input per energy level. If the attack finds nothing, the caller's full
//! verification runs ([`FullVerify`]) on the scenario's seed: the *selection* verify, whose
//! samples overlap the pool's and the attacks'. An incumbent it does not falsify is then
//! *certified*: verified once more on a seed no part of the search has drawn from
//! ([`TuneBudget::certify_seed`], then the next seeds, one per certification). The tuning
//! ends when a certification does not falsify the incumbent, or when the rounds are spent
//! (then the best design is certified on the next fresh seed). A certification that
//! falsifies adds its witnesses to the pool, and the tuning goes on. So the verdict a
//! tuning reports always comes from samples it was not selected on.
//!
//! Everything is deterministic: the CMA-ES draws from ChaCha8 keyed by `(seed, 3)`, pool
//! runs are evaluated in parallel but reduced in index order.

use crate::cmaes::Cmaes;
use crate::families::{draw, rng_for};
use crate::lanes::Exec;
use crate::mc::{Progress, VerifySettings, run_samples};
use crate::report::Probe;
use crate::report::{DesignReport, Status};
use crate::sim::Outcome;
use crate::system::{Eval, EvalInput, TestSystem};
use crate::verdict::finish;
use rayon::prelude::*;
use rled_synth::error::SynthError;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// One free gain: its name and its box (searched in log space, both ends > 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FreeGain {
    /// Name (as the factory understands it).
    pub name: String,
    /// Lower end of the box (> 0).
    pub lower: f64,
    /// Upper end of the box (> lower).
    pub upper: f64,
    /// The starting value (the design as given), clamped into the box.
    pub start: f64,
}

impl FreeGain {
    fn unit_of(&self, x: f64) -> f64 {
        let (l, u) = (libm::log(self.lower), libm::log(self.upper));
        ((libm::log(x.clamp(self.lower, self.upper)) - l) / (u - l)).clamp(0.0, 1.0)
    }
    fn at_unit(&self, y: f64) -> f64 {
        let (l, u) = (libm::log(self.lower), libm::log(self.upper));
        libm::exp(l + y.clamp(0.0, 1.0) * (u - l)).clamp(self.lower, self.upper)
    }
}

/// Builds the design under test from a point of the gain space (natural units, in the
/// order of the [`FreeGain`] list). Everything but the free gains is fixed.
pub trait DesignFactory: Sync {
    /// The closed loop with gains `x`, or why it cannot be built (a point that the law
    /// rejects scores as diverged).
    fn build(&self, x: &[f64]) -> Result<Box<dyn TestSystem>, SynthError>;
}

/// The full verification of an incumbent (for `rled tune`: `rled verify` of the tuned
/// scenario, so that the tuned file replays the verdict).
pub trait FullVerify: Sync {
    /// Verify the design with gains `x`, drawing every sample from `seed` (the scenario's
    /// `verify.seed` for selection, a fresh one for certification).
    fn verify(
        &self,
        x: &[f64],
        seed: u64,
        progress: &dyn Progress,
    ) -> Result<DesignReport, SynthError>;
}

/// The default seed of the first certification for a scenario whose `verify.seed` is
/// `verify_seed`: the top 30 bits of a SplitMix64 step from it (short enough to print
/// and to write into a scenario file, whose integers are signed 64-bit).
/// [`TuneBudget::check_certify_seed`] refuses the rare seed whose stream would reach
/// `verify_seed`.
pub fn default_certify_seed(verify_seed: u64) -> u64 {
    let mut z = verify_seed ^ 0x6365_7274_6966_7900; // "certify\0"
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    (z ^ (z >> 31)) >> 34
}

/// How the tuner searches (`[tune]` minus the gain boxes).
#[derive(Debug, Clone, PartialEq)]
pub struct TuneBudget {
    /// CMA-ES generations at most.
    pub rounds: usize,
    /// CMA-ES population (`None`: `4 + ⌊3 ln n⌋`).
    pub population: Option<usize>,
    /// Initial step in the unit cube of the boxes.
    pub sigma: f64,
    /// Monte-Carlo samples `0 … pool_samples − 1` in the pool from the start.
    pub pool_samples: u64,
    /// The falsifier attacks the incumbent every this many rounds.
    pub attack_every: usize,
    /// Monte-Carlo samples of an attack (the search runs with the scenario's settings).
    pub attack_samples: u64,
    /// Largest pool (the oldest witnesses beyond the fixed part are dropped first).
    pub max_pool: usize,
    /// Seed of the CMA-ES.
    pub seed: u64,
    /// Seed of the first certification; certification `c` (0-based) draws from
    /// `certify_seed + c`. None of them may be the scenario's `verify.seed`.
    pub certify_seed: u64,
}

impl TuneBudget {
    /// The seed certification `c` (0-based) draws from.
    pub fn certification_seed(&self, c: u64) -> u64 {
        self.certify_seed.wrapping_add(c)
    }

    /// Check that no certification seed a tuning of this budget can use (at most one per
    /// round and a last one) is the selection's `verify_seed`, and that all of them fit a
    /// scenario file's signed 64-bit integers.
    pub fn check_certify_seed(&self, verify_seed: u64) -> Result<(), SynthError> {
        let span = self.rounds as u64 + 1;
        if self.certify_seed > i64::MAX as u64 - span {
            return Err(SynthError::new(
                "tune.certify_seed",
                self.certify_seed,
                format!(
                    "must be at most {} (2^63 − 1 − tune.rounds − 1): the tuned file writes the certification's seed as verify.seed",
                    i64::MAX as u64 - span
                ),
            ));
        }
        if verify_seed.wrapping_sub(self.certify_seed) < span {
            return Err(SynthError::new(
                "tune.certify_seed",
                self.certify_seed,
                format!(
                    "the certifications draw from seeds {} … {} (one per round at most, and a last one), which include verify.seed = {verify_seed}: a certification must not reuse the samples the tuner was selected on",
                    self.certify_seed,
                    self.certify_seed.wrapping_add(span - 1)
                ),
            ));
        }
        Ok(())
    }

    /// Check the budget; errors name `tune.<field>`.
    pub fn validate(&self) -> Result<(), SynthError> {
        if self.rounds == 0 {
            return Err(SynthError::new("tune.rounds", 0, "must be >= 1"));
        }
        if let Some(p) = self.population {
            if p < 2 {
                return Err(SynthError::new("tune.population", p, "must be >= 2"));
            }
        }
        if !(self.sigma > 0.0 && self.sigma <= 1.0) {
            return Err(SynthError::new(
                "tune.sigma",
                self.sigma,
                "must lie in (0, 1] (a step in the unit cube of the boxes)",
            ));
        }
        if self.attack_every == 0 {
            return Err(SynthError::new("tune.attack_every", 0, "must be >= 1"));
        }
        if self.attack_samples == 0 {
            return Err(SynthError::new("tune.attack_samples", 0, "must be >= 1"));
        }
        if self.max_pool < 4 + self.pool_samples as usize {
            return Err(SynthError::new(
                "tune.max_pool",
                self.max_pool,
                format!(
                    "must hold at least the scenario's w (at its payload and the range's two ends), the {} pool samples and one witness",
                    self.pool_samples
                ),
            ));
        }
        Ok(())
    }
}

/// The score of one design on the pool.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Score {
    /// The minimised objective (see the module documentation).
    pub objective: f64,
    /// `max_i (γ_eff,i − γ)/γ` over the completed pool runs (`None`: all diverged).
    pub spec_term: Option<f64>,
    /// Pool runs that violate the spec (diverged ones included).
    pub violations: usize,
    /// Pool runs that diverged.
    pub diverged: usize,
    /// `‖z‖_T/‖w‖_T` of the scenario's own `w`.
    pub nominal_ratio: Option<f64>,
    /// Peak `|v|` per motor on the scenario's own `w`, V.
    pub nominal_peak_voltage: Vec<f64>,
}

/// Per-round record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Round {
    /// 1-based.
    pub round: usize,
    /// The incumbent after this round (natural units, in the order of the free gains).
    pub incumbent: Vec<f64>,
    /// Its score on the pool as it stands after the round.
    pub score: Score,
    /// The pool size after the round.
    pub pool: usize,
    /// What the falsifier did this round: `none`, `attack`, `selection` (the attack found
    /// nothing and the selection verify falsified the incumbent) or `certification` (the
    /// selection verify did not falsify it, and it was certified).
    pub check: String,
    /// Sources of the witnesses that joined the pool this round.
    pub witnesses: Vec<String>,
    /// Simulations run this round.
    pub runs: u64,
}

/// How a tuning ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ending {
    /// A certification on fresh samples did not falsify the incumbent.
    NotFalsified,
    /// The rounds ran out; the best design's certification is reported.
    BudgetSpent,
}

/// One certification: a full verification on a seed the search never drew from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Certification {
    /// The round it ran in (`None`: after the rounds were spent, of the best design).
    pub round: Option<usize>,
    /// The seed every sample was drawn from.
    pub seed: u64,
    /// The verdict.
    pub status: Status,
    /// Monte-Carlo violations `k` of the certification's samples.
    pub violations: Option<u64>,
}

/// The search's own full verifications (on the scenario's seed): they select, they do not
/// certify.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// Selection verifies run.
    pub verifies: usize,
    /// The rounds whose incumbent a selection verify falsified.
    pub rejected_rounds: Vec<usize>,
}

/// The outcome of one tuning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneOutcome {
    /// Why it stopped.
    pub ending: Ending,
    /// The best design (natural units).
    pub best: Vec<f64>,
    /// Its score on the final pool.
    pub best_score: Score,
    /// The starting design's score on the initial pool.
    pub start_score: Score,
    /// Per round.
    pub rounds: Vec<Round>,
    /// Simulations run in all (pool and attacks; the full verifications not included).
    pub runs: u64,
    /// The selection verifies.
    pub selection: Selection,
    /// Every certification, in order; the last one is `final_verify`.
    pub certifications: Vec<Certification>,
    /// The last certification of the returned design: its verdict.
    pub final_verify: DesignReport,
    /// Where the wall time went (machine-dependent; not serialised with the outcome).
    #[serde(skip)]
    pub times: TuneTimes,
}

/// Wall times of one tuning, s: what dominates a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TuneTimes {
    /// Per round, s (the attack and the full verification of that round included).
    pub rounds_s: Vec<f64>,
    /// Scoring candidates on the pool (the CMA-ES search proper), s.
    pub pool_s: f64,
    /// The falsifier's attacks (Monte Carlo and worst-case search), s.
    pub attack_s: f64,
    /// Selection verifies of incumbents, s.
    pub verify_s: f64,
    /// Certifications (the last one included), s.
    pub certify_s: f64,
}

fn score_of(evals: &[Eval], gamma: f64, eps0: f64, voltage_limit: Option<&[f64]>) -> Score {
    let mut spec: Option<f64> = None;
    let (mut violations, mut diverged) = (0, 0);
    for e in evals {
        if e.outcome == Outcome::Diverged {
            diverged += 1;
            violations += 1;
            continue;
        }
        let r = (e.gamma_eff - gamma) / gamma;
        spec = Some(spec.map_or(r, |s: f64| s.max(r)));
        if e.margin(eps0).is_some_and(|m| m > 0.0) {
            violations += 1;
        }
    }
    let nominal = &evals[0];
    let nominal_ratio = (nominal.outcome == Outcome::Completed)
        .then_some(nominal.ratio)
        .flatten();
    let at_limit = voltage_limit.map_or(0, |lim| {
        nominal
            .peak_voltage
            .iter()
            .zip(lim)
            .filter(|(v, l)| **v >= **l * (1.0 - 1e-12))
            .count()
    });
    let objective = spec.unwrap_or(10.0)
        + 10.0 * diverged as f64
        + 0.01 * nominal_ratio.map_or(10.0, |r| (r / gamma).min(10.0))
        + 0.05 * at_limit as f64;
    Score {
        objective,
        spec_term: spec,
        violations,
        diverged,
        nominal_ratio,
        nominal_peak_voltage: nominal.peak_voltage.clone(),
    }
}

/// The inputs of a tuning that do not change while it runs.
#[derive(Debug)]
pub struct Problem<'a> {
    /// Builds the design from the free gains.
    pub factory: &'a dyn DesignFactory,
    /// The full verification.
    pub full: &'a dyn FullVerify,
    /// The free gains.
    pub free: &'a [FreeGain],
    /// The scenario's `[verify]` settings (distribution, search, seed): used by the pool
    /// samples and the attacks.
    pub verify: &'a VerifySettings,
    /// The scenario's own disturbance.
    pub nominal: Probe,
    /// The voltage limit per motor, if the loop has one.
    pub voltage_limit: Option<Vec<f64>>,
}

impl std::fmt::Debug for dyn DesignFactory + '_ {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("DesignFactory")
    }
}

impl std::fmt::Debug for dyn FullVerify + '_ {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("FullVerify")
    }
}

/// The disturbances a candidate is scored on: a fixed part (the scenario's `w` and the
/// pool samples) and the witnesses found so far.
#[derive(Debug, Clone)]
pub struct Pool {
    /// The probes, fixed part first.
    pub probes: Vec<Probe>,
    fixed: usize,
}

impl Pool {
    /// The scenario's `w`; the same `w` at the ends of the distribution's payload range
    /// (the vertices of the parameter box, where a robust design is usually hardest to
    /// hold: multi-model tuning's standard set), when they differ from the scenario's
    /// payload; and Monte-Carlo samples `0 … pool_samples − 1`.
    pub fn initial(problem: &Problem<'_>, pool_samples: u64, channels: usize, ts: f64) -> Self {
        let vs = problem.verify;
        let horizon = vs.distribution.run_horizon();
        let nominal = &problem.nominal;
        let mut probes = vec![nominal.clone()];
        for (end, payload) in [
            ("smallest", vs.distribution.payload_min),
            ("largest", vs.distribution.payload_max),
        ] {
            if payload != nominal.payload && probes.iter().all(|p| p.payload != payload) {
                probes.push(Probe {
                    source: format!("scenario's w, {end} payload {payload} kg"),
                    payload,
                    ..nominal.clone()
                });
            }
        }
        // The corners of the plant's deviation box (motor tolerances, Coulomb friction),
        // with the scenario's w at its payload.
        for d in vs.distribution.deviation_vertices() {
            if !d.is_zero() {
                probes.push(Probe {
                    source: format!("scenario's w, plant deviation {}", d.describe()),
                    deviation: d,
                    ..nominal.clone()
                });
            }
        }
        probes.extend((0..pool_samples).map(|i| {
            let s = draw(&vs.distribution, vs.seed, i, channels, ts);
            Probe {
                source: format!("Monte-Carlo sample {i}"),
                disturbance: s.disturbance,
                payload: s.payload,
                deviation: s.deviation,
                horizon,
            }
        }));
        let fixed = probes.len();
        Pool { probes, fixed }
    }

    fn add(&mut self, p: Probe, max: usize) -> bool {
        if self.probes.iter().any(|q| {
            q.disturbance == p.disturbance && q.payload == p.payload && q.deviation == p.deviation
        }) {
            return false;
        }
        if self.probes.len() >= max && self.probes.len() > self.fixed {
            self.probes.remove(self.fixed);
        }
        self.probes.push(p);
        true
    }
}

impl Problem<'_> {
    /// The point of the gain space (natural units) at `y` in the unit cube of the boxes.
    pub fn decode(&self, y: &[f64]) -> Vec<f64> {
        self.free
            .iter()
            .zip(y)
            .map(|(g, &v)| g.at_unit(v))
            .collect()
    }

    /// Score every design of `xs` on the pool: `xs.len() × pool` runs, in parallel tasks
    /// of one design's consecutive pool runs batched in lanes
    /// ([`TestSystem::evaluate_batch`]), reduced in index order.
    pub fn score_all(&self, xs: &[Vec<f64>], pool: &Pool) -> Vec<Score> {
        let systems: Vec<Option<Box<dyn TestSystem>>> =
            xs.iter().map(|x| self.factory.build(x).ok()).collect();
        let np = pool.probes.len();
        // Tasks of `lanes` consecutive pool runs of one design, each one batch.
        let exec = Exec::detect();
        let lanes = exec.lanes.max(1);
        let tasks: Vec<(usize, usize)> = (0..xs.len())
            .filter(|&i| systems[i].is_some())
            .flat_map(|i| (0..np).step_by(lanes).map(move |k| (i, k)))
            .collect();
        let done: Vec<Vec<Eval>> = tasks
            .par_iter()
            .map(|&(i, k)| {
                let sys = systems[i].as_ref().expect("tasks are built designs");
                let (ts, substeps) = sys.sampling();
                let inputs: Vec<EvalInput<'_>> = pool.probes[k..(k + lanes).min(np)]
                    .iter()
                    .map(|p| p.input(ts, substeps))
                    .collect();
                sys.evaluate_batch(&inputs, &exec)
            })
            .collect();
        let mut evals: Vec<Option<Eval>> = vec![None; xs.len() * np];
        for (&(i, k), es) in tasks.iter().zip(done) {
            for (j, e) in es.into_iter().enumerate() {
                evals[i * np + k + j] = Some(e);
            }
        }
        (0..xs.len())
            .map(|i| match &systems[i] {
                Some(sys) => {
                    let e: Vec<Eval> = evals[i * np..(i + 1) * np]
                        .iter()
                        .map(|e| e.clone().expect("built system was evaluated"))
                        .collect();
                    score_of(
                        &e,
                        sys.gamma().unwrap_or(f64::INFINITY),
                        sys.eps0(),
                        self.voltage_limit.as_deref(),
                    )
                }
                None => Score {
                    objective: 10.0 + 10.0 * np as f64 + 0.1,
                    spec_term: None,
                    violations: np,
                    diverged: np,
                    nominal_ratio: None,
                    nominal_peak_voltage: Vec::new(),
                },
            })
            .collect()
    }

    /// The falsifier's attack on `x`: Monte Carlo plus the worst-case search, as
    /// `rled verify` runs them, with `samples` samples and no sampling-rate sensitivity.
    /// Returns the probes that should join the pool and whether any violated.
    fn attack(&self, x: &[f64], samples: u64, progress: &dyn Progress) -> (Vec<Probe>, bool, u64) {
        let Ok(sys) = self.factory.build(x) else {
            return (Vec::new(), true, 0);
        };
        let vs = attack_settings(self.verify, samples);
        let indices: Vec<u64> = (0..samples).collect();
        let designs = [sys.as_ref()];
        progress.phase("attack: monte carlo", samples);
        let rows = run_samples(&designs, &vs, &indices, progress);
        let d = finish(&designs, &vs, &self.nominal, rows, progress).remove(0);
        from_report(
            &d,
            &vs,
            vs.seed,
            (sys.channels(), sys.sampling().0),
            sys.eps0(),
            samples,
        )
    }
}

/// The `[verify]` settings of an attack: `samples` Monte-Carlo samples (no violation-rate
/// sizing), the worst-case search as configured, no dissipation check and no
/// sampling-rate sensitivity or margins.
pub fn attack_settings(verify: &VerifySettings, samples: u64) -> VerifySettings {
    let mut vs = verify.clone();
    vs.samples = samples;
    vs.violation_rate = None;
    vs.dissipation = false;
    vs.sensitivity.ts.clear();
    vs.sensitivity.samples = 0;
    vs.sensitivity.bisection_steps = 0;
    vs.sensitivity.probes = 0;
    vs.margins.enabled = false;
    vs
}

/// The probes a verify report offers to the pool: its violating Monte-Carlo rows (drawn
/// from `seed`, the report's), its candidates that violate, and the search's best input
/// per energy level.
fn from_report(
    d: &DesignReport,
    vs: &VerifySettings,
    seed: u64,
    (channels, ts): (usize, f64),
    eps0: f64,
    samples: u64,
) -> (Vec<Probe>, bool, u64) {
    let horizon = vs.distribution.run_horizon();
    let mut out = Vec::new();
    let mut violated = d
        .verdict
        .as_ref()
        .is_some_and(|v| v.status == Status::Falsified);
    for r in &d.rows {
        if r.violation == Some(true) {
            violated = true;
            let s = draw(&vs.distribution, seed, r.index, channels, ts);
            out.push(Probe {
                source: format!("attack: Monte-Carlo sample {}", r.index),
                disturbance: s.disturbance,
                payload: s.payload,
                deviation: s.deviation,
                horizon,
            });
        }
    }
    for c in &d.candidates {
        if c.margin.is_none_or(|m| m > 0.0) || c.counter_example {
            violated = true;
            out.push(Probe {
                source: format!("attack: {}", c.source),
                disturbance: c.disturbance.clone(),
                payload: c.payload,
                deviation: c.deviation,
                horizon: c.horizon,
            });
        }
    }
    let mut runs = samples;
    if let Some(s) = &d.search {
        runs += s.evaluations;
        for l in &s.levels {
            if l.best_eps0_required > 0.0 && l.best_eps0_required > eps0 {
                violated = true;
            }
            out.push(l.best_probe(horizon));
        }
    }
    (out, violated, runs)
}

/// Tune the free gains of `problem` within `budget`.
pub fn tune(
    problem: &Problem<'_>,
    budget: &TuneBudget,
    progress: &dyn Progress,
) -> Result<TuneOutcome, SynthError> {
    let vs = problem.verify;
    budget.check_certify_seed(vs.seed)?;
    let start = problem
        .factory
        .build(&problem.free.iter().map(|g| g.start).collect::<Vec<_>>())?;
    let (channels, eps0, ts) = (start.channels(), start.eps0(), start.sampling().0);
    let mut pool = Pool::initial(problem, budget.pool_samples, channels, ts);
    let y0: Vec<f64> = problem.free.iter().map(|g| g.unit_of(g.start)).collect();
    let x0 = problem.decode(&y0);
    let start_score = problem
        .score_all(std::slice::from_ref(&x0), &pool)
        .remove(0);
    let mut incumbent = (x0, start_score.clone());
    let mut es = Cmaes::new(y0, budget.sigma, budget.population);
    let mut rng = rng_for(budget.seed, 3, 0);
    let mut rounds = Vec::new();
    let mut runs_total = pool.probes.len() as u64;
    progress.phase("tune", budget.rounds as u64);
    let mut ending = Ending::BudgetSpent;
    let mut final_verify = None;
    let mut selection = Selection::default();
    let mut certifications: Vec<Certification> = Vec::new();
    let mut times = TuneTimes::default();
    let secs = |t: Instant| t.elapsed().as_secs_f64();
    let falsified = |d: &DesignReport| {
        d.verdict
            .as_ref()
            .is_some_and(|v| v.status == Status::Falsified)
    };
    // Certify `x` on the next fresh seed.
    let certify = |x: &[f64],
                   round: Option<usize>,
                   certifications: &mut Vec<Certification>,
                   times: &mut TuneTimes|
     -> Result<(DesignReport, u64), SynthError> {
        let seed = budget.certification_seed(certifications.len() as u64);
        let t = Instant::now();
        let d = problem.full.verify(x, seed, progress)?;
        times.certify_s += secs(t);
        certifications.push(Certification {
            round,
            seed,
            status: d.verdict.as_ref().map_or(Status::Falsified, |v| v.status),
            violations: d.monte_carlo.as_ref().and_then(|m| m.violations),
        });
        Ok((d, seed))
    };
    for round in 1..=budget.rounds {
        let t_round = Instant::now();
        let ys = es.ask(&mut rng);
        let xs: Vec<Vec<f64>> = ys.iter().map(|y| problem.decode(y)).collect();
        let t = Instant::now();
        let scores = problem.score_all(&xs, &pool);
        times.pool_s += secs(t);
        let mut runs = (xs.len() * pool.probes.len()) as u64;
        // Box handling: the decoded point is clamped; the distance outside the unit cube
        // is penalised so that the mean returns into it.
        let fitness: Vec<f64> = ys
            .iter()
            .zip(&scores)
            .map(|(y, s)| {
                let out: f64 = y.iter().map(|v| (v - v.clamp(0.0, 1.0)).powi(2)).sum();
                -(s.objective + out)
            })
            .collect();
        es.tell(&fitness);
        for (x, s) in xs.iter().zip(&scores) {
            if s.objective < incumbent.1.objective {
                incumbent = (x.clone(), s.clone());
            }
        }
        let mut check = "none".to_string();
        let mut witnesses = Vec::new();
        let last = round == budget.rounds;
        if incumbent.1.violations == 0 && (round % budget.attack_every == 0 || last) {
            check = "attack".into();
            let t = Instant::now();
            let (probes, violated, r) =
                problem.attack(&incumbent.0, budget.attack_samples, progress);
            times.attack_s += secs(t);
            runs += r;
            let mut grew = false;
            for p in probes {
                let src = p.source.clone();
                if pool.add(p, budget.max_pool) {
                    witnesses.push(src);
                }
                grew = true;
            }
            if !violated {
                check = "selection".into();
                let t = Instant::now();
                selection.verifies += 1;
                let d = problem.full.verify(&incumbent.0, vs.seed, progress)?;
                times.verify_s += secs(t);
                // The witnesses of a falsifying verify (selection or certification)
                // join the pool, named after it.
                let (rejected, seed, name) = if falsified(&d) {
                    selection.rejected_rounds.push(round);
                    (Some(d), vs.seed, "selection verify:")
                } else {
                    check = "certification".into();
                    let (c, seed) =
                        certify(&incumbent.0, Some(round), &mut certifications, &mut times)?;
                    if falsified(&c) {
                        (Some(c), seed, "certification:")
                    } else {
                        final_verify = Some((c, seed));
                        ending = Ending::NotFalsified;
                        (None, seed, "")
                    }
                };
                if let Some(d) = rejected {
                    let (probes, _, _) = from_report(&d, vs, seed, (channels, ts), eps0, 0);
                    for p in probes {
                        let src = p.source.replace("attack:", name);
                        if pool.add(p, budget.max_pool) {
                            witnesses.push(src);
                        }
                    }
                    grew = true;
                }
            }
            if grew {
                // The pool changed: the incumbent is scored again on it.
                let t = Instant::now();
                incumbent.1 = problem
                    .score_all(std::slice::from_ref(&incumbent.0), &pool)
                    .remove(0);
                times.pool_s += secs(t);
                runs += pool.probes.len() as u64;
            }
        }
        if check != "none" {
            // The attack and the verifies showed their own phases.
            progress.phase("tune", budget.rounds as u64);
            progress.inc(round as u64 - 1);
        }
        runs_total += runs;
        rounds.push(Round {
            round,
            incumbent: incumbent.0.clone(),
            score: incumbent.1.clone(),
            pool: pool.probes.len(),
            check,
            witnesses,
            runs,
        });
        progress.inc(1);
        times.rounds_s.push(secs(t_round));
        if ending == Ending::NotFalsified {
            break;
        }
    }
    let (final_verify, _) = match final_verify {
        Some(d) => d,
        None => certify(&incumbent.0, None, &mut certifications, &mut times)?,
    };
    Ok(TuneOutcome {
        ending,
        best: incumbent.0,
        best_score: incumbent.1,
        start_score,
        rounds,
        runs: runs_total,
        selection,
        certifications,
        final_verify,
        times,
    })
}
