//! The paper's horizontal two-link arm (§5): `G = 0` and
//!
//! ```text
//! M(θ) = [ j1 + j2 + 2 j3 cos θ2   j2 + j3 cos θ2 ]
//!        [ j2 + j3 cos θ2          j2             ]
//! C(θ, θ̇) = j3 sin θ2 [ −θ̇2   −θ̇1 − θ̇2 ]
//!                     [  θ̇1    0        ]
//! D(θ̇) = [d1 θ̇1, d2 θ̇2]ᵀ,   a = [j1 j2 j3 d1 d2]ᵀ  (57)
//! ```
//!
//! with `j1 = m1 s1² + m2 l1² + I1`, `j2 = m2 s2² + I2`, `j3 = m2 l1 s2` (kg·m²) and the
//! viscous friction coefficients `d1`, `d2` (N·m·s/rad). The regressor is (56).

use crate::arm::{Arm, InertiaStructure, Matrix, Params, Regressor, Terms, Vector, sin_cos};
use crate::lanes::{LVec, Lane};

/// The horizontal two-link arm of the paper's experiment. It has no fields: its
/// dynamics are fixed by the parameter vector `a = [j1, j2, j3, d1, d2]`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TwoLinkHorizontal;

impl TwoLinkHorizontal {
    /// `(M11, M12)` of `M(θ)` from `j1, j2, j3` and `cos θ2` (`M21 = M12`, `M22 = j2`): the
    /// one place the paper's inertia matrix is written, for one sample or several.
    #[inline(always)]
    fn mass_entries<T: Lane>(j1: T, j2: T, j3: T, c2: T) -> (T, T) {
        (j1 + j2 + j3 * 2.0 * c2, j2 + j3 * c2)
    }

    /// `(C11, C12, C21)` of `C(θ, θ̇)` from `j3 sin θ2` (`C22 = 0`).
    #[inline(always)]
    fn coriolis_entries<T: Lane>(k: T, qd: [T; 2]) -> (T, T, T) {
        (-k * qd[1], -k * (qd[0] + qd[1]), k * qd[0])
    }

    /// The rows of the regressor (56) at `(sin θ2, cos θ2)`:
    /// `[φ1, φ1+φ2, s13, θ̇1, 0]` and `[0, φ1+φ2, s23, 0, θ̇2]`.
    #[inline(always)]
    fn regressor_rows<T: Lane>(s2: T, c2: T, qd: [T; 2], phi: [T; 2], psi: [T; 2]) -> [[T; 5]; 2] {
        let s13 =
            (phi[0] * 2.0 + phi[1]) * c2 - (qd[1] * psi[0] + qd[0] * psi[1] + qd[1] * psi[1]) * s2;
        let s23 = phi[0] * c2 + qd[0] * psi[0] * s2;
        let p01 = phi[0] + phi[1];
        let zero = T::splat(0.0);
        [
            [phi[0], p01, s13, qd[0], zero],
            [zero, p01, s23, zero, qd[1]],
        ]
    }

