//! The tuner on a loop whose optimum is known in closed form.
//!
//! Plant `ẋ = −a x + b (w + u)` with the static feedback `u = −k x` and the penalty
//! `z = [c x; r u]`: the closed loop is `ẋ = −(a + bk) x + b w`, `‖z‖ = √(c² + r²k²)|x|`, so
//! its L2 gain (the H∞ norm of a first-order low-pass, attained at ω = 0) is
//! `g(k) = b √(c² + r²k²) / (a + bk)`. Setting `d/dk log g = 0`:
//! `r²k/(c² + r²k²) = b/(a + bk)` ⇔ `r² a k = b c²`, so `k* = b c² / (r² a)`.
//! With `a = 1, b = 1, c = 1, r = 0.5`: `k* = 4`, `g(k*) = √5/5 ≈ 0.447`.

use rled_synth::error::SynthError;
use rled_verify::disturbance::{DisturbanceSpec, Signal};
use rled_verify::mc::SearchSettings;
use rled_verify::report::{DesignReport, Status};
use rled_verify::tune::{DesignFactory, Ending, FreeGain, FullVerify, Problem, TuneBudget, tune};
use rled_verify::{
    FirstOrder, Probe, Progress, Silent, TestSystem, VerifySettings, finish, run_samples,
};

const A: f64 = 1.0;
const B: f64 = 1.0;
const C: f64 = 1.0;
const R: f64 = 0.5;

/// The closed loop at gain `k` is the [`FirstOrder`] fixture with pole `a + bk` and output
/// gain `√(c² + r²k²)`.
fn closed_loop(k: f64, gamma: f64) -> FirstOrder {
    FirstOrder {
        a: A + B * k,
        b: B,
        c: (C * C + R * R * k * k).sqrt(),
        gamma,
        eps0: 0.0,
        ts: 0.02,
        substeps: 4,
    }
}

struct Feedback {
    gamma: f64,
}

impl DesignFactory for Feedback {
    fn build(&self, x: &[f64]) -> Result<Box<dyn TestSystem>, SynthError> {
        Ok(Box::new(closed_loop(x[0], self.gamma)))
    }
}

fn settings() -> VerifySettings {
    let mut v = VerifySettings {
        samples: 20,
        search: SearchSettings {
            energy_levels: vec![1.0],
            segments: vec![4, 8],
            evaluations_per_stage: 20,
            ..SearchSettings::default()
        },
        ..VerifySettings::default()
    };
    v.distribution.payload_max = 0.0;
    v.sensitivity.ts.clear();
    v.sensitivity.samples = 0;
    v.sensitivity.ts_min = 0.01;
    v.sensitivity.ts_max = 0.02;
    v.sensitivity.bisection_steps = 0;
    v
}

/// `rled verify`'s phases on the design.
struct Verify {
    gamma: f64,
    vs: VerifySettings,
    nominal: Probe,
}

impl FullVerify for Verify {
    fn verify(
        &self,
        x: &[f64],
        seed: u64,
        progress: &dyn Progress,
    ) -> Result<DesignReport, SynthError> {
        let sys = closed_loop(x[0], self.gamma);
        verify_on(&sys, &self.vs, seed, &self.nominal, progress)
    }
}

/// `rled verify`'s phases on one system, every sample drawn from `seed`.
fn verify_on(
    sys: &dyn TestSystem,
    vs: &VerifySettings,
    seed: u64,
    nominal: &Probe,
    progress: &dyn Progress,
) -> Result<DesignReport, SynthError> {
    let vs = VerifySettings { seed, ..vs.clone() };
    let designs = [sys];
    let idx: Vec<u64> = (0..vs.samples).collect();
    let rows = run_samples(&designs, &vs, &idx, progress);
    Ok(finish(&designs, &vs, nominal, rows, progress).remove(0))
}

/// A constant `w` over a long window: the worst input of a first-order low-pass.
fn step() -> Probe {
    Probe {
        source: "constant w".into(),
        deviation: Default::default(),
        disturbance: DisturbanceSpec::PerJoint {
            until: None,
            joints: vec![Signal::Steps {
                times: vec![0.0],
                levels: vec![1.0],
            }],
        },
        payload: 0.0,
        horizon: 200.0,
    }
}

/// The one free gain `k`, searched in [0.1, 100] from `start`.
fn gain_k(start: f64) -> [FreeGain; 1] {
    [FreeGain {
        name: "k".into(),
        lower: 0.1,
        upper: 100.0,
        start,
    }]
}

