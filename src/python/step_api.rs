//! The step API: `controller.bind(model)` gives a `BoundLaw` that the user steps one
//! sample at a time from their own loop, `controller.bind(model, batch=n)` a `BatchLaw`
//! of `n` loops in lock-step. Both run the core's [`BuiltinLaw`] (the engine's
//! `Controller::step`); this file only converts arguments and results.

use numpy::{
    IntoPyArray, PyArray1, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn,
    PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyFloat, PyList, PyString, PyTuple};

use super::args;
use super::error::wrong_type;
use super::plant::{raise_callback_errors, PyPlant};
use super::signals::SignalCheck;
use crate::control::{BuiltinController, ControlStep};

use crate::error::Error;
use crate::interrupt::{Interrupt, POLL_LANE_STEPS};
use crate::step_api::{BuiltinLaw, LawState, Preview};

/// The Python plant object passed as a model (an `smpc_rs.models` plant, or its `_core`)
/// and its core plant.
pub(super) fn model_plant<'py>(model: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyPlant>> {
    if let Ok(p) = model.cast::<PyPlant>() {
        return Ok(p.clone());
    }
    model
        .getattr("_core")
        .ok()
        .and_then(|c| c.cast_into::<PyPlant>().ok())
        .ok_or_else(|| wrong_type("model", "an smpc_rs.models plant", model))
}

/// Appends the floats of a tuple, list or 1-D array-like `ob` to `out` (tuples and lists
/// without going through numpy: the step API's common case is a few floats).
fn floats_into(
    name: &str,
    allowed: &str,
    ob: &Bound<'_, PyAny>,
    out: &mut Vec<f64>,
) -> PyResult<()> {
    let item = |v: Bound<'_, PyAny>| match v.cast::<PyFloat>() {
        Ok(f) => Ok(f.value()),
        Err(_) if args::is_real(&v)? => args::real(name, &v),
        Err(_) => Err(args::not_reals(name, allowed, ob)),
    };
    if let Ok(t) = ob.cast::<PyTuple>() {
        for v in t.iter() {
            out.push(item(v)?);
        }
    } else if let Ok(l) = ob.cast::<PyList>() {
        for v in l.iter() {
            out.push(item(v)?);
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
            return Err(Error::Invalid {
                name: name.to_owned(),
                allowed: allowed.to_owned(),
                got: format!("an array of shape {}", args::shape(a.shape())),
            }
            .into());
        }
        out.extend(a.as_array().iter());
    }
    Ok(())
}

/// What a law's `reference` must be, for messages.
const PREVIEW: &str = "a float or an array of real numbers (the preview)";

/// `ob` as an aligned float64 array: a numpy array (or anything `numpy.asarray` makes one
/// of) of a real numeric dtype, any layout or byte order (copied when not aligned or not
/// float64); an `ArgumentTypeError` naming `name` for strings, bools, complex numbers
/// and other objects.
fn array<'py>(
    name: &str,
    allowed: &str,
    ob: &Bound<'py, PyAny>,
) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    let py = ob.py();
    let numpy = py.import(intern!(py, "numpy"))?;
    let arr = match ob.cast::<PyUntypedArray>() {
        Ok(_) => ob.clone(),
        Err(_) if ob.is_instance_of::<PyString>() || ob.is_instance_of::<PyBytes>() => {
            return Err(wrong_type(name, allowed, ob))
        }
        Err(_) => numpy
            .call_method1(intern!(py, "asarray"), (ob,))
            .map_err(|_| wrong_type(name, allowed, ob))?,
    };
    let a = arr.cast::<PyUntypedArray>()?;
    let numeric = args::real_dtype(a)
        || (a.dtype().kind() == b'O'
            && arr
                .call_method0(intern!(py, "ravel"))?
                .try_iter()?
                .all(|v| v.and_then(|v| args::is_real(&v)).unwrap_or(false)));
    if !numeric {
        return Err(args::not_reals(name, allowed, ob));
    }
    let kwargs = PyDict::new(py);
    kwargs.set_item(intern!(py, "dtype"), intern!(py, "float64"))?;
    kwargs.set_item(intern!(py, "requirements"), intern!(py, "A"))?;
    let converted = numpy
        .call_method(intern!(py, "require"), (&arr,), Some(&kwargs))
        .map_err(|_| args::not_reals(name, allowed, ob))?;
    Ok(converted.cast_into::<PyArrayDyn<f64>>()?.readonly())
}

