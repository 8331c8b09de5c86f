//! Batched runs: how many samples share one pass of the simulator's inner loop (the lane
//! width) and which instruction set that pass is compiled for (chosen at run time).
//!
//! [`Exec::detect`] (the default) is the widest the CPU supports: 8 lanes with AVX-512,
//! 4 with AVX2, 2 otherwise. The results never depend on either choice: lane arithmetic is per-lane
//! IEEE arithmetic without fused multiply-adds and the one transcendental function is
//! written out ([`rled_synth::lanes`]), so every width and every dispatch level gives the
//! bits of the one-sample run (tests check it). `unsafe` stays out of this workspace:
//! `pulp` does the feature detection and the `#[target_feature]` call.
//!
//! `RLED_SIMD=baseline|avx2|avx512` caps the dispatch level (for tests of exactly that
//! claim); `--lanes` on `rled verify` sets the width.

use crate::disturbance::Disturbance;
use crate::settings::SimSettings;
use crate::sim::{Plant, RunOptions, RunSummary, Trace, simulate_lanes};
use rled_synth::lanes::{Lane, Lanes};
use rled_synth::{Arm, Trajectory, VoltageLaw};

/// The instruction set a batch is dispatched to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// What the build targets (x86-64: SSE2).
    Baseline,
    /// AVX2 and FMA (x86-64-v3).
    Avx2,
    /// AVX-512 (x86-64-v4).
    Avx512,
}

impl Isa {
    /// The best the CPU supports.
    pub fn detected() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if pulp::x86::V4::try_new().is_some() {
                return Isa::Avx512;
            }
            if pulp::x86::V3::try_new().is_some() {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }

    /// The level named by `RLED_SIMD` (`baseline`, `avx2`, `avx512`), if set and known.
    pub fn from_env() -> Option<Isa> {
        match std::env::var("RLED_SIMD").ok()?.as_str() {
            "baseline" => Some(Isa::Baseline),
            "avx2" => Some(Isa::Avx2),
            "avx512" => Some(Isa::Avx512),
            _ => None,
        }
    }

    /// The widest lane width worth running at this level: one 512-, 256- or 128-bit
    /// register of `f64`.
    pub fn lanes(self) -> usize {
        match self {
            Isa::Baseline => 2,
            Isa::Avx2 => 4,
            Isa::Avx512 => 8,
        }
    }
}

/// The level of this process: the best the CPU supports, capped by `RLED_SIMD` (read
/// once).
pub fn level() -> Isa {
    static LEVEL: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
    *LEVEL.get_or_init(|| {
        let best = Isa::detected();
        Isa::from_env().map_or(best, |cap| cap.min(best))
    })
}

/// `op` compiled for [`level`]: for code outside a batch that is worth SIMD registers
/// (the disturbances' grids). Its results must not depend on the level, like a batch's.
#[inline(always)]
pub(crate) fn dispatch<Op: pulp::WithSimd>(op: Op) -> Op::Output {
    #[cfg(target_arch = "x86_64")]
    {
        match level() {
            Isa::Avx512 => {
                if let Some(simd) = pulp::x86::V4::try_new() {
                    return pulp::Simd::vectorize(simd, op);
                }
            }
            Isa::Avx2 => {
                if let Some(simd) = pulp::x86::V3::try_new() {
                    return pulp::Simd::vectorize(simd, op);
                }
            }
            Isa::Baseline => {}
        }
    }
    op.with_simd(pulp::Scalar::new())
}

/// How batches of runs execute. The results do not depend on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Exec {
    /// Samples per pass: 1, 2, 4 or 8.
    pub lanes: usize,
    /// Dispatch level (never above what the CPU supports).
    pub isa: Isa,
}

/// The lane widths there are.
pub const WIDTHS: [usize; 4] = [1, 2, 4, 8];

impl Exec {
    /// The default: [`Exec::widest`] (README, Performance: the batch runs 2–2.5× the
    /// trajectories per core of the one-sample loop).
    pub fn detect() -> Exec {
        Exec::widest()
    }

    /// The widest width at the best level the CPU supports, capped by `RLED_SIMD`.
    pub fn widest() -> Exec {
        let best = Isa::detected();
        let isa = Isa::from_env().map_or(best, |cap| cap.min(best));
        Exec {
            lanes: isa.lanes(),
            isa,
        }
    }

