//! The plant between two samples: the integrator state of every lane (the plant and the
//! two L2 quadratures), the right-hand side `(θ̇, θ̈, İ, ‖z‖², ‖w‖²)` and one RK4 step
//! with the weights of [`crate::l2::rk4_combine`].

use super::Plant;
use crate::l2::rk4_combine;
use rled_synth::friction::coulomb_torque;
use rled_synth::lanes::{LVec, Lane};
use rled_synth::{Arm, Coulomb, Gains, Vector};

/// Integrator state of one sample: the plant plus the two L2 quadratures.
#[derive(Debug, Clone, Copy)]
pub(super) struct X<const N: usize> {
    pub(super) q: Vector<N>,
    pub(super) qd: Vector<N>,
    pub(super) i: Vector<N>,
    pub(super) zz: f64,
    pub(super) ww: f64,
}

/// The integrator state of `T::WIDTH` samples, one per lane.
#[derive(Debug, Clone, Copy)]
pub(super) struct XL<T, const N: usize> {
    pub(super) q: LVec<T, N>,
    pub(super) qd: LVec<T, N>,
    pub(super) i: LVec<T, N>,
    pub(super) zz: T,
    pub(super) ww: T,
}

impl<T: Lane, const N: usize> XL<T, N> {
    #[inline(always)]
    pub(super) fn add_scaled(&self, d: &Self, h: f64) -> Self {
        XL {
            q: self.q + d.q * h,
            qd: self.qd + d.qd * h,
            i: self.i + d.i * h,
            zz: self.zz + d.zz * h,
            ww: self.ww + d.ww * h,
        }
    }

    #[inline(always)]
    pub(super) fn select(m: T::Mask, a: &Self, b: &Self) -> Self {
        XL {
            q: LVec::select(m, &a.q, &b.q),
            qd: LVec::select(m, &a.qd, &b.qd),
            i: LVec::select(m, &a.i, &b.i),
            zz: T::select(m, a.zz, b.zz),
            ww: T::select(m, a.ww, b.ww),
        }
    }

    pub(super) fn lane(&self, l: usize) -> X<N> {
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
pub(super) struct Exo<T, const N: usize> {
    pub(super) q: Vector<N>,
    pub(super) qd: Vector<N>,
    pub(super) w: LVec<T, N>,
}

/// The plant of every lane: one arm structure; the parameters, the motors and the
/// friction the controller does not know per lane.
pub(super) struct Loop<'a, A, T, const N: usize, const P: usize> {
    pub(super) arm: &'a A,
    pub(super) params: LVec<T, P>,
    /// `K_N`, `R`, `K_e` and `1/L` per joint.
    pub(super) torque_constant: LVec<T, N>,
    pub(super) resistance: LVec<T, N>,
    pub(super) back_emf: LVec<T, N>,
    pub(super) inv_inductance: LVec<T, N>,
    /// Coulomb friction's level and transition velocity per joint, when the plants have it.
    pub(super) coulomb: Option<(LVec<T, N>, LVec<T, N>)>,
    pub(super) q1sq: f64,
    pub(super) q2sq: f64,
}

impl<A: Arm<N, P>, T: Lane, const N: usize, const P: usize> Loop<'_, A, T, N, P> {
    /// The torque that drives the joints besides the arm's own terms:
    /// `K_N I − w − τ_c(θ̇)` ([`coulomb_torque`] lane by lane).
    #[inline(always)]
    pub(super) fn joint_torque(&self, x: &XL<T, N>, w: &LVec<T, N>) -> LVec<T, N> {
        let mut tau = LVec::<T, N>::zeros();
        for j in 0..N {
            tau[j] = x.i[j] * self.torque_constant[j] - w[j];
        }
        if let Some((level, speed)) = &self.coulomb {
            for j in 0..N {
                tau[j] -= coulomb_torque(level[j], speed[j], x.qd[j]);
            }
        }
        tau
    }

    /// `(θ̇, θ̈, İ, ‖z‖², ‖w‖²)` and the lanes where `M` is positive-definite.
    #[inline(always)]
    pub(super) fn deriv(
        &self,
        x: &XL<T, N>,
        exo: &Exo<T, N>,
        v: &LVec<T, N>,
    ) -> (XL<T, N>, T::Mask) {
        let tau = self.joint_torque(x, &exo.w);
        let mut di = LVec::<T, N>::zeros();
        for j in 0..N {
            // L⁻¹ (v − R I − K_e θ̇), as `Motors::current_rate` computes it (L⁻¹ as a
            // product: a division per joint and stage was over half of the divisions and
            // square roots, which share one divider that does not pipeline).
            di[j] = (v[j] - x.i[j] * self.resistance[j] - x.qd[j] * self.back_emf[j])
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
    pub(super) fn rk4(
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

impl<'a, A: Arm<N, P>, T: Lane, const N: usize, const P: usize> Loop<'a, A, T, N, P> {
    /// The plants of one batch (one arm structure; parameters, motors and friction per
    /// lane, the friction of all or of none) with the penalty weights of `gains`.
    pub(super) fn new(plants: &[&'a Plant<A, N, P>], gains: &Gains) -> Self {
        let per_lane = |f: &dyn Fn(&Plant<A, N, P>) -> Vector<N>| {
            let mut v = LVec::<T, N>::zeros();
            for (l, p) in plants.iter().enumerate() {
                v.set_lane(l, &f(p));
            }
            v
        };
        let mut params = LVec::<T, P>::zeros();
        for (l, p) in plants.iter().enumerate() {
            params.set_lane(l, &p.params);
        }
        debug_assert!(
            plants
                .iter()
                .all(|p| p.coulomb.is_some() == plants[0].coulomb.is_some()),
            "a batch's plants have friction all or none"
        );
        let coulomb = plants[0].coulomb.is_some().then(|| {
            let none = Coulomb {
                level: Vector::<N>::zeros(),
                velocity: 1.0,
            };
            (
                per_lane(&|p| p.coulomb.unwrap_or(none).level),
                per_lane(&|p| Vector::<N>::repeat(p.coulomb.unwrap_or(none).velocity)),
            )
        });
        Loop {
            arm: &plants[0].arm,
            params,
            torque_constant: per_lane(&|p| p.motors.torque_constant),
            resistance: per_lane(&|p| p.motors.resistance),
            back_emf: per_lane(&|p| p.motors.back_emf),
            inv_inductance: per_lane(&|p| p.motors.inductance.map(|l| 1.0 / l)),
            coulomb,
            q1sq: gains.q1 * gains.q1,
            q2sq: gains.q2 * gains.q2,
        }
    }
}

impl<T: Lane, const N: usize> XL<T, N> {
    /// `x` in every lane.
    pub(super) fn splat(x: &X<N>) -> Self {
        XL {
            q: LVec::splat(&x.q),
            qd: LVec::splat(&x.qd),
            i: LVec::splat(&x.i),
            zz: T::splat(x.zz),
            ww: T::splat(x.ww),
        }
    }
}
