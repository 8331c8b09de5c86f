//! The arm models the simulator is compiled for, in one place (as Drake instantiates its
//! systems on its default scalars): the paper's two-link arm, the vertical two-link arm,
//! and serial chains of 1 to 7 joints (URDF or DH). Each is an implementation of
//! [`Compiled`] below, whose methods are not generic: the closed loop, its lane batches at
//! the widths and levels of the arm's [`Batching`], and the arm's [`TestSystem`] are
//! compiled here, once, and the command line, Python, the tests and the benchmarks call
//! them through [`simulate`], [`simulate_batch`] and [`Compiled::system`]. An arm that is
//! not listed here cannot be simulated; the compiler says so where it is used.

use crate::batching::{Batched, Batching};
use crate::disturbance::Disturbance;
use crate::lanes::{Exec, Runs};
use crate::settings::SimSettings;
use crate::sim::{Plant, RunOptions, RunSummary, Trace};
use crate::system::{ArmSystem, TestSystem};
use rled_synth::chain::SerialChain;
use rled_synth::{Trajectory, TwoLinkHorizontal, TwoLinkVertical, VoltageLaw};

/// An arm model the simulator is compiled for.
pub trait Compiled<const N: usize, const P: usize>: Batched<N, P> + Sync + 'static {
    /// One run of the closed loop: see [`simulate`].
    fn simulate(
        plant: &Plant<Self, N, P>,
        law: &VoltageLaw<Self, N, P>,
        traj: &dyn Trajectory<N>,
        dist: &dyn Disturbance<N>,
        settings: &SimSettings,
        opts: RunOptions,
    ) -> (RunSummary, Option<Trace>);

    /// Runs of one law in lane batches: see [`simulate_batch`].
    fn simulate_batch(
        exec: &Exec,
        plants: &[Plant<Self, N, P>],
        law: &VoltageLaw<Self, N, P>,
        traj: &dyn Trajectory<N>,
        dists: &[&dyn Disturbance<N>],
        settings: &SimSettings,
        opts: RunOptions,
    ) -> Runs;

    /// The closed loop `sys` as a [`TestSystem`] (Monte Carlo, search, tuning).
    fn system(sys: ArmSystem<Self, N, P>) -> Box<dyn TestSystem>;
}

/// Run the closed loop once (docs/method.md, "The sampled-data loop"). The settings must
/// have been validated.
pub fn simulate<A: Compiled<N, P>, const N: usize, const P: usize>(
    plant: &Plant<A, N, P>,
    law: &VoltageLaw<A, N, P>,
    traj: &dyn Trajectory<N>,
    dist: &dyn Disturbance<N>,
    settings: &SimSettings,
    opts: RunOptions,
) -> (RunSummary, Option<Trace>) {
    A::simulate(plant, law, traj, dist, settings, opts)
}

/// [`simulate`] of every `(plants[i], dists[i])`, batched by `exec` into groups of SIMD
/// lanes ([`crate::lanes`]); result `i` is bit for bit the one-sample run, whatever the
/// width and the level.
pub fn simulate_batch<A: Compiled<N, P>, const N: usize, const P: usize>(
    exec: &Exec,
    plants: &[Plant<A, N, P>],
    law: &VoltageLaw<A, N, P>,
    traj: &dyn Trajectory<N>,
    dists: &[&dyn Disturbance<N>],
    settings: &SimSettings,
    opts: RunOptions,
) -> Runs {
    A::simulate_batch(exec, plants, law, traj, dists, settings, opts)
}

/// The instance table: each line an arm type, its `(N, P)` and its [`Batching`].
macro_rules! compiled {
    ($($arm:ty => ($n:literal, $p:literal), $batching:expr;)*) => {$(
        impl Batched<$n, $p> for $arm {
            const BATCHING: Batching = $batching;
        }

        impl Compiled<$n, $p> for $arm {
            fn simulate(
                plant: &Plant<Self, $n, $p>,
                law: &VoltageLaw<Self, $n, $p>,
                traj: &dyn Trajectory<$n>,
                dist: &dyn Disturbance<$n>,
                settings: &SimSettings,
                opts: RunOptions,
            ) -> (RunSummary, Option<Trace>) {
                crate::sim::simulate(plant, law, traj, dist, settings, opts)
            }

            fn simulate_batch(
                exec: &Exec,
                plants: &[Plant<Self, $n, $p>],
                law: &VoltageLaw<Self, $n, $p>,
                traj: &dyn Trajectory<$n>,
                dists: &[&dyn Disturbance<$n>],
                settings: &SimSettings,
                opts: RunOptions,
            ) -> Runs {
                crate::lanes::simulate_batch(exec, plants, law, traj, dists, settings, opts)
            }

            fn system(sys: ArmSystem<Self, $n, $p>) -> Box<dyn TestSystem> {
                Box::new(sys)
            }
        }
    )*};
}

compiled! {
    TwoLinkHorizontal => (2, 5), Batching::CLOSED_FORM;
    // Its lane methods are the trait's defaults (one scalar call per lane).
    TwoLinkVertical => (2, 7), Batching::SCALAR;
    SerialChain<1, 11> => (1, 11), Batching::CHAIN;
    SerialChain<2, 22> => (2, 22), Batching::CHAIN;
    SerialChain<3, 33> => (3, 33), Batching::CHAIN;
    SerialChain<4, 44> => (4, 44), Batching::CHAIN;
    SerialChain<5, 55> => (5, 55), Batching::CHAIN;
    SerialChain<6, 66> => (6, 66), Batching::CHAIN;
    SerialChain<7, 77> => (7, 77), Batching::CHAIN;
}
