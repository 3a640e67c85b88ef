//! Conversions at the boundary: Python numbers and numpy arrays into core inputs, core
//! buffers into numpy arrays.

use numpy::ndarray::Array2;
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;

use crate::error::Error;
use crate::scenario::{Signal, MAX_STEPS, STEPS_ALLOWED};

/// A float (constant) or a float64 1-D array (samples by step).
#[derive(FromPyObject)]
pub(super) enum SignalArg<'py> {
    Samples(PyReadonlyArray1<'py, f64>),
    Constant(f64),
}

pub(super) fn contiguous<'a>(
    name: &str,
    a: &'a PyReadonlyArray1<'_, f64>,
) -> Result<&'a [f64], Error> {
    a.as_slice().map_err(|_| Error::Invalid {
        name: name.to_owned(),
        allowed: "a contiguous 1-D float64 array".to_owned(),
        got: "a strided view".to_owned(),
    })
}

impl SignalArg<'_> {
    pub(super) fn signal(&self, name: &str) -> Result<Signal<'_>, Error> {
        Ok(match self {
            SignalArg::Samples(a) => Signal::Samples(contiguous(name, a)?),
            SignalArg::Constant(v) => Signal::Constant(*v),
        })
    }
}

/// `steps` as a run length: an integer in `[1, MAX_STEPS]` (see [`MAX_STEPS`]).
pub(super) fn run_length(steps: i64) -> Result<usize, Error> {
    usize::try_from(steps)
        .ok()
        .filter(|s| (1..=MAX_STEPS).contains(s))
        .ok_or_else(|| Error::out_of_range("steps", STEPS_ALLOWED, steps as f64))
}

/// A row-major buffer as a `(rows, cols)` array (moved, not copied). The engine sizes
/// its buffers, so a mismatch is a bug (`InternalError`).
pub(super) fn matrix(rows: usize, cols: usize, v: Vec<f64>) -> Result<Array2<f64>, Error> {
    let len = v.len();
    Array2::from_shape_vec((rows, cols), v).map_err(|_| {
        Error::Internal(format!(
            "a buffer of {len} values cannot have shape ({rows}, {cols})"
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_buffer_of_the_wrong_size_is_an_internal_error() {
        let fits = matrix(2, 3, (0..6).map(f64::from).collect());
        assert!(matches!(fits, Ok(m) if m.nrows() == 2 && m[(1, 0)] == 3.0));
        let Err(err) = matrix(2, 3, vec![0.0; 5]) else {
            panic!("5 values were accepted as a 2 x 3 matrix")
        };
        assert!(matches!(err, Error::Internal(_)));
        assert_eq!(
            err.to_string(),
            "internal error: a buffer of 5 values cannot have shape (2, 3); this is a bug in smpc_rs, please report it"
        );
    }
}
