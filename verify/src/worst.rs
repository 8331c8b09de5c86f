//! The worst-case search (CMA-ES over piecewise-constant `w` per joint, refined coarse
//! to fine, at fixed energies, over the payload too) and the sampling-rate sensitivity.

use crate::cmaes::Cmaes;
use crate::disturbance::{DisturbanceSpec, Signal};
use crate::families::{Deviation, project, rng_for};
use crate::lanes::Exec;
use crate::mc::{Progress, VerifySettings, validate_candidates};
use crate::report::Probe;
use crate::report::{LevelReport, SearchReport, SensitivityReport, SensitivityRow};
use crate::system::{Eval, EvalInput, TestSystem};
use rayon::prelude::*;

/// Runs of `sys` at one sampling, each `(w, payload, deviation)`: tasks of `exec.lanes` consecutive
/// runs in parallel, each one [`TestSystem::evaluate_batch`]; results in input order, bit
/// for bit those of `evaluate` one at a time.
#[allow(clippy::too_many_arguments)]
pub(crate) fn evaluate_all(
    sys: &dyn TestSystem,
    runs: &[(DisturbanceSpec, f64, Deviation)],
    ts: f64,
    substeps: usize,
    horizon: f64,
    exec: &Exec,
    progress: &dyn Progress,
) -> Vec<Eval> {
    runs.par_chunks(exec.lanes.max(1))
        .map(|chunk| {
            progress.checkpoint();
            let inputs: Vec<EvalInput<'_>> = chunk
                .iter()
                .map(|(w, m, d)| EvalInput {
                    w,
                    payload: *m,
                    deviation: *d,
                    ts,
                    substeps,
                    horizon,
                    dissipation: false,
                    overrides: Default::default(),
                })
                .collect();
            sys.evaluate_batch(&inputs, exec)
        })
        .collect::<Vec<_>>()
        .into_iter()
        .flatten()
        .collect()
}

/// The coordinates of a search point after the disturbance's, each in `[0, 1]`: the
/// payload's (with `verify.search.payload`), one per motor constant with a tolerance
/// (`δ = tol (2x − 1)`) and, with `coulomb_max`, the Coulomb share `u = x`.
struct Tail {
    payload: Option<(f64, f64)>,
    fixed_payload: f64,
    tolerance: [f64; 4],
    coulomb: bool,
}

impl Tail {
    fn new(vs: &VerifySettings, fixed_payload: f64) -> Self {
        let d = &vs.distribution;
        Tail {
            payload: vs.search.payload.then_some((d.payload_min, d.payload_max)),
            fixed_payload,
            tolerance: d.motors.as_array(),
            coulomb: d.coulomb_max.is_some(),
        }
    }

    /// The number of coordinates.
    fn len(&self) -> usize {
        usize::from(self.payload.is_some())
            + self.tolerance.iter().filter(|&&t| t > 0.0).count()
            + usize::from(self.coulomb)
    }

    fn decode(&self, t: &[f64]) -> (f64, Deviation) {
        let mut it = t.iter().map(|x| x.clamp(0.0, 1.0));
        let m = match self.payload {
            Some((lo, hi)) => lo + it.next().unwrap_or(1.0) * (hi - lo),
            None => self.fixed_payload,
        };
        let mut d = Deviation::default();
        for k in 0..4 {
            if self.tolerance[k] > 0.0 {
                d.motors[k] = self.tolerance[k] * (2.0 * it.next().unwrap_or(0.5) - 1.0);
            }
        }
        if self.coulomb {
            d.coulomb = it.next().unwrap_or(0.0);
        }
        (m, d)
    }

    fn encode(&self, payload: f64, d: &Deviation) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.len());
        if let Some((lo, hi)) = self.payload {
            out.push((payload - lo) / (hi - lo).max(f64::MIN_POSITIVE));
        }
        for k in 0..4 {
            if self.tolerance[k] > 0.0 {
                out.push(0.5 * (d.motors[k] / self.tolerance[k] + 1.0));
            }
        }
        if self.coulomb {
            out.push(d.coulomb);
        }
        out
    }
}

/// Decode a search point: `channels × segments` values (scaled to energy `energy` over
/// `[0, horizon)`), then the [`Tail`]'s coordinates.
fn decode(
    x: &[f64],
    channels: usize,
    segments: usize,
    energy: f64,
    horizon: f64,
    tail: &Tail,
) -> (DisturbanceSpec, f64, Deviation) {
    let seg = horizon / segments as f64;
    let vals = &x[..channels * segments];
    let ss: f64 = vals.iter().map(|v| v * v).sum::<f64>() * seg;
    let k = if ss > 0.0 { (energy / ss).sqrt() } else { 0.0 };
    let joints = (0..channels)
        .map(|j| Signal::PiecewiseConstant {
            segment: seg,
            values: vals[j * segments..(j + 1) * segments]
                .iter()
                .map(|v| v * k)
                .collect(),
        })
        .collect();
    let (m, d) = tail.decode(&x[channels * segments..]);
    (
        DisturbanceSpec::PerJoint {
            until: Some(horizon),
            joints,
        },
        m,
        d,
    )
}

