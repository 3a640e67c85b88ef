//! State-space plants in their own coordinates (docs/theory.md, section 12): the user's
//! `dx/dt = F(x, u, d)` or `x(k+1) = F(x, u, d)` with output `y = h(x)`, and the normal
//! form (1) derived from them (`smpc_rs.derivation`, with SymPy): the coordinates
//! `xi(x)`, and `f(x)`, `g(x)` of the `x_r` equation.
//!
//! In the engine the plant's state `x` is the loop's `eta` and `xi = xi(x)`: the plant
//! advances both itself ([`Plant::advance`]) by integrating its equations over the sample,
//! and the law reads `xi` and, through the model's `f`, `g`, the state `x`.
//!
//! The equations arrive as expression sources over numbered slots (the translation of
//! the user's names is the Python layer's): `eta1 .. eta_n` the state, `eta_{n+1}` the
//! input `u`, `eta_{n+2}` the disturbance `d`, `eta_{n+3} ..` the `let` values in order;
//! `par1 .. par_k` the parameters. The derived `xi`, `f`, `g` read the state, then (for a
//! model not affine in `u`, docs/theory.md 12.6) the input they are linearised at
//! `eta_{n+1}`, then the derived model's intermediate values (12.5), each computed once
//! from the slots before it.

use std::sync::Arc;

use super::named_values::with_values;
use super::Plant;
use crate::error::{Error, Result};
use crate::expr::{Program, Scope};
use crate::lanes::Real;

/// At most this many states.
pub const MAX_STATES: usize = 16;
/// At most this many `let` values.
pub const MAX_LETS: usize = 32;
/// At most this many intermediate values of the derived model.
pub const MAX_INTERMEDIATES: usize = 128;

/// How the true plant moves over one sample `ts` with `u(k)`, `d(k)` held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Integration {
    /// The equations are the update `x(k+1) = F(x, u, d)`.
    Discrete,
    /// `substeps` forward-Euler steps of `ts / substeps` of `dx/dt = F(x, u, d)`.
    Euler {
        /// Steps per sample (`>= 1`).
        substeps: usize,
    },
    /// `substeps` classic fourth-order Runge-Kutta steps of `ts / substeps`.
    Rk4 {
        /// Steps per sample (`>= 1`).
        substeps: usize,
    },
}

/// The equations of a state-space plant, as expression sources over the slots of the
/// module doc.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpaceEquations {
    /// The state names as the user wrote them (for messages).
    pub states: Vec<String>,
    /// The `let` values, in order; each may read the state, `u`, `d` and earlier ones.
    pub lets: Vec<String>,
    /// `F(x, u, d)`, one source per state.
    pub dynamics: Vec<String>,
    /// The derived model's named intermediate values, in order: each reads the state
    /// (`eta1 .. eta_n`), a linearised model's input point, the parameters and the ones
    /// before it; the coordinates, `f` and `g` read them after those. Empty for most models.
    pub intermediates: Vec<String>,
    /// Whether `y(k+r)` is not affine in `u`, so that `f`, `g` are its linearisation at
    /// an input `v` (slot `eta_{n+1}`, docs/theory.md 12.6) and the law iterates it.
    pub linearised: bool,
    /// The derived normal-form coordinates `xi_1(x) .. xi_r(x)` (`r >= 1` of them).
    pub coordinates: Vec<String>,
    /// The derived drift `f(x)` of the `x_r` equation.
    pub f: String,
    /// The derived input gain `g(x)`.
    pub g: String,
    /// The derived gain of a matched `d` in the `x_r` equation (parameters only; 0 if
    /// `d` is unmatched or absent).
    pub dgain: String,
    /// The sampling period (s): the law's sample, over which a continuous model is integrated.
    pub ts: f64,
    /// How the plant moves over a sample.
    pub integration: Integration,
    /// Whether the equations read `d`.
    pub uses_d: bool,
}

/// A state-space plant's compiled equations, shared by every copy and lane.
#[derive(Debug, PartialEq)]
struct StateSpaceModel {
    equations: StateSpaceEquations,
    param_names: Vec<String>,
    lets: Vec<Program>,
    dynamics: Vec<Program>,
    intermediates: Vec<Program>,
    coordinates: Vec<Program>,
    f: Program,
    g: Program,
    dgain: Program,
}

