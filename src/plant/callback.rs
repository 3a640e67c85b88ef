//! Plants whose `f`, `g`, `p` are host-language callbacks (the Python bindings use
//! this for `PythonPlant`): evaluated one run at a time, so slow, and meant for
//! prototyping. A callback that fails returns NaN (the run is flagged diverged);
//! the host keeps the error and raises it after the run.

use std::fmt::Debug;
use std::sync::Arc;

use super::Plant;
use crate::error::Result;
use crate::lanes::Real;

/// The equations of a plant, evaluated for one run.
pub trait PlantCallbacks: Send + Sync + Debug {
    /// Relative degree `r >= 1` (length of `xi`), as in [`Plant::r`].
    fn r(&self) -> usize;
    /// Dimension of the internal state `eta`, as in [`Plant::eta_dim`].
    fn eta_dim(&self) -> usize;
    /// The parameter names; `params` of the other methods holds their values in this order.
    fn param_names(&self) -> &[String];
    /// `f(xi, eta)`; NaN if the callback failed.
    fn f(&self, xi: &[f64], eta: &[f64], params: &[f64]) -> f64;
    /// `g(xi, eta)`; NaN if the callback failed.
    fn g(&self, xi: &[f64], eta: &[f64], params: &[f64]) -> f64;
    /// `p(xi, eta)` into `out`; NaN entries if the callback failed.
    fn p(&self, xi: &[f64], eta: &[f64], params: &[f64], out: &mut [f64]);
    /// The gain with which `d(k)` enters `x_r(k+1)`, for these parameters (as
    /// [`Plant::disturbance_gain`]); NaN if the callback failed.
    fn dgain(&self, params: &[f64]) -> f64;
}

/// A plant backed by [`PlantCallbacks`], with per-run (per-lane) parameters.
#[derive(Debug, Clone)]
pub struct CallbackPlant<V = f64> {
    callbacks: Arc<dyn PlantCallbacks>,
    params: Vec<V>,
}

impl<V: PartialEq> PartialEq for CallbackPlant<V> {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.callbacks, &other.callbacks) && self.params == other.params
    }
}

/// Copies lane `l` of each value into `out` (at most [`MAX_CALLBACK_DIM`] entries).
#[inline]
fn gather<V: Real>(values: &[V], l: usize, out: &mut [f64]) {
    for (o, v) in out.iter_mut().zip(values) {
        *o = v.lane(l);
    }
}

/// The most states (`r` or `eta_dim`) and parameters a callback plant may have.
pub const MAX_CALLBACK_DIM: usize = 32;

impl CallbackPlant {
    /// The plant with parameter values `params` (in the order of
    /// [`PlantCallbacks::param_names`]), checked: `r >= 1`, `r`, `eta_dim` and the
    /// number of parameters at most [`MAX_CALLBACK_DIM`], every value finite.
    pub fn new(callbacks: Arc<dyn PlantCallbacks>, params: Vec<f64>) -> Result<Self> {
        let dims = [callbacks.r(), callbacks.eta_dim(), params.len()];
        if callbacks.r() == 0 {
            return Err(crate::Error::out_of_range("r", "an integer >= 1", 0.0));
        }
        if let Some(&d) = dims.iter().find(|&&d| d > MAX_CALLBACK_DIM) {
            return Err(crate::Error::out_of_range(
                "r, eta_dim and the number of params",
                &format!("at most {MAX_CALLBACK_DIM}"),
                d as f64,
            ));
        }
        let plant = CallbackPlant { callbacks, params };
        plant.validate_values(&plant.params)?;
        Ok(plant)
    }

    /// Parameter names, in the callbacks' order.
    pub fn param_names(&self) -> Vec<&str> {
        self.callbacks
            .param_names()
            .iter()
            .map(String::as_str)
            .collect()
    }

    /// Parameter values, in the order of [`CallbackPlant::param_names`].
    pub fn param_values(&self) -> Vec<f64> {
        self.params.clone()
    }

    /// Every parameter must be finite (named `PythonPlant.<name>` in the error).
    pub fn validate_values(&self, values: &[f64]) -> Result<()> {
        for (name, v) in self.callbacks.param_names().iter().zip(values) {
            crate::error::finite(&format!("PythonPlant.{name}"), *v)?;
        }
        Ok(())
    }

    /// The same callbacks with other parameter values (e.g. one per lane). Not
    /// validated: see [`CallbackPlant::with_params`].
    pub fn with_values<V: Copy>(&self, values: &[V]) -> CallbackPlant<V> {
        CallbackPlant {
            callbacks: Arc::clone(&self.callbacks),
            params: values.to_vec(),
        }
    }

    /// A copy with the named parameters changed, validated.
    pub fn with_params(&self, changes: &[(&str, f64)]) -> Result<Self> {
        let names = self.callbacks.param_names();
        let mut values = self.params.clone();
        for &(name, value) in changes {
            let j = names.iter().position(|n| n == name).ok_or_else(|| {
                crate::Error::UnknownParameter {
                    plant: "PythonPlant".to_owned(),
                    name: name.to_owned(),
                    allowed: names.join(", "),
                }
            })?;
            values[j] = value;
        }
        self.validate_values(&values)?;
        Ok(self.with_values(&values))
    }
}

impl<V: Real> CallbackPlant<V> {
    /// Runs `each(l, xi_l, eta_l, params_l)` for every lane, on stack buffers.
    #[inline]
    fn per_lane(&self, xi: &[V], eta: &[V], mut each: impl FnMut(usize, &[f64], &[f64], &[f64])) {
        let (mut x, mut e, mut p) = (
            [0.0; MAX_CALLBACK_DIM],
            [0.0; MAX_CALLBACK_DIM],
            [0.0; MAX_CALLBACK_DIM],
        );
        let (r, m, n) = (xi.len(), eta.len(), self.params.len());
        for l in 0..V::WIDTH {
            gather(xi, l, &mut x[..r]);
            gather(eta, l, &mut e[..m]);
            gather(&self.params, l, &mut p[..n]);
            each(l, &x[..r], &e[..m], &p[..n]);
        }
    }
}

impl<V: Real> Plant<V> for CallbackPlant<V> {
    fn r(&self) -> usize {
        self.callbacks.r()
    }
    fn eta_dim(&self) -> usize {
        self.callbacks.eta_dim()
    }
    fn drift_gain(&self, xi: &[V], eta: &[V]) -> (V, V) {
        let (mut f, mut g) = (V::splat(0.0), V::splat(0.0));
        self.per_lane(xi, eta, |l, x, e, p| {
            f.set_lane(l, self.callbacks.f(x, e, p));
            g.set_lane(l, self.callbacks.g(x, e, p));
        });
        (f, g)
    }
    fn internal(&self, xi: &[V], eta: &[V], eta_next: &mut [V]) {
        let mut out = [0.0; MAX_CALLBACK_DIM];
        let m = eta_next.len();
        self.per_lane(xi, eta, |l, x, e, p| {
            self.callbacks.p(x, e, p, &mut out[..m]);
            for (next, v) in eta_next.iter_mut().zip(&out[..m]) {
                next.set_lane(l, *v);
            }
        });
    }
    fn disturbance_gain(&self) -> V {
        let mut d = V::splat(0.0);
        let mut p = [0.0; MAX_CALLBACK_DIM];
        let n = self.params.len();
        for l in 0..V::WIDTH {
            gather(&self.params, l, &mut p[..n]);
            d.set_lane(l, self.callbacks.dgain(&p[..n]));
        }
        d
    }
}
