//! State estimation from the measured output (`docs/theory.md`, section 15): an extended
//! Kalman filter over a plant's own coordinates, with exact Jacobians by forward-mode
//! automatic differentiation of the plant's equations.

mod covariance;
pub mod dual;
mod ekf;
mod lanes;
mod transition;

#[cfg(test)]
mod tests;

pub use covariance::covariance;
pub use dual::Dual;
pub use ekf::{Ekf, EkfConfig};
pub use lanes::LaneFilters;
pub use transition::Transition;