/// A state dict `{"k", "memory", "last"}` of a law (see `BoundLaw.state`).
fn state_dict<'py>(py: Python<'py>, state: LawState) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("k", state.k)?;
    d.set_item("memory", state.memory)?;
    let last: Vec<[f64; 4]> = state
        .last
        .iter()
        .map(|s| [s.u, s.s, s.s_bar, s.g])
        .collect();
    d.set_item("last", last)?;
    Ok(d)
}

/// A `state` dict back as the core's state, each entry checked as `law.state` writes it.
fn state_from(state: &Bound<'_, PyAny>) -> PyResult<LawState> {
    const KEYS: &str = "a dict with keys 'k', 'memory', 'last' (from law.state)";
    let state = state
        .cast::<PyDict>()
        .map_err(|_| wrong_type("state", KEYS, state))?;
    let get = |key: &str| {
        state
            .get_item(key)?
            .ok_or_else(|| PyValueError::new_err(format!("state must be {KEYS}, missing {key:?}")))
    };
    let rows = |key: &str, width: Option<usize>| -> PyResult<Vec<Vec<f64>>> {
        let value = get(key)?;
        let name = format!("state[{key:?}]");
        let items = value
            .try_iter()
            .map_err(|_| wrong_type(&name, "a list with one entry per lane", &value))?;
        let mut out = Vec::new();
        for item in items {
            let row = args::reals(&format!("{name}[{}]", out.len()), &item?)?;
            if let Some(w) = width.filter(|&w| w != row.len()) {
                return Err(Error::Length {
                    name: format!("{name}[{}]", out.len()),
                    expected: format!("each lane's last step holds {w} values (u, s, s_bar, g)"),
                    got: row.len(),
                }
                .into());
            }
            out.push(row);
        }
        Ok(out)
    };
    let k = get("k")?;
    let k = u64::try_from(args::integer("state[\"k\"]", &k)?).map_err(|_| {
        PyErr::from(Error::Invalid {
            name: "state[\"k\"]".to_owned(),
            allowed: "an integer >= 0".to_owned(),
            got: args::shown(&k),
        })
    })?;
    Ok(LawState {
        k,
        memory: rows("memory", None)?,
        last: rows("last", Some(4))?
            .into_iter()
            .map(|v| ControlStep {
                u: v[0],
                s: v[1],
                s_bar: v[2],
                g: v[3],
            })
            .collect(),
    })
}

/// What the single and the batched law share: the core law, the Python controller and
/// model it was bound from (for pickling and display), and input buffers kept between
/// calls (no allocation per step).
struct Binding {
    /// Boxed: the law holds 64-byte aligned lane groups, and a Python object's memory is
    /// only 16-byte aligned.
    law: Box<BuiltinLaw>,
    controller: Py<PyAny>,
    model: Py<PyAny>,
    plant: Py<PyPlant>,
    /// `None` for a single law, `Some(lanes)` for a batch (as `bind` was called).
    batch: Option<usize>,
    xi: Vec<f64>,
    eta: Vec<f64>,
    reference: Vec<f64>,
}

impl Binding {
    fn new(
        controller: &Bound<'_, PyAny>,
        c: BuiltinController,
        model: &Bound<'_, PyAny>,
        batch: Option<usize>,
    ) -> PyResult<Self> {
        let plant = model_plant(model)?;
        let law = Box::new(BuiltinLaw::new(
            c,
            plant.get().inner.clone(),
            batch.unwrap_or(1),
        )?);
        Ok(Binding {
            law,
            batch,
            controller: controller.clone().unbind(),
            model: model.clone().unbind(),
            plant: plant.unbind(),
            xi: Vec::new(),
            eta: Vec::new(),
            reference: Vec::new(),
        })
    }

