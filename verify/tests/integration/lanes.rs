//! Batched runs in SIMD lanes give the one-sample run's bits: for every lane width, every
//! lane position, every dispatch level this CPU has, and samples that end differently
//! (completed, diverged at different times, non-finite voltage) in one register.

use rled_synth::lanes::Level;
use rled_synth::{ControllerKind, Gains, Trajectory, TwoLinkHorizontal, VoltageLaw, paper};
use rled_verify::families::{Distribution, draw};
use rled_verify::lanes::{Exec, WIDTHS};
use rled_verify::simulate_batch;
use rled_verify::{
    Disturbance, MeasurementSettings, Outcome, Plant, RunOptions, SimSettings, VelocityMeasurement,
    simulate,
};

type Arm = TwoLinkHorizontal;

fn law(kind: ControllerKind, gains: Gains) -> VoltageLaw<Arm, 2, 5> {
    VoltageLaw::new(
        kind,
        TwoLinkHorizontal,
        paper::motors(),
        paper::params_at_payload(0.0),
        gains,
    )
    .unwrap()
}

/// Every level this CPU can dispatch to.
fn levels() -> Vec<Level> {
    [Level::Baseline, Level::Avx2, Level::Avx512]
        .into_iter()
        .filter(|&l| l <= Level::detected())
        .collect()
}

/// `n` Monte-Carlo samples of the default distribution (payload and disturbance).
fn samples(n: u64, seed: u64) -> (Vec<Plant<Arm, 2, 5>>, Vec<Box<dyn Disturbance<2>>>) {
    let d = Distribution::default();
    let mut plants = Vec::new();
    let mut dists = Vec::new();
    for i in 0..n {
        let s = draw(&d, seed, i, 2, 1e-3);
        plants.push(Plant::new(
            TwoLinkHorizontal,
            paper::params_at_payload(s.payload),
            paper::motors(),
        ));
        dists.push(s.disturbance.build::<2>().unwrap());
    }
    (plants, dists)
}

/// The run's every bit: `Debug` prints each `f64` exactly (shortest round trip, −0 and NaN
/// included), and the trace as CSV.
fn fingerprint(r: &(rled_verify::RunSummary, Option<rled_verify::Trace>)) -> String {
    format!(
        "{:?}\n{}",
        r.0,
        r.1.as_ref().map(|t| t.to_csv()).unwrap_or_default()
    )
}

/// The disturbances as the batch takes them; with `share`, sample `i` gets sample `i mod 3`'s
/// (one object for several lanes, which then share its grid).
fn refs<const N: usize>(
    dists: &[Box<dyn Disturbance<N>>],
    share: bool,
) -> Vec<&dyn Disturbance<N>> {
    (0..dists.len())
        .map(|i| dists[if share { i % 3 } else { i }].as_ref())
        .collect()
}

fn check(
    law: &VoltageLaw<Arm, 2, 5>,
    plants: &[Plant<Arm, 2, 5>],
    dists: &[&dyn Disturbance<2>],
    s: &SimSettings,
    opts: RunOptions,
) -> Vec<Outcome> {
    check_on(law, plants, dists, &paper::trajectory(), s, opts)
}

/// [`check`] for any arm and reference.
fn check_on<A: rled_verify::Compiled<N, P>, const N: usize, const P: usize>(
    law: &VoltageLaw<A, N, P>,
    plants: &[Plant<A, N, P>],
    dists: &[&dyn Disturbance<N>],
    traj: &dyn Trajectory<N>,
    s: &SimSettings,
    opts: RunOptions,
) -> Vec<Outcome> {
    let one: Vec<String> = plants
        .iter()
        .zip(dists)
        .map(|(p, d)| fingerprint(&simulate(p, law, traj, *d, s, opts)))
        .collect();
    for isa in levels() {
        for lanes in WIDTHS {
            let exec = Exec { lanes, isa };
            let runs = simulate_batch(&exec, plants, law, traj, dists, s, opts);
            assert_eq!(runs.len(), plants.len());
            for (i, r) in runs.iter().enumerate() {
                assert_eq!(
                    fingerprint(r),
                    one[i],
                    "sample {i}, {lanes} lanes, {isa:?}: differs from the one-sample run"
                );
            }
        }
    }
    plants
        .iter()
        .zip(dists)
        .map(|(p, d)| simulate(p, law, traj, *d, s, opts).0.outcome)
        .collect()
}

/// 11 samples (not a multiple of any width: the last register is padded) of RBL and RAL
/// (whose estimate is clamped to its box), 3 s each.
#[test]
fn every_width_and_level_gives_the_one_sample_bits() {
    let (plants, dists) = samples(11, 5);
    let s = SimSettings {
        horizon: 3.0,
        ..SimSettings::default()
    };
    for kind in [ControllerKind::Rbl, ControllerKind::Ral, ControllerKind::Rb] {
        let gains = Gains {
            gamma: 0.3,
            ..paper::gains()
        };
        check(
            &law(kind, gains),
            &plants,
            &refs(&dists, false),
            &s,
            RunOptions::default(),
        );
    }
}

/// Samples that stop at different times share registers with samples that go on: the
/// divergence bound on the tracking error is the tightest of a few that makes some but not
/// all of the 13 runs diverge; the measured velocity is filtered and the voltage limited.
/// Then again with three disturbance objects shared by the 13 lanes (a lane whose grid
/// others read may stop before them).
#[test]
fn lanes_that_diverge_leave_the_others_alone() {
    let (plants, own) = samples(13, 9);
    for share in [false, true] {
        diverging_lanes(&plants, &refs(&own, share));
    }
}

