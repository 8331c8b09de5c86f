//! The voltage laws RB, RBL (Theorem 1) and RAL (Theorem 2), as `docs/equations.md`
//! writes them out. With `k_e = (α1 + q1² + α1² q2²)/α1 − 2α1 q2²` and
//! `k_y = 1/(4γ²) + q2²`:
//!
//! **RBL**
//! ```text
//! u1  = −α1 M ė − α1 C e − k_e e − k_y y − α2 M y − y ρΔf² / (‖y‖ ρΔf + ε1 e^{−β1 t})   (18)
//! I_d = K_N⁻¹ { M θ̈d + C θ̇d + D(θ̇) + G + u1 }                                       (9)
//! u2  = R η + K_e ė − K_Nᵀ y − α3 L η − L Lᵀ η ρId² / (‖ηᵀL‖ ρId + ε2 e^{−β2 t})      (28)
//! v   = R I_d + K_e θ̇d + u2                                                            (23)
//! ```
//! with `M`, `C`, `D`, `G` at the measured state and the *nominal* parameters.
//!
//! **RAL**, with `θ̇r = θ̇d − α1 e`, `θ̈r = θ̈d − α1 ė`:
//! ```text
//! u1  = −k_e e − k_y y − α2 λmax y − y ρΔf² / (‖y‖ ρΔf + ε1 e^{−β1 t})                  (50)
//! I_d = K_N⁻¹ { Φ(θ, θ̇, θ̈r, θ̇r) â + u1 }                                             (37)
//! dâ/dt = Proj(â, −Γ Φᵀ y)                                                              (43)
//! ```
//! and `u2`, `v` as for RBL (53), (55).
//!
//! **RB** (Dawson et al. 1992) is, as the paper says, the RBL law with `γ = ∞`: the same
//! law with the `1/(4γ²)` term of `k_y` removed (`k_y = q2²`).
//!
//! The bounding functions take `s = ‖ē‖ = ‖[eᵀ ėᵀ]‖` (docs/equations.md, correction 1):
//! `ρΔf = ζ2 s² + ζ1 s + ζ0`, `ρId = ξ4 s³ + ξ3 s² + ξ2 s + ξ1 ‖η‖ + ξ0`.

use crate::arm::{Arm, Params, Vector};
use crate::error::{SynthError, length, non_negative, positive};
use crate::lanes::{LVec, Lane};
use crate::motor::Motors;
use crate::trajectory::Reference;
use serde::{Deserialize, Serialize};

/// Which voltage law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// Dawson et al.'s robust law: RBL with `γ = ∞`.
    Rb,
    /// Robust law with L2-gain performance (Theorem 1).
    Rbl,
    /// Robust adaptive law with L2-gain performance (Theorem 2).
    Ral,
}

impl ControllerKind {
    /// All three, in the paper's order.
    pub const ALL: [ControllerKind; 3] =
        [ControllerKind::Rb, ControllerKind::Rbl, ControllerKind::Ral];

