//! The per-lane divergence checks: which lanes are still running, the one
//! branch-free test per step that all of them are inside the threshold, and, when it
//! fires, why a lane stopped.

use super::DivergenceReason;
use crate::lanes::Lanes;

/// Per-lane liveness and stop reasons, shared by the setup and the loop.
pub(super) struct LaneState<'a, const L: usize> {
    pub(super) alive: &'a mut [bool; L],
    pub(super) divergence: &'a mut [Option<(usize, DivergenceReason)>; L],
}

/// Marks lane `l` as stopped at step `k` (once).
#[inline]
pub(super) fn stop(
    divergence: &mut Option<(usize, DivergenceReason)>,
    alive: &mut bool,
    k: usize,
    why: DivergenceReason,
) {
    if *alive {
        *alive = false;
        *divergence = Some((k, why));
    }
}

/// Why `v` is out of bounds, if it is.
#[inline(always)]
fn bound_violation(
    v: f64,
    threshold: f64,
    bound: DivergenceReason,
    non_finite: DivergenceReason,
) -> Option<DivergenceReason> {
    if !v.is_finite() {
        Some(non_finite)
    } else if v.abs() > threshold {
        Some(bound)
    } else {
        None
    }
}

/// The bits of `|x|`. For the non-negative doubles, the order of their bit patterns as
/// integers is the order of the values, and NaN's patterns lie above infinity's: for a
/// finite `limit >= 0`, `abs_bits(x) > limit.to_bits()` exactly when `!(|x| <= limit)`.
#[inline(always)]
fn abs_bits(x: f64) -> u64 {
    x.to_bits() & !(1 << 63)
}

/// `all ones` in lane `l` if `alive[l]`, else 0 (the lane mask of the checks below).
#[inline(always)]
pub(super) fn live_mask<const L: usize>(alive: &[bool; L]) -> [u64; L] {
    std::array::from_fn(|l| if alive[l] { u64::MAX } else { 0 })
}

/// Per lane, the largest [`abs_bits`] seen so far in one step's checks: one branch-free
/// pass per value, and a single test ([`Worst::any_above`]) per step.
#[repr(C, align(64))]
pub(super) struct Worst<const L: usize>([u64; L]);

impl<const L: usize> Worst<L> {
    #[inline(always)]
    pub(super) fn new() -> Self {
        Worst([0; L])
    }

    /// Takes in `values` (any NaN or infinity ends up above every finite limit).
    #[inline(always)]
    pub(super) fn values(&mut self, values: &[Lanes<L>]) {
        for v in values {
            for (w, x) in self.0.iter_mut().zip(v.0) {
                *w = (*w).max(abs_bits(x));
            }
        }
    }

    /// Takes in the gain `g`: zero, infinite or NaN counts as `u64::MAX` (above every
    /// limit). `abs_bits(g) - 1` wraps for zero and is at least `abs_bits(f64::MAX)`
    /// for inf and NaN.
    #[inline(always)]
    pub(super) fn gain(&mut self, g: &Lanes<L>) {
        for (w, x) in self.0.iter_mut().zip(g.0) {
            let bad = abs_bits(x).wrapping_sub(1) >= f64::MAX.to_bits();
            *w = (*w).max((bad as u64).wrapping_neg());
        }
    }

    /// Takes in `values` that only have to be finite (any magnitude is fine): NaN or
    /// infinity counts as `u64::MAX` (above every limit).
    #[inline(always)]
    pub(super) fn finite(&mut self, values: &[Lanes<L>]) {
        for v in values {
            for (w, x) in self.0.iter_mut().zip(v.0) {
                let bad = abs_bits(x) > f64::MAX.to_bits();
                *w = (*w).max((bad as u64).wrapping_neg());
            }
        }
    }

    /// `true` if some lane with `live[l]` set took in a value outside `[-limit, limit]`
    /// or NaN (`limit` finite and >= 0), or a bad gain.
    #[inline(always)]
    pub(super) fn any_above(&self, limit: f64, live: &[u64; L]) -> bool {
        let mut any = 0u64;
        for (w, m) in self.0.iter().zip(live) {
            any = any.max(w & m);
        }
        any > limit.to_bits()
    }
}

/// Why lane `l`'s state `(xi, eta)` is out of bounds, if it is (first component first).
#[inline(always)]
pub(super) fn state_violation<const L: usize>(
    xi: &[Lanes<L>],
    eta: &[Lanes<L>],
    l: usize,
    threshold: f64,
) -> Option<DivergenceReason> {
    xi.iter()
        .find_map(|x| {
            bound_violation(
                x.0[l],
                threshold,
                DivergenceReason::StateBound,
                DivergenceReason::NonFiniteState,
            )
        })
        .or_else(|| {
            eta.iter().find_map(|e| {
                bound_violation(
                    e.0[l],
                    threshold,
                    DivergenceReason::EtaBound,
                    DivergenceReason::NonFiniteState,
                )
            })
        })
}

/// Why lane `l`'s gain `g`, input `u` or sliding variable `s` is not acceptable, if it
/// is not.
#[inline(always)]
pub(super) fn input_violation(g: f64, u: f64, s: f64, threshold: f64) -> Option<DivergenceReason> {
    if !(g.is_finite() && g != 0.0) {
        Some(DivergenceReason::InvalidGain)
    } else if !s.is_finite() {
        Some(DivergenceReason::NonFiniteSliding) // the law's input comes from s
    } else {
        bound_violation(
            u,
            threshold,
            DivergenceReason::InputBound,
            DivergenceReason::NonFiniteInput,
        )
    }
}
