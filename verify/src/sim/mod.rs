//! The sampled-data closed loop (docs/method.md, "The sampled-data loop").
//!
//! * The controller runs at `t_k = k·ts` on the measurement at `t_k`; its voltage is held
//!   until `t_{k+1}` (zero-order hold).
//! * Between samples the plant `M θ̈ + C θ̇ + D + G + w = K_N I`, `L İ + R I + K_e θ̇ = v`
//!   is integrated by classical RK4 with `substeps` steps per period; `w(t)` and the
//!   reference are evaluated at the stage times.
//! * `∫‖z‖²` and `∫‖w‖²` are two more states of the same RK4, so `‖z‖_T`, `‖w‖_T` are
//!   known on the substep grid.
//! * RAL's estimate is advanced once per period (Euler, then clamped to the box).
//! * Zero initial conditions: `θ(0) = θd(0)`, `θ̇(0) = θ̇d(0)`, `I(0) = I_d(0)`.
//! * A non-finite state, or one beyond [`DivergenceSettings`], ends the run with the
//!   outcome `diverged`: a result, never a panic.
//!
//! [`DivergenceSettings`]: crate::settings::DivergenceSettings

mod exo;
mod monitor;
mod plant;
mod record;
mod sensing;

use crate::batching::Batched;
use crate::disturbance::Disturbance;
use crate::l2::L2Maxima;
use crate::settings::SimSettings;
use exo::ExoGrids;
use monitor::Monitor;
use plant::{Exo, Loop, X, XL};
use record::{Recorder, Setup};
use rled_synth::lanes::{LVec, Lane, LaneMask};
use rled_synth::{
    Arm, ControllerKind, Coulomb, LawState, Measurement, Motors, Params, Trajectory, Vector,
    VoltageLaw,
};
use sensing::{Amplifiers, Sensing};
use serde::{Deserialize, Serialize};

/// The plant: an arm with its *true* parameters and its motors.
#[derive(Debug, Clone)]
pub struct Plant<A, const N: usize, const P: usize> {
    /// The arm structure.
    pub arm: A,
    /// The true dynamic parameters.
    pub params: Params<P>,
    /// The motors as they are (the law has the ones it assumes).
    pub motors: Motors<N>,
    /// Coulomb friction the law does not model; `None`: none.
    pub coulomb: Option<Coulomb<N>>,
    /// Seed of the current sensors' noise (`simulation.measurement.current_noise`).
    pub noise_seed: u64,
}

impl<A, const N: usize, const P: usize> Plant<A, N, P> {
    /// The plant `arm` with parameters `params` and motors `motors`, no friction beyond
    /// the arm's own and noise seed 0.
    pub fn new(arm: A, params: Params<P>, motors: Motors<N>) -> Self {
        Plant {
            arm,
            params,
            motors,
            coulomb: None,
            noise_seed: 0,
        }
    }
}

/// The plant state `(θ, θ̇, I)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState<const N: usize> {
    /// Joint positions, rad.
    pub q: Vector<N>,
    /// Joint velocities, rad/s.
    pub qd: Vector<N>,
    /// Armature currents, A.
    pub current: Vector<N>,
}

impl<A: Arm<N, P>, const N: usize, const P: usize> Plant<A, N, P> {
    /// The plant derivative `(θ̇, θ̈, İ)` under voltage `v` and disturbance `w`:
    /// `θ̈ = M⁻¹ (K_N I − C θ̇ − D − G − w − τ_c)`, `İ = L⁻¹ (v − R I − K_e θ̇)`.
    /// `None` if `M` is not positive-definite at this state.
    #[inline(always)]
    pub fn derivative(
        &self,
        x: &PlantState<N>,
        v: &Vector<N>,
        w: &Vector<N>,
    ) -> Option<PlantState<N>> {
        let mut tau = self.motors.torque(&x.current) - w;
        if let Some(c) = &self.coulomb {
            tau -= c.torque(&x.qd);
        }
        let qdd = self.arm.forward_dynamics(&self.params, &x.q, &x.qd, &tau)?;
        Some(PlantState {
            q: x.qd,
            qd: qdd,
            current: self.motors.current_rate(v, &x.current, &x.qd),
        })
    }
}

/// What to record besides the summary.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    /// Record a trace every `settings.trace_every` periods.
    pub trace: bool,
    /// Evaluate the storage function `V2` along the run and check the dissipation
    /// inequality (30) and the premises (3), (21). RB (no `γ`) has no inequality to check.
    pub dissipation: bool,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    /// The horizon was reached.
    Completed,
    /// The state left the divergence bounds (or became non-finite).
    Diverged,
}

