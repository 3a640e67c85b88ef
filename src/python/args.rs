//! The argument checks of the Rust side of the boundary, with the rules of the Python
//! side (`python/smpc_rs/_args.py`): a real number is a Python or numpy float or
//! integer (or any `numbers.Real`), never a `bool`, a string or a complex number; an
//! array of them is a sequence or a numpy array of any real numeric dtype, layout or
//! byte order, never one of bools, complex numbers, strings or other objects; a value
//! is read as numpy reads it (`numpy.asarray`), so that real numbers of another shape
//! than wanted (a nested list, a number for a vector) are the same error in both layers.
//! A wrong type is an `ArgumentTypeError` naming the argument; a number outside what the
//! core can hold (an `int` beyond the float or the 64-bit range) or of the wrong shape a
//! `ParameterError`, its `value` the number as given (the shape, for a shape).
//!
//! [`Arg`] gives each parameter type of the controller registry its check, so that the
//! generated constructors (`control.rs`) convert every parameter by these rules.

use numpy::{PyArrayDescrMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyBytes, PyFloat, PyInt, PyList, PyString, PyTuple, PyType};

use super::error::{out_of_range_value, wrong_shape, wrong_type, wrong_type_got};

/// What a real-number array argument must be, for messages.
pub(super) const REALS: &str = "a 1-D sequence of floats";

/// What a real number beyond the float range (an `int`) is refused as.
const FLOAT_RANGE: &str = "a real number within the float range (magnitude below 1.8e308)";

/// `numbers.Real` and `numbers.Integral` (numpy registers its float and integer scalar
/// types with them, not `numpy.bool_`).
static REAL: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static INTEGRAL: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// `ob` is a 0-d numpy array of one of the dtype `kinds` (numpy treats it as a number).
fn zero_dim(ob: &Bound<'_, PyAny>, kinds: &[u8]) -> bool {
    ob.cast::<PyUntypedArray>()
        .is_ok_and(|a| a.ndim() == 0 && kinds.contains(&a.dtype().kind()))
}

/// `ob` is a real number: an `int` or `float` (not a `bool`), a numpy float or integer
/// scalar, another `numbers.Real`, or a 0-d array of one.
pub(super) fn is_real(ob: &Bound<'_, PyAny>) -> PyResult<bool> {
    if ob.is_instance_of::<PyFloat>() {
        return Ok(true);
    }
    if ob.is_instance_of::<PyBool>() {
        return Ok(false);
    }
    if ob.is_instance_of::<PyInt>() {
        return Ok(true);
    }
    Ok(ob.is_instance(REAL.import(ob.py(), "numbers", "Real")?)? || zero_dim(ob, b"fiu"))
}

/// `ob` is an integer: an `int` (not a `bool`), a numpy integer scalar, another
/// `numbers.Integral`, or a 0-d array of one.
pub(super) fn is_integer(ob: &Bound<'_, PyAny>) -> PyResult<bool> {
    if ob.is_instance_of::<PyBool>() {
        return Ok(false);
    }
    if ob.is_instance_of::<PyInt>() {
        return Ok(true);
    }
    Ok(ob.is_instance(INTEGRAL.import(ob.py(), "numbers", "Integral")?)? || zero_dim(ob, b"iu"))
}

/// `repr(ob)`, shortened to at most about 60 characters (a 400-digit `int` in a message
/// helps nobody).
pub(super) fn shown(ob: &Bound<'_, PyAny>) -> String {
    let text = ob.repr().map_or_else(|_| "?".to_owned(), |r| r.to_string());
    let chars: Vec<char> = text.chars().collect();
    if chars.len() <= 60 {
        return text;
    }
    let head: String = chars[..24].iter().collect();
    let tail: String = chars[chars.len() - 12..].iter().collect();
    format!("{head}...{tail} ({} characters)", chars.len())
}

/// `ob` as an `f64` if it is a real number (see [`is_real`]).
pub(super) fn real(name: &str, ob: &Bound<'_, PyAny>) -> PyResult<f64> {
    if let Ok(f) = ob.cast::<PyFloat>() {
        return Ok(f.value());
    }
    if !is_real(ob)? {
        return Err(wrong_type(name, "a real number", ob));
    }
    // Only an `int` beyond the float range fails here (Python's own `float()` would
    // raise `OverflowError`).
    ob.extract::<f64>()
        .map_err(|_| out_of_range_value(name, FLOAT_RANGE, ob))
}

/// `ob` as an `i64` if it is an integer (see [`is_integer`]) that fits.
pub(super) fn integer(name: &str, ob: &Bound<'_, PyAny>) -> PyResult<i64> {
    integer_in(name, ob, "an integer in [-2**63, 2**63)")
}

