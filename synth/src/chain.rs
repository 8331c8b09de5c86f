//! Serial chains of revolute joints (URDF arms): `M` by the composite-rigid-body
//! algorithm, bias terms and gravity by recursive Newton–Euler, a Coriolis matrix with
//! `Ṁ − 2C` skew-symmetric, and the regressor in the standard inertial parameters.
//!
//! **Parameters.** `a = [π_1, …, π_N, d_1, …, d_N]` (`P = 11 N`): the ten standard
//! inertial parameters of each link about its own frame's origin
//! (`π = [m, m cx, m cy, m cz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz]`) and a viscous friction
//! coefficient per joint (`D = diag(d) θ̇`).
//!
//! **Frames.** Link `i`'s frame is joint `i`'s frame after the rotation `θ_i` about its
//! axis; `origin_i` is joint `i`'s pose in link `i−1`'s frame at `θ_i = 0` (URDF's
//! `<origin>`). Twists and wrenches are in body coordinates (see [`crate::spatial`]).
//!
//! **The Coriolis matrix.** With body Jacobians `J_i`, body twists `V_i = J_i θ̇` and
//! spatial inertias `I_i`, `C = Σ_i J_iᵀ (I_i J̇_i − (I_i V_i)⊼ J_i)`, where `μ⊼` is the
//! skew-symmetric matrix with `μ⊼ U = ad_Uᵀ μ`. Then `C θ̇` is Newton–Euler's bias and
//! `Ṁ − 2C = Σ [J̇ᵀ I J − Jᵀ I J̇ + 2 Jᵀ (IV)⊼ J]` is skew-symmetric. `C ψ` is computed by
//! a Newton–Euler pass with `ψ` in place of the velocity the Jacobians act on.
//!
//! **Rates.** The time derivatives along a motion are exact (to rounding, no step size):
//! `Ṁ = C + Cᵀ` (which the skew-symmetry of `Ṁ − 2C` and the symmetry of `Ṁ` imply), and
//! `Ċ`, `Ġ`, `Φ̇` by forward-mode differentiation — the same Newton–Euler recursions run on
//! [`Dual`] numbers at `θ + ε θ̇`, `θ̇ + ε θ̈` (and `φ + ε φ̇`, `ψ + ε ψ̇`); the `f64`
//! evaluation is the same generic code monomorphized.
#![doc(alias = "crba")]
#![doc(alias = "rnea")]

use crate::arm::{Arm, Matrix, Params, Regressor, Vector, solve_spd, solve_spd_lanes};
use crate::dual::Dual;
use crate::error::SynthError;
use crate::lanes::Real;
use crate::lanes::{LVec, Lane};
use crate::spatial::{
    Inertial, Pose, Twist, Wrench, ad, ad_t, body_regressor, inertia_times_of,
    inertial_in_parent_of,
};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// One revolute joint of a chain.
#[derive(Debug, Clone, PartialEq)]
pub struct RevoluteJoint {
    /// Name (from the URDF), for messages and reports.
    pub name: String,
    /// Joint frame's pose in the parent link's frame at `θ = 0`.
    pub origin: Pose,
    /// Unit rotation axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Position limits `(lower, upper)`, rad; `None` for a continuous joint.
    pub limits: Option<(f64, f64)>,
}

