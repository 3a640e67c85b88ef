//! Forward-mode automatic differentiation: a dual number carries a value and its
//! derivatives along `N` directions, and implements [`Real`], so every plant's own
//! generic equations (`Plant<V>` for `V: Real`: the built-in models, expression plants,
//! state-space plants with their Runge-Kutta substeps) evaluated over it give the exact
//! Jacobian of their map, with no new code per plant (`docs/theory.md`, section 15.4).
//!
//! The value is computed by the same `f64` operations in the same order as over `f64`,
//! so it has the same bits; the derivatives follow the chain rule of each operation.

use std::ops::{Add, Div, Mul, Neg, Sub};

use crate::lanes::{sign, Real};

/// How many directions one evaluation differentiates along (one 256-bit register of
/// derivatives): the ship with its disturbance state (3) in one pass, larger models in
/// several.
pub const DIRECTIONS: usize = 4;

/// `v + sum_i d_i e_i` with `e_i^2 = e_i e_j = 0`: a value and its derivatives along
/// `N` directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual<const N: usize = DIRECTIONS> {
    /// The value.
    pub v: f64,
    /// The derivatives of the value along each direction.
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// A constant (every derivative 0).
    #[inline(always)]
    pub fn constant(v: f64) -> Self {
        Dual { v, d: [0.0; N] }
    }

    /// The variable seeded along direction `i` (its derivative 1 there, 0 elsewhere;
    /// no direction for `i >= N`).
    #[inline(always)]
    pub fn variable(v: f64, i: usize) -> Self {
        let mut d = [0.0; N];
        if let Some(di) = d.get_mut(i) {
            *di = 1.0;
        }
        Dual { v, d }
    }

    /// `f(v)` with derivative `f'(v)`: each derivative times `f'(v)`, a zero derivative
    /// staying 0 where `f'(v)` is infinite (`sqrt(0)` of a constant).
    #[inline(always)]
    fn chain(self, v: f64, slope: f64) -> Self {
        let mut d = [0.0; N];
        for (o, &di) in d.iter_mut().zip(self.d.iter()) {
            *o = if di == 0.0 { 0.0 } else { di * slope };
        }
        Dual { v, d }
    }

    /// `a d_self + b d_other`, zero derivatives staying 0 (as [`Dual::chain`]).
    #[inline(always)]
    fn combine(self, a: f64, other: Self, b: f64, v: f64) -> Self {
        let (x, y) = (self.chain(v, a), other.chain(v, b));
        let mut d = x.d;
        for (o, &yi) in d.iter_mut().zip(y.d.iter()) {
            *o += yi;
        }
        Dual { v, d }
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, rhs: Self) -> Self {
        let mut d = self.d;
        for (o, &r) in d.iter_mut().zip(rhs.d.iter()) {
            *o += r;
        }
        Dual {
            v: self.v + rhs.v,
            d,
        }
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, rhs: Self) -> Self {
        let mut d = self.d;
        for (o, &r) in d.iter_mut().zip(rhs.d.iter()) {
            *o -= r;
        }
        Dual {
            v: self.v - rhs.v,
            d,
        }
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, rhs: Self) -> Self {
        let mut d = [0.0; N];
        for ((o, &a), &b) in d.iter_mut().zip(self.d.iter()).zip(rhs.d.iter()) {
            *o = a * rhs.v + b * self.v;
        }
        Dual {
            v: self.v * rhs.v,
            d,
        }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    /// `(a / b)' = (a' - (a / b) b') / b`.
    #[inline(always)]
    fn div(self, rhs: Self) -> Self {
        let q = self.v / rhs.v;
        let mut d = [0.0; N];
        for ((o, &a), &b) in d.iter_mut().zip(self.d.iter()).zip(rhs.d.iter()) {
            *o = (a - q * b) / rhs.v;
        }
        Dual { v: q, d }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Dual {
            v: -self.v,
            d: self.d.map(|x| -x),
        }
    }
}

impl<const N: usize> Add<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, rhs: f64) -> Self {
        Dual {
            v: self.v + rhs,
            d: self.d,
        }
    }
}

impl<const N: usize> Sub<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, rhs: f64) -> Self {
        Dual {
            v: self.v - rhs,
            d: self.d,
        }
    }
}

