//! What the Monte-Carlo and worst-case machinery tests: a [`TestSystem`] maps a
//! disturbance and a payload to the L2 figures of one run. The arm's sampled-data closed
//! loop ([`ArmSystem`]) and a linear plant with a closed-form L2 gain ([`FirstOrder`], for
//! testing the tests) both implement it.

use crate::batching::Batched;
use crate::disturbance::{Disturbance, DisturbanceSpec};
use crate::families::Deviation;
use crate::l2::{L2Maxima, norm_of, rk4_combine};
use crate::lanes::Exec;
use crate::settings::{LoopOverride, SimSettings};
use crate::sim::{Dissipation, Outcome, Plant, RunOptions, RunSummary, simulate};
use rled_synth::{Arm, ControllerKind, Coulomb, Params, Sinusoid, Vector, VoltageLaw};
use serde::{Deserialize, Serialize};

/// The figures of one run that the verdict needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Eval {
    /// `completed` or `diverged`.
    pub outcome: Outcome,
    /// `‖z‖_T / ‖w‖_T` at the horizon.
    pub ratio: Option<f64>,
    /// `max_T (‖z‖_T − γ‖w‖_T)⁺`; `None` without a `γ`.
    pub eps0_required: Option<f64>,
    /// `max_T (‖z‖_T − ε0)⁺ / ‖w‖_T`.
    pub gamma_eff: f64,
    /// `max_T (‖z‖_T − γ‖w‖_T)` over `T > 0`, not clamped (`eps0_required` is its positive
    /// part); `None` without a `γ`. Not serialised.
    #[serde(skip)]
    pub margin_signed: Option<f64>,
    /// Time of the worst prefix, s.
    pub worst_t: f64,
    /// `max |v_i|`, V (empty when the system has no voltages).
    pub peak_voltage: Vec<f64>,
    /// `‖w‖_T` at the horizon.
    pub w_norm: f64,
    /// The dissipation check, when asked for and available.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub dissipation: Option<Dissipation>,
}

impl Eval {
    /// By how much the run misses the spec: `eps0_required − ε0` (positive: a violation);
    /// `+∞` for a diverged run; `None` without a `γ`.
    pub fn margin(&self, eps0: f64) -> Option<f64> {
        let req = self.eps0_required?;
        Some(if self.outcome == Outcome::Diverged {
            f64::INFINITY
        } else {
            req - eps0
        })
    }
}

/// One run of a batch given to [`TestSystem::evaluate_batch`]: the arguments of
/// [`TestSystem::evaluate`].
#[derive(Debug, Clone, Copy)]
pub struct EvalInput<'a> {
    /// The disturbance.
    pub w: &'a DisturbanceSpec,
    /// The payload, kg.
    pub payload: f64,
    /// The plant's deviation from the scenario's (motor constants, Coulomb friction).
    pub deviation: Deviation,
    /// Sampling period, s.
    pub ts: f64,
    /// RK4 substeps per period.
    pub substeps: usize,
    /// Simulated time, s.
    pub horizon: f64,
    /// Evaluate the dissipation check.
    pub dissipation: bool,
    /// What the run changes in the deployed loop (a margin's runs; the default nothing).
    pub overrides: LoopOverride,
}

/// The substeps of a re-run at `ts` of a design sampled at `ts0` with `sub0` substeps
/// ([`TestSystem::substeps_at`]): the fewest, a multiple of `quantum`, whose step is no
/// longer than `ts0 / sub0`; `sub0` at `ts0`.
pub fn rerun_substeps((ts0, sub0): (f64, usize), quantum: usize, ts: f64) -> usize {
    if ts == ts0 {
        return sub0;
    }
    // The tolerance keeps a ratio like 10 · (5e-4 / 1e-3) at 5 (not 5 + 1 ulp → 6).
    let need = (sub0 as f64 * (ts / ts0) * (1.0 - 1e-9)).ceil().max(1.0);
    let q = quantum.max(1);
    (need as usize).div_ceil(q) * q
}

