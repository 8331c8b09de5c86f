//! The sampled-data closed loop: the proof's dissipation inequality where its assumptions
//! hold, convergence with w = 0, RK4's order, divergence as an outcome, measurement models.

use rled_synth::{ControllerKind, Gains, TwoLinkHorizontal, VoltageLaw, paper};
use rled_verify::disturbance::{Sinusoid, Zero};
use rled_verify::{
    Disturbance, MeasurementSettings, Outcome, Plant, RunOptions, RunSummary, SimSettings, Trace,
    VelocityMeasurement, simulate,
};

fn plant() -> Plant<TwoLinkHorizontal, 2, 5> {
    Plant::new(
        TwoLinkHorizontal,
        paper::params_at_payload(paper::PAYLOAD_MAX),
        paper::motors(),
    )
}

fn paper_w() -> Sinusoid<2> {
    Sinusoid::new(
        &paper::DISTURBANCE_AMPLITUDE,
        &[paper::DISTURBANCE_FREQUENCY_HZ; 2],
        &[0.0; 2],
    )
    .unwrap()
}

fn run(
    kind: ControllerKind,
    nominal_payload: f64,
    gains: Gains,
    dist: &dyn Disturbance<2>,
    s: &SimSettings,
    opts: RunOptions,
) -> (RunSummary, Option<Trace>) {
    let law = VoltageLaw::new(
        kind,
        TwoLinkHorizontal,
        paper::motors(),
        paper::params_at_payload(nominal_payload),
        gains,
    )
    .unwrap();
    s.validate(2).unwrap();
    simulate(&plant(), &law, &paper::trajectory(), dist, s, opts)
}

/// Where the proof's assumptions hold — the controller knows the true parameters (Δf = 0),
/// ρId really bounds ‖İ_d‖ (ξ0 = 200 A/s is far above ‖İ_d‖ ≈ 20 A/s along this
/// reference; the run checks the premise), and ts = 20 µs approximates continuous time —
/// the integrated dissipation inequality (30) holds on the whole grid, and so does the L2
/// spec ‖z‖_T ≤ γ‖w‖_T + ε0.
#[test]
fn dissipation_inequality_holds_where_its_assumptions_do() {
    let gains = Gains {
        xi: [200.0, 1.0, 10.0, 15.0, 25.0],
        ..paper::gains()
    };
    let s = SimSettings {
        ts: 2e-5,
        substeps: 4,
        horizon: 2.5,
        ..SimSettings::default()
    };
    for kind in [ControllerKind::Rbl, ControllerKind::Ral] {
        let (r, _) = run(
            kind,
            paper::PAYLOAD_MAX,
            gains.clone(),
            &paper_w(),
            &s,
            RunOptions {
                dissipation: true,
                trace: false,
            },
        );
        let d = r.dissipation.expect("dissipation was requested");
        assert_eq!(r.outcome, Outcome::Completed);
        assert_eq!(
            d.df_violated_fraction, 0.0,
            "{kind}: premise (3) must hold (Δf = 0)"
        );
        assert_eq!(
            d.id_violated_fraction, 0.0,
            "{kind}: premise (21) must hold, worst excess {}",
            d.id_worst_excess
        );
        // Tolerance: the trapezoid rule for ∫2αV2 over 4 substeps of 5 µs.
        assert!(
            d.worst_cumulative_excess <= 1e-6,
            "{kind}: V2(T) − V2(0) − ∫(…) = {} at t = {}",
            d.worst_cumulative_excess,
            d.worst_cumulative_t
        );
        assert_eq!(r.spec_holds, Some(true), "{kind}: {:?}", r.l2);
        assert!(r.l2.eps0_required.unwrap() <= r.l2.eps0);
    }
}

/// The per-period violations of (30) come from sampling: they shrink as ts → 0.
#[test]
fn per_period_dissipation_excess_shrinks_with_ts() {
    let gains = Gains {
        xi: [200.0, 1.0, 10.0, 15.0, 25.0],
        ..paper::gains()
    };
    let excess = |ts: f64| {
        let s = SimSettings {
            ts,
            substeps: 4,
            horizon: 2.5,
            ..SimSettings::default()
        };
        let (r, _) = run(
            ControllerKind::Rbl,
            paper::PAYLOAD_MAX,
            gains.clone(),
            &paper_w(),
            &s,
            RunOptions {
                dissipation: true,
                trace: false,
            },
        );
        r.dissipation.unwrap().worst_period_excess
    };
    let (coarse, fine) = (excess(1e-4), excess(2e-5));
    assert!(
        fine < coarse / 10.0,
        "ts = 0.1 ms: {coarse:e}, ts = 20 µs: {fine:e}"
    );
}

