//! The values a controller parameter can take, for code that handles every
//! controller's parameters alike (the Python `params` dict, `repr`, pickling).

use std::fmt;

/// One parameter's value.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// A number (`gamma`, `q`, ...).
    Real(f64),
    /// A vector of numbers (`lam`).
    Reals(Vec<f64>),
    /// A number that may be absent (`u_min`, `phi`, ...).
    Optional(Option<f64>),
    /// A whole number (`horizon`).
    Integer(i64),
}

impl From<f64> for ParamValue {
    fn from(v: f64) -> Self {
        ParamValue::Real(v)
    }
}

impl From<Vec<f64>> for ParamValue {
    fn from(v: Vec<f64>) -> Self {
        ParamValue::Reals(v)
    }
}

impl From<i64> for ParamValue {
    fn from(v: i64) -> Self {
        ParamValue::Integer(v)
    }
}

impl From<Option<f64>> for ParamValue {
    fn from(v: Option<f64>) -> Self {
        ParamValue::Optional(v)
    }
}

impl fmt::Display for ParamValue {
    /// As Python writes it: `0.5`, `[-0.5]`, `None`, `3`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamValue::Real(v) | ParamValue::Optional(Some(v)) => write!(f, "{v:?}"),
            ParamValue::Reals(v) => write!(f, "{v:?}"),
            ParamValue::Optional(None) => write!(f, "None"),
            ParamValue::Integer(v) => write!(f, "{v}"),
        }
    }
}