fn diverging_lanes(plants: &[Plant<Arm, 2, 5>], dists: &[&dyn Disturbance<2>]) {
    let mut s = SimSettings {
        horizon: 3.0,
        measurement: MeasurementSettings {
            velocity: VelocityMeasurement::BackwardDifference { cutoff_hz: 50.0 },
            voltage_limit: Some(vec![60.0, 60.0]),
            ..MeasurementSettings::default()
        },
        ..SimSettings::default()
    };
    let law = law(ControllerKind::Rbl, paper::gains());
    let traj = paper::trajectory();
    for bound in [0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0] {
        s.divergence.max_error = bound;
        let diverged = plants
            .iter()
            .zip(dists)
            .filter(|(p, d)| {
                simulate(p, &law, &traj, **d, &s, RunOptions::default())
                    .0
                    .outcome
                    == Outcome::Diverged
            })
            .count();
        if diverged > 0 && diverged < plants.len() {
            check(&law, plants, dists, &s, RunOptions::default());
            return;
        }
    }
    panic!("no bound splits the samples into diverged and completed runs");
}

/// A law whose voltage is non-finite from the first sample on (ζ0 = f64::MAX: ρΔf² = ∞,
/// and y = 0 at t = 0 makes u1 = 0·∞ = NaN) ends every lane at t = 0, as the scalar run does.
#[test]
fn non_finite_voltage_in_every_lane() {
    let (plants, dists) = samples(3, 2);
    let gains = Gains {
        zeta: [f64::MAX, 0.0, 0.0],
        ..paper::gains()
    };
    let s = SimSettings {
        horizon: 2.5,
        ..SimSettings::default()
    };
    let outcomes = check(
        &law(ControllerKind::Rbl, gains),
        &plants,
        &refs(&dists, false),
        &s,
        RunOptions::default(),
    );
    assert!(outcomes.iter().all(|&o| o == Outcome::Diverged));
}

/// The trace and the dissipation check, which run per sample inside a batch, also where
/// lanes share a disturbance object.
#[test]
fn trace_and_dissipation_match_too() {
    let (plants, dists) = samples(5, 3);
    for share in [false, true] {
        trace_and_dissipation(&plants, &refs(&dists, share));
    }
}

fn trace_and_dissipation(plants: &[Plant<Arm, 2, 5>], dists: &[&dyn Disturbance<2>]) {
    let s = SimSettings {
        horizon: 2.5,
        trace_every: 7,
        ..SimSettings::default()
    };
    let opts = RunOptions {
        trace: true,
        dissipation: true,
    };
    check(
        &law(ControllerKind::Ral, paper::gains()),
        plants,
        dists,
        &s,
        opts,
    );
}

/// The 6-joint URDF arm of `examples/arm6.toml` (a chain: 8 lanes whatever the width asked
/// for, the forward dynamics dispatched by themselves, the loop around them baseline code):
/// 9 samples (a full group and a padded one) with payloads of 0–1.6 kg on the last link
/// and their own disturbance phases, RBL and RAL (which diverges on this arm), 1 s each, at
/// every width and level.
#[test]
fn six_joint_chain_gives_the_one_sample_bits() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/arm6.urdf"),
    )
    .unwrap();
    let arm =
        rled_synth::urdf::load::<6, 66>(&text, nalgebra::Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let k = [8.0, 8.0, 5.0, 1.0, 1.0, 0.5];
    let motors = rled_synth::Motors::<6>::new(
        "motors",
        &[0.002, 0.002, 0.002, 0.001, 0.001, 0.001],
        &[0.5, 0.5, 0.6, 1.5, 1.5, 2.0],
        &k,
        &k,
    )
    .unwrap();
    let traj = rled_synth::Sinusoid::<6>::new(
        &[0.5, 0.3, -0.4, 0.5, 0.4, 0.6],
        &[0.0, -0.8, 1.2, -0.4, 0.6, 0.0],
        0.4,
    )
    .unwrap();
    let mut plants = Vec::new();
    let mut dists: Vec<Box<dyn Disturbance<6>>> = Vec::new();
    for i in 0..9 {
        // A point payload of m kg at the last link's origin: mass only.
        let mut params = arm.params;
        params[50] += 0.2 * i as f64;
        plants.push(Plant::new(arm.chain.clone(), params, motors));
        dists.push(Box::new(
            rled_verify::disturbance::Sinusoid::<6>::new(
                &[1.0, 2.0, 1.0, 0.2, 0.2, 0.1],
                &[0.75; 6],
                &[0.3 * i as f64; 6],
            )
            .unwrap(),
        ));
    }
    let s = SimSettings {
        horizon: 1.0,
        ..SimSettings::default()
    };
    for kind in [ControllerKind::Rbl, ControllerKind::Ral] {
        let gains = Gains {
            gamma: 1.0,
            adaptation: vec![0.01; 66],
            param_min: arm.params.iter().map(|a| a - 0.2 * a.abs()).collect(),
            param_max: arm.params.iter().map(|a| a + 0.2 * a.abs()).collect(),
            lambda_max: 5.8,
            ..paper::gains()
        };
        let law = VoltageLaw::new(kind, arm.chain.clone(), motors, arm.params, gains).unwrap();
        let outcomes = check_on(
            &law,
            &plants,
            &refs(&dists, false),
            &traj,
            &s,
            RunOptions::default(),
        );
        // RBL completes every run; RAL with these gains diverges in every lane, at
        // different times, which exercises the masks.
        if kind == ControllerKind::Rbl {
            assert!(
                outcomes.iter().all(|&o| o == Outcome::Completed),
                "{outcomes:?}"
            );
        }
    }
}
