//! pyo3 bindings (`smpc_rs._core`): argument conversion, numpy in and out, and
//! running the core with the GIL released. No control logic lives here.

mod classes;
mod error;
mod specs;

use std::sync::atomic::Ordering;
use std::sync::mpsc;
use std::time::Duration;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::engine::{DivergenceReason, Study, Trajectory};
use crate::montecarlo::{monte_carlo as run_monte_carlo, RunControl};
use crate::scenario::{Scenario, Signal};
use crate::sim::{simulate as run, RunConfig};
use classes::{PyPlant, PySmpc};

/// A float (constant) or a float64 1-D array (samples by step).
#[derive(FromPyObject)]
enum SignalArg<'py> {
    Samples(PyReadonlyArray1<'py, f64>),
    Constant(f64),
}

fn contiguous<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>) -> PyResult<&'a [f64]> {
    a.as_slice().map_err(|_| {
        PyValueError::new_err(format!("{name} must be a contiguous 1-D float64 array"))
    })
}

impl SignalArg<'_> {
    fn signal(&self, name: &str) -> PyResult<Signal<'_>> {
        Ok(match self {
            SignalArg::Samples(a) => Signal::Samples(contiguous(name, a)?),
            SignalArg::Constant(v) => Signal::Constant(*v),
        })
    }
}

fn positive_steps(steps: i64) -> PyResult<usize> {
    if steps < 1 {
        return Err(PyValueError::new_err(format!(
            "steps must be an integer >= 1, got {steps}"
        )));
    }
    Ok(steps as usize)
}

/// The index of a divergence reason in `DIVERGENCE_REASONS`, -1 for none.
fn reason_code(d: Option<(usize, DivergenceReason)>) -> i8 {
    d.map_or(-1, |(_, why)| {
        DivergenceReason::ALL
            .iter()
            .position(|w| *w == why)
            .unwrap_or(0) as i8
    })
}

/// A recorded run as a dict of numpy arrays (the fields of `SimulationResult`).
fn trajectory_dict<'py>(py: Python<'py>, tr: Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let steps = tr.steps;
    let matrix = |v: Vec<f64>, cols: usize| {
        Array2::from_shape_vec((steps, cols), v)
            .expect("trajectory buffers have shape steps x cols")
    };
    out.set_item("x", matrix(tr.x, tr.r).into_pyarray(py))?;
    out.set_item("eta", matrix(tr.eta, tr.eta_dim).into_pyarray(py))?;
    for (name, series) in [
        ("y", tr.y),
        ("u", tr.u),
        ("s", tr.s),
        ("s_bar", tr.s_bar),
        ("y_ref", tr.y_ref),
        ("d", tr.d),
    ] {
        out.set_item(name, PyArray1::from_vec(py, series))?;
    }
    out.set_item("diverged", tr.divergence.is_some())?;
    out.set_item("diverged_at", tr.divergence.map(|(k, _)| k))?;
    out.set_item(
        "diverged_reason",
        tr.divergence.map(|(_, why)| why.as_str()),
    )?;
    Ok(out)
}

/// One closed-loop run; returns a dict of numpy arrays (see `smpc_rs.simulate`).
#[pyfunction]
#[pyo3(signature = (plant, controller, steps, reference, disturbance, x0, eta0 = None, model = None, divergence_threshold = f64::INFINITY))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    plant: PyRef<'py, PyPlant>,
    controller: PyRef<'py, PySmpc>,
    steps: i64,
    reference: SignalArg<'py>,
    disturbance: SignalArg<'py>,
    x0: PyReadonlyArray1<'py, f64>,
    eta0: Option<PyReadonlyArray1<'py, f64>>,
    model: Option<PyRef<'py, PyPlant>>,
    divergence_threshold: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = RunConfig {
        steps: positive_steps(steps)?,
        reference: reference.signal("reference")?,
        disturbance: disturbance.signal("disturbance")?,
        x0: contiguous("x0", &x0)?,
        eta0: eta0.as_ref().map(|a| contiguous("eta0", a)).transpose()?,
        threshold: divergence_threshold,
    };
    let plant = &plant.inner;
    let model = model.as_ref().map_or(plant, |m| &m.inner);
    let ctrl = &controller.inner;
    let tr = py.detach(|| run(plant, model, ctrl, &cfg))?;
    trajectory_dict(py, tr)
}

