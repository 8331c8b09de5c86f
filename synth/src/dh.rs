//! Serial arms from Denavit–Hartenberg tables: each row (one per revolute joint) is
//! converted into a [`RevoluteJoint`] (origin pose, axis `z`) of a [`SerialChain`], and the
//! link's inertial data into the chain's ten standard parameters.
//!
//! **Conventions.** `θ_i = q_i + theta_offset_i`; `q_i` is the joint variable the
//! controller sees (`q = 0` is `θ = theta_offset`). Rotations `R_x`, `R_z` and translations
//! `T_x`, `T_z` are about and along the axes of the frame they follow.
//!
//! * [`DhConvention::Standard`] (distal; Denavit–Hartenberg, Spong):
//!   `ᶦ⁻¹T_i = R_z(θ_i) T_z(d_i) T_x(a_i) R_x(α_i)`. Joint `i` rotates about `z_{i−1}`;
//!   frame `i` sits at the far end of link `i`, on joint `i+1`'s axis (the last frame is
//!   the flange). Link `i`'s `com` and `inertia` are given in frame `i`.
//! * [`DhConvention::Modified`] (proximal; Craig): `ᶦ⁻¹T_i = R_x(α_{i−1}) T_x(a_{i−1})
//!   R_z(θ_i) T_z(d_i)`. Row `i` holds `a_{i−1}` and `α_{i−1}` (as in Craig's tables: the
//!   common normal from joint `i−1`'s axis to joint `i`'s) with `d_i` and `θ_i`. Joint `i`
//!   rotates about `z_i`; frame `i` sits on joint `i`. Link `i`'s `com` and `inertia` are
//!   given in frame `i`.
//!
//! In both, frame 0 is the base frame (gravity is given in it) and the inertia is about the
//! centre of mass, with the axes of the link's frame.
//!
//! **Frames of the chain.** [`SerialChain`] puts link `i`'s frame on joint `i`'s axis
//! (`ᶦ⁻¹X_i = origin_i · Rot(axis_i, q_i)`), and its parameters are about that frame's
//! origin. Modified DH frames are such frames: `origin_i = R_x(α_{i−1}) T_x(a_{i−1})
//! T_z(d_i) R_z(offset_i)` (`T_z` and `R_z` commute), and the parameters are the table's.
//! A standard DH frame `i` is not on joint `i`'s axis, so link `i`'s chain frame is
//! `C_i = frame_{i−1} · R_z(θ_i)` and frame `i = C_i · B_i` with the constant
//! `B_i = T_z(d_i) T_x(a_i) R_x(α_i)`; hence `origin_1 = R_z(offset_1)`,
//! `origin_i = B_{i−1} R_z(offset_i)`, and link `i`'s inertial is moved from frame `i` to
//! `C_i` through `B_i` ([`inertial_in_parent`]). [`DhArm::frames`] keeps each `B_i` (the
//! identity for modified DH), so data given in the table's frames (a payload) can be moved
//! the same way.

use crate::arm::Params;
use crate::chain::{RevoluteJoint, SerialChain, chain_params};
use crate::error::SynthError;
use crate::spatial::{Inertial, Pose, inertial_from_com, inertial_in_parent};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Which Denavit–Hartenberg convention a table is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DhConvention {
    /// Distal (classic) DH: `R_z(θ_i) T_z(d_i) T_x(a_i) R_x(α_i)`, frame `i` at the end of link `i`.
    Standard,
    /// Proximal (Craig's modified) DH: `R_x(α_{i−1}) T_x(a_{i−1}) R_z(θ_i) T_z(d_i)`,
    /// frame `i` on joint `i`.
    Modified,
}

impl DhConvention {
    /// `"standard"` or `"modified"`.
    pub fn name(self) -> &'static str {
        match self {
            DhConvention::Standard => "standard",
            DhConvention::Modified => "modified",
        }
    }
}

