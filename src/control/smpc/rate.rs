//! SMPC's one-step law on the input's rate (docs/theory.md, Sections 10-11): the law (13)
//! clipped to the box and to the rate interval around `u(k-1)` (its exact minimiser, the
//! cost (12) being a parabola in `u`), or with a rate weight `rho` the minimiser of (12')
//! for `N = 1`. Rate limits or a rate weight (with `horizon = 1`) select it
//! ([`SelectsLaw`](crate::control::SelectsLaw)): a controller of its own, so that the paper's law, which needs no
//! `u(k-1)`, runs without it.

use super::offset_free::{self, load_saved, save_head, save_tail, DisturbanceEstimate};
use super::paper::correction;
use crate::control::saved_lanes;
use crate::control::{
    sliding_prediction, Actuator, ControlStep, Controller, MemoryState, Observation,
    SlidingPrediction, Smpc, SmpcConfig,
};
use crate::lanes::Real;
use crate::plant::Plant;
use crate::surface::SlidingSurface;

/// The one-step law of an [`Smpc`] with rate limits or a rate weight.
#[derive(Debug, Clone, PartialEq)]
pub struct SmpcRate {
    smpc: Smpc,
}

/// What the law remembers between steps: the prediction `s_m(k)` made at `k - 1` (none
/// at `k = 0`), the input `u(k-1)` (`u_prev0` at `k = 0`), the law's factor `k(g)`
/// when the model's gain does not depend on the state, and the disturbance estimate of
/// the offset-free law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmpcRateMemory<V> {
    s_m: Option<V>,
    u_prev: V,
    law_gain: Option<V>,
    estimate: Option<DisturbanceEstimate<V>>,
}

/// Saved per lane as `[s_m(k)]` (empty at `k = 0`) followed by `u(k-1)`, the estimate
/// laid out as for [`SmpcPaper`](super::SmpcPaper); `k(g)` is recomputed, as there.
impl<V: Real> MemoryState<V> for SmpcRateMemory<V> {
    fn save(&self, lane: usize) -> Vec<f64> {
        let head = save_head(self.s_m, &self.estimate, lane);
        let u_prev = std::iter::once(self.u_prev.lane(lane));
        head.chain(u_prev)
            .chain(save_tail(&self.estimate, lane))
            .collect()
    }
    fn load(fresh: &Self, saved: &[Vec<f64>]) -> Option<Self> {
        let head = load_saved(saved, 1, fresh.estimate.is_some())?;
        Some(SmpcRateMemory {
            s_m: head.s_m,
            u_prev: saved_lanes(saved, head.first)?,
            law_gain: None,
            estimate: head.estimate,
        })
    }
    fn previous_input(&self, lane: usize) -> Option<f64> {
        Some(self.u_prev.lane(lane))
    }
}

impl SmpcRate {
    /// The law of `smpc`, which [`SelectsLaw`](crate::control::SelectsLaw) selected.
    pub(super) fn new(smpc: Smpc) -> Self {
        SmpcRate { smpc }
    }
    /// The controller whose law this is (its parameters, surface and limits).
    pub fn smpc(&self) -> &Smpc {
        &self.smpc
    }
    /// The parameters it was built from.
    pub fn params(&self) -> &SmpcConfig {
        self.smpc.params()
    }
}

impl Controller for SmpcRate {
    type Memory<V: Real> = SmpcRateMemory<V>;

    fn memory<V: Real>(&self) -> SmpcRateMemory<V> {
        SmpcRateMemory {
            s_m: None,
            u_prev: V::splat(self.smpc.params().u_prev0),
            law_gain: None,
            estimate: self.smpc.fresh_estimate(),
        }
    }

    fn surface(&self) -> &SlidingSurface {
        self.smpc.surface()
    }

    fn limits(&self) -> Option<&Actuator> {
        Some(self.smpc.actuator())
    }

    #[inline(always)]
    fn step<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        memory: &mut SmpcRateMemory<V>,
        obs: &Observation<V>,
    ) -> ControlStep<V> {
        let smpc = &self.smpc;
        let SlidingPrediction { s, known, g } = sliding_prediction(smpc.surface(), model, obs); // (4), (6)
        let s_bar = correction(memory.s_m, s); // (8)-(9)
        let known = smpc.with_estimate(&mut memory.estimate, s, known); // (14.1)
        let reaching = smpc.reaching(s, known);
        let h = smpc.corrected(s_bar, reaching); // (9)
        let u = if smpc.params().rate_weight > 0.0 {
            smpc.rate_weighted_law(h, g, memory.u_prev) // (12'), N = 1
        } else {
            let law_gain = smpc.cached_law_gain(model, &mut memory.law_gain, g);
            smpc.receding_horizon_law(h, law_gain, Some(memory.u_prev)) // (13), limited
        };
        memory.u_prev = u;
        // Prediction model (7) with the input actually applied, kept for s_bar(k+1).
        memory.s_m = Some(g.mul_add(u, reaching));
        offset_free::predict(&mut memory.estimate, g, u, known);
        ControlStep { u, s, s_bar, g }
    }
}
