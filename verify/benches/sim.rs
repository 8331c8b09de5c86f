//! Simulator benchmarks (DESIGN.md targets, two-link arm): the plant derivative (≤ 40 ns)
//! and a 10 s closed loop at ts = 1 ms with 10 RK4 substeps (≤ 12 ms).

use criterion::{Criterion, criterion_group, criterion_main};
use rled_synth::{ControllerKind, TwoLinkHorizontal, Vector, VoltageLaw, paper};
use rled_verify::disturbance::Sinusoid;
use rled_verify::{Plant, PlantState, RunOptions, SimSettings, simulate};
use std::hint::black_box;

fn plant() -> Plant<TwoLinkHorizontal, 2, 5> {
    Plant {
        arm: TwoLinkHorizontal,
        params: paper::params_at_payload(paper::PAYLOAD_MAX),
        motors: paper::motors(),
    }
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

criterion_group!(benches, bench_derivative, bench_closed_loop);
criterion_main!(benches);
