//! One filter per lane of a bound law or per run of a study (docs/theory.md, section 16):
//! each lane's EKF stepped with its measurement `y(k)` and the input it applied at
//! `k - 1`, and the law's coordinates and disturbance `w^(k)` read from its estimate.

use super::Ekf;
use crate::error::{Error, Result};
use crate::memory::with_capacity;

/// The filters of `lanes` loops, each a copy of one filter started from its prior.
#[derive(Debug, Clone)]
pub struct LaneFilters {
    filters: Vec<Ekf>,
    /// Per lane, the input applied at the previous step (`None` before the first).
    applied: Vec<Option<f64>>,
}

impl LaneFilters {
    /// `lanes` copies of `filter` at its prior (an `OutOfMemory` error naming `what` if
    /// they do not fit).
    pub fn new(filter: &Ekf, lanes: usize, what: &str) -> Result<Self> {
        let mut prior = filter.clone();
        prior.reset();
        let bytes = lanes as u128 * filter_bytes(filter) as u128;
        let mut filters = with_capacity(lanes, || what.to_owned(), bytes)?;
        filters.resize(lanes, prior);
        Ok(LaneFilters {
            filters,
            applied: vec![None; lanes],
        })
    }

    /// The number of lanes.
    pub fn lanes(&self) -> usize {
        self.filters.len()
    }

    /// Lane `lane`'s filter.
    pub fn filter(&self, lane: usize) -> &Ekf {
        &self.filters[lane]
    }

    /// The values each measurement holds (the output, then the measured states).
    pub fn measurements(&self) -> usize {
        self.filters[0].measurements()
    }

    /// Lane `lane` at step `k`: the EKF step with `y(k)` and the lane's `u(k-1)` (an
    /// update alone at the first step), then the law's `xi`, `eta` of the estimate; returns
    /// `w^(k) = d_gain d^(k|k)` (16.1), `None` without the disturbance state. On an error the
    /// lane's estimate may have moved: [`LaneFilters::copy_from`] undoes a step.
    #[inline]
    pub fn observe(
        &mut self,
        lane: usize,
        y: &[f64],
        xi: &mut [f64],
        eta: &mut [f64],
    ) -> Result<Option<f64>> {
        let filter = &mut self.filters[lane];
        let applied = self.applied[lane];
        filter
            .step(y, applied)
            .map_err(|err| law_input(err, applied, lane))?;
        filter.law_state(xi, eta);
        Ok(filter.law_disturbance())
    }

    /// Lane `lane` applied `u(k)`: its next step predicts with it.
    #[inline]
    pub fn applied(&mut self, lane: usize, u: f64) {
        self.applied[lane] = Some(u);
    }

    /// Every lane back to the prior, no input applied.
    pub fn reset(&mut self) {
        self.filters.iter_mut().for_each(Ekf::reset);
        self.applied.fill(None);
    }

    /// The estimates and inputs of `other`, a copy of these filters (allocates nothing).
    pub fn copy_from(&mut self, other: &LaneFilters) {
        for (f, o) in self.filters.iter_mut().zip(&other.filters) {
            f.copy_estimate_from(o);
        }
        self.applied.copy_from_slice(&other.applied);
    }
}

/// A filter's refusal of its input `u`, which in a bound law is the law's own previous
/// input, not the caller's: said so, naming the lane (other errors as they are).
fn law_input(err: Error, applied: Option<f64>, lane: usize) -> Error {
    match (err, applied) {
        (Error::OutOfRange { name, allowed, got }, Some(_)) if name == "u" => Error::OutOfRange {
            name: "u(k-1)".to_owned(),
            allowed: format!(
                "{allowed}: u(k-1) is the law's own previous input (lane {lane}), driven there \
                 by earlier measurements or references; the law is unchanged"
            ),
            got,
        },
        (err, _) => err,
    }
}

/// About what one filter holds: its matrices and vectors of `n_a` and `m` (for the
/// memory check; the exact figure matters less than its scale).
fn filter_bytes(filter: &Ekf) -> usize {
    let (na, m) = (filter.covariance().nrows(), filter.measurements());
    8 * (8 * na * na + 6 * na * m + 2 * m * m + 8 * na) + std::mem::size_of::<Ekf>()
}
