//! The extended Kalman filter of `docs/theory.md`, section 15: the state of a plant's
//! own coordinates (and a random-walk disturbance) from the measured output, with the
//! plant's exact Jacobians ([`Transition`]), the covariance updated in Joseph form and
//! kept symmetric. Storage is allocated once; a step allocates nothing.

use nalgebra::{Cholesky, DMatrix, DVector};

use super::covariance::covariance;
use super::transition::Transition;
use crate::error::{Error, Result};
use crate::plant::{BuiltinPlant, Plant};

/// What the filter is built from, besides the plant (matrices row-major, over the
/// estimate `(z, d)` of dimension `n + 1` with the disturbance, else `n`).
#[derive(Debug, Clone, PartialEq)]
pub struct EkfConfig {
    /// `Q`, the covariance of the process noise (symmetric positive semi-definite).
    pub process_noise: Vec<f64>,
    /// `R`, the covariance of the measurement noise (`m x m`, positive definite).
    pub measurement_noise: Vec<f64>,
    /// The prior mean of the state at the first measurement (zeros if `None`).
    pub x0: Option<Vec<f64>>,
    /// The prior mean of the disturbance (with `disturbance`).
    pub d0: f64,
    /// The prior covariance (the identity if `None`).
    pub p0: Option<Vec<f64>>,
    /// Whether the estimate carries a constant-plus-random-walk disturbance state.
    pub disturbance: bool,
    /// The states measured besides the output (0-based indices into the state).
    pub measured: Vec<usize>,
}

/// An extended Kalman filter over one plant (one run).
#[derive(Debug, Clone)]
pub struct Ekf {
    map: Transition,
    measured: Vec<usize>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    x0: DVector<f64>,
    p0: DMatrix<f64>,
    /// The estimate `(z, d)` and its covariance.
    x: DVector<f64>,
    p: DMatrix<f64>,
    /// The last update's gain (`n_a x m`).
    k: DMatrix<f64>,
    /// Whether a measurement has been processed since the prior (see [`Ekf::step`]).
    filtered: bool,
    /// The model's `d_gain`: `d`'s effect on `x_r(k+1)` (docs/theory.md, eq. (16.1)).
    d_gain: f64,
    // Scratch, each of the size of its role.
    next: Vec<f64>,
    grad: Vec<f64>,
    a: DMatrix<f64>,
    h: DMatrix<f64>,
    ht: DMatrix<f64>,
    ph: DMatrix<f64>,
    s: DMatrix<f64>,
    kt: DMatrix<f64>,
    innovation: DVector<f64>,
    ikh: DMatrix<f64>,
    tmp: DMatrix<f64>,
    work: DVector<f64>,
}

impl Ekf {
    /// The filter of `plant` (refused: a `PythonPlant`, a disturbance that does not
    /// enter the model); every matrix checked, each error naming its argument.
    pub fn new(plant: &BuiltinPlant, config: EkfConfig) -> Result<Self> {
        let map = Transition::new(plant, config.disturbance)?;
        let n = map.dim();
        let na = n + usize::from(config.disturbance);
        let m = 1 + config.measured.len();
        for (i, &j) in config.measured.iter().enumerate() {
            if j >= n || (j == 0 && !map.is_state_space()) || config.measured[..i].contains(&j) {
                return Err(Error::out_of_range(
                    "measured",
                    &format!(
                        "distinct state indices in 0 .. {}{}",
                        n - 1,
                        if map.is_state_space() {
                            ""
                        } else {
                            " other than 0 (x1 is the output, always measured)"
                        }
                    ),
                    j,
                ));
            }
        }
        let q = covariance("process_noise", &config.process_noise, na, false)?;
        let r = covariance("measurement_noise", &config.measurement_noise, m, true)?;
        let p0 = match &config.p0 {
            Some(p0) => covariance("p0", p0, na, false)?,
            None => DMatrix::identity(na, na),
        };
        let mut x0 = DVector::zeros(na);
        if let Some(x) = &config.x0 {
            if x.len() != n {
                return Err(Error::Length {
                    name: "x0".to_owned(),
                    expected: format!("the model's state has {n} entries"),
                    got: x.len(),
                });
            }
            crate::error::all_finite("x0", x)?;
            x0.rows_mut(0, n).copy_from_slice(x);
        }
        if config.disturbance {
            x0[n] = crate::error::finite("d0", config.d0)?;
        }
        let mut a = DMatrix::zeros(na, na);
        if config.disturbance {
            a[(n, n)] = 1.0; // d(k+1) = d(k) + noise
        }
        let mut h = DMatrix::zeros(m, na);
        for (row, &j) in config.measured.iter().enumerate() {
            h[(row + 1, j)] = 1.0;
        }
        Ok(Ekf {
            map,
            measured: config.measured,
            q,
            r,
            x: x0.clone(),
            p: p0.clone(),
            x0,
            p0,
            k: DMatrix::zeros(na, m),
            filtered: false,
            d_gain: Plant::<f64>::disturbance_gain(plant),
            next: vec![0.0; n],
            grad: vec![0.0; n],
            a,
            ht: h.transpose(),
            h,
            ph: DMatrix::zeros(na, m),
            s: DMatrix::zeros(m, m),
            kt: DMatrix::zeros(m, na),
            innovation: DVector::zeros(m),
            ikh: DMatrix::zeros(na, na),
            tmp: DMatrix::zeros(na, na),
            work: DVector::zeros(na),
        })
    }

