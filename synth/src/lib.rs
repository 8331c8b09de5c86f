//! `rled-synth`: the models and control laws of Ishii, Shen and Qu, *Lyapunov recursive
//! design of robust adaptive tracking control with L2-gain performance for
//! electrically-driven robot manipulators* (read `docs/equations.md` for the
//! corrected equations).
//!
//! * [`arm`] — the manipulator model trait ([`Arm`]): inertia `M(θ)`, Coriolis matrix
//!   `C(θ, θ̇)` with `Ṁ − 2C` skew-symmetric, friction `D(θ̇)`, gravity `G(θ)` and the
//!   regressor `Φ` with `Mφ + Cψ + D + G = Φ a` (Property 3).
//! * [`two_link`] — the paper's horizontal two-link arm (§5, (56), (57)).
//! * [`motor`] — armature-controlled DC motors, one per joint.
//! * [`friction`] — Coulomb friction the controller does not model (the plant's).
//! * [`trajectory`] — reference trajectories with three derivatives.
//! * [`law`] — the RB, RBL (Theorem 1) and RAL (Theorem 2) voltage laws.
//! * [`lanes`] — several samples per SIMD register ([`lanes::Lane`]) and the one
//!   `sin_cos` every path uses.
//! * [`paper`] — the paper's constants, in exactly one place.
//!
//! Units are SI throughout: rad, rad/s, N·m, kg·m², A, V, Ω, H, s.

pub mod arm;
pub mod chain;
pub mod dh;
pub mod dual;
pub mod error;
pub mod friction;
pub mod lanes;
pub mod law;
pub mod motor;
pub mod paper;
pub mod rate;
pub mod spatial;
pub mod trajectory;
pub mod two_link;
pub mod urdf;
pub mod vertical;

pub use arm::{Arm, InertiaStructure, Matrix, Params, Regressor, Terms, Vector};
pub use error::SynthError;
pub use friction::Coulomb;
pub use law::{ControllerKind, Gains, LawOutput, LawState, Measurement, VoltageLaw};
pub use motor::Motors;
pub use trajectory::{Reference, Sinusoid, Trajectory};
pub use two_link::TwoLinkHorizontal;
pub use vertical::{TwoLinkPhysical, TwoLinkVertical};
