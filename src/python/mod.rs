//! pyo3 bindings (`smpc_rs._core`): argument conversion, numpy in and out, and
//! running the core with the GIL released. No control logic lives here.

mod classes;
mod error;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::sim::{simulate as run, RunConfig, Signal};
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

/// One closed-loop run; returns a dict of numpy arrays (see `smpc_rs.simulate`).
#[pyfunction]
#[pyo3(signature = (plant, controller, steps, reference, disturbance, x0, eta0 = None, model = None))]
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
) -> PyResult<Bound<'py, PyDict>> {
    if steps < 1 {
        return Err(PyValueError::new_err(format!(
            "steps must be an integer >= 1, got {steps}"
        )));
    }
    let cfg = RunConfig {
        steps: steps as usize,
        reference: reference.signal("reference")?,
        disturbance: disturbance.signal("disturbance")?,
        x0: contiguous("x0", &x0)?,
        eta0: eta0.as_ref().map(|a| contiguous("eta0", a)).transpose()?,
    };
    let plant = &plant.inner;
    let model = model.as_ref().map_or(plant, |m| &m.inner);
    let ctrl = &controller.inner;
    let tr = py.detach(|| run(plant, model, ctrl, &cfg))?;

    let out = PyDict::new(py);
    let matrix = |v: Vec<f64>, cols: usize| {
        Array2::from_shape_vec((tr.steps, cols), v)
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
    m.add_function(wrap_pyfunction!(default_params, m)?)?;
    m.add("PLANT_KINDS", crate::plant::BuiltinPlant::KINDS.to_vec())?;
    Ok(())
}
