//! Serial chains against the closed-form vertical two-link arm, and physics identities of
//! random chains (Pinocchio's unittest/crba.cpp and rnea.cpp style).

use nalgebra::{Matrix3, SMatrix, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rled_synth::chain::{RevoluteJoint, SerialChain, chain_params};
use rled_synth::lanes::{LVec, Lane, LaneMask, Lanes};
use rled_synth::rate::desired_current_rate;
use rled_synth::spatial::{Inertial, Pose, inertial_from_com, rpy};
use rled_synth::{
    Arm, ControllerKind, Gains, LawState, Measurement, Motors, Params, Sinusoid, TwoLinkHorizontal,
    TwoLinkPhysical, TwoLinkVertical, Vector, VoltageLaw, paper,
};
use rled_synth::{Trajectory, urdf};

const PHYS: TwoLinkPhysical = TwoLinkPhysical {
    mass: [1.897, 0.253],
    length: [0.32, 0.23],
    com: [0.16, 0.115],
    inertia: [0.016, 0.0011],
    friction: [0.0215, 0.0024],
    g: 9.81,
};

/// The vertical two-link arm as a chain: both joints about z, gravity along −y.
fn vertical_chain() -> (SerialChain<2, 22>, Params<22>) {
    let joints = vec![
        RevoluteJoint {
            name: "j1".into(),
            origin: Pose::identity(),
            axis: Vector3::z(),
            limits: None,
        },
        RevoluteJoint {
            name: "j2".into(),
            origin: Pose {
                r: Matrix3::identity(),
                p: Vector3::new(PHYS.length[0], 0.0, 0.0),
            },
            axis: Vector3::z(),
            limits: None,
        },
    ];
    let chain = SerialChain::<2, 22>::new(joints, PHYS.gravity_vector()).unwrap();
    // The in-plane inertia is I about z; the other two axes do not enter planar motion.
    let links: [Inertial; 2] = std::array::from_fn(|i| {
        inertial_from_com(
            PHYS.mass[i],
            &Vector3::new(PHYS.com[i], 0.0, 0.0),
            &Matrix3::from_diagonal(&Vector3::new(0.003, 0.004, PHYS.inertia[i])),
        )
    });
    (chain, chain_params(&links, &PHYS.friction))
}

fn rand_vec<const N: usize>(rng: &mut ChaCha8Rng, r: f64) -> Vector<N> {
    Vector::<N>::from_fn(|_, _| rng.random_range(-r..r))
}

#[test]
fn chain_reproduces_the_closed_form_vertical_arm() {
    let (chain, ac) = vertical_chain();
    let a = PHYS.params(0.0);
    let closed = TwoLinkVertical;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..200 {
        let (q, qd, phi, psi) = (
            rand_vec::<2>(&mut rng, 3.0),
            rand_vec::<2>(&mut rng, 3.0),
            rand_vec::<2>(&mut rng, 3.0),
            rand_vec::<2>(&mut rng, 3.0),
        );
        let tol = 1e-12;
        assert!(
            (chain.mass_matrix(&ac, &q) - closed.mass_matrix(&a, &q)).amax() < tol,
            "M"
        );
        assert!(
            (chain.coriolis_matrix(&ac, &q, &qd) - closed.coriolis_matrix(&a, &q, &qd)).amax()
                < tol,
            "C: {} vs {}",
            chain.coriolis_matrix(&ac, &q, &qd),
            closed.coriolis_matrix(&a, &q, &qd)
        );
        assert!(
            (chain.friction(&ac, &qd) - closed.friction(&a, &qd)).amax() < tol,
            "D"
        );
        assert!(
            (chain.gravity_torque(&ac, &q) - closed.gravity_torque(&a, &q)).amax() < tol,
            "G"
        );
        let lhs = chain.regressor(&q, &qd, &phi, &psi) * ac;
        let rhs = closed.regressor(&q, &qd, &phi, &psi) * a;
        assert!((lhs - rhs).amax() < tol, "Φ a");
    }
}

/// A random chain: random joint origins and axes, random physical link inertias.
fn random_chain<const N: usize, const P: usize>(
    rng: &mut ChaCha8Rng,
) -> (SerialChain<N, P>, Params<P>) {
    let joints = (0..N)
        .map(|i| {
            let axis = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            RevoluteJoint {
                name: format!("j{i}"),
                origin: Pose {
                    r: rpy(
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-1.5..1.5),
                        rng.random_range(-3.0..3.0),
                    ),
                    p: Vector3::new(
                        rng.random_range(-0.3..0.3),
                        rng.random_range(-0.3..0.3),
                        rng.random_range(0.0..0.4),
                    ),
                },
                axis: axis.normalize(),
                limits: None,
            }
        })
        .collect();
    let chain = SerialChain::<N, P>::new(joints, Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let links: [Inertial; N] = std::array::from_fn(|_| {
        let m = rng.random_range(0.5..3.0);
        let c = Vector3::new(
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
            rng.random_range(0.0..0.2),
        );
        // A physical inertia: principal moments satisfying the triangle inequality, rotated.
        let (x, y): (f64, f64) = (rng.random_range(0.01..0.05), rng.random_range(0.01..0.05));
        let z = rng.random_range((x - y).abs() + 0.001..x + y);
        let r = rpy(
            rng.random_range(-3.0..3.0),
            rng.random_range(-1.5..1.5),
            rng.random_range(-3.0..3.0),
        );
        inertial_from_com(
            m,
            &c,
            &(r * Matrix3::from_diagonal(&Vector3::new(x, y, z)) * r.transpose()),
        )
    });
    let friction: [f64; N] = std::array::from_fn(|_| rng.random_range(0.0..0.1));
    (chain, chain_params(&links, &friction))
}

fn identities<const N: usize, const P: usize>(seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..5 {
        let (chain, a) = random_chain::<N, P>(&mut rng);
        for _ in 0..10 {
            let (q, qd, qdd) = (
                rand_vec::<N>(&mut rng, 3.0),
                rand_vec::<N>(&mut rng, 2.0),
                rand_vec::<N>(&mut rng, 2.0),
            );
            let m = chain.mass_matrix(&a, &q);
            assert!((m - m.transpose()).amax() < 1e-12, "M symmetric");
            assert!(m.cholesky().is_some(), "M positive-definite");
            // Each column of M is inverse dynamics of a unit acceleration minus the bias.
            let z = Vector::<N>::zeros();
            let bias = chain.inverse_dynamics(&a, &q, &qd, &z);
            for k in 0..N {
                let mut e = Vector::<N>::zeros();
                e[k] = 1.0;
                let col = chain.inverse_dynamics(&a, &q, &qd, &e) - bias;
                assert!((col - m.column(k)).amax() < 1e-10, "column {k} of M");
            }
            // Ṁ − 2C skew-symmetric, Ṁ by a central difference along θ̇.
            let h = 1e-6;
            let mdot = (chain.mass_matrix(&a, &(q + qd * h))
                - chain.mass_matrix(&a, &(q - qd * h)))
                / (2.0 * h);
            let nn = mdot - chain.coriolis_matrix(&a, &q, &qd) * 2.0;
            assert!(
                (nn + nn.transpose()).amax() < 1e-7,
                "Ṁ − 2C skew: {:e}",
                (nn + nn.transpose()).amax()
            );
            // C θ̇ is the bias at zero gravity (and zero friction).
            let mut a0 = a;
            for i in 0..N {
                a0[10 * N + i] = 0.0;
            }
            let g = chain.gravity_torque(&a0, &q);
            let cq = chain.coriolis_matrix(&a0, &q, &qd) * qd;
            assert!(
                (cq - (chain.inverse_dynamics(&a0, &q, &qd, &z) - g)).amax() < 1e-10,
                "C θ̇ = bias"
            );
            // Φ a equals inverse dynamics.
            let tau = chain.inverse_dynamics(&a, &q, &qd, &qdd);
            assert!(
                (chain.regressor(&q, &qd, &qdd, &qd) * a - tau).amax() < 1e-10,
                "Φ a = τ"
            );
            // And the general Property 3 with independent φ, ψ.
            let (phi, psi) = (rand_vec::<N>(&mut rng, 2.0), rand_vec::<N>(&mut rng, 2.0));
            let t = chain.terms(&a, &q, &qd);
            let lhs = t.m * phi + t.c * psi + t.d + t.g;
            assert!(
                (chain.regressor(&q, &qd, &phi, &psi) * a - lhs).amax() < 1e-10,
                "Property 3"
            );
            // The laws' one-pass product is the same sum.
            assert!(
                (chain.torque_terms(&a, &q, &qd, &phi, &psi) - lhs).amax() < 1e-10,
                "torque_terms = M φ + C ψ + D + G"
            );
            // Forward dynamics inverts inverse dynamics.
            let back = chain.forward_dynamics(&a, &q, &qd, &tau).unwrap();
            assert!((back - qdd).amax() < 1e-8, "forward ∘ inverse");
        }
    }
}

#[test]
fn random_chain_identities_3() {
    identities::<3, 33>(3);
}

#[test]
fn random_chain_identities_6() {
    identities::<6, 66>(6);
}

#[test]
fn random_chain_identities_7() {
    identities::<7, 77>(7);
}

/// The chain's Lipschitz constants bound how fast λmax and λmin of M can change with θ
/// (checked on random pairs of configurations of random chains), and M does not depend
/// on the first joint (K_0 = 0).
#[test]
fn inertia_lipschitz_constants_hold() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for _ in 0..5 {
        let (chain, a) = random_chain::<4, 44>(&mut rng);
        let k = chain.inertia_lipschitz(&a).unwrap();
        assert_eq!(k[0], 0.0);
        for _ in 0..50 {
            let q = rand_vec::<4>(&mut rng, 3.0);
            let dq = rand_vec::<4>(&mut rng, 0.5);
            let e0 = chain.mass_matrix(&a, &q).symmetric_eigenvalues();
            let e1 = chain.mass_matrix(&a, &(q + dq)).symmetric_eigenvalues();
            let allowed: f64 = (0..4).map(|j| k[j] * dq[j].abs()).sum();
            assert!(
                (e1.max() - e0.max()).abs() <= allowed,
                "λmax moved {} > {allowed}",
                (e1.max() - e0.max()).abs()
            );
            assert!(
                (e1.min() - e0.min()).abs() <= allowed,
                "λmin moved more than allowed"
            );
        }
    }
}

