//! Sampling `‖Δf‖` and `‖İ_d‖` over the declared domain.
//!
//! Sample `i` is drawn from its own ChaCha8 generator, seeded with `seed` and set to stream
//! `i`, so a sample set is the same for any number of threads. Each sample draws:
//!
//! * `t` uniform in `[time_start, time_start + period)` (one period of the reference);
//! * the payload `m` uniform in `[0, payload_max]`, true parameters `a(m)` (affine in `m`);
//! * `ē = [e; ė]` with `‖ē‖ = s` uniform in `[0, r]` and a uniform direction on the sphere;
//! * `η` with `‖η‖` uniform in `[0, r_η]`, uniform direction;
//! * `w` with `‖w‖` uniform in `[0, w_max]`, uniform direction;
//! * RAL's estimate `â`: each component at `a_min` with probability 1/8, at `a_max` with
//!   1/8 (so the projection is exercised), otherwise uniform in between.
//!
//! **Acceleration.** At `θ = θd + e`, `θ̇ = θ̇d + ė`, each law gives its `I_d`; the plant's
//! current is `I = I_d + η`, and `θ̈` is the *true-parameter forward dynamics*
//! `θ̈ = M(a(m))⁻¹ (K_N I − C θ̇ − D − G − w)` — what §5's "inverse dynamics of (1)" amounts
//! to. Then `Δf = Φ(θ, θ̇, θ̈, θ̇)(a(m) − a_n)` `= (M − M_n)θ̈ + (C − C_n)θ̇ + (D − D_n) +
//! (G − G_n)` (Property 3) and `İ_d` is the exact derivative of
//! [`rled_synth::rate::desired_current_rate`]. Because `I_d` contains `ρΔf` and the
//! acceleration depends on `I_d`, the samples depend on the gains the law is given (the
//! scenario's `ζ`, `ξ`, `λmax`, `γ`); the report records them.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use rled_synth::rate::desired_current_rate;
use rled_synth::{
    Arm, ControllerKind, LawState, Measurement, Motors, Params, Trajectory, Vector, VoltageLaw,
};

/// The model the constants are computed for: the arm, its motors, the reference over one
/// period and the payload range (`a(m)` affine between `a(0)` and `a(payload_max)`).
#[derive(Debug, Clone)]
pub struct Model<A, T, const N: usize, const P: usize> {
    /// The arm structure.
    pub arm: A,
    /// The motors (known exactly, Assumption 4).
    pub motors: Motors<N>,
    /// The reference trajectory.
    pub trajectory: T,
    /// Its period, s.
    pub period: f64,
    /// `a(0)`.
    pub params_empty: Params<P>,
    /// `a(payload_max)`.
    pub params_loaded: Params<P>,
    /// Largest payload, kg.
    pub payload_max: f64,
}

/// Everything the sampled quantities depend on: the model and the sampled region.
#[derive(Debug, Clone)]
pub struct Domain<A, T, const N: usize, const P: usize> {
    /// The arm, motors, reference and payload range.
    pub model: Model<A, T, N, P>,
    /// Start of the time window, s.
    pub time_start: f64,
    /// `r`.
    pub error_radius: f64,
    /// `r_η`.
    pub eta_radius: f64,
    /// `w̄`, N·m.
    pub w_max: f64,
}

/// The norms at one sample, for each law in [`ControllerKind::ALL`] order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// `s = ‖ē‖`.
    pub s: f64,
    /// `‖η‖`.
    pub eta: f64,
    /// `‖Δf‖` per law (RAL: not defined — NaN; its model error is `ã`).
    pub df: [f64; 3],
    /// `‖İ_d‖` per law.
    pub id: [f64; 3],
}

