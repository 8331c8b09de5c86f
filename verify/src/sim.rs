//! The sampled-data closed loop (DESIGN.md, "Semantics").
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
use crate::settings::{SimSettings, VelocityMeasurement};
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

/// The L2 figures of a run (DESIGN.md).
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

/// One run's results: what `simulate --json` prints (DESIGN.md contract).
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

/// Integrator state: the plant plus the two L2 quadratures.
#[derive(Debug, Clone, Copy)]
struct X<const N: usize> {
    q: Vector<N>,
    qd: Vector<N>,
    i: Vector<N>,
    zz: f64,
    ww: f64,
}

impl<const N: usize> X<N> {
    #[inline(always)]
    fn add_scaled(&self, d: &X<N>, h: f64) -> X<N> {
        X {
            q: self.q + d.q * h,
            qd: self.qd + d.qd * h,
            i: self.i + d.i * h,
            zz: self.zz + d.zz * h,
            ww: self.ww + d.ww * h,
        }
    }
}

/// Reference position/velocity and disturbance at one time.
#[derive(Debug, Clone, Copy)]
struct Exo<const N: usize> {
    q: Vector<N>,
    qd: Vector<N>,
    w: Vector<N>,
}

struct Loop<'a, A, const N: usize, const P: usize> {
    plant: &'a Plant<A, N, P>,
    q1sq: f64,
    q2sq: f64,
}

impl<A: Arm<N, P>, const N: usize, const P: usize> Loop<'_, A, N, P> {
    #[inline(always)]
    fn deriv(&self, x: &X<N>, exo: &Exo<N>, v: &Vector<N>) -> Option<X<N>> {
        let p = PlantState {
            q: x.q,
            qd: x.qd,
            current: x.i,
        };
        let d = self.plant.derivative(&p, v, &exo.w)?;
        let e = x.q - exo.q;
        let ed = x.qd - exo.qd;
        Some(X {
            q: d.q,
            qd: d.qd,
            i: d.current,
            zz: self.q1sq * e.norm_squared() + self.q2sq * ed.norm_squared(),
            ww: exo.w.norm_squared(),
        })
    }

    /// One RK4 step of length `h` from `x` with the exogenous values at the start, the
    /// midpoint and the end of the step.
    #[inline(always)]
    fn rk4(
        &self,
        x: &X<N>,
        e0: &Exo<N>,
        em: &Exo<N>,
        e1: &Exo<N>,
        v: &Vector<N>,
        h: f64,
    ) -> Option<X<N>> {
        let k1 = self.deriv(x, e0, v)?;
        let k2 = self.deriv(&x.add_scaled(&k1, 0.5 * h), em, v)?;
        let k3 = self.deriv(&x.add_scaled(&k2, 0.5 * h), em, v)?;
        let k4 = self.deriv(&x.add_scaled(&k3, h), e1, v)?;
        let h6 = h / 6.0;
        Some(X {
            q: x.q + (k1.q + (k2.q + k3.q) * 2.0 + k4.q) * h6,
            qd: x.qd + (k1.qd + (k2.qd + k3.qd) * 2.0 + k4.qd) * h6,
            i: x.i + (k1.i + (k2.i + k3.i) * 2.0 + k4.i) * h6,
            zz: x.zz + (k1.zz + 2.0 * (k2.zz + k3.zz) + k4.zz) * h6,
            ww: x.ww + (k1.ww + 2.0 * (k2.ww + k3.ww) + k4.ww) * h6,
        })
    }
}

