//! Serial chains against the closed-form vertical two-link arm, and physics identities of
//! random chains (Pinocchio's unittest/crba.cpp and rnea.cpp style).

use nalgebra::{Matrix3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rled_synth::chain::{RevoluteJoint, SerialChain, chain_params};
use rled_synth::spatial::{Inertial, Pose, inertial_from_com, rpy};
use rled_synth::{Arm, Params, TwoLinkPhysical, TwoLinkVertical, Vector};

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
