//! `monte_carlo`: a study on the rayon pool, GIL released, Ctrl-C and progress
//! watched from the calling thread.

use std::any::Any;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::Ordering;
use std::sync::mpsc;

use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::args;
use super::control::AnyController;
use super::convert::{matrix, run_length, SignalArg};
use super::estimation::PyEkf;
use super::memory::{
    law_bytes_per_thread, law_part, recorded_bytes_per_step, reserve, study_bytes_per_run,
};
use super::metrics::{column_of, metrics_dict};
use super::plant::{raise_callback_errors, PyPlant};
use super::signals::CHECK_INTERVAL;
use super::sim::trajectory_dict;
use super::specs;
use crate::control::{with_controller, Controller};
use crate::engine::{DivergenceReason, Study, BATCH};
use crate::metrics::SettlingBand;
use crate::montecarlo::{
    check as check_study, monte_carlo as run_monte_carlo, MonteCarloOutput, RunControl,
};
use crate::scenario::Scenario;

/// The index of a divergence reason in `DIVERGENCE_REASONS`, -1 for none.
pub(super) fn reason_code(d: Option<(usize, DivergenceReason)>) -> i8 {
    d.map_or(-1, |(_, why)| {
        DivergenceReason::ALL
            .iter()
            .position(|w| *w == why)
            .unwrap_or(0) as i8
    })
}

/// A Monte Carlo study; returns a dict of per-run arrays (see `smpc_rs.monte_carlo`,
/// which checks and converts the arguments and passes them by keyword). With
/// `check_only` it makes every check the study makes, then returns an empty dict
/// without running a step (how `smpc_rs.distributed` validates before submitting).
#[pyfunction]
#[pyo3(signature = (
    *, plant, controller, steps, runs, reference, x0, eta0, disturbance, uncertainty,
    measurement_noise, x0_spread, eta0_spread, seed, first_run, threads, transient,
    divergence_threshold, record, hf_cutoff, settling_band = None, settling_band_abs = None,
    model = None, estimator = None, progress = None, check_only = false
))]
#[allow(clippy::too_many_arguments)]
pub(super) fn monte_carlo<'py>(
    py: Python<'py>,
    plant: PyRef<'py, PyPlant>,
    controller: AnyController<'py>,
    steps: i64,
    runs: usize,
    reference: SignalArg<'py>,
    x0: Vec<f64>,
    eta0: Vec<f64>,
    disturbance: specs::DisturbanceArg,
    uncertainty: Vec<(String, specs::UncertaintyArg)>,
    measurement_noise: Bound<'py, PyAny>,
    x0_spread: Vec<f64>,
    eta0_spread: Vec<f64>,
    seed: Bound<'py, PyAny>,
    first_run: u64,
    threads: Option<usize>,
    transient: usize,
    divergence_threshold: Bound<'py, PyAny>,
    record: Vec<u64>,
    hf_cutoff: Bound<'py, PyAny>,
    settling_band: Option<Bound<'py, PyAny>>,
    settling_band_abs: Option<Bound<'py, PyAny>>,
    model: Option<PyRef<'py, PyPlant>>,
    estimator: Option<PyRef<'py, PyEkf>>,
    progress: Option<Py<PyAny>>,
    check_only: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let (plant_ref, model_ref) = (&plant, model.as_deref());
    let plant = &plant.inner;
    let model = model.as_ref().map_or(plant, |m| &m.inner);
    let steps = run_length(steps)?;
    // The scalars as the user gave them, checked here only (one argument layer).
    let measurement_noise = args::real("measurement_noise", &measurement_noise)?;
    let seed = args::unsigned("seed", &seed)?;
    let divergence_threshold = args::real("divergence_threshold", &divergence_threshold)?;
    let hf_cutoff = args::real("hf_cutoff", &hf_cutoff)?;
    let optional =
        |name: &str, ob: Option<Bound<'py, PyAny>>| ob.map(|ob| args::real(name, &ob)).transpose();
    let settling_band = optional("settling_band", settling_band)?;
    let settling_band_abs = optional("settling_band_abs", settling_band_abs)?;
    let law = law_bytes_per_thread::<BATCH>(&controller.builtin(), model);
    reserve(&[
        ("runs", runs, study_bytes_per_run(plant)),
        (
            "steps x len(record)",
            steps.saturating_mul(record.len()),
            recorded_bytes_per_step(plant),
        ),
        law_part(threads.unwrap_or_else(rayon::current_num_threads), law),
    ])?;
    let scenario = Scenario {
        steps,
        reference: reference.signal()?,
        disturbance: disturbance.0,
        measurement_noise,
        estimator: estimator.as_deref().map(PyEkf::ekf),
        x0,
        x0_spread,
        eta0,
        eta0_spread,
        uncertainty: specs::uncertainty(plant, uncertainty)?,
        seed,
        transient,
        threshold: divergence_threshold,
        hf_cutoff,
        settling_band: SettlingBand::from_args(settling_band, settling_band_abs)?,
        ts: plant.sample_time(),
    };
    let out = with_controller!(&controller.builtin(), ctrl => {
        let study = Study { plant, model, controller: ctrl, scenario: &scenario };
        if check_only {
            check_study(&study, first_run, runs, &record, threads)?;
            return Ok(PyDict::new(py));
        }
        run_study(py, &study, first_run, runs, &record, threads, progress.as_ref())
    });
    raise_callback_errors(plant_ref, model_ref)?;
    let out = out?;
    let n_runs = out.metrics.len();
    let dict = metrics_dict(py, &out.metrics)?;
    let (mut diverged_at, mut codes) = (column_of("runs", n_runs)?, column_of("runs", n_runs)?);
    for m in &out.metrics {
        diverged_at.push(m.divergence.map_or(-1, |(k, _)| k as i64));
        codes.push(reason_code(m.divergence));
    }
    dict.set_item("diverged_at", PyArray1::from_vec(py, diverged_at))?;
    dict.set_item("reason_code", PyArray1::from_vec(py, codes))?;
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

/// The text a panic was raised with (`panic!("...")` gives a `&str` or a `String`).
fn panic_message(payload: &(dyn Any + Send)) -> &str {
    payload
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("a panic without a message")
}

/// Runs a study on the pool while this (the main) thread, GIL released, wakes every
/// [`CHECK_INTERVAL`] to check for Ctrl-C (which stops the running batches within a chunk
/// of steps) and to feed the progress callback.
pub(super) fn run_study<C: Controller + Sync>(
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
                // A panic in the engine is a bug: it reaches Python as an InternalError.
                let out = panic::catch_unwind(AssertUnwindSafe(|| {
                    run_monte_carlo(study, first_run, runs, record, threads, control)
                }))
                .unwrap_or_else(|payload| {
                    Err(crate::Error::Internal(format!(
                        "the Monte Carlo worker panicked: {}",
                        panic_message(payload.as_ref())
                    )))
                });
                let _ = tx.send(out);
            });
            loop {
                match rx.recv_timeout(CHECK_INTERVAL) {
                    Ok(out) => break out,
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                    Err(mpsc::RecvTimeoutError::Disconnected) => {
                        break Err(crate::Error::Internal(
                            "the Monte Carlo worker stopped without a result".into(),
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