fn budget(rounds: usize) -> TuneBudget {
    TuneBudget {
        rounds,
        population: None,
        sigma: 0.2,
        pool_samples: 0,
        attack_every: 1000,
        attack_samples: 10,
        max_pool: 8,
        seed: 5,
        certify_seed: 1000,
    }
}

/// With a γ below every achievable gain nothing passes, so the search spends its whole
/// budget minimising the gain: it must stop at `k*` (the finite 200-s window and the RK4
/// grid move the optimum of the simulated ratio by well under 1 %).
#[test]
fn finds_the_closed_form_optimal_gain() {
    let gamma = 0.3;
    let free = gain_k(0.5);
    let vs = settings();
    let full = Verify {
        gamma,
        vs: vs.clone(),
        nominal: step(),
    };
    let problem = Problem {
        factory: &Feedback { gamma },
        full: &full,
        free: &free,
        verify: &vs,
        nominal: step(),
        voltage_limit: None,
    };
    let out = tune(&problem, &budget(30), &Silent).unwrap();
    let k_star = B * C * C / (R * R * A);
    let k = out.best[0];
    assert!(
        (k - k_star).abs() / k_star < 0.02,
        "tuned k = {k}, closed form k* = {k_star}"
    );
    let g_star = B * (C * C + R * R * k_star * k_star).sqrt() / (A + B * k_star);
    assert!(g_star > gamma, "the test needs a γ below the optimum");
    assert_eq!(out.ending, Ending::BudgetSpent);
    assert_eq!(
        out.final_verify.verdict.as_ref().map(|v| v.status),
        Some(Status::Falsified),
        "a γ below the optimal gain cannot be met"
    );
    // The rounds record a non-increasing objective (the incumbent is the best seen).
    for w in out.rounds.windows(2) {
        assert!(w[1].score.objective <= w[0].score.objective);
    }
}

/// With a γ the optimum meets, the tuner stops as soon as the verifier cannot falsify
/// the incumbent, and that incumbent's closed-form gain meets γ.
#[test]
fn stops_at_a_design_the_verifier_does_not_falsify() {
    let gamma = 0.5;
    let free = gain_k(0.2);
    let vs = settings();
    let full = Verify {
        gamma,
        vs: vs.clone(),
        nominal: step(),
    };
    let problem = Problem {
        factory: &Feedback { gamma },
        full: &full,
        free: &free,
        verify: &vs,
        nominal: step(),
        voltage_limit: None,
    };
    let mut b = budget(40);
    b.attack_every = 2;
    let start_gain = closed_loop(0.2, gamma).l2_gain();
    assert!(start_gain > gamma, "the start must fail: gain {start_gain}");
    let out = tune(&problem, &b, &Silent).unwrap();
    assert_eq!(out.ending, Ending::NotFalsified);
    assert!(out.rounds.len() < 40, "stopped early");
    let g = closed_loop(out.best[0], gamma).l2_gain();
    assert!(
        g <= gamma,
        "closed-form gain {g} of the tuned design vs γ = {gamma}"
    );
    // Same seed, same path.
    let again = tune(&problem, &b, &Silent).unwrap();
    assert_eq!(again.best, out.best);
    assert_eq!(again.rounds, out.rounds);
}

