//! The closed loop every run goes through: a batch of `L` independent runs advanced
//! in lock-step (structure of arrays). `simulate` is a batch of one run with
//! recording on; Monte Carlo studies are many batches of [`BATCH`] runs.
//!
//! Per step and lane: check the state, measure, let the controller compute `u(k)`
//! from its model (eqs. (6)-(14)), check the input, draw the disturbance, update
//! the metrics, and advance the plant by (1). Nothing is allocated inside the loop.

use crate::control::{Controller, Observation};
use crate::disturbance::{Channel, DisturbanceLanes};
use crate::lanes::{Lanes, Real};
use crate::metrics::{Accumulate, BlockedMetrics, MetricValues, MetricsAcc, GROUP};
use crate::plant::{BuiltinPlant, Plant};
use crate::random::{stream, Rng, PER_RUN};
use crate::scenario::Scenario;

/// Runs per batch in Monte Carlo studies: 4 AVX-512 registers per value, so four
/// independent dependency chains per step (W1 on one thread: 16 -> 4.65, 24 -> 4.3,
/// 32 -> 4.2, 48 -> 5.0 ns/step, more spills).
pub const BATCH: usize = 32;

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
}

impl DivergenceReason {
    pub const ALL: [DivergenceReason; 7] = [
        DivergenceReason::NonFiniteState,
        DivergenceReason::StateBound,
        DivergenceReason::EtaBound,
        DivergenceReason::NonFiniteInput,
        DivergenceReason::InputBound,
        DivergenceReason::InvalidGain,
        DivergenceReason::InvalidParameters,
    ];

    pub fn as_str(&self) -> &'static str {
        match self {
            DivergenceReason::NonFiniteState => "non-finite state",
            DivergenceReason::StateBound => "|xi| above threshold",
            DivergenceReason::EtaBound => "|eta| above threshold",
            DivergenceReason::NonFiniteInput => "non-finite input",
            DivergenceReason::InputBound => "|u| above threshold",
            DivergenceReason::InvalidGain => "zero or non-finite input gain g",
            DivergenceReason::InvalidParameters => "invalid plant parameters drawn",
        }
    }
}

/// Per-run summary. Window metrics cover `k in [transient, steps)`; NaN if the run diverged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunMetrics {
    /// RMS of `y(k) - y_d(k)` over the window.
    pub rms_error: f64,
    /// Max of `|y(k) - y_d(k)|` over the window.
    pub max_abs_error: f64,
    /// Max of `|s(k)|` over the window.
    pub max_abs_s: f64,
    /// `sum |u(k) - u(k-1)|` over consecutive steps inside the window (chattering index).
    pub tv_u: f64,
    /// Mean of `u(k)^2` over the window.
    pub effort: f64,
    /// Max of `|u(k)|` over the whole run.
    pub max_abs_u: f64,
    /// Max of `|eta_i(k)|` over the whole run (0 without internal dynamics).
    pub max_abs_eta: f64,
    /// Number of sign changes of `u(k) - u(k-1)` inside the window.
    pub du_sign_changes: f64,
    /// RMS of `u(k) - u(k-1)` inside the window.
    pub rms_du: f64,
    /// Share of `u`'s energy in the window above the high-frequency cutoff.
    pub hf_share: f64,
    /// Step and reason, if the run stopped early.
    pub divergence: Option<(usize, DivergenceReason)>,
}

impl Default for RunMetrics {
    /// All metrics NaN, no divergence: the state of a run not yet run.
    fn default() -> Self {
        RunMetrics {
            rms_error: f64::NAN,
            max_abs_error: f64::NAN,
            max_abs_s: f64::NAN,
            tv_u: f64::NAN,
            effort: f64::NAN,
            max_abs_u: f64::NAN,
            max_abs_eta: f64::NAN,
            du_sign_changes: f64::NAN,
            rms_du: f64::NAN,
            hf_share: f64::NAN,
            divergence: None,
        }
    }
}

impl From<MetricValues<f64>> for RunMetrics {
    fn from(m: MetricValues<f64>) -> Self {
        RunMetrics {
            rms_error: m.rms_error,
            max_abs_error: m.max_abs_error,
            max_abs_s: m.max_abs_s,
            tv_u: m.tv_u,
            effort: m.effort,
            max_abs_u: m.max_abs_u,
            max_abs_eta: m.max_abs_eta,
            du_sign_changes: m.du_sign_changes,
            rms_du: m.rms_du,
            hf_share: m.hf_share,
            divergence: None,
        }
    }
}

