//! One step of a law's lanes: the groups of [`GROUP`] lanes over [`Lanes`] (gathered from
//! the row-major arrays, one vector step, the per-lane checks, the results scattered),
//! then the single lanes over `f64`.

use super::{GroupInputs, Preview, GROUP};
use crate::control::{ControlStep, Controller, Observation};
use crate::error::{Error, Result};
use crate::interrupt::{self, Interrupt};
use crate::lanes::{Lanes, Real};
use crate::plant::Plant;

/// The lanes of one kind (the groups over `V = Lanes<GROUP>`, or the single lanes over
/// `V = f64`): where they read their memories and write their results. Unit `i` (a group
/// or a lane) starts at law lane `first + i * V::WIDTH`.
pub(super) struct Work<'a, M, V> {
    pub(super) first: usize,
    pub(super) memory: &'a [M],
    pub(super) next: &'a mut [M],
    pub(super) last: &'a mut [ControlStep<f64>],
    pub(super) xi_tilde: &'a mut [V],
}

/// A step's inputs: `xi` `(lanes, r)` and `eta` `(lanes, eta_dim)` row-major, the preview,
/// and an estimator's disturbance `w^` per lane (16.1), if the law has one.
pub(super) type Inputs<'a> = (&'a [f64], &'a [f64], Preview<'a>, Option<&'a [f64]>);

crate::cpu::per_build! {
    /// [`step_group_lanes`] in the build `build`.
    pub(super) fn group_lanes_in[group_lanes_portable, group_lanes_avx2, group_lanes_avx512]
    <C: Controller, M: Plant<Lanes<GROUP>>>
    (
        controller: &C,
        model: &M,
        work: Work<'_, C::Memory<Lanes<GROUP>>, Lanes<GROUP>>,
        group: &mut GroupInputs,
        io: Inputs<'_>,
        u: &mut [f64],
        stop_now: Interrupt<'_>,
    ) -> Result<()> = step_group_lanes;
}

crate::cpu::per_build! {
    /// [`step_single_lanes`] in the build `build`.
    pub(super) fn single_lanes_in[single_lanes_portable, single_lanes_avx2, single_lanes_avx512]
    <C: Controller, M: Plant<f64>>
    (
        controller: &C,
        model: &M,
        work: Work<'_, C::Memory<f64>, f64>,
        io: Inputs<'_>,
        u: &mut [f64],
    ) -> Result<()> = step_single_lanes;
}

/// The lane groups' steps: each group's inputs gathered from the row-major arrays into
/// [`Lanes`], one vector step of the law, the per-lane checks, the results scattered;
/// `stop_now` asked between chunks of groups.
#[inline(always)]
pub(super) fn step_group_lanes<C: Controller, M: Plant<Lanes<GROUP>>>(
    controller: &C,
    model: &M,
    work: Work<'_, C::Memory<Lanes<GROUP>>, Lanes<GROUP>>,
    group: &mut GroupInputs,
    (xi, eta, reference, disturbance): Inputs<'_>,
    u: &mut [f64],
    stop_now: Interrupt<'_>,
) -> Result<()> {
    let GroupInputs {
        xi: gxi,
        eta: geta,
        yd: gyd,
        ..
    } = group;
    let (r, m) = (controller.r(), model.eta_dim());
    // A preview shared by every lane enters as vectors, once per step.
    let shared: Option<&[Lanes<GROUP>]> = if reference.is_shared() {
        for (j, y) in gyd.iter_mut().enumerate() {
            *y = Lanes::splat(reference.at(0, j));
        }
        Some(gyd)
    } else {
        None
    };
    let chunk = interrupt::chunk(GROUP);
    for (i, memory) in work.memory.iter().enumerate() {
        if i > 0 && i % chunk == 0 && stop_now.requested() {
            return Err(Error::Interrupted);
        }
        let base = work.first + i * GROUP;
        // Each component gathered into a local vector, then stored whole: lane-by-lane
        // stores into the buffer, read back as one vector, stall the load
        // (`array::from_fn` is not inlined into the feature-specific builds).
        for (j, x) in gxi.iter_mut().enumerate() {
            *x = gather(xi, base, r, j);
        }
        for (j, e) in geta.iter_mut().enumerate() {
            *e = gather(eta, base, m, j);
        }
        let yd_ahead = match shared {
            Some(yd) => {
                for j in 0..r {
                    work.xi_tilde[j] = gxi[j] - yd[j];
                }
                yd[r]
            }
            None => {
                let mut ahead = Lanes([0.0; GROUP]);
                for l in 0..GROUP {
                    for (j, (t, x)) in work.xi_tilde.iter_mut().zip(gxi.iter()).enumerate() {
                        t.0[l] = x.0[l] - reference.at(base + l, j);
                    }
                    ahead.0[l] = reference.at(base + l, r);
                }
                ahead
            }
        };
        let obs = Observation {
            xi: gxi,
            eta: geta,
            xi_tilde: work.xi_tilde,
            yd_ahead,
            disturbance: disturbance.map(|w| gather(w, base, 1, 0)),
            linearised_at: None,
        };
        let next = &mut work.next[i];
        next.clone_from(memory);
        let step = crate::control::step_over(controller, model, next, &obs);
        // One test for the group; the lane is looked for only when it fails.
        let bad = (0..GROUP).fold(false, |bad, l| {
            let (g, u) = (step.g.0[l], step.u.0[l]);
            bad | !(g.is_finite() & (g != 0.0) & u.is_finite())
        });
        for l in 0..GROUP {
            let lane = base + l;
            let one = ControlStep {
                u: step.u.0[l],
                s: step.s.0[l],
                s_bar: step.s_bar.0[l],
                g: step.g.0[l],
            };
            if bad {
                let lanes = work.last.len() + work.first;
                let state = (
                    &xi[lane * r..(lane + 1) * r],
                    &eta[lane * m..(lane + 1) * m],
                );
                acceptable(&one, lanes, lane, state.0, state.1)?;
            }
            work.last[lane - work.first] = one;
            u[lane] = one.u;
        }
    }
    Ok(())
}

