//! Lanes: several independent samples of one computation side by side, structure of
//! arrays, so that one pass of the simulator's inner loop advances `W` trajectories and
//! the compiler can keep each value's `W` copies in one SIMD register.
//!
//! [`Lane`] is what that inner loop needs of a scalar: `f64` is the one-lane case and
//! [`Lanes<W>`] (`W = 2, 4, 8`) holds `W` values. Every operation is the IEEE operation
//! applied to each lane on its own (`+ − × ÷ √`, `abs`, `max`, comparisons), and the
//! only transcendental function, [`sin_cos`], is written once over the trait out of such
//! operations. So lane `i` of any computation is bit for bit the `f64` computation on
//! lane `i`'s inputs, whatever the width, the lane, or the instruction set the code was
//! compiled or dispatched for: Rust never contracts `a * b + c` into a fused
//! multiply-add, and nothing here calls a per-ISA math library. Control flow that differs
//! between lanes (a diverged sample, a clamp) is written with masks ([`Lane::select`]).

use nalgebra::{ClosedAddAssign, ClosedMulAssign, ClosedSubAssign, SVector, Scalar};
use num_traits::{One, Zero};
use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, MulAssign, Neg, Not, Sub, SubAssign};

/// A scalar the spatial algebra and the chain's recursions run on: `f64`,
/// [`crate::dual::Dual`] for derivatives, or [`Lanes`] for several samples at once.
/// Constants enter through `From<f64>`.
pub trait Real:
    Scalar
    + Copy
    + Zero
    + One
    + ClosedAddAssign
    + ClosedSubAssign
    + ClosedMulAssign
    + Neg<Output = Self>
    + From<f64>
{
    /// `(sin x, cos x)`; for `f64` exactly [`sin_cos`].
    fn sin_cos(self) -> (Self, Self);
}

impl Real for f64 {
    #[inline(always)]
    fn sin_cos(self) -> (f64, f64) {
        sin_cos(self)
    }
}

/// A mask over the lanes of a [`Lane`] value: `bool` for `f64`.
pub trait LaneMask:
    Copy + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self> + std::fmt::Debug
{
    /// The same truth value in every lane.
    fn splat(b: bool) -> Self;
    /// Lane `i`.
    fn test(self, i: usize) -> bool;
    /// Whether any lane is set.
    fn any(self) -> bool;
    /// Whether every lane is set.
    fn all(self) -> bool;
    /// Set lane `i` to `b`.
    fn set(&mut self, i: usize, b: bool);
}

