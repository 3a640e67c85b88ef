//! Plants whose `f`, `g`, `p` are host-language callbacks (the Python bindings use
//! this for `PythonPlant`): evaluated one run at a time, so slow, and meant for
//! prototyping. A callback that fails returns NaN (the run is flagged diverged);
//! the host keeps the error and raises it after the run. Only live runs are
//! evaluated: the step loop marks the lanes of runs that stopped, and the spare lanes
//! of a partial batch, with [`Plant::set_live`].

use std::fmt::Debug;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use super::Plant;
use crate::error::{Error, Result};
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
    /// The lanes the callbacks are called for.
    live: LiveLanes,
}

/// The lanes of a batch still running, as bits (bit `l` for lane `l`; lanes from 64 on
/// always count as live). Atomic only so that the plant stays `Sync`: a batch's plant
/// is used by the one thread that runs the batch.
#[derive(Debug)]
struct LiveLanes(AtomicU64);

impl LiveLanes {
    fn all() -> Self {
        LiveLanes(AtomicU64::new(u64::MAX))
    }

    fn set(&self, live: &[bool]) {
        let bits = live
            .iter()
            .take(64)
            .enumerate()
            .fold(
                u64::MAX,
                |bits, (l, &on)| if on { bits } else { bits & !(1 << l) },
            );
        self.0.store(bits, Ordering::Relaxed);
    }

    fn contains(&self, l: usize) -> bool {
        l >= 64 || self.0.load(Ordering::Relaxed) & (1 << l) != 0
    }
}

