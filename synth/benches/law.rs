//! One controller step of RBL (≤ 150 ns) and RAL (≤ 250 ns) on the two-link arm.

use criterion::{Criterion, criterion_group, criterion_main};
use rled_synth::{
    ControllerKind, Measurement, Trajectory, TwoLinkHorizontal, Vector, VoltageLaw, paper,
};
use std::hint::black_box;

fn bench_step(c: &mut Criterion) {
    let traj = paper::trajectory();
    let r = traj.reference(1.234);
    let meas = Measurement {
        q: r.q + Vector::<2>::new(0.01, -0.02),
        qd: r.qd + Vector::<2>::new(-0.05, 0.03),
        current: Vector::<2>::new(0.3, -0.02),
    };
    for kind in [ControllerKind::Rbl, ControllerKind::Ral] {
        let law = VoltageLaw::new(
            kind,
            TwoLinkHorizontal,
            paper::motors(),
            paper::params_at_payload(0.0),
            paper::gains(),
        )
        .expect("paper gains are valid");
        let state = law.initial_state();
        c.bench_function(&format!("controller step {}", kind.name()), |b| {
            b.iter(|| {
                let out = law.step(
                    black_box(1.234),
                    black_box(&meas),
                    black_box(&r),
                    black_box(&state),
                );
                black_box(law.advance(&state, &out, 1e-3));
                out
            })
        });
    }
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
