//! The dissipation monitor: the proof's inequality (30) checked along a run, per period
//! and cumulatively, and the premises (3) `‖Δf‖ ≤ ρΔf` and (21) `‖İ_d‖ ≤ ρId` on the
//! substep grid, with the exact state, the law's exact `İ_d` and the plant's true
//! acceleration (docs/method.md, "The dissipation check").

use super::Dissipation;
use super::plant::{Loop, XL};
use crate::batching::Batched;
use rled_synth::lanes::{LVec, Lane};
use rled_synth::rate::desired_current_rate_lanes;
use rled_synth::{Arm, ControllerKind, Trajectory, Vector, VoltageLaw};

/// The dissipation bookkeeping of a batch, one lane per sample, in lane arithmetic: lane
/// `l` holds exactly what a one-sample run keeps (the same IEEE operations in the same
/// order, counts as whole `f64`s), and a lane changes only while its sample runs.
#[derive(Debug, Clone, Copy)]
struct Books<T> {
    v2_initial: T,
    /// Periods checked, and those over which the inequality fails.
    periods: T,
    violating: T,
    /// The largest excess over one period, and the period's start.
    worst_period: T,
    worst_period_t: T,
    /// The largest cumulative excess, and where.
    worst_cum: T,
    worst_cum_t: T,
    /// ∫₀ᵗ (supply) so far.
    integral: T,
    /// Grid points checked; where (3) and (21) fail, and by how much at most.
    grid: T,
    df_viol: T,
    df_worst: T,
    id_viol: T,
    id_worst: T,
    /// V2 at the last grid point and at the period's start, the period's supply integral,
    /// ∫‖z‖² and ∫‖w‖² at its start.
    v2_prev: T,
    v2_start: T,
    period_int: T,
    zz0: T,
    ww0: T,
}

/// The dissipation monitor of a batch.
pub(super) struct Monitor<T> {
    books: Books<T>,
    /// `α`, `ε` and `β` of (30) ([`rled_synth::Gains::alpha`] and its neighbours).
    alpha: f64,
    eps: f64,
    beta: f64,
    /// `γ²`.
    g2: f64,
    /// RAL's estimate jumps at a period's end, so its `V2` there is evaluated anew; the
    /// other laws' `V2` at the end is the last substep's (the same time, state and law).
    jumps: bool,
}

impl<T: Lane> Monitor<T> {
    /// The monitor at `t = 0`, with `V2(0)` of every lane.
    pub(super) fn new<A: Batched<N, P>, const N: usize, const P: usize>(
        lp: &Loop<'_, A, T, N, P>,
        law: &VoltageLaw<A, N, P>,
        traj: &dyn Trajectory<N>,
        x: &XL<T, N>,
        a_hat: &LVec<T, P>,
    ) -> Monitor<T> {
        let v2 = Check::at(lp, law, traj, 0.0, x, a_hat).storage();
        let gains = law.gains();
        let zero = T::splat(0.0);
        Monitor {
            books: Books {
                v2_initial: v2,
                periods: zero,
                violating: zero,
                worst_period: zero,
                worst_period_t: zero,
                worst_cum: zero,
                worst_cum_t: zero,
                integral: zero,
                grid: zero,
                df_viol: zero,
                df_worst: zero,
                id_viol: zero,
                id_worst: zero,
                v2_prev: v2,
                v2_start: zero,
                period_int: zero,
                zz0: zero,
                ww0: zero,
            },
            alpha: gains.alpha(),
            eps: gains.eps(),
            beta: gains.beta(),
            g2: law.gamma().unwrap_or(0.0).powi(2),
            jumps: law.kind() == ControllerKind::Ral,
        }
    }

    /// At the start of a period, with the quadratures `zz`, `ww` (V2 here is the last
    /// period's V2 at its end: same time, state and estimate). A stopped lane's values
    /// here are never read again.
    #[inline(always)]
    pub(super) fn period_start(&mut self, zz: T, ww: T) {
        let b = &mut self.books;
        (b.zz0, b.ww0) = (zz, ww);
        b.v2_start = b.v2_prev;
        b.period_int = T::splat(0.0);
    }