    /// The lowercase name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Rb => "rb",
            ControllerKind::Rbl => "rbl",
            ControllerKind::Ral => "ral",
        }
    }

    /// Whether the law has an attenuation level `γ` (RB has none).
    pub fn has_gamma(self) -> bool {
        !matches!(self, ControllerKind::Rb)
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The gains of all three laws, as plain data. `Default` (in [`crate::paper`], which owns
/// the paper's numbers, so that this module does not depend on it) is the paper's §5 design at
/// `γ = 0.15`; [`VoltageLaw::new`] validates them once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Gains {
    /// Weight `q1 > 0` of `e` in the penalty `z = [q1 e; q2 ė]`.
    pub q1: f64,
    /// Weight `q2 > 0` of `ė` in the penalty.
    pub q2: f64,
    /// `α1 > 0`, 1/s: the filtered error `y = ė + α1 e`.
    pub alpha1: f64,
    /// `α2 > 0`, 1/s: damping of `y` in `u1`.
    pub alpha2: f64,
    /// `α3 > 0`, 1/s: damping of the current error `η` in `u2`.
    pub alpha3: f64,
    /// `ε1 > 0`: smoothing of the robust term of `u1` (enters `ε0 = √(2 max(ε1, ε2)/min(β1, β2))`).
    pub eps1: f64,
    /// `ε2 > 0`: smoothing of the robust term of `u2`.
    pub eps2: f64,
    /// `β1 > 0`, 1/s: decay rate of `ε1 e^{−β1 t}`.
    pub beta1: f64,
    /// `β2 > 0`, 1/s: decay rate of `ε2 e^{−β2 t}`.
    pub beta2: f64,
    /// Attenuation level `γ > 0` of RBL and RAL (RB ignores it).
    pub gamma: f64,
    /// `[ζ0, ζ1, ζ2]` of `ρΔf = ζ2 s² + ζ1 s + ζ0`, all `≥ 0`.
    #[serde(deserialize_with = "crate::error::exact_array")]
    pub zeta: [f64; 3],
    /// `[ξ0, ξ1, ξ2, ξ3, ξ4]` of `ρId = ξ4 s³ + ξ3 s² + ξ2 s + ξ1 ‖η‖ + ξ0`, all `≥ 0`.
    #[serde(deserialize_with = "crate::error::exact_array")]
    pub xi: [f64; 5],
    /// `λmax` of `M(θ)` (Assumption 3), kg·m², used by RAL.
    pub lambda_max: f64,
    /// Diagonal of the adaptation gain `Γ` (one entry per parameter), used by RAL.
    pub adaptation: Vec<f64>,
    /// Lower corner of RAL's projection box `Π`, one entry per parameter.
    pub param_min: Vec<f64>,
    /// Upper corner of RAL's projection box `Π`.
    pub param_max: Vec<f64>,
}

impl Gains {
    /// `ρΔf = ζ2 s² + ζ1 s + ζ0` at `s = ‖ē‖` (docs/equations.md: the bound on ‖Δf‖), for
    /// one sample (`f64`) or several (lanes): the one home of the polynomial.
    #[inline(always)]
    pub fn rho_df<T: Lane>(&self, s: T) -> T {
        let z = &self.zeta;
        (s * z[2] + z[1]) * s + z[0]
    }

    /// `dρΔf/dt = (2 ζ2 s + ζ1) ṡ` along a motion with `ṡ = d‖ē‖/dt`.
    #[inline(always)]
    pub fn rho_df_rate<T: Lane>(&self, s: T, s_rate: T) -> T {
        let z = &self.zeta;
        (s * (2.0 * z[2]) + z[1]) * s_rate
    }

    /// `ρId = ξ4 s³ + ξ3 s² + ξ2 s + ξ1 ‖η‖ + ξ0` at `s = ‖ē‖` (the bound on ‖İ_d‖).
    #[inline(always)]
    pub fn rho_id<T: Lane>(&self, s: T, eta_norm: T) -> T {
        let x = &self.xi;
        ((s * x[4] + x[3]) * s + x[2]) * s + eta_norm * x[1] + x[0]
    }

    /// Check every gain; `p` is the number of model parameters. Fields are named
    /// `gains.<field>` in errors.
    pub fn validate(&self, p: usize) -> Result<(), SynthError> {
        for (name, x) in [
            ("q1", self.q1),
            ("q2", self.q2),
            ("alpha1", self.alpha1),
            ("alpha2", self.alpha2),
            ("alpha3", self.alpha3),
            ("eps1", self.eps1),
            ("eps2", self.eps2),
            ("beta1", self.beta1),
            ("beta2", self.beta2),
            ("gamma", self.gamma),
            ("lambda_max", self.lambda_max),
        ] {
            positive(&format!("gains.{name}"), x)?;
        }
        for (i, &z) in self.zeta.iter().enumerate() {
            non_negative(&format!("gains.zeta[{i}]"), z)?;
        }
        for (i, &x) in self.xi.iter().enumerate() {
            non_negative(&format!("gains.xi[{i}]"), x)?;
        }
        length("gains.adaptation", self.adaptation.len(), p)?;
        length("gains.param_min", self.param_min.len(), p)?;
        length("gains.param_max", self.param_max.len(), p)?;
        for i in 0..p {
            positive(&format!("gains.adaptation[{i}]"), self.adaptation[i])?;
            crate::error::finite(&format!("gains.param_min[{i}]"), self.param_min[i])?;
            crate::error::finite(&format!("gains.param_max[{i}]"), self.param_max[i])?;
            if self.param_min[i] > self.param_max[i] {
                return Err(SynthError::new(
                    format!("gains.param_min[{i}]"),
                    self.param_min[i],
                    format!(
                        "must not exceed gains.param_max[{i}] = {}",
                        self.param_max[i]
                    ),
                ));
            }
        }
        Ok(())
    }

    /// `ε = max(ε1, ε2)` of (30).
    pub fn eps(&self) -> f64 {
        self.eps1.max(self.eps2)
    }

    /// `β = min(β1, β2)` of (30).
    pub fn beta(&self) -> f64 {
        self.beta1.min(self.beta2)
    }

    /// `α = min{α1²/(α1 + q1² + α1² q2²), α2, α3}` of (30).
    pub fn alpha(&self) -> f64 {
        let a1 = self.alpha1;
        (a1 * a1 / (a1 + self.q1 * self.q1 + a1 * a1 * self.q2 * self.q2))
            .min(self.alpha2)
            .min(self.alpha3)
    }

    /// `ε0 = √(2ε/β)`: the constant of `‖z‖_T ≤ γ‖w‖_T + ε0` that the proof gives.
    pub fn eps0(&self) -> f64 {
        (2.0 * self.eps() / self.beta()).sqrt()
    }
}

/// [`LawOutput`] for `T::WIDTH` samples at once ([`VoltageLaw::step_lanes`]).
#[derive(Debug, Clone, Copy)]
pub struct LaneLawOutput<T, const N: usize, const P: usize> {
    /// Armature voltage `v`, V.
    pub v: LVec<T, N>,
    /// Desired current `I_d`, A.
    pub i_d: LVec<T, N>,
    /// Current error `η = I − I_d`, A.
    pub eta: LVec<T, N>,
    /// Position error `e`, rad.
    pub e: LVec<T, N>,
    /// Velocity error `ė`, rad/s.
    pub ed: LVec<T, N>,
    /// Filtered error `y`, rad/s.
    pub y: LVec<T, N>,
    /// `ρΔf`.
    pub rho_df: T,
    /// `ρId`.
    pub rho_id: T,
    /// RAL's unprojected update direction (zero for RB and RBL).
    pub a_hat_rate: LVec<T, P>,
}

impl<T: Lane, const N: usize, const P: usize> LaneLawOutput<T, N, P> {
    /// Lane `i` as one sample's output.
    #[inline]
    pub fn lane(&self, i: usize) -> LawOutput<N, P> {
        LawOutput {
            v: self.v.lane(i),
            i_d: self.i_d.lane(i),
            eta: self.eta.lane(i),
            e: self.e.lane(i),
            ed: self.ed.lane(i),
            y: self.y.lane(i),
            rho_df: self.rho_df.lane(i),
            rho_id: self.rho_id.lane(i),
            a_hat_rate: self.a_hat_rate.lane(i),
        }
    }
}

/// What the controller measures at a sample instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement<const N: usize> {
    /// Joint positions, rad.
    pub q: Vector<N>,
    /// Joint velocities (exact or estimated), rad/s.
    pub qd: Vector<N>,
    /// Armature currents, A.
    pub current: Vector<N>,
}