/// A plant given by state-space equations (kind `"StateSpace"`), with per-run (per-lane)
/// parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpacePlant<V = f64> {
    model: Arc<StateSpaceModel>,
    params: Vec<V>,
    /// Each program's hoisted values: the lets, the dynamics, the intermediates, the
    /// coordinates, f, g, dgain.
    hoisted: Vec<Vec<V>>,
}

/// The parameter names the sources use: `par1 .. par_k`.
fn slot_params(count: usize) -> Vec<String> {
    (1..=count).map(|j| format!("par{j}")).collect()
}

impl StateSpacePlant {
    /// Compiles the equations; `params` are the parameters by name with their values.
    pub fn new(equations: StateSpaceEquations, params: Vec<(String, f64)>) -> Result<Self> {
        let n = equations.states.len();
        if !(1..=MAX_STATES).contains(&n) {
            return Err(Error::out_of_range(
                "StateSpace.states",
                &format!("between 1 and {MAX_STATES} states"),
                n,
            ));
        }
        if equations.lets.len() > MAX_LETS {
            return Err(Error::out_of_range(
                "StateSpace.let",
                &format!("at most {MAX_LETS} entries"),
                equations.lets.len(),
            ));
        }
        if equations.intermediates.len() > MAX_INTERMEDIATES {
            return Err(Error::out_of_range(
                "StateSpace derived intermediates",
                &format!(
                    "at most {MAX_INTERMEDIATES} named values in the derived model (fewer let \
                     names built on each other, or a lower relative degree)"
                ),
                equations.intermediates.len(),
            ));
        }
        if equations.dynamics.len() != n {
            return Err(Error::Length {
                name: "StateSpace dynamics".to_owned(),
                expected: format!("one expression per state ({n})"),
                got: equations.dynamics.len(),
            });
        }
        if equations.coordinates.is_empty() || equations.coordinates.len() > n {
            return Err(Error::out_of_range(
                "StateSpace relative degree",
                &format!("between 1 and the number of states ({n})"),
                equations.coordinates.len(),
            ));
        }
        let ts = equations.ts;
        if !(ts.is_finite() && ts > 0.0) {
            return Err(Error::out_of_range(
                "StateSpace.ts",
                "a finite number > 0",
                ts,
            ));
        }
        if let Integration::Euler { substeps } | Integration::Rk4 { substeps } =
            equations.integration
        {
            if substeps == 0 {
                return Err(Error::out_of_range(
                    "StateSpace.substeps",
                    "an integer >= 1",
                    substeps,
                ));
            }
        }
        let (names, values): (Vec<String>, Vec<f64>) = params.into_iter().unzip();
        let slots = slot_params(names.len());
        let scope = |eta_dim: usize| Scope {
            r: 0,
            eta_dim,
            params: &slots,
        };
        let compile_all = |what: &str, sources: &[String], eta_dim: &dyn Fn(usize) -> usize| {
            sources
                .iter()
                .enumerate()
                .map(|(i, src)| Program::compile(&format!("{what}[{i}]"), src, &scope(eta_dim(i))))
                .collect::<Result<Vec<_>>>()
        };
        let lets = compile_all("let", &equations.lets, &|i| n + 2 + i)?;
        let all = n + 2 + equations.lets.len();
        let dynamics = compile_all("dynamics", &equations.dynamics, &|_| all)?;
        let base = n + usize::from(equations.linearised);
        let intermediates = compile_all("intermediate", &equations.intermediates, &|i| base + i)?;
        let model_slots = base + equations.intermediates.len();
        let coordinates = compile_all("xi", &equations.coordinates, &|_| model_slots)?;
        let model = StateSpaceModel {
            f: Program::compile("f", &equations.f, &scope(model_slots))?,
            g: Program::compile("g", &equations.g, &scope(model_slots))?,
            dgain: Program::compile("dgain", &equations.dgain, &scope(0))?,
            lets,
            dynamics,
            intermediates,
            coordinates,
            param_names: names,
            equations,
        };
        let model = Arc::new(model);
        StateSpacePlant::validate_with(&model, &values)?;
        Ok(StateSpacePlant::prepared(model, values))
    }

    /// Parameter names, in the order given.
    pub fn param_names(&self) -> Vec<&str> {
        self.model.param_names.iter().map(String::as_str).collect()
    }

    /// Parameter values, in the order of [`StateSpacePlant::param_names`].
    pub fn param_values(&self) -> Vec<f64> {
        self.params.clone()
    }