/// A serial chain of `N` revolute joints with `P = 11 N` parameters.
#[derive(Debug, Clone)]
pub struct SerialChain<const N: usize, const P: usize> {
    origin: [Pose; N],
    axis: [Vector3<f64>; N],
    /// `(E(1 + K²), E K, −E K²)` per joint, with `E` the origin's rotation and `K = ŝ`, so
    /// that the link's rotation is `E · Rodrigues(s, θ) = F + sin θ B + cos θ C`.
    rotation: [[Matrix3<f64>; 3]; N],
    joints: Vec<RevoluteJoint>,
    /// Gravity acceleration in the base frame, m/s².
    gravity: Vector3<f64>,
    names: [&'static str; P],
}

#[inline(always)]
fn unit_twist<T: Real>(axis: &Vector3<f64>, rate: T) -> Twist<T> {
    let z = T::zero();
    Twist::new(
        T::from(axis[0]) * rate,
        T::from(axis[1]) * rate,
        T::from(axis[2]) * rate,
        z,
        z,
        z,
    )
}

/// `x + ε dx`: a point moving with velocity `dx`.
#[inline]
fn dual<const N: usize>(x: &Vector<N>, dx: &Vector<N>) -> SVector<Dual, N> {
    x.zip_map(dx, Dual::new)
}

/// The `ε` part: the time derivative along the motion the dual inputs describe.
#[inline]
fn rate_of<const R: usize, const C: usize>(m: &SMatrix<Dual, R, C>) -> SMatrix<f64, R, C> {
    m.map(|d| d.eps)
}

/// Where the recursions read the parameters `a`: `f64` parameters, converted to the
/// scalar (`T::from`, exact), or parameters per lane.
trait ParamsOf<T> {
    /// `a[k]`.
    fn at(&self, k: usize) -> T;
}

impl<T: Real, const P: usize> ParamsOf<T> for Params<P> {
    #[inline(always)]
    fn at(&self, k: usize) -> T {
        T::from(self[k])
    }
}

impl<T: Lane, const P: usize> ParamsOf<T> for LVec<T, P> {
    #[inline(always)]
    fn at(&self, k: usize) -> T {
        self.0[k]
    }
}

/// Link `i`'s ten inertial parameters.
#[inline(always)]
fn link_params<T: Real>(a: &impl ParamsOf<T>, i: usize) -> [T; 10] {
    std::array::from_fn(|k| a.at(10 * i + k))
}

/// Gravity as an upward acceleration of the base.
#[inline(always)]
fn base_acceleration<T: Real>(g: &Vector3<f64>) -> Twist<T> {
    let z = T::zero();
    Twist::new(z, z, z, T::from(-g[0]), T::from(-g[1]), T::from(-g[2]))
}

impl<const N: usize, const P: usize> SerialChain<N, P> {
    /// Build a chain from its joints (base to tip) and the gravity vector in the base frame.
    pub fn new(joints: Vec<RevoluteJoint>, gravity: Vector3<f64>) -> Result<Self, SynthError> {
        if P != 11 * N {
            return Err(SynthError::new(
                "arm",
                format!("{N} joints, {P} parameters"),
                "a serial chain has 11 parameters per joint (10 inertial + friction)",
            ));
        }
        crate::error::length("arm joints", joints.len(), N)?;
        for j in &joints {
            let n = j.axis.norm();
            if !(n.is_finite() && n > 0.0) {
                return Err(SynthError::new(
                    format!("joint {}", j.name),
                    format!("axis {:?}", j.axis.as_slice()),
                    "the axis must be a non-zero finite vector",
                ));
            }
        }
        let origin = std::array::from_fn(|i| joints[i].origin);
        let axis = std::array::from_fn(|i| joints[i].axis.normalize());
        // Parameter names live as long as the program: built once per chain.
        let names = std::array::from_fn(|k| {
            let s = if k < 10 * N {
                const PI: [&str; 10] = [
                    "m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz",
                ];
                format!("{}.{}", joints[k / 10].name, PI[k % 10])
            } else {
                format!("{}.d", joints[k - 10 * N].name)
            };
            &*Box::leak(s.into_boxed_str())
        });
        let rotation = std::array::from_fn(|i: usize| {
            let e = origin[i].r;
            let k = crate::spatial::hat(&axis[i]);
            let k2 = k * k;
            [e + e * k2, e * k, -(e * k2)]
        });
        Ok(Self {
            origin,
            axis,
            rotation,
            joints,
            gravity,
            names,
        })
    }

    /// The joints, base to tip.
    pub fn joints(&self) -> &[RevoluteJoint] {
        &self.joints
    }

    /// Gravity in the base frame, m/s².
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// Link `i`'s pose in link `i−1`'s frame at `θ_i`.
    #[inline(always)]
    fn link_pose<T: Real>(&self, i: usize, qi: T) -> Pose<T> {
        let (s, c) = qi.sin_cos();
        let [f, b, cn] = &self.rotation[i];
        Pose {
            r: f.map(T::from) + b.map(T::from) * s + cn.map(T::from) * c,
            p: self.origin[i].p.map(T::from),
        }
    }

    #[inline(always)]
    fn poses<T: Real>(&self, q: &SVector<T, N>) -> [Pose<T>; N] {
        std::array::from_fn(|i| self.link_pose(i, q[i]))
    }

    /// Generalised Newton–Euler: `M φ + C(θ, θ̇) ψ (+ G if `gravity`)`, without friction,
    /// over `f64` or, for exact rates, over dual numbers. `psi = None` means `ψ = θ̇` (plain
    /// inverse dynamics), which saves one twist transform per link.
    #[inline(always)]
    fn newton_euler<T: Real>(
        &self,
        a: &impl ParamsOf<T>,
        x: &[Pose<T>; N],
        qd: &SVector<T, N>,
        phi: &SVector<T, N>,
        psi: Option<&SVector<T, N>>,
        gravity: bool,
    ) -> SVector<T, N> {
        let mut f: [Wrench<T>; N] = [Wrench::zeros(); N];
        let mut v = Twist::zeros();
        let mut u = Twist::zeros();
        let mut al = if gravity {
            base_acceleration(&self.gravity)
        } else {
            Twist::zeros()
        };
        for i in 0..N {
            let s = unit_twist(&self.axis[i], T::one());
            v = x[i].twist_to_child(&v) + s * qd[i];
            u = match psi {
                Some(psi) => x[i].twist_to_child(&u) + s * psi[i],
                None => v,
            };
            al = x[i].twist_to_child(&al) + s * phi[i] + ad(&u, &(s * qd[i]));
            let pi = link_params(a, i);
            f[i] = inertia_times_of(&pi, &al) - ad_t(&u, &inertia_times_of(&pi, &v));
        }
        let mut tau = SVector::<T, N>::zeros();
        for i in (0..N).rev() {
            tau[i] = unit_twist(&self.axis[i], T::one()).dot(&f[i]);
            if i > 0 {
                let fp = x[i].wrench_to_parent(&f[i]);
                f[i - 1] += fp;
            }
        }
        tau
    }