/// `ob` as an `i64` if it is an integer (see [`is_integer`]) that fits; an `int` beyond the
/// 64-bit range is refused as outside `allowed`, the range the caller then checks.
pub(super) fn integer_in(name: &str, ob: &Bound<'_, PyAny>, allowed: &str) -> PyResult<i64> {
    if !is_integer(ob)? {
        return Err(wrong_type(name, "an integer", ob));
    }
    ob.extract::<i64>()
        .map_err(|_| out_of_range_value(name, allowed, ob))
}

/// `ob` as a `u64` (a seed, a run index): an integer in `[0, 2**64)`.
pub(super) fn unsigned(name: &str, ob: &Bound<'_, PyAny>) -> PyResult<u64> {
    const ALLOWED: &str = "an integer in [0, 2**64)";
    if !is_integer(ob)? {
        return Err(wrong_type(name, "an integer", ob));
    }
    ob.extract::<u64>()
        .map_err(|_| out_of_range_value(name, ALLOWED, ob))
}

/// A real number given as one (see [`is_real`]); `None` for anything else (an array to
/// read as samples, or a wrong type for the caller to report).
pub(super) fn scalar(name: &str, ob: &Bound<'_, PyAny>) -> PyResult<Option<f64>> {
    if let Ok(f) = ob.cast::<PyFloat>() {
        return Ok(Some(f.value()));
    }
    if is_real(ob)? {
        return real(name, ob).map(Some);
    }
    Ok(None)
}

/// A numpy array of a real numeric dtype (floats, signed or unsigned integers).
fn real_dtype(a: &Bound<'_, PyUntypedArray>) -> bool {
    matches!(a.dtype().kind(), b'f' | b'i' | b'u')
}

/// numpy's reading of `ob` (`numpy.asarray(ob)`, with `dtype` if given); `None` when numpy
/// makes no array of it (a ragged nesting).
fn numpy_array<'py>(
    ob: &Bound<'py, PyAny>,
    dtype: Option<&str>,
) -> Option<Bound<'py, PyUntypedArray>> {
    let py = ob.py();
    let asarray = py
        .import(intern!(py, "numpy"))
        .and_then(|np| np.getattr(intern!(py, "asarray")))
        .ok()?;
    let arr = match dtype {
        Some(dtype) => asarray.call1((ob, dtype)),
        None => asarray.call1((ob,)),
    };
    arr.ok()?.cast_into::<PyUntypedArray>().ok()
}

/// `a`'s items, flattened, as Python objects.
fn flat_items<'py>(a: &Bound<'py, PyUntypedArray>) -> PyResult<Bound<'py, PyAny>> {
    a.call_method0(intern!(a.py(), "ravel"))?
        .call_method0(intern!(a.py(), "tolist"))
}

/// `a` holds real numbers: it has a real numeric dtype, or is an object array whose
/// items all are real numbers (see [`is_real`]).
pub(super) fn holds_reals(a: &Bound<'_, PyUntypedArray>) -> PyResult<bool> {
    if real_dtype(a) {
        return Ok(true);
    }
    if a.dtype().kind() != b'O' {
        return Ok(false);
    }
    for item in flat_items(a)?.try_iter()? {
        if !is_real(&item?)? {
            return Ok(false);
        }
    }
    Ok(true)
}

/// The error for an array of real numbers that numpy makes no floats of (an object
/// array holding an `int` beyond the float range): in a 1-D array, that item, named
/// `name[i]` and held as given (as [`reals`] and `_args._float64` report it).
pub(super) fn beyond_floats(name: &str, a: &Bound<'_, PyUntypedArray>) -> PyErr {
    if a.ndim() == 1 {
        if let Ok(items) = flat_items(a).and_then(|items| items.try_iter()) {
            for (i, item) in items.enumerate() {
                if let Err(err) = item.and_then(|item| real(&format!("{name}[{i}]"), &item)) {
                    return err;
                }
            }
        }
    }
    const FLOATS: &str = "real numbers within the float range (magnitude below 1.8e308)";
    out_of_range_value(name, FLOATS, a)
}

/// The error for a sequence or array `ob` that does not hold real numbers: names the
/// array's dtype, or the first item that is not a real number, found as numpy reads `ob`
/// (as an array of objects, nested lists flattened), as `_args._not_reals` does.
pub(super) fn not_reals(name: &str, allowed: &str, ob: &Bound<'_, PyAny>) -> PyErr {
    let bad = numpy_array(ob, Some("object"))
        .and_then(|a| flat_items(&a).ok())
        .and_then(|items| {
            let mut items = items.try_iter().ok()?;
            items.find_map(|item| item.ok().filter(|v| !is_real(v).unwrap_or(false)))
        });
    // A 0-d array of objects holds `ob` itself (a dict, a generator): nothing to name.
    let holding = match bad {
        Some(bad) if !bad.is(ob) => format!(" holding {}", type_name(&bad)),
        _ => String::new(),
    };
    let got = match ob.cast::<PyUntypedArray>() {
        Ok(a) if a.dtype().kind() == b'O' => format!("an array of dtype object{holding}"),
        Ok(a) => format!("an array of dtype {}", a.dtype()),
        Err(_) if holding.is_empty() => type_name(ob),
        Err(_) => format!("a {}{holding}", type_name(ob)),
    };
    wrong_type_got(name, allowed, ob, &got)
}

