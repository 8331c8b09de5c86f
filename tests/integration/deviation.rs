//! A plant that departs from the nominal within `[verify.distribution]`'s tolerances: a
//! corner of the tolerance box is exactly the scenario with `[plant]` set to that corner,
//! a run's replay scenario (a witness file) runs what `verify` ran, current noise
//! included, and a margin's run (another delay, another encoder) is the scenario with
//! that value written.

use rled::Scenario;
use rled::app::{nominal, replay_scenario, run_scenario, with_systems};
use rled_verify::{Deviation, EvalInput, LoopOverride, RunOptions};

/// The small scenario with motor tolerances, drawn Coulomb friction and noisy sensors.
fn tolerant() -> Scenario {
    let extra = "[simulation.measurement]\nencoder_counts = [4096, 4096]\ncurrent_noise = [0.002, 0.001]\n\
                 [verify.distribution]\ncoulomb_max = [0.05, 0.02]\n\
                 [verify.distribution.motors]\nresistance = 0.2\ntorque_constant = 0.05\n";
    let text = super::common::small_with(&[extra]);
    let s = Scenario::from_toml_resolved(&text).unwrap();
    s.validate().unwrap();
    s
}

fn eval(s: &Scenario, d: Deviation) -> rled_verify::Eval {
    let p = nominal(s);
    with_systems(s, |sys| {
        Ok(sys[0].evaluate(&EvalInput {
            deviation: d,
            ..p.input(s.simulation.ts, s.simulation.substeps)
        }))
    })
    .unwrap()
}

#[test]
fn a_tolerance_corner_is_the_plant_set_to_it() {
    let s = tolerant();
    let corners = s.verify.distribution.deviation_vertices();
    // R and K_N at ±, Coulomb share 0 or 1.
    assert_eq!(corners.len(), 8);
    let corner = Deviation {
        motors: [-0.2, 0.0, 0.0, 0.05],
        coulomb: 1.0,
    };
    assert!(corners.contains(&corner));
    // The same plant written out by hand: R × 0.8, K_N × 1.05, Coulomb = coulomb_max.
    let mut by_hand = s.clone();
    let m = &s.motors;
    let scale = |v: &[f64], k: f64| Some(v.iter().map(|x| x * k).collect::<Vec<f64>>());
    by_hand.plant.motors = Some(rled::scenario::PlantMotorSpec {
        resistance: scale(&m.resistance, 1.0 - 0.2),
        torque_constant: scale(&m.torque_constant, 1.0 + 0.05),
        ..Default::default()
    });
    by_hand.plant.coulomb = Some(vec![0.05, 0.02]);
    by_hand.verify.distribution.motors = Default::default();
    by_hand.verify.distribution.coulomb_max = None;
    let (a, b) = (eval(&s, corner), eval(&by_hand, Deviation::default()));
    assert_eq!(a, b);
    // The corner is a different plant from the nominal one.
    assert_ne!(a, eval(&s, Deviation::default()));
}

#[test]
fn a_replayed_run_is_the_run_verify_ran() {
    let s = tolerant();
    let corner = Deviation {
        motors: [0.2, 0.0, 0.0, -0.05],
        coulomb: 0.5,
    };
    let e = eval(&s, corner);
    let p = nominal(&s);
    let r = replay_scenario(
        &s,
        "rbl",
        Some(s.verify.gammas[0]),
        p.payload,
        &corner,
        &p.disturbance,
        s.simulation.ts,
        s.simulation.substeps,
        p.horizon,
    )
    .unwrap();
    // The replay file names the plant and no longer draws one.
    assert!(r.plant.motors.is_some() && r.plant.coulomb.is_some());
    assert!(!r.verify.distribution.varies_plant());
    let text = toml::to_string(&r).unwrap();
    let r = Scenario::from_toml_resolved(&text).unwrap();
    let (summary, _) = run_scenario(&r, RunOptions::default()).unwrap();
    assert_eq!(summary.l2.ratio, e.ratio);
    assert_eq!(summary.l2.eps0_required, e.eps0_required);
    assert_eq!(summary.peak_voltage, e.peak_voltage);
}

#[test]
fn a_margin_run_is_the_scenario_with_its_value_written() {
    let s = tolerant();
    let d = Deviation {
        motors: [0.1, -0.05, 0.0, 0.02],
        coulomb: 0.5,
    };
    let p = nominal(&s);
    let over = LoopOverride {
        delay_fraction: Some(0.4),
        encoder_counts: Some(1024),
    };
    let overridden = with_systems(&s, |sys| {
        Ok(sys[0].evaluate(&EvalInput {
            deviation: d,
            overrides: over,
            ..p.input(s.simulation.ts, s.simulation.substeps)
        }))
    })
    .unwrap();
    let mut written = s.clone();
    written.simulation.measurement.delay = 0.4 * s.simulation.ts;
    written.simulation.measurement.encoder_counts = Some(vec![1024, 1024]);
    written.validate().unwrap();
    let direct = eval(&written, d);
    assert_eq!(overridden, direct);
    // And the override changes the run (else the equality says nothing).
    assert_ne!(overridden, eval(&s, d));
}