    /// `M` by the composite-rigid-body algorithm at precomputed link poses.
    #[inline(always)]
    fn mass_matrix_at<T: Real>(&self, a: &impl ParamsOf<T>, x: &[Pose<T>; N]) -> SMatrix<T, N, N> {
        // Composite inertias, moved tip to base in ten-parameter form.
        let mut ic: [SVector<T, 10>; N] = std::array::from_fn(|i| SVector::from(link_params(a, i)));
        for i in (1..N).rev() {
            let moved = inertial_in_parent_of(&ic[i], &x[i]);
            ic[i - 1] += moved;
        }
        let mut m = SMatrix::<T, N, N>::zeros();
        for i in 0..N {
            let s = unit_twist(&self.axis[i], T::one());
            let mut f = inertia_times_of(&ic[i].data.0[0], &s);
            m[(i, i)] = s.dot(&f);
            let mut j = i;
            while j > 0 {
                f = x[j].wrench_to_parent(&f);
                j -= 1;
                let v = unit_twist(&self.axis[j], T::one()).dot(&f);
                m[(i, j)] = v;
                m[(j, i)] = v;
            }
        }
        m
    }

    /// Inverse dynamics `τ = M θ̈ + C θ̇ + D + G` by recursive Newton–Euler.
    #[doc(alias = "rnea")]
    pub fn inverse_dynamics(
        &self,
        a: &Params<P>,
        q: &Vector<N>,
        qd: &Vector<N>,
        qdd: &Vector<N>,
    ) -> Vector<N> {
        let x = self.poses(q);
        self.newton_euler(a, &x, qd, qdd, None, true) + self.friction(a, qd)
    }

    /// `C` column by column: column `k` is Newton–Euler's `C ψ` at `ψ = e_k`.
    fn coriolis_at<T: Real>(
        &self,
        a: &Params<P>,
        x: &[Pose<T>; N],
        qd: &SVector<T, N>,
    ) -> SMatrix<T, N, N> {
        let zero = SVector::<T, N>::zeros();
        let mut c = SMatrix::<T, N, N>::zeros();
        for k in 0..N {
            let mut e = SVector::<T, N>::zeros();
            e[k] = T::one();
            c.set_column(k, &self.newton_euler(a, x, qd, &zero, Some(&e), false));
        }
        c
    }

    /// `G`: Newton–Euler at rest.
    fn gravity_at<T: Real>(&self, a: &Params<P>, q: &SVector<T, N>) -> SVector<T, N> {
        let z = SVector::<T, N>::zeros();
        self.newton_euler(a, &self.poses(q), &z, &z, None, true)
    }

    /// `Φ(θ, θ̇, φ, ψ)`: Newton–Euler with the link wrenches per unit of each parameter.
    fn regressor_at<T: Real>(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        phi: &SVector<T, N>,
        psi: &SVector<T, N>,
    ) -> SMatrix<T, N, P> {
        let x = self.poses(q);
        let mut v = Twist::zeros();
        let mut u = Twist::zeros();
        let mut al = base_acceleration(&self.gravity);
        let mut out = SMatrix::<T, N, P>::zeros();
        for i in 0..N {
            let s = unit_twist(&self.axis[i], T::one());
            v = x[i].twist_to_child(&v) + s * qd[i];
            u = x[i].twist_to_child(&u) + s * psi[i];
            al = x[i].twist_to_child(&al) + s * phi[i] + ad(&u, &(s * qd[i]));
            // W = K(α) − ad_Uᵀ K(V): the wrench of link i per unit of each of its parameters.
            let kv = body_regressor(&v);
            let mut w = body_regressor(&al);
            for col in 0..10 {
                let c = ad_t(&u, &kv.column(col).into_owned());
                let wc = w.column(col) - c;
                w.set_column(col, &wc);
            }
            // Project onto joint i and its ancestors.
            for j in (0..=i).rev() {
                let sj = unit_twist(&self.axis[j], T::one());
                for col in 0..10 {
                    out[(j, 10 * i + col)] = sj.dot(&w.column(col));
                }
                if j > 0 {
                    for col in 0..10 {
                        let f = x[j].wrench_to_parent(&w.column(col).into_owned());
                        w.set_column(col, &f);
                    }
                }
            }
        }
        for j in 0..N {
            out[(j, 10 * N + j)] = qd[j];
        }
        out
    }
}

impl<const N: usize, const P: usize> Arm<N, P> for SerialChain<N, P> {
    /// Composite-rigid-body algorithm.
    #[doc(alias = "crba")]
    fn mass_matrix(&self, a: &Params<P>, q: &Vector<N>) -> Matrix<N> {
        self.mass_matrix_at(a, &self.poses(q))
    }