// ---- Exact rates ------------------------------------------------------------------------

/// Step of the central differences the exact rates are checked against: small enough that
/// the truncation error (≈ h² · third derivative) is far below the tolerance, large enough
/// that rounding (≈ 1e-16 / h) is too.
const H: f64 = 1e-5;

/// `(f(h) − f(−h)) / 2h`.
fn central<const R: usize, const C: usize>(
    f: impl Fn(f64) -> SMatrix<f64, R, C>,
) -> SMatrix<f64, R, C> {
    (f(H) - f(-H)) / (2.0 * H)
}

/// `‖exact − reference‖_max ≤ rel ‖reference‖_max` (plus 1e-12 for rounding), and the
/// reference is not negligible, so the comparison means something.
fn assert_close<const R: usize, const C: usize>(
    what: &str,
    exact: &SMatrix<f64, R, C>,
    reference: &SMatrix<f64, R, C>,
    rel: f64,
) {
    let err = (exact - reference).amax();
    let scale = reference.amax();
    assert!(
        err <= rel * scale + 1e-12,
        "{what}: error {err:e} at scale {scale:e}\nexact {exact}reference {reference}"
    );
}

/// Each exact rate of random chains against a central difference along the motion
/// `θ(t) = θ + t θ̇`, `θ̇(t) = θ̇ + t θ̈` (and `φ + t φ̇`, `ψ + t ψ̇` for Φ), to 1e-7
/// relative; and, exactly (to rounding), the consistency of the three independent exact
/// paths: `Ṁ = C + Cᵀ` (`mass_matrix_rate`), the dual Newton–Euler `Ċ`, `Ġ`, and the dual
/// regressor `Φ̇`.
fn rates_against_differences<const N: usize, const P: usize>(seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..3 {
        let (chain, a) = random_chain::<N, P>(&mut rng);
        assert!(chain.has_exact_rates());
        for _ in 0..10 {
            let [q, qd, qdd, phi, phi_rate, psi, psi_rate] =
                [3.0, 2.0, 5.0, 2.0, 5.0, 2.0, 5.0].map(|r| rand_vec::<N>(&mut rng, r));
            let rel = 1e-7;

            let mdot = chain.mass_matrix_rate(&a, &q, &qd);
            let fd = central(|h| chain.mass_matrix(&a, &(q + qd * h)));
            assert_close("Ṁ", &mdot, &fd, rel);

            let cdot = chain.coriolis_matrix_rate(&a, &q, &qd, &qdd);
            let fd = central(|h| chain.coriolis_matrix(&a, &(q + qd * h), &(qd + qdd * h)));
            assert_close("Ċ", &cdot, &fd, rel);

            let ddot = chain.friction_rate(&a, &qd, &qdd);
            let fd = central(|h| chain.friction(&a, &(qd + qdd * h)));
            assert_close("Ḋ", &ddot, &fd, rel);

            let gdot = chain.gravity_torque_rate(&a, &q, &qd);
            let fd = central(|h| chain.gravity_torque(&a, &(q + qd * h)));
            assert_close("Ġ", &gdot, &fd, rel);

            let phidot = chain.regressor_rate(&q, &qd, &qdd, &phi, &phi_rate, &psi, &psi_rate);
            let fd = central(|h| {
                chain.regressor(
                    &(q + qd * h),
                    &(qd + qdd * h),
                    &(phi + phi_rate * h),
                    &(psi + psi_rate * h),
                )
            });
            assert_close("Φ̇", &phidot, &fd, rel);

            // Exact against exact (rounding only). Property 2 with the exact Ṁ.
            let c = chain.coriolis_matrix(&a, &q, &qd);
            let skew = mdot - c * 2.0;
            let asym = (skew + skew.transpose()).amax();
            assert!(asym <= 1e-12 * mdot.amax(), "Ṁ − 2C skew: {asym:e}");
            // Ṁ from the dual regressor alone (independent of C): Φ̇ a is affine in φ, so
            // Φ̇(φ = e_k) a − Φ̇(φ = 0) a = Ṁ e_k, which must be column k of C + Cᵀ.
            let z = Vector::<N>::zeros();
            let base = chain.regressor_rate(&q, &qd, &qdd, &z, &z, &z, &z) * a;
            let mdot_phi = SMatrix::<f64, N, N>::from_fn(|i, k| {
                let mut e = z;
                e[k] = 1.0;
                (chain.regressor_rate(&q, &qd, &qdd, &e, &z, &z, &z) * a - base)[i]
            });
            assert_close("Ṁ = C + Cᵀ", &mdot_phi, &(c + c.transpose()), 1e-12);
            // The derivative of Property 3 by the product rule, term by term.
            let m = chain.mass_matrix(&a, &q);
            let sum = mdot * phi + m * phi_rate + cdot * psi + c * psi_rate + ddot + gdot;
            assert_close("Φ̇ a = d/dt (Mφ + Cψ + D + G)", &(phidot * a), &sum, 1e-12);
        }
    }
}

