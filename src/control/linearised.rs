//! The law over a model that is not affine in the input (docs/theory.md, Section 12.6):
//! linearised at 0, then at the law's own input, until the input repeats exactly.

use super::{ControlStep, Controller, Observation};
use crate::lanes::Real;
use crate::plant::Plant;

/// The most linearisations per step (the last one's input is applied if the input has not
/// repeated by then).
pub const MAX_LINEARISATIONS: usize = 16;

/// One step of `controller` over `model`: its own step for a model affine in the input;
/// for a [linearised](Plant::linearised) one, the law iterated on the model linearised at
/// its input (12.6), `memory` updated once, by the last step.
#[inline(always)]
pub fn step_over<V: Real, C: Controller, M: Plant<V>>(
    controller: &C,
    model: &M,
    memory: &mut C::Memory<V>,
    obs: &Observation<V>,
) -> ControlStep<V> {
    if M::MAY_LINEARISE && model.linearised() {
        return iterated(controller, model, memory, obs);
    }
    controller.step(model, memory, obs)
}

/// [`step_over`] for a linearised model, out of line. Each lane's input is its own
/// sequence's `v_(i+1) = law(v_i)`: a lane at an exact fixed point stays there, so stopping
/// when every lane has stopped changes no lane.
#[inline(never)]
fn iterated<V: Real, C: Controller, M: Plant<V>>(
    controller: &C,
    model: &M,
    memory: &mut C::Memory<V>,
    obs: &Observation<V>,
) -> ControlStep<V> {
    let mut at = V::splat(0.0);
    for _ in 1..MAX_LINEARISATIONS {
        let mut trial = memory.clone();
        let here = Observation {
            linearised_at: Some(at),
            ..*obs
        };
        let u = controller.step(model, &mut trial, &here).u;
        let repeated = (0..V::WIDTH).all(|l| u.lane(l).to_bits() == at.lane(l).to_bits());
        at = u;
        if repeated {
            break;
        }
    }
    let here = Observation {
        linearised_at: Some(at),
        ..*obs
    };
    controller.step(model, memory, &here)
}
