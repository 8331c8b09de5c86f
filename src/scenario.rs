//! The scenario file: everything a run depends on, as TOML. Every section and key is
//! optional; whatever is left out takes the paper's value (the `Default` impls, which take
//! their numbers from `rled_synth::paper`). Unknown keys are errors.

use crate::error::Error;
use rled_bounds::BoundsSettings;
use rled_synth::error::{SynthError, finite, length, non_negative, positive};
use rled_synth::{Arm, ControllerKind, Gains, Params, paper};
use rled_verify::{DisturbanceSpec, SimSettings, VerifySettings};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The arm models `rled` knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ArmModel {
    /// The paper's horizontal two-link arm (§5), `a = [j1, j2, j3, d1, d2]`.
    #[default]
    TwoLinkHorizontal,
    /// The two-link arm in a vertical plane (Remark 5), `a = [j1, j2, j3, d1, d2, g1, g2]`.
    TwoLinkVertical,
    /// A serial chain of revolute joints read from `arm.urdf`; `a` holds the ten standard
    /// inertial parameters of each link and a viscous friction coefficient per joint.
    Urdf,
    /// A serial chain of revolute joints given as a Denavit–Hartenberg table
    /// (`arm.convention`, `[[arm.links]]`); `a` as for `urdf` (see `rled_synth::dh`).
    Dh,
}

/// `[[arm.links]]`: one row of a DH table (`model = "dh"`) with the link's inertial data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhLinkSpec {
    /// Joint name (parameter names, messages); default `joint<i+1>`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Link length, m (modified: `a_{i−1}`).
    pub a: f64,
    /// Link twist, rad (modified: `α_{i−1}`).
    pub alpha: f64,
    /// Link offset, m.
    pub d: f64,
    /// `θ` at joint position 0, rad.
    #[serde(default)]
    pub theta_offset: f64,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the link's frame of the convention, m.
    pub com: Vec<f64>,
    /// Inertia about the centre of mass, `[ixx, ixy, ixz, iyy, iyz, izz]`, kg·m².
    pub inertia: Vec<f64>,
    /// Joint position limits `[lower, upper]`, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits: Option<Vec<f64>>,
}

/// `[arm]`: the arm and its parameters as a function of the payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    /// Which arm.
    #[serde(default)]
    pub model: ArmModel,
    /// Parameters with no payload, `a(0)` (closed-form models; the paper's for
    /// `two-link-horizontal` when left out; from the file for `urdf`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub params_empty: Option<Vec<f64>>,
    /// Parameters with the payload `payload_max`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub params_loaded: Option<Vec<f64>>,
    /// The payload at which `params_loaded` was identified, kg.
    #[serde(default = "default_payload")]
    pub payload_max: f64,
    /// The payload the plant carries, kg: the plant runs with `a(payload)`.
    #[serde(default = "default_payload")]
    pub payload: f64,
    /// `urdf`: the URDF file, relative to the scenario file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub urdf: Option<PathBuf>,
    /// `urdf`, `dh`: gravity in the base frame, m/s² (default `[0, 0, −9.81]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity: Option<Vec<f64>>,
    /// `urdf`, `dh`: viscous friction per joint, N·m·s/rad (default: the URDF's
    /// `<dynamics damping>`; 0 for `dh`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<Vec<f64>>,
    /// `urdf`, `dh`: where the point payload sits, in the last link's frame, m (default: its
    /// origin). For `dh` the last link's frame is that of the convention (standard: frame N,
    /// the flange, after `a_N`, `α_N`; modified: frame N, on the last joint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub payload_com: Option<Vec<f64>>,
    /// `dh`: `"standard"` (distal) or `"modified"` (proximal, Craig).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub convention: Option<rled_synth::dh::DhConvention>,
    /// `urdf`, `dh`: require every link inertia to be a rigid body's (principal moments
    /// that satisfy the triangle inequality). `false` for identified models that lump the
    /// motors' reflected rotor inertia into a link (the paper's arm as URDF does).
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub rigid_inertias: bool,
    /// `urdf`, `dh`: the chain and the parameters computed from it, filled by
    /// [`Scenario::from_file`] (and [`Scenario::from_json`]).
    #[serde(skip)]
    pub resolved: Option<ResolvedChain>,
    /// `dh`: the table, base to tip (last, so that TOML writes it after the keys).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub links: Vec<DhLinkSpec>,
}