#[test]
fn exact_rates_match_central_differences_3() {
    rates_against_differences::<3, 33>(31);
}

#[test]
fn exact_rates_match_central_differences_6() {
    rates_against_differences::<6, 66>(61);
}

#[test]
fn exact_rates_match_central_differences_7() {
    rates_against_differences::<7, 77>(71);
}

/// Every rate of `chain` equals the closed form's to 1e-12 relative at random states
/// (regressor rates compared as `Φ̇ a`, the parameterizations differ). A central
/// difference (the trait default, ~1e-10 here) would not pass.
fn rates_equal_closed_form<A: Arm<2, Q>, const Q: usize>(
    chain: &SerialChain<2, 22>,
    ac: &Params<22>,
    closed: &A,
    a: &Params<Q>,
    seed: u64,
) {
    assert!(chain.has_exact_rates() && closed.has_exact_rates());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..200 {
        let [q, qd, qdd, phi, phi_rate, psi, psi_rate] =
            [3.0; 7].map(|r| rand_vec::<2>(&mut rng, r));
        let tol = 1e-12;
        assert_close(
            "Ṁ",
            &chain.mass_matrix_rate(ac, &q, &qd),
            &closed.mass_matrix_rate(a, &q, &qd),
            tol,
        );
        assert_close(
            "Ċ",
            &chain.coriolis_matrix_rate(ac, &q, &qd, &qdd),
            &closed.coriolis_matrix_rate(a, &q, &qd, &qdd),
            tol,
        );
        assert_close(
            "Ḋ",
            &chain.friction_rate(ac, &qd, &qdd),
            &closed.friction_rate(a, &qd, &qdd),
            tol,
        );
        assert_close(
            "Ġ",
            &chain.gravity_torque_rate(ac, &q, &qd),
            &closed.gravity_torque_rate(a, &q, &qd),
            tol,
        );
        assert_close(
            "Φ̇ a",
            &(chain.regressor_rate(&q, &qd, &qdd, &phi, &phi_rate, &psi, &psi_rate) * ac),
            &(closed.regressor_rate(&q, &qd, &qdd, &phi, &phi_rate, &psi, &psi_rate) * a),
            tol,
        );
    }
}

