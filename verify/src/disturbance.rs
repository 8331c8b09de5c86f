//! Torque disturbances `w(t)` (N·m per joint), entering the arm as
//! `M θ̈ + C θ̇ + D + G + w = K_N I`. The simulator evaluates `w` inside the RK4 stages.

use rled_synth::Vector;
use rled_synth::error::{SynthError, finite, length, non_negative};
use rled_synth::lanes::{
    Lane, LaneMask, Lanes, Level, SIN_COS_REDUCED_MAX, sin_cos, sin_cos_reduced, vectorize_at,
};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// How many sines (terms, or grid points of a chirp) one pass evaluates side by side.
/// Lane `l` of a [`Lanes`] computation is bit for bit the `f64` computation of lane `l`,
/// so the values do not depend on this grouping: it only lets the compiler use SIMD
/// registers for the project's own [`sin_cos`], the routine every disturbance uses.
const GROUP: usize = 8;

/// `a_k sin(θ_k + j·δ_k)` for `j = 0 … n−1` and every term `k`, given to `add(j, k, ·)`
/// term by term in index order for each `j`: `(sin, cos)` of `θ_k` and `δ_k` by [`sin_cos`], then the angle-addition
/// recurrence (≤ 2·substeps points, re-anchored at every call), up to [`GROUP`] terms at once
/// (fewer terms: a narrower lane type, so that one sinusoid costs one scalar `sin_cos`).
/// `terms(k)` gives `(a_k, θ_k, δ_k)`.
#[inline(always)]
fn sines_on_grid(
    count: usize,
    terms: impl Fn(usize) -> (f64, f64, f64),
    n: usize,
    mut add: impl FnMut(usize, usize, f64),
) {
    let mut start = 0;
    while start < count {
        let m = (count - start).min(GROUP);
        match m {
            1 => sines_group::<f64>(start, 1, &terms, n, &mut add),
            2 => sines_group::<Lanes<2>>(start, 2, &terms, n, &mut add),
            3 | 4 => sines_group::<Lanes<4>>(start, m, &terms, n, &mut add),
            _ => sines_group::<Lanes<GROUP>>(start, m, &terms, n, &mut add),
        }
        start += m;
    }
}

/// Terms `start … start + m − 1` of [`sines_on_grid`] in the lanes of one `T`, handed on
/// in term order.
#[inline(always)]
fn sines_group<T: Lane>(
    start: usize,
    m: usize,
    terms: &impl Fn(usize) -> (f64, f64, f64),
    n: usize,
    add: &mut impl FnMut(usize, usize, f64),
) {
    sine_lanes::<T>(start, m, terms, n, |j, v| {
        for l in 0..m {
            add(j, start + l, v.lane(l));
        }
    });
}

/// `each(j, a_k sin(θ_k + j·δ_k))` for `j = 0 … n−1`, terms `start … start + m − 1` in
/// the lanes of one `T` (lanes past `m`: zero terms): `(sin, cos)` of `θ_k` and `δ_k` by
/// [`sin_cos`], then the angle-addition recurrence, `a_k · sin` of every term in one
/// product (the same bits as term by term).
#[inline(always)]
fn sine_lanes<T: Lane>(
    start: usize,
    m: usize,
    terms: &impl Fn(usize) -> (f64, f64, f64),
    n: usize,
    mut each: impl FnMut(usize, T),
) {
    let (mut a, mut th, mut de) = (T::splat(0.0), T::splat(0.0), T::splat(0.0));
    for l in 0..m {
        let (al, tl, dl) = terms(start + l);
        a.set_lane(l, al);
        th.set_lane(l, tl);
        de.set_lane(l, dl);
    }
    let (mut s, mut c) = anchor(th);
    let (sd, cd) = anchor(de);
    for j in 0..n {
        each(j, s * a);
        let s1 = s * cd + c * sd;
        c = c * cd - s * sd;
        s = s1;
    }
}

/// [`sin_cos`] of a recurrence's anchors: one range test for all lanes, then the kernel
/// alone (the same bits), so that the fallback's per-lane branches, which make the
/// compiler split the recurrence's lanes, stay out of the grid.
#[inline(always)]
fn anchor<T: Lane>(x: T) -> (T, T) {
    if x.abs().le(T::splat(SIN_COS_REDUCED_MAX)).all() {
        sin_cos_reduced(x)
    } else {
        anchor_beyond(x)
    }
}

/// [`anchor`] with a lane beyond the reduced range (a time past `8·10⁵ / ω`, or a
/// non-finite one).
#[cold]
#[inline(never)]
fn anchor_beyond<T: Lane>(x: T) -> (T, T) {
    sin_cos(x)
}

/// The lanes of one chunk of a sum of sines ([`Rotations::sum`]).
const CHUNK: usize = 8;

/// `(sin jδ_k, cos jδ_k)` for the points `j = 0 … n−1` of one sum of sines' grid, its
/// terms in chunks of `T::WIDTH` lanes (lanes past the last term: `δ = 0`): chunk `c`'s
/// point `j` at `c·n + j`. It depends on the step alone, so a [`GridPlan`] computes it
/// once and every period's grid is independent products instead of a chain of rotations.
#[derive(Debug, Clone)]
struct Rotations<T> {
    count: usize,
    n: usize,
    /// Each chunk's steps `δ_k`.
    deltas: Vec<T>,
    /// The table; empty when it would exceed [`TABLE_BYTES`].
    sc: Vec<(T, T)>,
    /// Scratch: each chunk's `(a sin θ, a cos θ)` at the current start time.
    anchors: Vec<(T, T)>,
}

/// The most bytes one [`Rotations`] table holds; a larger one (thousands of terms on a grid
/// of many substeps) is not stored and each entry is computed where it is read, the same
/// bits, so that no input makes the plan allocate without bound.
const TABLE_BYTES: usize = 16 << 20;

