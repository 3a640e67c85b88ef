//! A law bound to a state-space model ([`Plant::advances_itself`]) is stepped with the
//! model's own state `x`: its normal-form coordinates `xi(x)` are computed here, in the
//! core, and the law steps with `xi` and `eta = x`, as the engine's loop does.

use crate::error::{Error, Result};
use crate::plant::{BuiltinPlant, Plant};

/// `xi(x)` of every lane's state (`x` row-major `(lanes, n)`), written into `xi` (row-major
/// `(lanes, r)`, resized): what a law bound to the state-space `model` steps with. A
/// `Length` error naming `x` if `x` is not `lanes` states of the model's size.
pub fn state_coordinates(
    model: &BuiltinPlant,
    x: &[f64],
    lanes: usize,
    xi: &mut Vec<f64>,
) -> Result<()> {
    let (n, r) = (Plant::<f64>::eta_dim(model), Plant::<f64>::r(model));
    if !model.advances_itself() {
        return Err(Error::Mismatch(format!(
            "{} is in normal form: its law steps with xi and eta, not a state x",
            model.kind()
        )));
    }
    if x.len() != lanes * n {
        return Err(Error::Length {
            name: "x".to_owned(),
            expected: format!("the law has {lanes} lane(s) of {n} states (the model's state)"),
            got: x.len(),
        });
    }
    crate::error::all_finite("x", x)?;
    xi.clear();
    xi.try_reserve_exact(lanes * r)
        .map_err(|_| Error::OutOfMemory {
            what: format!("the coordinates xi(x) of {lanes} lane(s)"),
            bytes: 8 * (lanes * r) as u128,
        })?;
    xi.resize(lanes * r, 0.0);
    for (state, coords) in x.chunks_exact(n).zip(xi.chunks_exact_mut(r)) {
        model.coordinates(state, coords);
    }
    Ok(())
}
