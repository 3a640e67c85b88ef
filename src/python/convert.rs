//! Conversions at the boundary: Python numbers and numpy arrays into core inputs,
//! core buffers into numpy arrays, and the up-front memory check.

use numpy::ndarray::Array2;
use numpy::PyReadonlyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::scenario::Signal;

/// A float (constant) or a float64 1-D array (samples by step).
#[derive(FromPyObject)]
pub(super) enum SignalArg<'py> {
    Samples(PyReadonlyArray1<'py, f64>),
    Constant(f64),
}

pub(super) fn contiguous<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>) -> PyResult<&'a [f64]> {
    a.as_slice().map_err(|_| {
        PyValueError::new_err(format!("{name} must be a contiguous 1-D float64 array"))
    })
}

impl SignalArg<'_> {
    pub(super) fn signal(&self, name: &str) -> PyResult<Signal<'_>> {
        Ok(match self {
            SignalArg::Samples(a) => Signal::Samples(contiguous(name, a)?),
            SignalArg::Constant(v) => Signal::Constant(*v),
        })
    }
}

/// Checks up front that the result buffers can be allocated, so that an absurd `steps`
/// or `runs` is a `MemoryError` naming them rather than an abort of the interpreter.
/// `per_run` and `per_step` are bytes per run and per recorded step.
pub(super) fn reserve_check(what: &str, count: usize, bytes_each: usize) -> PyResult<()> {
    let too_big = || {
        pyo3::exceptions::PyMemoryError::new_err(format!(
            "{what} = {count} needs about {:.1} GiB for its results, which could not be allocated",
            count as f64 * bytes_each as f64 / (1u64 << 30) as f64
        ))
    };
    let bytes = count.checked_mul(bytes_each).ok_or_else(too_big)?;
    let mut probe: Vec<u8> = Vec::new();
    probe.try_reserve_exact(bytes).map_err(|_| too_big())
}

/// Bytes of one recorded step: `y, u, s, s_bar, y_ref, d` plus `xi` and `eta`.
pub(super) fn bytes_per_step(plant: &crate::plant::BuiltinPlant) -> usize {
    use crate::plant::Plant;
    8 * (6 + Plant::<f64>::r(plant) + Plant::<f64>::eta_dim(plant))
}

pub(super) fn positive_steps(steps: i64) -> PyResult<usize> {
    if steps < 1 {
        return Err(PyValueError::new_err(format!(
            "steps must be an integer >= 1, got {steps}"
        )));
    }
    Ok(steps as usize)
}

/// A row-major buffer as a `(rows, cols)` array (moved, not copied).
pub(super) fn matrix(rows: usize, cols: usize, v: Vec<f64>) -> PyResult<Array2<f64>> {
    let len = v.len();
    Array2::from_shape_vec((rows, cols), v).map_err(|_| {
        pyo3::exceptions::PyRuntimeError::new_err(format!(
            "internal error: a buffer of {len} values cannot have shape ({rows}, {cols}); please report it"
        ))
    })
}
