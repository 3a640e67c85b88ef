//! The paper's sliding-mode predictive controller: prediction model (7), feedback
//! correction (8)-(9), and the closed-form one-step receding-horizon law (13)
//! (law (14) when the weight is zero), limited to the box and the rate limits. With a
//! horizon `N > 1` the parameters select the N-step law, [`super::SmpcHorizon`].

use super::horizon::MAX_HORIZON;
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
/// when the law needs it (rate limits, a rate weight), and the law's factor `k(g)` when
/// the model's gain does not depend on the state (computed at `k = 0`). A few words,
/// `Copy`: it stays in registers in the engine's loop.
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

/// Saved per lane as `[s_m(k)]` (empty at `k = 0`), followed by `u(k-1)` when the law
/// keeps it. The cached factor `k(g)` is not saved: it is recomputed from the same
/// constant `g` at the next step, to the same bits.
impl<V: Real> MemoryState<V> for SmpcMemory<V> {
    fn save(&self, lane: usize) -> Vec<f64> {
        let at = |v: &V| v.lane(lane);
        self.s_m.iter().chain(self.u_prev.iter()).map(at).collect()
    }
    fn load(fresh: &Self, saved: &[Vec<f64>]) -> Option<Self> {
        let (s_m, first) = saved_prediction(saved, usize::from(fresh.u_prev.is_some()))?;
        let u_prev = match fresh.u_prev {
            Some(_) => Some(saved_lanes(saved, first)?),
            None => None,
        };
        Some(SmpcMemory {
            s_m,
            u_prev,
            law_gain: None,
        })
    }
}

/// The saved prediction `s_m(k)` of `V::WIDTH` lanes whose numbers are `[s_m(k)]` (absent
/// at `k = 0`) followed by `kept` more, and the index of the first of those; `None` if
/// the lanes' numbers cannot be that.
pub(super) fn saved_prediction<V: Real>(
    saved: &[Vec<f64>],
    kept: usize,
) -> Option<(Option<V>, usize)> {
    let n = saved.first()?.len();
    if saved.len() != V::WIDTH || saved.iter().any(|s| s.len() != n) {
        return None;
    }
    match n.checked_sub(kept)? {
        0 => Some((None, 0)),
        1 => Some((Some(saved_lanes(saved, 0)?), 1)),
        _ => None,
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
        Ok(Smpc {
            actuator,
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
    /// The number of steps planned (1: the paper's law, which this type runs; more: the
    /// parameters select [`SmpcHorizon`](super::SmpcHorizon)).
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

    /// `known + gamma s`: the part of the prediction (7) and of `h` (9) that does not
    /// depend on `s_bar` or `u`.
    #[inline(always)]
    pub(super) fn reaching<V: Real>(&self, s: V, known: V) -> V {
        s.mul_add(V::splat(self.params.gamma), known)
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
    correction(memory.s_m, s)
}

/// `s(k) - s_m(k)`, 0 without a prediction (see [`feedback_correction`]).
#[inline(always)]
pub(super) fn correction<V: Real>(s_m: Option<V>, s: V) -> V {
    s_m.map_or(V::splat(0.0), |s_m| s - s_m)
}

impl Controller for Smpc {
    type Memory<V: Real> = SmpcMemory<V>;

    /// # Panics
    ///
    /// With `horizon > 1`: those parameters select the N-step law, which runs as
    /// [`SmpcHorizon`](super::SmpcHorizon) (`SmpcHorizon::selected_by(&smpc)`; Python and
    /// the engine's dispatch do this).
    fn memory<V: Real>(&self) -> SmpcMemory<V> {
        assert!(
            self.params.horizon == 1,
            "Smpc runs the one-step law: horizon = {} runs as SmpcHorizon::selected_by(&smpc)",
            self.params.horizon
        );
        let keeps_previous = self.actuator.rate().is_some() || self.params.rate_weight > 0.0;
        SmpcMemory {
            s_m: None,
            u_prev: keeps_previous.then(|| V::splat(self.params.u_prev0)),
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
        let reaching = self.reaching(s, known);
        let u = match memory.u_prev {
            // The paper's law (13), (14) clipped to the box: no limit needs u(k-1).
            None => {
                let h = s_bar.mul_add(V::splat(self.params.sigma), reaching); // (9)
                let law_gain = self.cached_law_gain(model, memory, g);
                self.receding_horizon_law(h, law_gain, None)
            }
            // The limited laws: the rate interval, or the rate weight, needs u(k-1).
            Some(u_prev) => {
                let h = s_bar.mul_add(V::splat(self.params.sigma), reaching); // (9)
                let u = if self.params.rate_weight > 0.0 {
                    self.rate_weighted_law(h, g, u_prev)
                } else {
                    let law_gain = self.cached_law_gain(model, memory, g);
                    self.receding_horizon_law(h, law_gain, Some(u_prev))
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