/// The search objective, to be maximised: `gamma_eff = max_T (‖z‖_T − ε0)⁺ / ‖w‖_T`, which
/// exceeds the claimed `γ` exactly when the run violates the spec (on prefixes with
/// `‖w‖_T > 0`), and which keeps climbing below `γ`, where `eps0_required` is flat at 0.
/// Where `‖z‖_T` never exceeds `ε0` (so `gamma_eff = 0`) it falls back to the end-of-run
/// ratio, mapped into `(−1, 0]`; a diverged run counts as very large.
///
/// The unclamped margin `max_T (‖z‖_T − γ‖w‖_T)` ([`Eval::margin_signed`]) was measured as
/// the alternative (see `verify/tests/integration/calibration.rs`): below `γ` its maximum sits at the
/// first grid points, where both norms vanish, so it hardly depends on the input's shape.
pub fn objective(e: &Eval) -> f64 {
    if e.outcome == crate::sim::Outcome::Diverged {
        return 1e6 + e.eps0_required.unwrap_or(0.0).min(1e6);
    }
    if e.gamma_eff > 0.0 {
        e.gamma_eff
    } else {
        let r = e.ratio.unwrap_or(0.0);
        -1.0 / (1.0 + r)
    }
}

/// The alternative objective measured against [`objective`]: the unclamped worst prefix
/// margin `max_T (‖z‖_T − γ‖w‖_T)` (diverged runs very large).
#[doc(hidden)]
pub fn margin_objective(e: &Eval) -> f64 {
    if e.outcome == crate::sim::Outcome::Diverged {
        return 1e6;
    }
    e.margin_signed.unwrap_or(f64::NEG_INFINITY)
}

/// Search every energy level of `vs.search`, starting from `starts`, batched as
/// [`Exec::detect`] says (the report does not depend on it).
pub fn search(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    starts: &[Probe],
    progress: &dyn Progress,
) -> SearchReport {
    search_in(sys, vs, starts, progress, &Exec::detect())
}

/// [`search`] with the batches given: each CMA-ES generation and the starting points run
/// as tasks of `exec.lanes` runs through [`TestSystem::evaluate_batch`].
pub fn search_in(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    starts: &[Probe],
    progress: &dyn Progress,
    exec: &Exec,
) -> SearchReport {
    search_opts(sys, vs, starts, progress, exec, SearchOptions::default())
}

/// [`search`] with another objective (for measuring objectives against each other).
#[doc(hidden)]
pub fn search_with(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    starts: &[Probe],
    progress: &dyn Progress,
    obj: fn(&Eval) -> f64,
) -> SearchReport {
    let o = SearchOptions {
        objective: obj,
        ..SearchOptions::default()
    };
    search_opts(sys, vs, starts, progress, &Exec::detect(), o)
}

/// The search's variants, for measuring them against each other (the defaults are what
/// `rled verify` runs).
#[doc(hidden)]
#[derive(Debug, Clone, Copy)]
pub struct SearchOptions {
    /// The objective maximised.
    pub objective: fn(&Eval) -> f64,
    /// CMA-ES with the active (negative) covariance update ([`Cmaes::set_active`]).
    pub active: bool,
    /// How each stage's population is chosen.
    pub lambda: Lambda,
    /// The adjoint-free refiner after the last CMA-ES stage (systems without
    /// [`TestSystem::normal_map`]); `None`: none.
    pub refine: Option<Refine>,
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self {
            objective,
            active: ACTIVE_CMA,
            lambda: LAMBDA,
            refine: REFINE,
        }
    }
}

/// The population of a CMA-ES stage.
#[doc(hidden)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lambda {
    /// `search.population` at every stage.
    Settings,
    /// Hansen's default `4 + ⌊3 ln n⌋` for the stage's dimension `n`, the stage's runs
    /// (`evaluations_per_stage`, rounded up to whole generations) kept.
    Dimension,
}

/// The refiner ([`crate::refine::ascend`]) as the search runs it.
#[doc(hidden)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refine {
    /// Its fixed parameters (difference step, line search; `steps` is replaced by what
    /// the budget buys).
    pub ascent: crate::refine::Ascent,
    /// Its budget per energy level, in stages: `stages × evaluations_per_stage` runs,
    /// spent in whole steps (none if a step does not fit); 0: `ascent.steps` steps.
    pub stages: usize,
    /// At most this many gradient directions: per channel the largest segment count of
    /// `search.segments` with `channels × segments` within it (blocks of the finest grid).
    pub max_blocks: usize,
}

/// The default population rule (docs/method.md, "Calibrating the falsifier").
pub const LAMBDA: Lambda = Lambda::Settings;

/// The default refiner (docs/method.md, "Calibrating the falsifier").
pub const REFINE: Option<Refine> = Some(Refine {
    stages: 3,
    ascent: crate::refine::Ascent {
        steps: 0,
        h: 1e-3,
        tau: 0.1,
        line: 8,
        conjugate: false,
    },
    max_blocks: 32,
});

