//! The core error type. Every message names the offending argument and what is
//! allowed, because it reaches users verbatim (the bindings map it to
//! `ValueError` in one place, `python/error.rs`).

use thiserror::Error as ThisError;

/// Everything that can be wrong with a configuration before a run starts.
/// (A run that goes non-finite is not an error: it is flagged in its result.)
#[derive(Debug, Clone, PartialEq, ThisError)]
pub enum Error {
    /// A scalar outside its allowed range (or not finite).
    #[error("{name} must be {allowed}, got {got}")]
    OutOfRange {
        name: String,
        allowed: String,
        got: f64,
    },
    /// An array of the wrong length.
    #[error("{name} has length {got}, but {expected}")]
    Length {
        name: String,
        expected: String,
        got: usize,
    },
    /// An array holding NaN or infinity.
    #[error("{name} must be finite, but entry {index} is {value}")]
    NonFinite {
        name: String,
        index: usize,
        value: f64,
    },
    /// `Lambda` whose polynomial `H(z)` of eq. (3) is not Schur. `lam` and `poly` are
    /// shortened for long `lam`; `root` names the offending root where it was located.
    #[error(
        "lam = {lam} gives H(z) = {poly}, which is not Schur: {root}, but every root must \
         lie strictly inside the unit circle (|z| < 1)"
    )]
    NotSchur {
        lam: String,
        poly: String,
        root: String,
    },
    /// A parameter name the plant does not have.
    #[error("{plant} has no parameter {name:?}; its parameters are {allowed}")]
    UnknownParameter {
        plant: String,
        name: String,
        allowed: String,
    },
    /// A plant kind that does not exist.
    #[error("unknown plant kind {kind:?}; the built-in plants are {allowed}")]
    UnknownPlant { kind: String, allowed: String },
    /// An expression of a user-defined plant that does not parse or names unknown things.
    #[error("{name} = {text:?}: at position {position}: {problem}")]
    Expression {
        name: String,
        text: String,
        position: usize,
        problem: String,
    },
    /// Two objects that must agree in shape do not (e.g. plant and model).
    #[error("{0}")]
    Mismatch(String),
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub(crate) fn out_of_range(name: &str, allowed: &str, got: f64) -> Self {
        Error::OutOfRange {
            name: name.to_owned(),
            allowed: allowed.to_owned(),
            got,
        }
    }
}

/// Checks that `value` is finite, naming it in the error.
pub(crate) fn finite(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::out_of_range(name, "a finite number", value))
    }
}

/// Checks that every entry of `values` is finite, naming the first bad entry.
pub(crate) fn all_finite(name: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(Error::NonFinite {
            name: name.to_owned(),
            index,
            value: values[index],
        }),
    }
}
