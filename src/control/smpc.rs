//! The paper's sliding-mode predictive controller: prediction model (7), feedback
//! correction (8)-(9), and the closed-form one-step receding-horizon law (13)
//! (law (14) when the weight is zero), limited to the box and the rate limits; with a
//! horizon `N > 1`, the N-step law of [`super::horizon`] (docs/theory.md, Section 11).

use super::horizon::{Horizon, HorizonMemory, MAX_HORIZON};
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
    /// The N-step law, for `horizon > 1`.
    horizon: Option<Horizon>,
}

/// What the law remembers between steps: the prediction `s_m(k)` made at `k - 1`
/// (at `k = 0` there is none, and `s_bar(0) = 0` by convention), the input `u(k-1)`
/// when the law needs it (rate limits, a rate weight, a horizon), the previous plan
/// (horizon law), and the law's factor `k(g)` when the model's gain does not depend on
/// the state (computed at `k = 0`).
#[derive(Debug, PartialEq)]
pub struct SmpcMemory<V> {
    s_m: Option<V>,
    u_prev: Option<V>,
    law_gain: Option<V>,
    /// Boxed: the one-step law's memory stays a few words (it lives in registers in the
    /// engine's loop).
    horizon: Option<Box<HorizonMemory<V>>>,
}

impl<V: Clone> Clone for SmpcMemory<V> {
    fn clone(&self) -> Self {
        SmpcMemory {
            s_m: self.s_m.clone(),
            u_prev: self.u_prev.clone(),
            law_gain: self.law_gain.clone(),
            horizon: self.horizon.clone(),
        }
    }
    /// Reuses the plan's buffers (the step API clones a memory every step).
    fn clone_from(&mut self, source: &Self) {
        self.s_m.clone_from(&source.s_m);
        self.u_prev.clone_from(&source.u_prev);
        self.law_gain.clone_from(&source.law_gain);
        self.horizon.clone_from(&source.horizon);
    }
}

/// `gamma` of (7): the paper asks for (0, 1); a negative `gamma` gives a reaching phase
/// whose sign does not flip every step (a damped oscillation for `sigma > |gamma| / 4`,
/// see docs/theory.md).
pub const GAMMA_RANGE: Interval = Interval::open(-1.0, 1.0);
/// `sigma` of (8).
pub const SIGMA_RANGE: Interval = Interval::closed_open(0.0, 1.0);

/// Saved per lane as `[s_m(k)]` (empty at `k = 0`), followed by `u(k-1)` when the law
/// keeps it and by the shifted plan (`N` inputs) of the horizon law. The cached factor
/// `k(g)` is not saved: it is recomputed from the same constant `g` at the next step, to
/// the same bits.
impl<V: Real> MemoryState<V> for SmpcMemory<V> {
    fn save(&self, lane: usize) -> Vec<f64> {
        let plan = self.horizon.as_ref().map_or(&[][..], |h| h.plan());
        let at = |v: &V| v.lane(lane);
        self.s_m
            .iter()
            .chain(self.u_prev.iter())
            .chain(plan.iter())
            .map(at)
            .collect()
    }
    fn load(fresh: &Self, saved: &[Vec<f64>]) -> Option<Self> {
        let n = saved.first()?.len();
        if saved.len() != V::WIDTH || saved.iter().any(|s| s.len() != n) {
            return None;
        }
        let plan_len = fresh.horizon.as_ref().map_or(0, |h| h.plan().len());
        let kept = usize::from(fresh.u_prev.is_some()) + plan_len;
        let first = match n.checked_sub(kept)? {
            0 => 0,
            1 => 1,
            _ => return None,
        };
        let s_m = if first == 1 {
            Some(saved_lanes(saved, 0)?)
        } else {
            None
        };
        let u_prev = match fresh.u_prev {
            Some(_) => Some(saved_lanes(saved, first)?),
            None => None,
        };
        let plan_at = first + usize::from(u_prev.is_some());
        let horizon = match &fresh.horizon {
            Some(h) => {
                let plan = (0..plan_len).map(|j| saved_lanes(saved, plan_at + j));
                Some(Box::new(h.with_plan(plan.collect::<Option<Vec<V>>>()?)?))
            }
            None => None,
        };
        Some(SmpcMemory {
            s_m,
            u_prev,
            law_gain: None,
            horizon,
        })
    }
}

