//! pyo3 bindings (`smpc_rs._core`): argument conversion, numpy in and out, and
//! running the core with the GIL released. No control logic lives here. One file per
//! core module it binds (`plant`, `control`, `sim`, `montecarlo`, `metrics`), plus the
//! conversions (`convert`, `specs`, `callbacks`) and the error mapping (`error`).

mod callbacks;
mod control;
mod convert;
mod error;
mod metrics;
mod montecarlo;
mod plant;
mod sim;
mod specs;

use pyo3::prelude::*;

use crate::engine::DivergenceReason;
use control::{PyReachingLaw, PySmpc};
use metrics::{trajectory_metrics, METRIC_NAMES};
use montecarlo::monte_carlo;
use plant::{default_params, PyPlant};
use sim::simulate;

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
