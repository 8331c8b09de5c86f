//! Torque disturbances `w(t)` (N·m per joint), entering the arm as
//! `M θ̈ + C θ̇ + D + G + w = K_N I`. The simulator evaluates `w` inside the RK4 stages.

use rled_synth::Vector;
use rled_synth::error::{SynthError, finite, length, non_negative};
use rled_synth::trajectory::rotations;
use serde::{Deserialize, Serialize};

/// A torque disturbance, a pure function of time.
pub trait Disturbance<const N: usize>: Send + Sync + std::fmt::Debug {
    /// `w(t)`, N·m.
    fn torque(&self, t: f64) -> Vector<N>;
    /// `w` on the grid `t0 + j·dt`, `j = 0 … out.len() − 1` (the simulator's stage times
    /// within one sample period). The default evaluates each point.
    fn torque_grid(&self, t0: f64, dt: f64, out: &mut [Vector<N>]) {
        for (j, o) in out.iter_mut().enumerate() {
            *o = self.torque(t0 + j as f64 * dt);
        }
    }
}

/// `w = 0`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Zero;

impl<const N: usize> Disturbance<N> for Zero {
    #[inline]
    fn torque(&self, _t: f64) -> Vector<N> {
        Vector::<N>::zeros()
    }
}

/// `w_i = A_i sin(2π f_i t + φ_i)` per joint — the paper's (65) with `A = [1.0, 0.1]`,
/// `f = 0.75 Hz`, `φ = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sinusoid<const N: usize> {
    amplitude: Vector<N>,
    omega: Vector<N>,
    phase: Vector<N>,
    /// All joints share one frequency and phase: one `sin` per evaluation.
    shared: bool,
}

impl<const N: usize> Sinusoid<N> {
    /// Per-joint amplitude (N·m), frequency (Hz) and phase (rad), validated.
    pub fn new(amplitude: &[f64], frequency_hz: &[f64], phase: &[f64]) -> Result<Self, SynthError> {
        length("disturbance.amplitude", amplitude.len(), N)?;
        length("disturbance.frequency_hz", frequency_hz.len(), N)?;
        length("disturbance.phase", phase.len(), N)?;
        for i in 0..N {
            finite(&format!("disturbance.amplitude[{i}]"), amplitude[i])?;
            non_negative(&format!("disturbance.frequency_hz[{i}]"), frequency_hz[i])?;
            finite(&format!("disturbance.phase[{i}]"), phase[i])?;
        }
        let omega =
            Vector::<N>::from_iterator(frequency_hz.iter().map(|f| 2.0 * std::f64::consts::PI * f));
        let phase = Vector::<N>::from_column_slice(phase);
        let shared = (0..N).all(|i| omega[i] == omega[0] && phase[i] == phase[0]);
        Ok(Self {
            amplitude: Vector::<N>::from_column_slice(amplitude),
            omega,
            phase,
            shared,
        })
    }
}

impl<const N: usize> Disturbance<N> for Sinusoid<N> {
    #[inline]
    fn torque_grid(&self, t0: f64, dt: f64, out: &mut [Vector<N>]) {
        let n = out.len();
        if self.shared {
            let a = self.amplitude;
            rotations(
                self.omega[0] * t0 + self.phase[0],
                self.omega[0] * dt,
                n,
                |j, s, _| out[j] = a * s,
            );
        } else {
            for i in 0..N {
                let a = self.amplitude[i];
                rotations(
                    self.omega[i] * t0 + self.phase[i],
                    self.omega[i] * dt,
                    n,
                    |j, s, _| out[j][i] = a * s,
                );
            }
        }
    }

    #[inline]
    fn torque(&self, t: f64) -> Vector<N> {
        if self.shared {
            self.amplitude * (self.omega[0] * t + self.phase[0]).sin()
        } else {
            Vector::<N>::from_fn(|i, _| {
                self.amplitude[i] * (self.omega[i] * t + self.phase[i]).sin()
            })
        }
    }
}

/// A disturbance as the scenario file writes it (`[disturbance]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DisturbanceSpec {
    /// No disturbance.
    Zero,
    /// Per-joint sinusoids.
    Sinusoid {
        /// Amplitude per joint, N·m.
        amplitude: Vec<f64>,
        /// Frequency per joint, Hz.
        frequency_hz: Vec<f64>,
        /// Phase per joint, rad.
        #[serde(default)]
        phase: Vec<f64>,
    },
}

impl Default for DisturbanceSpec {
    /// The paper's (65).
    fn default() -> Self {
        Self::paper()
    }
}

impl DisturbanceSpec {
    /// The paper's (65).
    pub fn paper() -> Self {
        DisturbanceSpec::Sinusoid {
            amplitude: rled_synth::paper::DISTURBANCE_AMPLITUDE.to_vec(),
            frequency_hz: vec![rled_synth::paper::DISTURBANCE_FREQUENCY_HZ; 2],
            phase: vec![0.0; 2],
        }
    }

    /// Build the disturbance for an `N`-joint arm.
    pub fn build<const N: usize>(&self) -> Result<Box<dyn Disturbance<N>>, SynthError> {
        Ok(match self {
            DisturbanceSpec::Zero => Box::new(Zero),
            DisturbanceSpec::Sinusoid {
                amplitude,
                frequency_hz,
                phase,
            } => {
                let phase = if phase.is_empty() {
                    vec![0.0; N]
                } else {
                    phase.clone()
                };
                Box::new(Sinusoid::<N>::new(amplitude, frequency_hz, &phase)?)
            }
        })
    }
}