    /// The rows of the regressor's time derivative along the motion (θ̇, θ̈), with the
    /// rates of `φ` and `ψ`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn regressor_rate_rows<T: Lane>(
        s2: T,
        c2: T,
        qd: [T; 2],
        qdd: [T; 2],
        phi: [T; 2],
        phi_rate: [T; 2],
        psi: [T; 2],
        psi_rate: [T; 2],
    ) -> [[T; 5]; 2] {
        let w2 = qd[1]; // d(θ2)/dt
        let b13 = qd[1] * psi[0] + qd[0] * psi[1] + qd[1] * psi[1];
        let b13_rate = qdd[1] * psi[0]
            + qd[1] * psi_rate[0]
            + qdd[0] * psi[1]
            + qd[0] * psi_rate[1]
            + qdd[1] * psi[1]
            + qd[1] * psi_rate[1];
        let s13 = (phi_rate[0] * 2.0 + phi_rate[1]) * c2
            - (phi[0] * 2.0 + phi[1]) * s2 * w2
            - b13_rate * s2
            - b13 * c2 * w2;
        let s23 = phi_rate[0] * c2 - phi[0] * s2 * w2
            + (qdd[0] * psi[0] + qd[0] * psi_rate[0]) * s2
            + qd[0] * psi[0] * c2 * w2;
        let p12 = phi_rate[0] + phi_rate[1];
        let zero = T::splat(0.0);
        [
            [phi_rate[0], p12, s13, qdd[0], zero],
            [zero, p12, s23, zero, qdd[1]],
        ]
    }

    /// `rows · a` in nalgebra's order (the matrix–vector product's accumulation).
    #[inline(always)]
    fn rows_times<T: Lane>(rows: &[[T; 5]; 2], a: &LVec<T, 5>) -> LVec<T, 2> {
        let mut p0 = rows[0][0] * a[0];
        let mut p1 = rows[1][0] * a[0];
        for k in 1..5 {
            p0 = rows[0][k] * a[k] + p0;
            p1 = rows[1][k] * a[k] + p1;
        }
        LVec([p0, p1])
    }

    fn regressor_of(rows: [[f64; 5]; 2]) -> Regressor<2, 5> {
        Regressor::<2, 5>::from_fn(|i, k| rows[i][k])
    }

    #[inline]
    fn mass_from_cos(a: &Params<5>, c2: f64) -> Matrix<2> {
        let (m11, m12) = Self::mass_entries(a[0], a[1], a[2], c2);
        Matrix::<2>::new(m11, m12, m12, a[1])
    }

    #[inline]
    fn coriolis_from_sin(a: &Params<5>, s2: f64, qd: &Vector<2>) -> Matrix<2> {
        let (c11, c12, c21) = Self::coriolis_entries(a[2] * s2, [qd[0], qd[1]]);
        Matrix::<2>::new(c11, c12, c21, 0.0)
    }
}

impl Arm<2, 5> for TwoLinkHorizontal {
    #[inline]
    fn mass_matrix(&self, a: &Params<5>, q: &Vector<2>) -> Matrix<2> {
        Self::mass_from_cos(a, sin_cos(q[1]).1)
    }

    #[inline]
    fn coriolis_matrix(&self, a: &Params<5>, q: &Vector<2>, qd: &Vector<2>) -> Matrix<2> {
        Self::coriolis_from_sin(a, sin_cos(q[1]).0, qd)
    }

    #[inline]
    fn friction(&self, a: &Params<5>, qd: &Vector<2>) -> Vector<2> {
        Vector::<2>::new(a[3] * qd[0], a[4] * qd[1])
    }

    #[inline]
    fn gravity_torque(&self, _a: &Params<5>, _q: &Vector<2>) -> Vector<2> {
        Vector::<2>::zeros()
    }

    #[inline]
    fn regressor(
        &self,
        q: &Vector<2>,
        qd: &Vector<2>,
        phi: &Vector<2>,
        psi: &Vector<2>,
    ) -> Regressor<2, 5> {
        let (s2, c2) = sin_cos(q[1]);
        Self::regressor_of(Self::regressor_rows(
            s2,
            c2,
            qd.data.0[0],
            phi.data.0[0],
            psi.data.0[0],
        ))
    }

    fn has_exact_rates(&self) -> bool {
        true
    }

    /// `Ṁ = −j3 sin θ2 θ̇2 [2 1; 1 0]`.
    #[inline]
    fn mass_matrix_rate(&self, a: &Params<5>, q: &Vector<2>, qd: &Vector<2>) -> Matrix<2> {
        let k = -a[2] * sin_cos(q[1]).0 * qd[1];
        Matrix::<2>::new(2.0 * k, k, k, 0.0)
    }

