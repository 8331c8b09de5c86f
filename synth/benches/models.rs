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

/// The 6-joint forward dynamics on lanes at the widths and dispatch levels batches use
/// (issue 16): throughput is samples per second.
fn bench_lanes(c: &mut Criterion) {
    use rled_synth::lanes::{LVec, Lane, Lanes, Level, at_level};
    fn run<T: Lane>(
        g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
        level: Level,
        arm: &SerialChain<6, 66>,
        a: &Params<66>,
    ) {
        let w = T::WIDTH;
        let per = |f: &dyn Fn(usize) -> Vector<6>| -> LVec<T, 6> {
            LVec::from_lanes(&(0..w).map(f).collect::<Vec<_>>())
        };
        let q = per(&|l| Vector::<6>::from_fn(|i, _| 0.3 + 0.1 * i as f64 + 0.01 * l as f64));
        let qd = per(&|l| Vector::<6>::from_fn(|i, _| 0.5 - 0.2 * i as f64 + 0.01 * l as f64));
        let tau = per(&|l| Vector::<6>::from_fn(|i, _| 0.1 * i as f64 - 0.2 * l as f64));
        let al = LVec::<T, 66>::splat(a);
        g.throughput(criterion::Throughput::Elements(w as u64));
        g.bench_function(format!("{w} lanes, {level:?}"), |b| {
            at_level(level, || {
                b.iter(|| {
                    arm.forward_dynamics_lanes(
                        black_box(&al),
                        black_box(&q),
                        black_box(&qd),
                        black_box(&tau),
                    )
                })
            })
        });
    }
    let a6 = rled_synth::urdf::load::<6, 66>(&example("arm6.urdf"), Vector3::new(0.0, 0.0, -9.81))
        .expect("arm6.urdf");
    let mut g = c.benchmark_group("6-joint chain forward dynamics on lanes");
    run::<f64>(&mut g, Level::Baseline, &a6.chain, &a6.params);
    for level in [Level::Baseline, Level::Avx2, Level::Avx512] {
        run::<Lanes<4>>(&mut g, level, &a6.chain, &a6.params);
        run::<Lanes<8>>(&mut g, level, &a6.chain, &a6.params);
        run::<Lanes<16>>(&mut g, level, &a6.chain, &a6.params);
    }
    g.finish();
}

fn bench_sincos(c: &mut Criterion) {
    use rled_synth::lanes::{Lanes, Level, at_level, dispatch, sin_cos};
    struct Op([Lanes<8>; 6]);
    impl pulp::WithSimd for Op {
        type Output = [(Lanes<8>, Lanes<8>); 6];
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _s: S) -> Self::Output {
            let mut out = [(Lanes([0.0; 8]), Lanes([0.0; 8])); 6];
            for i in 0..6 {
                out[i] = sin_cos(self.0[i]);
            }
            out
        }
    }
    #[inline(never)]
    fn run(x: [Lanes<8>; 6]) -> [(Lanes<8>, Lanes<8>); 6] {
        dispatch(Op(x))
    }
    let x: [Lanes<8>; 6] =
        std::array::from_fn(|i| Lanes(std::array::from_fn(|l| 0.1 * (i + l) as f64)));
    c.bench_function("sincos 6x8 avx512", |b| {
        at_level(Level::Avx512, || b.iter(|| run(black_box(x))))
    });
}

criterion_group!(benches, bench_models, bench_lanes, bench_sincos);
criterion_main!(benches);