/// The L2 figures of a run (docs/method.md, "L2 accounting").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct L2Figures {
    /// `‖z‖_T` at the end of the run.
    pub z_norm: f64,
    /// `‖w‖_T` at the end of the run.
    pub w_norm: f64,
    /// `‖z‖_T / ‖w‖_T` at the end of the run; `None` when `‖w‖_T = 0`.
    pub ratio: Option<f64>,
    /// The `ε0` of the spec being tested.
    pub eps0: f64,
    /// `max_T (‖z‖_T − γ‖w‖_T)⁺` over the substep grid; `None` for RB (no `γ`).
    pub eps0_required: Option<f64>,
    /// `max_T (‖z‖_T − ε0)⁺ / ‖w‖_T` over the grid points with `‖w‖_T > 0`.
    pub gamma_eff: f64,
    /// `max_T (‖z‖_T − γ‖w‖_T)` over the grid points `T > 0`, not clamped at 0 (so that a
    /// search can climb towards a violation from below); `None` for RB. Not serialised.
    #[serde(skip)]
    pub margin_signed: Option<f64>,
    /// The prefix length `T` (s) at which `eps0_required` (or, for RB, `gamma_eff`) peaks.
    pub worst_t: f64,
}

/// Error statistics over the steady-state window `t ≥ from`, at the sample instants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SteadyState {
    /// Start of the window, s.
    pub from: f64,
    /// `max |e_i|` per joint, rad; `None` when the run diverged.
    pub max_abs_e: Option<Vec<f64>>,
    /// RMS of `e_i` per joint, rad; `None` when the run diverged.
    pub rms_e: Option<Vec<f64>>,
    /// Why there are no figures (a diverged run has no steady state).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub missing: Option<String>,
}

/// The proof's own evidence along a run: the dissipation inequality (30) in integrated
/// form, `V2(b) − V2(a) ≤ ∫_a^b (−2αV2 + γ²‖w‖² − ‖z‖² + 2ε e^{−βt}) dt`, checked per
/// sample period and from 0, and how often its premises (3) and (21) failed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dissipation {
    /// `V2(0)`.
    pub v2_initial: f64,
    /// Sample periods checked.
    pub periods: usize,
    /// Periods over which the inequality fails.
    pub violating_periods: usize,
    /// Largest `ΔV2 − ∫(…)` over one period (positive: a violation).
    pub worst_period_excess: f64,
    /// Start of that period, s.
    pub worst_period_t: f64,
    /// `max_T [V2(T) − V2(0) − ∫_0^T (…)]` (positive: the integrated inequality fails).
    pub worst_cumulative_excess: f64,
    /// Where, s.
    pub worst_cumulative_t: f64,
    /// Fraction of the grid where `‖Δf‖ > ρΔf` (premise (3)).
    pub df_violated_fraction: f64,
    /// Largest `‖Δf‖ − ρΔf`.
    pub df_worst_excess: f64,
    /// Fraction of the grid where `‖İ_d‖ > ρId` (premise (21)); `İ_d` is the exact time
    /// derivative of the law's `I_d` along the plant's motion with the estimate's
    /// continuous-time update (`rled_synth::rate`), at the true acceleration.
    pub id_violated_fraction: f64,
    /// Largest `‖İ_d‖ − ρId`.
    pub id_worst_excess: f64,
}

/// One run's results: what `simulate --json` prints (docs/reference.md, "JSON outputs and files").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// `rb`, `rbl` or `ral`.
    pub controller: ControllerKind,
    /// `γ`; `None` for RB.
    pub gamma: Option<f64>,
    /// Sampling period, s.
    pub ts: f64,
    /// RK4 substeps per period.
    pub substeps: usize,
    /// Horizon, s.
    pub horizon: f64,
    /// `completed` or `diverged`.
    pub outcome: Outcome,
    /// When the run diverged, s.
    pub diverged_at: Option<f64>,
    /// Why it diverged.
    pub divergence_reason: Option<String>,
    /// L2 figures.
    pub l2: L2Figures,
    /// Whether this run meets `‖z‖_T ≤ γ‖w‖_T + ε0` for every `T` (`None` for RB).
    pub spec_holds: Option<bool>,
    /// Steady-state error statistics.
    pub steady_state: SteadyState,
    /// `max |v_i|` per motor, V.
    pub peak_voltage: Vec<f64>,
    /// RAL's final estimate `â`; `None` for RB and RBL.
    pub final_params: Option<Vec<f64>>,
    /// Dissipation check, when asked for.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub dissipation: Option<Dissipation>,
}