/// Gradient blocks per channel of the refiner on `channels` channels (0: none fits).
fn refine_grid(r: &Refine, s: &crate::mc::SearchSettings, channels: usize) -> usize {
    s.segments
        .iter()
        .copied()
        .filter(|&g| g > 0 && channels * g <= r.max_blocks)
        .filter(|&g| s.segments.last().is_some_and(|&f| f % g == 0))
        .max()
        .unwrap_or(0)
}

/// The refiner where it runs (no adjoint, a step fits the budget): its parameters with
/// the steps the budget buys, the gradient blocks per channel, its runs per energy level.
fn refine_plan(
    sys: &dyn TestSystem,
    s: &crate::mc::SearchSettings,
    opts: &SearchOptions,
) -> Option<(Refine, usize, usize)> {
    let mut r = opts.refine?;
    if has_adjoint(sys) {
        return None;
    }
    let g = refine_grid(&r, s, sys.channels());
    let per_step = r.ascent.runs_per_step(sys.channels() * g);
    if r.stages > 0 {
        r.ascent.steps = (r.stages * s.evaluations_per_stage) / per_step.max(1);
    }
    (g > 0 && r.ascent.steps > 0).then(|| (r, g, r.ascent.steps * per_step))
}

/// `(population, generations)` of the stage at `segs` segments on `channels` channels.
fn stage_plan(
    s: &crate::mc::SearchSettings,
    channels: usize,
    segs: usize,
    tail: usize,
    opts: &SearchOptions,
) -> (usize, usize) {
    let lambda = match opts.lambda {
        Lambda::Settings => s.population,
        Lambda::Dimension => {
            let n = channels * segs + tail;
            4 + (3.0 * (n.max(1) as f64).ln()).floor() as usize
        }
    }
    .max(2);
    (lambda, s.evaluations_per_stage.div_ceil(lambda))
}

/// Whether the search's CMA-ES uses the active covariance update (docs/method.md,
/// "Calibrating the falsifier": measured on the calibration suite and the arm).
pub const ACTIVE_CMA: bool = false;

/// [`search`] with every option given.
#[doc(hidden)]
pub fn search_opts(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    starts: &[Probe],
    progress: &dyn Progress,
    exec: &Exec,
    opts: SearchOptions,
) -> SearchReport {
    let s = &vs.search;
    let levels: Vec<LevelReport> = s
        .energy_levels
        .par_iter()
        .enumerate()
        .map(|(li, &frac)| {
            level(
                sys,
                vs,
                starts,
                (li as u64, frac * vs.distribution.energy_max),
                progress,
                exec,
                opts,
            )
        })
        .collect();
    let refine = match refine_plan(sys, s, &opts) {
        Some((r, g, _)) => format!(
            ", then {} steps of gradient ascent on the energy sphere (forward differences over {} segments per joint: {} runs, a line search of {})",
            r.ascent.steps,
            g,
            sys.channels() * g,
            r.ascent.line
        ),
        None => String::new(),
    };
    let population = match opts.lambda {
        Lambda::Settings => format!("population {}", s.population),
        Lambda::Dimension => "population 4 + 3 ln n".to_string(),
    };
    let power = if has_adjoint(sys) && s.segments.len() > 1 {
        format!(
            ", the finest stage by power iteration on the adjoint ({} steps of 3 runs: forward, adjoint, scored)",
            stage_runs(s) / 2
        )
    } else {
        String::new()
    };
    let frequency = if s.sines > 0 {
        let (lo, hi) = vs.distribution.band(sys.sampling().0);
        format!(
            "; then a frequency stage over {lo}–{hi} Hz: {} log-spaced single sinusoids, {ZOOMS} zooms of {ZOOM_POINTS} about the best, CMA-ES over {} sinusoids (a frequency, and an amplitude and phase per joint, each) for {} runs",
            s.sine_scan,
            s.sines,
            frequency_runs(s) - s.sine_scan - ZOOMS * ZOOM_POINTS
        )
    } else {
        String::new()
    };
    SearchReport {
        method: format!(
            "CMA-ES{} ({}, state carried across refinements) over piecewise-constant w per joint, segments {:?}, {} runs per stage{}{}{frequency}, energies {:?} × energy_max{}; objective gamma_eff",
            if opts.active {
                " with active covariance update"
            } else {
                ""
            },
            population,
            s.segments,
            match opts.lambda {
                Lambda::Settings => stage_runs(s),
                Lambda::Dimension => s.evaluations_per_stage,
            },
            power,
            refine,
            s.energy_levels,
            if s.payload { ", and the payload" } else { "" }
        ),
        evaluations: levels.iter().map(|l| l.evaluations).sum(),
        levels,
    }
}

/// Whether `sys` offers [`TestSystem::normal_map`] (tried on one sample period).
fn has_adjoint(sys: &dyn TestSystem) -> bool {
    let (ts, sub) = sys.sampling();
    sys.normal_map(&vec![1.0; sys.channels()], 1, ts, ts, sub, ts)
        .is_some()
}

