//! Verification benchmarks (issues 4 and 16, two-link arm of §5, RBL at γ = 0.15):
//! a Monte-Carlo batch of 128 samples of the paper's 10 s scenario (1 ms, 10 substeps,
//! no tail, no dissipation check; issue 16's target: 1 000 samples in ≤ 2 s on 2 threads,
//! i.e. ≤ 0.256 s per 128 — four tasks of 32 samples, two per thread, as evenly spread as
//! the 32 tasks of 1 000), the same batch with the dissipation check, the batch one
//! sample at a time, and one worst-case energy level (5 stages 4 → 64 segments, 40 runs
//! each).

use criterion::{Criterion, criterion_group, criterion_main};
use rled_synth::{ControllerKind, TwoLinkHorizontal, VoltageLaw, paper};
use rled_verify::disturbance::DisturbanceSpec;
use rled_verify::{
    ArmSystem, Compiled, Plant, Probe, Silent, SimSettings, TestSystem, VerifySettings,
};

fn system(kind: ControllerKind) -> Box<dyn TestSystem> {
    TwoLinkHorizontal::system(ArmSystem {
        plant: Plant::new(
            TwoLinkHorizontal,
            paper::params_at_payload(paper::PAYLOAD_MAX),
            paper::motors(),
        ),
        law: VoltageLaw::new(
            kind,
            TwoLinkHorizontal,
            paper::motors(),
            paper::params_at_payload(0.0),
            paper::gains(),
        )
        .expect("paper gains are valid"),
        trajectory: paper::trajectory(),
        settings: SimSettings::default(),
        params_at: Box::new(paper::params_at_payload),
        coulomb_max: rled_synth::Vector::<2>::zeros(),
        coulomb_velocity: 0.01,
    })
}

fn bench_mc(c: &mut Criterion) {
    let sys = system(ControllerKind::Rbl);
    let designs: [&dyn TestSystem; 1] = [&*sys];
    let mut vs = VerifySettings::default();
    vs.distribution.tail = 0.0;
    let idx: Vec<u64> = (0..128).collect();
    let mut g = c.benchmark_group("monte carlo");
    g.sample_size(10);
    for diss in [false, true] {
        vs.dissipation = diss;
        let name = if diss {
            "128 samples, 10 s, with (30)"
        } else {
            "128 samples, 10 s"
        };
        g.bench_function(name, |b| {
            b.iter(|| rled_verify::run_samples(&designs, &vs, &idx, &Silent))
        });
    }
    // The same batch one sample at a time (`--lanes 1`), for the lanes' speed-up.
    vs.dissipation = false;
    let scalar = rled_verify::Exec::scalar();
    g.bench_function("128 samples, 10 s, 1 lane", |b| {
        b.iter(|| rled_verify::run_samples_with(&designs, &vs, &idx, &Silent, &scalar))
    });
    g.finish();
}

fn bench_level(c: &mut Criterion) {
    let sys = system(ControllerKind::Rbl);
    let mut vs = VerifySettings::default();
    vs.search.energy_levels = vec![1.0];
    let start = Probe {
        source: "paper (65)".into(),
        disturbance: DisturbanceSpec::paper(),
        payload: paper::PAYLOAD_MAX,
        deviation: Default::default(),
        horizon: 10.0,
    };
    let mut g = c.benchmark_group("worst case");
    g.sample_size(10);
    g.bench_function("one energy level, 4→64 segments, 200 runs", |b| {
        b.iter(|| rled_verify::worst::search(&*sys, &vs, std::slice::from_ref(&start), &Silent))
    });
    g.finish();
}

criterion_group!(benches, bench_mc, bench_level);
criterion_main!(benches);
