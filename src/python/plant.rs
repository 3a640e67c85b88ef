//! The `Plant` class over the core's plants: built-in models, expression plants and
//! Python-callable plants. Validation happens in the core constructors; this converts,
//! checking each number and array as given (`args`: the one argument layer).

use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::args;
use super::callbacks::{PyCallables, PyCallbacks};
use crate::expr::{Program, Scope};
use crate::plant::{
    BuiltinPlant, CallbackPlant, ExpressionPlant, Integration, Plant, StateSpaceEquations,
    StateSpacePlant,
};

/// A built-in plant in normal form (1), by kind name and parameters.
#[pyclass(name = "Plant", module = "smpc_rs._core", frozen)]
pub struct PyPlant {
    pub inner: BuiltinPlant,
    /// For a `PythonPlant`: the callbacks `inner` evaluates, which keep the first
    /// exception its callables raise.
    pub callbacks: Option<Arc<PyCallbacks>>,
}

impl PyPlant {
    /// Re-raises (once) the exception a Python callable raised while this plant ran.
    pub fn take_error(&self) -> PyResult<()> {
        match self.callbacks.as_ref().and_then(|c| c.take_error()) {
            Some(err) => Err(err),
            None => Ok(()),
        }
    }

    /// Whether a Python callable of this plant raised during the call it belongs to.
    pub fn callback_failed(&self) -> bool {
        self.callbacks.as_ref().is_some_and(|c| c.failed())
    }

    /// `inner` (this plant or a copy of it) as a plant of its own: for a `PythonPlant`,
    /// evaluated through callbacks of its own, which start with no exception and belong
    /// to a call started on this thread (see [`PyCallbacks::for_call`]).
    fn owning(&self, inner: BuiltinPlant) -> PyResult<PyPlant> {
        match (&self.callbacks, &inner) {
            (Some(callbacks), BuiltinPlant::Callback(plant)) => {
                let fresh = Arc::new(PyCallbacks::for_call(Arc::clone(callbacks.callables())));
                let plant = CallbackPlant::new(fresh.clone(), plant.param_values())?;
                Ok(PyPlant {
                    inner: BuiltinPlant::Callback(plant),
                    callbacks: Some(fresh),
                })
            }
            _ => Ok(PyPlant {
                inner,
                callbacks: None,
            }),
        }
    }

    /// This plant for one evaluation, so that what its callables raise is raised there.
    fn for_call(&self) -> PyResult<PyPlant> {
        self.owning(self.inner.clone())
    }
}

/// A plant's parameter values by name, in the order given: the Python layer reads a
/// mapping or `(name, value)` pairs (`_args.named`: mappings are Python's); each value
/// is checked here as a real number, refused as `{owner}.{name}` (`ShipCourse.K`).
fn param_values<'py>(
    owner: &str,
    params: impl IntoIterator<Item = PyResult<(String, Bound<'py, PyAny>)>>,
) -> PyResult<Vec<(String, f64)>> {
    params
        .into_iter()
        .map(|pair| {
            let (name, value) = pair?;
            let value = args::real(&format!("{owner}.{name}"), &value)?;
            Ok((name, value))
        })
        .collect()
}