impl LaneMask for bool {
    #[inline(always)]
    fn splat(b: bool) -> bool {
        b
    }
    #[inline(always)]
    fn test(self, _i: usize) -> bool {
        self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
    #[inline(always)]
    fn set(&mut self, _i: usize, b: bool) {
        *self = b;
    }
}

/// A scalar of the simulator's inner loop: `f64`, or [`Lanes<W>`] for `W` samples at once.
pub trait Lane:
    Real
    + Send
    + Sync
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + 'static
{
    /// Number of lanes.
    const WIDTH: usize;
    /// A per-lane truth value.
    type Mask: LaneMask;
    /// `x` in every lane.
    fn splat(x: f64) -> Self;
    /// Lane `i`.
    fn lane(self, i: usize) -> f64;
    /// Set lane `i`.
    fn set_lane(&mut self, i: usize, x: f64);
    /// `√x` (IEEE: correctly rounded).
    fn sqrt(self) -> Self;
    /// `|x|`.
    fn abs(self) -> Self;
    /// `f64::max` per lane.
    fn max(self, o: Self) -> Self;
    /// `f64::clamp` per lane (`lo ≤ hi`, neither NaN).
    fn clamp(self, lo: f64, hi: f64) -> Self;
    /// `x > o` per lane.
    fn gt(self, o: Self) -> Self::Mask;
    /// `x ≤ o` per lane.
    fn le(self, o: Self) -> Self::Mask;
    /// `x == o` per lane.
    fn eq(self, o: Self) -> Self::Mask;
    /// `a` where `m` is set, `b` elsewhere.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// `f` of each lane (a scalar function such as `f64::round`), so every lane is the
    /// scalar call's bits.
    fn per_lane(self, f: impl Fn(f64) -> f64) -> Self;
    /// Whether `x` is finite, per lane (`|x| ≤ f64::MAX`: false for ±∞ and NaN).
    #[inline(always)]
    fn is_finite(self) -> Self::Mask {
        self.abs().le(Self::splat(f64::MAX))
    }
}

impl Lane for f64 {
    const WIDTH: usize = 1;
    type Mask = bool;
    #[inline(always)]
    fn splat(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn set_lane(&mut self, _i: usize, x: f64) {
        *self = x;
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn max(self, o: f64) -> f64 {
        f64::max(self, o)
    }
    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> f64 {
        f64::clamp(self, lo, hi)
    }
    #[inline(always)]
    fn gt(self, o: f64) -> bool {
        self > o
    }
    #[inline(always)]
    fn le(self, o: f64) -> bool {
        self <= o
    }
    #[inline(always)]
    fn eq(self, o: f64) -> bool {
        self == o
    }
    #[inline(always)]
    fn select(m: bool, a: f64, b: f64) -> f64 {
        if m { a } else { b }
    }
    #[inline(always)]
    fn per_lane(self, f: impl Fn(f64) -> f64) -> f64 {
        f(self)
    }
}

/// `W` values, one per sample, structure of arrays.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub struct Lanes<const W: usize>(pub [f64; W]);

/// A mask over `W` lanes: all ones (set) or all zeros per lane, the layout of a SIMD
/// compare's result, so that comparisons, `&`/`|` and [`Lane::select`] (a bitwise blend)
/// vectorise instead of becoming one branch or byte blend per lane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mask<const W: usize>(pub [u64; W]);

/// A lane of a [`Mask`].
#[inline(always)]
const fn bits(b: bool) -> u64 {
    if b { u64::MAX } else { 0 }
}

macro_rules! lanewise {
    ($($tr:ident $f:ident $op:tt),*) => {$(
        impl<const W: usize> $tr for Lanes<W> {
            type Output = Lanes<W>;
            #[inline(always)]
            fn $f(self, o: Lanes<W>) -> Lanes<W> {
                let mut r = [0.0; W];
                for i in 0..W {
                    r[i] = self.0[i] $op o.0[i];
                }
                Lanes(r)
            }
        }
        impl<const W: usize> $tr<f64> for Lanes<W> {
            type Output = Lanes<W>;
            #[inline(always)]
            fn $f(self, o: f64) -> Lanes<W> {
                let mut r = [0.0; W];
                for i in 0..W {
                    r[i] = self.0[i] $op o;
                }
                Lanes(r)
            }
        }
    )*};
}
lanewise!(Add add +, Sub sub -, Mul mul *, Div div /);

impl<const W: usize> Neg for Lanes<W> {
    type Output = Lanes<W>;
    #[inline(always)]
    fn neg(self) -> Lanes<W> {
        self.map(|x| -x)
    }
}

macro_rules! lanewise_assign {
    ($($tr:ident $f:ident $op:tt),*) => {$(
        impl<const W: usize> $tr for Lanes<W> {
            #[inline(always)]
            fn $f(&mut self, o: Lanes<W>) {
                *self = *self $op o;
            }
        }
    )*};
}
lanewise_assign!(AddAssign add_assign +, SubAssign sub_assign -, MulAssign mul_assign *);

impl<const W: usize> From<f64> for Lanes<W> {
    /// `x` in every lane.
    #[inline(always)]
    fn from(x: f64) -> Lanes<W> {
        Lanes([x; W])
    }
}

impl<const W: usize> Zero for Lanes<W> {
    #[inline(always)]
    fn zero() -> Lanes<W> {
        Lanes([0.0; W])
    }
    #[inline(always)]
    fn is_zero(&self) -> bool {
        self.0.iter().all(|x| *x == 0.0)
    }
}

impl<const W: usize> One for Lanes<W> {
    #[inline(always)]
    fn one() -> Lanes<W> {
        Lanes([1.0; W])
    }
}

/// The chain's recursions (poses, Newton–Euler, the composite-rigid-body algorithm) run
/// on lanes through this: every operation is the `f64` one per lane.
impl<const W: usize> Real for Lanes<W> {
    #[inline(always)]
    fn sin_cos(self) -> (Lanes<W>, Lanes<W>) {
        sin_cos(self)
    }
}

impl<const W: usize> Lanes<W> {
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Lanes<W> {
        let mut r = [0.0; W];
        for i in 0..W {
            r[i] = f(self.0[i]);
        }
        Lanes(r)
    }

    #[inline(always)]
    fn cmp(self, o: Lanes<W>, f: impl Fn(f64, f64) -> bool) -> Mask<W> {
        let mut r = [0; W];
        for i in 0..W {
            r[i] = bits(f(self.0[i], o.0[i]));
        }
        Mask(r)
    }
}

macro_rules! maskwise {
    ($($tr:ident $f:ident $op:tt),*) => {$(
        impl<const W: usize> $tr for Mask<W> {
            type Output = Mask<W>;
            #[inline(always)]
            fn $f(self, o: Mask<W>) -> Mask<W> {
                let mut r = [0; W];
                for i in 0..W {
                    r[i] = self.0[i] $op o.0[i];
                }
                Mask(r)
            }
        }
    )*};
}
maskwise!(BitAnd bitand &, BitOr bitor |);

impl<const W: usize> Not for Mask<W> {
    type Output = Mask<W>;
    #[inline(always)]
    fn not(self) -> Mask<W> {
        let mut r = [0; W];
        for i in 0..W {
            r[i] = !self.0[i];
        }
        Mask(r)
    }
}

impl<const W: usize> LaneMask for Mask<W> {
    #[inline(always)]
    fn splat(b: bool) -> Mask<W> {
        Mask([bits(b); W])
    }
    #[inline(always)]
    fn test(self, i: usize) -> bool {
        self.0[i] != 0
    }
    #[inline(always)]
    fn any(self) -> bool {
        let mut a = 0;
        for i in 0..W {
            a |= self.0[i];
        }
        a != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        let mut a = u64::MAX;
        for i in 0..W {
            a &= self.0[i];
        }
        a != 0
    }
    #[inline(always)]
    fn set(&mut self, i: usize, b: bool) {
        self.0[i] = bits(b);
    }
}

impl<const W: usize> Lane for Lanes<W> {
    const WIDTH: usize = W;
    type Mask = Mask<W>;
    #[inline(always)]
    fn splat(x: f64) -> Lanes<W> {
        Lanes([x; W])
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn set_lane(&mut self, i: usize, x: f64) {
        self.0[i] = x;
    }
    #[inline(always)]
    fn sqrt(self) -> Lanes<W> {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> Lanes<W> {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn max(self, o: Lanes<W>) -> Lanes<W> {
        let mut r = [0.0; W];
        for i in 0..W {
            r[i] = f64::max(self.0[i], o.0[i]);
        }
        Lanes(r)
    }
    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> Lanes<W> {
        self.map(|x| f64::clamp(x, lo, hi))
    }
    #[inline(always)]
    fn gt(self, o: Lanes<W>) -> Mask<W> {
        self.cmp(o, |a, b| a > b)
    }
    #[inline(always)]
    fn le(self, o: Lanes<W>) -> Mask<W> {
        self.cmp(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn eq(self, o: Lanes<W>) -> Mask<W> {
        self.cmp(o, |a, b| a == b)
    }
    #[inline(always)]
    fn select(m: Mask<W>, a: Lanes<W>, b: Lanes<W>) -> Lanes<W> {
        let mut r = [0.0; W];
        for i in 0..W {
            // A bitwise blend: the bits of `a` or of `b`, exactly.
            r[i] = f64::from_bits((a.0[i].to_bits() & m.0[i]) | (b.0[i].to_bits() & !m.0[i]));
        }
        Lanes(r)
    }
    #[inline(always)]
    fn per_lane(self, f: impl Fn(f64) -> f64) -> Lanes<W> {
        self.map(f)
    }
}

/// A joint-space (or parameter) vector over lanes: `N` entries of `T`, so entry `j` of
/// lane `i` is one sample's `v[j]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LVec<T, const N: usize>(pub [T; N]);

impl<T: Lane, const N: usize> LVec<T, N> {
    /// All zeros.
    #[inline(always)]
    pub fn zeros() -> Self {
        LVec([T::splat(0.0); N])
    }

    /// The same vector in every lane.
    #[inline(always)]
    pub fn splat(v: &SVector<f64, N>) -> Self {
        let mut r = [T::splat(0.0); N];
        for j in 0..N {
            r[j] = T::splat(v[j]);
        }
        LVec(r)
    }

    /// One vector per lane (`vs.len() == T::WIDTH`).
    #[inline]
    pub fn from_lanes(vs: &[SVector<f64, N>]) -> Self {
        let mut r = Self::zeros();
        for (i, v) in vs.iter().enumerate() {
            r.set_lane(i, v);
        }
        r
    }

    /// Lane `i` as a vector.
    #[inline(always)]
    pub fn lane(&self, i: usize) -> SVector<f64, N> {
        SVector::<f64, N>::from_fn(|j, _| self.0[j].lane(i))
    }

    /// Set lane `i`.
    #[inline(always)]
    pub fn set_lane(&mut self, i: usize, v: &SVector<f64, N>) {
        for j in 0..N {
            self.0[j].set_lane(i, v[j]);
        }
    }

    /// `self * s` entry by entry.
    #[inline(always)]
    pub fn scale(&self, s: T) -> Self {
        let mut r = self.0;
        for j in 0..N {
            r[j] *= s;
        }
        LVec(r)
    }

    /// `Σ_j a_j b_j` in index order.
    #[inline(always)]
    pub fn dot(&self, o: &Self) -> T {
        let mut s = self.0[0] * o.0[0];
        for j in 1..N {
            s += self.0[j] * o.0[j];
        }
        s
    }

    /// `Σ_j a_j b_j` in the order nalgebra's `Vector::dot` adds: pairs for `N = 2, 3`,
    /// `(a0b0 + a2b2) + (a1b1 + a3b3)` for `N = 4`, otherwise eight accumulators over
    /// blocks of eight and the rest in order, so that a law written over lanes gives the
    /// bits of the same law written with nalgebra.
    #[inline(always)]
    pub fn dot_na(&self, o: &Self) -> T {
        let (a, b) = (&self.0, &o.0);
        let p = |j: usize| a[j] * b[j];
        let zero = T::splat(0.0);
        match N {
            2 => p(0) + p(1),
            3 => p(0) + p(1) + p(2),
            4 => (p(0) + p(2)) + (p(1) + p(3)),
            _ => {
                let mut res = zero;
                let mut acc = [zero; 8];
                let mut i = 0;
                while N - i >= 8 {
                    for (k, s) in acc.iter_mut().enumerate() {
                        *s += p(i + k);
                    }
                    i += 8;
                }
                res += acc[0] + acc[4];
                res += acc[1] + acc[5];
                res += acc[2] + acc[6];
                res += acc[3] + acc[7];
                for k in i..N {
                    res += p(k);
                }
                res
            }
        }
    }

    /// `‖v‖²` in the order nalgebra's `Vector::norm_squared` adds: `0 +` [`LVec::dot_na`]
    /// of `v` with itself.
    #[inline(always)]
    pub fn norm_squared_na(&self) -> T {
        T::splat(0.0) + self.dot_na(self)
    }

    /// `‖v‖` as nalgebra's `Vector::norm` computes it: `√` of [`LVec::norm_squared_na`].
    #[inline(always)]
    pub fn norm_na(&self) -> T {
        self.norm_squared_na().sqrt()
    }

    /// Entry by entry `a` where `m` is set, `b` elsewhere.
    #[inline(always)]
    pub fn select(m: T::Mask, a: &Self, b: &Self) -> Self {
        let mut r = b.0;
        for j in 0..N {
            r[j] = T::select(m, a.0[j], b.0[j]);
        }
        LVec(r)
    }
}

impl<T: Lane, const N: usize> Add for LVec<T, N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let mut r = self.0;
        for j in 0..N {
            r[j] += o.0[j];
        }
        LVec(r)
    }
}

impl<T: Lane, const N: usize> Sub for LVec<T, N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        let mut r = self.0;
        for j in 0..N {
            r[j] -= o.0[j];
        }
        LVec(r)
    }
}

impl<T: Lane, const N: usize> Mul<f64> for LVec<T, N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: f64) -> Self {
        let mut r = self.0;
        for j in 0..N {
            r[j] = r[j] * s;
        }
        LVec(r)
    }
}

impl<T, const N: usize> std::ops::Index<usize> for LVec<T, N> {
    type Output = T;
    #[inline(always)]
    fn index(&self, j: usize) -> &T {
        &self.0[j]
    }
}

impl<T, const N: usize> std::ops::IndexMut<usize> for LVec<T, N> {
    #[inline(always)]
    fn index_mut(&mut self, j: usize) -> &mut T {
        &mut self.0[j]
    }
}

/// An instruction-set level lane code is compiled for: the one a batch runs at
/// (`rled_verify::lanes`, at most [`Level::process`]) and the one out-of-line lane code
/// ([`dispatch`]: the chain's forward dynamics) is dispatched at on this thread
/// ([`level`]). The batch loop is compiled for its level by inlining; a function too large
/// to inline into every stage of every loop dispatches itself. Results never depend on
/// the level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default)]
pub enum Level {
    /// What the build targets (x86-64: SSE2).
    #[default]
    Baseline,
    /// AVX2 and FMA (x86-64-v3).
    Avx2,
    /// AVX-512 (x86-64-v4).
    Avx512,
}

impl Level {
    /// The narrowest group of lanes compiled for this level; a narrower one runs at the
    /// level below ([`Level::for_width`]), with the same bits. Two lanes are one SSE2
    /// register and four one AVX2 register: the wider instruction sets measured no faster
    /// on them (docs/performance.md, "Every width in one session": 2 lanes with AVX2 or
    /// AVX-512 as fast as at baseline or slower, 4 lanes with AVX-512 slower than with
    /// AVX2), and each width and level is a large function to compile.
    pub const fn min_lanes(self) -> usize {
        match self {
            Level::Baseline => 1,
            Level::Avx2 => 4,
            Level::Avx512 => 8,
        }
    }

