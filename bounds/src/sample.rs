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
//!   1/8 (so the projection is exercised), otherwise uniform in between;
//! * with a real plant that varies ([`RealPlant`]): the motor constants' deviations and
//!   the Coulomb level, as `rled verify` draws them.
//!
//! The plant runs with the real motors and friction; `Δf` then also holds what the laws'
//! model misses besides the parameters: `τ_c − (K_N − K_N,n) I`. Deviations of `R`, `L` and
//! `K_e` change the acceleration only through the current: the electrical subsystem is
//! outside the proof's Assumption 4, and no constant here bounds their effect.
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
    Arm, ControllerKind, Coulomb, LawState, Measurement, Motors, Params, Trajectory, Vector,
    VoltageLaw,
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
    /// The real plant, where it departs from what the laws are given.
    pub real: RealPlant<N>,
}

/// The plant as it is (`[plant]`, `[verify.distribution]`'s tolerances): its motors,
/// their relative tolerances `[R, L, K_e, K_N]` and the largest Coulomb friction the laws
/// do not model (with its transition velocity).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealPlant<const N: usize> {
    /// The real motors (the laws' when `[plant.motors]` is absent).
    pub motors: Motors<N>,
    /// Relative tolerances of `[R, L, K_e, K_N]`, each drawn per sample in `±tolerance`.
    pub tolerance: [f64; 4],
    /// Largest Coulomb level per joint, N·m (zero: none); drawn per sample in `[0, max]`.
    pub coulomb_max: Vector<N>,
    /// The smooth sign's transition velocity, rad/s.
    pub coulomb_velocity: f64,
}

impl<const N: usize> RealPlant<N> {
    /// The plant the laws are given: `motors`, no tolerance, no friction.
    pub fn nominal(motors: Motors<N>) -> Self {
        RealPlant {
            motors,
            tolerance: [0.0; 4],
            coulomb_max: Vector::<N>::zeros(),
            coulomb_velocity: 1.0,
        }
    }

    /// Whether anything is drawn per sample.
    pub fn varies(&self) -> bool {
        self.tolerance != [0.0; 4] || self.coulomb_max != Vector::<N>::zeros()
    }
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

    // The real plant, drawn last (a domain without it draws what it always did).
    let real = &dom.model.real;
    let mut motors = real.motors;
    let mut friction = None;
    if real.varies() {
        let mut delta = [0.0; 4];
        for (k, &tol) in real.tolerance.iter().enumerate() {
            if tol > 0.0 {
                delta[k] = tol * (2.0 * rng.random::<f64>() - 1.0);
            }
        }
        motors = Motors {
            resistance: motors.resistance * (1.0 + delta[0]),
            inductance: motors.inductance * (1.0 + delta[1]),
            back_emf: motors.back_emf * (1.0 + delta[2]),
            torque_constant: motors.torque_constant * (1.0 + delta[3]),
        };
        if real.coulomb_max != Vector::<N>::zeros() {
            let u: f64 = rng.random();
            friction = Some(Coulomb {
                level: real.coulomb_max * u,
                velocity: real.coulomb_velocity,
            });
        }
    }
    let r = dom.model.trajectory.reference(t);
    let q = r.q + e;
    let qd = r.qd + ed;
    // What the laws' model misses besides `Φ (a − a_n)`: the friction and the torque
    // constant's error, `τ_c − (K_N − K_N,n) I`.
    let unmodelled = |current: &Vector<N>| -> Option<Vector<N>> {
        let dk = motors.torque_constant - dom.model.motors.torque_constant;
        let tc = friction.map(|c| c.torque(&qd));
        (dk != Vector::<N>::zeros() || tc.is_some())
            .then(|| tc.unwrap_or_else(Vector::<N>::zeros) - dk.component_mul(current))
    };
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
        let mut tau = motors.torque(&meas.current) - w;
        if let Some(c) = &friction {
            tau -= c.torque(&qd);
        }
        let Some(qdd) = dom.model.arm.forward_dynamics(&a_true, &q, &qd, &tau) else {
            continue; // M not positive-definite: recorded as NaN, counted by the caller.
        };
        if law.kind() != ControllerKind::Ral {
            let delta = a_true - law.nominal();
            let mut df = dom.model.arm.regressor(&q, &qd, &qdd, &qd) * delta;
            if let Some(extra) = unmodelled(&meas.current) {
                df += extra;
            }
            out.df[k] = df.norm();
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

#[cfg(test)]
mod tests {
    use super::*;
    use rled_synth::{TwoLinkHorizontal, paper};

    /// Laws that know the parameters exactly (`a(m) = a_n` for every payload), so that the
    /// only model error is the real plant's.
    fn exact(
        real: RealPlant<2>,
    ) -> (
        Domain<TwoLinkHorizontal, rled_synth::Sinusoid<2>, 2, 5>,
        [VoltageLaw<TwoLinkHorizontal, 2, 5>; 3],
    ) {
        let a = paper::params_at_payload(paper::PAYLOAD_MAX);
        let traj = paper::trajectory();
        let dom = Domain {
            model: Model {
                arm: TwoLinkHorizontal,
                motors: paper::motors(),
                trajectory: traj,
                period: traj.period().unwrap(),
                params_empty: a,
                params_loaded: a,
                payload_max: paper::PAYLOAD_MAX,
                real,
            },
            time_start: 0.0,
            error_radius: 1.0,
            eta_radius: 1.0,
            w_max: 1.0,
        };
        let laws = ControllerKind::ALL.map(|k| {
            VoltageLaw::new(k, TwoLinkHorizontal, paper::motors(), a, paper::gains()).unwrap()
        });
        (dom, laws)
    }

    /// Exact parameters and motors: `Δf = 0`. Unmodelled Coulomb friction alone:
    /// `0 < ‖Δf‖ ≤ ‖coulomb_max‖`, since `Δf = τ_c` and `|τ_c,j| ≤ c_j`. A torque constant
    /// off nominal adds `(K_N − K_N,n) I`, which can exceed the friction's bound.
    #[test]
    fn delta_f_is_what_the_laws_do_not_model() {
        let (dom, laws) = exact(RealPlant::nominal(paper::motors()));
        for i in 0..200 {
            assert_eq!(draw(&dom, &laws, 3, i).df[1], 0.0);
        }
        let c = Vector::<2>::new(0.05, 0.02);
        let mut real = RealPlant {
            coulomb_max: c,
            coulomb_velocity: 0.01,
            ..RealPlant::nominal(paper::motors())
        };
        let (dom, laws) = exact(real);
        let df: Vec<f64> = (0..200).map(|i| draw(&dom, &laws, 3, i).df[1]).collect();
        assert!(df.iter().all(|&d| d <= c.norm() * (1.0 + 1e-12)), "{df:?}");
        assert!(df.iter().filter(|&&d| d > 0.0).count() > 190);
        real.tolerance = [0.0, 0.0, 0.0, 0.2];
        let (dom, laws) = exact(real);
        let max = (0..200)
            .map(|i| draw(&dom, &laws, 3, i).df[1])
            .fold(0.0, f64::max);
        assert!(
            max > c.norm(),
            "a 20 % torque-constant error must show: {max}"
        );
    }
}
