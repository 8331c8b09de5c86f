//! How a model's runs are batched into SIMD lanes ([`crate::lanes`]). A property of the
//! simulator's compiled instances ([`crate::instances`] lists them), not of the model:
//! the arm says what it computes, the instance table how many samples share a pass.

use rled_synth::Arm;

/// How the batches of one arm model run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Batching {
    /// Whether the arm's lane methods (`Arm::forward_dynamics_lanes` and the others) are
    /// lane arithmetic rather than one scalar call per lane. Only then are samples batched
    /// into lanes: otherwise a batch would cost code size and no time.
    pub lanes: bool,
    /// The narrowest and the widest lane groups (powers of two from 2 to 32): each width
    /// is one more copy of the batch loop per instruction set.
    pub widths: (usize, usize),
    /// Whether a batch's loop is compiled for each dispatch level (the closed forms, whose
    /// lane code is inlined into it). `false` for an arm whose lane code is out of line and
    /// dispatches itself ([`rled_synth::lanes::dispatch`], the chains): the loop around it
    /// is then compiled once, for the baseline, which costs little time (the forward
    /// dynamics are most of it) and saves two copies of the loop per width and chain size.
    pub loop_dispatch: bool,
}

impl Batching {
    /// One run at a time: the scalar simulator (an arm without lane arithmetic).
    pub const SCALAR: Batching = Batching {
        lanes: false,
        widths: (2, 32),
        loop_dispatch: true,
    };

    /// A closed form (the paper's arm): lane arithmetic inlined into the batch loop, at
    /// every width each level holds (`Level::holds`).
    pub const CLOSED_FORM: Batching = Batching {
        lanes: true,
        widths: (2, 32),
        loop_dispatch: true,
    };

    /// A serial chain: 8 lanes only, the most trajectories per second at every level,
    /// also for a last group of 4 (16 spills; docs/performance.md, "The chain on lanes"),
    /// and every width is seven more batch loops and 21 more forward dynamics to compile.
    /// The forward dynamics dispatch themselves; the loop around them is baseline code.
    pub const CHAIN: Batching = Batching {
        lanes: true,
        widths: (8, 8),
        loop_dispatch: false,
    };
}

/// An arm model with its batching: implemented for the compiled instances only
/// ([`crate::instances`]).
pub trait Batched<const N: usize, const P: usize>: Arm<N, P> {
    /// How its batches run.
    const BATCHING: Batching;
}
