//! Numbers the plant equations are written over: a plain `f64` (one run) or
//! [`Lanes<L>`], `L` independent runs advanced in lock-step (structure of arrays).
//!
//! One closed-loop step is a chain of dependent floating-point operations, so a
//! single run is latency-bound; evaluating the same chain over `L` runs at once
//! lets the compiler vectorise across runs. Each lane performs exactly the scalar
//! operations in the same order, so a run's result does not depend on which lane
//! or batch it is in.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The arithmetic the models need. Constants go on the right (`x * 2.0`).
pub trait Real:
    Copy
    + std::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// `v` in every lane (a constant of the equations, or a fresh accumulator).
    fn splat(v: f64) -> Self;
    /// How many runs one value holds.
    const WIDTH: usize;
    /// `true` if a value is its one run's `f64` and nothing more (`f64`, `Lanes<1>`), so
    /// that an evaluator may move it as an `f64`; `false` for a number that carries more
    /// than its value (a dual number's derivatives, `crate::estimation::Dual`).
    const PLAIN: bool = Self::WIDTH == 1;
    /// Run `l`'s value.
    fn lane(&self, l: usize) -> f64;
    /// Sets run `l`'s value.
    fn set_lane(&mut self, l: usize, v: f64);
    /// Sine (radians), lane-wise `f64::sin`; likewise for the functions below.
    fn sin(self) -> Self;
    /// Cosine (radians).
    fn cos(self) -> Self;
    /// Hyperbolic tangent.
    fn tanh(self) -> Self;
    /// Tangent (radians).
    fn tan(self) -> Self;
    /// Arcsine, in `[-pi/2, pi/2]` (NaN outside `[-1, 1]`).
    fn asin(self) -> Self;
    /// Arccosine, in `[0, pi]` (NaN outside `[-1, 1]`).
    fn acos(self) -> Self;
    /// Arctangent, in `(-pi/2, pi/2)`.
    fn atan(self) -> Self;
    /// Hyperbolic sine.
    fn sinh(self) -> Self;
    /// Hyperbolic cosine.
    fn cosh(self) -> Self;
    /// `e^self`.
    fn exp(self) -> Self;
    /// Natural logarithm (NaN where negative).
    fn ln(self) -> Self;
    /// The angle of the point `(x, self)`, in `[-pi, pi]` (`self` is the ordinate).
    fn atan2(self, x: Self) -> Self;
    /// `self^e` for a real exponent.
    fn powf(self, e: Self) -> Self;
    /// The smaller of the two (the other one if either is NaN, as `f64::min`).
    fn min(self, other: Self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Square root (NaN where negative).
    fn sqrt(self) -> Self;
    /// The larger of the two (the other one if either is NaN, as `f64::max`).
    fn max(self, other: Self) -> Self;
    /// `1.0` where negative, else `0.0` (for counting events lane-wise).
    fn negative_indicator(self) -> Self;
    /// `a` where `self < t`, else `b` (`b` where either is NaN).
    fn if_less(self, t: Self, a: Self, b: Self) -> Self;
    /// `-1`, `0` or `1` (`sign(0) = 0`; NaN stays NaN).
    fn sign(self) -> Self;
    /// Clips to `[lo, hi]`, leaving NaN as NaN (so divergence stays visible).
    fn clip(self, lo: f64, hi: f64) -> Self;
    /// Clips to `[lo, hi]` given per lane (`lo <= hi`), leaving NaN as NaN.
    fn clip_between(self, lo: Self, hi: Self) -> Self;
    /// `self * a + b` with one rounding (IEEE fused multiply-add): the same double on
    /// every platform, one instruction where the CPU has FMA.
    fn mul_add(self, a: Self, b: Self) -> Self;
}

/// A coefficient of equations over `V`: a `V` (one value per lane), or a [`Splat`].
pub trait Coefficient<V>: Copy {
    /// The coefficient as a `V`, where an equation uses it.
    fn value(self) -> V;
}

impl<V: Real> Coefficient<V> for V {
    #[inline(always)]
    fn value(self) -> V {
        self
    }
}

/// One coefficient shared by every lane (the controller's nominal model), broadcast
/// where it is used: over a batch it takes one register instead of one per lane group,
/// which the batch loop, short of registers, would otherwise spill. The same bits as
/// the per-lane value, since every lane computes it with the same scalar operations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Splat(pub f64);

impl<V: Real> Coefficient<V> for Splat {
    #[inline(always)]
    fn value(self) -> V {
        V::splat(self.0)
    }
}

