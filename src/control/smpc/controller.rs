//! The SMPC controller: its validated parameters, sliding surface (6) and input limits,
//! the pieces of the prediction (7), correction (9) and law (13) that its laws share, and
//! the one place that decides which law its parameters select ([`SelectsLaw`]): the
//! paper's [`SmpcPaper`], with rate limits or a rate weight [`SmpcRate`], with a horizon
//! `N > 1` [`SmpcHorizon`]. Each is a controller of its own, so that each engine loop
//! carries only its law's memory and code.

use super::offset_free::{self, DisturbanceEstimate, INTEGRAL_GAIN_RANGE};
use super::{SmpcHorizon, SmpcPaper, SmpcRate};
use crate::control::planner::MAX_HORIZON;
use crate::control::registry::{SelectedLaw, SelectsLaw};
use crate::control::{Actuator, BuiltinController, InputBounds, Interval, SmpcConfig};
use crate::error::{Error, Result};
use crate::lanes::Real;
use crate::plant::Plant;
use crate::surface::SlidingSurface;

/// The SMPC controller, built from validated [`SmpcConfig`]: the parameters, surface and
/// limits its laws run with. Which law runs is decided once, by [`SelectsLaw::law`].
#[derive(Debug, Clone, PartialEq)]
pub struct Smpc {
    params: SmpcConfig,
    surface: SlidingSurface,
    actuator: Actuator,
}

/// `gamma` of (7): the paper asks for (0, 1); a negative `gamma` gives a reaching phase
/// whose sign does not flip every step (a damped oscillation for `sigma > |gamma| / 4`,
/// see docs/theory.md).
pub const GAMMA_RANGE: Interval = Interval::open(-1.0, 1.0);
/// `sigma` of (8).
pub const SIGMA_RANGE: Interval = Interval::closed_open(0.0, 1.0);

impl Smpc {
    /// Validates and builds the controller: `gamma` in [`GAMMA_RANGE`], `sigma` in
    /// [`SIGMA_RANGE`], `weight >= 0` and finite, a Schur `lam`, consistent bounds and
    /// rate limits (see [`Actuator::new`]), `horizon` in `1 ..= MAX_HORIZON`,
    /// `rate_weight >= 0` and finite, `integral_gain` in [`INTEGRAL_GAIN_RANGE`].
    pub fn new(params: SmpcConfig) -> Result<Self> {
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
    /// The relative degree the controller is built for (`len(lam) + 1`).
    pub fn r(&self) -> usize {
        self.surface.r()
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
    /// [`SmpcHorizon`]).
    pub fn horizon(&self) -> usize {
        self.params.horizon as usize
    }
    /// Whether the law works on the input's rate (rate limits or a rate weight), so needs
    /// `u(k-1)`: with `horizon = 1` the parameters then select [`SmpcRate`].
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

/// The law an SMPC runs, decided here only: the N-step law for `horizon > 1` (whatever the
/// rate), the law on the input's rate with rate limits or a rate weight, else the paper's.
impl SelectsLaw for Smpc {
    fn law(self) -> BuiltinController {
        if self.horizon() > 1 {
            BuiltinController::SmpcHorizon(SmpcHorizon::new(self))
        } else if self.uses_rate() {
            BuiltinController::SmpcRate(SmpcRate::new(self))
        } else {
            BuiltinController::SmpcPaper(SmpcPaper::new(self))
        }
    }
}

/// `SmpcPaper::selected_by(&smpc)` and its two siblings: the law [`SelectsLaw::law`]
/// decides, if it is this one.
macro_rules! selected_by_law {
    ($($law:ident),+) => {$(
        impl SelectedLaw<Smpc> for $law {
            fn selected_by(smpc: &Smpc) -> Option<Self> {
                match smpc.clone().law() {
                    BuiltinController::$law(law) => Some(law),
                    _ => None,
                }
            }
        }
    )+};
}
selected_by_law!(SmpcPaper, SmpcRate, SmpcHorizon);