impl<T: Lane> Rotations<T> {
    fn new(count: usize, delta: impl Fn(usize) -> f64, n: usize) -> Self {
        Self::with_limit(count, delta, n, TABLE_BYTES)
    }

    /// [`Rotations::new`] storing the table only if it takes at most `limit` bytes.
    fn with_limit(count: usize, delta: impl Fn(usize) -> f64, n: usize, limit: usize) -> Self {
        let chunks = count.div_ceil(T::WIDTH);
        let deltas: Vec<T> = (0..chunks)
            .map(|c| {
                let mut de = T::splat(0.0);
                for l in 0..(count - c * T::WIDTH).min(T::WIDTH) {
                    de.set_lane(l, delta(c * T::WIDTH + l));
                }
                de
            })
            .collect();
        let bytes = (chunks * n).saturating_mul(std::mem::size_of::<(T, T)>());
        let sc = if bytes <= limit {
            let mut sc = Vec::with_capacity(chunks * n);
            for de in &deltas {
                sc.extend((0..n).map(|j| sin_cos(*de * j as f64)));
            }
            sc
        } else {
            Vec::new()
        };
        Rotations {
            count,
            n,
            deltas,
            sc,
            anchors: Vec::with_capacity(chunks),
        }
    }

    /// `Σ_k a_k sin(θ_k + j·δ_k)` for every point `j`, given to `set(j, ·)`; `terms(k)`
    /// gives `(a_k, θ_k)`. Term `k` at point `j` is `(a_k sin θ_k)·cos jδ_k + (a_k cos
    /// θ_k)·sin jδ_k`, with `(sin, cos) θ_k` by [`sin_cos`]; the sum is *defined* by this
    /// order: term `k` goes to lane `k mod 8` of chunk `k div 8`; the chunks are added
    /// lane by lane, in order, onto `+0`; then the 8 lanes are added by halving (lane `l`
    /// plus lane `l + 4`, then `l + 2`, then `l + 1`). Fewer than 5 terms run in 4, 2 or 1
    /// lanes ([`SineTable`]): the lanes past the last term hold `±0` and `x + (±0) = x`
    /// for every partial sum (none is `−0`, having started at `+0`), so the value is the
    /// same bits. It depends on the terms alone, never on the SIMD level.
    #[inline(always)]
    fn sum(&mut self, terms: impl Fn(usize) -> (f64, f64), set: impl FnMut(usize, f64)) {
        let n = self.n;
        // Each chunk's `(a sin θ, a cos θ)`, then each point's sum over the chunks.
        self.anchors.clear();
        let mut start = 0;
        while start < self.count {
            let (mut a, mut th) = (T::splat(0.0), T::splat(0.0));
            for l in 0..(self.count - start).min(T::WIDTH) {
                let (al, tl) = terms(start + l);
                a.set_lane(l, al);
                th.set_lane(l, tl);
            }
            let (s0, c0) = anchor(th);
            self.anchors.push((s0 * a, c0 * a));
            start += T::WIDTH;
        }
        if self.sc.is_empty() {
            let deltas = &self.deltas;
            Self::products(&self.anchors, n, |c, j| sin_cos(deltas[c] * j as f64), set);
        } else {
            let sc = &self.sc;
            Self::products(&self.anchors, n, |c, j| sc[c * n + j], set);
        }
    }

    /// Each point's `Σ_c (a sin θ)_c · cos jδ_c + (a cos θ)_c · sin jδ_c`, in chunk order
    /// onto `+0`, then halved; `entry(c, j)` is chunk `c`'s `(sin jδ, cos jδ)`.
    #[inline(always)]
    fn products(
        anchors: &[(T, T)],
        n: usize,
        entry: impl Fn(usize, usize) -> (T, T),
        mut set: impl FnMut(usize, f64),
    ) {
        for j in 0..n {
            let mut acc = T::splat(0.0);
            for (c, &(sa, ca)) in anchors.iter().enumerate() {
                let (sj, cj) = entry(c, j);
                acc += sa * cj + ca * sj;
            }
            set(j, halve(acc));
        }
    }
}

/// The [`Rotations`] of one sum of sines in the lanes its term count runs in (1 term:
/// `f64`; 2: 2 lanes; 3–4: 4; more: [`CHUNK`]), so that one sinusoid costs one scalar
/// `sin_cos` per period.
#[derive(Debug, Clone)]
enum SineTable {
    One(Rotations<f64>),
    Two(Rotations<Lanes<2>>),
    Four(Rotations<Lanes<4>>),
    Chunk(Rotations<Lanes<CHUNK>>),
}

impl SineTable {
    /// The table of `count` terms with steps `delta(k)` for `n` points.
    fn new(count: usize, delta: impl Fn(usize) -> f64, n: usize) -> Self {
        match count {
            0 | 1 => SineTable::One(Rotations::new(count, delta, n)),
            2 => SineTable::Two(Rotations::new(count, delta, n)),
            3 | 4 => SineTable::Four(Rotations::new(count, delta, n)),
            _ => SineTable::Chunk(Rotations::new(count, delta, n)),
        }
    }

    /// [`Rotations::sum`] in this table's lanes.
    #[inline(always)]
    fn sum(&mut self, terms: impl Fn(usize) -> (f64, f64), set: impl FnMut(usize, f64)) {
        match self {
            SineTable::One(r) => r.sum(terms, set),
            SineTable::Two(r) => r.sum(terms, set),
            SineTable::Four(r) => r.sum(terms, set),
            SineTable::Chunk(r) => r.sum(terms, set),
        }
    }
}