/// Scalar sign with `sign(0) = 0`, NaN kept.
#[inline(always)]
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        x * 0.0
    }
}

/// Scalar clip that keeps NaN (unlike `f64::clamp` it also accepts infinite bounds).
#[inline(always)]
pub fn clip(u: f64, lo: f64, hi: f64) -> f64 {
    if u < lo {
        lo
    } else if u > hi {
        hi
    } else {
        u
    }
}

impl Real for f64 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    const WIDTH: usize = 1;
    #[inline(always)]
    fn lane(&self, _l: usize) -> f64 {
        *self
    }
    #[inline(always)]
    fn set_lane(&mut self, _l: usize, v: f64) {
        *self = v;
    }
    #[inline(always)]
    fn sin(self) -> Self {
        f64::sin(self)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        f64::cos(self)
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    #[inline(always)]
    fn tan(self) -> Self {
        f64::tan(self)
    }
    #[inline(always)]
    fn asin(self) -> Self {
        f64::asin(self)
    }
    #[inline(always)]
    fn acos(self) -> Self {
        f64::acos(self)
    }
    #[inline(always)]
    fn atan(self) -> Self {
        f64::atan(self)
    }
    #[inline(always)]
    fn sinh(self) -> Self {
        f64::sinh(self)
    }
    #[inline(always)]
    fn cosh(self) -> Self {
        f64::cosh(self)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        f64::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        f64::ln(self)
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        f64::atan2(self, x)
    }
    #[inline(always)]
    fn powf(self, e: Self) -> Self {
        f64::powf(self, e)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        f64::min(self, other)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
    #[inline(always)]
    fn negative_indicator(self) -> Self {
        if self < 0.0 {
            1.0
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn if_less(self, t: Self, a: Self, b: Self) -> Self {
        if self < t {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn sign(self) -> Self {
        sign(self)
    }
    #[inline(always)]
    fn clip(self, lo: f64, hi: f64) -> Self {
        clip(self, lo, hi)
    }
    #[inline(always)]
    fn clip_between(self, lo: Self, hi: Self) -> Self {
        clip(self, lo, hi)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
}

/// `L` values, one per run, operated on lane by lane. Aligned to a cache line (64 bytes):
/// otherwise a 512-bit load or store of 8 lanes straddles two lines 7 times in 8, and
/// where buffers happen to land (which changes from process to process) moved the whole
/// study's speed (`benchmarks/RESULTS.md`, round 3).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub struct Lanes<const L: usize>(pub [f64; L]);

// The lane loops below fill a fresh `Lanes` (64-byte aligned). A temporary `[f64; L]`
// (a copy of `.0`, or an array iterator) is aligned to 8 or 16 bytes only: in the
// batch loop such temporaries became stack slots that LLVM took apart into 128-bit
// pieces (more instructions in the Python extension's loop). Starting from a copy of
// `self` instead would copy a `Lanes<1>`'s 56 bytes of padding on every operation, which
// made single runs much slower (`benchmarks/RESULTS.md`, round 4).
impl<const L: usize> Lanes<L> {
    /// Lane-wise map.
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut out = Lanes([0.0; L]);
        for (o, v) in out.0.iter_mut().zip(self.0.iter()) {
            *o = f(*v);
        }
        out
    }

    /// Lanes `c W .. (c + 1) W`.
    #[inline(always)]
    pub fn chunk<const W: usize>(&self, c: usize) -> Lanes<W> {
        let mut out = Lanes([0.0; W]);
        out.0.copy_from_slice(&self.0[c * W..(c + 1) * W]);
        out
    }

    /// Sets lanes `c W .. (c + 1) W` to `v`.
    #[inline(always)]
    pub fn set_chunk<const W: usize>(&mut self, c: usize, v: Lanes<W>) {
        self.0[c * W..(c + 1) * W].copy_from_slice(&v.0);
    }

    /// Lane-wise combination of two batches.
    #[inline(always)]
    pub fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut out = Lanes([0.0; L]);
        for ((o, a), b) in out.0.iter_mut().zip(self.0.iter()).zip(other.0.iter()) {
            *o = f(*a, *b);
        }
        out
    }
}

macro_rules! lane_ops {
    ($($trait:ident $method:ident $op:tt),+) => {$(
        impl<const L: usize> $trait for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, rhs: Self) -> Self {
                self.zip(rhs, |a, b| a $op b)
            }
        }
        impl<const L: usize> $trait<f64> for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, rhs: f64) -> Self {
                self.map(|a| a $op rhs)
            }
        }
    )+};
}
lane_ops!(Add add +, Sub sub -, Mul mul *, Div div /);