/// The failure mode of a class that stops at 20 Hz. The closed loop at gain `k` is a
/// first-order lag `1/(s + 1 + k)` in parallel with a lightly damped mode at 200 Hz
/// whose weight grows with `k`: `G_k = 1/(s + 1 + k) + 0.01 k · ωn²/(s² + 2·0.02 ωn s + ωn²)`.
/// Below 20 Hz the gain is about `1/(1 + k) + 0.01 k`, which meets γ = 0.3 for k in
/// about [2.6, 27]; at 200 Hz the mode adds `0.25 k` (ζ = 0.02), so every such k fails.
/// Tuned against the 20-Hz class, the tuner returns a design its verify passes; the
/// default class (to 2 / ts = 2 kHz) falsifies that design.
#[test]
fn a_design_tuned_below_20_hz_is_falsified_by_the_default_class() {
    use nalgebra::DMatrix;
    use rled_verify::Lti;
    let gamma = 0.3;
    let wn = 2.0 * std::f64::consts::PI * 200.0;
    let design = |k: f64| {
        let mut l = Lti::new(
            "lag + 200-Hz mode",
            DMatrix::from_row_slice(
                3,
                3,
                &[
                    -(1.0 + k),
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    1.0,
                    0.0,
                    -wn * wn,
                    -0.04 * wn,
                ],
            ),
            DMatrix::from_row_slice(3, 1, &[1.0, 0.0, wn * wn]),
            DMatrix::from_row_slice(1, 3, &[1.0, 0.01 * k, 0.0]),
            None,
        )
        .unwrap();
        l.gamma = Some(gamma);
        l.eps0 = 0.0;
        l.ts = 1e-3;
        l.substeps = 10;
        l
    };
    struct Factory<F>(F);
    impl<F: Fn(f64) -> Lti + Sync> DesignFactory for Factory<F> {
        fn build(&self, x: &[f64]) -> Result<Box<dyn TestSystem>, SynthError> {
            Ok(Box::new((self.0)(x[0])))
        }
    }
    struct Full<F> {
        design: F,
        vs: VerifySettings,
        nominal: Probe,
    }
    impl<F: Fn(f64) -> Lti + Sync> FullVerify for Full<F> {
        fn verify(
            &self,
            x: &[f64],
            seed: u64,
            progress: &dyn Progress,
        ) -> Result<DesignReport, SynthError> {
            verify_on(
                &(self.design)(x[0]),
                &self.vs,
                seed,
                &self.nominal,
                progress,
            )
        }
    }
    let mut narrow = settings();
    narrow.samples = 40;
    narrow.distribution.horizon = 2.0;
    narrow.distribution.tail = 0.5;
    narrow.distribution.frequency_max_hz = Some(20.0);
    narrow.sensitivity.ts_min = 5e-4;
    narrow.sensitivity.ts_max = 1e-3;
    let nominal = Probe {
        horizon: 2.5,
        ..step()
    };
    let free = gain_k(0.5);
    let full = Full {
        design,
        vs: narrow.clone(),
        nominal: nominal.clone(),
    };
    let problem = Problem {
        factory: &Factory(design),
        full: &full,
        free: &free,
        verify: &narrow,
        nominal: nominal.clone(),
        voltage_limit: None,
    };
    let mut b = budget(30);
    b.attack_every = 3;
    let out = tune(&problem, &b, &Silent).unwrap();
    assert_eq!(out.ending, Ending::NotFalsified, "the 20-Hz class is met");
    let k = out.best[0];
    assert!(k > 1.2, "k = {k}: the 200-Hz mode must exceed γ there");
    let v = out.final_verify.verdict.as_ref().unwrap();
    assert!(v.class.contains("this band only"), "{}", v.class);
    let wide = VerifySettings {
        distribution: rled_verify::Distribution {
            frequency_max_hz: None,
            ..narrow.distribution.clone()
        },
        ..narrow.clone()
    };
    let full_wide = Full {
        design,
        vs: wide,
        nominal,
    };
    let r = full_wide.verify(&out.best, narrow.seed, &Silent).unwrap();
    let v = r.verdict.as_ref().unwrap();
    assert_eq!(
        v.status,
        Status::Falsified,
        "k = {k}: the default class must find the 200-Hz mode ({})",
        v.class
    );
    assert!(!v.class.contains("this band only"), "{}", v.class);
}

/// A [`FullVerify`] that records the seed of every verification it runs.
struct Recording<'a> {
    inner: &'a Verify,
    seeds: std::sync::Mutex<Vec<u64>>,
}

impl FullVerify for Recording<'_> {
    fn verify(
        &self,
        x: &[f64],
        seed: u64,
        progress: &dyn Progress,
    ) -> Result<DesignReport, SynthError> {
        self.seeds.lock().unwrap().push(seed);
        self.inner.verify(x, seed, progress)
    }
}

