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
    /// Encoder counts per joint revolution (0: that joint exact): the controller reads
    /// `q · round(θ / q)`, `q = 2π / counts`. `None`: every joint exact.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub encoder_counts: Option<Vec<i64>>,
    /// Resolution of each current sensor, A (0: exact): the reading is rounded to a
    /// multiple of it, after the noise. `None`: exact.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub current_resolution: Option<Vec<f64>>,
    /// Standard deviation of white Gaussian noise on each current reading, A, a fresh
    /// value per sampling instant from the run's own seed. `None`: none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub current_noise: Option<Vec<f64>>,
    /// Seed of the current noise, mixed with each run's own `w` and payload
    /// (`rled_verify::noise_seed`).
    #[serde(skip_serializing_if = "is_zero_u64")]
    pub noise_seed: u64,
    /// Computation delay `S`, s, `0 ≤ S ≤ ts`, a whole number of RK4 steps: the voltage
    /// computed from the samples at `t_k` takes effect at `t_k + S` (`ts`: the classic
    /// one-period delay); before `t_0 + S` the first computed voltage holds.
    #[serde(skip_serializing_if = "is_zero_f64")]
    pub delay: f64,
}

fn is_zero_f64(x: &f64) -> bool {
    *x == 0.0 && x.is_sign_positive()
}

fn is_zero_u64(x: &u64) -> bool {
    *x == 0
}

impl MeasurementSettings {
    /// The delay in RK4 steps of `ts / substeps` (the settings validated).
    pub fn delay_steps(&self, ts: f64, substeps: usize) -> usize {
        ((self.delay / ts * substeps as f64).round() as usize).min(substeps)
    }

    fn validate(&self, n: usize, ts: f64, substeps: usize) -> Result<(), SynthError> {
        let f = "simulation.measurement";
        if let VelocityMeasurement::BackwardDifference { cutoff_hz } = self.velocity {
            positive(&format!("{f}.velocity.cutoff_hz"), cutoff_hz)?;
        }
        let per_joint = |key: &str, xs: &Option<Vec<f64>>, strict: bool| {
            let Some(xs) = xs else { return Ok(()) };
            length(&format!("{f}.{key}"), xs.len(), n)?;
            for (i, &x) in xs.iter().enumerate() {
                let field = format!("{f}.{key}[{i}]");
                if strict {
                    positive(&field, x)?;
                } else {
                    rled_synth::error::non_negative(&field, x)?;
                }
            }
            Ok::<(), SynthError>(())
        };
        per_joint("voltage_limit", &self.voltage_limit, true)?;
        per_joint("current_resolution", &self.current_resolution, false)?;
        per_joint("current_noise", &self.current_noise, false)?;
        if let Some(counts) = &self.encoder_counts {
            length(&format!("{f}.encoder_counts"), counts.len(), n)?;
            for (i, &c) in counts.iter().enumerate() {
                if c < 0 {
                    return Err(SynthError::new(
                        format!("{f}.encoder_counts[{i}]"),
                        c,
                        "must be >= 0 (counts per revolution; 0: exact)",
                    ));
                }
            }
        }
        finite(&format!("{f}.delay"), self.delay)?;
        if !(0.0..=ts).contains(&self.delay) {
            return Err(SynthError::new(
                format!("{f}.delay"),
                self.delay,
                format!("must lie in [0, ts = {ts}] s"),
            ));
        }
        let steps = self.delay / ts * substeps as f64;
        if (steps - steps.round()).abs() > 1e-9 * steps.max(1.0) {
            return Err(SynthError::new(
                format!("{f}.delay"),
                self.delay,
                format!(
                    "must be a whole number of RK4 steps of ts / substeps = {} s (raise simulation.substeps for a finer delay)",
                    ts / substeps as f64
                ),
            ));
        }
        Ok(())
    }

    /// Encoder quantum per joint, rad (0: exact).
    pub fn position_quanta<const N: usize>(&self) -> [f64; N] {
        let mut q = [0.0; N];
        if let Some(c) = &self.encoder_counts {
            for j in 0..N {
                if c[j] > 0 {
                    q[j] = std::f64::consts::TAU / c[j] as f64;
                }
            }
        }
        q
    }
}

/// What one run changes in the deployed loop against the scenario: the runs of
/// `verify.margins`, which ask how much delay and how coarse an encoder a design tolerates.
/// The default changes nothing.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopOverride {
    /// The computation delay as a fraction of the run's `ts` (replaces
    /// `simulation.measurement.delay`); rounded to whole RK4 steps.
    pub delay_fraction: Option<f64>,
    /// Encoder counts per revolution on every joint (replaces `encoder_counts`; 0: exact).
    pub encoder_counts: Option<i64>,
}

impl LoopOverride {
    /// `s` (already at the run's `ts`) with the override applied, for an arm of `n` joints.
    pub fn apply(&self, s: &mut SimSettings, n: usize) {
        if let Some(f) = self.delay_fraction {
            s.measurement.delay = f * s.ts;
        }
        if let Some(c) = self.encoder_counts {
            s.measurement.encoder_counts = Some(vec![c; n]);
        }
    }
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
        self.measurement.validate(n, self.ts, self.substeps)?;
        positive("simulation.divergence.max_error", self.divergence.max_error)?;
        positive(
            "simulation.divergence.max_current",
            self.divergence.max_current,
        )?;
        Ok(())
    }

    /// Sample at `ts` instead: the delay keeps its fraction of the period (a one-period
    /// delay stays one period), as every re-run at another ts (`--ts`, `tune --ts-list`, the
    /// sensitivity sweep) reads it.
    pub fn set_ts(&mut self, ts: f64) {
        if self.measurement.delay != 0.0 {
            self.measurement.delay *= ts / self.ts;
        }
        self.ts = ts;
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