/// A decimated record of a run: one row per recorded sample instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// Column names (`t`, `e1`, …, `de1`, …, `I1`, …, `eta1`, …, `v1`, …, `w1`, …, `a_hat1`, …).
    pub columns: Vec<String>,
    /// Rows, `columns.len()` values each.
    pub rows: Vec<Vec<f64>>,
}

impl Trace {
    /// The trace as CSV with a header row.
    pub fn to_csv(&self) -> String {
        let mut s = self.columns.join(",");
        s.push('\n');
        for row in &self.rows {
            let line: Vec<String> = row.iter().map(|x| format!("{x}")).collect();
            s.push_str(&line.join(","));
            s.push('\n');
        }
        s
    }

    /// The values of one column, if it exists.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[j]).collect())
    }
}

/// Why a state counts as diverged, if it does.
fn divergence<const N: usize>(
    x: &X<N>,
    rq: &Vector<N>,
    rqd: &Vector<N>,
    s: &SimSettings,
) -> Option<String> {
    let finite =
        x.q.iter()
            .chain(x.qd.iter())
            .chain(x.i.iter())
            .all(|v| v.is_finite())
            && x.zz.is_finite()
            && x.ww.is_finite();
    if !finite {
        return Some("non-finite state".into());
    }
    let d = &s.divergence;
    let e = (x.q - rq).amax().max((x.qd - rqd).amax());
    if e > d.max_error {
        return Some(format!(
            "tracking error {e:.3e} exceeds simulation.divergence.max_error = {}",
            d.max_error
        ));
    }
    let i = x.i.amax();
    if i > d.max_current {
        return Some(format!(
            "current {i:.3e} A exceeds simulation.divergence.max_current = {}",
            d.max_current
        ));
    }
    None
}

/// Integrate the plant alone under a constant voltage `v` and the disturbance, with the
/// simulator's own RK4 (same stage grid and step as [`simulate`]), and return the state
/// after each of `periods` sampling periods of `ts` (the initial state first). Used to
/// test the integrator on physics it must conserve.
pub fn open_loop<A: Arm<N, P>, const N: usize, const P: usize>(
    plant: &Plant<A, N, P>,
    x0: PlantState<N>,
    v: Vector<N>,
    dist: &dyn Disturbance<N>,
    ts: f64,
    substeps: usize,
    periods: usize,
) -> Vec<PlantState<N>> {
    let mut lp = Loop::<A, f64, N, P>::new(&[plant], &rled_synth::Gains::default());
    (lp.q1sq, lp.q2sq) = (0.0, 0.0);
    let h = ts / substeps as f64;
    let mut w_grid = vec![Vector::<N>::zeros(); 2 * substeps + 1];
    let mut plan = dist.grid_plan(0.5 * h, w_grid.len());
    let mut x = XL {
        q: LVec::splat(&x0.q),
        qd: LVec::splat(&x0.qd),
        i: LVec::splat(&x0.current),
        zz: 0.0,
        ww: 0.0,
    };
    let v = LVec::splat(&v);
    let mut out = Vec::with_capacity(periods + 1);
    out.push(x0);
    for k in 0..periods {
        plan.eval((k * substeps) as f64 * h, &mut w_grid);
        let exo = |j: usize| Exo {
            q: Vector::<N>::zeros(),
            qd: Vector::<N>::zeros(),
            w: LVec::splat(&w_grid[j]),
        };
        for j in 0..substeps {
            let (next, ok) = lp.rk4(&x, &exo(2 * j), &exo(2 * j + 1), &exo(2 * j + 2), &v, h);
            if !ok {
                return out;
            }
            x = next;
        }
        let xs = x.lane(0);
        out.push(PlantState {
            q: xs.q,
            qd: xs.qd,
            current: xs.i,
        });
    }
    out
}

/// Run the closed loop once. The settings must have been validated. Instantiated by
/// [`crate::instances`] only; callers use [`crate::instances::simulate`].
pub(crate) fn simulate<A: Batched<N, P>, const N: usize, const P: usize>(
    plant: &Plant<A, N, P>,
    law: &VoltageLaw<A, N, P>,
    traj: &dyn Trajectory<N>,
    dist: &dyn Disturbance<N>,
    settings: &SimSettings,
    opts: RunOptions,
) -> (RunSummary, Option<Trace>) {
    let mut runs = simulate_lanes::<f64, A, N, P>(&[plant], law, traj, &[dist], settings, opts);
    runs.swap_remove(0)
}