/// A dict's `(name, value)` items, for [`param_values`].
fn dict_pairs<'a, 'py>(
    params: Option<&'a Bound<'py, PyDict>>,
) -> impl Iterator<Item = PyResult<(String, Bound<'py, PyAny>)>> + 'a {
    params
        .into_iter()
        .flat_map(|d| d.iter())
        .map(|(name, value)| Ok((name.extract()?, value)))
}

fn as_changes(params: &[(String, f64)]) -> Vec<(&str, f64)> {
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

/// `name` (`xi` or `eta`) has the `want` entries the plant needs, else a `ParameterError`.
fn check_len(name: &str, got: usize, want: usize) -> Result<(), crate::Error> {
    if got == want {
        Ok(())
    } else {
        Err(crate::Error::Length {
            name: name.to_owned(),
            expected: format!("the plant needs {want}"),
            got,
        })
    }
}

#[pymethods]
impl PyPlant {
    /// `kind` is one of the built-in plants; `params` overrides its defaults by name.
    #[new]
    #[pyo3(signature = (kind, params = None))]
    fn new(kind: &str, params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let params = param_values(kind, dict_pairs(params))?;
        Ok(PyPlant {
            inner: BuiltinPlant::new(kind, &as_changes(&params))?,
            callbacks: None,
        })
    }

    /// A user-defined plant from expression strings (see `smpc_rs.models.Expression`);
    /// `lets` the named values, read as `eta_{m+1} ..` (the Python layer's translation).
    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (r, eta_dim, f, g, p, dgain, params, lets = Vec::new()))]
    fn expression(
        r: usize,
        eta_dim: usize,
        f: &str,
        g: &str,
        p: Vec<String>,
        dgain: &str,
        params: Vec<(String, Bound<'_, PyAny>)>,
        lets: Vec<String>,
    ) -> PyResult<Self> {
        let params = param_values("Expression", params.into_iter().map(Ok))?;
        Ok(PyPlant {
            inner: BuiltinPlant::Expression(ExpressionPlant::new(
                r, eta_dim, f, g, &p, dgain, params, &lets,
            )?),
            callbacks: None,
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
        params: Vec<(String, Bound<'_, PyAny>)>,
    ) -> PyResult<Self> {
        let dgain = match dgain.extract::<f64>() {
            Ok(v) => Err(v),
            Err(_) => Ok(dgain.unbind()),
        };
        let (names, values): (Vec<String>, Vec<f64>) =
            param_values("PythonPlant", params.into_iter().map(Ok))?
                .into_iter()
                .unzip();
        let callables = PyCallables {
            r,
            eta_dim,
            names,
            f,
            g,
            p,
            dgain,
        };
        let callbacks = Arc::new(PyCallbacks::for_call(Arc::new(callables)));
        Ok(PyPlant {
            inner: BuiltinPlant::Callback(CallbackPlant::new(callbacks.clone(), values)?),
            callbacks: Some(callbacks),
        })
    }

    /// A plant from state-space equations over numbered slots, with its derived normal
    /// form (see `smpc_rs.models.StateSpace`, which translates the user's names).
    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (states, lets, dynamics, intermediates, linearised, coordinates, f, g, dgain, method, ts, substeps, uses_d, params))]
    fn state_space(
        states: Vec<String>,
        lets: Vec<String>,
        dynamics: Vec<String>,
        intermediates: Vec<String>,
        linearised: bool,
        coordinates: Vec<String>,
        f: String,
        g: String,
        dgain: String,
        method: &str,
        ts: f64,
        substeps: usize,
        uses_d: bool,
        params: Vec<(String, f64)>,
    ) -> PyResult<Self> {
        let integration = match method {
            "discrete" => Integration::Discrete,
            "euler" => Integration::Euler { substeps },
            "rk4" => Integration::Rk4 { substeps },
            other => {
                return Err(crate::Error::Invalid {
                    name: "StateSpace.method".to_owned(),
                    allowed: "\"rk4\" or \"euler\"".to_owned(),
                    got: crate::error::quoted(other),
                }
                .into())
            }
        };
        let equations = StateSpaceEquations {
            states,
            lets,
            dynamics,
            intermediates,
            linearised,
            coordinates,
            f,
            g,
            dgain,
            ts,
            integration,
            uses_d,
        };
        Ok(PyPlant {
            inner: BuiltinPlant::StateSpace(StateSpacePlant::new(equations, params)?),
            callbacks: None,
        })
    }

    /// `xi(x)`: the normal-form coordinates of a state-space plant's state `x`.
    fn xi_from_state(&self, x: Vec<f64>) -> PyResult<Vec<f64>> {
        Ok(self.as_state_space()?.xi_from_state(&x)?)
    }

    /// `F(x, u, d)` of a state-space plant (`dx/dt`, or `x(k+1)` for a discrete one).
    fn dynamics(&self, x: Vec<f64>, u: f64, d: f64) -> PyResult<Vec<f64>> {
        Ok(self.as_state_space()?.dynamics_at(&x, u, d)?)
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
    fn disturbance_gain(&self) -> PyResult<f64> {
        let plant = self.for_call()?;
        let gain = plant.inner.disturbance_gain();
        plant.take_error()?;
        Ok(gain)
    }

    /// Parameters as a dict in declaration order.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        params_dict(py, &self.inner)
    }

    /// A new plant with the given parameters changed (a `PythonPlant`'s copy keeps its
    /// own exceptions).
    fn with_params(&self, params: &Bound<'_, PyDict>) -> PyResult<Self> {
        let params = param_values(self.inner.kind(), dict_pairs(Some(params)))?;
        self.owning(self.inner.with_params(&as_changes(&params))?)
    }

    /// `(f, g)` at `(xi, eta)`, eq. (1); a model not affine in the input linearised at
    /// `at` (docs/theory.md 12.6; 0 if not given).
    #[pyo3(signature = (xi, eta, at = None))]
    fn drift_gain(
        &self,
        xi: &Bound<'_, PyAny>,
        eta: &Bound<'_, PyAny>,
        at: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<(f64, f64)> {
        let (xi, eta) = (args::reals("xi", xi)?, args::reals("eta", eta)?);
        let at = at.map_or(Ok(0.0), |at| args::real("at", at))?;
        check_len("xi", xi.len(), self.inner.r())?;
        check_len("eta", eta.len(), self.inner.eta_dim())?;
        let plant = self.for_call()?;
        let out = plant.inner.drift_gain_at(&xi, &eta, at);
        plant.take_error()?;
        Ok(out)
    }

    /// `p(xi, eta)`, the next internal state, eq. (1).
    fn internal(&self, xi: &Bound<'_, PyAny>, eta: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        let (xi, eta) = (args::reals("xi", xi)?, args::reals("eta", eta)?);
        check_len("xi", xi.len(), self.inner.r())?;
        check_len("eta", eta.len(), self.inner.eta_dim())?;
        let plant = self.for_call()?;
        let mut out = vec![0.0; eta.len()];
        plant.inner.internal(&xi, &eta, &mut out);
        plant.take_error()?;
        Ok(out)
    }
}

impl PyPlant {
    fn as_state_space(&self) -> PyResult<&StateSpacePlant> {
        match &self.inner {
            BuiltinPlant::StateSpace(p) => Ok(p),
            other => Err(crate::Error::Mismatch(format!(
                "{} is not a StateSpace plant (its state is already in normal form)",
                other.kind()
            ))
            .into()),
        }
    }
}

/// Checks an expression over the given names (every name a value), so that a user's
/// equation is reported with its own text and position before it is translated.
#[pyfunction]
pub(super) fn check_expression(name: &str, source: &str, names: Vec<String>) -> PyResult<()> {
    let scope = Scope {
        r: 0,
        eta_dim: 0,
        params: &names,
    };
    Program::compile(name, source, &scope)?;
    Ok(())
}

/// Re-raises an exception a `PythonPlant` callable raised during the run.
pub(super) fn raise_callback_errors(plant: &PyPlant, model: Option<&PyPlant>) -> PyResult<()> {
    plant.take_error()?;
    model.map_or(Ok(()), PyPlant::take_error)
}

/// Each built-in plant kind's parameters, `{kind: [(name, default, doc), ...]}` in the
/// order of the core's list and of declaration: what `smpc_rs.models` builds the
/// built-in classes' signatures and `Parameters` sections from, so that each name and
/// default is written once, in the model's `named_params!`.
pub(super) fn builtin_models(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let dict = PyDict::new(py);
    for (kind, params) in BuiltinPlant::MODELS {
        let rows: Vec<_> = params.iter().map(|p| (p.name, p.default, p.doc)).collect();
        dict.set_item(kind, rows)?;
    }
    Ok(dict)
}
