//! What the loop does not control, on one period's stage grid: the reference position and
//! velocity (the same in every lane) and each lane's disturbance, at the `2·substeps + 1`
//! stage times `t_k + j·h/2`.

use super::plant::Exo;
use crate::disturbance::{Disturbance, GridPlan};
use rled_synth::lanes::{LVec, Lane, LaneMask};
use rled_synth::{Trajectory, Vector};

/// The stage grids of a batch.
pub(super) struct ExoGrids<'a, T, const N: usize> {
    traj: &'a dyn Trajectory<N>,
    half_step: f64,
    /// The reference `(θd, θ̇d)` at the stage times.
    pub(super) reference: Vec<(Vector<N>, Vector<N>)>,
    /// Each grid's disturbance values (only the lanes that own one are filled).
    w_grids: Vec<Vec<Vector<N>>>,
    /// Lanes given the same disturbance (one object: the benchmarks' and the sensitivity
    /// re-runs' shared `w`) share its grid, lane `shared[l]`'s, computed once.
    shared: Vec<usize>,
    /// The lanes that read lane `l`'s grid, as bits.
    readers: Vec<u64>,
    /// Each grid's plan (the work that does not depend on the period, done once).
    plans: Vec<Option<Box<dyn GridPlan<N> + 'a>>>,
    /// The stage values as the plant reads them.
    pub(super) exo: Vec<Exo<T, N>>,
}

impl<'a, T: Lane, const N: usize> ExoGrids<'a, T, N> {
    /// The grids of `dists` (one per lane) and `traj` for substeps of `h`.
    pub(super) fn new(
        traj: &'a dyn Trajectory<N>,
        dists: &[&'a dyn Disturbance<N>],
        h: f64,
        substeps: usize,
    ) -> Self {
        let width = T::WIDTH;
        let n_grid = 2 * substeps + 1;
        let shared: Vec<usize> = (0..width)
            .map(|l| {
                (0..l)
                    .find(|&m| std::ptr::addr_eq(dists[m], dists[l]))
                    .unwrap_or(l)
            })
            .collect();
        let mut readers = vec![0u64; width];
        for (l, &r) in shared.iter().enumerate() {
            readers[r] |= 1 << l;
        }
        let plans = (0..width)
            .map(|l| (shared[l] == l).then(|| dists[l].grid_plan(0.5 * h, n_grid)))
            .collect();
        ExoGrids {
            traj,
            half_step: 0.5 * h,
            reference: vec![(Vector::<N>::zeros(), Vector::<N>::zeros()); n_grid],
            w_grids: vec![vec![Vector::<N>::zeros(); n_grid]; width],
            shared,
            readers,
            plans,
            exo: vec![
                Exo {
                    q: Vector::<N>::zeros(),
                    qd: Vector::<N>::zeros(),
                    w: LVec::<T, N>::zeros(),
                };
                n_grid
            ],
        }
    }

    /// The grids of the period that starts at `t_k`; a disturbance only the lanes outside
    /// `alive` read is not evaluated.
    pub(super) fn period(&mut self, t_k: f64, alive: T::Mask) {
        let width = T::WIDTH;
        self.traj
            .position_velocity_grid(t_k, self.half_step, &mut self.reference);
        let alive_bits = (0..width).fold(0u64, |b, l| b | (u64::from(alive.test(l)) << l));
        for l in 0..width {
            let wanted = self.readers[l] & alive_bits != 0;
            if let Some(plan) = self.plans[l].as_mut().filter(|_| wanted) {
                plan.eval(t_k, &mut self.w_grids[l]);
            }
        }
        for (j, e) in self.exo.iter_mut().enumerate() {
            (e.q, e.qd) = self.reference[j];
            for l in 0..width {
                e.w.set_lane(l, &self.w_grids[self.shared[l]][j]);
            }
        }
    }

    /// Lane `l`'s disturbance at stage `j` of the period.
    pub(super) fn w(&self, l: usize, j: usize) -> &Vector<N> {
        &self.w_grids[self.shared[l]][j]
    }
}
