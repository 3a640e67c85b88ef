//! Powers of two that keep a lane's QP (11.3) inside `f64`'s range (docs/theory.md,
//! Section 11.6): the condensed `H` holds `g^2` and the weights, which overflow for
//! `|g|` above about `1e154` or a weight near `f64::MAX`, and vanish for `|g|` below
//! about `1e-154`, where the plan still exists and the one-step law finds its input.
//!
//! The QP is solved in the input `v' = v 2^-input` and for the cost `2^(2 cost) J`:
//! the input columns `b` are scaled by `2^(input + cost)`, the residuals by `2^cost`,
//! the weights by `2^(2 input + 2 cost)` and the box, rate limits, `u(k-1)` and the plan
//! by `2^-input`. Every factor is a power of two, so the scaled problem is the same
//! problem to the last bit wherever no number leaves the normal range, and both
//! exponents are multiples of 256, chosen only when the numbers are that far out: for
//! every plant whose gain is within `2^+-256` (about `1e+-77`) and weights below
//! `2^512` nothing is scaled, and the plans are the ones of the unscaled QP bit for bit.

/// The exponents of a lane's scaling (`0, 0`: none).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct QpScale {
    /// The plan is `2^input` times the QP's variable.
    input: i32,
    /// The cost is scaled by `2^(2 cost)`.
    cost: i32,
}

/// The gain's binary exponent beyond which the input is rescaled.
const GAIN_WINDOW: i32 = 256;
/// The scaled weights' binary exponent beyond which the cost is rescaled.
const WEIGHT_WINDOW: i32 = 512;
/// How far the input's exponent may move from that of the inputs' size.
const INPUT_RANGE: i32 = 768;
/// The exponents move in steps of this (so that a plant scaled by `2^(256 k)` has the
/// unscaled plant's QP, bit for bit).
const STEP: i32 = 256;

impl QpScale {
    /// The scaling for input columns whose largest entry is `gain_max` (`|g|` and the
    /// state's `dPhi/du`), the larger of the two weights, `weight_max`, and inputs of
    /// size `input_max` (the QP's scale: its largest finite limit, `u(k-1)` and the plan;
    /// the input's exponent moves by at most 768, so that these stay normal numbers).
    pub(super) fn of(gain_max: f64, weight_max: f64, input_max: f64) -> QpScale {
        let e = exponent(gain_max);
        let mut input = if e.abs() > GAIN_WINDOW {
            -STEP * (e as f64 / STEP as f64).round() as i32
        } else {
            0
        };
        if input_max > 0.0 && input_max.is_finite() {
            let eu = exponent(input_max);
            let (lo, hi) = (eu - INPUT_RANGE, eu + INPUT_RANGE);
            input = input.clamp(-STEP * (-lo).div_euclid(STEP), STEP * hi.div_euclid(STEP));
        }
        let ew = exponent(weight_max).saturating_add(2 * input);
        let cost = if weight_max > 0.0 && ew > WEIGHT_WINDOW {
            -STEP * (ew as f64 / (2 * STEP) as f64).round() as i32
        } else {
            0
        };
        QpScale { input, cost }
    }

    /// An input column's entry in the QP.
    #[inline(always)]
    pub(super) fn column(self, b: f64) -> f64 {
        ldexp(b, self.input + self.cost)
    }

    /// A residual of the cost in the QP.
    #[inline(always)]
    pub(super) fn residual(self, r: f64) -> f64 {
        ldexp(r, self.cost)
    }

    /// A weight of the cost in the QP.
    #[inline(always)]
    pub(super) fn weight(self, w: f64) -> f64 {
        ldexp(w, 2 * (self.input + self.cost))
    }

    /// An input (a bound, a rate limit, `u(k-1)`, a plan's entry) in the QP's units.
    #[inline(always)]
    pub(super) fn scaled_input(self, u: f64) -> f64 {
        ldexp(u, -self.input)
    }

    /// The QP's variable as an input.
    #[inline(always)]
    pub(super) fn unscaled_input(self, v: f64) -> f64 {
        ldexp(v, self.input)
    }
}

/// The binary exponent of `|x|` (`floor(log2 |x|)` for normal numbers, `-1023` for zero
/// and subnormals, `1024` for infinities and NaN).
fn exponent(x: f64) -> i32 {
    ((x.to_bits() >> 52) & 0x7ff) as i32 - 1023
}

/// `x 2^e`, exact unless the result leaves the normal range; `x` itself for `e = 0`.
#[inline(always)]
fn ldexp(mut x: f64, mut e: i32) -> f64 {
    while e != 0 {
        let step = e.clamp(-1000, 1000);
        x *= f64::from_bits(((step + 1023) as u64) << 52);
        e -= step;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ldexp_is_the_power_of_two_product() {
        for (x, e) in [
            (1.5, 3),
            (1.5, -3),
            (0.7, 1000),
            (3.0e-300, 1020),
            (-2.0, 0),
        ] {
            assert_eq!(ldexp(x, e), x * 2f64.powi(e), "{x} 2^{e}");
        }
        // in two steps, one rounding at the end (into the subnormals)
        let subnormal = f64::from_bits(1 << 28); // 2^-1046
        assert_eq!(
            ldexp(3.0e300, -2046),
            3.0e300 * 2f64.powi(-1000) * subnormal
        );
        assert_eq!(ldexp(1.0, 1023), f64::MAX / (2.0 - f64::EPSILON));
        assert_eq!(ldexp(ldexp(0.3, -1000), 1000), 0.3);
    }

    #[test]
    fn exponent_is_floor_log2() {
        for x in [1.0, 1.9, 2.0, 1e-150, 1e150, 3.0e-300, 1.7e308] {
            assert_eq!(exponent(x), x.log2().floor() as i32, "{x}");
        }
        assert_eq!(exponent(0.0), -1023);
        assert_eq!(exponent(f64::INFINITY), 1024);
    }

    const NONE: QpScale = QpScale { input: 0, cost: 0 };

    #[test]
    fn ordinary_numbers_are_not_scaled() {
        for (g, w) in [(5.5e-6, 0.0), (1e-70, 1e-9), (1e70, 1e100), (1.0, 1e150)] {
            assert_eq!(QpScale::of(g, w, 0.6), NONE, "g {g}, weight {w}");
        }
    }

    #[test]
    fn extreme_numbers_are_brought_into_range() {
        for (g, w) in [
            (1e-160, 0.0),
            (1e160, 0.0),
            (1e-300, 1e-8),
            (1e300, 1e-8),
            (1.0, 1e308),
            (1e-200, f64::MAX),
            (1e200, f64::MAX),
        ] {
            let s = QpScale::of(g, w, 0.6);
            let (gs, ws) = (s.column(g), s.weight(w));
            assert!(gs * gs + ws > 0.0 || g == 0.0, "g {g}, weight {w}: {s:?}");
            assert!((gs * gs + 2.0 * ws).is_finite(), "g {g}, weight {w}: {s:?}");
            // the inputs stay normal numbers: exactly back
            assert!(
                s.scaled_input(0.6).is_normal() && s.scaled_input(1e-3).is_normal(),
                "{s:?}"
            );
            assert_eq!(s.unscaled_input(s.scaled_input(0.35)), 0.35);
        }
        // A plant scaled by 2^-512 has the unscaled plant's QP.
        let s = QpScale::of(5.5e-6 * 2f64.powi(-512), 0.0, 0.6 * 2f64.powi(512));
        assert_eq!(s.column(5.5e-6 * 2f64.powi(-512)), 5.5e-6);
        assert_eq!(s.scaled_input(0.6 * 2f64.powi(512)), 0.6);
    }
}