/// A Monte Carlo study; returns a dict of per-run arrays (see `smpc_rs.monte_carlo`).
#[pyfunction]
#[pyo3(signature = (
    plant, controller, steps, runs, reference, x0, eta0, disturbance, uncertainty, measurement_noise,
    x0_spread, eta0_spread, seed, first_run, threads, transient, divergence_threshold, record, model,
    progress = None
))]
#[allow(clippy::too_many_arguments)]
fn monte_carlo<'py>(
    py: Python<'py>,
    plant: PyRef<'py, PyPlant>,
    controller: PyRef<'py, PySmpc>,
    steps: i64,
    runs: usize,
    reference: SignalArg<'py>,
    x0: Vec<f64>,
    eta0: Vec<f64>,
    disturbance: Vec<specs::TermSpec>,
    uncertainty: Vec<specs::UncertaintySpec>,
    measurement_noise: f64,
    x0_spread: Vec<f64>,
    eta0_spread: Vec<f64>,
    seed: u64,
    first_run: u64,
    threads: Option<usize>,
    transient: usize,
    divergence_threshold: f64,
    record: Vec<u64>,
    model: Option<PyRef<'py, PyPlant>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let plant = &plant.inner;
    let model = model.as_ref().map_or(plant, |m| &m.inner);
    let scenario = Scenario {
        steps: positive_steps(steps)?,
        reference: reference.signal("reference")?,
        disturbance: specs::disturbance(disturbance)?,
        measurement_noise,
        x0,
        x0_spread,
        eta0,
        eta0_spread,
        uncertainty: specs::uncertainty(plant, uncertainty)?,
        seed,
        transient,
        threshold: divergence_threshold,
    };
    let study = Study {
        plant,
        model,
        controller: &controller.inner,
        scenario: &scenario,
    };
    let control = RunControl::default();

    // Workers run on a rayon pool while this (the main) thread, GIL released, wakes
    // every 50 ms to check for Ctrl-C and to feed the progress callback.
    let mut interrupt: Option<PyErr> = None;
    let result = py.detach(|| {
        std::thread::scope(|scope| {
            let (tx, rx) = mpsc::channel();
            let (study, record, control) = (&study, &record, &control);
            scope.spawn(move || {
                let out = run_monte_carlo(study, first_run, runs, record, threads, control);
                let _ = tx.send(out);
            });
            loop {
                match rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(out) => break out,
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                    Err(mpsc::RecvTimeoutError::Disconnected) => {
                        break Err(crate::Error::Mismatch(
                            "the Monte Carlo worker stopped unexpectedly".into(),
                        ))
                    }
                }
                Python::attach(|py| {
                    if interrupt.is_none() {
                        if let Err(err) = py.check_signals() {
                            control.cancel.store(true, Ordering::Relaxed);
                            interrupt = Some(err);
                        }
                    }
                    if let Some(cb) = &progress {
                        // A failing progress callback must not stop the study.
                        let _ = cb.call1(py, (control.done.load(Ordering::Relaxed),));
                    }
                });
            }
        })
    });
    if let Some(err) = interrupt {
        return Err(err);
    }
    let out = result?;
    if let Some(cb) = &progress {
        cb.call1(py, (out.metrics.len() as u64,))?;
    }

    let dict = PyDict::new(py);
    let column = |f: fn(&crate::engine::RunMetrics) -> f64| {
        PyArray1::from_vec(py, out.metrics.iter().map(f).collect())
    };
    dict.set_item("rms_error", column(|m| m.rms_error))?;
    dict.set_item("max_abs_error", column(|m| m.max_abs_error))?;
    dict.set_item("max_abs_s", column(|m| m.max_abs_s))?;
    dict.set_item("tv_u", column(|m| m.tv_u))?;
    dict.set_item("effort", column(|m| m.effort))?;
    dict.set_item("max_abs_u", column(|m| m.max_abs_u))?;
    dict.set_item("max_abs_eta", column(|m| m.max_abs_eta))?;
    dict.set_item(
        "diverged_at",
        PyArray1::from_vec(
            py,
            out.metrics
                .iter()
                .map(|m| m.divergence.map_or(-1, |(k, _)| k as i64))
                .collect(),
        ),
    )?;
    dict.set_item(
        "reason_code",
        PyArray1::from_vec(
            py,
            out.metrics
                .iter()
                .map(|m| reason_code(m.divergence))
                .collect(),
        ),
    )?;
    let n_params = plant.param_names().len();
    let params = Array2::from_shape_vec((out.metrics.len(), n_params), out.params)
        .expect("params buffer has shape runs x n_params");
    dict.set_item("params", params.into_pyarray(py))?;
    dict.set_item("param_names", plant.param_names().to_vec())?;
    let trajectories = PyList::empty(py);
    for (run, tr) in out.trajectories {
        trajectories.append((run, trajectory_dict(py, tr)?))?;
    }
    dict.set_item("trajectories", trajectories)?;
    Ok(dict)
}

/// The default parameters of a built-in plant kind, in declaration order.
#[pyfunction]
fn default_params<'py>(py: Python<'py>, kind: &str) -> PyResult<Bound<'py, PyDict>> {
    classes::params_dict(py, &crate::plant::BuiltinPlant::new(kind, &[])?)
}

#[pymodule]
#[pyo3(name = "_core")]
fn core_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPlant>()?;
    m.add_class::<PySmpc>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(default_params, m)?)?;
    m.add("PLANT_KINDS", crate::plant::BuiltinPlant::KINDS.to_vec())?;
    m.add(
        "DIVERGENCE_REASONS",
        DivergenceReason::ALL
            .iter()
            .map(|w| w.as_str())
            .collect::<Vec<_>>(),
    )?;
    m.add("BATCH", crate::engine::BATCH)?;
    Ok(())
}
