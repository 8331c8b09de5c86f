//! Batched runs: how many samples share one pass of the simulator's inner loop (the lane
//! width) and which instruction set that pass is compiled for (chosen at run time).
//!
//! [`Exec::detect`] (the default) is the best level the CPU supports at the width that runs
//! the most trajectories per second there ([`Level::lanes`]): 32 lanes with AVX-512 (four
//! `zmm` registers per value, so that four independent dependency chains hide the
//! latency), 16 with AVX2 (four `ymm`), 4 otherwise, within the widths the arm allows
//! ([`crate::batching::Batching::widths`]: 8 for chains) and the level's [`Level::max_lanes`] (four
//! registers per value: 8 at the baseline, 16 with AVX2). A batch runs in groups of that
//! width, its last group at the narrowest allowed width that holds the rest. The results
//! never depend on either choice: lane arithmetic is per-lane IEEE arithmetic without
//! fused multiply-adds and the one transcendental function is written out
//! ([`rled_synth::lanes`]), so every width and every dispatch level gives the bits of the
//! one-sample run (tests check it).
//! `unsafe` stays out of this workspace: `pulp` does the feature detection and the
//! `#[target_feature]` call.
//!
//! `RLED_SIMD=baseline|avx2|avx512` caps the dispatch level (for tests of exactly that
//! claim); `--lanes` on `rled verify` sets the width.

use crate::batching::Batched;
use crate::disturbance::Disturbance;
use crate::settings::SimSettings;
use crate::sim::{Plant, RunOptions, RunSummary, Trace, simulate_lanes};
use rled_synth::lanes::{Lane, Lanes, Level};
use rled_synth::{Trajectory, VoltageLaw};

/// How batches of runs execute. The results do not depend on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Exec {
    /// The most samples per pass: one of [`WIDTHS`].
    pub lanes: usize,
    /// Dispatch level (never above what the CPU supports).
    pub isa: Level,
}

/// The lane widths there are.
pub const WIDTHS: [usize; 6] = [1, 2, 4, 8, 16, 32];

impl Exec {
    /// The default: [`Exec::widest`] (docs/performance.md: trajectories per second at
    /// every width and level).
    pub fn detect() -> Exec {
        Exec::widest()
    }

    /// [`Level::lanes`] at the best level the CPU supports, capped by `RLED_SIMD`.
    pub fn widest() -> Exec {
        let isa = Level::process();
        Exec {
            lanes: isa.lanes(),
            isa,
        }
    }

