//! The step API's array arguments: `xi`, `eta`, `x` and the reference as floats, from
//! tuples and lists (without numpy: the common case of a single law is a few floats) or
//! any array numpy makes of them.

use numpy::{
    PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyFloat, PyList, PyString, PyTuple};

use crate::error::Error;
use crate::python::args;
use crate::python::error::{wrong_shape, wrong_type};

/// Appends the floats of a tuple, list or 1-D array-like `ob` to `out` (tuples and lists
/// without going through numpy: the step API's common case is a few floats).
pub(super) fn floats_into(
    name: &str,
    allowed: &str,
    ob: &Bound<'_, PyAny>,
    out: &mut Vec<f64>,
) -> PyResult<()> {
    // Item `i` of `ob`: an `int` beyond the float range is refused as `name[i]`.
    let item = |i: usize, v: Bound<'_, PyAny>| match v.cast::<PyFloat>() {
        Ok(f) => Ok(f.value()),
        Err(_) if args::is_real(&v)? => args::real(&format!("{name}[{i}]"), &v),
        Err(_) => Err(args::not_a_vector(name, allowed, ob)),
    };
    if let Ok(t) = ob.cast::<PyTuple>() {
        for (i, v) in t.iter().enumerate() {
            out.push(item(i, v)?);
        }
    } else if let Ok(l) = ob.cast::<PyList>() {
        for (i, v) in l.iter().enumerate() {
            out.push(item(i, v)?);
        }
    } else if let Some(s) = ob
        .cast::<PyArray1<f64>>()
        .ok()
        .and_then(|a| a.try_readonly().ok())
        .filter(|a| a.as_slice().is_ok())
    {
        // A contiguous float64 vector (a row of a recorded trajectory): read in place.
        out.extend_from_slice(s.as_slice()?);
    } else {
        let a = array(name, allowed, ob)?;
        if a.ndim() != 1 {
            return Err(wrong_shape(name, allowed, ob, a.shape()));
        }
        out.extend(a.as_array().iter());
    }
    Ok(())
}

/// `ob` as a number (`Some`), or `None` for samples: a tuple, a list or an array of at
/// least one dimension is samples without asking whether it is a number (that
/// `isinstance(ob, numbers.Real)` is most of a short step's cost).
pub(super) fn array_or_number(name: &str, ob: &Bound<'_, PyAny>) -> PyResult<Option<f64>> {
    let samples = ob.is_instance_of::<PyTuple>()
        || ob.is_instance_of::<PyList>()
        || ob.cast::<PyUntypedArray>().is_ok_and(|a| a.ndim() > 0);
    if samples {
        Ok(None)
    } else {
        args::scalar(name, ob)
    }
}

/// What a law's `reference` must be, for messages.
pub(super) const PREVIEW: &str = "a float or an array of real numbers (the preview)";

/// `ob` as an aligned float64 array: a numpy array (or anything `numpy.asarray` makes one
/// of) of a real numeric dtype, any layout or byte order (copied when not aligned or not
/// float64); an `ArgumentTypeError` naming `name` for strings, bools, complex numbers
/// and other objects.
fn array<'py>(
    name: &str,
    allowed: &str,
    ob: &Bound<'py, PyAny>,
) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    // The common case, an aligned float64 array of this machine's byte order, as it is.
    if let Some(a) = ob
        .cast::<PyArrayDyn<f64>>()
        .ok()
        .filter(|a| a.is_aligned())
        .and_then(|a| a.try_readonly().ok())
    {
        return Ok(a);
    }
    let py = ob.py();
    let numpy = py.import(intern!(py, "numpy"))?;
    let arr = match ob.cast::<PyUntypedArray>() {
        Ok(_) => ob.clone(),
        Err(_) if ob.is_instance_of::<PyString>() || ob.is_instance_of::<PyBytes>() => {
            return Err(wrong_type(name, allowed, ob))
        }
        Err(_) => numpy
            .call_method1(intern!(py, "asarray"), (ob,))
            .map_err(|_| args::not_reals(name, allowed, ob))?,
    };
    let a = arr.cast::<PyUntypedArray>()?;
    if !args::holds_reals(a)? {
        return Err(args::not_reals(name, allowed, ob));
    }
    let kwargs = PyDict::new(py);
    kwargs.set_item(intern!(py, "dtype"), intern!(py, "float64"))?;
    kwargs.set_item(intern!(py, "requirements"), intern!(py, "A"))?;
    let converted = numpy
        .call_method(intern!(py, "require"), (&arr,), Some(&kwargs))
        .map_err(|_| args::beyond_floats(name, a))?;
    Ok(converted.cast_into::<PyArrayDyn<f64>>()?.readonly())
}

/// `ob` as a row-major `(lanes, cols)` matrix appended to `out`.
pub(super) fn matrix_into(
    name: &str,
    ob: &Bound<'_, PyAny>,
    lanes: usize,
    cols: usize,
    out: &mut Vec<f64>,
) -> PyResult<()> {
    let a = array(name, "an array of real numbers", ob)?;
    if a.shape() != [lanes, cols] {
        let allowed = format!("an array of shape ({lanes}, {cols}) (lanes, components)");
        return Err(wrong_shape(name, &allowed, ob, a.shape()));
    }
    copy_rows(name, &a, out)
}

/// `a`'s values appended to `out` in row-major order, whatever the layout (numpy's
/// `as_slice` would also accept an F-ordered buffer).
fn copy_rows(name: &str, a: &PyReadonlyArrayDyn<'_, f64>, out: &mut Vec<f64>) -> PyResult<()> {
    out.try_reserve_exact(a.len())
        .map_err(|_| Error::OutOfMemory {
            what: format!("a copy of {name} (shape {})", args::shape(a.shape())),
            bytes: 8 * a.len() as u128,
        })?;
    let view = a.as_array();
    match view.as_slice() {
        Some(s) => out.extend_from_slice(s),
        None => out.extend(view.iter()),
    }
    Ok(())
}

/// A batch's `reference` array (not a number) appended to `out` row-major, and its shape
/// into `shape`, for [`Preview::of_batch`](crate::step_api::Preview::of_batch) to read.
pub(super) fn batch_reference_into(
    ob: &Bound<'_, PyAny>,
    out: &mut Vec<f64>,
    shape: &mut Vec<usize>,
) -> PyResult<()> {
    let a = array("reference", PREVIEW, ob)?;
    shape.clear();
    shape.extend_from_slice(a.shape());
    copy_rows("reference", &a, out)
}

/// A batch's measurements into `out`, row-major `(lanes, m)`: an array of shape
/// `(lanes, m)`, or `(lanes,)` when only the output is measured (`m = 1`).
pub(super) fn measurements_into(
    ob: &Bound<'_, PyAny>,
    lanes: usize,
    m: usize,
    out: &mut Vec<f64>,
) -> PyResult<()> {
    let a = array("y", "an array of real numbers", ob)?;
    let fits = a.shape() == [lanes, m] || (m == 1 && a.shape() == [lanes]);
    if !fits {
        let one = if m == 1 {
            format!(" or ({lanes},)")
        } else {
            String::new()
        };
        let allowed = format!(
            "an array of shape ({lanes}, {m}){one} (lanes, measured values: the output, then \
             the measured states)"
        );
        return Err(wrong_shape("y", &allowed, ob, a.shape()));
    }
    copy_rows("y", &a, out)
}
