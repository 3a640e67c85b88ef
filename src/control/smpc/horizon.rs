//! SMPC with a horizon `N > 1` (docs/theory.md, Section 11): the paper's surface (6),
//! prediction (7) and feedback correction (8)-(9), with the N-step plan of
//! [`crate::control::planner`] under the box and the rate limits in place of the one-step
//! law (13). `SMPC(horizon=N)` selects it ([`SelectsLaw`](crate::control::SelectsLaw)): a controller of its own, so the
//! engine compiles it apart from the one-step law, whose loop keeps its few words of
//! memory in registers.

use super::offset_free::{self, load_saved, save_head, save_tail, DisturbanceEstimate};
use super::paper::correction;
use crate::control::planner::{Horizon, HorizonMemory, PlanStart};
use crate::control::saved_lanes;
use crate::control::{
    sliding_prediction, Actuator, ControlStep, Controller, MemoryState, Observation,
    SlidingPrediction, Smpc, SmpcConfig,
};
use crate::lanes::Real;
use crate::plant::{ModelSize, Plant};
use crate::surface::SlidingSurface;

/// The N-step SMPC law of an [`Smpc`] whose `horizon` is `N > 1`.
#[derive(Debug, Clone, PartialEq)]
pub struct SmpcHorizon {
    smpc: Smpc,
    horizon: Horizon,
}

/// What the N-step law remembers between steps: the prediction `s_m(k)` made at `k - 1`
/// (none at `k = 0`), the input `u(k-1)`, the previous plan, shifted, and the
/// disturbance estimate of the offset-free law.
#[derive(Debug, PartialEq)]
pub struct SmpcHorizonMemory<V> {
    s_m: Option<V>,
    u_prev: V,
    plan: HorizonMemory<V>,
    estimate: Option<DisturbanceEstimate<V>>,
}

impl<V: Clone> Clone for SmpcHorizonMemory<V> {
    fn clone(&self) -> Self {
        SmpcHorizonMemory {
            s_m: self.s_m.clone(),
            u_prev: self.u_prev.clone(),
            plan: self.plan.clone(),
            estimate: self.estimate.clone(),
        }
    }
    /// Reuses the plan's buffers (the step API clones a memory every step).
    fn clone_from(&mut self, source: &Self) {
        self.s_m.clone_from(&source.s_m);
        self.u_prev.clone_from(&source.u_prev);
        self.plan.clone_from(&source.plan);
        self.estimate.clone_from(&source.estimate);
    }
}

/// Saved per lane as `[s_m(k)]` (empty at `k = 0`), `u(k-1)` and the shifted plan (`N`
/// inputs): the one-step law's layout with the plan after it (and the estimate's numbers
/// where [`SmpcPaper`](super::SmpcPaper) puts them).
impl<V: Real> MemoryState<V> for SmpcHorizonMemory<V> {
    fn save(&self, lane: usize) -> Vec<f64> {
        let head = save_head(self.s_m, &self.estimate, lane);
        let u_prev = std::iter::once(&self.u_prev);
        let plan = u_prev.chain(self.plan.plan()).map(|v| v.lane(lane));
        head.chain(plan)
            .chain(save_tail(&self.estimate, lane))
            .collect()
    }
    fn load(fresh: &Self, saved: &[Vec<f64>]) -> Option<Self> {
        let plan_len = fresh.plan.plan().len();
        let head = load_saved(saved, 1 + plan_len, fresh.estimate.is_some())?;
        let first = head.first;
        let plan = (0..plan_len).map(|j| saved_lanes(saved, first + 1 + j));
        Some(SmpcHorizonMemory {
            s_m: head.s_m,
            u_prev: saved_lanes(saved, first)?,
            plan: fresh.plan.with_plan(plan.collect::<Option<Vec<V>>>()?)?,
            estimate: head.estimate,
        })
    }
    fn previous_input(&self, lane: usize) -> Option<f64> {
        Some(self.u_prev.lane(lane))
    }
}

