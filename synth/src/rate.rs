//! The exact time derivative `İ_d` of the desired current along the plant's motion
//! ((20) for RB/RBL, (44) for RAL), which the bounding function `ρId` of (21)–(22) must
//! dominate. The laws never compute it (that is the point of `ρId`); `rled-bounds` needs it
//! to fit and validate the ξ coefficients.
//!
//! Both laws share one form. With `θ̇r = θ̇d − α1 e` and `θ̈r = θ̈d − α1 ė`,
//!
//! ```text
//! I_d = K_N⁻¹ { Φ(θ, θ̇, φ, ψ) a + u1' }
//! RB/RBL: φ = θ̈r − α2 y, ψ = θ̇r, a = a_n,  u1' = −k_e e − k_y y − R
//! RAL:    φ = θ̈r,        ψ = θ̇r, a = â,    u1' = −k_e e − k_y y − α2 λmax y − R
//! R = y ρΔf² / (‖y‖ ρΔf + ε1 e^{−β1 t})
//! ```
//!
//! (for RB/RBL, `Φ(θ, θ̇, θ̈r − α2 y, θ̇r) a_n = M_n θ̈d + C_n θ̇d + D_n + G_n − α1 M_n ė
//! − α1 C_n e − α2 M_n y` by Property 3). Hence, with `ë = θ̈ − θ̈d`, `ẏ = ë + α1 ė`,
//!
//! ```text
//! İ_d = K_N⁻¹ { Φ̇ a + Φ ȧ + u̇1' },   ȧ = 0 (RB/RBL),   ȧ = Proj(â, −Γ Φᵀ y) (RAL)
//! Ṙ = ẏ g + y ġ,   g = ρ² / (‖y‖ρ + ε),   ε = ε1 e^{−β1 t},   ε̇ = −β1 ε
//! ġ = (2ρρ̇ (‖y‖ρ + ε) − ρ² ((yᵀẏ/‖y‖) ρ + ‖y‖ ρ̇ + ε̇)) / (‖y‖ρ + ε)²
//! ρ̇ = (2ζ2 s + ζ1) ṡ,   s = ‖ē‖,   ṡ = (eᵀė + ėᵀë) / s
//! ```
//!
//! `Φ̇` is [`Arm::regressor_rate`] with `φ̇ = θd⁽³⁾ − α1 ë (− α2 ẏ)` and `ψ̇ = θ̈d − α1 ė`.
//! `Proj` is the continuous-time projection of (42) as docs/equations.md (correction 4) reads it:
//! component `i` is `−σᵢ(Φᵀy)ᵢ` except 0 when `âᵢ ≥ a_i,max` and it is positive, or
//! `âᵢ ≤ a_i,min` and it is negative. Where `‖y‖ = 0` or `s = 0` the norms are not
//! differentiable; there the one-sided terms `yᵀẏ/‖y‖` and `ṡ` are taken as 0 (a set of
//! measure zero; `Ṙ = ẏ ρ²/ε` at `y = 0` either way).
//!
//! The acceleration `θ̈` is an input: the plant's, e.g. from the true-parameter forward
//! dynamics at the state and current (what `rled-bounds` uses).

use crate::arm::{Arm, Params, Vector};
use crate::lanes::{LVec, Lane};
use crate::law::{ControllerKind, LaneLawOutput, LawOutput, LawState, Measurement, VoltageLaw};
use crate::trajectory::Reference;

/// The law's output at a state together with the exact `İ_d` there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesiredCurrentRate<const N: usize, const P: usize> {
    /// What [`VoltageLaw::step`] returns at this state (`i_d`, `e`, `ė`, `y`, `η`, …).
    pub out: LawOutput<N, P>,
    /// `İ_d`, A/s.
    pub i_d_rate: Vector<N>,
    /// The projected estimate rate `dâ/dt = Proj(â, −Γ Φᵀ y)` (zero for RB and RBL).
    pub a_hat_rate: Params<P>,
}

/// The continuous-time projection operator of (42) (docs/equations.md, correction 4).
pub fn project<const P: usize>(
    a_hat: &Params<P>,
    direction: &Params<P>,
    a_min: &Params<P>,
    a_max: &Params<P>,
) -> Params<P> {
    let d = project_lanes::<f64, P>(
        &LVec(a_hat.data.0[0]),
        &LVec(direction.data.0[0]),
        a_min,
        a_max,
    );
    Params::<P>::from_column_slice(&d.0)
}

