//! Per-run metrics, accumulated step by step (so a study keeps no trajectories),
//! over one run (`f64`) or a batch of runs in lock-step. The same accumulator
//! serves Monte Carlo studies and `SimulationResult.metrics()`: one definition.
//! A batch feeds it in blocks of steps, a group of lanes at a time
//! ([`BlockedMetrics`]), which changes where the values wait, not what is computed.
//!
//! Window metrics cover `k in [transient, steps)`; increments `du(k) = u(k) - u(k-1)`
//! count when both steps are in the window. The step-response metrics (`settling_time`,
//! `overshoot`, `iae`) cover the whole run, relative to the run's reference step
//! `step = (y_d(steps - 1) - y_d(0)) - e(0)`, that is `y_d(steps - 1) - y(0)`.
//! The settling time needs "from then on", which a stream has only at its end: it keeps
//! the step after the last one outside the band, which is where the last stretch inside
//! it began.

use crate::error::{Error, Result};
use crate::lanes::{Lanes, Real};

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

/// The per-run metrics, in the order Python sees them (`_core.METRIC_NAMES`), each with
/// what it measures: the one list of them. `with_metrics!(then)` calls the macro `then`
/// with the list (`/// doc` and name per metric), which generates a type from it:
/// [`MetricValues`] and its names here, `engine::RunMetrics` in the engine. Adding a
/// metric is a line here, its formula in [`MetricsAcc::finish`], and the accumulators it
/// needs.
macro_rules! with_metrics {
    ($then:ident) => {
        $then! {
            /// RMS of `y(k) - y_d(k)` over the window.
            rms_error,
            /// Max of `|y(k) - y_d(k)|` over the window.
            max_abs_error,
            /// Max of `|s(k)|` over the window.
            max_abs_s,
            /// `sum |u(k) - u(k-1)|` over consecutive steps inside the window (chattering index).
            tv_u,
            /// Mean of `u(k)^2` over the window.
            effort,
            /// Max of `|u(k)|` over the whole run.
            max_abs_u,
            /// Max of `|eta_i(k)|` over the whole run (0 without internal dynamics).
            max_abs_eta,
            /// Number of sign changes of `u(k) - u(k-1)` inside the window.
            du_sign_changes,
            /// RMS of `u(k) - u(k-1)` inside the window.
            rms_du,
            /// Share of `u`'s energy in the window above the high-frequency cutoff (0 when
            /// `u` is 0 throughout the window).
            hf_share,
            /// `k_s ts`, `k_s` the first step from which `|e(k)| < band` holds to the end
            /// of the run (0 if it always holds); infinite if the last step is outside the
            /// band (never settles); NaN for a band relative to a zero step. Whole run.
            settling_time,
            /// `max(0, max_k sign(step) e(k)) / |step|` over the whole run: how far the
            /// output passes the reference, as a fraction of the step (NaN for a zero step).
            overshoot,
            /// `ts sum |e(k)|` over the whole run (integral of the absolute error).
            iae,
            /// With an estimator, RMS of `y(k) - y^(k|k)` over the window (the true output
            /// minus the estimate's, docs/theory.md section 16); NaN without one.
            estimation_rms_y,
            /// With an estimator's disturbance state, RMS of `d(k) - d^(k|k)` over the
            /// window (the matched disturbance minus its estimate); NaN otherwise.
            estimation_rms_d,
        }
    };
}
pub(crate) use with_metrics;

