//! pyo3 bindings (`smpc_rs._core`): argument conversion, numpy in and out, and
//! running the core with the GIL released. No control logic lives here. One file per
//! core module it binds (`plant`, `control`, `step_api`, `sim`, `montecarlo`, `metrics`),
//! plus the conversions (`args`, `convert`, `specs`, `callbacks`) and the error mapping
//! (`error`).

mod args;
mod callbacks;
mod control;
mod convert;
mod error;
mod estimation;
mod memory;
mod metrics;
mod montecarlo;
mod plant;
mod signals;
mod sim;
mod specs;
mod step_api;

use pyo3::prelude::*;

use crate::engine::DivergenceReason;
use metrics::{trajectory_metrics, METRIC_NAMES};
use montecarlo::monte_carlo;
use plant::PyPlant;
use sim::simulate;

#[pymodule]
#[pyo3(name = "_core")]
fn core_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPlant>()?;
    control::add_classes(m)?;
    m.add_class::<step_api::BoundLaw>()?;
    m.add_class::<step_api::BatchLaw>()?;
    m.add_class::<estimation::PyEkf>()?;
    m.add_function(wrap_pyfunction!(trajectory_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(plant::check_expression, m)?)?;
    m.add_function(wrap_pyfunction!(memory::reserve_py, m)?)?;
    m.add_function(wrap_pyfunction!(args::closest_names, m)?)?;
    m.add_function(wrap_pyfunction!(memory::study_bytes_per_run_py, m)?)?;
    // The package version, from Cargo.toml (the one place it is written).
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MAX_STEPS", crate::scenario::MAX_STEPS)?;
    m.add("STEPS_ALLOWED", crate::scenario::STEPS_ALLOWED)?;
    m.add("PLANT_KINDS", crate::plant::BuiltinPlant::KINDS.to_vec())?;
    m.add("PLANT_PARAMS", plant::builtin_models(m.py())?)?;
    m.add("SMPC_RANGES", smpc_ranges(m.py())?)?;
    m.add(
        "CONTROLLER_KINDS",
        crate::control::BuiltinController::KINDS.to_vec(),
    )?;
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

/// The allowed intervals of SMPC's `gamma`, `sigma` and `integral_gain`, as
/// `{name: (lo, hi, lo_closed, hi_closed, description)}` (the Python theory module checks
/// the same ranges as the constructor).
fn smpc_ranges(py: Python<'_>) -> PyResult<Bound<'_, pyo3::types::PyDict>> {
    let dict = pyo3::types::PyDict::new(py);
    for (name, r) in [
        ("gamma", crate::control::GAMMA_RANGE),
        ("sigma", crate::control::SIGMA_RANGE),
        ("integral_gain", crate::control::INTEGRAL_GAIN_RANGE),
    ] {
        dict.set_item(name, (r.lo, r.hi, r.lo_closed, r.hi_closed, r.to_string()))?;
    }
    Ok(dict)
}
