//! Python classes over the core types: a built-in plant and the SMPC controller.
//! Validation happens in the core constructors; these only convert.

use std::collections::HashMap;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::control::{InputBounds, ReachingLawSmc};
use std::sync::{Arc, Mutex};

use super::callbacks::{ErrorSlot, PyCallbacks};
use crate::plant::{BuiltinPlant, CallbackPlant, ExpressionPlant, Plant};
use crate::Smpc;

/// A built-in plant in normal form (1), by kind name and parameters.
#[pyclass(name = "Plant", module = "smpc_rs._core", frozen)]
pub struct PyPlant {
    pub inner: BuiltinPlant,
    /// For a `PythonPlant`: where its callables leave the first exception of a run.
    pub errors: Option<ErrorSlot>,
}

impl PyPlant {
    /// Re-raises (once) the exception a Python callable raised during the last run.
    pub fn take_error(&self) -> PyResult<()> {
        match self
            .errors
            .as_ref()
            .and_then(|slot| slot.lock().ok().and_then(|mut e| e.take()))
        {
            Some(err) => Err(err),
            None => Ok(()),
        }
    }
}

fn as_changes(params: &HashMap<String, f64>) -> Vec<(&str, f64)> {
    params.iter().map(|(k, v)| (k.as_str(), *v)).collect()
}

/// A plant's parameters as a Python dict, in declaration order.
pub fn params_dict<'py>(py: Python<'py>, plant: &BuiltinPlant) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (name, value) in plant.param_names().iter().zip(plant.param_values()) {
        dict.set_item(name, value)?;
    }
    Ok(dict)
}

/// `(smpc_rs._pickle.rebuild, (cls, kwargs))`: rebuilds `cls(**kwargs)` on unpickling,
/// for the controller classes and their Python subclasses alike.
fn reduce_by_kwargs<'py, T: pyo3::PyClass>(
    slf: &Bound<'py, T>,
    kwargs: Bound<'py, PyDict>,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let py = slf.py();
    let rebuild = py.import("smpc_rs._pickle")?.getattr("rebuild")?;
    let args = (slf.as_any().get_type(), kwargs)
        .into_pyobject(py)?
        .into_any();
    Ok((rebuild, args))
}

fn check_len(name: &str, got: usize, want: usize) -> PyResult<()> {
    if got == want {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "{name} has length {got}, but the plant needs {want}"
        )))
    }
}

#[pymethods]
impl PyPlant {
    /// `kind` is one of the built-in plants; `params` overrides its defaults by name.
    #[new]
    #[pyo3(signature = (kind, params = HashMap::new()))]
    fn new(kind: &str, params: HashMap<String, f64>) -> PyResult<Self> {
        Ok(PyPlant {
            inner: BuiltinPlant::new(kind, &as_changes(&params))?,
            errors: None,
        })
    }

    /// A user-defined plant from expression strings (see `smpc_rs.models.Expression`).
    #[staticmethod]
    #[pyo3(signature = (r, eta_dim, f, g, p, dgain, params))]
    fn expression(
        r: usize,
        eta_dim: usize,
        f: &str,
        g: &str,
        p: Vec<String>,
        dgain: &str,
        params: Vec<(String, f64)>,
    ) -> PyResult<Self> {
        Ok(PyPlant {
            inner: BuiltinPlant::Expression(ExpressionPlant::new(
                r, eta_dim, f, g, &p, dgain, params,
            )?),
            errors: None,
        })
    }

    /// A plant whose `f`, `g`, `p` are Python callables (see `smpc_rs.models.PythonPlant`).
    #[staticmethod]
    #[pyo3(signature = (r, eta_dim, f, g, p, dgain, params))]
    fn python(
        r: usize,
        eta_dim: usize,
        f: Py<PyAny>,
        g: Py<PyAny>,
        p: Option<Py<PyAny>>,
        dgain: Bound<'_, PyAny>,
        params: Vec<(String, f64)>,
    ) -> PyResult<Self> {
        let dgain = match dgain.extract::<f64>() {
            Ok(v) => Err(v),
            Err(_) => Ok(dgain.unbind()),
        };
        let (names, values): (Vec<String>, Vec<f64>) = params.into_iter().unzip();
        let error: ErrorSlot = Arc::new(Mutex::new(None));
        let callbacks = PyCallbacks {
            r,
            eta_dim,
            names,
            f,
            g,
            p,
            dgain,
            error: Arc::clone(&error),
        };
        Ok(PyPlant {
            inner: BuiltinPlant::Callback(CallbackPlant::new(Arc::new(callbacks), values)?),
            errors: Some(error),
        })
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }

