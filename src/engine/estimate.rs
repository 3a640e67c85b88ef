//! The estimator stage of a study run with a filter (docs/theory.md, section 16): per
//! live lane, the sensor's `y(k)` (the output and the measured states, each with its
//! own noise stream), the lane's EKF step, and the law's `xi^`, `eta^` and `w^(k)` from
//! the estimate; after the step, the input applied and the estimation errors.

use crate::estimation::{Ekf, LaneFilters};
use crate::lanes::{Lanes, Real};
use crate::metrics::add_square;
use crate::random::{stream, Rng};

/// The filters of a batch's `L` lanes, their scratch and the estimation-error sums.
pub(super) struct LoopFilters<const L: usize> {
    filters: LaneFilters,
    /// The measured states as indices into the plant's state: `(xi, eta)`, or a
    /// state-space plant's `x` (the engine's `eta`).
    measured: Vec<usize>,
    state_space: bool,
    noise: f64,
    y: Vec<f64>,
    xi: Vec<f64>,
    eta: Vec<f64>,
    sum_y: [f64; L],
    sum_d: [f64; L],
}

impl<const L: usize> LoopFilters<L> {
    /// `L` copies of `filter` at its prior, measuring with noise of std `noise`; `None`
    /// if they cannot be allocated.
    pub(super) fn new(filter: &Ekf, noise: f64) -> Option<Self> {
        let filters = LaneFilters::new(filter, L, "the batch's filters").ok()?;
        Some(LoopFilters {
            measured: filter.measured_states().to_vec(),
            state_space: filter.is_state_space(),
            noise,
            y: vec![0.0; filter.measurements()],
            xi: vec![0.0; filter.r()],
            eta: vec![0.0; filter.law_eta_dim()],
            sum_y: [0.0; L],
            sum_d: [0.0; L],
            filters,
        })
    }

    /// Measure and estimate step `k` for the live lanes: the law's `xi^` into `xi_hat`,
    /// `eta^` into `eta_hat`, `w^` into `w`. Returns the lanes whose filter failed.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn observe(
        &mut self,
        k: usize,
        (xi, eta): (&[Lanes<L>], &[Lanes<L>]),
        (rng, runs): (&Rng, &[u64; L]),
        alive: &[bool; L],
        xi_hat: &mut [Lanes<L>],
        eta_hat: &mut [Lanes<L>],
        w: &mut Lanes<L>,
    ) -> [bool; L] {
        let mut failed = [false; L];
        for l in 0..L {
            if !alive[l] {
                continue;
            }
            self.y[0] = xi[0].0[l];
            for (slot, &j) in self.y[1..].iter_mut().zip(&self.measured) {
                *slot = match (self.state_space, j.checked_sub(xi.len())) {
                    (true, _) => eta[j].0[l],
                    (false, None) => xi[j].0[l],
                    (false, Some(e)) => eta[e].0[l],
                };
            }
            if self.noise > 0.0 {
                for (i, v) in self.y.iter_mut().enumerate() {
                    let s = stream::MEASUREMENT + i as u32;
                    *v += self.noise * rng.normal(runs[l], k as u32, s);
                }
            }
            match self
                .filters
                .observe(l, &self.y, &mut self.xi, &mut self.eta)
            {
                Ok(estimate) => {
                    for (o, &v) in xi_hat.iter_mut().zip(&self.xi) {
                        o.0[l] = v;
                    }
                    for (o, &v) in eta_hat.iter_mut().zip(&self.eta) {
                        o.0[l] = v;
                    }
                    w.0[l] = estimate.unwrap_or(0.0);
                }
                Err(_) => failed[l] = true,
            }
        }
        failed
    }

    /// Step `k` applied `u` in the live lanes; inside the metric window (`counted`) the
    /// squared errors of the output estimate `y^ = xi_hat[0]` against the true `y` and of
    /// the disturbance estimate against the matched `d(k)` are summed.
    pub(super) fn applied(
        &mut self,
        u: Lanes<L>,
        alive: &[bool; L],
        counted: bool,
        (y, y_hat): (Lanes<L>, Lanes<L>),
        d: Lanes<L>,
    ) {
        for (l, _) in alive.iter().enumerate().filter(|(_, &a)| a) {
            self.filters.applied(l, u.0[l]);
            if counted {
                self.sum_y[l] = add_square(self.sum_y[l], y.0[l] - y_hat.0[l]);
                if let Some(d_hat) = self.filters.filter(l).disturbance() {
                    self.sum_d[l] = add_square(self.sum_d[l], d.0[l] - d_hat);
                }
            }
        }
    }

    /// Lane `l`'s disturbance estimate `d^(k|k)` (with the disturbance state).
    pub(super) fn disturbance(&self, l: usize) -> Option<f64> {
        self.filters.filter(l).disturbance()
    }

    /// The RMS estimation errors over `n` counted steps, per lane (`d`'s NaN without a
    /// disturbance state).
    pub(super) fn rms(&self, n: usize) -> (Lanes<L>, Lanes<L>) {
        let has_d = self.filters.filter(0).disturbance().is_some();
        let rms = |sum: &[f64; L]| Lanes(std::array::from_fn(|l| (sum[l] / n as f64).sqrt()));
        let d = if has_d {
            rms(&self.sum_d)
        } else {
            Lanes::splat(f64::NAN)
        };
        (rms(&self.sum_y), d)
    }
}
