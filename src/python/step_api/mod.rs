//! The step API: `controller.bind(model)` gives a `BoundLaw` that the user steps one
//! sample at a time from their own loop, `controller.bind(model, batch=n)` a `BatchLaw`
//! of `n` loops in lock-step. Both run the core's [`BuiltinLaw`] (the engine's
//! `Controller::step`); this file only converts arguments and results.

mod classes;
mod inputs;
mod state;

pub(crate) use classes::{BatchLaw, BoundLaw};

use std::sync::{Mutex, MutexGuard, PoisonError, TryLockError};

use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::MutexExt;
use pyo3::types::{PyDict, PyTuple};

use super::args;
use super::error::{concurrent_use, wrong_type};
use super::plant::{raise_callback_errors, PyPlant};
use super::signals::SignalCheck;
use crate::control::{BuiltinController, ControlStep};
use inputs::{batch_reference_into, floats_into, matrix_into, measurements_into, PREVIEW};
use state::{state_dict, state_from};

use super::estimation::PyEkf;
use crate::error::Error;
use crate::interrupt::{Interrupt, POLL_LANE_STEPS};
use crate::plant::Plant;
use crate::step_api::{state_coordinates, BuiltinLaw, Estimator, LawState, Preview};

/// A step's reference as the caller gave it: a number, or samples in the binding's
/// buffer (a single law's preview; a batch's array, read by [`Preview::of_batch`]).
#[derive(Clone, Copy)]
enum Reference {
    Constant(f64),
    Preview,
    Batch,
}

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

/// The Python filter passed as an estimator (an `smpc_rs.estimation.EKF`, or its `_core`).
fn estimator_filter<'py>(estimator: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyEkf>> {
    if let Ok(e) = estimator.cast::<PyEkf>() {
        return Ok(e.clone());
    }
    estimator
        .getattr("_core")
        .ok()
        .and_then(|c| c.cast_into::<PyEkf>().ok())
        .ok_or_else(|| wrong_type("estimator", "an smpc_rs.estimation.EKF or None", estimator))
}

/// What the single and the batched law share: the Python controller and model it was
/// bound from (for pickling and display), the estimator as given, and three locks (see
/// [`busy`]): the input buffers kept between calls (no allocation per step), held by the
/// thread stepping; the [`Core`] law, held while it changes; and what readers see while
/// a `PythonPlant` law's step is in progress ([`Published`]).
struct Binding {
    controller: Py<PyAny>,
    model: Py<PyAny>,
    plant: Py<PyPlant>,
    /// The estimator as given (its lanes' filters are in [`Core`]): `step` takes
    /// measurements `y` (into `xi`'s buffer).
    estimator: Option<Py<PyAny>>,
    /// `None` for a single law, `Some(lanes)` for a batch (as `bind` was called).
    batch: Option<usize>,
    /// The model is a state-space plant: `step` takes its state `x` (into `xi`'s buffer),
    /// from which the core computes the coordinates.
    takes_state: bool,
    /// The model is a `PythonPlant`: its callables run Python on the stepping thread in
    /// the middle of a step (other threads run meanwhile, or the callable reads this
    /// law), so a step publishes the law's state for readers first.
    runs_python: bool,
    lanes: usize,
    r: usize,
    eta_dim: usize,
    /// The values each measurement holds (an estimator's output and measured states).
    measurements: usize,
    inputs: Mutex<Inputs>,
    core: Mutex<Core>,
    published: Mutex<Option<Published>>,
}

/// A step's inputs, converted from Python into buffers reused by every call.
#[derive(Default)]
struct Inputs {
    xi: Vec<f64>,
    eta: Vec<f64>,
    reference: Vec<f64>,
    /// The shape of a batch's reference array.
    reference_shape: Vec<usize>,
}

/// What a step changes: the core law and, if the law has an estimator, its lanes' filters.
struct Core {
    /// Boxed: the law holds 64-byte aligned lane groups, and a Python object's memory is
    /// only 16-byte aligned.
    law: Box<BuiltinLaw>,
    estimator: Option<Box<Estimator>>,
}

/// The law between two steps, as readers (`k`, `state`, `last`, `estimate`) see it while
/// a step of a `PythonPlant` law is in progress (on another thread, or calling back).
struct Published {
    state: LawState,
    estimate: Option<EstimateValues>,
}