impl<const L: usize> Neg for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

impl<const L: usize> Real for Lanes<L> {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Lanes([v; L])
    }
    const WIDTH: usize = L;
    #[inline(always)]
    fn lane(&self, l: usize) -> f64 {
        self.0[l]
    }
    #[inline(always)]
    fn set_lane(&mut self, l: usize, v: f64) {
        self.0[l] = v;
    }
    #[inline(always)]
    fn sin(self) -> Self {
        self.map(f64::sin)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        self.map(f64::cos)
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        self.map(f64::tanh)
    }
    #[inline(always)]
    fn tan(self) -> Self {
        self.map(f64::tan)
    }
    #[inline(always)]
    fn asin(self) -> Self {
        self.map(f64::asin)
    }
    #[inline(always)]
    fn acos(self) -> Self {
        self.map(f64::acos)
    }
    #[inline(always)]
    fn atan(self) -> Self {
        self.map(f64::atan)
    }
    #[inline(always)]
    fn sinh(self) -> Self {
        self.map(f64::sinh)
    }
    #[inline(always)]
    fn cosh(self) -> Self {
        self.map(f64::cosh)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        self.map(f64::exp)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        self.map(f64::ln)
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        self.zip(x, f64::atan2)
    }
    #[inline(always)]
    fn powf(self, e: Self) -> Self {
        self.zip(e, f64::powf)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        self.zip(other, f64::min)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        self.zip(other, f64::max)
    }
    #[inline(always)]
    fn negative_indicator(self) -> Self {
        self.map(|x| if x < 0.0 { 1.0 } else { 0.0 })
    }
    #[inline(always)]
    fn if_less(self, t: Self, a: Self, b: Self) -> Self {
        // Over zipped lanes, as `mul_add`: a compare and a blend per register (an indexed
        // loop with a branch per lane stayed a scalar loop in the batch's metrics).
        let mut out = b;
        for (((o, x), t), a) in out
            .0
            .iter_mut()
            .zip(self.0.iter())
            .zip(t.0.iter())
            .zip(a.0.iter())
        {
            *o = if *x < *t { *a } else { *o };
        }
        out
    }
    #[inline(always)]
    fn sign(self) -> Self {
        self.map(sign)
    }
    #[inline(always)]
    fn clip(self, lo: f64, hi: f64) -> Self {
        self.map(|u| clip(u, lo, hi))
    }
    #[inline(always)]
    fn clip_between(self, lo: Self, hi: Self) -> Self {
        let mut out = Lanes([0.0; L]);
        for (((o, u), lo), hi) in out
            .0
            .iter_mut()
            .zip(self.0.iter())
            .zip(lo.0.iter())
            .zip(hi.0.iter())
        {
            *o = clip(*u, *lo, *hi);
        }
        out
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        let mut out = Lanes([0.0; L]);
        for (((o, v), a), b) in out
            .0
            .iter_mut()
            .zip(self.0.iter())
            .zip(a.0.iter())
            .zip(b.0.iter())
        {
            *o = v.mul_add(*a, *b);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_compute_exactly_what_scalars_compute() {
        let a = Lanes([0.3, -1.7, 2.5, 1e-3]);
        let b = Lanes([1.1, 0.2, -0.9, 7.0]);
        let expr =
            |x: Lanes<4>, y: Lanes<4>| (x * y - x / y + x.sin() * 2.0 - y.tanh()).abs() + 1.0;
        let got = expr(a, b);
        for i in 0..4 {
            let (x, y) = (a.0[i], b.0[i]);
            let want = (x * y - x / y + x.sin() * 2.0 - y.tanh()).abs() + 1.0;
            assert_eq!(got.0[i].to_bits(), want.to_bits());
        }
        assert!(Lanes([f64::NAN, 5.0]).clip(-1.0, 1.0).0[0].is_nan());
        assert_eq!(Lanes([f64::NAN, 5.0]).clip(-1.0, 1.0).0[1], 1.0);
        let (lo, hi) = (Lanes([0.0, -1.0, 2.0]), Lanes([1.0, 0.5, 3.0]));
        let got = Lanes([f64::NAN, 5.0, 0.0]).clip_between(lo, hi);
        assert!(got.0[0].is_nan());
        assert_eq!(&got.0[1..], &[0.5, 2.0]);
    }
}