    /// Steps the core law with the buffered inputs; a Python plant's exception wins.
    fn step(
        &mut self,
        py: Python<'_>,
        shared_reference: Option<f64>,
        per_lane: bool,
        u: &mut [f64],
    ) -> PyResult<()> {
        let preview = match shared_reference {
            Some(v) => Preview::Constant(v),
            None if per_lane => Preview::PerLane {
                samples: &self.reference,
                stride: self.reference.len() / self.law.lanes(),
            },
            None => Preview::Shared(&self.reference),
        };
        // A batch of more lanes than a chunk may take long: it answers Ctrl-C.
        let result = if self.law.lanes() > POLL_LANE_STEPS {
            let signals = SignalCheck::new();
            let stop = || signals.stop();
            let result =
                self.law
                    .step_until(&self.xi, &self.eta, preview, u, Interrupt::new(&stop));
            if let Some(err) = signals.take() {
                return Err(err);
            }
            result
        } else {
            self.law.step(&self.xi, &self.eta, preview, u)
        };
        raise_callback_errors(self.plant.bind(py).get(), None)?;
        Ok(result?)
    }

    fn reduce<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let rebuild = py.import("smpc_rs._pickle")?.getattr("rebuild_law")?;
        let args = PyTuple::new(
            py,
            [
                self.controller.bind(py).clone(),
                self.model.bind(py).clone(),
                self.batch.into_pyobject(py)?,
                state_dict(py, self.law.state())?.into_any(),
            ],
        )?;
        Ok((rebuild, args))
    }

    fn repr(&self, py: Python<'_>, name: &str) -> PyResult<String> {
        let batch = self.batch.map_or(String::new(), |n| format!(", batch={n}"));
        Ok(format!(
            "{name}({}, model={}{batch}, k={})",
            self.controller.bind(py).repr()?,
            self.model.bind(py).repr()?,
            self.law.k()
        ))
    }
}

/// Declares a law class: its own methods (`step`, `last`, ...) and those every law has
/// (`k`, `reset`, `state`, `set_state`, `controller`, `model`, `r`, `eta_dim`, pickling,
/// `repr`), over a [`Binding`].
macro_rules! law_class {
    ($(#[$doc:meta])* $name:ident { $($own:tt)* }) => {
        $(#[$doc])*
        #[pyclass(module = "smpc_rs")]
        pub struct $name {
            inner: Binding,
        }

        #[pymethods]
        impl $name {
            $($own)*

            /// Steps taken since the start (or the last `reset`).
            #[getter]
            fn k(&self) -> u64 {
                self.inner.law.k()
            }

            /// Starts again at `k = 0` (`s_bar(0) = 0`), every lane.
            fn reset(&mut self) {
                self.inner.law.reset();
            }

            /// `{"k", "memory", "last"}` (per lane): everything `set_state` needs to
            /// continue exactly.
            #[getter]
            fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                state_dict(py, self.inner.law.state())
            }

            /// Continues from a `state` (of this law or one bound the same way).
            fn set_state(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
                Ok(self.inner.law.set_state(&state_from(state)?)?)
            }

            /// The controller this law was bound from.
            #[getter]
            fn controller(&self, py: Python<'_>) -> Py<PyAny> {
                self.inner.controller.clone_ref(py)
            }

            /// The nominal model (the `f`, `g` the law predicts with).
            #[getter]
            fn model(&self, py: Python<'_>) -> Py<PyAny> {
                self.inner.model.clone_ref(py)
            }

            /// Length of (each lane's) `xi`.
            #[getter]
            fn r(&self) -> usize {
                self.inner.law.r()
            }

            /// Length of (each lane's) `eta`.
            #[getter]
            fn eta_dim(&self) -> usize {
                self.inner.law.eta_dim()
            }

            fn __reduce__<'py>(
                &self,
                py: Python<'py>,
            ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
                self.inner.reduce(py)
            }

            fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
                self.inner.repr(py, stringify!($name))
            }
        }
    };
}