    /// The number of measured values `m` (the output and the measured states).
    pub fn measurements(&self) -> usize {
        1 + self.measured.len()
    }

    /// The estimate of the model's state `z` (`(xi, eta)`, or a state-space plant's `x`).
    pub fn state(&self) -> &[f64] {
        &self.x.as_slice()[..self.map.dim()]
    }

    /// The estimate of the disturbance `d` (with the disturbance state).
    pub fn disturbance(&self) -> Option<f64> {
        (self.x.len() > self.map.dim()).then(|| self.x[self.map.dim()])
    }

    /// The disturbance estimate's effect on the law's prediction of `x_r(k+1)`,
    /// `w^ = d_gain d^` (docs/theory.md, eq. (16.1)); `None` without the disturbance state.
    pub fn law_disturbance(&self) -> Option<f64> {
        self.disturbance().map(|d| self.d_gain * d)
    }

    /// The relative degree of the model (the length of the law's `xi`).
    pub fn r(&self) -> usize {
        self.map.r()
    }

    /// The length of the law's `eta`: a normal-form model's `eta_dim`, a state-space
    /// model's state.
    pub fn law_eta_dim(&self) -> usize {
        if self.map.is_state_space() {
            self.map.dim()
        } else {
            self.map.dim() - self.map.r()
        }
    }

    /// The states measured besides the output (indices into the state).
    pub fn measured_states(&self) -> &[usize] {
        &self.measured
    }

    /// Whether the state is a state-space plant's physical `x` (else `(xi, eta)`).
    pub fn is_state_space(&self) -> bool {
        self.map.is_state_space()
    }

    /// The estimate, covariance and gain of `other`, a copy of this filter (a step's
    /// undo: copies into the storage this filter has, allocating nothing).
    pub fn copy_estimate_from(&mut self, other: &Ekf) {
        self.x.copy_from(&other.x);
        self.p.copy_from(&other.p);
        self.k.copy_from(&other.k);
        self.filtered = other.filtered;
    }

