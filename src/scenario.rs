//! The scenario file: everything a run depends on, as TOML. Every section and key is
//! optional; whatever is left out takes the paper's value (the `Default` impls, which take
//! their numbers from `rled_synth::paper`). Unknown keys are errors.

use anyhow::Context;
use rled_bounds::BoundsSettings;
use rled_synth::error::{SynthError, finite, length, non_negative, positive};
use rled_synth::{Arm, ControllerKind, Gains, Params, TwoLinkHorizontal, paper};
use rled_verify::{DisturbanceSpec, SimSettings, VerifySettings};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The arm models `rled` knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ArmModel {
    /// The paper's horizontal two-link arm (§5), `a = [j1, j2, j3, d1, d2]`.
    #[default]
    TwoLinkHorizontal,
}

/// `[arm]`: the arm and its parameters as a function of the payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmSpec {
    /// Which arm.
    pub model: ArmModel,
    /// Parameters identified with no payload, `a(0)`.
    pub params_empty: Vec<f64>,
    /// Parameters identified with the payload `payload_max`.
    pub params_loaded: Vec<f64>,
    /// The payload at which `params_loaded` was identified, kg.
    pub payload_max: f64,
    /// The payload the plant carries, kg: the plant runs with `a(payload)`.
    pub payload: f64,
}

impl Default for ArmSpec {
    fn default() -> Self {
        Self {
            model: ArmModel::TwoLinkHorizontal,
            params_empty: paper::PARAMS_EMPTY.to_vec(),
            params_loaded: paper::PARAMS_LOADED.to_vec(),
            payload_max: paper::PAYLOAD_MAX,
            payload: paper::PAYLOAD_MAX,
        }
    }
}

/// `[motors]`: one DC motor per joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorSpec {
    /// Armature inductance per motor, H.
    pub inductance: Vec<f64>,
    /// Armature resistance per motor, Ω.
    pub resistance: Vec<f64>,
    /// Back-EMF constant per motor, V·s/rad.
    pub back_emf: Vec<f64>,
    /// Torque constant per motor, N·m/A.
    pub torque_constant: Vec<f64>,
}

impl Default for MotorSpec {
    fn default() -> Self {
        Self {
            inductance: paper::INDUCTANCE.to_vec(),
            resistance: paper::RESISTANCE.to_vec(),
            back_emf: paper::BACK_EMF.to_vec(),
            torque_constant: paper::TORQUE_CONSTANT.to_vec(),
        }
    }
}

/// `[trajectory]`: the reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TrajectorySpec {
    /// `θd = offset + amplitude · sin(2π f t)`.
    Sinusoid {
        /// Amplitude per joint, rad.
        amplitude: Vec<f64>,
        /// Offset per joint, rad.
        #[serde(default)]
        offset: Vec<f64>,
        /// Frequency, Hz.
        frequency_hz: f64,
    },
}

impl Default for TrajectorySpec {
    fn default() -> Self {
        TrajectorySpec::Sinusoid {
            amplitude: paper::TRAJECTORY_AMPLITUDE.to_vec(),
            offset: vec![0.0; 2],
            frequency_hz: paper::TRAJECTORY_FREQUENCY_HZ,
        }
    }
}

/// `[controller]`: which law and what it is told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSpec {
    /// `rb`, `rbl` or `ral`.
    pub kind: ControllerKind,
    /// The payload the controller's nominal model assumes (RB, RBL) and RAL's initial
    /// estimate, kg: the controller uses `a(nominal_payload)`.
    pub nominal_payload: f64,
    /// A `bounds.json` from `rled bounds` whose ζ, ξ and λmax replace `[gains]`'s; a
    /// relative path is relative to the scenario file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bounds: Option<std::path::PathBuf>,
}

impl Default for ControllerSpec {
    fn default() -> Self {
        Self {
            kind: ControllerKind::Rbl,
            nominal_payload: 0.0,
            bounds: None,
        }
    }
}

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// The arm.
    pub arm: ArmSpec,
    /// The motors.
    pub motors: MotorSpec,
    /// The reference trajectory.
    pub trajectory: TrajectorySpec,
    /// The controller.
    pub controller: ControllerSpec,
    /// The gains of the laws.
    pub gains: Gains,
    /// The torque disturbance.
    pub disturbance: DisturbanceSpec,
    /// The sampled-data simulation.
    pub simulation: SimSettings,
    /// How `rled bounds` samples and fits.
    pub bounds: BoundsSettings,
    /// How `rled verify` tests the L2 spec.
    pub verify: VerifySettings,
}

