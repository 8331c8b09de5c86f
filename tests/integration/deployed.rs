//! The deployed loop against an independent implementation, and against the divergence
//! times an independent simulation reported in issue 29.
//!
//! `rled simulate --json` on the paper's arm (RBL, γ = 0.15, the `[gains]` defaults, the
//! default payload 0.25 kg, the paper's reference (64) and disturbance (65)) with 4096-count
//! encoders, a 200 Hz filtered backward difference for the velocity, a computation delay
//! and optionally a voltage limit, against the small sampled-data loop below.
//!
//! **Independent here** (written from docs/reference.md's `[simulation.measurement]`
//! semantics, not from `rled_verify::sim`): the plant's equations (the closed-form M, C, D
//! of docs/equations.md, a 2×2 solve by Cramer's rule, the motors' `L İ + R I + K_e θ̇ = v`),
//! the reference and the disturbance (evaluated directly with `f64::sin_cos`, not by
//! recurrences), the RK4 with `∫‖z‖²`, `∫‖w‖²` as two extra states, the zero-order hold,
//! the encoder quantiser, the velocity filter, the delay, the voltage limit, the
//! divergence bounds and the L2 figures.
//!
//! **Shared**: the voltage law itself (`rled_synth::VoltageLaw::step`, scalar), the
//! paper's constants (`rled_synth::paper`: parameters, motors, reference and disturbance
//! amplitudes and frequencies) and the `[gains]` defaults.

use super::common::{rled, s, stderr, stdout, tmpdir};
use rled_synth::{
    ControllerKind, Gains, Measurement, Reference, TwoLinkHorizontal, Vector, VoltageLaw, paper,
};
use std::f64::consts::TAU;

/// Relative tolerance. The two loops do the same arithmetic in a different order
/// (fdlibm's against the platform's sin/cos, a Cholesky against Cramer's 2×2 solve,
/// angle-addition recurrences against direct evaluation of θd and w): a few ulps per
/// step, measured at 0 to 3e-14 relative over the 3·10⁴ steps (the diverging cases, where
/// the state grows by 10³, included). An encoder reading that flips level between the two
/// (θ/q within ~1e-13 of a half-integer at one of 6000 readings) is far less likely than
/// one in a million, and would show far above round-off, not as a drift. 1e-9 is round-off
/// with room, nothing more: a semantic difference (one RK4 step of delay more or less, the
/// filter read one period late, the estimate started at 0) changes them by 2 % or more.
const REL: f64 = 1e-9;

const TS: f64 = 1e-3;
const SUBSTEPS: usize = 10;
const HORIZON: f64 = 3.0;
const GAMMA: f64 = 0.15;
const COUNTS: f64 = 4096.0;
const CUTOFF_HZ: f64 = 200.0;
/// The penalty's weights `q1`, `q2` (`[gains]` defaults, checked below).
const Q1: f64 = 1.0;
const Q2: f64 = 1.0;
/// `[simulation.divergence]` defaults.
const MAX_ERROR: f64 = 100.0;
const MAX_CURRENT: f64 = 1000.0;

/// θ1, θ2, θ̇1, θ̇2, I1, I2, ∫‖z‖², ∫‖w‖².
type State = [f64; 8];

/// What the comparison reads from a run.
#[derive(Debug, Clone, Copy)]
struct Figures {
    ratio: f64,
    eps0_required: f64,
    diverged_at: Option<f64>,
}

/// θd, θ̇d, θ̈d, θd⁽³⁾ of (64): `amplitude · sin(ω t)`.
fn reference(t: f64) -> Reference<2> {
    let w = TAU * paper::TRAJECTORY_FREQUENCY_HZ;
    let a = Vector::<2>::from(paper::TRAJECTORY_AMPLITUDE);
    let (sn, cs) = (w * t).sin_cos();
    Reference {
        q: a * sn,
        qd: a * (w * cs),
        qdd: a * (-w * w * sn),
        qddd: a * (-w * w * w * cs),
    }
}

/// w of (65): `amplitude · sin(2π f t)`, phase 0.
fn disturbance(t: f64) -> [f64; 2] {
    let s = (TAU * paper::DISTURBANCE_FREQUENCY_HZ * t).sin();
    paper::DISTURBANCE_AMPLITUDE.map(|a| a * s)
}