impl Clone for LiveLanes {
    fn clone(&self) -> Self {
        LiveLanes(AtomicU64::new(self.0.load(Ordering::Relaxed)))
    }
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
    /// The plant with parameter values `params` (one per name of
    /// [`PlantCallbacks::param_names`], in that order), checked: `r >= 1`, `r`, `eta_dim`
    /// and the number of parameters at most [`MAX_CALLBACK_DIM`], one value per
    /// parameter, every value finite.
    pub fn new(callbacks: Arc<dyn PlantCallbacks>, params: Vec<f64>) -> Result<Self> {
        if callbacks.r() == 0 {
            return Err(Error::out_of_range("r", "an integer >= 1", 0usize));
        }
        let dims = [
            ("r", callbacks.r()),
            ("eta_dim", callbacks.eta_dim()),
            ("the number of params", callbacks.param_names().len()),
        ];
        if let Some(&(name, d)) = dims.iter().find(|(_, d)| *d > MAX_CALLBACK_DIM) {
            return Err(Error::out_of_range(
                name,
                &format!("at most {MAX_CALLBACK_DIM}"),
                d,
            ));
        }
        let plant = CallbackPlant {
            callbacks,
            params,
            live: LiveLanes::all(),
        };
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

    /// One value per parameter, every one finite (named `PythonPlant.<name>` in the error).
    pub fn validate_values(&self, values: &[f64]) -> Result<()> {
        let names = self.callbacks.param_names();
        super::check_count("PythonPlant", names, values.len())?;
        for (name, v) in names.iter().zip(values) {
            crate::error::finite(&format!("PythonPlant.{name}"), *v)?;
        }
        Ok(())
    }

    /// The same callbacks with parameter `j` set to `value(j, params[j])`, e.g. one value
    /// per lane; a value for every parameter, as the plant enumerates them. Not
    /// validated: see [`CallbackPlant::with_params`].
    pub fn map_values<V>(&self, value: impl FnMut(usize, f64) -> V) -> CallbackPlant<V> {
        CallbackPlant {
            callbacks: Arc::clone(&self.callbacks),
            params: super::mapped(&self.params, value),
            live: LiveLanes::all(),
        }
    }

    /// A copy with the named parameters changed, validated.
    pub fn with_params(&self, changes: &[(&str, f64)]) -> Result<Self> {
        let names = self.callbacks.param_names();
        let mut values = self.params.clone();
        for &(name, value) in changes {
            let j =
                names
                    .iter()
                    .position(|n| n == name)
                    .ok_or_else(|| Error::UnknownParameter {
                        plant: "PythonPlant".to_owned(),
                        name: name.to_owned(),
                        allowed: names.join(", "),
                    })?;
            values[j] = value;
        }
        self.validate_values(&values)?;
        Ok(CallbackPlant {
            callbacks: Arc::clone(&self.callbacks),
            params: values,
            live: LiveLanes::all(),
        })
    }
}

impl<V: Real> CallbackPlant<V> {
    /// Runs `each(l, xi_l, eta_l, params_l)` for every live lane, on stack buffers.
    #[inline]
    fn per_lane(&self, xi: &[V], eta: &[V], mut each: impl FnMut(usize, &[f64], &[f64], &[f64])) {
        let (mut x, mut e, mut p) = (
            [0.0; MAX_CALLBACK_DIM],
            [0.0; MAX_CALLBACK_DIM],
            [0.0; MAX_CALLBACK_DIM],
        );
        let (r, m, n) = (xi.len(), eta.len(), self.params.len());
        for l in (0..V::WIDTH).filter(|&l| self.live.contains(l)) {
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
        let (mut f, mut g) = (V::splat(f64::NAN), V::splat(f64::NAN));
        self.per_lane(xi, eta, |l, x, e, p| {
            f.set_lane(l, self.callbacks.f(x, e, p));
            g.set_lane(l, self.callbacks.g(x, e, p));
        });
        (f, g)
    }
    fn internal(&self, xi: &[V], eta: &[V], eta_next: &mut [V]) {
        let mut out = [0.0; MAX_CALLBACK_DIM];
        let m = eta_next.len();
        eta_next.fill(V::splat(f64::NAN));
        self.per_lane(xi, eta, |l, x, e, p| {
            self.callbacks.p(x, e, p, &mut out[..m]);
            for (next, v) in eta_next.iter_mut().zip(&out[..m]) {
                next.set_lane(l, *v);
            }
        });
    }
    fn disturbance_gain(&self) -> V {
        let mut d = V::splat(f64::NAN);
        let mut p = [0.0; MAX_CALLBACK_DIM];
        let n = self.params.len();
        for l in (0..V::WIDTH).filter(|&l| self.live.contains(l)) {
            gather(&self.params, l, &mut p[..n]);
            d.set_lane(l, self.callbacks.dgain(&p[..n]));
        }
        d
    }
    fn evaluates_per_run(&self) -> bool {
        true
    }
    fn set_live(&self, live: &[bool]) {
        self.live.set(live);
    }
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::AtomicUsize;

    use super::*;
    use crate::control::registry::fixtures::paper;
    use crate::control::SmpcConfig;
    use crate::engine::{DivergenceReason, Study};
    use crate::montecarlo::{monte_carlo, RunControl};
    use crate::{BuiltinPlant, RunConfig, Signal, Smpc};

    /// `x1(k+1) = 2 x1(k) + 1e-9 u(k)` (r = 1), counting the calls of `f`, and those at a
    /// state beyond `THRESHOLD` (where a Python `f` might raise).
    #[derive(Debug, Default)]
    struct Doubling {
        calls: AtomicUsize,
        beyond: AtomicUsize,
        names: Vec<String>,
    }

    const THRESHOLD: f64 = 100.0;

    impl PlantCallbacks for Doubling {
        fn r(&self) -> usize {
            1
        }
        fn eta_dim(&self) -> usize {
            0
        }
        fn param_names(&self) -> &[String] {
            &self.names
        }
        fn f(&self, xi: &[f64], _: &[f64], _: &[f64]) -> f64 {
            self.calls.fetch_add(1, Ordering::Relaxed);
            if xi[0].abs() > THRESHOLD {
                self.beyond.fetch_add(1, Ordering::Relaxed);
            }
            2.0 * xi[0]
        }
        fn g(&self, _: &[f64], _: &[f64], _: &[f64]) -> f64 {
            1e-9
        }
        fn p(&self, _: &[f64], _: &[f64], _: &[f64], _: &mut [f64]) {}
        fn dgain(&self, _: &[f64]) -> f64 {
            1.0
        }
    }

    fn doubling() -> (Arc<Doubling>, BuiltinPlant) {
        let callbacks = Arc::new(Doubling::default());
        let plant = CallbackPlant::new(callbacks.clone(), Vec::new()).unwrap();
        (callbacks, BuiltinPlant::Callback(plant))
    }

    fn calls(c: &Doubling) -> (usize, usize) {
        (
            c.calls.load(Ordering::Relaxed),
            c.beyond.load(Ordering::Relaxed),
        )
    }

    fn on_big_stack<T: Send>(f: impl FnOnce() -> T + Send) -> T {
        std::thread::scope(|s| {
            std::thread::Builder::new()
                .stack_size(64 << 20)
                .spawn_scoped(s, f)
                .unwrap()
                .join()
                .unwrap()
        })
    }

    #[test]
    fn only_live_runs_are_evaluated() {
        // The input (at most 1, times g = 1e-9) cannot stop the doubling: from x0 = 1 the
        // state is 2^k, beyond the threshold first at k = 7.
        let ctrl = paper(
            &Smpc::new(SmpcConfig {
                gamma: 0.0,
                sigma: 0.0,
                u_min: Some(-1.0),
                u_max: Some(1.0),
                ..SmpcConfig::new(vec![])
            })
            .unwrap(),
        );
        let cfg = |x0: &'static [f64; 1]| RunConfig {
            steps: 20,
            reference: Signal::Constant(0.0),
            disturbance: Signal::Constant(0.0),
            x0,
            eta0: None,
            threshold: THRESHOLD,
        };
        let ((plant_calls, model_calls), tr) = on_big_stack(|| {
            let ((pc, plant), (mc, model)) = (doubling(), doubling());
            let tr = crate::simulate(&plant, &model, &ctrl, &cfg(&[1.0])).unwrap();
            ((calls(&pc), calls(&mc)), tr)
        });
        assert_eq!(tr.divergence, Some((7, DivergenceReason::StateBound)));
        // Steps 0 .. 6 advance the plant and evaluate the model; step 7 neither.
        assert_eq!(plant_calls, (7, 0));
        assert_eq!(model_calls, (7, 0));

        // A study: each run once per step, none for the spare lanes of a batch.
        for runs in [1, 3, 40] {
            let ((pc, plant), (mc, model)) = (doubling(), doubling());
            let cfg = cfg(&[1e-6]);
            let scenario = cfg.scenario(&plant).unwrap();
            let study = Study {
                plant: &plant,
                model: &model,
                controller: &ctrl,
                scenario: &scenario,
            };
            let out = monte_carlo(&study, 0, runs, &[], Some(1), &RunControl::default()).unwrap();
            assert!(out.metrics.iter().all(|m| m.divergence.is_none()));
            assert_eq!(calls(&pc), (20 * runs, 0), "{runs} runs");
            assert_eq!(calls(&mc), (20 * runs, 0), "{runs} runs");
        }
    }
}

/// Parameter values: counts checked, values mapped one per parameter.
#[cfg(test)]
mod value_tests {
    use super::*;
    use crate::lanes::Lanes;

