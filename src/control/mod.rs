//! Controllers: one abstraction the closed loop drives, so the paper's law and
//! later baselines run through the same engine.

mod bounds;
mod reaching_law;
mod smpc;

pub use bounds::InputBounds;
pub use reaching_law::ReachingLawSmc;
pub use smpc::{feedback_correction, Smpc, SmpcMemory};

use crate::lanes::Real;
use crate::plant::Plant;
use crate::surface::SlidingSurface;

/// What the controller sees at step `k` (full state feedback, as in the paper),
/// for one run (`V = f64`) or a batch of runs in lock-step.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a, V> {
    /// `xi(k) = [y(k) ... y(k+r-1)]` as measured.
    pub xi: &'a [V],
    /// `eta(k)`.
    pub eta: &'a [V],
    /// `xi_tilde(k) = xi(k) - xi_d(k)`.
    pub xi_tilde: &'a [V],
    /// `y_d(k + r)`, the reference preview the law needs (eq. (7)).
    pub yd_ahead: f64,
}

/// What a controller returns for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlStep<V> {
    /// The input `u(k)` applied to the plant.
    pub u: V,
    /// The sliding variable `s(k)`, eq. (6).
    pub s: V,
    /// The correction term `s_bar(k) = s(k) - s_m(k)` (0 for controllers without one).
    pub s_bar: V,
    /// The model's input gain `g` the law divided by (checked for zero by the loop).
    pub g: V,
}

/// A per-step control law over a model plant.
pub trait Controller {
    /// Memory carried from one step to the next (fresh for every run).
    type Memory<V: Real>: Clone;
    /// The memory at `k = 0`.
    fn memory<V: Real>(&self) -> Self::Memory<V>;
    /// The relative degree the controller is built for.
    fn r(&self) -> usize;
    /// Computes `u(k)` from the observation, using `model` for `f` and `g`.
    fn step<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        memory: &mut Self::Memory<V>,
        obs: &Observation<V>,
    ) -> ControlStep<V>;
}

/// The sliding variable `s(k)` (6) and what the model says of `s(k+1)` before the input
/// acts: `s(k+1) = known + g u(k) + w(k)`, `known = [0 Lambda^T] xi_tilde(k) - y_d(k+r) + f`
/// (eqs. (4), (15)). Every law on a sliding surface starts from these three numbers.
#[derive(Debug, Clone, Copy)]
pub struct SlidingPrediction<V> {
    pub s: V,
    pub known: V,
    pub g: V,
}

/// [`SlidingPrediction`] of the observation under `model`.
#[inline(always)]
pub fn sliding_prediction<V: Real, M: Plant<V>>(
    surface: &SlidingSurface,
    model: &M,
    obs: &Observation<V>,
) -> SlidingPrediction<V> {
    let s = surface.value(obs.xi_tilde);
    let (f, g) = model.drift_gain(obs.xi, obs.eta);
    let known = surface.shifted(obs.xi_tilde, V::splat(-obs.yd_ahead)) + f;
    SlidingPrediction { s, known, g }
}
