//! The step loop: all steps of a batch, each the stages of the module doc of
//! [`crate::engine`].

use super::checks::{input_violation, live_mask, state_violation, stop, LaneState, Worst};
use super::state::Buf;
use super::study::spread_init;
use super::{Study, Trajectory};
use crate::control::{Controller, Observation};
use crate::disturbance::{Channel, DisturbanceLanes};
use crate::lanes::{Lanes, Real};
use crate::metrics::{Accumulate, MetricValues};
use crate::plant::Plant;
use crate::random::{stream, Rng};

/// The step loop over a plant `P` and a model `M` (see [`run_batch`]); returns the
/// metrics of the runs.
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
            yd_ahead: sc.reference.at(k + r),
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
