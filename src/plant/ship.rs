//! The paper's Example 1: Nomoto-Norrbin ship course model (25), discretized by
//! forward differences into the normal form (26) with `x1 = psi(k)`, `x2 = psi(k+1)`.

use super::{finite_param, named_params, positive, Plant};
use crate::lanes::{Coefficient, Real, Splat};

named_params! {
    /// Ship course dynamics, eq. (26):
    /// `x2(k+1) = (ts/T - 1) x1 + (2 - ts/T) x2 - alpha/(T ts) (x2 - x1)^3 + (ts^2 K/T) (delta - d)`.
    /// The physical disturbance enters as in the paper's `f`: gain `-(ts^2 K / T)`. The
    /// defaults are the paper's vessel (160.9 m, 4 m/s) with a sampling period of ours.
    #[allow(non_snake_case)]
    pub struct ShipCourse {
        /// Sampling period `ts` (s); the paper gives none, the default is ours.
        ts = 0.1,
        /// Time constant `T` (s), the paper's vessel (160.9 m at 4 m/s).
        T = 114.64,
        /// Rudder gain `K` (1/s).
        K = 0.063,
        /// Nonlinear (Norrbin) coefficient `alpha` (s^2).
        alpha = 30.0,
    }
    validate = |p| {
        positive("ShipCourse", "ts", p.ts)?;
        positive("ShipCourse", "T", p.T)?;
        finite_param("ShipCourse", "K", p.K)?;
        if p.K == 0.0 {
            return Err(crate::Error::out_of_range(
                "ShipCourse.K",
                "a finite nonzero number (g = ts^2 K / T must not vanish)",
                p.K,
            ));
        }
        finite_param("ShipCourse", "alpha", p.alpha)
    }
}

impl<V: Real> ShipCourse<V> {
    /// `g = ts^2 K / T`.
    #[inline(always)]
    fn gain(&self) -> V {
        self.ts * self.ts * self.K / self.T
    }
}

impl<V: Real> Plant<V> for ShipCourse<V> {
    fn r(&self) -> usize {
        2
    }
    fn eta_dim(&self) -> usize {
        0
    }
    /// Through `ShipKernel` (one definition of (26); its coefficients computed here per call).
    #[inline(always)]
    fn drift_gain(&self, xi: &[V], eta: &[V]) -> (V, V) {
        self.kernel().drift_gain(xi, eta)
    }
    #[inline(always)]
    fn internal(&self, _xi: &[V], _eta: &[V], _eta_next: &mut [V]) {}
    #[inline(always)]
    fn disturbance_gain(&self) -> V {
        -self.gain()
    }
    fn gain_is_constant(&self) -> bool {
        true
    }
}

/// [`ShipCourse`] with the coefficients of (26) computed once instead of every step:
/// `ts/T - 1`, `2 - ts/T`, `alpha/(T ts)` and `g = ts^2 K / T`. The same equations
/// in the same operation order as [`ShipCourse`]'s, so the same bits; the engine
/// uses it for the step loop (three divisions per plant and step saved). The
/// coefficients `C` are per lane (`V`) or shared by all lanes ([`Splat`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShipKernel<C> {
    a_minus_1: C,
    two_minus_a: C,
    cubic: C,
    gain: C,
}

impl<V: Real> ShipCourse<V> {
    /// The precomputed form of this model (coefficients computed once; see `ShipKernel`).
    pub fn kernel(&self) -> ShipKernel<V> {
        let a = self.ts / self.T;
        ShipKernel {
            a_minus_1: a - 1.0,
            two_minus_a: -a + 2.0,
            cubic: self.alpha / (self.T * self.ts),
            gain: self.gain(),
        }
    }
}

impl ShipCourse {
    /// [`ShipCourse::kernel`] with its coefficients shared by every lane of a batch.
    pub fn splat_kernel(&self) -> ShipKernel<Splat> {
        let k = self.kernel();
        ShipKernel {
            a_minus_1: Splat(k.a_minus_1),
            two_minus_a: Splat(k.two_minus_a),
            cubic: Splat(k.cubic),
            gain: Splat(k.gain),
        }
    }
}

impl<V: Real, C: Coefficient<V>> Plant<V> for ShipKernel<C> {
    fn r(&self) -> usize {
        2
    }
    fn eta_dim(&self) -> usize {
        0
    }
    /// `f = (ts/T - 1) x1 + (2 - ts/T) x2 - alpha/(T ts) (x2 - x1)^3` with fused
    /// multiply-adds (shorter dependency chain per step), `g = ts^2 K / T`.
    #[inline(always)]
    fn drift_gain(&self, xi: &[V], _eta: &[V]) -> (V, V) {
        let (x1, x2) = (xi[0], xi[1]);
        let dx = x2 - x1;
        let linear = self
            .a_minus_1
            .value()
            .mul_add(x1, self.two_minus_a.value() * x2);
        let f = (-(self.cubic.value() * dx * dx)).mul_add(dx, linear);
        (f, self.gain.value())
    }
    #[inline(always)]
    fn internal(&self, _xi: &[V], _eta: &[V], _eta_next: &mut [V]) {}
    #[inline(always)]
    fn disturbance_gain(&self) -> V {
        -self.gain.value()
    }
    fn gain_is_constant(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::Lanes;

    #[test]
    fn kernel_gives_the_same_bits_as_the_model() {
        let ship = ShipCourse {
            ts: 0.1,
            T: 118.3,
            K: 0.0611,
            alpha: 29.1,
        };
        let kernel = ship.kernel();
        for xi in [[-0.05, 0.0], [0.3, -0.2], [1e-3, 2e-3]] {
            let (f, g) = ship.drift_gain(&xi, &[]);
            let (fk, gk) = kernel.drift_gain(&xi, &[]);
            assert_eq!((f.to_bits(), g.to_bits()), (fk.to_bits(), gk.to_bits()));
        }
        assert_eq!(
            ship.disturbance_gain().to_bits(),
            kernel.disturbance_gain().to_bits()
        );
        // Shared by the lanes of a batch: every lane gets the scalar model's bits.
        let splat = ship.splat_kernel();
        let lanes = [Lanes([-0.05, 0.3, 1e-3]), Lanes([0.0, -0.2, 2e-3])];
        let (f, g): (Lanes<3>, Lanes<3>) = splat.drift_gain(&lanes, &[]);
        for (l, xi) in [[-0.05, 0.0], [0.3, -0.2], [1e-3, 2e-3]].iter().enumerate() {
            let (fs, gs) = ship.drift_gain(xi, &[]);
            assert_eq!(
                (f.0[l].to_bits(), g.0[l].to_bits()),
                (fs.to_bits(), gs.to_bits())
            );
        }
    }
}
