//! The `EKF` class over the core's extended Kalman filter (`crate::estimation`): the
//! vectors and numbers as the user gave them, checked here (`args`), lists out
//! (`smpc_rs.estimation` wraps them in numpy arrays and builds the matrices, which it
//! computes from the user's floats, vectors or matrices).

use nalgebra::DMatrix;
use pyo3::prelude::*;

use super::args;
use super::plant::PyPlant;
use crate::estimation::{Ekf, EkfConfig};

/// An extended Kalman filter over one plant (see `smpc_rs.estimation.EKF`).
#[pyclass(name = "EKF", module = "smpc_rs._core")]
pub struct PyEkf {
    inner: Ekf,
}

/// A matrix as its rows, for numpy.
fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

impl PyEkf {
    /// The core filter (a prototype: laws and studies step copies of it).
    pub(super) fn ekf(&self) -> &Ekf {
        &self.inner
    }
}

#[pymethods]
impl PyEkf {
    /// Matrices row-major, over the estimate `(state, d)` (`d` with `disturbance`).
    #[new]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (model, process_noise, measurement_noise, x0, d0, p0, disturbance, measured))]
    fn new(
        model: PyRef<'_, PyPlant>,
        process_noise: Vec<f64>,
        measurement_noise: Vec<f64>,
        x0: Option<&Bound<'_, PyAny>>,
        d0: &Bound<'_, PyAny>,
        p0: Option<Vec<f64>>,
        disturbance: bool,
        measured: Vec<usize>,
    ) -> PyResult<Self> {
        let config = EkfConfig {
            process_noise,
            measurement_noise,
            x0: x0.map(|x0| args::reals("x0", x0)).transpose()?,
            d0: args::real("d0", d0)?,
            p0,
            disturbance,
            measured,
        };
        Ok(PyEkf {
            inner: Ekf::new(&model.inner, config)?,
        })
    }

    /// Predict with `u` (the input applied since the last measurement; none at the first
    /// step), then update with `y` (a number when only the output is measured).
    #[pyo3(signature = (y, u))]
    fn step(&mut self, y: &Bound<'_, PyAny>, u: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let y = match args::scalar("y", y)? {
            Some(y) => vec![y],
            None => args::reals("y", y)?,
        };
        let u = u.map(|u| args::real("u", u)).transpose()?;
        Ok(self.inner.step(&y, u)?)
    }

    /// Back to the prior.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// The predicted `(state, d)` and the transition matrix `A` at a point `z` (the
    /// user's `state`).
    fn transition_at(
        &mut self,
        z: &Bound<'_, PyAny>,
        d: &Bound<'_, PyAny>,
        u: &Bound<'_, PyAny>,
    ) -> PyResult<(Vec<f64>, Vec<Vec<f64>>)> {
        let z = args::reals("state", z)?;
        let (d, u) = (args::real("d", d)?, args::real("u", u)?);
        let (next, a) = self.inner.transition_at(&z, d, u)?;
        Ok((next, rows(&a)))
    }

    /// The measurement and its Jacobian `H` at a state `z` (the user's `state`).
    fn measurement_at(&mut self, z: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, Vec<Vec<f64>>)> {
        let (y, h) = self.inner.measurement_at(&args::reals("state", z)?)?;
        Ok((y, rows(&h)))
    }

    /// The state estimate.
    #[getter]
    fn state(&self) -> Vec<f64> {
        self.inner.state().to_vec()
    }

    /// The disturbance estimate (`None` without the disturbance state).
    #[getter]
    fn disturbance(&self) -> Option<f64> {
        self.inner.disturbance()
    }

    /// The covariance of `(state, d)`, as rows.
    #[getter]
    fn covariance(&self) -> Vec<Vec<f64>> {
        rows(self.inner.covariance())
    }

    /// The last update's gain, as rows.
    #[getter]
    fn gain(&self) -> Vec<Vec<f64>> {
        rows(self.inner.gain())
    }
}
