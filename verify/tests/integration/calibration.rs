//! The falsifier calibrated on LTI systems whose gains are computed exactly: for each, the
//! 64-segment finite-window optimum (`window_optimum`: top singular value of the lifted
//! input–output matrix, same window as the search: w on [0, 10) s, z on [0, 12] s), the
//! fraction of it the default search reaches, and a claimed γ = 0.9 × optimum that the
//! search must falsify with a validated witness. The calibration table of docs/method.md is the output
//! of `cargo test --release -p rled-verify --test integration calibration:: -- --nocapture`.

use nalgebra::DMatrix;
use rled_verify::disturbance::DisturbanceSpec;
use rled_verify::{Lti, Probe, Silent, Status, TestSystem, VerifySettings, finish, run_samples};
use std::f64::consts::PI;

fn lti(name: &str, a: &[f64], b: &[f64], c: &[f64], n: usize, m: usize, p: usize) -> Lti {
    Lti::new(
        name,
        DMatrix::from_row_slice(n, n, a),
        DMatrix::from_row_slice(n, m, b),
        DMatrix::from_row_slice(p, n, c),
        None,
    )
    .unwrap()
}

/// `ωn² / (s² + 2ζωn s + ωn²)`, ωn = π rad/s.
fn second_order(zeta: f64) -> Lti {
    let w2 = PI * PI;
    lti(
        &format!("second-order ζ={zeta}"),
        &[0.0, 1.0, -w2, -2.0 * zeta * PI],
        &[0.0, w2],
        &[1.0, 0.0],
        2,
        1,
        1,
    )
}

/// The calibration suite: first order, second order at ζ = 0.2, 0.05, 0.01, and a 2×2
/// MIMO plant (non-symmetric transfer matrix) with a lightly damped mode (ζ = 0.02 at
/// 0.8 Hz) and a first-order one.
fn suite() -> Vec<Lti> {
    let w = 2.0 * PI * 0.8;
    vec![
        lti("first-order", &[-5.0], &[2.0], &[1.5], 1, 1, 1),
        second_order(0.2),
        second_order(0.05),
        second_order(0.01),
        lti(
            "mimo 2×2",
            &[0.0, 1.0, 0.0, -w * w, -2.0 * 0.02 * w, 0.0, 0.0, 0.0, -2.0],
            &[0.0, 0.0, w * w, 0.5 * w * w, 0.0, 2.0],
            &[1.0, 0.0, 0.3, -0.2, 0.0, 1.0],
            3,
            2,
            2,
        ),
    ]
}

fn settings(samples: u64) -> VerifySettings {
    let mut v = VerifySettings {
        samples,
        ..VerifySettings::default()
    };
    // The sensitivity is not what is calibrated here: keep it small.
    v.sensitivity.ts = vec![1e-3];
    v.sensitivity.ts_min = 5e-4;
    v.sensitivity.ts_max = 2e-3;
    v.sensitivity.bisection_steps = 1;
    v.sensitivity.samples = 0;
    v
}

fn nominal() -> Probe {
    Probe {
        source: "zero".into(),
        disturbance: DisturbanceSpec::Zero,
        payload: 0.0,
        deviation: Default::default(),
        horizon: 12.0,
    }
}

fn with(mut s: Lti, gamma: f64) -> Lti {
    s.gamma = Some(gamma);
    s.eps0 = 0.0;
    s.ts = 1e-3;
    s.substeps = 4;
    s
}

/// One full verify pass (Monte Carlo, default search, validation) on `sys`.
fn verify(sys: &Lti, vs: &VerifySettings) -> rled_verify::report::DesignReport {
    let designs: [&dyn TestSystem; 1] = [sys];
    let idx: Vec<u64> = (0..vs.samples).collect();
    let rows = run_samples(&designs, vs, &idx, &Silent);
    finish(&designs, vs, &nominal(), rows, &Silent).remove(0)
}

fn search_best(r: &rled_verify::report::DesignReport) -> f64 {
    r.search
        .as_ref()
        .unwrap()
        .levels
        .iter()
        .map(|l| l.best_gamma_eff)
        .fold(0.0, f64::max)
}

/// γ = 0.9 × `opt` must be falsified, with a witness that the re-run at twice the substeps
/// confirms.
fn expect_validated_witness(
    v: &rled_verify::report::Verdict,
    name: &str,
    opt: f64,
    failures: &mut Vec<String>,
) {
    if v.status != Status::Falsified {
        failures.push(format!("{name}: γ = 0.9 × {opt} not falsified"));
    } else {
        let w = v.witness.as_ref().unwrap();
        assert!(w.counter_example && w.fine_margin.unwrap() > w.difference.unwrap());
    }
}