/// examples/paper_arm.urdf (Table 2's a(250 g), gravity along the joint axes) against the
/// closed-form horizontal arm's analytic rates.
#[test]
fn paper_arm_urdf_rates_equal_closed_form() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/paper_arm.urdf"),
    )
    .unwrap();
    let arm = urdf::load::<2, 22>(&text, Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let a = paper::params_at_payload(paper::PAYLOAD_MAX);
    rates_equal_closed_form(&arm.chain, &arm.params, &TwoLinkHorizontal, &a, 12);
}

/// The vertical arm (gravity in the plane, so `Ġ ≠ 0`) against its closed form.
#[test]
fn vertical_chain_rates_equal_closed_form() {
    let (chain, ac) = vertical_chain();
    rates_equal_closed_form(&chain, &ac, &TwoLinkVertical, &PHYS.params(0.0), 13);
}

/// The exact `İ_d` of all three laws on a random 6-joint chain against a central
/// difference of the law's own `I_d` along a path with the same first derivatives
/// (θ + hθ̇ + h²θ̈/2, θ̇ + hθ̈, â + hȧ), with the plant's θ̈ from forward dynamics at
/// parameters the controller does not know.
#[test]
fn desired_current_rate_on_a_chain_matches_difference() {
    const N: usize = 6;
    const P: usize = 66;
    let mut rng = ChaCha8Rng::seed_from_u64(66);
    let (chain, nominal) = random_chain::<N, P>(&mut rng);
    let a_true = nominal * 1.1;
    let motors = Motors::<N>::new("motors", &[0.02; N], &[2.0; N], &[0.5; N], &[0.8; N]).unwrap();
    let traj = Sinusoid::<N>::new(&[0.6; N], &[0.2; N], 0.4).unwrap();
    let (lo, hi): (Vec<f64>, Vec<f64>) = nominal
        .iter()
        .map(|&x| (x - 0.5 * x.abs() - 0.01, x + 0.5 * x.abs() + 0.01))
        .unzip();
    let gains = Gains {
        lambda_max: 20.0,
        adaptation: vec![0.01; P],
        param_min: lo.clone(),
        param_max: hi.clone(),
        ..Gains::default()
    };
    for kind in ControllerKind::ALL {
        let law = VoltageLaw::new(kind, chain.clone(), motors, nominal, gains.clone()).unwrap();
        for _ in 0..20 {
            let t = rng.random_range(0.0..2.5);
            let r = traj.reference(t);
            let q = r.q + rand_vec::<N>(&mut rng, 0.5);
            let qd = r.qd + rand_vec::<N>(&mut rng, 0.5);
            let current = rand_vec::<N>(&mut rng, 3.0);
            // An interior estimate, so that the projection is inactive along the path.
            let a_hat =
                Params::<P>::from_fn(|i, _| lo[i] + (hi[i] - lo[i]) * rng.random_range(0.1..0.9));
            let state = LawState { a_hat };
            let meas = Measurement { q, qd, current };
            let qdd = chain
                .forward_dynamics(&a_true, &q, &qd, &motors.torque(&current))
                .unwrap();
            let exact = desired_current_rate(&law, t, &meas, &r, &state, &qdd);
            let at = |k: f64| {
                let m = Measurement {
                    q: q + qd * k + qdd * (0.5 * k * k),
                    qd: qd + qdd * k,
                    current,
                };
                let st = LawState {
                    a_hat: a_hat + exact.a_hat_rate * k,
                };
                law.step(t + k, &m, &traj.reference(t + k), &st).i_d
            };
            assert_close(&format!("{kind} İ_d"), &exact.i_d_rate, &central(at), 1e-6);
        }
    }
}

