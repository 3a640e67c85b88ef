//! The paper's sliding-mode predictive controller: prediction model (7), feedback
//! correction (8)-(9), and the closed-form one-step receding-horizon law (13)
//! (law (14) when the weight is zero), clipped to the input bounds. Its parameters may
//! select another law instead ([`SelectedLaw`](crate::control::SelectedLaw)): with rate
//! limits or a rate weight the one-step law on the input's rate,
//! [`SmpcRate`](super::SmpcRate); with a horizon `N > 1` the N-step law,
//! [`SmpcHorizon`](super::SmpcHorizon). Each is a controller of its own, so that each
//! engine loop carries only its law's memory and code.

use super::offset_free::{
    self, load_saved, save_head, save_tail, DisturbanceEstimate, INTEGRAL_GAIN_RANGE,
};
use crate::control::planner::MAX_HORIZON;
use crate::control::{
    sliding_prediction, Actuator, ControlStep, Controller, InputBounds, Interval, MemoryState,
    Observation, SlidingPrediction, SmpcConfig,
};
use crate::error::{Error, Result};
use crate::lanes::Real;
use crate::plant::Plant;
use crate::surface::SlidingSurface;

/// The SMPC controller, built from validated [`SmpcConfig`] (or the first release's
/// [`SmpcParams`](crate::control::SmpcParams)); it runs the paper's law, and holds the
/// parameters, surface and limits the laws it selects run with.
#[derive(Debug, Clone, PartialEq)]
pub struct Smpc {
    params: SmpcConfig,
    surface: SlidingSurface,
    actuator: Actuator,
}

/// What the law remembers between steps: the prediction `s_m(k)` made at `k - 1`
/// (at `k = 0` there is none, and `s_bar(0) = 0` by convention), the law's factor
/// `k(g)` when the model's gain does not depend on the state (computed at `k = 0`), and
/// with `integral_gain > 0` the disturbance estimate (Section 14 of docs/theory.md).
/// A few words, `Copy`: it stays in registers in the engine's loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmpcMemory<V> {
    s_m: Option<V>,
    law_gain: Option<V>,
    estimate: Option<DisturbanceEstimate<V>>,
}

impl<V: Copy> SmpcMemory<V> {
    /// The disturbance estimate of the offset-free law (`None` with `integral_gain = 0`).
    pub fn estimate(&self) -> Option<DisturbanceEstimate<V>> {
        self.estimate
    }
}

/// `gamma` of (7): the paper asks for (0, 1); a negative `gamma` gives a reaching phase
/// whose sign does not flip every step (a damped oscillation for `sigma > |gamma| / 4`,
/// see docs/theory.md).
pub const GAMMA_RANGE: Interval = Interval::open(-1.0, 1.0);
/// `sigma` of (8).
pub const SIGMA_RANGE: Interval = Interval::closed_open(0.0, 1.0);

/// Saved per lane as `[s_m(k)]` (empty at `k = 0`; with an estimate `[s_m(k), p(k)]`
/// then `d^(k-1)`, see [`offset_free::SavedPredictions`]). The cached factor `k(g)` is not
/// saved: it is recomputed from the same constant `g` at the next step, to the same bits.
impl<V: Real> MemoryState<V> for SmpcMemory<V> {
    fn save(&self, lane: usize) -> Vec<f64> {
        let head = save_head(self.s_m, &self.estimate, lane);
        head.chain(save_tail(&self.estimate, lane)).collect()
    }
    fn load(fresh: &Self, saved: &[Vec<f64>]) -> Option<Self> {
        let saved = load_saved(saved, 0, fresh.estimate.is_some())?;
        Some(SmpcMemory {
            s_m: saved.s_m,
            law_gain: None,
            estimate: saved.estimate,
        })
    }
}