/// The design's verdict comes from samples the tuner never saw: every certification draws
/// from its own seed, none of its samples is one the pool, an attack or a selection verify
/// drew, and the reported verdict is what a verification on that seed gives again.
#[test]
fn certification_draws_no_sample_the_tuner_scored_attacked_or_selected_with() {
    use rled_verify::families::draw;
    let gamma = 0.5;
    let free = gain_k(0.2);
    let vs = settings();
    let inner = Verify {
        gamma,
        vs: vs.clone(),
        nominal: step(),
    };
    let full = Recording {
        inner: &inner,
        seeds: Default::default(),
    };
    let problem = Problem {
        factory: &Feedback { gamma },
        full: &full,
        free: &free,
        verify: &vs,
        nominal: step(),
        voltage_limit: None,
    };
    let mut b = budget(40);
    b.attack_every = 2;
    b.pool_samples = 4;
    b.max_pool = 16;
    let out = tune(&problem, &b, &Silent).unwrap();
    assert_eq!(out.ending, Ending::NotFalsified);
    let seeds = full.seeds.lock().unwrap().clone();
    let certs: Vec<u64> = out.certifications.iter().map(|c| c.seed).collect();
    assert!(!certs.is_empty());
    // The verifications in order: selections on verify.seed, certifications on theirs.
    assert_eq!(
        seeds.iter().filter(|&&s| s == vs.seed).count(),
        out.selection.verifies
    );
    let others: Vec<u64> = seeds.iter().copied().filter(|&s| s != vs.seed).collect();
    assert_eq!(others, certs);
    for (c, seed) in certs.iter().enumerate() {
        assert_eq!(*seed, b.certification_seed(c as u64));
    }
    // The samples themselves: none a certification runs is one the search drew.
    let (channels, ts) = (1, 0.02);
    let seen_n = vs.samples.max(b.attack_samples).max(b.pool_samples);
    let seen: Vec<_> = (0..seen_n)
        .map(|i| draw(&vs.distribution, vs.seed, i, channels, ts).disturbance)
        .collect();
    for &seed in &certs {
        for i in 0..vs.samples {
            let d = draw(&vs.distribution, seed, i, channels, ts).disturbance;
            assert!(
                seen.iter().all(|s| *s != d),
                "certification seed {seed}, sample {i} is one the tuner drew"
            );
        }
    }
    // The verdict replays on the last certification's seed.
    let again = inner
        .verify(&out.best, *certs.last().unwrap(), &Silent)
        .unwrap();
    assert_eq!(again, out.final_verify);
    // A certification stream that reaches verify.seed is refused (three seeds below it:
    // the third certification would reuse the selection's samples).
    let mut clash = b.clone();
    clash.certify_seed = 100;
    let clash_vs = VerifySettings {
        seed: 103,
        ..vs.clone()
    };
    let e = tune(
        &Problem {
            verify: &clash_vs,
            ..problem
        },
        &clash,
        &Silent,
    )
    .unwrap_err();
    assert!(e.to_string().contains("tune.certify_seed"), "{e}");
    assert!(e.to_string().contains("include verify.seed = 103"), "{e}");
}

/// A design that passes selection but fails certification goes on tuning. The pool sees
/// only the scenario's w, here a 20-Hz sinusoid that the first-order loop (pole at 1 + k
/// rad/s) attenuates whatever k, and the attacks and the selection verify see a single
/// Monte-Carlo sample of the scenario's seed and no search; so the starting design
/// (L2 gain 0.84 > γ = 0.5, the violations below about 0.3 Hz) passes them when those
/// samples carry no low-frequency energy. The certification's fresh sample does (the
/// seeds below are chosen so: the test checks that it happened), its witness joins the
/// pool, and the tuning goes on until a certification passes.
#[test]
fn a_design_that_fails_certification_goes_on_tuning() {
    let gamma = 0.5;
    let free = gain_k(0.2);
    let mut vs = settings();
    vs.samples = 1;
    vs.search.enabled = false;
    vs.seed = 3;
    let nominal = Probe {
        source: "20-Hz sinusoid".into(),
        deviation: Default::default(),
        disturbance: DisturbanceSpec::Sinusoid {
            amplitude: vec![1.0],
            frequency_hz: vec![20.0],
            phase: vec![0.0],
        },
        payload: 0.0,
        horizon: 20.0,
    };
    let full = Verify {
        gamma,
        vs: vs.clone(),
        nominal: nominal.clone(),
    };
    let problem = Problem {
        factory: &Feedback { gamma },
        full: &full,
        free: &free,
        verify: &vs,
        nominal,
        voltage_limit: None,
    };
    let mut b = budget(30);
    b.attack_every = 1;
    b.attack_samples = 1;
    // Seed 104's one sample violates the starting design; 100-103 do not.
    b.certify_seed = 104;
    let out = tune(&problem, &b, &Silent).unwrap();
    let failed = out
        .certifications
        .iter()
        .position(|c| c.status == Status::Falsified)
        .expect("the construction needs a certification that falsifies");
    let round = out.certifications[failed].round.expect("within the rounds");
    // The tuning went on after it, with the witness in the pool.
    let r = &out.rounds[round - 1];
    assert_eq!(r.check, "certification");
    assert!(
        r.witnesses.iter().any(|w| w.starts_with("certification:")),
        "{:?}",
        r.witnesses
    );
    assert!(
        out.rounds.len() > round,
        "tuning stopped at the failed certification"
    );
    assert!(out.certifications.len() > failed + 1);
    assert_eq!(out.ending, Ending::NotFalsified);
    let last = out.certifications.last().unwrap();
    assert_eq!(last.status, Status::NotFalsified);
    assert_eq!(
        last.seed,
        b.certification_seed(out.certifications.len() as u64 - 1)
    );
    assert_eq!(
        out.final_verify.verdict.as_ref().map(|v| v.status),
        Some(Status::NotFalsified)
    );
}
