//! Model terms M, C, G and Φ for n = 2 (closed form and URDF chain), 6 and 7 joints.
//! Target (issue 6): the 6-joint mass matrix in ≤ 1 µs.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3, Vector3};
use rled_synth::chain::{RevoluteJoint, SerialChain, chain_params};
use rled_synth::spatial::{Inertial, Pose, inertial_from_com, rpy};
use rled_synth::{Arm, Params, TwoLinkHorizontal, Vector, paper};
use std::hint::black_box;

fn example(name: &str) -> String {
    std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../examples")
            .join(name),
    )
    .expect("example URDF")
}

/// A 7-joint chain with alternating axes (no example file: a synthetic arm).
fn chain7() -> (SerialChain<7, 77>, Params<77>) {
    let joints = (0..7)
        .map(|i| RevoluteJoint {
            name: format!("j{i}"),
            origin: Pose {
                r: rpy(
                    if i % 2 == 0 {
                        std::f64::consts::FRAC_PI_2
                    } else {
                        -std::f64::consts::FRAC_PI_2
                    },
                    0.0,
                    0.0,
                ),
                p: Vector3::new(0.0, 0.0, 0.15),
            },
            axis: Vector3::z(),
            limits: None,
        })
        .collect();
    let chain =
        SerialChain::<7, 77>::new(joints, Vector3::new(0.0, 0.0, -9.81)).expect("valid chain");
    let links: [Inertial; 7] = std::array::from_fn(|i| {
        inertial_from_com(
            2.0 - 0.2 * i as f64,
            &Vector3::new(0.0, 0.0, 0.07),
            &Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.005)),
        )
    });
    (chain, chain_params(&links, &[0.1; 7]))
}

fn bench_arm<A: Arm<N, P>, const N: usize, const P: usize>(
    c: &mut Criterion,
    name: &str,
    arm: &A,
    a: &Params<P>,
) {
    let q = Vector::<N>::from_fn(|i, _| 0.3 + 0.1 * i as f64);
    let qd = Vector::<N>::from_fn(|i, _| 0.5 - 0.2 * i as f64);
    let phi = Vector::<N>::from_fn(|i, _| 0.1 * i as f64 - 0.2);
    let mut g = c.benchmark_group(name);
    g.bench_function("M", |b| {
        b.iter(|| arm.mass_matrix(black_box(a), black_box(&q)))
    });
    g.bench_function("C", |b| {
        b.iter(|| arm.coriolis_matrix(black_box(a), black_box(&q), black_box(&qd)))
    });
    g.bench_function("G", |b| {
        b.iter(|| arm.gravity_torque(black_box(a), black_box(&q)))
    });
    g.bench_function("Phi", |b| {
        b.iter(|| {
            arm.regressor(
                black_box(&q),
                black_box(&qd),
                black_box(&phi),
                black_box(&qd),
            )
        })
    });
    g.bench_function("forward dynamics", |b| {
        b.iter(|| {
            arm.forward_dynamics(black_box(a), black_box(&q), black_box(&qd), black_box(&phi))
        })
    });
    g.finish();
}

fn bench_models(c: &mut Criterion) {
    bench_arm(
        c,
        "two-link closed form",
        &TwoLinkHorizontal,
        &paper::params_at_payload(paper::PAYLOAD_MAX),
    );
    let a2 =
        rled_synth::urdf::load::<2, 22>(&example("paper_arm.urdf"), Vector3::new(0.0, 0.0, -9.81))
            .expect("paper_arm.urdf");
    bench_arm(c, "two-link URDF chain", &a2.chain, &a2.params);
    let a6 = rled_synth::urdf::load::<6, 66>(&example("arm6.urdf"), Vector3::new(0.0, 0.0, -9.81))
        .expect("arm6.urdf");
    bench_arm(c, "6-joint chain", &a6.chain, &a6.params);
    let (c7, p7) = chain7();
    bench_arm(c, "7-joint chain", &c7, &p7);
}

criterion_group!(benches, bench_models);
criterion_main!(benches);