/// The runs [`search`] does on `sys` from `starts` starting points (the scenario's `w`
/// included): what it reports as `evaluations` and counts on its [`Progress`], so a
/// front end can announce the exact total. Per energy level: each start scored on the
/// coarsest and the finest basis, plus a constant; then each refinement stage (a power
/// iteration step costs 3 runs).
pub fn planned_runs(sys: &dyn TestSystem, vs: &VerifySettings, starts: usize) -> u64 {
    let s = &vs.search;
    let Some(&segs0) = s.segments.first() else {
        return 0;
    };
    let finest = *s.segments.last().unwrap_or(&segs0);
    let bases = if finest != segs0 { 2 } else { 1 };
    let power = has_adjoint(sys) && s.segments.len() > 1;
    let opts = SearchOptions::default();
    let stages: usize = s
        .segments
        .iter()
        .enumerate()
        .map(|(si, &segs)| {
            if power && si + 1 == s.segments.len() {
                power_steps(s) * 3
            } else {
                let tail = Tail::new(vs, 0.0).len();
                let (l, g) = stage_plan(s, sys.channels(), segs, tail, &opts);
                l * g
            }
        })
        .sum();
    let refine = refine_plan(sys, s, &opts).map_or(0, |p| p.2);
    (s.energy_levels.len() * (starts * bases + 1 + stages + refine + frequency_runs(s))) as u64
}

/// Power-iteration steps of the finest stage (where the system has an adjoint).
fn power_steps(s: &crate::mc::SearchSettings) -> usize {
    stage_runs(s) / 2
}

/// Runs per refinement stage (whole CMA-ES generations).
fn stage_runs(s: &crate::mc::SearchSettings) -> usize {
    s.evaluations_per_stage.div_ceil(s.population) * s.population
}

/// `x` (channel-major, `from` segments per channel, then the payload coordinate) on
/// `to` segments: values repeated when refining, averaged when coarsening.
fn regrid(x: &[f64], channels: usize, from: usize, to: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(channels * to + 1);
    for j in 0..channels {
        let v = &x[j * from..(j + 1) * from];
        if to >= from {
            let f = to / from;
            out.extend((0..to).map(|k| v[k / f]));
        } else {
            let f = from / to;
            out.extend((0..to).map(|k| v[k * f..(k + 1) * f].iter().sum::<f64>() / f as f64));
        }
    }
    out.extend_from_slice(&x[channels * from..]);
    out
}

/// The best point so far: objective, its evaluation, the point, its segments.
struct Best {
    f: f64,
    e: Eval,
    x: Vec<f64>,
    segs: usize,
}

impl Best {
    fn offer(&mut self, f: f64, e: &Eval, x: &[f64], segs: usize) {
        if f > self.f {
            *self = Best {
                f,
                e: e.clone(),
                x: x.to_vec(),
                segs,
            };
        }
    }
}

