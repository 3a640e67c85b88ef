//! The step loop: all steps of a batch, each step the stages of the module doc of
//! [`crate::engine`] in order: measure, control, check, disturb, record, advance. Each
//! stage is an `#[inline(always)]` function, so the loop is still compiled as one
//! function (a stage compiled on its own would turn its multiply-adds into calls).
//!
//! The loop's state (`xi`, `eta`, their scratch buffers, the sampler, the controller's
//! memory, the metrics) stays in separate local variables of [`step_loop`], and each
//! stage borrows the ones it reads or writes; only what no stage changes is gathered,
//! in [`Ctx`]. Gathered in one struct, or reached through one, the state was kept in
//! memory instead of registers (much slower single runs: see `benchmarks/RESULTS.md`).

use super::checks::{input_violation, live_mask, state_violation, stop, LaneState, Worst};
use super::estimate::LoopFilters;
use super::state::Buf;
use super::study::spread_init;
use super::{DivergenceReason, Study, Trajectory};
use crate::control::{ControlStep, Controller, Observation};
use crate::disturbance::{Channel, DisturbanceLanes};
use crate::interrupt::{self, Interrupt};
use crate::lanes::{Lanes, Real};
use crate::metrics::{Accumulate, MetricValues};
use crate::plant::Plant;
use crate::random::{stream, Rng};
use crate::scenario::Scenario;

/// What a step loop runs: the study, the lanes' runs and recorders, the lanes' true
/// plants and the model, the lanes' liveness, and whom to ask whether to stop.
pub(super) struct LoopArgs<'a, 'r, C, P, M, const L: usize> {
    pub(super) study: &'a Study<'a, C>,
    pub(super) runs: &'a [u64; L],
    pub(super) recorders: &'a mut [Option<&'r mut Trajectory>; L],
    pub(super) plant: &'a P,
    pub(super) model: &'a M,
    pub(super) lanes: LaneState<'a, L>,
    pub(super) stop_now: Interrupt<'a>,
}

/// The step loop over a plant `P` and a model `M` (see [`super::run_batch`]); returns
/// the metrics of the runs, or `None` if `stop_now` stopped it (asked every
/// [`interrupt::chunk`] steps). With `ESTIMATE` the law sees the plant through the
/// scenario's estimator ([`LoopFilters`]) instead of reading its state. Compiled once
/// per build ([`super::dispatch::step_loop_in`]), its parts as arguments of their own
/// (not gathered in a struct: as arguments, references tell the optimiser they alias
/// nothing, and the loop keeps the plant's coefficients out of its memory traffic).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn step_loop<
    C: Controller,
    P: Plant<Lanes<L>>,
    M: Plant<Lanes<L>>,
    X: Buf<L>,
    E: Buf<L>,
    A: Accumulate<Lanes<L>>,
    const L: usize,
    const RECORD: bool,
    const ESTIMATE: bool,
