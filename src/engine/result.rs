//! What a run produces: its metrics (or why it stopped), its trajectory when recorded,
//! and a batch's drawn parameters.

use crate::error::Result;
use crate::interrupt::Interrupt;
use crate::lanes::Lanes;
use crate::memory::{filled, trajectory_bytes_per_step};
use crate::metrics::{with_metrics, MetricValues, METRIC_COUNT};

/// Why a run stopped early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DivergenceReason {
    /// `xi` or `eta` became NaN or infinite.
    NonFiniteState,
    /// `|xi_i|` exceeded the divergence threshold.
    StateBound,
    /// `|eta_i|` exceeded the divergence threshold.
    EtaBound,
    /// The law produced a NaN or infinite input.
    NonFiniteInput,
    /// `|u|` exceeded the divergence threshold.
    InputBound,
    /// The model's input gain `g` was zero or not finite (the paper assumes `g != 0`).
    InvalidGain,
    /// The run's drawn plant parameters are outside their ranges (e.g. `T <= 0`).
    InvalidParameters,
    /// The sliding variable `s` (6) overflowed (a reference or state near the largest
    /// double) while the limits kept the input finite.
    NonFiniteSliding,
    /// The run's estimator failed: its prediction left the finite numbers, or its
    /// innovation covariance lost positive definiteness (docs/theory.md, section 16).
    EstimatorFailed,
}

impl DivergenceReason {
    /// Every reason, in the order of `_core.DIVERGENCE_REASONS` (the Python reason codes).
    pub const ALL: [DivergenceReason; 9] = [
        DivergenceReason::NonFiniteState,
        DivergenceReason::StateBound,
        DivergenceReason::EtaBound,
        DivergenceReason::NonFiniteInput,
        DivergenceReason::InputBound,
        DivergenceReason::InvalidGain,
        DivergenceReason::InvalidParameters,
        DivergenceReason::NonFiniteSliding,
        DivergenceReason::EstimatorFailed,
    ];

    /// The reason as users read it in `diverged_reason`.
    pub fn as_str(&self) -> &'static str {
        match self {
            DivergenceReason::NonFiniteState => "non-finite state",
            DivergenceReason::StateBound => "|xi| above threshold",
            DivergenceReason::EtaBound => "|eta| above threshold",
            DivergenceReason::NonFiniteInput => "non-finite input",
            DivergenceReason::InputBound => "|u| above threshold",
            DivergenceReason::InvalidGain => "zero or non-finite input gain g",
            DivergenceReason::InvalidParameters => "invalid plant parameters drawn",
            DivergenceReason::NonFiniteSliding => "non-finite sliding variable s",
            DivergenceReason::EstimatorFailed => "estimator failed",
        }
    }
}

/// [`RunMetrics`] from the metric list (`metrics::with_metrics`).
macro_rules! run_metrics {
    ($($(#[doc = $doc:literal])* $name:ident,)*) => {
        /// Per-run summary. Window metrics cover `k in [transient, steps)`; NaN if the run diverged.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct RunMetrics {
            $($(#[doc = $doc])* pub $name: f64,)*
            /// Step and reason, if the run stopped early.
            pub divergence: Option<(usize, DivergenceReason)>,
        }

        impl From<MetricValues<f64>> for RunMetrics {
            fn from(m: MetricValues<f64>) -> Self {
                RunMetrics {
                    $($name: m.$name,)*
                    divergence: None,
                }
            }
        }

        impl Default for RunMetrics {
            /// All metrics NaN, no divergence: the state of a run not yet run.
            fn default() -> Self {
                RunMetrics {
                    $($name: f64::NAN,)*
                    divergence: None,
                }
            }
        }

        impl RunMetrics {
            /// The metric values in `metrics::METRIC_NAMES` order.
            pub fn values(&self) -> [f64; METRIC_COUNT] {
                [$(self.$name),*]
            }
        }
    };
}

with_metrics!(run_metrics);

/// A recorded run. Entry `k` of each series is the value at step `k`; from the
/// divergence step on, the state, input and sliding series are NaN (the applied
/// reference and matched disturbance are kept).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Steps recorded, `k = 0 .. steps - 1`.
    pub steps: usize,
    /// The plant's relative degree (columns of `x`).
    pub r: usize,
    /// The plant's internal dimension (columns of `eta`).
    pub eta_dim: usize,
    /// `xi(k)`, row-major `(steps, r)`.
    pub x: Vec<f64>,
    /// `eta(k)`, row-major `(steps, eta_dim)`.
    pub eta: Vec<f64>,
    /// The output `y(k) = x_1(k)`.
    pub y: Vec<f64>,
    /// The input `u(k)` applied.
    pub u: Vec<f64>,
    /// `s(k)`, eq. (6).
    pub s: Vec<f64>,
    /// `s_bar(k) = s(k) - s_m(k)`, eq. (9) (0 at `k = 0`).
    pub s_bar: Vec<f64>,
    /// The reference `y_d(k)`.
    pub y_ref: Vec<f64>,
    /// The matched disturbance `d(k)` applied (before the plant's disturbance gain).
    pub d: Vec<f64>,
    /// With an estimator, its output estimate `y^(k|k)` (NaN without one).
    pub y_hat: Vec<f64>,
    /// With an estimator's disturbance state, `d^(k|k)` (NaN otherwise).
    pub d_hat: Vec<f64>,
    /// The step at which the run stopped, and why.
    pub divergence: Option<(usize, DivergenceReason)>,
}

impl Trajectory {
    /// Buffers for a run of `steps` steps, NaN until written; [`crate::Error::OutOfMemory`]
    /// naming `steps` if they cannot be allocated, [`crate::Error::Interrupted`] if
    /// `stop_now` stops the filling (gigabytes take seconds).
    pub fn try_new(
        steps: usize,
        r: usize,
        eta_dim: usize,
        stop_now: Interrupt<'_>,
    ) -> Result<Self> {
        let bytes = steps as u128 * trajectory_bytes_per_step(r, eta_dim) as u128;
        let nan = |n: usize| {
            filled(
                n,
                f64::NAN,
                || format!("a recorded run of steps = {steps}"),
                bytes,
                stop_now,
            )
        };
        Ok(Trajectory {
            steps,
            r,
            eta_dim,
            x: nan(steps.saturating_mul(r))?,
            eta: nan(steps.saturating_mul(eta_dim))?,
            y: nan(steps)?,
            u: nan(steps)?,
            s: nan(steps)?,
            s_bar: nan(steps)?,
            y_ref: nan(steps)?,
            d: nan(steps)?,
            y_hat: nan(steps)?,
            d_hat: nan(steps)?,
            divergence: None,
        })
    }
}

/// Bytes per run a study's results hold in the core: the metrics and one row of drawn
/// parameters (a plant without parameters still has one, dummy, column).
pub fn core_bytes_per_run(n_params: usize) -> usize {
    std::mem::size_of::<RunMetrics>() + 8 * n_params.max(1)
}

/// What one batch returns: metrics and drawn parameters per lane.
pub struct BatchOutput<const L: usize> {
    /// Lane `l`'s metrics (NaN and the reason if it stopped early).
    pub metrics: [RunMetrics; L],
    /// `params[p].0[l]`: lane `l`'s true value of plant parameter `p` (as drawn, also
    /// when invalid).
    pub params: Vec<Lanes<L>>,
    /// The interrupt stopped the batch before its end: `metrics` are those of runs not
    /// run ([`RunMetrics::default`]) and recorded trajectories are not the runs' (they end
    /// early, NaN after; a step a law cut short holds what it had).
    pub interrupted: bool,
}