/// Component `j` of lanes `base .. base + GROUP` of a row-major `(lanes, width)` array.
#[inline(always)]
fn gather(values: &[f64], base: usize, width: usize, j: usize) -> Lanes<GROUP> {
    let mut v = Lanes([0.0; GROUP]);
    for (l, slot) in v.0.iter_mut().enumerate() {
        *slot = values[(base + l) * width + j];
    }
    v
}

/// The single lanes' steps (a law of one lane, or what is left after the groups).
#[inline(always)]
pub(super) fn step_single_lanes<C: Controller, M: Plant<f64>>(
    controller: &C,
    model: &M,
    work: Work<'_, C::Memory<f64>, f64>,
    (xi, eta, reference, disturbance): Inputs<'_>,
    u: &mut [f64],
) -> Result<()> {
    let (r, m) = (controller.r(), model.eta_dim());
    let lanes = work.first + work.memory.len();
    for (i, memory) in work.memory.iter().enumerate() {
        let lane = work.first + i;
        let (xi, eta) = (
            &xi[lane * r..(lane + 1) * r],
            &eta[lane * m..(lane + 1) * m],
        );
        for (j, t) in work.xi_tilde.iter_mut().enumerate() {
            *t = xi[j] - reference.at(lane, j);
        }
        let obs = Observation {
            xi,
            eta,
            xi_tilde: work.xi_tilde,
            yd_ahead: reference.at(lane, r),
            disturbance: disturbance.map(|w| w[lane]),
            linearised_at: None,
        };
        // Into the lane's slot of `next` (kept only if every lane succeeds), reusing its
        // buffers: a memory with a plan allocates nothing after the first step.
        let next = &mut work.next[i];
        next.clone_from(memory);
        let step = crate::control::step_over(controller, model, next, &obs);
        acceptable(&step, lanes, lane, xi, eta)?;
        work.last[i] = step;
        u[lane] = step.u;
    }
    Ok(())
}

/// A step's gain must be finite and nonzero and its input finite; else the error names
/// the lane (of `lanes`) and its state.
#[inline(always)]
fn acceptable(
    step: &ControlStep<f64>,
    lanes: usize,
    lane: usize,
    xi: &[f64],
    eta: &[f64],
) -> Result<()> {
    if !(step.g.is_finite() && step.g != 0.0) {
        return Err(Error::InvalidGain {
            g: step.g,
            at: describe_state(lanes, lane, xi, eta),
        });
    }
    if !step.u.is_finite() {
        return Err(Error::NonFiniteInput {
            u: step.u,
            at: describe_state(lanes, lane, xi, eta),
        });
    }
    Ok(())
}

/// `xi = [..], eta = [..]`, with the lane when there are several.
fn describe_state(lanes: usize, lane: usize, xi: &[f64], eta: &[f64]) -> String {
    let state = format!("xi = {xi:?}, eta = {eta:?}");
    if lanes > 1 {
        format!("lane {lane} ({state})")
    } else {
        state
    }
}
