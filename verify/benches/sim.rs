//! Simulator benchmarks (the targets of docs/performance.md, two-link arm): the plant derivative (≤ 40 ns),
//! a 10 s closed loop at ts = 1 ms with 10 RK4 substeps (≤ 12 ms), and the same loop for
//! 32 samples batched in SIMD lanes at each width and dispatch level (issue 16 targets:
//! ≤ 3.0 ms per trajectory with AVX2, ≤ 2.5 ms with AVX-512).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rled_synth::lanes::Level;
use rled_synth::{ControllerKind, TwoLinkHorizontal, Vector, VoltageLaw, paper};
use rled_verify::disturbance::Sinusoid;
use rled_verify::lanes::Exec;
use rled_verify::{Plant, PlantState, RunOptions, SimSettings, simulate, simulate_batch};
use std::hint::black_box;

fn plant() -> Plant<TwoLinkHorizontal, 2, 5> {
    Plant::new(
        TwoLinkHorizontal,
        paper::params_at_payload(paper::PAYLOAD_MAX),
        paper::motors(),
    )
}

fn bench_derivative(c: &mut Criterion) {
    let p = plant();
    let x = PlantState {
        q: Vector::<2>::new(0.3, -0.7),
        qd: Vector::<2>::new(0.5, 1.1),
        current: Vector::<2>::new(0.2, -0.05),
    };
    let v = Vector::<2>::new(3.0, -1.0);
    let w = Vector::<2>::new(0.4, 0.04);
    c.bench_function("plant derivative (two-link)", |b| {
        b.iter(|| p.derivative(black_box(&x), black_box(&v), black_box(&w)))
    });
}

fn bench_closed_loop(c: &mut Criterion) {
    let p = plant();
    let traj = paper::trajectory();
    let dist = Sinusoid::<2>::new(
        &paper::DISTURBANCE_AMPLITUDE,
        &[paper::DISTURBANCE_FREQUENCY_HZ; 2],
        &[0.0; 2],
    )
    .expect("paper disturbance is valid");
    let settings = SimSettings::default();
    let mut g = c.benchmark_group("closed loop 10 s, 1 kHz, 10 substeps");
    g.sample_size(20);
    for kind in [ControllerKind::Rbl, ControllerKind::Ral] {
        let law = VoltageLaw::new(
            kind,
            TwoLinkHorizontal,
            paper::motors(),
            paper::params_at_payload(0.0),
            paper::gains(),
        )
        .expect("paper gains are valid");
        g.bench_function(kind.name(), |b| {
            b.iter(|| {
                simulate(
                    &p,
                    &law,
                    &traj,
                    &dist,
                    black_box(&settings),
                    RunOptions::default(),
                )
            })
        });
    }
    g.finish();
}

/// The paper's reference and w, and 32 plants: payloads 0–250 g, four of each of eight.
fn paper_batch() -> (
    rled_synth::Sinusoid<2>,
    Sinusoid<2>,
    Vec<Plant<TwoLinkHorizontal, 2, 5>>,
) {
    let dist = Sinusoid::<2>::new(
        &paper::DISTURBANCE_AMPLITUDE,
        &[paper::DISTURBANCE_FREQUENCY_HZ; 2],
        &[0.0; 2],
    )
    .expect("paper disturbance is valid");
    let plants = (0..32)
        .map(|i| Plant {
            params: paper::params_at_payload(paper::PAYLOAD_MAX * (i % 8) as f64 / 7.0),
            ..plant()
        })
        .collect();
    (paper::trajectory(), dist, plants)
}

/// 32 trajectories of the 10 s RBL loop (payloads 0–250 g, four of each of eight; the
/// paper's w) per iteration, so that every width up to 32 runs full groups:
/// criterion's throughput is trajectories per second on one core.
fn bench_closed_loop_lanes(c: &mut Criterion) {
    let (traj, dist, plants) = paper_batch();
    let dists: Vec<&dyn rled_verify::Disturbance<2>> = (0..32).map(|_| &dist as _).collect();
    let law = VoltageLaw::new(
        ControllerKind::Rbl,
        TwoLinkHorizontal,
        paper::motors(),
        paper::params_at_payload(0.0),
        paper::gains(),
    )
    .expect("paper gains are valid");
    let settings = SimSettings::default();
    let mut g = c.benchmark_group("closed loop 10 s, 32 trajectories");
    g.sample_size(10);
    g.throughput(Throughput::Elements(32));
    // One lane is the scalar simulator, never dispatched; wider than a level's
    // `max_lanes` runs at that width, narrower than its `min_lanes` at the level below
    // (`Level::for_width`: nothing new to measure).
    let runs: Vec<(usize, Level)> = [Level::Baseline, Level::Avx2, Level::Avx512]
        .into_iter()
        .flat_map(|isa| [1, 2, 4, 8, 16, 32].map(|lanes| (lanes, isa)))
        .filter(|&(lanes, isa)| {
            (lanes > 1 || isa == Level::Baseline)
                && lanes <= isa.max_lanes()
                && isa.for_width(lanes) == isa
        })
        .collect();
    bench_batches(&mut g, &runs, &plants, &law, &traj, &dists, &settings);
    g.finish();
}