impl<const N: usize> Mul<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, rhs: f64) -> Self {
        Dual {
            v: self.v * rhs,
            d: self.d.map(|x| x * rhs),
        }
    }
}

impl<const N: usize> Div<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, rhs: f64) -> Self {
        Dual {
            v: self.v / rhs,
            d: self.d.map(|x| x / rhs),
        }
    }
}

impl<const N: usize> Real for Dual<N> {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Dual::constant(v)
    }
    /// One run (its derivatives are not runs).
    const WIDTH: usize = 1;
    const PLAIN: bool = false;
    #[inline(always)]
    fn lane(&self, _l: usize) -> f64 {
        self.v
    }
    /// Sets the value, as a constant.
    #[inline(always)]
    fn set_lane(&mut self, _l: usize, v: f64) {
        *self = Dual::constant(v);
    }
    #[inline(always)]
    fn sin(self) -> Self {
        self.chain(self.v.sin(), self.v.cos())
    }
    #[inline(always)]
    fn cos(self) -> Self {
        self.chain(self.v.cos(), -self.v.sin())
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        let t = self.v.tanh();
        self.chain(t, 1.0 - t * t)
    }
    #[inline(always)]
    fn tan(self) -> Self {
        let t = self.v.tan();
        self.chain(t, 1.0 + t * t)
    }
    #[inline(always)]
    fn asin(self) -> Self {
        self.chain(self.v.asin(), 1.0 / (1.0 - self.v * self.v).sqrt())
    }
    #[inline(always)]
    fn acos(self) -> Self {
        self.chain(self.v.acos(), -1.0 / (1.0 - self.v * self.v).sqrt())
    }
    #[inline(always)]
    fn atan(self) -> Self {
        self.chain(self.v.atan(), 1.0 / (1.0 + self.v * self.v))
    }
    #[inline(always)]
    fn sinh(self) -> Self {
        self.chain(self.v.sinh(), self.v.cosh())
    }
    #[inline(always)]
    fn cosh(self) -> Self {
        self.chain(self.v.cosh(), self.v.sinh())
    }
    #[inline(always)]
    fn exp(self) -> Self {
        let e = self.v.exp();
        self.chain(e, e)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        self.chain(self.v.ln(), 1.0 / self.v)
    }
    /// `d atan2(y, x) = (x dy - y dx) / (x^2 + y^2)`.
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        let r2 = x.v * x.v + self.v * self.v;
        self.combine(x.v / r2, x, -self.v / r2, self.v.atan2(x.v))
    }
    /// `d (a^e) = e a^(e-1) da + a^e ln(a) de` (each term only where its direction moves).
    #[inline(always)]
    fn powf(self, e: Self) -> Self {
        let p = self.v.powf(e.v);
        self.combine(e.v * self.v.powf(e.v - 1.0), e, p * self.v.ln(), p)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        // As `f64::min`: the other one where either is NaN.
        if self.v.is_nan() || other.v < self.v {
            other
        } else {
            self
        }
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.chain(self.v.abs(), sign(self.v))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        self.chain(s, 0.5 / s)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        if self.v.is_nan() || other.v > self.v {
            other
        } else {
            self
        }
    }
    #[inline(always)]
    fn negative_indicator(self) -> Self {
        Dual::constant(self.v.negative_indicator())
    }
    #[inline(always)]
    fn if_less(self, t: Self, a: Self, b: Self) -> Self {
        if self.v < t.v {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn sign(self) -> Self {
        Dual::constant(sign(self.v))
    }
    /// The bound where clipped (a constant there), else the value itself.
    #[inline(always)]
    fn clip(self, lo: f64, hi: f64) -> Self {
        self.clip_between(Dual::constant(lo), Dual::constant(hi))
    }
    #[inline(always)]
    fn clip_between(self, lo: Self, hi: Self) -> Self {
        if self.v < lo.v {
            lo
        } else if self.v > hi.v {
            hi
        } else {
            self
        }
    }
    /// The value fused as over `f64`; `d (x a + b) = a dx + x da + db`.
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        let mut d = b.d;
        for ((o, &x), &y) in d.iter_mut().zip(self.d.iter()).zip(a.d.iter()) {
            *o += x * a.v + y * self.v;
        }
        Dual {
            v: self.v.mul_add(a.v, b.v),
            d,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The derivative along direction 0 of `f` at `x`, and its value.
    fn derivative(f: impl Fn(Dual<1>) -> Dual<1>, x: f64) -> (f64, f64) {
        let out = f(Dual::variable(x, 0));
        (out.v, out.d[0])
    }

    /// A function's name, its dual and f64 forms, and its derivative at the test point.
    type Case = (&'static str, fn(Dual<1>) -> Dual<1>, fn(f64) -> f64, f64);

    #[test]
    fn each_function_has_its_closed_form_derivative_and_the_f64_value() {
        let x = 0.37_f64;
        let cases: [Case; 12] = [
            ("sin", |a| a.sin(), f64::sin, x.cos()),
            ("cos", |a| a.cos(), f64::cos, -x.sin()),
            ("tan", |a| a.tan(), f64::tan, 1.0 / (x.cos() * x.cos())),
            ("tanh", |a| a.tanh(), f64::tanh, 1.0 / (x.cosh() * x.cosh())),
            ("asin", |a| a.asin(), f64::asin, 1.0 / (1.0 - x * x).sqrt()),
            ("acos", |a| a.acos(), f64::acos, -1.0 / (1.0 - x * x).sqrt()),
            ("atan", |a| a.atan(), f64::atan, 1.0 / (1.0 + x * x)),
            ("sinh", |a| a.sinh(), f64::sinh, x.cosh()),
            ("cosh", |a| a.cosh(), f64::cosh, x.sinh()),
            ("exp", |a| a.exp(), f64::exp, x.exp()),
            ("ln", |a| a.ln(), f64::ln, 1.0 / x),
            ("sqrt", |a| a.sqrt(), f64::sqrt, 0.5 / x.sqrt()),
        ];
        for (name, dual, plain, slope) in cases {
            let (v, d) = derivative(dual, x);
            assert_eq!(v.to_bits(), plain(x).to_bits(), "{name}");
            assert!(
                (d - slope).abs() <= 1e-15 * slope.abs().max(1.0),
                "{name}: {d} vs {slope}"
            );
        }
        // Products, quotients, powers and atan2 by the rules of calculus.
        let (_, d) = derivative(|a| a * a * a / (a + 1.0), x);
        let want = (3.0 * x * x * (x + 1.0) - x.powi(3)) / ((x + 1.0) * (x + 1.0));
        assert!((d - want).abs() < 1e-15);
        let (_, d) = derivative(|a| a.powf(Dual::constant(2.5)), x);
        assert!((d - 2.5 * x.powf(1.5)).abs() < 1e-15);
        let (_, d) = derivative(|a| Dual::constant(2.0).powf(a), x);
        assert!((d - 2f64.powf(x) * 2f64.ln()).abs() < 1e-15);
        let (_, d) = derivative(|a| a.atan2(Dual::constant(0.8)), x);
        assert!((d - 0.8 / (0.64 + x * x)).abs() < 1e-15);
        let (_, d) = derivative(|a| Dual::constant(0.8).atan2(a), x);
        assert!((d + 0.8 / (0.64 + x * x)).abs() < 1e-15);
        let (v, d) = derivative(|a| a.mul_add(a, Dual::constant(1.0) - a), x);
        assert_eq!(v.to_bits(), x.mul_add(x, 1.0 - x).to_bits());
        assert!((d - (2.0 * x - 1.0)).abs() < 1e-15);
    }

    #[test]
    fn branches_follow_the_value_and_constants_stay_constant() {
        let x = Dual::<2>::variable(-0.5, 1);
        assert_eq!(x.abs().d, [0.0, -1.0]);
        assert_eq!(x.clip(-0.2, 0.2), Dual::constant(-0.2));
        assert_eq!(x.clip(-1.0, 1.0), x);
        assert_eq!(x.sign(), Dual::constant(-1.0));
        let y = Dual::<2>::variable(0.3, 0);
        assert_eq!(x.min(y), x);
        assert_eq!(x.max(y), y);
        assert_eq!(x.if_less(y, y, x), y);
        // A constant's sqrt at 0 keeps zero derivatives (no 0 * inf).
        assert_eq!(Dual::<2>::constant(0.0).sqrt().d, [0.0, 0.0]);
        assert_eq!(Dual::<2>::variable(1.0, 5).d, [0.0, 0.0]);
    }
}
