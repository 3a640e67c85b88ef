//! SMPC and the laws its parameters select: `controller` (the parameters, surface and
//! limits, and the decision which law runs), `paper` (the law (7)-(14) with the box),
//! `rate` (the law `SMPC(du_max=..)` or `SMPC(rate_weight=..)` runs as) and `horizon`
//! (the law `SMPC(horizon=N > 1)` runs as, on the planner of
//! [`crate::control::planner`]); `offset_free` the disturbance estimate all three add
//! with `integral_gain > 0`.

mod controller;
mod horizon;
mod offset_free;
mod paper;
mod rate;

pub use controller::{Smpc, GAMMA_RANGE, SIGMA_RANGE};
pub use horizon::{SmpcHorizon, SmpcHorizonMemory};
pub use offset_free::{DisturbanceEstimate, INTEGRAL_GAIN_RANGE};
pub use paper::{feedback_correction, SmpcMemory, SmpcPaper};
pub use rate::{SmpcRate, SmpcRateMemory};