    /// The widest group compiled for this level: four registers per value (SSE2's 2
    /// lanes, AVX2's 4, AVX-512's 8 per register). Wider groups only spill (a 32-lane
    /// baseline loop would hold each value in 16 registers; AVX2's 32 lanes measured as
    /// its 16), and each one is a large function to compile.
    pub const fn max_lanes(self) -> usize {
        match self {
            Level::Baseline => 8,
            Level::Avx2 => 16,
            Level::Avx512 => 32,
        }
    }

    /// Whether groups of `width` lanes are compiled for this level.
    pub const fn holds(self, width: usize) -> bool {
        self.min_lanes() <= width && width <= self.max_lanes()
    }

    /// The level a group of `width` lanes runs at when `self` is asked: the highest level
    /// at or below `self` that [holds](Level::holds) it (baseline if none does).
    pub const fn for_width(self, width: usize) -> Level {
        match self {
            Level::Avx512 if Level::Avx512.holds(width) => Level::Avx512,
            Level::Avx512 | Level::Avx2 if Level::Avx2.holds(width) => Level::Avx2,
            _ => Level::Baseline,
        }
    }
}

impl Level {
    /// The best the CPU supports.
    pub fn detected() -> Level {
        #[cfg(target_arch = "x86_64")]
        {
            if pulp::x86::V4::try_new().is_some() {
                return Level::Avx512;
            }
            if pulp::x86::V3::try_new().is_some() {
                return Level::Avx2;
            }
        }
        Level::Baseline
    }

