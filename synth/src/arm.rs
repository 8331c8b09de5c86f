//! The manipulator model: `M(θ) θ̈ + C(θ, θ̇) θ̇ + D(θ̇) + G(θ) + w = K_N I` (paper (1)).
//!
//! An [`Arm`] is the *structure* of a manipulator; its dynamic parameters `a` are passed
//! to every call, because the plant, the nominal controller and RAL's estimate all use the
//! same structure with different parameters. Property 3 of the paper (linearity in `a`)
//! makes this split exact: `M φ + C ψ + D(θ̇) + G = Φ(θ, θ̇, φ, ψ) a`.

use nalgebra::{SMatrix, SVector};

/// A joint-space vector (rad, rad/s, N·m, A or V, depending on use).
pub type Vector<const N: usize> = SVector<f64, N>;
/// An `N × N` joint-space matrix.
pub type Matrix<const N: usize> = SMatrix<f64, N, N>;
/// The dynamic-parameter vector `a` (paper (34), (57)).
pub type Params<const P: usize> = SVector<f64, P>;
/// The regressor `Φ ∈ R^{N×P}` of Property 3.
pub type Regressor<const N: usize, const P: usize> = SMatrix<f64, N, P>;

/// The model terms at one state, computed together so that shared trigonometry is done once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms<const N: usize> {
    /// Inertia matrix `M(θ)`, kg·m².
    pub m: Matrix<N>,
    /// Coriolis/centripetal matrix `C(θ, θ̇)` with `Ṁ − 2C` skew-symmetric, kg·m²/s.
    pub c: Matrix<N>,
    /// Friction torque `D(θ̇)`, N·m.
    pub d: Vector<N>,
    /// Gravity torque `G(θ)`, N·m.
    pub g: Vector<N>,
}

/// How `M(θ)` depends on the configuration and the parameters, which decides how
/// `rled-bounds` can compute `λmin`/`λmax` of `M` over a joint range and a parameter box.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum InertiaStructure {
    /// `M` depends on `θ` only through `cos θ_j` of the listed joints, affinely in each of
    /// them and in each parameter separately (multi-affine). Then `λmax` (convex in each
    /// coordinate) and `λmin` (concave) attain their extremes at the vertices
    /// `θ_j ∈ {0, π}` × the vertices of the parameter box.
    MultiAffineInCos {
        /// Joints whose cosine enters `M` (0-based).
        joints: Vec<usize>,
    },
    /// No structure known: sample and bound.
    General,
}

/// A rigid serial manipulator with `N` joints and `P` dynamic parameters.
///
/// Implementations are pure: every method is a function of its arguments (Drake's
/// "the System is const"); the simulator owns time and state.
pub trait Arm<const N: usize, const P: usize>: Clone + Send + Sync + std::fmt::Debug {
    /// Inertia matrix `M(θ)`, symmetric positive-definite for parameters in the model's domain.
    fn mass_matrix(&self, a: &Params<P>, q: &Vector<N>) -> Matrix<N>;

    /// Coriolis/centripetal matrix `C(θ, θ̇)`, chosen so that `Ṁ − 2C` is skew-symmetric
    /// (Property 2).
    fn coriolis_matrix(&self, a: &Params<P>, q: &Vector<N>, qd: &Vector<N>) -> Matrix<N>;

    /// Friction torque `D(θ̇)`.
    fn friction(&self, a: &Params<P>, qd: &Vector<N>) -> Vector<N>;

    /// Gravity torque `G(θ)`.
    fn gravity_torque(&self, a: &Params<P>, q: &Vector<N>) -> Vector<N>;

    /// The regressor `Φ(θ, θ̇, φ, ψ)` with `M(θ)φ + C(θ, θ̇)ψ + D(θ̇) + G(θ) = Φ a`.
    fn regressor(
        &self,
        q: &Vector<N>,
        qd: &Vector<N>,
        phi: &Vector<N>,
        psi: &Vector<N>,
    ) -> Regressor<N, P>;

    /// How `M` depends on `θ` and `a` (see [`InertiaStructure`]).
    fn inertia_structure(&self) -> InertiaStructure {
        InertiaStructure::General
    }

    /// Names of the parameters, in the order of `a`, for reports.
    fn param_names(&self) -> [&'static str; P];

    /// All four terms at once; implementations override it to share trigonometry.
    fn terms(&self, a: &Params<P>, q: &Vector<N>, qd: &Vector<N>) -> Terms<N> {
        Terms {
            m: self.mass_matrix(a, q),
            c: self.coriolis_matrix(a, q, qd),
            d: self.friction(a, qd),
            g: self.gravity_torque(a, q),
        }
    }

    /// Forward dynamics `θ̈ = M⁻¹ (τ − C θ̇ − D − G)`, or `None` if `M` is not positive-definite
    /// at this point (a parameter vector outside the physical domain).
    fn forward_dynamics(
        &self,
        a: &Params<P>,
        q: &Vector<N>,
        qd: &Vector<N>,
        tau: &Vector<N>,
    ) -> Option<Vector<N>> {
        let t = self.terms(a, q, qd);
        let rhs = tau - t.c * qd - t.d - t.g;
        t.m.cholesky().map(|ch| ch.solve(&rhs))
    }
}
