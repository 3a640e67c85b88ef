//! The one place errors become Python exceptions: each core [`Error`] becomes the
//! class of `smpc_rs.exceptions` it stands for, with the core message (which names
//! the argument and the allowed range) and the facts as attributes. The classes are
//! defined in Python (`python/smpc_rs/exceptions.py`, pure Python, part of the same
//! package) so that users can import, catch and pickle them; `import_exception!`
//! imports that module when the first error is raised.

use pyo3::exceptions::{PyKeyboardInterrupt, PyMemoryError, PyRecursionError, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::error::{Error, Number};

mod classes {
    pyo3::import_exception!(smpc_rs.exceptions, ParameterError);
    pyo3::import_exception!(smpc_rs.exceptions, ExpressionError);
    pyo3::import_exception!(smpc_rs.exceptions, MismatchError);
    pyo3::import_exception!(smpc_rs.exceptions, ArgumentTypeError);
    pyo3::import_exception!(smpc_rs.exceptions, InternalError);
    pyo3::import_exception!(smpc_rs.exceptions, ConcurrentUseError);
}
use classes::{
    ArgumentTypeError, ConcurrentUseError, ExpressionError, InternalError, MismatchError,
    ParameterError,
};

impl From<Error> for PyErr {
    fn from(err: Error) -> PyErr {
        let message = err.to_string();
        // `ParameterError(message, name, allowed, value)`, as in `exceptions.py`.
        match err {
            Error::OutOfRange { name, allowed, got } => {
                ParameterError::new_err((message, name, allowed, got))
            }
            Error::Invalid { name, allowed, got } => {
                ParameterError::new_err((message, name, allowed, got))
            }
            Error::UnknownName {
                name, allowed, got, ..
            } => ParameterError::new_err((message, name, allowed, got)),
            Error::Length {
                name,
                expected,
                got,
            } => ParameterError::new_err((message, name, expected, got)),
            Error::NonFinite { name, value, .. } => {
                ParameterError::new_err((message, name, "finite numbers", value))
            }
            Error::NotSchur { lam, .. } => ParameterError::new_err((
                message,
                "lam",
                "such that H(z) is Schur (every root strictly inside the unit circle)",
                lam,
            )),
            Error::UnknownParameter {
                plant,
                name,
                allowed,
            } => ParameterError::new_err((
                message,
                name,
                format!("a parameter of {plant} ({allowed})"),
                None::<f64>,
            )),
            Error::UnknownPlant { kind, allowed } => {
                ParameterError::new_err((message, "kind", allowed, kind))
            }
            Error::Expression {
                name,
                text,
                position,
                problem,
            } => ExpressionError::new_err((message, name, text, position, problem)),
            Error::Mismatch(_) => MismatchError::new_err(message),
            Error::InvalidGain { g, .. } => {
                ParameterError::new_err((message, "g", "a finite nonzero number", g))
            }
            Error::NonFiniteInput { u, .. } => {
                ParameterError::new_err((message, "u", "a finite number", u))
            }
            Error::Resource(_) => PyRuntimeError::new_err(message),
            Error::OutOfMemory { .. } => PyMemoryError::new_err(message),
            Error::Interrupted => PyKeyboardInterrupt::new_err(message),
            Error::Internal(_) => InternalError::new_err(message),
        }
    }
}

/// A reported value as Python sees it: an integer argument as an `int` (exact), a real
/// one as a `float`.
impl<'py> IntoPyObject<'py> for Number {
    type Target = PyAny;
    type Output = Bound<'py, PyAny>;
    type Error = PyErr;

    fn into_pyobject(self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(match self {
            Number::Integer(i) => i.into_pyobject(py)?.into_any(),
            Number::Real(v) => v.into_pyobject(py)?.into_any(),
        })
    }
}

/// An argument of the wrong type at the boundary (the core itself is typed):
/// `ArgumentTypeError(message, name, allowed, value)`.
pub(super) fn wrong_type(name: &str, allowed: &str, value: &Bound<'_, PyAny>) -> PyErr {
    wrong_type_got(name, allowed, value, &super::args::type_name(value))
}

/// As [`wrong_type`], with what was given described as `got` (`"a list holding str"`).
pub(super) fn wrong_type_got(
    name: &str,
    allowed: &str,
    value: &Bound<'_, PyAny>,
    got: &str,
) -> PyErr {
    ArgumentTypeError::new_err((
        format!("{name} must be {allowed}, got {got}"),
        name.to_owned(),
        allowed.to_owned(),
        value.clone().unbind(),
    ))
}

/// A number of the right type outside `allowed` at the boundary:
/// `ParameterError(message, name, allowed, value)` with the value as given (an `int`
/// beyond the 64-bit range too).
pub(super) fn out_of_range_value(name: &str, allowed: &str, value: &Bound<'_, PyAny>) -> PyErr {
    ParameterError::new_err((
        format!(
            "{name} must be {allowed}, got {}",
            super::args::shown(value)
        ),
        name.to_owned(),
        allowed.to_owned(),
        value.clone().unbind(),
    ))
}

/// A real array of another shape than `allowed` at the boundary:
/// `ParameterError(message, name, allowed, shape)`, `.value` the shape as a tuple and
/// the message naming it, or the number given where an array is wanted (the Python
/// layer's `_args._wrong_shape`).
pub(super) fn wrong_shape(
    name: &str,
    allowed: &str,
    value: &Bound<'_, PyAny>,
    shape: &[usize],
) -> PyErr {
    let number = shape.is_empty() && value.cast::<numpy::PyUntypedArray>().is_err();
    let got = if number {
        format!("the number {}", super::args::shown(value))
    } else {
        format!("an array of shape {}", super::args::shape(shape))
    };
    let shape = PyTuple::new(value.py(), shape);
    match shape {
        Ok(shape) => ParameterError::new_err((
            format!("{name} must be {allowed}, got {got}"),
            name.to_owned(),
            allowed.to_owned(),
            shape.unbind(),
        )),
        Err(err) => err,
    }
}

/// Results too large to allocate, found before any work: a `MemoryError`, as Python's own
/// (outside the package's classes, see `exceptions.py`).
pub(super) fn out_of_memory(message: String) -> PyErr {
    PyMemoryError::new_err(message)
}

/// Calls nested deeper than allowed: a `RecursionError`, as Python's own.
pub(super) fn too_deep(message: String) -> PyErr {
    PyRecursionError::new_err(message)
}

/// A law called from a second thread while one steps it: `ConcurrentUseError(message)`.
pub(super) fn concurrent_use(message: String) -> PyErr {
    ConcurrentUseError::new_err(message)
}
