//! The study's specs read straight from the Python objects that describe them: an
//! `smpc_rs.disturbance` process is one [`ProcessArg`] variant, an
//! `smpc_rs.uncertainty` distribution one [`DistributionArg`] variant, their fields
//! the object's attributes (disjoint between the classes, so the first variant that
//! extracts is the object's class). An object that is none of them is an
//! `ArgumentTypeError` naming what is accepted; no kind is matched by name.

use pyo3::intern;
use pyo3::prelude::*;

use super::convert::Floats;
use super::error::wrong_type;
use crate::disturbance::{Channel, Disturbance, Process, Term};
use crate::error::Error;
use crate::plant::BuiltinPlant;
use crate::uncertainty::Uncertainty;

/// The fields of one of the `smpc_rs.disturbance` process classes.
#[derive(FromPyObject)]
enum ProcessArg<'py> {
    Constant {
        value: f64,
    },
    Gaussian {
        mean: f64,
        std: f64,
    },
    Uniform {
        low: f64,
        high: f64,
    },
    Sine {
        amplitude: f64,
        period: f64,
        phase: Option<f64>,
    },
    RandomWalk {
        step_std: f64,
        bound: f64,
    },
    Sequence {
        values: Floats<'py>,
    },
}

impl From<ProcessArg<'_>> for Process {
    fn from(p: ProcessArg<'_>) -> Process {
        match p {
            ProcessArg::Constant { value } => Process::Constant(value),
            ProcessArg::Gaussian { mean, std } => Process::Gaussian { mean, std },
            ProcessArg::Uniform { low, high } => Process::Uniform { low, high },
            ProcessArg::Sine {
                amplitude,
                period,
                phase,
            } => Process::Sine {
                amplitude,
                period,
                phase,
            },
            ProcessArg::RandomWalk { step_std, bound } => Process::RandomWalk { step_std, bound },
            ProcessArg::Sequence { values } => Process::Sequence(values.to_vec()),
        }
    }
}

const PROCESSES: &str =
    "an smpc_rs.disturbance process (Constant, Gaussian, Uniform, Sine, RandomWalk, Sequence)";

/// One term: a process and the `channel` it enters.
pub(super) struct TermArg(Term);

impl<'a, 'py> FromPyObject<'a, 'py> for TermArg {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let process = obj.extract::<ProcessArg<'py>>().map_err(|why| {
            let err = wrong_type("disturbance term", PROCESSES, &obj);
            err.set_cause(obj.py(), Some(why));
            err
        })?;
        let channel = obj.getattr(intern!(obj.py(), "channel"))?;
        Ok(TermArg(Term {
            process: process.into(),
            channel: channel_of(&channel)?,
        }))
    }
}

/// `"matched"`, `("x", i)` or `("eta", i)`, as `smpc_rs.disturbance` spells a channel
/// (the core checks `i` against the plant).
fn channel_of(channel: &Bound<'_, PyAny>) -> PyResult<Channel> {
    if channel.extract::<String>().is_ok_and(|c| c == "matched") {
        return Ok(Channel::Matched);
    }
    match channel.extract::<(String, usize)>() {
        Ok((kind, i)) if kind == "x" => Ok(Channel::Chain(i)),
        Ok((kind, i)) if kind == "eta" => Ok(Channel::Eta(i)),
        _ => Err(Error::Invalid {
            name: "channel".to_owned(),
            allowed: "'matched', ('x', i) or ('eta', i)".to_owned(),
            got: channel.repr()?.to_string(),
        }
        .into()),
    }
}

/// An `smpc_rs.disturbance.Disturbance`: a `Sum` (its `parts`) or a single process.
pub(super) struct DisturbanceArg(pub Disturbance);

impl<'a, 'py> FromPyObject<'a, 'py> for DisturbanceArg {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let terms = match obj.getattr_opt(intern!(obj.py(), "parts"))? {
            Some(parts) => parts.extract::<Vec<TermArg>>()?,
            None => vec![obj.extract::<TermArg>()?],
        };
        Ok(DisturbanceArg(Disturbance {
            terms: terms.into_iter().map(|t| t.0).collect(),
        }))
    }
}

/// The fields of one of the `smpc_rs.uncertainty` distribution classes.
#[derive(FromPyObject)]
enum DistributionArg {
    Uniform { rel: f64 },
    Normal { rel_std: f64 },
    Choice { values: Vec<f64> },
}

/// How one parameter is drawn: an `smpc_rs.uncertainty` distribution.
pub(super) struct UncertaintyArg(Uncertainty);

impl<'a, 'py> FromPyObject<'a, 'py> for UncertaintyArg {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let fields = obj.extract::<DistributionArg>().map_err(|why| {
            let err = wrong_type(
                "uncertainty",
                "a dict of smpc_rs.uncertainty distributions (Uniform, Normal, Choice)",
                &obj,
            );
            err.set_cause(obj.py(), Some(why));
            err
        })?;
        Ok(UncertaintyArg(match fields {
            DistributionArg::Uniform { rel } => Uncertainty::Uniform(rel),
            DistributionArg::Normal { rel_std } => Uncertainty::Normal(rel_std),
            DistributionArg::Choice { values } => Uncertainty::Choice(values),
        }))
    }
}

/// `(parameter name, distribution)` pairs as `(parameter index, distribution)`.
pub(super) fn uncertainty(
    plant: &BuiltinPlant,
    specs: Vec<(String, UncertaintyArg)>,
) -> Result<Vec<(usize, Uncertainty)>, Error> {
    let names = plant.param_names();
    specs
        .into_iter()
        .map(|(name, u)| match names.iter().position(|n| *n == name) {
            Some(index) => Ok((index, u.0)),
            None => Err(Error::UnknownName {
                name: "uncertainty".to_owned(),
                allowed: format!(
                    "keyed by parameters of {} ({})",
                    plant.kind(),
                    names.join(", ")
                ),
                got: name,
                names: names.iter().map(|n| n.to_string()).collect(),
            }),
        })
        .collect()
}