impl Smpc {
    /// Validates and builds the controller: `gamma` in [`GAMMA_RANGE`], `sigma` in
    /// [`SIGMA_RANGE`], `weight >= 0` and finite, a Schur `lam`, consistent bounds and
    /// rate limits (see [`Actuator::new`]), `horizon` in `1 ..= MAX_HORIZON`,
    /// `rate_weight >= 0` and finite, `integral_gain` in [`INTEGRAL_GAIN_RANGE`].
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
        INTEGRAL_GAIN_RANGE.check("integral_gain", params.integral_gain)?;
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
    /// The gain `kappa` of the disturbance estimate (14.1); 0: the paper's law.
    pub fn integral_gain(&self) -> f64 {
        self.params.integral_gain
    }
    /// The input weight `lambda` of (11).
    pub fn weight(&self) -> f64 {
        self.params.weight
    }
    /// The number of steps planned (1: a one-step law; more: the parameters select
    /// [`SmpcHorizon`](crate::control::SmpcHorizon)).
    pub fn horizon(&self) -> usize {
        self.params.horizon as usize
    }
    /// Whether the law works on the input's rate (rate limits or a rate weight), so needs
    /// `u(k-1)`: with `horizon = 1` the parameters then select
    /// [`SmpcRate`](crate::control::SmpcRate).
    pub fn uses_rate(&self) -> bool {
        self.actuator.rate().is_some() || self.params.rate_weight > 0.0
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
    pub(super) fn cached_law_gain<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        cache: &mut Option<V>,
        g: V,
    ) -> V {
        match *cache {
            Some(k) => k,
            None => {
                let k = self.law_gain(g);
                if model.gain_is_constant() {
                    *cache = Some(k);
                }
                k
            }
        }
    }

    /// The estimate at `k = 0` (`None` with `integral_gain = 0`).
    pub(super) fn fresh_estimate<V: Real>(&self) -> Option<DisturbanceEstimate<V>> {
        DisturbanceEstimate::fresh(self.params.integral_gain)
    }

    /// `known + d^(k)` after correcting the estimate with `s(k)` (14.1); `known` itself
    /// without an estimate.
    #[inline(always)]
    pub(super) fn with_estimate<V: Real>(
        &self,
        estimate: &mut Option<DisturbanceEstimate<V>>,
        s: V,
        known: V,
    ) -> V {
        offset_free::corrected_known(estimate, self.params.integral_gain, s, known)
    }

    /// `known + gamma s`: the part of the prediction (7) and of `h` (9) that does not
    /// depend on `s_bar` or `u`.
    #[inline(always)]
    pub(super) fn reaching<V: Real>(&self, s: V, known: V) -> V {
        s.mul_add(V::splat(self.params.gamma), known)
    }

    /// `h` of the cost (12): the prediction (7) without the input, corrected by
    /// `sigma s_bar` (9).
    #[inline(always)]
    pub(super) fn corrected<V: Real>(&self, s_bar: V, reaching: V) -> V {
        s_bar.mul_add(V::splat(self.params.sigma), reaching)
    }

    /// The minimiser of `J_1 = (h + g u)^2 + lambda u^2 + rho (u - u(k-1))^2` ((12') for
    /// `N = 1`), `u = (rho u(k-1) - g h) / (g^2 + lambda + rho)`, over the input's limits.
    #[inline(always)]
    pub(super) fn rate_weighted_law<V: Real>(&self, h: V, g: V, u_prev: V) -> V {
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
    /// When the parameters select another law (rate limits, a rate weight, a horizon
    /// `N > 1`): that law runs as its own controller (`SelectedLaw::selected_by(&smpc)`
    /// gives it; Python, the registry's dispatch and `BuiltinController::simulate` do this).
    fn memory<V: Real>(&self) -> SmpcMemory<V> {
        assert!(
            self.horizon() == 1 && !self.uses_rate(),
            "Smpc runs the paper's law; with rate limits, a rate weight or horizon > 1 run \
             SmpcRate::selected_by(&smpc) or SmpcHorizon::selected_by(&smpc), or \
             BuiltinController::from(smpc).simulate(..), which selects it"
        );
        SmpcMemory {
            s_m: None,
            law_gain: None,
            estimate: self.fresh_estimate(),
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
        let known = self.with_estimate(&mut memory.estimate, s, known); // (14.1)
        let reaching = self.reaching(s, known);
        let h = self.corrected(s_bar, reaching); // (9)
        let law_gain = self.cached_law_gain(model, &mut memory.law_gain, g);
        let u = self.receding_horizon_law(h, law_gain, None); // (13), (14)
                                                              // Prediction model (7) with the input actually applied, kept for s_bar(k+1).
        memory.s_m = Some(g.mul_add(u, reaching));
        offset_free::predict(&mut memory.estimate, g, u, known);
        ControlStep { u, s, s_bar, g }
    }
}
