//! A benchmark with two-dimensional internal dynamics (`r = 2`, `n = 4`): the case
//! the paper is about (Section 3.4), which its own example (a ship, `eta` empty)
//! does not exercise. For `|c1|, |c3| < 1` the internal dynamics are ISS in `xi`.

use super::{finite_param, named_params, Plant};
use crate::lanes::Real;

named_params! {
    /// `f = a1 sin(x1) + a2 x2 + a3 tanh(eta1)`, `g = b0 + b1/(1 + x1^2)`, `d` additive (gain 1),
    /// `eta1(k+1) = c1 eta1 + c2 sin(x2)`, `eta2(k+1) = c3 eta2 + c4 eta1 x1/(1 + x1^2)`.
    pub struct InternalBenchmark {
        /// Weight `a1` of `sin(x1)` in the drift `f`.
        a1 = 0.5,
        /// Weight `a2` of `x2` in the drift `f`.
        a2 = 0.2,
        /// Weight `a3` of `tanh(eta1)` in the drift `f`: how the internal state feeds back
        /// into the output chain.
        a3 = 0.3,
        /// Constant part `b0` of the input gain `g`.
        b0 = 1.0,
        /// State-dependent part `b1` of the input gain `g` (the weight of `1/(1 + x1^2)`):
        /// `g` lies between `b0` and `b0 + b1`, so it stays away from 0 (the paper's
        /// `g != 0`) when both are nonzero and of one sign.
        b1 = 0.5,
        /// Pole `c1` of `eta1`'s own dynamics (`|c1| < 1` for ISS).
        c1 = 0.5,
        /// Coupling `c2` of `sin(x2)` into `eta1`.
        c2 = 0.2,
        /// Pole `c3` of `eta2`'s own dynamics (`|c3| < 1` for ISS).
        c3 = 0.4,
        /// Coupling `c4` of `eta1 x1/(1 + x1^2)` into `eta2`.
        c4 = 0.1,
    }
    validate = |p| {
        for (name, value) in [
            ("a1", p.a1), ("a2", p.a2), ("a3", p.a3), ("b0", p.b0), ("b1", p.b1),
            ("c1", p.c1), ("c2", p.c2), ("c3", p.c3), ("c4", p.c4),
        ] {
            finite_param("InternalBenchmark", name, value)?;
        }
        Ok(())
    }
}

impl<V: Real> Plant<V> for InternalBenchmark<V> {
    fn r(&self) -> usize {
        2
    }
    fn eta_dim(&self) -> usize {
        2
    }
    #[inline(always)]
    fn drift_gain(&self, xi: &[V], eta: &[V]) -> (V, V) {
        let (x1, x2) = (xi[0], xi[1]);
        let f = self.a1 * x1.sin() + self.a2 * x2 + self.a3 * eta[0].tanh();
        let g = self.b0 + self.b1 / (x1 * x1 + 1.0);
        (f, g)
    }
    #[inline(always)]
    fn internal(&self, xi: &[V], eta: &[V], eta_next: &mut [V]) {
        let (x1, x2) = (xi[0], xi[1]);
        eta_next[0] = self.c1 * eta[0] + self.c2 * x2.sin();
        eta_next[1] = self.c3 * eta[1] + self.c4 * eta[0] * x1 / (x1 * x1 + 1.0);
    }
    #[inline(always)]
    fn disturbance_gain(&self) -> V {
        V::splat(1.0)
    }
}