/// The lanes of `x` added by halving: lane `l` plus lane `l + W/2` for `l < W/2`, and so
/// on down to one lane.
#[inline(always)]
fn halve<T: Lane>(x: T) -> f64 {
    let mut v = [0.0; CHUNK];
    for (l, e) in v.iter_mut().enumerate().take(T::WIDTH) {
        *e = x.lane(l);
    }
    let mut w = T::WIDTH;
    while w > 1 {
        w /= 2;
        for l in 0..w {
            v[l] += v[l + w];
        }
    }
    v[0]
}

/// `sin` of the project's [`sin_cos`] (the disturbances' only trigonometry).
#[inline]
fn sin(x: f64) -> f64 {
    sin_cos(x).0
}

/// A torque disturbance, a pure function of time.
pub trait Disturbance<const N: usize>: Send + Sync + std::fmt::Debug {
    /// `w(t)`, N·m.
    fn torque(&self, t: f64) -> Vector<N>;
    /// `w` on the grid `t0 + j·dt`, `j = 0 … out.len() − 1` (the simulator's stage times
    /// within one sample period). The default evaluates each point.
    fn torque_grid(&self, t0: f64, dt: f64, out: &mut [Vector<N>]) {
        for (j, o) in out.iter_mut().enumerate() {
            *o = self.torque(t0 + j as f64 * dt);
        }
    }
    /// The grids of `n` points `dt` apart, for a simulation that asks for one per sample
    /// period: [`GridPlan::eval`] gives [`Disturbance::torque_grid`]'s values bit for bit,
    /// with the work that does not depend on the start time done here, once. The default
    /// prepares nothing.
    fn grid_plan(&self, dt: f64, n: usize) -> Box<dyn GridPlan<N> + '_> {
        let _ = n;
        Box::new(EachCall { d: self, dt })
    }
}

/// A disturbance's grids for one step and point count ([`Disturbance::grid_plan`]).
pub trait GridPlan<const N: usize> {
    /// `w` at `t0 + j·dt`, `j = 0 … out.len() − 1`: the values of
    /// [`Disturbance::torque_grid`] (any `out.len()`; the planned one is the fast case).
    fn eval(&mut self, t0: f64, out: &mut [Vector<N>]);
}

/// The plan that prepares nothing: one [`Disturbance::torque_grid`] call per grid.
struct EachCall<'a, D: ?Sized> {
    d: &'a D,
    dt: f64,
}

impl<D: Disturbance<N> + ?Sized, const N: usize> GridPlan<N> for EachCall<'_, D> {
    fn eval(&mut self, t0: f64, out: &mut [Vector<N>]) {
        self.d.torque_grid(t0, self.dt, out)
    }
}

/// `w = 0`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Zero;

impl<const N: usize> Disturbance<N> for Zero {
    #[inline]
    fn torque(&self, _t: f64) -> Vector<N> {
        Vector::<N>::zeros()
    }
}

/// `w_i = A_i sin(2π f_i t + φ_i)` per joint — the paper's (65) with `A = [1.0, 0.1]`,
/// `f = 0.75 Hz`, `φ = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sinusoid<const N: usize> {
    amplitude: Vector<N>,
    omega: Vector<N>,
    phase: Vector<N>,
    /// All joints share one frequency and phase: one `sin` per evaluation.
    shared: bool,
}

impl<const N: usize> Sinusoid<N> {
    /// Per-joint amplitude (N·m), frequency (Hz) and phase (rad), validated.
    pub fn new(amplitude: &[f64], frequency_hz: &[f64], phase: &[f64]) -> Result<Self, SynthError> {
        length("disturbance.amplitude", amplitude.len(), N)?;
        length("disturbance.frequency_hz", frequency_hz.len(), N)?;
        length("disturbance.phase", phase.len(), N)?;
        for i in 0..N {
            finite(&format!("disturbance.amplitude[{i}]"), amplitude[i])?;
            non_negative(&format!("disturbance.frequency_hz[{i}]"), frequency_hz[i])?;
            finite(&format!("disturbance.phase[{i}]"), phase[i])?;
        }
        let omega =
            Vector::<N>::from_iterator(frequency_hz.iter().map(|f| 2.0 * std::f64::consts::PI * f));
        let phase = Vector::<N>::from_column_slice(phase);
        let shared = (0..N).all(|i| omega[i] == omega[0] && phase[i] == phase[0]);
        Ok(Self {
            amplitude: Vector::<N>::from_column_slice(amplitude),
            omega,
            phase,
            shared,
        })
    }
}

impl<const N: usize> Disturbance<N> for Sinusoid<N> {
    #[inline]
    fn torque_grid(&self, t0: f64, dt: f64, out: &mut [Vector<N>]) {
        let n = out.len();
        if self.shared {
            let a = self.amplitude;
            let th = self.omega[0] * t0 + self.phase[0];
            sines_on_grid(
                1,
                |_| (1.0, th, self.omega[0] * dt),
                n,
                |j, _, s| out[j] = a * s,
            );
        } else {
            let term = |i: usize| {
                (
                    self.amplitude[i],
                    self.omega[i] * t0 + self.phase[i],
                    self.omega[i] * dt,
                )
            };
            // Term i is joint i's sine.
            sines_on_grid(N, term, n, |j, i, v| out[j][i] = v);
        }
    }

    #[inline]
    fn torque(&self, t: f64) -> Vector<N> {
        if self.shared {
            self.amplitude * sin(self.omega[0] * t + self.phase[0])
        } else {
            Vector::<N>::from_fn(|i, _| self.amplitude[i] * sin(self.omega[i] * t + self.phase[i]))
        }
    }
}

