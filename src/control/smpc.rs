//! The paper's sliding-mode predictive controller: prediction model (7), feedback
//! correction (8)-(9), and the closed-form one-step receding-horizon law (13)
//! (law (14) when the weight is zero), limited to the box and the rate limits.

use super::saved_lanes;
use super::{
    sliding_prediction, Actuator, ControlStep, Controller, InputBounds, Interval, MemoryState,
    Observation, SlidingPrediction, SmpcConfig,
};
use crate::error::{Error, Result};
use crate::lanes::Real;
use crate::plant::Plant;
use crate::surface::SlidingSurface;

/// The SMPC law, built from validated [`SmpcConfig`] (or the first release's
/// [`SmpcParams`](super::SmpcParams)).
#[derive(Debug, Clone, PartialEq)]
pub struct Smpc {
    params: SmpcConfig,
    surface: SlidingSurface,
    actuator: Actuator,
}

/// What the law remembers between steps: the prediction `s_m(k)` made at `k - 1`
/// (at `k = 0` there is none, and `s_bar(0) = 0` by convention), the input `u(k-1)`
/// when the rate is limited, and the law's factor `k(g)` when the model's gain does not
/// depend on the state (computed at `k = 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmpcMemory<V> {
    s_m: Option<V>,
    u_prev: Option<V>,
    law_gain: Option<V>,
}

/// `gamma` of (7): the paper asks for (0, 1); a negative `gamma` gives a reaching phase
/// whose sign does not flip every step (a damped oscillation for `sigma > |gamma| / 4`,
/// see docs/theory.md).
pub const GAMMA_RANGE: Interval = Interval::open(-1.0, 1.0);
/// `sigma` of (8).
pub const SIGMA_RANGE: Interval = Interval::closed_open(0.0, 1.0);

/// Saved per lane as `[s_m(k)]` (empty at `k = 0`), followed by `u(k-1)` when the rate
/// is limited. The cached factor `k(g)` is not saved: it is recomputed from the same
/// constant `g` at the next step, to the same bits.
impl<V: Real> MemoryState<V> for SmpcMemory<V> {
    fn save(&self, lane: usize) -> Vec<f64> {
        let s_m = self.s_m.map(|v| v.lane(lane));
        s_m.into_iter()
            .chain(self.u_prev.map(|v| v.lane(lane)))
            .collect()
    }
    fn load(fresh: &Self, saved: &[Vec<f64>]) -> Option<Self> {
        let n = saved.first()?.len();
        if saved.len() != V::WIDTH || saved.iter().any(|s| s.len() != n) {
            return None;
        }
        let limited = fresh.u_prev.is_some();
        let has_s_m = match (limited, n) {
            (false, 0) | (true, 1) => false,
            (false, 1) | (true, 2) => true,
            _ => return None,
        };
        Some(SmpcMemory {
            s_m: if has_s_m {
                Some(saved_lanes(saved, 0)?)
            } else {
                None
            },
            u_prev: if limited {
                Some(saved_lanes(saved, n - 1)?)
            } else {
                None
            },
            law_gain: None,
        })
    }
}

impl Smpc {
    /// Validates and builds the controller: `gamma` in [`GAMMA_RANGE`], `sigma` in
    /// [`SIGMA_RANGE`], `weight >= 0` and finite, a Schur `lam`, consistent bounds and
    /// rate limits (see [`Actuator::new`]).
    pub fn new(params: impl Into<SmpcConfig>) -> Result<Self> {
        let params = params.into();
        GAMMA_RANGE.check("gamma", params.gamma)?;
        SIGMA_RANGE.check("sigma", params.sigma)?;
        if !(params.weight >= 0.0 && params.weight.is_finite()) {
            return Err(Error::out_of_range(
                "weight",
                "a finite number >= 0",
                params.weight,
            ));
        }
        Ok(Smpc {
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
    pub fn params(&self) -> &SmpcConfig {
        &self.params
    }
    /// The sliding surface (6).
    pub fn surface(&self) -> &SlidingSurface {
        &self.surface
    }
    /// The reaching rate `gamma` of (7).
    pub fn gamma(&self) -> f64 {
        self.params.gamma
    }
    /// The feedback-correction rate `sigma` of (8).
    pub fn sigma(&self) -> f64 {
        self.params.sigma
    }
    /// The input weight `lambda` of (11).
    pub fn weight(&self) -> f64 {
        self.params.weight
    }
    /// The input bounds.
    pub fn bounds(&self) -> InputBounds {
        self.actuator.bounds()
    }
    /// The input's limits (box and rate).
    pub fn actuator(&self) -> &Actuator {
        &self.actuator
    }

    /// The factor `k(g)` of the law `u = k(g) h`: `-g / (g^2 + lambda)` (13), `-1 / g`
    /// when `lambda = 0` (14).
    #[inline(always)]
    pub fn law_gain<V: Real>(&self, g: V) -> V {
        if self.params.weight == 0.0 {
            -(V::splat(1.0) / g)
        } else {
            -(g / (g * g + self.params.weight))
        }
    }

    /// The minimiser of `J = (h + g u)^2 + lambda u^2` (12) over the input's limits:
    /// `u = k(g) h` (see [`Smpc::law_gain`]) clipped to the box and to the rate interval
    /// around `u_prev = u(k-1)` (exact, since (12) is a convex parabola in `u`; see
    /// [`Actuator`]).
    #[inline(always)]
    pub fn receding_horizon_law<V: Real>(&self, h: V, law_gain: V, u_prev: Option<V>) -> V {
        self.actuator.limit(h * law_gain, u_prev)
    }
}

/// Feedback correction `s_bar(k) = s(k) - s_m(k)` (8)-(9); 0 before the first prediction.
#[inline(always)]
pub fn feedback_correction<V: Real>(memory: &SmpcMemory<V>, s: V) -> V {
    memory.s_m.map_or(V::splat(0.0), |s_m| s - s_m)
}

impl Controller for Smpc {
    type Memory<V: Real> = SmpcMemory<V>;

    fn memory<V: Real>(&self) -> SmpcMemory<V> {
        SmpcMemory {
            s_m: None,
            u_prev: self.actuator.initial_previous(),
            law_gain: None,
        }
    }

    fn surface(&self) -> &SlidingSurface {
        &self.surface
    }

    #[inline(always)]
    fn step<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        memory: &mut SmpcMemory<V>,
        obs: &Observation<V>,
    ) -> ControlStep<V> {
        let SlidingPrediction { s, known, g } = sliding_prediction(&self.surface, model, obs); // (4), (6)
        let s_bar = feedback_correction(memory, s);
        // known + gamma s: the part of (7) and of h that does not depend on s_bar or u.
        let reaching = s.mul_add(V::splat(self.params.gamma), known);
        let h = s_bar.mul_add(V::splat(self.params.sigma), reaching); // (9)
                                                                      // k(g) once per run when g is constant (the division leaves the step loop).
        let law_gain = match memory.law_gain {
            Some(k) => k,
            None => {
                let k = self.law_gain(g);
                if model.gain_is_constant() {
                    memory.law_gain = Some(k);
                }
                k
            }
        };
        let u = self.receding_horizon_law(h, law_gain, memory.u_prev); // (13), (14)
        if memory.u_prev.is_some() {
            memory.u_prev = Some(u);
        }
        // Prediction model (7) with the input actually applied, kept for s_bar(k+1).
        memory.s_m = Some(g.mul_add(u, reaching));
        ControlStep { u, s, s_bar, g }
    }
}