    fn coriolis_matrix(&self, a: &Params<P>, q: &Vector<N>, qd: &Vector<N>) -> Matrix<N> {
        self.coriolis_at(a, &self.poses(q), qd)
    }

    fn friction(&self, a: &Params<P>, qd: &Vector<N>) -> Vector<N> {
        Vector::<N>::from_fn(|i, _| a[10 * N + i] * qd[i])
    }

    fn gravity_torque(&self, a: &Params<P>, q: &Vector<N>) -> Vector<N> {
        self.gravity_at(a, q)
    }

    fn regressor(
        &self,
        q: &Vector<N>,
        qd: &Vector<N>,
        phi: &Vector<N>,
        psi: &Vector<N>,
    ) -> Regressor<N, P> {
        self.regressor_at(q, qd, phi, psi)
    }

    /// All rates below are exact to rounding: forward-mode differentiation (dual numbers
    /// through the same Newton–Euler recursions), and `Ṁ = C + Cᵀ`.
    fn has_exact_rates(&self) -> bool {
        true
    }

    /// `Ṁ = C + Cᵀ`, an identity of this chain's `C`: `Ṁ − 2C = −(Ṁ − 2C)ᵀ` (Property 2)
    /// and `Ṁ = Ṁᵀ` give `2Ṁ = 2C + 2Cᵀ`.
    fn mass_matrix_rate(&self, a: &Params<P>, q: &Vector<N>, qd: &Vector<N>) -> Matrix<N> {
        let c = self.coriolis_matrix(a, q, qd);
        c + c.transpose()
    }

    /// `Ċ`: the `ε` part of `C(θ + ε θ̇, θ̇ + ε θ̈)`.
    fn coriolis_matrix_rate(
        &self,
        a: &Params<P>,
        q: &Vector<N>,
        qd: &Vector<N>,
        qdd: &Vector<N>,
    ) -> Matrix<N> {
        let q = dual(q, qd);
        rate_of(&self.coriolis_at(a, &self.poses(&q), &dual(qd, qdd)))
    }

    /// `Ḋ = diag(d) θ̈`.
    fn friction_rate(&self, a: &Params<P>, _qd: &Vector<N>, qdd: &Vector<N>) -> Vector<N> {
        self.friction(a, qdd)
    }

    /// `Ġ`: the `ε` part of `G(θ + ε θ̇)`.
    fn gravity_torque_rate(&self, a: &Params<P>, q: &Vector<N>, qd: &Vector<N>) -> Vector<N> {
        rate_of(&self.gravity_at(a, &dual(q, qd)))
    }

    /// `Φ̇`: the `ε` part of `Φ(θ + ε θ̇, θ̇ + ε θ̈, φ + ε φ̇, ψ + ε ψ̇)`, one dual pass
    /// instead of the trait default's per-parameter rates.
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
        rate_of(&self.regressor_at(
            &dual(q, qd),
            &dual(qd, qdd),
            &dual(phi, phi_rate),
            &dual(psi, psi_rate),
        ))
    }

    /// With body twists `V_l = J_l x` (`‖x‖ = 1`), `xᵀ M x = Σ_l V_lᵀ I_l V_l` and
    /// `∂V_l/∂θ_j = −ad_{s_j} Σ_{i<j} Ad_{l←i} S_i x_i` (`s_j`: joint j's unit twist in link
    /// l's frame). Every joint axis passes within `R = Σ_k ‖p_k‖` of every link origin, so
    /// `‖Ad S_i‖ ≤ √(1+R²)`, `‖ad_{s_j}‖ ≤ 1 + R`, and
    /// `|∂(xᵀMx)/∂θ_j| ≤ 2 (1+R)(1+R²) √(N·j) Σ_{l≥j} ‖I_l‖_F` (0-based `j`; Weyl's
    /// inequality carries the bound from `xᵀMx` to every eigenvalue). Loose, but certified;
    /// `K_0 = 0`: `M` does not depend on the first joint.
    fn inertia_lipschitz(&self, a: &Params<P>) -> Option<Vector<N>> {
        let r: f64 = self.origin.iter().skip(1).map(|o| o.p.norm()).sum();
        let frob = |l: usize| {
            let pi: [f64; 10] = link_params(a, l);
            let io2 = pi[4] * pi[4]
                + pi[7] * pi[7]
                + pi[9] * pi[9]
                + 2.0 * (pi[5] * pi[5] + pi[6] * pi[6] + pi[8] * pi[8]);
            let h2 = pi[1] * pi[1] + pi[2] * pi[2] + pi[3] * pi[3];
            (io2 + 4.0 * h2 + 3.0 * pi[0] * pi[0]).sqrt()
        };
        let c = 2.0 * (1.0 + r) * (1.0 + r * r);
        Some(Vector::<N>::from_fn(|j, _| {
            c * ((N * j) as f64).sqrt() * (j..N).map(frob).sum::<f64>()
        }))
    }