/// A disturbance as the scenario file writes it (`[disturbance]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DisturbanceSpec {
    /// No disturbance.
    Zero,
    /// Per-joint sinusoids.
    Sinusoid {
        /// Amplitude per joint, N·m.
        amplitude: Vec<f64>,
        /// Frequency per joint, Hz.
        frequency_hz: Vec<f64>,
        /// Phase per joint, rad.
        #[serde(default)]
        phase: Vec<f64>,
    },
    /// One [`Signal`] per joint (`[[disturbance.joints]]`), zero from `until` on: the
    /// Monte-Carlo families and the worst-case witnesses of `rled verify`.
    PerJoint {
        /// Time from which `w = 0`, s. Absent: never.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        until: Option<f64>,
        /// The signal of each joint.
        joints: Vec<Signal>,
    },
}

impl Default for DisturbanceSpec {
    /// The paper's (65).
    fn default() -> Self {
        Self::paper()
    }
}

impl DisturbanceSpec {
    /// The paper's (65).
    pub fn paper() -> Self {
        DisturbanceSpec::Sinusoid {
            amplitude: rled_synth::paper::DISTURBANCE_AMPLITUDE.to_vec(),
            frequency_hz: vec![rled_synth::paper::DISTURBANCE_FREQUENCY_HZ; 2],
            phase: vec![0.0; 2],
        }
    }

    /// An upper bound on `sup_t ‖w(t)‖` (N·m): `‖amplitude‖` for per-joint sinusoids; for
    /// per-joint signals the norm of the per-joint peaks (`Σ|A_k|` for sines, the largest
    /// level or value otherwise).
    pub fn peak_norm(&self) -> f64 {
        match self {
            DisturbanceSpec::Zero => 0.0,
            DisturbanceSpec::Sinusoid { amplitude, .. } => {
                amplitude.iter().map(|a| a * a).sum::<f64>().sqrt()
            }
            DisturbanceSpec::PerJoint { joints, .. } => joints
                .iter()
                .map(|s| {
                    let p = match s {
                        Signal::Zero => 0.0,
                        Signal::Sines { amplitude, .. } => amplitude.iter().map(|a| a.abs()).sum(),
                        Signal::Steps { levels, .. } => {
                            levels.iter().fold(0.0f64, |m, l| m.max(l.abs()))
                        }
                        Signal::Chirp { amplitude, .. } => amplitude.abs(),
                        Signal::PiecewiseConstant { values, .. } => {
                            values.iter().fold(0.0f64, |m, v| m.max(v.abs()))
                        }
                    };
                    p * p
                })
                .sum::<f64>()
                .sqrt(),
        }
    }

    /// Build the disturbance for an `N`-joint arm.
    pub fn build<const N: usize>(&self) -> Result<Box<dyn Disturbance<N>>, SynthError> {
        Ok(match self {
            DisturbanceSpec::Zero => Box::new(Zero),
            DisturbanceSpec::Sinusoid {
                amplitude,
                frequency_hz,
                phase,
            } => {
                let phase = if phase.is_empty() {
                    vec![0.0; N]
                } else {
                    phase.clone()
                };
                Box::new(Sinusoid::<N>::new(amplitude, frequency_hz, &phase)?)
            }
            DisturbanceSpec::PerJoint { until, joints } => {
                Box::new(PerJoint::<N>::new(joints, *until)?)
            }
        })
    }
}

/// One joint's signal in a [`DisturbanceSpec::PerJoint`] disturbance, N·m. Every family
/// of the Monte-Carlo distribution and the worst-case search's piecewise-constant basis is
/// one of these, so any sample or witness can be written into a scenario file and replayed
/// by `rled simulate` unchanged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Signal {
    /// `0`.
    Zero,
    /// `Σ_k A_k sin(2π f_k t + φ_k)`: a sinusoid (one term), a multi-sine, or band-limited
    /// noise (many terms on a frequency grid with random phases).
    Sines {
        /// Amplitudes `A_k`, N·m.
        amplitude: Vec<f64>,
        /// Frequencies `f_k`, Hz.
        frequency_hz: Vec<f64>,
        /// Phases `φ_k`, rad.
        phase: Vec<f64>,
    },
    /// Steps and pulses: `w = level_k` on `[times_k, times_{k+1})`, `0` before `times_0`;
    /// the last level holds until the disturbance ends. `times` must increase.
    Steps {
        /// Switching times, s.
        times: Vec<f64>,
        /// Levels, N·m (one per time).
        levels: Vec<f64>,
    },
    /// A linear chirp `A sin(2π (f0 t + (f1 − f0) t² / (2 T)) + φ)` sweeping `f0 → f1` over `T`.
    Chirp {
        /// Amplitude, N·m.
        amplitude: f64,
        /// Start frequency, Hz.
        f0_hz: f64,
        /// End frequency, Hz (reached at `sweep`).
        f1_hz: f64,
        /// Sweep time `T`, s.
        sweep: f64,
        /// Phase, rad.
        phase: f64,
    },
    /// Piecewise constant on a uniform grid: `w = values_k` on `[k·segment, (k+1)·segment)`,
    /// `0` from `values.len()·segment` on. The worst-case search's basis.
    PiecewiseConstant {
        /// Segment length, s.
        segment: f64,
        /// One value per segment, N·m.
        values: Vec<f64>,
    },
}