/// ≥ 95 % of the 64-segment optimum with the default budget, and γ = 0.9 × optimum
/// falsified with a validated witness, on every system of the suite.
#[test]
fn default_search_reaches_the_window_optimum() {
    let vs = settings(100);
    let d = &vs.distribution;
    eprintln!(
        "| system | H∞ norm | 64-segment optimum | search best | fraction | γ = 0.9 × optimum | search runs |"
    );
    eprintln!("|---|---|---|---|---|---|---|");
    let mut failures = Vec::new();
    for sys in suite() {
        let hinf = sys.hinf_norm().unwrap();
        let opt = sys.window_optimum(64, d.horizon, d.run_horizon());
        assert!(opt <= hinf * (1.0 + 1e-9), "{}: {opt} > {hinf}", sys.name);
        let s = with(sys.clone(), 0.9 * opt);
        let r = verify(&s, &vs);
        let best = search_best(&r);
        let v = r.verdict.as_ref().unwrap();
        eprintln!(
            "| {} | {:.4} | {:.4} | {:.4} | {:.1} % | {} | {} |",
            sys.name,
            hinf,
            opt,
            best,
            100.0 * best / opt,
            match v.status {
                Status::Falsified => "falsified",
                _ => "**not falsified**",
            },
            v.search_evaluations
        );
        // The search evaluates w on the substep grid and takes the worst prefix, so it may
        // pass the optimum by the RK4 error only (prefixes end inside a segment: a little).
        if best > opt * 1.01 {
            failures.push(format!(
                "{}: search {best} above the optimum {opt}",
                sys.name
            ));
        }
        if best < 0.95 * opt {
            failures.push(format!("{}: search {best} < 95 % of {opt}", sys.name));
        }
        expect_validated_witness(v, &sys.name, opt, &mut failures);
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The case: `π²/(s² + 0.4πs + π²)` (H∞ 2.5516, 64-segment optimum ≈ 2.368 over
/// this window), claimed γ = 2: falsified, and the witness replays.
#[test]
fn second_order_gamma_2_is_falsified() {
    let s = with(second_order(0.2), 2.0);
    let h = s.hinf_norm().unwrap();
    assert!((h - 2.5516).abs() < 1e-4, "{h}");
    let vs = settings(100);
    let opt = s.window_optimum(64, vs.distribution.horizon, vs.distribution.run_horizon());
    assert!((opt - 2.368).abs() < 1e-3, "{opt}");
    let r = verify(&s, &vs);
    let v = r.verdict.as_ref().unwrap();
    assert_eq!(v.status, Status::Falsified, "best {}", search_best(&r));
    let w = v.witness.as_ref().unwrap();
    assert!(w.counter_example && w.fine_margin.unwrap() > w.difference.unwrap());
    let e = s.evaluate(&w.input());
    assert_eq!(e.eps0_required, w.eps0_required);
    assert!(e.eps0_required.unwrap() > 0.0);
}

/// The same report for 1 and 2 worker threads. A tenth of the default search's runs (two
/// energy levels, three segment counts, two starts): the same parallel paths, and CI's
/// time is not spent twice on the default budget.
#[test]
fn search_is_thread_count_independent() {
    let s = with(suite().remove(4), 1.0);
    let mut vs = settings(30);
    vs.search.energy_levels = vec![1.0, 0.1];
    vs.search.segments = vec![4, 8, 16];
    vs.search.evaluations_per_stage = 16;
    vs.search.starts = 2;
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| serde_json::to_string(&verify(&s, &vs)).unwrap())
    };
    assert_eq!(run(1), run(2));
}

/// `sys` without its adjoint: the search falls back to CMA-ES alone (as on the arm).
#[derive(Debug)]
struct NoAdjoint(Lti);

impl TestSystem for NoAdjoint {
    fn controller(&self) -> String {
        self.0.controller()
    }
    fn gamma(&self) -> Option<f64> {
        self.0.gamma()
    }
    fn eps0(&self) -> f64 {
        self.0.eps0()
    }
    fn channels(&self) -> usize {
        self.0.channels()
    }
    fn sampling(&self) -> (f64, usize) {
        self.0.sampling()
    }
    fn evaluate(&self, input: &rled_verify::EvalInput<'_>) -> rled_verify::Eval {
        self.0.evaluate(input)
    }
}

/// The objective, measured without the adjoint (CMA-ES and the refiner, as on the arm)
/// and the default budget from the zero and constant starts, with γ claimed above the H∞ norm (nothing violates, the
/// regime where `eps0_required` is flat): gamma_eff climbs at least as far as the
/// unclamped prefix margin on every second-order plant of the suite.
#[test]
fn gamma_eff_objective_climbs_at_least_as_far_as_the_signed_margin() {
    use rled_verify::worst::{margin_objective, objective, search_with};
    let vs = settings(1);
    let d = &vs.distribution;
    let starts = [nominal()];
    for zeta in [0.2, 0.05, 0.01] {
        let hinf = second_order(zeta).hinf_norm().unwrap();
        let s = NoAdjoint(with(second_order(zeta), 1.2 * hinf));
        let opt = s.0.window_optimum(64, d.horizon, d.run_horizon());
        let best = |obj| {
            search_with(&s, &vs, &starts, &Silent, obj)
                .levels
                .iter()
                .map(|l| l.best_gamma_eff)
                .fold(0.0, f64::max)
        };
        let (g, m) = (best(objective), best(margin_objective));
        eprintln!(
            "ζ = {zeta}: optimum {opt:.4}; the search without adjoint reaches {g:.4} ({:.1} %) maximising gamma_eff, {m:.4} ({:.1} %) maximising the signed margin",
            100.0 * g / opt,
            100.0 * m / opt
        );
        assert!(g >= m, "ζ {zeta}: {g} vs {m}");
    }
}

/// A measurement (ignored by default): the default search with the plain and the active
/// CMA-ES covariance update on every system of the suite (γ = 0.9 × optimum, starts as
/// `rled verify` picks them from 100 Monte-Carlo samples), with and without the adjoint's
/// power iteration. docs/method.md ("Calibrating the falsifier") states the numbers.
/// `cargo test --release -p rled-verify --test integration calibration:: -- --ignored --nocapture`
#[test]
#[ignore]
fn plain_and_active_cma_on_the_suite() {
    use rled_verify::lanes::Exec;
    use rled_verify::worst::{SearchOptions, search_opts};
    let vs = settings(100);
    let d = &vs.distribution;
    for sys in suite() {
        let opt = sys.window_optimum(64, d.horizon, d.run_horizon());
        let s = with(sys.clone(), 0.9 * opt);
        let starts = verify_starts(&s, &vs);
        let best = |sys: &dyn TestSystem, active: bool| {
            let o = SearchOptions {
                active,
                ..SearchOptions::default()
            };
            search_opts(sys, &vs, &starts, &Silent, &Exec::detect(), o)
                .levels
                .iter()
                .map(|l| l.best_gamma_eff)
                .fold(0.0, f64::max)
        };
        let na = NoAdjoint(s.clone());
        eprintln!(
            "{}: optimum {opt:.4}; with power iteration: plain {:.4}, active {:.4}; CMA-ES alone: plain {:.4}, active {:.4}",
            sys.name,
            best(&s, false),
            best(&s, true),
            best(&na, false),
            best(&na, true)
        );
    }
}

/// The starts `rled verify` picks on `s`: the nominal (zero) and the `starts` Monte-Carlo
/// samples with the largest gamma_eff (ties by index).
fn verify_starts(s: &dyn TestSystem, vs: &VerifySettings) -> Vec<Probe> {
    let d = &vs.distribution;
    let designs: [&dyn TestSystem; 1] = [s];
    let idx: Vec<u64> = (0..vs.samples).collect();
    let rows = run_samples(&designs, vs, &idx, &Silent).remove(0);
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by(|&a, &b| {
        rows[b]
            .gamma_eff
            .total_cmp(&rows[a].gamma_eff)
            .then(rows[a].index.cmp(&rows[b].index))
    });
    let mut starts = vec![nominal()];
    for &i in order.iter().take(vs.search.starts) {
        let x = rled_verify::families::draw(
            d,
            vs.seed,
            rows[i].index,
            1.max(s.channels()),
            s.sampling().0,
        );
        starts.push(Probe {
            source: format!("monte-carlo sample {}", rows[i].index),
            disturbance: x.disturbance,
            payload: x.payload,
            deviation: x.deviation,
            horizon: d.run_horizon(),
        });
    }
    starts
}

/// A measurement (ignored by default): on every system of the suite without its adjoint
/// (γ = 0.9 × optimum, the starts `rled verify` picks from 100 samples), the fraction of
/// the 64-segment optimum and the runs of each search variant: CMA-ES alone, with the
/// refiner, with populations sized to the dimension. docs/method.md ("Calibrating the falsifier")
/// states the numbers.
/// `cargo test --release -p rled-verify --test integration calibration::search_variants -- --ignored --nocapture`
#[test]
#[ignore]
fn search_variants_without_adjoint() {
    use rled_verify::lanes::Exec;
    use rled_verify::refine::Ascent;
    use rled_verify::worst::{Lambda, REFINE, Refine, SearchOptions, search_opts};
    // The piecewise-constant stages' variants: without the frequency stage.
    let mut vs = settings(100);
    vs.search.sines = 0;
    let d = &vs.distribution;
    // (name, population rule, refiner (steps, max blocks, conjugate), population, runs per
    // stage)
    type Variant = (
        &'static str,
        Lambda,
        Option<(usize, usize, bool)>,
        usize,
        usize,
    );
    let all: Vec<Variant> = vec![
        ("cma p10", Lambda::Settings, None, 10, 40),
        ("cma p8", Lambda::Settings, None, 8, 40),
        ("cma λ(n)", Lambda::Dimension, None, 8, 40),
        ("p8+fd3×32", Lambda::Settings, Some((3, 32, false)), 8, 40),
        ("p8+cg3×32", Lambda::Settings, Some((3, 32, true)), 8, 40),
        ("λ(n)+cg3×32", Lambda::Dimension, Some((3, 32, true)), 8, 40),
        ("p8/24+cg5×32", Lambda::Settings, Some((5, 32, true)), 8, 24),
        ("p8+cg3×64", Lambda::Settings, Some((3, 64, true)), 8, 40),
        ("p8+fd6×32", Lambda::Settings, Some((6, 32, false)), 8, 40),
        ("p8+cg6×32", Lambda::Settings, Some((6, 32, true)), 8, 40),
    ];
    let pick = std::env::var("RLED_MEASURE_VARIANTS").ok();
    let variants: Vec<(&str, SearchOptions, usize, usize)> = all
        .into_iter()
        .filter(|v| pick.as_ref().is_none_or(|p| p.split(',').any(|n| n == v.0)))
        .map(|(name, lambda, r, pop, evals)| {
            let refine = r.map(|(steps, max_blocks, conjugate)| Refine {
                ascent: Ascent {
                    steps,
                    conjugate,
                    ..REFINE.unwrap().ascent
                },
                stages: 0,
                max_blocks,
            });
            let o = SearchOptions {
                refine,
                lambda,
                ..SearchOptions::default()
            };
            (name, o, pop, evals)
        })
        .collect();
    for sys in suite() {
        let opt = sys.window_optimum(64, d.horizon, d.run_horizon());
        let s = with(sys.clone(), 0.9 * opt);
        let starts = verify_starts(&s, &vs);
        let na = NoAdjoint(s.clone());
        let mut line = format!("{}: optimum {opt:.4}", sys.name);
        for (name, o, pop, evals) in &variants {
            let mut v = vs.clone();
            v.search.population = *pop;
            v.search.evaluations_per_stage = *evals;
            let r = search_opts(&na, &v, &starts, &Silent, &Exec::detect(), *o);
            let best = r
                .levels
                .iter()
                .map(|l| l.best_gamma_eff)
                .fold(0.0, f64::max);
            line += &format!(
                "; {name} {:.1} % ({} runs)",
                100.0 * best / opt,
                r.evaluations
            );
        }
        eprintln!("{line}");
    }
}

/// The adjoint-free refiner: on the second-order plants and the MIMO system without their
/// adjoint (as on the arm), from the starts `rled verify` picks, the default search
/// (CMA-ES, then 3 steps of forward-difference gradient ascent) reaches ≥ 92 % of the
/// 64-segment optimum on each, where CMA-ES alone (the same search without the refiner)
/// stays below 92 %. Measured (this test's output): with the refiner 98.0, 95.8, 96.7,
/// 94.6 %; CMA-ES alone 86.3, 83.6, 86.8, 83.9 %.
#[test]
fn refiner_lifts_cma_es_without_adjoint() {
    use rled_verify::lanes::Exec;
    use rled_verify::worst::{SearchOptions, search_opts};
    // The piecewise-constant stages and the refiner only, from starts drawn below 20 Hz
    // by the six families of that band: the frequency stage, which runs after them, and
    // the default class's wider starts are measured on their own.
    let mut vs = settings(100);
    vs.search.sines = 0;
    vs.distribution.frequency_max_hz = Some(20.0);
    vs.distribution
        .families
        .retain(|f| *f != rled_verify::Family::Aliased);
    let d = &vs.distribution;
    let mut failures = Vec::new();
    for sys in suite().into_iter().skip(1) {
        let opt = sys.window_optimum(64, d.horizon, d.run_horizon());
        let s = with(sys.clone(), 0.9 * opt);
        let starts = verify_starts(&s, &vs);
        let na = NoAdjoint(s.clone());
        let best = |o: SearchOptions| {
            search_opts(&na, &vs, &starts, &Silent, &Exec::detect(), o)
                .levels
                .iter()
                .map(|l| l.best_gamma_eff)
                .fold(0.0, f64::max)
                / opt
        };
        let refined = best(SearchOptions::default());
        let alone = best(SearchOptions {
            refine: None,
            ..SearchOptions::default()
        });
        eprintln!(
            "{} without adjoint: CMA-ES alone {:.1} %, with the refiner {:.1} %",
            sys.name,
            100.0 * alone,
            100.0 * refined
        );
        if refined < 0.92 || alone >= 0.92 {
            failures.push(format!("{}: alone {alone}, refined {refined}", sys.name));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// `ωn² / (s² + 2ζωn s + ωn²)` at `f` Hz, ζ = 0.02 (H∞ ≈ 1/(2ζ) = 25).
fn resonance(f: f64) -> Lti {
    let wn = 2.0 * PI * f;
    lti(
        &format!("resonance {f} Hz, ζ = 0.02"),
        &[0.0, 1.0, -wn * wn, -2.0 * 0.02 * wn],
        &[0.0, wn * wn],
        &[1.0, 0.0],
        2,
        1,
        1,
    )
}

/// The high-frequency suite at ts = 1 ms (resonances at 50, 200 and 450 Hz, the last
/// near Nyquist): the default search reaches ≥ 95 % of the window optimum and falsifies
/// γ = 0.9 × it. The reference is the optimum over piecewise-constant w on the RK4 grid
/// (0.1 ms) over [0, 0.15) s, z to 2.15 s: a lower bound on the 10-s window's (its
/// inputs are among those), while the H∞ norm bounds every window from above. The loop
/// runs at 10 substeps, the arm's default, so that RK4 resolves the 450-Hz mode
/// (ωh = 0.28). Over the search's 10-s window a sinusoid at the resonance gains the H∞
/// norm up to the mode's build-up (time constant 1/(ζωn) ≤ 16 ms): the search must also
/// reach 90 % of it.
#[test]
fn default_search_reaches_high_frequency_resonances() {
    let vs = settings(30);
    eprintln!(
        "| system | H∞ norm | 0.15-s optimum (0.1-ms segments) | search best | fraction | frequency stage best, Hz | γ = 0.9 × optimum |"
    );
    eprintln!("|---|---|---|---|---|---|---|");
    let mut failures = Vec::new();
    for f in [50.0, 200.0, 450.0] {
        let sys = resonance(f);
        let hinf = sys.hinf_norm().unwrap();
        let opt = sys.window_optimum(1500, 0.15, 2.15);
        assert!(opt <= hinf * (1.0 + 1e-9), "{}: {opt} > {hinf}", sys.name);
        let mut s = with(sys.clone(), 0.9 * opt);
        s.substeps = 10;
        let r = verify(&s, &vs);
        let best = search_best(&r);
        let v = r.verdict.as_ref().unwrap();
        let hz: Vec<String> = r
            .search
            .as_ref()
            .unwrap()
            .levels
            .iter()
            .filter_map(|l| l.frequency_stage.as_ref())
            .map(|fs| format!("{:.2}", fs.best_hz[0]))
            .collect();
        eprintln!(
            "| {} | {hinf:.4} | {opt:.4} | {best:.4} | {:.1} % | {} | {} |",
            sys.name,
            100.0 * best / opt,
            hz.join(", "),
            match v.status {
                Status::Falsified => "falsified",
                _ => "**not falsified**",
            },
        );
        if best > hinf * 1.01 {
            failures.push(format!("{}: search {best} above H∞ {hinf}", sys.name));
        }
        if best < 0.95 * opt || best < 0.9 * hinf {
            failures.push(format!(
                "{}: search {best} < 95 % of {opt} or < 90 % of H∞ {hinf}",
                sys.name
            ));
        }
        expect_validated_witness(v, &sys.name, opt, &mut failures);
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
