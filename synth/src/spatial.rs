//! Spatial (6-D) algebra in body coordinates, for serial chains.
//!
//! A twist `V = (ω, v)` is the angular velocity and the velocity of the frame's origin,
//! both in the frame's own coordinates; a wrench `F = (n, f)` is the moment about the
//! origin and the force. The pose of frame B in frame A is `(R, p)`: `x_A = R x_B + p`.
//!
//! The kinematic operations are generic over the scalar ([`Real`]): `f64`, or
//! [`crate::dual::Dual`] for the chain's exact time derivatives. Every type defaults to
//! `f64`; inertial parameters (`π`) and model construction (`rpy`, the parallel-axis
//! helpers) are `f64` only.

use crate::lanes::Real;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// A twist or a spatial acceleration `(ω, v)`.
pub type Twist<T = f64> = SVector<T, 6>;
/// A wrench `(n, f)` (moment, force).
pub type Wrench<T = f64> = SVector<T, 6>;
/// The body regressor `K(x)` of a spatial inertia: `I x = K(x) π` (6×10).
pub type Mat6x10<T = f64> = SMatrix<T, 6, 10>;

/// `x̂`: the cross-product matrix, `x̂ y = x × y`.
#[inline]
pub fn hat<T: Real>(x: &Vector3<T>) -> Matrix3<T> {
    let z = T::zero();
    Matrix3::new(z, -x[2], x[1], x[2], z, -x[0], -x[1], x[0], z)
}

#[inline(always)]
fn ang<T: Real>(v: &Twist<T>) -> Vector3<T> {
    Vector3::new(v[0], v[1], v[2])
}

#[inline(always)]
fn lin<T: Real>(v: &Twist<T>) -> Vector3<T> {
    Vector3::new(v[3], v[4], v[5])
}

#[inline(always)]
fn join<T: Real>(a: Vector3<T>, b: Vector3<T>) -> Twist<T> {
    Twist::new(a[0], a[1], a[2], b[0], b[1], b[2])
}

/// A rigid transform between two frames, stored as the pose `(R, p)` of the child frame
/// in the parent frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose<T: Real = f64> {
    /// Rotation of the child frame in the parent frame.
    pub r: Matrix3<T>,
    /// Position of the child origin in the parent frame.
    pub p: Vector3<T>,
}

impl Pose {
    /// The identity.
    pub fn identity() -> Self {
        Self {
            r: Matrix3::identity(),
            p: Vector3::zeros(),
        }
    }
}

impl<T: Real> Pose<T> {
    /// Compose: `self` is parent→mid, `other` mid→child; the result is parent→child.
    pub fn then(&self, other: &Pose<T>) -> Pose<T> {
        Pose {
            r: self.r * other.r,
            p: self.r * other.p + self.p,
        }
    }

    /// Express a parent-frame twist in the child frame: `V_c = Ad_{c←p} V_p`,
    /// `ω_c = Rᵀ ω_p`, `v_c = Rᵀ (v_p + ω_p × p)`.
    #[inline]
    pub fn twist_to_child(&self, v: &Twist<T>) -> Twist<T> {
        let w = ang(v);
        let rt = self.r.transpose();
        join(rt * w, rt * (lin(v) + w.cross(&self.p)))
    }

    /// Express a child-frame wrench in the parent frame: `F_p = Ad_{c←p}ᵀ F_c`,
    /// `f_p = R f_c`, `n_p = R n_c + p × (R f_c)`.
    #[inline]
    pub fn wrench_to_parent(&self, f: &Wrench<T>) -> Wrench<T> {
        let fp = self.r * lin(f);
        join(self.r * ang(f) + self.p.cross(&fp), fp)
    }
}

/// `ad_V W = [V, W] = (ω × ω', ω × v' + v × ω')`.
#[inline]
pub fn ad<T: Real>(v: &Twist<T>, w: &Twist<T>) -> Twist<T> {
    let (a, b) = (ang(v), lin(v));
    let (c, d) = (ang(w), lin(w));
    join(a.cross(&c), a.cross(&d) + b.cross(&c))
}

/// `ad_Vᵀ F = (n × ω + f × v, f × ω)` for a wrench `F = (n, f)`.
#[inline]
pub fn ad_t<T: Real>(v: &Twist<T>, f: &Wrench<T>) -> Wrench<T> {
    let (w, u) = (ang(v), lin(v));
    let (n, g) = (ang(f), lin(f));
    join(n.cross(&w) + g.cross(&u), g.cross(&w))
}

/// The ten standard inertial parameters of one body about its frame's origin:
/// `π = [m, m cx, m cy, m cz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz]` (kg, kg·m, kg·m²).
pub type Inertial = SVector<f64, 10>;

/// `I x` for the spatial inertia with parameters `π`:
/// `I = [[I_o, ĥ], [ĥᵀ, m 1]]`, `h = m c`.
#[inline]
pub fn inertia_times<T: Real>(pi: &[f64], x: &Twist<T>) -> Wrench<T> {
    inertia_times_of(&std::array::from_fn(|k| T::from(pi[k])), x)
}