/// A recorded run. Entry `k` of each series is the value at step `k`; from the
/// divergence step on, the state, input and sliding series are NaN (the applied
/// reference and matched disturbance are kept).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub steps: usize,
    pub r: usize,
    pub eta_dim: usize,
    /// `xi(k)`, row-major `(steps, r)`.
    pub x: Vec<f64>,
    /// `eta(k)`, row-major `(steps, eta_dim)`.
    pub eta: Vec<f64>,
    pub y: Vec<f64>,
    pub u: Vec<f64>,
    /// `s(k)`, eq. (6).
    pub s: Vec<f64>,
    /// `s_bar(k) = s(k) - s_m(k)`, eq. (9) (0 at `k = 0`).
    pub s_bar: Vec<f64>,
    pub y_ref: Vec<f64>,
    /// The matched disturbance `d(k)` applied (before the plant's disturbance gain).
    pub d: Vec<f64>,
    /// The step at which the run stopped, and why.
    pub divergence: Option<(usize, DivergenceReason)>,
}

impl Trajectory {
    /// Buffers for a run of `steps` steps, NaN until written.
    pub fn new(steps: usize, r: usize, eta_dim: usize) -> Self {
        let nan = |n: usize| vec![f64::NAN; n];
        Trajectory {
            steps,
            r,
            eta_dim,
            x: nan(steps * r),
            eta: nan(steps * eta_dim),
            y: nan(steps),
            u: nan(steps),
            s: nan(steps),
            s_bar: nan(steps),
            y_ref: nan(steps),
            d: nan(steps),
            divergence: None,
        }
    }
}

/// One study's fixed parts: the nominal true plant, the controller's model, the controller, the scenario.
pub struct Study<'a, C> {
    pub plant: &'a BuiltinPlant,
    pub model: &'a BuiltinPlant,
    pub controller: &'a C,
    pub scenario: &'a Scenario<'a>,
}

impl<C: Controller> Study<'_, C> {
    /// The true plant parameters of the runs `runs` (one per lane), in declaration
    /// order: nominal, or drawn (lane `l` of entry `p` is run `runs[l]`'s parameter `p`).
    /// Inlined so that the lane Philox calls get the batch loop's vector instructions.
    #[inline(always)]
    pub fn draw_params<const L: usize>(&self, rng: &Rng, runs: &[u64; L]) -> Vec<Lanes<L>> {
        let nominal = self.plant.param_values();
        let mut values: Vec<Lanes<L>> = nominal.iter().map(|&v| Lanes::splat(v)).collect();
        for (index, u) in &self.scenario.uncertainty {
            values[*index] = u.draw_lanes(nominal[*index], rng, runs, *index);
        }
        values
    }
}

/// What one batch returns: metrics and drawn parameters per lane.
pub struct BatchOutput<const L: usize> {
    pub metrics: [RunMetrics; L],
    /// `params[p].0[l]`: lane `l`'s true value of plant parameter `p` (as drawn, also
    /// when invalid).
    pub params: Vec<Lanes<L>>,
}

/// A lane's initial state component: nominal plus a uniform spread.
fn spread_init<const L: usize>(
    nominal: &[f64],
    spread: &[f64],
    rng: &Rng,
    runs: &[u64; L],
    stream0: u32,
) -> Vec<Lanes<L>> {
    nominal
        .iter()
        .enumerate()
        .map(|(i, &v)| match spread.get(i) {
            Some(&w) if w > 0.0 => Lanes(std::array::from_fn(|l| {
                v + w * (2.0 * rng.uniform(runs[l], PER_RUN, stream0 + i as u32) - 1.0)
            })),
            _ => Lanes::splat(v),
        })
        .collect()
}