>(
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
    plant: &P,
    model: &M,
    mut lanes: LaneState<'_, L>,
    stop_now: Interrupt<'_>,
) -> Option<MetricValues<Lanes<L>>> {
    let sc = study.scenario;
    let (r, m, steps) = (plant.r(), plant.eta_dim(), sc.steps);
    let rng = Rng::new(sc.seed);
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
    // A plant in its own coordinates advances with scratch of its own size instead.
    let own = P::MAY_ADVANCE_ITSELF && plant.advances_itself();
    let mut eta_next = E::from_vec(zeros(if own { plant.scratch_len() } else { m }));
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
    // A plant in its own coordinates starts from its state (`eta`): `xi = xi(x(0))`.
    if own {
        plant.coordinates(&eta, &mut xi);
    }

    // The initial state is checked here; the loop checks what each step changes.
    for l in 0..L {
        if lanes.alive[l] {
            if let Some(why) = state_violation(&xi, &eta, l, sc.threshold) {
                stop(&mut lanes.divergence[l], &mut lanes.alive[l], 0, why);
            }
        }
    }
    retire(plant, model, lanes.alive);
    // A lane whose plant has no finite disturbance gain (a `PythonPlant`'s dgain at the
    // run's parameters) cannot run: `d_gain d(k)` would be NaN even for `d = 0`.
    let d_gain: Lanes<L> = plant.disturbance_gain();
    for l in 0..L {
        if lanes.alive[l] && !d_gain.0[l].is_finite() {
            let why = DivergenceReason::InvalidParameters;
            stop(&mut lanes.divergence[l], &mut lanes.alive[l], 0, why);
        }
    }
    retire(plant, model, lanes.alive);
    let cx = Ctx {
        sc,
        controller: study.controller,
        plant,
        model,
        runs,
        rng,
        d_gain,
        limit,
        unmatched,
        own,
        fresh: if unmatched || own { 0 } else { r - 1 },
        gain_constant: model.gain_is_constant(),
        state_first: model.evaluates_per_run(),
        stop_now,
    };
    // Lane masks of `lanes.alive`, kept in step with it (the checks' fast path reads these).
    // The estimator stage's filters and the law's estimated `eta^` and `w^`.
    let mut filters = if ESTIMATE {
        let filters = sc
            .estimator
            .and_then(|f| LoopFilters::<L>::new(f, sc.measurement_noise));
        if filters.is_none() {
            for l in 0..L {
                let why = DivergenceReason::EstimatorFailed;
                stop(&mut lanes.divergence[l], &mut lanes.alive[l], 0, why);
            }
        }
        filters
    } else {
        None
    };
    let mut eta_hat = E::from_vec(zeros(if ESTIMATE { eta.len() } else { 0 }));
    let mut w_hat = Lanes::<L>::splat(0.0);
    let mut live = live_mask(lanes.alive);
    let mut metrics = A::new(&sc.metric_setup(), xi[0] - sc.reference.at(0));

    for k in 0..steps {
        // Between chunks of steps (a power of two: one test per step), never inside one.
        if k % interrupt::chunk(L) == 0 && k > 0 && cx.stop_now.requested() {
            return None;
        }
        if cx.state_first {
            cx.check_state(k, &xi, &eta, &mut live, &mut lanes);
        }
        let step = match filters.as_mut() {
            Some(f) if ESTIMATE => {
                let estimates = (&mut measured[..], &mut eta_hat[..], &mut w_hat);
                cx.estimate(k, f, &xi, &eta, estimates, &mut live, &mut lanes);
                if recording {
                    record_estimate(k, &measured, f, lanes.alive, recorders);
                }
                cx.tracking_error(k, &measured, &mut xi_tilde);
                cx.control(k, &mut memory, &measured, &eta_hat, &xi_tilde, Some(w_hat))
            }
            _ => {
                cx.measure(k, &xi, &mut measured, &mut xi_tilde);
                cx.control(k, &mut memory, &measured, &eta, &xi_tilde, None)
            }
        };
        cx.check(k, &step, &xi, &eta, &mut live, &mut lanes);
        let matched = cx.disturb(k, &mut dist, &mut chain_add, &mut eta_add);
        if let (true, Some(f)) = (ESTIMATE, filters.as_mut()) {
            let outputs = (xi[0], measured[0]);
            f.applied(step.u, lanes.alive, k >= sc.transient, outputs, matched);
        }
        // Record: the trajectories' rows, and the step into the metrics (lane-wise; a
        // stopped lane's values are discarded at the end).
        let yd = sc.reference.at(k);
        if recording {
            record(k, yd, &step, matched, &xi, &eta, lanes.alive, recorders);
        }
        metrics.update(k, xi[0] - yd, step.s, step.u, &eta);
        cx.advance(
            step.u,
            matched,
            &mut xi,
            &mut eta,
            &mut eta_next,
            &chain_add,
            &eta_add,
        );
        if !recording && live.iter().all(|&m| m == 0) {
            break;
        }
    }
    let mut values = metrics.finish(steps);
    if let (true, Some(f)) = (ESTIMATE, filters.as_ref()) {
        (values.estimation_rms_y, values.estimation_rms_d) = f.rms(steps - sc.transient);
    }
    Some(values)
}