/// One energy level's search: `(li, energy)` is the level's index and its energy, N²m²s.
fn level(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    starts: &[Probe],
    (li, energy): (u64, f64),
    progress: &dyn Progress,
    exec: &Exec,
    opts: SearchOptions,
) -> LevelReport {
    let obj = opts.objective;
    let s = &vs.search;
    let d = &vs.distribution;
    let ch = sys.channels();
    let (ts, sub) = sys.sampling();
    let h = d.horizon;
    let run_h = d.run_horizon();
    let tail = Tail::new(vs, starts.first().map_or(d.payload_min, |p| p.payload));
    let mut rng = rng_for(vs.seed, 1, sys_stream(sys, li));
    let eval = |x: &[f64], segs: usize| {
        let (w, payload, deviation) = decode(x, ch, segs, energy, h, &tail);
        let e = sys.evaluate(&EvalInput {
            w: &w,
            payload,
            deviation,
            ts,
            substeps: sub,
            horizon: run_h,
            dissipation: false,
            overrides: Default::default(),
        });
        (obj(&e), e)
    };
    // Several points at once, in lanes: `(objective, evaluation)` in order.
    let eval_all = |xs: &[(&[f64], usize)]| -> Vec<(f64, Eval)> {
        let runs: Vec<_> = xs
            .iter()
            .map(|(x, segs)| decode(x, ch, *segs, energy, h, &tail))
            .collect();
        evaluate_all(sys, &runs, ts, sub, run_h, exec, progress)
            .into_iter()
            .map(|e| (obj(&e), e))
            .collect()
    };
    let mut evaluations = 0u64;
    let segs0 = s.segments.first().copied().unwrap_or(4);
    let finest = s.segments.last().copied().unwrap_or(segs0);
    // Starting points: each start projected on the coarsest and on the finest basis, and
    // a constant.
    let mut x0s: Vec<(String, Vec<f64>, usize)> = Vec::new();
    let bases = if finest != segs0 {
        vec![segs0, finest]
    } else {
        vec![segs0]
    };
    for p in starts {
        for &segs in &bases {
            let v = project(&p.disturbance, ch, h, segs);
            let mut x: Vec<f64> = v.into_iter().flatten().collect();
            let norm = (x.iter().map(|a| a * a).sum::<f64>() / x.len() as f64).sqrt();
            if norm > 0.0 {
                x.iter_mut().for_each(|a| *a /= norm);
            } else {
                x.iter_mut().for_each(|a| *a = 1.0);
            }
            x.extend(tail.encode(p.payload, &p.deviation));
            x0s.push((p.source.clone(), x, segs));
        }
    }
    let mut c = vec![1.0; ch * segs0];
    c.extend(tail.encode(d.payload_max, &Deviation::default()));
    x0s.push(("constant".into(), c, segs0));
    let scored = eval_all(
        &x0s.iter()
            .map(|(_, x, g)| (x.as_slice(), *g))
            .collect::<Vec<_>>(),
    );
    evaluations += x0s.len() as u64;
    progress.inc(x0s.len() as u64);
    let bi = (0..scored.len())
        .max_by(|&a, &b| scored[a].0.total_cmp(&scored[b].0).then(b.cmp(&a)))
        .unwrap_or(0);
    let started_from = x0s[bi].0.clone();
    let mut best = Best {
        f: scored[bi].0,
        e: scored[bi].1.clone(),
        x: x0s[bi].1.clone(),
        segs: x0s[bi].2,
    };
    let mut stages = Vec::new();
    let mut es: Option<Cmaes> = None;
    let mut es_segs = segs0;
    let power = has_adjoint(sys);
    for (si, &segs) in s.segments.iter().enumerate() {
        let last = si + 1 == s.segments.len();
        if power && last && s.segments.len() > 1 {
            // The finest stage by power iteration from the best point (linear systems):
            // per step the forward and adjoint runs of `normal_map`, then the scored run.
            let steps = power_steps(s);
            let mut x = regrid(&best.x, ch, best.segs, segs);
            let mut done = 0;
            for _ in 0..steps {
                let vals = &x[..ch * segs];
                let Some(y) = sys.normal_map(vals, segs, h, ts, sub, run_h) else {
                    break;
                };
                let rms = (y.iter().map(|a| a * a).sum::<f64>() / y.len() as f64).sqrt();
                if !(rms > 0.0 && rms.is_finite()) {
                    break;
                }
                x[..ch * segs]
                    .iter_mut()
                    .zip(&y)
                    .for_each(|(a, b)| *a = b / rms);
                let (f, e) = eval(&x, segs);
                best.offer(f, &e, &x, segs);
                done += 1;
                progress.inc(3);
            }
            evaluations += 3 * done as u64;
            // A step that stopped early (a diverged run, a vanishing input) leaves work
            // undone: counted as done, so that the bar ends at the announced total.
            progress.inc(3 * (steps - done) as u64);
            stages.push((segs, best.e.eps0_required.unwrap_or(0.0)));
            continue;
        }
        // The strategy: carried onto this basis (or started), its mean at the best point.
        let (lambda, gens) = stage_plan(s, ch, segs, tail.len(), &opts);
        let mut cur = match es.take() {
            Some(prev) if segs > es_segs => prev.refine(ch, es_segs, segs / es_segs, Some(lambda)),
            Some(prev) => prev,
            None => {
                let m = regrid(&best.x, ch, best.segs, segs);
                let mut es = Cmaes::new(m, 0.3, Some(lambda));
                es.set_active(opts.active);
                es
            }
        };
        es_segs = segs;
        cur.set_mean(&regrid(&best.x, ch, best.segs, segs));
        for _ in 0..gens {
            let xs = cur.ask(&mut rng);
            let fs = eval_all(&xs.iter().map(|x| (x.as_slice(), segs)).collect::<Vec<_>>());
            evaluations += xs.len() as u64;
            progress.inc(xs.len() as u64);
            for (x, f) in xs.iter().zip(&fs) {
                best.offer(f.0, &f.1, x, segs);
            }
            cur.tell(&fs.iter().map(|f| f.0).collect::<Vec<_>>());
        }
        es = Some(cur);
        stages.push((segs, best.e.eps0_required.unwrap_or(0.0)));
    }
    if let Some((r, g, planned)) = refine_plan(sys, s, &opts) {
        // Gradient ascent from the best point on the finest grid, the gradient over `g`
        // segments per channel (docs/method.md, "Calibrating the falsifier").
        let x0 = regrid(&best.x, ch, best.segs, finest);
        let f0 = best.f;
        let mut eval_pts = |xs: &[Vec<f64>]| -> Vec<f64> {
            let fs = eval_all(
                &xs.iter()
                    .map(|x| (x.as_slice(), finest))
                    .collect::<Vec<_>>(),
            );
            progress.inc(xs.len() as u64);
            for (x, f) in xs.iter().zip(&fs) {
                best.offer(f.0, &f.1, x, finest);
            }
            fs.into_iter().map(|f| f.0).collect()
        };
        let a = crate::refine::ascend(&x0, f0, ch * finest, ch * g, &r.ascent, &mut eval_pts);
        evaluations += a.runs as u64;
        // An ascent that ended early (a vanishing gradient) leaves work undone: counted as
        // done, so that the bar ends at the announced total.
        progress.inc((planned - a.runs) as u64);
    }
    let (mut w, mut m, mut dev) = decode(&best.x, ch, best.segs, energy, h, &tail);
    let mut best_e = best.e.clone();
    let frequency_stage = (s.sines > 0).then(|| {
        let (payload, deviation) = tail.decode(&best.x[ch * best.segs..]);
        let mut run = |ws: &[DisturbanceSpec], tail_of: &dyn Fn(usize) -> (f64, Deviation)| {
            let runs: Vec<_> = ws
                .iter()
                .enumerate()
                .map(|(i, w)| {
                    let (m, d) = tail_of(i);
                    (w.clone(), m, d)
                })
                .collect();
            let es = evaluate_all(sys, &runs, ts, sub, run_h, exec, progress);
            progress.inc(ws.len() as u64);
            es.into_iter().map(|e| (obj(&e), e)).collect::<Vec<_>>()
        };
        let f = frequency_stage(
            s,
            FrequencyProblem {
                channels: ch,
                energy,
                horizon: h,
                band: d.band(ts),
                payload,
                deviation,
                tail: &tail,
            },
            &mut rng,
            &mut run,
        );
        evaluations += f.report.evaluations;
        let mut report = f.report;
        if f.objective > best.f {
            (w, m, dev) = (f.w, f.payload, f.deviation);
            best_e = f.eval;
            report.level_best = true;
        }
        report
    });
    LevelReport {
        energy,
        evaluations,
        stages,
        best_eps0_required: best_e.eps0_required.unwrap_or(0.0),
        best_gamma_eff: best_e.gamma_eff,
        best_payload: m,
        best_deviation: dev,
        best_disturbance: w,
        started_from,
        frequency_stage,
    }
}

