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

use crate::disturbance::Disturbance;
use crate::l2::{L2Maxima, norm_of, rk4_combine};
use crate::settings::{SimSettings, VelocityMeasurement};
use rled_synth::lanes::{LVec, Lane, LaneMask};
use rled_synth::rate::desired_current_rate_lanes;
use rled_synth::{
    Arm, ControllerKind, LawState, Measurement, Motors, Params, Trajectory, Vector, VoltageLaw,
};
use serde::{Deserialize, Serialize};

/// The plant: an arm with its *true* parameters and its motors.
#[derive(Debug, Clone)]
pub struct Plant<A, const N: usize, const P: usize> {
    /// The arm structure.
    pub arm: A,
    /// The true dynamic parameters.
    pub params: Params<P>,
    /// The motors.
    pub motors: Motors<N>,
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
    /// `θ̈ = M⁻¹ (K_N I − C θ̇ − D − G − w)`, `İ = L⁻¹ (v − R I − K_e θ̇)`.
    /// `None` if `M` is not positive-definite at this state.
    #[inline(always)]
    pub fn derivative(
        &self,
        x: &PlantState<N>,
        v: &Vector<N>,
        w: &Vector<N>,
    ) -> Option<PlantState<N>> {
        let tau = self.motors.torque(&x.current) - w;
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

/// Integrator state of one sample: the plant plus the two L2 quadratures.
#[derive(Debug, Clone, Copy)]
struct X<const N: usize> {
    q: Vector<N>,
    qd: Vector<N>,
    i: Vector<N>,
    zz: f64,
    ww: f64,
}

/// The integrator state of `T::WIDTH` samples, one per lane.
#[derive(Debug, Clone, Copy)]
struct XL<T, const N: usize> {
    q: LVec<T, N>,
    qd: LVec<T, N>,
    i: LVec<T, N>,
    zz: T,
    ww: T,
}

impl<T: Lane, const N: usize> XL<T, N> {
    #[inline(always)]
    fn add_scaled(&self, d: &Self, h: f64) -> Self {
        XL {
            q: self.q + d.q * h,
            qd: self.qd + d.qd * h,
            i: self.i + d.i * h,
            zz: self.zz + d.zz * h,
            ww: self.ww + d.ww * h,
        }
    }

    #[inline(always)]
    fn select(m: T::Mask, a: &Self, b: &Self) -> Self {
        XL {
            q: LVec::select(m, &a.q, &b.q),
            qd: LVec::select(m, &a.qd, &b.qd),
            i: LVec::select(m, &a.i, &b.i),
            zz: T::select(m, a.zz, b.zz),
            ww: T::select(m, a.ww, b.ww),
        }
    }

    fn lane(&self, l: usize) -> X<N> {
        X {
            q: self.q.lane(l),
            qd: self.qd.lane(l),
            i: self.i.lane(l),
            zz: self.zz.lane(l),
            ww: self.ww.lane(l),
        }
    }
}

/// Reference position/velocity (the same in every lane, so stored once) and each lane's
/// disturbance at one stage time.
#[derive(Debug, Clone, Copy)]
struct Exo<T, const N: usize> {
    q: Vector<N>,
    qd: Vector<N>,
    w: LVec<T, N>,
}

/// The plant of every lane: one arm structure and one set of motors, parameters per lane.
struct Loop<'a, A, T, const N: usize, const P: usize> {
    arm: &'a A,
    motors: &'a Motors<N>,
    params: LVec<T, P>,
    /// `1/L` per joint.
    inv_inductance: Vector<N>,
    q1sq: f64,
    q2sq: f64,
}

impl<A: Arm<N, P>, T: Lane, const N: usize, const P: usize> Loop<'_, A, T, N, P> {
    /// `(θ̇, θ̈, İ, ‖z‖², ‖w‖²)` and the lanes where `M` is positive-definite.
    #[inline(always)]
    fn deriv(&self, x: &XL<T, N>, exo: &Exo<T, N>, v: &LVec<T, N>) -> (XL<T, N>, T::Mask) {
        let m = self.motors;
        let mut tau = LVec::<T, N>::zeros();
        let mut di = LVec::<T, N>::zeros();
        for j in 0..N {
            // K_N I − w and L⁻¹ (v − R I − K_e θ̇), as `Motors` computes them (L⁻¹ as a
            // product: a division per joint and stage was over half of the divisions and
            // square roots, which share one divider that does not pipeline).
            tau[j] = x.i[j] * m.torque_constant[j] - exo.w[j];
            di[j] = (v[j] - x.i[j] * m.resistance[j] - x.qd[j] * m.back_emf[j])
                * self.inv_inductance[j];
        }
        let (qdd, ok) = self
            .arm
            .forward_dynamics_lanes(&self.params, &x.q, &x.qd, &tau);
        let mut e = LVec::<T, N>::zeros();
        let mut ed = LVec::<T, N>::zeros();
        for j in 0..N {
            e[j] = x.q[j] - exo.q[j];
            ed[j] = x.qd[j] - exo.qd[j];
        }
        (
            XL {
                q: x.qd,
                qd: qdd,
                i: di,
                zz: e.dot(&e) * self.q1sq + ed.dot(&ed) * self.q2sq,
                ww: exo.w.dot(&exo.w),
            },
            ok,
        )
    }

