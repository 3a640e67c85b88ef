//! The argument checks of the Rust side of the boundary, with the rules of the Python
//! side (`python/smpc_rs/_args.py`): a real number is a Python or numpy float or
//! integer (or any `numbers.Real`), never a `bool`, a string or a complex number; an
//! array of them is a sequence or a numpy array of any real numeric dtype, layout or
//! byte order, never one of bools, complex numbers, strings or other objects. A wrong
//! type is an `ArgumentTypeError` naming the argument; a number outside what the core
//! can hold (an `int` beyond the float or the 64-bit range) a `ParameterError`.
//!
//! [`Arg`] gives each parameter type of the controller registry its check, so that the
//! generated constructors (`control.rs`) convert every parameter by these rules.

use numpy::{PyArrayDescrMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyBytes, PyFloat, PyInt, PyString, PyType};

use super::error::{out_of_range_value, wrong_type, wrong_type_got};
use crate::error::Error;

/// What a real-number array argument must be, for messages.
pub(super) const REALS: &str = "a 1-D sequence of floats";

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
    ob.extract::<f64>().map_err(|_| {
        Error::Invalid {
            name: name.to_owned(),
            allowed: "a real number within the float range (magnitude below 1.8e308)".to_owned(),
            got: shown(ob),
        }
        .into()
    })
}

/// `ob` as an `i64` if it is an integer (see [`is_integer`]) that fits.
pub(super) fn integer(name: &str, ob: &Bound<'_, PyAny>) -> PyResult<i64> {
    if !is_integer(ob)? {
        return Err(wrong_type(name, "an integer", ob));
    }
    ob.extract::<i64>().map_err(|_| {
        Error::Invalid {
            name: name.to_owned(),
            allowed: "an integer in [-2**63, 2**63)".to_owned(),
            got: shown(ob),
        }
        .into()
    })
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
pub(super) fn real_dtype(a: &Bound<'_, PyUntypedArray>) -> bool {
    matches!(a.dtype().kind(), b'f' | b'i' | b'u')
}

/// The error for a sequence or array `ob` that does not hold real numbers: names the
/// array's dtype, or the first item that is not a real number.
pub(super) fn not_reals(name: &str, allowed: &str, ob: &Bound<'_, PyAny>) -> PyErr {
    let first_bad = |items: &Bound<'_, PyAny>| {
        items.try_iter().ok().and_then(|items| {
            items
                .flatten()
                .find(|item| !is_real(item).unwrap_or(false))
                .map(|item| type_name(&item))
        })
    };
    let got = match ob.cast::<PyUntypedArray>() {
        Ok(a) if a.dtype().kind() == b'O' => {
            let flat = ob.call_method0(intern!(ob.py(), "ravel")).ok();
            match flat.as_ref().and_then(first_bad) {
                Some(bad) => format!("an array of dtype object holding {bad}"),
                None => "an array of dtype object".to_owned(),
            }
        }
        Ok(a) => format!("an array of dtype {}", a.dtype()),
        Err(_) => match first_bad(ob) {
            Some(bad) => format!("a {} holding {bad}", type_name(ob)),
            None => type_name(ob),
        },
    };
    wrong_type_got(name, allowed, ob, &got)
}

pub(super) fn type_name(ob: &Bound<'_, PyAny>) -> String {
    ob.get_type()
        .name()
        .map_or_else(|_| "an object".to_owned(), |n| n.to_string())
}

/// `ob` as a vector of `f64`: a 1-D sequence or numpy array of real numbers.
pub(super) fn reals(name: &str, ob: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    if ob.is_instance_of::<PyString>() || ob.is_instance_of::<PyBytes>() {
        return Err(wrong_type(name, REALS, ob));
    }
    let items = match ob.cast::<PyUntypedArray>() {
        Ok(a) => {
            if a.ndim() != 1 {
                return Err(Error::Invalid {
                    name: name.to_owned(),
                    allowed: REALS.to_owned(),
                    got: format!("an array of shape {}", shape(a.shape())),
                }
                .into());
            }
            if !(real_dtype(a) || a.dtype().kind() == b'O') {
                return Err(not_reals(name, REALS, ob));
            }
            // Python numbers, whatever the array's dtype, layout or byte order.
            ob.call_method0(intern!(ob.py(), "tolist"))?
        }
        Err(_) => ob.clone(),
    };
    let iter = items.try_iter().map_err(|_| wrong_type(name, REALS, ob))?;
    let mut out = Vec::new();
    for item in iter {
        let item = item?;
        if let Ok(f) = item.cast::<PyFloat>() {
            out.push(f.value());
        } else if is_real(&item)? {
            out.push(real(&format!("{name}[{}]", out.len()), &item)?);
        } else {
            return Err(not_reals(name, REALS, ob));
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