impl Smpc {
    /// Validates and builds the controller: `gamma` in [`GAMMA_RANGE`], `sigma` in
    /// [`SIGMA_RANGE`], `weight >= 0` and finite, a Schur `lam`, consistent bounds and
    /// rate limits (see [`Actuator::new`]), `horizon` in `1 ..= MAX_HORIZON`,
    /// `rate_weight >= 0` and finite.
    pub fn new(params: impl Into<SmpcConfig>) -> Result<Self> {
        let params = params.into();
        if !(1..=MAX_HORIZON as i64).contains(&params.horizon) {
            return Err(Error::out_of_range(
                "horizon",
                &format!("an integer in 1 ..= {MAX_HORIZON}"),
                params.horizon,
            ));
        }
        if !(params.rate_weight >= 0.0 && params.rate_weight.is_finite()) {
            return Err(Error::out_of_range(
                "rate_weight",
                "a finite number >= 0",
                params.rate_weight,
            ));
        }
        GAMMA_RANGE.check("gamma", params.gamma)?;
        SIGMA_RANGE.check("sigma", params.sigma)?;
        if !(params.weight >= 0.0 && params.weight.is_finite()) {
            return Err(Error::out_of_range(
                "weight",
                "a finite number >= 0",
                params.weight,
            ));
        }
        let actuator = Actuator::new(
            params.u_min,
            params.u_max,
            params.du_min,
            params.du_max,
            params.u_prev0,
        )?;
        let surface = SlidingSurface::new(params.lam.clone())?;
        let bounds = actuator.bounds();
        let rate = actuator.rate();
        let horizon = (params.horizon > 1).then(|| {
            Horizon::new(
                params.horizon as usize,
                &surface,
                params.gamma,
                params.sigma,
                params.weight,
                params.rate_weight,
                (
                    bounds.lower().unwrap_or(f64::NEG_INFINITY),
                    bounds.upper().unwrap_or(f64::INFINITY),
                ),
                rate.map_or((f64::NEG_INFINITY, f64::INFINITY), |r| (r.down(), r.up())),
            )
        });
        Ok(Smpc {
            actuator,
            surface,
            horizon,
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
    /// The number of steps planned (1: the paper's law).
    pub fn horizon(&self) -> usize {
        self.params.horizon as usize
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

    /// `k(g)` of [`Smpc::law_gain`], computed once per run when `g` is constant (the
    /// division leaves the step loop).
    #[inline(always)]
    fn cached_law_gain<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        memory: &mut SmpcMemory<V>,
        g: V,
    ) -> V {
        match memory.law_gain {
            Some(k) => k,
            None => {
                let k = self.law_gain(g);
                if model.gain_is_constant() {
                    memory.law_gain = Some(k);
                }
                k
            }
        }
    }

    /// The minimiser of `J_1 = (h + g u)^2 + lambda u^2 + rho (u - u(k-1))^2` ((12') for
    /// `N = 1`), `u = (rho u(k-1) - g h) / (g^2 + lambda + rho)`, over the input's limits.
    #[inline(always)]
    fn rate_weighted_law<V: Real>(&self, h: V, g: V, u_prev: V) -> V {
        let rho = self.params.rate_weight;
        let u = (u_prev * rho - g * h) / (g.mul_add(g, V::splat(self.params.weight + rho)));
        self.actuator.limit(u, Some(u_prev))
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
        let keeps_previous = self.actuator.rate().is_some()
            || self.params.rate_weight > 0.0
            || self.horizon.is_some();
        SmpcMemory {
            s_m: None,
            u_prev: keeps_previous.then(|| V::splat(self.params.u_prev0)),
            law_gain: None,
            horizon: self
                .horizon
                .as_ref()
                .map(|h| Box::new(h.memory(self.params.u_prev0))),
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
        let u = match memory.u_prev {
            // The paper's law (13), (14) clipped to the box: no limit needs u(k-1).
            None => {
                let h = s_bar.mul_add(V::splat(self.params.sigma), reaching); // (9)
                let law_gain = self.cached_law_gain(model, memory, g);
                self.receding_horizon_law(h, law_gain, None)
            }
            Some(u_prev) => {
                let u = match (&self.horizon, &mut memory.horizon) {
                    (Some(horizon), Some(plan)) => {
                        let planned = horizon.step(model, obs, s, s_bar, u_prev, plan); // (12')
                        self.actuator.limit(planned, Some(u_prev))
                    }
                    _ => {
                        let h = s_bar.mul_add(V::splat(self.params.sigma), reaching); // (9)
                        if self.params.rate_weight > 0.0 {
                            self.rate_weighted_law(h, g, u_prev)
                        } else {
                            let law_gain = self.cached_law_gain(model, memory, g);
                            self.receding_horizon_law(h, law_gain, Some(u_prev))
                        }
                    }
                };
                memory.u_prev = Some(u);
                u
            }
        };
        // Prediction model (7) with the input actually applied, kept for s_bar(k+1).
        memory.s_m = Some(g.mul_add(u, reaching));
        ControlStep { u, s, s_bar, g }
    }
}
