//! Reference trajectories `θd(t)` with their first three derivatives (Assumption 1 asks
//! for a bounded third derivative).

use crate::arm::Vector;
use crate::error::{SynthError, finite, positive};

/// `θd`, `θ̇d`, `θ̈d`, `θd⁽³⁾` at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference<const N: usize> {
    /// Position, rad.
    pub q: Vector<N>,
    /// Velocity, rad/s.
    pub qd: Vector<N>,
    /// Acceleration, rad/s².
    pub qdd: Vector<N>,
    /// Jerk, rad/s³.
    pub qddd: Vector<N>,
}

/// A smooth reference trajectory.
pub trait Trajectory<const N: usize>: Send + Sync + std::fmt::Debug {
    /// The reference and its derivatives at time `t` (s).
    fn reference(&self, t: f64) -> Reference<N>;
    /// Position and velocity only (used inside the integrator stages).
    fn position_velocity(&self, t: f64) -> (Vector<N>, Vector<N>) {
        let r = self.reference(t);
        (r.q, r.qd)
    }
    /// The period, if the trajectory is periodic (s).
    fn period(&self) -> Option<f64>;
}

/// `θd(t) = offset + amplitude ∘ sin(2π f t)`, one frequency shared by all joints —
/// the paper's (64) with `amplitude = (π/4)[1, −1]`, `f = 0.4 Hz`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sinusoid<const N: usize> {
    /// Amplitude per joint, rad.
    pub amplitude: Vector<N>,
    /// Offset per joint, rad.
    pub offset: Vector<N>,
    /// Angular frequency `ω = 2π f`, rad/s.
    pub omega: f64,
}

impl<const N: usize> Sinusoid<N> {
    /// A sinusoid of frequency `frequency_hz`, validated.
    pub fn new(amplitude: &[f64], offset: &[f64], frequency_hz: f64) -> Result<Self, SynthError> {
        crate::error::length("trajectory.amplitude", amplitude.len(), N)?;
        crate::error::length("trajectory.offset", offset.len(), N)?;
        for (i, &x) in amplitude.iter().enumerate() {
            finite(&format!("trajectory.amplitude[{i}]"), x)?;
        }
        for (i, &x) in offset.iter().enumerate() {
            finite(&format!("trajectory.offset[{i}]"), x)?;
        }
        positive("trajectory.frequency_hz", frequency_hz)?;
        Ok(Self {
            amplitude: Vector::<N>::from_column_slice(amplitude),
            offset: Vector::<N>::from_column_slice(offset),
            omega: 2.0 * std::f64::consts::PI * frequency_hz,
        })
    }
}

impl<const N: usize> Trajectory<N> for Sinusoid<N> {
    #[inline]
    fn reference(&self, t: f64) -> Reference<N> {
        let (s, c) = (self.omega * t).sin_cos();
        let w = self.omega;
        Reference {
            q: self.offset + self.amplitude * s,
            qd: self.amplitude * (w * c),
            qdd: self.amplitude * (-w * w * s),
            qddd: self.amplitude * (-w * w * w * c),
        }
    }

    #[inline]
    fn position_velocity(&self, t: f64) -> (Vector<N>, Vector<N>) {
        let (s, c) = (self.omega * t).sin_cos();
        (
            self.offset + self.amplitude * s,
            self.amplitude * (self.omega * c),
        )
    }

    fn period(&self) -> Option<f64> {
        Some(2.0 * std::f64::consts::PI / self.omega)
    }
}
