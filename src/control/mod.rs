//! Controllers: one abstraction the closed loop drives, so the paper's law and
//! the baselines run through the same engine. The built-in ones are listed once, in
//! [`registry`].

mod actuator_limits;
mod interval;
mod linearised;
mod params;
pub mod planner;
mod reaching_law;
pub mod registry;
mod smpc;

pub use actuator_limits::{Actuator, InputBounds, RateLimits};
pub use interval::Interval;
pub use linearised::{step_over, MAX_LINEARISATIONS, SETTLED};
pub use params::ParamValue;
pub use planner::{HorizonMemory, MAX_HORIZON, SQP_MAX_SOLVES, SQP_TOLERANCE};
pub use reaching_law::{ReachingLawMemory, ReachingLawSmc};
pub(crate) use registry::with_controller;
pub use registry::{BuiltinController, ReachingLawConfig, SelectedLaw, SelectsLaw, SmpcConfig};
pub use smpc::{
    feedback_correction, DisturbanceEstimate, Smpc, SmpcHorizon, SmpcHorizonMemory, SmpcMemory,
    SmpcPaper, SmpcRate, SmpcRateMemory, GAMMA_RANGE, INTEGRAL_GAIN_RANGE, SIGMA_RANGE,
};

use crate::lanes::Real;
use crate::plant::{ModelSize, Plant};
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
    pub yd_ahead: V,
    /// An estimator's disturbance `w^(k) = d_gain d^(k|k)`, added to what the model
    /// predicts of `x_r(k+1)` (docs/theory.md, eq. (16.1)); `None`: none (the paper's law).
    pub disturbance: Option<V>,
    /// The input at which a model that is not affine in it is linearised
    /// ([`Plant::drift_gain_at`], docs/theory.md 12.6): set by [`step_over`]; `None` for
    /// a model affine in the input.
    pub linearised_at: Option<V>,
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

/// A per-step control law over a model plant: what the engine (`simulate`, Monte
/// Carlo, sweeps) drives. One implementation serves one run (`V = f64`) and a batch of
/// runs in lock-step (`V = Lanes<L>`): write it with [`Real`]'s operations only
/// (`mul_add`, `clip`, `sign`, ...), so every lane computes the same bits as a single
/// run.
///
/// Mandatory: [`Controller::Memory`] (what the law carries from step to step; `()` for
/// none; it implements [`MemoryState`] for checkpoints of bound laws), [`Controller::memory`] (its value at `k = 0`), [`Controller::surface`] (the
/// sliding surface `s(k)` is taken on, which also fixes the relative degree) and
/// [`Controller::step`]. Mark `step` `#[inline(always)]`: the engine's loop is compiled
/// per CPU feature level, and a law compiled on its own would turn every multiply-add
/// into a library call.
///
/// To make a new controller available from Python and to the studies, add its entry
/// (type, parameter struct, parameters with defaults) to
/// `registry::for_each_controller!` and give its type `new(params) -> Result<Self>` and
/// `params(&self)`; everything else (Python class, `params`, pickling, dispatch) is
/// generated.
///
/// # Example
///
/// A deadbeat law on the model: `u(k)` makes the predicted `s(k+1)` zero (Gao's reaching
/// law with `q ts = 1`, `eps = 0`).
///
/// ```
/// use smpc_rs::control::{sliding_prediction, ControlStep, Controller, Observation};
/// use smpc_rs::lanes::Real;
/// use smpc_rs::plant::Plant;
/// use smpc_rs::SlidingSurface;
///
/// struct Deadbeat {
///     surface: SlidingSurface,
/// }
///
/// impl Controller for Deadbeat {
///     type Memory<V: Real> = ();
///     fn memory<V: Real>(&self) {}
///     fn surface(&self) -> &SlidingSurface {
///         &self.surface
///     }
///     #[inline(always)]
///     fn step<V: Real, M: Plant<V>>(&self, model: &M, _: &mut (), obs: &Observation<V>) -> ControlStep<V> {
///         let p = sliding_prediction(&self.surface, model, obs); // s(k+1) = known + g u
///         let u = -(p.known / p.g);
///         ControlStep { u, s: p.s, s_bar: V::splat(0.0), g: p.g }
///     }
/// }
///
/// // One step on the paper's ship at xi = [0.1, 0.1], tracking 0: s(k+1) is zero.
/// let ship = smpc_rs::BuiltinPlant::new("ShipCourse", &[]).unwrap();
/// let law = Deadbeat { surface: SlidingSurface::new(vec![-0.5]).unwrap() };
/// let xi = [0.1, 0.1];
/// let obs = Observation { xi: &xi, eta: &[], xi_tilde: &xi, yd_ahead: 0.0, disturbance: None, linearised_at: None };
/// let step = law.step(&ship, &mut (), &obs);
/// let (f, g) = ship.drift_gain(&xi, &[]);
/// let next = [xi[1], f + g * step.u];
/// assert!(law.surface().value(&next).abs() < 1e-12);
/// ```
pub trait Controller {
    /// Memory carried from one step to the next (fresh for every run).
    type Memory<V: Real>: Clone + std::fmt::Debug;
    /// The memory at `k = 0`.
    fn memory<V: Real>(&self) -> Self::Memory<V>;
    /// The sliding surface (6) the law works on.
    fn surface(&self) -> &SlidingSurface;
    /// The relative degree the controller is built for (`len(lam) + 1`).
    fn r(&self) -> usize {
        self.surface().r()
    }
    /// Computes `u(k)` from the observation, using `model` for `f` and `g`.
    fn step<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        memory: &mut Self::Memory<V>,
        obs: &Observation<V>,
    ) -> ControlStep<V>;
    /// The box and rate limits of a law whose memory holds `u(k-1)`
    /// ([`MemoryState::previous_input`]): a checkpoint's `u(k-1)` is checked against them.
    fn limits(&self) -> Option<&Actuator> {
        None
    }
    /// Whether the law itself evaluates a model that is not affine in the input at the
    /// inputs it plans (the horizon law); [`step_over`] iterates the others on the model
    /// linearised at their own input (docs/theory.md 12.6).
    fn linearises_itself(&self) -> bool {
        false
    }
    /// What one lane-step costs, about, in lane-steps of the paper's law (1): from it a
    /// caller decides whether a step is long enough to answer Ctrl-C and let other threads
    /// run meanwhile. A law whose single step may take long also asks for a stop inside it
    /// ([`crate::interrupt::cut_short`]).
    fn step_cost(&self) -> usize {
        1
    }
    /// The heap bytes a memory over `V` holds once stepped with a model of the sizes
    /// `model`, beyond `size_of::<Memory<V>>()` (allocator's share included): a bound law
    /// counts its lanes' memories before making them, so that lanes that cannot all be
    /// had are refused up front, not an abort in a later step.
    fn memory_heap_bytes<V: Real>(&self, _model: ModelSize) -> usize {
        0
    }
    /// The heap bytes of a workspace the law grows once per thread that steps it (counted
    /// with [`Controller::memory_heap_bytes`]).
    fn workspace_bytes(&self, _eta_dim: usize) -> usize {
        0
    }
}