/// A computation delay of `d` of a period's `n` RK4 steps is the fraction `d / n` of the
/// period, whole steps on grids of a multiple of `n / gcd(d, n)` substeps (1 without delay).
pub fn delay_quantum(d: usize, n: usize) -> usize {
    let gcd = |mut a: usize, mut b: usize| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    if d == 0 || n == 0 { 1 } else { n / gcd(d, n) }
}

/// A design under test: one controller with one `γ` (or none) in closed loop.
pub trait TestSystem: Sync + std::fmt::Debug {
    /// `rb`, `rbl`, `ral`, or a test plant's name.
    fn controller(&self) -> String;
    /// The `γ` claimed; `None` for RB (nothing to test, reported for comparison).
    fn gamma(&self) -> Option<f64>;
    /// The `ε0` of the spec.
    fn eps0(&self) -> f64;
    /// Number of disturbance channels (joints).
    fn channels(&self) -> usize;
    /// The sampling period and substeps of the design as specified.
    fn sampling(&self) -> (f64, usize);
    /// The RK4 substeps of a re-run at another sampling period `ts` (the sensitivity
    /// sweep): the fewest whose step `ts / substeps` is no longer than the design's own,
    /// so that every re-run integrates at least as finely as the design's runs and a
    /// faster sampling does not also refine the integration (against 1 ms with 10
    /// substeps, 1 substep of 0.1 ms at 0.1 ms instead of 10 of 10 µs), and a multiple of
    /// [`TestSystem::substep_quantum`]. At the design's `ts`, its substeps.
    fn substeps_at(&self, ts: f64) -> usize {
        let (ts0, sub0) = self.sampling();
        rerun_substeps((ts0, sub0), self.substep_quantum(), ts)
    }
    /// The substeps of a re-run at another `ts` are a multiple of this (a computation
    /// delay that is a whole number of RK4 steps keeps its fraction of the period only on
    /// such grids); 1 by default.
    fn substep_quantum(&self) -> usize {
        1
    }
    /// One run: disturbance `w` and payload (kg) and deviation of the plant, over
    /// `horizon` s, at sampling period `ts` with `substeps` RK4 steps per period.
    fn evaluate(&self, input: &EvalInput<'_>) -> Eval;
    /// For a linear system, `Mᵀ M v`, where `M` maps `w` piecewise constant on `segments`
    /// equal segments of `[0, window)` (values `v`, channel-major) to `z` on `[0, horizon]`
    /// and `Mᵀ` is its adjoint, averaged per segment, so that `⟨v, Mᵀ M v⟩ / ⟨v, v⟩` is the
    /// squared gain of `v`: a power-iteration step towards the worst input. `None` (the
    /// default) where no adjoint is available (the arm).
    fn normal_map(
        &self,
        _values: &[f64],
        _segments: usize,
        _window: f64,
        _ts: f64,
        _substeps: usize,
        _horizon: f64,
    ) -> Option<Vec<f64>> {
        None
    }

    /// [`TestSystem::evaluate`] of each input, in order. Systems that can run several
    /// samples at once (the arm, in SIMD lanes, as `exec` says) override it; result `i`
    /// is always bit for bit `evaluate` of input `i`.
    fn evaluate_batch(&self, inputs: &[EvalInput<'_>], exec: &Exec) -> Vec<Eval> {
        let _ = exec;
        inputs.iter().map(|i| self.evaluate(i)).collect()
    }

    /// Whether the system reads [`EvalInput::overrides`] and [`Deviation::motors`] (a
    /// deployed loop with delay, encoders and motors: the arm). The margins are computed
    /// only for such systems.
    fn deployable(&self) -> bool {
        false
    }
}

/// The arm's sampled-data closed loop with one voltage law, the plant's parameters a
/// function of the payload. As a [`TestSystem`] through
/// [`crate::instances::Compiled::system`], which compiles it once per arm model.
pub struct ArmSystem<A, const N: usize, const P: usize> {
    /// The plant with the scenario's payload (its parameters are replaced per run).
    pub plant: Plant<A, N, P>,
    /// The law.
    pub law: VoltageLaw<A, N, P>,
    /// The reference.
    pub trajectory: Sinusoid<N>,
    /// The scenario's simulation settings (ts, substeps and horizon are replaced per run).
    pub settings: SimSettings,
    /// `a(m)`: the plant's parameters at payload `m` (kg).
    pub params_at: Box<dyn Fn(f64) -> Params<P> + Send + Sync>,
    /// `[verify.distribution] coulomb_max`, N·m (zero without), and the transition
    /// velocity of friction drawn where the plant has none (`[plant] coulomb_velocity`).
    pub coulomb_max: Vector<N>,
    /// rad/s.
    pub coulomb_velocity: f64,
}

impl<A: Clone, const N: usize, const P: usize> ArmSystem<A, N, P> {
    /// The plant of one run: the scenario's at the run's payload (kg), with its
    /// deviation, and the run's noise seed ([`noise_seed`]).
    fn plant_of(&self, input: &EvalInput<'_>) -> Plant<A, N, P> {
        let mut plant = self.plant.clone();
        plant.params = (self.params_at)(input.payload);
        plant.motors = input.deviation.motors(&plant.motors);
        // With `coulomb_max`, every run has friction (a level of zero included), so that
        // the runs of one system batch together with friction in all lanes.
        if self.coulomb_max != Vector::<N>::zeros() {
            let extra = self.coulomb_max * input.deviation.coulomb;
            plant.coulomb = Some(match plant.coulomb {
                Some(c) => Coulomb {
                    level: c.level + extra,
                    ..c
                },
                None => Coulomb {
                    level: extra,
                    velocity: self.coulomb_velocity,
                },
            });
        }
        if self.settings.measurement.current_noise.is_some() {
            plant.noise_seed = noise_seed(self.plant.noise_seed, input.w, input.payload);
        }
        plant
    }
}

/// The seed of a run's sensor noise: the scenario's `noise_seed` mixed with the run's
/// `w` (as written) and payload (FNV-1a over their bytes), so that every Monte-Carlo
/// sample and search point has noise of its own and `rled simulate` of a witness scenario
/// replays the noise `verify` ran (a witness writes the deviation into `[plant]`, so it
/// is not mixed in).
pub fn noise_seed(seed: u64, w: &DisturbanceSpec, payload: f64) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325 ^ seed;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    eat(&serde_json::to_vec(w).unwrap_or_default());
    eat(&payload.to_bits().to_le_bytes());
    h
}

impl<A, const N: usize, const P: usize> std::fmt::Debug for ArmSystem<A, N, P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArmSystem").finish_non_exhaustive()
    }
}