/// A disturbance that acts for the first second only.
#[derive(Debug)]
struct Pulse(Sinusoid<2>);

impl Disturbance<2> for Pulse {
    fn torque(&self, t: f64) -> rled_synth::Vector<2> {
        if t < 1.0 {
            self.0.torque(t)
        } else {
            rled_synth::Vector::<2>::zeros()
        }
    }
}

/// With w = 0, exact parameters and a ρId that bounds ‖İ_d‖ (ξ0 > 0), the tracking error
/// decays (S1): after a one-second disturbance stops, the error falls by orders of
/// magnitude. (With the paper's ξ0 = 0 it does not: see the next test.)
#[test]
fn error_decays_without_disturbance() {
    let s = SimSettings {
        ts: 2e-5,
        substeps: 4,
        horizon: 5.0,
        steady_from: Some(4.0),
        trace_every: 500,
        ..SimSettings::default()
    };
    let gains = Gains {
        xi: [200.0, 1.0, 10.0, 15.0, 25.0],
        ..paper::gains()
    };
    for kind in ControllerKind::ALL {
        let (r, tr) = run(
            kind,
            paper::PAYLOAD_MAX,
            gains.clone(),
            &Pulse(paper_w()),
            &s,
            RunOptions {
                trace: true,
                dissipation: false,
            },
        );
        assert_eq!(r.outcome, Outcome::Completed);
        let tr = tr.unwrap();
        let t = tr.column("t").unwrap();
        let e1 = tr.column("e1").unwrap();
        let e2 = tr.column("e2").unwrap();
        let early = t
            .iter()
            .zip(e1.iter().zip(&e2))
            .filter(|(t, _)| (0.9..1.1).contains(*t))
            .map(|(_, (a, b))| a.abs().max(b.abs()))
            .fold(0.0, f64::max);
        let late = r
            .steady_state
            .max_abs_e
            .iter()
            .flatten()
            .copied()
            .fold(0.0, f64::max);
        assert!(
            late < early / 100.0,
            "{kind}: max |e| near t = 1 s {early:e}, after 4 s {late:e}"
        );
    }
}

/// The paper's ξ0 = 0 breaks premise (21) near zero error: even with exact parameters
/// and w = 0, the error does not decay to zero but settles where ρId catches up with ‖İ_d‖.
#[test]
fn paper_xi0_zero_leaves_a_residual_error() {
    let s = SimSettings {
        ts: 1e-4,
        horizon: 5.0,
        steady_from: Some(4.0),
        ..SimSettings::default()
    };
    let (r, _) = run(
        ControllerKind::Rbl,
        paper::PAYLOAD_MAX,
        paper::gains(),
        &Zero,
        &s,
        RunOptions {
            trace: false,
            dissipation: true,
        },
    );
    let late = r
        .steady_state
        .max_abs_e
        .iter()
        .flatten()
        .copied()
        .fold(0.0, f64::max);
    let d = r.dissipation.unwrap();
    assert!(late > 1e-4, "residual error {late:e}");
    assert!(
        d.id_violated_fraction > 0.5,
        "premise (21) fails on {} of the grid",
        d.id_violated_fraction
    );
}

/// RK4 is fourth order between samples: doubling the substeps shrinks the change in ‖z‖_T
/// by about 16 (at least 8 here).
#[test]
fn rk4_converges_at_fourth_order() {
    let z = |substeps: usize| {
        let s = SimSettings {
            substeps,
            horizon: 2.5,
            ..SimSettings::default()
        };
        run(
            ControllerKind::Rbl,
            0.0,
            Gains {
                gamma: 1.0,
                ..paper::gains()
            },
            &paper_w(),
            &s,
            RunOptions::default(),
        )
        .0
        .l2
        .z_norm
    };
    let (z1, z2, z4) = (z(1), z(2), z(4));
    let (d1, d2) = ((z1 - z2).abs(), (z2 - z4).abs());
    assert!(d2 < d1 / 8.0, "|z1 − z2| = {d1:e}, |z2 − z4| = {d2:e}");
}