/// Run the closed loop for `T::WIDTH` samples at once, lane `i` with `plants[i]` (one arm
/// structure and one set of motors; the parameters per sample) and `dists[i]`, the same
/// law, reference and settings. The loop is composed of its parts: the stage grids of what
/// it does not control ([`exo`]), the sensors and amplifiers ([`sensing`]), the sampled
/// controller (the law, once per period), the plant's RK4 substeps ([`plant`]), the L2
/// accounting ([`crate::l2`]), the dissipation monitor ([`monitor`]) and the recorder
/// ([`record`]); all of them in lane arithmetic with a mask of the samples still running,
/// per sample only the trace, the monitor's bookkeeping and a divergence's wording.
/// Result `i` is bit for bit [`simulate`] of sample `i` alone, whatever the width, the
/// lane and the instruction set. Written to be inlined into a caller compiled for wider
/// SIMD (`rled_verify::lanes`).
#[inline(always)]
pub(crate) fn simulate_lanes<T: Lane, A: Batched<N, P>, const N: usize, const P: usize>(
    plants: &[&Plant<A, N, P>],
    law: &VoltageLaw<A, N, P>,
    traj: &dyn Trajectory<N>,
    dists: &[&dyn Disturbance<N>],
    settings: &SimSettings,
    opts: RunOptions,
) -> Vec<(RunSummary, Option<Trace>)> {
    let width = T::WIDTH;
    assert!(
        plants.len() == width && dists.len() == width,
        "one plant and one disturbance per lane"
    );
    assert!(
        width <= 64,
        "at most 64 lanes (the lane sets below are u64 bits)"
    );
    let lp = Loop::<A, T, N, P>::new(plants, law.gains());
    let (ts, n_sub) = (settings.ts, settings.substeps);
    let h = ts / n_sub as f64;
    let kind = law.kind();
    let setup = Setup {
        kind,
        gamma: law.gamma(),
        ts,
        substeps: n_sub,
        horizon: settings.horizon,
        eps0: settings.eps0.unwrap_or_else(|| law.gains().eps0()),
        steady_from: settings.steady_from(),
    };
    let ral = kind == ControllerKind::Ral;

    // Zero initial conditions; I(0) = I_d(0) (I_d does not depend on I). The law and the
    // reference are shared, so every lane starts in the same state.
    let r0 = traj.reference(0.0);
    let lstate0: LawState<P> = law.initial_state();
    let i0 = law
        .step(
            0.0,
            &Measurement {
                q: r0.q,
                qd: r0.qd,
                current: Vector::<N>::zeros(),
            },
            &r0,
            &lstate0,
        )
        .i_d;
    let x0 = X {
        q: r0.q,
        qd: r0.qd,
        i: i0,
        zz: 0.0,
        ww: 0.0,
    };
    let mut x = XL::<T, N>::splat(&x0);
    let mut a_hat = LVec::<T, P>::splat(&lstate0.a_hat);
    let mut sensing = Sensing::<T, N>::new(settings, &x0, plants);
    let mut amps = Amplifiers::<T, N>::new(settings);
    let mut monitor = (opts.dissipation && setup.gamma.is_some())
        .then(|| Monitor::new(&lp, law, traj, &x, &a_hat));
    let rows = settings.periods() / settings.trace_every + 2;
    let mut rec = Recorder::<T, N>::new(opts.trace, if ral { P } else { 0 }, rows);
    let mut l2 = L2Maxima::<T>::default();
    let mut alive = T::Mask::splat(true);
    let mut grids = ExoGrids::<T, N>::new(traj, dists, h, n_sub);

    'periods: for k in 0..settings.periods() {
        let t_k = (k * n_sub) as f64 * h;
        grids.period(t_k, alive);
        let r = traj.reference(t_k);

        // The sampled controller: the law on the measurement, the amplifiers, the voltage
        // and error statistics, RAL's estimate after this period (applied at its end).
        let m = sensing.measure(&x);
        let out = law.step_lanes(t_k, &m.q, &m.qd, &m.i, &r, &a_hat);
        let (v, finite) = amps.command(&out.v);
        let bad = alive & !finite;
        if bad.any() {
            rec.diverge(bad, t_k, |_| "non-finite voltage".into());
            alive = alive & finite;
            if !alive.any() {
                break;
            }
        }
        // The true e = θ − θd (the law's own when the encoders are exact).
        let mut e = x.q;
        for j in 0..N {
            e[j] = x.q[j] - r.q[j];
        }
        rec.period(alive, &v, &e, t_k >= setup.steady_from - 0.5 * h);
        let a_hat_next = law.advance_lanes(&a_hat, &out, ts);
        let record = opts.trace && k % settings.trace_every == 0;
        for l in (0..width).filter(|&l| record && alive.test(l)) {
            let a = ral.then(|| a_hat.lane(l));
            let (eta, vl) = (out.eta.lane(l), v.lane(l));
            rec.trace(l, t_k, &x.lane(l), &r, &eta, &vl, grids.w(l, 0), a.as_ref());
        }
        if let Some(mon) = monitor.as_mut() {
            mon.period_start(x.zz, x.ww);
        }

        // The plant between samples, the L2 accounting and the monitor per substep.
        for j in 0..n_sub {
            let idx = k * n_sub + j;
            let (t0, t1) = (idx as f64 * h, (idx + 1) as f64 * h);
            let e = &grids.exo;
            let v = amps.during(j);
            let (xn, ok) = lp.rk4(&x, &e[2 * j], &e[2 * j + 1], &e[2 * j + 2], v, h);
            let failed = alive & !ok;
            if failed.any() {
                rec.diverge(failed, t0, |l| stage_failure(plants[l], &x.lane(l)));
                alive = alive & ok;
                if !alive.any() {
                    break 'periods;
                }
            }
            l2.update(alive, xn.zz, xn.ww, t1, setup.gamma, setup.eps0);
            if let Some(mon) = monitor.as_mut() {
                let w = &grids.exo[2 * j + 2].w;
                mon.substep(&lp, law, traj, (t0, t1, h), &xn, &a_hat, w, alive);
            }
            x = XL::select(alive, &xn, &x);
        }

        // Divergence is checked once per period: a non-finite value propagates, and a
        // run that leaves the bounds is reported at the end of the period it left them in.
        let t_end = ((k + 1) * n_sub) as f64 * h;
        let (rq, rqd) = &grids.reference[2 * n_sub];
        let flagged = alive & !within_bounds(&x, rq, rqd, settings);
        for l in (0..width).filter(|&l| flagged.test(l)) {
            if let Some(why) = divergence(&x.lane(l), rq, rqd, settings) {
                rec.diverge_lane(l, t_end, why);
                alive.set(l, false);
            }
        }
        // The law's state and the sensors of the lanes still running.
        a_hat = LVec::select(alive, &a_hat_next, &a_hat);
        sensing.advance(alive, &x);
        amps.advance();
        if let Some(mon) = monitor.as_mut().filter(|_| alive.any()) {
            mon.period_end(&lp, law, traj, (t_k, t_end), &x, &a_hat, alive);
        }
        if !alive.any() {
            break;
        }
    }
    rec.finish(&setup, &x, &l2, &a_hat, |l| {
        monitor.as_ref().map(|m| m.summary(l))
    })
}

