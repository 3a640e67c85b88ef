//! The one place core errors become Python exceptions: every configuration error
//! is a `ValueError` carrying the core message (which names the argument and the
//! allowed range).

use pyo3::exceptions::PyValueError;
use pyo3::PyErr;

use crate::error::Error;

impl From<Error> for PyErr {
    fn from(err: Error) -> PyErr {
        PyValueError::new_err(err.to_string())
    }
}
