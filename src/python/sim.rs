//! `simulate`: one closed-loop run, recorded.

use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::args;
use super::control::AnyController;
use super::convert::{matrix, steps_argument, Floats, SignalArg};
use super::estimation::PyEkf;
use super::memory::{law_bytes_per_thread, law_part, reserve, simulate_bytes_per_step};
use super::plant::{raise_callback_errors, PyPlant};
use super::signals::SignalCheck;
use crate::control::with_controller;
use crate::engine::Trajectory;
use crate::interrupt::Interrupt;
use crate::sim::{simulate_until as run, RunConfig, Sensor};

/// A recorded run as a dict of numpy arrays (the fields of `SimulationResult`).
pub(super) fn trajectory_dict<'py>(
    py: Python<'py>,
    tr: Trajectory,
) -> PyResult<Bound<'py, PyDict>> {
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
        ("y_hat", tr.y_hat),
        ("d_hat", tr.d_hat),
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
#[pyo3(signature = (
    plant, controller, steps, reference, disturbance, x0, eta0, model, divergence_threshold,
    estimator, measurement_noise, seed
))]
#[allow(clippy::too_many_arguments)]
pub(super) fn simulate<'py>(
    py: Python<'py>,
    plant: PyRef<'py, PyPlant>,
    controller: AnyController<'py>,
    steps: Bound<'py, PyAny>,
    reference: SignalArg<'py>,
    disturbance: SignalArg<'py>,
    x0: Floats<'py>,
    eta0: Option<Floats<'py>>,
    model: Option<PyRef<'py, PyPlant>>,
    divergence_threshold: Bound<'py, PyAny>,
    estimator: Option<PyRef<'py, PyEkf>>,
    measurement_noise: Bound<'py, PyAny>,
    seed: Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    // The scalars as the user gave them, checked here only (one argument layer).
    let steps = steps_argument(&steps)?;
    let divergence_threshold = args::real("divergence_threshold", &divergence_threshold)?;
    let measurement_noise = args::real("measurement_noise", &measurement_noise)?;
    let seed = args::unsigned("seed", &seed)?;
    let samples = matches!(disturbance, SignalArg::Samples(_));
    let model_plant = model.as_ref().map_or(&plant.inner, |m| &m.inner);
    let law = law_bytes_per_thread::<1>(&controller.builtin(), model_plant);
    reserve(&[
        (
            "steps",
            steps,
            simulate_bytes_per_step(&plant.inner, samples),
        ),
        law_part(1, law),
    ])?;
    let cfg = RunConfig {
        steps,
        reference: reference.signal()?,
        disturbance: disturbance.signal()?,
        x0: x0.as_slice()?,
        eta0: eta0.as_ref().map(Floats::as_slice).transpose()?,
        threshold: divergence_threshold,
    };
    let (plant_ref, model_ref) = (&plant, model.as_deref());
    let plant = &plant.inner;
    let model = model.as_ref().map_or(plant, |m| &m.inner);
    // Stops at Ctrl-C, and once a Python callable has raised (the run is lost then).
    let signals = SignalCheck::new();
    let callbacks: &PyPlant = plant_ref;
    let stop = || {
        callbacks.callback_failed()
            || model_ref.is_some_and(PyPlant::callback_failed)
            || signals.stop()
    };
    let sensor = Sensor {
        estimator: estimator.as_deref().map(PyEkf::ekf),
        measurement_noise,
        seed,
    };
    let tr = with_controller!(&controller.builtin(), ctrl => {
        py.detach(|| run(plant, model, ctrl, &cfg, sensor, Interrupt::new(&stop)))
    });
    raise_callback_errors(plant_ref, model_ref)?;
    if let Some(err) = signals.take() {
        return Err(err);
    }
    trajectory_dict(py, tr?)
}
