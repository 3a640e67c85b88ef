//! The classical baseline: discrete sliding-mode control with Gao's reaching law
//! (Gao, Wang and Homaifa, IEEE TIE 42(2), 1995),
//! `s(k+1) = (1 - q ts) s(k) - eps ts sgn(s(k))`,
//! realised by equivalent control from the known `f`, `g` and the reference preview,
//! on the same sliding surface (6) as SMPC. With a boundary layer `phi`, `sgn(s)` is
//! replaced by `sat(s / phi)`, the usual remedy for chattering.

use super::{
    sliding_prediction, ControlStep, Controller, InputBounds, Observation, SlidingPrediction,
};
use crate::error::{Error, Result};
use crate::lanes::Real;
use crate::plant::Plant;
use crate::surface::SlidingSurface;

/// Reaching-law SMC on the surface `[Lambda^T 1] xi_tilde`.
#[derive(Debug, Clone, PartialEq)]
pub struct ReachingLawSmc {
    surface: SlidingSurface,
    q: f64,
    eps: f64,
    ts: f64,
    /// Boundary-layer width; `None` is the pure `sgn` law.
    phi: Option<f64>,
    bounds: InputBounds,
}

impl ReachingLawSmc {
    /// Validates `q > 0`, `eps >= 0`, `ts > 0`, `1 - q ts > 0` and `phi > 0`.
    pub fn new(
        lam: Vec<f64>,
        q: f64,
        eps: f64,
        ts: f64,
        phi: Option<f64>,
        bounds: InputBounds,
    ) -> Result<Self> {
        if !(ts.is_finite() && ts > 0.0) {
            return Err(Error::out_of_range("ts", "a finite number > 0", ts));
        }
        if !(q.is_finite() && q > 0.0) {
            return Err(Error::out_of_range("q", "a finite number > 0", q));
        }
        if 1.0 - q * ts <= 0.0 {
            return Err(Error::out_of_range(
                "q",
                &format!("< 1 / ts = {} (so that 1 - q ts > 0)", 1.0 / ts),
                q,
            ));
        }
        if !(eps.is_finite() && eps >= 0.0) {
            return Err(Error::out_of_range("eps", "a finite number >= 0", eps));
        }
        if let Some(phi) = phi {
            if !(phi.is_finite() && phi > 0.0) {
                return Err(Error::out_of_range("phi", "a finite number > 0", phi));
            }
        }
        Ok(ReachingLawSmc {
            surface: SlidingSurface::new(lam)?,
            q,
            eps,
            ts,
            phi,
            bounds,
        })
    }

    pub fn surface(&self) -> &SlidingSurface {
        &self.surface
    }
    pub fn q(&self) -> f64 {
        self.q
    }
    pub fn eps(&self) -> f64 {
        self.eps
    }
    pub fn ts(&self) -> f64 {
        self.ts
    }
    pub fn phi(&self) -> Option<f64> {
        self.phi
    }
    pub fn bounds(&self) -> InputBounds {
        self.bounds
    }

    /// The switching term: `sgn(s)`, or `sat(s / phi)` inside a boundary layer.
    #[inline(always)]
    fn switching<V: Real>(&self, s: V) -> V {
        match self.phi {
            None => s.sign(),
            Some(phi) => (s / phi).clip(-1.0, 1.0),
        }
    }
}

impl Controller for ReachingLawSmc {
    type Memory<V: Real> = ();

    fn memory<V: Real>(&self) {}

    fn r(&self) -> usize {
        self.surface.r()
    }

    #[inline(always)]
    fn step<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        _memory: &mut (),
        obs: &Observation<V>,
    ) -> ControlStep<V> {
        // The law makes the model's s(k+1) = known + g u the reaching target.
        let SlidingPrediction { s, known, g } = sliding_prediction(&self.surface, model, obs);
        let target = s * (1.0 - self.q * self.ts) - self.switching(s) * (self.eps * self.ts);
        let u = self.bounds.clip((target - known) / g);
        ControlStep {
            u,
            s,
            s_bar: V::splat(0.0),
            g,
        }
    }
}
