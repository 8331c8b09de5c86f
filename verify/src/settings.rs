//! Simulation settings (`[simulation]` in a scenario file): plain data, one home for the
//! defaults (the `Default` impls), validated once by [`SimSettings::validate`].

use rled_synth::error::{SynthError, finite, length, positive};
use serde::{Deserialize, Serialize};

/// How the controller gets joint velocities.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum VelocityMeasurement {
    /// The true velocity.
    #[default]
    Exact,
    /// The paper's experiment: a backward difference of the sampled position, then a
    /// first-order low-pass filter with cut-off `cutoff_hz` (discretised exactly at `ts`).
    BackwardDifference {
        /// Cut-off frequency of the low-pass filter, Hz.
        cutoff_hz: f64,
    },
}

/// Measurement and actuator models (`[simulation.measurement]`). All off by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct MeasurementSettings {
    /// Velocity measurement.
    pub velocity: VelocityMeasurement,
    /// Symmetric limit `|v_i| ≤ limit_i` on each motor's voltage, V. `None`: no limit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub voltage_limit: Option<Vec<f64>>,
}

/// When a run counts as diverged (`[simulation.divergence]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DivergenceSettings {
    /// Largest tracking error `|e_i|` or `|ė_i|` before the run is declared diverged, rad or rad/s.
    pub max_error: f64,
    /// Largest armature current `|I_i|`, A.
    pub max_current: f64,
}

impl Default for DivergenceSettings {
    fn default() -> Self {
        Self {
            // Ten turns of position error or 100 rad/s of velocity error: far beyond any
            // tracking regime, well before floating-point overflow.
            max_error: 100.0,
            // Two orders of magnitude above the paper's motors' rated currents.
            max_current: 1.0e3,
        }
    }
}

/// The sampled-data closed loop's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSettings {
    /// Sampling period `ts` of the controller (zero-order hold), s. Paper: 1 ms.
    pub ts: f64,
    /// RK4 steps per sampling period.
    pub substeps: usize,
    /// Simulated time, s (rounded to a whole number of sampling periods).
    pub horizon: f64,
    /// Start of the steady-state window for the error statistics, s. `None`: half the horizon.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steady_from: Option<f64>,
    /// `ε0` of the spec `‖z‖_T ≤ γ‖w‖_T + ε0`. `None`: the proof's `√(2ε/β)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eps0: Option<f64>,
    /// Write one trace row every this many sampling periods.
    pub trace_every: usize,
    /// Measurement and actuator models.
    pub measurement: MeasurementSettings,
    /// Divergence thresholds.
    pub divergence: DivergenceSettings,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            ts: rled_synth::paper::SAMPLE_PERIOD,
            substeps: 10,
            horizon: 10.0,
            steady_from: None,
            eps0: None,
            trace_every: 10,
            measurement: MeasurementSettings::default(),
            divergence: DivergenceSettings::default(),
        }
    }
}

impl SimSettings {
    /// Check the settings for an arm with `n` joints. The horizon may be shorter than a
    /// period of the reference: a verify run (and so its witness's replay) often is.
    pub fn validate(&self, n: usize) -> Result<(), SynthError> {
        positive("simulation.ts", self.ts)?;
        if self.substeps == 0 {
            return Err(SynthError::new("simulation.substeps", 0, "must be >= 1"));
        }
        positive("simulation.horizon", self.horizon)?;
        if self.horizon < self.ts {
            return Err(SynthError::new(
                "simulation.horizon",
                self.horizon,
                format!("must be at least one sampling period (ts = {})", self.ts),
            ));
        }
        if let Some(from) = self.steady_from {
            finite("simulation.steady_from", from)?;
            if !(0.0..=self.horizon).contains(&from) {
                return Err(SynthError::new(
                    "simulation.steady_from",
                    from,
                    format!("must lie in [0, horizon = {}]", self.horizon),
                ));
            }
        }
        if let Some(e0) = self.eps0 {
            rled_synth::error::non_negative("simulation.eps0", e0)?;
        }
        if self.trace_every == 0 {
            return Err(SynthError::new("simulation.trace_every", 0, "must be >= 1"));
        }
        if let VelocityMeasurement::BackwardDifference { cutoff_hz } = self.measurement.velocity {
            positive("simulation.measurement.velocity.cutoff_hz", cutoff_hz)?;
        }
        if let Some(lim) = &self.measurement.voltage_limit {
            length("simulation.measurement.voltage_limit", lim.len(), n)?;
            for (i, &x) in lim.iter().enumerate() {
                positive(&format!("simulation.measurement.voltage_limit[{i}]"), x)?;
            }
        }
        positive("simulation.divergence.max_error", self.divergence.max_error)?;
        positive(
            "simulation.divergence.max_current",
            self.divergence.max_current,
        )?;
        Ok(())
    }

    /// The number of sampling periods simulated.
    pub fn periods(&self) -> usize {
        ((self.horizon / self.ts).round() as usize).max(1)
    }

    /// Start of the steady-state window, s.
    pub fn steady_from(&self) -> f64 {
        self.steady_from.unwrap_or(0.5 * self.horizon)
    }
}
