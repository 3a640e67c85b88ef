//! The law classes `BoundLaw` and `BatchLaw`: their Python methods over a [`Binding`]
//! (argument conversion in the parent module, the law in the core's step API).

use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::*;

/// Declares a law class: its own methods (`step`, `last`, ...) and those every law has
/// (`k`, `reset`, `state`, `set_state`, `controller`, `model`, `r`, `eta_dim`, pickling,
/// `repr`), over a [`Binding`]. Frozen: the binding's locks, not pyo3's borrow flag, say
/// who may change the law (a law is stepped by one thread at a time, read from any).
macro_rules! law_class {
    ($(#[$doc:meta])* $name:ident { $($own:tt)* }) => {
        $(#[$doc])*
        #[pyclass(module = "smpc_rs", frozen)]
        pub struct $name {
            pub(super) inner: Binding,
        }

        #[pymethods]
        impl $name {
            $($own)*

            /// Steps taken since the start (or the last `reset`).
            #[getter]
            fn k(&self, py: Python<'_>) -> u64 {
                self.inner.k(py)
            }

            /// Starts again at `k = 0` (`s_bar(0) = 0`), every lane; an estimator's
            /// filters back to their prior.
            fn reset(&self) -> PyResult<()> {
                self.inner.reset(concat!(stringify!($name), ".reset"))
            }

            /// `{"k", "memory", "last"}` (per lane): everything `set_state` needs to
            /// continue exactly.
            #[getter]
            fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                self.inner.without_estimator("state")?;
                state_dict(py, self.inner.state(py))
            }

            /// Continues from a `state` (of this law or one bound the same way).
            fn set_state(&self, state: &Bound<'_, PyAny>) -> PyResult<()> {
                self.inner.set_state(concat!(stringify!($name), ".set_state"), state)
            }

            /// The filters' estimates after the last step (see the law's `step`): a dict with
            /// `state`, `disturbance` and `covariance`, stacked per lane for a batch; `None`
            /// without an estimator.
            #[getter]
            fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
                self.inner.estimate(py)
            }

            /// The estimator the law was bound with (`None`: the law reads the state).
            #[getter]
            fn estimator(&self, py: Python<'_>) -> Option<Py<PyAny>> {
                self.inner.estimator.as_ref().map(|e| e.clone_ref(py))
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
                self.inner.r
            }

            /// Length of (each lane's) `eta`.
            #[getter]
            fn eta_dim(&self) -> usize {
                self.inner.eta_dim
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
    /// `set_state` give what a control loop needs around it. One thread at a time steps
    /// it (another's call meanwhile raises `ConcurrentUseError`); any thread may read it.
    BoundLaw {
        /// `u(k)` from the measured `xi(k) = [y(k) .. y(k+r-1)]`, `eta(k)` and the reference:
        /// a float (constant) or the preview `y_d(k), ..., y_d(k + r)` (longer previews are
        /// allowed, extra samples ignored). A bad sample raises and leaves the law unchanged.
        #[pyo3(signature = (xi, eta = None, reference = None))]
        fn step(
            &self,
            py: Python<'_>,
            xi: &Bound<'_, PyAny>,
            eta: Option<&Bound<'_, PyAny>>,
            reference: Option<&Bound<'_, PyAny>>,
        ) -> PyResult<f64> {
            const WHAT: &str = "BoundLaw.step";
            let reference_ob = reference;
            let b = &self.inner;
            let mut inputs = b.inputs(WHAT)?;
            let i = &mut *inputs;
            i.xi.clear();
            if b.estimator.is_some() {
                // The measurement: a float (the output alone) or the output and the measured states.
                match inputs::array_or_number("y", xi)? {
                    Some(y) => i.xi.push(y),
                    None => floats_into("y", args::REALS, xi, &mut i.xi)?,
                }
            } else {
                floats_into(if b.takes_state { "x" } else { "xi" }, args::REALS, xi, &mut i.xi)?;
            }
            i.eta.clear();
            if let Some(eta) = eta {
                floats_into("eta", args::REALS, eta, &mut i.eta)?;
            }
            let reference = match reference {
                None => Reference::Constant(0.0),
                // A tuple or list is a preview (not asked whether it is a number: that
                // isinstance check is most of a short step's cost).
                Some(r) => inputs::array_or_number("reference", r)?
                    .map_or(Reference::Preview, Reference::Constant),
            };
            if let (Reference::Preview, Some(preview)) = (reference, reference_ob) {
                i.reference.clear();
                floats_into("reference", PREVIEW, preview, &mut i.reference)?;
            }
            let mut u = [0.0];
            b.step(py, WHAT, i, reference, &mut u)?;
            Ok(u[0])
        }

        /// The last step as a dict `{u, s, s_bar, g}` (`None` before the first step).
        #[getter]
        fn last<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
            self.inner
                .last(py)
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

law_class! {
    /// `n` loops of one controller and model in lock-step (see `smpc_rs.SMPC.bind`): lane
    /// `i` computes exactly what a `BoundLaw` fed lane `i`'s data computes. One thread at a
    /// time steps it (another's call meanwhile raises `ConcurrentUseError`); any thread may
    /// read it, during a step too.
    BatchLaw {
        /// `u(k)` of every lane, shape `(batch,)`, from `xi` `(batch, r)`, `eta`
        /// `(batch, eta_dim)` (omit when `eta_dim = 0`) and the reference: a float; one preview
        /// `y_d(k) .. y_d(k + r)` for all lanes, `(r + 1,)` or `(1, >= r + 1)`; or one per lane,
        /// `(batch, 1)` (a constant each) or `(batch, >= r + 1)` (a preview each). Any other
        /// shape raises (a 1-D array of `batch` setpoints too: give it as `(batch, 1)`). A bad
        /// sample in any lane raises and leaves every lane unchanged.
        #[pyo3(signature = (xi, eta = None, reference = None))]
        fn step<'py>(
            &self,
            py: Python<'py>,
            xi: &Bound<'py, PyAny>,
            eta: Option<&Bound<'py, PyAny>>,
            reference: Option<&Bound<'py, PyAny>>,
        ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
            const WHAT: &str = "BatchLaw.step";
            let b = &self.inner;
            let (n, r, m) = (b.lanes, b.r, b.eta_dim);
            let mut inputs = b.inputs(WHAT)?;
            let i = &mut *inputs;
            i.xi.clear();
            if b.estimator.is_some() {
                measurements_into(xi, n, b.measurements, &mut i.xi)?;
            } else if b.takes_state {
                matrix_into("x", xi, n, m, &mut i.xi)?;
            } else {
                matrix_into("xi", xi, n, r, &mut i.xi)?;
            }
            // An omitted eta is no internal states: the core's check names eta if the model has some.
            i.eta.clear();
            if let Some(eta) = eta {
                matrix_into("eta", eta, n, m, &mut i.eta)?;
            }
            let reference = match reference {
                None => Reference::Constant(0.0),
                Some(r) => match inputs::array_or_number("reference", r)? {
                    Some(v) => Reference::Constant(v),
                    None => {
                        i.reference.clear();
                        batch_reference_into(r, &mut i.reference, &mut i.reference_shape)?;
                        Reference::Batch
                    }
                },
            };
            let mut u = crate::python::metrics::column_of("batch", n)?;
            u.resize(n, 0.0);
            b.step(py, WHAT, i, reference, &mut u)?;
            Ok(u.into_pyarray(py))
        }

        /// The last step as a dict of arrays `{u, s, s_bar, g}` (`None` before the first step).
        #[getter]
        fn last<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
            let last = self.inner.last(py);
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
            self.inner.lanes
        }
    }
}
