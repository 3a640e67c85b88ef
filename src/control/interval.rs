//! Intervals of allowed parameter values, stated once: the validation uses them and
//! the bindings export them (so the Python side checks the same ranges).

use std::fmt;

use crate::error::{Error, Result};

/// An interval of the real line, each end open or closed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// Whether `lo` itself is allowed.
    pub lo_closed: bool,
    /// Whether `hi` itself is allowed.
    pub hi_closed: bool,
}

impl Interval {
    /// `(lo, hi)`.
    pub const fn open(lo: f64, hi: f64) -> Self {
        Interval {
            lo,
            hi,
            lo_closed: false,
            hi_closed: false,
        }
    }

    /// `[lo, hi)`.
    pub const fn closed_open(lo: f64, hi: f64) -> Self {
        Interval {
            lo,
            hi,
            lo_closed: true,
            hi_closed: false,
        }
    }

    /// Whether `v` lies in the interval (NaN never does).
    pub fn contains(&self, v: f64) -> bool {
        let above = if self.lo_closed {
            v >= self.lo
        } else {
            v > self.lo
        };
        let below = if self.hi_closed {
            v <= self.hi
        } else {
            v < self.hi
        };
        above && below
    }

    /// `v`, or an error naming `name` and the interval.
    pub fn check(&self, name: &str, v: f64) -> Result<f64> {
        if self.contains(v) {
            Ok(v)
        } else {
            Err(Error::out_of_range(name, &format!("in {self}"), v))
        }
    }
}

impl fmt::Display for Interval {
    /// `the open interval (-1, 1)`, `the interval [0, 1)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let open = !self.lo_closed && !self.hi_closed;
        write!(
            f,
            "the {}interval {}{}, {}{}",
            if open { "open " } else { "" },
            if self.lo_closed { '[' } else { '(' },
            self.lo,
            self.hi,
            if self.hi_closed { ']' } else { ')' },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_are_open_or_closed_as_declared() {
        let open = Interval::open(-1.0, 1.0);
        assert!(open.contains(0.999) && open.contains(-0.999));
        assert!(!open.contains(1.0) && !open.contains(-1.0) && !open.contains(f64::NAN));
        let half = Interval::closed_open(0.0, 1.0);
        assert!(half.contains(0.0) && !half.contains(1.0) && !half.contains(-1e-300));
        assert_eq!(open.to_string(), "the open interval (-1, 1)");
        assert_eq!(half.to_string(), "the interval [0, 1)");
        let err = half.check("sigma", 1.0).unwrap_err().to_string();
        assert_eq!(err, "sigma must be in the interval [0, 1), got 1");
    }
}