/// Marks lane `l` as stopped at step `k` (once).
#[inline]
fn stop(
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

/// Advances the runs `runs` (one per lane) through the whole scenario in lock-step.
/// `recorders[l]`, when given, receives lane `l`'s trajectory.
///
/// On x86-64 the same code is also compiled with AVX2 + FMA and with AVX-512 enabled, and
/// the widest the CPU has is chosen at run time. All versions do the same IEEE operations
/// in the same order: fused multiply-adds are written out (`Real::mul_add`, correctly
/// rounded everywhere; the portable build calls libm's `fma`) and the compiler forms
/// none of its own, so the results are identical. Everything the loop calls is
/// `#[inline(always)]`: a function compiled on its own, for the baseline CPU, would
/// turn each multiply-add into a library call.
pub fn run_batch<C: Controller, const L: usize>(
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
) -> BatchOutput<L> {
    #[cfg(target_arch = "x86_64")]
    {
        // 512-bit registers only pay for batches that fill them; a single run (simulate)
        // is latency-bound and measured slower with them (82 us vs 60 us per 2000 steps).
        if L >= 8
            && std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            // SAFETY: the CPU supports these AVX-512 subsets, checked just above.
            return unsafe { run_batch_avx512(study, runs, recorders) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports AVX2 and FMA, checked just above.
            return unsafe { run_batch_avx2(study, runs, recorders) };
        }
    }
    run_batch_portable(study, runs, recorders)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn run_batch_avx2<C: Controller, const L: usize>(
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
) -> BatchOutput<L> {
    run_batch_portable(study, runs, recorders)
}

/// The loop with 512-bit vectors (8 lanes of f64 per register). The compiler forms no
/// fused multiply-adds of its own (Rust does not contract `a * b + c`), so it computes
/// the same bits as the portable build.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn run_batch_avx512<C: Controller, const L: usize>(
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
) -> BatchOutput<L> {
    run_batch_portable(study, runs, recorders)
}

/// The step loop itself (see [`run_batch`]).
#[inline(always)]
fn run_batch_portable<C: Controller, const L: usize>(
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
) -> BatchOutput<L> {
    let sc = study.scenario;
    let rng = Rng::new(sc.seed);

    // Per-run draws: true plant parameters (invalid draws stop the run at k = 0).
    let mut alive = [true; L];
    let mut divergence: [Option<(usize, DivergenceReason)>; L] = [None; L];
    let nominal = study.plant.param_values();
    let params = study.draw_params(&rng, runs);
    // Validated once per lane (validation formats names, so it is not free).
    let mut drawn = vec![0.0; nominal.len()];
    let valid: [bool; L] = std::array::from_fn(|l| {
        for (v, p) in drawn.iter_mut().zip(&params) {
            *v = p.0[l];
        }
        study.plant.validate_values(&drawn).is_ok()
    });
    let lane_params: Vec<Lanes<L>> = params
        .iter()
        .zip(&nominal)
        .map(|(p, &n)| Lanes(std::array::from_fn(|l| if valid[l] { p.0[l] } else { n })))
        .collect();
    for l in 0..L {
        if !valid[l] {
            stop(
                &mut divergence[l],
                &mut alive[l],
                0,
                DivergenceReason::InvalidParameters,
            );
        }
    }
    let plant: BuiltinPlant<Lanes<L>> = study.plant.with_values(&lane_params);
    let model_values: Vec<Lanes<L>> = study
        .model
        .param_values()
        .into_iter()
        .map(Lanes::splat)
        .collect();
    let model: BuiltinPlant<Lanes<L>> = study.model.with_values(&model_values);

    // The loop is compiled once per plant type: the ship (the workload studies are made
    // of) with its coefficients precomputed, every other pairing through the enum.
    let lanes = LaneState {
        alive: &mut alive,
        divergence: &mut divergence,
    };
    // The ship's state (r = 2, no eta) is held in fixed-size arrays, so it stays in
    // registers across steps: for a single run (latency-bound: `simulate`) 57 -> 50 us
    // per 2000 steps; for batches too, since their metrics are taken in blocks
    // (`BlockedMetrics`: 231 -> 217 us per batch of 32, then the arrays 217 -> 205 us;
    // before the blocks, the metrics' registers made the arrays slower there). Other
    // plants keep vectors. A study without recorded runs gets a loop without the
    // recording code (148 vs 157 us per batch). The single run keeps the step-by-step
    // accumulator (buffered, `simulate` took 57 instead of 39 us).
    let values = match (&plant, study.model) {
        (BuiltinPlant::ShipCourse(p), BuiltinPlant::ShipCourse(m)) => {
            let (p, m) = (p.kernel(), m.splat_kernel());
            macro_rules! ship_loop {
                ($a:ty, $record:literal) => {
                    step_loop::<_, _, _, Fixed<L, 2>, Fixed<L, 0>, $a, L, $record>(
                        study, runs, recorders, &p, &m, lanes,
                    )
                };
            }
            if L == 1 {
                ship_loop!(MetricsAcc<Lanes<L>>, true)
            } else if recorders.iter().all(Option::is_none) {
                ship_loop!(BlockedMetrics<L, GROUP>, false)
            } else {
                ship_loop!(BlockedMetrics<L, GROUP>, true)
            }
        }
        _ => step_loop::<_, _, _, Vec<Lanes<L>>, Vec<Lanes<L>>, BlockedMetrics<L, GROUP>, L, true>(
            study, runs, recorders, &plant, &model, lanes,
        ),
    };

    let metrics = std::array::from_fn(|l| {
        if alive[l] {
            RunMetrics::from(MetricValues {
                rms_error: values.rms_error.0[l],
                max_abs_error: values.max_abs_error.0[l],
                max_abs_s: values.max_abs_s.0[l],
                tv_u: values.tv_u.0[l],
                effort: values.effort.0[l],
                max_abs_u: values.max_abs_u.0[l],
                max_abs_eta: values.max_abs_eta.0[l],
                du_sign_changes: values.du_sign_changes.0[l],
                rms_du: values.rms_du.0[l],
                hf_share: values.hf_share.0[l],
            })
        } else {
            RunMetrics {
                divergence: divergence[l],
                ..RunMetrics::default()
            }
        }
    });
    for (l, rec) in recorders.iter_mut().enumerate() {
        if let Some(tr) = rec {
            tr.divergence = divergence[l];
        }
    }
    BatchOutput { metrics, params }
}

/// Per-lane liveness and stop reasons, shared by the setup and the loop.
struct LaneState<'a, const L: usize> {
    alive: &'a mut [bool; L],
    divergence: &'a mut [Option<(usize, DivergenceReason)>; L],
}

