//! The two-link arm in a vertical plane (the paper's Remark 5): the horizontal arm's
//! `M`, `C`, `D` plus gravity. With `θ` measured from the horizontal,
//!
//! ```text
//! G(θ) = [ g1 cos θ1 + g2 cos(θ1 + θ2) ]      g1 = g (m1 s1 + m2 l1)
//!        [ g2 cos(θ1 + θ2)             ],     g2 = g m2 s2
//! ```
//!
//! and `a = [j1, j2, j3, d1, d2, g1, g2]` (kg·m², N·m·s/rad, N·m): Property 3 holds with
//! two more regressor columns `[cos θ1, 0]ᵀ` and `[cos(θ1+θ2), cos(θ1+θ2)]ᵀ`.

use crate::arm::{Arm, InertiaStructure, Matrix, Params, Regressor, Terms, Vector, sin_cos};
use crate::two_link::TwoLinkHorizontal;
use nalgebra::Vector3;

/// The vertical two-link arm. Like [`TwoLinkHorizontal`] it has no fields.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TwoLinkVertical;

/// Physical description of a two-link arm, for computing its parameter vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLinkPhysical {
    /// Link masses, kg.
    pub mass: [f64; 2],
    /// Link lengths (joint to joint), m.
    pub length: [f64; 2],
    /// Distance from each link's joint to its centre of mass, m.
    pub com: [f64; 2],
    /// Moment of inertia of each link about its centre of mass (axis ⟂ to the plane), kg·m².
    pub inertia: [f64; 2],
    /// Viscous friction per joint, N·m·s/rad.
    pub friction: [f64; 2],
    /// Gravity, m/s².
    pub g: f64,
}

impl TwoLinkPhysical {
    /// `a` with a point payload `m` at the tip of link 2 (parameters are affine in `m`).
    pub fn params(&self, payload: f64) -> Params<7> {
        let [m1, m2] = self.mass;
        let [l1, l2] = self.length;
        let [s1, s2] = self.com;
        let [i1, i2] = self.inertia;
        let j1 = m1 * s1 * s1 + (m2 + payload) * l1 * l1 + i1;
        let j2 = m2 * s2 * s2 + i2 + payload * l2 * l2;
        let j3 = (m2 * s2 + payload * l2) * l1;
        let g1 = self.g * (m1 * s1 + (m2 + payload) * l1);
        let g2 = self.g * (m2 * s2 + payload * l2);
        Params::<7>::from_column_slice(&[j1, j2, j3, self.friction[0], self.friction[1], g1, g2])
    }

    /// The same arm as a URDF-style chain description is elsewhere; this is its gravity vector.
    pub fn gravity_vector(&self) -> Vector3<f64> {
        Vector3::new(0.0, -self.g, 0.0)
    }
}

fn head(a: &Params<7>) -> Params<5> {
    a.fixed_rows::<5>(0).into_owned()
}

impl Arm<2, 7> for TwoLinkVertical {
    fn mass_matrix(&self, a: &Params<7>, q: &Vector<2>) -> Matrix<2> {
        TwoLinkHorizontal.mass_matrix(&head(a), q)
    }

    fn coriolis_matrix(&self, a: &Params<7>, q: &Vector<2>, qd: &Vector<2>) -> Matrix<2> {
        TwoLinkHorizontal.coriolis_matrix(&head(a), q, qd)
    }

    fn friction(&self, a: &Params<7>, qd: &Vector<2>) -> Vector<2> {
        TwoLinkHorizontal.friction(&head(a), qd)
    }

    #[inline]
    fn gravity_torque(&self, a: &Params<7>, q: &Vector<2>) -> Vector<2> {
        let c12 = sin_cos(q[0] + q[1]).1;
        Vector::<2>::new(a[5] * sin_cos(q[0]).1 + a[6] * c12, a[6] * c12)
    }

    fn regressor(
        &self,
        q: &Vector<2>,
        qd: &Vector<2>,
        phi: &Vector<2>,
        psi: &Vector<2>,
    ) -> Regressor<2, 7> {
        let h = TwoLinkHorizontal.regressor(q, qd, phi, psi);
        let c12 = sin_cos(q[0] + q[1]).1;
        let mut out = Regressor::<2, 7>::zeros();
        out.fixed_columns_mut::<5>(0).copy_from(&h);
        out[(0, 5)] = sin_cos(q[0]).1;
        out[(0, 6)] = c12;
        out[(1, 6)] = c12;
        out
    }

    fn has_exact_rates(&self) -> bool {
        true
    }

    fn mass_matrix_rate(&self, a: &Params<7>, q: &Vector<2>, qd: &Vector<2>) -> Matrix<2> {
        TwoLinkHorizontal.mass_matrix_rate(&head(a), q, qd)
    }

    fn coriolis_matrix_rate(
        &self,
        a: &Params<7>,
        q: &Vector<2>,
        qd: &Vector<2>,
        qdd: &Vector<2>,
    ) -> Matrix<2> {
        TwoLinkHorizontal.coriolis_matrix_rate(&head(a), q, qd, qdd)
    }

    fn friction_rate(&self, a: &Params<7>, qd: &Vector<2>, qdd: &Vector<2>) -> Vector<2> {
        TwoLinkHorizontal.friction_rate(&head(a), qd, qdd)
    }

    /// `Ġ = −[g1 sin θ1 θ̇1 + g2 sin(θ1+θ2)(θ̇1+θ̇2), g2 sin(θ1+θ2)(θ̇1+θ̇2)]`.
    fn gravity_torque_rate(&self, a: &Params<7>, q: &Vector<2>, qd: &Vector<2>) -> Vector<2> {
        let s12 = sin_cos(q[0] + q[1]).0 * (qd[0] + qd[1]);
        Vector::<2>::new(-a[5] * sin_cos(q[0]).0 * qd[0] - a[6] * s12, -a[6] * s12)
    }

    fn inertia_structure(&self) -> InertiaStructure {
        InertiaStructure::MultiAffineInCos { joints: vec![1] }
    }

    fn param_names(&self) -> [&'static str; 7] {
        ["j1", "j2", "j3", "d1", "d2", "g1", "g2"]
    }

    #[inline]
    fn terms(&self, a: &Params<7>, q: &Vector<2>, qd: &Vector<2>) -> Terms<2> {
        let t = TwoLinkHorizontal.terms(&head(a), q, qd);
        Terms {
            g: self.gravity_torque(a, q),
            ..t
        }
    }

    #[inline]
    fn forward_dynamics(
        &self,
        a: &Params<7>,
        q: &Vector<2>,
        qd: &Vector<2>,
        tau: &Vector<2>,
    ) -> Option<Vector<2>> {
        let g = self.gravity_torque(a, q);
        TwoLinkHorizontal.forward_dynamics(&head(a), q, qd, &(tau - g))
    }
}
