//! A plant's discrete map in its own coordinates and its exact Jacobian (`docs/theory.md`,
//! sections 15.1 and 15.4): the plant's `Plant<Dual>` equations evaluated at the estimate
//! seeded along the state's (and the disturbance's) directions.
//!
//! A normal-form plant's state is `z = (xi, eta)` and its map
//! `z(k+1) = (xi_2 .. xi_r, f + g u + d_gain d, p(xi, eta))`; a state-space plant's state is
//! its physical `x` and its map one sample of [`Plant::advance`] (the user's discrete
//! update, or Euler / Runge-Kutta substeps). The output is `y = z_1`, or `h(x) = xi_1(x)`.

use nalgebra::DMatrix;

use super::dual::{Dual, DIRECTIONS};
use crate::error::{Error, Result};
use crate::plant::{BuiltinPlant, Plant};

/// The map and output of one plant over dual numbers, with their scratch.
#[derive(Debug, Clone)]
pub struct Transition {
    plant: BuiltinPlant<Dual>,
    /// The state's dimension: `r + eta_dim`, or a state-space plant's `n`.
    n: usize,
    r: usize,
    state_space: bool,
    /// The disturbance is a state of the estimate (one more direction).
    disturbance: bool,
    z: Vec<Dual>,
    next: Vec<Dual>,
    xi: Vec<Dual>,
    scratch: Vec<Dual>,
}

impl Transition {
    /// The map of `plant`; with `disturbance`, differentiated along the matched
    /// disturbance `d` too. Refuses plants whose equations cannot be differentiated (a
    /// `PythonPlant`) and a disturbance that does not enter the model.
    pub fn new(plant: &BuiltinPlant, disturbance: bool) -> Result<Self> {
        let state_space = match plant {
            BuiltinPlant::Callback(_) => {
                return Err(Error::Mismatch(
                    "the EKF differentiates the model's equations exactly, which a PythonPlant's \
                     callables do not expose: write the model as an Expression or a StateSpace plant"
                        .to_owned(),
                ))
            }
            BuiltinPlant::StateSpace(p) => {
                if disturbance && !p.equations().uses_d {
                    return Err(Error::Mismatch(
                        "disturbance=True estimates the plant's disturbance d, which this \
                         StateSpace model's equations never read: use disturbance=False"
                            .to_owned(),
                    ));
                }
                true
            }
            _ => {
                if disturbance && Plant::<f64>::disturbance_gain(plant) == 0.0 {
                    return Err(Error::Mismatch(
                        "disturbance=True estimates the matched disturbance d, which does not \
                         enter this model (its disturbance_gain is 0): use disturbance=False"
                            .to_owned(),
                    ));
                }
                false
            }
        };
        let plant = plant.map_values(|_, v| Dual::constant(v));
        let r = plant.r();
        let n = if state_space {
            plant.eta_dim()
        } else {
            r + plant.eta_dim()
        };
        let zero = Dual::constant(0.0);
        Ok(Transition {
            n,
            r,
            state_space,
            disturbance,
            z: vec![zero; n],
            next: vec![zero; n],
            xi: vec![zero; r],
            scratch: vec![zero; plant.scratch_len()],
            plant,
        })
    }

    /// The state's dimension `n` (the estimate adds the disturbance after it).
    pub fn dim(&self) -> usize {
        self.n
    }

    /// The relative degree `r` (the length of the law's `xi`).
    pub fn r(&self) -> usize {
        self.r
    }

    /// Whether the state is a state-space plant's physical `x` (else `(xi, eta)`).
    pub fn is_state_space(&self) -> bool {
        self.state_space
    }

    /// `z(k+1)` from `z(k) = z`, `d(k) = d` and `u(k) = u` into `next`, and the Jacobian
    /// `d z(k+1) / d (z, d)` into the first `n` rows of `jac` (`n + 1` columns with the
    /// disturbance, else `n`).
    pub fn predict(&mut self, z: &[f64], d: f64, u: f64, next: &mut [f64], jac: &mut DMatrix<f64>) {
        let directions = self.n + usize::from(self.disturbance);
        for first in (0..directions).step_by(DIRECTIONS) {
            let seed = |i: usize, v: f64| match i.checked_sub(first) {
                Some(j) => Dual::variable(v, j),
                None => Dual::constant(v),
            };
            for (i, (zi, &v)) in self.z.iter_mut().zip(z).enumerate() {
                *zi = seed(i, v);
            }
            let d = if self.disturbance {
                seed(self.n, d)
            } else {
                Dual::constant(0.0)
            };
            self.step(d, Dual::constant(u));
            for (i, out) in self.next.iter().enumerate() {
                next[i] = out.v;
                for (j, &dj) in out.d.iter().enumerate().take(directions - first) {
                    jac[(i, first + j)] = dj;
                }
            }
        }
    }

    /// One sample of the map over duals, from `self.z` into `self.next`.
    fn step(&mut self, d: Dual, u: Dual) {
        if self.state_space {
            self.next.copy_from_slice(&self.z);
            self.plant
                .advance(&mut self.xi, &mut self.next, &mut self.scratch, u, d);
            return;
        }
        let (xi, eta) = self.z.split_at(self.r);
        let (f, g) = self.plant.drift_gain(xi, eta);
        let (chain, internal) = self.next.split_at_mut(self.r);
        chain[..self.r - 1].copy_from_slice(&xi[1..]);
        chain[self.r - 1] = f + g * u + self.plant.disturbance_gain() * d;
        self.plant.internal(xi, eta, internal);
    }

    /// The output `y = h(z)` and its gradient (`n` entries) into `grad`.
    pub fn output(&mut self, z: &[f64], grad: &mut [f64]) -> f64 {
        if !self.state_space {
            grad.fill(0.0);
            grad[0] = 1.0;
            return z[0];
        }
        let mut y = 0.0;
        for first in (0..self.n).step_by(DIRECTIONS) {
            for (i, (zi, &v)) in self.z.iter_mut().zip(z).enumerate() {
                *zi = match i.checked_sub(first) {
                    Some(j) => Dual::variable(v, j),
                    None => Dual::constant(v),
                };
            }
            self.plant.coordinates(&self.z, &mut self.xi);
            y = self.xi[0].v;
            for (j, &dj) in self.xi[0].d.iter().enumerate().take(self.n - first) {
                grad[first + j] = dj;
            }
        }
        y
    }

    /// The law's coordinates from a state: `xi` (`r` entries) and `eta` (a normal-form
    /// plant's `eta_dim` entries, a state-space plant's state).
    pub fn law_state(&mut self, z: &[f64], xi: &mut [f64], eta: &mut [f64]) {
        if !self.state_space {
            xi.copy_from_slice(&z[..self.r]);
            eta.copy_from_slice(&z[self.r..]);
            return;
        }
        for (zi, &v) in self.z.iter_mut().zip(z) {
            *zi = Dual::constant(v);
        }
        self.plant.coordinates(&self.z, &mut self.xi);
        for (o, v) in xi.iter_mut().zip(&self.xi) {
            *o = v.v;
        }
        eta.copy_from_slice(z);
    }
}
