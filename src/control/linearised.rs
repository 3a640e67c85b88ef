//! The law over a model that is not affine in the input (docs/theory.md, Section 12.6):
//! linearised at 0, then at the law's own input, until the input settles.

use super::{ControlStep, Controller, Observation};
use crate::lanes::Real;
use crate::plant::Plant;

/// The most linearisations per step (the last one's input is applied if the input has not
/// settled by then).
pub const MAX_LINEARISATIONS: usize = 16;

/// An input has settled when the law's next input moves it by at most this much of itself
/// (`2^-40`, about `1e-12`): near a root the next step would be `O(that^2)`.
pub const SETTLED: f64 = 1.0 / (1u64 << 40) as f64;

/// One step of `controller` over `model`: its own step for a model affine in the input
/// and for a law that [linearises itself](Controller::linearises_itself); for a
/// [linearised](Plant::linearised) model, the law iterated on the model linearised at its
/// input (12.6), `memory` updated once, by the last step.
#[inline(always)]
pub fn step_over<V: Real, C: Controller, M: Plant<V>>(
    controller: &C,
    model: &M,
    memory: &mut C::Memory<V>,
    obs: &Observation<V>,
) -> ControlStep<V> {
    if M::MAY_LINEARISE && model.linearised() && !controller.linearises_itself() {
        return iterated(controller, model, memory, obs);
    }
    controller.step(model, memory, obs)
}

/// [`step_over`] for a linearised model, out of line. Each lane stops at the first point of
/// its own sequence `v_(i+1) = law(v_i)` whose next input has [settled](SETTLED) (a NaN
/// counts as settled: a stopped run does not keep a batch iterating), and stays there, so
/// that a lane's input never depends on the other lanes of its batch.
#[inline(never)]
fn iterated<V: Real, C: Controller, M: Plant<V>>(
    controller: &C,
    model: &M,
    memory: &mut C::Memory<V>,
    obs: &Observation<V>,
) -> ControlStep<V> {
    let mut at = V::splat(0.0);
    for _ in 1..MAX_LINEARISATIONS {
        let here = Observation {
            linearised_at: Some(at),
            ..*obs
        };
        let u = controller.step(model, &mut memory.clone(), &here).u;
        let mut settled = true;
        for l in 0..V::WIDTH {
            let (from, to) = (at.lane(l), u.lane(l));
            if (to - from).abs() > SETTLED * from.abs() {
                at.set_lane(l, to);
                settled = false;
            }
        }
        if settled {
            break;
        }
    }
    let here = Observation {
        linearised_at: Some(at),
        ..*obs
    };
    controller.step(model, memory, &here)
}
