//! The classical baseline: discrete sliding-mode control with Gao's reaching law
//! (Gao, Wang and Homaifa, IEEE TIE 42(2), 1995),
//! `s(k+1) = (1 - q ts) s(k) - eps ts sgn(s(k))`,
//! realised by equivalent control from the known `f`, `g` and the reference preview,
//! on the same sliding surface (6) as SMPC. With a boundary layer `phi`, `sgn(s)` is
//! replaced by `sat(s / phi)`, the usual remedy for chattering.

use super::{
    sliding_prediction, ControlStep, Controller, InputBounds, Observation, ReachingLawParams,
    SlidingPrediction,
};
use crate::error::{Error, Result};
use crate::lanes::Real;
use crate::plant::Plant;
use crate::surface::SlidingSurface;

/// Reaching-law SMC on the surface `[Lambda^T 1] xi_tilde`, built from validated
/// [`ReachingLawParams`].
#[derive(Debug, Clone, PartialEq)]
pub struct ReachingLawSmc {
    params: ReachingLawParams,
    surface: SlidingSurface,
    bounds: InputBounds,
}

impl ReachingLawSmc {
    /// Validates `q > 0`, `eps >= 0`, `ts > 0`, `1 - q ts > 0` and `phi > 0`.
    pub fn new(params: ReachingLawParams) -> Result<Self> {
        let ReachingLawParams {
            q, eps, ts, phi, ..
        } = params;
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
            bounds: InputBounds::new(params.u_min, params.u_max)?,
            surface: SlidingSurface::new(params.lam.clone())?,
            params,
        })
    }

    /// The parameters it was built from.
    pub fn params(&self) -> &ReachingLawParams {
        &self.params
    }
    /// The sliding surface (6).
    pub fn surface(&self) -> &SlidingSurface {
        &self.surface
    }
    /// The input bounds.
    pub fn bounds(&self) -> InputBounds {
        self.bounds
    }

    /// The switching term: `sgn(s)`, or `sat(s / phi)` inside a boundary layer.
    #[inline(always)]
    fn switching<V: Real>(&self, s: V) -> V {
        match self.params.phi {
            None => s.sign(),
            Some(phi) => (s / phi).clip(-1.0, 1.0),
        }
    }
}

impl Controller for ReachingLawSmc {
    type Memory<V: Real> = ();

    fn memory<V: Real>(&self) {}

    fn surface(&self) -> &SlidingSurface {
        &self.surface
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
        let ReachingLawParams { q, eps, ts, .. } = self.params;
        let target = s * (1.0 - q * ts) - self.switching(s) * (eps * ts);
        let u = self.bounds.clip((target - known) / g);
        ControlStep {
            u,
            s,
            s_bar: V::splat(0.0),
            g,
        }
    }
}