/// One row of a DH table with the link's inertial data.
#[derive(Debug, Clone, PartialEq)]
pub struct DhLink {
    /// Joint name, for parameter names and messages.
    pub name: String,
    /// Link length `a`, m (modified: `a_{i−1}`).
    pub a: f64,
    /// Link twist `α`, rad (modified: `α_{i−1}`).
    pub alpha: f64,
    /// Link offset `d`, m.
    pub d: f64,
    /// `θ` at `q = 0`, rad.
    pub theta_offset: f64,
    /// Link mass, kg.
    pub mass: f64,
    /// Centre of mass in the link's frame of the convention, m.
    pub com: [f64; 3],
    /// Inertia about the centre of mass, axes of the link's frame, kg·m²:
    /// `[ixx, ixy, ixz, iyy, iyz, izz]`, the entries of the tensor (URDF's convention).
    pub inertia: [f64; 6],
    /// Joint position limits `(lower, upper)` on `q`, rad.
    pub limits: Option<(f64, f64)>,
}

/// A serial arm from a DH table: the chain, its parameters, and the table's link frames.
#[derive(Debug, Clone)]
pub struct DhArm<const N: usize, const P: usize> {
    /// The kinematic chain.
    pub chain: SerialChain<N, P>,
    /// `a = [π_1 … π_N, d_1 … d_N]` about the chain's link frames, with zero friction.
    pub params: Params<P>,
    /// The pose of link `i`'s table frame (the frame its `com` and `inertia` are given in)
    /// in its chain frame: `B_i` for standard DH, the identity for modified DH.
    pub frames: [Pose; N],
}

