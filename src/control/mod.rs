//! Controllers: one abstraction the closed loop drives, so the paper's law and
//! later baselines run through the same engine.

mod bounds;
mod smpc;

pub use bounds::InputBounds;
pub use smpc::{Smpc, SmpcMemory};

use crate::plant::Plant;

/// What the controller sees at step `k` (full state feedback, as in the paper).
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// `xi(k) = [y(k) ... y(k+r-1)]`.
    pub xi: &'a [f64],
    /// `eta(k)`.
    pub eta: &'a [f64],
    /// `xi_tilde(k) = xi(k) - xi_d(k)`.
    pub xi_tilde: &'a [f64],
    /// `y_d(k + r)`, the reference preview the law needs (eq. (7)).
    pub yd_ahead: f64,
}

/// What a controller returns for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlStep {
    /// The input `u(k)` applied to the plant.
    pub u: f64,
    /// The sliding variable `s(k)`, eq. (6).
    pub s: f64,
    /// The correction term `s_bar(k) = s(k) - s_m(k)` (0 for controllers without one).
    pub s_bar: f64,
    /// The model's input gain `g` the law divided by (checked for zero by the loop).
    pub g: f64,
}

/// A per-step control law over a model plant.
pub trait Controller {
    /// Memory carried from one step to the next (reset for every run).
    type Memory: Default + Clone;
    /// The relative degree the controller is built for.
    fn r(&self) -> usize;
    /// Computes `u(k)` from the observation, using `model` for `f` and `g`.
    fn step<M: Plant>(
        &self,
        model: &M,
        memory: &mut Self::Memory,
        obs: &Observation,
    ) -> ControlStep;
}
