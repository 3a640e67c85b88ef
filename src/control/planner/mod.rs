//! The horizon law (docs/theory.md, Section 11): at every step, the plan
//! `v_0 .. v_{N-1}` minimising the N-step cost (12') under the box and the rate limits,
//! by sequential quadratic programming (Gauss-Newton) on the model rolled forward,
//! warm started from the previous plan shifted by one sample or as it was (the one of
//! lower cost); the first input is applied.
//!
//! The model is evaluated over the engine's number type `V` (all lanes of a batch at
//! once: the rollout and the finite-difference derivatives); the linear algebra runs per
//! lane in `f64` ([`qp`]), in a per-thread workspace. Each lane iterates until its
//! own plan has converged, so a run's result does not depend on its batch.
//!
//! The rooms: this file (the law's data and memory, the iteration and its warm start),
//! `rollout` (the model rolled forward along a plan, and its linearisation),
//! `condensing` (per lane, the QP of one Gauss-Newton step condensed from the
//! linearisation, and its solve), `scaling` (the powers of two that keep that QP in
//! `f64`'s range) and [`qp`] (the box-and-rate QP solver).

mod condensing;
pub mod qp;
mod rollout;
mod scaling;

use crate::control::Observation;
use crate::cpu::widest_build;
use crate::interrupt::cut_short;
use crate::lanes::Real;
use crate::memory::heap_bytes;
use crate::plant::{ModelSize, Plant};
use crate::surface::SlidingSurface;
use condensing::{LaneWork, LANE_WORK};
use rollout::Rollout;

/// The longest horizon accepted (the QP is dense: `O(N^2)` memory, up to `O(N^3)` time).
pub const MAX_HORIZON: usize = 256;
/// Quadratic programs solved per step at most (Gauss-Newton iterations).
pub const SQP_MAX_SOLVES: usize = 4;
/// The plan has converged when a solve moves it by at most this times the largest finite
/// limit plus `max |v|` (`qp::BoxRateQp::scale`).
pub const SQP_TOLERANCE: f64 = 1e-10;

/// What the law measured at `k` that a plan starts from, per lane: `s(k)`, `s_bar(k)`,
/// `u(k-1)`, and the offset-free law's disturbance estimate `d^(k)` (docs/theory.md,
/// Section 14; `None`: the paper's law).
#[derive(Debug, Clone, Copy)]
pub(crate) struct PlanStart<V> {
    pub s: V,
    pub s_bar: V,
    pub u_prev: V,
    pub disturbance: Option<V>,
}

/// The horizon law's fixed data.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Horizon {
    n: usize,
    gamma: f64,
    sigma: f64,
    weight: f64,
    rate_weight: f64,
    /// `[Lambda^T 1]` of (6).
    coeffs: Vec<f64>,
    u_min: f64,
    u_max: f64,
    down: f64,
    up: f64,
}

/// The horizon law's part of the controller's memory: the plan made at the previous step
/// shifted by one sample (its last input repeated), and buffers over `V` for the rollout.
#[derive(Debug, PartialEq)]
pub struct HorizonMemory<V> {
    plan: Vec<V>,
    scratch: Rollout<V>,
}

impl<V: Clone> Clone for HorizonMemory<V> {
    fn clone(&self) -> Self {
        HorizonMemory {
            plan: self.plan.clone(),
            scratch: self.scratch.clone(),
        }
    }
    /// Reuses the buffers (the step API clones a memory every step).
    fn clone_from(&mut self, source: &Self) {
        self.plan.clone_from(&source.plan);
        self.scratch.clone_from(&source.scratch);
    }
}

impl<V> HorizonMemory<V> {
    /// The shifted plan.
    pub fn plan(&self) -> &[V] {
        &self.plan
    }
}

impl<V: Real> HorizonMemory<V> {
    /// The same memory with `plan` as its plan; `None` if the length differs.
    pub fn with_plan(&self, plan: Vec<V>) -> Option<Self> {
        (plan.len() == self.plan.len()).then(|| HorizonMemory {
            plan,
            scratch: Rollout::default(),
        })
    }
}

