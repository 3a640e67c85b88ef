//! The core error type. Every message names the offending argument and what is
//! allowed, because it reaches users verbatim. The bindings map each variant to a
//! class of `smpc_rs.exceptions` in one place, `python/error.rs`: the configuration
//! errors to `ParameterError`, `ExpressionError` and `MismatchError` (all
//! `ValueError`s), `OutOfMemory` to `MemoryError`, `Interrupted` to `KeyboardInterrupt`,
//! `Internal` to `InternalError` (a `RuntimeError`: a bug).

use thiserror::Error as ThisError;

/// Everything that can be wrong with a configuration before a run starts, and the
/// few failures that are not the caller's (`Resource`, `OutOfMemory`, `Interrupted`,
/// `Internal`).
/// (A run that goes non-finite is not an error: it is flagged in its result.)
#[derive(Debug, Clone, PartialEq, ThisError)]
pub enum Error {
    /// A scalar outside its allowed range (or not finite).
    #[error("{name} must be {allowed}, got {got}")]
    OutOfRange {
        /// The argument, as the user wrote it (`gamma`, `ShipCourse.T`).
        name: String,
        /// The allowed range, as a phrase (`in the open interval (-1, 1)`).
        allowed: String,
        /// The value given.
        got: Number,
    },
    /// A value that is not a number outside a range but none of the allowed ones
    /// (a name the plant does not have, a name given twice).
    #[error("{name} must be {allowed}, got {got}")]
    Invalid {
        /// The argument.
        name: String,
        /// The allowed values, as a phrase.
        allowed: String,
        /// The value given, as text.
        got: String,
    },
    /// A name that is none of the allowed ones (a misspelt key): as [`Error::Invalid`],
    /// the message ending with the closest of `names` ([`crate::suggest`]).
    #[error(
        "{name} must be {allowed}, got {}{}",
        quoted(.got),
        crate::suggest::did_you_mean(.got, .names)
    )]
    UnknownName {
        /// The argument (`uncertainty`).
        name: String,
        /// The allowed names, as a phrase that lists them.
        allowed: String,
        /// The name given.
        got: String,
        /// The allowed names.
        names: Vec<String>,
    },
    /// An array of the wrong length.
    #[error("{name} has length {got}, but {expected}")]
    Length {
        /// The array.
        name: String,
        /// What its length must be and why, as a phrase (the message's second half).
        expected: String,
        /// Its actual length.
        got: usize,
    },
    /// An array holding NaN or infinity.
    #[error("{name} must be finite, but entry {index} is {value}")]
    NonFinite {
        /// The array.
        name: String,
        /// The first non-finite entry (0-based).
        index: usize,
        /// That entry's value (NaN or infinite).
        value: f64,
    },
    /// `Lambda` whose polynomial `H(z)` of eq. (3) is not Schur. The message shortens
    /// a long `lam`; the field keeps it whole.
    #[error(
        "lam = {} gives H(z) = {poly}, which is not Schur: {root}, but every root must \
         lie strictly inside the unit circle (|z| < 1)",
        crate::surface::shown(.lam)
    )]
    NotSchur {
        /// The rejected `Lambda = [lambda_1 ... lambda_{r-1}]`, every entry.
        lam: Vec<f64>,
        /// `H(z)` written out (the middle terms elided for a long `lam`).
        poly: String,
        /// The clause naming the largest root and its modulus, or saying why no root
        /// was located (degree above the root finder's limit, no convergence).
        root: String,
    },
    /// A parameter name the plant does not have.
    #[error(
        "{plant} has no parameter {name:?}; its parameters are {allowed}{}",
        crate::suggest::did_you_mean_listed(.name, .allowed)
    )]
    UnknownParameter {
        /// The plant's kind (`ShipCourse`, `Expression`, `PythonPlant`).
        plant: String,
        /// The name asked for.
        name: String,
        /// The plant's parameter names, comma-separated.
        allowed: String,
    },
    /// A plant kind that does not exist.
    #[error(
        "unknown plant kind {kind:?}; the built-in plants are {allowed}{}",
        crate::suggest::did_you_mean_listed(.kind, .allowed)
    )]
    UnknownPlant {
        /// The kind asked for.
        kind: String,
        /// The built-in kinds, comma-separated.
        allowed: String,
    },
    /// An expression of a user-defined plant that does not parse or names unknown things.
    /// The message shows a long source as a window around `position`; the field keeps
    /// it whole, so that `position` indexes it.
    #[error(
        "{name} = {:?}: at position {position}: {problem}",
        crate::expr::excerpt(.text, *.position)
    )]
    Expression {
        /// Which expression (`f`, `g`, `p[0]`, `dgain`).
        name: String,
        /// The source, whole.
        text: String,
        /// Where the problem is: a character index (0-based) into `text`.
        position: usize,
        /// What is wrong there (`unknown name "z" (known: ...)`).
        problem: String,
    },
    /// Two objects that must agree in shape do not: plant and model, plant and
    /// controller (`lam` against `r`), a disturbance channel and the plant's states.
    #[error("{0}")]
    Mismatch(String),
    /// A bound law's step whose model gain `g` is zero or not finite: the law divides by
    /// it (the paper assumes `g != 0`). The law's memory is left as it was.
    #[error(
        "the model's input gain g = {g} at {at} is zero or not finite: the law divides by g \
         (the paper assumes g != 0); the law's memory is unchanged"
    )]
    InvalidGain {
        /// The gain.
        g: f64,
        /// Where: the state (and lane) of the step.
        at: String,
    },
    /// A bound law's step whose input came out NaN or infinite (an overflow in the model's
    /// `f` or the reference). The law's memory is left as it was.
    #[error("the law's input u = {u} at {at} is not finite; the law's memory is unchanged")]
    NonFiniteInput {
        /// The input.
        u: f64,
        /// Where: the state (and lane) of the step.
        at: String,
    },
    /// The operating system refused what a study needs (its worker threads).
    #[error("{0}")]
    Resource(String),
    /// A buffer sized by the request (runs, steps, recorded runs, lanes) that could not
    /// be allocated ([`crate::memory`]).
    #[error(
        "{what} needs {bytes} bytes ({:.1} GiB), which could not be allocated",
        *.bytes as f64 / (1u64 << 30) as f64
    )]
    OutOfMemory {
        /// What was asked, as a phrase naming the arguments (`runs = 20000000`).
        what: String,
        /// All the request needs.
        bytes: u128,
    },
    /// Stopped by an [`crate::interrupt::Interrupt`] before the end; nothing is kept.
    #[error("interrupted before the end")]
    Interrupted,
    /// A broken invariant or a worker that died: never the caller's fault.
    #[error("internal error: {0}; this is a bug in smpc_rs, please report it")]
    Internal(String),
}