/// [`desired_current_rate`] for `T::WIDTH` samples at once.
#[derive(Debug, Clone, Copy)]
pub struct LaneCurrentRate<T, const N: usize, const P: usize> {
    /// What [`VoltageLaw::step_lanes`] returns at these states.
    pub out: LaneLawOutput<T, N, P>,
    /// `İ_d`, A/s.
    pub i_d_rate: LVec<T, N>,
    /// `dâ/dt = Proj(â, −Γ Φᵀ y)` (zero for RB and RBL).
    pub a_hat_rate: LVec<T, P>,
}

/// `İ_d` at time `t` for the exact state `meas` (with `meas.current` the plant's current),
/// the reference `r` (its `qddd` is used), the controller state `state` and the plant's
/// acceleration `qdd`: [`desired_current_rate_lanes`] with one lane.
pub fn desired_current_rate<A: Arm<N, P>, const N: usize, const P: usize>(
    law: &VoltageLaw<A, N, P>,
    t: f64,
    meas: &Measurement<N>,
    r: &Reference<N>,
    state: &LawState<P>,
    qdd: &Vector<N>,
) -> DesiredCurrentRate<N, P> {
    let rate = desired_current_rate_lanes::<f64, A, N, P>(
        law,
        t,
        &LVec::splat(&meas.q),
        &LVec::splat(&meas.qd),
        &LVec::splat(&meas.current),
        r,
        &LVec::splat(&state.a_hat),
        &LVec::splat(qdd),
    );
    DesiredCurrentRate {
        out: rate.out.lane(0),
        i_d_rate: rate.i_d_rate.lane(0),
        a_hat_rate: rate.a_hat_rate.lane(0),
    }
}

/// `İ_d` for `T::WIDTH` samples at once (state, estimate and acceleration per lane; the
/// time and the reference shared): lane `i` is bit for bit the one-lane call on lane `i`'s
/// inputs, whatever the width. Written with lane operations in the order of the nalgebra
/// formulation it replaced (dots by [`LVec::dot_na`], products as
/// [`Arm::regressor_rate_products_lanes`] and [`Arm::regressor_products_lanes`] say),
/// which the tests keep as the reference. Where `‖y‖ = 0` or `s = 0` the one-sided terms
/// are 0 by a select (the unselected quotient may be NaN; nothing traps).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn desired_current_rate_lanes<T: Lane, A: Arm<N, P>, const N: usize, const P: usize>(
    law: &VoltageLaw<A, N, P>,
    t: f64,
    q: &LVec<T, N>,
    qd: &LVec<T, N>,
    current: &LVec<T, N>,
    r: &Reference<N>,
    a_hat: &LVec<T, P>,
    qdd: &LVec<T, N>,
) -> LaneCurrentRate<T, N, P> {
    let g = &law.gains;
    let a1 = g.alpha1;
    // The shared scalars first (a call amid the lane arithmetic would spill it).
    let eps = g.eps1 * libm::exp(-g.beta1 * t);
    let eps_rate = -g.beta1 * eps;
    let out = law.step_lanes(t, q, qd, current, r, a_hat);
    let (e, ed, y) = (&out.e, &out.ed, &out.y);
    let zero = T::splat(0.0);
    let mut edd = LVec::<T, N>::zeros();
    let mut yd = LVec::<T, N>::zeros();
    for j in 0..N {
        edd[j] = qdd[j] - r.qdd[j];
        yd[j] = edd[j] + ed[j] * a1;
    }

    // ρΔf and its rate (ρΔf is the law's: the same `s`, the same polynomial).
    let s = (e.norm_squared_na() + ed.norm_squared_na()).sqrt();
    let s_rate = T::select(s.gt(zero), (e.dot_na(ed) + ed.dot_na(&edd)) / s, zero);
    let rho = out.rho_df;
    let rho_rate = g.rho_df_rate(s, s_rate);

    // The robust term R = y g and its rate.
    let y_norm = y.norm_na();
    let y_norm_rate = T::select(y_norm.gt(zero), y.dot_na(&yd) / y_norm, zero);
    let den = y_norm * rho + eps;
    let gain = rho * rho / den;
    let gain_rate = (rho * 2.0 * rho_rate * den
        - rho * rho * (y_norm_rate * rho + y_norm * rho_rate + eps_rate))
        / (den * den);

    // φ, ψ and their rates; the parameters the law uses; u̇1'.
    let mut psi = LVec::<T, N>::zeros();
    let mut psi_rate = LVec::<T, N>::zeros();
    let mut phi = LVec::<T, N>::zeros();
    let mut phi_rate = LVec::<T, N>::zeros();
    let mut u1_rate = LVec::<T, N>::zeros();
    for j in 0..N {
        let robust_rate = yd[j] * gain + y[j] * gain_rate;
        psi[j] = T::splat(r.qd[j]) - e[j] * a1;
        psi_rate[j] = T::splat(r.qdd[j]) - ed[j] * a1;
        phi[j] = psi_rate[j];
        phi_rate[j] = T::splat(r.qddd[j]) - edd[j] * a1;
        u1_rate[j] = -(ed[j] * law.k_e) - yd[j] * law.k_y - robust_rate;
    }
    let (a, a_hat_rate) = match law.kind {
        ControllerKind::Rb | ControllerKind::Rbl => {
            for j in 0..N {
                phi[j] -= y[j] * g.alpha2;
                phi_rate[j] -= yd[j] * g.alpha2;
            }
            (LVec::splat(&law.nominal), LVec::<T, P>::zeros())
        }
        ControllerKind::Ral => {
            let damp = g.alpha2 * g.lambda_max;
            for j in 0..N {
                u1_rate[j] -= yd[j] * damp;
            }
            (
                *a_hat,
                project_lanes(a_hat, &out.a_hat_rate, &law.param_min, &law.param_max),
            )
        }
    };
    let mut torque_rate = law
        .arm
        .regressor_rate_products_lanes(q, qd, qdd, &phi, &phi_rate, &psi, &psi_rate, &a);
    for j in 0..N {
        torque_rate[j] += u1_rate[j];
    }
    if law.kind == ControllerKind::Ral {
        let (pa, _) = law
            .arm
            .regressor_products_lanes(q, qd, &phi, &psi, &a_hat_rate, y);
        for j in 0..N {
            torque_rate[j] += pa[j];
        }
    }
    let mut i_d_rate = torque_rate;
    for j in 0..N {
        i_d_rate[j] = torque_rate[j] / law.motors.torque_constant[j];
    }
    LaneCurrentRate {
        out,
        i_d_rate,
        a_hat_rate,
    }
}