law_class! {
    /// A controller bound to its nominal model, stepped one sample at a time (see
    /// `smpc_rs.SMPC.bind`). `step` returns `u(k)`; `last`, `k`, `reset`, `state` and
    /// `set_state` give what a control loop needs around it.
    BoundLaw {
        /// `u(k)` from the measured `xi(k) = [y(k) .. y(k+r-1)]`, `eta(k)` and the reference:
        /// a float (constant) or the preview `y_d(k), ..., y_d(k + r)` (longer previews are
        /// allowed, extra samples ignored). A bad sample raises and leaves the law unchanged.
        #[pyo3(signature = (xi, eta = None, reference = None))]
        fn step(
            &mut self,
            py: Python<'_>,
            xi: &Bound<'_, PyAny>,
            eta: Option<&Bound<'_, PyAny>>,
            reference: Option<&Bound<'_, PyAny>>,
        ) -> PyResult<f64> {
            let b = &mut self.inner;
            b.xi.clear();
            floats_into("xi", args::REALS, xi, &mut b.xi)?;
            b.eta.clear();
            if let Some(eta) = eta {
                floats_into("eta", args::REALS, eta, &mut b.eta)?;
            }
            let constant = reference.map_or(Ok(Some(0.0)), |r| args::scalar("reference", r))?;
            if let (None, Some(preview)) = (constant, reference) {
                b.reference.clear();
                floats_into("reference", PREVIEW, preview, &mut b.reference)?;
            }
            let mut u = [0.0];
            b.step(py, constant, false, &mut u)?;
            Ok(u[0])
        }

        /// The last step as a dict `{u, s, s_bar, g}` (`None` before the first step).
        #[getter]
        fn last<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
            self.inner
                .law
                .last()
                .first()
                .map(|s| step_dict(py, s))
                .transpose()
        }
    }
}

fn step_dict<'py>(py: Python<'py>, s: &ControlStep<f64>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in [("u", s.u), ("s", s.s), ("s_bar", s.s_bar), ("g", s.g)] {
        d.set_item(k, v)?;
    }
    Ok(d)
}

/// `ob` as a row-major `(lanes, cols)` matrix appended to `out`.
fn matrix_into(
    name: &str,
    ob: &Bound<'_, PyAny>,
    lanes: usize,
    cols: usize,
    out: &mut Vec<f64>,
) -> PyResult<()> {
    let a = array(name, "an array of real numbers", ob)?;
    if a.shape() != [lanes, cols] {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape ({lanes}, {cols}) (lanes, components), got {:?}",
            a.shape()
        )));
    }
    out.try_reserve_exact(lanes * cols)
        .map_err(|_| crate::Error::OutOfMemory {
            what: format!("a copy of {name} ({lanes} x {cols})"),
            bytes: 8 * (lanes * cols) as u128,
        })?;
    // Row-major order whatever the layout (numpy's `as_slice` would also accept an
    // F-ordered buffer).
    let view = a.as_array();
    match view.as_slice() {
        Some(s) => out.extend_from_slice(s),
        None => out.extend(view.iter()),
    }
    Ok(())
}