/// The lanes' estimates (see [`Binding::estimate`]), copied out of the filters.
#[derive(Clone)]
struct EstimateValues {
    /// Per lane the model's state, the covariance (row-major) and the disturbance.
    state: Vec<f64>,
    covariance: Vec<f64>,
    disturbance: Vec<Option<f64>>,
    n: usize,
    na: usize,
}

impl EstimateValues {
    fn of(e: &Estimator) -> Self {
        let filters = e.filters();
        let lanes = filters.lanes();
        let (n, na) = (
            filters.filter(0).state().len(),
            filters.filter(0).covariance().nrows(),
        );
        let mut v = EstimateValues {
            state: Vec::with_capacity(lanes * n),
            covariance: Vec::with_capacity(lanes * na * na),
            disturbance: Vec::with_capacity(lanes),
            n,
            na,
        };
        for l in 0..lanes {
            let f = filters.filter(l);
            v.state.extend_from_slice(f.state());
            v.covariance.extend(f.covariance().transpose().iter()); // row-major
            v.disturbance.push(f.disturbance());
        }
        v
    }
}

/// A law is stepped by one thread at a time: `what` was called while a step (or a
/// `reset`, `set_state`) of the same law was in progress on another thread, or from a
/// callable of the law's own plant. Raised at once rather than waited for: the thread
/// stepping may need the GIL this one holds.
fn busy(what: &str) -> PyErr {
    concurrent_use(format!(
        "{what}: the law is being stepped by another thread (or by a callable of its own \
         plant); a law is stepped by one thread at a time: give each thread its own law \
         (controller.bind(model)) or hold a lock around its calls. Reading k, state, last \
         and estimate is safe from any thread"
    ))
}

/// How often a read waiting for a detached batch step looks again.
const READ_POLL: std::time::Duration = std::time::Duration::from_micros(20);

/// A lock's guard, from a lock poisoned by a panic too (pyo3 raised the panic as an
/// exception; the data is plain numbers, valid between calls).
fn unpoisoned<'a, T>(
    r: Result<MutexGuard<'a, T>, PoisonError<MutexGuard<'a, T>>>,
) -> MutexGuard<'a, T> {
    r.unwrap_or_else(PoisonError::into_inner)
}

/// `mutex` held by this thread, or [`busy`] if another holds it.
fn claim<'a, T>(mutex: &'a Mutex<T>, what: &str) -> PyResult<MutexGuard<'a, T>> {
    match mutex.try_lock() {
        Ok(guard) => Ok(guard),
        Err(TryLockError::Poisoned(p)) => Ok(p.into_inner()),
        Err(TryLockError::WouldBlock) => Err(busy(what)),
    }
}

impl Binding {
    fn new(
        controller: &Bound<'_, PyAny>,
        c: BuiltinController,
        model: &Bound<'_, PyAny>,
        batch: Option<usize>,
        estimator: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let plant = model_plant(model)?;
        let takes_state = plant.get().inner.advances_itself();
        let law = Box::new(BuiltinLaw::new(
            c,
            plant.get().inner.clone(),
            batch.unwrap_or(1),
        )?);
        let (estimator, lanes) = match estimator {
            None => (None, None),
            Some(e) => {
                let filter = estimator_filter(e)?;
                let lanes = Box::new(Estimator::new(filter.borrow().ekf(), &law)?);
                (Some(e.clone().unbind()), Some(lanes))
            }
        };
        let runs_python = plant.get().callbacks.is_some();
        Ok(Binding {
            estimator,
            batch,
            controller: controller.clone().unbind(),
            model: model.clone().unbind(),
            plant: plant.unbind(),
            takes_state,
            runs_python,
            lanes: law.lanes(),
            r: law.r(),
            eta_dim: law.eta_dim(),
            measurements: lanes.as_ref().map_or(0, |e| e.filters().measurements()),
            inputs: Mutex::new(Inputs::default()),
            core: Mutex::new(Core {
                law,
                estimator: lanes,
            }),
            published: Mutex::new(None),
        })
    }

