//! The deployed loop's models against closed forms: a computation delay of `S` applies the
//! previous period's voltage for `S` and then the period's own (replayed through the
//! plant's own integrator, bit for bit); the encoders and current sensors change the run
//! and nothing else does.

use rled_synth::{ControllerKind, TwoLinkHorizontal, Vector, VoltageLaw, paper};
use rled_verify::disturbance::Zero;
use rled_verify::{
    MeasurementSettings, Outcome, Plant, PlantState, RunOptions, SimSettings, Trace,
    VelocityMeasurement, open_loop, simulate,
};

fn plant() -> Plant<TwoLinkHorizontal, 2, 5> {
    Plant::new(
        TwoLinkHorizontal,
        paper::params_at_payload(paper::PAYLOAD_MAX),
        paper::motors(),
    )
}

/// RBL at γ = 0.15 with w = 0 under `m`, traced every period.
fn traced(m: MeasurementSettings, horizon: f64) -> Trace {
    let s = SimSettings {
        measurement: m,
        horizon,
        trace_every: 1,
        ..SimSettings::default()
    };
    s.validate(2).unwrap();
    let law = VoltageLaw::new(
        ControllerKind::Rbl,
        TwoLinkHorizontal,
        paper::motors(),
        paper::params_at_payload(0.0),
        paper::gains(),
    )
    .unwrap();
    let opts = RunOptions {
        trace: true,
        ..RunOptions::default()
    };
    let (r, t) = simulate(&plant(), &law, &paper::trajectory(), &Zero, &s, opts);
    assert_eq!(r.outcome, Outcome::Completed);
    t.unwrap()
}

fn row(t: &Trace, name: &str, k: usize) -> f64 {
    t.column(name).unwrap()[k]
}

/// The plant state at row `k` of a trace (`θ = e + θd`, `θ̇ = ė + θ̇d`).
fn state(t: &Trace, k: usize) -> PlantState<2> {
    use rled_synth::Trajectory;
    let r = paper::trajectory().reference(row(t, "t", k));
    let v = |p: &str| Vector::<2>::new(row(t, &format!("{p}1"), k), row(t, &format!("{p}2"), k));
    PlantState {
        q: v("e") + r.q,
        qd: v("de") + r.qd,
        current: v("I"),
    }
}

/// The voltage computed at row `k`.
fn voltage(t: &Trace, k: usize) -> Vector<2> {
    Vector::<2>::new(row(t, "v1", k), row(t, "v2", k))
}

/// With delay `steps` RK4 steps of ts/10, period `k` is `steps` steps under the voltage
/// computed at `t_{k−1}` (at `k = 0` the first one), then the rest under its own.
fn replays_with_delay(steps: usize) {
    let ts = 1e-3;
    let t = traced(
        MeasurementSettings {
            delay: ts * steps as f64 / 10.0,
            ..MeasurementSettings::default()
        },
        0.5,
    );
    let mut x = state(&t, 0);
    for k in 0..t.rows.len() - 1 {
        let (held, own) = (voltage(&t, k.saturating_sub(1)), voltage(&t, k));
        let h = ts / 10.0;
        if steps > 0 {
            x = open_loop(&plant(), x, held, &Zero, h * steps as f64, steps, 1)[1];
        }
        if steps < 10 {
            x = open_loop(
                &plant(),
                x,
                own,
                &Zero,
                h * (10 - steps) as f64,
                10 - steps,
                1,
            )[1];
        }
        let traced = state(&t, k + 1);
        for j in 0..2 {
            let tol = 1e-12;
            assert!(
                (x.q[j] - traced.q[j]).abs() < tol
                    && (x.qd[j] - traced.qd[j]).abs() < tol
                    && (x.current[j] - traced.current[j]).abs() < tol,
                "delay {steps}/10 ts, period {k}: replay {x:?} against the loop's {traced:?}"
            );
        }
    }
}

#[test]
fn a_one_period_delay_applies_the_previous_voltage() {
    replays_with_delay(10);
}

#[test]
fn a_partial_delay_switches_within_the_period() {
    replays_with_delay(4);
}

#[test]
fn no_delay_is_the_zero_order_hold_and_a_delay_changes_the_run() {
    replays_with_delay(0);
    let a = traced(MeasurementSettings::default(), 0.5);
    let b = traced(
        MeasurementSettings {
            delay: 1e-3,
            ..MeasurementSettings::default()
        },
        0.5,
    );
    assert_ne!(a.column("e1"), b.column("e1"), "the delay must matter");
}

/// Encoders, current noise and resolution each change the run; the paper's settings
/// spelled out (exact encoders, zero noise) do not.
#[test]
fn sensors_change_the_run_and_exact_ones_do_not() {
    let base = traced(MeasurementSettings::default(), 0.3);
    let spelled = traced(
        MeasurementSettings {
            encoder_counts: Some(vec![0, 0]),
            current_resolution: Some(vec![0.0, 0.0]),
            current_noise: Some(vec![0.0, 0.0]),
            ..MeasurementSettings::default()
        },
        0.3,
    );
    assert_eq!(base.rows, spelled.rows);
    for m in [
        MeasurementSettings {
            encoder_counts: Some(vec![1024, 0]),
            ..MeasurementSettings::default()
        },
        MeasurementSettings {
            current_resolution: Some(vec![0.01, 0.0]),
            ..MeasurementSettings::default()
        },
        MeasurementSettings {
            current_noise: Some(vec![0.0, 0.01]),
            ..MeasurementSettings::default()
        },
        MeasurementSettings {
            velocity: VelocityMeasurement::BackwardDifference { cutoff_hz: 200.0 },
            encoder_counts: Some(vec![4096, 4096]),
            ..MeasurementSettings::default()
        },
    ] {
        let t = traced(m.clone(), 0.3);
        assert_ne!(base.rows, t.rows, "{m:?} must change the run");
        // The same seed, the same run.
        assert_eq!(t.rows, traced(m, 0.3).rows);
    }
}
