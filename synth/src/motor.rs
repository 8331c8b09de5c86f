//! Armature-controlled DC motors, one per joint: `L İ + R I + K_e θ̇ = v` (paper (2)),
//! delivering the joint torque `K_N I`. All four matrices are diagonal and positive.

use crate::arm::Vector;
use crate::error::{SynthError, positive};

/// The diagonals of `L`, `R`, `K_e`, `K_N`, one entry per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motors<const N: usize> {
    /// Armature inductance `L`, H.
    pub inductance: Vector<N>,
    /// Armature resistance `R`, Ω.
    pub resistance: Vector<N>,
    /// Back-EMF constant `K_e`, V·s/rad.
    pub back_emf: Vector<N>,
    /// Torque constant `K_N`, N·m/A.
    pub torque_constant: Vector<N>,
}

impl<const N: usize> Motors<N> {
    /// Build motors from per-joint slices, checking every entry is finite and positive.
    /// `prefix` names the settings section in error messages (e.g. `motors`).
    pub fn new(
        prefix: &str,
        inductance: &[f64],
        resistance: &[f64],
        back_emf: &[f64],
        torque_constant: &[f64],
    ) -> Result<Self, SynthError> {
        let field = |name: &str, xs: &[f64]| -> Result<Vector<N>, SynthError> {
            let path = format!("{prefix}.{name}");
            crate::error::length(&path, xs.len(), N)?;
            for (i, &x) in xs.iter().enumerate() {
                positive(&format!("{path}[{i}]"), x)?;
            }
            Ok(Vector::<N>::from_column_slice(xs))
        };
        Ok(Self {
            inductance: field("inductance", inductance)?,
            resistance: field("resistance", resistance)?,
            back_emf: field("back_emf", back_emf)?,
            torque_constant: field("torque_constant", torque_constant)?,
        })
    }

    /// `İ = L⁻¹ (v − R I − K_e θ̇)`, with `L⁻¹` as the products by `1/L_j` (as the
    /// simulator's batched loop computes it, where divisions bound the throughput).
    #[inline]
    pub fn current_rate(&self, v: &Vector<N>, current: &Vector<N>, qd: &Vector<N>) -> Vector<N> {
        (v - self.resistance.component_mul(current) - self.back_emf.component_mul(qd))
            .component_mul(&self.inductance.map(|l| 1.0 / l))
    }

    /// Joint torque `K_N I`.
    #[inline]
    pub fn torque(&self, current: &Vector<N>) -> Vector<N> {
        self.torque_constant.component_mul(current)
    }
}
