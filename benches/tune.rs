//! One round of `rled tune` on the built-in scenario (RBL, γ = 0.3, ts = 1 ms): a CMA-ES
//! generation of designs (the default population for the default free gains) scored on
//! the initial pool (the scenario's `w` and 8 Monte-Carlo samples, 12-s runs). A round
//! is what the tuner repeats; attacks and the full verification are `rled verify`'s
//! costs (see verify/benches/mc.rs).

use criterion::{Criterion, criterion_group, criterion_main};
use rled::Scenario;
use rled::tuning::{Factory, Full, design_scenario};
use rled_synth::ControllerKind;
use rled_verify::tune::{Pool, Problem};

fn bench_round(c: &mut Criterion) {
    let s = design_scenario(&Scenario::default(), ControllerKind::Rbl, 0.3);
    let free = s
        .tune
        .free_gains(ControllerKind::Rbl, &s.gains)
        .expect("default [tune] is valid");
    let factory = Factory {
        base: &s,
        free: &free,
    };
    let full = Full {
        base: &s,
        free: &free,
    };
    let problem = Problem {
        factory: &factory,
        full: &full,
        free: &free,
        verify: &s.verify,
        nominal: rled::app::nominal(&s),
        voltage_limit: None,
    };
    let pool = Pool::initial(&problem, s.tune.pool_samples, 2, s.simulation.ts);
    // A generation spread around the paper's design (a fixed, deterministic set).
    let n = free.len();
    let lambda = 4 + (3.0 * (n as f64).ln()).floor() as usize;
    let xs: Vec<Vec<f64>> = (0..lambda)
        .map(|k| {
            let y: Vec<f64> = (0..n)
                .map(|i| 0.5 + 0.1 * (((k * 7 + i * 3) % 11) as f64 / 10.0 - 0.5))
                .collect();
            problem.decode(&y)
        })
        .collect();
    let mut g = c.benchmark_group("tune");
    g.sample_size(10);
    g.bench_function(
        format!("round: {lambda} designs x {} pool runs", pool.probes.len()),
        |b| b.iter(|| problem.score_all(&xs, &pool)),
    );
    g.finish();
}

criterion_group!(benches, bench_round);
criterion_main!(benches);