    /// One sample at a time, baseline code: the reference path.
    pub fn scalar() -> Exec {
        Exec {
            lanes: 1,
            isa: Level::Baseline,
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
}

// By hand: the derives would ask `A: Copy`.
impl<A, const N: usize, const P: usize> Clone for Batch<'_, A, N, P> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<A, const N: usize, const P: usize> Copy for Batch<'_, A, N, P> {}

/// The results of a batch, in input order.
pub type Runs = Vec<(RunSummary, Option<Trace>)>;

/// The width of the next group of a batch when `left` runs remain and `widest` is the
/// most allowed: `widest` while it fills, then the narrowest width that holds the rest
/// (a group costs about its width whatever it holds).
fn group_width(left: usize, widest: usize, narrowest: usize) -> usize {
    if left >= widest {
        widest
    } else {
        left.next_power_of_two().max(narrowest)
    }
}

/// Runs `start .. end` of a batch as one group of `T::WIDTH` lanes, padded with copies of
/// its last run (whose results are dropped).
struct Group<'a, A, T, const N: usize, const P: usize> {
    batch: Batch<'a, A, N, P>,
    start: usize,
    end: usize,
    lanes: std::marker::PhantomData<T>,
}

impl<A: Batched<N, P>, T: Lane, const N: usize, const P: usize> pulp::WithSimd
    for Group<'_, A, T, N, P>
{
    type Output = Runs;
    /// One group, inlined into pulp's `#[target_feature]` function, so that the lane
    /// arithmetic is compiled for the dispatched instruction set (one function per width
    /// and level: one body holding every width costs the compiler far more).
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Runs {
        let (b, start, end) = (&self.batch, self.start, self.end);
        let pick = |l: usize| (start + l).min(end - 1);
        let plants: Vec<&Plant<A, N, P>> = (0..T::WIDTH).map(|l| &b.plants[pick(l)]).collect();
        let dists: Vec<&dyn Disturbance<N>> = (0..T::WIDTH).map(|l| b.dists[pick(l)]).collect();
        let mut runs =
            simulate_lanes::<T, A, N, P>(&plants, b.law, b.traj, &dists, b.settings, b.opts);
        runs.truncate(end - start);
        runs
    }
}

/// `group` compiled for `isa`, which the CPU supports and which holds the group's width
/// ([`Level::for_width`]): the levels that do not hold it are never compiled for it.
#[inline(always)]
fn vectorize_group<A: Batched<N, P>, T: Lane, const N: usize, const P: usize>(
    isa: Level,
    group: Group<'_, A, T, N, P>,
) -> Runs {
    #[cfg(target_arch = "x86_64")]
    match isa {
        Level::Avx512 => {
            if const { Level::Avx512.holds(T::WIDTH) } {
                if let Some(simd) = pulp::x86::V4::try_new() {
                    return pulp::Simd::vectorize(simd, group);
                }
            }
        }
        Level::Avx2 => {
            if const { Level::Avx2.holds(T::WIDTH) } {
                if let Some(simd) = pulp::x86::V3::try_new() {
                    return pulp::Simd::vectorize(simd, group);
                }
            }
        }
        Level::Baseline => {}
    }
    if const { Level::Baseline.holds(T::WIDTH) } {
        return pulp::WithSimd::with_simd(group, pulp::Scalar::new());
    }
    unreachable!("a group of {} lanes at {isa:?}", T::WIDTH)
}

/// [`crate::sim::simulate`] of every `(plants[i], dists[i])`, batched by `exec`: groups of
/// [`group_width`] runs, each dispatched to `exec.isa`; result `i` is bit for bit the
/// one-sample run. Instantiated by [`crate::instances`] only; callers use
/// [`crate::instances::simulate_batch`].
pub(crate) fn simulate_batch<A: Batched<N, P>, const N: usize, const P: usize>(
    exec: &Exec,
    plants: &[Plant<A, N, P>],
    law: &VoltageLaw<A, N, P>,
    traj: &dyn Trajectory<N>,
    dists: &[&dyn Disturbance<N>],
    settings: &SimSettings,
    opts: RunOptions,
) -> Runs {
    assert_eq!(plants.len(), dists.len(), "one disturbance per plant");
    if !A::BATCHING.lanes || exec.lanes == 1 {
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
    };
    fn at<A: Batched<N, P>, T: Lane, const N: usize, const P: usize>(
        isa: Level,
        batch: Batch<'_, A, N, P>,
        start: usize,
        end: usize,
    ) -> Runs {
        let group = Group::<A, T, N, P> {
            batch,
            start,
            end,
            lanes: std::marker::PhantomData,
        };
        let isa = isa.for_width(T::WIDTH);
        // The arm's out-of-line lane code (the chains) dispatches itself at this level;
        // the loop around it is then compiled once (`Batching::loop_dispatch`).
        rled_synth::lanes::at_level(isa, || {
            if const { A::BATCHING.loop_dispatch } {
                vectorize_group(isa, group)
            } else {
                pulp::WithSimd::with_simd(group, pulp::Scalar::new())
            }
        })
    }
    // The level the CPU has (`Exec` may ask for more), and its widest compiled group.
    let isa = exec.isa.min(Level::detected());
    let lanes = exec.lanes.min(isa.max_lanes());
    let n = plants.len();
    let mut out = Vec::with_capacity(n);
    let mut start = 0;
    while start < n {
        if n - start == 1 {
            // A last run alone: the scalar simulator, not a group padded to the arm's
            // narrowest width (8 for a chain: 4.6 times one run at baseline).
            let (p, d) = (&plants[start], dists[start]);
            out.push(crate::sim::simulate(p, law, traj, d, settings, opts));
            break;
        }
        let (narrowest, widest) = A::BATCHING.widths;
        let w = group_width(n - start, lanes.clamp(narrowest, widest), narrowest);
        let end = (start + w).min(n);
        // Only the arm's widths are compiled (`const` conditions: the others are never
        // instantiated), each for the levels that hold it (`vectorize_group`).
        out.extend(if w == 2 && const { A::BATCHING.widths.0 <= 2 } {
            at::<A, Lanes<2>, N, P>(isa, batch, start, end)
        } else if w == 4 && const { A::BATCHING.widths.0 <= 4 && A::BATCHING.widths.1 >= 4 } {
            at::<A, Lanes<4>, N, P>(isa, batch, start, end)
        } else if w == 8 && const { A::BATCHING.widths.0 <= 8 && A::BATCHING.widths.1 >= 8 } {
            at::<A, Lanes<8>, N, P>(isa, batch, start, end)
        } else if w == 16 && const { A::BATCHING.widths.0 <= 16 && A::BATCHING.widths.1 >= 16 } {
            at::<A, Lanes<16>, N, P>(isa, batch, start, end)
        } else if const { A::BATCHING.widths.1 >= 32 } {
            at::<A, Lanes<32>, N, P>(isa, batch, start, end)
        } else {
            unreachable!("group width {w} outside the arm's {:?}", A::BATCHING.widths)
        });
        start = end;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The groups of a batch cover it exactly, each at a compiled width, all but the last
    /// at the widest, and the last padded by less than its own width's half.
    #[test]
    fn groups_cover_a_batch_with_little_padding() {
        for widest in WIDTHS.into_iter().filter(|&w| w >= 2) {
            for n in 1..=3 * widest + 1 {
                let (mut start, mut groups) = (0, Vec::new());
                while start < n {
                    let w = group_width(n - start, widest, 2);
                    groups.push((w, (start + w).min(n) - start));
                    start += w.min(n - start);
                }
                let (last, init) = groups.split_last().expect("n > 0");
                assert!(
                    init.iter().all(|&(w, k)| w == widest && k == w),
                    "{n}/{widest}"
                );
                assert!(WIDTHS.contains(&last.0) && last.0 <= widest);
                assert!(last.1 == last.0 || last.1 > last.0 / 2 || last.0 == 2);
                assert_eq!(groups.iter().map(|g| g.1).sum::<usize>(), n);
            }
        }
    }
}