    /// The level named by `RLED_SIMD` (`baseline`, `avx2`, `avx512`), if set and known.
    pub fn from_env() -> Option<Level> {
        match std::env::var("RLED_SIMD").ok()?.as_str() {
            "baseline" => Some(Level::Baseline),
            "avx2" => Some(Level::Avx2),
            "avx512" => Some(Level::Avx512),
            _ => None,
        }
    }

    /// The level of this process: the best the CPU supports, capped by `RLED_SIMD` (read
    /// once). Batches run at most at this level; [`level`] is the one a thread's
    /// out-of-line lane code is dispatched at.
    pub fn process() -> Level {
        static PROCESS: std::sync::OnceLock<Level> = std::sync::OnceLock::new();
        *PROCESS.get_or_init(|| {
            let best = Level::detected();
            Level::from_env().map_or(best, |cap| cap.min(best))
        })
    }

    /// The lane width that runs the most trajectories per second at this level
    /// (docs/performance.md: measured at every width).
    pub fn lanes(self) -> usize {
        match self {
            Level::Baseline => 4,
            Level::Avx2 => 16,
            Level::Avx512 => 32,
        }
    }
}

thread_local! {
    static LEVEL: std::cell::Cell<Level> = const { std::cell::Cell::new(Level::Baseline) };
}

/// `f()` with [`dispatch`] at `level` on this thread (the previous level restored after,
/// also if `f` panics).
pub fn at_level<R>(level: Level, f: impl FnOnce() -> R) -> R {
    struct Restore(Level);
    impl Drop for Restore {
        fn drop(&mut self) {
            LEVEL.with(|l| l.set(self.0));
        }
    }
    let _restore = Restore(LEVEL.with(|l| l.replace(level)));
    f()
}

/// This thread's [`Level`] (baseline unless inside [`at_level`]).
pub fn level() -> Level {
    LEVEL.with(|l| l.get())
}

/// `op` compiled for this thread's [`level`] (never above what the CPU supports: below
/// it, the baseline).
#[inline(always)]
pub fn dispatch<Op: pulp::WithSimd>(op: Op) -> Op::Output {
    vectorize_at(level(), op)
}

/// [`dispatch`] of an `op` on groups of `T`: at [`Level::for_width`] of this thread's
/// level, and compiled only for the levels that [hold](Level::holds) `T::WIDTH` (the
/// results do not depend on the level).
#[inline(always)]
pub fn dispatch_lanes<T: Lane, Op: pulp::WithSimd>(op: Op) -> Op::Output {
    #[cfg(target_arch = "x86_64")]
    {
        match level().for_width(T::WIDTH) {
            Level::Avx512 => {
                if const { Level::Avx512.holds(T::WIDTH) } {
                    if let Some(simd) = pulp::x86::V4::try_new() {
                        return pulp::Simd::vectorize(simd, op);
                    }
                }
            }
            Level::Avx2 => {
                if const { Level::Avx2.holds(T::WIDTH) } {
                    if let Some(simd) = pulp::x86::V3::try_new() {
                        return pulp::Simd::vectorize(simd, op);
                    }
                }
            }
            Level::Baseline => {}
        }
    }
    op.with_simd(pulp::Scalar::new())
}

/// `op` compiled for `level` (never above what the CPU supports: below it, the
/// baseline). `pulp` does the feature detection and the `#[target_feature]` call.
#[inline(always)]
pub fn vectorize_at<Op: pulp::WithSimd>(level: Level, op: Op) -> Op::Output {
    #[cfg(target_arch = "x86_64")]
    {
        match level {
            Level::Avx512 => {
                if let Some(simd) = pulp::x86::V4::try_new() {
                    return pulp::Simd::vectorize(simd, op);
                }
            }
            Level::Avx2 => {
                if let Some(simd) = pulp::x86::V3::try_new() {
                    return pulp::Simd::vectorize(simd, op);
                }
            }
            Level::Baseline => {}
        }
    }
    op.with_simd(pulp::Scalar::new())
}

// fdlibm's (musl's) constants, written as in its source: π/2 split into 33-bit pieces and
// tails (`__rem_pio2`), and the minimax polynomials of `__sin` and `__cos` on [−π/4, π/4]
// (|error| < 2⁻⁵⁸). Each literal rounds to the double fdlibm uses.
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const INV_PIO2: f64 = 6.366_197_723_675_813_824_33e-01;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21;
/// `1.5·2⁵²`: adding and subtracting it rounds to the nearest integer (ties to even).
const TOINT: f64 = 1.5 / f64::EPSILON;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const S1: f64 = -1.666_666_666_666_663_243_48e-01;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const S2: f64 = 8.333_333_333_322_489_461_24e-03;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const S3: f64 = -1.984_126_982_985_794_931_34e-04;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const S4: f64 = 2.755_731_370_707_006_767_89e-06;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const S5: f64 = -2.505_076_025_340_686_341_95e-08;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const S6: f64 = 1.589_690_995_211_550_102_21e-10;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const C1: f64 = 4.166_666_666_666_660_190_37e-02;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const C2: f64 = -1.388_888_888_887_410_957_49e-03;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const C3: f64 = 2.480_158_728_947_672_941_78e-05;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const C4: f64 = -2.755_731_435_139_066_330_35e-07;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const C5: f64 = 2.087_572_321_298_174_827_90e-09;
#[allow(clippy::excessive_precision, clippy::approx_constant)]
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// Largest `|x|` reduced here; beyond it (and for non-finite `x`) a lane takes musl's
/// `sincos`, which has the exact reduction. `2¹⁹·π/2`: the quotient `k` then has at most
/// 20 bits, so `k · PIO2_1` and `k · PIO2_2` are exact.
pub const SIN_COS_REDUCED_MAX: f64 = 823_549.6;

/// `(sin x, cos x)` for any [`Lane`] type, accurate to 1 ulp for `|x| ≤`
/// [`SIN_COS_REDUCED_MAX`] (tested against musl's `sincos` within 1 ulp).
///
/// fdlibm's algorithm with every branch replaced by arithmetic or a mask: `k = round(2x/π)`,
/// `x − kπ/2` as a head and a tail from a three-piece `π/2` (Cody–Waite, exact products
/// for `|k| < 2²⁰`), the `__sin`/`__cos` kernels on the reduced argument, and the quadrant
/// `k mod 4` choosing and negating them. Only `+ − ×` on `f64` in a fixed order, so the
/// scalar and every lane width give the same bits on every CPU.
#[inline(always)]
pub fn sin_cos<T: Lane>(x: T) -> (T, T) {
    let (mut sin, mut cos) = sin_cos_reduced(x);
    let reduced = x.abs().le(T::splat(SIN_COS_REDUCED_MAX));
    if !reduced.all() {
        for i in 0..T::WIDTH {
            if !reduced.test(i) {
                let xi = x.lane(i);
                // A non-finite lane (a diverged sample's, every stage until its batch
                // ends) without the call: musl's result, `x − x`, in both. (Out of line
                // and cold, this fallback made the batch about 10 % slower: the live
                // vectors are spilled around the call.)
                #[allow(clippy::eq_op)]
                let (si, ci) = if xi.is_finite() {
                    libm::sincos(xi)
                } else {
                    (xi - xi, xi - xi)
                };
                sin.set_lane(i, si);
                cos.set_lane(i, ci);
            }
        }
    }
    (sin, cos)
}

/// [`sin_cos`] without the range test: the same bits for every lane with
/// `|x| ≤` [`SIN_COS_REDUCED_MAX`], meaningless beyond. For callers that test the range
/// once for many calls (or know it), so that the per-lane fallback's branches stay out of
/// their loops.
#[inline(always)]
pub fn sin_cos_reduced<T: Lane>(x: T) -> (T, T) {
    let kf = (x * INV_PIO2 + TOINT) - TOINT;
    // Reduction: r = x − k·PIO2_1 is exact; then the second and third pieces, carrying
    // the rounding error of r − k·PIO2_2 in the tail (fdlibm's second round).
    let r0 = x - kf * PIO2_1;
    let w0 = kf * PIO2_2;
    let r1 = r0 - w0;
    let w = kf * PIO2_2T - ((r0 - r1) - w0);
    let y0 = r1 - w;
    let y1 = (r1 - y0) - w;
    // Kernels (fdlibm's __sin(y0, y1, 1) and __cos(y0, y1)).
    let z = y0 * y0;
    let zz = z * z;
    let rs = (z * (z * S4 + S3) + S2) + z * zz * (z * S6 + S5);
    let v = z * y0;
    let s = y0 - ((z * (y1 * 0.5 - v * rs) - y1) - v * S1);
    let rc = z * (z * (z * C3 + C2) + C1) + zz * zz * (z * (z * C6 + C5) + C4);
    let hz = z * 0.5;
    let wc = -hz + 1.0;
    let c = wc + (((-wc + 1.0) - hz) + (z * rc - y0 * y1));
    // Quadrant k mod 4 as q = k − 4·round(k/4) ∈ {−2, −1, 0, 1, 2} (exact).
    let q = kf - ((kf * 0.25 + TOINT) - TOINT) * 4.0;
    let one = T::splat(1.0);
    let two = T::splat(2.0);
    let odd_pos = q.eq(one);
    let odd_neg = q.eq(-one);
    let half = q.abs().eq(two);
    let swap = odd_pos | odd_neg;
    let a = T::select(swap, c, s);
    let b = T::select(swap, s, c);
    let sin = T::select(odd_neg | half, -a, a);
    let cos = T::select(odd_pos | half, -b, b);
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Distance in units in the last place between two finite doubles of one sign region.
    fn ulps(a: f64, b: f64) -> u64 {
        let key = |x: f64| {
            let b = x.to_bits() as i64;
            if b < 0 { i64::MIN - b } else { b }
        };
        key(a).abs_diff(key(b))
    }

    fn check(x: f64, worst: &mut u64) {
        let (s, c) = sin_cos(x);
        let (ls, lc) = libm::sincos(x);
        let d = ulps(s, ls).max(ulps(c, lc));
        assert!(
            d <= 1,
            "sin_cos({x:e}) = ({s:e}, {c:e}), libm ({ls:e}, {lc:e}): {d} ulp"
        );
        *worst = (*worst).max(d);
    }

    #[test]
    fn a_width_runs_at_the_highest_level_that_holds_it() {
        // From the definition: the highest level at or below the one asked whose range
        // holds the width, else the baseline; every level holds its own range's ends.
        let levels = [Level::Baseline, Level::Avx2, Level::Avx512];
        for asked in levels {
            assert!(asked.holds(asked.min_lanes()) && asked.holds(asked.max_lanes()));
            for width in [1, 2, 4, 8, 16, 32] {
                let expected = levels
                    .into_iter()
                    .filter(|&l| l <= asked && l.holds(width))
                    .max()
                    .unwrap_or(Level::Baseline);
                assert_eq!(
                    asked.for_width(width),
                    expected,
                    "{width} lanes at {asked:?}"
                );
            }
        }
        // The widths the baseline runs (every width an arm may ask for up to 8) need no
        // other level.
        assert!((1..=8).all(|w| Level::Baseline.holds(w)));
    }

    #[test]
    fn within_one_ulp_of_musl_over_the_reduced_range() {
        // musl's sincos (the `libm` crate) is the reference: < 1 ulp itself.
        let mut rng = ChaCha8Rng::seed_from_u64(16);
        let mut worst = 0;
        for scale in [1e-300, 1e-9, 0.5, 1.0, 4.0, 10.0, 100.0, 1e4, 8e5] {
            for _ in 0..20_000 {
                check((rng.random::<f64>() * 2.0 - 1.0) * scale, &mut worst);
            }
        }
        // Near multiples of π/4 and π/2, where the quadrant switches and the reduced
        // argument cancels.
        for k in -2000i32..=2000 {
            let x = f64::from(k) * std::f64::consts::FRAC_PI_4;
            let mut y = x;
            for _ in 0..4 {
                check(y, &mut worst);
                y = f64::from_bits(y.to_bits() + 1);
            }
            check(f64::from_bits(x.to_bits().wrapping_sub(1)), &mut worst);
        }
        for x in [0.0, -0.0, f64::MIN_POSITIVE, 1e-320, SIN_COS_REDUCED_MAX] {
            check(x, &mut worst);
        }
        assert_eq!(sin_cos(-0.0f64).0.to_bits(), (-0.0f64).to_bits());
        println!("worst: {worst} ulp");
    }

    #[test]
    fn beyond_the_range_and_non_finite_inputs_take_musl() {
        for x in [1e6, -3.3e12, 1e300, f64::MAX] {
            assert_eq!(sin_cos(x), libm::sincos(x));
        }
        // Non-finite inputs skip the call but give musl's NaN, bit for bit.
        let payload = f64::from_bits(0x7ff8_0000_dead_beef);
        for x in [
            f64::NAN,
            -f64::NAN,
            payload,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            let (s, c) = sin_cos(x);
            let (ls, lc) = libm::sincos(x);
            assert!(s.is_nan() && c.is_nan());
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (ls.to_bits(), lc.to_bits()),
                "{x}"
            );
            let (s4, c4) = sin_cos(Lanes([0.5, x, 1e7, x]));
            assert_eq!(
                (s4.0[1].to_bits(), c4.0[3].to_bits()),
                (ls.to_bits(), lc.to_bits())
            );
        }
    }

