//! Coulomb friction the controller does not model: per joint `τ_c = c · θ̇ / √(θ̇² + v_c²)`,
//! a smooth sign with the transition velocity `v_c` (0.45 c at `v_c`, 0.89 c at `2 v_c`,
//! 0.995 c at `10 v_c`), opposing the motion
//! (`M θ̈ + C θ̇ + D + G + w + τ_c = K_N I`). The plant side of a scenario (`[plant]
//! coulomb`); the controller's `D` is the arm model's own friction.

use crate::arm::Vector;
use crate::error::{SynthError, length, non_negative, positive};
use crate::lanes::Lane;

/// Coulomb friction per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coulomb<const N: usize> {
    /// Level `c_j`, N·m (the torque at `|θ̇| ≫ v_c`).
    pub level: Vector<N>,
    /// Transition velocity `v_c`, rad/s.
    pub velocity: f64,
}

impl<const N: usize> Coulomb<N> {
    /// Friction with per-joint `level` (N·m, ≥ 0) and transition velocity `velocity`
    /// (rad/s, > 0); `prefix` names the settings section in error messages.
    pub fn new(prefix: &str, level: &[f64], velocity: f64) -> Result<Self, SynthError> {
        let field = format!("{prefix}.coulomb");
        length(&field, level.len(), N)?;
        for (i, &c) in level.iter().enumerate() {
            non_negative(&format!("{field}[{i}]"), c)?;
        }
        positive(&format!("{prefix}.coulomb_velocity"), velocity)?;
        Ok(Coulomb {
            level: Vector::<N>::from_column_slice(level),
            velocity,
        })
    }

    /// `τ_c(θ̇)`, N·m.
    pub fn torque(&self, qd: &Vector<N>) -> Vector<N> {
        Vector::<N>::from_fn(|j, _| coulomb_torque(self.level[j], self.velocity, qd[j]))
    }
}

/// One joint's `c · θ̇ / √(θ̇² + v_c²)`, in any lane type. Only correctly rounded IEEE
/// operations (no transcendental function), so it vectorises and every lane is the
/// `f64` call's bits; a smooth sign as `tanh(θ̇ / v_c)` is, at a fraction of its cost.
#[inline(always)]
pub fn coulomb_torque<T: Lane>(level: T, velocity: T, qd: T) -> T {
    level * (qd / (qd * qd + velocity * velocity).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{LVec, Lane, Lanes};

    #[test]
    fn opposes_motion_saturates_at_the_level_and_lanes_match() {
        let c = Coulomb::<2>::new("plant", &[0.3, 0.1], 0.01).unwrap();
        // At 10⁴ v_c the level to 5e-9; at v_c half of it over √2.
        let t = c.torque(&Vector::<2>::new(100.0, -100.0));
        assert!(
            (t[0] - 0.3).abs() < 2e-9 && (t[1] + 0.1).abs() < 1e-9,
            "{t}"
        );
        let t = c.torque(&Vector::<2>::new(0.01, 0.01));
        assert!((t[0] - 0.3 / 2f64.sqrt()).abs() < 1e-15, "{t}");
        assert_eq!(c.torque(&Vector::<2>::zeros()), Vector::<2>::zeros());
        // Odd in θ̇, and below the level at a small velocity.
        let small = Vector::<2>::new(0.004, -0.004);
        assert_eq!(c.torque(&small), -c.torque(&-small));
        assert!(c.torque(&small)[0] < 0.3 && c.torque(&small)[0] > 0.0);
        let mut l = LVec::<Lanes<4>, 2>::zeros();
        for (i, v) in [0.004, -0.02, 3.0, 0.0].into_iter().enumerate() {
            l.set_lane(i, &Vector::<2>::new(v, -v));
        }
        for j in 0..2 {
            let tl = coulomb_torque(Lanes::splat(c.level[j]), Lanes::splat(0.01), l[j]);
            for i in 0..4 {
                assert_eq!(tl.lane(i), c.torque(&l.lane(i))[j]);
            }
        }
    }

    #[test]
    fn bad_input_names_the_field() {
        let e = Coulomb::<2>::new("plant", &[0.3, -0.1], 0.01).unwrap_err();
        assert_eq!(e.field, "plant.coulomb[1]");
        let e = Coulomb::<2>::new("plant", &[0.3, 0.1], 0.0).unwrap_err();
        assert_eq!(e.field, "plant.coulomb_velocity");
        let e = Coulomb::<2>::new("plant", &[0.3], 0.01).unwrap_err();
        assert_eq!(e.field, "plant.coulomb");
    }
}
