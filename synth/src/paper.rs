//! The constants of the paper's experiment (§5), in exactly one place. Everything else —
//! the default scenario, `examples/paper.toml`, tests and benchmarks — takes them from here.

use crate::arm::{Params, Vector};
use crate::law::Gains;
use crate::motor::Motors;
use crate::trajectory::Sinusoid;
use std::f64::consts::PI;

/// Table 1: link masses `m1`, `m2`, kg (documentation; the dynamics use Table 2).
pub const LINK_MASS: [f64; 2] = [1.8970, 0.253];
/// Table 1: link lengths `l1`, `l2`, m (documentation; the dynamics use Table 2).
pub const LINK_LENGTH: [f64; 2] = [0.32, 0.23];
/// Table 1: armature inductances `L1`, `L2`, H.
pub const INDUCTANCE: [f64; 2] = [0.016, 0.003];
/// Table 1: armature resistances `R1`, `R2`, Ω.
pub const RESISTANCE: [f64; 2] = [7.5, 8.9];
/// Table 1: back-EMF constants `K_e1`, `K_e2`, V·s/rad.
pub const BACK_EMF: [f64; 2] = [0.4994, 0.0859];
/// Table 1: torque constants `K_N1`, `K_N2`, N·m/A.
pub const TORQUE_CONSTANT: [f64; 2] = [0.5017, 0.0854];

/// Table 2: `a(0 g) = [j1, j2, j3, d1, d2]` identified with no payload — the nominal
/// parameters of RB and RBL and RAL's initial estimate. kg·m² and N·m·s/rad.
pub const PARAMS_EMPTY: [f64; 5] = [0.1894, 0.0047, 0.0063, 0.0215, 0.0024];
/// Table 2: `a(250 g)`, identified with the 250 g payload — the plant's true parameters.
pub const PARAMS_LOADED: [f64; 5] = [0.2285, 0.0275, 0.0311, 0.0471, 0.0189];
/// The payload at which [`PARAMS_LOADED`] was identified, kg.
pub const PAYLOAD_MAX: f64 = 0.25;

/// RAL's projection box (§5): `a_min = PARAM_MIN_FACTOR ∘ a(250 g)`.
pub const PARAM_MIN_FACTOR: [f64; 5] = [0.5, 0.15, 0.2, 0.4, 0.1];
/// RAL's projection box (§5): `a_max = PARAM_MAX_FACTOR ∘ a(250 g)`.
pub const PARAM_MAX_FACTOR: [f64; 5] = [1.5, 1.85, 1.8, 1.6, 1.9];

/// (64): amplitude of `θd = amplitude · sin(2π f t)`, rad.
pub const TRAJECTORY_AMPLITUDE: [f64; 2] = [PI / 4.0, -PI / 4.0];
/// (64): `f = 0.4 Hz` (`ω = 0.8π rad/s`).
pub const TRAJECTORY_FREQUENCY_HZ: f64 = 0.4;

/// (65): amplitude of the torque disturbance `w = amplitude · sin(2π f t)`, N·m.
pub const DISTURBANCE_AMPLITUDE: [f64; 2] = [1.0, 0.1];
/// (65): `f = 0.75 Hz` (`ω = 1.5π rad/s`).
pub const DISTURBANCE_FREQUENCY_HZ: f64 = 0.75;

/// §5: the attenuation levels tested for RBL and RAL.
pub const GAMMAS: [f64; 3] = [1.0, 0.3, 0.15];
/// §5: the sampling period, s.
pub const SAMPLE_PERIOD: f64 = 1e-3;
/// §5: `λmax = 0.3295`, the largest eigenvalue of `M(θ)` with `a(250 g)`, `θ2 ∈ [0, 2π]`.
pub const LAMBDA_MAX: f64 = 0.3295;

/// The parameters of a point payload of mass `m` kg, affine in `m` (docs/equations.md, "The experiment of §5"):
/// `a(m) = a(0) + (m / 0.25 kg) (a(250) − a(0))`.
pub fn params_at_payload(m: f64) -> Params<5> {
    let a0 = Params::<5>::from(PARAMS_EMPTY);
    let a1 = Params::<5>::from(PARAMS_LOADED);
    a0 + (a1 - a0) * (m / PAYLOAD_MAX)
}

/// The paper's two motors (Table 1).
pub fn motors() -> Motors<2> {
    Motors {
        inductance: Vector::<2>::from(INDUCTANCE),
        resistance: Vector::<2>::from(RESISTANCE),
        back_emf: Vector::<2>::from(BACK_EMF),
        torque_constant: Vector::<2>::from(TORQUE_CONSTANT),
    }
}

/// The reference trajectory (64).
pub fn trajectory() -> Sinusoid<2> {
    Sinusoid {
        amplitude: Vector::<2>::from(TRAJECTORY_AMPLITUDE),
        offset: Vector::<2>::zeros(),
        omega: 2.0 * PI * TRAJECTORY_FREQUENCY_HZ,
    }
}

impl Default for Gains {
    /// [`gains`]: the paper's §5 design.
    fn default() -> Self {
        gains()
    }
}

/// The §5 gains with `γ = 0.15` (the paper's headline design).
pub fn gains() -> Gains {
    let loaded = PARAMS_LOADED;
    Gains {
        q1: 1.0,
        q2: 1.0,
        alpha1: 10.0,
        alpha2: 10.0,
        alpha3: 10.0,
        eps1: 0.01,
        eps2: 0.01,
        beta1: 1.0,
        beta2: 1.0,
        gamma: 0.15,
        zeta: [0.0, 10.0, 1.0],
        xi: [0.0, 1.0, 10.0, 15.0, 25.0],
        lambda_max: LAMBDA_MAX,
        // docs/equations.md, correction 5: Γ is 5×5; the paper's diag{0.01, 0.01} means 0.01·I₅.
        adaptation: vec![0.01; 5],
        param_min: (0..5).map(|i| PARAM_MIN_FACTOR[i] * loaded[i]).collect(),
        param_max: (0..5).map(|i| PARAM_MAX_FACTOR[i] * loaded[i]).collect(),
    }
}
