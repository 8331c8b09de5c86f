//! Forward-mode automatic differentiation for the chain's exact rates.
//!
//! A [`Dual`] `a + ε b` (with `ε² = 0`) carries a value and its derivative along one
//! direction. Pushing `θ + ε θ̇`, `θ̇ + ε θ̈` through the same Newton–Euler recursion that
//! computes `C`, `G` or `Φ` gives their time derivatives along the motion in the `ε` part,
//! exact to rounding (no step size). [`Real`] (in [`crate::lanes`]) is what the spatial algebra and the chain's
//! recursions need of a scalar; `f64` and [`Dual`] implement it, and the `f64` code is the
//! monomorphization of the generic code.

use crate::lanes::Real;
use num_traits::{One, Zero};
use std::ops::{Add, AddAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// The dual number `re + ε eps`, `ε² = 0`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Dual {
    /// The value.
    pub re: f64,
    /// The derivative (the `ε` part).
    pub eps: f64,
}

impl Dual {
    /// `re + ε eps`.
    #[inline(always)]
    pub const fn new(re: f64, eps: f64) -> Self {
        Self { re, eps }
    }
}

impl From<f64> for Dual {
    /// A constant: zero derivative.
    #[inline(always)]
    fn from(re: f64) -> Self {
        Self { re, eps: 0.0 }
    }
}

impl Add for Dual {
    type Output = Dual;
    #[inline(always)]
    fn add(self, o: Dual) -> Dual {
        Dual::new(self.re + o.re, self.eps + o.eps)
    }
}

impl Sub for Dual {
    type Output = Dual;
    #[inline(always)]
    fn sub(self, o: Dual) -> Dual {
        Dual::new(self.re - o.re, self.eps - o.eps)
    }
}

impl Mul for Dual {
    type Output = Dual;
    /// `(a + ε b)(c + ε d) = ac + ε (ad + bc)`.
    #[inline(always)]
    fn mul(self, o: Dual) -> Dual {
        Dual::new(self.re * o.re, self.re * o.eps + self.eps * o.re)
    }
}

impl Neg for Dual {
    type Output = Dual;
    #[inline(always)]
    fn neg(self) -> Dual {
        Dual::new(-self.re, -self.eps)
    }
}

impl AddAssign for Dual {
    #[inline(always)]
    fn add_assign(&mut self, o: Dual) {
        *self = *self + o;
    }
}

impl SubAssign for Dual {
    #[inline(always)]
    fn sub_assign(&mut self, o: Dual) {
        *self = *self - o;
    }
}

impl MulAssign for Dual {
    #[inline(always)]
    fn mul_assign(&mut self, o: Dual) {
        *self = *self * o;
    }
}

impl Zero for Dual {
    #[inline(always)]
    fn zero() -> Dual {
        Dual::new(0.0, 0.0)
    }
    #[inline(always)]
    fn is_zero(&self) -> bool {
        self.re == 0.0 && self.eps == 0.0
    }
}

impl One for Dual {
    #[inline(always)]
    fn one() -> Dual {
        Dual::new(1.0, 0.0)
    }
}

impl Real for Dual {
    /// `sin(a + ε b) = sin a + ε b cos a`, `cos(a + ε b) = cos a − ε b sin a`.
    #[inline(always)]
    fn sin_cos(self) -> (Dual, Dual) {
        let (s, c) = crate::lanes::sin_cos(self.re);
        (Dual::new(s, self.eps * c), Dual::new(c, -self.eps * s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn product_and_trigonometry_rules() {
        let (x, y) = (Dual::new(0.7, 2.0), Dual::new(-1.3, 0.5));
        let p = x * y - x + Dual::from(3.0);
        assert_eq!(p.re, 0.7 * -1.3 - 0.7 + 3.0);
        assert_eq!(p.eps, 0.7 * 0.5 + 2.0 * -1.3 - 2.0);
        let (s, c) = x.sin_cos();
        assert_eq!((s.re, c.re), crate::lanes::sin_cos(0.7));
        assert!((s.eps - 2.0 * 0.7f64.cos()).abs() < 1e-15);
        assert!((c.eps + 2.0 * 0.7f64.sin()).abs() < 1e-15);
        assert_eq!(-x, Dual::new(-0.7, -2.0));
        assert!(Dual::zero().is_zero() && !Dual::one().is_zero());
    }
}