impl Signal {
    /// The value at `t`.
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        match self {
            Signal::Zero => 0.0,
            Signal::Sines {
                amplitude,
                frequency_hz,
                phase,
            } => {
                let mut s = 0.0;
                for k in 0..amplitude.len() {
                    s += amplitude[k] * sin(TAU * frequency_hz[k] * t + phase[k]);
                }
                s
            }
            Signal::Steps { times, levels } => {
                let k = times.partition_point(|&s| s <= t);
                if k == 0 { 0.0 } else { levels[k - 1] }
            }
            Signal::Chirp { amplitude, .. } => amplitude * sin(self.chirp_angle(t)),
            Signal::PiecewiseConstant { segment, values } => {
                if t < 0.0 {
                    return 0.0;
                }
                let k = (t / segment).floor();
                if k < values.len() as f64 {
                    values[k as usize]
                } else {
                    0.0
                }
            }
        }
    }

    /// [`Signal::value`] at every time of `t` (into `out`, the same length): bit for bit
    /// the pointwise values, computed [`CHUNK`] times at once for sines and chirps (whose
    /// `sin` is the lane routine), under the process's SIMD level ([`Level::process`]).
    pub fn values(&self, t: &[f64], out: &mut [f64]) {
        assert_eq!(t.len(), out.len(), "one value per time");
        vectorize_at(Level::process(), Values { s: self, t, out })
    }

    /// [`Signal::value`] in lanes (each lane the scalar operations, in their order).
    #[inline(always)]
    fn value_lanes(&self, t: Lanes<CHUNK>) -> Lanes<CHUNK> {
        type L = Lanes<CHUNK>;
        match self {
            Signal::Sines {
                amplitude,
                frequency_hz,
                phase,
            } => {
                let mut s = L::splat(0.0);
                for k in 0..amplitude.len() {
                    let x = L::splat(TAU * frequency_hz[k]) * t + L::splat(phase[k]);
                    s += L::splat(amplitude[k]) * sin_cos(x).0;
                }
                s
            }
            Signal::Chirp {
                amplitude,
                f0_hz,
                f1_hz,
                sweep,
                phase,
            } => {
                // `chirp_angle`'s operations, in its order.
                let arg =
                    L::splat(*f0_hz) * t + L::splat(f1_hz - f0_hz) * t * t / L::splat(2.0 * sweep);
                let x = L::splat(TAU) * arg + L::splat(*phase);
                L::splat(*amplitude) * sin_cos(x).0
            }
            _ => {
                let mut v = t;
                for e in v.0.iter_mut() {
                    *e = self.value(*e);
                }
                v
            }
        }
    }

    /// Which piece of a piecewise-constant signal `t` falls in, non-decreasing in `t`
    /// (`Signal::value` is a function of it); `None` for other signals.
    #[inline(always)]
    fn piece(&self, t: f64) -> Option<f64> {
        match self {
            Signal::Steps { times, .. } => Some(times.partition_point(|&s| s <= t) as f64),
            Signal::PiecewiseConstant { segment, values } => Some(if t < 0.0 {
                -1.0
            } else {
                (t / segment).floor().min(values.len() as f64)
            }),
            _ => None,
        }
    }

    /// A chirp's angle `2π (f0 t + (f1 − f0) t² / (2 T)) + φ` at `t` (0 for other signals).
    #[inline(always)]
    fn chirp_angle(&self, t: f64) -> f64 {
        match self {
            Signal::Chirp {
                f0_hz,
                f1_hz,
                sweep,
                phase,
                ..
            } => {
                let arg = f0_hz * t + (f1_hz - f0_hz) * t * t / (2.0 * sweep);
                TAU * arg + phase
            }
            _ => 0.0,
        }
    }

    fn validate(&self, field: &str) -> Result<(), SynthError> {
        match self {
            Signal::Zero => {}
            Signal::Sines {
                amplitude,
                frequency_hz,
                phase,
            } => {
                length(
                    &format!("{field}.frequency_hz"),
                    frequency_hz.len(),
                    amplitude.len(),
                )?;
                length(&format!("{field}.phase"), phase.len(), amplitude.len())?;
                for k in 0..amplitude.len() {
                    finite(&format!("{field}.amplitude[{k}]"), amplitude[k])?;
                    non_negative(&format!("{field}.frequency_hz[{k}]"), frequency_hz[k])?;
                    finite(&format!("{field}.phase[{k}]"), phase[k])?;
                }
            }
            Signal::Steps { times, levels } => {
                length(&format!("{field}.levels"), levels.len(), times.len())?;
                for k in 0..times.len() {
                    finite(&format!("{field}.times[{k}]"), times[k])?;
                    finite(&format!("{field}.levels[{k}]"), levels[k])?;
                    if k > 0 && times[k] < times[k - 1] {
                        return Err(SynthError::new(
                            format!("{field}.times[{k}]"),
                            times[k],
                            "switching times must not decrease",
                        ));
                    }
                }
            }
            Signal::Chirp {
                amplitude,
                f0_hz,
                f1_hz,
                sweep,
                phase,
            } => {
                finite(&format!("{field}.amplitude"), *amplitude)?;
                non_negative(&format!("{field}.f0_hz"), *f0_hz)?;
                non_negative(&format!("{field}.f1_hz"), *f1_hz)?;
                positive_field(&format!("{field}.sweep"), *sweep)?;
                finite(&format!("{field}.phase"), *phase)?;
            }
            Signal::PiecewiseConstant { segment, values } => {
                positive_field(&format!("{field}.segment"), *segment)?;
                for (k, v) in values.iter().enumerate() {
                    finite(&format!("{field}.values[{k}]"), *v)?;
                }
            }
        }
        Ok(())
    }
}

fn positive_field(field: &str, x: f64) -> Result<(), SynthError> {
    rled_synth::error::positive(field, x)
}

/// One [`Signal`] per joint, switched off from `until` on (`None`: never).
#[derive(Debug, Clone, PartialEq)]
pub struct PerJoint<const N: usize> {
    signals: Vec<Signal>,
    until: f64,
}

impl<const N: usize> PerJoint<N> {
    /// Validated per-joint signals.
    pub fn new(signals: &[Signal], until: Option<f64>) -> Result<Self, SynthError> {
        length("disturbance.joints", signals.len(), N)?;
        for (i, s) in signals.iter().enumerate() {
            s.validate(&format!("disturbance.joints[{i}]"))?;
        }
        if let Some(u) = until {
            non_negative("disturbance.until", u)?;
        }
        Ok(Self {
            signals: signals.to_vec(),
            until: until.unwrap_or(f64::INFINITY),
        })
    }
}