/// The controller's memory: RAL's estimate `â` (unused by RB and RBL). The simulator
/// carries it; the law itself is pure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawState<const P: usize> {
    /// Parameter estimate `â` (RAL) or the nominal parameters (RB, RBL).
    pub a_hat: Params<P>,
}

/// Everything one evaluation of the law computes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawOutput<const N: usize, const P: usize> {
    /// Armature voltage `v`, V.
    pub v: Vector<N>,
    /// Desired current `I_d`, A.
    pub i_d: Vector<N>,
    /// Current error `η = I − I_d`, A.
    pub eta: Vector<N>,
    /// Position error `e = θ − θd`, rad.
    pub e: Vector<N>,
    /// Velocity error `ė`, rad/s.
    pub ed: Vector<N>,
    /// Filtered error `y = ė + α1 e`, rad/s.
    pub y: Vector<N>,
    /// `ρΔf` at this state.
    pub rho_df: f64,
    /// `ρId` at this state.
    pub rho_id: f64,
    /// RAL's unprojected update direction `−Γ Φᵀ y` (zero for RB and RBL).
    pub a_hat_rate: Params<P>,
}

/// One of the three voltage laws bound to an arm, its motors, nominal parameters and
/// validated gains.
#[derive(Debug, Clone)]
pub struct VoltageLaw<A, const N: usize, const P: usize> {
    pub(crate) arm: A,
    pub(crate) motors: Motors<N>,
    pub(crate) kind: ControllerKind,
    pub(crate) nominal: Params<P>,
    pub(crate) gains: Gains,
    /// `k_e = (α1 + q1² + α1² q2²)/α1 − 2α1 q2²`.
    pub(crate) k_e: f64,
    /// `k_y = 1/(4γ²) + q2²` (RB: `q2²`).
    pub(crate) k_y: f64,
    pub(crate) adaptation: Params<P>,
    pub(crate) param_min: Params<P>,
    pub(crate) param_max: Params<P>,
}

impl<A: Arm<N, P>, const N: usize, const P: usize> VoltageLaw<A, N, P> {
    /// Bind a law. `nominal` is what RB and RBL believe the parameters are and RAL's
    /// initial estimate, which must lie in the projection box.
    pub fn new(
        kind: ControllerKind,
        arm: A,
        motors: Motors<N>,
        nominal: Params<P>,
        gains: Gains,
    ) -> Result<Self, SynthError> {
        gains.validate(P)?;
        let adaptation = Params::<P>::from_column_slice(&gains.adaptation);
        let param_min = Params::<P>::from_column_slice(&gains.param_min);
        let param_max = Params::<P>::from_column_slice(&gains.param_max);
        if kind == ControllerKind::Ral {
            for i in 0..P {
                if !(param_min[i] <= nominal[i] && nominal[i] <= param_max[i]) {
                    return Err(SynthError::new(
                        format!("initial estimate {}", arm.param_names()[i]),
                        nominal[i],
                        format!(
                            "RAL's initial estimate must lie in the projection box [{}, {}] (gains.param_min/param_max)",
                            param_min[i], param_max[i]
                        ),
                    ));
                }
            }
        }
        let (a1, q1, q2) = (gains.alpha1, gains.q1, gains.q2);
        let k_e = (a1 + q1 * q1 + a1 * a1 * q2 * q2) / a1 - 2.0 * a1 * q2 * q2;
        let k_y = match kind {
            ControllerKind::Rb => q2 * q2,
            _ => 1.0 / (4.0 * gains.gamma * gains.gamma) + q2 * q2,
        };
        Ok(Self {
            arm,
            motors,
            kind,
            nominal,
            gains,
            k_e,
            k_y,
            adaptation,
            param_min,
            param_max,
        })
    }