law_class! {
    /// `n` loops of one controller and model in lock-step (see `smpc_rs.SMPC.bind`): lane
    /// `i` computes exactly what a `BoundLaw` fed lane `i`'s data computes.
    BatchLaw {
        /// `u(k)` of every lane, shape `(batch,)`, from `xi` `(batch, r)`, `eta`
        /// `(batch, eta_dim)` (omit when `eta_dim = 0`) and the reference: a float, one preview
        /// `(>= r + 1,)` for all lanes, or one per lane `(batch, >= r + 1)`. A bad sample in any
        /// lane raises and leaves every lane unchanged.
        #[pyo3(signature = (xi, eta = None, reference = None))]
        fn step<'py>(
            &mut self,
            py: Python<'py>,
            xi: &Bound<'py, PyAny>,
            eta: Option<&Bound<'py, PyAny>>,
            reference: Option<&Bound<'py, PyAny>>,
        ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
            let (n, r, m) = (
                self.inner.law.lanes(),
                self.inner.law.r(),
                self.inner.law.eta_dim(),
            );
            let b = &mut self.inner;
            b.xi.clear();
            matrix_into("xi", xi, n, r, &mut b.xi)?;
            b.eta.clear();
            match eta {
                Some(eta) => matrix_into("eta", eta, n, m, &mut b.eta)?,
                None if m > 0 => {
                    return Err(PyValueError::new_err(format!(
                        "eta must be given: the model has eta_dim = {m} internal states per lane"
                    )))
                }
                None => {}
            }
            let constant = reference.map_or(Ok(Some(0.0)), |r| args::scalar("reference", r))?;
            let mut per_lane = false;
            if let (None, Some(preview)) = (constant, reference) {
                let a = array("reference", PREVIEW, preview)?;
                b.reference.clear();
                b.reference.try_reserve_exact(a.len()).map_err(|_| {
                    crate::Error::OutOfMemory {
                        what: format!("a copy of reference ({} samples)", a.len()),
                        bytes: 8 * a.len() as u128,
                    }
                })?;
                match a.ndim() {
                    1 => b.reference.extend(a.as_array().iter()),
                    2 if a.shape()[0] == n => {
                        per_lane = true;
                        b.reference.extend(a.as_array().iter());
                    }
                    _ => {
                        return Err(PyValueError::new_err(format!(
                            "reference must be a float, a preview (>= r + 1,) or one preview per lane ({n}, >= r + 1), got shape {:?}",
                            a.shape()
                        )))
                    }
                }
            }
            let mut u = super::metrics::column_of("batch", n)?;
            u.resize(n, 0.0);
            b.step(py, constant, per_lane, &mut u)?;
            Ok(u.into_pyarray(py))
        }

        /// The last step as a dict of arrays `{u, s, s_bar, g}` (`None` before the first step).
        #[getter]
        fn last<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
            let last = self.inner.law.last();
            if last.is_empty() {
                return Ok(None);
            }
            let d = PyDict::new(py);
            for (k, f) in [
                (
                    "u",
                    (|s: &ControlStep<f64>| s.u) as fn(&ControlStep<f64>) -> f64,
                ),
                ("s", |s| s.s),
                ("s_bar", |s| s.s_bar),
                ("g", |s| s.g),
            ] {
                d.set_item(k, last.iter().map(f).collect::<Vec<f64>>().into_pyarray(py))?;
            }
            Ok(Some(d))
        }

        /// Number of lanes.
        #[getter]
        fn batch(&self) -> usize {
            self.inner.law.lanes()
        }
    }
}

/// `controller.bind(model, batch)`: a `BoundLaw`, or a `BatchLaw` of `batch` lanes.
pub(super) fn bind<'py>(
    controller: &Bound<'py, PyAny>,
    core: BuiltinController,
    model: &Bound<'py, PyAny>,
    batch: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let py = controller.py();
    match batch {
        None => Ok(Bound::new(
            py,
            BoundLaw {
                inner: Binding::new(controller, core, model, None)?,
            },
        )?
        .into_any()),
        Some(n) => {
            const BATCH: &str = "an integer >= 1 or None";
            if !args::is_integer(n)? {
                return Err(wrong_type("batch", BATCH, n));
            }
            let lanes = n
                .extract::<usize>()
                .ok()
                .filter(|&v| v >= 1)
                .ok_or_else(|| Error::Invalid {
                    name: "batch".to_owned(),
                    allowed: BATCH.to_owned(),
                    got: args::shown(n),
                })?;
            Ok(Bound::new(
                py,
                BatchLaw {
                    inner: Binding::new(controller, core, model, Some(lanes))?,
                },
            )?
            .into_any())
        }
    }
}
