//! Input limits: the box `u_min <= u(k) <= u_max` and the rate limits
//! `du_min <= u(k) - u(k-1) <= du_max`.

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

/// Rate limits `du_min <= u(k) - u(k-1) <= du_max` per sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateLimits {
    down: f64,
    up: f64,
}

impl RateLimits {
    /// `None` when neither limit is given. A given `du_max` must be finite and `> 0`, a
    /// given `du_min` finite and `< 0` (the input can always stay where it is); `du_min`
    /// defaults to `-du_max`, and without `du_max` the rise is open.
    pub fn new(du_min: Option<f64>, du_max: Option<f64>) -> Result<Option<Self>> {
        if let Some(v) = du_max {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::out_of_range("du_max", "a finite number > 0", v));
            }
        }
        if let Some(v) = du_min {
            if !(v.is_finite() && v < 0.0) {
                return Err(Error::out_of_range("du_min", "a finite number < 0", v));
            }
        }
        Ok(match (du_min, du_max) {
            (None, None) => None,
            (down, up) => Some(RateLimits {
                down: down.or(up.map(|v| -v)).unwrap_or(f64::NEG_INFINITY),
                up: up.unwrap_or(f64::INFINITY),
            }),
        })
    }

    /// `du_min` (`-inf` when only the rise is limited).
    pub fn down(&self) -> f64 {
        self.down
    }

    /// `du_max` (`inf` when only the fall is limited).
    pub fn up(&self) -> f64 {
        self.up
    }

    /// `u` clipped to `[u_prev + du_min, u_prev + du_max]` (NaN stays NaN).
    #[inline(always)]
    pub fn clip<V: Real>(&self, u: V, u_prev: V) -> V {
        u.clip_between(u_prev + self.down, u_prev + self.up)
    }
}

/// What the input can do: the box, and optionally the rate limits with the input
/// `u(-1)` before the first sample.
///
/// For a law whose cost is a convex parabola in `u(k)` (the one-step laws), the limited
/// minimiser is the unconstrained one clipped to
/// `[max(u_min, u(k-1) + du_min), min(u_max, u(k-1) + du_max)]`. [`Actuator::limit`]
/// clips to the box first and then to the rate interval around `u(k-1)`: the same
/// whenever the two intersect, which they always do when `u(k-1)` is in the box (the
/// rate interval contains `u(k-1)`). When they do not (`u(k-1)` outside a box that was
/// changed), the input moves toward the box at the full rate: a steering gear cannot
/// move faster than its rate, whatever the stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuator {
    bounds: InputBounds,
    rate: Option<RateLimits>,
    u_prev0: f64,
}

impl Actuator {
    /// Validates the box (see [`InputBounds::new`]), the rate limits (see
    /// [`RateLimits::new`]) and a finite `u_prev0`.
    pub fn new(
        u_min: Option<f64>,
        u_max: Option<f64>,
        du_min: Option<f64>,
        du_max: Option<f64>,
        u_prev0: f64,
    ) -> Result<Self> {
        Ok(Actuator {
            bounds: InputBounds::new(u_min, u_max)?,
            rate: RateLimits::new(du_min, du_max)?,
            u_prev0: finite("u_prev0", u_prev0)?,
        })
    }

    /// The box.
    pub fn bounds(&self) -> InputBounds {
        self.bounds
    }

    /// The rate limits, if any.
    pub fn rate(&self) -> Option<RateLimits> {
        self.rate
    }

    /// `u(-1)`.
    pub fn u_prev0(&self) -> f64 {
        self.u_prev0
    }

    /// The previous input a law must remember at `k = 0`: `u(-1)` when the rate is
    /// limited, else nothing.
    pub fn initial_previous<V: Real>(&self) -> Option<V> {
        self.rate.map(|_| V::splat(self.u_prev0))
    }

    /// `u` limited to the box, then to the rate interval around `u_prev` (see the type's
    /// doc; without rate limits, just the box).
    #[inline(always)]
    pub fn limit<V: Real>(&self, u: V, u_prev: Option<V>) -> V {
        let u = self.bounds.clip(u);
        match (self.rate, u_prev) {
            (Some(rate), Some(prev)) => rate.clip(u, prev),
            _ => u,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Box first, then rate: the clip to the intersection whenever the two meet, and the
    /// full-rate move toward the box when they do not.
    #[test]
    fn limit_is_the_clip_to_the_intersection_or_a_full_rate_move() {
        let act = Actuator::new(Some(-0.5), Some(0.4), Some(-0.05), Some(0.1), 0.0).unwrap();
        let mut grid = Vec::new();
        for i in 0..=40 {
            grid.push(-1.0 + 0.05 * i as f64);
        }
        for &prev in &grid {
            for &u in &grid {
                let got = act.limit(u, Some(prev));
                let (lo, hi) = ((-0.5f64).max(prev - 0.05), 0.4f64.min(prev + 0.1));
                let want = if lo <= hi {
                    u.max(lo).min(hi)
                } else if prev > 0.4 {
                    prev - 0.05
                } else {
                    prev + 0.1
                };
                assert_eq!(got, want, "u = {u}, u_prev = {prev}");
            }
        }
        assert!(act.limit(f64::NAN, Some(0.0)).is_nan());
        assert_eq!(act.initial_previous::<f64>(), Some(0.0));
        let free = Actuator::new(None, None, None, None, 0.3).unwrap();
        assert_eq!(free.limit(7.0, None), 7.0);
        assert_eq!(free.initial_previous::<f64>(), None);
    }

    #[test]
    fn one_sided_and_default_rates() {
        let sym = RateLimits::new(None, Some(0.2)).unwrap().unwrap();
        assert_eq!((sym.down(), sym.up()), (-0.2, 0.2));
        let fall = RateLimits::new(Some(-0.1), None).unwrap().unwrap();
        assert_eq!((fall.down(), fall.up()), (-0.1, f64::INFINITY));
        assert_eq!(RateLimits::new(None, None).unwrap(), None);
        let err = RateLimits::new(Some(0.1), None).unwrap_err().to_string();
        assert_eq!(err, "du_min must be a finite number < 0, got 0.1");
    }
}
