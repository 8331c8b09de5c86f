//! The recorder: each sample's outcome (a divergence's time and wording), its trace, the
//! voltage and steady-state error statistics, and the run's summary at the end.

use super::plant::{X, XL};
use super::{L2Figures, Outcome, RunSummary, SteadyState, Trace};
use crate::l2::{L2Maxima, norm_of};
use rled_synth::lanes::{LVec, Lane, LaneMask};
use rled_synth::{ControllerKind, Params, Reference, Vector};

/// What a run's summary states besides its results.
pub(super) struct Setup {
    pub(super) kind: ControllerKind,
    pub(super) gamma: Option<f64>,
    pub(super) ts: f64,
    pub(super) substeps: usize,
    pub(super) horizon: f64,
    pub(super) eps0: f64,
    /// Where the steady-state statistics start, s.
    pub(super) steady_from: f64,
}

/// One sample's outcome and trace.
struct Sample {
    outcome: Outcome,
    diverged_at: Option<f64>,
    reason: Option<String>,
    trace: Option<Trace>,
}

/// The recorder of a batch: one [`Sample`] per lane and the lanes' statistics.
pub(super) struct Recorder<T, const N: usize> {
    samples: Vec<Sample>,
    peak_v: LVec<T, N>,
    ss_max: LVec<T, N>,
    ss_sq: LVec<T, N>,
    ss_n: usize,
}

impl<T: Lane, const N: usize> Recorder<T, N> {
    /// A recorder for `T::WIDTH` samples; with `trace`, rows of `trace_columns(N, p)`
    /// (`p` estimates per row), about `rows` of them.
    pub(super) fn new(trace: bool, p: usize, rows: usize) -> Self {
        Recorder {
            samples: (0..T::WIDTH)
                .map(|_| Sample {
                    outcome: Outcome::Completed,
                    diverged_at: None,
                    reason: None,
                    trace: trace.then(|| Trace {
                        columns: trace_columns(N, p),
                        // Grown as needed beyond 65 536 rows: the capacity is a hint, never an
                        // allocation of the whole (possibly forced, huge) horizon up front.
                        rows: Vec::with_capacity(rows.min(1 << 16)),
                    }),
                })
                .collect(),
            peak_v: LVec::zeros(),
            ss_max: LVec::zeros(),
            ss_sq: LVec::zeros(),
            ss_n: 0,
        }
    }

    /// The lanes of `lanes` diverged at `t`, each for the reason `why(l)`.
    pub(super) fn diverge(&mut self, lanes: T::Mask, t: f64, mut why: impl FnMut(usize) -> String) {
        for l in (0..T::WIDTH).filter(|&l| lanes.test(l)) {
            self.diverge_lane(l, t, why(l));
        }
    }

    /// Lane `l` diverged at `t` for the reason `why`.
    pub(super) fn diverge_lane(&mut self, l: usize, t: f64, why: String) {
        let s = &mut self.samples[l];
        s.outcome = Outcome::Diverged;
        s.diverged_at = Some(t);
        s.reason = Some(why);
    }

    /// The period's voltage `v` and, in the steady state, its tracking error `e`, for the
    /// lanes `alive`.
    #[inline(always)]
    pub(super) fn period(&mut self, alive: T::Mask, v: &LVec<T, N>, e: &LVec<T, N>, steady: bool) {
        for j in 0..N {
            self.peak_v[j] = T::select(alive, self.peak_v[j].max(v[j].abs()), self.peak_v[j]);
            if steady {
                let e = e[j];
                self.ss_max[j] = T::select(alive, self.ss_max[j].max(e.abs()), self.ss_max[j]);
                self.ss_sq[j] = T::select(alive, self.ss_sq[j] + e * e, self.ss_sq[j]);
            }
        }
        if steady {
            self.ss_n += 1;
        }
    }