fn rot_x(angle: f64) -> Matrix3<f64> {
    let (s, c) = crate::arm::sin_cos(angle);
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

fn rot_z(angle: f64) -> Matrix3<f64> {
    let (s, c) = crate::arm::sin_cos(angle);
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

fn field(i: usize, name: &str) -> String {
    format!("arm.links[{i}].{name}")
}

fn check_finite(i: usize, name: &str, xs: &[f64]) -> Result<(), SynthError> {
    if xs.iter().all(|x| x.is_finite()) {
        Ok(())
    } else if xs.len() == 1 {
        Err(SynthError::new(
            field(i, name),
            xs[0],
            "must be a finite number",
        ))
    } else {
        Err(SynthError::new(
            field(i, name),
            plain(xs),
            "must be finite numbers",
        ))
    }
}

/// `[1, 2.5]`: numbers as a scenario or URDF file writes them.
pub(crate) fn plain(xs: &[f64]) -> String {
    let v: Vec<String> = xs.iter().map(|x| format!("{x}")).collect();
    format!("[{}]", v.join(", "))
}

/// The physical checks of a link's inertia about its centre of mass,
/// `[ixx, ixy, ixz, iyy, iyz, izz]`, shared by DH tables and URDF links: finite and
/// positive-definite. Returns the matrix. The triangle inequality of a rigid body's
/// principal moments is [`check_triangle`], applied by the scenario unless
/// `arm.rigid_inertias = false` (identified models such as the paper's arm lump the
/// motors' reflected rotor inertia into the joint-axis moment and break it).
pub fn check_inertia(field: &str, t: &[f64; 6]) -> Result<Matrix3<f64>, SynthError> {
    if !t.iter().all(|x| x.is_finite()) {
        return Err(SynthError::new(field, plain(t), "must be finite numbers"));
    }
    let m = Matrix3::new(t[0], t[1], t[2], t[1], t[3], t[4], t[2], t[4], t[5]);
    if m.cholesky().is_none() {
        return Err(SynthError::new(
            field,
            plain(t),
            "must be positive-definite ([ixx, ixy, ixz, iyy, iyz, izz] about the centre of mass)",
        ));
    }
    Ok(m)
}

/// The triangle inequality of a rigid body's principal moments (each at most the sum of
/// the other two, to a relative 1e-9 of their sum, so thin rods and flat plates pass):
/// a link inertia that breaks it belongs to no rigid body. `t` is
/// `[ixx, ixy, ixz, iyy, iyz, izz]`, already checked by [`check_inertia`].
pub fn check_triangle(field: &str, t: &[f64; 6]) -> Result<(), SynthError> {
    let m = Matrix3::new(t[0], t[1], t[2], t[1], t[3], t[4], t[2], t[4], t[5]);
    let mut p: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
    p.sort_by(f64::total_cmp);
    let sum: f64 = p.iter().sum();
    if p[2] > (p[0] + p[1]) + 1e-9 * sum {
        return Err(SynthError::new(
            field,
            plain(t),
            format!(
                "principal moments [{:.6e}, {:.6e}, {:.6e}] break the triangle inequality (the largest exceeds the sum of the others), so no rigid body has them; for an identified model that lumps rotor inertia into a link, set arm.rigid_inertias = false",
                p[0], p[1], p[2]
            ),
        ));
    }
    Ok(())
}

/// The inertia about the centre of mass as a matrix, checked positive-definite.
fn inertia_matrix(i: usize, t: &[f64; 6]) -> Result<Matrix3<f64>, SynthError> {
    check_inertia(&field(i, "inertia"), t)
}

/// Check one row: finite geometry, `mass >= 0`, finite `com`, a physical inertia
/// ([`check_inertia`]), finite limits with `lower < upper`.
pub fn validate_link(i: usize, l: &DhLink) -> Result<(), SynthError> {
    for (name, x) in [
        ("a", l.a),
        ("alpha", l.alpha),
        ("d", l.d),
        ("theta_offset", l.theta_offset),
        ("mass", l.mass),
    ] {
        check_finite(i, name, &[x])?;
    }
    if l.mass < 0.0 {
        return Err(SynthError::new(field(i, "mass"), l.mass, "must be >= 0"));
    }
    check_finite(i, "com", &l.com)?;
    inertia_matrix(i, &l.inertia)?;
    if let Some((lo, hi)) = l.limits {
        check_finite(i, "limits", &[lo, hi])?;
        if lo >= hi {
            return Err(SynthError::new(
                field(i, "limits"),
                format!("[{lo}, {hi}]"),
                "must be [lower, upper] with lower < upper",
            ));
        }
    }
    Ok(())
}

/// `B = T_z(d) T_x(a) R_x(α)`: a standard DH frame in its link's chain frame.
fn distal(l: &DhLink) -> Pose {
    Pose {
        r: rot_x(l.alpha),
        p: Vector3::new(l.a, 0.0, l.d),
    }
}

/// The joints of the chain and each link's table frame in its chain frame.
fn joints(convention: DhConvention, links: &[DhLink]) -> (Vec<RevoluteJoint>, Vec<Pose>) {
    let mut joints = Vec::with_capacity(links.len());
    let mut frames = Vec::with_capacity(links.len());
    for (i, l) in links.iter().enumerate() {
        let origin = match convention {
            DhConvention::Standard => {
                let before = if i == 0 {
                    Pose::identity()
                } else {
                    distal(&links[i - 1])
                };
                before.then(&Pose {
                    r: rot_z(l.theta_offset),
                    p: Vector3::zeros(),
                })
            }
            DhConvention::Modified => {
                let rx = rot_x(l.alpha);
                Pose {
                    r: rx * rot_z(l.theta_offset),
                    p: rx * Vector3::new(l.a, 0.0, l.d),
                }
            }
        };
        frames.push(match convention {
            DhConvention::Standard => distal(l),
            DhConvention::Modified => Pose::identity(),
        });
        joints.push(RevoluteJoint {
            name: l.name.clone(),
            origin,
            axis: Vector3::z(),
            limits: l.limits,
        });
    }
    (joints, frames)
}

/// Build an arm of exactly `N` joints (`P = 11 N`) from a DH table, gravity `gravity`
/// (m/s²) in the base frame. Friction is zero in [`DhArm::params`] (set it in `a`).
/// Errors name the row and the field (`arm.links[i].mass`).
pub fn load<const N: usize, const P: usize>(
    convention: DhConvention,
    links: &[DhLink],
    gravity: Vector3<f64>,
) -> Result<DhArm<N, P>, SynthError> {
    if links.len() != N {
        return Err(SynthError::new(
            "arm.links",
            format!("<{} links>", links.len()),
            format!("expected {N}"),
        ));
    }
    for (i, l) in links.iter().enumerate() {
        validate_link(i, l)?;
    }
    let (joints, frames) = joints(convention, links);
    let inertials: [Inertial; N] = std::array::from_fn(|i| {
        let l = &links[i];
        let t = &l.inertia;
        let ic = Matrix3::new(t[0], t[1], t[2], t[1], t[3], t[4], t[2], t[4], t[5]);
        let own = inertial_from_com(l.mass, &Vector3::from(l.com), &ic);
        match convention {
            DhConvention::Standard => inertial_in_parent(&own, &frames[i]),
            DhConvention::Modified => own,
        }
    });
    let params = chain_params::<N, P>(&inertials, &[0.0; N]);
    Ok(DhArm {
        chain: SerialChain::new(joints, gravity)?,
        params,
        frames: std::array::from_fn(|i| frames[i]),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::{Arm, Matrix, Vector};
    use crate::{TwoLinkHorizontal, paper};
    use nalgebra::Matrix4;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn link(a: f64, alpha: f64, d: f64, mass: f64, com: [f64; 3], inertia: [f64; 6]) -> DhLink {
        DhLink {
            name: String::new(),
            a,
            alpha,
            d,
            theta_offset: 0.0,
            mass,
            com,
            inertia,
            limits: None,
        }
    }

    fn named(mut links: Vec<DhLink>) -> Vec<DhLink> {
        for (i, l) in links.iter_mut().enumerate() {
            l.name = format!("joint{}", i + 1);
        }
        links
    }

    /// The paper's arm with a(250 g) (the values of examples/paper_arm.urdf): link 1 of
    /// 1.897 kg, centre of mass 0.16 m from joint 1, I1 = 0.1301768 kg·m² about z; link 2
    /// (with the payload) 0.4859375 kg at 0.2 m from joint 2, I2 = 0.0080625; l1 = 0.32 m.
    /// Standard DH puts link i's frame at its far end: a2 = 0.23 m (Table 1) is arbitrary.
    fn paper_arm(convention: DhConvention) -> Vec<DhLink> {
        let i1 = [0.001, 0.0, 0.0, 0.02, 0.0, 0.1301768];
        let i2 = [0.0001, 0.0, 0.0, 0.002, 0.0, 0.0080625];
        named(match convention {
            DhConvention::Standard => vec![
                link(0.32, 0.0, 0.0, 1.897, [0.16 - 0.32, 0.0, 0.0], i1),
                link(0.23, 0.0, 0.0, 0.4859375, [0.2 - 0.23, 0.0, 0.0], i2),
            ],
            DhConvention::Modified => vec![
                link(0.0, 0.0, 0.0, 1.897, [0.16, 0.0, 0.0], i1),
                link(0.32, 0.0, 0.0, 0.4859375, [0.2, 0.0, 0.0], i2),
            ],
        })
    }

    const BOTH: [DhConvention; 2] = [DhConvention::Standard, DhConvention::Modified];

    fn rand_vec<const N: usize>(rng: &mut ChaCha8Rng, r: f64) -> Vector<N> {
        Vector::<N>::from_fn(|_, _| rng.random_range(-r..r))
    }

    fn close<const R: usize, const C: usize>(
        a: &nalgebra::SMatrix<f64, R, C>,
        b: &nalgebra::SMatrix<f64, R, C>,
        tol: f64,
    ) -> bool {
        (a - b).amax() <= tol * (1.0 + b.amax())
    }

    /// (a) The paper's planar arm as a DH table, in both conventions, is the closed form
    /// with a(250 g): M, C, D, G (zero: gravity along the joint axes) and Φ a.
    #[test]
    fn paper_arm_as_dh_matches_closed_form() {
        let a = paper::params_at_payload(paper::PAYLOAD_MAX);
        for conv in BOTH {
            let arm = load::<2, 22>(conv, &paper_arm(conv), Vector3::new(0.0, 0.0, -9.81)).unwrap();
            let mut p = arm.params;
            p[20] = a[3];
            p[21] = a[4];
            let c = &arm.chain;
            let mut rng = ChaCha8Rng::seed_from_u64(13);
            for _ in 0..200 {
                let (q, qd, phi, psi) = (
                    rand_vec::<2>(&mut rng, 3.0),
                    rand_vec::<2>(&mut rng, 3.0),
                    rand_vec::<2>(&mut rng, 3.0),
                    rand_vec::<2>(&mut rng, 3.0),
                );
                let h = TwoLinkHorizontal;
                let tol = 1e-12;
                assert!(
                    (c.mass_matrix(&p, &q) - h.mass_matrix(&a, &q)).amax() < tol,
                    "{conv:?}: M"
                );
                assert!(
                    (c.coriolis_matrix(&p, &q, &qd) - h.coriolis_matrix(&a, &q, &qd)).amax() < tol,
                    "{conv:?}: C"
                );
                assert!(
                    (c.friction(&p, &qd) - h.friction(&a, &qd)).amax() < tol,
                    "{conv:?}: D"
                );
                assert!(c.gravity_torque(&p, &q).amax() < tol, "{conv:?}: G");
                let lhs = c.regressor(&q, &qd, &phi, &psi) * p;
                let rhs = h.regressor(&q, &qd, &phi, &psi) * a;
                assert!((lhs - rhs).amax() < tol, "{conv:?}: Φ a");
            }
        }
    }

    fn example(name: &str) -> String {
        std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../examples")
                .join(name),
        )
        .unwrap()
    }

    fn diag(x: f64, y: f64, z: f64) -> [f64; 6] {
        [x, 0.0, 0.0, y, 0.0, z]
    }

    /// examples/arm6.urdf written as DH tables (derived by hand from the URDF's joint
    /// origins; see examples/arm6_dh.toml for the standard table and its derivation).
    fn arm6(convention: DhConvention) -> Vec<DhLink> {
        use std::f64::consts::FRAC_PI_2 as H;
        named(match convention {
            // Craig's frames are the URDF's link frames: the inertials are the URDF's.
            DhConvention::Modified => vec![
                link(0.0, 0.0, 0.089, 3.7, [0.0; 3], diag(0.0103, 0.0103, 0.0067)),
                link(
                    0.0,
                    H,
                    0.0,
                    8.4,
                    [0.21, 0.0, 0.0],
                    diag(0.0151, 0.1339, 0.1339),
                ),
                link(
                    0.425,
                    0.0,
                    0.0,
                    2.3,
                    [0.19, 0.0, 0.0],
                    diag(0.0041, 0.0312, 0.0312),
                ),
                link(
                    0.392,
                    0.0,
                    0.109,
                    1.2,
                    [0.0; 3],
                    diag(0.0022, 0.0022, 0.002),
                ),
                link(0.0, H, 0.095, 1.2, [0.0; 3], diag(0.0022, 0.0022, 0.002)),
                link(
                    0.0,
                    -H,
                    0.082,
                    0.25,
                    [0.0, 0.0, 0.02],
                    diag(0.0002, 0.0002, 0.0002),
                ),
            ],
            // Distal frames: frame i sits on joint i+1's axis, so centres of mass and the
            // axes of the inertias move (a rotation by ±π/2 about x swaps y and z).
            DhConvention::Standard => vec![
                link(0.0, H, 0.089, 3.7, [0.0; 3], diag(0.0103, 0.0067, 0.0103)),
                link(
                    0.425,
                    0.0,
                    0.0,
                    8.4,
                    [-0.215, 0.0, 0.0],
                    diag(0.0151, 0.1339, 0.1339),
                ),
                link(
                    0.392,
                    0.0,
                    0.109,
                    2.3,
                    [-0.202, 0.0, -0.109],
                    diag(0.0041, 0.0312, 0.0312),
                ),
                link(0.0, H, 0.0, 1.2, [0.0; 3], diag(0.0022, 0.002, 0.0022)),
                link(0.0, -H, 0.095, 1.2, [0.0; 3], diag(0.0022, 0.002, 0.0022)),
                link(
                    0.0,
                    0.0,
                    0.082,
                    0.25,
                    [0.0, 0.0, 0.02],
                    diag(0.0002, 0.0002, 0.0002),
                ),
            ],
        })
    }

    /// (b) The UR-like 6-joint arm as DH tables (both conventions) and as URDF
    /// (examples/arm6.urdf, an independent path: urdf-rs, rpy, fixed-joint lumping) gives
    /// the same M, G, C and Φ a at random configurations.
    #[test]
    fn arm6_as_dh_matches_its_urdf() {
        let g = Vector3::new(0.0, 0.0, -9.81);
        let u = crate::urdf::load::<6, 66>(&example("arm6.urdf"), g).unwrap();
        let mut pu = u.params;
        for k in 60..66 {
            pu[k] = 0.0;
        }
        for conv in BOTH {
            let d = load::<6, 66>(conv, &arm6(conv), g).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(17);
            for _ in 0..200 {
                let (q, qd, phi, psi) = (
                    rand_vec::<6>(&mut rng, 3.2),
                    rand_vec::<6>(&mut rng, 2.0),
                    rand_vec::<6>(&mut rng, 2.0),
                    rand_vec::<6>(&mut rng, 2.0),
                );
                let (mu, md) = (
                    u.chain.mass_matrix(&pu, &q),
                    d.chain.mass_matrix(&d.params, &q),
                );
                assert!(close(&md, &mu, 1e-12), "{conv:?}: M {md} vs {mu}");
                let (gu, gd) = (
                    u.chain.gravity_torque(&pu, &q),
                    d.chain.gravity_torque(&d.params, &q),
                );
                assert!(close(&gd, &gu, 1e-12), "{conv:?}: G {gd} vs {gu}");
                assert!(
                    close(
                        &d.chain.coriolis_matrix(&d.params, &q, &qd),
                        &u.chain.coriolis_matrix(&pu, &q, &qd),
                        1e-12
                    ),
                    "{conv:?}: C"
                );
                assert!(
                    close(
                        &(d.chain.regressor(&q, &qd, &phi, &psi) * d.params),
                        &(u.chain.regressor(&q, &qd, &phi, &psi) * pu),
                        1e-12
                    ),
                    "{conv:?}: Φ a"
                );
            }
            // Modified DH frames are the URDF's link frames: the parameters agree too.
            if conv == DhConvention::Modified {
                assert!(close(&d.params, &pu, 1e-12), "modified DH parameters");
            }
        }
    }

    /// The textbook DH transform of one row at joint angle `q`, as a 4×4 matrix.
    fn dh_matrix(conv: DhConvention, l: &DhLink, q: f64) -> Matrix4<f64> {
        let th = q + l.theta_offset;
        let rz = |t: f64| {
            let (s, c) = t.sin_cos();
            Matrix4::new(
                c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
            )
        };
        let rx = |t: f64| {
            let (s, c) = t.sin_cos();
            Matrix4::new(
                1.0, 0.0, 0.0, 0.0, 0.0, c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0,
            )
        };
        let tx = |x: f64| Matrix4::new_translation(&Vector3::new(x, 0.0, 0.0));
        let tz = |z: f64| Matrix4::new_translation(&Vector3::new(0.0, 0.0, z));
        match conv {
            DhConvention::Standard => rz(th) * tz(l.d) * tx(l.a) * rx(l.alpha),
            DhConvention::Modified => rx(l.alpha) * tx(l.a) * rz(th) * tz(l.d),
        }
    }

    /// Each link's table frame in the base frame, by the textbook products.
    fn frames_fk(conv: DhConvention, links: &[DhLink], q: &[f64]) -> Vec<Matrix4<f64>> {
        let mut t = Matrix4::identity();
        links
            .iter()
            .zip(q)
            .map(|(l, &qi)| {
                t *= dh_matrix(conv, l, qi);
                t
            })
            .collect()
    }

    fn random_table(rng: &mut ChaCha8Rng) -> Vec<DhLink> {
        named(
            (0..4)
                .map(|_| {
                    let mut l = link(
                        rng.random_range(-0.4..0.4),
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-0.3..0.3),
                        rng.random_range(0.2..3.0),
                        [
                            rng.random_range(-0.2..0.2),
                            rng.random_range(-0.2..0.2),
                            rng.random_range(-0.2..0.2),
                        ],
                        [0.0; 6],
                    );
                    // A random positive-definite inertia: principal moments and a rotation.
                    let r = nalgebra::Rotation3::from_euler_angles(
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-3.0..3.0),
                    );
                    let m = r.matrix()
                        * Matrix3::from_diagonal(&Vector3::new(
                            rng.random_range(0.01..0.05),
                            rng.random_range(0.01..0.05),
                            rng.random_range(0.01..0.05),
                        ))
                        * r.matrix().transpose();
                    l.inertia = [
                        m[(0, 0)],
                        m[(0, 1)],
                        m[(0, 2)],
                        m[(1, 1)],
                        m[(1, 2)],
                        m[(2, 2)],
                    ];
                    l.theta_offset = rng.random_range(-3.0..3.0);
                    l
                })
                .collect(),
        )
    }

    /// Independent of the chain: with the textbook DH products, `G = ∂U/∂q`
    /// (`U = −Σ m gᵀ p_com`) and `M = Σ m J_vᵀ J_v + J_ωᵀ R I_c Rᵀ J_ω` (Jacobians by central
    /// differences of the link frames), for random tables in both conventions (arbitrary
    /// twists, offsets, full inertia tensors).
    #[test]
    fn random_tables_match_textbook_kinematics() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let g = Vector3::new(1.0, -2.0, -9.81);
        for conv in BOTH {
            for _ in 0..10 {
                let links = random_table(&mut rng);
                let arm = load::<4, 44>(conv, &links, g).unwrap();
                let q: Vec<f64> = (0..4).map(|_| rng.random_range(-3.0..3.0)).collect();
                let qv = Vector::<4>::from_column_slice(&q);
                let com = |q: &[f64]| -> Vec<Vector3<f64>> {
                    frames_fk(conv, &links, q)
                        .iter()
                        .zip(&links)
                        .map(|(t, l)| {
                            (t * nalgebra::Vector4::new(l.com[0], l.com[1], l.com[2], 1.0)).xyz()
                        })
                        .collect()
                };
                let rot = |q: &[f64]| -> Vec<Matrix3<f64>> {
                    frames_fk(conv, &links, q)
                        .iter()
                        .map(|t| t.fixed_view::<3, 3>(0, 0).into_owned())
                        .collect()
                };
                let energy = |q: &[f64]| -> f64 {
                    com(q)
                        .iter()
                        .zip(&links)
                        .map(|(p, l)| -l.mass * g.dot(p))
                        .sum()
                };
                let h = 1e-6;
                let shifted = |j: usize, s: f64| {
                    let mut x = q.clone();
                    x[j] += s;
                    x
                };
                let g_fd = Vector::<4>::from_fn(|j, _| {
                    (energy(&shifted(j, h)) - energy(&shifted(j, -h))) / (2.0 * h)
                });
                let g_chain = arm.chain.gravity_torque(&arm.params, &qv);
                assert!(
                    (g_chain - g_fd).amax() < 1e-6 * (1.0 + g_fd.amax()),
                    "{conv:?}: G {g_chain} vs {g_fd}"
                );
                // Jacobians of every link's centre of mass and orientation.
                let r0 = rot(&q);
                let mut m_fd = Matrix::<4>::zeros();
                let mut jv = vec![nalgebra::SMatrix::<f64, 3, 4>::zeros(); 4];
                let mut jw = vec![nalgebra::SMatrix::<f64, 3, 4>::zeros(); 4];
                for j in 0..4 {
                    let (pp, pm) = (com(&shifted(j, h)), com(&shifted(j, -h)));
                    let (rp, rm) = (rot(&shifted(j, h)), rot(&shifted(j, -h)));
                    for k in 0..4 {
                        jv[k].set_column(j, &((pp[k] - pm[k]) / (2.0 * h)));
                        let w = (rp[k] - rm[k]) / (2.0 * h) * r0[k].transpose();
                        jw[k].set_column(j, &Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]));
                    }
                }
                for k in 0..4 {
                    let t = &links[k].inertia;
                    let ic = Matrix3::new(t[0], t[1], t[2], t[1], t[3], t[4], t[2], t[4], t[5]);
                    let iw = r0[k] * ic * r0[k].transpose();
                    m_fd +=
                        jv[k].transpose() * jv[k] * links[k].mass + jw[k].transpose() * iw * jw[k];
                }
                let m_chain = arm.chain.mass_matrix(&arm.params, &qv);
                assert!(
                    (m_chain - m_fd).amax() < 1e-6 * (1.0 + m_fd.amax()),
                    "{conv:?}: M {m_chain} vs {m_fd}"
                );
            }
        }
    }

    /// `theta_offset` shifts the joint variable: the arm with offsets δ at q is the arm
    /// without them at q + δ.
    #[test]
    fn theta_offset_shifts_the_joint_variable() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let g = Vector3::new(0.0, 0.0, -9.81);
        for conv in BOTH {
            let with = random_table(&mut rng);
            let mut without = with.clone();
            for l in &mut without {
                l.theta_offset = 0.0;
            }
            let (a, b) = (
                load::<4, 44>(conv, &with, g).unwrap(),
                load::<4, 44>(conv, &without, g).unwrap(),
            );
            let off = Vector::<4>::from_fn(|i, _| with[i].theta_offset);
            for _ in 0..20 {
                let q = rand_vec::<4>(&mut rng, 3.0);
                assert!(close(
                    &a.chain.mass_matrix(&a.params, &q),
                    &b.chain.mass_matrix(&b.params, &(q + off)),
                    1e-12
                ));
                assert!(close(
                    &a.chain.gravity_torque(&a.params, &q),
                    &b.chain.gravity_torque(&b.params, &(q + off)),
                    1e-12
                ));
            }
        }
    }

    #[test]
    fn bad_rows_are_named() {
        let g = Vector3::zeros();
        let base = paper_arm(DhConvention::Modified);
        type Spoil = fn(&mut DhLink);
        let cases: Vec<(Spoil, &str)> = vec![
            (|l| l.mass = -1.0, "arm.links[1].mass = -1"),
            (|l| l.a = f64::NAN, "arm.links[1].a = NaN"),
            (|l| l.alpha = f64::INFINITY, "arm.links[1].alpha = inf"),
            (|l| l.com[2] = f64::NAN, "arm.links[1].com"),
            (
                |l| l.inertia = [0.01, 0.0, 0.0, 0.01, 0.0, -0.01],
                "arm.links[1].inertia",
            ),
            (
                |l| l.inertia = [0.01, 0.02, 0.0, 0.01, 0.0, 0.01],
                "positive-definite",
            ),
            (|l| l.limits = Some((1.0, -1.0)), "arm.links[1].limits"),
        ];
        for (spoil, needle) in cases {
            let mut links = base.clone();
            spoil(&mut links[1]);
            let e = load::<2, 22>(DhConvention::Standard, &links, g).unwrap_err();
            assert!(
                e.to_string().contains(needle),
                "{e} should contain {needle}"
            );
        }
        let e = load::<3, 33>(DhConvention::Standard, &base, g).unwrap_err();
        assert!(e.to_string().contains("arm.links"), "{e}");
    }
}