    fn param_names(&self) -> [&'static str; P] {
        self.names
    }

    /// One Newton–Euler pass with `φ` as the acceleration and `ψ` as the velocity the
    /// Coriolis term acts on, instead of building `M` and `C`.
    fn torque_terms(
        &self,
        a: &Params<P>,
        q: &Vector<N>,
        qd: &Vector<N>,
        phi: &Vector<N>,
        psi: &Vector<N>,
    ) -> Vector<N> {
        let x = self.poses(q);
        self.newton_euler(a, &x, qd, phi, Some(psi), true) + self.friction(a, qd)
    }

    fn forward_dynamics(
        &self,
        a: &Params<P>,
        q: &Vector<N>,
        qd: &Vector<N>,
        tau: &Vector<N>,
    ) -> Option<Vector<N>> {
        let x = self.poses(q);
        let z = Vector::<N>::zeros();
        // C θ̇ + G in one Newton–Euler pass.
        let bias = self.newton_euler(a, &x, qd, &z, None, true) + self.friction(a, qd);
        let m = self.mass_matrix_at(a, &x);
        solve_spd(&m, &(tau - bias))
    }

    /// [`Arm::forward_dynamics`] on lanes: at one lane the scalar code itself; wider, the
    /// array version (`flat`), whose lane `i` is the scalar call bit for bit, compiled for
    /// the level [`crate::lanes::dispatch`] picks. Out of line (one function per chain
    /// size and width): inlined, it would be compiled again into every RK4 stage of every
    /// batch loop.
    #[inline(never)]
    fn forward_dynamics_lanes<T: Lane>(
        &self,
        a: &LVec<T, P>,
        q: &LVec<T, N>,
        qd: &LVec<T, N>,
        tau: &LVec<T, N>,
    ) -> (LVec<T, N>, T::Mask) {
        if T::WIDTH == 1 {
            // The scalar path: the generic nalgebra code at `f64`.
            let qv = SVector::<T, N>::from(q.0);
            let qdv = SVector::<T, N>::from(qd.0);
            let x = self.poses(&qv);
            let z = SVector::<T, N>::zeros();
            let ne = self.newton_euler(a, &x, &qdv, &z, None, true);
            let m = self.mass_matrix_at(a, &x);
            // τ − (C θ̇ + G + D θ̇), as the scalar `tau - bias`.
            let mut rhs = LVec::<T, N>::zeros();
            for j in 0..N {
                rhs[j] = tau[j] - (ne[j] + a[10 * N + j] * qd[j]);
            }
            return solve_spd_lanes(&m, &rhs);
        }
        crate::lanes::dispatch(ForwardDynamics {
            chain: self,
            a,
            q,
            qd,
            tau,
        })
    }

    /// [`Arm::torque_terms`]' Newton–Euler pass on lanes: the generic nalgebra code on lanes,
    /// baseline, out of line (once per period: about 2 % of a batch).
    #[inline(never)]
    fn torque_terms_lanes<T: Lane>(
        &self,
        a: &LVec<T, P>,
        q: &LVec<T, N>,
        qd: &LVec<T, N>,
        phi: &LVec<T, N>,
        psi: &LVec<T, N>,
    ) -> LVec<T, N> {
        let qdv = SVector::<T, N>::from(qd.0);
        let x = self.poses(&SVector::<T, N>::from(q.0));
        let ne = self.newton_euler(
            a,
            &x,
            &qdv,
            &SVector::<T, N>::from(phi.0),
            Some(&SVector::<T, N>::from(psi.0)),
            true,
        );
        let mut out = LVec::<T, N>::zeros();
        for j in 0..N {
            out[j] = ne[j] + a[10 * N + j] * qd[j];
        }
        out
    }
}

/// Inertial parameters of one link, for building `a`.
pub fn chain_params<const N: usize, const P: usize>(
    links: &[Inertial; N],
    friction: &[f64; N],
) -> Params<P> {
    let mut a = Params::<P>::zeros();
    for i in 0..N {
        a.rows_mut(10 * i, 10).copy_from(&links[i]);
        a[10 * N + i] = friction[i];
    }
    a
}