/// The plant's right-hand side under the held voltage `v`, with the L2 integrands.
fn rhs(t: f64, x: &State, v: &[f64; 2], a: &[f64; 5]) -> State {
    let [j1, j2, j3, _, _] = *a;
    let (qd1, qd2) = (x[2], x[3]);
    let (s2, c2) = x[1].sin_cos();
    let (m11, m12, m22) = (j1 + j2 + 2.0 * j3 * c2, j2 + j3 * c2, j2);
    // C θ̇ with C = j3 sin θ2 [−θ̇2, −θ̇1 − θ̇2; θ̇1, 0]; D = [d1 θ̇1, d2 θ̇2].
    let cqd = [-qd2 * qd1 - (qd1 + qd2) * qd2, qd1 * qd1].map(|c| j3 * s2 * c);
    let w = disturbance(t);
    let (l, r, ke, kn) = (
        paper::INDUCTANCE,
        paper::RESISTANCE,
        paper::BACK_EMF,
        paper::TORQUE_CONSTANT,
    );
    let tau = [0, 1].map(|j| kn[j] * x[4 + j] - cqd[j] - a[3 + j] * x[2 + j] - w[j]);
    let det = m11 * m22 - m12 * m12;
    let qdd1 = (m22 * tau[0] - m12 * tau[1]) / det;
    let qdd2 = (m11 * tau[1] - m12 * tau[0]) / det;
    let di = [0, 1].map(|j| (v[j] - r[j] * x[4 + j] - ke[j] * x[2 + j]) / l[j]);
    let rf = reference(t);
    let sq = |u: f64| u * u;
    let zz = (0..2)
        .map(|j| sq(Q1 * (x[j] - rf.q[j])) + sq(Q2 * (x[2 + j] - rf.qd[j])))
        .sum();
    [qd1, qd2, qdd1, qdd2, di[0], di[1], zz, sq(w[0]) + sq(w[1])]
}