/// What the stages read and never change: the study's parts, the lanes' runs, and
/// constants of the scenario.
struct Ctx<'a, C, P, M, const L: usize> {
    sc: &'a Scenario<'a>,
    controller: &'a C,
    plant: &'a P,
    model: &'a M,
    runs: &'a [u64; L],
    rng: Rng,
    /// The plant's gain of the matched disturbance.
    d_gain: Lanes<L>,
    /// `|v| <= limit` is the fast test for "finite and within the threshold".
    limit: f64,
    /// Some disturbance term enters outside the input channel.
    unmatched: bool,
    /// The plant advances itself in its own coordinates ([`Plant::advances_itself`]).
    own: bool,
    /// The first component of `xi` a step changes (the others were shifted, so tested).
    fresh: usize,
    /// The model's gain does not depend on the state (so it is tested once, at `k = 0`).
    gain_constant: bool,
    /// The model is evaluated per run ([`Plant::evaluates_per_run`]): the state is
    /// checked before the law evaluates the model at it.
    state_first: bool,
    /// Asked between chunks of steps whether to stop.
    stop_now: Interrupt<'a>,
}

/// Tells plant and model which lanes are live (see [`Plant::set_live`]).
#[inline(always)]
fn retire<const L: usize, P: Plant<Lanes<L>>, M: Plant<Lanes<L>>>(
    plant: &P,
    model: &M,
    alive: &[bool; L],
) {
    plant.set_live(alive);
    model.set_live(alive);
}

