//! A model's named intermediate values (docs/theory.md 12.5): each computed once per
//! evaluation, in order, into slots after the values it is written over, where the
//! model's expressions read them (a `let` name read twice is evaluated once).

use std::mem::MaybeUninit;

use super::state_space::{MAX_INTERMEDIATES, MAX_STATES};
use crate::expr::Program;
use crate::lanes::Real;

/// The most slots an evaluation with named values uses: a state of at most
/// [`MAX_STATES`] values, a linearisation point, at most [`MAX_INTERMEDIATES`] values.
pub const MAX_SLOTS: usize = MAX_STATES + 1 + MAX_INTERMEDIATES;

/// Slots of the small buffer: a few states, a point and a few values fit, without a frame
/// of [`MAX_SLOTS`] values (37 kB for a batch of 32 lanes) per evaluation.
const SMALL: usize = 8;

/// `eval(slots)` with `slots` = `base`, then `point` if there is one, then each of
/// `values` (with its hoisted values `hoisted`) computed in order from `xi`, the slots
/// before it and `params`. The slots are a fixed array on the stack (no allocation per
/// evaluation; [`SMALL`] or [`MAX_SLOTS`] of them), out of line, so that the step loops of
/// models without named values do not carry it.
///
/// # Panics
///
/// If the slots would be more than [`MAX_SLOTS`] (the models' constructors refuse that).
#[inline(always)]
pub fn with_values<V: Real, R>(
    (xi, base, point): (&[V], &[V], Option<V>),
    (values, params, hoisted): (&[Program], &[V], &[Vec<V>]),
    eval: impl FnOnce(&[V]) -> R,
) -> R {
    let used = base.len() + usize::from(point.is_some()) + values.len();
    let inputs = ((xi, base, point), (values, params, hoisted));
    if used <= SMALL {
        return in_buffer::<SMALL, V, R>(inputs, eval);
    }
    assert!(
        used <= MAX_SLOTS,
        "{used} slots of named values, at most {MAX_SLOTS}"
    );
    in_buffer::<MAX_SLOTS, V, R>(inputs, eval)
}

/// The slots of [`with_values`] in an array of `N` (at least their number).
#[inline(never)]
#[allow(clippy::type_complexity)]
fn in_buffer<const N: usize, V: Real, R>(
    ((xi, base, point), (values, params, hoisted)): (
        (&[V], &[V], Option<V>),
        (&[Program], &[V], &[Vec<V>]),
    ),
    eval: impl FnOnce(&[V]) -> R,
) -> R {
    let first = base.len() + usize::from(point.is_some());
    let used = first + values.len();
    assert!(used <= N);
    let mut buffer = [MaybeUninit::<V>::uninit(); N];
    for (slot, &v) in buffer.iter_mut().zip(base.iter().chain(point.as_ref())) {
        slot.write(v);
    }
    for (j, (prog, h)) in values.iter().zip(hoisted).enumerate() {
        // SAFETY: slots `..first + j` were written (the base, the point, values 0 .. j).
        let read = unsafe { std::slice::from_raw_parts(buffer.as_ptr().cast::<V>(), first + j) };
        let v = prog.eval_prepared(xi, read, params, h);
        buffer[first + j].write(v);
    }
    // SAFETY: all `used <= N` slots were written.
    eval(unsafe { std::slice::from_raw_parts(buffer.as_ptr().cast::<V>(), used) })
}
