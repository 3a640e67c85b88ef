//! Conversion of the Python layer's plain-data specs (disturbance terms,
//! uncertainty) into core types. The Python classes in `smpc_rs.disturbance`
//! and `smpc_rs.uncertainty` produce these tuples; users never build them.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::disturbance::{Channel, Disturbance, Process, Term};
use crate::plant::BuiltinPlant;
use crate::uncertainty::Uncertainty;

/// `(kind, values, channel, index)`.
pub type TermSpec = (String, Vec<f64>, String, usize);
/// `(parameter name, kind, values)`.
pub type UncertaintySpec = (String, String, Vec<f64>);

fn arity(kind: &str, values: &[f64], n: usize) -> PyResult<()> {
    if values.len() == n {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "{kind} takes {n} values, got {}",
            values.len()
        )))
    }
}

pub fn disturbance(terms: Vec<TermSpec>) -> PyResult<Disturbance> {
    let terms = terms
        .into_iter()
        .map(|(kind, v, channel, index)| {
            let process = match kind.as_str() {
                "constant" => arity(&kind, &v, 1).map(|_| Process::Constant(v[0])),
                "gaussian" => arity(&kind, &v, 2).map(|_| Process::Gaussian {
                    mean: v[0],
                    std: v[1],
                }),
                "uniform" => arity(&kind, &v, 2).map(|_| Process::Uniform {
                    low: v[0],
                    high: v[1],
                }),
                "sine" => arity(&kind, &v, 3).map(|_| Process::Sine {
                    amplitude: v[0],
                    period: v[1],
                    phase: Some(v[2]),
                }),
                "sine_random_phase" => arity(&kind, &v, 2).map(|_| Process::Sine {
                    amplitude: v[0],
                    period: v[1],
                    phase: None,
                }),
                "random_walk" => arity(&kind, &v, 2).map(|_| Process::RandomWalk {
                    step_std: v[0],
                    bound: v[1],
                }),
                "sequence" => Ok(Process::Sequence(v)),
                _ => Err(PyValueError::new_err(format!(
                    "unknown disturbance kind {kind:?}"
                ))),
            }?;
            let channel = match channel.as_str() {
                "matched" => Channel::Matched,
                "x" => Channel::Chain(index),
                "eta" => Channel::Eta(index),
                _ => {
                    return Err(PyValueError::new_err(format!(
                        "channel must be 'matched', ('x', i) or ('eta', i), got {channel:?}"
                    )))
                }
            };
            Ok(Term { process, channel })
        })
        .collect::<PyResult<Vec<_>>>()?;
    Ok(Disturbance { terms })
}

pub fn uncertainty(
    plant: &BuiltinPlant,
    specs: Vec<UncertaintySpec>,
) -> PyResult<Vec<(usize, Uncertainty)>> {
    specs
        .into_iter()
        .map(|(name, kind, v)| {
            let index = plant
                .param_names()
                .iter()
                .position(|n| *n == name)
                .ok_or_else(|| {
                    PyValueError::new_err(format!(
                        "uncertainty names {name:?}, but {} has parameters {}",
                        plant.kind(),
                        plant.param_names().join(", ")
                    ))
                })?;
            let u = match kind.as_str() {
                "uniform" => arity(&kind, &v, 1).map(|_| Uncertainty::Uniform(v[0])),
                "normal" => arity(&kind, &v, 1).map(|_| Uncertainty::Normal(v[0])),
                "choice" => Ok(Uncertainty::Choice(v)),
                _ => Err(PyValueError::new_err(format!(
                    "unknown uncertainty kind {kind:?}"
                ))),
            }?;
            Ok((index, u))
        })
        .collect()
}
