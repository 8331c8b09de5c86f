//! The margins' bisection on a system whose thresholds are known: it violates the spec by a
//! fixed amount once the delay exceeds 0.35 ts, the encoder is coarser than 512 counts per
//! revolution, or a motor constant is off by more than 20 %. The bisection must bracket each
//! threshold between neighbouring grid values, and count its runs as it says.

use rled_verify::disturbance::DisturbanceSpec;
use rled_verify::margins::margins_in;
use rled_verify::mc::MarginSettings;
use rled_verify::{Eval, EvalInput, Exec, Outcome, Probe, TestSystem};
use std::sync::atomic::{AtomicUsize, Ordering};

#[derive(Debug, Default)]
struct Thresholds {
    runs: AtomicUsize,
}

impl TestSystem for Thresholds {
    fn controller(&self) -> String {
        "thresholds".into()
    }
    fn gamma(&self) -> Option<f64> {
        Some(1.0)
    }
    fn eps0(&self) -> f64 {
        0.1
    }
    fn channels(&self) -> usize {
        1
    }
    fn sampling(&self) -> (f64, usize) {
        (1e-3, 10)
    }
    fn evaluate(&self, input: &EvalInput<'_>) -> Eval {
        self.runs.fetch_add(1, Ordering::Relaxed);
        let o = input.overrides;
        let bad = o.delay_fraction.is_some_and(|f| f > 0.35)
            || o.encoder_counts.is_some_and(|c| c < 512)
            || input.deviation.motors.iter().any(|d| d.abs() > 0.2);
        let req = if bad { 1.0 } else { 0.0 };
        Eval {
            outcome: Outcome::Completed,
            ratio: Some(0.5),
            eps0_required: Some(req),
            gamma_eff: if bad { 2.0 } else { 0.5 },
            margin_signed: Some(req),
            worst_t: 1.0,
            peak_voltage: Vec::new(),
            w_norm: 1.0,
            dissipation: None,
        }
    }
    fn deployable(&self) -> bool {
        true
    }
}

fn probe(source: &str) -> Probe {
    Probe {
        source: source.into(),
        disturbance: DisturbanceSpec::Zero,
        payload: 0.0,
        deviation: Default::default(),
        horizon: 1.0,
    }
}

#[test]
fn bisection_brackets_each_threshold_on_its_grid() {
    let sys = Thresholds::default();
    let ms = MarginSettings {
        enabled: true,
        ..MarginSettings::default()
    };
    let probes = [probe("a"), probe("b")];
    let m = margins_in(&sys, &ms, &probes, &Exec::detect());
    assert_eq!(m.probes, vec!["a", "b"]);
    let axis = |q: &str| m.axes.iter().find(|a| a.quantity == q).unwrap();

    // Delay on the grid of ts / 10: 0.3 ms passes, 0.4 ms fails.
    let d = axis("delay");
    assert!((d.tolerated.unwrap() - 0.3e-3).abs() < 1e-15, "{d:?}");
    assert!((d.falsified_at.unwrap() - 0.4e-3).abs() < 1e-15, "{d:?}");
    assert!((d.resolution - 0.1e-3).abs() < 1e-15);
    assert_eq!(d.range, [0.0, 1e-3]);

    // Encoders in powers of two from 2^20 down to 64.
    let e = axis("encoder_counts");
    assert_eq!((e.tolerated, e.falsified_at), (Some(512.0), Some(256.0)));
    assert_eq!(e.range, [1048576.0, 64.0]);

    // Motors on the grid of 0.5 / 32: 12/32 · 0.5 = 0.1875 passes, 13/32 · 0.5 fails.
    let v = axis("motor_deviation");
    assert_eq!(
        (v.tolerated, v.falsified_at),
        (Some(0.1875), Some(0.203125))
    );

    // Each tested value was judged as its threshold says, and the falsified ones are
    // exactly those beyond it.
    for r in &d.tested {
        assert_eq!(r.falsified, r.value > 0.35e-3 + 1e-12, "{r:?}");
    }
    for r in &e.tested {
        assert_eq!(r.falsified, r.value < 512.0, "{r:?}");
    }
    for r in &v.tested {
        assert_eq!(r.falsified, r.value > 0.2, "{r:?}");
    }
    // No value is tested twice.
    for a in &m.axes {
        let mut vals: Vec<f64> = a.tested.iter().map(|r| r.value).collect();
        vals.sort_by(f64::total_cmp);
        vals.dedup();
        assert_eq!(vals.len(), a.tested.len(), "{}", a.quantity);
    }
    // Runs: every tested value runs each probe (a violation twice, for the substeps check);
    // a nonzero deviation at its 16 corners.
    let runs = |a: &rled_verify::report::MarginAxis, corners: usize| -> usize {
        a.tested
            .iter()
            .map(|r| {
                let c = if a.quantity == "motor_deviation" && r.value > 0.0 {
                    corners
                } else {
                    1
                };
                probes.len() * c * if r.falsified { 2 } else { 1 }
            })
            .sum()
    };
    let expected: usize = m.axes.iter().map(|a| runs(a, 16)).sum();
    assert_eq!(sys.runs.load(Ordering::Relaxed), expected);
}

#[test]
fn a_design_beyond_every_range_says_so() {
    // The same thresholds, tested only where every value passes or every value fails.
    let sys = Thresholds::default();
    let loose = MarginSettings {
        enabled: true,
        deviation_max: 0.1,
        encoder_counts_min: 1024,
        ..MarginSettings::default()
    };
    let m = margins_in(&sys, &loose, &[probe("a")], &Exec::detect());
    let e = m
        .axes
        .iter()
        .find(|a| a.quantity == "encoder_counts")
        .unwrap();
    assert_eq!((e.tolerated, e.falsified_at), (Some(1024.0), None));
    assert_eq!(
        e.tested.len(),
        1,
        "a pass at the coarsest end needs no more runs"
    );
    let v = m
        .axes
        .iter()
        .find(|a| a.quantity == "motor_deviation")
        .unwrap();
    assert_eq!((v.tolerated, v.falsified_at), (Some(0.1), None));
    assert!(e.describe().contains("the whole range"), "{}", e.describe());
}