/// What the frequency stage searches at one energy level: `channels` joints, `w` of
/// energy `energy` over `[0, horizon)`, frequencies in `band` (Hz); the scan and the zooms
/// at the level's best payload and deviation so far, the CMA-ES over the [`Tail`] too.
struct FrequencyProblem<'a> {
    channels: usize,
    energy: f64,
    horizon: f64,
    band: (f64, f64),
    payload: f64,
    deviation: Deviation,
    tail: &'a Tail,
}

impl FrequencyProblem<'_> {
    /// The frequency at `u ∈ [0, 1]` of the band, log-spaced.
    fn hz(&self, u: f64) -> f64 {
        let (lo, hi) = self.band;
        libm::exp(libm::log(lo) + u.clamp(0.0, 1.0) * (libm::log(hi) - libm::log(lo)))
    }

    /// `w` from sinusoids at `u` (band coordinates) with per joint the coefficients
    /// `(c, s)` of `c cos + s sin` (`coef[k][j]`), scaled to the level's energy.
    fn signal(&self, u: &[f64], coef: &[Vec<(f64, f64)>]) -> DisturbanceSpec {
        let hz: Vec<f64> = u.iter().map(|&u| self.hz(u)).collect();
        let mut joints: Vec<Signal> = (0..self.channels)
            .map(|j| Signal::Sines {
                amplitude: coef.iter().map(|c| c[j].0.hypot(c[j].1)).collect(),
                frequency_hz: hz.clone(),
                phase: coef.iter().map(|c| libm::atan2(c[j].0, c[j].1)).collect(),
            })
            .collect();
        let e: f64 = joints
            .iter()
            .map(|s| crate::families::signal_energy(s, self.horizon))
            .sum();
        let k = if e > 0.0 {
            (self.energy / e).sqrt()
        } else {
            0.0
        };
        for s in &mut joints {
            if let Signal::Sines { amplitude, .. } = s {
                amplitude.iter_mut().for_each(|a| *a *= k);
            }
        }
        DisturbanceSpec::PerJoint {
            until: Some(self.horizon),
            joints,
        }
    }
}

/// The frequency stage's best point and its report.
struct FrequencyOutcome {
    objective: f64,
    eval: Eval,
    w: DisturbanceSpec,
    payload: f64,
    deviation: Deviation,
    report: crate::report::FrequencyStage,
}

/// The zoom rounds of the frequency stage and the points of each.
const ZOOMS: usize = 3;
const ZOOM_POINTS: usize = 8;

/// Runs of the frequency stage per energy level.
pub fn frequency_runs(s: &crate::mc::SearchSettings) -> usize {
    if s.sines == 0 {
        return 0;
    }
    let pop = s.population.max(2);
    s.sine_scan + ZOOMS * ZOOM_POINTS + s.sine_evaluations.div_ceil(pop) * pop
}

/// Scores a batch of inputs, input `i` with the payload and deviation `tail_of(i)`.
type Runner<'r> =
    dyn FnMut(&[DisturbanceSpec], &dyn Fn(usize) -> (f64, Deviation)) -> Vec<(f64, Eval)> + 'r;

