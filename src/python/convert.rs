//! Conversions at the boundary: Python numbers and numpy arrays into core inputs, core
//! buffers into numpy arrays.

use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::error::Error;
use crate::scenario::{Signal, MAX_STEPS, STEPS_ALLOWED};

/// A float64 1-D numpy array, read by the core as a slice. numpy allows arrays that are
/// strided or whose data is not 8-byte aligned (pickle protocol 5 and Dask hand
/// out-of-band buffers over at any offset); those are copied once into a fresh array,
/// so every float64 array numpy holds is accepted, whatever its layout.
pub(super) struct Floats<'py>(PyReadonlyArray1<'py, f64>);

impl<'a, 'py> FromPyObject<'a, 'py> for Floats<'py> {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let array = obj.cast::<PyArray1<f64>>()?;
        let readable = if array.is_aligned() && array.is_contiguous() {
            array.to_owned()
        } else {
            array.cast_array::<f64>(false)?
        };
        Ok(Floats(readable.try_into_readonly()?))
    }
}

impl Floats<'_> {
    /// The values. A fresh numpy array is aligned and contiguous, so a failure is a bug.
    pub(super) fn as_slice(&self) -> Result<&[f64], Error> {
        self.0.as_slice().map_err(|_| {
            Error::Internal("a copied float64 array is not aligned and contiguous".to_owned())
        })
    }

    /// The values, copied.
    pub(super) fn to_vec(&self) -> Vec<f64> {
        self.0.as_array().to_vec()
    }
}

/// A float (constant) or a float64 1-D array (samples by step).
#[derive(FromPyObject)]
pub(super) enum SignalArg<'py> {
    Samples(Floats<'py>),
    Constant(f64),
}

impl SignalArg<'_> {
    pub(super) fn signal(&self) -> Result<Signal<'_>, Error> {
        Ok(match self {
            SignalArg::Samples(a) => Signal::Samples(a.as_slice()?),
            SignalArg::Constant(v) => Signal::Constant(*v),
        })
    }
}

/// The argument `steps` as a run length ([`run_length`]): an integer of any Python or
/// numpy type.
pub(super) fn steps_argument(ob: &Bound<'_, PyAny>) -> PyResult<usize> {
    let steps = super::args::integer_in("steps", ob, STEPS_ALLOWED)?;
    Ok(run_length(steps)?)
}

/// `steps` as a run length: an integer in `[1, MAX_STEPS]` (see [`MAX_STEPS`]).
pub(super) fn run_length(steps: i64) -> Result<usize, Error> {
    usize::try_from(steps)
        .ok()
        .filter(|s| (1..=MAX_STEPS).contains(s))
        .ok_or_else(|| Error::out_of_range("steps", STEPS_ALLOWED, steps))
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