impl<const N: usize> Disturbance<N> for PerJoint<N> {
    #[inline]
    fn torque(&self, t: f64) -> Vector<N> {
        if t >= self.until {
            return Vector::<N>::zeros();
        }
        Vector::<N>::from_fn(|i, _| self.signals[i].value(t))
    }

    fn torque_grid(&self, t0: f64, dt: f64, out: &mut [Vector<N>]) {
        self.plan(dt, out.len()).eval(t0, out)
    }

    fn grid_plan(&self, dt: f64, n: usize) -> Box<dyn GridPlan<N> + '_> {
        Box::new(self.plan(dt, n))
    }
}

/// [`Signal::values`]' arguments, for [`vectorize_at`].
struct Values<'a> {
    s: &'a Signal,
    t: &'a [f64],
    out: &'a mut [f64],
}

impl pulp::WithSimd for Values<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        for (t, out) in self.t.chunks(CHUNK).zip(self.out.chunks_mut(CHUNK)) {
            // A short last chunk is padded with its last time (values dropped).
            let mut x = Lanes([t[t.len() - 1]; CHUNK]);
            x.0[..t.len()].copy_from_slice(t);
            let v = self.s.value_lanes(x);
            out.copy_from_slice(&v.0[..t.len()]);
        }
    }
}

/// [`PerJoint`]'s [`GridPlan`]: each sum of sines' [`SineTable`] for the step.
struct PerJointPlan<'a, const N: usize> {
    d: &'a PerJoint<N>,
    dt: f64,
    n: usize,
    /// Per joint: the table of a sum of sines.
    tables: Vec<Option<SineTable>>,
}

impl<const N: usize> PerJoint<N> {
    fn plan(&self, dt: f64, n: usize) -> PerJointPlan<'_, N> {
        let tables = self
            .signals
            .iter()
            .map(|s| match s {
                Signal::Sines { frequency_hz, .. } => Some(SineTable::new(
                    frequency_hz.len(),
                    |k| TAU * frequency_hz[k] * dt,
                    n,
                )),
                _ => None,
            })
            .collect();
        PerJointPlan {
            d: self,
            dt,
            n,
            tables,
        }
    }
}

impl<const N: usize> GridPlan<N> for PerJointPlan<'_, N> {
    fn eval(&mut self, t0: f64, out: &mut [Vector<N>]) {
        if out.len() != self.n {
            *self = self.d.plan(self.dt, out.len());
        }
        // The grid is a Monte-Carlo sample's largest scalar work (16-term noise, chirps):
        // compiled for the SIMD level of the batches.
        vectorize_at(
            Level::process(),
            Grid {
                plan: self,
                t0,
                out,
            },
        )
    }
}

/// [`PerJointPlan::grid`]'s arguments, for [`vectorize_at`].
struct Grid<'a, 'b, const N: usize> {
    plan: &'a mut PerJointPlan<'b, N>,
    t0: f64,
    out: &'a mut [Vector<N>],
}

impl<const N: usize> pulp::WithSimd for Grid<'_, '_, N> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.plan.grid(self.t0, self.out)
    }
}