    /// Which law this is.
    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    /// The validated gains.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// The arm structure the law uses.
    pub fn arm(&self) -> &A {
        &self.arm
    }

    /// The motors the law assumes (Assumption 4: known exactly).
    pub fn motors(&self) -> &Motors<N> {
        &self.motors
    }

    /// `γ`, or `None` for RB (`γ = ∞`).
    pub fn gamma(&self) -> Option<f64> {
        self.kind.has_gamma().then_some(self.gains.gamma)
    }

    /// The nominal parameters (RB/RBL's model, RAL's initial estimate).
    pub fn nominal(&self) -> &Params<P> {
        &self.nominal
    }

    /// RAL's projection box `(a_min, a_max)`.
    pub fn param_box(&self) -> (&Params<P>, &Params<P>) {
        (&self.param_min, &self.param_max)
    }

    /// The initial controller state: `â(0) = nominal`.
    pub fn initial_state(&self) -> LawState<P> {
        LawState {
            a_hat: self.nominal,
        }
    }

    /// Evaluate the law at time `t` on a measurement, the reference at `t` and the
    /// controller state: [`VoltageLaw::step_lanes`] with one lane.
    #[inline]
    pub fn step(
        &self,
        t: f64,
        meas: &Measurement<N>,
        r: &Reference<N>,
        state: &LawState<P>,
    ) -> LawOutput<N, P> {
        let o = self.step_lanes::<f64>(
            t,
            &LVec::splat(&meas.q),
            &LVec::splat(&meas.qd),
            &LVec::splat(&meas.current),
            r,
            &LVec::splat(&state.a_hat),
        );
        o.lane(0)
    }

    /// The law for `T::WIDTH` samples at once (measurement and estimate `â` per lane; the
    /// time and the reference shared): lane `i` is bit for bit the one-lane law on lane
    /// `i`'s inputs, whatever the width. Written with lane operations in the order of the
    /// nalgebra formulation it replaced (norms by [`LVec::norm_squared_na`], products as
    /// `Arm::torque_terms_lanes` / `Arm::regressor_products_lanes` say), which the tests
    /// keep as the reference.
    #[inline(always)]
    pub fn step_lanes<T: Lane>(
        &self,
        t: f64,
        q: &LVec<T, N>,
        qd: &LVec<T, N>,
        current: &LVec<T, N>,
        r: &Reference<N>,
        a_hat: &LVec<T, P>,
    ) -> LaneLawOutput<T, N, P> {
        let g = &self.gains;
        let a1 = g.alpha1;
        // The shared scalars first: a call (libm's `exp`) amid the lane arithmetic would
        // spill every live vector register.
        let decay1 = g.eps1 * libm::exp(-g.beta1 * t);
        let decay2 = g.eps2 * libm::exp(-g.beta2 * t);
        let mut e = LVec::<T, N>::zeros();
        let mut ed = LVec::<T, N>::zeros();
        let mut y = LVec::<T, N>::zeros();
        let mut u1 = LVec::<T, N>::zeros();
        // The reference velocity `θ̇r = θ̇d − α1 e`, and `θ̈d − α1 ė`: both laws' feed-forward
        // evaluates the model there.
        let mut qd_r = LVec::<T, N>::zeros();
        let mut qdd_r = LVec::<T, N>::zeros();
        for j in 0..N {
            e[j] = q[j] - r.q[j];
            ed[j] = qd[j] - r.qd[j];
            y[j] = ed[j] + e[j] * a1;
            // The part of u1 shared by both laws.
            u1[j] = -(e[j] * self.k_e) - y[j] * self.k_y;
            qd_r[j] = T::splat(r.qd[j]) - e[j] * a1;
            qdd_r[j] = T::splat(r.qdd[j]) - ed[j] * a1;
        }
        let s = (e.norm_squared_na() + ed.norm_squared_na()).sqrt();
        let y_norm = y.norm_na();

        let (torque, a_hat_rate) = match self.kind {
            ControllerKind::Rb | ControllerKind::Rbl => {
                // Feed-forward `M θ̈d + C θ̇d + D + G` and the damping `−M(α1 ė + α2 y) −
                // C α1 e` of u1 in one product: `M φ + C ψ + D + G` with
                // `φ = θ̈d − α1 ė − α2 y`, `ψ = θ̇r`.
                let mut phi = qdd_r;
                for j in 0..N {
                    phi[j] = qdd_r[j] - y[j] * g.alpha2;
                }
                (
                    self.arm
                        .torque_terms_lanes(&LVec::splat(&self.nominal), q, qd, &phi, &qd_r),
                    LVec::<T, P>::zeros(),
                )
            }
            ControllerKind::Ral => {
                let (pa, pty) = self
                    .arm
                    .regressor_products_lanes(q, qd, &qdd_r, &qd_r, a_hat, &y);
                let damp = g.alpha2 * g.lambda_max;
                for j in 0..N {
                    u1[j] -= y[j] * damp;
                }
                let mut rate = LVec::<T, P>::zeros();
                for k in 0..P {
                    rate[k] = -(pty[k] * self.adaptation[k]);
                }
                (pa, rate)
            }
        };
        // ρId needs ‖η‖, which needs I_d, which needs all of u1: the order below matters.
        let rho_df = g.rho_df(s);
        let den1 = y_norm * rho_df + decay1;
        let f1 = rho_df * rho_df / den1;
        let m = &self.motors;
        let mut i_d = LVec::<T, N>::zeros();
        let mut eta = LVec::<T, N>::zeros();
        let mut l_eta = LVec::<T, N>::zeros();
        for j in 0..N {
            u1[j] -= y[j] * f1;
            i_d[j] = (torque[j] + u1[j]) / m.torque_constant[j];
            eta[j] = current[j] - i_d[j];
            l_eta[j] = eta[j] * m.inductance[j];
        }
        let rho_id = g.rho_id(s, eta.norm_na());
        let den2 = l_eta.norm_na() * rho_id + decay2;
        let f2 = rho_id * rho_id / den2;
        let mut v = LVec::<T, N>::zeros();
        for j in 0..N {
            let u2 = eta[j] * m.resistance[j] + ed[j] * m.back_emf[j]
                - y[j] * m.torque_constant[j]
                - l_eta[j] * g.alpha3
                - l_eta[j] * m.inductance[j] * f2;
            v[j] = i_d[j] * m.resistance[j] + m.back_emf[j] * r.qd[j] + u2;
        }
        LaneLawOutput {
            v,
            i_d,
            eta,
            e,
            ed,
            y,
            rho_df,
            rho_id,
            a_hat_rate,
        }
    }

