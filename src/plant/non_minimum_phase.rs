//! A plant whose internal dynamics are unstable (non-minimum phase): the failure
//! the paper's ISS assumption (Assumption 1, Theorem 2) rules out. The law still
//! drives `s -> 0` and `y -> y_d`, while `eta` grows like `c^k`.

use super::{finite_param, named_params, Plant};
use crate::lanes::Real;

named_params! {
    /// `r = 2`, one internal state, `d` additive (gain 1):
    /// `f = a tanh(eta1) + 0.5 x2`, `g = 1`, `eta1(k+1) = c eta1 + b x1`.
    /// For `|c| > 1` the zero dynamics `eta1(k+1) = c eta1 + b y_d` are unstable.
    pub struct NonMinimumPhase {
        /// Weight `a` of `tanh(eta1)` in the drift `f`: how the internal state enters it.
        a = 0.3,
        /// Coupling `b` of the output `x1 = y` into `eta1`.
        b = 0.5,
        /// Pole `c` of the internal dynamics: `|c| > 1` makes the plant non-minimum phase.
        c = 1.1,
    }
    validate = |p| {
        for (name, value) in [("a", p.a), ("b", p.b), ("c", p.c)] {
            finite_param("NonMinimumPhase", name, value)?;
        }
        Ok(())
    }
}

impl<V: Real> Plant<V> for NonMinimumPhase<V> {
    fn r(&self) -> usize {
        2
    }
    fn eta_dim(&self) -> usize {
        1
    }
    #[inline(always)]
    fn drift_gain(&self, xi: &[V], eta: &[V]) -> (V, V) {
        (self.a * eta[0].tanh() + xi[1] * 0.5, V::splat(1.0))
    }
    #[inline(always)]
    fn internal(&self, xi: &[V], eta: &[V], eta_next: &mut [V]) {
        eta_next[0] = self.c * eta[0] + self.b * xi[0];
    }
    #[inline(always)]
    fn disturbance_gain(&self) -> V {
        V::splat(1.0)
    }
    fn gain_is_constant(&self) -> bool {
        true
    }
}