    /// After the substep `[t0, t1]` (step `h`) to the state `x` under the disturbance `w`
    /// at `t1`, for the lanes `alive`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn substep<A: Batched<N, P>, const N: usize, const P: usize>(
        &mut self,
        lp: &Loop<'_, A, T, N, P>,
        law: &VoltageLaw<A, N, P>,
        traj: &dyn Trajectory<N>,
        (t0, t1, h): (f64, f64, f64),
        x: &XL<T, N>,
        a_hat: &LVec<T, P>,
        w: &LVec<T, N>,
        alive: T::Mask,
    ) {
        let ex = Check::at(lp, law, traj, t1, x, a_hat).exact(w);
        let (alpha, eps, beta) = (self.alpha, self.eps, self.beta);
        // ∫ 2ε e^{−βt} over the substep, exactly.
        let decay = 2.0 * eps / beta * (libm::exp(-beta * t0) - libm::exp(-beta * t1));
        let (zero, one) = (T::splat(0.0), T::splat(1.0));
        let b = &mut self.books;
        // ∫ −2αV2 by the trapezoid rule.
        let int = b.period_int + ((b.v2_prev + ex.v2) * -alpha * h + decay);
        b.period_int = T::select(alive, int, b.period_int);
        b.grid = T::select(alive, b.grid + one, b.grid);
        // Premise (3): ‖Δf‖ ≤ ρΔf.
        let df_ex = ex.model_error - ex.rho_df;
        let df = alive & df_ex.gt(zero);
        b.df_viol = T::select(df, b.df_viol + one, b.df_viol);
        b.df_worst = T::select(df, b.df_worst.max(df_ex), b.df_worst);
        // Premise (21): ‖İ_d‖ ≤ ρId, with the exact İ_d.
        let id_ex = ex.i_d_rate - ex.rho_id;
        let id = alive & id_ex.gt(zero);
        b.id_viol = T::select(id, b.id_viol + one, b.id_viol);
        b.id_worst = T::select(id, b.id_worst.max(id_ex), b.id_worst);
        b.v2_prev = T::select(alive, ex.v2, b.v2_prev);
    }

    /// At the end of the period `[t_k, t_end]` with the state `x` and the advanced
    /// estimate `a_hat` (RAL's ã jumps here), for the lanes `alive` (some).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn period_end<A: Batched<N, P>, const N: usize, const P: usize>(
        &mut self,
        lp: &Loop<'_, A, T, N, P>,
        law: &VoltageLaw<A, N, P>,
        traj: &dyn Trajectory<N>,
        (t_k, t_end): (f64, f64),
        x: &XL<T, N>,
        a_hat: &LVec<T, P>,
        alive: T::Mask,
    ) {
        let b = &mut self.books;
        let v2_end = if self.jumps {
            Check::at(lp, law, traj, t_end, x, a_hat).storage()
        } else {
            b.v2_prev
        };
        let (zero, one) = (T::splat(0.0), T::splat(1.0));
        b.v2_prev = T::select(alive, v2_end, b.v2_prev);
        let int = b.period_int + ((x.ww - b.ww0) * self.g2 - (x.zz - b.zz0));
        b.period_int = T::select(alive, int, b.period_int);
        let excess = (v2_end - b.v2_start) - int;
        let periods = b.periods + one;
        b.periods = T::select(alive, periods, b.periods);
        b.violating = T::select(alive & excess.gt(zero), b.violating + one, b.violating);
        let first = periods.eq(one);
        let worse = alive & (first | excess.gt(b.worst_period));
        b.worst_period = T::select(worse, excess, b.worst_period);
        b.worst_period_t = T::select(worse, T::splat(t_k), b.worst_period_t);
        let integral = b.integral + int;
        b.integral = T::select(alive, integral, b.integral);
        let cum = (v2_end - b.v2_initial) - integral;
        let worse = alive & (first | cum.gt(b.worst_cum));
        b.worst_cum = T::select(worse, cum, b.worst_cum);
        b.worst_cum_t = T::select(worse, T::splat(t_end), b.worst_cum_t);
    }

    /// Lane `l`'s figures.
    pub(super) fn summary(&self, l: usize) -> Dissipation {
        let b = &self.books;
        Dissipation {
            v2_initial: b.v2_initial.lane(l),
            periods: b.periods.lane(l) as usize,
            violating_periods: b.violating.lane(l) as usize,
            worst_period_excess: b.worst_period.lane(l),
            worst_period_t: b.worst_period_t.lane(l),
            worst_cumulative_excess: b.worst_cum.lane(l),
            worst_cumulative_t: b.worst_cum_t.lane(l),
            df_violated_fraction: ratio_of(b.df_viol.lane(l), b.grid.lane(l)),
            df_worst_excess: b.df_worst.lane(l),
            id_violated_fraction: ratio_of(b.id_viol.lane(l), b.grid.lane(l)),
            id_worst_excess: b.id_worst.lane(l),
        }
    }
}