    /// Lane `l`'s trace row at `t` (state `x`, reference `r`, the law's `η` and the applied
    /// `v`, the disturbance `w`, RAL's estimate), if it keeps a trace.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn trace<const P: usize>(
        &mut self,
        l: usize,
        t: f64,
        x: &X<N>,
        r: &Reference<N>,
        eta: &Vector<N>,
        v: &Vector<N>,
        w: &Vector<N>,
        a_hat: Option<&Params<P>>,
    ) {
        if let Some(tr) = self.samples[l].trace.as_mut() {
            let mut row = Vec::with_capacity(tr.columns.len());
            row.push(t);
            row.extend((x.q - r.q).iter());
            row.extend((x.qd - r.qd).iter());
            row.extend(x.i.iter());
            row.extend(eta.iter());
            row.extend(v.iter());
            row.extend(w.iter());
            if let Some(a) = a_hat {
                row.extend(a.iter());
            }
            tr.rows.push(row);
        }
    }

    /// Every lane's summary and trace, from the final state `x`, the L2 maxima, RAL's
    /// final estimate and the dissipation figures `diss(l)`.
    pub(super) fn finish<const P: usize>(
        self,
        setup: &Setup,
        x: &XL<T, N>,
        l2: &L2Maxima<T>,
        a_hat: &LVec<T, P>,
        diss: impl Fn(usize) -> Option<super::Dissipation>,
    ) -> Vec<(RunSummary, Option<Trace>)> {
        let (gamma, eps0, ss_n) = (setup.gamma, setup.eps0, self.ss_n);
        self.samples
            .into_iter()
            .enumerate()
            .map(|(l, s)| {
                let xl = x.lane(l);
                let zn = norm_of(xl.zz);
                let wn = norm_of(xl.ww);
                let completed = s.outcome == Outcome::Completed;
                let eps0_req = l2.eps0_required.lane(l);
                let summary = RunSummary {
                    controller: setup.kind,
                    gamma,
                    ts: setup.ts,
                    substeps: setup.substeps,
                    horizon: setup.horizon,
                    outcome: s.outcome,
                    diverged_at: s.diverged_at,
                    divergence_reason: s.reason,
                    l2: L2Figures {
                        z_norm: zn,
                        w_norm: wn,
                        ratio: (wn > 0.0).then(|| zn / wn),
                        eps0,
                        eps0_required: gamma.map(|_| eps0_req),
                        gamma_eff: l2.gamma_eff.lane(l),
                        margin_signed: gamma.map(|_| l2.margin_signed.lane(l)),
                        worst_t: l2.worst_t.lane(l),
                    },
                    spec_holds: gamma.map(|_| completed && eps0_req <= eps0),
                    steady_state: SteadyState {
                        from: setup.steady_from,
                        max_abs_e: completed.then(|| self.ss_max.lane(l).iter().copied().collect()),
                        rms_e: completed.then(|| {
                            self.ss_sq
                                .lane(l)
                                .iter()
                                .map(|q| {
                                    if ss_n > 0 {
                                        (q / ss_n as f64).sqrt()
                                    } else {
                                        0.0
                                    }
                                })
                                .collect()
                        }),
                        missing: s
                            .diverged_at
                            .map(|t| format!("the run diverged at t = {t} s")),
                    },
                    peak_voltage: self.peak_v.lane(l).iter().copied().collect(),
                    final_params: (setup.kind == ControllerKind::Ral)
                        .then(|| a_hat.lane(l).iter().copied().collect()),
                    dissipation: diss(l),
                };
                (summary, s.trace)
            })
            .collect()
    }
}

fn trace_columns(n: usize, p: usize) -> Vec<String> {
    let mut c = vec!["t".to_string()];
    for prefix in ["e", "de", "I", "eta", "v", "w"] {
        c.extend((1..=n).map(|i| format!("{prefix}{i}")));
    }
    c.extend((1..=p).map(|i| format!("a_hat{i}")));
    c
}