/// One benchmark per `(lanes, isa)` of `runs` (those the CPU can dispatch): the whole
/// batch through [`simulate_batch`].
fn bench_batches<A: rled_verify::Compiled<N, P>, const N: usize, const P: usize>(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    runs: &[(usize, Level)],
    plants: &[Plant<A, N, P>],
    law: &VoltageLaw<A, N, P>,
    traj: &dyn rled_synth::Trajectory<N>,
    dists: &[&dyn rled_verify::Disturbance<N>],
    settings: &SimSettings,
) {
    for &(lanes, isa) in runs.iter().filter(|&&(_, l)| l <= Level::detected()) {
        let exec = Exec { lanes, isa };
        g.bench_function(format!("{lanes} lanes, {isa:?}"), |b| {
            b.iter(|| {
                simulate_batch(
                    &exec,
                    plants,
                    law,
                    traj,
                    dists,
                    black_box(settings),
                    RunOptions::default(),
                )
            })
        });
    }
}

/// The 32 trajectories above, ideal and with every model of the deployed loop on
/// (`examples/bench.toml`'s sensors and amplifiers, current noise, motors off nominal and
/// Coulomb friction per trajectory), each at 1 lane and at the CPU's default width (issue
/// 29 target: the deployed loop costs at most 15 % more).
fn bench_deployed_loop(c: &mut Criterion) {
    let (traj, dist, ideal) = paper_batch();
    let deployed: Vec<_> = ideal
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let d = rled_verify::Deviation {
                motors: [0.2 * ((i % 5) as f64 / 2.0 - 1.0), 0.05, -0.05, 0.05],
                coulomb: 0.0,
            };
            Plant {
                motors: d.motors(&p.motors),
                coulomb: Some(rled_synth::Coulomb::<2>::new("plant", &[0.05, 0.02], 0.01).unwrap()),
                noise_seed: i as u64,
                ..p.clone()
            }
        })
        .collect();
    let dists: Vec<&dyn rled_verify::Disturbance<2>> = (0..32).map(|_| &dist as _).collect();
    let law = VoltageLaw::new(
        ControllerKind::Rbl,
        TwoLinkHorizontal,
        paper::motors(),
        paper::params_at_payload(0.0),
        rled_synth::Gains {
            gamma: 1.0,
            ..paper::gains()
        },
    )
    .expect("paper gains are valid");
    let on = SimSettings {
        measurement: rled_verify::MeasurementSettings {
            velocity: rled_verify::VelocityMeasurement::BackwardDifference { cutoff_hz: 200.0 },
            voltage_limit: Some(vec![48.0, 48.0]),
            encoder_counts: Some(vec![4096, 4096]),
            current_resolution: Some(vec![0.01, 0.01]),
            current_noise: Some(vec![0.002, 0.002]),
            noise_seed: 0,
            delay: 1e-3,
        },
        ..SimSettings::default()
    };
    let off = SimSettings::default();
    // Like with like: every run of both sets reaches the horizon.
    for (plants, settings) in [(&ideal, &off), (&deployed, &on)] {
        let runs = simulate_batch(
            &Exec::detect(),
            plants,
            &law,
            &traj,
            &dists,
            settings,
            RunOptions::default(),
        );
        assert!(
            runs.iter()
                .all(|(r, _)| r.outcome == rled_verify::Outcome::Completed),
            "a benchmark run diverged"
        );
    }
    let mut g = c.benchmark_group("deployed loop 10 s, 32 trajectories");
    g.sample_size(10);
    g.throughput(Throughput::Elements(32));
    let best = Exec::detect();
    for (name, plants, settings) in [("ideal", &ideal, &off), ("deployed", &deployed, &on)] {
        for exec in [
            Exec {
                lanes: 1,
                isa: Level::Baseline,
            },
            best,
        ] {
            g.bench_function(
                format!("{name}, {} lanes, {:?}", exec.lanes, exec.isa),
                |b| {
                    b.iter(|| {
                        simulate_batch(
                            &exec,
                            plants,
                            &law,
                            &traj,
                            &dists,
                            black_box(settings),
                            RunOptions::default(),
                        )
                    })
                },
            );
        }
    }
    g.finish();
}