    /// [`VoltageLaw::advance`] for `T::WIDTH` estimates at once.
    #[inline(always)]
    pub fn advance_lanes<T: Lane>(
        &self,
        a_hat: &LVec<T, P>,
        out: &LaneLawOutput<T, N, P>,
        ts: f64,
    ) -> LVec<T, P> {
        self.advance_estimate(a_hat, &out.a_hat_rate, ts)
    }

    /// RAL's update of the estimate over one period: `clamp(â + ts·rate)` to the box (the
    /// one home of the discrete projection; RB and RBL keep `â`).
    #[inline(always)]
    fn advance_estimate<T: Lane>(
        &self,
        a_hat: &LVec<T, P>,
        rate: &LVec<T, P>,
        ts: f64,
    ) -> LVec<T, P> {
        match self.kind {
            ControllerKind::Ral => {
                let mut a = *a_hat;
                for i in 0..P {
                    a[i] = (a_hat[i] + rate[i] * ts).clamp(self.param_min[i], self.param_max[i]);
                }
                a
            }
            _ => *a_hat,
        }
    }

    /// Advance the controller state by one sample period `ts` after a step: RAL's Euler
    /// step of (43) followed by clamping to the box, which is the projection operator of
    /// (42) at a sample rate (docs/equations.md, correction 4). RB and RBL have no state to advance.
    #[inline]
    pub fn advance(&self, state: &LawState<P>, out: &LawOutput<N, P>, ts: f64) -> LawState<P> {
        let a = self.advance_estimate(
            &LVec(state.a_hat.data.0[0]),
            &LVec(out.a_hat_rate.data.0[0]),
            ts,
        );
        LawState {
            a_hat: Params::<P>::from_column_slice(&a.0),
        }
    }

    /// The storage function of the proof,
    /// `V2 = ((α1 + q1² + α1² q2²)/(2α1)) ‖e‖² + ½ yᵀ M y + ½ ηᵀ L η` (+ `½ ãᵀ Γ⁻¹ ã` for RAL),
    /// evaluated with the exact state. `M` is the model the proof's error equation uses:
    /// the nominal `M` for RB/RBL (whose model error is `Δf`), the true `M` for RAL
    /// (whose model error is `ã`); `a_true` supplies the true parameters.
    ///
    /// [`VoltageLaw::storage_lanes`] with one lane.
    pub fn storage(
        &self,
        q: &Vector<N>,
        out: &LawOutput<N, P>,
        state: &LawState<P>,
        a_true: &Params<P>,
    ) -> f64 {
        let o = LaneLawOutput::<f64, N, P> {
            v: LVec::splat(&out.v),
            i_d: LVec::splat(&out.i_d),
            eta: LVec::splat(&out.eta),
            e: LVec::splat(&out.e),
            ed: LVec::splat(&out.ed),
            y: LVec::splat(&out.y),
            rho_df: out.rho_df,
            rho_id: out.rho_id,
            a_hat_rate: LVec::splat(&out.a_hat_rate),
        };
        self.storage_lanes(
            &LVec::splat(q),
            &o,
            &LVec::splat(&state.a_hat),
            &LVec::splat(a_true),
        )
    }