/// A controller's memory as numbers, lane by lane: what a bound law's checkpoint holds
/// ([`BoundLaw::state`](crate::step_api::BoundLaw::state)). Loading what was saved must
/// continue the law exactly.
pub trait MemoryState<V: Real>: Sized {
    /// Lane `lane`'s memory as numbers.
    fn save(&self, lane: usize) -> Vec<f64>;
    /// The memory of `V::WIDTH` lanes from their saved numbers (one entry per lane);
    /// `None` if they cannot be one. `fresh` is the same controller's memory at `k = 0`
    /// ([`Controller::memory`]): it tells what the numbers hold (for example whether a
    /// previous input is among them).
    fn load(fresh: &Self, saved: &[Vec<f64>]) -> Option<Self>;
    /// The input `u(k-1)` lane `lane`'s memory holds, if it holds one (checked, when a
    /// checkpoint is loaded, against the law's [`Controller::limits`]).
    fn previous_input(&self, _lane: usize) -> Option<f64> {
        None
    }
}

/// No memory (laws that look only at the present sample).
impl<V: Real> MemoryState<V> for () {
    fn save(&self, _lane: usize) -> Vec<f64> {
        Vec::new()
    }
    fn load(_fresh: &Self, saved: &[Vec<f64>]) -> Option<Self> {
        (saved.len() == V::WIDTH && saved.iter().all(Vec::is_empty)).then_some(())
    }
}

/// Entry `i` of every lane's saved numbers (`saved[lane][i]`) as one value over lanes;
/// `None` if a lane lacks it or it is not finite (a helper for [`MemoryState::load`]).
pub fn saved_lanes<V: Real>(saved: &[Vec<f64>], i: usize) -> Option<V> {
    let mut v = V::splat(0.0);
    for (lane, values) in saved.iter().enumerate() {
        let x = *values.get(i)?;
        if !x.is_finite() {
            return None;
        }
        v.set_lane(lane, x);
    }
    Some(v)
}

/// The sliding variable `s(k)` (6) and what the model says of `s(k+1)` before the input
/// acts: `s(k+1) = known + g u(k) + w(k)`, `known = [0 Lambda^T] xi_tilde(k) - y_d(k+r) + f`
/// (eqs. (4), (15)), plus an estimator's disturbance `w^(k)` when the observation has one
/// (16.1). Every law on a sliding surface starts from these three numbers.
#[derive(Debug, Clone, Copy)]
pub struct SlidingPrediction<V> {
    /// `s(k)`, eq. (6).
    pub s: V,
    /// Everything in the model's `s(k+1)` that the input does not multiply.
    pub known: V,
    /// The model's input gain `g(xi, eta)`.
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
    let (f, g) = match obs.linearised_at {
        None => model.drift_gain(obs.xi, obs.eta),
        Some(at) => model.drift_gain_at(obs.xi, obs.eta, at),
    };
    let known = surface.shifted(obs.xi_tilde, -obs.yd_ahead) + f;
    let known = match obs.disturbance {
        None => known,
        Some(w) => known + w,
    };
    SlidingPrediction { s, known, g }
}
