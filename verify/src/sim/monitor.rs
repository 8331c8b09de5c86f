//! The dissipation monitor: the proof's inequality (30) checked along a run, per period
//! and cumulatively, and the premises (3) `‖Δf‖ ≤ ρΔf` and (21) `‖İ_d‖ ≤ ρId` on the
//! substep grid, with the exact state, the law's exact `İ_d` and the plant's true
//! acceleration (docs/method.md, "The dissipation check").

use super::Dissipation;
use super::plant::{Loop, XL};
use crate::batching::Batched;
use rled_synth::lanes::{LVec, Lane, LaneMask};
use rled_synth::rate::desired_current_rate_lanes;
use rled_synth::{Arm, ControllerKind, Trajectory, Vector, VoltageLaw};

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

/// One sample's dissipation bookkeeping, in scalar code from values the lanes computed,
/// exactly as a one-sample run keeps it.
#[derive(Debug, Default)]
struct Book {
    acc: DissipationAcc,
    /// V2 at the last grid point and at the period's start, the period's supply integral,
    /// ∫‖z‖² and ∫‖w‖² at its start.
    v2_prev: f64,
    v2_start: f64,
    period_int: f64,
    zz0: f64,
    ww0: f64,
}

/// The dissipation monitor of a batch: one [`Book`] per lane.
pub(super) struct Monitor {
    books: Vec<Book>,
    /// `α`, `ε` and `β` of (30) ([`rled_synth::Gains::alpha`] and its neighbours).
    alpha: f64,
    eps: f64,
    beta: f64,
    /// `γ²`.
    g2: f64,
}

impl Monitor {
    /// The monitor at `t = 0`, with `V2(0)` of every lane.
    pub(super) fn new<A: Batched<N, P>, T: Lane, const N: usize, const P: usize>(
        lp: &Loop<'_, A, T, N, P>,
        law: &VoltageLaw<A, N, P>,
        traj: &dyn Trajectory<N>,
        x: &XL<T, N>,
        a_hat: &LVec<T, P>,
    ) -> Monitor {
        let v2 = Check::at(lp, law, traj, 0.0, x, a_hat).storage();
        let gains = law.gains();
        Monitor {
            books: (0..T::WIDTH)
                .map(|l| Book {
                    acc: DissipationAcc {
                        v2_initial: v2.lane(l),
                        ..DissipationAcc::default()
                    },
                    v2_prev: v2.lane(l),
                    ..Book::default()
                })
                .collect(),
            alpha: gains.alpha(),
            eps: gains.eps(),
            beta: gains.beta(),
            g2: law.gamma().unwrap_or(0.0).powi(2),
        }
    }

    /// At the start of a period, lane `l` with the quadratures `zz`, `ww` (V2 here is the
    /// last period's V2 at its end: same time, state and estimate).
    pub(super) fn period_start(&mut self, l: usize, zz: f64, ww: f64) {
        let b = &mut self.books[l];
        (b.zz0, b.ww0) = (zz, ww);
        b.v2_start = b.v2_prev;
        b.period_int = 0.0;
    }

    /// After the substep `[t0, t1]` (step `h`) to the state `x` under the disturbance `w`
    /// at `t1`, for the lanes `alive`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn substep<A: Batched<N, P>, T: Lane, const N: usize, const P: usize>(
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
        for (l, s) in self.books.iter_mut().enumerate() {
            if !alive.test(l) {
                continue;
            }
            let v2 = ex.v2.lane(l);
            // ∫ −2αV2 by the trapezoid rule.
            s.period_int += -alpha * (s.v2_prev + v2) * h + decay;
            // Premise (3): ‖Δf‖ ≤ ρΔf.
            let df_ex = ex.model_error.lane(l) - ex.rho_df.lane(l);
            s.acc.grid += 1;
            if df_ex > 0.0 {
                s.acc.df_viol += 1;
                s.acc.df_worst = s.acc.df_worst.max(df_ex);
            }
            // Premise (21): ‖İ_d‖ ≤ ρId, with the exact İ_d.
            let id_ex = ex.i_d_rate.lane(l) - ex.rho_id.lane(l);
            if id_ex > 0.0 {
                s.acc.id_viol += 1;
                s.acc.id_worst = s.acc.id_worst.max(id_ex);
            }
            s.v2_prev = v2;
        }
    }

    /// At the end of the period `[t_k, t_end]` with the state `x` and the advanced
    /// estimate `a_hat` (RAL's ã jumps here), for the lanes `alive` (some).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn period_end<A: Batched<N, P>, T: Lane, const N: usize, const P: usize>(
        &mut self,
        lp: &Loop<'_, A, T, N, P>,
        law: &VoltageLaw<A, N, P>,
        traj: &dyn Trajectory<N>,
        (t_k, t_end): (f64, f64),
        x: &XL<T, N>,
        a_hat: &LVec<T, P>,
        alive: T::Mask,
    ) {
        let v2_ends = Check::at(lp, law, traj, t_end, x, a_hat).storage();
        for (l, s) in self.books.iter_mut().enumerate() {
            if !alive.test(l) {
                continue;
            }
            let xl = x.lane(l);
            let v2_end = v2_ends.lane(l);
            s.v2_prev = v2_end;
            s.period_int += self.g2 * (xl.ww - s.ww0) - (xl.zz - s.zz0);
            let excess = (v2_end - s.v2_start) - s.period_int;
            let diss = &mut s.acc;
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

    /// Lane `l`'s figures.
    pub(super) fn summary(&self, l: usize) -> Dissipation {
        let diss = &self.books[l].acc;
        Dissipation {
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
        }
    }
}

fn ratio_of(a: usize, b: usize) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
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
