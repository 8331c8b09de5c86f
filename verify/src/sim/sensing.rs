//! What the controller reads and what reaches the motors (`[simulation.measurement]`,
//! docs/reference.md). The sensors: encoders (`q · round(θ / q)`), the joint velocity
//! exact or a filtered backward difference of the encoder readings, the currents with
//! white noise and a resolution. The amplifiers: an optional symmetric voltage limit and a
//! computation delay of a whole number of RK4 steps (the voltage computed at `t_k` acts
//! from `t_k + S`; the one before it until then; the first one from `t_0`).

use super::Plant;
use super::plant::{X, XL};
use crate::cmaes::normal_pair;
use crate::families::rng_for;
use crate::settings::{SimSettings, VelocityMeasurement};
use rand_chacha::ChaCha8Rng;
use rled_synth::Vector;
use rled_synth::lanes::{LVec, Lane, LaneMask};

/// The key domain of the current sensors' noise stream (the Monte-Carlo samples use 0,
/// the search 1).
const NOISE_DOMAIN: u64 = 2;

/// The controller's view of the plant at a sampling instant.
pub(super) struct Measured<T, const N: usize> {
    /// Joint angles, rad.
    pub(super) q: LVec<T, N>,
    /// Joint velocities, rad/s.
    pub(super) qd: LVec<T, N>,
    /// Armature currents, A.
    pub(super) i: LVec<T, N>,
}

/// `x` rounded to a multiple of `step` per joint (`step_j = 0`: exact).
#[inline(always)]
fn quantise<T: Lane, const N: usize>(x: &LVec<T, N>, step: &[f64; N]) -> LVec<T, N> {
    let mut out = *x;
    for j in 0..N {
        if step[j] > 0.0 {
            out[j] = (x[j] / step[j]).per_lane(f64::round) * step[j];
        }
    }
    out
}

/// The current sensors' noise: a standard deviation per joint and a generator per lane.
struct Noise<const N: usize> {
    sigma: Vector<N>,
    rngs: Vec<ChaCha8Rng>,
}

/// The sensors of a batch, with the estimator's state per lane.
pub(super) struct Sensing<T, const N: usize> {
    ts: f64,
    /// The first-order low-pass gain of the velocity estimate (`None`: exact velocity).
    filter_gain: Option<f64>,
    /// The velocity estimate and the encoder reading it differences against.
    qd_est: LVec<T, N>,
    prev_q: LVec<T, N>,
    /// Encoder quantum per joint, rad (0: exact); `None`: every joint exact.
    q_step: Option<[f64; N]>,
    /// Current-sensor resolution per joint, A (0: exact); `None`: every sensor exact.
    i_step: Option<[f64; N]>,
    noise: Option<Noise<N>>,
}

impl<T: Lane, const N: usize> Sensing<T, N> {
    /// The sensors of a run that starts at `x0` (the estimate starts at the true
    /// velocity), lane `l`'s noise from `plants[l].noise_seed`.
    pub(super) fn new<A, const P: usize>(
        settings: &SimSettings,
        x0: &X<N>,
        plants: &[&Plant<A, N, P>],
    ) -> Self {
        let m = &settings.measurement;
        let ts = settings.ts;
        let filter_gain = match m.velocity {
            VelocityMeasurement::Exact => None,
            VelocityMeasurement::BackwardDifference { cutoff_hz } => {
                Some(1.0 - libm::exp(-2.0 * std::f64::consts::PI * cutoff_hz * ts))
            }
        };
        let q_step = m.encoder_counts.as_ref().map(|_| m.position_quanta::<N>());
        let i_step = m
            .current_resolution
            .as_ref()
            .map(|r| std::array::from_fn(|j| r[j]));
        let noise = m
            .current_noise
            .as_ref()
            .filter(|s| s.iter().any(|&s| s > 0.0))
            .map(|s| Noise {
                sigma: Vector::<N>::from_column_slice(s),
                rngs: plants
                    .iter()
                    .map(|p| rng_for(p.noise_seed, NOISE_DOMAIN, 0))
                    .collect(),
            });
        let mut s = Sensing {
            ts,
            filter_gain,
            qd_est: LVec::splat(&x0.qd),
            prev_q: LVec::splat(&x0.q),
            q_step,
            i_step,
            noise,
        };
        s.prev_q = s.encoders(&s.prev_q);
        s
    }