    /// The equations it was built from.
    pub fn equations(&self) -> &StateSpaceEquations {
        &self.model.equations
    }

    fn validate_with(model: &StateSpaceModel, values: &[f64]) -> Result<()> {
        super::check_count("StateSpace", &model.param_names, values.len())?;
        for (name, v) in model.param_names.iter().zip(values) {
            crate::error::finite(&format!("StateSpace.{name}"), *v)?;
        }
        Ok(())
    }

    /// One value per parameter, every one finite.
    pub fn validate_values(&self, values: &[f64]) -> Result<()> {
        Self::validate_with(&self.model, values)
    }

    /// The same equations with parameter `j` set to `value(j, params[j])`.
    pub fn map_values<V: Real>(&self, value: impl FnMut(usize, f64) -> V) -> StateSpacePlant<V> {
        let params = super::mapped(&self.params, value);
        StateSpacePlant::prepared(Arc::clone(&self.model), params)
    }

    /// A copy with the named parameters changed, validated.
    pub fn with_params(&self, changes: &[(&str, f64)]) -> Result<Self> {
        let values =
            super::changed_values("StateSpace", &self.model.param_names, &self.params, changes)?;
        self.validate_values(&values)?;
        Ok(StateSpacePlant::prepared(Arc::clone(&self.model), values))
    }

    /// `F(x, u, d)` (continuous: `dx/dt`; discrete: `x(k+1)`) at one point.
    pub fn dynamics_at(&self, x: &[f64], u: f64, d: f64) -> Result<Vec<f64>> {
        self.check_state_len(x)?;
        let mut out = vec![0.0; x.len()];
        let mut slots = vec![0.0; self.slots()];
        self.rates(&mut slots, x, u, d, &mut out);
        Ok(out)
    }

    /// The normal-form coordinates `xi(x)` at one point.
    pub fn xi_from_state(&self, x: &[f64]) -> Result<Vec<f64>> {
        self.check_state_len(x)?;
        let mut xi = vec![0.0; self.model.coordinates.len()];
        self.coordinates(x, &mut xi);
        Ok(xi)
    }

    fn check_state_len(&self, x: &[f64]) -> Result<()> {
        let n = self.model.equations.states.len();
        if x.len() == n {
            return Ok(());
        }
        Err(Error::Length {
            name: "x".to_owned(),
            expected: format!(
                "one value per state ({n}: {})",
                self.model.equations.states.join(", ")
            ),
            got: x.len(),
        })
    }
}

impl<V: Real> StateSpacePlant<V> {
    /// The plant with its loop-invariant (parameter-only) values computed.
    fn prepared(model: Arc<StateSpaceModel>, params: Vec<V>) -> Self {
        let programs = model
            .lets
            .iter()
            .chain(&model.dynamics)
            .chain(&model.intermediates)
            .chain(&model.coordinates)
            .chain([&model.f, &model.g, &model.dgain]);
        let hoisted = programs.map(|prog| prog.prepare(&params)).collect();
        StateSpacePlant {
            model,
            params,
            hoisted,
        }
    }

    /// The values one evaluation of the equations reads: the state, `u`, `d`, the lets.
    fn slots(&self) -> usize {
        self.model.equations.states.len() + 2 + self.model.lets.len()
    }

    /// `F(x, u, d)` into `out`, with the state, `u`, `d` and the `let` values in `slots`
    /// (the `let` values computed in order, each reading the slots before its own).
    #[inline(always)]
    fn rates(&self, slots: &mut [V], x: &[V], u: V, d: V, out: &mut [V]) {
        let n = x.len();
        slots[..n].copy_from_slice(x);
        slots[n] = u;
        slots[n + 1] = d;
        let lets = self.model.lets.len();
        for (j, prog) in self.model.lets.iter().enumerate() {
            let (read, rest) = slots.split_at_mut(n + 2 + j);
            rest[0] = prog.eval_prepared(&[], read, &self.params, &self.hoisted[j]);
        }
        for (i, (prog, o)) in self.model.dynamics.iter().zip(out.iter_mut()).enumerate() {
            *o = prog.eval_prepared(&[], slots, &self.params, &self.hoisted[lets + i]);
        }
    }

    /// Where the intermediates' hoisted values start.
    fn hoisted_intermediates(&self) -> usize {
        self.model.lets.len() + self.model.dynamics.len()
    }