impl<A, const N: usize, const P: usize> TestSystem for ArmSystem<A, N, P>
where
    A: Batched<N, P> + Sync,
{
    fn controller(&self) -> String {
        self.law.kind().name().to_string()
    }
    fn gamma(&self) -> Option<f64> {
        self.law.gamma()
    }
    fn eps0(&self) -> f64 {
        self.settings
            .eps0
            .unwrap_or_else(|| self.law.gains().eps0())
    }
    fn channels(&self) -> usize {
        N
    }
    fn sampling(&self) -> (f64, usize) {
        (self.settings.ts, self.settings.substeps)
    }
    fn substep_quantum(&self) -> usize {
        let (ts, n) = self.sampling();
        delay_quantum(self.settings.measurement.delay_steps(ts, n), n)
    }
    fn evaluate(&self, input: &EvalInput<'_>) -> Eval {
        let EvalInput {
            ts,
            substeps,
            horizon,
            dissipation,
            ..
        } = *input;
        let Ok(dist) = input.w.build::<N>() else {
            // The machinery only builds valid specs; an invalid one is a bug, reported as
            // a diverged run rather than a panic.
            return diverged();
        };
        let plant = self.plant_of(input);
        let mut s = self.settings.clone();
        s.set_ts(ts);
        s.substeps = substeps;
        s.horizon = horizon;
        s.steady_from = None;
        input.overrides.apply(&mut s, N);
        let (r, _) = simulate(
            &plant,
            &self.law,
            &self.trajectory,
            dist.as_ref(),
            &s,
            self.run_options(dissipation),
        );
        eval_of(r)
    }

    fn evaluate_batch(&self, inputs: &[EvalInput<'_>], exec: &Exec) -> Vec<Eval> {
        let mut out = Vec::with_capacity(inputs.len());
        // Consecutive inputs with the same sampling, horizon and options share a batch;
        // an input whose disturbance does not build is a diverged run, as in `evaluate`.
        let mut i = 0;
        while i < inputs.len() {
            let same = |a: &EvalInput<'_>, b: &EvalInput<'_>| {
                (a.ts, a.substeps, a.horizon, a.dissipation, a.overrides)
                    == (b.ts, b.substeps, b.horizon, b.dissipation, b.overrides)
            };
            let mut j = i + 1;
            while j < inputs.len() && same(&inputs[i], &inputs[j]) {
                j += 1;
            }
            let group = &inputs[i..j];
            // Equal disturbances are built once, so that the batch computes their grid
            // once (the sensitivity re-runs share one witness `w`). Equal as written out
            // (JSON keeps every bit of a finite number, the sign of a zero included).
            let keys: Vec<_> = group.iter().map(|g| serde_json::to_vec(g.w).ok()).collect();
            let first: Vec<usize> = (0..group.len())
                .map(|k| (0..k).find(|&m| keys[m] == keys[k]).unwrap_or(k))
                .collect();
            let own: Vec<_> = (0..group.len())
                .map(|k| {
                    (first[k] == k)
                        .then(|| group[k].w.build::<N>().ok())
                        .flatten()
                })
                .collect();
            let built: Vec<_> = first.iter().map(|&m| own[m].as_ref()).collect();
            let ok: Vec<usize> = (0..group.len()).filter(|&k| built[k].is_some()).collect();
            let plants: Vec<Plant<A, N, P>> =
                ok.iter().map(|&k| self.plant_of(&group[k])).collect();
            let dists: Vec<&dyn Disturbance<N>> =
                built.iter().flatten().map(|d| d.as_ref()).collect();
            let mut s = self.settings.clone();
            let g0 = &group[0];
            s.set_ts(g0.ts);
            s.substeps = g0.substeps;
            s.horizon = g0.horizon;
            s.steady_from = None;
            g0.overrides.apply(&mut s, N);
            let runs = crate::lanes::simulate_batch(
                exec,
                &plants,
                &self.law,
                &self.trajectory,
                &dists,
                &s,
                self.run_options(g0.dissipation),
            );
            let mut runs = runs.into_iter();
            for b in &built {
                out.push(match (b, runs.next()) {
                    (Some(_), Some((r, _))) => eval_of(r),
                    _ => diverged(),
                });
            }
            i = j;
        }
        out
    }

    fn deployable(&self) -> bool {
        true
    }
}

impl<A: Arm<N, P>, const N: usize, const P: usize> ArmSystem<A, N, P> {
    fn run_options(&self, dissipation: bool) -> RunOptions {
        RunOptions {
            trace: false,
            dissipation: dissipation && self.law.kind() != ControllerKind::Rb,
        }
    }
}

fn eval_of(r: RunSummary) -> Eval {
    Eval {
        outcome: r.outcome,
        ratio: r.l2.ratio,
        eps0_required: r.l2.eps0_required,
        gamma_eff: r.l2.gamma_eff,
        margin_signed: r.l2.margin_signed,
        worst_t: r.l2.worst_t,
        peak_voltage: r.peak_voltage,
        w_norm: r.l2.w_norm,
        dissipation: r.dissipation,
    }
}

pub(crate) fn diverged() -> Eval {
    Eval {
        outcome: Outcome::Diverged,
        ratio: None,
        eps0_required: Some(f64::INFINITY),
        gamma_eff: 0.0,
        margin_signed: Some(f64::INFINITY),
        worst_t: 0.0,
        peak_voltage: Vec::new(),
        w_norm: 0.0,
        dissipation: None,
    }
}

/// `ẋ = −a x + b w`, `z = c x`, `x(0) = 0`, one channel: L2 gain `|b c| / a` (the H∞ norm
/// of `bc/(s + a)`, attained at ω = 0). A fixture for testing the verification itself.
#[derive(Debug, Clone)]
pub struct FirstOrder {
    /// Pole, 1/s (> 0).
    pub a: f64,
    /// Input gain.
    pub b: f64,
    /// Output gain.
    pub c: f64,
    /// The claimed `γ`.
    pub gamma: f64,
    /// `ε0` of the spec.
    pub eps0: f64,
    /// Sampling period (the integration grid is `ts / substeps`).
    pub ts: f64,
    /// RK4 steps per period.
    pub substeps: usize,
}

impl FirstOrder {
    /// The closed-form L2 gain.
    pub fn l2_gain(&self) -> f64 {
        (self.b * self.c).abs() / self.a
    }
}

impl TestSystem for FirstOrder {
    fn controller(&self) -> String {
        "first-order".into()
    }
    fn gamma(&self) -> Option<f64> {
        Some(self.gamma)
    }
    fn eps0(&self) -> f64 {
        self.eps0
    }
    fn channels(&self) -> usize {
        1
    }
    fn sampling(&self) -> (f64, usize) {
        (self.ts, self.substeps)
    }
    fn evaluate(&self, input: &EvalInput<'_>) -> Eval {
        let EvalInput {
            ts,
            substeps,
            horizon,
            ..
        } = *input;
        let Ok(dist) = input.w.build::<1>() else {
            return diverged();
        };
        let h = ts / substeps as f64;
        let steps = ((horizon / ts).round() as usize).max(1) * substeps;
        let f = |x: f64, w: f64| [-self.a * x + self.b * w, self.c * self.c * x * x, w * w];
        let (mut x, mut zz, mut ww) = (0.0f64, 0.0f64, 0.0f64);
        let mut l2 = L2Maxima::<f64>::default();
        let mut grid = [Vector::<1>::zeros(); 3];
        let mut plan = dist.grid_plan(0.5 * h, grid.len());
        for k in 0..steps {
            let t0 = k as f64 * h;
            plan.eval(t0, &mut grid);
            let (w0, wm, w1) = (grid[0][0], grid[1][0], grid[2][0]);
            let k1 = f(x, w0);
            let k2 = f(x + 0.5 * h * k1[0], wm);
            let k3 = f(x + 0.5 * h * k2[0], wm);
            let k4 = f(x + h * k3[0], w1);
            let h6 = h / 6.0;
            for (acc, i) in [(&mut x, 0), (&mut zz, 1), (&mut ww, 2)] {
                *acc = rk4_combine(*acc, k1[i], k2[i], k3[i], k4[i], h6);
            }
            l2.update(
                true,
                zz,
                ww,
                (k + 1) as f64 * h,
                Some(self.gamma),
                self.eps0,
            );
        }
        let (zn, wn) = (norm_of(zz), norm_of(ww));
        Eval {
            outcome: Outcome::Completed,
            ratio: (wn > 0.0).then(|| zn / wn),
            eps0_required: Some(l2.eps0_required),
            gamma_eff: l2.gamma_eff,
            margin_signed: Some(l2.margin_signed),
            worst_t: l2.worst_t,
            peak_voltage: Vec::new(),
            w_norm: wn,
            dissipation: None,
        }
    }
}
