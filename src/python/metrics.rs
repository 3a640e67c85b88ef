//! The per-run metric columns, and the metrics of one recorded run.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::convert::Floats;
use crate::engine::RunMetrics;
use crate::error::Error;
use crate::metrics::{
    estimation_rms, trajectory_metrics as accumulate_metrics, MetricSetup, SettlingBand,
    METRIC_COUNT,
};

/// The per-run metric columns, in the order `metrics_dict` fills them (exported to
/// Python as `_core.METRIC_NAMES`).
pub(super) use crate::metrics::METRIC_NAMES;

/// The metric columns of a study, one array per metric, filled in one pass over the
/// runs (a column at a time through function pointers cost several times more;
/// `benchmarks/RESULTS.md`, round 4).
pub(super) fn metrics_dict<'py>(
    py: Python<'py>,
    metrics: &[RunMetrics],
) -> PyResult<Bound<'py, PyDict>> {
    let n = metrics.len();
    let mut columns: [Vec<f64>; METRIC_COUNT] = Default::default();
    for column in &mut columns {
        *column = column_of("runs", n)?;
    }
    for m in metrics {
        for (column, v) in columns.iter_mut().zip(m.values()) {
            column.push(v);
        }
    }
    let dict = PyDict::new(py);
    for (name, column) in METRIC_NAMES.into_iter().zip(columns) {
        dict.set_item(name, PyArray1::from_vec(py, column))?;
    }
    Ok(dict)
}

/// An empty result column of `n` entries, one per run or lane as `what` (`runs`,
/// `batch`) counts them; a `MemoryError` naming it if refused.
pub(super) fn column_of<T>(what: &str, n: usize) -> Result<Vec<T>, crate::Error> {
    let bytes = n as u128 * std::mem::size_of::<T>() as u128;
    crate::memory::with_capacity(n, || format!("a result column of {what} = {n}"), bytes)
}

/// A recorded signal `name` has the run's `steps` entries, one per step.
fn per_step(name: &str, got: usize, steps: usize) -> Result<(), Error> {
    if got == steps {
        Ok(())
    } else {
        Err(Error::Length {
            name: name.to_owned(),
            expected: format!("it needs one entry per step of y ({steps} steps)"),
            got,
        })
    }
}

/// The metrics of one recorded run, by the same accumulator the studies use.
#[pyfunction]
#[pyo3(signature = (
    y, y_ref, s, u, eta, eta_dim, transient, hf_cutoff, settling_band, settling_band_abs, ts,
    d = None, y_hat = None, d_hat = None
))]
#[allow(clippy::too_many_arguments)]
pub(super) fn trajectory_metrics<'py>(
    py: Python<'py>,
    y: Floats<'py>,
    y_ref: Floats<'py>,
    s: Floats<'py>,
    u: Floats<'py>,
    eta: Floats<'py>,
    eta_dim: usize,
    transient: usize,
    hf_cutoff: f64,
    settling_band: Option<f64>,
    settling_band_abs: Option<f64>,
    ts: f64,
    d: Option<Floats<'py>>,
    y_hat: Option<Floats<'py>>,
    d_hat: Option<Floats<'py>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (y, y_ref, s, u, eta) = (
        y.as_slice()?,
        y_ref.as_slice()?,
        s.as_slice()?,
        u.as_slice()?,
        eta.as_slice()?,
    );
    let n = y.len();
    if n == 0 {
        return Err(Error::Length {
            name: "y".to_owned(),
            expected: "a run has at least one step".to_owned(),
            got: 0,
        }
        .into());
    }
    per_step("y_ref", y_ref.len(), n)?;
    per_step("s", s.len(), n)?;
    per_step("u", u.len(), n)?;
    if eta.len() != n * eta_dim {
        return Err(Error::Length {
            name: "eta".to_owned(),
            expected: format!("it needs eta_dim = {eta_dim} entries per step of y ({n} steps)"),
            got: eta.len(),
        }
        .into());
    }
    let band = SettlingBand::from_args(settling_band, settling_band_abs)?;
    MetricSetup {
        transient,
        hf_cutoff,
        settling_band: band,
        ts,
        reference_change: y_ref[n - 1] - y_ref[0],
    }
    .validate(n)?;
    let mut m = RunMetrics::from(accumulate_metrics(
        y, y_ref, s, u, eta, eta_dim, transient, hf_cutoff, band, ts,
    ));
    // A run with an estimator: its recorded estimates against the truth (16).
    for (truth_name, truth, estimate_name, estimate, metric) in [
        (
            "y",
            Some(y),
            "y_hat",
            y_hat.as_ref(),
            &mut m.estimation_rms_y,
        ),
        (
            "d",
            d.as_ref().map(Floats::as_slice).transpose()?,
            "d_hat",
            d_hat.as_ref(),
            &mut m.estimation_rms_d,
        ),
    ] {
        if let (Some(truth), Some(estimate)) = (truth, estimate) {
            let estimate = estimate.as_slice()?;
            per_step(truth_name, truth.len(), n)?;
            per_step(estimate_name, estimate.len(), n)?;
            *metric = estimation_rms(truth, estimate, transient);
        }
    }
    metrics_dict(py, &[m])
}