/// A controller sampled far too slowly diverges: an outcome, not a panic.
#[test]
fn divergence_is_an_outcome() {
    let s = SimSettings {
        ts: 0.02,
        substeps: 10,
        horizon: 10.0,
        ..SimSettings::default()
    };
    let (r, _) = run(
        ControllerKind::Rbl,
        0.0,
        paper::gains(),
        &paper_w(),
        &s,
        RunOptions::default(),
    );
    assert_eq!(r.outcome, Outcome::Diverged);
    assert!(r.diverged_at.unwrap() < 10.0);
    assert_eq!(r.spec_holds, Some(false));
}

/// The voltage limit is respected, and the filtered backward-difference velocity runs.
#[test]
fn measurement_models() {
    let s = SimSettings {
        measurement: MeasurementSettings {
            velocity: VelocityMeasurement::BackwardDifference { cutoff_hz: 100.0 },
            voltage_limit: Some(vec![20.0, 10.0]),
            ..MeasurementSettings::default()
        },
        horizon: 2.5,
        ..SimSettings::default()
    };
    let (r, _) = run(
        ControllerKind::Rbl,
        0.0,
        Gains {
            gamma: 1.0,
            ..paper::gains()
        },
        &paper_w(),
        &s,
        RunOptions::default(),
    );
    assert_eq!(r.outcome, Outcome::Completed);
    assert!(
        r.peak_voltage[0] <= 20.0 && r.peak_voltage[1] <= 10.0,
        "{:?}",
        r.peak_voltage
    );
    let (free, _) = run(
        ControllerKind::Rbl,
        0.0,
        Gains {
            gamma: 1.0,
            ..paper::gains()
        },
        &paper_w(),
        &SimSettings {
            horizon: 2.5,
            ..SimSettings::default()
        },
        RunOptions::default(),
    );
    assert!(
        free.peak_voltage[0] > 20.0,
        "the limit must bind for this test to mean anything: {:?}",
        free.peak_voltage
    );
}

/// The L2 figures follow their definitions on the recorded grid: ratio = ‖z‖/‖w‖, and
/// ε0_required ≥ ‖z‖_T − γ‖w‖_T at the horizon.
#[test]
fn l2_figures_are_consistent() {
    let s = SimSettings {
        horizon: 5.0,
        ..SimSettings::default()
    };
    let (r, _) = run(
        ControllerKind::Rbl,
        0.0,
        Gains {
            gamma: 0.3,
            ..paper::gains()
        },
        &paper_w(),
        &s,
        RunOptions::default(),
    );
    let l = r.l2;
    assert!((l.ratio.unwrap() - l.z_norm / l.w_norm).abs() < 1e-15);
    assert!(l.eps0_required.unwrap() >= l.z_norm - 0.3 * l.w_norm);
    assert!(l.gamma_eff >= (l.z_norm - l.eps0).max(0.0) / l.w_norm);
    // ‖w‖_T of (65) over 5 s: ∫(1.0² + 0.1²) sin²(1.5πt) dt = 1.01 (5/2 − sin(15π)/(6π)) = 1.01·2.5.
    assert!(
        (l.w_norm - (1.01f64 * 2.5).sqrt()).abs() < 1e-9,
        "{}",
        l.w_norm
    );
}

/// A RAL run keeps â inside its box, even with an adaptation gain large enough to drive
/// it into the walls (and the test checks that it does reach them).
#[test]
fn ral_run_keeps_estimate_in_box() {
    let gains = Gains {
        adaptation: vec![50.0; 5],
        ..paper::gains()
    };
    let s = SimSettings {
        horizon: 5.0,
        trace_every: 1,
        ..SimSettings::default()
    };
    let (r, tr) = run(
        ControllerKind::Ral,
        0.0,
        gains.clone(),
        &paper_w(),
        &s,
        RunOptions {
            trace: true,
            dissipation: false,
        },
    );
    let tr = tr.unwrap();
    let mut touched = false;
    for i in 0..5 {
        let col = tr.column(&format!("a_hat{}", i + 1)).unwrap();
        let (lo, hi) = (gains.param_min[i], gains.param_max[i]);
        assert!(
            col.iter().all(|a| (lo..=hi).contains(a)),
            "â{} left [{lo}, {hi}]",
            i + 1
        );
        touched |= col.iter().any(|&a| a == lo || a == hi);
    }
    assert!(
        touched,
        "the estimate never reached the box: the test would prove nothing"
    );
    let fin = r.final_params.unwrap();
    assert!(
        fin.iter()
            .enumerate()
            .all(|(i, a)| (gains.param_min[i]..=gains.param_max[i]).contains(a))
    );
}
