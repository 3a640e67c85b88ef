//! Sliding-mode predictive control (SMPC) for discrete-time uncertain nonlinear
//! SISO systems in normal form with internal dynamics.
//!
//! The data path: validated configuration ([`plant`], [`surface`], [`control`],
//! [`scenario`]) -> one lock-step engine ([`engine`]) -> arrays, for one run
//! ([`sim`]) or many ([`montecarlo`]). Equation numbers refer to the seed paper
//! (Control Theory & Applications 29(12), 2012, pp. 1651-1656).
//!
//! The pyo3 bindings live in `python` behind the `python` cargo feature, so the
//! core builds, tests and benchmarks without libpython.

#![warn(missing_docs)]

pub mod control;
pub(crate) mod cpu;
pub mod disturbance;
pub mod engine;
pub mod error;
pub mod estimation;
pub mod expr;
pub mod fastmath;
pub mod interrupt;
pub mod lanes;
pub mod memory;
pub mod metrics;
pub mod montecarlo;
pub mod plant;
pub mod random;
pub mod scenario;
pub mod sim;
pub mod step_api;
pub mod suggest;
pub mod surface;
pub mod uncertainty;

#[cfg(feature = "python")]
mod python;

pub use control::{Smpc, SmpcMemory, SmpcPaper};
pub use engine::{DivergenceReason, RunMetrics, Trajectory};
pub use error::{Error, Result};
pub use plant::{BuiltinPlant, InternalBenchmark, Manipulator, Plant, ShipCourse};
pub use scenario::{Scenario, Signal};
pub use sim::{simulate, RunConfig};
pub use surface::SlidingSurface;