    #[inline(always)]
    fn encoders(&self, q: &LVec<T, N>) -> LVec<T, N> {
        match &self.q_step {
            Some(step) => quantise(q, step),
            None => *q,
        }
    }

    /// What the controller reads in state `x` (a fresh noise value per lane and joint).
    #[inline(always)]
    pub(super) fn measure(&mut self, x: &XL<T, N>) -> Measured<T, N> {
        let mut i = x.i;
        if let Some(noise) = self.noise.as_mut() {
            for (l, rng) in noise.rngs.iter_mut().enumerate() {
                let mut il = i.lane(l);
                for j in (0..N).step_by(2) {
                    let (a, b) = normal_pair(rng);
                    il[j] += noise.sigma[j] * a;
                    if j + 1 < N {
                        il[j + 1] += noise.sigma[j + 1] * b;
                    }
                }
                i.set_lane(l, &il);
            }
        }
        if let Some(step) = &self.i_step {
            i = quantise(&i, step);
        }
        Measured {
            q: self.encoders(&x.q),
            qd: self.qd_est,
            i,
        }
    }

    /// At the end of a period in state `x`: the estimator's update, for the lanes `alive`.
    #[inline(always)]
    pub(super) fn advance(&mut self, alive: T::Mask, x: &XL<T, N>) {
        let q = self.encoders(&x.q);
        self.qd_est = match self.filter_gain {
            None => LVec::select(alive, &x.qd, &self.qd_est),
            Some(a) => {
                let mut est = self.qd_est;
                for j in 0..N {
                    let raw = (q[j] - self.prev_q[j]) / self.ts;
                    est[j] = self.qd_est[j] + (raw - self.qd_est[j]) * a;
                }
                LVec::select(alive, &est, &self.qd_est)
            }
        };
        self.prev_q = LVec::select(alive, &q, &self.prev_q);
    }
}

/// The amplifiers of a batch: the voltage limit and the computation delay.
pub(super) struct Amplifiers<T, const N: usize> {
    /// `|v_j| ≤ limit_j`, V.
    v_limit: Option<Vector<N>>,
    /// The delay in RK4 steps.
    delay_steps: usize,
    /// The voltage that acts until `t_k + S`: the one computed at `t_{k−1}` (at `k = 0`
    /// the first one).
    held: Option<LVec<T, N>>,
    /// The one computed at `t_k`, limited.
    current: LVec<T, N>,
}

impl<T: Lane, const N: usize> Amplifiers<T, N> {
    pub(super) fn new(settings: &SimSettings) -> Self {
        let m = &settings.measurement;
        Amplifiers {
            v_limit: m
                .voltage_limit
                .as_ref()
                .map(|l| Vector::<N>::from_column_slice(l)),
            delay_steps: m.delay_steps(settings.ts, settings.substeps),
            held: None,
            current: LVec::zeros(),
        }
    }

    /// The law's voltage `v` at `t_k`, limited; the lanes where it is finite.
    #[inline(always)]
    pub(super) fn command(&mut self, v: &LVec<T, N>) -> (LVec<T, N>, T::Mask) {
        let mut out = *v;
        let mut finite = T::Mask::splat(true);
        for j in 0..N {
            if let Some(lim) = &self.v_limit {
                out[j] = out[j].clamp(-lim[j], lim[j]);
            }
            finite = finite & out[j].is_finite();
        }
        if self.held.is_none() {
            self.held = Some(out);
        }
        self.current = out;
        (out, finite)
    }

    /// The voltage during RK4 step `j` of the period.
    #[inline(always)]
    pub(super) fn during(&self, j: usize) -> &LVec<T, N> {
        match &self.held {
            Some(h) if j < self.delay_steps => h,
            _ => &self.current,
        }
    }

    /// At the end of the period: the voltage computed at `t_k` is the one held next.
    #[inline(always)]
    pub(super) fn advance(&mut self) {
        if self.delay_steps > 0 {
            self.held = Some(self.current);
        }
    }
}
