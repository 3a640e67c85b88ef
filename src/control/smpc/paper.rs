//! The paper's law: prediction model (7), feedback correction (8)-(9) and the
//! closed-form one-step receding-horizon law (13) (law (14) when the weight is zero),
//! clipped to the input bounds. An SMPC without rate limits, rate weight or horizon runs
//! it ([`SelectsLaw`](crate::control::SelectsLaw)).

use super::offset_free::{self, load_saved, save_head, save_tail, DisturbanceEstimate};
use crate::control::{
    sliding_prediction, ControlStep, Controller, MemoryState, Observation, SlidingPrediction, Smpc,
    SmpcConfig,
};
use crate::lanes::Real;
use crate::plant::Plant;
use crate::surface::SlidingSurface;

/// The paper's law of an [`Smpc`] without rate limits, rate weight or horizon.
#[derive(Debug, Clone, PartialEq)]
pub struct SmpcPaper {
    smpc: Smpc,
}

impl SmpcPaper {
    /// The law of `smpc`, which [`SelectsLaw`](crate::control::SelectsLaw) selected.
    pub(super) fn new(smpc: Smpc) -> Self {
        SmpcPaper { smpc }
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

impl Controller for SmpcPaper {
    type Memory<V: Real> = SmpcMemory<V>;

    fn memory<V: Real>(&self) -> SmpcMemory<V> {
        SmpcMemory {
            s_m: None,
            law_gain: None,
            estimate: self.smpc.fresh_estimate(),
        }
    }

    fn surface(&self) -> &SlidingSurface {
        self.smpc.surface()
    }

    #[inline(always)]
    fn step<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        memory: &mut SmpcMemory<V>,
        obs: &Observation<V>,
    ) -> ControlStep<V> {
        let smpc = &self.smpc;
        let SlidingPrediction { s, known, g } = sliding_prediction(smpc.surface(), model, obs); // (4), (6)
        let s_bar = feedback_correction(memory, s);
        let known = smpc.with_estimate(&mut memory.estimate, s, known); // (14.1)
        let reaching = smpc.reaching(s, known);
        let h = smpc.corrected(s_bar, reaching); // (9)
        let law_gain = smpc.cached_law_gain(model, &mut memory.law_gain, g);
        let u = smpc.receding_horizon_law(h, law_gain, None); // (13), (14)
                                                              // Prediction model (7) with the input actually applied, kept for s_bar(k+1).
        memory.s_m = Some(g.mul_add(u, reaching));
        offset_free::predict(&mut memory.estimate, g, u, known);
        ControlStep { u, s, s_bar, g }
    }
}
