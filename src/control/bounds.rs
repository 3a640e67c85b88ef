//! Input bounds `u_min <= u(k) <= u_max`.

use crate::error::{finite, Error, Result};
use crate::lanes::Real;

/// A closed box for the input. The cost (12) is a convex parabola in `u`, so its
/// minimiser over the box is the unconstrained minimiser clipped: bounds keep the
/// law exact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputBounds {
    lo: f64,
    hi: f64,
}

impl InputBounds {
    /// `None` leaves that side open. Rejects non-finite bounds and `u_min > u_max`.
    pub fn new(u_min: Option<f64>, u_max: Option<f64>) -> Result<Self> {
        let lo = u_min
            .map(|v| finite("u_min", v))
            .transpose()?
            .unwrap_or(f64::NEG_INFINITY);
        let hi = u_max
            .map(|v| finite("u_max", v))
            .transpose()?
            .unwrap_or(f64::INFINITY);
        if lo > hi {
            return Err(Error::out_of_range(
                "u_min",
                &format!("<= u_max = {hi}"),
                lo,
            ));
        }
        Ok(InputBounds { lo, hi })
    }

    /// No bounds.
    pub fn unbounded() -> Self {
        InputBounds {
            lo: f64::NEG_INFINITY,
            hi: f64::INFINITY,
        }
    }

    /// `u_min`, if set.
    pub fn lower(&self) -> Option<f64> {
        self.lo.is_finite().then_some(self.lo)
    }

    /// `u_max`, if set.
    pub fn upper(&self) -> Option<f64> {
        self.hi.is_finite().then_some(self.hi)
    }

    /// `u` clipped to the box (NaN stays NaN, so divergence is still detected);
    /// `u` itself when there are no bounds (no compares in the step loop then).
    #[inline(always)]
    pub fn clip<V: Real>(&self, u: V) -> V {
        if self.lo == f64::NEG_INFINITY && self.hi == f64::INFINITY {
            u
        } else {
            u.clip(self.lo, self.hi)
        }
    }
}
