//! The manipulator model: `M(θ) θ̈ + C(θ, θ̇) θ̇ + D(θ̇) + G(θ) + w = K_N I` (paper (1)).
//!
//! An [`Arm`] is the *structure* of a manipulator; its dynamic parameters `a` are passed
//! to every call, because the plant, the nominal controller and RAL's estimate all use the
//! same structure with different parameters. Property 3 of the paper (linearity in `a`)
//! makes this split exact: `M φ + C ψ + D(θ̇) + G = Φ(θ, θ̇, φ, ψ) a`.

use crate::lanes::{LVec, Lane, LaneMask};
use nalgebra::{SMatrix, SVector};

/// A joint-space vector (rad, rad/s, N·m, A or V, depending on use).
pub type Vector<const N: usize> = SVector<f64, N>;
/// An `N × N` joint-space matrix.
pub type Matrix<const N: usize> = SMatrix<f64, N, N>;
/// The dynamic-parameter vector `a` (paper (34), (57)).
pub type Params<const P: usize> = SVector<f64, P>;
/// The regressor `Φ ∈ R^{N×P}` of Property 3.
pub type Regressor<const N: usize, const P: usize> = SMatrix<f64, N, P>;

/// Step (in s) of the default central-difference `*_rate` methods of [`Arm`].
pub const RATE_STEP: f64 = 1e-6;

/// `(sin x, cos x)` with one shared range reduction: the project's own polynomial
/// [`crate::lanes::sin_cos`] (within 1 ulp of musl's `sincos`), so that the simulator's
/// scalar path and every lane width give the same bits on every platform and CPU.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    crate::lanes::sin_cos(x)
}

/// Solve `M x = b` for a symmetric positive-definite `M` by Cholesky (`M = L Lᵀ`, lower
/// triangle read), or `None` if `M` is not numerically positive-definite (a pivot that is
/// not positive and finite). Written out for the simulator's inner loop: for six joints
/// it takes a third of the time of nalgebra's general `cholesky().solve()`.
#[inline]
pub fn solve_spd<const N: usize>(m: &Matrix<N>, b: &Vector<N>) -> Option<Vector<N>> {
    let (x, ok) = solve_spd_lanes::<f64, N>(m, &LVec(b.data.0[0]));
    ok.then(|| Vector::<N>::from_column_slice(&x.0))
}

/// [`solve_spd`] for `T::WIDTH` systems at once, with the mask of the lanes where `M` is
/// positive-definite (elsewhere `x` is unspecified). Lane `i` is bit for bit the scalar
/// solve of lane `i`: a lane whose pivot fails goes on with pivot 1, which no other lane
/// sees.
#[inline(always)]
pub fn solve_spd_lanes<T: Lane, const N: usize>(
    m: &SMatrix<T, N, N>,
    b: &LVec<T, N>,
) -> (LVec<T, N>, T::Mask) {
    cholesky_solve(|i, j| m[(i, j)], b)
}

