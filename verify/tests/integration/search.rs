//! The worst-case search's bookkeeping and batching: the progress it announces is the
//! work it does (every `inc` counted against the phase's total), and its reports (search,
//! validation, sensitivity) do not depend on the lane width or the dispatch level of the
//! batches it runs through `TestSystem::evaluate_batch`.

use nalgebra::DMatrix;
use rled_synth::lanes::Level;
use rled_synth::{ControllerKind, TwoLinkHorizontal, VoltageLaw, paper};
use rled_verify::disturbance::DisturbanceSpec;
use rled_verify::lanes::{Exec, WIDTHS};
use rled_verify::{
    ArmSystem, Compiled, Lti, Plant, Probe, Progress, SimSettings, TestSystem, VerifySettings,
    finish_with, run_samples,
};
use std::sync::Mutex;

fn arm(kind: ControllerKind, gamma: f64) -> Box<dyn TestSystem> {
    let mut gains = paper::gains();
    gains.gamma = gamma;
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
            gains,
        )
        .expect("paper gains are valid"),
        trajectory: paper::trajectory(),
        settings: SimSettings {
            horizon: 3.0,
            ..SimSettings::default()
        },
        params_at: Box::new(paper::params_at_payload),
        coulomb_max: rled_synth::Vector::<2>::zeros(),
        coulomb_velocity: 0.01,
    })
}

/// `π²/(s² + 0.4πs + π²)` with γ = 2 (the case; it has an adjoint, so the finest
/// stage is the power iteration).
fn second_order() -> Lti {
    let w2 = std::f64::consts::PI.powi(2);
    let mut s = Lti::new(
        "second-order",
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w2, -0.4 * std::f64::consts::PI]),
        DMatrix::from_row_slice(2, 1, &[0.0, w2]),
        DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
        None,
    )
    .unwrap();
    s.gamma = Some(2.0);
    s.eps0 = 0.0;
    s.ts = 1e-3;
    s.substeps = 4;
    s
}

/// Small budgets: 3 s runs, 2 energy levels, 3 refinements, populations of 8 (one AVX-512
/// batch, two AVX2 ones), 2 starts besides the nominal; sensitivity with re-runs.
fn settings() -> VerifySettings {
    let mut v = VerifySettings {
        samples: 6,
        ..VerifySettings::default()
    };
    v.distribution.horizon = 2.5;
    v.distribution.tail = 0.5;
    v.search.energy_levels = vec![1.0, 0.1];
    v.search.segments = vec![4, 8, 16];
    // 2 generations of 8: 16 runs; the refiner (no adjoint): 3 × 14 runs buy 1 step of 40
    v.search.evaluations_per_stage = 14;
    v.search.population = 8;
    v.search.starts = 2;
    // The frequency stage: a scan of 6, 3 zooms of 8, 2 generations of 8.
    v.search.sine_scan = 6;
    v.search.sine_evaluations = 10;
    v.sensitivity.ts = vec![1e-3, 5e-4];
    v.sensitivity.ts_min = 5e-4;
    v.sensitivity.ts_max = 2e-3;
    v.sensitivity.bisection_steps = 1;
    v.sensitivity.probes = 2;
    v.sensitivity.samples = 5;
    v
}

fn nominal(horizon: f64) -> Probe {
    Probe {
        source: "paper (65)".into(),
        disturbance: DisturbanceSpec::paper(),
        payload: paper::PAYLOAD_MAX,
        deviation: Default::default(),
        horizon,
    }
}

/// Counts every phase's announced total and the units reported done in it.
#[derive(Default)]
struct Counting {
    phases: Mutex<Vec<(String, u64, u64)>>,
}

impl Progress for Counting {
    fn phase(&self, name: &str, total: u64) {
        self.phases.lock().unwrap().push((name.into(), total, 0));
    }
    fn inc(&self, n: u64) {
        self.phases
            .lock()
            .unwrap()
            .last_mut()
            .expect("inc before a phase")
            .2 += n;
    }
}

