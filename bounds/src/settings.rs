//! `[bounds]` settings of a scenario file: the domain the constants are computed over and
//! how it is sampled. Every default is written here and nowhere else.

use rled_synth::SynthError;
use rled_synth::error::{finite, non_negative, positive};
use serde::{Deserialize, Serialize};

/// Which pair of fits is applied (written to `selected` and used by `rled simulate --bounds`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FitMode {
    /// `ζ0, ξ0 ≥ 0` free: the bound holds over the whole domain `‖ē‖ ≤ r`.
    #[default]
    Full,
    /// The paper's choice `ζ0 = ξ0 = 0`: the bound is fitted, and holds, only for
    /// `‖ē‖ ≥ s_min`.
    Paper,
}

impl FitMode {
    /// `"full"` or `"paper"`.
    pub fn name(self) -> &'static str {
        match self {
            FitMode::Full => "full",
            FitMode::Paper => "paper",
        }
    }
}

/// How `rled bounds` samples and fits. All keys optional (`[bounds]` in a scenario).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoundsSettings {
    /// Fitting samples (each drawn from its own generator seeded by `(seed, index)`).
    /// 100 000 keeps `rled bounds` well under 2 s on two cores.
    pub samples: usize,
    /// Validation samples, drawn with `validation_seed` (fresh, independent of the fit).
    pub validation_samples: usize,
    /// Seed of the fitting samples.
    pub seed: u64,
    /// Seed of the validation samples; default `seed + 0x9E3779B97F4A7C15` (wrapping),
    /// so it differs from every small fitting seed.
    pub validation_seed: Option<u64>,
    /// `r`: the domain is `‖ē‖ = ‖[e; ė]‖ ≤ r` (rad, rad/s). The paper states none; 1.0
    /// covers errors far larger than any closed loop of §5 shows.
    pub error_radius: f64,
    /// `r_η`: the current perturbation `‖η‖ ≤ r_η`, A.
    pub eta_radius: f64,
    /// Largest `‖w‖` of the torque disturbance sampled into the acceleration, N·m.
    /// Default: derived from the scenario's `[disturbance]` (its peak norm; 0 for none).
    pub w_max: Option<f64>,
    /// Start of the sampled time window `[time_start, time_start + period)`, s. It matters
    /// through `ε e^{−βt}` in the robust terms: later windows have smaller `ε`, hence
    /// larger `İ_d` near `y = 0`.
    pub time_start: f64,
    /// Lower end of the domain of the paper-mode fits (`ζ0 = ξ0 = 0`): they are fitted and
    /// validated on `s_min ≤ ‖ē‖ ≤ r` only.
    pub s_min: f64,
    /// Which fits `selected` reports (and `simulate --bounds` applies).
    pub mode: FitMode,
    /// Factor `≥ 1` applied, visibly, to the fitted coefficients before validation and
    /// application. 1.0: none.
    pub safety_factor: f64,
    /// Random points `(θ, a)` for the sampled (lower) estimate of `λmax` / upper of `λmin`.
    pub lambda_samples: usize,
    /// Margin `δ` (kg·m²) added to the SDP's `λmax` (subtracted from `λmin`) before the
    /// independent re-check by eigenvalues and Cholesky; covers Clarabel's 1e-8 tolerances.
    pub sdp_margin: f64,
    /// Lower end of each joint's range, rad (default 0 for every joint).
    pub theta_min: Vec<f64>,
    /// Upper end of each joint's range, rad (default 2π for every joint: the paper's
    /// `0 ≤ θ2 ≤ 2π`).
    pub theta_max: Vec<f64>,
}

impl Default for BoundsSettings {
    fn default() -> Self {
        Self {
            samples: 100_000,
            validation_samples: 100_000,
            seed: 1,
            validation_seed: None,
            error_radius: 1.0,
            eta_radius: 1.0,
            w_max: None,
            time_start: 0.0,
            s_min: 0.05,
            mode: FitMode::Full,
            safety_factor: 1.0,
            lambda_samples: 20_000,
            sdp_margin: 1e-6,
            theta_min: Vec::new(),
            theta_max: Vec::new(),
        }
    }
}

/// Golden-ratio offset between the fitting and the default validation seed.
const VALIDATION_SEED_OFFSET: u64 = 0x9E37_79B9_7F4A_7C15;

impl BoundsSettings {
    /// The validation seed in effect.
    pub fn validation_seed(&self) -> u64 {
        self.validation_seed
            .unwrap_or(self.seed.wrapping_add(VALIDATION_SEED_OFFSET))
    }

    /// Joint ranges `(min, max)` for `n` joints (empty lists mean `[0, 2π]` each).
    pub fn joint_ranges(&self, n: usize) -> Vec<(f64, f64)> {
        (0..n)
            .map(|j| {
                (
                    self.theta_min.get(j).copied().unwrap_or(0.0),
                    self.theta_max
                        .get(j)
                        .copied()
                        .unwrap_or(std::f64::consts::TAU),
                )
            })
            .collect()
    }

    /// Check every setting for an arm with `n` joints; errors name `bounds.<field>`.
    pub fn validate(&self, n: usize) -> Result<(), SynthError> {
        for (name, v) in [
            ("samples", self.samples),
            ("validation_samples", self.validation_samples),
            ("lambda_samples", self.lambda_samples),
        ] {
            if v == 0 {
                return Err(SynthError::new(
                    format!("bounds.{name}"),
                    v,
                    "must be at least 1",
                ));
            }
        }
        positive("bounds.error_radius", self.error_radius)?;
        positive("bounds.eta_radius", self.eta_radius)?;
        if let Some(w) = self.w_max {
            non_negative("bounds.w_max", w)?;
        }
        finite("bounds.time_start", self.time_start)?;
        non_negative("bounds.time_start", self.time_start)?;
        positive("bounds.s_min", self.s_min)?;
        if self.s_min >= self.error_radius {
            return Err(SynthError::new(
                "bounds.s_min",
                self.s_min,
                format!(
                    "must be below bounds.error_radius = {} (the paper-mode domain s_min <= |e| <= r would be empty)",
                    self.error_radius
                ),
            ));
        }
        finite("bounds.safety_factor", self.safety_factor)?;
        if self.safety_factor < 1.0 {
            return Err(SynthError::new(
                "bounds.safety_factor",
                self.safety_factor,
                "must be >= 1 (it may only enlarge a bound)",
            ));
        }
        positive("bounds.sdp_margin", self.sdp_margin)?;
        for (name, list) in [
            ("theta_min", &self.theta_min),
            ("theta_max", &self.theta_max),
        ] {
            if !list.is_empty() {
                rled_synth::error::length(&format!("bounds.{name}"), list.len(), n)?;
            }
            for (j, &x) in list.iter().enumerate() {
                finite(&format!("bounds.{name}[{j}]"), x)?;
            }
        }
        for (j, (lo, hi)) in self.joint_ranges(n).into_iter().enumerate() {
            if lo >= hi {
                return Err(SynthError::new(
                    format!("bounds.theta_min[{j}]"),
                    lo,
                    format!("must be below bounds.theta_max[{j}] = {hi} (empty or reversed range)"),
                ));
            }
        }
        Ok(())
    }
}
