//! The 1-joint rigid manipulator of Remark 1 (`r = 2`, no internal dynamics):
//! `J th'' + b th' + m grav l sin(th) = tau + d`, `J = m l^2`, discretized by the
//! paper's forward differences with `x1 = th(k)`, `x2 = th(k+1)`.

use super::{finite_param, named_params, positive, Plant};
use crate::lanes::Real;

named_params! {
    /// `x2(k+1) = 2 x2 - x1 - (b ts/J)(x2 - x1) - (ts^2 m grav l/J) sin(x1) + (ts^2/J)(u + d)`.
    pub struct Manipulator {
        /// Sampling period `ts` (s).
        ts = 0.01,
        /// Link mass `m` (kg).
        m = 1.0,
        /// Length `l` to the link's centre of mass (m).
        l = 1.0,
        /// Viscous friction `b` (N m s).
        b = 0.5,
        /// Gravitational acceleration `grav` (m/s^2).
        grav = 9.81,
    }
    validate = |p| {
        positive("Manipulator", "ts", p.ts)?;
        positive("Manipulator", "m", p.m)?;
        positive("Manipulator", "l", p.l)?;
        finite_param("Manipulator", "b", p.b)?;
        finite_param("Manipulator", "grav", p.grav)
    }
}

impl<V: Real> Manipulator<V> {
    /// `ts^2 / J`, the gain of both the torque and the disturbance.
    #[inline(always)]
    fn gain(&self) -> V {
        self.ts * self.ts / (self.m * self.l * self.l)
    }
}

impl<V: Real> Plant<V> for Manipulator<V> {
    fn r(&self) -> usize {
        2
    }
    fn eta_dim(&self) -> usize {
        0
    }
    #[inline(always)]
    fn drift_gain(&self, xi: &[V], _eta: &[V]) -> (V, V) {
        let (x1, x2) = (xi[0], xi[1]);
        let j = self.m * self.l * self.l;
        let f = x2 * 2.0
            - x1
            - (self.b * self.ts / j) * (x2 - x1)
            - (self.ts * self.ts * self.m * self.grav * self.l / j) * x1.sin();
        (f, self.gain())
    }
    #[inline(always)]
    fn internal(&self, _xi: &[V], _eta: &[V], _eta_next: &mut [V]) {}
    #[inline(always)]
    fn disturbance_gain(&self) -> V {
        self.gain()
    }
    fn gain_is_constant(&self) -> bool {
        true
    }
}