/// [`MetricValues`], [`METRIC_NAMES`] and [`METRIC_COUNT`] from the metric list.
macro_rules! metric_values {
    ($($(#[doc = $doc:literal])* $name:ident,)*) => {
        /// How many metrics there are.
        pub const METRIC_COUNT: usize = [$(stringify!($name)),*].len();

        /// Metric values of one run (`f64`) or of a batch's lanes (`Lanes<L>`).
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct MetricValues<V> {
            $($(#[doc = $doc])* pub $name: V,)*
        }

        /// The metric names, in the list's order (exported to Python as `_core.METRIC_NAMES`).
        pub const METRIC_NAMES: [&str; METRIC_COUNT] = [$(stringify!($name)),*];

        impl<V> MetricValues<V> {
            /// `f` of every metric (by reference: a batch's values are kilobytes).
            #[inline(always)]
            pub fn map<W>(&self, mut f: impl FnMut(&V) -> W) -> MetricValues<W> {
                MetricValues { $($name: f(&self.$name),)* }
            }

            /// The values in [`METRIC_NAMES`] order.
            #[inline]
            pub fn into_array(self) -> [V; METRIC_COUNT] {
                [$(self.$name),*]
            }
        }
    };
}

with_metrics!(metric_values);

/// [`MetricsAcc`] with the accumulators listed (`/// doc` and name each, all of type
/// `V`), and what is done to every one of them: start at zero, and move a lane
/// group's values out of and back into a batch's ([`BlockedMetrics`]).
macro_rules! metrics_acc {
    ($($(#[doc = $doc:literal])* $name:ident,)*) => {
        /// The accumulated sums and maxima of one run (or one lane per run).
        #[derive(Debug, Clone, Copy)]
        pub struct MetricsAcc<V> {
            hp: HighPass,
            transient: usize,
            /// The time unit of `settling_time` and `iae`.
            ts: f64,
            /// The band is relative to the step (so undefined for a zero step).
            relative: bool,
            $($(#[doc = $doc])* $name: V,)*
        }

        impl<V: Real> MetricsAcc<V> {
            /// Empty accumulators of runs whose initial tracking error is `e0 = y(0) - y_d(0)`.
            pub fn new(setup: &MetricSetup, e0: V) -> Self {
                let mut acc = MetricsAcc {
                    hp: HighPass::new(setup.hf_cutoff),
                    transient: setup.transient,
                    ts: setup.ts,
                    relative: matches!(setup.settling_band, SettlingBand::Relative(_)),
                    $($name: V::splat(0.0),)*
                };
                acc.sum_e2_scaled = V::splat(FLOOR);
                acc.step = V::splat(setup.reference_change) - e0;
                acc.dir = acc.step.sign();
                acc.band = match setup.settling_band {
                    SettlingBand::Relative(fraction) => acc.step.abs() * fraction,
                    SettlingBand::Absolute(band) => V::splat(band),
                };
                acc
            }
        }

        impl<const L: usize> MetricsAcc<Lanes<L>> {
            /// The accumulators of lanes `c W .. (c + 1) W`.
            #[inline(always)]
            fn group<const W: usize>(&self, c: usize) -> MetricsAcc<Lanes<W>> {
                MetricsAcc {
                    hp: self.hp,
                    transient: self.transient,
                    ts: self.ts,
                    relative: self.relative,
                    $($name: self.$name.chunk(c),)*
                }
            }

            /// Sets the accumulators of lanes `c W .. (c + 1) W`.
            #[inline(always)]
            fn set_group<const W: usize>(&mut self, c: usize, g: &MetricsAcc<Lanes<W>>) {
                $(self.$name.set_chunk(c, g.$name);)*
            }
        }
    };
}

metrics_acc! {
    sum_e2,
    /// `FLOOR + sum (e 2^-600)^2`: the squares of errors too large to square
    /// (`|e| > 1.3e154`), read only where `sum_e2` overflowed.
    sum_e2_scaled,
    max_e,
    max_s,
    sum_u2,
    max_u,
    max_eta,
    /// `u(k-1)`.
    prev_u,
    /// `u(k-2)` if step `k-2` is in the window, else 0 (the high-pass starts at rest).
    prev2_u,
    tv_u,
    sum_du2,
    sign_changes,
    /// High-pass output `h(k-1)`.
    y1,
    /// High-pass output `h(k-2)`.
    y2,
    sum_hp2,
    /// The reference step `y_d(steps - 1) - y(0)` (set at the start).
    step,
    /// `sign(step)` (0 for a zero step).
    dir,
    /// The settling band's half-width in output units (set at the start).
    band,
    /// `k + 1` of the last step `k` outside the band (0 before any).
    last_out,
    /// `max(0, max sign(step) e(k))`.
    max_over,
    sum_abs_e,
}

impl<V: Real> MetricsAcc<V> {
    /// Adds step `k`: tracking error `e = y - y_d`, sliding variable, input, internal state.
    #[inline(always)]
    pub fn update(&mut self, k: usize, e: V, s: V, u: V, eta: &[V]) {
        self.update_eta(eta);
        self.update_output(k, e, s, u);
        self.update_step_response(k, e);
    }

    /// Adds step `k`'s internal state (to the whole-run maximum of `|eta_i|`), in any order
    /// relative to the step's output (`update_output`: the two touch different accumulators).
    #[inline(always)]
    pub fn update_eta(&mut self, eta: &[V]) {
        for x in eta {
            self.max_eta = self.max_eta.max(x.abs());
        }
    }

    /// Adds step `k`'s tracking error `e = y - y_d`, sliding variable and input (steps in order).
    #[inline(always)]
    fn update_output(&mut self, k: usize, e: V, s: V, u: V) {
        self.max_u = self.max_u.max(u.abs());
        if k >= self.transient {
            self.sum_e2 = e.mul_add(e, self.sum_e2);
            let e_scaled = e * SCALE_DOWN;
            self.sum_e2_scaled = e_scaled.mul_add(e_scaled, self.sum_e2_scaled);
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

    /// Adds step `k`'s tracking error to the step-response metrics (steps in order). Apart
    /// from [`MetricsAcc::update_output`]: a batch takes a block of steps into these in a
    /// loop of their own, so that neither loop's accumulators crowd the other's registers
    /// (in one loop, W1's AVX2 loop spilled: 9 % more instructions, `benchmarks/RESULTS.md`).
    #[inline(always)]
    fn update_step_response(&mut self, k: usize, e: V) {
        let abs_e = e.abs();
        // Outside the band (or NaN): the last stretch inside it starts at k + 1 at the earliest.
        self.last_out = abs_e.if_less(self.band, self.last_out, V::splat((k + 1) as f64));
        self.max_over = self.max_over.max(e * self.dir);
        self.sum_abs_e = self.sum_abs_e + abs_e;
    }

    /// The metrics of a run of `steps` steps.
    pub fn finish(&self, steps: usize) -> MetricValues<V> {
        let n = (steps - self.transient) as f64;
        let pairs = (n - 1.0).max(1.0);
        MetricValues {
            rms_error: rms(self.sum_e2, self.sum_e2_scaled, n),
            max_abs_error: self.max_e,
            max_abs_s: self.max_s,
            tv_u: self.tv_u,
            effort: self.sum_u2 / n,
            max_abs_u: self.max_u,
            max_abs_eta: self.max_eta,
            du_sign_changes: self.sign_changes,
            rms_du: (self.sum_du2 / pairs).sqrt(),
            hf_share: share(self.sum_hp2, self.sum_u2),
            settling_time: self.settling_time(steps),
            overshoot: self.max_over / self.step.abs(),
            iae: self.sum_abs_e * self.ts,
            // The engine's estimator stage fills these in (the accumulators never see it).
            estimation_rms_y: V::splat(f64::NAN),
            estimation_rms_d: V::splat(f64::NAN),
        }
    }

    /// `last_out ts` lane by lane; infinite where the last step was outside the band,
    /// NaN where the band is relative to a zero step (there is no band).
    fn settling_time(&self, steps: usize) -> V {
        let mut out = self.last_out * self.ts;
        for l in 0..V::WIDTH {
            if self.relative && self.step.lane(l) == 0.0 {
                out.set_lane(l, f64::NAN);
            } else if self.last_out.lane(l) == steps as f64 {
                out.set_lane(l, f64::INFINITY);
            }
        }
        out
    }
}

/// The settling band of `settling_time`: a fraction of the reference step's size, or a
/// half-width in the output's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SettlingBand {
    /// `|e| < fraction |step|`; `fraction` in `(0, 1]`.
    Relative(f64),
    /// `|e| < band`; `band` finite and `> 0`.
    Absolute(f64),
}

/// The default band: 2 % of the reference step (MATLAB's `stepinfo`, python-control's
/// `step_info`).
pub const DEFAULT_SETTLING_BAND: SettlingBand = SettlingBand::Relative(0.02);

impl SettlingBand {
    /// The band the arguments `settling_band` (a fraction of the step) and
    /// `settling_band_abs` (a half-width) give, at most one of them (neither: the
    /// default), checked.
    pub fn from_args(relative: Option<f64>, absolute: Option<f64>) -> Result<Self> {
        let band = match (relative, absolute) {
            (None, None) => DEFAULT_SETTLING_BAND,
            (Some(f), None) => SettlingBand::Relative(f),
            (None, Some(b)) => SettlingBand::Absolute(b),
            (Some(_), Some(b)) => {
                return Err(Error::out_of_range(
                    "settling_band_abs",
                    "None when settling_band is given (one band: relative or absolute)",
                    b,
                ))
            }
        };
        band.validate()?;
        Ok(band)
    }

    /// Checks the band's value, naming the argument it came from.
    pub fn validate(&self) -> Result<()> {
        match *self {
            SettlingBand::Relative(f) if !(f > 0.0 && f <= 1.0) => Err(Error::out_of_range(
                "settling_band",
                "a fraction of the reference step in (0, 1]",
                f,
            )),
            SettlingBand::Absolute(b) if !(b > 0.0 && b.is_finite()) => Err(Error::out_of_range(
                "settling_band_abs",
                "a finite half-width > 0 in the output's units",
                b,
            )),
            _ => Ok(()),
        }
    }
}

/// What a run's metrics are computed with besides its signals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricSetup {
    /// Window metrics cover `k in [transient, steps)`.
    pub transient: usize,
    /// Cutoff of `hf_share`, cycles per step in `(0, 0.5)`.
    pub hf_cutoff: f64,
    /// The band of `settling_time`.
    pub settling_band: SettlingBand,
    /// The time unit of `settling_time` and `iae` (the sampling period; 1 counts steps).
    pub ts: f64,
    /// `y_d(steps - 1) - y_d(0)`: with the initial error, the reference step.
    pub reference_change: f64,
}

impl MetricSetup {
    /// Checks the settings against a run of `steps` steps: `transient < steps`,
    /// `hf_cutoff` in `(0, 0.5)`, the settling band, a finite `ts > 0` (one rule for a
    /// study's runs and for one recorded run's metrics).
    pub fn validate(&self, steps: usize) -> Result<()> {
        if self.transient >= steps {
            return Err(Error::out_of_range(
                "transient",
                &format!("an integer in [0, steps) = [0, {steps})"),
                self.transient,
            ));
        }
        if !(self.hf_cutoff > 0.0 && self.hf_cutoff < 0.5) {
            return Err(Error::out_of_range(
                "hf_cutoff",
                "in (0, 0.5) cycles per step",
                self.hf_cutoff,
            ));
        }
        self.settling_band.validate()?;
        if !(self.ts > 0.0 && self.ts.is_finite()) {
            return Err(Error::out_of_range(
                "ts",
                "a finite sampling period > 0 (the time unit of settling_time and iae)",
                self.ts,
            ));
        }
        Ok(())
    }
}

/// `2^-600` and `2^600`: an error `e` with `|e| <= f64::MAX` squares to at most `2^848`
/// once scaled down, and an RMS of the scaled errors scales back up exactly.
const SCALE_DOWN: f64 = f64::from_bits((1023 - 600) << 52);
const SCALE_UP: f64 = f64::from_bits((1023 + 600) << 52);
/// `2^-1000`, where the scaled sum of squares starts: ordinary errors square to far below
/// the doubles once scaled, and a sum starting at 0 would make every step's
/// multiply-add an underflow (a slow microcode path on some CPUs). Where the scaled sum
/// is read (the plain one overflowed, so the scaled one is at least `2^-176`), the
/// floor is below its last bit.
const FLOOR: f64 = f64::from_bits((1023 - 1000) << 52);

/// The RMS `sqrt(sum_sq / n)`, lane by lane; where the sum of squares overflowed (finite
/// errors above `sqrt(f64::MAX) = 1.3e154`), from the scaled sum `sum_sq_scaled`
/// instead, so that a finite RMS is finite. Elsewhere the plain sum's bits.
fn rms<V: Real>(sum_sq: V, sum_sq_scaled: V, n: f64) -> V {
    let mut out = (sum_sq / n).sqrt();
    for l in 0..V::WIDTH {
        if sum_sq.lane(l) == f64::INFINITY {
            out.set_lane(l, ((sum_sq_scaled.lane(l) - FLOOR) / n).sqrt() * SCALE_UP);
        }
    }
    out
}

/// `part / whole` lane by lane, 0 where `whole` is 0: an input that is 0 throughout the
/// window has no energy, so none of it is high-frequency (0/0 would poison the means of
/// a study's summary).
fn share<V: Real>(part: V, whole: V) -> V {
    let mut out = part / whole;
    for l in 0..V::WIDTH {
        if whole.lane(l) == 0.0 {
            out.set_lane(l, 0.0);
        }
    }
    out
}

/// How the step loop takes in its metrics: step by step ([`MetricsAcc`]: a single run,
/// latency-bound) or in blocks ([`BlockedMetrics`]: a batch, short of registers).
pub trait Accumulate<V> {
    /// Empty accumulators (as [`MetricsAcc::new`]).
    fn new(setup: &MetricSetup, e0: V) -> Self;
    /// Adds step `k` (steps in order from 0): as [`MetricsAcc::update`].
    fn update(&mut self, k: usize, e: V, s: V, u: V, eta: &[V]);
    /// The metrics of runs of `steps` steps (as [`MetricsAcc::finish`]).
    fn finish(self, steps: usize) -> MetricValues<V>;
}

impl<V: Real> Accumulate<V> for MetricsAcc<V> {
    fn new(setup: &MetricSetup, e0: V) -> Self {
        MetricsAcc::new(setup, e0)
    }
    #[inline(always)]
    fn update(&mut self, k: usize, e: V, s: V, u: V, eta: &[V]) {
        MetricsAcc::update(self, k, e, s, u, eta)
    }
    #[inline(always)]
    fn finish(self, steps: usize) -> MetricValues<V> {
        MetricsAcc::finish(&self, steps)
    }
}

/// Steps a [`BlockedMetrics`] buffers before taking them in: longer blocks measured
/// barely faster, with larger buffers (`benchmarks/RESULTS.md`, round 5).
pub const BLOCK: usize = 8;

/// Lanes per group of a [`BlockedMetrics`] in the engine: one AVX-512 register (two
/// AVX2 ones: there too the blocked metrics measured faster). The engine's builds share
/// it: a const generic per build changed the AVX-512 loop's code for the worse, with the
/// same operations (`benchmarks/RESULTS.md`, round 5).
pub const GROUP: usize = 8;

/// The metrics of a batch of `L` runs, taken in [`BLOCK`] steps at a time and `W` lanes
/// (one vector register) at a time: over a block, one lane group's 15 accumulators stay
/// in registers. Taken in step by step, every accumulator of every lane is loaded and
/// stored every step, since the batch loop has no registers left for them. Lane by lane
/// the same operations in the same order as [`MetricsAcc::update`], so the same bits.
/// A batch that is not a whole number of groups (`L % W != 0`: a single run) is taken
/// in step by step.
pub struct BlockedMetrics<const L: usize, const W: usize> {
    acc: MetricsAcc<Lanes<L>>,
    /// The buffered steps are `first .. first + len`.
    first: usize,
    len: usize,
    e: [Lanes<L>; BLOCK],
    s: [Lanes<L>; BLOCK],
    u: [Lanes<L>; BLOCK],
}

impl<const L: usize, const W: usize> Accumulate<Lanes<L>> for BlockedMetrics<L, W> {
    fn new(setup: &MetricSetup, e0: Lanes<L>) -> Self {
        let z = Lanes::splat(0.0);
        BlockedMetrics {
            acc: MetricsAcc::new(setup, e0),
            first: 0,
            len: 0,
            e: [z; BLOCK],
            s: [z; BLOCK],
            u: [z; BLOCK],
        }
    }

    #[inline(always)]
    fn update(&mut self, k: usize, e: Lanes<L>, s: Lanes<L>, u: Lanes<L>, eta: &[Lanes<L>]) {
        if !L.is_multiple_of(W) {
            self.acc.update(k, e, s, u, eta);
            return;
        }
        self.acc.update_eta(eta);
        if self.len == 0 {
            self.first = k;
        }
        let j = self.len;
        self.e[j] = e;
        self.s[j] = s;
        self.u[j] = u;
        self.len += 1;
        if self.len == BLOCK {
            self.flush();
        }
    }

    #[inline(always)]
    fn finish(mut self, steps: usize) -> MetricValues<Lanes<L>> {
        self.flush();
        self.acc.finish(steps)
    }
}

impl<const L: usize, const W: usize> BlockedMetrics<L, W> {
    /// Takes in the buffered steps, lane group by lane group.
    #[inline(always)]
    fn flush(&mut self) {
        let (first, len) = (self.first, self.len);
        for c in 0..L / W {
            let mut group = self.acc.group::<W>(c);
            for j in 0..len {
                group.update_output(
                    first + j,
                    self.e[j].chunk(c),
                    self.s[j].chunk(c),
                    self.u[j].chunk(c),
                );
            }
            for j in 0..len {
                group.update_step_response(first + j, self.e[j].chunk(c));
            }
            self.acc.set_group(c, &group);
        }
        self.len = 0;
    }
}

/// The metrics of a recorded run (`eta` row-major `(steps, eta_dim)`, at least one step).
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
    settling_band: SettlingBand,
    ts: f64,
) -> MetricValues<f64> {
    let setup = MetricSetup {
        transient,
        hf_cutoff,
        settling_band,
        ts,
        reference_change: y_ref[y.len() - 1] - y_ref[0],
    };
    let mut acc = MetricsAcc::<f64>::new(&setup, y[0] - y_ref[0]);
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

#[cfg(test)]
mod tests;

/// `sum + e^2`, as every estimation-error sum accumulates (the engine's, step by step, and
/// a recorded run's, [`estimation_rms`]): the same operations, the same bits.
#[inline(always)]
pub fn add_square(sum: f64, e: f64) -> f64 {
    e.mul_add(e, sum)
}

/// The RMS of `truth(k) - estimate(k)` over `k in [transient, n)` (NaN when an estimate is
/// NaN: a run without an estimator).
pub fn estimation_rms(truth: &[f64], estimate: &[f64], transient: usize) -> f64 {
    let sum = truth[transient..]
        .iter()
        .zip(&estimate[transient..])
        .fold(0.0, |sum, (t, e)| add_square(sum, t - e));
    (sum / (truth.len() - transient) as f64).sqrt()
}