    /// The equations as written (`f`, `g`, `p_1 .. p_m`, `dgain`) for an expression plant, else empty.
    #[getter]
    fn sources(&self) -> Vec<String> {
        match &self.inner {
            BuiltinPlant::Expression(p) => p.sources().to_vec(),
            _ => Vec::new(),
        }
    }

    /// Relative degree `r`.
    #[getter]
    fn r(&self) -> usize {
        self.inner.r()
    }

    /// Dimension of the internal state `eta`.
    #[getter]
    fn eta_dim(&self) -> usize {
        self.inner.eta_dim()
    }

    /// Gain with which the physical disturbance enters the `x_r` equation.
    #[getter]
    fn disturbance_gain(&self) -> f64 {
        self.inner.disturbance_gain()
    }

    /// Parameters as a dict in declaration order.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        params_dict(py, &self.inner)
    }

    /// A new plant with the given parameters changed.
    fn with_params(&self, params: HashMap<String, f64>) -> PyResult<Self> {
        Ok(PyPlant {
            inner: self.inner.with_params(&as_changes(&params))?,
            errors: self.errors.clone(),
        })
    }

    /// `(f, g)` at `(xi, eta)`, eq. (1).
    fn drift_gain(&self, xi: Vec<f64>, eta: Vec<f64>) -> PyResult<(f64, f64)> {
        check_len("xi", xi.len(), self.inner.r())?;
        check_len("eta", eta.len(), self.inner.eta_dim())?;
        Ok(self.inner.drift_gain(&xi, &eta))
    }

    /// `p(xi, eta)`, the next internal state, eq. (1).
    fn internal(&self, xi: Vec<f64>, eta: Vec<f64>) -> PyResult<Vec<f64>> {
        check_len("xi", xi.len(), self.inner.r())?;
        check_len("eta", eta.len(), self.inner.eta_dim())?;
        let mut out = vec![0.0; eta.len()];
        self.inner.internal(&xi, &eta, &mut out);
        Ok(out)
    }
}

/// The paper's sliding-mode predictive controller, eqs. (6)-(14).
#[pyclass(name = "SMPC", module = "smpc_rs", frozen)]
pub struct PySmpc {
    pub inner: Smpc,
}

#[pymethods]
impl PySmpc {
    #[new]
    #[pyo3(signature = (lam, gamma = 0.5, sigma = 0.5, weight = 0.0, u_min = None, u_max = None))]
    fn new(
        lam: Vec<f64>,
        gamma: f64,
        sigma: f64,
        weight: f64,
        u_min: Option<f64>,
        u_max: Option<f64>,
    ) -> PyResult<Self> {
        let bounds = InputBounds::new(u_min, u_max)?;
        Ok(PySmpc {
            inner: Smpc::new(lam, gamma, sigma, weight, bounds)?,
        })
    }

    /// `Lambda = [lambda_1 ... lambda_{r-1}]` of the sliding surface (6).
    #[getter]
    fn lam(&self) -> Vec<f64> {
        self.inner.surface().lam().to_vec()
    }
    /// The relative degree this controller is built for (`len(lam) + 1`).
    #[getter]
    fn r(&self) -> usize {
        self.inner.surface().r()
    }
    #[getter]
    fn gamma(&self) -> f64 {
        self.inner.gamma()
    }
    #[getter]
    fn sigma(&self) -> f64 {
        self.inner.sigma()
    }
    #[getter]
    fn weight(&self) -> f64 {
        self.inner.weight()
    }
    #[getter]
    fn u_min(&self) -> Option<f64> {
        self.inner.bounds().lower()
    }
    #[getter]
    fn u_max(&self) -> Option<f64> {
        self.inner.bounds().upper()
    }
    /// Roots of `H(z)` as complex numbers (all inside the unit circle).
    fn surface_roots(&self) -> Vec<(f64, f64)> {
        self.inner
            .surface()
            .roots()
            .iter()
            .map(|z| (z.re, z.im))
            .collect()
    }