impl Scenario {
    /// Read and parse a scenario file. Errors name the file, the line and the key.
    pub fn from_file(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read scenario file {}", path.display()))?;
        let mut s =
            Self::from_toml(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        if let Some(b) = &s.controller.bounds {
            if b.is_relative() {
                let dir = path.parent().unwrap_or(Path::new(""));
                s.controller.bounds = Some(dir.join(b));
            }
        }
        Ok(s)
    }

    /// Parse a scenario from TOML text; the error is one line with the line number, the
    /// offending text and the reason.
    pub fn from_toml(text: &str) -> Result<Self, String> {
        toml::from_str::<Scenario>(text).map_err(|e| {
            let reason = e.message().trim().to_string();
            match e.span() {
                Some(span) => {
                    let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
                    let snippet = text.lines().nth(line - 1).unwrap_or("").trim();
                    format!("line {line}: `{snippet}`: {reason}")
                }
                None => reason,
            }
        })
    }

    /// Check everything that does not depend on the arm's size, then the arm-specific parts.
    pub fn validate(&self) -> Result<(), SynthError> {
        match self.arm.model {
            ArmModel::TwoLinkHorizontal => self.validate_for::<2, 5>(&TwoLinkHorizontal),
        }
    }

    fn validate_for<const N: usize, const P: usize>(
        &self,
        arm: &impl Arm<N, P>,
    ) -> Result<(), SynthError> {
        let a = &self.arm;
        length("arm.params_empty", a.params_empty.len(), P)?;
        length("arm.params_loaded", a.params_loaded.len(), P)?;
        for i in 0..P {
            finite(&format!("arm.params_empty[{i}]"), a.params_empty[i])?;
            finite(&format!("arm.params_loaded[{i}]"), a.params_loaded[i])?;
        }
        positive("arm.payload_max", a.payload_max)?;
        for (field, m) in [
            ("arm.payload", a.payload),
            (
                "controller.nominal_payload",
                self.controller.nominal_payload,
            ),
        ] {
            non_negative(field, m)?;
            if m > a.payload_max {
                return Err(SynthError::new(
                    field,
                    m,
                    format!(
                        "must not exceed arm.payload_max = {} kg (parameters are interpolated, not extrapolated)",
                        a.payload_max
                    ),
                ));
            }
        }
        // M must be positive-definite over the whole payload range: M is affine in a, so it
        // suffices at both ends; over θ, check the vertices the structure names, or a grid.
        for (field, params) in [
            ("arm.params_empty", &a.params_empty),
            ("arm.params_loaded", &a.params_loaded),
        ] {
            let p = Params::<P>::from_column_slice(params);
            for q in inertia_check_points::<N>(&arm.inertia_structure()) {
                if arm.mass_matrix(&p, &q).cholesky().is_none() {
                    return Err(SynthError::new(
                        field,
                        format!("{params:?}"),
                        format!(
                            "gives an inertia matrix that is not positive-definite at θ = {:?}",
                            q.as_slice()
                        ),
                    ));
                }
            }
        }
        rled_synth::Motors::<N>::new(
            "motors",
            &self.motors.inductance,
            &self.motors.resistance,
            &self.motors.back_emf,
            &self.motors.torque_constant,
        )?;
        let period = self.trajectory_for::<N>()?.period;
        self.gains.validate(P)?;
        self.disturbance.build::<N>()?;
        self.simulation.validate(N, period)?;
        Ok(())
    }

    /// The parameters at payload `m`: `a(m) = a(0) + (m / payload_max)(a(max) − a(0))`.
    pub fn params_at<const P: usize>(&self, m: f64) -> Params<P> {
        let a0 = Params::<P>::from_column_slice(&self.arm.params_empty);
        let a1 = Params::<P>::from_column_slice(&self.arm.params_loaded);
        a0 + (a1 - a0) * (m / self.arm.payload_max)
    }

    /// The reference trajectory for an `N`-joint arm.
    pub fn trajectory_for<const N: usize>(&self) -> Result<TrajectoryBuilt<N>, SynthError> {
        match &self.trajectory {
            TrajectorySpec::Sinusoid {
                amplitude,
                offset,
                frequency_hz,
            } => {
                let offset = if offset.is_empty() {
                    vec![0.0; N]
                } else {
                    offset.clone()
                };
                let s = rled_synth::Sinusoid::<N>::new(amplitude, &offset, *frequency_hz)?;
                Ok(TrajectoryBuilt {
                    period: rled_synth::Trajectory::period(&s),
                    trajectory: s,
                })
            }
        }
    }
}

/// A built trajectory and its period.
#[derive(Debug, Clone)]
pub struct TrajectoryBuilt<const N: usize> {
    /// The trajectory.
    pub trajectory: rled_synth::Sinusoid<N>,
    /// Its period, s.
    pub period: Option<f64>,
}

/// Configurations at which positive-definiteness of `M` is checked.
fn inertia_check_points<const N: usize>(
    s: &rled_synth::InertiaStructure,
) -> Vec<rled_synth::Vector<N>> {
    use rled_synth::InertiaStructure::*;
    match s {
        MultiAffineInCos { joints } => {
            let mut pts = vec![rled_synth::Vector::<N>::zeros()];
            for &j in joints {
                let mut more = Vec::with_capacity(pts.len() * 2);
                for p in &pts {
                    let mut q = *p;
                    q[j] = std::f64::consts::PI;
                    more.push(*p);
                    more.push(q);
                }
                pts = more;
            }
            pts
        }
        General => (0..64)
            .map(|k| {
                rled_synth::Vector::<N>::from_fn(|i, _| {
                    ((k * (2 * i + 1)) % 64) as f64 * std::f64::consts::TAU / 64.0
                })
            })
            .collect(),
    }
}
