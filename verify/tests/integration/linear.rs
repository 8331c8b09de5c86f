//! The verification tested on a plant whose L2 gain is known in closed form:
//! `ẋ = −a x + b w`, `z = c x` has gain `|bc|/a` (H∞ norm of `bc/(s + a)`, at ω = 0).

use rled_verify::disturbance::DisturbanceSpec;
use rled_verify::mc::SearchSettings;
use rled_verify::{
    FirstOrder, Probe, Silent, Status, TestSystem, VerifySettings, finish, run_samples,
};

fn plant(gamma: f64) -> FirstOrder {
    FirstOrder {
        a: 5.0,
        b: 2.0,
        c: 1.5,
        gamma,
        eps0: 0.0,
        ts: 1e-3,
        substeps: 4,
    }
}

fn settings() -> VerifySettings {
    let mut v = VerifySettings {
        samples: 60,
        search: SearchSettings {
            energy_levels: vec![1.0, 0.1],
            segments: vec![4, 8, 16],
            evaluations_per_stage: 30,
            ..SearchSettings::default()
        },
        ..VerifySettings::default()
    };
    v.sensitivity.ts = vec![1e-3];
    v.sensitivity.ts_min = 5e-4;
    v.sensitivity.ts_max = 2e-3;
    v.sensitivity.bisection_steps = 1;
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

/// Monte-Carlo maximum below the gain; the search within 5 % of it from below; a γ above
/// the gain is not falsified.
#[test]
fn first_order_gain_is_approached_from_below() {
    let p = plant(0.7);
    let gain = p.l2_gain(); // 0.6
    let vs = settings();
    let designs: [&dyn TestSystem; 1] = [&p];
    let idx: Vec<u64> = (0..vs.samples).collect();
    let rows = run_samples(&designs, &vs, &idx, &Silent);
    let mc_max = rows[0].iter().map(|r| r.gamma_eff).fold(0.0, f64::max);
    assert!(mc_max < gain, "Monte-Carlo max {mc_max} vs gain {gain}");
    assert!(mc_max > 0.0);
    let rep = finish(&designs, &vs, &nominal(), rows, &Silent);
    let s = rep[0].search.as_ref().unwrap();
    let best = s
        .levels
        .iter()
        .map(|l| l.best_gamma_eff)
        .fold(0.0, f64::max);
    assert!(
        best <= gain * (1.0 + 1e-9),
        "search {best} above the true gain {gain}"
    );
    assert!(
        best >= 0.95 * gain,
        "search {best} not within 5 % of {gain}"
    );
    let v = rep[0].verdict.as_ref().unwrap();
    assert_eq!(v.status, Status::NotFalsified);
    assert_eq!(v.violations, Some(0));
    assert!(v.gain_lower_bound <= gain * (1.0 + 1e-9));
}

/// Claimed below the true gain: falsified, with a validated witness that replays.
#[test]
fn first_order_overclaim_is_falsified() {
    let p = plant(0.4);
    let vs = settings();
    let designs: [&dyn TestSystem; 1] = [&p];
    let idx: Vec<u64> = (0..20).collect();
    let rows = run_samples(
        &designs,
        &VerifySettings {
            samples: 20,
            ..vs.clone()
        },
        &idx,
        &Silent,
    );
    let rep = finish(
        &designs,
        &VerifySettings { samples: 20, ..vs },
        &nominal(),
        rows,
        &Silent,
    );
    let v = rep[0].verdict.as_ref().unwrap();
    assert_eq!(v.status, Status::Falsified);
    let w = v.witness.as_ref().unwrap();
    assert!(w.counter_example && w.fine_margin.unwrap() > w.difference.unwrap());
    let e = p.evaluate(&w.input());
    assert_eq!(e.eps0_required, w.eps0_required);
}

/// The sensitivity at the design's own ts counts the Monte-Carlo runs already made: the
/// same count as the first `sensitivity.samples` rows, and as running those samples again.
#[test]
fn sensitivity_at_the_designs_ts_counts_the_monte_carlo_rows() {
    let p = plant(0.4);
    let mut vs = settings();
    vs.samples = 30;
    vs.sensitivity.samples = 12;
    let designs: [&dyn TestSystem; 1] = [&p];
    let idx: Vec<u64> = (0..vs.samples).collect();
    let rows = run_samples(&designs, &vs, &idx, &Silent);
    let from_rows = rows[0][..12]
        .iter()
        .filter(|r| r.violation == Some(true))
        .count() as u64;
    let again = run_samples(&designs, &vs, &idx[..12], &Silent)[0]
        .iter()
        .filter(|r| r.violation == Some(true))
        .count() as u64;
    assert!(
        from_rows > 0,
        "the overclaimed plant violates on some of the 12"
    );
    assert_eq!(from_rows, again);
    let rep = finish(&designs, &vs, &nominal(), rows, &Silent);
    let sens = rep[0].sensitivity.as_ref().unwrap();
    let at = sens.rows.iter().find(|r| r.ts == 1e-3).unwrap();
    assert_eq!(
        (at.mc_samples, at.mc_violations),
        (Some(12), Some(from_rows))
    );
    assert_eq!(at.substeps, 4);
}