    /// One sample at a time, baseline code: the reference path.
    pub fn scalar() -> Exec {
        Exec {
            lanes: 1,
            isa: Isa::Baseline,
        }
    }

    /// The same level with `lanes` samples per pass (`None`: unchanged). `lanes` must be
    /// one of [`WIDTHS`] (the command line checks it).
    pub fn with_lanes(self, lanes: Option<usize>) -> Exec {
        Exec {
            lanes: lanes.unwrap_or(self.lanes),
            ..self
        }
    }
}

/// Runs of one law over samples that differ in the plant's parameters and the disturbance.
struct Batch<'a, A, const N: usize, const P: usize> {
    plants: &'a [Plant<A, N, P>],
    law: &'a VoltageLaw<A, N, P>,
    traj: &'a dyn Trajectory<N>,
    dists: &'a [&'a dyn Disturbance<N>],
    settings: &'a SimSettings,
    opts: RunOptions,
    lanes: usize,
}

type Runs = Vec<(RunSummary, Option<Trace>)>;

impl<A: Arm<N, P>, const N: usize, const P: usize> Batch<'_, A, N, P> {
    /// All samples, `T::WIDTH` at a time; a short last group is padded with copies of
    /// its last sample, whose results are dropped.
    #[inline(always)]
    fn run<T: Lane>(&self) -> Runs {
        let w = T::WIDTH;
        let n = self.plants.len();
        let mut out = Vec::with_capacity(n);
        let mut start = 0;
        while start < n {
            let end = (start + w).min(n);
            let pick = |l: usize| (start + l).min(end - 1);
            let plants: Vec<&Plant<A, N, P>> = (0..w).map(|l| &self.plants[pick(l)]).collect();
            let dists: Vec<&dyn Disturbance<N>> = (0..w).map(|l| self.dists[pick(l)]).collect();
            let runs = simulate_lanes::<T, A, N, P>(
                &plants,
                self.law,
                self.traj,
                &dists,
                self.settings,
                self.opts,
            );
            out.extend(runs.into_iter().take(end - start));
            start = end;
        }
        out
    }
}

impl<A: Arm<N, P>, const N: usize, const P: usize> pulp::WithSimd for Batch<'_, A, N, P> {
    type Output = Runs;
    /// The whole batch, inlined into pulp's `#[target_feature]` function, so that the lane
    /// arithmetic is compiled for the dispatched instruction set.
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Runs {
        match self.lanes {
            2 => self.run::<Lanes<2>>(),
            4 => self.run::<Lanes<4>>(),
            _ => self.run::<Lanes<8>>(),
        }
    }
}

/// [`crate::sim::simulate`] of every `(plants[i], dists[i])`, batched by `exec`: result
/// `i` is bit for bit the one-sample run.
pub fn simulate_batch<A: Arm<N, P>, const N: usize, const P: usize>(
    exec: &Exec,
    plants: &[Plant<A, N, P>],
    law: &VoltageLaw<A, N, P>,
    traj: &dyn Trajectory<N>,
    dists: &[&dyn Disturbance<N>],
    settings: &SimSettings,
    opts: RunOptions,
) -> Runs {
    assert_eq!(plants.len(), dists.len(), "one disturbance per plant");
    if !A::LANE_ARITHMETIC || exec.lanes == 1 {
        // One sample at a time: the scalar simulator itself.
        return plants
            .iter()
            .zip(dists)
            .map(|(p, d)| crate::sim::simulate(p, law, traj, *d, settings, opts))
            .collect();
    }
    let batch = Batch {
        plants,
        law,
        traj,
        dists,
        settings,
        opts,
        lanes: exec.lanes,
    };
    #[cfg(target_arch = "x86_64")]
    {
        match exec.isa {
            Isa::Avx512 => {
                if let Some(simd) = pulp::x86::V4::try_new() {
                    return pulp::Simd::vectorize(simd, batch);
                }
            }
            Isa::Avx2 => {
                if let Some(simd) = pulp::x86::V3::try_new() {
                    return pulp::Simd::vectorize(simd, batch);
                }
            }
            Isa::Baseline => {}
        }
    }
    pulp::WithSimd::with_simd(batch, pulp::Scalar::new())
}
