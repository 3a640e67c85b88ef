//! The classical baseline: discrete sliding-mode control with Gao's reaching law
//! (Gao, Wang and Homaifa, IEEE TIE 42(2), 1995),
//! `s(k+1) = (1 - q ts) s(k) - eps ts sgn(s(k))`,
//! realised by equivalent control from the known `f`, `g` and the reference preview,
//! on the same sliding surface (6) as SMPC. With a boundary layer `phi`, `sgn(s)` is
//! replaced by `sat(s / phi)`, the usual remedy for chattering. The input is limited
//! to the box and the rate limits like SMPC's.

use super::saved_lanes;
use super::{
    sliding_prediction, Actuator, BuiltinController, ControlStep, Controller, InputBounds,
    MemoryState, Observation, ReachingLawConfig, SelectsLaw, SlidingPrediction,
};
use crate::error::{Error, Result};
use crate::lanes::Real;
use crate::plant::Plant;
use crate::surface::SlidingSurface;

/// Reaching-law SMC on the surface `[Lambda^T 1] xi_tilde`, built from validated
/// [`ReachingLawConfig`]; one law, whatever its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct ReachingLawSmc {
    params: ReachingLawConfig,
    surface: SlidingSurface,
    actuator: Actuator,
}

/// What the reaching law remembers: the input `u(k-1)` when the rate is limited
/// (nothing otherwise: the law looks only at the present sample).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachingLawMemory<V> {
    u_prev: Option<V>,
}

/// Saved per lane as `[u(k-1)]` when the rate is limited, else `[]`.
impl<V: Real> MemoryState<V> for ReachingLawMemory<V> {
    fn save(&self, lane: usize) -> Vec<f64> {
        self.u_prev.map(|v| v.lane(lane)).into_iter().collect()
    }
    fn load(fresh: &Self, saved: &[Vec<f64>]) -> Option<Self> {
        if saved.len() != V::WIDTH {
            return None;
        }
        let u_prev = match fresh.u_prev {
            None => saved.iter().all(Vec::is_empty).then_some(None)?,
            Some(_) if saved.iter().all(|s| s.len() == 1) => Some(saved_lanes(saved, 0)?),
            Some(_) => return None,
        };
        Some(ReachingLawMemory { u_prev })
    }
    fn previous_input(&self, lane: usize) -> Option<f64> {
        self.u_prev.map(|u| u.lane(lane))
    }
}

impl ReachingLawSmc {
    /// Validates `q > 0`, `eps >= 0`, `ts > 0`, `1 - q ts > 0`, `phi > 0`, the bounds and
    /// the rate limits (see [`Actuator::new`]).
    pub fn new(params: ReachingLawConfig) -> Result<Self> {
        let ReachingLawConfig {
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
            actuator: Actuator::new(
                params.u_min,
                params.u_max,
                params.du_min,
                params.du_max,
                params.u_prev0,
            )?,
            surface: SlidingSurface::new(params.lam.clone())?,
            params,
        })
    }

    /// The parameters it was built from.
    pub fn params(&self) -> &ReachingLawConfig {
        &self.params
    }
    /// The sliding surface (6).
    pub fn surface(&self) -> &SlidingSurface {
        &self.surface
    }
    /// The input bounds.
    pub fn bounds(&self) -> InputBounds {
        self.actuator.bounds()
    }
    /// The input's limits (box and rate).
    pub fn actuator(&self) -> &Actuator {
        &self.actuator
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

/// The reaching law runs as itself.
impl SelectsLaw for ReachingLawSmc {
    fn law(self) -> BuiltinController {
        BuiltinController::ReachingLawSmc(self)
    }
}

impl Controller for ReachingLawSmc {
    type Memory<V: Real> = ReachingLawMemory<V>;

    fn memory<V: Real>(&self) -> ReachingLawMemory<V> {
        ReachingLawMemory {
            u_prev: self.actuator.initial_previous(),
        }
    }

    fn surface(&self) -> &SlidingSurface {
        &self.surface
    }

    fn limits(&self) -> Option<&Actuator> {
        Some(&self.actuator)
    }

    #[inline(always)]
    fn step<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        memory: &mut ReachingLawMemory<V>,
        obs: &Observation<V>,
    ) -> ControlStep<V> {
        // The law makes the model's s(k+1) = known + g u the reaching target.
        let SlidingPrediction { s, known, g } = sliding_prediction(&self.surface, model, obs);
        let ReachingLawConfig { q, eps, ts, .. } = self.params;
        let target = s * (1.0 - q * ts) - self.switching(s) * (eps * ts);
        // The reaching target is met exactly when the limits allow; otherwise the input
        // nearest to it (a one-dimensional least-squares problem, like SMPC's (12)).
        let u = self.actuator.limit((target - known) / g, memory.u_prev);
        if memory.u_prev.is_some() {
            memory.u_prev = Some(u);
        }
        ControlStep {
            u,
            s,
            s_bar: V::splat(0.0),
            g,
        }
    }
}