    /// The covariance of the estimate `(z, d)`.
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.p
    }

    /// The gain of the last update (zeros before the first).
    pub fn gain(&self) -> &DMatrix<f64> {
        &self.k
    }

    /// The law's `xi` (`r` entries) and `eta` from the estimate (see [`Transition::law_state`]).
    pub fn law_state(&mut self, xi: &mut [f64], eta: &mut [f64]) {
        let n = self.map.dim();
        self.map.law_state(&self.x.as_slice()[..n], xi, eta);
    }

    /// The model linearised at `(z, d)` under `u` (a diagnostic; allocates): the predicted
    /// `(z, d)(k+1)` and the transition matrix `A` of (15.3).
    pub fn transition_at(&mut self, z: &[f64], d: f64, u: f64) -> Result<(Vec<f64>, DMatrix<f64>)> {
        self.check_state(z)?;
        let n = self.map.dim();
        let mut next = vec![0.0; n];
        let mut a = self.a.clone();
        self.map.predict(z, d, u, &mut next, &mut a);
        if self.disturbance().is_some() {
            next.push(d);
        }
        Ok((next, a))
    }

    /// The measurement at `z` and its Jacobian `H` of (15.4) (a diagnostic; allocates).
    pub fn measurement_at(&mut self, z: &[f64]) -> Result<(Vec<f64>, DMatrix<f64>)> {
        self.check_state(z)?;
        let mut h = self.h.clone();
        let mut grad = vec![0.0; z.len()];
        let mut y = vec![self.map.output(z, &mut grad)];
        y.extend(self.measured.iter().map(|&j| z[j]));
        for (j, g) in grad.into_iter().enumerate() {
            h[(0, j)] = g;
        }
        Ok((y, h))
    }

    fn check_state(&self, z: &[f64]) -> Result<()> {
        let n = self.map.dim();
        if z.len() != n {
            return Err(Error::Length {
                name: "state".to_owned(),
                expected: format!("the model's state has {n} entries"),
                got: z.len(),
            });
        }
        crate::error::all_finite("state", z)
    }

    /// Back to the prior the filter was built with.
    pub fn reset(&mut self) {
        self.x.copy_from(&self.x0);
        self.p.copy_from(&self.p0);
        self.k.fill(0.0);
        self.filtered = false;
    }

    /// The estimate at `k` given `y(0 .. k)`: with `u = u(k-1)` (the input applied since the
    /// previous measurement) predict, then update with `y = y(k)`. The first step after the
    /// prior (construction, [`Ekf::reset`]) takes no input: `x0`, `p0` are the prior at the
    /// first measurement. Checked before anything changes, except a failed update.
    pub fn step(&mut self, y: &[f64], u: Option<f64>) -> Result<()> {
        self.check_measurement(y)?;
        match (self.filtered, u) {
            (false, Some(_)) => {
                return Err(Error::Invalid {
                    name: "u".to_owned(),
                    allowed: "None at the first step (x0 and p0 are the prior at the first \
                              measurement; u is the input applied since the previous one)"
                        .to_owned(),
                    got: "an input".to_owned(),
                })
            }
            (true, None) => {
                return Err(Error::Invalid {
                    name: "u".to_owned(),
                    allowed: "the input applied at the previous step, after the first step"
                        .to_owned(),
                    got: "None".to_owned(),
                })
            }
            (true, Some(u)) => self.predict(u)?,
            (false, None) => {}
        }
        self.update(y)
    }

    /// The time update `(z, d)(k+1|k)`, `P(k+1|k) = A P A^T + Q` under `u = u(k)` (15.3).
    /// A non-finite prediction is refused, the estimate unchanged.
    pub fn predict(&mut self, u: f64) -> Result<()> {
        crate::error::finite("u", u)?;
        let n = self.map.dim();
        let d = self.disturbance().unwrap_or(0.0);
        self.map
            .predict(&self.x.as_slice()[..n], d, u, &mut self.next, &mut self.a);
        self.tmp.copy_from(&self.q);
        self.tmp
            .quadform_tr_with_workspace(&mut self.work, 1.0, &self.a, &self.p, 1.0);
        if !self
            .next
            .iter()
            .chain(self.tmp.iter())
            .all(|v| v.is_finite())
        {
            return Err(Error::out_of_range(
                "u",
                "an input from which the model's prediction of the estimate and its covariance \
                 stay finite (the estimate is unchanged)",
                u,
            ));
        }
        self.x.rows_mut(0, n).copy_from_slice(&self.next);
        std::mem::swap(&mut self.p, &mut self.tmp);
        symmetrise(&mut self.p);
        Ok(())
    }

    /// The measurement update with `y` (`m` values: the output, then the measured states),
    /// the covariance in Joseph form (15.5).
    pub fn update(&mut self, y: &[f64]) -> Result<()> {
        self.check_measurement(y)?;
        let n = self.map.dim();
        let z = &self.x.as_slice()[..n];
        let y_hat = self.map.output(z, &mut self.grad);
        self.innovation[0] = y[0] - y_hat;
        for (row, &j) in self.measured.iter().enumerate() {
            self.innovation[row + 1] = y[row + 1] - z[j];
        }
        for (j, &g) in self.grad.iter().enumerate() {
            self.h[(0, j)] = g;
            self.ht[(j, 0)] = g;
        }
        // S = H P H^T + R; K^T = S^-1 H P (S symmetric positive definite).
        self.ph.gemm(1.0, &self.p, &self.ht, 0.0);
        self.s.copy_from(&self.r);
        self.s.gemm(1.0, &self.h, &self.ph, 1.0);
        self.kt.gemm(1.0, &self.h, &self.p, 0.0);
        let m = self.measurements();
        let s = std::mem::replace(&mut self.s, DMatrix::zeros(0, 0));
        match Cholesky::new(s) {
            Some(chol) => {
                chol.solve_mut(&mut self.kt);
                self.s = chol.unpack();
            }
            None => {
                self.s = DMatrix::zeros(m, m);
                return Err(Error::Invalid {
                    name: "measurement_noise".to_owned(),
                    allowed: "such that S = H P H^T + R stays positive definite".to_owned(),
                    got: "a covariance that lost it (the estimate is unchanged)".to_owned(),
                });
            }
        }
        self.kt.transpose_to(&mut self.k);
        self.x.gemv(1.0, &self.k, &self.innovation, 1.0);
        // P = (I - K H) P (I - K H)^T + K R K^T.
        self.ikh.fill_with_identity();
        self.ikh.gemm(-1.0, &self.k, &self.h, 1.0);
        self.tmp.fill(0.0);
        self.tmp
            .quadform_tr_with_workspace(&mut self.work, 1.0, &self.ikh, &self.p, 0.0);
        self.tmp
            .quadform_tr_with_workspace(&mut self.work, 1.0, &self.k, &self.r, 1.0);
        std::mem::swap(&mut self.p, &mut self.tmp);
        symmetrise(&mut self.p);
        self.filtered = true;
        Ok(())
    }

    fn check_measurement(&self, y: &[f64]) -> Result<()> {
        let m = self.measurements();
        if y.len() != m {
            return Err(Error::Length {
                name: "y".to_owned(),
                expected: format!(
                    "the EKF measures {m} value(s): the output{}",
                    if m > 1 {
                        ", then the measured states"
                    } else {
                        ""
                    }
                ),
                got: y.len(),
            });
        }
        crate::error::all_finite("y", y)
    }
}

/// `P = (P + P^T) / 2`, in place.
fn symmetrise(p: &mut DMatrix<f64>) {
    for i in 0..p.nrows() {
        for j in 0..i {
            let v = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = v;
            p[(j, i)] = v;
        }
    }
}
