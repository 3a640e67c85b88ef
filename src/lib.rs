//! Sliding-mode predictive control (SMPC) for discrete-time uncertain nonlinear
//! SISO systems in normal form with internal dynamics.
//!
//! The data path: validated configuration ([`plant`], [`surface`], [`control`])
//! -> one closed loop ([`sim`]) -> arrays. Equation numbers refer to the seed
//! paper (Control Theory & Applications 29(12), 2012, pp. 1651-1656).
//!
//! The pyo3 bindings live in `python` behind the `python` cargo feature, so the
//! core builds, tests and benchmarks without libpython.

pub mod control;
pub mod error;
pub mod plant;
pub mod sim;
pub mod surface;

#[cfg(feature = "python")]
mod python;

pub use control::{Smpc, SmpcMemory};
pub use error::{Error, Result};
pub use plant::{BuiltinPlant, InternalBenchmark, Manipulator, Plant, ShipCourse};
pub use sim::{simulate, DivergenceReason, RunConfig, Signal, Trajectory};
pub use surface::SlidingSurface;
