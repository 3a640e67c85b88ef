//! The closed loop every run goes through: a batch of `L` independent runs advanced
//! in lock-step (structure of arrays). `simulate` is a batch of one run with
//! recording on; Monte Carlo studies are many batches of [`BATCH`] runs.
//!
//! Per step and lane, in this order: measure the state (optionally noisy) and the
//! tracking error; let the controller compute `u(k)` from its model (eqs. (6)-(14));
//! check the state, the model's gain and the input (one test for all lanes, the
//! per-lane scan only when it fires; for a model evaluated per run, a `PythonPlant`,
//! the state is checked before the law, which then evaluates live runs only); disturb:
//! draw the disturbance terms; record the step (the trajectory when recorded, the
//! metrics always); advance the plant by (1).
//! Nothing is allocated inside the loop. The steps run in chunks; between two, an
//! [`crate::interrupt::Interrupt`] may stop the batch.
//!
//! Modules, by job: `result` what a run produces; `study` the study and the per-run
//! draws; `dispatch` the CPU builds; `batch` one batch from draws to results;
//! `instance` which loop instance a plant gets (the ship's own); `step_loop` the
//! loop and its stages; `checks` the per-lane divergence checks; `state` storage
//! of the loop's state.

mod batch;
mod checks;
pub(crate) mod dispatch;
mod estimate;
mod instance;
mod result;
mod state;
mod step_loop;
mod study;
#[cfg(test)]
mod tests;

pub use dispatch::{run_batch, run_batch_until};
pub use result::{core_bytes_per_run, BatchOutput, DivergenceReason, RunMetrics, Trajectory};
pub use study::Study;

/// Runs per batch in Monte Carlo studies: 4 AVX-512 registers per value, so four
/// independent dependency chains per step (more lanes measured slower: more spills).
pub const BATCH: usize = 32;