    #[test]
    fn every_width_gives_the_scalar_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..2000 {
            let xs: [f64; 8] = std::array::from_fn(|i| match i {
                // Mix reduced, large and non-finite inputs in one register.
                6 if rng.random::<f64>() < 0.2 => 1e7 * rng.random::<f64>(),
                7 if rng.random::<f64>() < 0.1 => f64::NAN,
                _ => (rng.random::<f64>() * 2.0 - 1.0) * 50.0,
            });
            let (s8, c8) = sin_cos(Lanes(xs));
            let (s4, c4) = sin_cos(Lanes([xs[0], xs[1], xs[2], xs[3]]));
            let (s2, c2) = sin_cos(Lanes([xs[6], xs[7]]));
            let (r8, q8) = sin_cos_reduced(Lanes(xs));
            for i in 0..8 {
                let (s, c) = sin_cos(xs[i]);
                assert_eq!(s8.0[i].to_bits(), s.to_bits());
                assert_eq!(c8.0[i].to_bits(), c.to_bits());
                // The kernel alone, in range: the same bits.
                if xs[i].abs() <= SIN_COS_REDUCED_MAX {
                    assert_eq!(
                        (r8.0[i].to_bits(), q8.0[i].to_bits()),
                        (s.to_bits(), c.to_bits())
                    );
                }
                if i < 4 {
                    assert_eq!(
                        (s4.0[i].to_bits(), c4.0[i].to_bits()),
                        (s.to_bits(), c.to_bits())
                    );
                }
                if i >= 6 {
                    let j = i - 6;
                    assert_eq!(
                        (s2.0[j].to_bits(), c2.0[j].to_bits()),
                        (s.to_bits(), c.to_bits())
                    );
                }
            }
        }
    }