impl<const N: usize> PerJointPlan<'_, N> {
    #[inline(always)]
    fn grid(&mut self, t0: f64, out: &mut [Vector<N>]) {
        let (d, dt) = (self.d, self.dt);
        let n = out.len();
        for i in 0..N {
            match (&d.signals[i], &mut self.tables[i]) {
                // Sums of sines from the step's table (one sin_cos per term and period).
                (
                    Signal::Sines {
                        amplitude,
                        frequency_hz,
                        phase,
                    },
                    Some(table),
                ) => {
                    let term = |k: usize| (amplitude[k], TAU * frequency_hz[k] * t0 + phase[k]);
                    table.sum(term, |j, v| out[j][i] = v);
                }
                // A chirp point by point (its angle is quadratic in t), GROUP points at a
                // time: the values of `Signal::value`, bit for bit.
                (sig @ Signal::Chirp { amplitude, .. }, _) => {
                    let mut j0 = 0;
                    while j0 < n {
                        let m = (n - j0).min(GROUP);
                        let mut x = [0.0; GROUP];
                        for l in 0..m {
                            x[l] = sig.chirp_angle(t0 + (j0 + l) as f64 * dt);
                        }
                        let s = sin_cos(Lanes(x)).0;
                        for l in 0..m {
                            out[j0 + l][i] = amplitude * s.0[l];
                        }
                        j0 += m;
                    }
                }
                // Piecewise constant: the grid's times increase, and so does the piece a
                // time falls in, so one piece at both ends is one value throughout.
                (sig @ (Signal::Steps { .. } | Signal::PiecewiseConstant { .. }), _)
                    if n > 0 && sig.piece(t0) == sig.piece(t0 + (n - 1) as f64 * dt) =>
                {
                    let v = sig.value(t0);
                    for o in out.iter_mut() {
                        o[i] = v;
                    }
                }
                (sig, _) => {
                    for (j, o) in out.iter_mut().enumerate() {
                        o[i] = sig.value(t0 + j as f64 * dt);
                    }
                }
            }
        }
        for (j, o) in out.iter_mut().enumerate() {
            if t0 + j as f64 * dt >= d.until {
                *o = Vector::<N>::zeros();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `(a_k, f_k, φ_k)` of the test sines of `k` terms.
    fn sines_terms(k: usize) -> Vec<(f64, f64, f64)> {
        (0..k)
            .map(|i| {
                let i = i as f64;
                (0.3 + 0.1 * i, 0.2 + 1.7 * i, 0.9 * i - 1.0)
            })
            .collect()
    }

    fn sines(k: usize) -> Signal {
        let t = sines_terms(k);
        Signal::Sines {
            amplitude: t.iter().map(|x| x.0).collect(),
            frequency_hz: t.iter().map(|x| x.1).collect(),
            phase: t.iter().map(|x| x.2).collect(),
        }
    }

    /// The test chirp: 0.5 → 9 Hz over 4 s.
    fn chirp() -> Signal {
        Signal::Chirp {
            amplitude: 0.7,
            f0_hz: 0.5,
            f1_hz: 9.0,
            sweep: 4.0,
            phase: 0.3,
        }
    }

    /// Values added as a sum of sines is defined ([`Rotations::sum`]), written out with
    /// 8 lanes: value `k` onto lane `k mod 8` (from `+0`), then the lanes by halving.
    fn in_documented_order(values: impl IntoIterator<Item = f64>) -> f64 {
        let mut lanes = [0.0f64; 8];
        for (i, v) in values.into_iter().enumerate() {
            lanes[i % 8] += v;
        }
        for half in [4, 2, 1] {
            for l in 0..half {
                lanes[l] += lanes[l + half];
            }
        }
        lanes[0]
    }

    #[test]
    fn grids_match_pointwise_values() {
        // Sines from the table agree with the direct `sin` to rounding: the angles differ
        // by their own rounding, up to ulp(2π·25.7 Hz·8 s ≈ 1.3e3) ≈ 2.3e-13 per term here
        // (16 terms of |a| ≤ 1.8: 1e-11 is a few times that), the products by a few ulp.
        // A chirp's grid is `Signal::value` bit for bit.
        let chirp = chirp();
        for k in [1, 3, 4, 5, 16] {
            let d = PerJoint::<2>::new(&[sines(k), chirp.clone()], None).unwrap();
            for t0 in [0.0, 0.731, 7.999] {
                let mut g = vec![Vector::<2>::zeros(); 21];
                d.torque_grid(t0, 5e-5, &mut g);
                for (j, w) in g.iter().enumerate() {
                    let t = t0 + j as f64 * 5e-5;
                    let direct = d.torque(t);
                    let err = (w[0] - direct[0]).abs();
                    assert!(err <= 1e-11, "{k} terms at {t}: {err:e}");
                    assert_eq!(w[1].to_bits(), direct[1].to_bits(), "chirp at {t}");
                }
            }
        }
    }

    #[test]
    fn batched_values_are_the_pointwise_values() {
        // `Signal::values` (8 times per lane group, the last group short) against
        // `Signal::value` one time at a time, bit for bit, for every kind of signal.
        let signals = [
            Signal::Zero,
            sines(1),
            sines(5),
            sines(16),
            chirp(),
            Signal::Steps {
                times: vec![0.5, 2.0],
                levels: vec![1.0, -2.0],
            },
            Signal::PiecewiseConstant {
                segment: 0.25,
                values: vec![0.1, -0.7, 0.3],
            },
        ];
        let t: Vec<f64> = (0..37).map(|k| -0.1 + 0.0917 * k as f64).collect();
        for s in &signals {
            let mut v = vec![f64::NAN; t.len()];
            s.values(&t, &mut v);
            for (ti, vi) in t.iter().zip(&v) {
                assert_eq!(vi.to_bits(), s.value(*ti).to_bits(), "{s:?} at {ti}");
            }
        }
    }

    #[test]
    fn piecewise_constant_grids_are_the_pointwise_values() {
        // Grids inside one piece, across a switch, before the first and after the last.
        let steps = Signal::Steps {
            times: vec![0.5, 0.5003, 2.0],
            levels: vec![1.0, -2.0, 0.25],
        };
        let pwc = Signal::PiecewiseConstant {
            segment: 0.25,
            values: vec![0.1, -0.7, 0.3, 0.9],
        };
        let d = PerJoint::<2>::new(&[steps, pwc], Some(1.9)).unwrap();
        for t0 in [0.0, 0.2, 0.4995, 0.5001, 0.7499, 0.9996, 1.8999, 2.5] {
            let mut g = vec![Vector::<2>::zeros(); 21];
            d.torque_grid(t0, 5e-5, &mut g);
            for (j, w) in g.iter().enumerate() {
                let direct = d.torque(t0 + j as f64 * 5e-5);
                assert_eq!(
                    (w[0].to_bits(), w[1].to_bits()),
                    (direct[0].to_bits(), direct[1].to_bits()),
                    "t0 = {t0}, point {j}"
                );
            }
        }
    }

    #[test]
    fn sums_of_sines_are_added_in_the_documented_order() {
        // A K-term grid is its one-term grids (each term alone, `0 + ` its rotation
        // products) added as `Rotations::sum` defines: lane k mod 8 of chunk k div 8,
        // the chunks lane by lane onto +0, then the 8 lanes by halving. The reference is
        // written out with 8 lanes for every K, so the sums of fewer terms, which run in
        // 1, 2 or 4 lanes, are checked against the padded definition too.
        for k in [2, 3, 4, 5, 7, 8, 9, 16, 17] {
            let d = PerJoint::<1>::new(&[sines(k)], None).unwrap();
            let mut g = vec![Vector::<1>::zeros(); 21];
            d.torque_grid(1.25, 5e-5, &mut g);
            let one: Vec<Vec<f64>> = sines_terms(k)
                .into_iter()
                .map(|(a, f, p)| {
                    let term = Signal::Sines {
                        amplitude: vec![a],
                        frequency_hz: vec![f],
                        phase: vec![p],
                    };
                    let mut gi = vec![Vector::<1>::zeros(); 21];
                    PerJoint::<1>::new(&[term], None)
                        .unwrap()
                        .torque_grid(1.25, 5e-5, &mut gi);
                    gi.iter().map(|w| w[0]).collect()
                })
                .collect();
            for j in 0..21 {
                let sum = in_documented_order(one.iter().map(|gi| gi[j]));
                assert_eq!(g[j][0].to_bits(), sum.to_bits(), "{k} terms, point {j}");
            }
        }
    }

    #[test]
    fn one_term_grids_are_the_rotation_products() {
        // Written out from the definition (`Rotations::sum`): point j of a · sin(θ + jδ) is
        // (a sin θ)·cos jδ + (a cos θ)·sin jδ, added onto +0, with every sin_cos direct.
        for (a, f, p) in sines_terms(6) {
            let term = Signal::Sines {
                amplitude: vec![a],
                frequency_hz: vec![f],
                phase: vec![p],
            };
            let d = PerJoint::<1>::new(&[term], None).unwrap();
            for t0 in [0.0, 0.731, 7.999] {
                let mut g = vec![Vector::<1>::zeros(); 21];
                d.torque_grid(t0, 5e-5, &mut g);
                let (s0, c0) = sin_cos(TAU * f * t0 + p);
                for (j, w) in g.iter().enumerate() {
                    let (sj, cj) = sin_cos(TAU * f * 5e-5 * j as f64);
                    let v = 0.0 + ((s0 * a) * cj + (c0 * a) * sj);
                    assert_eq!(w[0].to_bits(), v.to_bits(), "{f} Hz at {t0}, point {j}");
                }
            }
        }
    }

    #[test]
    fn a_table_too_large_to_store_gives_the_same_bits() {
        // Past TABLE_BYTES the entries are computed where they are read.
        for k in [1, 3, 16, 17] {
            let (a, f, p): (Vec<f64>, Vec<f64>, Vec<f64>) = (
                sines_terms(k).iter().map(|x| x.0).collect(),
                sines_terms(k).iter().map(|x| x.1).collect(),
                sines_terms(k).iter().map(|x| x.2).collect(),
            );
            let delta = |i: usize| TAU * f[i] * 5e-5;
            let mut stored = Rotations::<Lanes<CHUNK>>::with_limit(k, delta, 21, usize::MAX);
            let mut lazy = Rotations::<Lanes<CHUNK>>::with_limit(k, delta, 21, 0);
            assert!(!stored.sc.is_empty() && lazy.sc.is_empty());
            let term = |i: usize| (a[i], TAU * f[i] * 0.731 + p[i]);
            let (mut x, mut y) = (vec![0.0; 21], vec![0.0; 21]);
            stored.sum(term, |j, v| x[j] = v);
            lazy.sum(term, |j, v| y[j] = v);
            for j in 0..21 {
                assert_eq!(x[j].to_bits(), y[j].to_bits(), "{k} terms, point {j}");
            }
        }
    }

    #[test]
    fn a_plan_gives_the_grids_of_torque_grid() {
        // One plan, many start times (as a simulation uses it), and a grid of another length
        // through the same plan: the values of `torque_grid`, bit for bit.
        let d = PerJoint::<3>::new(&[sines(16), chirp(), sines(3)], Some(2.0)).unwrap();
        let mut plan = d.grid_plan(5e-5, 21);
        for (t0, n) in [(0.0, 21), (0.731, 21), (1.9995, 21), (0.4, 7), (3.0, 21)] {
            let (mut a, mut b) = (vec![Vector::<3>::zeros(); n], vec![Vector::<3>::zeros(); n]);
            plan.eval(t0, &mut a);
            d.torque_grid(t0, 5e-5, &mut b);
            for j in 0..n {
                for i in 0..3 {
                    assert_eq!(a[j][i].to_bits(), b[j][i].to_bits(), "t0 = {t0}, {j}, {i}");
                }
            }
        }
    }

    #[test]
    fn anchors_beyond_the_reduced_range_take_the_full_reduction() {
        // At t0 = 3·10⁶ s and 10¹³ s every anchor angle ω t0 + φ is past
        // SIN_COS_REDUCED_MAX, so the grid's first point must be the full `sin_cos` of
        // each term added in the documented order (lane k mod 8, then halving). At 10¹³ s
        // the kernel alone would be off by ~10⁻³ (its k·π/2 products are no longer exact).
        for k in [1, 5, 16] {
            let d = PerJoint::<1>::new(&[sines(k)], None).unwrap();
            for t0 in [3e6, 1e13] {
                let mut g = vec![Vector::<1>::zeros(); 21];
                d.torque_grid(t0, 5e-5, &mut g);
                let sum = in_documented_order(sines_terms(k).into_iter().map(|(a, f, p)| {
                    let th = TAU * f * t0 + p;
                    assert!(th.abs() > SIN_COS_REDUCED_MAX);
                    a * sin_cos(th).0
                }));
                assert_eq!(g[0][0].to_bits(), sum.to_bits(), "{k} terms at {t0}");
            }
        }
    }

    #[test]
    fn the_paper_sinusoid_on_the_grid() {
        let s = Sinusoid::<2>::new(&[1.0, 0.1], &[0.75, 0.75], &[0.0, 0.0]).unwrap();
        let u = Sinusoid::<2>::new(&[1.0, 0.1], &[0.75, 1.5], &[0.0, 0.2]).unwrap();
        for d in [s, u] {
            let mut g = vec![Vector::<2>::zeros(); 21];
            d.torque_grid(3.3, 5e-5, &mut g);
            for (j, w) in g.iter().enumerate() {
                let direct = d.torque(3.3 + j as f64 * 5e-5);
                assert!((w - direct).amax() <= 1e-14, "point {j}: {w} vs {direct}");
            }
        }
    }
}