/// The error for `ob`, given for a 1-D array of real numbers and not one, by numpy's
/// reading of it (the rule of `_args.vector`): real numbers in another shape (a nested
/// list, a number) are a `ParameterError` naming the shape; anything else (a ragged
/// nesting, strings, bools) an `ArgumentTypeError` ([`not_reals`]).
pub(super) fn not_a_vector(name: &str, allowed: &str, ob: &Bound<'_, PyAny>) -> PyErr {
    match numpy_array(ob, None) {
        Some(a) if a.ndim() != 1 && holds_reals(&a).unwrap_or(false) => {
            wrong_shape(name, allowed, ob, a.shape())
        }
        _ => not_reals(name, allowed, ob),
    }
}

pub(super) fn type_name(ob: &Bound<'_, PyAny>) -> String {
    ob.get_type()
        .name()
        .map_or_else(|_| "an object".to_owned(), |n| n.to_string())
}

/// `ob` as a vector of `f64`: a 1-D sequence or numpy array of real numbers. A list or
/// tuple is read item by item (the common case, without numpy); anything else as numpy
/// reads it (`numpy.asarray`), so that a value is accepted or refused, and refused with
/// the same error, as by `_args.vector`.
pub(super) fn reals(name: &str, ob: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    if ob.is_instance_of::<PyString>() || ob.is_instance_of::<PyBytes>() {
        return Err(wrong_type(name, REALS, ob));
    }
    let items = if ob.is_instance_of::<PyList>() || ob.is_instance_of::<PyTuple>() {
        ob.clone()
    } else {
        let a = match ob.cast::<PyUntypedArray>() {
            Ok(a) => a.clone(),
            Err(_) => numpy_array(ob, None).ok_or_else(|| not_reals(name, REALS, ob))?,
        };
        if !holds_reals(&a)? {
            return Err(not_reals(name, REALS, ob));
        }
        if a.ndim() != 1 {
            return Err(wrong_shape(name, REALS, ob, a.shape()));
        }
        // Python numbers, whatever the array's dtype, layout or byte order.
        a.call_method0(intern!(ob.py(), "tolist"))?
    };
    let mut out = Vec::new();
    for item in items.try_iter()? {
        let item = item?;
        if let Ok(f) = item.cast::<PyFloat>() {
            out.push(f.value());
        } else if is_real(&item)? {
            out.push(real(&format!("{name}[{}]", out.len()), &item)?);
        } else {
            return Err(not_a_vector(name, REALS, ob));
        }
    }
    Ok(out)
}

/// A shape as numpy writes it: `(2, 3)`, `(4,)`, `()`.
pub(super) use crate::error::shape_text as shape;

/// A parameter type of the controller registry, converted by the rules above.
pub(super) trait Arg: Sized {
    /// `ob` as this type; the error names `name`.
    fn from_arg(name: &str, ob: &Bound<'_, PyAny>) -> PyResult<Self>;
}

impl Arg for f64 {
    fn from_arg(name: &str, ob: &Bound<'_, PyAny>) -> PyResult<Self> {
        real(name, ob)
    }
}

impl Arg for Option<f64> {
    fn from_arg(name: &str, ob: &Bound<'_, PyAny>) -> PyResult<Self> {
        if ob.is_none() {
            return Ok(None);
        }
        if !is_real(ob)? {
            return Err(wrong_type(name, "a real number or None", ob));
        }
        real(name, ob).map(Some)
    }
}

impl Arg for Vec<f64> {
    fn from_arg(name: &str, ob: &Bound<'_, PyAny>) -> PyResult<Self> {
        reals(name, ob)
    }
}

impl Arg for i64 {
    fn from_arg(name: &str, ob: &Bound<'_, PyAny>) -> PyResult<Self> {
        integer(name, ob)
    }
}

/// The `names` closest to a misspelt `given` (at most three, the closest first, case
/// ignored; [`crate::suggest`]): the rule of every "did you mean" the package writes,
/// the Python layer's (`_args.did_you_mean`) included.
#[pyfunction]
pub(super) fn closest_names(given: &str, names: Vec<String>) -> Vec<String> {
    crate::suggest::closest(given, &names)
        .into_iter()
        .map(str::to_owned)
        .collect()
}