/// Runs `finish` with a counting progress; returns the search phase's (total, done) and
/// the runs the reports say the search did.
fn count(designs: &[&dyn TestSystem], vs: &VerifySettings, nominal: &Probe) -> (u64, u64, u64) {
    let idx: Vec<u64> = (0..vs.samples).collect();
    let rows = run_samples(designs, vs, &idx, &rled_verify::Silent);
    let p = Counting::default();
    let reports = finish_with(designs, vs, nominal, rows, &p, &Exec::detect());
    let phases = p.phases.into_inner().unwrap();
    assert_eq!(phases.len(), 1, "{phases:?}");
    let (name, total, done) = phases[0].clone();
    assert_eq!(name, "worst-case search");
    let reported: u64 = reports
        .iter()
        .filter_map(|r| r.search.as_ref())
        .map(|s| s.evaluations)
        .sum();
    (total, done, reported)
}

/// The arm (RB unsearched, RBL and RAL searched): every `inc` of the search phase adds up
/// to its announced total, which is the runs the reports state; the starts count too
/// (per level: 3 starts × 2 bases + 1 constant, then 3 stages of 16 runs, then the
/// refiner's one step of 2 joints × 16 segments forward differences and 8 line-search
/// runs: the arm has no adjoint; then the frequency stage's 6 + 3 × 8 + 2 × 8 runs).
#[test]
fn arm_search_progress_ends_at_its_total() {
    let vs = settings();
    let (rb, rbl, ral) = (
        arm(ControllerKind::Rb, 0.3),
        arm(ControllerKind::Rbl, 0.3),
        arm(ControllerKind::Ral, 0.3),
    );
    let designs: [&dyn TestSystem; 3] = [&*rb, &*rbl, &*ral];
    let (total, done, reported) = count(&designs, &vs, &nominal(3.0));
    let per_level = 3 * 2 + 1 + 3 * 16 + (2 * 16 + 8) + (6 + 3 * 8 + 2 * 8);
    assert_eq!(total, 2 * 2 * per_level, "announced");
    assert_eq!(done, total, "counted");
    assert_eq!(reported, total, "reported");
}

/// An LTI system with an adjoint (the finest stage by power iteration: 8 steps of 3 runs,
/// and no refiner; the frequency stage as on the arm): the same identity.
#[test]
fn lti_search_progress_ends_at_its_total() {
    let vs = settings();
    let s = second_order();
    let designs: [&dyn TestSystem; 1] = [&s];
    let nominal = Probe {
        source: "zero".into(),
        disturbance: DisturbanceSpec::Zero,
        payload: 0.0,
        deviation: Default::default(),
        horizon: 3.0,
    };
    let (total, done, reported) = count(&designs, &vs, &nominal);
    let per_level = 3 * 2 + 1 + 2 * 16 + 8 * 3 + (6 + 3 * 8 + 2 * 8);
    assert_eq!(total, 2 * per_level, "announced");
    assert_eq!(done, total, "counted");
    assert_eq!(reported, total, "reported");
}

/// Every lane width at every dispatch level this CPU has gives the one-lane report of the
/// finishing phase (search, validation, lower bound, sensitivity with its re-runs), byte
/// for byte.
#[test]
fn search_and_sensitivity_do_not_depend_on_lanes() {
    let vs = settings();
    let (rbl, ral) = (
        arm(ControllerKind::Rbl, 0.3),
        arm(ControllerKind::Ral, 0.15),
    );
    let designs: [&dyn TestSystem; 2] = [&*rbl, &*ral];
    let idx: Vec<u64> = (0..vs.samples).collect();
    let rows = run_samples(&designs, &vs, &idx, &rled_verify::Silent);
    let report = |exec: &Exec| {
        serde_json::to_string(&finish_with(
            &designs,
            &vs,
            &nominal(3.0),
            rows.clone(),
            &rled_verify::Silent,
            exec,
        ))
        .unwrap()
    };
    let one = report(&Exec::scalar());
    assert!(one.contains("\"levels\""), "the search ran");
    for isa in [Level::Baseline, Level::Avx2, Level::Avx512] {
        if isa > Level::detected() {
            continue;
        }
        for lanes in WIDTHS {
            let e = Exec { lanes, isa };
            assert!(one == report(&e), "{e:?} differs from one lane");
        }
    }
}