/// Storage of a per-component state of the loop (`xi`, `eta` and their scratch): a
/// vector for any dimension, or [`Fixed`] when the dimension is known at compile time.
trait Buf<const L: usize>: std::ops::DerefMut<Target = [Lanes<L>]> + Sized {
    /// `v` as this storage (`v.len()` must fit it).
    fn from_vec(v: Vec<Lanes<L>>) -> Self;
}

impl<const L: usize> Buf<L> for Vec<Lanes<L>> {
    #[inline(always)]
    fn from_vec(v: Vec<Lanes<L>>) -> Self {
        v
    }
}

/// `N` components in an array: lengths known at compile time, so the compiler keeps
/// them in registers and the per-component loops unroll.
#[derive(Clone, Copy)]
struct Fixed<const L: usize, const N: usize>([Lanes<L>; N]);

impl<const L: usize, const N: usize> std::ops::Deref for Fixed<L, N> {
    type Target = [Lanes<L>];
    #[inline(always)]
    fn deref(&self) -> &[Lanes<L>] {
        &self.0
    }
}

impl<const L: usize, const N: usize> std::ops::DerefMut for Fixed<L, N> {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [Lanes<L>] {
        &mut self.0
    }
}

impl<const L: usize, const N: usize> Buf<L> for Fixed<L, N> {
    #[inline(always)]
    fn from_vec(v: Vec<Lanes<L>>) -> Self {
        assert_eq!(v.len(), N, "state dimension (checked by the scenario)");
        Fixed(std::array::from_fn(|i| v[i]))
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
fn live_mask<const L: usize>(alive: &[bool; L]) -> [u64; L] {
    std::array::from_fn(|l| if alive[l] { u64::MAX } else { 0 })
}

/// Per lane, the largest [`abs_bits`] seen so far in one step's checks: one branch-free
/// pass per value, and a single test ([`Worst::any_above`]) per step.
#[repr(C, align(64))]
struct Worst<const L: usize>([u64; L]);

impl<const L: usize> Worst<L> {
    #[inline(always)]
    fn new() -> Self {
        Worst([0; L])
    }

    /// Takes in `values` (any NaN or infinity ends up above every finite limit).
    #[inline(always)]
    fn values(&mut self, values: &[Lanes<L>]) {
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
    fn gain(&mut self, g: &Lanes<L>) {
        for (w, x) in self.0.iter_mut().zip(g.0) {
            let bad = abs_bits(x).wrapping_sub(1) >= f64::MAX.to_bits();
            *w = (*w).max((bad as u64).wrapping_neg());
        }
    }

    /// `true` if some lane with `live[l]` set took in a value outside `[-limit, limit]`
    /// or NaN (`limit` finite and >= 0), or a bad gain.
    #[inline(always)]
    fn any_above(&self, limit: f64, live: &[u64; L]) -> bool {
        let mut any = 0u64;
        for (w, m) in self.0.iter().zip(live) {
            any = any.max(w & m);
        }
        any > limit.to_bits()
    }
}

/// Why lane `l`'s state `(xi, eta)` is out of bounds, if it is (first component first).
#[inline(always)]
fn state_violation<const L: usize>(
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

/// Why lane `l`'s gain `g` or input `u` is not acceptable, if it is not.
#[inline(always)]
fn input_violation(g: f64, u: f64, threshold: f64) -> Option<DivergenceReason> {
    if !(g.is_finite() && g != 0.0) {
        Some(DivergenceReason::InvalidGain)
    } else {
        bound_violation(
            u,
            threshold,
            DivergenceReason::InputBound,
            DivergenceReason::NonFiniteInput,
        )
    }
}

/// The step loop over a plant `P` and a model `M` (see [`run_batch`]); returns the
/// metrics of the runs.
#[inline(always)]
fn step_loop<
    C: Controller,
    P: Plant<Lanes<L>>,
    M: Plant<Lanes<L>>,
    X: Buf<L>,
    E: Buf<L>,
    A: Accumulate<Lanes<L>>,
    const L: usize,
    const RECORD: bool,
>(
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
    plant: &P,
    model: &M,
    lanes: LaneState<'_, L>,
) -> MetricValues<Lanes<L>> {
    let LaneState { alive, divergence } = lanes;
    let sc = study.scenario;
    let (r, m, steps) = (plant.r(), plant.eta_dim(), sc.steps);
    let rng = Rng::new(sc.seed);
    let d_gain: Lanes<L> = plant.disturbance_gain();
    // |v| <= limit is the fast test for "finite and within the threshold".
    let limit = sc.threshold.min(f64::MAX);
    let recording = RECORD && recorders.iter().any(Option::is_some);

    // State and scratch buffers, all allocated before the loop.
    let zeros = |n: usize| vec![Lanes::<L>::splat(0.0); n];
    let mut xi = X::from_vec(spread_init(&sc.x0, &sc.x0_spread, &rng, runs, stream::X0));
    let mut eta = E::from_vec(spread_init(
        &sc.eta0,
        &sc.eta0_spread,
        &rng,
        runs,
        stream::ETA0,
    ));
    let mut eta_next = E::from_vec(zeros(m));
    let mut measured = X::from_vec(zeros(r));
    let mut xi_tilde = X::from_vec(zeros(r));
    let mut chain_add = X::from_vec(zeros(r));
    let mut eta_add = E::from_vec(zeros(m));
    let unmatched = sc
        .disturbance
        .terms
        .iter()
        .any(|t| t.channel != Channel::Matched);
    let mut dist = DisturbanceLanes::new(&sc.disturbance, &rng, runs);
    let mut memory = study.controller.memory::<Lanes<L>>();

    let zero = Lanes::<L>::splat(0.0);
    // Lane masks of `alive`, kept in step with it (the checks' fast path reads these).
    for l in 0..L {
        if alive[l] {
            if let Some(why) = state_violation(&xi, &eta, l, sc.threshold) {
                stop(&mut divergence[l], &mut alive[l], 0, why);
            }
        }
    }
    let fresh = if unmatched { 0 } else { r - 1 };
    let gain_constant = model.gain_is_constant();
    let mut live = live_mask(alive);
    let mut metrics = A::new(sc.transient, sc.hf_cutoff);

    for k in 0..steps {
        // 2. Measurement (optionally noisy) and tracking error xi_tilde(k) = xi(k) - xi_d(k).
        for i in 0..r {
            measured[i] = if sc.measurement_noise > 0.0 {
                let s = stream::MEASUREMENT + i as u32;
                xi[i]
                    + Lanes(std::array::from_fn(|l| {
                        sc.measurement_noise * rng.normal(runs[l], k as u32, s)
                    }))
            } else {
                xi[i]
            };
            xi_tilde[i] = measured[i] - sc.reference.at(k + i);
        }

        // 3. The control law over the controller's model.
        let obs = Observation {
            xi: &measured,
            eta: &eta,
            xi_tilde: &xi_tilde,
            yd_ahead: Lanes::splat(sc.reference.at(k + r)),
        };
        let step = study.controller.step(model, &mut memory, &obs);
        // One test per step, branch-free over lanes: the state must be finite and inside
        // the threshold, g finite and nonzero (tested once when it does not depend on the
        // state), u finite and inside the threshold. Of the state only what the last step
        // changed is tested (`xi(0)` was tested before the loop, and the chain shift moves
        // tested values); the per-lane scan, in the order state, gain, input, runs only
        // when the test fires.
        let mut worst = Worst::new();
        worst.values(&xi[fresh..]);
        worst.values(&eta);
        if k == 0 || !gain_constant {
            worst.gain(&step.g);
        }
        worst.values(&[step.u]);
        if worst.any_above(limit, &live) {
            for l in 0..L {
                if alive[l] {
                    let why = state_violation(&xi, &eta, l, sc.threshold)
                        .or_else(|| input_violation(step.g.0[l], step.u.0[l], sc.threshold));
                    if let Some(why) = why {
                        stop(&mut divergence[l], &mut alive[l], k, why);
                    }
                }
            }
            live = live_mask(alive);
        }

        // 4. The disturbance terms, summed per channel.
        let mut matched = zero;
        if unmatched {
            chain_add.fill(zero);
            eta_add.fill(zero);
        }
        for (j, term) in sc.disturbance.terms.iter().enumerate() {
            let v = dist.sample(&sc.disturbance, j, &rng, runs, k);
            match term.channel {
                Channel::Matched => matched = matched + v,
                Channel::Chain(i) => chain_add[i - 1] = chain_add[i - 1] + v,
                Channel::Eta(i) => eta_add[i - 1] = eta_add[i - 1] + v,
            }
        }

        // 5. Recording (state before the step, as everywhere in the paper).
        let yd = sc.reference.at(k);
        if recording {
            for (l, rec) in recorders.iter_mut().enumerate() {
                if let Some(tr) = rec {
                    tr.y_ref[k] = yd;
                    tr.d[k] = matched.0[l];
                    if alive[l] {
                        for (slot, x) in tr.x[k * r..(k + 1) * r].iter_mut().zip(xi.iter()) {
                            *slot = x.0[l];
                        }
                        for (slot, e) in tr.eta[k * m..(k + 1) * m].iter_mut().zip(eta.iter()) {
                            *slot = e.0[l];
                        }
                        tr.y[k] = xi[0].0[l];
                        tr.u[k] = step.u.0[l];
                        tr.s[k] = step.s.0[l];
                        tr.s_bar[k] = step.s_bar.0[l];
                    }
                }
            }
        }

        // 6. Metrics (lane-wise; a stopped lane's values are discarded at the end).
        let u = step.u;
        metrics.update(k, xi[0] - yd, step.s, u, &eta);

        // 7. The plant, eq. (1): shift the output chain, x_r(k+1) = f + g u + d_gain d(k).
        let (f, g) = plant.drift_gain(&xi, &eta);
        plant.internal(&xi, &eta, &mut eta_next);
        for i in 0..r - 1 {
            xi[i] = xi[i + 1];
        }
        xi[r - 1] = g.mul_add(u, d_gain.mul_add(matched, f));
        std::mem::swap(&mut eta, &mut eta_next);
        if unmatched {
            for i in 0..r - 1 {
                xi[i] = xi[i] + chain_add[i];
            }
            for i in 0..m {
                eta[i] = eta[i] + eta_add[i];
            }
        }

        if !recording && live.iter().all(|&m| m == 0) {
            break;
        }
    }
    metrics.finish(steps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{Smpc, SmpcParams};
    use crate::disturbance::{Disturbance, Process};
    use crate::scenario::Signal;
    use crate::uncertainty::Uncertainty;

    fn same_bits(a: &RunMetrics, b: &RunMetrics, what: &str) {
        assert!(a.rms_error.is_finite(), "{what}");
        for (x, y) in [
            (a.rms_error, b.rms_error),
            (a.tv_u, b.tv_u),
            (a.hf_share, b.hf_share),
            (a.max_abs_u, b.max_abs_u),
        ] {
            assert_eq!(x.to_bits(), y.to_bits(), "{what}");
        }
    }

    /// Runs `study` through the portable loop, the dispatched one and (where the CPU has
    /// it) the AVX2 one, checks they agree bit for bit, and returns the portable result.
    /// On a thread with a 16 MiB stack: unoptimised (test) builds inline the whole loop
    /// into one frame, larger than a test thread's 2 MiB (release frames are ~30 KB).
    fn assert_builds_agree(study: &Study<Smpc>, runs: &[u64; BATCH]) -> BatchOutput<BATCH> {
        on_big_stack(|| builds_agree(study, runs))
    }

    /// Runs `f` on a thread with a 16 MiB stack (see [`assert_builds_agree`]); a panic
    /// in `f` fails the test with its message.
    fn on_big_stack<T: Send>(f: impl FnOnce() -> T + Send) -> T {
        std::thread::scope(|scope| {
            std::thread::Builder::new()
                .stack_size(16 << 20)
                .spawn_scoped(scope, f)
                .expect("a test thread")
                .join()
                .unwrap_or_else(|e| std::panic::resume_unwind(e))
        })
    }

    fn builds_agree(study: &Study<Smpc>, runs: &[u64; BATCH]) -> BatchOutput<BATCH> {
        let portable = run_batch_portable(study, runs, &mut [const { None }; BATCH]);
        let mut builds = vec![run_batch(study, runs, &mut [const { None }; BATCH])];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: checked just above.
                builds.push(unsafe { run_batch_avx2(study, runs, &mut [const { None }; BATCH]) });
            }
        }
        for (i, out) in builds.iter().enumerate() {
            for l in 0..BATCH {
                same_bits(
                    &portable.metrics[l],
                    &out.metrics[l],
                    &format!("build {i} lane {l}"),
                );
            }
        }
        portable
    }

    /// `steps` steps of the ship's shape (r = 2) with no reference, disturbance, noise,
    /// spread or uncertainty, metrics over the second half: tests override what they need.
    fn plain_scenario(steps: usize) -> Scenario<'static> {
        Scenario {
            steps,
            reference: Signal::Constant(0.0),
            disturbance: Disturbance::default(),
            measurement_noise: 0.0,
            x0: vec![0.0, 0.0],
            x0_spread: Vec::new(),
            eta0: Vec::new(),
            eta0_spread: Vec::new(),
            uncertainty: Vec::new(),
            seed: 0,
            transient: steps / 2,
            threshold: 1e6,
            hf_cutoff: 0.25,
        }
    }

    /// W1's ship (its own loop instance, with the precomputed kernel): every build gives
    /// the same bits, and a lane's result does not depend on its batch.
    #[test]
    fn ship_loop_builds_agree_bit_for_bit() {
        let plant = BuiltinPlant::new("ShipCourse", &[]).unwrap();
        let ctrl = Smpc::new(SmpcParams {
            lam: vec![-0.5],
            gamma: 0.5,
            sigma: 0.5,
            weight: 0.0,
            u_min: None,
            u_max: None,
        })
        .unwrap();
        let reference: Vec<f64> = (0..402).map(|k| 0.1 * (k as f64 * 0.01).sin()).collect();
        let scenario = Scenario {
            reference: Signal::Samples(&reference),
            disturbance: Disturbance::matched(Process::Gaussian {
                mean: 0.05,
                std: 0.01,
            }),
            x0: vec![-0.05, 0.0],
            uncertainty: (1..4).map(|i| (i, Uncertainty::Uniform(0.05))).collect(),
            seed: 3,
            ..plain_scenario(400)
        };
        let study = Study {
            plant: &plant,
            model: &plant,
            controller: &ctrl,
            scenario: &scenario,
        };
        let runs: [u64; BATCH] = std::array::from_fn(|l| 7 + l as u64);
        let portable = assert_builds_agree(&study, &runs);
        for (l, &run) in runs.iter().enumerate() {
            let single = run_batch(&study, &[run], &mut [None]);
            same_bits(
                &portable.metrics[l],
                &single.metrics[0],
                &format!("lane {l} alone"),
            );
        }
    }

    /// A batch's drawn parameters are each run's own draws (and the engine runs the
    /// valid ones with them); a parameter listed twice is rejected.
    #[test]
    fn batch_parameters_are_the_per_run_draws() {
        let plant = BuiltinPlant::new("ShipCourse", &[]).unwrap();
        let ctrl = Smpc::new(SmpcParams {
            lam: vec![-0.5],
            gamma: 0.5,
            sigma: 0.5,
            weight: 0.0,
            u_min: None,
            u_max: None,
        })
        .unwrap();
        let mut scenario = Scenario {
            x0: vec![0.1, 0.0],
            // A 400 % spread of T makes some draws negative (invalid); K normal.
            uncertainty: vec![
                (1, Uncertainty::Uniform(4.0)),
                (2, Uncertainty::Normal(0.1)),
                (3, Uncertainty::Uniform(0.05)),
            ],
            seed: 5,
            ..plain_scenario(20)
        };
        let study = Study {
            plant: &plant,
            model: &plant,
            controller: &ctrl,
            scenario: &scenario,
        };
        let runs: [u64; BATCH] = std::array::from_fn(|l| 40 + 3 * l as u64);
        let out = on_big_stack(|| run_batch(&study, &runs, &mut [const { None }; BATCH]));
        let rng = Rng::new(5);
        let nominal = plant.param_values();
        let mut invalid = 0;
        for (l, &run) in runs.iter().enumerate() {
            let mut want = nominal.clone();
            for (i, u) in &scenario.uncertainty {
                want[*i] = u.draw(nominal[*i], &rng, run, *i);
            }
            let got: Vec<f64> = out.params.iter().map(|p| p.0[l]).collect();
            assert_eq!(got, want, "lane {l}");
            let bad = plant.validate_values(&want).is_err();
            invalid += bad as usize;
            let stopped = out.metrics[l].divergence.map(|(_, why)| why);
            assert_eq!(stopped == Some(DivergenceReason::InvalidParameters), bad);
        }
        assert!(invalid > 0 && invalid < BATCH, "{invalid} invalid draws");
        scenario.uncertainty.push((2, Uncertainty::Uniform(0.1)));
        let err = scenario.validate(&plant, &plant, &ctrl).unwrap_err();
        assert!(
            err.to_string().contains("\"K\" is given more than once"),
            "{err}"
        );
    }

    /// The AVX2 build of the loop and the portable one give the same bits.
    #[test]
    fn avx2_and_portable_loops_agree_bit_for_bit() {
        let plant = BuiltinPlant::new("InternalBenchmark", &[]).unwrap();
        let ctrl = Smpc::new(SmpcParams {
            lam: vec![-0.6],
            gamma: 0.4,
            sigma: 0.3,
            weight: 0.1,
            u_min: Some(-2.0),
            u_max: Some(2.0),
        })
        .unwrap();
        let scenario = Scenario {
            steps: 300,
            reference: Signal::Constant(0.1),
            disturbance: Disturbance::matched(Process::Gaussian {
                mean: 0.0,
                std: 0.05,
            }),
            measurement_noise: 1e-3,
            x0: vec![0.2, 0.0],
            x0_spread: vec![0.05, 0.05],
            eta0: vec![0.1, -0.1],
            eta0_spread: Vec::new(),
            uncertainty: vec![(3, Uncertainty::Uniform(0.2))],
            seed: 11,
            transient: 100,
            threshold: 1e6,
            hf_cutoff: 0.25,
        };
        let study = Study {
            plant: &plant,
            model: &plant,
            controller: &ctrl,
            scenario: &scenario,
        };
        let runs: [u64; BATCH] = std::array::from_fn(|l| 100 + l as u64);
        assert_builds_agree(&study, &runs);
    }
}