/// The chain on lanes (`forward_dynamics_lanes`, `torque_terms_lanes`) is the scalar chain
/// lane by lane, bit for bit, at width `W`: each lane with its own payload-scaled last
/// link and its own state. In every other trial one lane's inertial parameters are
/// negated (so its `M` is negative-definite): that lane is masked out, the scalar call
/// says `None` for it, and the other lanes are unchanged.
fn lanes_equal_scalar<T: Lane, const N: usize, const P: usize>(seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (chain, a0) = random_chain::<N, P>(&mut rng);
    lanes_equal_scalar_on::<T, N, P>(&chain, &a0, &mut rng);
    // The same links on joints as URDF files have them: axes along a frame axis, origins
    // without rotation, so that most products of the recursions are by exact zeros.
    let joints = chain
        .joints()
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let mut axis = Vector3::zeros();
            axis[i % 3] = if i % 2 == 0 { 1.0 } else { -1.0 };
            let mut p = j.origin.p;
            p[(i + 1) % 3] = 0.0;
            RevoluteJoint {
                origin: Pose {
                    r: Matrix3::identity(),
                    p,
                },
                axis,
                ..j.clone()
            }
        })
        .collect();
    let aligned = SerialChain::<N, P>::new(joints, chain.gravity()).unwrap();
    lanes_equal_scalar_on::<T, N, P>(&aligned, &a0, &mut rng);
}

