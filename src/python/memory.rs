//! The up-front memory check of a call: what its results need at their peak, from the
//! measured footprints (`benchmarks/RESULTS.md`), reserved once before the call computes,
//! so that an absurd `runs`, `steps` or `record` is a `MemoryError` naming them at once
//! rather than after the study. (The buffers themselves are allocated fallibly as well.)

use pyo3::prelude::*;

use crate::control::{with_controller, BuiltinController, Controller};
use crate::engine::core_bytes_per_run;
use crate::lanes::Lanes;
use crate::memory::trajectory_bytes_per_step;
use crate::metrics::METRIC_COUNT;
use crate::plant::{BuiltinPlant, ModelSize, Plant};

/// Bytes of the numpy columns `_core.monte_carlo` returns per run: a float per metric,
/// `diverged_at` (int64) and `reason_code` (int8); the parameters come on top.
const COLUMNS: usize = 8 * METRIC_COUNT + 8 + 1;

/// Bytes per run at the peak of a `monte_carlo` call with `plant`, the larger of its two
/// stages: converting (the core's metrics and parameter rows beside the numpy columns made
/// from them) and `smpc_rs.monte_carlo` after it (the columns and the parameter matrix
/// beside the arrays derived from them: `diverged` (bool), the reason codes plus one
/// (int8) and `diverged_reason` (object), and one contiguous copy per parameter); plus
/// 1/64 for what the allocator adds (measured: 0.06 bytes per run).
pub(super) fn study_bytes_per_run(plant: &BuiltinPlant) -> usize {
    let n = plant.param_names().len();
    let converting = core_bytes_per_run(n) + COLUMNS;
    let wrapping = COLUMNS + 8 * n + 1 + 1 + 8 + 8 * n;
    let peak = converting.max(wrapping);
    peak + peak.div_ceil(64)
}

/// Bytes per step of `simulate`: the recorded run, plus the core's copy of a disturbance
/// given as samples.
pub(super) fn simulate_bytes_per_step(plant: &BuiltinPlant, disturbance_samples: bool) -> usize {
    recorded_bytes_per_step(plant) + if disturbance_samples { 8 } else { 0 }
}

/// Bytes per step of a recorded run of `plant`.
pub(super) fn recorded_bytes_per_step(plant: &BuiltinPlant) -> usize {
    trajectory_bytes_per_step(Plant::<f64>::r(plant), Plant::<f64>::eta_dim(plant))
}

/// The law's part of a study beside its results, per thread that runs batches of `L`
/// lanes with `model`: one batch's memory in flight and the law's workspace (the horizon
/// law's plans and QP, about 1.6 MB at N = 256 and 32 lanes; none for the other laws),
/// allocated in the first step.
pub(super) fn law_bytes_per_thread<const L: usize>(
    controller: &BuiltinController,
    model: &BuiltinPlant,
) -> usize {
    let size = ModelSize::of::<f64, _>(model);
    let m = size.eta_dim;
    with_controller!(controller, c => c.memory_heap_bytes::<Lanes<L>>(size) + c.workspace_bytes(m))
}

/// A request's part for the law's buffers on `threads` threads ([`law_bytes_per_thread`]):
/// no part (a count of 0) for a law without them.
pub(super) fn law_part(threads: usize, bytes: usize) -> (&'static str, usize, usize) {
    let threads = if bytes > 0 { threads } else { 0 };
    ("threads (the law's buffers)", threads, bytes)
}

/// Checks that the parts of a request, `(what, count, bytes each)`, can be allocated
/// together (by reserving their sum once); else a `MemoryError` naming them.
pub(super) fn reserve(parts: &[(&str, usize, usize)]) -> PyResult<()> {
    let bytes: u128 = parts
        .iter()
        .map(|&(_, count, each)| count as u128 * each as u128)
        .sum();
    if crate::memory::fits(bytes) {
        return Ok(());
    }
    let asked: Vec<String> = parts
        .iter()
        .filter(|&&(_, count, _)| count > 0)
        .map(|&(what, count, each)| format!("{what} = {count} ({each} bytes each)"))
        .collect();
    let verb = if asked.len() > 1 { "need" } else { "needs" };
    Err(super::error::out_of_memory(format!(
        "{} {verb} about {:.1} GiB for the results, which could not be allocated",
        asked.join(" and "),
        bytes as f64 / (1u64 << 30) as f64
    )))
}

/// `reserve` for Python: the up-front check of `sweep` (whose results outlive its calls).
#[pyfunction]
#[pyo3(name = "reserve")]
pub(super) fn reserve_py(parts: Vec<(String, usize, usize)>) -> PyResult<()> {
    let parts: Vec<(&str, usize, usize)> = parts
        .iter()
        .map(|(what, count, each)| (what.as_str(), *count, *each))
        .collect();
    reserve(&parts)
}

/// The per-run peak of a `monte_carlo` call with `plant` (see [`study_bytes_per_run`]).
#[pyfunction]
#[pyo3(name = "study_bytes_per_run")]
pub(super) fn study_bytes_per_run_py(plant: PyRef<'_, super::plant::PyPlant>) -> usize {
    study_bytes_per_run(&plant.inner)
}