    /// Where the coordinates' hoisted values start (then f's, g's, dgain's).
    fn hoisted_coordinates(&self) -> usize {
        self.hoisted_intermediates() + self.model.intermediates.len()
    }

    /// Whether the derived model reads the state alone (no linearisation point, no
    /// intermediates): then it is evaluated over `x` in place.
    #[inline(always)]
    fn reads_the_state_alone(&self) -> bool {
        self.model.intermediates.is_empty() && !self.model.equations.linearised
    }

    /// `eval(slots)` with `slots` the state `x`, a linearised model's input point `at`, and
    /// the derived model's intermediate values (each computed once, in order, by
    /// [`with_values`]): what the coordinates, `f` and `g` read.
    #[inline(always)]
    fn with_intermediates<R>(&self, x: &[V], at: V, eval: impl FnOnce(&[V]) -> R) -> R {
        let first = self.hoisted_intermediates();
        let hoisted = &self.hoisted[first..first + self.model.intermediates.len()];
        let point = self.model.equations.linearised.then_some(at);
        let values = (&self.model.intermediates[..], &self.params[..], hoisted);
        with_values((&[], x, point), values, eval)
    }

    /// `f`, `g` over the model's slots.
    #[inline(always)]
    fn drift_gain_over(&self, slots: &[V]) -> (V, V) {
        let (p, h) = (&self.params, &self.hoisted);
        let first = self.hoisted_coordinates() + self.model.coordinates.len();
        (
            self.model.f.eval_prepared(&[], slots, p, &h[first]),
            self.model.g.eval_prepared(&[], slots, p, &h[first + 1]),
        )
    }

    /// The coordinates over the model's slots.
    #[inline(always)]
    fn coordinates_over(&self, slots: &[V], xi: &mut [V]) {
        let first = self.hoisted_coordinates();
        for (i, (prog, out)) in self.model.coordinates.iter().zip(xi.iter_mut()).enumerate() {
            *out = prog.eval_prepared(&[], slots, &self.params, &self.hoisted[first + i]);
        }
    }
}

// The methods that evaluate programs are out of line in unoptimised (test) builds: there
// each inlined evaluation keeps its own 32-lane stack, and together they overflowed a test
// thread's stack in the engine's loop (as the planner's would).
impl<V: Real> Plant<V> for StateSpacePlant<V> {
    fn r(&self) -> usize {
        self.model.coordinates.len()
    }
    /// The engine's `eta` is the plant's state `x`.
    fn eta_dim(&self) -> usize {
        self.model.equations.states.len()
    }
    /// `f(x)`, `g(x)` at the state `x = eta` (a linearised model's at the input 0).
    #[inline(always)]
    fn drift_gain(&self, xi: &[V], x: &[V]) -> (V, V) {
        self.drift_gain_at(xi, x, V::splat(0.0))
    }
    const MAY_LINEARISE: bool = true;
    fn linearised(&self) -> bool {
        self.model.equations.linearised
    }
    /// `f(x; at)`, `g(x; at)`: the derived model reads the state (and, linearised, `at`).
    /// Evaluated in place when it reads the state alone (a closure called from two places
    /// is not inlined: +8 % instructions per step for the StateSpace ship, measured).
    #[cfg_attr(not(debug_assertions), inline(always))]
    #[cfg_attr(debug_assertions, inline(never))]
    fn drift_gain_at(&self, _xi: &[V], x: &[V], at: V) -> (V, V) {
        if self.reads_the_state_alone() {
            return self.drift_gain_over(x);
        }
        self.with_intermediates(x, at, |slots| self.drift_gain_over(slots))
    }
    /// A state-space plant has no `u`-free internal dynamics to predict: its state moves
    /// with `u` ([`Plant::advance`], by which the horizon law rolls it forward,
    /// docs/theory.md, Section 11.5). NaN, so that a use of it stops the run instead of
    /// using a wrong prediction.
    #[inline(always)]
    fn internal(&self, _xi: &[V], _eta: &[V], eta_next: &mut [V]) {
        eta_next.fill(V::splat(f64::NAN));
    }
    #[cfg_attr(not(debug_assertions), inline(always))]
    #[cfg_attr(debug_assertions, inline(never))]
    fn disturbance_gain(&self) -> V {
        let h = self.hoisted.last().expect("dgain is always prepared");
        self.model.dgain.eval_prepared(&[], &[], &self.params, h)
    }
    fn gain_is_constant(&self) -> bool {
        !self.model.g.reads_state()
    }
    const MAY_ADVANCE_ITSELF: bool = true;
    fn advances_itself(&self) -> bool {
        true
    }
    #[cfg_attr(not(debug_assertions), inline(always))]
    #[cfg_attr(debug_assertions, inline(never))]
    fn coordinates(&self, x: &[V], xi: &mut [V]) {
        if self.reads_the_state_alone() {
            return self.coordinates_over(x, xi);
        }
        // The coordinates never read a linearised model's point (0 in its slot).
        self.with_intermediates(x, V::splat(0.0), |slots| self.coordinates_over(slots, xi))
    }
    /// The evaluation's slots and the integrator's three vectors of the state's length.
    fn scratch_len(&self) -> usize {
        self.slots() + 3 * self.model.equations.states.len()
    }
    #[cfg_attr(not(debug_assertions), inline(always))]
    #[cfg_attr(debug_assertions, inline(never))]
    fn advance(&self, xi: &mut [V], x: &mut [V], scratch: &mut [V], u: V, d: V) {
        let n = x.len();
        let (slots, rest) = scratch.split_at_mut(self.slots());
        let (rate, rest) = rest.split_at_mut(n);
        let (stage, sum) = rest.split_at_mut(n);
        let ts = self.model.equations.ts;
        match self.model.equations.integration {
            Integration::Discrete => {
                self.rates(slots, x, u, d, rate);
                x.copy_from_slice(rate);
            }
            Integration::Euler { substeps } => {
                let h = ts / substeps as f64;
                for _ in 0..substeps {
                    self.rates(slots, x, u, d, rate);
                    for (xj, &dx) in x.iter_mut().zip(rate.iter()) {
                        *xj = *xj + dx * h;
                    }
                }
            }
            Integration::Rk4 { substeps } => {
                let h = ts / substeps as f64;
                for _ in 0..substeps {
                    rk4_step(x, h, [rate, stage, &mut sum[..n]], |at, out| {
                        self.rates(slots, at, u, d, out)
                    });
                }
            }
        }
        self.coordinates(x, xi);
    }
}