    /// The storage function `V2` for `T::WIDTH` samples at once (state, estimate and true
    /// parameters per lane): lane `i` is bit for bit the one-lane call, and in the order of
    /// the nalgebra formulation it replaced (kept in the tests as the reference).
    #[inline(always)]
    pub fn storage_lanes<T: Lane>(
        &self,
        q: &LVec<T, N>,
        out: &LaneLawOutput<T, N, P>,
        a_hat: &LVec<T, P>,
        a_true: &LVec<T, P>,
    ) -> T {
        let g = &self.gains;
        let a1 = g.alpha1;
        let c0 = (a1 + g.q1 * g.q1 + a1 * a1 * g.q2 * g.q2) / (2.0 * a1);
        let my = match self.kind {
            ControllerKind::Ral => self.arm.mass_products_lanes(a_true, q, &out.y),
            _ => self
                .arm
                .mass_products_lanes(&LVec::splat(&self.nominal), q, &out.y),
        };
        let mut l_eta = out.eta;
        for j in 0..N {
            l_eta[j] = out.eta[j] * self.motors.inductance[j];
        }
        let mut v2 =
            out.e.norm_squared_na() * c0 + out.y.dot_na(&my) * 0.5 + out.eta.dot_na(&l_eta) * 0.5;
        if self.kind == ControllerKind::Ral {
            let mut a_tilde = *a_hat;
            let mut scaled = *a_hat;
            for i in 0..P {
                a_tilde[i] = a_hat[i] - a_true[i];
                scaled[i] = a_tilde[i] / self.adaptation[i];
            }
            v2 += scaled.dot_na(&a_tilde) * 0.5;
        }
        v2
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::Lanes;
    use crate::trajectory::Reference;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    impl<A: Arm<N, P>, const N: usize, const P: usize> VoltageLaw<A, N, P> {
        /// The storage function in nalgebra's operations: an independent formulation the
        /// lane code must reproduce bit for bit.
        fn reference_storage(
            &self,
            q: &Vector<N>,
            out: &LawOutput<N, P>,
            state: &LawState<P>,
            a_true: &Params<P>,
        ) -> f64 {
            let g = &self.gains;
            let a1 = g.alpha1;
            let c0 = (a1 + g.q1 * g.q1 + a1 * a1 * g.q2 * g.q2) / (2.0 * a1);
            let a_m = match self.kind {
                ControllerKind::Ral => a_true,
                _ => &self.nominal,
            };
            let m = self.arm.mass_matrix(a_m, q);
            let mut v2 = c0 * out.e.norm_squared()
                + 0.5 * out.y.dot(&(m * out.y))
                + 0.5 * out.eta.dot(&self.motors.inductance.component_mul(&out.eta));
            if self.kind == ControllerKind::Ral {
                let a_tilde = state.a_hat - a_true;
                v2 += 0.5 * a_tilde.component_div(&self.adaptation).dot(&a_tilde);
            }
            v2
        }

        /// The law in nalgebra's vector operations: an independent formulation the lane
        /// code must reproduce bit for bit.
        fn reference_step(
            &self,
            t: f64,
            meas: &Measurement<N>,
            r: &Reference<N>,
            state: &LawState<P>,
        ) -> LawOutput<N, P> {
            let g = &self.gains;
            let a1 = g.alpha1;
            let e = meas.q - r.q;
            let ed = meas.qd - r.qd;
            let y = ed + e * a1;
            let s = (e.norm_squared() + ed.norm_squared()).sqrt();
            let y_norm = y.norm();

            // The part of u1 shared by both laws, and the feed-forward torque.
            let mut u1 = -(e * self.k_e) - y * self.k_y;
            // The reference velocity `θ̇r = θ̇d − α1 e`, and `θ̈d − α1 ė`: both laws' feed-forward
            // evaluates the model there.
            let qd_r = r.qd - e * a1;
            let qdd_r = r.qdd - ed * a1;
            let (torque, a_hat_rate) = match self.kind {
                ControllerKind::Rb | ControllerKind::Rbl => {
                    // Feed-forward `M θ̈d + C θ̇d + D + G` and the damping `−M(α1 ė + α2 y) −
                    // C α1 e` of u1 in one product: `M φ + C ψ + D + G` with
                    // `φ = θ̈d − α1 ė − α2 y`, `ψ = θ̇r`.
                    let phi = qdd_r - y * g.alpha2;
                    (
                        self.arm
                            .torque_terms(&self.nominal, &meas.q, &meas.qd, &phi, &qd_r),
                        Params::<P>::zeros(),
                    )
                }
                ControllerKind::Ral => {
                    let phi = self.arm.regressor(&meas.q, &meas.qd, &qdd_r, &qd_r);
                    u1 -= y * (g.alpha2 * g.lambda_max);
                    let rate = -(phi.transpose() * y).component_mul(&self.adaptation);
                    (phi * state.a_hat, rate)
                }
            };
            // ρId needs ‖η‖, which needs I_d, which needs all of u1: the order below matters.
            let rho_df = self.gains.rho_df(s);
            let den1 = y_norm * rho_df + g.eps1 * libm::exp(-g.beta1 * t);
            u1 -= y * (rho_df * rho_df / den1);

            let m = &self.motors;
            let i_d = (torque + u1).component_div(&m.torque_constant);
            let eta = meas.current - i_d;
            let rho_id = self.gains.rho_id(s, eta.norm());
            let l_eta = m.inductance.component_mul(&eta);
            let den2 = l_eta.norm() * rho_id + g.eps2 * libm::exp(-g.beta2 * t);
            let u2 = m.resistance.component_mul(&eta) + m.back_emf.component_mul(&ed)
                - m.torque_constant.component_mul(&y)
                - l_eta * g.alpha3
                - m.inductance.component_mul(&l_eta) * (rho_id * rho_id / den2);
            let v = m.resistance.component_mul(&i_d) + m.back_emf.component_mul(&r.qd) + u2;
            LawOutput {
                v,
                i_d,
                eta,
                e,
                ed,
                y,
                rho_df,
                rho_id,
                a_hat_rate,
            }
        }
    }

    fn bits<const K: usize>(v: &Vector<K>) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    fn same<const N: usize, const P: usize>(a: &LawOutput<N, P>, b: &LawOutput<N, P>) -> bool {
        bits(&a.v) == bits(&b.v)
            && bits(&a.i_d) == bits(&b.i_d)
            && bits(&a.eta) == bits(&b.eta)
            && bits(&a.y) == bits(&b.y)
            && a.rho_df.to_bits() == b.rho_df.to_bits()
            && a.rho_id.to_bits() == b.rho_id.to_bits()
            && bits(&a.a_hat_rate) == bits(&b.a_hat_rate)
    }

    /// Random states around the reference; every law on `arm`: the one-lane law, its exact
    /// `İ_d` (RAL's projection acting on some entries) and `V2` equal the nalgebra
    /// formulations, and lane `i` of an 8-wide evaluation (of the law also a 4-wide one)
    /// equals the one-lane call on lane `i`'s inputs, all bit for bit (advance too).
    fn check<A: Arm<N, P>, const N: usize, const P: usize>(arm: A, a: Params<P>, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        fn rand_vec<const N: usize>(rng: &mut ChaCha8Rng, s: f64) -> Vector<N> {
            Vector::<N>::from_fn(|_, _| (rng.random::<f64>() * 2.0 - 1.0) * s)
        }
        let motors = Motors::<N>::new(
            "m",
            &[0.016; N].map(|x| x * 1.3),
            &[7.5; N],
            &[0.5; N],
            &[0.45; N],
        )
        .unwrap();
        let gains = Gains {
            adaptation: vec![0.01; P],
            param_min: a.iter().map(|x| x - 0.3 * x.abs() - 0.01).collect(),
            param_max: a.iter().map(|x| x + 0.3 * x.abs() + 0.01).collect(),
            ..crate::paper::gains()
        };
        let mut projected = 0;
        for kind in ControllerKind::ALL {
            let law = VoltageLaw::new(kind, arm.clone(), motors, a, gains.clone()).unwrap();
            for _ in 0..40 {
                let t = rng.random::<f64>() * 10.0;
                let r = Reference {
                    q: rand_vec(&mut rng, 1.5),
                    qd: rand_vec(&mut rng, 2.0),
                    qdd: rand_vec(&mut rng, 5.0),
                    qddd: rand_vec(&mut rng, 10.0),
                };
                let ins: Vec<(Measurement<N>, LawState<P>)> = (0..8)
                    .map(|_| {
                        let m = Measurement {
                            q: r.q + rand_vec(&mut rng, 0.3),
                            qd: r.qd + rand_vec(&mut rng, 1.0),
                            current: rand_vec(&mut rng, 2.0),
                        };
                        // Some entries on the box's faces, where RAL's projection acts.
                        let a_hat = Params::<P>::from_fn(|i, _| {
                            let (lo, hi) = (gains.param_min[i], gains.param_max[i]);
                            match rng.random_range(0..6) {
                                0 => lo,
                                1 => hi,
                                _ => lo + (hi - lo) * rng.random::<f64>(),
                            }
                        });
                        (m, LawState { a_hat })
                    })
                    .collect();
                // The plant's acceleration and true parameters, per lane.
                let qdds: Vec<Vector<N>> = (0..8).map(|_| rand_vec(&mut rng, 8.0)).collect();
                let a_trues: Vec<Params<P>> = (0..8)
                    .map(|_| a.map(|x| x * (1.0 + 0.2 * (rng.random::<f64>() - 0.5))))
                    .collect();
                let lanes8 = |f: &dyn Fn(&(Measurement<N>, LawState<P>)) -> Vector<N>| {
                    LVec::<Lanes<8>, N>::from_lanes(&ins.iter().map(f).collect::<Vec<_>>())
                };
                let a8 = LVec::<Lanes<8>, P>::from_lanes(
                    &ins.iter().map(|i| i.1.a_hat).collect::<Vec<_>>(),
                );
                let o8 = law.step_lanes(
                    t,
                    &lanes8(&|i| i.0.q),
                    &lanes8(&|i| i.0.qd),
                    &lanes8(&|i| i.0.current),
                    &r,
                    &a8,
                );
                let adv8 = law.advance_lanes(&a8, &o8, 1e-3);
                let rate8 = crate::rate::desired_current_rate_lanes(
                    &law,
                    t,
                    &lanes8(&|i| i.0.q),
                    &lanes8(&|i| i.0.qd),
                    &lanes8(&|i| i.0.current),
                    &r,
                    &a8,
                    &LVec::from_lanes(&qdds),
                );
                let true8 = LVec::<Lanes<8>, P>::from_lanes(&a_trues);
                let v2_8 = law.storage_lanes(&lanes8(&|i| i.0.q), &o8, &a8, &true8);
                let first4 = &ins[..4];
                let l4 = |f: &dyn Fn(&(Measurement<N>, LawState<P>)) -> Vector<N>| {
                    LVec::<Lanes<4>, N>::from_lanes(&first4.iter().map(f).collect::<Vec<_>>())
                };
                let o4 = law.step_lanes(
                    t,
                    &l4(&|i| i.0.q),
                    &l4(&|i| i.0.qd),
                    &l4(&|i| i.0.current),
                    &r,
                    &LVec::<Lanes<4>, P>::from_lanes(
                        &first4.iter().map(|i| i.1.a_hat).collect::<Vec<_>>(),
                    ),
                );
                for (l, (m, st)) in ins.iter().enumerate() {
                    let one = law.step(t, m, &r, st);
                    let reference = law.reference_step(t, m, &r, st);
                    assert!(same(&one, &reference), "{kind}: one lane vs nalgebra");
                    let lane = o8.lane(l);
                    assert!(same(&lane, &one), "{kind}: lane {l} of 8");
                    if l < 4 {
                        assert_eq!(bits(&o4.v.lane(l)), bits(&one.v), "{kind}: lane {l} of 4");
                    }
                    let adv = law.advance(st, &one, 1e-3);
                    assert_eq!(bits(&adv8.lane(l)), bits(&adv.a_hat), "{kind}: advance");
                    // The exact İ_d and the storage function, likewise.
                    let rate = crate::rate::desired_current_rate(&law, t, m, &r, st, &qdds[l]);
                    let rate_ref =
                        crate::rate::reference::desired_current_rate(&law, t, m, &r, st, &qdds[l]);
                    assert!(same(&rate.out, &rate_ref.out), "{kind}: rate's law output");
                    assert_eq!(
                        bits(&rate.i_d_rate),
                        bits(&rate_ref.i_d_rate),
                        "{kind}: İ_d, one lane vs nalgebra"
                    );
                    assert_eq!(
                        bits(&rate.a_hat_rate),
                        bits(&rate_ref.a_hat_rate),
                        "{kind}: projected rate, one lane vs nalgebra"
                    );
                    assert_eq!(
                        bits(&rate8.i_d_rate.lane(l)),
                        bits(&rate.i_d_rate),
                        "{kind}: İ_d, lane {l} of 8"
                    );
                    assert_eq!(
                        bits(&rate8.a_hat_rate.lane(l)),
                        bits(&rate.a_hat_rate),
                        "{kind}: projected rate, lane {l} of 8"
                    );
                    let v2 = law.storage(&m.q, &one, st, &a_trues[l]);
                    let v2_ref = law.reference_storage(&m.q, &one, st, &a_trues[l]);
                    assert_eq!(v2.to_bits(), v2_ref.to_bits(), "{kind}: V2 vs nalgebra");
                    assert_eq!(v2_8.lane(l).to_bits(), v2.to_bits(), "{kind}: V2, lane {l}");
                    if kind == ControllerKind::Ral {
                        projected += (0..P)
                            .filter(|&i| rate.a_hat_rate[i] == 0.0 && one.a_hat_rate[i] != 0.0)
                            .count();
                    }
                }
            }
        }
        assert!(
            projected > 20,
            "the projection must act in some lanes ({projected})"
        );
    }

    #[test]
    fn lanes_give_the_nalgebra_law_bit_for_bit_on_the_paper_arm() {
        check(
            crate::TwoLinkHorizontal,
            crate::paper::params_at_payload(0.1),
            1,
        );
    }

    fn example(name: &str) -> String {
        std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../examples")
                .join(name),
        )
        .unwrap()
    }

    #[test]
    fn lanes_give_the_nalgebra_law_bit_for_bit_on_chains() {
        // The chains' lanes fall back to one scalar call per lane for the model terms; the
        // law's own arithmetic (norms of 3- and 6-vectors) is in lanes.
        let g = nalgebra::Vector3::new(0.0, 0.0, -9.81);
        let arm3 = crate::urdf::load::<3, 33>(&example("arm3.urdf"), g).unwrap();
        check(arm3.chain, arm3.params, 2);
        let arm6 = crate::urdf::load::<6, 66>(&example("arm6.urdf"), g).unwrap();
        check(arm6.chain, arm6.params, 3);
    }
}