/// The chain's forward dynamics on lanes over plain arrays (3-vectors, twists, 3×3
/// rotations), so that every value stays a register or a stack slot of `Lanes<W>` instead
/// of passing through nalgebra's generic matrix code. Each operation is the one the
/// scalar path's nalgebra code performs, in its order and association (matrix × vector
/// as `(a₀x₀ + a₁x₁) + a₂x₂`, a 6-vector dot product from `0`, the products by the zero
/// entries of a joint's unit twist included), so lane `i` is bit for bit
/// [`Arm::forward_dynamics`] on lane `i`'s inputs (tested at every width and level).
mod flat {
    use super::SerialChain;
    use crate::lanes::{LVec, Lane};

    pub(super) type V3<T> = [T; 3];
    pub(super) type Tw<T> = [T; 6];
    /// Row-major.
    pub(super) type M3<T> = [[T; 3]; 3];

    #[inline(always)]
    fn cross<T: Lane>(a: &V3<T>, b: &V3<T>) -> V3<T> {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    }

    /// `a × p` for a constant `p`.
    #[inline(always)]
    fn cross_c<T: Lane>(a: &V3<T>, p: &[f64; 3]) -> V3<T> {
        [
            a[1] * p[2] - a[2] * p[1],
            a[2] * p[0] - a[0] * p[2],
            a[0] * p[1] - a[1] * p[0],
        ]
    }

    /// `p × b` for a constant `p`.
    #[inline(always)]
    fn c_cross<T: Lane>(p: &[f64; 3], b: &V3<T>) -> V3<T> {
        [
            b[2] * p[1] - b[1] * p[2],
            b[0] * p[2] - b[2] * p[0],
            b[1] * p[0] - b[0] * p[1],
        ]
    }