    fn norms_in_nalgebra_order<const N: usize>(rng: &mut ChaCha8Rng) {
        for _ in 0..200 {
            let v = SVector::<f64, N>::from_fn(|_, _| {
                // Wide magnitudes, so that a different order of the sum would show.
                (rng.random::<f64>() * 2.0 - 1.0) * 10f64.powi(rng.random_range(-8..8))
            });
            let u = SVector::<f64, N>::from_fn(|_, _| {
                (rng.random::<f64>() * 2.0 - 1.0) * 10f64.powi(rng.random_range(-8..8))
            });
            let l = LVec::<f64, N>::splat(&v);
            assert_eq!(
                l.dot_na(&LVec::splat(&u)).to_bits(),
                v.dot(&u).to_bits(),
                "dot, N = {N}"
            );
            assert_eq!(
                l.norm_squared_na().to_bits(),
                v.norm_squared().to_bits(),
                "N = {N}"
            );
            assert_eq!(l.norm_na().to_bits(), v.norm().to_bits(), "N = {N}");
        }
    }

    #[test]
    fn dots_and_norms_are_nalgebras_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        norms_in_nalgebra_order::<1>(&mut rng);
        norms_in_nalgebra_order::<2>(&mut rng);
        norms_in_nalgebra_order::<3>(&mut rng);
        norms_in_nalgebra_order::<4>(&mut rng);
        norms_in_nalgebra_order::<5>(&mut rng);
        norms_in_nalgebra_order::<6>(&mut rng);
        norms_in_nalgebra_order::<7>(&mut rng);
        norms_in_nalgebra_order::<8>(&mut rng);
        norms_in_nalgebra_order::<11>(&mut rng);
        norms_in_nalgebra_order::<17>(&mut rng);
    }

    #[test]
    fn lane_operations_are_the_scalar_operations() {
        let a = Lanes([1.5, -0.0, f64::NAN, 3.0]);
        let b = Lanes([2.0, 0.0, 1.0, f64::INFINITY]);
        for i in 0..4 {
            let (x, y) = (a.0[i], b.0[i]);
            assert_eq!((a / b).0[i].to_bits(), (x / y).to_bits());
            assert_eq!(a.max(b).0[i].to_bits(), x.max(y).to_bits());
            assert_eq!(a.gt(b).test(i), x > y);
            assert_eq!(
                a.clamp(-1.0, 1.0).0[i].to_bits(),
                x.clamp(-1.0, 1.0).to_bits()
            );
        }
        let m = Mask([u64::MAX, 0, u64::MAX, 0]);
        assert_eq!(Lanes::select(m, a, b).0[1].to_bits(), 0.0f64.to_bits());
        assert!(m.any() && !m.all() && (!m).any());
    }
}
