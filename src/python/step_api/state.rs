//! A law's checkpoint as a Python dict (`law.state`, `law.set_state`, pickling): the law it
//! belongs to, `k`, each lane's memory and last step.

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::control::ControlStep;
use crate::error::Error;
use crate::python::args;
use crate::python::error::wrong_type;
use crate::step_api::{LawId, LawState};

/// What a state dict must be, for messages.
const KEYS: &str = "a dict with keys 'law', 'k', 'memory', 'last' (from law.state)";

/// A state dict `{"law", "k", "memory", "last"}` of a law (see `BoundLaw.state`).
pub(super) fn state_dict<'py>(py: Python<'py>, state: LawState) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    if let Some(id) = state.law {
        let law = PyDict::new(py);
        law.set_item("kind", id.kind)?;
        law.set_item("r", id.r)?;
        law.set_item("eta_dim", id.eta_dim)?;
        law.set_item("memory_len", id.memory_len)?;
        d.set_item("law", law)?;
    }
    d.set_item("k", state.k)?;
    d.set_item("memory", state.memory)?;
    let last: Vec<[f64; 4]> = state
        .last
        .iter()
        .map(|s| [s.u, s.s, s.s_bar, s.g])
        .collect();
    d.set_item("last", last)?;
    Ok(d)
}

/// `state` is not [`KEYS`]: a `ParameterError` naming `state`.
fn malformed(got: String) -> PyErr {
    Error::Invalid {
        name: "state".to_owned(),
        allowed: KEYS.to_owned(),
        got,
    }
    .into()
}

/// A `state` dict back as the core's state, each entry checked as `law.state` writes it.
/// A state without `'law'` (written before states named their law) is read too.
pub(super) fn state_from(state: &Bound<'_, PyAny>) -> PyResult<LawState> {
    let state = state
        .cast::<PyDict>()
        .map_err(|_| wrong_type("state", KEYS, state))?;
    let get = |key: &str| {
        state
            .get_item(key)?
            .ok_or_else(|| malformed(format!("a dict without {key:?}")))
    };
    let rows = |key: &str, width: Option<usize>| -> PyResult<Vec<Vec<f64>>> {
        let value = get(key)?;
        let name = format!("state[{key:?}]");
        let items = value
            .try_iter()
            .map_err(|_| wrong_type(&name, "a list with one entry per lane", &value))?;
        let mut out = Vec::new();
        for item in items {
            let row = args::reals(&format!("{name}[{}]", out.len()), &item?)?;
            if let Some(w) = width.filter(|&w| w != row.len()) {
                return Err(Error::Length {
                    name: format!("{name}[{}]", out.len()),
                    expected: format!("each lane's last step holds {w} values (u, s, s_bar, g)"),
                    got: row.len(),
                }
                .into());
            }
            out.push(row);
        }
        Ok(out)
    };
    let law = match state.get_item("law")? {
        None => None,
        Some(law) => Some(law_id(&law)?),
    };
    let k = get("k")?;
    let k = u64::try_from(args::integer("state[\"k\"]", &k)?).map_err(|_| {
        PyErr::from(Error::Invalid {
            name: "state[\"k\"]".to_owned(),
            allowed: "an integer >= 0".to_owned(),
            got: args::shown(&k),
        })
    })?;
    Ok(LawState {
        law,
        k,
        memory: rows("memory", None)?,
        last: rows("last", Some(4))?
            .into_iter()
            .map(|v| ControlStep {
                u: v[0],
                s: v[1],
                s_bar: v[2],
                g: v[3],
            })
            .collect(),
    })
}

/// `state["law"]` as the core's [`LawId`].
fn law_id(law: &Bound<'_, PyAny>) -> PyResult<LawId> {
    const LAW: &str = "a dict with keys 'kind', 'r', 'eta_dim', 'memory_len' (from law.state)";
    let name = "state[\"law\"]";
    let law = law
        .cast::<PyDict>()
        .map_err(|_| wrong_type(name, LAW, law))?;
    let item = |key: &str| {
        law.get_item(key)?.ok_or_else(|| {
            PyErr::from(Error::Invalid {
                name: name.to_owned(),
                allowed: LAW.to_owned(),
                got: format!("a dict without {key:?}"),
            })
        })
    };
    let count = |key: &str| -> PyResult<usize> {
        let v = item(key)?;
        let what = format!("state[\"law\"][{key:?}]");
        usize::try_from(args::integer(&what, &v)?).map_err(|_| {
            Error::Invalid {
                name: what.clone(),
                allowed: "an integer >= 0".to_owned(),
                got: args::shown(&v),
            }
            .into()
        })
    };
    let kind = item("kind")?;
    Ok(LawId {
        kind: kind
            .extract::<String>()
            .map_err(|_| wrong_type("state[\"law\"][\"kind\"]", "a str", &kind))?,
        r: count("r")?,
        eta_dim: count("eta_dim")?,
        memory_len: count("memory_len")?,
    })
}