/// The frequency stage (docs/method.md, "The disturbance class"): a scan of single
/// sinusoids, the same on every joint, log-spaced over the band; three zooms of
/// [`ZOOM_POINTS`] about the best frequency, each a ninth of the last spacing apart by
/// two; then CMA-ES over `s.sines` sinusoids from the zoomed frequency and the next best
/// scan frequencies, each with a cosine and a sine coefficient per joint, and the tail.
/// `run` scores a batch of inputs, each with the payload and deviation `tail_of(i)`.
fn frequency_stage(
    s: &crate::mc::SearchSettings,
    p: FrequencyProblem<'_>,
    rng: &mut rand_chacha::ChaCha8Rng,
    run: &mut Runner<'_>,
) -> FrequencyOutcome {
    let ch = p.channels;
    let fixed = |_: usize| (p.payload, p.deviation);
    let unit = vec![(0.0, 1.0); ch];
    let scan_n = s.sine_scan.max(2);
    let step = 1.0 / (scan_n - 1) as f64;
    let scan_u: Vec<f64> = (0..scan_n).map(|i| i as f64 * step).collect();
    let scan: Vec<_> = scan_u
        .iter()
        .map(|&u| p.signal(&[u], std::slice::from_ref(&unit)))
        .collect();
    let scored = run(&scan, &fixed);
    let mut evaluations = scan.len() as u64;
    let mut order: Vec<usize> = (0..scan_n).collect();
    order.sort_by(|&a, &b| scored[b].0.total_cmp(&scored[a].0).then(a.cmp(&b)));
    let mut best = (
        scored[order[0]].0,
        scored[order[0]].1.clone(),
        scan[order[0]].clone(),
        (p.payload, p.deviation),
        vec![scan_u[order[0]]],
    );
    // Zooms about the best frequency so far.
    let mut spacing = step;
    let mut centre = scan_u[order[0]];
    for _ in 0..ZOOMS {
        let us: Vec<f64> = (0..ZOOM_POINTS)
            .map(|k| {
                let x = -1.0 + 2.0 * (k + 1) as f64 / (ZOOM_POINTS + 1) as f64;
                (centre + spacing * x).clamp(0.0, 1.0)
            })
            .collect();
        let ws: Vec<_> = us
            .iter()
            .map(|&u| p.signal(&[u], std::slice::from_ref(&unit)))
            .collect();
        let fs = run(&ws, &fixed);
        evaluations += ws.len() as u64;
        for (i, (f, e)) in fs.into_iter().enumerate() {
            if f > best.0 {
                best = (f, e, ws[i].clone(), (p.payload, p.deviation), vec![us[i]]);
            }
        }
        centre = best.4[0];
        spacing *= 2.0 / (ZOOM_POINTS + 1) as f64;
    }
    let scan_best_hz = p.hz(scan_u[order[0]]);
    // CMA-ES: the frequencies in units of an eighth of the scan's spacing, then per
    // sinusoid and joint (c, s), then the tail.
    let k = s.sines;
    let scale = step / 8.0;
    let mut mean: Vec<f64> = Vec::new();
    mean.push(centre / scale);
    mean.extend(order.iter().skip(1).take(k - 1).map(|&i| scan_u[i] / scale));
    while mean.len() < k {
        mean.push(centre / scale);
    }
    for i in 0..k {
        let a = if i == 0 { 1.0 } else { 0.3 };
        for _ in 0..ch {
            mean.extend([0.0, a]);
        }
    }
    mean.extend(p.tail.encode(p.payload, &p.deviation));
    let decode = |x: &[f64]| {
        let u: Vec<f64> = x[..k].iter().map(|v| (v * scale).clamp(0.0, 1.0)).collect();
        let coef: Vec<Vec<(f64, f64)>> = (0..k)
            .map(|i| {
                (0..ch)
                    .map(|j| {
                        let o = k + 2 * (i * ch + j);
                        (x[o], x[o + 1])
                    })
                    .collect()
            })
            .collect();
        let (m, d) = p.tail.decode(&x[k + 2 * k * ch..]);
        (p.signal(&u, &coef), (m, d), u)
    };
    let pop = s.population.max(2);
    let mut es = Cmaes::new(mean, 0.3, Some(pop));
    for _ in 0..s.sine_evaluations.div_ceil(pop) {
        let xs = es.ask(rng);
        let pts: Vec<_> = xs.iter().map(|x| decode(x)).collect();
        let ws: Vec<_> = pts.iter().map(|p| p.0.clone()).collect();
        let fs = run(&ws, &|i| pts[i].1);
        evaluations += ws.len() as u64;
        for (i, (f, e)) in fs.iter().enumerate() {
            if *f > best.0 {
                best = (*f, e.clone(), ws[i].clone(), pts[i].1, pts[i].2.clone());
            }
        }
        es.tell(&fs.iter().map(|f| f.0).collect::<Vec<_>>());
    }
    let (objective, eval, w, (payload, deviation), u) = best;
    FrequencyOutcome {
        objective,
        report: crate::report::FrequencyStage {
            evaluations,
            band_hz: p.band,
            scan_best_hz,
            best_hz: u.iter().map(|&u| p.hz(u)).collect(),
            best_gamma_eff: eval.gamma_eff,
            level_best: false,
        },
        eval,
        w,
        payload,
        deviation,
    }
}

/// A stream number for the search of one design at one level, from the design's name and γ.
fn sys_stream(sys: &dyn TestSystem, level: u64) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in sys
        .controller()
        .bytes()
        .chain(sys.gamma().unwrap_or(0.0).to_bits().to_le_bytes())
    {
        h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
    }
    h ^ level.wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