/// [`inertia_times`] with the parameters in the scalar type (per lane, for lanes).
#[inline(always)]
pub fn inertia_times_of<T: Real>(pi: &[T; 10], x: &Twist<T>) -> Wrench<T> {
    let c = |k: usize| pi[k];
    let m = c(0);
    let h = Vector3::new(c(1), c(2), c(3));
    let (w, v) = (ang(x), lin(x));
    let io = Matrix3::new(c(4), c(5), c(6), c(5), c(7), c(8), c(6), c(8), c(9));
    join(io * w + h.cross(&v), v * m - h.cross(&w))
}

/// The body regressor `K(x)` with `I x = K(x) π` for every `π`:
/// columns `m → (0, v)`, `h → (−v̂, ω̂)`, `I_o → (L(ω), 0)`.
#[inline]
pub fn body_regressor<T: Real>(x: &Twist<T>) -> Mat6x10<T> {
    let (w, v) = (ang(x), lin(x));
    let z = T::zero();
    let mut k = Mat6x10::zeros();
    k[(3, 0)] = v[0];
    k[(4, 0)] = v[1];
    k[(5, 0)] = v[2];
    k.fixed_view_mut::<3, 3>(0, 1).copy_from(&(-hat(&v)));
    k.fixed_view_mut::<3, 3>(3, 1).copy_from(&hat(&w));
    #[rustfmt::skip]
    let l = SMatrix::<T, 3, 6>::new(
        w[0], w[1], w[2], z,    z,    z,
        z,    w[0], z,    w[1], w[2], z,
        z,    z,    w[0], z,    w[1], w[2],
    );
    k.fixed_view_mut::<3, 6>(0, 4).copy_from(&l);
    k
}

/// Parameters of a body of mass `m`, centre of mass `c` and rotational inertia `i_c`
/// about the centre of mass (all in the body frame), about the body frame's origin
/// (parallel-axis theorem: `I_o = I_c + m (|c|² 1 − c cᵀ)`).
pub fn inertial_from_com(m: f64, c: &Vector3<f64>, i_c: &Matrix3<f64>) -> Inertial {
    let io = i_c + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m;
    Inertial::from_column_slice(&[
        m,
        m * c[0],
        m * c[1],
        m * c[2],
        io[(0, 0)],
        io[(0, 1)],
        io[(0, 2)],
        io[(1, 1)],
        io[(1, 2)],
        io[(2, 2)],
    ])
}

/// The parameters of a body expressed in another frame: `pose` is the body frame's pose
/// in the target frame. With `h = m c` and `h_R = R h`:
/// `m' = m`, `h' = h_R + m p`,
/// `I_o' = R I_o Rᵀ + m (|p|² 1 − p pᵀ) + 2 (p·h_R) 1 − (p h_Rᵀ + h_R pᵀ)`
/// (the parallel-axis theorem applied twice, valid for `m = 0` too; it is
/// `R I_o Rᵀ − (ĥ_R p̂ + p̂ ĥ_R + m p̂ p̂)` written out). Used to lump a body attached by a
/// fixed joint and, in the composite-rigid-body algorithm, to move a composite inertia to
/// the parent link, where it runs once per joint per forward dynamics.
#[inline]
pub fn inertial_in_parent(pi: &Inertial, pose: &Pose) -> Inertial {
    inertial_in_parent_of(pi, pose)
}

/// [`inertial_in_parent`] over any scalar: the composite-rigid-body algorithm's step,
/// per lane when the chain runs on lanes.
#[inline(always)]
pub fn inertial_in_parent_of<T: Real>(pi: &SVector<T, 10>, pose: &Pose<T>) -> SVector<T, 10> {
    let m = pi[0];
    let r = &pose.r;
    let p = &pose.p;
    let io = [
        [pi[4], pi[5], pi[6]],
        [pi[5], pi[7], pi[8]],
        [pi[6], pi[8], pi[9]],
    ];
    // T = R I_o, then the upper triangle of T Rᵀ.
    let mut t = [[T::zero(); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] = r[(i, 0)] * io[0][j] + r[(i, 1)] * io[1][j] + r[(i, 2)] * io[2][j];
        }
    }
    let rir = |i: usize, j: usize| t[i][0] * r[(j, 0)] + t[i][1] * r[(j, 1)] + t[i][2] * r[(j, 2)];
    let hr = r * Vector3::new(pi[1], pi[2], pi[3]);
    // `p.dot(p)` is nalgebra's `norm_squared` for real scalars, operation for operation.
    let diag = m * p.dot(p) + T::from(2.0) * p.dot(&hr);
    // m (|p|² 1 − p pᵀ) + 2 (p·h_R) 1 − (p h_Rᵀ + h_R pᵀ), entry (i, j).
    let shift = |i: usize, j: usize| {
        let d = if i == j { diag } else { T::zero() };
        d - m * p[i] * p[j] - (p[i] * hr[j] + hr[i] * p[j])
    };
    let h = hr + p * m;
    SVector::<T, 10>::from_column_slice(&[
        m,
        h[0],
        h[1],
        h[2],
        rir(0, 0) + shift(0, 0),
        rir(0, 1) + shift(0, 1),
        rir(0, 2) + shift(0, 2),
        rir(1, 1) + shift(1, 1),
        rir(1, 2) + shift(1, 2),
        rir(2, 2) + shift(2, 2),
    ])
}

/// Rotation from URDF roll-pitch-yaw: `R = Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn rpy(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sr, cr) = crate::arm::sin_cos(roll);
    let (sp, cp) = crate::arm::sin_cos(pitch);
    let (sy, cy) = crate::arm::sin_cos(yaw);
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}