fn lanes_equal_scalar_on<T: Lane, const N: usize, const P: usize>(
    chain: &SerialChain<N, P>,
    a0: &Params<P>,
    rng: &mut ChaCha8Rng,
) {
    let a0 = *a0;
    let w = T::WIDTH;
    for trial in 0..40 {
        let mut params: Vec<Params<P>> = (0..w)
            .map(|_| {
                let mut a = a0;
                let s = rng.random_range(0.5..2.0);
                for k in 10 * (N - 1)..10 * N {
                    a[k] *= s;
                }
                a
            })
            .collect();
        let bad = (trial % 2 == 1).then_some(trial % w);
        if let Some(b) = bad {
            for k in 0..10 * N {
                params[b][k] = -params[b][k];
            }
        }
        // Every fourth trial has entries of exactly ±0 (a robot at rest, a joint at its
        // zero), where the products by the unit twists' zeros decide the signs of zeros.
        let zeros = trial % 4 == 2;
        let draw = |rng: &mut ChaCha8Rng, r: f64| -> Vec<Vector<N>> {
            (0..w)
                .map(|_| {
                    let mut v = rand_vec::<N>(rng, r);
                    if zeros {
                        for x in v.iter_mut() {
                            match rng.random_range(0..3) {
                                0 => *x = 0.0,
                                1 => *x = -0.0,
                                _ => {}
                            }
                        }
                    }
                    v
                })
                .collect()
        };
        let (q, qd, tau) = (draw(rng, 3.0), draw(rng, 2.0), draw(rng, 5.0));
        let (phi, psi) = (draw(rng, 4.0), draw(rng, 2.0));
        let al = LVec::<T, P>::from_lanes(&params);
        let lv = |v: &[Vector<N>]| LVec::<T, N>::from_lanes(v);
        let (qdd, ok) = chain.forward_dynamics_lanes(&al, &lv(&q), &lv(&qd), &lv(&tau));
        let tt = chain.torque_terms_lanes(&al, &lv(&q), &lv(&qd), &lv(&phi), &lv(&psi));
        let bits = |v: &Vector<N>| v.map(f64::to_bits);
        for i in 0..w {
            match chain.forward_dynamics(&params[i], &q[i], &qd[i], &tau[i]) {
                Some(x) => {
                    assert!(ok.test(i), "lane {i} of {w}, trial {trial}: masked");
                    assert_eq!(
                        bits(&qdd.lane(i)),
                        bits(&x),
                        "lane {i} of {w}, trial {trial}"
                    );
                }
                None => {
                    assert!(!ok.test(i), "lane {i} of {w}, trial {trial}: not masked");
                    assert_eq!(bad, Some(i), "trial {trial}: only the negated lane fails");
                }
            }
            let t = chain.torque_terms(&params[i], &q[i], &qd[i], &phi[i], &psi[i]);
            assert_eq!(bits(&tt.lane(i)), bits(&t), "torque terms, lane {i} of {w}");
        }
        if let Some(b) = bad {
            assert!(!ok.test(b), "the negated lane {b} is masked");
        }
    }
}