    #[inline(always)]
    fn add3<T: Lane>(a: &V3<T>, b: &V3<T>) -> V3<T> {
        [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
    }

    #[inline(always)]
    fn ang<T: Lane>(v: &Tw<T>) -> V3<T> {
        [v[0], v[1], v[2]]
    }

    #[inline(always)]
    fn lin<T: Lane>(v: &Tw<T>) -> V3<T> {
        [v[3], v[4], v[5]]
    }

    #[inline(always)]
    fn join<T: Lane>(a: V3<T>, b: V3<T>) -> Tw<T> {
        [a[0], a[1], a[2], b[0], b[1], b[2]]
    }

    // No loops over the entries of a vector or matrix here, and no `std::array::from_fn`:
    // with the lanes' own loops unrolled, the compiler vectorised such loops across the
    // entries (masked loads, scatters into the lanes) instead of across the lanes, and the
    // closures of `from_fn` were not always inlined (a call out of the dispatched function
    // runs baseline code). Loops over joints either carry a dependency from one joint to
    // the next or hold a call, which keeps them from being vectorised.

    /// `R x`.
    #[inline(always)]
    fn mul<T: Lane>(r: &M3<T>, x: &V3<T>) -> V3<T> {
        let row = |i: usize| r[i][0] * x[0] + r[i][1] * x[1] + r[i][2] * x[2];
        [row(0), row(1), row(2)]
    }

    /// `Rᵀ x`.
    #[inline(always)]
    fn mul_t<T: Lane>(r: &M3<T>, x: &V3<T>) -> V3<T> {
        let col = |i: usize| r[0][i] * x[0] + r[1][i] * x[1] + r[2][i] * x[2];
        [col(0), col(1), col(2)]
    }

    /// [`crate::spatial::Pose::twist_to_child`].
    #[inline(always)]
    fn twist_to_child<T: Lane>(r: &M3<T>, p: &[f64; 3], v: &Tw<T>) -> Tw<T> {
        let w = ang(v);
        join(mul_t(r, &w), mul_t(r, &add3(&lin(v), &cross_c(&w, p))))
    }

    /// [`crate::spatial::Pose::wrench_to_parent`].
    #[inline(always)]
    fn wrench_to_parent<T: Lane>(r: &M3<T>, p: &[f64; 3], f: &Tw<T>) -> Tw<T> {
        let fp = mul(r, &lin(f));
        join(add3(&mul(r, &ang(f)), &c_cross(p, &fp)), fp)
    }

    /// [`crate::spatial::ad`].
    #[inline(always)]
    fn ad<T: Lane>(v: &Tw<T>, w: &Tw<T>) -> Tw<T> {
        let (a, b) = (ang(v), lin(v));
        let (c, d) = (ang(w), lin(w));
        join(cross(&a, &c), add3(&cross(&a, &d), &cross(&b, &c)))
    }

    /// [`crate::spatial::ad_t`].
    #[inline(always)]
    fn ad_t<T: Lane>(v: &Tw<T>, f: &Tw<T>) -> Tw<T> {
        let (w, u) = (ang(v), lin(v));
        let (n, g) = (ang(f), lin(f));
        join(add3(&cross(&n, &w), &cross(&g, &u)), cross(&g, &w))
    }

    /// [`crate::spatial::inertia_times_of`].
    #[inline(always)]
    fn inertia_times<T: Lane>(c: &[T; 10], x: &Tw<T>) -> Tw<T> {
        let m = c[0];
        let h = [c[1], c[2], c[3]];
        let (w, v) = (ang(x), lin(x));
        let io = [[c[4], c[5], c[6]], [c[5], c[7], c[8]], [c[6], c[8], c[9]]];
        let hw = cross(&h, &w);
        join(
            add3(&mul(&io, &w), &cross(&h, &v)),
            [v[0] * m - hw[0], v[1] * m - hw[1], v[2] * m - hw[2]],
        )
    }

    /// A joint's unit twist `(axis, 0)` as lanes.
    #[inline(always)]
    fn unit<T: Lane>(axis: &[f64; 3]) -> Tw<T> {
        let z = T::splat(0.0);
        [
            T::splat(axis[0]),
            T::splat(axis[1]),
            T::splat(axis[2]),
            z,
            z,
            z,
        ]
    }

    /// `s · f` as nalgebra's 6-vector `dot`: accumulated from `0` in index order.
    #[inline(always)]
    fn dot6<T: Lane>(s: &Tw<T>, f: &Tw<T>) -> T {
        T::splat(0.0)
            + s[0] * f[0]
            + s[1] * f[1]
            + s[2] * f[2]
            + s[3] * f[3]
            + s[4] * f[4]
            + s[5] * f[5]
    }

    /// `s q` entry by entry.
    #[inline(always)]
    fn scale<T: Lane>(s: &Tw<T>, q: T) -> Tw<T> {
        [s[0] * q, s[1] * q, s[2] * q, s[3] * q, s[4] * q, s[5] * q]
    }

    #[inline(always)]
    fn add6<T: Lane>(a: &Tw<T>, b: &Tw<T>) -> Tw<T> {
        [
            a[0] + b[0],
            a[1] + b[1],
            a[2] + b[2],
            a[3] + b[3],
            a[4] + b[4],
            a[5] + b[5],
        ]
    }

    #[inline(always)]
    fn sub6<T: Lane>(a: &Tw<T>, b: &Tw<T>) -> Tw<T> {
        [
            a[0] - b[0],
            a[1] - b[1],
            a[2] - b[2],
            a[3] - b[3],
            a[4] - b[4],
            a[5] - b[5],
        ]
    }

    /// [`crate::spatial::inertial_in_parent_of`].
    #[inline(always)]
    fn inertial_in_parent<T: Lane>(pi: &[T; 10], r: &M3<T>, p: &[f64; 3]) -> [T; 10] {
        let m = pi[0];
        let io = [
            [pi[4], pi[5], pi[6]],
            [pi[5], pi[7], pi[8]],
            [pi[6], pi[8], pi[9]],
        ];
        let e = |i: usize, j: usize| r[i][0] * io[0][j] + r[i][1] * io[1][j] + r[i][2] * io[2][j];
        let t = [
            [e(0, 0), e(0, 1), e(0, 2)],
            [e(1, 0), e(1, 1), e(1, 2)],
            [e(2, 0), e(2, 1), e(2, 2)],
        ];
        let rir = |i: usize, j: usize| t[i][0] * r[j][0] + t[i][1] * r[j][1] + t[i][2] * r[j][2];
        let hr = mul(r, &[pi[1], pi[2], pi[3]]);
        let pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
        let diag = m * pp + (hr[0] * p[0] + hr[1] * p[1] + hr[2] * p[2]) * 2.0;
        let shift = |i: usize, j: usize| {
            let d = if i == j { diag } else { T::splat(0.0) };
            d - m * p[i] * p[j] - (hr[j] * p[i] + hr[i] * p[j])
        };
        [
            m,
            hr[0] + m * p[0],
            hr[1] + m * p[1],
            hr[2] + m * p[2],
            rir(0, 0) + shift(0, 0),
            rir(0, 1) + shift(0, 1),
            rir(0, 2) + shift(0, 2),
            rir(1, 1) + shift(1, 1),
            rir(1, 2) + shift(1, 2),
            rir(2, 2) + shift(2, 2),
        ]
    }

    impl<const N: usize, const P: usize> SerialChain<N, P> {
        /// Link `i`'s rotation `F + sin θ B + cos θ C` per lane.
        #[inline(always)]
        fn flat_rotation<T: Lane>(&self, i: usize, (s, c): (T, T)) -> M3<T> {
            let [f, b, cn] = &self.rotation[i];
            let e = |r: usize, k: usize| (s * b[(r, k)] + f[(r, k)]) + c * cn[(r, k)];
            [
                [e(0, 0), e(0, 1), e(0, 2)],
                [e(1, 0), e(1, 1), e(1, 2)],
                [e(2, 0), e(2, 1), e(2, 2)],
            ]
        }

        /// [`Arm::forward_dynamics`](crate::Arm::forward_dynamics) on arrays of lanes.
        #[inline(always)]
        pub(super) fn flat_forward_dynamics<T: Lane>(
            &self,
            a: &LVec<T, P>,
            q: &LVec<T, N>,
            qd: &LVec<T, N>,
            tau: &LVec<T, N>,
        ) -> (LVec<T, N>, T::Mask) {
            let mut p = [[0.0; 3]; N];
            let mut axis = [[0.0; 3]; N];
            for i in 0..N {
                for k in 0..3 {
                    p[i][k] = self.origin[i].p[k];
                    axis[i][k] = self.axis[i][k];
                }
            }
            let z = T::splat(0.0);
            let params = |i: usize| -> [T; 10] {
                let mut pi = [z; 10];
                pi.copy_from_slice(&a.0[10 * i..10 * i + 10]);
                pi
            };
            // C θ̇ + G: Newton–Euler with θ̈ = 0 (its products by 0 kept: they set signs of
            // zeros as in the scalar call).
            let mut f: [Tw<T>; N] = [[z; 6]; N];
            let mut v: Tw<T> = [z; 6];
            let g = self.gravity;
            let mut al: Tw<T> = [z, z, z, T::splat(-g[0]), T::splat(-g[1]), T::splat(-g[2])];
            // The rotations are computed in this loop, whose iterations depend on each
            // other: in a loop of their own, the compiler vectorised across the joints
            // (scatters into the lanes) instead of across the lanes.
            // `sin_cos` in a loop of its own (its rarely taken call to musl keeps the
            // compiler from vectorising that loop across joints; inside the next one, it was
            // compiled one lane at a time).
            let mut sc = [(z, z); N];
            for i in 0..N {
                sc[i] = q[i].sin_cos();
            }
            let mut r = [[[z; 3]; 3]; N];
            for i in 0..N {
                r[i] = self.flat_rotation(i, sc[i]);
                let s = unit::<T>(&axis[i]);
                let sq = scale(&s, qd[i]);
                v = add6(&twist_to_child(&r[i], &p[i], &v), &sq);
                let sphi = scale(&s, z);
                al = add6(
                    &add6(&twist_to_child(&r[i], &p[i], &al), &sphi),
                    &ad(&v, &sq),
                );
                let pi = params(i);
                let iv = inertia_times(&pi, &v);
                let ia = inertia_times(&pi, &al);
                let adt = ad_t(&v, &iv);
                f[i] = sub6(&ia, &adt);
            }
            let mut rhs = LVec::<T, N>::zeros();
            for i in (0..N).rev() {
                let ne = dot6(&unit::<T>(&axis[i]), &f[i]);
                rhs[i] = tau[i] - (ne + a[10 * N + i] * qd[i]);
                if i > 0 {
                    let fp = wrench_to_parent(&r[i], &p[i], &f[i]);
                    f[i - 1] = add6(&f[i - 1], &fp);
                }
            }
            // M by the composite-rigid-body algorithm (lower triangle: what Cholesky reads).
            let mut ic = [[z; 10]; N];
            for (i, c) in ic.iter_mut().enumerate() {
                *c = params(i);
            }
            for i in (1..N).rev() {
                let moved = inertial_in_parent(&ic[i], &r[i], &p[i]);
                let c = &ic[i - 1];
                let e = |k: usize| c[k] + moved[k];
                ic[i - 1] = [e(0), e(1), e(2), e(3), e(4), e(5), e(6), e(7), e(8), e(9)];
            }
            let mut m = [[z; N]; N];
            for i in 0..N {
                let s = unit::<T>(&axis[i]);
                let mut fi = inertia_times(&ic[i], &s);
                m[i][i] = dot6(&s, &fi);
                let mut j = i;
                while j > 0 {
                    fi = wrench_to_parent(&r[j], &p[j], &fi);
                    j -= 1;
                    m[i][j] = dot6(&unit::<T>(&axis[j]), &fi);
                }
            }
            crate::arm::cholesky_solve(|i, j| m[i][j], &rhs)
        }
    }
}

/// [`Arm::forward_dynamics_lanes`]'s body, compiled for the instruction set
/// [`crate::lanes::dispatch`] picks.
struct ForwardDynamics<'a, T, const N: usize, const P: usize> {
    chain: &'a SerialChain<N, P>,
    a: &'a LVec<T, P>,
    q: &'a LVec<T, N>,
    qd: &'a LVec<T, N>,
    tau: &'a LVec<T, N>,
}

impl<T: Lane, const N: usize, const P: usize> pulp::WithSimd for ForwardDynamics<'_, T, N, P> {
    type Output = (LVec<T, N>, T::Mask);
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        self.chain
            .flat_forward_dynamics(self.a, self.q, self.qd, self.tau)
    }
}