/// `a / b` of two counts, 0 when nothing was counted.
fn ratio_of(a: f64, b: f64) -> f64 {
    if b == 0.0 { 0.0 } else { a / b }
}

/// The dissipation check's evaluations at one time, for the lanes of a batch: out of
/// line, and compiled for the batch's instruction set by dispatching themselves
/// ([`rled_synth::lanes::dispatch`]: the closed forms' batch loops are dispatched, and
/// the law, its exact rate and the storage function inlined into every one of them would
/// multiply the compile time by the number of loops). One lane and the chains (whose loop is
/// baseline code, `Batching::loop_dispatch`) run the body directly.
pub(super) struct Check<'a, A, T, const N: usize, const P: usize> {
    lp: &'a Loop<'a, A, T, N, P>,
    law: &'a VoltageLaw<A, N, P>,
    traj: &'a dyn Trajectory<N>,
    t: f64,
    x: &'a XL<T, N>,
    a_hat: &'a LVec<T, P>,
}

impl<'a, A: Batched<N, P>, T: Lane, const N: usize, const P: usize> Check<'a, A, T, N, P> {
    /// The evaluations at time `t`, state `x` and estimate `a_hat`.
    fn at(
        lp: &'a Loop<'a, A, T, N, P>,
        law: &'a VoltageLaw<A, N, P>,
        traj: &'a dyn Trajectory<N>,
        t: f64,
        x: &'a XL<T, N>,
        a_hat: &'a LVec<T, P>,
    ) -> Self {
        Self {
            lp,
            law,
            traj,
            t,
            x,
            a_hat,
        }
    }

    /// The storage function `V2` of the proof, per lane, with the exact state.
    #[inline(never)]
    fn storage(self) -> T {
        if T::WIDTH == 1 || !A::BATCHING.loop_dispatch {
            return self.storage_body();
        }
        rled_synth::lanes::dispatch_lanes::<T, _>(Storage(self))
    }

    /// At a substep, under the disturbance `w`: `V2`, the law's exact `İ_d` (RAL's `â`
    /// update included) and `‖Δf‖` at the plant's true acceleration.
    #[inline(never)]
    fn exact(self, w: &LVec<T, N>) -> Exact<T> {
        if T::WIDTH == 1 || !A::BATCHING.loop_dispatch {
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
        let tau = lp.joint_torque(x, w);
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

impl<A: Batched<N, P>, T: Lane, const N: usize, const P: usize> pulp::WithSimd
    for Storage<'_, A, T, N, P>
{
    type Output = T;
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> T {
        self.0.storage_body()
    }
}

struct ExactAt<'a, A, T, const N: usize, const P: usize>(Check<'a, A, T, N, P>, &'a LVec<T, N>);

impl<A: Batched<N, P>, T: Lane, const N: usize, const P: usize> pulp::WithSimd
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