/// [`project`] for `T::WIDTH` estimates at once (the one home of the continuous-time
/// projection: zero the components that would leave the box `[a_min, a_max]`).
#[inline(always)]
pub fn project_lanes<T: Lane, const P: usize>(
    a_hat: &LVec<T, P>,
    direction: &LVec<T, P>,
    a_min: &Params<P>,
    a_max: &Params<P>,
) -> LVec<T, P> {
    let zero = T::splat(0.0);
    let mut out = *direction;
    for i in 0..P {
        let d = direction[i];
        let stop = (T::splat(a_max[i]).le(a_hat[i]) & d.gt(zero))
            | (a_hat[i].le(T::splat(a_min[i])) & zero.gt(d));
        out[i] = T::select(stop, zero, d);
    }
    out
}

/// The rate in nalgebra's operations, for the tests: an independent formulation the
/// lane code must reproduce bit for bit.
#[cfg(test)]
pub(crate) mod reference {
    use super::*;

    /// `İ_d` in nalgebra's vector operations.
    pub(crate) fn desired_current_rate<A: Arm<N, P>, const N: usize, const P: usize>(
        law: &VoltageLaw<A, N, P>,
        t: f64,
        meas: &Measurement<N>,
        r: &Reference<N>,
        state: &LawState<P>,
        qdd: &Vector<N>,
    ) -> DesiredCurrentRate<N, P> {
        let out = law.step(t, meas, r, state);
        let g = &law.gains;
        let a1 = g.alpha1;
        let (e, ed, y) = (out.e, out.ed, out.y);
        let edd = qdd - r.qdd;
        let yd = edd + ed * a1;

        // ρΔf and its rate.
        let s = (e.norm_squared() + ed.norm_squared()).sqrt();
        let s_rate = if s > 0.0 {
            (e.dot(&ed) + ed.dot(&edd)) / s
        } else {
            0.0
        };
        let rho = g.rho_df(s);
        let rho_rate = g.rho_df_rate(s, s_rate);

        // The robust term R = y g and its rate.
        let eps = g.eps1 * libm::exp(-g.beta1 * t);
        let eps_rate = -g.beta1 * eps;
        let y_norm = y.norm();
        let y_norm_rate = if y_norm > 0.0 {
            y.dot(&yd) / y_norm
        } else {
            0.0
        };
        let den = y_norm * rho + eps;
        let gain = rho * rho / den;
        let gain_rate = (2.0 * rho * rho_rate * den
            - rho * rho * (y_norm_rate * rho + y_norm * rho_rate + eps_rate))
            / (den * den);
        let robust_rate = yd * gain + y * gain_rate;

        // φ, ψ and their rates; the parameters the law uses; u̇1'.
        let psi = r.qd - e * a1;
        let psi_rate = r.qdd - ed * a1;
        let mut phi = r.qdd - ed * a1;
        let mut phi_rate = r.qddd - edd * a1;
        let mut u1_rate = -(ed * law.k_e) - yd * law.k_y - robust_rate;
        let (a, a_hat_rate) = match law.kind {
            ControllerKind::Rb | ControllerKind::Rbl => {
                phi -= y * g.alpha2;
                phi_rate -= yd * g.alpha2;
                (law.nominal, Params::<P>::zeros())
            }
            ControllerKind::Ral => {
                u1_rate -= yd * (g.alpha2 * g.lambda_max);
                let rate = project(
                    &state.a_hat,
                    &out.a_hat_rate,
                    &law.param_min,
                    &law.param_max,
                );
                (state.a_hat, rate)
            }
        };
        let phi_dot = law
            .arm
            .regressor_rate(&meas.q, &meas.qd, qdd, &phi, &phi_rate, &psi, &psi_rate);
        let mut torque_rate = phi_dot * a + u1_rate;
        if law.kind == ControllerKind::Ral {
            torque_rate += law.arm.regressor(&meas.q, &meas.qd, &phi, &psi) * a_hat_rate;
        }
        DesiredCurrentRate {
            out,
            i_d_rate: torque_rate.component_div(&law.motors.torque_constant),
            a_hat_rate,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::Regressor;
    use crate::trajectory::Trajectory;
    use crate::{Gains, TwoLinkHorizontal, paper};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The two-link arm with the trait's default (central-difference) rates, to check the
    /// analytic overrides against.
    #[derive(Debug, Clone, Copy)]
    struct Fd;
    impl Arm<2, 5> for Fd {
        fn mass_matrix(&self, a: &Params<5>, q: &Vector<2>) -> crate::Matrix<2> {
            TwoLinkHorizontal.mass_matrix(a, q)
        }
        fn coriolis_matrix(
            &self,
            a: &Params<5>,
            q: &Vector<2>,
            qd: &Vector<2>,
        ) -> crate::Matrix<2> {
            TwoLinkHorizontal.coriolis_matrix(a, q, qd)
        }
        fn friction(&self, a: &Params<5>, qd: &Vector<2>) -> Vector<2> {
            TwoLinkHorizontal.friction(a, qd)
        }
        fn gravity_torque(&self, a: &Params<5>, q: &Vector<2>) -> Vector<2> {
            TwoLinkHorizontal.gravity_torque(a, q)
        }
        fn regressor(
            &self,
            q: &Vector<2>,
            qd: &Vector<2>,
            p: &Vector<2>,
            s: &Vector<2>,
        ) -> Regressor<2, 5> {
            TwoLinkHorizontal.regressor(q, qd, p, s)
        }
        fn param_names(&self) -> [&'static str; 5] {
            TwoLinkHorizontal.param_names()
        }
    }

    fn v2(rng: &mut ChaCha8Rng, r: f64) -> Vector<2> {
        Vector::<2>::new(rng.random_range(-r..r), rng.random_range(-r..r))
    }

    #[test]
    fn analytic_regressor_rate_matches_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..200 {
            let (q, qd, qdd) = (v2(&mut rng, 3.0), v2(&mut rng, 3.0), v2(&mut rng, 10.0));
            let (p, pr, s, sr) = (
                v2(&mut rng, 5.0),
                v2(&mut rng, 5.0),
                v2(&mut rng, 5.0),
                v2(&mut rng, 5.0),
            );
            let exact = TwoLinkHorizontal.regressor_rate(&q, &qd, &qdd, &p, &pr, &s, &sr);
            // Default: columns from the central-difference M, C, D, G rates.
            let via_terms = Fd.regressor_rate(&q, &qd, &qdd, &p, &pr, &s, &sr);
            // Direct central difference of Φ along the motion.
            let h = 1e-6;
            let at = |k: f64| {
                TwoLinkHorizontal.regressor(
                    &(q + qd * k),
                    &(qd + qdd * k),
                    &(p + pr * k),
                    &(s + sr * k),
                )
            };
            let fd = (at(h) - at(-h)) / (2.0 * h);
            let scale = 1.0 + exact.amax();
            assert!(
                (exact - via_terms).amax() < 1e-6 * scale,
                "{exact} vs {via_terms}"
            );
            assert!((exact - fd).amax() < 1e-6 * scale, "{exact} vs {fd}");
            // And the matrix rates themselves.
            let a = paper::params_at_payload(0.25);
            assert!(
                (TwoLinkHorizontal.mass_matrix_rate(&a, &q, &qd)
                    - Fd.mass_matrix_rate(&a, &q, &qd))
                .amax()
                    < 1e-8
            );
            assert!(
                (TwoLinkHorizontal.coriolis_matrix_rate(&a, &q, &qd, &qdd)
                    - Fd.coriolis_matrix_rate(&a, &q, &qd, &qdd))
                .amax()
                    < 1e-7
            );
            // Property 2 with the exact Ṁ: Ṁ − 2C is skew-symmetric.
            let n = TwoLinkHorizontal.mass_matrix_rate(&a, &q, &qd)
                - TwoLinkHorizontal.coriolis_matrix(&a, &q, &qd) * 2.0;
            assert!((n + n.transpose()).amax() < 1e-14);
        }
    }

    fn law(kind: ControllerKind) -> VoltageLaw<TwoLinkHorizontal, 2, 5> {
        VoltageLaw::new(
            kind,
            TwoLinkHorizontal,
            paper::motors(),
            paper::params_at_payload(0.0),
            Gains::default(),
        )
        .unwrap()
    }

    /// İ_d against a central difference of the law's own `I_d` along a path with the same
    /// first derivatives: θ(t0+h) = θ + hθ̇ + h²θ̈/2, θ̇(t0+h) = θ̇ + hθ̈, â(t0+h) = â + hȧ.
    #[test]
    fn exact_rate_matches_central_difference_at_random_states() {
        let traj = paper::trajectory();
        let a_true = paper::params_at_payload(0.25);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for kind in ControllerKind::ALL {
            let law = law(kind);
            let (lo, hi) = law.param_box();
            let (lo, hi) = (*lo, *hi);
            for _ in 0..300 {
                let t = rng.random_range(0.0..2.5);
                let r = traj.reference(t);
                let q = r.q + v2(&mut rng, 0.5);
                let qd = r.qd + v2(&mut rng, 0.5);
                let current = v2(&mut rng, 3.0);
                // Interior estimate so that the projection is inactive along the path.
                let a_hat = Params::<5>::from_fn(|i, _| {
                    lo[i] + (hi[i] - lo[i]) * rng.random_range(0.1..0.9)
                });
                let state = LawState { a_hat };
                let meas = Measurement { q, qd, current };
                let tau = paper::motors().torque(&current);
                let qdd = TwoLinkHorizontal
                    .forward_dynamics(&a_true, &q, &qd, &tau)
                    .unwrap();
                let exact = desired_current_rate(&law, t, &meas, &r, &state, &qdd);
                let h = 1e-6;
                let at = |k: f64| {
                    let m = Measurement {
                        q: q + qd * k + qdd * (0.5 * k * k),
                        qd: qd + qdd * k,
                        current,
                    };
                    let st = LawState {
                        a_hat: a_hat + exact.a_hat_rate * k,
                    };
                    law.step(t + k, &m, &traj.reference(t + k), &st).i_d
                };
                let fd = (at(h) - at(-h)) / (2.0 * h);
                let err = (exact.i_d_rate - fd).norm();
                assert!(
                    err < 1e-5 * (1.0 + fd.norm()),
                    "{kind}: exact {} vs fd {} (err {err})",
                    exact.i_d_rate,
                    fd
                );
            }
        }
    }

    /// On the boundary of the box, the projected rate matches a forward difference of the
    /// simulator's own update (Euler step + clamp, `VoltageLaw::advance`).
    #[test]
    fn projection_on_the_boundary_matches_the_clamped_update() {
        let traj = paper::trajectory();
        let law = law(ControllerKind::Ral);
        let (lo, hi) = (*law.param_box().0, *law.param_box().1);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut clamped = 0;
        for _ in 0..300 {
            let t = rng.random_range(0.0..2.5);
            let r = traj.reference(t);
            let meas = Measurement {
                q: r.q + v2(&mut rng, 0.5),
                qd: r.qd + v2(&mut rng, 0.5),
                current: v2(&mut rng, 3.0),
            };
            let a_hat =
                Params::<5>::from_fn(|i, _| if rng.random_bool(0.5) { lo[i] } else { hi[i] });
            let state = LawState { a_hat };
            let out = law.step(t, &meas, &r, &state);
            let proj = project(&a_hat, &out.a_hat_rate, &lo, &hi);
            let h = 1e-3;
            let next = law.advance(&state, &out, h);
            let fd = (next.a_hat - a_hat) / h;
            assert!((proj - fd).amax() < 1e-12 * (1.0 + proj.amax()));
            clamped += (0..5)
                .filter(|&i| proj[i] == 0.0 && out.a_hat_rate[i] != 0.0)
                .count();
        }
        assert!(
            clamped > 100,
            "the test must exercise the projection ({clamped})"
        );
    }
}