/// One classic Runge-Kutta step of length `h` of `dx/dt = rates(x)`, in place; `k`,
/// `stage` and `sum` are scratch of the state's length.
#[inline(always)]
fn rk4_step<V: Real>(
    x: &mut [V],
    h: f64,
    [k, stage, sum]: [&mut [V]; 3],
    mut rates: impl FnMut(&[V], &mut [V]),
) {
    rates(x, k);
    for i in 0..x.len() {
        sum[i] = k[i];
        stage[i] = x[i] + k[i] * (0.5 * h);
    }
    // k2, k3, k4: each evaluated at the stage the previous one gives.
    for (weight, next) in [(2.0, Some(0.5 * h)), (2.0, Some(h)), (1.0, None)] {
        rates(stage, k);
        for i in 0..x.len() {
            sum[i] = sum[i] + k[i] * weight;
            if let Some(next) = next {
                stage[i] = x[i] + k[i] * next;
            }
        }
    }
    for i in 0..x.len() {
        x[i] = x[i] + sum[i] * (h / 6.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `dx/dt = -a x + u` (one state, output x): the sources as the Python layer writes them.
    fn decay(integration: Integration) -> StateSpacePlant {
        let equations = StateSpaceEquations {
            states: vec!["x".into()],
            lets: vec![],
            dynamics: vec!["-par1*eta1 + eta2 + eta3".into()],
            intermediates: vec![],
            linearised: false,
            coordinates: vec!["eta1".into()],
            f: "eta1 - 0.1*par1*eta1".into(),
            g: "0.1".into(),
            dgain: "0.1".into(),
            ts: 0.1,
            integration,
            uses_d: true,
        };
        StateSpacePlant::new(equations, vec![("a".into(), 2.0)]).unwrap()
    }

    fn one_sample(p: &StateSpacePlant, x0: f64, u: f64) -> (f64, f64) {
        let (mut xi, mut x) = ([0.0], [x0]);
        let mut scratch = vec![0.0; Plant::<f64>::scratch_len(p)];
        p.advance(&mut xi, &mut x, &mut scratch, u, 0.0);
        (xi[0], x[0])
    }

    #[test]
    fn euler_rk4_and_discrete_samples_match_their_formulas() {
        let (a, ts, u, x0) = (2.0_f64, 0.1, 0.7, 0.3);
        let euler = decay(Integration::Euler { substeps: 1 });
        let (xi, x) = one_sample(&euler, x0, u);
        assert_eq!(x, x0 + (-a * x0 + u) * ts);
        assert_eq!(xi, x);
        // Two substeps of ts/2.
        let halves = decay(Integration::Euler { substeps: 2 });
        let mid = x0 + (-a * x0 + u) * (ts / 2.0);
        assert_eq!(
            one_sample(&halves, x0, u).1,
            mid + (-a * mid + u) * (ts / 2.0)
        );
        // RK4 against the exact solution of the linear ODE (local error ~ (a ts)^5 / 120).
        let exact = u / a + (x0 - u / a) * (-a * ts).exp();
        let rk4 = decay(Integration::Rk4 { substeps: 1 });
        assert!((one_sample(&rk4, x0, u).1 - exact).abs() < 3e-7);
        let fine = decay(Integration::Rk4 { substeps: 8 });
        assert!((one_sample(&fine, x0, u).1 - exact).abs() < 1e-10);
        // A discrete model is its own update.
        let discrete = decay(Integration::Discrete);
        assert_eq!(one_sample(&discrete, x0, u).1, -a * x0 + u);
    }

    #[test]
    fn the_derived_model_reads_its_intermediates_after_the_state() {
        // eta2 = a x, eta3 = eta2^2 (reads the one before it): f = x - 0.1 eta2 + eta3.
        let mut equations = decay(Integration::Euler { substeps: 1 })
            .equations()
            .clone();
        equations.intermediates = vec!["par1*eta1".into(), "eta2*eta2".into()];
        equations.coordinates = vec!["eta1 + eta3".into()];
        equations.f = "eta1 - 0.1*eta2 + eta3".into();
        equations.g = "0.1 + eta2".into();
        let p = StateSpacePlant::new(equations.clone(), vec![("a".into(), 2.0)]).unwrap();
        let (x, ax) = (0.3_f64, 2.0 * 0.3);
        assert_eq!(
            p.drift_gain(&[0.0], &[x]),
            (x - 0.1 * ax + ax * ax, 0.1 + ax)
        );
        assert_eq!(p.xi_from_state(&[x]).unwrap(), vec![x + ax * ax]);
        assert!(!Plant::<f64>::gain_is_constant(&p));
        // An intermediate reads only the state and the ones before it.
        let mut bad = equations.clone();
        bad.intermediates[0] = "eta3".into();
        let err = StateSpacePlant::new(bad, vec![("a".into(), 2.0)]).unwrap_err();
        assert!(err.to_string().contains("intermediate[0]"), "{err}");
        let mut many = equations;
        many.intermediates = vec!["eta1".into(); MAX_INTERMEDIATES + 1];
        let err = StateSpacePlant::new(many, vec![("a".into(), 2.0)]).unwrap_err();
        assert!(err.to_string().contains("at most 128"), "{err}");
    }

    #[test]
    fn the_derived_model_reads_the_state_and_bad_equations_are_refused() {
        let p = decay(Integration::Euler { substeps: 1 });
        assert_eq!((Plant::<f64>::r(&p), Plant::<f64>::eta_dim(&p)), (1, 1));
        let (f, g) = p.drift_gain(&[0.3], &[0.3]);
        assert_eq!((f, g), (0.3 - 0.1 * 2.0 * 0.3, 0.1));
        assert!(Plant::<f64>::gain_is_constant(&p) && Plant::<f64>::advances_itself(&p));
        assert_eq!(p.xi_from_state(&[0.25]).unwrap(), vec![0.25]);
        let err = p.xi_from_state(&[0.25, 1.0]).unwrap_err().to_string();
        assert!(err.contains("one value per state (1: x)"), "{err}");
        // The derived coordinates may not read u (slot n + 1): compiled over the state only.
        let mut bad = p.equations().clone();
        bad.coordinates = vec!["eta2".into()];
        assert!(StateSpacePlant::new(bad, vec![("a".into(), 2.0)]).is_err());
        let mut bad = p.equations().clone();
        bad.integration = Integration::Rk4 { substeps: 0 };
        let err = StateSpacePlant::new(bad, vec![("a".into(), 2.0)]).unwrap_err();
        assert!(err.to_string().contains("StateSpace.substeps"), "{err}");
    }
}