/// A point uniformly on the unit sphere in `R^k`, written into `out`.
fn direction(rng: &mut ChaCha8Rng, out: &mut [f64]) {
    loop {
        let mut n2 = 0.0;
        for x in out.iter_mut() {
            // Box–Muller (rand 0.10 has no normal distribution without rand_distr).
            let u1: f64 = 1.0 - rng.random::<f64>();
            let u2: f64 = rng.random();
            *x = (-2.0 * libm::log(u1)).sqrt() * libm::cos(std::f64::consts::TAU * u2);
            n2 += *x * *x;
        }
        if n2 > 1e-300 {
            let n = n2.sqrt();
            out.iter_mut().for_each(|x| *x /= n);
            return;
        }
    }
}

/// Draw sample `i` of the set seeded by `seed`.
pub fn draw<A: Arm<N, P>, T: Trajectory<N>, const N: usize, const P: usize>(
    dom: &Domain<A, T, N, P>,
    laws: &[VoltageLaw<A, N, P>; 3],
    seed: u64,
    i: usize,
) -> Sample {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(i as u64);
    let t = dom.time_start + dom.model.period * rng.random::<f64>();
    let m = dom.model.payload_max * rng.random_range(0.0..=1.0);
    let a_true = dom.model.params_empty
        + (dom.model.params_loaded - dom.model.params_empty) * (m / dom.model.payload_max);
    let s = dom.error_radius * rng.random_range(0.0..=1.0);
    let mut d = vec![0.0; 2 * N];
    direction(&mut rng, &mut d);
    let e = Vector::<N>::from_fn(|j, _| s * d[j]);
    let ed = Vector::<N>::from_fn(|j, _| s * d[N + j]);
    let mut dn = vec![0.0; N];
    direction(&mut rng, &mut dn);
    let eta_n = dom.eta_radius * rng.random_range(0.0..=1.0);
    let eta = Vector::<N>::from_fn(|j, _| eta_n * dn[j]);
    direction(&mut rng, &mut dn);
    let w_n = dom.w_max * rng.random_range(0.0..=1.0);
    let w = Vector::<N>::from_fn(|j, _| w_n * dn[j]);
    let (lo, hi) = laws[2].param_box();
    let a_hat = Params::<P>::from_fn(|k, _| {
        let u: f64 = rng.random();
        if u < 0.125 {
            lo[k]
        } else if u < 0.25 {
            hi[k]
        } else {
            lo[k] + (hi[k] - lo[k]) * rng.random_range(0.0..=1.0)
        }
    });

    let r = dom.model.trajectory.reference(t);
    let q = r.q + e;
    let qd = r.qd + ed;
    let mut out = Sample {
        s: (e.norm_squared() + ed.norm_squared()).sqrt(),
        eta: eta.norm(),
        df: [f64::NAN; 3],
        id: [f64::NAN; 3],
    };
    for (k, law) in laws.iter().enumerate() {
        let state = match law.kind() {
            ControllerKind::Ral => LawState { a_hat },
            _ => law.initial_state(),
        };
        let mut meas = Measurement {
            q,
            qd,
            current: Vector::<N>::zeros(),
        };
        let i_d = law.step(t, &meas, &r, &state).i_d;
        meas.current = i_d + eta;
        let tau = dom.model.motors.torque(&meas.current) - w;
        let Some(qdd) = dom.model.arm.forward_dynamics(&a_true, &q, &qd, &tau) else {
            continue; // M not positive-definite: recorded as NaN, counted by the caller.
        };
        if law.kind() != ControllerKind::Ral {
            let delta = a_true - law.nominal();
            out.df[k] = (dom.model.arm.regressor(&q, &qd, &qdd, &qd) * delta).norm();
        }
        out.id[k] = desired_current_rate(law, t, &meas, &r, &state, &qdd)
            .i_d_rate
            .norm();
    }
    out
}

/// Draw samples `0 … n−1` in parallel (the result does not depend on the thread count).
pub fn draw_all<A: Arm<N, P>, T: Trajectory<N>, const N: usize, const P: usize>(
    dom: &Domain<A, T, N, P>,
    laws: &[VoltageLaw<A, N, P>; 3],
    seed: u64,
    n: usize,
) -> Vec<Sample> {
    (0..n)
        .into_par_iter()
        .with_min_len(256)
        .map(|i| draw(dom, laws, seed, i))
        .collect()
}
