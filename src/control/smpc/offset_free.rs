//! Offset-free tracking (docs/theory.md, Section 14): a disturbance estimate `d^(k)`, in
//! the units of `s`, integrated from the model's own prediction error and added to the
//! prediction model (7'') and to `h` (9''). With `integral_gain = 0` there is no estimate
//! and every SMPC law runs the paper's operations unchanged, to the bit.

use crate::control::saved_lanes;
use crate::control::Interval;
use crate::lanes::Real;

/// `integral_gain` `kappa`: the estimate's pole `1 - kappa` is inside the unit circle
/// exactly for `0 < kappa < 2` (0: the paper's law, no estimate).
pub const INTEGRAL_GAIN_RANGE: Interval = Interval::closed_open(0.0, 2.0);

/// The disturbance estimate `d^(k-1)` and the model's prediction `p(k)` of `s(k)` made
/// at `k - 1` with it (none at `k = 0`), eq. (14.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceEstimate<V> {
    prediction: Option<V>,
    disturbance: V,
}

impl<V: Real> DisturbanceEstimate<V> {
    /// The estimate at `k = 0`: `d^ = 0`, nothing predicted.
    pub(super) fn fresh(kappa: f64) -> Option<Self> {
        (kappa > 0.0).then(|| DisturbanceEstimate {
            prediction: None,
            disturbance: V::splat(0.0),
        })
    }

    /// The estimate `d^(k)` after the latest correction.
    pub fn disturbance(&self) -> V {
        self.disturbance
    }
}

/// `known + d^(k)`, with `d^(k) = d^(k-1) + kappa (s(k) - p(k))` (14.1): the part of the
/// prediction (7'') that neither the input nor the reaching term moves. Without an
/// estimate (`kappa = 0`), `known` itself.
#[inline(always)]
pub(super) fn corrected_known<V: Real>(
    estimate: &mut Option<DisturbanceEstimate<V>>,
    kappa: f64,
    s: V,
    known: V,
) -> V {
    correct(estimate, kappa, s);
    plus_estimate(estimate, known)
}

/// The estimate's correction by `s(k)`: `d^(k) = d^(k-1) + kappa (s(k) - p(k))` (14.1).
#[inline(always)]
pub(super) fn correct<V: Real>(estimate: &mut Option<DisturbanceEstimate<V>>, kappa: f64, s: V) {
    if let Some(DisturbanceEstimate {
        prediction: Some(p),
        disturbance,
    }) = estimate
    {
        *disturbance = (s - *p).mul_add(V::splat(kappa), *disturbance);
    }
}

/// `known + d^(k)` with the estimate as it is (after [`correct`]); `known` without one.
#[inline(always)]
pub(super) fn plus_estimate<V: Real>(estimate: &Option<DisturbanceEstimate<V>>, known: V) -> V {
    match estimate {
        None => known,
        Some(e) => known + e.disturbance,
    }
}

/// Keeps the model's prediction `p(k+1) = known + g u` (`known` with `d^(k)`, from
/// [`corrected_known`]) of `s(k+1)`, with the input actually applied.
#[inline(always)]
pub(super) fn predict<V: Real>(
    estimate: &mut Option<DisturbanceEstimate<V>>,
    g: V,
    u: V,
    known: V,
) {
    if let Some(e) = estimate {
        e.prediction = Some(g.mul_add(u, known));
    }
}

/// The numbers an SMPC law saves first, per lane: the predictions made at `k - 1`
/// (`[s_m(k)]`, with an estimate `[s_m(k), p(k)]`; none at `k = 0`); then the law's own
/// `kept` numbers; then, with an estimate, `d^(k-1)`.
pub(super) struct SavedPredictions<V> {
    /// `s_m(k)` of (7).
    pub s_m: Option<V>,
    /// The estimate, when the law has one.
    pub estimate: Option<DisturbanceEstimate<V>>,
    /// Index of the first of the law's own numbers.
    pub first: usize,
}

/// Lane `lane`'s predictions (the head of the saved numbers; see [`SavedPredictions`]).
pub(super) fn save_head<V: Real>(
    s_m: Option<V>,
    estimate: &Option<DisturbanceEstimate<V>>,
    lane: usize,
) -> impl Iterator<Item = f64> {
    let p = estimate.and_then(|e| e.prediction);
    s_m.into_iter().chain(p).map(move |v| v.lane(lane))
}

/// Lane `lane`'s estimate `d^(k-1)` (the tail of the saved numbers), if the law has one.
pub(super) fn save_tail<V: Real>(
    estimate: &Option<DisturbanceEstimate<V>>,
    lane: usize,
) -> impl Iterator<Item = f64> {
    estimate.map(|e| e.disturbance.lane(lane)).into_iter()
}

/// The predictions and estimate of `V::WIDTH` lanes whose saved numbers are laid out as
/// [`SavedPredictions`] says, with `kept` numbers of the law's own; `with_estimate` as the
/// law's fresh memory has. `None` if the numbers cannot be that.
pub(super) fn load_saved<V: Real>(
    saved: &[Vec<f64>],
    kept: usize,
    with_estimate: bool,
) -> Option<SavedPredictions<V>> {
    let n = saved.first()?.len();
    if saved.len() != V::WIDTH || saved.iter().any(|s| s.len() != n) {
        return None;
    }
    let tail = usize::from(with_estimate);
    let head = n.checked_sub(kept + tail)?;
    let predicted = match head {
        0 => false,
        _ if head == 1 + tail => true,
        _ => None?,
    };
    let s_m = if predicted {
        Some(saved_lanes(saved, 0)?)
    } else {
        None
    };
    let estimate = if with_estimate {
        let prediction = if predicted {
            Some(saved_lanes(saved, 1)?)
        } else {
            None
        };
        Some(DisturbanceEstimate {
            prediction,
            disturbance: saved_lanes(saved, n - 1)?,
        })
    } else {
        None
    };
    Some(SavedPredictions {
        s_m,
        estimate,
        first: head,
    })
}