/// The crate's result type: every fallible function fails with an [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// The value an [`Error::OutOfRange`] reports, as given: an integer argument (a run
/// index, a count) exactly, a real one as [`number`] shows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Number {
    /// An integer argument (wide enough for every `u64` and `i64`).
    Integer(i128),
    /// A real argument.
    Real(f64),
}

impl std::fmt::Display for Number {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Number::Integer(i) => write!(f, "{i}"),
            Number::Real(v) => write!(f, "{}", number(*v)),
        }
    }
}

impl From<f64> for Number {
    fn from(v: f64) -> Self {
        Number::Real(v)
    }
}

/// Integer arguments, converted without loss.
macro_rules! integer_numbers {
    ($($t:ty),+) => {
        $(impl From<$t> for Number {
            fn from(i: $t) -> Self {
                Number::Integer(i128::from(i))
            }
        })+
    };
}
integer_numbers!(u64, i64, u32, i32);

impl From<usize> for Number {
    fn from(i: usize) -> Self {
        // `usize` is at most 64 bits on every supported target.
        Number::Integer(i as i128)
    }
}

impl Error {
    /// `name must be allowed, got got`; an integer `got` prints exactly.
    pub(crate) fn out_of_range(name: &str, allowed: &str, got: impl Into<Number>) -> Self {
        Error::OutOfRange {
            name: name.to_owned(),
            allowed: allowed.to_owned(),
            got: got.into(),
        }
    }
}

