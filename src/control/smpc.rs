//! The paper's sliding-mode predictive controller: prediction model (7), feedback
//! correction (8)-(9), and the closed-form one-step receding-horizon law (13)
//! (law (14) when the weight is zero).

use super::{
    sliding_prediction, ControlStep, Controller, InputBounds, Interval, MemoryState, Observation,
    SlidingPrediction, SmpcParams,
};
use crate::error::{Error, Result};
use crate::lanes::Real;
use crate::plant::Plant;
use crate::surface::SlidingSurface;

/// The SMPC law, built from validated [`SmpcParams`].
#[derive(Debug, Clone, PartialEq)]
pub struct Smpc {
    params: SmpcParams,
    surface: SlidingSurface,
    bounds: InputBounds,
}

/// What the law remembers between steps: the prediction `s_m(k)` made at `k - 1`
/// (at `k = 0` there is none, and `s_bar(0) = 0` by convention), and the law's factor
/// `k(g)` when the model's gain does not depend on the state (computed at `k = 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmpcMemory<V> {
    s_m: Option<V>,
    law_gain: Option<V>,
}

/// `gamma` of (7): the paper asks for (0, 1); a negative `gamma` gives a reaching phase
/// whose sign does not flip every step (a damped oscillation for `sigma > |gamma| / 4`,
/// see docs/theory.md).
pub const GAMMA_RANGE: Interval = Interval::open(-1.0, 1.0);
/// `sigma` of (8).
pub const SIGMA_RANGE: Interval = Interval::closed_open(0.0, 1.0);

/// Saved as `[s_m(k)]` per lane (empty at `k = 0`). The cached factor `k(g)` is not
/// saved: it is recomputed from the same constant `g` at the next step, to the same bits.
impl<V: Real> MemoryState<V> for SmpcMemory<V> {
    fn save(&self, lane: usize) -> Vec<f64> {
        self.s_m.map(|s_m| s_m.lane(lane)).into_iter().collect()
    }
    fn load(saved: &[Vec<f64>]) -> Option<Self> {
        if saved.len() != V::WIDTH {
            return None;
        }
        if saved.iter().all(Vec::is_empty) {
            return Some(SmpcMemory {
                s_m: None,
                law_gain: None,
            });
        }
        let mut s_m = V::splat(0.0);
        for (lane, values) in saved.iter().enumerate() {
            match values.as_slice() {
                [v] if v.is_finite() => s_m.set_lane(lane, *v),
                _ => return None,
            }
        }
        Some(SmpcMemory {
            s_m: Some(s_m),
            law_gain: None,
        })
    }
}

impl Smpc {
    /// Validates and builds the controller: `gamma` in [`GAMMA_RANGE`], `sigma` in
    /// [`SIGMA_RANGE`], `weight >= 0` and finite, a Schur `lam`, consistent bounds.
    pub fn new(params: SmpcParams) -> Result<Self> {
        GAMMA_RANGE.check("gamma", params.gamma)?;
        SIGMA_RANGE.check("sigma", params.sigma)?;
        if !(params.weight >= 0.0 && params.weight.is_finite()) {
            return Err(Error::out_of_range(
                "weight",
                "a finite number >= 0",
                params.weight,
            ));
        }
        Ok(Smpc {
            bounds: InputBounds::new(params.u_min, params.u_max)?,
            surface: SlidingSurface::new(params.lam.clone())?,
            params,
        })
    }

    /// The parameters it was built from.
    pub fn params(&self) -> &SmpcParams {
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
    /// The input bounds.
    pub fn bounds(&self) -> InputBounds {
        self.bounds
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

    /// The minimiser of `J = (h + g u)^2 + lambda u^2` (12), `u = k(g) h` (see
    /// [`Smpc::law_gain`]), clipped to the input bounds.
    #[inline(always)]
    pub fn receding_horizon_law<V: Real>(&self, h: V, law_gain: V) -> V {
        self.bounds.clip(h * law_gain)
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
        SmpcMemory {
            s_m: None,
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
        // known + gamma s: the part of (7) and of h that does not depend on s_bar or u.
        let reaching = s.mul_add(V::splat(self.params.gamma), known);
        let h = s_bar.mul_add(V::splat(self.params.sigma), reaching); // (9)
                                                                      // k(g) once per run when g is constant (the division leaves the step loop).
        let law_gain = match memory.law_gain {
            Some(k) => k,
            None => {
                let k = self.law_gain(g);
                if model.gain_is_constant() {
                    memory.law_gain = Some(k);
                }
                k
            }
        };
        let u = self.receding_horizon_law(h, law_gain); // (13), (14)
                                                        // Prediction model (7) with the input actually applied, kept for s_bar(k+1).
        memory.s_m = Some(g.mul_add(u, reaching));
        ControlStep { u, s, s_bar, g }
    }
}