    /// The inputs' buffers, for `what` (`"BoundLaw.step"`) to fill and step with.
    fn inputs(&self, what: &str) -> PyResult<MutexGuard<'_, Inputs>> {
        claim(&self.inputs, what)
    }

    /// The core law, to change (`reset`, `set_state`).
    fn core(&self, what: &str) -> PyResult<MutexGuard<'_, Core>> {
        claim(&self.core, what)
    }

    /// What a reader reads: `live` of the law if no step is in progress; during a step of
    /// a `PythonPlant` law, `published` of the law before that step; during a batch step
    /// that let the GIL go, `live` of the law after it (a copy of every lane's memory per
    /// step would cost more than a short lane-step). Only Rust values are copied under
    /// the lock (building Python objects could run other threads, which would find the
    /// law busy).
    fn read<R>(
        &self,
        py: Python<'_>,
        live: impl FnOnce(&Core) -> R,
        published: impl FnOnce(&Published) -> R,
    ) -> R {
        loop {
            match self.core.try_lock() {
                Ok(core) => return live(&core),
                Err(TryLockError::Poisoned(p)) => return live(&p.into_inner()),
                Err(TryLockError::WouldBlock) => {}
            }
            if let Some(p) = unpoisoned(self.published.lock_py_attached(py)).as_ref() {
                return published(p);
            }
            // A batch step running detached (no Python on its thread, so this is not a
            // read from inside it): wait for its end with the GIL let go, never holding
            // the law (holding it while taking the GIL back would refuse the next step).
            py.detach(|| std::thread::sleep(READ_POLL));
        }
    }

    /// Steps the core law with the buffered inputs; a Python plant's exception wins.
    fn step(
        &self,
        py: Python<'_>,
        what: &str,
        inputs: &mut Inputs,
        reference: Reference,
        u: &mut [f64],
    ) -> PyResult<()> {
        let mut core = self.core(what)?;
        if self.runs_python {
            let state = Published {
                state: core.law.state(),
                estimate: core.estimator.as_deref().map(EstimateValues::of),
            };
            *unpoisoned(self.published.lock_py_attached(py)) = Some(state);
        }
        let result = self.step_core(py, &mut core, inputs, reference, u);
        if self.runs_python {
            *unpoisoned(self.published.lock_py_attached(py)) = None;
        }
        result
    }

    fn step_core(
        &self,
        py: Python<'_>,
        core: &mut Core,
        inputs: &mut Inputs,
        reference: Reference,
        u: &mut [f64],
    ) -> PyResult<()> {
        let Inputs {
            xi,
            eta,
            reference: samples,
            reference_shape,
        } = inputs;
        if self.estimator.is_none() && self.takes_state {
            // The buffered `xi` holds the model's state x: the law steps with xi(x), eta = x.
            if !eta.is_empty() {
                return Err(crate::Error::Mismatch(
                    "eta is for normal-form models: a law bound to a StateSpace model steps with its \
                     state alone, step(x, reference=...)"
                        .to_owned(),
                )
                .into());
            }
            std::mem::swap(xi, eta);
            let model = &self.plant.bind(py).get().inner;
            state_coordinates(model, eta, self.lanes, xi)?;
        }
        let preview = match reference {
            Reference::Constant(v) => Preview::Constant(v),
            Reference::Preview => Preview::Shared(samples),
            Reference::Batch => Preview::of_batch(samples, reference_shape, self.lanes, self.r)?,
        };
        let Core { law, estimator } = core;
        if let Some(estimator) = estimator.as_mut() {
            if !eta.is_empty() {
                return Err(crate::Error::Mismatch(
                    "eta is estimated: a law bound with an estimator steps with the measurement \
                     alone, step(y, reference=...)"
                        .to_owned(),
                )
                .into());
            }
            // The buffered `xi` holds the measurements y.
            let result = estimator.step(law, xi, preview, u, Interrupt::NEVER);
            raise_callback_errors(self.plant.bind(py).get(), None)?;
            return Ok(result?);
        }
        // A step of more work than a chunk may take long: it answers Ctrl-C, and other
        // Python threads run meanwhile (a PythonPlant's callables take the GIL back for
        // each call, as in `simulate`).
        let result = if law.step_cost() > POLL_LANE_STEPS {
            let signals = SignalCheck::new();
            let stop = || signals.stop();
            let (xi, eta) = (&*xi, &*eta);
            let result = py.detach(|| law.step_until(xi, eta, preview, u, Interrupt::new(&stop)));
            if let Some(err) = signals.take() {
                return Err(err);
            }
            result
        } else {
            law.step(xi, eta, preview, u)
        };
        raise_callback_errors(self.plant.bind(py).get(), None)?;
        Ok(result?)
    }

    /// Checkpoints hold the law's memory, not a filter's estimate and covariance: a law
    /// with an estimator refuses them rather than continue from half its state.
    fn without_estimator(&self, what: &str) -> PyResult<()> {
        match self.estimator {
            None => Ok(()),
            Some(_) => Err(crate::Error::Mismatch(format!(
                "{what}: checkpoints of a law bound with an estimator are not supported (they \
                 would not hold the filters' estimates and covariances); bind a new law instead"
            ))
            .into()),
        }
    }

    /// The lanes' estimates as a dict: `state` (the model's state), `disturbance` and
    /// `covariance` (of the state, then `d`); per lane stacked when `batch` is set.
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(v) = self.read(
            py,
            |c| c.estimator.as_deref().map(EstimateValues::of),
            |p| p.estimate.clone(),
        ) else {
            return Ok(None);
        };
        let (lanes, n, na) = (self.lanes, v.n, v.na);
        let d = PyDict::new(py);
        let numpy = py.import("numpy")?;
        let shaped = |v: Vec<f64>, shape: Vec<usize>| -> PyResult<Bound<'py, PyAny>> {
            v.into_pyarray(py).reshape(shape).map(Bound::into_any)
        };
        match self.batch {
            None => {
                d.set_item("state", shaped(v.state, vec![n])?)?;
                d.set_item("covariance", shaped(v.covariance, vec![na, na])?)?;
                d.set_item("disturbance", v.disturbance[0])?;
            }
            Some(_) => {
                d.set_item("state", shaped(v.state, vec![lanes, n])?)?;
                d.set_item("covariance", shaped(v.covariance, vec![lanes, na, na])?)?;
                let values: Vec<f64> = v
                    .disturbance
                    .iter()
                    .map(|v| v.unwrap_or(f64::NAN))
                    .collect();
                let has_d = v.disturbance[0].is_some();
                d.set_item(
                    "disturbance",
                    if has_d {
                        Some(numpy.call_method1("asarray", (values,))?)
                    } else {
                        None
                    },
                )?;
            }
        }
        Ok(Some(d))
    }

    /// The law's checkpoint (see `state`), as a reader sees it.
    fn state(&self, py: Python<'_>) -> LawState {
        self.read(py, |c| c.law.state(), |p| p.state.clone())
    }

    /// Steps taken, as a reader sees them.
    fn k(&self, py: Python<'_>) -> u64 {
        self.read(py, |c| c.law.k(), |p| p.state.k)
    }

    /// The last step of every lane (empty before the first), as a reader sees it.
    fn last(&self, py: Python<'_>) -> Vec<ControlStep<f64>> {
        self.read(py, |c| c.law.last().to_vec(), |p| p.state.last.clone())
    }

    /// `reset` (every lane at `k = 0`, an estimator's filters at their prior).
    fn reset(&self, what: &str) -> PyResult<()> {
        let mut core = self.core(what)?;
        core.law.reset();
        if let Some(e) = core.estimator.as_mut() {
            e.reset();
        }
        Ok(())
    }

    /// `set_state`: the dict is read before the law is claimed (reading it runs Python).
    fn set_state(&self, what: &str, state: &Bound<'_, PyAny>) -> PyResult<()> {
        self.without_estimator(what)?;
        let state = state_from(state)?;
        Ok(self.core(what)?.law.set_state(&state)?)
    }

    fn reduce<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let rebuild = py.import("smpc_rs._pickle")?.getattr("rebuild_law")?;
        let args = PyTuple::new(
            py,
            [
                self.controller.bind(py).clone(),
                self.model.bind(py).clone(),
                self.batch.into_pyobject(py)?,
                state_dict(py, self.state(py))?.into_any(),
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
            self.k(py)
        ))
    }
}

/// `controller.bind(model, batch)`: a `BoundLaw`, or a `BatchLaw` of `batch` lanes.
pub(super) fn bind<'py>(
    controller: &Bound<'py, PyAny>,
    core: BuiltinController,
    model: &Bound<'py, PyAny>,
    batch: Option<&Bound<'py, PyAny>>,
    estimator: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let py = controller.py();
    match batch {
        None => Ok(Bound::new(
            py,
            BoundLaw {
                inner: Binding::new(controller, core, model, None, estimator)?,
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
                    inner: Binding::new(controller, core, model, Some(lanes), estimator)?,
                },
            )?
            .into_any())
        }
    }
}
