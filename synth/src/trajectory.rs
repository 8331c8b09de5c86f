//! Reference trajectories `θd(t)` with their first three derivatives (Assumption 1 asks
//! for a bounded third derivative).

use crate::arm::{Vector, sin_cos};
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
    /// Position and velocity on the grid `t0 + j·dt`, `j = 0 … out.len() − 1` (the
    /// simulator's stage times within one sample period). Implementations may use
    /// angle-addition recurrences anchored at `t0`; the default evaluates each point.
    fn position_velocity_grid(&self, t0: f64, dt: f64, out: &mut [(Vector<N>, Vector<N>)]) {
        for (j, o) in out.iter_mut().enumerate() {
            *o = self.position_velocity(t0 + j as f64 * dt);
        }
    }
    /// The period, if the trajectory is periodic (s).
    fn period(&self) -> Option<f64>;
}

/// `(sin, cos)` of `θ0 + j·δ` for `j = 0 … n−1`, by rotating `(sin θ0, cos θ0)` by `δ`:
/// two `sin_cos` calls in all. Over the ≤ 2·substeps points of one sample period the
/// recurrence adds a rounding error of order `n·ε` (≈ 1e-15 for 21 points); it is
/// re-anchored at every call.
#[inline]
pub fn rotations(theta0: f64, delta: f64, n: usize, mut f: impl FnMut(usize, f64, f64)) {
    let (mut s, mut c) = sin_cos(theta0);
    let (sd, cd) = sin_cos(delta);
    for j in 0..n {
        f(j, s, c);
        let s1 = s * cd + c * sd;
        c = c * cd - s * sd;
        s = s1;
    }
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
        let (s, c) = sin_cos(self.omega * t);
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
        let (s, c) = sin_cos(self.omega * t);
        (
            self.offset + self.amplitude * s,
            self.amplitude * (self.omega * c),
        )
    }

    #[inline]
    fn position_velocity_grid(&self, t0: f64, dt: f64, out: &mut [(Vector<N>, Vector<N>)]) {
        let n = out.len();
        let (a, off, w) = (self.amplitude, self.offset, self.omega);
        rotations(w * t0, w * dt, n, |j, s, c| {
            out[j] = (off + a * s, a * (w * c))
        });
    }

    fn period(&self) -> Option<f64> {
        Some(2.0 * std::f64::consts::PI / self.omega)
    }
}