fn default_payload() -> f64 {
    paper::PAYLOAD_MAX
}

fn yes() -> bool {
    true
}

fn is_true(b: &bool) -> bool {
    *b
}

/// Where a serial chain comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum ChainSource {
    /// The URDF text.
    Urdf(String),
    /// A DH table, checked.
    Dh(rled_synth::dh::DhConvention, Vec<rled_synth::dh::DhLink>),
}

/// A serial-chain arm (`urdf`, `dh`) as read from its description.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedChain {
    /// The URDF text or the DH table.
    pub source: ChainSource,
    /// Number of moving joints.
    pub joints: usize,
    /// Gravity in the base frame.
    pub gravity: [f64; 3],
    /// `a(0)`.
    pub params_empty: Vec<f64>,
    /// `a(payload_max)`.
    pub params_loaded: Vec<f64>,
}

impl ArmSpec {
    /// `arm.params_empty` / `arm.params_loaded` are errors for models that compute the
    /// parameters themselves (`why` completes "is not used with …").
    fn reject_params(&self, why: &str) -> Result<(), SynthError> {
        for (field, given) in [
            ("arm.params_empty", self.params_empty.is_some()),
            ("arm.params_loaded", self.params_loaded.is_some()),
        ] {
            if given {
                return Err(SynthError::new(
                    field,
                    "<given>",
                    format!("is not used with {why}"),
                ));
            }
        }
        Ok(())
    }
}

impl Default for ArmSpec {
    fn default() -> Self {
        Self {
            model: ArmModel::TwoLinkHorizontal,
            params_empty: Some(paper::PARAMS_EMPTY.to_vec()),
            params_loaded: Some(paper::PARAMS_LOADED.to_vec()),
            payload_max: paper::PAYLOAD_MAX,
            payload: paper::PAYLOAD_MAX,
            urdf: None,
            gravity: None,
            friction: None,
            payload_com: None,
            convention: None,
            rigid_inertias: true,
            resolved: None,
            links: Vec::new(),
        }
    }
}

/// Calls `f::<A, N, P>(pre…, arm, post…)` with the scenario's arm, for every model and
/// every supported number of chain joints (1–7, URDF or DH). `f` is a generic function
/// `fn f<A: Arm<N, P>, const N: usize, const P: usize>(…)`; the macro evaluates to its
/// result, or to an [`Error`](crate::Error) if the arm cannot be built.
#[macro_export]
macro_rules! with_arm {
    ($s:expr, $f:ident, [$($pre:expr),*], [$($post:expr),*]) => {{
        let s: &$crate::scenario::Scenario = $s;
        match s.arm.model {
            $crate::scenario::ArmModel::TwoLinkHorizontal => $f::<_, 2, 5>($($pre,)* rled_synth::TwoLinkHorizontal $(, $post)*),
            $crate::scenario::ArmModel::TwoLinkVertical => $f::<_, 2, 7>($($pre,)* rled_synth::TwoLinkVertical $(, $post)*),
            $crate::scenario::ArmModel::Urdf | $crate::scenario::ArmModel::Dh => match s.chain_joints() {
                Ok(1) => $f::<_, 1, 11>($($pre,)* s.chain::<1, 11>()? $(, $post)*),
                Ok(2) => $f::<_, 2, 22>($($pre,)* s.chain::<2, 22>()? $(, $post)*),
                Ok(3) => $f::<_, 3, 33>($($pre,)* s.chain::<3, 33>()? $(, $post)*),
                Ok(4) => $f::<_, 4, 44>($($pre,)* s.chain::<4, 44>()? $(, $post)*),
                Ok(5) => $f::<_, 5, 55>($($pre,)* s.chain::<5, 55>()? $(, $post)*),
                Ok(6) => $f::<_, 6, 66>($($pre,)* s.chain::<6, 66>()? $(, $post)*),
                Ok(7) => $f::<_, 7, 77>($($pre,)* s.chain::<7, 77>()? $(, $post)*),
                Ok(n) => Err($crate::Error::setting("arm", format!("{n} joints: rled handles 1 to 7"))),
                Err(e) => Err(e),
            },
        }
    }};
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

/// `[plant.motors]`: the motors as they really are, where they differ from `[motors]`
/// (what the controller assumes). Absolute values; a key left out is `[motors]`'.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct PlantMotorSpec {
    /// Armature inductance per motor, H.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inductance: Option<Vec<f64>>,
    /// Armature resistance per motor, Ω.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resistance: Option<Vec<f64>>,
    /// Back-EMF constant per motor, V·s/rad.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub back_emf: Option<Vec<f64>>,
    /// Torque constant per motor, N·m/A.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_constant: Option<Vec<f64>>,
}

