//! `PythonPlant`: a plant whose `f`, `g`, `p` are Python callables. Each call takes
//! the GIL, so these plants run on one thread and are slow; they are for prototyping.
//!
//! Every call into the plant (`simulate`, `monte_carlo`, `drift_gain`, ...) evaluates
//! through its own [`PyCallbacks`]: the first exception a callable raises is kept there
//! (with its traceback) and re-raised by that call, whose callables are not called again
//! and return NaN. Other calls, on this plant or its `with_params` copies, are not touched.
//!
//! A callable may itself run `simulate` or `monte_carlo` on a `PythonPlant`, and each
//! such call runs on new threads, where Python's own recursion limit starts afresh; so
//! each call carries how many callables enclose it, and one nested more than
//! [`MAX_CALLBACK_NESTING`] deep raises `RecursionError` instead of starting more threads.

use std::cell::Cell;
use std::sync::{Arc, Mutex};

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::error::{too_deep, wrong_type};
use crate::error::Error;
use crate::plant::PlantCallbacks;

/// The deepest nesting of `PythonPlant` calls inside `PythonPlant` callables.
pub const MAX_CALLBACK_NESTING: usize = 32;

thread_local! {
    /// While a callable runs on this thread: the nesting level a call started from it has.
    static ENCLOSING: Cell<usize> = const { Cell::new(0) };
}

/// The Python side of a `PythonPlant`, shared by its copies and by every call.
#[derive(Debug)]
pub struct PyCallables {
    pub r: usize,
    pub eta_dim: usize,
    pub names: Vec<String>,
    pub f: Py<PyAny>,
    pub g: Py<PyAny>,
    pub p: Option<Py<PyAny>>,
    /// A callable of the parameters, or a constant.
    pub dgain: Result<Py<PyAny>, f64>,
}

/// The callables as one call evaluates them.
#[derive(Debug)]
pub struct PyCallbacks {
    callables: Arc<PyCallables>,
    /// The first exception a callable raised during this call.
    error: Mutex<Option<PyErr>>,
    /// How many callables enclose this call (0: called from plain Python).
    level: usize,
}

impl PyCallbacks {
    /// Evaluators for one call started on this thread: no exception yet, nested one
    /// level below the callable running here, if any.
    pub fn for_call(callables: Arc<PyCallables>) -> Self {
        PyCallbacks {
            callables,
            error: Mutex::new(None),
            level: ENCLOSING.with(Cell::get),
        }
    }

    pub fn callables(&self) -> &Arc<PyCallables> {
        &self.callables
    }

    /// The exception a callable raised during this call, if any (once).
    pub fn take_error(&self) -> Option<PyErr> {
        self.error.lock().ok().and_then(|mut e| e.take())
    }

    /// Whether a callable raised during this call (which will raise it).
    pub fn failed(&self) -> bool {
        self.error.lock().map(|e| e.is_some()).unwrap_or(true)
    }

    fn keep(&self, err: PyErr) {
        if let Ok(mut slot) = self.error.lock() {
            slot.get_or_insert(err);
        }
    }

    /// Runs `body` with the GIL, marked as a callable of this call's level; `None` if
    /// this call has already failed or `body` fails (its exception is kept).
    fn invoke<T>(&self, body: impl FnOnce(Python<'_>) -> PyResult<T>) -> Option<T> {
        if self.failed() {
            return None;
        }
        if self.level > MAX_CALLBACK_NESTING {
            self.keep(too_deep(format!(
                "PythonPlant calls nest more than {MAX_CALLBACK_NESTING} deep: a callable \
                 (f, g, p or dgain) runs simulate or monte_carlo on a PythonPlant whose \
                 callables do the same"
            )));
            return None;
        }
        let outer = ENCLOSING.with(|e| e.replace(self.level + 1));
        let result = Python::attach(body);
        ENCLOSING.with(|e| e.set(outer));
        result.map_err(|err| self.keep(err)).ok()
    }

    fn params<'py>(&self, py: Python<'py>, params: &[f64]) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, v) in self.callables.names.iter().zip(params) {
            d.set_item(name, v)?;
        }
        Ok(d)
    }

    /// Calls `func(x, eta, params)` and converts with `convert`; `None` on failure.
    fn call<T>(
        &self,
        func: &Py<PyAny>,
        xi: &[f64],
        eta: &[f64],
        params: &[f64],
        convert: impl FnOnce(&Bound<'_, PyAny>) -> PyResult<T>,
    ) -> Option<T> {
        self.invoke(|py| {
            let args = (
                PyList::new(py, xi)?,
                PyList::new(py, eta)?,
                self.params(py, params)?,
            );
            let out = func.call1(py, args)?;
            convert(out.bind(py))
        })
    }
}

/// A callable's result as a float (a real number or a 0-d array of one, never a `bool`
/// or a string: the rules of [`super::args`]), or an `ArgumentTypeError` naming the callable.
fn real(name: &str, v: &Bound<'_, PyAny>) -> PyResult<f64> {
    let name = format!("the result of PythonPlant.{name}");
    super::args::scalar(&name, v)?.ok_or_else(|| wrong_type(&name, "a real number (float)", v))
}

impl PlantCallbacks for PyCallbacks {
    fn r(&self) -> usize {
        self.callables.r
    }
    fn eta_dim(&self) -> usize {
        self.callables.eta_dim
    }
    fn param_names(&self) -> &[String] {
        &self.callables.names
    }
    fn f(&self, xi: &[f64], eta: &[f64], params: &[f64]) -> f64 {
        self.call(&self.callables.f, xi, eta, params, |v| real("f", v))
            .unwrap_or(f64::NAN)
    }
    fn g(&self, xi: &[f64], eta: &[f64], params: &[f64]) -> f64 {
        self.call(&self.callables.g, xi, eta, params, |v| real("g", v))
            .unwrap_or(f64::NAN)
    }
    fn p(&self, xi: &[f64], eta: &[f64], params: &[f64], out: &mut [f64]) {
        let m = out.len();
        let Some(p) = &self.callables.p else {
            out.fill(0.0);
            return;
        };
        let values = self.call(p, xi, eta, params, |v| {
            let values = super::args::reals("the result of PythonPlant.p", v)?;
            if values.len() == m {
                Ok(values)
            } else {
                Err(Error::Length {
                    name: "the result of PythonPlant.p".to_owned(),
                    expected: format!("the plant has eta_dim = {m}"),
                    got: values.len(),
                }
                .into())
            }
        });
        match values {
            Some(values) => out.copy_from_slice(&values),
            None => out.fill(f64::NAN),
        }
    }
    fn dgain(&self, params: &[f64]) -> f64 {
        match &self.callables.dgain {
            Err(constant) => *constant,
            Ok(func) => self
                .invoke(|py| {
                    real(
                        "dgain",
                        func.call1(py, (self.params(py, params)?,))?.bind(py),
                    )
                })
                .unwrap_or(f64::NAN),
        }
    }
}