/// [`solve_spd_lanes`] with `M`'s lower triangle read through `m(i, j)`, `i ≥ j`.
#[inline(always)]
pub(crate) fn cholesky_solve<T: Lane, const N: usize>(
    m: impl Fn(usize, usize) -> T,
    b: &LVec<T, N>,
) -> (LVec<T, N>, T::Mask) {
    let mut l = [[T::splat(0.0); N]; N];
    let mut inv_diag = [T::splat(0.0); N];
    let mut ok = T::Mask::splat(true);
    for j in 0..N {
        let mut d = m(j, j);
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        let good = d.gt(T::splat(0.0)) & d.is_finite();
        ok = ok & good;
        let d = T::select(good, d, T::splat(1.0));
        let ljj = d.sqrt();
        let inv = T::splat(1.0) / ljj;
        inv_diag[j] = inv;
        l[j][j] = ljj;
        for i in j + 1..N {
            let mut v = m(i, j);
            for k in 0..j {
                v -= l[i][k] * l[j][k];
            }
            l[i][j] = v * inv;
        }
    }
    // L y = b, then Lᵀ x = y.
    let mut y = [T::splat(0.0); N];
    for i in 0..N {
        let mut v = b[i];
        for k in 0..i {
            v -= l[i][k] * y[k];
        }
        y[i] = v * inv_diag[i];
    }
    let mut x = LVec::<T, N>::zeros();
    for i in (0..N).rev() {
        let mut v = y[i];
        for k in i + 1..N {
            v -= l[k][i] * x[k];
        }
        x[i] = v * inv_diag[i];
    }
    (x, ok)
}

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

    /// Constants `K_j` with `|λ(M(θ)) − λ(M(θ'))| ≤ Σ_j K_j |θ_j − θ'_j|` for every
    /// eigenvalue ordering λ (λmax, λmin) and all `θ, θ'`, at parameters `a`: a certified
    /// Lipschitz bound that lets `rled-bounds` turn a grid of samples into a bound when
    /// `M` has no vertex structure. `None` when the model provides none.
    fn inertia_lipschitz(&self, _a: &Params<P>) -> Option<Vector<N>> {
        None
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

    /// `M(θ) φ + C(θ, θ̇) ψ + D(θ̇) + G(θ)` — the product `Φ(θ, θ̇, φ, ψ) a` of Property 3
    /// without forming `Φ`. The laws need exactly this sum (RB/RBL's feed-forward and
    /// damping terms in one), and a chain computes it with one Newton–Euler pass instead of
    /// building `M` and `C`. The default is built from [`Arm::terms`].
    fn torque_terms(
        &self,
        a: &Params<P>,
        q: &Vector<N>,
        qd: &Vector<N>,
        phi: &Vector<N>,
        psi: &Vector<N>,
    ) -> Vector<N> {
        let t = self.terms(a, q, qd);
        t.m * phi + t.c * psi + t.d + t.g
    }

    /// Whether the `*_rate` methods below are exact derivatives (an implementation that
    /// overrides them with analytic formulas says `true`). The defaults are central
    /// differences along the motion, accurate to about 1e-7 relative.
    fn has_exact_rates(&self) -> bool {
        false
    }

    /// `Ṁ = (d/dt) M(θ(t))` along a motion with velocity `θ̇`.
    fn mass_matrix_rate(&self, a: &Params<P>, q: &Vector<N>, qd: &Vector<N>) -> Matrix<N> {
        let h = RATE_STEP;
        (self.mass_matrix(a, &(q + qd * h)) - self.mass_matrix(a, &(q - qd * h))) / (2.0 * h)
    }

    /// `Ċ = (d/dt) C(θ(t), θ̇(t))` along a motion with velocity `θ̇` and acceleration `θ̈`.
    fn coriolis_matrix_rate(
        &self,
        a: &Params<P>,
        q: &Vector<N>,
        qd: &Vector<N>,
        qdd: &Vector<N>,
    ) -> Matrix<N> {
        let h = RATE_STEP;
        (self.coriolis_matrix(a, &(q + qd * h), &(qd + qdd * h))
            - self.coriolis_matrix(a, &(q - qd * h), &(qd - qdd * h)))
            / (2.0 * h)
    }

    /// `Ḋ = (d/dt) D(θ̇(t))` along a motion with acceleration `θ̈`.
    fn friction_rate(&self, a: &Params<P>, qd: &Vector<N>, qdd: &Vector<N>) -> Vector<N> {
        let h = RATE_STEP;
        (self.friction(a, &(qd + qdd * h)) - self.friction(a, &(qd - qdd * h))) / (2.0 * h)
    }

    /// `Ġ = (d/dt) G(θ(t))` along a motion with velocity `θ̇`.
    fn gravity_torque_rate(&self, a: &Params<P>, q: &Vector<N>, qd: &Vector<N>) -> Vector<N> {
        let h = RATE_STEP;
        (self.gravity_torque(a, &(q + qd * h)) - self.gravity_torque(a, &(q - qd * h))) / (2.0 * h)
    }

    /// `Φ̇ = (d/dt) Φ(θ(t), θ̇(t), φ(t), ψ(t))` along a motion (`θ̇`, `θ̈`) with the rates
    /// `φ̇`, `ψ̇` of the two vector arguments, so that
    /// `(d/dt)[M φ + C ψ + D + G] = Φ̇ a` for constant `a`.
    ///
    /// The default builds each column from the rates above by Property 3 (every term is
    /// linear in `a`, so column `i` is the rate of the terms at the unit parameter `eᵢ`):
    /// exact whenever those rates are.
    #[allow(clippy::too_many_arguments)]
    fn regressor_rate(
        &self,
        q: &Vector<N>,
        qd: &Vector<N>,
        qdd: &Vector<N>,
        phi: &Vector<N>,
        phi_rate: &Vector<N>,
        psi: &Vector<N>,
        psi_rate: &Vector<N>,
    ) -> Regressor<N, P> {
        let mut out = Regressor::<N, P>::zeros();
        for i in 0..P {
            let mut e = Params::<P>::zeros();
            e[i] = 1.0;
            let col = self.mass_matrix_rate(&e, q, qd) * phi
                + self.mass_matrix(&e, q) * phi_rate
                + self.coriolis_matrix_rate(&e, q, qd, qdd) * psi
                + self.coriolis_matrix(&e, q, qd) * psi_rate
                + self.friction_rate(&e, qd, qdd)
                + self.gravity_torque_rate(&e, q, qd);
            out.set_column(i, &col);
        }
        out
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
        solve_spd(&t.m, &rhs)
    }

    /// [`Arm::torque_terms`] for `T::WIDTH` samples at once: lane `i` is bit for bit the
    /// scalar call on lane `i`'s inputs. The default makes one scalar call per lane; the
    /// closed forms override it with lane arithmetic.
    #[inline(always)]
    fn torque_terms_lanes<T: Lane>(
        &self,
        a: &LVec<T, P>,
        q: &LVec<T, N>,
        qd: &LVec<T, N>,
        phi: &LVec<T, N>,
        psi: &LVec<T, N>,
    ) -> LVec<T, N> {
        let mut out = LVec::<T, N>::zeros();
        for i in 0..T::WIDTH {
            let t = self.torque_terms(
                &a.lane(i),
                &q.lane(i),
                &qd.lane(i),
                &phi.lane(i),
                &psi.lane(i),
            );
            out.set_lane(i, &t);
        }
        out
    }

    /// `(Φ a, Φᵀ y)` with `Φ = Φ(θ, θ̇, φ, ψ)` ([`Arm::regressor`]) for `T::WIDTH` samples at
    /// once, each product in nalgebra's order (`Φ * a`, `Φ.transpose() * y`): what RAL needs
    /// of the regressor, without forming it per lane. Lane `i` is bit for bit the scalar
    /// products on lane `i`'s inputs; the default makes one scalar call per lane.
    #[inline(always)]
    fn regressor_products_lanes<T: Lane>(
        &self,
        q: &LVec<T, N>,
        qd: &LVec<T, N>,
        phi: &LVec<T, N>,
        psi: &LVec<T, N>,
        a: &LVec<T, P>,
        y: &LVec<T, N>,
    ) -> (LVec<T, N>, LVec<T, P>) {
        let mut pa = LVec::<T, N>::zeros();
        let mut pty = LVec::<T, P>::zeros();
        for i in 0..T::WIDTH {
            let r = self.regressor(&q.lane(i), &qd.lane(i), &phi.lane(i), &psi.lane(i));
            pa.set_lane(i, &(r * a.lane(i)));
            pty.set_lane(i, &(r.transpose() * y.lane(i)));
        }
        (pa, pty)
    }

    /// `M(θ) v` for `T::WIDTH` samples at once, in nalgebra's order (`mass_matrix * v`):
    /// the storage function's `yᵀ M y` needs it. Lane `i` is bit for bit the scalar product
    /// on lane `i`'s inputs; the default makes one scalar call per lane.
    #[inline(always)]
    fn mass_products_lanes<T: Lane>(
        &self,
        a: &LVec<T, P>,
        q: &LVec<T, N>,
        v: &LVec<T, N>,
    ) -> LVec<T, N> {
        let mut out = LVec::<T, N>::zeros();
        for i in 0..T::WIDTH {
            out.set_lane(i, &(self.mass_matrix(&a.lane(i), &q.lane(i)) * v.lane(i)));
        }
        out
    }

    /// `Φ̇ a` with `Φ̇` = [`Arm::regressor_rate`], for `T::WIDTH` samples at once, in
    /// nalgebra's order (`regressor_rate * a`): the exact `İ_d` needs it. Lane `i` is bit
    /// for bit the scalar product on lane `i`'s inputs; the default makes one scalar call
    /// per lane.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn regressor_rate_products_lanes<T: Lane>(
        &self,
        q: &LVec<T, N>,
        qd: &LVec<T, N>,
        qdd: &LVec<T, N>,
        phi: &LVec<T, N>,
        phi_rate: &LVec<T, N>,
        psi: &LVec<T, N>,
        psi_rate: &LVec<T, N>,
        a: &LVec<T, P>,
    ) -> LVec<T, N> {
        let mut out = LVec::<T, N>::zeros();
        for i in 0..T::WIDTH {
            let rate = self.regressor_rate(
                &q.lane(i),
                &qd.lane(i),
                &qdd.lane(i),
                &phi.lane(i),
                &phi_rate.lane(i),
                &psi.lane(i),
                &psi_rate.lane(i),
            );
            out.set_lane(i, &(rate * a.lane(i)));
        }
        out
    }

    /// [`Arm::forward_dynamics`] for `T::WIDTH` samples at once (parameters and state per
    /// lane), with the mask of the lanes where `M` is positive-definite; elsewhere the
    /// acceleration is unspecified. Lane `i` is bit for bit the scalar call on lane `i`'s
    /// inputs. The default makes one scalar call per lane; the closed forms override it
    /// with lane arithmetic.
    #[inline(always)]
    fn forward_dynamics_lanes<T: Lane>(
        &self,
        a: &LVec<T, P>,
        q: &LVec<T, N>,
        qd: &LVec<T, N>,
        tau: &LVec<T, N>,
    ) -> (LVec<T, N>, T::Mask) {
        let mut out = LVec::<T, N>::zeros();
        let mut ok = T::Mask::splat(true);
        for i in 0..T::WIDTH {
            match self.forward_dynamics(&a.lane(i), &q.lane(i), &qd.lane(i), &tau.lane(i)) {
                Some(x) => out.set_lane(i, &x),
                None => ok.set(i, false),
            }
        }
        (out, ok)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_spd<const N: usize>(rng: &mut ChaCha8Rng) -> Matrix<N> {
        let a = Matrix::<N>::from_fn(|_, _| rng.random::<f64>() * 2.0 - 1.0);
        a * a.transpose() + Matrix::<N>::identity() * 1e-3
    }

    #[test]
    fn solve_spd_agrees_with_nalgebra_and_solves() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..500 {
            let m = random_spd::<6>(&mut rng);
            let b = Vector::<6>::from_fn(|_, _| rng.random::<f64>() * 2.0 - 1.0);
            let x = solve_spd(&m, &b).expect("positive-definite");
            let reference = m.cholesky().expect("positive-definite").solve(&b);
            let scale = reference.amax().max(1.0);
            assert!((x - reference).amax() < 1e-9 * scale, "against nalgebra");
            assert!((m * x - b).amax() < 1e-10 * scale, "residual");
        }
    }

    #[test]
    fn solve_spd_rejects_what_is_not_positive_definite() {
        let b = Vector::<3>::new(1.0, 2.0, 3.0);
        // Symmetric, indefinite (eigenvalues 3 and −1 in the leading block).
        let m = Matrix::<3>::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(solve_spd(&m, &b).is_none());
        // Positive semi-definite, singular.
        let m = Matrix::<3>::new(1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(solve_spd(&m, &b).is_none());
        let mut m = Matrix::<3>::identity();
        m[(1, 1)] = f64::NAN;
        assert!(solve_spd(&m, &b).is_none());
    }
}