/// Why a state counts as diverged, if it does.
fn divergence<const N: usize>(x: &X<N>, exo: &Exo<N>, s: &SimSettings) -> Option<String> {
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
    let e = (x.q - exo.q).amax().max((x.qd - exo.qd).amax());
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
    let lp = Loop {
        plant,
        q1sq: 0.0,
        q2sq: 0.0,
    };
    let h = ts / substeps as f64;
    let mut w_grid = vec![Vector::<N>::zeros(); 2 * substeps + 1];
    let mut x = X {
        q: x0.q,
        qd: x0.qd,
        i: x0.current,
        zz: 0.0,
        ww: 0.0,
    };
    let mut out = Vec::with_capacity(periods + 1);
    out.push(x0);
    for k in 0..periods {
        dist.torque_grid((k * substeps) as f64 * h, 0.5 * h, &mut w_grid);
        let exo = |j: usize| Exo {
            q: Vector::<N>::zeros(),
            qd: Vector::<N>::zeros(),
            w: w_grid[j],
        };
        for j in 0..substeps {
            let Some(next) = lp.rk4(&x, &exo(2 * j), &exo(2 * j + 1), &exo(2 * j + 2), &v, h)
            else {
                return out;
            };
            x = next;
        }
        out.push(PlantState {
            q: x.q,
            qd: x.qd,
            current: x.i,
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
    let gains = law.gains();
    let lp = Loop {
        plant,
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

    // Zero initial conditions; I(0) = I_d(0) (I_d does not depend on I).
    let r0 = traj.reference(0.0);
    let mut lstate: LawState<P> = law.initial_state();
    let i0 = law
        .step(
            0.0,
            &Measurement {
                q: r0.q,
                qd: r0.qd,
                current: Vector::<N>::zeros(),
            },
            &r0,
            &lstate,
        )
        .i_d;
    let mut x = X {
        q: r0.q,
        qd: r0.qd,
        i: i0,
        zz: 0.0,
        ww: 0.0,
    };

    // Velocity estimator state.
    let (filter_gain, mut prev_q, mut qd_est) = match settings.measurement.velocity {
        VelocityMeasurement::Exact => (None, x.q, x.qd),
        VelocityMeasurement::BackwardDifference { cutoff_hz } => (
            Some(1.0 - (-2.0 * std::f64::consts::PI * cutoff_hz * ts).exp()),
            x.q,
            x.qd,
        ),
    };

    let mut trace = opts.trace.then(|| Trace {
        columns: trace_columns(N, if kind == ControllerKind::Ral { P } else { 0 }),
        // Grown as needed beyond 65 536 rows: the capacity is a hint, never an allocation
        // of the whole (possibly forced, huge) horizon up front.
        rows: Vec::with_capacity((periods / settings.trace_every + 2).min(1 << 16)),
    });

    let mut peak_v = Vector::<N>::zeros();
    let mut ss_max = Vector::<N>::zeros();
    let mut ss_sq = Vector::<N>::zeros();
    let mut ss_n = 0usize;
    let mut eps0_req = 0.0f64;
    let mut gamma_eff = 0.0f64;
    let mut worst_t = 0.0f64;
    let mut outcome = Outcome::Completed;
    let mut diverged_at = None;
    let mut reason = None;
    let mut diss = DissipationAcc::default();
    // Reference and disturbance at the 2·substeps + 1 stage times of one period.
    let mut pv_grid = vec![(Vector::<N>::zeros(), Vector::<N>::zeros()); 2 * n_sub + 1];
    let mut w_grid = vec![Vector::<N>::zeros(); 2 * n_sub + 1];

    // Continuous-time view of the law (exact measurement) for the dissipation check.
    // Continuous-time view of the law (exact measurement) for the dissipation check: the
    // law's output, the storage V2, the exact İ_d (including RAL's â update) and ‖Δf‖,
    // all at the plant's true acceleration.
    let exact_eval = |t: f64, x: &X<N>, ls: &LawState<P>, w: &Vector<N>| {
        let r = traj.reference(t);
        let meas = Measurement {
            q: x.q,
            qd: x.qd,
            current: x.i,
        };
        let tau = plant.motors.torque(&x.i) - w;
        let qdd = plant
            .arm
            .forward_dynamics(&plant.params, &x.q, &x.qd, &tau)
            .unwrap_or_else(|| Vector::<N>::repeat(f64::NAN));
        let rate = rled_synth::rate::desired_current_rate(law, t, &meas, &r, ls, &qdd);
        let v2 = law.storage(&x.q, &rate.out, ls, &plant.params);
        let df = model_error(plant, law, x, &qdd, ls);
        (rate.out, v2, rate.i_d_rate.norm(), df)
    };
    let (alpha, eps, beta) = (gains.alpha(), gains.eps(), gains.beta());
    if check_dissipation {
        diss.v2_initial = exact_eval(0.0, &x, &lstate, &dist.torque(0.0)).1;
    }

    'periods: for k in 0..periods {
        let t_k = (k * n_sub) as f64 * h;
        traj.position_velocity_grid(t_k, 0.5 * h, &mut pv_grid);
        dist.torque_grid(t_k, 0.5 * h, &mut w_grid);
        let exo_at = |j: usize| Exo {
            q: pv_grid[j].0,
            qd: pv_grid[j].1,
            w: w_grid[j],
        };
        let r = traj.reference(t_k);
        let meas = Measurement {
            q: x.q,
            qd: qd_est,
            current: x.i,
        };
        let out = law.step(t_k, &meas, &r, &lstate);
        let mut v = out.v;
        if let Some(lim) = &v_limit {
            for j in 0..N {
                v[j] = v[j].clamp(-lim[j], lim[j]);
            }
        }
        if !v.iter().all(|c| c.is_finite()) {
            outcome = Outcome::Diverged;
            diverged_at = Some(t_k);
            reason = Some("non-finite voltage".into());
            break;
        }
        for j in 0..N {
            peak_v[j] = peak_v[j].max(v[j].abs());
        }
        let e_true = x.q - r.q;
        if t_k >= steady_from - 0.5 * h {
            for j in 0..N {
                ss_max[j] = ss_max[j].max(e_true[j].abs());
                ss_sq[j] += e_true[j] * e_true[j];
            }
            ss_n += 1;
        }
        if let Some(tr) = trace.as_mut() {
            if k % settings.trace_every == 0 {
                let mut row = Vec::with_capacity(tr.columns.len());
                row.push(t_k);
                row.extend(e_true.iter());
                row.extend((x.qd - r.qd).iter());
                row.extend(x.i.iter());
                row.extend(out.eta.iter());
                row.extend(v.iter());
                row.extend(w_grid[0].iter());
                if kind == ControllerKind::Ral {
                    row.extend(lstate.a_hat.iter());
                }
                tr.rows.push(row);
            }
        }

        // Dissipation bookkeeping at the start of the period.
        let (mut v2_prev, zz0, ww0) = if check_dissipation {
            (exact_eval(t_k, &x, &lstate, &w_grid[0]).1, x.zz, x.ww)
        } else {
            (0.0, 0.0, 0.0)
        };
        let v2_period_start = v2_prev;
        let mut period_int = 0.0;

        for j in 0..n_sub {
            let idx = k * n_sub + j;
            let t0 = idx as f64 * h;
            let t1 = (idx + 1) as f64 * h;
            let (e0, em, e1) = (exo_at(2 * j), exo_at(2 * j + 1), exo_at(2 * j + 2));
            let next = lp.rk4(&x, &e0, &em, &e1, &v, h);
            let Some(xn) = next else {
                outcome = Outcome::Diverged;
                diverged_at = Some(t0);
                reason = Some(stage_failure(plant, &x));
                break 'periods;
            };
            let zn = xn.zz.max(0.0).sqrt();
            let wn = xn.ww.max(0.0).sqrt();
            if let Some(g) = gamma {
                let d = zn - g * wn;
                if d > eps0_req {
                    eps0_req = d;
                    worst_t = t1;
                }
            }
            if wn > 0.0 {
                let ge = (zn - eps0).max(0.0) / wn;
                if ge > gamma_eff {
                    gamma_eff = ge;
                    if gamma.is_none() {
                        worst_t = t1;
                    }
                }
            }
            if check_dissipation {
                let (o, v2, id_rate, df) = exact_eval(t1, &xn, &lstate, &e1.w);
                // ∫ −2αV2 by the trapezoid rule; ∫ 2ε e^{−βt} exactly.
                period_int += -alpha * (v2_prev + v2) * h
                    + 2.0 * eps / beta * ((-beta * t0).exp() - (-beta * t1).exp());
                // Premise (3): ‖Δf‖ ≤ ρΔf.
                let s = (o.e.norm_squared() + o.ed.norm_squared()).sqrt();
                let df_ex = df - law.rho_df(s);
                diss.grid += 1;
                if df_ex > 0.0 {
                    diss.df_viol += 1;
                    diss.df_worst = diss.df_worst.max(df_ex);
                }
                // Premise (21): ‖İ_d‖ ≤ ρId, with the exact İ_d.
                let id_ex = id_rate - o.rho_id;
                if id_ex > 0.0 {
                    diss.id_viol += 1;
                    diss.id_worst = diss.id_worst.max(id_ex);
                }
                v2_prev = v2;
            }
            x = xn;
        }

        // Divergence is checked once per period: a non-finite value propagates, and a
        // run that leaves the bounds is reported at the end of the period it left them in.
        let t_end = ((k + 1) * n_sub) as f64 * h;
        if let Some(why) = divergence(&x, &exo_at(2 * n_sub), settings) {
            outcome = Outcome::Diverged;
            diverged_at = Some(t_end);
            reason = Some(why);
            break;
        }
        lstate = law.advance(&lstate, &out, ts);
        let q_new = x.q;
        qd_est = match filter_gain {
            None => x.qd,
            Some(a) => {
                let raw = (q_new - prev_q) / ts;
                qd_est + (raw - qd_est) * a
            }
        };
        prev_q = q_new;

        if check_dissipation {
            // V2 at the end of the period with the advanced estimate (RAL's ã jumps here).
            let v2_end = exact_eval(t_end, &x, &lstate, &w_grid[2 * n_sub]).1;
            let g2 = gamma.unwrap_or(0.0).powi(2);
            period_int += g2 * (x.ww - ww0) - (x.zz - zz0);
            let excess = (v2_end - v2_period_start) - period_int;
            diss.periods += 1;
            if excess > 0.0 {
                diss.violating += 1;
            }
            if diss.periods == 1 || excess > diss.worst_period.0 {
                diss.worst_period = (excess, t_k);
            }
            diss.integral += period_int;
            let cum = (v2_end - diss.v2_initial) - diss.integral;
            if diss.periods == 1 || cum > diss.worst_cum.0 {
                diss.worst_cum = (cum, t_end);
            }
        }
    }

    let zn = x.zz.max(0.0).sqrt();
    let wn = x.ww.max(0.0).sqrt();
    let completed = outcome == Outcome::Completed;
    let summary = RunSummary {
        controller: kind,
        gamma,
        ts,
        substeps: n_sub,
        horizon: settings.horizon,
        outcome,
        diverged_at,
        divergence_reason: reason,
        l2: L2Figures {
            z_norm: zn,
            w_norm: wn,
            ratio: (wn > 0.0).then(|| zn / wn),
            eps0,
            eps0_required: gamma.map(|_| eps0_req),
            gamma_eff,
            worst_t,
        },
        spec_holds: gamma.map(|_| completed && eps0_req <= eps0),
        steady_state: SteadyState {
            from: steady_from,
            max_abs_e: completed.then(|| ss_max.iter().copied().collect()),
            rms_e: completed.then(|| {
                ss_sq
                    .iter()
                    .map(|s| {
                        if ss_n > 0 {
                            (s / ss_n as f64).sqrt()
                        } else {
                            0.0
                        }
                    })
                    .collect()
            }),
            missing: diverged_at.map(|t| format!("the run diverged at t = {t} s")),
        },
        peak_voltage: peak_v.iter().copied().collect(),
        final_params: (kind == ControllerKind::Ral).then(|| lstate.a_hat.iter().copied().collect()),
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
    (summary, trace)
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

/// `‖Δf‖` for the law's model: `(M − M_n) θ̈ + (C − C_n) θ̇ + (D − D_n) + (G − G_n)` with the
/// plant's true acceleration, for RB/RBL; zero for RAL, whose model error is `ã` only
/// (the parameterisation is exact for the plant).
fn model_error<A: Arm<N, P>, const N: usize, const P: usize>(
    plant: &Plant<A, N, P>,
    law: &VoltageLaw<A, N, P>,
    x: &X<N>,
    qdd: &Vector<N>,
    ls: &LawState<P>,
) -> f64 {
    if law.kind() == ControllerKind::Ral {
        return 0.0;
    }
    let phi = plant.arm.regressor(&x.q, &x.qd, qdd, &x.qd);
    (phi * (plant.params - ls.a_hat)).norm()
}

fn trace_columns(n: usize, p: usize) -> Vec<String> {
    let mut c = vec!["t".to_string()];
    for prefix in ["e", "de", "I", "eta", "v", "w"] {
        c.extend((1..=n).map(|i| format!("{prefix}{i}")));
    }
    c.extend((1..=p).map(|i| format!("a_hat{i}")));
    c
}
