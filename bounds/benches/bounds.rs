//! Benchmarks: the λ certificate (RAL box: vertices + two SDPs + re-check), and the ζ and
//! ξ fits with 10⁵ samples each (the LP with exact pruning and the validation; sampling is
//! measured separately). `cargo bench -p rled-bounds -- --quick`.

use criterion::{Criterion, criterion_group, criterion_main};
use rled_bounds::FitMode;
use rled_bounds::fit::{Point, Quantity, fit};
use rled_bounds::lambda::{ParamSet, lambda_bounds};
use rled_bounds::sample::{Domain, Model, draw_all};
use rled_synth::{ControllerKind, Params, Trajectory, TwoLinkHorizontal, VoltageLaw, paper};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let g = paper::gains();
    let tau = std::f64::consts::TAU;
    let set = ParamSet::Box(
        Params::<5>::from_column_slice(&g.param_min),
        Params::<5>::from_column_slice(&g.param_max),
    );
    c.bench_function(
        "lambda certificate (RAL box, 64 vertices, SDP + re-check)",
        |b| {
            b.iter(|| {
                lambda_bounds(
                    &TwoLinkHorizontal,
                    "ral_box",
                    "",
                    black_box(&set),
                    &[(0.0, tau); 2],
                    1,
                    1,
                    1e-6,
                )
            })
        },
    );

    let traj = paper::trajectory();
    let dom = Domain {
        model: Model {
            arm: TwoLinkHorizontal,
            motors: paper::motors(),
            trajectory: traj,
            period: traj.period().unwrap(),
            params_empty: paper::params_at_payload(0.0),
            params_loaded: paper::params_at_payload(paper::PAYLOAD_MAX),
            payload_max: paper::PAYLOAD_MAX,
            real: rled_bounds::sample::RealPlant::nominal(paper::motors()),
        },
        time_start: 0.0,
        error_radius: 1.0,
        eta_radius: 1.0,
        w_max: 1.0,
    };
    let laws = ControllerKind::ALL.map(|k| {
        VoltageLaw::new(
            k,
            TwoLinkHorizontal,
            paper::motors(),
            paper::params_at_payload(0.0),
            g.clone(),
        )
        .unwrap()
    });
    let n = 100_000;
    let mut group = c.benchmark_group("fits");
    group.sample_size(10);
    group.bench_function("sampling 1e5 points x 3 laws (Δf and exact İ_d)", |b| {
        b.iter(|| draw_all(&dom, &laws, 1, n))
    });
    let a = draw_all(&dom, &laws, 1, n);
    let v = draw_all(&dom, &laws, 2, n);
    let pts = |s: &[rled_bounds::sample::Sample], df: bool| -> Vec<Point> {
        s.iter()
            .map(|x| Point {
                s: x.s,
                eta: x.eta,
                n: if df { x.df[1] } else { x.id[1] },
            })
            .collect()
    };
    let (za, zv, xa, xv) = (pts(&a, true), pts(&v, true), pts(&a, false), pts(&v, false));
    group.bench_function("zeta fit, 1e5 samples (LP + validation on 1e5)", |b| {
        b.iter(|| fit(Quantity::Zeta, FitMode::Full, &za, &zv, 1.0, 1.0, 0.05, 1.0))
    });
    group.bench_function("xi fit, 1e5 samples (LP + validation on 1e5)", |b| {
        b.iter(|| fit(Quantity::Xi, FitMode::Full, &xa, &xv, 1.0, 1.0, 0.05, 1.0))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