impl Horizon {
    /// The law for `n >= 2` steps; the limits as the actuator has them (`inf` when open).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        n: usize,
        surface: &SlidingSurface,
        gamma: f64,
        sigma: f64,
        weight: f64,
        rate_weight: f64,
        (u_min, u_max): (f64, f64),
        (down, up): (f64, f64),
    ) -> Self {
        let mut coeffs = surface.lam().to_vec();
        coeffs.push(1.0);
        Horizon {
            n,
            gamma,
            sigma,
            weight,
            rate_weight,
            coeffs,
            u_min,
            u_max,
            down,
            up,
        }
    }

    /// The heap bytes a memory over `V` holds once stepped with a model of relative degree
    /// `r` and the sizes `model`: the plan and the rollout's buffers.
    pub(crate) fn memory_bytes<V: Real>(&self, r: usize, model: ModelSize) -> usize {
        let (m, advance) = (model.eta_dim, model.advance_scratch);
        heap_bytes::<V>(self.n) + Rollout::<V>::bytes(self.n, r, m, advance)
    }

    /// The heap bytes of the per-thread workspace of the linear algebra (`O(N^2)`: 1.1 MB
    /// for `N = 256`), for a model of relative degree `r` and `m` internal states.
    pub(crate) fn workspace_bytes(&self, r: usize, m: usize) -> usize {
        LaneWork::bytes(self.n, r + m)
    }

    /// A lane-step's cost in lane-steps of the paper's law, about: `N^2` (measured,
    /// optimised build, a step of the ship from a warm plan: `N = 25` about 8 us, 400 of
    /// the paper's law's 20 ns; `N = 256` 0.4 to 1.4 ms; a cold plan costs up to `N^3/12`,
    /// but asks for a stop inside, [`crate::interrupt::cut_short`]).
    pub(crate) fn step_cost(&self) -> usize {
        self.n * self.n
    }

    /// The memory at `k = 0`: the constant plan `u(-1)`.
    pub(crate) fn memory<V: Real>(&self, u_prev0: f64) -> HorizonMemory<V> {
        HorizonMemory {
            plan: vec![V::splat(u_prev0); self.n],
            scratch: Rollout::default(),
        }
    }

    /// The first input of the plan minimising (12') from the observation and `start`;
    /// the memory's plan becomes the new plan shifted by one sample. A lane whose data
    /// are not finite gets NaN (the engine then stops it).
    #[inline(always)]
    pub(crate) fn step<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        obs: &Observation<V>,
        start: PlanStart<V>,
        memory: &mut HorizonMemory<V>,
    ) -> V {
        let (solves, tolerance) = (SQP_MAX_SOLVES, SQP_TOLERANCE);
        // SAFETY: `widest_build` chose the build because the CPU supports it.
        unsafe {
            plan_in(
                widest_build(V::WIDTH),
                self,
                model,
                obs,
                start,
                memory,
                solves,
                tolerance,
            );
        }
        let u = memory.plan[0];
        memory.plan.copy_within(1.., 0);
        u
    }

    /// The memory's plan improved by at most `solves` Gauss-Newton steps, each lane until
    /// its plan moves by at most `tolerance` times the QP's scale. The rollouts run here, over all
    /// lanes, the linear algebra per lane. Compiled once per CPU build as a function of its
    /// own ([`plan_in`]): a step of the planner costs microseconds, so the call is free,
    /// and inlined into every step loop it made each of them several times larger.
    #[inline(always)]
    fn plan<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        obs: &Observation<V>,
        start: PlanStart<V>,
        memory: &mut HorizonMemory<V>,
        solves: usize,
        tolerance: f64,
    ) {
        let (n, r, m) = (self.n, obs.xi.len(), obs.eta.len());
        let advance = ModelSize::of(model).advance_scratch;
        let sc = &mut memory.scratch;
        sc.resize(n, r, m, advance, V::WIDTH);
        sc.pending.fill(true);
        // Once stopped from outside (Ctrl-C), the plan stays as it is: the loop discards it.
        if cut_short(0) {
            return;
        }
        self.choose_start(model, obs, start, memory);
        let (sc, u_prev) = (&mut memory.scratch, start.u_prev);
        for _ in 0..solves {
            self.rollout(model, obs, start, &memory.plan, sc);
            LANE_WORK.with_borrow_mut(|work| {
                work.resize(n, r + m);
                for lane in 0..V::WIDTH {
                    if sc.pending[lane] {
                        // The condensing's work; the QP asks per iteration.
                        if cut_short(n * n * (r + m) / 16) {
                            sc.pending.fill(false);
                            return;
                        }
                        let up = u_prev.lane(lane);
                        let moved = self.solve_lane(lane, sc, up, &mut memory.plan, work);
                        sc.pending[lane] = moved.is_some_and(|moved| moved > tolerance);
                    }
                }
            });
            if !sc.pending.iter().any(|&p| p) {
                break;
            }
        }
    }

    /// Each lane's warm start: the memory's plan (the previous plan shifted by one sample,
    /// its last input repeated) or the previous plan as it was (`u(k-1)` and the shifted
    /// plan's first `N - 1` inputs), whichever has the lower cost (12'). While the plan
    /// moves along the horizon (a manoeuvre), the shifted one is the better guess; at a
    /// steady state under an active limit the plan keeps meeting the limit the same number
    /// of samples ahead, the previous plan is the new one to rounding, and the first
    /// solve confirms it. Either way the iteration converges to the same plan.
    #[inline(always)]
    fn choose_start<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        obs: &Observation<V>,
        start: PlanStart<V>,
        memory: &mut HorizonMemory<V>,
    ) {
        let (n, u_prev) = (self.n, start.u_prev);
        let sc = &mut memory.scratch;
        let mut previous = std::mem::take(&mut sc.previous);
        previous[0] = u_prev;
        previous[1..].copy_from_slice(&memory.plan[..n - 1]);
        let mut costs = [V::splat(0.0); 2]; // shifted, previous
        for (i, cost) in costs.iter_mut().enumerate() {
            let plan = if i == 0 { &memory.plan } else { &previous };
            self.roll_forward(model, obs, start, plan, sc, false);
            *cost = self.cost(plan, u_prev, &sc.residual);
        }
        for lane in 0..V::WIDTH {
            if costs[1].lane(lane) < costs[0].lane(lane) {
                for (p, q) in memory.plan.iter_mut().zip(&previous) {
                    p.set_lane(lane, q.lane(lane));
                }
            }
        }
        sc.previous = previous;
    }

    /// The cost (12') of `plan` from its rollout's residuals: `sum e_j^2 + lambda sum v_j^2
    /// + rho sum (v_j - v_{j-1})^2` (`v_{-1} = u(k-1)`).
    #[inline(always)]
    fn cost<V: Real>(&self, plan: &[V], u_prev: V, residual: &[V]) -> V {
        let (mut e2, mut v2, mut dv2) = (V::splat(0.0), V::splat(0.0), V::splat(0.0));
        let mut before = u_prev;
        for (&v, &e) in plan.iter().zip(residual) {
            e2 = e2 + e * e;
            v2 = v2 + v * v;
            dv2 = dv2 + (v - before) * (v - before);
            before = v;
        }
        e2 + v2 * self.weight + dv2 * self.rate_weight
    }
}

/// [`Horizon::plan`] as a free function, for [`plan_in`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn plan_lanes<V: Real, M: Plant<V>>(
    horizon: &Horizon,
    model: &M,
    obs: &Observation<V>,
    start: PlanStart<V>,
    memory: &mut HorizonMemory<V>,
    solves: usize,
    tolerance: f64,
) {
    horizon.plan(model, obs, start, memory, solves, tolerance);
}

crate::cpu::per_build! {
    /// [`Horizon::plan`] in the build `build`.
    fn plan_in[plan_portable, plan_avx2, plan_avx512]
    <V: Real, M: Plant<V>>
    (
        horizon: &Horizon,
        model: &M,
        obs: &Observation<V>,
        start: PlanStart<V>,
        memory: &mut HorizonMemory<V>,
        solves: usize,
        tolerance: f64,
    ) -> () = plan_lanes;
}

#[cfg(test)]
mod tests;
