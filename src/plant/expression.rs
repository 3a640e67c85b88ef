//! User-defined plants from expression strings: `f`, `g`, `p_1 .. p_m` and the
//! disturbance gain over `x1..xr`, `eta1..eta_m` and named parameters, parsed and
//! checked once ([`crate::expr`]) and evaluated over lanes without the GIL. Named values
//! (`let`) are slots after `eta`: `eta_{m+1} ..`, each computed once per evaluation.

use std::sync::Arc;

use super::named_values::{with_values, MAX_SLOTS};
use super::state_space::MAX_INTERMEDIATES;
use super::Plant;
use crate::error::{Error, Result};
use crate::expr::{Program, Scope};
use crate::lanes::Real;

/// The equations of an expression plant, shared by every copy and every lane.
#[derive(Debug, PartialEq)]
pub struct ExpressionModel {
    r: usize,
    eta_dim: usize,
    param_names: Vec<String>,
    /// The source texts: `f`, `g`, `p_1 .. p_m`, `dgain`.
    sources: Vec<String>,
    /// The named values, in order (each over `x`, `eta`, the parameters and the ones
    /// before it, as `eta_{m+1} ..`); `f`, `g`, `p` read them after `eta`.
    lets: Vec<Program>,
    f: Program,
    g: Program,
    p: Vec<Program>,
    dgain: Program,
}

/// A plant in normal form (1) given by expressions, with per-run (per-lane) parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpressionPlant<V = f64> {
    model: Arc<ExpressionModel>,
    params: Vec<V>,
    /// Each program's hoisted parameter-only values (f, g, p_1 .. p_m, dgain, the lets).
    hoisted: Vec<Vec<V>>,
}

const RESERVED: [&str; 2] = ["pi", "e"];

impl ExpressionPlant {
    /// Parses and checks the equations. `params` are the named parameters and their values;
    /// `lets` the named values, read by the equations as `eta_{m+1} ..` (see the module doc).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        r: usize,
        eta_dim: usize,
        f: &str,
        g: &str,
        p: &[String],
        dgain: &str,
        params: Vec<(String, f64)>,
        lets: &[String],
    ) -> Result<Self> {
        if r == 0 {
            return Err(Error::out_of_range("r", "an integer >= 1", r));
        }
        if p.len() != eta_dim {
            return Err(Error::Length {
                name: "p".to_owned(),
                expected: format!("one expression per internal state (eta_dim = {eta_dim})"),
                got: p.len(),
            });
        }
        if !lets.is_empty() && (lets.len() > MAX_INTERMEDIATES || eta_dim + lets.len() > MAX_SLOTS)
        {
            return Err(Error::out_of_range(
                "Expression.let",
                &format!(
                    "at most {MAX_INTERMEDIATES} names, and at most {MAX_SLOTS} internal states and \
                     names together"
                ),
                lets.len(),
            ));
        }
        let (names, values): (Vec<String>, Vec<f64>) = params.into_iter().unzip();
        for (i, name) in names.iter().enumerate() {
            let is_identifier = name
                .chars()
                .next()
                .is_some_and(|c| c.is_alphabetic() || c == '_')
                && name.chars().all(|c| c.is_alphanumeric() || c == '_');
            let state_like = |prefix: &str| {
                name.strip_prefix(prefix)
                    .is_some_and(|n| n.parse::<usize>().is_ok())
            };
            if !is_identifier
                || RESERVED.contains(&name.as_str())
                || state_like("x")
                || state_like("eta")
            {
                return Err(Error::Invalid {
                    name: "params".to_owned(),
                    allowed:
                        "keyed by identifiers other than pi, e and the state names x<i>, eta<i>"
                            .to_owned(),
                    got: crate::error::quoted(name),
                });
            }
            if names[..i].contains(name) {
                return Err(Error::Invalid {
                    name: "params".to_owned(),
                    allowed: "keyed by distinct names".to_owned(),
                    got: format!("{} twice", crate::error::quoted(name)),
                });
            }
        }
        let scope_at = |slots: usize| Scope {
            r,
            eta_dim: slots,
            params: &names,
        };
        let let_programs = lets
            .iter()
            .enumerate()
            .map(|(j, src)| Program::compile(&format!("let[{j}]"), src, &scope_at(eta_dim + j)))
            .collect::<Result<Vec<_>>>()?;
        let scope = scope_at(eta_dim + lets.len());
        let param_scope = Scope {
            r: 0,
            eta_dim: 0,
            params: &names,
        };
        let p_programs = p
            .iter()
            .enumerate()
            .map(|(i, src)| Program::compile(&format!("p[{i}]"), src, &scope))
            .collect::<Result<Vec<_>>>()?;
        let model = ExpressionModel {
            r,
            eta_dim,
            f: Program::compile("f", f, &scope)?,
            g: Program::compile("g", g, &scope)?,
            p: p_programs,
            dgain: Program::compile("dgain", dgain, &param_scope)?,
            lets: let_programs,
            sources: [f.to_owned(), g.to_owned()]
                .into_iter()
                .chain(p.iter().cloned())
                .chain(std::iter::once(dgain.to_owned()))
                .collect(),
            param_names: names,
        };
        let model = Arc::new(model);
        ExpressionPlant::validate_with(&model, &values)?;
        Ok(ExpressionPlant::prepared(model, values))
    }

    /// Parameter names, in the order given.
    pub fn param_names(&self) -> Vec<&str> {
        self.model.param_names.iter().map(String::as_str).collect()
    }

    /// Parameter values, in the order of [`ExpressionPlant::param_names`].
    pub fn param_values(&self) -> Vec<f64> {
        self.params.clone()
    }

    /// `f`, `g`, `p_1 .. p_m`, `dgain` as written.
    pub fn sources(&self) -> &[String] {
        &self.model.sources
    }

    fn validate_with(model: &ExpressionModel, values: &[f64]) -> Result<()> {
        super::check_count("Expression", &model.param_names, values.len())?;
        for (name, v) in model.param_names.iter().zip(values) {
            crate::error::finite(&format!("Expression.{name}"), *v)?;
        }
        // `d_gain d(k)` enters every step, so a non-finite gain makes every state NaN.
        let dgain = model.dgain.eval(&[], &[], values);
        if !dgain.is_finite() {
            let at: Vec<String> = (model.param_names.iter().zip(values))
                .map(|(name, v)| format!("{name} = {}", crate::error::number(*v)))
                .collect();
            let source = model.sources.last().map_or("", String::as_str);
            return Err(Error::out_of_range(
                "Expression.dgain",
                &format!(
                    "finite at the plant's parameters (dgain = {source:?} at {})",
                    if at.is_empty() {
                        "no parameters".to_owned()
                    } else {
                        at.join(", ")
                    }
                ),
                dgain,
            ));
        }
        Ok(())
    }

    /// One value per parameter, every one finite, and the disturbance gain at them.
    pub fn validate_values(&self, values: &[f64]) -> Result<()> {
        Self::validate_with(&self.model, values)
    }

    /// The same equations with parameter `j` set to `value(j, params[j])` (e.g. one value
    /// per lane); a value for every parameter, as the plant enumerates them.
    pub fn map_values<V: Real>(&self, value: impl FnMut(usize, f64) -> V) -> ExpressionPlant<V> {
        let params = super::mapped(&self.params, value);
        ExpressionPlant::prepared(Arc::clone(&self.model), params)
    }

    /// A copy with the named parameters changed, validated.
    pub fn with_params(&self, changes: &[(&str, f64)]) -> Result<Self> {
        let values =
            super::changed_values("Expression", &self.model.param_names, &self.params, changes)?;
        self.validate_values(&values)?;
        Ok(ExpressionPlant::prepared(Arc::clone(&self.model), values))
    }
}