    /// `x(k+1) = a x(k) + u(k)`, parameters `names` (`a` first).
    #[derive(Debug)]
    struct Linear {
        names: Vec<String>,
    }

    impl PlantCallbacks for Linear {
        fn r(&self) -> usize {
            1
        }
        fn eta_dim(&self) -> usize {
            0
        }
        fn param_names(&self) -> &[String] {
            &self.names
        }
        fn f(&self, xi: &[f64], _: &[f64], params: &[f64]) -> f64 {
            params[0] * xi[0]
        }
        fn g(&self, _: &[f64], _: &[f64], _: &[f64]) -> f64 {
            1.0
        }
        fn p(&self, _: &[f64], _: &[f64], _: &[f64], _: &mut [f64]) {}
        fn dgain(&self, _: &[f64]) -> f64 {
            1.0
        }
    }

    fn linear(names: &[&str]) -> Arc<dyn PlantCallbacks> {
        Arc::new(Linear {
            names: names.iter().map(|n| n.to_string()).collect(),
        })
    }

    #[test]
    fn new_takes_one_value_per_parameter() {
        for values in [vec![], vec![0.5, 2.0]] {
            let err = CallbackPlant::new(linear(&["a"]), values.clone()).unwrap_err();
            assert_eq!(
                err,
                Error::Mismatch(format!(
                    "parameter values must be one per parameter of PythonPlant (a): 1 expected, got {}",
                    values.len()
                ))
            );
        }
        let names: Vec<String> = (0..=MAX_CALLBACK_DIM).map(|i| format!("p{i}")).collect();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let err = CallbackPlant::new(linear(&names), vec![0.0; 33]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "the number of params must be at most 32, got 33"
        );
        let plant = CallbackPlant::new(linear(&["a", "b"]), vec![0.5, 2.0]).unwrap();
        assert_eq!(
            plant.validate_values(&[0.5]).unwrap_err().to_string(),
            "parameter values must be one per parameter of PythonPlant (a, b): 2 expected, got 1"
        );
        assert_eq!(
            plant.with_params(&[("b", 3.0)]).unwrap().param_values(),
            [0.5, 3.0]
        );
    }

    #[test]
    fn map_values_gives_each_lane_its_parameters() {
        let plant = CallbackPlant::new(linear(&["a", "b"]), vec![0.5, 2.0]).unwrap();
        let lanes: CallbackPlant<Lanes<4>> =
            plant.map_values(|j, v| Lanes(std::array::from_fn(|l| v + (j * 10 + l) as f64)));
        let x = Lanes([1.0, 2.0, 3.0, 4.0]);
        let (f, g) = lanes.drift_gain(&[x], &[]);
        assert_eq!(f.0, [0.5, 3.0, 7.5, 14.0]); // (0.5 + l) * x_l
        assert_eq!(g.0, [1.0; 4]);
    }
}