    /// One RK4 step of length `h` from `x` with the exogenous values at the start, the
    /// midpoint and the end of the step; the mask says where every stage's `M` was
    /// positive-definite.
    #[inline(always)]
    fn rk4(
        &self,
        x: &XL<T, N>,
        e0: &Exo<T, N>,
        em: &Exo<T, N>,
        e1: &Exo<T, N>,
        v: &LVec<T, N>,
        h: f64,
    ) -> (XL<T, N>, T::Mask) {
        let (k1, ok1) = self.deriv(x, e0, v);
        let (k2, ok2) = self.deriv(&x.add_scaled(&k1, 0.5 * h), em, v);
        let (k3, ok3) = self.deriv(&x.add_scaled(&k2, 0.5 * h), em, v);
        let (k4, ok4) = self.deriv(&x.add_scaled(&k3, h), e1, v);
        let h6 = h / 6.0;
        let x1 = XL {
            q: rk4_combine(x.q, k1.q, k2.q, k3.q, k4.q, h6),
            qd: rk4_combine(x.qd, k1.qd, k2.qd, k3.qd, k4.qd, h6),
            i: rk4_combine(x.i, k1.i, k2.i, k3.i, k4.i, h6),
            zz: rk4_combine(x.zz, k1.zz, k2.zz, k3.zz, k4.zz, h6),
            ww: rk4_combine(x.ww, k1.ww, k2.ww, k3.ww, k4.ww, h6),
        };
        (x1, ok1 & ok2 & ok3 & ok4)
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

/// Running accumulators of the dissipation check.
#[derive(Debug, Default)]
struct DissipationAcc {
    v2_initial: f64,
    periods: usize,
    violating: usize,
    worst_period: (f64, f64),
    worst_cum: (f64, f64),
    /// ∫₀ᵗ (supply) so far.
    integral: f64,
    grid: usize,
    df_viol: usize,
    df_worst: f64,
    id_viol: usize,
    id_worst: f64,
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
    let lp = Loop::<A, f64, N, P> {
        arm: &plant.arm,
        motors: &plant.motors,
        params: LVec::splat(&plant.params),
        inv_inductance: plant.motors.inductance.map(|l| 1.0 / l),
        q1sq: 0.0,
        q2sq: 0.0,
    };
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

/// Run the closed loop once. The settings must have been validated.
pub fn simulate<A: Arm<N, P>, const N: usize, const P: usize>(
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

/// One sample's share of a run: its outcome, its trace and the dissipation check's
/// bookkeeping (counts, worst excesses, the period's integrals), kept per sample in scalar
/// code from values the lanes computed, exactly as a one-sample run does.
struct Sample {
    outcome: Outcome,
    diverged_at: Option<f64>,
    reason: Option<String>,
    trace: Option<Trace>,
    diss: DissipationAcc,
    /// Dissipation bookkeeping of the current period: V2 at the last grid point and at
    /// the period's start, the period's supply integral, ∫‖z‖² and ∫‖w‖² at its start.
    v2_prev: f64,
    v2_start: f64,
    period_int: f64,
    zz0: f64,
    ww0: f64,
}

impl Sample {
    fn diverge(&mut self, t: f64, why: String) {
        self.outcome = Outcome::Diverged;
        self.diverged_at = Some(t);
        self.reason = Some(why);
    }
}

/// Run the closed loop for `T::WIDTH` samples at once, lane `i` with `plants[i]` (one arm
/// structure and one set of motors; the parameters per sample) and `dists[i]`, the same
/// law, reference and settings. The substeps (RK4, the plant, the L2 quadratures and
/// their running maxima) run in lane arithmetic with a mask of the samples still running,
/// and so do the dissipation check's evaluations (`Check`) and, once per period, the law,
/// its update, the velocity estimate, the statistics and the divergence test; per sample
/// only the trace, the check's bookkeeping and a divergence's wording. Result `i` is bit
/// for bit [`simulate`] of sample `i` alone, whatever the width, the lane and the
/// instruction set. Written to be inlined
/// into a caller compiled for wider SIMD (`rled_verify::lanes`).
#[inline(always)]
pub fn simulate_lanes<T: Lane, A: Arm<N, P>, const N: usize, const P: usize>(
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
    let gains = law.gains();
    let mut params = LVec::<T, P>::zeros();
    for (l, p) in plants.iter().enumerate() {
        params.set_lane(l, &p.params);
    }
    let lp = Loop {
        arm: &plants[0].arm,
        motors: &plants[0].motors,
        params,
        inv_inductance: plants[0].motors.inductance.map(|l| 1.0 / l),
        q1sq: gains.q1 * gains.q1,
        q2sq: gains.q2 * gains.q2,
    };
    let ts = settings.ts;
    let n_sub = settings.substeps;
    let h = ts / n_sub as f64;
    let periods = settings.periods();
    let gamma = law.gamma();
    let eps0 = settings.eps0.unwrap_or_else(|| gains.eps0());
    let steady_from = settings.steady_from();
    let v_limit = settings
        .measurement
        .voltage_limit
        .as_ref()
        .map(|l| Vector::<N>::from_column_slice(l));
    let kind = law.kind();
    let check_dissipation = opts.dissipation && gamma.is_some();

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
    let mut x = XL {
        q: LVec::<T, N>::splat(&x0.q),
        qd: LVec::splat(&x0.qd),
        i: LVec::splat(&x0.i),
        zz: T::splat(0.0),
        ww: T::splat(0.0),
    };

    // Velocity estimator gain.
    let filter_gain = match settings.measurement.velocity {
        VelocityMeasurement::Exact => None,
        VelocityMeasurement::BackwardDifference { cutoff_hz } => {
            Some(1.0 - libm::exp(-2.0 * std::f64::consts::PI * cutoff_hz * ts))
        }
    };

    let (alpha, eps, beta) = (gains.alpha(), gains.eps(), gains.beta());
    let v2_initial = if check_dissipation {
        Check {
            lp: &lp,
            law,
            traj,
            t: 0.0,
            x: &x,
            a_hat: &LVec::splat(&lstate0.a_hat),
        }
        .storage()
    } else {
        T::splat(0.0)
    };

    let mut samples: Vec<Sample> = (0..width)
        .map(|l| {
            let diss = DissipationAcc {
                v2_initial: v2_initial.lane(l),
                ..DissipationAcc::default()
            };
            Sample {
                outcome: Outcome::Completed,
                diverged_at: None,
                reason: None,
                trace: opts.trace.then(|| Trace {
                    columns: trace_columns(N, if kind == ControllerKind::Ral { P } else { 0 }),
                    // Grown as needed beyond 65 536 rows: the capacity is a hint, never an
                    // allocation of the whole (possibly forced, huge) horizon up front.
                    rows: Vec::with_capacity((periods / settings.trace_every + 2).min(1 << 16)),
                }),
                diss,
                v2_prev: v2_initial.lane(l),
                v2_start: 0.0,
                period_int: 0.0,
                zz0: 0.0,
                ww0: 0.0,
            }
        })
        .collect();

    // Per lane: RAL's estimate, the velocity estimate, the voltage and error statistics.
    let mut a_hat = LVec::<T, P>::splat(&lstate0.a_hat);
    let mut qd_est = LVec::<T, N>::splat(&x0.qd);
    let mut prev_q = LVec::<T, N>::splat(&x0.q);
    let mut peak_v = LVec::<T, N>::zeros();
    let mut ss_max = LVec::<T, N>::zeros();
    let mut ss_sq = LVec::<T, N>::zeros();
    let mut ss_n = 0usize;
    // The running maxima of the L2 figures, per lane, and the lanes still running.
    let mut l2 = L2Maxima::<T>::default();
    let mut alive = T::Mask::splat(true);
    // Reference and disturbance at the 2·substeps + 1 stage times of one period.
    let n_grid = 2 * n_sub + 1;
    let mut pv_grid = vec![(Vector::<N>::zeros(), Vector::<N>::zeros()); n_grid];
    let mut w_grids = vec![vec![Vector::<N>::zeros(); n_grid]; width];
    // Lanes given the same disturbance (one object: the benchmarks' and the sensitivity
    // re-runs' shared `w`) share its grid, lane `shared[l]`'s, computed once.
    let shared: Vec<usize> = (0..width)
        .map(|l| {
            (0..l)
                .find(|&m| std::ptr::addr_eq(dists[m], dists[l]))
                .unwrap_or(l)
        })
        .collect();
    // The lanes that read lane l's grid, as bits.
    let mut readers = vec![0u64; width];
    for (l, &r) in shared.iter().enumerate() {
        readers[r] |= 1 << l;
    }
    // Each grid's plan (the work that does not depend on the period, done once).
    let mut plans: Vec<_> = (0..width)
        .map(|l| (shared[l] == l).then(|| dists[l].grid_plan(0.5 * h, n_grid)))
        .collect();
    let mut exo = vec![
        Exo {
            q: Vector::<N>::zeros(),
            qd: Vector::<N>::zeros(),
            w: LVec::<T, N>::zeros(),
        };
        n_grid
    ];

    'periods: for k in 0..periods {
        let t_k = (k * n_sub) as f64 * h;
        traj.position_velocity_grid(t_k, 0.5 * h, &mut pv_grid);
        let alive_bits = (0..width).fold(0u64, |b, l| b | (u64::from(alive.test(l)) << l));
        for l in 0..width {
            if let Some(plan) = plans[l].as_mut().filter(|_| readers[l] & alive_bits != 0) {
                plan.eval(t_k, &mut w_grids[l]);
            }
        }
        for (j, e) in exo.iter_mut().enumerate() {
            (e.q, e.qd) = pv_grid[j];
            for l in 0..width {
                e.w.set_lane(l, &w_grids[shared[l]][j]);
            }
        }
        let r = traj.reference(t_k);

        // The controller, once per period, in lanes: the law, the voltage limit and the
        // voltage and error statistics; the trace and the dissipation check per sample.
        let out = law.step_lanes(t_k, &x.q, &qd_est, &x.i, &r, &a_hat);
        let mut v_lanes = out.v;
        let mut finite = T::Mask::splat(true);
        for j in 0..N {
            if let Some(lim) = &v_limit {
                v_lanes[j] = v_lanes[j].clamp(-lim[j], lim[j]);
            }
            finite = finite & v_lanes[j].is_finite();
        }
        let bad = alive & !finite;
        if bad.any() {
            for (l, s) in samples.iter_mut().enumerate() {
                if bad.test(l) {
                    s.diverge(t_k, "non-finite voltage".into());
                }
            }
            alive = alive & finite;
            if !alive.any() {
                break;
            }
        }
        let steady = t_k >= steady_from - 0.5 * h;
        for j in 0..N {
            peak_v[j] = T::select(alive, peak_v[j].max(v_lanes[j].abs()), peak_v[j]);
            if steady {
                // e = θ − θd: the law's own (its measured θ is the true one).
                let e = out.e[j];
                ss_max[j] = T::select(alive, ss_max[j].max(e.abs()), ss_max[j]);
                ss_sq[j] = T::select(alive, ss_sq[j] + e * e, ss_sq[j]);
            }
        }
        if steady {
            ss_n += 1;
        }
        // RAL's estimate after this period, applied at its end to the lanes still running:
        // computed now, so that the law's output is dead during the substeps.
        let a_hat_next = law.advance_lanes(&a_hat, &out, ts);
        let record = opts.trace && k % settings.trace_every == 0;
        if record || check_dissipation {
            for (l, s) in samples.iter_mut().enumerate() {
                if !alive.test(l) {
                    continue;
                }
                let xl = x.lane(l);
                let lstate = LawState {
                    a_hat: a_hat.lane(l),
                };
                if let Some(tr) = s.trace.as_mut().filter(|_| record) {
                    let mut row = Vec::with_capacity(tr.columns.len());
                    row.push(t_k);
                    row.extend((xl.q - r.q).iter());
                    row.extend((xl.qd - r.qd).iter());
                    row.extend(xl.i.iter());
                    row.extend(out.eta.lane(l).iter());
                    row.extend(v_lanes.lane(l).iter());
                    row.extend(w_grids[shared[l]][0].iter());
                    if kind == ControllerKind::Ral {
                        row.extend(lstate.a_hat.iter());
                    }
                    tr.rows.push(row);
                }
                // Dissipation bookkeeping at the start of the period (V2 here is the last
                // period's V2 at its end, same time, state and estimate).
                if check_dissipation {
                    (s.zz0, s.ww0) = (xl.zz, xl.ww);
                    s.v2_start = s.v2_prev;
                    s.period_int = 0.0;
                }
            }
        }
        for j in 0..n_sub {
            let idx = k * n_sub + j;
            let t0 = idx as f64 * h;
            let t1 = (idx + 1) as f64 * h;
            let (xn, ok) = lp.rk4(
                &x,
                &exo[2 * j],
                &exo[2 * j + 1],
                &exo[2 * j + 2],
                &v_lanes,
                h,
            );
            let failed = alive & !ok;
            if failed.any() {
                for (l, s) in samples.iter_mut().enumerate() {
                    if failed.test(l) {
                        s.diverge(t0, stage_failure(plants[l], &x.lane(l)));
                    }
                }
                alive = alive & ok;
                if !alive.any() {
                    break 'periods;
                }
            }
            l2.update(alive, xn.zz, xn.ww, t1, gamma, eps0);
            if check_dissipation {
                let ex = Check {
                    lp: &lp,
                    law,
                    traj,
                    t: t1,
                    x: &xn,
                    a_hat: &a_hat,
                }
                .exact(&exo[2 * j + 2].w);
                // ∫ 2ε e^{−βt} over the substep, exactly.
                let decay = 2.0 * eps / beta * (libm::exp(-beta * t0) - libm::exp(-beta * t1));
                for (l, s) in samples.iter_mut().enumerate() {
                    if !alive.test(l) {
                        continue;
                    }
                    let v2 = ex.v2.lane(l);
                    // ∫ −2αV2 by the trapezoid rule.
                    s.period_int += -alpha * (s.v2_prev + v2) * h + decay;
                    // Premise (3): ‖Δf‖ ≤ ρΔf.
                    let df_ex = ex.model_error.lane(l) - ex.rho_df.lane(l);
                    s.diss.grid += 1;
                    if df_ex > 0.0 {
                        s.diss.df_viol += 1;
                        s.diss.df_worst = s.diss.df_worst.max(df_ex);
                    }
                    // Premise (21): ‖İ_d‖ ≤ ρId, with the exact İ_d.
                    let id_ex = ex.i_d_rate.lane(l) - ex.rho_id.lane(l);
                    if id_ex > 0.0 {
                        s.diss.id_viol += 1;
                        s.diss.id_worst = s.diss.id_worst.max(id_ex);
                    }
                    s.v2_prev = v2;
                }
            }
            x = XL::select(alive, &xn, &x);
        }

        // Divergence is checked once per period: a non-finite value propagates, and a
        // run that leaves the bounds is reported at the end of the period it left them in.
        let t_end = ((k + 1) * n_sub) as f64 * h;
        let (rq, rqd) = &pv_grid[2 * n_sub];
        // Which lanes `divergence` rejects, by masks (for finite states `amax > bound` is
        // "some entry's |·| > bound"); it names the reason of each one found.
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
        let flagged = alive & !fine;
        if flagged.any() {
            for (l, s) in samples.iter_mut().enumerate() {
                if flagged.test(l) {
                    if let Some(why) = divergence(&x.lane(l), rq, rqd, settings) {
                        s.diverge(t_end, why);
                        alive.set(l, false);
                    }
                }
            }
        }
        // The law's state and the velocity estimate of the lanes still running.
        a_hat = LVec::select(alive, &a_hat_next, &a_hat);
        qd_est = match filter_gain {
            None => LVec::select(alive, &x.qd, &qd_est),
            Some(a) => {
                let mut est = qd_est;
                for j in 0..N {
                    let raw = (x.q[j] - prev_q[j]) / ts;
                    est[j] = qd_est[j] + (raw - qd_est[j]) * a;
                }
                LVec::select(alive, &est, &qd_est)
            }
        };
        prev_q = LVec::select(alive, &x.q, &prev_q);
        if check_dissipation && alive.any() {
            // V2 at the end of the period with the advanced estimate (RAL's ã jumps here).
            let v2_ends = Check {
                lp: &lp,
                law,
                traj,
                t: t_end,
                x: &x,
                a_hat: &a_hat,
            }
            .storage();
            for (l, s) in samples.iter_mut().enumerate() {
                if !alive.test(l) {
                    continue;
                }
                let xl = x.lane(l);
                let v2_end = v2_ends.lane(l);
                s.v2_prev = v2_end;
                let g2 = gamma.unwrap_or(0.0).powi(2);
                s.period_int += g2 * (xl.ww - s.ww0) - (xl.zz - s.zz0);
                let excess = (v2_end - s.v2_start) - s.period_int;
                let diss = &mut s.diss;
                diss.periods += 1;
                if excess > 0.0 {
                    diss.violating += 1;
                }
                if diss.periods == 1 || excess > diss.worst_period.0 {
                    diss.worst_period = (excess, t_k);
                }
                diss.integral += s.period_int;
                let cum = (v2_end - diss.v2_initial) - diss.integral;
                if diss.periods == 1 || cum > diss.worst_cum.0 {
                    diss.worst_cum = (cum, t_end);
                }
            }
        }
        if !alive.any() {
            break;
        }
    }

    samples
        .into_iter()
        .enumerate()
        .map(|(l, s)| {
            let xl = x.lane(l);
            let zn = norm_of(xl.zz);
            let wn = norm_of(xl.ww);
            let completed = s.outcome == Outcome::Completed;
            let eps0_req = l2.eps0_required.lane(l);
            let diss = s.diss;
            let summary = RunSummary {
                controller: kind,
                gamma,
                ts,
                substeps: n_sub,
                horizon: settings.horizon,
                outcome: s.outcome,
                diverged_at: s.diverged_at,
                divergence_reason: s.reason,
                l2: L2Figures {
                    z_norm: zn,
                    w_norm: wn,
                    ratio: (wn > 0.0).then(|| zn / wn),
                    eps0,
                    eps0_required: gamma.map(|_| eps0_req),
                    gamma_eff: l2.gamma_eff.lane(l),
                    margin_signed: gamma.map(|_| l2.margin_signed.lane(l)),
                    worst_t: l2.worst_t.lane(l),
                },
                spec_holds: gamma.map(|_| completed && eps0_req <= eps0),
                steady_state: SteadyState {
                    from: steady_from,
                    max_abs_e: completed.then(|| ss_max.lane(l).iter().copied().collect()),
                    rms_e: completed.then(|| {
                        ss_sq
                            .lane(l)
                            .iter()
                            .map(|q| {
                                if ss_n > 0 {
                                    (q / ss_n as f64).sqrt()
                                } else {
                                    0.0
                                }
                            })
                            .collect()
                    }),
                    missing: s
                        .diverged_at
                        .map(|t| format!("the run diverged at t = {t} s")),
                },
                peak_voltage: peak_v.lane(l).iter().copied().collect(),
                final_params: (kind == ControllerKind::Ral)
                    .then(|| a_hat.lane(l).iter().copied().collect()),
                dissipation: check_dissipation.then(|| Dissipation {
                    v2_initial: diss.v2_initial,
                    periods: diss.periods,
                    violating_periods: diss.violating,
                    worst_period_excess: diss.worst_period.0,
                    worst_period_t: diss.worst_period.1,
                    worst_cumulative_excess: diss.worst_cum.0,
                    worst_cumulative_t: diss.worst_cum.1,
                    df_violated_fraction: ratio_of(diss.df_viol, diss.grid),
                    df_worst_excess: diss.df_worst,
                    id_violated_fraction: ratio_of(diss.id_viol, diss.grid),
                    id_worst_excess: diss.id_worst,
                }),
            };
            (summary, s.trace)
        })
        .collect()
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

fn ratio_of(a: usize, b: usize) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

/// The dissipation check's evaluations at one time, for the lanes of a batch: out of
/// line, and compiled for the batch's instruction set by dispatching themselves
/// ([`rled_synth::lanes::dispatch`]; the closed forms' batch loops are dispatched, and
/// inlining the law, its exact rate and the storage function into every one of them made
/// the Monte-Carlo bench take 24 minutes to compile). One lane and the chains (whose loop is
/// baseline code, `Arm::LANE_LOOP_DISPATCH`) run the body directly.
struct Check<'a, A, T, const N: usize, const P: usize> {
    lp: &'a Loop<'a, A, T, N, P>,
    law: &'a VoltageLaw<A, N, P>,
    traj: &'a dyn Trajectory<N>,
    t: f64,
    x: &'a XL<T, N>,
    a_hat: &'a LVec<T, P>,
}

impl<A: Arm<N, P>, T: Lane, const N: usize, const P: usize> Check<'_, A, T, N, P> {
    /// The storage function `V2` of the proof, per lane, with the exact state.
    #[inline(never)]
    fn storage(self) -> T {
        if T::WIDTH == 1 || !A::LANE_LOOP_DISPATCH {
            return self.storage_body();
        }
        rled_synth::lanes::dispatch_lanes::<T, _>(Storage(self))
    }

    /// At a substep, under the disturbance `w`: `V2`, the law's exact `İ_d` (RAL's `â`
    /// update included) and `‖Δf‖` at the plant's true acceleration.
    #[inline(never)]
    fn exact(self, w: &LVec<T, N>) -> Exact<T> {
        if T::WIDTH == 1 || !A::LANE_LOOP_DISPATCH {
            return self.exact_body(w);
        }
        rled_synth::lanes::dispatch_lanes::<T, _>(ExactAt(self, w))
    }

    #[inline(always)]
    fn storage_body(&self) -> T {
        let (lp, law, x, a_hat) = (self.lp, self.law, self.x, self.a_hat);
        let r = self.traj.reference(self.t);
        let out = law.step_lanes(self.t, &x.q, &x.qd, &x.i, &r, a_hat);
        law.storage_lanes(&x.q, &out, a_hat, &lp.params)
    }

    #[inline(always)]
    fn exact_body(&self, w: &LVec<T, N>) -> Exact<T> {
        let (lp, law, x, a_hat) = (self.lp, self.law, self.x, self.a_hat);
        let r = self.traj.reference(self.t);
        let mut tau = *w;
        for j in 0..N {
            tau[j] = x.i[j] * lp.motors.torque_constant[j] - w[j];
        }
        let (qdd, ok) = lp.arm.forward_dynamics_lanes(&lp.params, &x.q, &x.qd, &tau);
        let qdd = LVec::select(ok, &qdd, &LVec::splat(&Vector::<N>::repeat(f64::NAN)));
        let rate = desired_current_rate_lanes(law, self.t, &x.q, &x.qd, &x.i, &r, a_hat, &qdd);
        Exact {
            v2: law.storage_lanes(&x.q, &rate.out, a_hat, &lp.params),
            i_d_rate: rate.i_d_rate.norm_na(),
            model_error: model_error(lp, law, x, &qdd, a_hat),
            rho_df: rate.out.rho_df,
            rho_id: rate.out.rho_id,
        }
    }
}

struct Storage<'a, A, T, const N: usize, const P: usize>(Check<'a, A, T, N, P>);

impl<A: Arm<N, P>, T: Lane, const N: usize, const P: usize> pulp::WithSimd
    for Storage<'_, A, T, N, P>
{
    type Output = T;
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> T {
        self.0.storage_body()
    }
}

struct ExactAt<'a, A, T, const N: usize, const P: usize>(Check<'a, A, T, N, P>, &'a LVec<T, N>);

impl<A: Arm<N, P>, T: Lane, const N: usize, const P: usize> pulp::WithSimd
    for ExactAt<'_, A, T, N, P>
{
    type Output = Exact<T>;
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Exact<T> {
        self.0.exact_body(self.1)
    }
}

/// What the dissipation check needs at a substep, per lane.
struct Exact<T> {
    /// The storage function `V2`.
    v2: T,
    /// `‖İ_d‖`, the exact rate.
    i_d_rate: T,
    /// `‖Δf‖` (0 for RAL, whose model error is in `ã`).
    model_error: T,
    /// `ρΔf` and `ρId` at this state.
    rho_df: T,
    rho_id: T,
}

/// `‖Δf‖` for the law's model, per lane: `(M − M_n) θ̈ + (C − C_n) θ̇ + (D − D_n) + (G − G_n)`
/// `= Φ(θ, θ̇, θ̈, θ̇)(a − a_n)` with the plant's true acceleration, for RB/RBL; zero for RAL,
/// whose model error is `ã` only (the parameterisation is exact for the plant).
#[inline(always)]
fn model_error<T: Lane, A: Arm<N, P>, const N: usize, const P: usize>(
    lp: &Loop<'_, A, T, N, P>,
    law: &VoltageLaw<A, N, P>,
    x: &XL<T, N>,
    qdd: &LVec<T, N>,
    a_hat: &LVec<T, P>,
) -> T {
    if law.kind() == ControllerKind::Ral {
        return T::splat(0.0);
    }
    let mut da = lp.params;
    for i in 0..P {
        da[i] = lp.params[i] - a_hat[i];
    }
    let (pa, _) = lp
        .arm
        .regressor_products_lanes(&x.q, &x.qd, qdd, &x.qd, &da, &x.qd);
    pa.norm_na()
}

fn trace_columns(n: usize, p: usize) -> Vec<String> {
    let mut c = vec!["t".to_string()];
    for prefix in ["e", "de", "I", "eta", "v", "w"] {
        c.extend((1..=n).map(|i| format!("{prefix}{i}")));
    }
    c.extend((1..=p).map(|i| format!("a_hat{i}")));
    c
}