/// `[plant]`: how the real arm differs from the model the controller is given. Absent:
/// not at all.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSpec {
    /// The real motors.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motors: Option<PlantMotorSpec>,
    /// Coulomb friction per joint the controller does not know, N·m:
    /// `τ_c = coulomb · θ̇ / √(θ̇² + coulomb_velocity²)`. `None`: none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coulomb: Option<Vec<f64>>,
    /// The transition velocity of the smooth sign, rad/s.
    pub coulomb_velocity: f64,
}

impl Default for PlantSpec {
    fn default() -> Self {
        Self {
            motors: None,
            coulomb: None,
            coulomb_velocity: 0.01,
        }
    }
}

impl PlantSpec {
    fn is_default(&self) -> bool {
        *self == Self::default()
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
    /// The motors the controller assumes.
    pub motors: MotorSpec,
    /// The real plant, where it differs from `[arm]` and `[motors]`.
    #[serde(skip_serializing_if = "PlantSpec::is_default")]
    pub plant: PlantSpec,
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
    /// What `rled tune` may change, and its budget.
    pub tune: crate::tune_settings::TuneSettings,
    /// A known-gain system tested instead of the arm (`[system] kind = "lti"`), for
    /// calibrating `rled verify`; absent: the arm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub system: Option<rled_verify::lti::SystemSpec>,
}

impl Scenario {
    /// Read and parse a scenario file, resolving the paths in it (`controller.bounds`,
    /// `arm.urdf`) relative to the file, reading the URDF, and deriving the gains left
    /// as empty lists. Errors name the file, the line and the key.
    pub fn from_file(path: &Path) -> crate::Result<Self> {
        let text = crate::output::read_input(path)
            .map_err(|e| Error::io("cannot read scenario file", path, e))?;
        let mut s = Self::from_toml(&text).map_err(|e| Error::invalid(path, e))?;
        let dir = path.parent().unwrap_or(Path::new(""));
        // Absolute paths, so that a report's copy of the scenario works from anywhere.
        let dir = std::fs::canonicalize(if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        })
        .unwrap_or_else(|_| dir.to_path_buf());
        for p in [&mut s.controller.bounds, &mut s.arm.urdf]
            .into_iter()
            .flatten()
        {
            if p.is_relative() {
                *p = dir.join(&*p);
            }
        }
        s.resolve()?;
        Ok(s)
    }

    /// A scenario stored in a report (JSON): the same as reading its file, but the paths
    /// in it are taken as they are.
    pub fn from_json(value: serde_json::Value) -> crate::Result<Self> {
        let mut s: Scenario = serde_json::from_value(value)?;
        s.resolve()?;
        Ok(s)
    }

    /// A scenario from TOML text whose paths are already absolute (a file this program
    /// wrote): parsed and resolved as [`Scenario::from_file`] does.
    pub fn from_toml_resolved(text: &str) -> crate::Result<Self> {
        let mut s = Self::from_toml(text).map_err(Error::Parse)?;
        s.resolve()?;
        Ok(s)
    }

    /// Read a URDF arm's file or check a DH table, and derive the gains given as empty lists.
    fn resolve(&mut self) -> crate::Result<()> {
        if self.arm.resolved.is_none() {
            match self.arm.model {
                ArmModel::Urdf => self.resolve_urdf()?,
                ArmModel::Dh => self.resolve_dh()?,
                _ => {}
            }
        }
        self.derive_gains();
        Ok(())
    }