/// A user's name (of a parameter, a variable, a function) quoted for a message, cut to
/// its first 24 characters when longer than 40 (a message must stay short whatever the input).
pub(crate) fn quoted(name: &str) -> String {
    let len = name.chars().count();
    if len <= 40 {
        format!("{name:?}")
    } else {
        let head: String = name.chars().take(24).collect();
        format!("{head:?}... ({len} characters)")
    }
}

/// `v` as messages show it: plain decimals at moderate magnitudes (`0.1`, `1.5`, `30`),
/// exponent notation beyond them (`1e308`, `5e-324`, whose plain forms run to hundreds
/// of digits), as Python's `repr` switches.
pub(crate) fn number(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() || (1e-5..1e16).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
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

/// An array's shape as numpy prints it: `(3,)`, `(2, 3)`, `()`.
pub(crate) fn shape_text(dims: &[usize]) -> String {
    match dims {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            dims.iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_names_are_cut_in_messages() {
        assert_eq!(quoted("k1"), "\"k1\"");
        assert_eq!(quoted(&"x".repeat(40)), format!("{:?}", "x".repeat(40)));
        assert_eq!(
            quoted(&"ab".repeat(1000)),
            format!("{:?}... (2000 characters)", "ab".repeat(12))
        );
    }

    #[test]
    fn messages_name_the_argument_and_an_internal_error_asks_for_a_report() {
        let got = Error::out_of_range("gamma", "in the open interval (-1, 1)", 1.5).to_string();
        assert_eq!(got, "gamma must be in the open interval (-1, 1), got 1.5");
        // Extreme values in exponent notation (Rust's plain form of 1e308 has 309 digits).
        let shown: Vec<String> = [1e308, -5e-324, 1e16, 9.9e15, 1e-5, 9e-6, 0.0, f64::NAN]
            .into_iter()
            .map(number)
            .collect();
        assert_eq!(
            shown,
            [
                "1e308",
                "-5e-324",
                "1e16",
                "9900000000000000",
                "0.00001",
                "9e-6",
                "0",
                "NaN"
            ]
        );
        // Integers print exactly, past 2^53 too (as f64, u64::MAX printed 18446744073709552000).
        let got = Error::out_of_range("first_run", "such that ...", u64::MAX).to_string();
        assert_eq!(
            got,
            "first_run must be such that ..., got 18446744073709551615"
        );
        let got = Error::out_of_range("steps", "an integer >= 1", i64::MIN).to_string();
        assert_eq!(
            got,
            "steps must be an integer >= 1, got -9223372036854775808"
        );
        assert_eq!(Number::from(0usize).to_string(), "0");
        assert_eq!(Number::from(0.0).to_string(), "0");
        assert_eq!(Number::from(f64::NAN).to_string(), "NaN");
        let invalid = Error::Invalid {
            name: "uncertainty".into(),
            allowed: "parameters of ShipCourse (ts, T, K, alpha)".into(),
            got: "\"Q\"".into(),
        };
        assert_eq!(
            invalid.to_string(),
            "uncertainty must be parameters of ShipCourse (ts, T, K, alpha), got \"Q\""
        );
        assert_eq!(
            Error::Internal("the Monte Carlo worker stopped".into()).to_string(),
            "internal error: the Monte Carlo worker stopped; this is a bug in smpc_rs, please report it"
        );
    }
}
