//! Plant uncertainty: each run draws its true plant parameters; the controller
//! keeps the nominal model. Draws are pure functions of `(seed, run, parameter)`.

use crate::error::{Error, Result};
use crate::random::{stream, Rng, PER_RUN};

/// How one parameter `p` is drawn per run.
#[derive(Debug, Clone, PartialEq)]
pub enum Uncertainty {
    /// `p * (1 + rel * U(-1, 1))`.
    Uniform(f64),
    /// `p * (1 + rel_std * N(0, 1))`.
    Normal(f64),
    /// One of the given absolute values, each equally likely.
    Choice(Vec<f64>),
}

impl Uncertainty {
    pub fn validate(&self, param: &str) -> Result<()> {
        let bad = |allowed: &str, got: f64| {
            Err(Error::out_of_range(
                &format!("uncertainty[{param:?}]"),
                allowed,
                got,
            ))
        };
        match self {
            Uncertainty::Uniform(rel) if !(rel.is_finite() && *rel >= 0.0) => {
                bad("a relative half-width >= 0", *rel)
            }
            Uncertainty::Normal(s) if !(s.is_finite() && *s >= 0.0) => {
                bad("a relative standard deviation >= 0", *s)
            }
            Uncertainty::Choice(v) if v.is_empty() => bad("a non-empty list of values", f64::NAN),
            Uncertainty::Choice(v) => {
                crate::error::all_finite(&format!("uncertainty[{param:?}]"), v)
            }
            _ => Ok(()),
        }
    }

    /// Run `run`'s value of the parameter with nominal value `nominal` (index `index`).
    #[inline]
    pub fn draw(&self, nominal: f64, rng: &Rng, run: u64, index: usize) -> f64 {
        let stream = stream::PARAMETER + index as u32;
        match self {
            Uncertainty::Uniform(rel) => {
                nominal * (1.0 + rel * (2.0 * rng.uniform(run, PER_RUN, stream) - 1.0))
            }
            Uncertainty::Normal(rel_std) => {
                nominal * (1.0 + rel_std * rng.normal(run, PER_RUN, stream))
            }
            Uncertainty::Choice(values) => {
                let u = rng.uniform(run, PER_RUN, stream);
                values[((u * values.len() as f64) as usize).min(values.len() - 1)]
            }
        }
    }
}
