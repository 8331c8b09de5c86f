//! What the controller reads and what reaches the motors: the measurement model (the
//! joint velocity exact or estimated by a filtered backward difference of the position;
//! position and current exact) and the amplifier (an optional symmetric voltage limit).
//! `[simulation.measurement]` sets both (docs/reference.md).

use super::plant::{X, XL};
use crate::settings::{SimSettings, VelocityMeasurement};
use rled_synth::Vector;
use rled_synth::lanes::{LVec, Lane, LaneMask};

/// The controller's view of the plant at a sampling instant.
pub(super) struct Measured<T, const N: usize> {
    /// Joint angles, rad.
    pub(super) q: LVec<T, N>,
    /// Joint velocities, rad/s.
    pub(super) qd: LVec<T, N>,
    /// Armature currents, A.
    pub(super) i: LVec<T, N>,
}

/// The sensors and amplifiers of a batch, with the estimator's state per lane.
pub(super) struct Sensing<T, const N: usize> {
    ts: f64,
    /// The first-order low-pass gain of the velocity estimate (`None`: exact velocity).
    filter_gain: Option<f64>,
    /// The velocity estimate and the position it differences against.
    qd_est: LVec<T, N>,
    prev_q: LVec<T, N>,
    /// `|v_j| ≤ limit_j`, V.
    v_limit: Option<Vector<N>>,
}

impl<T: Lane, const N: usize> Sensing<T, N> {
    /// The sensors of a run that starts at `x0` (the estimate starts at the true velocity).
    pub(super) fn new(settings: &SimSettings, x0: &X<N>) -> Self {
        let ts = settings.ts;
        let filter_gain = match settings.measurement.velocity {
            VelocityMeasurement::Exact => None,
            VelocityMeasurement::BackwardDifference { cutoff_hz } => {
                Some(1.0 - libm::exp(-2.0 * std::f64::consts::PI * cutoff_hz * ts))
            }
        };
        Sensing {
            ts,
            filter_gain,
            qd_est: LVec::splat(&x0.qd),
            prev_q: LVec::splat(&x0.q),
            v_limit: settings
                .measurement
                .voltage_limit
                .as_ref()
                .map(|l| Vector::<N>::from_column_slice(l)),
        }
    }

    /// What the controller reads in state `x`.
    #[inline(always)]
    pub(super) fn measure(&self, x: &XL<T, N>) -> Measured<T, N> {
        Measured {
            q: x.q,
            qd: self.qd_est,
            i: x.i,
        }
    }

    /// The voltage the amplifiers apply for the law's `v`, and the lanes where it is finite.
    #[inline(always)]
    pub(super) fn actuate(&self, v: &LVec<T, N>) -> (LVec<T, N>, T::Mask) {
        let mut out = *v;
        let mut finite = T::Mask::splat(true);
        for j in 0..N {
            if let Some(lim) = &self.v_limit {
                out[j] = out[j].clamp(-lim[j], lim[j]);
            }
            finite = finite & out[j].is_finite();
        }
        (out, finite)
    }

    /// At the end of a period in state `x`: the estimator's update, for the lanes `alive`.
    #[inline(always)]
    pub(super) fn advance(&mut self, alive: T::Mask, x: &XL<T, N>) {
        self.qd_est = match self.filter_gain {
            None => LVec::select(alive, &x.qd, &self.qd_est),
            Some(a) => {
                let mut est = self.qd_est;
                for j in 0..N {
                    let raw = (x.q[j] - self.prev_q[j]) / self.ts;
                    est[j] = self.qd_est[j] + (raw - self.qd_est[j]) * a;
                }
                LVec::select(alive, &est, &self.qd_est)
            }
        };
        self.prev_q = LVec::select(alive, &x.q, &self.prev_q);
    }
}
