//! `PythonPlant`: a plant whose `f`, `g`, `p` are Python callables. Each call takes
//! the GIL, so these plants run on one thread and are slow; they are for prototyping.
//! The first exception a callable raises is kept (with its traceback) and re-raised
//! after the run; from then on the callables are not called again and return NaN.

use std::sync::{Arc, Mutex};

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::plant::PlantCallbacks;

/// The first error a callable raised during a run.
pub type ErrorSlot = Arc<Mutex<Option<PyErr>>>;

#[derive(Debug)]
pub struct PyCallbacks {
    pub r: usize,
    pub eta_dim: usize,
    pub names: Vec<String>,
    pub f: Py<PyAny>,
    pub g: Py<PyAny>,
    pub p: Option<Py<PyAny>>,
    /// A callable of the parameters, or a constant.
    pub dgain: Result<Py<PyAny>, f64>,
    pub error: ErrorSlot,
}

impl PyCallbacks {
    fn failed(&self) -> bool {
        self.error.lock().map(|e| e.is_some()).unwrap_or(true)
    }

    fn keep(&self, err: PyErr) {
        if let Ok(mut slot) = self.error.lock() {
            slot.get_or_insert(err);
        }
    }

    fn params<'py>(&self, py: Python<'py>, params: &[f64]) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, v) in self.names.iter().zip(params) {
            d.set_item(name, v)?;
        }
        Ok(d)
    }

    /// Calls `func(x, eta, params)` and converts with `convert`; NaN-like `fallback` on failure.
    fn call<T>(
        &self,
        func: &Py<PyAny>,
        xi: &[f64],
        eta: &[f64],
        params: &[f64],
        fallback: T,
        convert: impl FnOnce(&Bound<'_, PyAny>) -> PyResult<T>,
    ) -> T {
        if self.failed() {
            return fallback;
        }
        let result = Python::attach(|py| -> PyResult<T> {
            let args = (
                PyList::new(py, xi)?,
                PyList::new(py, eta)?,
                self.params(py, params)?,
            );
            let out = func.call1(py, args)?;
            convert(out.bind(py))
        });
        result.unwrap_or_else(|err| {
            self.keep(err);
            fallback
        })
    }
}

/// A callable's result as a float, or a `TypeError` naming the callable.
fn real(name: &str, v: &Bound<'_, PyAny>) -> PyResult<f64> {
    v.extract::<f64>().map_err(|_| {
        let got = v
            .get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "?".into());
        pyo3::exceptions::PyTypeError::new_err(format!(
            "PythonPlant.{name} returned {got}, expected a float"
        ))
    })
}

impl PlantCallbacks for PyCallbacks {
    fn r(&self) -> usize {
        self.r
    }
    fn eta_dim(&self) -> usize {
        self.eta_dim
    }
    fn param_names(&self) -> &[String] {
        &self.names
    }
    fn f(&self, xi: &[f64], eta: &[f64], params: &[f64]) -> f64 {
        self.call(&self.f, xi, eta, params, f64::NAN, |v| real("f", v))
    }
    fn g(&self, xi: &[f64], eta: &[f64], params: &[f64]) -> f64 {
        self.call(&self.g, xi, eta, params, f64::NAN, |v| real("g", v))
    }
    fn p(&self, xi: &[f64], eta: &[f64], params: &[f64], out: &mut [f64]) {
        let m = out.len();
        let values = match &self.p {
            None => vec![0.0; m],
            Some(p) => self.call(p, xi, eta, params, vec![f64::NAN; m], |v| {
                let values: Vec<f64> = v.extract()?;
                if values.len() == m {
                    Ok(values)
                } else {
                    Err(pyo3::exceptions::PyValueError::new_err(format!(
                        "p returned {} values, but the plant has eta_dim = {m}",
                        values.len()
                    )))
                }
            }),
        };
        out.copy_from_slice(&values);
    }
    fn dgain(&self, params: &[f64]) -> f64 {
        match &self.dgain {
            Err(constant) => *constant,
            Ok(func) => {
                if self.failed() {
                    return f64::NAN;
                }
                let result = Python::attach(|py| -> PyResult<f64> {
                    func.call1(py, (self.params(py, params)?,))?.extract(py)
                });
                result.unwrap_or_else(|err| {
                    self.keep(err);
                    f64::NAN
                })
            }
        }
    }
}