impl<C: Controller, P: Plant<Lanes<L>>, M: Plant<Lanes<L>>, const L: usize> Ctx<'_, C, P, M, L> {
    /// Measure: `xi(k)` as measured (optionally noisy) and the tracking error
    /// `xi_tilde(k) = xi(k) - xi_d(k)`.
    #[inline(always)]
    fn measure(
        &self,
        k: usize,
        xi: &[Lanes<L>],
        measured: &mut [Lanes<L>],
        xi_tilde: &mut [Lanes<L>],
    ) {
        let (sc, rng, runs) = (self.sc, &self.rng, self.runs);
        for i in 0..xi.len() {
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
    }

    /// The tracking error `xi_tilde(k) = xi^(k) - xi_d(k)` of the estimated `xi^`.
    #[inline(always)]
    fn tracking_error(&self, k: usize, xi_hat: &[Lanes<L>], xi_tilde: &mut [Lanes<L>]) {
        for (i, (t, x)) in xi_tilde.iter_mut().zip(xi_hat).enumerate() {
            *t = *x - self.sc.reference.at(k + i);
        }
    }

    /// Estimate (instead of measure): the lanes' sensor values and filter steps
    /// ([`LoopFilters::observe`]) into the law's `xi^`, `eta^`, `w^`; a lane whose
    /// filter fails stops at `k`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn estimate(
        &self,
        k: usize,
        filters: &mut LoopFilters<L>,
        xi: &[Lanes<L>],
        eta: &[Lanes<L>],
        (xi_hat, eta_hat, w_hat): (&mut [Lanes<L>], &mut [Lanes<L>], &mut Lanes<L>),
        live: &mut [u64; L],
        lanes: &mut LaneState<'_, L>,
    ) {
        let draws = (&self.rng, self.runs);
        let failed = filters.observe(k, (xi, eta), draws, lanes.alive, xi_hat, eta_hat, w_hat);
        if failed.contains(&true) {
            for l in (0..L).filter(|&l| failed[l]) {
                let why = DivergenceReason::EstimatorFailed;
                stop(&mut lanes.divergence[l], &mut lanes.alive[l], k, why);
            }
            *live = live_mask(lanes.alive);
            retire(self.plant, self.model, lanes.alive);
        }
    }

    /// Control: `u(k)` from the law over the controller's model (eqs. (6)-(14)), with an
    /// estimator's disturbance `w^(k)` in its prediction when there is one (16.1).
    #[inline(always)]
    fn control(
        &self,
        k: usize,
        memory: &mut C::Memory<Lanes<L>>,
        measured: &[Lanes<L>],
        eta: &[Lanes<L>],
        xi_tilde: &[Lanes<L>],
        disturbance: Option<Lanes<L>>,
    ) -> ControlStep<Lanes<L>> {
        let obs = Observation {
            xi: measured,
            eta,
            xi_tilde,
            yd_ahead: Lanes::splat(self.sc.reference.at(k + measured.len())),
            disturbance,
            linearised_at: None,
        };
        crate::control::step_over(self.controller, self.model, memory, &obs)
    }

    /// Check: one test per step, branch-free over lanes: the state must be finite and
    /// inside the threshold, `g` finite and nonzero (tested once when it does not depend
    /// on the state), `u` finite and inside the threshold. Of the state only what the
    /// last step changed is tested (`xi(0)` was tested before the loop, and the chain
    /// shift moves tested values); the per-lane scan, in the order state, gain, input,
    /// runs only when the test fires, and stops the lanes out of bounds at step `k`.
    #[inline(always)]
    fn check(
        &self,
        k: usize,
        step: &ControlStep<Lanes<L>>,
        xi: &[Lanes<L>],
        eta: &[Lanes<L>],
        live: &mut [u64; L],
        lanes: &mut LaneState<'_, L>,
    ) {
        let mut worst = Worst::new();
        worst.values(&xi[self.fresh..]);
        worst.values(eta);
        if k == 0 || !self.gain_constant {
            worst.gain(&step.g);
        }
        worst.values(&[step.u]);
        worst.finite(&[step.s]);
        if worst.any_above(self.limit, live) {
            let threshold = self.sc.threshold;
            for l in 0..L {
                if lanes.alive[l] {
                    let why = state_violation(xi, eta, l, threshold).or_else(|| {
                        input_violation(step.g.0[l], step.u.0[l], step.s.0[l], threshold)
                    });
                    if let Some(why) = why {
                        stop(&mut lanes.divergence[l], &mut lanes.alive[l], k, why);
                    }
                }
            }
            *live = live_mask(lanes.alive);
            retire(self.plant, self.model, lanes.alive);
        }
    }

    /// Check the state alone, before the law: the state part of [`Ctx::check`], for a
    /// model evaluated per run, which must not be called at a state out of bounds (a
    /// lane stops at the same step, for the same reason, as in `check`).
    #[inline(always)]
    fn check_state(
        &self,
        k: usize,
        xi: &[Lanes<L>],
        eta: &[Lanes<L>],
        live: &mut [u64; L],
        lanes: &mut LaneState<'_, L>,
    ) {
        let mut worst = Worst::new();
        worst.values(&xi[self.fresh..]);
        worst.values(eta);
        if worst.any_above(self.limit, live) {
            for l in 0..L {
                if lanes.alive[l] {
                    if let Some(why) = state_violation(xi, eta, l, self.sc.threshold) {
                        stop(&mut lanes.divergence[l], &mut lanes.alive[l], k, why);
                    }
                }
            }
            *live = live_mask(lanes.alive);
            retire(self.plant, self.model, lanes.alive);
        }
    }

    /// Disturb: step `k`'s disturbance terms, summed per channel; returns the matched
    /// one `d(k)` and leaves the others in `chain_add` and `eta_add`.
    #[inline(always)]
    fn disturb(
        &self,
        k: usize,
        dist: &mut DisturbanceLanes<L>,
        chain_add: &mut [Lanes<L>],
        eta_add: &mut [Lanes<L>],
    ) -> Lanes<L> {
        let zero = Lanes::<L>::splat(0.0);
        let mut matched = zero;
        if self.unmatched {
            chain_add.fill(zero);
            eta_add.fill(zero);
        }
        // The first term outside the loop over the others: in front of a loop over the
        // terms the compiler computes what every kind of process would need from `k`
        // (slower single runs), and a disturbance of one term (the usual case, W1 and
        // `simulate`) now never enters the loop.
        let terms = &self.sc.disturbance.terms;
        if !terms.is_empty() {
            self.add_term(k, 0, dist, &mut matched, chain_add, eta_add);
            for j in 1..terms.len() {
                self.add_term(k, j, dist, &mut matched, chain_add, eta_add);
            }
        }
        matched
    }

    /// Adds term `j`'s value at step `k` to its channel's sum.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn add_term(
        &self,
        k: usize,
        j: usize,
        dist: &mut DisturbanceLanes<L>,
        matched: &mut Lanes<L>,
        chain_add: &mut [Lanes<L>],
        eta_add: &mut [Lanes<L>],
    ) {
        let disturbance = &self.sc.disturbance;
        let v = dist.sample(disturbance, j, &self.rng, self.runs, k);
        match disturbance.terms[j].channel {
            Channel::Matched => *matched = *matched + v,
            Channel::Chain(i) => chain_add[i - 1] = chain_add[i - 1] + v,
            Channel::Eta(i) => eta_add[i - 1] = eta_add[i - 1] + v,
        }
    }

    /// Advance: the plant, eq. (1): shift the output chain,
    /// `x_r(k+1) = f + g u(k) + d_gain d(k)`, step the internal dynamics, and add the
    /// unmatched disturbance. A plant in its own coordinates moves its state `eta = x`
    /// and `xi = xi(x)` itself, with `d(k)` where its equations read it.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn advance<E: Buf<L>>(
        &self,
        u: Lanes<L>,
        matched: Lanes<L>,
        xi: &mut [Lanes<L>],
        eta: &mut E,
        eta_next: &mut E,
        chain_add: &[Lanes<L>],
        eta_add: &[Lanes<L>],
    ) {
        if P::MAY_ADVANCE_ITSELF && self.own {
            self.plant.advance(xi, eta, eta_next, u, matched);
            return;
        }
        let (r, m) = (xi.len(), eta.len());
        let (f, g) = self.plant.drift_gain(xi, eta);
        self.plant.internal(xi, eta, eta_next);
        for i in 0..r - 1 {
            xi[i] = xi[i + 1];
        }
        xi[r - 1] = g.mul_add(u, self.d_gain.mul_add(matched, f));
        std::mem::swap(eta, eta_next);
        if self.unmatched {
            for i in 0..r - 1 {
                xi[i] = xi[i] + chain_add[i];
            }
            for i in 0..m {
                eta[i] = eta[i] + eta_add[i];
            }
        }
    }
}

/// Record: step `k`'s rows of the recorded lanes' trajectories, the state before the
/// step as everywhere in the paper (a stopped lane's rows stay NaN); `yd = y_d(k)`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn record<const L: usize>(
    k: usize,
    yd: f64,
    step: &ControlStep<Lanes<L>>,
    matched: Lanes<L>,
    xi: &[Lanes<L>],
    eta: &[Lanes<L>],
    alive: &[bool; L],
    recorders: &mut [Option<&mut Trajectory>; L],
) {
    let (r, m) = (xi.len(), eta.len());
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

/// Record the estimator's step `k`: `y^(k|k)` (the law's `xi^_1`) and `d^(k|k)` of the
/// recorded live lanes.
#[inline(always)]
fn record_estimate<const L: usize>(
    k: usize,
    xi_hat: &[Lanes<L>],
    filters: &LoopFilters<L>,
    alive: &[bool; L],
    recorders: &mut [Option<&mut Trajectory>; L],
) {
    for (l, rec) in recorders.iter_mut().enumerate() {
        if let (Some(tr), true) = (rec, alive[l]) {
            tr.y_hat[k] = xi_hat[0].0[l];
            tr.d_hat[k] = filters.disturbance(l).unwrap_or(f64::NAN);
        }
    }
}