    /// `Ċ = j3 cos θ2 θ̇2 [−θ̇2 −θ̇1−θ̇2; θ̇1 0] + j3 sin θ2 [−θ̈2 −θ̈1−θ̈2; θ̈1 0]`.
    #[inline]
    fn coriolis_matrix_rate(
        &self,
        a: &Params<5>,
        q: &Vector<2>,
        qd: &Vector<2>,
        qdd: &Vector<2>,
    ) -> Matrix<2> {
        let (s2, c2) = crate::arm::sin_cos(q[1]);
        Self::coriolis_from_sin(a, c2 * qd[1], qd) + Self::coriolis_from_sin(a, s2, qdd)
    }

    /// `Ḋ = [d1 θ̈1, d2 θ̈2]ᵀ`.
    #[inline]
    fn friction_rate(&self, a: &Params<5>, _qd: &Vector<2>, qdd: &Vector<2>) -> Vector<2> {
        Vector::<2>::new(a[3] * qdd[0], a[4] * qdd[1])
    }

    /// `Ġ = 0` (horizontal arm).
    #[inline]
    fn gravity_torque_rate(&self, _a: &Params<5>, _q: &Vector<2>, _qd: &Vector<2>) -> Vector<2> {
        Vector::<2>::zeros()
    }

    /// The time derivative of (56), entry by entry.
    #[inline]
    fn regressor_rate(
        &self,
        q: &Vector<2>,
        qd: &Vector<2>,
        qdd: &Vector<2>,
        phi: &Vector<2>,
        phi_rate: &Vector<2>,
        psi: &Vector<2>,
        psi_rate: &Vector<2>,
    ) -> Regressor<2, 5> {
        let (s2, c2) = sin_cos(q[1]);
        Self::regressor_of(Self::regressor_rate_rows(
            s2,
            c2,
            qd.data.0[0],
            qdd.data.0[0],
            phi.data.0[0],
            phi_rate.data.0[0],
            psi.data.0[0],
            psi_rate.data.0[0],
        ))
    }

    fn inertia_structure(&self) -> InertiaStructure {
        InertiaStructure::MultiAffineInCos { joints: vec![1] }
    }

    fn param_names(&self) -> [&'static str; 5] {
        ["j1", "j2", "j3", "d1", "d2"]
    }

    #[inline]
    fn terms(&self, a: &Params<5>, q: &Vector<2>, qd: &Vector<2>) -> Terms<2> {
        let (s2, c2) = crate::arm::sin_cos(q[1]);
        Terms {
            m: Self::mass_from_cos(a, c2),
            c: Self::coriolis_from_sin(a, s2, qd),
            d: self.friction(a, qd),
            g: Vector::<2>::zeros(),
        }
    }

    #[inline]
    fn forward_dynamics(
        &self,
        a: &Params<5>,
        q: &Vector<2>,
        qd: &Vector<2>,
        tau: &Vector<2>,
    ) -> Option<Vector<2>> {
        let (qdd, ok) = self.forward_dynamics_lanes::<f64>(
            &LVec::splat(a),
            &LVec::splat(q),
            &LVec::splat(qd),
            &LVec::splat(tau),
        );
        ok.then(|| qdd.lane(0))
    }

    /// `M φ + C ψ + D` in lanes, in the order of the default [`Arm::torque_terms`] over
    /// [`Arm::terms`] (nalgebra's products, the zero entries of `C` and `G` included), so
    /// that one lane is that scalar call bit for bit.
    #[inline(always)]
    fn torque_terms_lanes<T: Lane>(
        &self,
        a: &LVec<T, 5>,
        q: &LVec<T, 2>,
        qd: &LVec<T, 2>,
        phi: &LVec<T, 2>,
        psi: &LVec<T, 2>,
    ) -> LVec<T, 2> {
        let (s2, c2) = q[1].sin_cos();
        let (j2, d1, d2) = (a[1], a[3], a[4]);
        let (m11, m12) = Self::mass_entries(a[0], j2, a[2], c2);
        let (c11, c12, c21) = Self::coriolis_entries(a[2] * s2, qd.0);
        let zero = T::splat(0.0);
        let t0 = m11 * phi[0] + m12 * phi[1] + (c11 * psi[0] + c12 * psi[1]) + d1 * qd[0] + zero;
        let t1 = m12 * phi[0] + j2 * phi[1] + (c21 * psi[0] + psi[1] * 0.0) + d2 * qd[1] + zero;
        LVec([t0, t1])
    }