impl<V: Real> ExpressionPlant<V> {
    /// The plant with its loop-invariant (parameter-only) values computed.
    fn prepared(model: Arc<ExpressionModel>, params: Vec<V>) -> Self {
        let programs = [&model.f, &model.g]
            .into_iter()
            .chain(&model.p)
            .chain(std::iter::once(&model.dgain))
            .chain(&model.lets);
        let hoisted = programs.map(|prog| prog.prepare(&params)).collect();
        ExpressionPlant {
            model,
            params,
            hoisted,
        }
    }
}

impl<V: Real> ExpressionPlant<V> {
    /// `eval(slots)` with `slots` = `eta` followed by the named values ([`with_values`]),
    /// for a model with `let` names.
    #[inline(always)]
    fn with_lets<R>(&self, xi: &[V], eta: &[V], eval: impl FnOnce(&[V]) -> R) -> R {
        let first = 3 + self.model.p.len();
        let values = (
            &self.model.lets[..],
            &self.params[..],
            &self.hoisted[first..],
        );
        with_values((xi, eta, None), values, eval)
    }

    /// `f`, `g` over `slots` (`eta`, then the named values if any).
    #[inline(always)]
    fn drift_gain_over(&self, xi: &[V], slots: &[V]) -> (V, V) {
        let (p, h) = (&self.params, &self.hoisted);
        (
            self.model.f.eval_prepared(xi, slots, p, &h[0]),
            self.model.g.eval_prepared(xi, slots, p, &h[1]),
        )
    }

    /// `p(xi, eta)` over `slots` (`eta`, then the named values if any).
    #[inline(always)]
    fn internal_over(&self, xi: &[V], slots: &[V], eta_next: &mut [V]) {
        for ((next, p), h) in eta_next
            .iter_mut()
            .zip(&self.model.p)
            .zip(&self.hoisted[2..])
        {
            *next = p.eval_prepared(xi, slots, &self.params, h);
        }
    }
}

// Without `let` names the equations are evaluated in place, not through the closure of
// the named values' evaluation (a closure called from two places is not inlined: +13 %
// instructions per step for the Expression ship, measured).
impl<V: Real> Plant<V> for ExpressionPlant<V> {
    fn r(&self) -> usize {
        self.model.r
    }
    fn eta_dim(&self) -> usize {
        self.model.eta_dim
    }
    #[inline(always)]
    fn drift_gain(&self, xi: &[V], eta: &[V]) -> (V, V) {
        if self.model.lets.is_empty() {
            return self.drift_gain_over(xi, eta);
        }
        self.with_lets(xi, eta, |slots| self.drift_gain_over(xi, slots))
    }
    #[inline(always)]
    fn internal(&self, xi: &[V], eta: &[V], eta_next: &mut [V]) {
        if self.model.lets.is_empty() {
            return self.internal_over(xi, eta, eta_next);
        }
        self.with_lets(xi, eta, |slots| self.internal_over(xi, slots, eta_next))
    }
    #[inline(always)]
    fn disturbance_gain(&self) -> V {
        let h = &self.hoisted[2 + self.model.p.len()];
        self.model.dgain.eval_prepared(&[], &[], &self.params, h)
    }
    /// `g` of parameters and constants only (the ship's `ts^2*K/T`): the law computes
    /// its factor of `g` once per run (the same division of the same value).
    fn gain_is_constant(&self) -> bool {
        !self.model.g.reads_state()
    }
}