#[test]
fn chain_on_lanes_is_the_scalar_chain_bit_for_bit() {
    lanes_equal_scalar::<f64, 6, 66>(31);
    lanes_equal_scalar::<Lanes<2>, 6, 66>(32);
    lanes_equal_scalar::<Lanes<4>, 6, 66>(33);
    lanes_equal_scalar::<Lanes<8>, 6, 66>(34);
    lanes_equal_scalar::<Lanes<8>, 3, 33>(35);
    lanes_equal_scalar::<Lanes<4>, 7, 77>(36);
}

/// The same with the chain's forward dynamics dispatched to each instruction set (where
/// the CPU has it; below, `dispatch` runs the baseline code, which the test above covers
/// too), at the widths batches of chains use and at one and two joints.
#[test]
fn chain_on_lanes_is_the_scalar_chain_at_every_dispatch_level() {
    use rled_synth::lanes::{Level, at_level};
    for level in [Level::Baseline, Level::Avx2, Level::Avx512] {
        at_level(level, || {
            lanes_equal_scalar::<Lanes<4>, 6, 66>(41);
            lanes_equal_scalar::<Lanes<8>, 6, 66>(42);
            lanes_equal_scalar::<Lanes<16>, 6, 66>(43);
            lanes_equal_scalar::<Lanes<8>, 1, 11>(44);
            lanes_equal_scalar::<Lanes<8>, 2, 22>(45);
            lanes_equal_scalar::<Lanes<4>, 7, 77>(46);
        });
        assert_eq!(rled_synth::lanes::level(), Level::Baseline, "restored");
    }
}