    /// (56) applied: `Φ a` and `Φᵀ y` entry by entry in nalgebra's order (the zero
    /// entries of `Φ` included), so that one lane is the scalar products bit for bit.
    #[inline(always)]
    fn regressor_products_lanes<T: Lane>(
        &self,
        q: &LVec<T, 2>,
        qd: &LVec<T, 2>,
        phi: &LVec<T, 2>,
        psi: &LVec<T, 2>,
        a: &LVec<T, 5>,
        y: &LVec<T, 2>,
    ) -> (LVec<T, 2>, LVec<T, 5>) {
        let (s2, c2) = q[1].sin_cos();
        let rows = Self::regressor_rows(s2, c2, qd.0, phi.0, psi.0);
        let pty = LVec(std::array::from_fn(|k| {
            rows[0][k] * y[0] + rows[1][k] * y[1]
        }));
        (Self::rows_times(&rows, a), pty)
    }

    /// `M v` entry by entry in nalgebra's order (`M`'s columns times `v0`, then `v1`).
    #[inline(always)]
    fn mass_products_lanes<T: Lane>(
        &self,
        a: &LVec<T, 5>,
        q: &LVec<T, 2>,
        v: &LVec<T, 2>,
    ) -> LVec<T, 2> {
        let c2 = q[1].sin_cos().1;
        let (m11, m12) = Self::mass_entries(a[0], a[1], a[2], c2);
        LVec([m12 * v[1] + m11 * v[0], a[1] * v[1] + m12 * v[0]])
    }

    /// [`Arm::regressor_rate`] applied to `a`: the entries of `Φ̇` as the scalar method
    /// forms them, the product in nalgebra's order (the zero entries included), so that
    /// one lane is the scalar product bit for bit.
    #[inline(always)]
    fn regressor_rate_products_lanes<T: Lane>(
        &self,
        q: &LVec<T, 2>,
        qd: &LVec<T, 2>,
        qdd: &LVec<T, 2>,
        phi: &LVec<T, 2>,
        phi_rate: &LVec<T, 2>,
        psi: &LVec<T, 2>,
        psi_rate: &LVec<T, 2>,
        a: &LVec<T, 5>,
    ) -> LVec<T, 2> {
        let (s2, c2) = q[1].sin_cos();
        let rows =
            Self::regressor_rate_rows(s2, c2, qd.0, qdd.0, phi.0, phi_rate.0, psi.0, psi_rate.0);
        Self::rows_times(&rows, a)
    }

    /// The scalar [`Arm::forward_dynamics`] is this with one lane: one `sin_cos` of θ2,
    /// `τ − C θ̇ − D`, and the 2×2 solve by the adjugate.
    #[inline(always)]
    fn forward_dynamics_lanes<T: Lane>(
        &self,
        a: &LVec<T, 5>,
        q: &LVec<T, 2>,
        qd: &LVec<T, 2>,
        tau: &LVec<T, 2>,
    ) -> (LVec<T, 2>, T::Mask) {
        let (s2, c2) = q[1].sin_cos();
        let (d1, d2) = (a[3], a[4]);
        let (m11, m12) = Self::mass_entries(a[0], a[1], a[2], c2);
        let m22 = a[1];
        let k = a[2] * s2;
        // τ − C θ̇ − D (G = 0).
        let r1 = tau[0] + k * qd[1] * (qd[0] * 2.0 + qd[1]) - d1 * qd[0];
        let r2 = tau[1] - k * qd[0] * qd[0] - d2 * qd[1];
        let det = m11 * m22 - m12 * m12;
        let zero = T::splat(0.0);
        let ok = det.gt(zero) & m22.gt(zero);
        let inv = T::splat(1.0) / det;
        (
            LVec([(m22 * r1 - m12 * r2) * inv, (m11 * r2 - m12 * r1) * inv]),
            ok,
        )
    }
}
