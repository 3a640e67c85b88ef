//! The covariance matrices an estimator is given, checked: the right size, finite,
//! symmetric, positive semi-definite (process noise, prior) or definite (measurement noise).

use nalgebra::{DMatrix, SymmetricEigen};

use crate::error::{Error, Result};

/// Relative tolerance of the symmetry and semi-definiteness checks (rounding in a matrix
/// computed by the caller, e.g. `G G^T`).
const TOLERANCE: f64 = 1e-12;

/// `values` (row-major) as a `dim x dim` covariance named `name`, checked; `definite`
/// asks every eigenvalue to be positive, else non-negative (to [`TOLERANCE`] relative).
pub fn covariance(name: &str, values: &[f64], dim: usize, definite: bool) -> Result<DMatrix<f64>> {
    if values.len() != dim * dim {
        return Err(Error::Length {
            name: name.to_owned(),
            expected: format!("it must be a {dim} x {dim} matrix ({} entries)", dim * dim),
            got: values.len(),
        });
    }
    crate::error::all_finite(name, values)?;
    let m = DMatrix::from_row_slice(dim, dim, values);
    let scale = m.amax();
    for i in 0..dim {
        for j in 0..i {
            if (m[(i, j)] - m[(j, i)]).abs() > TOLERANCE * scale {
                return Err(Error::Invalid {
                    name: name.to_owned(),
                    allowed: "a symmetric matrix".to_owned(),
                    got: format!(
                        "entry ({i}, {j}) = {} but ({j}, {i}) = {}",
                        crate::error::number(m[(i, j)]),
                        crate::error::number(m[(j, i)])
                    ),
                });
            }
        }
    }
    let lowest = SymmetricEigen::new(m.clone()).eigenvalues.min();
    let ok = if definite {
        lowest > 0.0
    } else {
        lowest >= -TOLERANCE * scale
    };
    if ok {
        return Ok(m);
    }
    Err(Error::Invalid {
        name: name.to_owned(),
        allowed: if definite {
            "positive definite (every eigenvalue > 0)"
        } else {
            "positive semi-definite (every eigenvalue >= 0)"
        }
        .to_owned(),
        got: format!(
            "a matrix whose smallest eigenvalue is {}",
            crate::error::number(lowest)
        ),
    })
}