impl SmpcHorizon {
    /// The N-step law of `smpc` (`horizon > 1`), which [`SelectsLaw`](crate::control::SelectsLaw) selected.
    pub(super) fn new(smpc: Smpc) -> Self {
        let p = smpc.params();
        let actuator = smpc.actuator();
        let (bounds, rate) = (actuator.bounds(), actuator.rate());
        let horizon = Horizon::new(
            smpc.horizon(),
            smpc.surface(),
            p.gamma,
            p.sigma,
            p.weight,
            p.rate_weight,
            (
                bounds.lower().unwrap_or(f64::NEG_INFINITY),
                bounds.upper().unwrap_or(f64::INFINITY),
            ),
            rate.map_or((f64::NEG_INFINITY, f64::INFINITY), |r| (r.down(), r.up())),
        );
        SmpcHorizon { smpc, horizon }
    }
    /// The controller it plans for (its parameters, surface and limits).
    pub fn smpc(&self) -> &Smpc {
        &self.smpc
    }
    /// The parameters it was built from.
    pub fn params(&self) -> &SmpcConfig {
        self.smpc.params()
    }
}

impl Controller for SmpcHorizon {
    type Memory<V: Real> = SmpcHorizonMemory<V>;

    fn memory<V: Real>(&self) -> SmpcHorizonMemory<V> {
        let u_prev0 = self.smpc.params().u_prev0;
        SmpcHorizonMemory {
            s_m: None,
            u_prev: V::splat(u_prev0),
            plan: self.horizon.memory(u_prev0),
            estimate: self.smpc.fresh_estimate(),
        }
    }

    /// The rollout evaluates a linearised model at each step's planned input, and the
    /// planner's Gauss-Newton iteration is then the nonlinear model's (12.6).
    fn linearises_itself(&self) -> bool {
        true
    }

    fn surface(&self) -> &SlidingSurface {
        self.smpc.surface()
    }

    fn limits(&self) -> Option<&Actuator> {
        Some(self.smpc.actuator())
    }

    fn step_cost(&self) -> usize {
        self.horizon.step_cost()
    }

    fn memory_heap_bytes<V: Real>(&self, model: ModelSize) -> usize {
        self.horizon.memory_bytes::<V>(self.r(), model)
    }

    fn workspace_bytes(&self, eta_dim: usize) -> usize {
        self.horizon.workspace_bytes(self.r(), eta_dim)
    }

    #[inline(always)]
    fn step<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        memory: &mut SmpcHorizonMemory<V>,
        obs: &Observation<V>,
    ) -> ControlStep<V> {
        let surface = self.smpc.surface();
        let s = surface.value(obs.xi_tilde); // (6)
        let s_bar = correction(memory.s_m, s); // (8)-(9)
        offset_free::correct(&mut memory.estimate, self.smpc.params().integral_gain, s); // (14.1)
        let u_prev = memory.u_prev;
        let start = PlanStart {
            s,
            s_bar,
            u_prev,
            disturbance: held_disturbance(
                memory.estimate.map(|e| e.disturbance()),
                obs.disturbance,
            ),
        };
        let planned = self.horizon.step(model, obs, start, &mut memory.plan); // (12')
        let u = self.smpc.actuator().limit(planned, Some(u_prev));
        memory.u_prev = u;
        // Prediction model (7) with the input actually applied, kept for s_bar(k+1); a
        // model not affine in the input linearised at that input, where f + g u is its
        // x_r(k+1) (docs/theory.md 12.6).
        let at = if M::MAY_LINEARISE && model.linearised() {
            Some(u)
        } else {
            obs.linearised_at
        };
        let here = Observation {
            linearised_at: at,
            ..*obs
        };
        let SlidingPrediction { known, g, .. } = sliding_prediction(surface, model, &here); // (4)
        let known = offset_free::plus_estimate(&memory.estimate, known);
        let reaching = self.smpc.reaching(s, known);
        memory.s_m = Some(g.mul_add(u, reaching));
        offset_free::predict(&mut memory.estimate, g, u, known);
        ControlStep { u, s, s_bar, g }
    }
}

/// The disturbance held over the horizon's rollout: the offset-free law's `d^(k)` (14.1)
/// plus an estimator's `w^(k)` (16.1), whichever the step has.
#[inline(always)]
fn held_disturbance<V: Real>(law: Option<V>, estimator: Option<V>) -> Option<V> {
    match (law, estimator) {
        (Some(a), Some(b)) => Some(a + b),
        (a, b) => a.or(b),
    }
}