    /// Check `arm.convention` and `[[arm.links]]` and compute `a(0)` and `a(payload_max)`.
    fn resolve_dh(&mut self) -> crate::Result<()> {
        let a = &self.arm;
        a.reject_params("model = \"dh\": the parameters come from arm.links")?;
        if a.urdf.is_some() {
            return Err(SynthError::new(
                "arm.urdf",
                "<given>",
                "is not used with model = \"dh\" (the arm is the table arm.links)",
            )
            .into());
        }
        let convention = a.convention.ok_or_else(|| {
            SynthError::new(
                "arm.convention",
                "<missing>",
                "is required with model = \"dh\": \"standard\" (distal) or \"modified\" (proximal, Craig)",
            )
        })?;
        let joints = a.links.len();
        if !(1..=7).contains(&joints) {
            return Err(SynthError::new(
                "arm.links",
                format!("<{joints} links>"),
                "a DH arm has 1 to 7 links ([[arm.links]] tables, base to tip)",
            )
            .into());
        }
        let links = a
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| dh_link(i, l))
            .collect::<Result<Vec<_>, _>>()?;
        if a.rigid_inertias {
            for (i, l) in links.iter().enumerate() {
                rled_synth::dh::check_triangle(&format!("arm.links[{i}].inertia"), &l.inertia)?;
            }
        }
        let gravity = gravity_of(a)?;
        let source = ChainSource::Dh(convention, links);
        let (params_empty, params_loaded) = match joints {
            1 => chain_param_lists::<1, 11>(&source, gravity, a),
            2 => chain_param_lists::<2, 22>(&source, gravity, a),
            3 => chain_param_lists::<3, 33>(&source, gravity, a),
            4 => chain_param_lists::<4, 44>(&source, gravity, a),
            5 => chain_param_lists::<5, 55>(&source, gravity, a),
            6 => chain_param_lists::<6, 66>(&source, gravity, a),
            _ => chain_param_lists::<7, 77>(&source, gravity, a),
        }?;
        self.arm.resolved = Some(ResolvedChain {
            source,
            joints,
            gravity,
            params_empty,
            params_loaded,
        });
        Ok(())
    }

    /// Read `arm.urdf` and compute `a(0)` and `a(payload_max)` from it.
    fn resolve_urdf(&mut self) -> crate::Result<()> {
        let a = &self.arm;
        let path = a.urdf.as_ref().ok_or_else(|| {
            SynthError::new("arm.urdf", "<missing>", "is required with model = \"urdf\"")
        })?;
        a.reject_params("model = \"urdf\": the parameters come from the URDF")?;
        let text = crate::output::read_input(path)
            .map_err(|e| Error::io("cannot read", path, e).context("arm.urdf"))?;
        let urdf_err =
            |e: SynthError| Error::from(e).context(format!("arm.urdf {}", path.display()));
        for (field, given) in [
            ("arm.convention", a.convention.is_some()),
            ("arm.links", !a.links.is_empty()),
        ] {
            if given {
                return Err(
                    SynthError::new(field, "<given>", "is only used with model = \"dh\"").into(),
                );
            }
        }
        let joints = rled_synth::urdf::count_moving_joints(&text).map_err(urdf_err)?;
        if a.rigid_inertias {
            for (name, t) in rled_synth::urdf::link_inertias(&text).map_err(urdf_err)? {
                // The loader's own checks (finite, positive-definite) come first.
                if rled_synth::dh::check_inertia("", &t).is_ok() {
                    rled_synth::dh::check_triangle(&format!("link {name} <inertia>"), &t)
                        .map_err(urdf_err)?;
                }
            }
        }
        let gravity = gravity_of(a)?;
        let source = ChainSource::Urdf(text);
        let (params_empty, params_loaded) = match joints {
            1 => chain_param_lists::<1, 11>(&source, gravity, a),
            2 => chain_param_lists::<2, 22>(&source, gravity, a),
            3 => chain_param_lists::<3, 33>(&source, gravity, a),
            4 => chain_param_lists::<4, 44>(&source, gravity, a),
            5 => chain_param_lists::<5, 55>(&source, gravity, a),
            6 => chain_param_lists::<6, 66>(&source, gravity, a),
            7 => chain_param_lists::<7, 77>(&source, gravity, a),
            n => {
                let why = format!("{n} moving joints: rled handles 1 to 7");
                return Err(Error::argument("arm.urdf", path.display(), why));
            }
        }
        .map_err(urdf_err)?;
        self.arm.resolved = Some(ResolvedChain {
            source,
            joints,
            gravity,
            params_empty,
            params_loaded,
        });
        Ok(())
    }

    /// Number of joints of a serial-chain arm (`urdf`, `dh`).
    pub fn chain_joints(&self) -> crate::Result<usize> {
        self.arm.resolved.as_ref().map(|r| r.joints).ok_or_else(|| {
            Error::setting(
                "arm",
                "the chain was not read (model = \"urdf\" or \"dh\" needs a scenario file)",
            )
        })
    }

    /// The serial-chain arm (`urdf`, `dh`) as a chain of `N` joints.
    pub fn chain<const N: usize, const P: usize>(
        &self,
    ) -> crate::Result<rled_synth::chain::SerialChain<N, P>> {
        let r = self
            .arm
            .resolved
            .as_ref()
            .ok_or_else(|| Error::setting("arm", "the chain was not read"))?;
        Ok(build_chain::<N, P>(&r.source, r.gravity)?.0)
    }

    /// `(a(0), a(payload_max))` as lists: given, the paper's (horizontal arm), or from the URDF.
    fn param_lists(&self) -> Result<(Vec<f64>, Vec<f64>), SynthError> {
        let a = &self.arm;
        if let Some(r) = &a.resolved {
            return Ok((r.params_empty.clone(), r.params_loaded.clone()));
        }
        let pick = |given: &Option<Vec<f64>>, field: &str, paper: &[f64]| match (given, a.model) {
            (Some(v), _) => Ok(v.clone()),
            (None, ArmModel::TwoLinkHorizontal) => Ok(paper.to_vec()),
            (None, _) => Err(SynthError::new(
                field,
                "<missing>",
                "is required for this arm model",
            )),
        };
        Ok((
            pick(&a.params_empty, "arm.params_empty", &paper::PARAMS_EMPTY)?,
            pick(&a.params_loaded, "arm.params_loaded", &paper::PARAMS_LOADED)?,
        ))
    }

    /// Fill gains given as empty lists: `Γ = 0.01 I`, and RAL's box the payload range of
    /// each parameter widened by 20 % of its magnitude on both sides.
    fn derive_gains(&mut self) {
        let Ok((e, l)) = self.param_lists() else {
            return;
        };
        let g = &mut self.gains;
        if g.adaptation.is_empty() {
            g.adaptation = vec![0.01; e.len()];
        }
        if e.len() == l.len() {
            let half = |i: usize| 0.2 * e[i].abs().max(l[i].abs());
            if g.param_min.is_empty() {
                g.param_min = (0..e.len()).map(|i| e[i].min(l[i]) - half(i)).collect();
            }
            if g.param_max.is_empty() {
                g.param_max = (0..e.len()).map(|i| e[i].max(l[i]) + half(i)).collect();
            }
        }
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

    /// Check the whole scenario for its arm. Errors name the field, the value and the reason.
    pub fn validate(&self) -> crate::Result<()> {
        with_arm!(self, validate_arm, [self], [])
    }

    fn validate_for<const N: usize, const P: usize>(
        &self,
        arm: &impl Arm<N, P>,
    ) -> Result<(), SynthError> {
        let a = &self.arm;
        if !matches!(a.model, ArmModel::Urdf | ArmModel::Dh) {
            for (field, given, models) in [
                ("arm.urdf", a.urdf.is_some(), "\"urdf\""),
                ("arm.gravity", a.gravity.is_some(), "\"urdf\" and \"dh\""),
                ("arm.friction", a.friction.is_some(), "\"urdf\" and \"dh\""),
                (
                    "arm.payload_com",
                    a.payload_com.is_some(),
                    "\"urdf\" and \"dh\"",
                ),
                ("arm.convention", a.convention.is_some(), "\"dh\""),
                ("arm.links", !a.links.is_empty(), "\"dh\""),
            ] {
                if given {
                    return Err(SynthError::new(
                        field,
                        "<given>",
                        format!("is only used with model = {models}"),
                    ));
                }
            }
        }
        let (empty, loaded) = self.param_lists()?;
        length("arm.params_empty", empty.len(), P)?;
        length("arm.params_loaded", loaded.len(), P)?;
        for i in 0..P {
            finite(&format!("arm.params_empty[{i}]"), empty[i])?;
            finite(&format!("arm.params_loaded[{i}]"), loaded[i])?;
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
        for (field, params) in [("arm.params_empty", &empty), ("arm.params_loaded", &loaded)] {
            let p = Params::<P>::from_column_slice(params);
            for q in inertia_check_points::<N>(&arm.inertia_structure()) {
                if arm.mass_matrix(&p, &q).cholesky().is_none() {
                    return Err(SynthError::new(
                        field,
                        plain_list(params),
                        format!(
                            "gives an inertia matrix that is not positive-definite at θ = {}",
                            plain_list(q.as_slice())
                        ),
                    ));
                }
            }
        }
        self.motors_for::<N>()?;
        self.plant_motors_for::<N>()?;
        self.coulomb_for::<N>()?;
        if let Some(c) = &self.verify.distribution.coulomb_max {
            length("verify.distribution.coulomb_max", c.len(), N)?;
        }
        self.trajectory_for::<N>()?;
        self.trajectory_bounded()?;
        self.gains.validate(P)?;
        gamma_bounded("gains.gamma", self.gains.gamma)?;
        // A `[system]` scenario's w has the system's channels (checked by `app`).
        if self.system.is_none() {
            self.disturbance.build::<N>()?;
        }
        disturbance_bounded(&self.disturbance)?;
        self.simulation.validate(N)?;
        Ok(())
    }

    /// The parameters at payload `m`: `a(m) = a(0) + (m / payload_max)(a(max) − a(0))`.
    /// Call after [`Scenario::validate`] (missing entries read as NaN, never a panic).
    pub fn params_at<const P: usize>(&self, m: f64) -> Params<P> {
        let (e, l) = self.param_lists().unwrap_or_default();
        let get = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(f64::NAN);
        Params::<P>::from_fn(|i, _| {
            get(&e, i) + (get(&l, i) - get(&e, i)) * (m / self.arm.payload_max)
        })
    }

    /// The motors of an `N`-joint arm, validated.
    pub fn motors_for<const N: usize>(&self) -> Result<rled_synth::Motors<N>, SynthError> {
        let m = &self.motors;
        rled_synth::Motors::<N>::new(
            "motors",
            &m.inductance,
            &m.resistance,
            &m.back_emf,
            &m.torque_constant,
        )
    }

    /// The motors of the real plant (`[plant.motors]` over `[motors]`), validated.
    pub fn plant_motors_for<const N: usize>(&self) -> Result<rled_synth::Motors<N>, SynthError> {
        let (m, p) = (&self.motors, self.plant.motors.clone().unwrap_or_default());
        let pick =
            |real: &Option<Vec<f64>>, nominal: &Vec<f64>| real.clone().unwrap_or(nominal.clone());
        rled_synth::Motors::<N>::new(
            if self.plant.motors.is_some() {
                "plant.motors"
            } else {
                "motors"
            },
            &pick(&p.inductance, &m.inductance),
            &pick(&p.resistance, &m.resistance),
            &pick(&p.back_emf, &m.back_emf),
            &pick(&p.torque_constant, &m.torque_constant),
        )
    }

    /// The friction the controller does not model (`[plant] coulomb`), validated.
    pub fn coulomb_for<const N: usize>(
        &self,
    ) -> Result<Option<rled_synth::Coulomb<N>>, SynthError> {
        let p = &self.plant;
        p.coulomb
            .as_ref()
            .map(|c| rled_synth::Coulomb::<N>::new("plant", c, p.coulomb_velocity))
            .transpose()
    }

    /// The real plant of an `N`-joint arm at payload `m` (kg): its parameters, motors
    /// and friction, noise seed `simulation.measurement.noise_seed`.
    pub fn plant_at<A, const N: usize, const P: usize>(
        &self,
        arm: A,
        m: f64,
    ) -> Result<rled_verify::Plant<A, N, P>, SynthError> {
        Ok(rled_verify::Plant {
            arm,
            params: self.params_at::<P>(m),
            motors: self.plant_motors_for::<N>()?,
            coulomb: self.coulomb_for::<N>()?,
            noise_seed: self.simulation.measurement.noise_seed,
        })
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

/// Largest magnitude of the reference and of its first three derivatives (rad, rad/s,
/// rad/s², rad/s³) and of a disturbance torque (N·m): far beyond any arm, yet small enough
/// that the squares the laws and the L2 quadratures form stay finite.
pub const PHYSICAL_BOUND: f64 = 1e9;

impl Scenario {
    /// The reference must be physically bounded: `|offset|`, `|A|`, `|A|ω`, `|A|ω²` and
    /// `|A|ω³` at most [`PHYSICAL_BOUND`] (so that no square overflows).
    fn trajectory_bounded(&self) -> Result<(), SynthError> {
        let TrajectorySpec::Sinusoid {
            amplitude,
            offset,
            frequency_hz,
        } = &self.trajectory;
        let w = 2.0 * std::f64::consts::PI * frequency_hz;
        for (i, &a) in amplitude.iter().enumerate() {
            for (k, what) in ["amplitude", "velocity", "acceleration", "jerk"]
                .iter()
                .enumerate()
            {
                let x = a.abs() * w.powi(k as i32);
                if x.is_nan() || x > PHYSICAL_BOUND {
                    return Err(SynthError::new(
                        format!("trajectory.amplitude[{i}]"),
                        rled_synth::error::num(a),
                        format!(
                            "with frequency_hz = {frequency_hz} the reference's peak {what} is {x:.3e}, more than {PHYSICAL_BOUND:e} (not a physical reference; its square would overflow)"
                        ),
                    ));
                }
            }
        }
        for (i, &o) in offset.iter().enumerate() {
            if o.is_nan() || o.abs() > PHYSICAL_BOUND {
                return Err(SynthError::new(
                    format!("trajectory.offset[{i}]"),
                    rled_synth::error::num(o),
                    format!("must be at most {PHYSICAL_BOUND:e} rad in magnitude"),
                ));
            }
        }
        Ok(())
    }
}

/// Every disturbance value at most [`PHYSICAL_BOUND`] N·m in magnitude (its square enters
/// `‖w‖_T`).
pub fn disturbance_bounded(d: &rled_verify::DisturbanceSpec) -> Result<(), SynthError> {
    use rled_verify::{DisturbanceSpec as D, Signal};
    let check = |field: String, x: f64| {
        if x.abs() <= PHYSICAL_BOUND {
            Ok(())
        } else {
            Err(SynthError::new(
                field,
                rled_synth::error::num(x),
                format!(
                    "a torque of more than {PHYSICAL_BOUND:e} N·m is not physical (its square would overflow ‖w‖_T)"
                ),
            ))
        }
    };
    match d {
        D::Zero => Ok(()),
        D::Sinusoid { amplitude, .. } => {
            for (i, &a) in amplitude.iter().enumerate() {
                check(format!("disturbance.amplitude[{i}]"), a)?;
            }
            Ok(())
        }
        D::PerJoint { joints, .. } => {
            for (j, s) in joints.iter().enumerate() {
                let f = |name: &str, k: usize| format!("disturbance.joints[{j}].{name}[{k}]");
                match s {
                    Signal::Zero => {}
                    Signal::Sines { amplitude, .. } => {
                        for (k, &a) in amplitude.iter().enumerate() {
                            check(f("amplitude", k), a)?;
                        }
                        check(
                            format!("disturbance.joints[{j}].amplitude"),
                            amplitude.iter().map(|a| a.abs()).sum(),
                        )?;
                    }
                    Signal::Steps { levels, .. } => {
                        for (k, &a) in levels.iter().enumerate() {
                            check(f("levels", k), a)?;
                        }
                    }
                    Signal::Chirp { amplitude, .. } => {
                        check(format!("disturbance.joints[{j}].amplitude"), *amplitude)?;
                    }
                    Signal::PiecewiseConstant { values, .. } => {
                        for (k, &a) in values.iter().enumerate() {
                            check(f("values", k), a)?;
                        }
                    }
                }
            }
            Ok(())
        }
    }
}

/// Smallest `γ`: the laws' gains grow as `1/γ²`, which must stay far from overflow.
pub const MIN_GAMMA: f64 = 1e-9;

/// `γ ≥ MIN_GAMMA` (after the positivity check).
pub fn gamma_bounded(field: &str, g: f64) -> Result<(), SynthError> {
    if g < MIN_GAMMA {
        return Err(SynthError::new(
            field,
            rled_synth::error::num(g),
            format!("must be at least {MIN_GAMMA:e} (the laws' gains grow as 1/γ²)"),
        ));
    }
    Ok(())
}

/// `[1, 2.5, -3]`: numbers as the scenario file writes them (never Rust debug text).
pub fn plain_list(xs: &[f64]) -> String {
    let v: Vec<String> = xs.iter().map(|x| format!("{x}")).collect();
    format!("[{}]", v.join(", "))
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

fn validate_arm<A: Arm<N, P>, const N: usize, const P: usize>(
    s: &Scenario,
    arm: A,
) -> crate::Result<()> {
    Ok(s.validate_for(&arm)?)
}

/// `arm.gravity`, checked (default `[0, 0, −9.81]`).
fn gravity_of(a: &ArmSpec) -> Result<[f64; 3], SynthError> {
    Ok(match &a.gravity {
        None => [0.0, 0.0, -9.81],
        Some(g) => {
            length("arm.gravity", g.len(), 3)?;
            for (i, x) in g.iter().enumerate() {
                finite(&format!("arm.gravity[{i}]"), *x)?;
            }
            [g[0], g[1], g[2]]
        }
    })
}

/// One `[[arm.links]]` table as a DH row, checked (lengths here, values in `rled_synth::dh`).
fn dh_link(i: usize, l: &DhLinkSpec) -> Result<rled_synth::dh::DhLink, SynthError> {
    let f = |name: &str| format!("arm.links[{i}].{name}");
    length(&f("com"), l.com.len(), 3)?;
    length(&f("inertia"), l.inertia.len(), 6)?;
    let limits = match &l.limits {
        None => None,
        Some(v) => {
            length(&f("limits"), v.len(), 2)?;
            Some((v[0], v[1]))
        }
    };
    let link = rled_synth::dh::DhLink {
        name: l.name.clone().unwrap_or_else(|| format!("joint{}", i + 1)),
        a: l.a,
        alpha: l.alpha,
        d: l.d,
        theta_offset: l.theta_offset,
        mass: l.mass,
        com: [l.com[0], l.com[1], l.com[2]],
        inertia: std::array::from_fn(|k| l.inertia[k]),
        limits,
    };
    rled_synth::dh::validate_link(i, &link)?;
    Ok(link)
}

/// The chain, its parameters (zero friction for DH) and the pose of the last link's frame
/// of its description (where `payload_com` is given) in the chain's last link frame.
fn build_chain<const N: usize, const P: usize>(
    source: &ChainSource,
    gravity: [f64; 3],
) -> Result<
    (
        rled_synth::chain::SerialChain<N, P>,
        Params<P>,
        rled_synth::spatial::Pose,
    ),
    SynthError,
> {
    let g = nalgebra::Vector3::from(gravity);
    match source {
        ChainSource::Urdf(text) => {
            let arm = rled_synth::urdf::load::<N, P>(text, g)?;
            Ok((arm.chain, arm.params, rled_synth::spatial::Pose::identity()))
        }
        ChainSource::Dh(convention, links) => {
            let arm = rled_synth::dh::load::<N, P>(*convention, links, g)?;
            let tip = arm.frames[N - 1];
            Ok((arm.chain, arm.params, tip))
        }
    }
}

/// `(a(0), a(payload_max))` of a serial-chain arm: the description's links and damping
/// (URDF) or zero (DH), `arm.friction` if given, plus a point payload of `payload_max` at
/// `payload_com` in the last link's frame (the URDF link frame; the DH frame N of the
/// convention, moved into the chain's frame).
fn chain_param_lists<const N: usize, const P: usize>(
    source: &ChainSource,
    gravity: [f64; 3],
    a: &ArmSpec,
) -> Result<(Vec<f64>, Vec<f64>), SynthError> {
    let (_, params, tip) = build_chain::<N, P>(source, gravity)?;
    let mut empty = params;
    if let Some(f) = &a.friction {
        length("arm.friction", f.len(), N)?;
        for (i, x) in f.iter().enumerate() {
            non_negative(&format!("arm.friction[{i}]"), *x)?;
            empty[10 * N + i] = *x;
        }
    }
    let c = match &a.payload_com {
        None => nalgebra::Vector3::zeros(),
        Some(c) => {
            length("arm.payload_com", c.len(), 3)?;
            for (i, x) in c.iter().enumerate() {
                finite(&format!("arm.payload_com[{i}]"), *x)?;
            }
            nalgebra::Vector3::new(c[0], c[1], c[2])
        }
    };
    positive("arm.payload_max", a.payload_max)?;
    let point = rled_synth::spatial::inertial_in_parent(
        &rled_synth::spatial::inertial_from_com(a.payload_max, &c, &nalgebra::Matrix3::zeros()),
        &tip,
    );
    let mut loaded = empty;
    for k in 0..10 {
        loaded[10 * (N - 1) + k] += point[k];
    }
    Ok((
        empty.iter().copied().collect(),
        loaded.iter().copied().collect(),
    ))
}