/// One classical RK4 step of `h` from `t`.
fn rk4(t: f64, x: &State, v: &[f64; 2], a: &[f64; 5], h: f64) -> State {
    let at = |x: &State, k: &State, c: f64| -> State { std::array::from_fn(|i| x[i] + c * k[i]) };
    let k1 = rhs(t, x, v, a);
    let k2 = rhs(t + 0.5 * h, &at(x, &k1, 0.5 * h), v, a);
    let k3 = rhs(t + 0.5 * h, &at(x, &k2, 0.5 * h), v, a);
    let k4 = rhs(t + h, &at(x, &k3, h), v, a);
    std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// The encoder reading `q · round(θ / q)`, `q = 2π / counts`.
fn encoder(th: f64) -> f64 {
    let q = TAU / COUNTS;
    (th / q).round() * q
}

/// The sampled-data loop with a delay of `delay_steps` RK4 steps and an optional
/// symmetric voltage limit.
fn independent(delay_steps: usize, v_limit: Option<f64>) -> Figures {
    let gains = Gains {
        gamma: GAMMA,
        ..Gains::default()
    };
    assert_eq!((gains.q1, gains.q2), (Q1, Q2));
    let a0 = paper::params_at_payload(0.0);
    let law = VoltageLaw::new(
        ControllerKind::Rbl,
        TwoLinkHorizontal,
        paper::motors(),
        a0,
        gains,
    );
    let law = law.unwrap();
    let state = law.initial_state();
    let a_true: [f64; 5] = paper::params_at_payload(paper::PAYLOAD_MAX).into();
    let h = TS / SUBSTEPS as f64;
    let periods = (HORIZON / TS).round() as usize;
    let r0 = reference(0.0);
    let exact0 = Measurement {
        q: r0.q,
        qd: r0.qd,
        current: Vector::<2>::zeros(),
    };
    let i0 = law.step(0.0, &exact0, &r0, &state).i_d;
    let mut x: State = [r0.q[0], r0.q[1], r0.qd[0], r0.qd[1], i0[0], i0[1], 0.0, 0.0];
    let filter = 1.0 - (-TAU * CUTOFF_HZ * TS).exp();
    let mut est = [x[2], x[3]];
    let mut prev = [encoder(x[0]), encoder(x[1])];
    let mut before: Option<[f64; 2]> = None;
    let (mut eps0_required, mut diverged_at) = (0.0_f64, None);
    for k in 0..periods {
        let t_k = (k * SUBSTEPS) as f64 * h;
        let meas = Measurement {
            q: Vector::<2>::new(encoder(x[0]), encoder(x[1])),
            qd: Vector::<2>::from(est),
            current: Vector::<2>::new(x[4], x[5]),
        };
        let out = law.step(t_k, &meas, &reference(t_k), &state).v;
        let v = [0, 1].map(|j| v_limit.map_or(out[j], |l| out[j].clamp(-l, l)));
        let held = before.unwrap_or(v);
        for j in 0..SUBSTEPS {
            let t = (k * SUBSTEPS + j) as f64 * h;
            x = rk4(t, &x, if j < delay_steps { &held } else { &v }, &a_true, h);
            eps0_required = eps0_required.max(x[6].sqrt() - GAMMA * x[7].sqrt());
        }
        before = Some(v);
        let t_end = ((k + 1) * SUBSTEPS) as f64 * h;
        let r = reference(t_end);
        let inside = (0..2).all(|j| {
            (x[j] - r.q[j]).abs() <= MAX_ERROR
                && (x[2 + j] - r.qd[j]).abs() <= MAX_ERROR
                && x[4 + j].abs() <= MAX_CURRENT
        });
        if !inside {
            diverged_at = Some(t_end);
            break;
        }
        for j in 0..2 {
            let m = encoder(x[j]);
            est[j] += ((m - prev[j]) / TS - est[j]) * filter;
            prev[j] = m;
        }
    }
    Figures {
        ratio: x[6].sqrt() / x[7].sqrt(),
        eps0_required,
        diverged_at,
    }
}

/// `rled simulate --json` of the scenario with `delay` (s) and the limit, if any.
fn binary(delay: f64, v_limit: Option<f64>) -> Figures {
    let dir = tmpdir("deployed");
    let limit = v_limit.map_or(String::new(), |l| {
        format!("voltage_limit = [{l:?}, {l:?}]\n")
    });
    let scenario = format!(
        "[controller]\nkind = \"rbl\"\n[gains]\ngamma = {GAMMA:?}\n\
         [simulation]\nts = {TS:?}\nsubsteps = {SUBSTEPS}\nhorizon = {HORIZON:?}\n\
         [simulation.measurement]\nencoder_counts = [4096, 4096]\n\
         velocity = {{ kind = \"backward-difference\", cutoff_hz = {CUTOFF_HZ:?} }}\n\
         delay = {delay:?}\n{limit}"
    );
    let path = dir.join("deployed.toml");
    std::fs::write(&path, scenario).unwrap();
    let o = rled(&["simulate", "--config", s(&path), "--json"]);
    assert!(o.status.success(), "rled simulate: {}", stderr(&o));
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let diverged = j["outcome"] == "diverged";
    assert!(diverged || j["outcome"] == "completed", "{j}");
    Figures {
        ratio: j["l2"]["ratio"].as_f64().unwrap(),
        eps0_required: j["l2"]["eps0_required"].as_f64().unwrap(),
        diverged_at: diverged.then(|| j["diverged_at"].as_f64().unwrap()),
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

/// Both loops on one case; the independent one's figures.
fn agree(delay: f64, v_limit: Option<f64>) -> Figures {
    let steps = (delay / TS * SUBSTEPS as f64).round() as usize;
    let (mine, theirs) = (independent(steps, v_limit), binary(delay, v_limit));
    let (dr, de) = (
        rel(mine.ratio, theirs.ratio),
        rel(mine.eps0_required, theirs.eps0_required),
    );
    let case = format!("delay {delay} s, limit {v_limit:?}");
    eprintln!("{case}: independent {mine:?}, rled {theirs:?}: rel. {dr:.1e}, {de:.1e}");
    match (mine.diverged_at, theirs.diverged_at) {
        (None, None) => {}
        (Some(a), Some(b)) => assert!((a - b).abs() < 0.5 * TS, "diverged at {a} vs {b}"),
        (a, b) => panic!("{case}: diverged at {a:?} (independent) vs {b:?} (rled)"),
    }
    assert!(dr <= REL && de <= REL, "{case}: {mine:?} vs {theirs:?}");
    mine
}

/// [`agree`] with the delay and without it; the delay must change the run well beyond
/// the tolerance (so the comparison does exercise it). The delayed run's figures.
fn agree_with_and_without_delay(delay: f64, v_limit: Option<f64>) -> Figures {
    let (delayed, undelayed) = (agree(delay, v_limit), agree(0.0, v_limit));
    let d = rel(delayed.ratio, undelayed.ratio);
    assert!(d > 1e3 * REL, "{delayed:?} {undelayed:?}");
    delayed
}

#[test]
fn one_period_delay_agrees_with_an_independent_loop() {
    // Without a voltage limit the paper's design does not survive the filtered backward
    // difference (with or without the delay): both loops diverge, at the same period.
    agree_with_and_without_delay(TS, None);
}

#[test]
fn half_period_delay_with_a_voltage_limit_agrees_with_an_independent_loop() {
    let delayed = agree_with_and_without_delay(0.5 * TS, Some(48.0));
    assert!(
        delayed.diverged_at.is_none(),
        "48 V keeps the run bounded: {delayed:?}"
    );
}

/// Issue 29 reports, from an independent simulation of the paper's arm at 1 ms on the
/// paper's w (10 s), when the paper's RAL γ = 0.15 design diverges under each imperfection
/// alone: a one-period delay at t = 3.6 s, a backward difference through a 100 Hz or a
/// 200 Hz low-pass at 1.1 s and 1.8 s, the winding resistance 20 % below nominal at 0.06 s.
/// `rled simulate` must diverge at those times (to the issue's 0.1 s of rounding, 0.01 s for
/// the last).
#[test]
fn the_paper_design_diverges_where_the_issue_reports() {
    let d = tmpdir("deployed-divergence");
    let cases = [
        ("[simulation.measurement]\ndelay = 0.001\n", 3.6, 0.05),
        (
            "[simulation.measurement]\nvelocity = { kind = \"backward-difference\", cutoff_hz = 100.0 }\n",
            1.1,
            0.05,
        ),
        (
            "[simulation.measurement]\nvelocity = { kind = \"backward-difference\", cutoff_hz = 200.0 }\n",
            1.8,
            0.05,
        ),
        ("[plant.motors]\nresistance = [6.0, 7.12]\n", 0.06, 0.005),
    ];
    for (i, (toml, at, tol)) in cases.iter().enumerate() {
        let cfg = d.join(format!("c{i}.toml"));
        std::fs::write(&cfg, toml).unwrap();
        let o = rled(&[
            "simulate",
            "--config",
            s(&cfg),
            "--controller",
            "ral",
            "--gamma",
            "0.15",
            "--json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let r: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        assert_eq!(r["outcome"], "diverged", "{toml}");
        let t = r["diverged_at"].as_f64().unwrap();
        assert!(
            (t - at).abs() <= *tol,
            "{toml}: diverged at {t} s, the issue's {at} s"
        );
    }
}

/// A delay keeps its fraction of the period where ts changes: `--ts 0.5e-3` on a
/// one-period delay at 1 ms is the scenario written at 0.5 ms with a 0.5 ms delay.
#[test]
fn a_delay_keeps_its_fraction_of_the_period_at_another_ts() {
    let d = tmpdir("deployed-ts");
    let (a, b) = (d.join("a.toml"), d.join("b.toml"));
    std::fs::write(
        &a,
        "[simulation]\nhorizon = 1.0\n[simulation.measurement]\ndelay = 0.001\n",
    )
    .unwrap();
    std::fs::write(
        &b,
        "[simulation]\nhorizon = 1.0\nts = 0.0005\n[simulation.measurement]\ndelay = 0.0005\n",
    )
    .unwrap();
    let run = |args: &[&str]| {
        let o = rled(args);
        assert!(o.status.success(), "{}", stderr(&o));
        stdout(&o)
    };
    let scaled = run(&["simulate", "--config", s(&a), "--ts", "0.0005", "--json"]);
    let written = run(&["simulate", "--config", s(&b), "--json"]);
    assert_eq!(scaled, written);
    let undelayed = run(&["simulate", "--ts", "0.0005", "--horizon", "1.0", "--json"]);
    assert_ne!(scaled, undelayed, "the delay must matter");
}
