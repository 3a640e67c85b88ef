//! The controller classes (`SMPC`, `ReachingLawSMC`) and the dispatch of a Python
//! controller object to its core type, for which the engine is monomorphised.

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::control::{InputBounds, ReachingLawSmc};
use crate::Smpc;

/// Any of the controllers; the engine is monomorphised for each.
#[derive(FromPyObject)]
pub(super) enum AnyController<'py> {
    Smpc(PyRef<'py, PySmpc>),
    ReachingLaw(PyRef<'py, PyReachingLaw>),
}

/// Runs `$body` with `$ctrl` bound to the core controller inside `$any`.
macro_rules! with_controller {
    ($any:expr, $ctrl:ident => $body:expr) => {
        match &$any {
            AnyController::Smpc(c) => {
                let $ctrl = &c.inner;
                $body
            }
            AnyController::ReachingLaw(c) => {
                let $ctrl = &c.inner;
                $body
            }
        }
    };
}
pub(super) use with_controller;

/// `(smpc_rs._pickle.rebuild, (cls, kwargs))`: rebuilds `cls(**kwargs)` on unpickling,
/// for the controller classes and their Python subclasses alike.
pub(super) fn reduce_by_kwargs<'py, T: pyo3::PyClass>(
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
