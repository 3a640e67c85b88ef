//! pyo3 bindings (`smpc_rs._core`): argument conversion, numpy in and out, and
//! running the core with the GIL released. No control logic lives here.

mod callbacks;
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

use crate::control::Controller;
use crate::engine::{DivergenceReason, RunMetrics, Study, Trajectory};
use crate::metrics::trajectory_metrics as accumulate_metrics;
use crate::montecarlo::{monte_carlo as run_monte_carlo, MonteCarloOutput, RunControl};
use crate::scenario::{Scenario, Signal};
use crate::sim::{simulate as run, RunConfig};
use classes::{PyPlant, PyReachingLaw, PySmpc};

/// Any of the controllers; the engine is monomorphised for each.
#[derive(FromPyObject)]
enum AnyController<'py> {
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

/// Checks up front that the result buffers can be allocated, so that an absurd `steps`
/// or `runs` is a `MemoryError` naming them rather than an abort of the interpreter.
/// `per_run` and `per_step` are bytes per run and per recorded step.
fn reserve_check(what: &str, count: usize, bytes_each: usize) -> PyResult<()> {
    let too_big = || {
        pyo3::exceptions::PyMemoryError::new_err(format!(
            "{what} = {count} needs about {:.1} GiB for its results, which could not be allocated",
            count as f64 * bytes_each as f64 / (1u64 << 30) as f64
        ))
    };
    let bytes = count.checked_mul(bytes_each).ok_or_else(too_big)?;
    let mut probe: Vec<u8> = Vec::new();
    probe.try_reserve_exact(bytes).map_err(|_| too_big())
}

/// Bytes of one recorded step: `y, u, s, s_bar, y_ref, d` plus `xi` and `eta`.
fn bytes_per_step(plant: &crate::plant::BuiltinPlant) -> usize {
    use crate::plant::Plant;
    8 * (6 + Plant::<f64>::r(plant) + Plant::<f64>::eta_dim(plant))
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

/// A row-major buffer as a `(rows, cols)` array (moved, not copied).
fn matrix(rows: usize, cols: usize, v: Vec<f64>) -> PyResult<Array2<f64>> {
    let len = v.len();
    Array2::from_shape_vec((rows, cols), v).map_err(|_| {
        pyo3::exceptions::PyRuntimeError::new_err(format!(
            "internal error: a buffer of {len} values cannot have shape ({rows}, {cols}); please report it"
        ))
    })
}

/// A recorded run as a dict of numpy arrays (the fields of `SimulationResult`).
fn trajectory_dict<'py>(py: Python<'py>, tr: Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("x", matrix(tr.steps, tr.r, tr.x)?.into_pyarray(py))?;
    out.set_item(
        "eta",
        matrix(tr.steps, tr.eta_dim, tr.eta)?.into_pyarray(py),
    )?;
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
    controller: AnyController<'py>,
    steps: i64,
    reference: SignalArg<'py>,
    disturbance: SignalArg<'py>,
    x0: PyReadonlyArray1<'py, f64>,
    eta0: Option<PyReadonlyArray1<'py, f64>>,
    model: Option<PyRef<'py, PyPlant>>,
    divergence_threshold: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let steps = positive_steps(steps)?;
    reserve_check("steps", steps, bytes_per_step(&plant.inner))?;
    let cfg = RunConfig {
        steps,
        reference: reference.signal("reference")?,
        disturbance: disturbance.signal("disturbance")?,
        x0: contiguous("x0", &x0)?,
        eta0: eta0.as_ref().map(|a| contiguous("eta0", a)).transpose()?,
        threshold: divergence_threshold,
    };
    let (plant_ref, model_ref) = (&plant, model.as_deref());
    let plant = &plant.inner;
    let model = model.as_ref().map_or(plant, |m| &m.inner);
    let tr = with_controller!(controller, ctrl => py.detach(|| run(plant, model, ctrl, &cfg)));
    raise_callback_errors(plant_ref, model_ref)?;
    trajectory_dict(py, tr?)
}

/// A Monte Carlo study; returns a dict of per-run arrays (see `smpc_rs.monte_carlo`).
#[pyfunction]
#[pyo3(signature = (
    plant, controller, steps, runs, reference, x0, eta0, disturbance, uncertainty, measurement_noise,
    x0_spread, eta0_spread, seed, first_run, threads, transient, divergence_threshold, record, model,
    hf_cutoff = crate::sim::DEFAULT_HF_CUTOFF, progress = None
))]
#[allow(clippy::too_many_arguments)]
fn monte_carlo<'py>(
    py: Python<'py>,
    plant: PyRef<'py, PyPlant>,
    controller: AnyController<'py>,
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
    hf_cutoff: f64,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (plant_ref, model_ref) = (&plant, model.as_deref());
    let plant = &plant.inner;
    let model = model.as_ref().map_or(plant, |m| &m.inner);
    let steps = positive_steps(steps)?;
    let per_run = std::mem::size_of::<RunMetrics>() + 8 * plant.param_names().len().max(1);
    reserve_check("runs", runs, per_run)?;
    reserve_check(
        "steps x len(record)",
        steps.saturating_mul(record.len()),
        bytes_per_step(plant),
    )?;
    let scenario = Scenario {
        steps,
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
        hf_cutoff,
    };
    let out = with_controller!(controller, ctrl => {
        let study = Study { plant, model, controller: ctrl, scenario: &scenario };
        run_study(py, &study, first_run, runs, &record, threads, progress.as_ref())
    });
    raise_callback_errors(plant_ref, model_ref)?;
    let out = out?;
    let n_runs = out.metrics.len();
    let dict = metrics_dict(py, &out.metrics)?;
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
    dict.set_item(
        "params",
        matrix(n_runs, n_params, out.params)?.into_pyarray(py),
    )?;
    dict.set_item("param_names", plant.param_names().to_vec())?;
    let trajectories = PyList::empty(py);
    for (run, tr) in out.trajectories {
        trajectories.append((run, trajectory_dict(py, tr)?))?;
    }
    dict.set_item("trajectories", trajectories)?;
    Ok(dict)
}