fn test_at(
    sys: &dyn TestSystem,
    probes: &[Probe],
    ts: f64,
    bisection: bool,
    exec: &Exec,
) -> SensitivityRow {
    let sub = sys.substeps_at(ts);
    let cs = validate_candidates(sys, probes, ts, sub, exec);
    let diverged = cs
        .iter()
        .any(|c| c.margin.is_none() && c.outcome == crate::sim::Outcome::Diverged);
    SensitivityRow {
        ts,
        substeps: sub,
        falsified: cs.iter().any(|c| c.counter_example),
        gamma_eff_max: cs.iter().map(|c| c.gamma_eff).fold(0.0, f64::max),
        mc_samples: None,
        mc_violations: None,
        mc_violation_upper: None,
        margin_max: if diverged {
            None
        } else {
            Some(
                cs.iter()
                    .filter_map(|c| c.margin)
                    .fold(f64::NEG_INFINITY, f64::max),
            )
        },
        bisection,
    }
}

/// Samples `0 … sensitivity.samples − 1` of the distribution at sampling period `ts`:
/// `(N, k)` with `k` the runs that violate the spec (a diverged run violates). At the
/// design's own ts these are the Monte-Carlo runs already made: counted from `rows` (the
/// design's rows in index order) when they hold them, the same flags a re-run gives.
fn monte_carlo_at(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    rows: &[crate::report::Row],
    ts: f64,
    exec: &Exec,
) -> (u64, u64) {
    let d = &vs.distribution;
    let horizon = d.run_horizon();
    let sub = sys.substeps_at(ts);
    let n = vs.sensitivity.samples;
    let held = usize::try_from(n)
        .ok()
        .and_then(|n| rows.get(..n))
        .filter(|r| r.iter().enumerate().all(|(i, r)| r.index == i as u64));
    if let Some(held) = held.filter(|_| (ts, sub) == sys.sampling()) {
        let k = held.iter().filter(|r| r.violation == Some(true)).count() as u64;
        return (n, k);
    }
    let samples: Vec<_> = (0..n)
        .into_par_iter()
        .map(|i| crate::families::draw(d, vs.seed, i, sys.channels(), sys.sampling().0))
        .collect();
    let runs: Vec<_> = samples
        .iter()
        .map(|s| (s.disturbance.clone(), s.payload, s.deviation))
        .collect();
    let evals = evaluate_all(sys, &runs, ts, sub, horizon, exec, &crate::mc::Silent);
    let k = samples
        .iter()
        .zip(&evals)
        .filter(|(s, e)| crate::mc::row_of(s, e, sys.eps0(), sys.gamma()).violation == Some(true))
        .count() as u64;
    (n, k)
}

/// The probe set at each `ts` of the list, and the largest not-falsified `ts` in
/// `[ts_min, ts_max]` by bisection in log `ts` (assuming falsification is monotone in `ts`);
/// `mc_rows`: the design's Monte-Carlo rows, in index order.
/// Batched as [`Exec::detect`] says (the report does not depend on it).
pub fn sensitivity(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    mc_rows: &[crate::report::Row],
    probes: &[Probe],
) -> SensitivityReport {
    sensitivity_in(sys, vs, mc_rows, probes, &Exec::detect())
}

/// [`sensitivity`] with the batches given: the probes and the Monte-Carlo re-runs at
/// each `ts` through [`TestSystem::evaluate_batch`], `exec.lanes` runs per task.
pub fn sensitivity_in(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    mc_rows: &[crate::report::Row],
    probes: &[Probe],
    exec: &Exec,
) -> SensitivityReport {
    let t = &vs.sensitivity;
    let mut rows: Vec<SensitivityRow> = Vec::new();
    let at = |ts: f64, bis: bool, rows: &mut Vec<SensitivityRow>| -> bool {
        if let Some(r) = rows.iter().find(|r| r.ts == ts) {
            return r.falsified;
        }
        let r = test_at(sys, probes, ts, bis, exec);
        let f = r.falsified;
        rows.push(r);
        f
    };
    for &ts in &t.ts {
        at(ts, false, &mut rows);
        if t.samples > 0 && sys.gamma().is_some() {
            let (n, k) = monte_carlo_at(sys, vs, mc_rows, ts, exec);
            if let Some(r) = rows.iter_mut().find(|r| r.ts == ts) {
                r.mc_samples = Some(n);
                r.mc_violations = Some(k);
                r.mc_violation_upper = Some(crate::stats::clopper_pearson_upper(k, n, vs.beta));
            }
        }
    }
    let (lo, hi) = (t.ts_min, t.ts_max);
    let (largest, smallest) = if !at(hi, true, &mut rows) {
        (Some(hi), None)
    } else if at(lo, true, &mut rows) {
        (None, Some(lo))
    } else {
        let (mut a, mut b) = (lo, hi);
        for _ in 0..t.bisection_steps {
            let mid = (a * b).sqrt();
            if at(mid, true, &mut rows) {
                b = mid;
            } else {
                a = mid;
            }
        }
        (Some(a), Some(b))
    };
    rows.sort_by(|a, b| a.ts.total_cmp(&b.ts));
    SensitivityReport {
        probes: probes.iter().map(|p| p.source.clone()).collect(),
        rows,
        largest_not_falsified_ts: largest,
        smallest_falsified_ts: smallest,
    }
}
