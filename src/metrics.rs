//! Per-run metrics, accumulated step by step (so a study keeps no trajectories),
//! over one run (`f64`) or a batch of runs in lock-step. The same accumulator
//! serves Monte Carlo studies and `SimulationResult.metrics()`: one definition.
//!
//! Window metrics cover `k in [transient, steps)`; increments `du(k) = u(k) - u(k-1)`
//! count when both steps are in the window.

use crate::lanes::Real;

/// A second-order Butterworth high-pass (bilinear transform), direct form I.
#[derive(Debug, Clone, Copy)]
struct HighPass {
    b0: f64,
    a1: f64,
    a2: f64,
}

impl HighPass {
    /// `cutoff` in cycles per step, `0 < cutoff < 0.5`.
    fn new(cutoff: f64) -> Self {
        let k = (std::f64::consts::PI * cutoff).tan();
        let q = std::f64::consts::FRAC_1_SQRT_2;
        let norm = 1.0 / (1.0 + k / q + k * k);
        HighPass {
            b0: norm,
            a1: 2.0 * (k * k - 1.0) * norm,
            a2: (1.0 - k / q + k * k) * norm,
        }
    }
}

/// The accumulated sums and maxima of one run (or one lane per run).
#[derive(Debug, Clone, Copy)]
pub struct MetricsAcc<V> {
    hp: HighPass,
    transient: usize,
    sum_e2: V,
    max_e: V,
    max_s: V,
    sum_u2: V,
    max_u: V,
    max_eta: V,
    /// `u(k-1)`.
    prev_u: V,
    /// `u(k-2)` if step `k-2` is in the window, else 0 (the high-pass starts at rest).
    prev2_u: V,
    tv_u: V,
    sum_du2: V,
    sign_changes: V,
    // high-pass outputs h(k-1), h(k-2)
    y1: V,
    y2: V,
    sum_hp2: V,
}

/// Metric values of one run; see `RunMetrics` for their meaning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricValues<V> {
    pub rms_error: V,
    pub max_abs_error: V,
    pub max_abs_s: V,
    pub tv_u: V,
    pub effort: V,
    pub max_abs_u: V,
    pub max_abs_eta: V,
    pub du_sign_changes: V,
    pub rms_du: V,
    pub hf_share: V,
}

impl<V: Real> MetricsAcc<V> {
    /// `hf_cutoff` in cycles per step, `0 < hf_cutoff < 0.5`.
    pub fn new(transient: usize, hf_cutoff: f64) -> Self {
        let z = V::splat(0.0);
        MetricsAcc {
            hp: HighPass::new(hf_cutoff),
            transient,
            sum_e2: z,
            max_e: z,
            max_s: z,
            sum_u2: z,
            max_u: z,
            max_eta: z,
            prev_u: z,
            prev2_u: z,
            tv_u: z,
            sum_du2: z,
            sign_changes: z,
            y1: z,
            y2: z,
            sum_hp2: z,
        }
    }

    /// Adds step `k`: tracking error `e = y - y_d`, sliding variable, input, internal state.
    #[inline(always)]
    pub fn update(&mut self, k: usize, e: V, s: V, u: V, eta: &[V]) {
        self.max_u = self.max_u.max(u.abs());
        for x in eta {
            self.max_eta = self.max_eta.max(x.abs());
        }
        if k >= self.transient {
            self.sum_e2 = e.mul_add(e, self.sum_e2);
            self.max_e = self.max_e.max(e.abs());
            self.max_s = self.max_s.max(s.abs());
            self.sum_u2 = u.mul_add(u, self.sum_u2);
            // High-pass inputs u(k-1), u(k-2): 0 before the window (the filter starts at rest).
            let x1 = if k > self.transient {
                self.prev_u
            } else {
                V::splat(0.0)
            };
            let hp = self.hp;
            let h = u * hp.b0;
            let h = x1.mul_add(V::splat(-2.0 * hp.b0), h);
            let h = self.prev2_u.mul_add(V::splat(hp.b0), h);
            let h = self.y1.mul_add(V::splat(-hp.a1), h);
            let h = self.y2.mul_add(V::splat(-hp.a2), h);
            self.y2 = self.y1;
            self.y1 = h;
            self.sum_hp2 = h.mul_add(h, self.sum_hp2);
            if k > self.transient {
                let du = u - self.prev_u;
                self.tv_u = self.tv_u + du.abs();
                self.sum_du2 = du.mul_add(du, self.sum_du2);
                if k > self.transient + 1 {
                    // du(k-1), recomputed from the same two inputs (the same double).
                    let prev_du = self.prev_u - self.prev2_u;
                    self.sign_changes = self.sign_changes + (du * prev_du).negative_indicator();
                }
            }
            self.prev2_u = x1;
        }
        self.prev_u = u;
    }

    /// The metrics of a run of `steps` steps.
    pub fn finish(&self, steps: usize) -> MetricValues<V> {
        let n = (steps - self.transient) as f64;
        let pairs = (n - 1.0).max(1.0);
        MetricValues {
            rms_error: (self.sum_e2 / n).sqrt(),
            max_abs_error: self.max_e,
            max_abs_s: self.max_s,
            tv_u: self.tv_u,
            effort: self.sum_u2 / n,
            max_abs_u: self.max_u,
            max_abs_eta: self.max_eta,
            du_sign_changes: self.sign_changes,
            rms_du: (self.sum_du2 / pairs).sqrt(),
            hf_share: self.sum_hp2 / self.sum_u2,
        }
    }
}

/// The metrics of a recorded run (`eta` row-major `(steps, eta_dim)`).
#[allow(clippy::too_many_arguments)]
pub fn trajectory_metrics(
    y: &[f64],
    y_ref: &[f64],
    s: &[f64],
    u: &[f64],
    eta: &[f64],
    eta_dim: usize,
    transient: usize,
    hf_cutoff: f64,
) -> MetricValues<f64> {
    let mut acc = MetricsAcc::<f64>::new(transient, hf_cutoff);
    for k in 0..y.len() {
        acc.update(
            k,
            y[k] - y_ref[k],
            s[k],
            u[k],
            &eta[k * eta_dim..(k + 1) * eta_dim],
        );
    }
    acc.finish(y.len())
}
