//! The L2 accounting every simulated loop shares — the arm's, the linear plants' and the
//! first-order system's (docs/method.md, "L2 accounting") — and the RK4 weights they
//! integrate with.
//!
//! A run integrates `∫₀ᵗ ‖z‖²` and `∫₀ᵗ ‖w‖²` with the state, by the same RK4 step, and
//! after every substep updates the running maxima over prefixes `T` of
//! `‖z‖_T − γ‖w‖_T` (the signed margin, and its positive part `eps0_required`) and of
//! `(‖z‖_T − ε0)⁺ / ‖w‖_T` where `‖w‖_T > 0` (`gamma_eff`). Written once over the lane
//! type: `f64` is one run, [`rled_synth::lanes::Lanes`] several side by side, each lane
//! the one-run bits.

use rled_synth::lanes::Lane;
use std::ops::{Add, Mul};

/// One RK4 step's combination `x + (k1 + 2 (k2 + k3) + k4) · h/6` (`h6 = h / 6`), for a
/// number, a lane or a vector of either.
#[inline(always)]
pub fn rk4_combine<V>(x: V, k1: V, k2: V, k3: V, k4: V, h6: f64) -> V
where
    V: Copy + Add<Output = V> + Mul<f64, Output = V>,
{
    x + (k1 + (k2 + k3) * 2.0 + k4) * h6
}

/// `‖x‖_T` from the quadrature `∫₀ᵀ ‖x‖²` (negative rounding clamped to zero).
#[inline(always)]
pub fn norm_of<T: Lane>(integral: T) -> T {
    integral.max(T::splat(0.0)).sqrt()
}

/// The running maxima of a run's L2 figures over the prefixes seen so far.
#[derive(Debug, Clone, Copy)]
pub struct L2Maxima<T> {
    /// `max_T (‖z‖_T − γ‖w‖_T)⁺` (stays 0 without γ).
    pub eps0_required: T,
    /// `max_T (‖z‖_T − γ‖w‖_T)` (−∞ without γ).
    pub margin_signed: T,
    /// `max_T (‖z‖_T − ε0)⁺ / ‖w‖_T` over the prefixes with `‖w‖_T > 0`.
    pub gamma_eff: T,
    /// The prefix length (s) at which `eps0_required` (without γ: `gamma_eff`) peaks.
    pub worst_t: T,
}

impl<T: Lane> Default for L2Maxima<T> {
    fn default() -> Self {
        let zero = T::splat(0.0);
        L2Maxima {
            eps0_required: zero,
            margin_signed: T::splat(f64::NEG_INFINITY),
            gamma_eff: zero,
            worst_t: zero,
        }
    }
}

impl<T: Lane> L2Maxima<T> {
    /// After the substep that ends at `t1`, with the quadratures `zz = ∫₀^{t1} ‖z‖²` and
    /// `ww = ∫₀^{t1} ‖w‖²`; lanes outside `alive` keep their values.
    #[inline(always)]
    pub fn update(&mut self, alive: T::Mask, zz: T, ww: T, t1: f64, gamma: Option<f64>, eps0: f64) {
        let zero = T::splat(0.0);
        let zn = norm_of(zz);
        let wn = norm_of(ww);
        let t1l = T::splat(t1);
        if let Some(g) = gamma {
            let d = zn - wn * g;
            self.margin_signed = T::select(alive, self.margin_signed.max(d), self.margin_signed);
            let m = alive & d.gt(self.eps0_required);
            self.eps0_required = T::select(m, d, self.eps0_required);
            self.worst_t = T::select(m, t1l, self.worst_t);
        }
        let ge = (zn - eps0).max(zero) / wn;
        let m = alive & wn.gt(zero) & ge.gt(self.gamma_eff);
        self.gamma_eff = T::select(m, ge, self.gamma_eff);
        if gamma.is_none() {
            self.worst_t = T::select(m, t1l, self.worst_t);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rled_synth::lanes::Lanes;

    /// The maxima of a known sequence of prefix norms, by hand.
    #[test]
    fn maxima_follow_the_definitions() {
        let mut m = L2Maxima::<f64>::default();
        // (‖z‖_T, ‖w‖_T) = (1, 0), (2, 1), (2.5, 2), γ = 1, ε0 = 0.5.
        for (k, (z, w)) in [(1.0f64, 0.0f64), (2.0, 1.0), (2.5, 2.0)]
            .iter()
            .enumerate()
        {
            m.update(true, z * z, w * w, k as f64 + 1.0, Some(1.0), 0.5);
        }
        assert_eq!(m.eps0_required, 1.0); // max(1 − 0, 2 − 1, 2.5 − 2)
        assert_eq!(m.margin_signed, 1.0);
        assert_eq!(m.worst_t, 1.0); // the first prefix reaching it
        assert_eq!(m.gamma_eff, 1.5); // max((2 − 0.5)/1, (2.5 − 0.5)/2); T = 1 has ‖w‖ = 0
    }

    /// A dead lane keeps its maxima; each live lane is the one-run update bit for bit.
    #[test]
    fn lanes_are_the_one_run_update() {
        let z = [0.3, 2.0, 5.0, 1e-3];
        let w = [1.0, 0.5, 0.0, 2.0];
        let mut one = [L2Maxima::<f64>::default(); 4];
        let mut four = L2Maxima::<Lanes<4>>::default();
        let alive = rled_synth::lanes::Mask([u64::MAX, u64::MAX, u64::MAX, 0]);
        four.update(alive, Lanes(z), Lanes(w), 0.1, Some(0.7), 0.2);
        for l in 0..4 {
            one[l].update(l < 3, z[l], w[l], 0.1, Some(0.7), 0.2);
            assert_eq!(
                four.eps0_required.0[l].to_bits(),
                one[l].eps0_required.to_bits()
            );
            assert_eq!(
                four.margin_signed.0[l].to_bits(),
                one[l].margin_signed.to_bits()
            );
            assert_eq!(four.gamma_eff.0[l].to_bits(), one[l].gamma_eff.to_bits());
            assert_eq!(four.worst_t.0[l].to_bits(), one[l].worst_t.to_bits());
        }
        assert_eq!(four.margin_signed.0[3], f64::NEG_INFINITY);
    }

    #[test]
    fn rk4_combine_is_the_classical_weights() {
        // x' = 1: every stage 1, so x(h) = x + h (h = 0.75: exact in binary).
        assert_eq!(rk4_combine(2.0, 1.0, 1.0, 1.0, 1.0, 0.75 / 6.0), 2.75);
        // x' = 3t² from t = 0 (stages 0, 3h²/4, 3h²/4, 3h²): Simpson's rule, exact for
        // cubics, gives x + h³.
        let h = 0.5f64;
        let x1 = rk4_combine(1.0, 0.0, 0.75 * h * h, 0.75 * h * h, 3.0 * h * h, h / 6.0);
        assert!((x1 - (1.0 + h * h * h)).abs() < 1e-15, "{x1}");
    }
}