/// Re-raises an exception a `PythonPlant` callable raised during the run.
fn raise_callback_errors(plant: &PyPlant, model: Option<&PyPlant>) -> PyResult<()> {
    plant.take_error()?;
    model.map_or(Ok(()), PyPlant::take_error)
}

/// The per-run metric columns, in the order `metrics_dict` fills them (exported to
/// Python as `_core.METRIC_NAMES`).
const METRIC_NAMES: [&str; 10] = [
    "rms_error",
    "max_abs_error",
    "max_abs_s",
    "tv_u",
    "effort",
    "max_abs_u",
    "max_abs_eta",
    "du_sign_changes",
    "rms_du",
    "hf_share",
];

/// The metric columns of a study, one array per metric, filled in one pass over the
/// runs (a column at a time through function pointers cost ~10x more: 0.2 ms of a
/// 20,000-run study).
fn metrics_dict<'py>(py: Python<'py>, metrics: &[RunMetrics]) -> PyResult<Bound<'py, PyDict>> {
    let mut columns: [Vec<f64>; 10] = std::array::from_fn(|_| Vec::with_capacity(metrics.len()));
    for m in metrics {
        let row = [
            m.rms_error,
            m.max_abs_error,
            m.max_abs_s,
            m.tv_u,
            m.effort,
            m.max_abs_u,
            m.max_abs_eta,
            m.du_sign_changes,
            m.rms_du,
            m.hf_share,
        ];
        for (column, v) in columns.iter_mut().zip(row) {
            column.push(v);
        }
    }
    let dict = PyDict::new(py);
    for (name, column) in METRIC_NAMES.into_iter().zip(columns) {
        dict.set_item(name, PyArray1::from_vec(py, column))?;
    }
    Ok(dict)
}

/// Runs a study on the pool while this (the main) thread, GIL released, wakes every
/// 50 ms to check for Ctrl-C and to feed the progress callback.
fn run_study<C: Controller + Sync>(
    py: Python<'_>,
    study: &Study<C>,
    first_run: u64,
    runs: usize,
    record: &[u64],
    threads: Option<usize>,
    progress: Option<&Py<PyAny>>,
) -> PyResult<MonteCarloOutput> {
    let control = RunControl::default();

    let mut interrupt: Option<PyErr> = None;
    let result = py.detach(|| {
        std::thread::scope(|scope| {
            let (tx, rx) = mpsc::channel();
            let control = &control;
            scope.spawn(move || {
                let _ = tx.send(run_monte_carlo(
                    study, first_run, runs, record, threads, control,
                ));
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
                    if let Some(cb) = progress {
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
    if let Some(cb) = progress {
        cb.call1(py, (out.metrics.len() as u64,))?;
    }
    Ok(out)
}

/// The metrics of one recorded run, by the same accumulator the studies use.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn trajectory_metrics<'py>(
    py: Python<'py>,
    y: PyReadonlyArray1<'py, f64>,
    y_ref: PyReadonlyArray1<'py, f64>,
    s: PyReadonlyArray1<'py, f64>,
    u: PyReadonlyArray1<'py, f64>,
    eta: PyReadonlyArray1<'py, f64>,
    eta_dim: usize,
    transient: usize,
    hf_cutoff: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let (y, y_ref, s, u, eta) = (
        contiguous("y", &y)?,
        contiguous("y_ref", &y_ref)?,
        contiguous("s", &s)?,
        contiguous("u", &u)?,
        contiguous("eta", &eta)?,
    );
    let n = y.len();
    if n == 0 || y_ref.len() != n || s.len() != n || u.len() != n || eta.len() != n * eta_dim {
        return Err(PyValueError::new_err(
            "y, y_ref, s, u must have one entry per step and eta one row per step",
        ));
    }
    if transient >= n {
        return Err(PyValueError::new_err(format!(
            "transient must be an integer in [0, steps) = [0, {n}), got {transient}"
        )));
    }
    if !(hf_cutoff > 0.0 && hf_cutoff < 0.5) {
        return Err(PyValueError::new_err(format!(
            "hf_cutoff must be in (0, 0.5) cycles per step, got {hf_cutoff}"
        )));
    }
    let m = RunMetrics::from(accumulate_metrics(
        y, y_ref, s, u, eta, eta_dim, transient, hf_cutoff,
    ));
    metrics_dict(py, &[m])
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
    m.add_class::<PyReachingLaw>()?;
    m.add_function(wrap_pyfunction!(trajectory_metrics, m)?)?;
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
    m.add("METRIC_NAMES", METRIC_NAMES.to_vec())?;
    Ok(())
}
