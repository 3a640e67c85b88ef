//! A bound law fed by filters (docs/theory.md, section 16): each step takes the lanes'
//! measurements `y(k)`, steps each lane's EKF with it and the input the lane applied at
//! `k - 1`, and steps the law at the estimates, with the disturbance estimates in its
//! prediction (16.1). A failed step (a bad measurement, a law's error) leaves the filters
//! as they were, as it leaves the law.

use super::{check_len, BuiltinLaw, Preview};
use crate::error::{Error, Result};
use crate::estimation::{Ekf, LaneFilters};
use crate::interrupt::Interrupt;

/// The filters of a bound law's lanes and the law's inputs computed from them.
#[derive(Debug, Clone)]
pub struct Estimator {
    filters: LaneFilters,
    /// The filters before the step in progress (its undo).
    undo: LaneFilters,
    xi: Vec<f64>,
    eta: Vec<f64>,
    disturbance: Vec<f64>,
}

impl Estimator {
    /// One copy of `filter` per lane of `law`, whose model must have the filter model's
    /// coordinates (the same `r` and `eta`).
    pub fn new(filter: &Ekf, law: &BuiltinLaw) -> Result<Self> {
        let (r, m, lanes) = (law.r(), law.eta_dim(), law.lanes());
        if (filter.r(), filter.law_eta_dim()) != (r, m) {
            return Err(Error::Mismatch(format!(
                "the estimator's model gives the law xi of {} and eta of {} values, but the \
                 law's model has r = {r} and eta of {m}: build the EKF on the law's model",
                filter.r(),
                filter.law_eta_dim()
            )));
        }
        let filters = LaneFilters::new(filter, lanes, &format!("batch = {lanes} (the filters)"))?;
        Ok(Estimator {
            undo: filters.clone(),
            filters,
            xi: vec![0.0; lanes * r],
            eta: vec![0.0; lanes * m],
            disturbance: vec![0.0; lanes],
        })
    }

    /// The lanes' filters.
    pub fn filters(&self) -> &LaneFilters {
        &self.filters
    }

    /// Every filter back to its prior.
    pub fn reset(&mut self) {
        self.filters.reset();
    }

    /// One step of every lane from its measurement (row-major `(lanes, m)`: the output,
    /// then the measured states); writes `u(k)` of lane `l` to `u[l]`. On an error
    /// nothing changes, filters and law, but `u`'s entries.
    pub fn step(
        &mut self,
        law: &mut BuiltinLaw,
        y: &[f64],
        reference: Preview,
        u: &mut [f64],
        stop_now: Interrupt<'_>,
    ) -> Result<()> {
        let (lanes, m) = (law.lanes(), self.filters.measurements());
        check_len("y", y.len(), lanes * m, || {
            format!(
                "the law has {lanes} lane(s) of {m} measured value(s): the output{}",
                if m > 1 {
                    ", then the measured states"
                } else {
                    ""
                }
            )
        })?;
        self.undo.copy_from(&self.filters);
        let result = self.observe_and_step(law, y, reference, u, stop_now);
        if result.is_err() {
            self.filters.copy_from(&self.undo);
        }
        result
    }

    fn observe_and_step(
        &mut self,
        law: &mut BuiltinLaw,
        y: &[f64],
        reference: Preview,
        u: &mut [f64],
        stop_now: Interrupt<'_>,
    ) -> Result<()> {
        let (lanes, r, m) = (law.lanes(), law.r(), law.eta_dim());
        let width = self.filters.measurements();
        let mut estimated = false;
        for lane in 0..lanes {
            let w = self.filters.observe(
                lane,
                &y[lane * width..(lane + 1) * width],
                &mut self.xi[lane * r..(lane + 1) * r],
                &mut self.eta[lane * m..(lane + 1) * m],
            )?;
            estimated = w.is_some();
            self.disturbance[lane] = w.unwrap_or(0.0);
        }
        let disturbance = estimated.then_some(&self.disturbance[..]);
        law.step_observed(&self.xi, &self.eta, disturbance, reference, u, stop_now)?;
        for (lane, &v) in u.iter().enumerate() {
            self.filters.applied(lane, v);
        }
        Ok(())
    }
}