/// The lanes whose state is finite and within the bounds of `[simulation.divergence]`
/// (for finite states `amax > bound` is "some entry's |·| > bound"); [`divergence`]
/// names the reason of each one outside.
#[inline(always)]
fn within_bounds<T: Lane, const N: usize>(
    x: &XL<T, N>,
    rq: &Vector<N>,
    rqd: &Vector<N>,
    settings: &SimSettings,
) -> T::Mask {
    let (max_e, max_i) = (
        T::splat(settings.divergence.max_error),
        T::splat(settings.divergence.max_current),
    );
    let mut fine = x.zz.is_finite() & x.ww.is_finite();
    for j in 0..N {
        fine = fine
            & x.q[j].is_finite()
            & x.qd[j].is_finite()
            & x.i[j].is_finite()
            & (x.q[j] - rq[j]).abs().le(max_e)
            & (x.qd[j] - rqd[j]).abs().le(max_e)
            & x.i[j].abs().le(max_i);
    }
    fine
}

/// Why an RK4 step from `x` failed (a stage's forward dynamics had no solution): the
/// inertia matrix at the step's start, or a stage that left the finite range.
fn stage_failure<A: Arm<N, P>, const N: usize, const P: usize>(
    plant: &Plant<A, N, P>,
    x: &X<N>,
) -> String {
    let list = |v: &Vector<N>| {
        let s: Vec<String> = v.iter().map(|x| format!("{x:.4}")).collect();
        format!("[{}]", s.join(", "))
    };
    if plant
        .arm
        .mass_matrix(&plant.params, &x.q)
        .cholesky()
        .is_none()
    {
        format!("inertia matrix not positive-definite at θ = {}", list(&x.q))
    } else {
        "the state overflowed within one RK4 step (a stage was not finite)".into()
    }
}