type Chain6 = rled_synth::chain::SerialChain<6, 66>;

/// The 6-joint URDF arm of `examples/arm6.toml` with its motors, reference, disturbance
/// and RBL law.
fn six_joint() -> (
    Plant<Chain6, 6, 66>,
    VoltageLaw<Chain6, 6, 66>,
    rled_synth::Sinusoid<6>,
    Sinusoid<6>,
) {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/arm6.urdf"),
    )
    .expect("examples/arm6.urdf");
    let arm = rled_synth::urdf::load::<6, 66>(&text, nalgebra::Vector3::new(0.0, 0.0, -9.81))
        .expect("arm6.urdf loads");
    let k = [8.0, 8.0, 5.0, 1.0, 1.0, 0.5];
    let motors = rled_synth::Motors::<6>::new(
        "motors",
        &[0.002, 0.002, 0.002, 0.001, 0.001, 0.001],
        &[0.5, 0.5, 0.6, 1.5, 1.5, 2.0],
        &k,
        &k,
    )
    .expect("valid motors");
    let plant = Plant::new(arm.chain.clone(), arm.params, motors);
    let traj = rled_synth::Sinusoid::<6>::new(
        &[0.5, 0.3, -0.4, 0.5, 0.4, 0.6],
        &[0.0, -0.8, 1.2, -0.4, 0.6, 0.0],
        0.4,
    )
    .expect("valid trajectory");
    let dist = Sinusoid::<6>::new(&[1.0, 2.0, 1.0, 0.2, 0.2, 0.1], &[0.75; 6], &[0.0; 6])
        .expect("valid disturbance");
    let gains = rled_synth::Gains {
        gamma: 1.0,
        adaptation: vec![0.01; 66],
        param_min: arm.params.iter().map(|a| a - 0.2 * a.abs()).collect(),
        param_max: arm.params.iter().map(|a| a + 0.2 * a.abs()).collect(),
        lambda_max: 5.8,
        ..paper::gains()
    };
    let law = VoltageLaw::new(
        ControllerKind::Rbl,
        arm.chain.clone(),
        motors,
        arm.params,
        gains,
    )
    .expect("valid law");
    (plant, law, traj, dist)
}

/// The 6-joint loop of `examples/arm6.toml` (issue 6 target: ≤ 50 ms).
fn bench_closed_loop_6(c: &mut Criterion) {
    let (plant, law, traj, dist) = six_joint();
    let settings = SimSettings::default();
    let mut g = c.benchmark_group("closed loop 10 s, 1 kHz, 10 substeps, 6 joints");
    g.sample_size(10);
    g.bench_function("rbl", |b| {
        b.iter(|| {
            simulate(
                &plant,
                &law,
                &traj,
                &dist,
                black_box(&settings),
                RunOptions::default(),
            )
        })
    });
    g.finish();
}

/// 8 trajectories of the 6-joint loop (point payloads of 0–1.4 kg on the last link) per
/// iteration, at the widths and levels that matter (issue 16 target: ≤ 160 ms per
/// trajectory per core in the portable build, ≥ 2.9× the one-lane throughput with AVX2).
fn bench_closed_loop_6_lanes(c: &mut Criterion) {
    let (plant, law, traj, dist) = six_joint();
    let plants: Vec<_> = (0..8)
        .map(|i| {
            let mut p = plant.clone();
            p.params[50] += 0.2 * i as f64;
            p
        })
        .collect();
    let dists: Vec<&dyn rled_verify::Disturbance<6>> = (0..8).map(|_| &dist as _).collect();
    let settings = SimSettings::default();
    let mut g = c.benchmark_group("closed loop 10 s, 6 joints, 8 trajectories");
    g.sample_size(10);
    g.throughput(Throughput::Elements(8));
    // Chains run 8 lanes (`Batching::CHAIN`).
    let runs = [
        (1, Level::Baseline),
        (8, Level::Baseline),
        (8, Level::Avx2),
        (8, Level::Avx512),
    ];
    bench_batches(&mut g, &runs, &plants, &law, &traj, &dists, &settings);
    g.finish();
}

criterion_group!(
    benches,
    bench_derivative,
    bench_closed_loop,
    bench_closed_loop_lanes,
    bench_deployed_loop,
    bench_closed_loop_6,
    bench_closed_loop_6_lanes
);
criterion_main!(benches);