    /// The constructor's arguments, by name (`SMPC(**c.params)` rebuilds `c`).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("lam", self.lam())?;
        d.set_item("gamma", self.inner.gamma())?;
        d.set_item("sigma", self.inner.sigma())?;
        d.set_item("weight", self.inner.weight())?;
        d.set_item("u_min", self.inner.bounds().lower())?;
        d.set_item("u_max", self.inner.bounds().upper())?;
        Ok(d)
    }

    /// Pickling (for process pools and Dask): rebuild from the constructor's arguments.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let kwargs = slf.get().params(slf.py())?;
        reduce_by_kwargs(slf, kwargs)
    }

    fn __repr__(&self) -> String {
        let opt = |v: Option<f64>| v.map_or("None".to_owned(), |v| format!("{v:?}"));
        format!(
            "SMPC(lam={:?}, gamma={:?}, sigma={:?}, weight={:?}, u_min={}, u_max={})",
            self.inner.surface().lam(),
            self.inner.gamma(),
            self.inner.sigma(),
            self.inner.weight(),
            opt(self.inner.bounds().lower()),
            opt(self.inner.bounds().upper()),
        )
    }
}

/// Discrete SMC with Gao's reaching law, optionally with a boundary layer `phi`
/// (the Python class `BoundaryLayerSMC` is this with `phi` required).
#[pyclass(name = "ReachingLawSMC", module = "smpc_rs", frozen, subclass)]
pub struct PyReachingLaw {
    pub inner: ReachingLawSmc,
}

#[pymethods]
impl PyReachingLaw {
    #[new]
    #[pyo3(signature = (lam, q, eps, ts, u_min = None, u_max = None, phi = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        lam: Vec<f64>,
        q: f64,
        eps: f64,
        ts: f64,
        u_min: Option<f64>,
        u_max: Option<f64>,
        phi: Option<f64>,
    ) -> PyResult<Self> {
        let bounds = InputBounds::new(u_min, u_max)?;
        Ok(PyReachingLaw {
            inner: ReachingLawSmc::new(lam, q, eps, ts, phi, bounds)?,
        })
    }

    #[getter]
    fn lam(&self) -> Vec<f64> {
        self.inner.surface().lam().to_vec()
    }
    #[getter]
    fn r(&self) -> usize {
        self.inner.surface().r()
    }
    #[getter]
    fn q(&self) -> f64 {
        self.inner.q()
    }
    #[getter]
    fn eps(&self) -> f64 {
        self.inner.eps()
    }
    #[getter]
    fn ts(&self) -> f64 {
        self.inner.ts()
    }
    #[getter]
    fn phi(&self) -> Option<f64> {
        self.inner.phi()
    }
    #[getter]
    fn u_min(&self) -> Option<f64> {
        self.inner.bounds().lower()
    }
    #[getter]
    fn u_max(&self) -> Option<f64> {
        self.inner.bounds().upper()
    }

    /// The constructor's arguments, by name.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("lam", self.lam())?;
        d.set_item("q", self.inner.q())?;
        d.set_item("eps", self.inner.eps())?;
        d.set_item("ts", self.inner.ts())?;
        d.set_item("u_min", self.inner.bounds().lower())?;
        d.set_item("u_max", self.inner.bounds().upper())?;
        d.set_item("phi", self.inner.phi())?;
        Ok(d)
    }

    /// Pickling (for process pools and Dask): rebuild from the constructor's arguments.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let kwargs = slf.get().params(slf.py())?;
        reduce_by_kwargs(slf, kwargs)
    }

    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        let name = slf.get_type().name()?;
        let me = slf.get();
        let opt = |v: Option<f64>| v.map_or("None".to_owned(), |v| format!("{v:?}"));
        let phi = me
            .inner
            .phi()
            .map_or(String::new(), |p| format!(", phi={p:?}"));
        Ok(format!(
            "{name}(lam={:?}, q={:?}, eps={:?}, ts={:?}, u_min={}, u_max={}{phi})",
            me.inner.surface().lam(),
            me.inner.q(),
            me.inner.eps(),
            me.inner.ts(),
            opt(me.inner.bounds().lower()),
            opt(me.inner.bounds().upper()),
        ))
    }
}
